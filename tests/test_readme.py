"""The README's examples run and say what they claim."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _python_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_python_example_tracks_perfectly(capsys):
    blocks = _python_blocks()
    assert blocks, "the README has a python example"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    errors = namespace["errors"]
    np.testing.assert_array_less(errors.frame, 1e-12 * 100e-6)
    assert np.all(errors.intersample > 1e3 * errors.frame)  # intersample is not exact


def test_quickstart_matches_readme_example():
    script = (ROOT / "examples" / "quickstart.py").read_text()
    block = _python_blocks()[0]
    for line in block.splitlines()[:-1]:  # the README prints less than the script
        assert line in script, f"README line not in examples/quickstart.py: {line}"
    completed = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "quickstart.py")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert completed.returncode == 0, completed.stderr
    assert "indices (2, 2)" in completed.stdout


def test_readme_quick_start_has_two_commands_and_ci_runs_the_test_one():
    text = (ROOT / "README.md").read_text()
    quick = text.split("## Quick start", 1)[1].split("##", 1)[0]
    commands = re.findall(r"^python3 dev\.py \w+", quick, flags=re.M)
    assert commands == ["python3 dev.py reproduce", "python3 dev.py test"]
    assert "python3 dev.py test" in (ROOT / ".ci" / "run").read_text()


def test_readme_unstable_zero_example_preactuates():
    blocks = _python_blocks()
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    stage, xd = namespace["stage"], namespace["xd"]
    assert np.any(np.real(stage.zeros) > 0)
    np.testing.assert_allclose(xd.preactuation, 0.156, rtol=0.01)  # the README's figure


def test_readme_validated_on_table_lists_every_published_plant_within_the_bounds():
    """The README's "Validated on" rows: one per catalogue plant, errors within the claims
    that tests/test_published_plants.py checks (the figures come from
    ``python -m benchmarks.published_plants``)."""
    from mrff.models import PUBLISHED_PLANTS

    text = (ROOT / "README.md").read_text()
    table = text.split("<!-- validated-on table", 1)[1].split("\n\n", 1)[0]
    rows = [line.strip("|").split("|") for line in table.splitlines()[3:] if line.startswith("|")]
    assert sorted(row[0].strip() for row in rows) == sorted(PUBLISHED_PLANTS)
    for row in rows:
        condition, trajectory, frame = (float(cell) for cell in row[-3:])
        assert trajectory <= 1e-12
        assert frame <= 1e-10 or condition > 1e10


def test_readme_motion_profile_example_says_what_it_claims():
    import mrff

    block = next(b for b in _python_blocks() if "motion_profile" in b)
    namespace: dict = {"mrff": mrff}
    exec(compile(block, "README.md", "exec"), namespace)
    profile = namespace["profile"]
    assert len(profile.breakpoints) - 1 == 14  # "14 phases"
    np.testing.assert_allclose(profile.end - profile.start, 29.6e-3, rtol=1e-9)  # "29.6 ms"
    np.testing.assert_array_equal(profile(np.array([profile.end]))[0], [100e-6, 100e-6])
    errors = mrff.tracking_errors(mrff.simulate(namespace["stage_2dof"], namespace["u"]), profile)
    assert np.all(errors.relative().frame <= 1e-12)


def test_packaging_files_agree_with_the_one_version():
    """LICENSE is the declared MIT one; CITATION.cff carries the version of _version.py."""
    import mrff

    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    citation = (ROOT / "CITATION.cff").read_text()
    assert re.search(rf"^version: {re.escape(mrff.__version__)}$", citation, flags=re.M)
    assert 'dynamic = ["version"]' in (ROOT / "pyproject.toml").read_text()
