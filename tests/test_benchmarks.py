"""Smoke test of the benchmark command: it runs on tiny sizes and writes its table.

No timing assertion: benchmarks are not tests. This only keeps ``python -m benchmarks``
from rotting (imports, signatures, the report).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def benchmarks_importable(monkeypatch):
    """``benchmarks`` is a folder of the repository, not an installed package."""
    monkeypatch.syspath_prepend(str(ROOT))


@pytest.mark.slow
def test_quick_benchmark_run_writes_results(tmp_path):
    output = tmp_path / "RESULTS.md"
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--quick", "--repeats", "1", "--output", str(output)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    text = output.read_text()
    for heading in (
        "## Machine and versions",
        "## State trajectory",
        "## Feedforward generation",
        "## Simulation",
        "## Design scaling",
        "## Accuracy",
        "## Drift on undamped plants",
        "## Published plants (validated on)",
        "## Hot paths",
    ):
        assert heading in text
    assert "numpy " in text and "mrff " in text and "python -m benchmarks --quick" in text
    # the sympy eq. (19) comparison produced a number, and mrff agreed with it
    row = next(line for line in text.splitlines() if line.startswith("| mrff.state_trajectory"))
    deviation = float(row.rstrip(" |").rsplit("|", 1)[1])
    assert deviation < 1e-9
    # the simulation table has its rows with agreement figures against dlsim
    simulation = text.split("## Simulation", 1)[1].split("\n## ", 1)[0]
    sim_rows = [line for line in simulation.splitlines() if line.startswith("| 10^3 |")]
    assert sim_rows and "e-1" in sim_rows[-1]
    # the hot paths: every index choice, both realizations, in the two frame-exactness
    # tables (the 20 ms move, one long move)
    hot = text.split("## Hot paths", 1)[1]
    exactness = [line for line in hot.splitlines() if line.startswith(("| physical", "| balanced"))]
    assert len(exactness) == 20 and all(line.rstrip(" |").endswith("ok") for line in exactness)
    assert "write limit" in hot and "default threads" in hot


def test_unknown_topic_is_refused():
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--only", "nonsense"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert "invalid choice" in done.stderr


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        ([], "RESULTS.md"),
        (["--only", "design"], "RESULTS-design.md"),
        (
            ["--only", "design", "--only", "accuracy", "--only", "design"],
            "RESULTS-design+accuracy.md",
        ),
        (["--quick"], "RESULTS-quick.md"),
        (["--quick", "--only", "simulation"], "RESULTS-simulation.md"),
    ],
)
@pytest.mark.usefixtures("benchmarks_importable")
def test_only_a_full_run_writes_results_md_by_default(argv, name):
    from benchmarks.__main__ import _arguments

    arguments = _arguments(argv)
    assert arguments.output == ROOT / "benchmarks" / name
    assert _arguments([*argv, "--output", "x.md"]).output == Path("x.md")
    ignored = subprocess.run(
        ["git", "check-ignore", "-q", f"benchmarks/{name}"], cwd=ROOT, check=False
    )
    assert (ignored.returncode == 0) == (name != "RESULTS.md")


def _cells(row: str) -> list[str]:
    return [cell.strip() for cell in row.strip().strip("|").split("|")]


def _seconds(text: str) -> float:
    value, unit = text.split()
    return float(value) * {"us": 1e-6, "ms": 1e-3, "s": 1.0}[unit]


@pytest.mark.usefixtures("benchmarks_importable")
def test_design_table_total_is_the_sum_and_targets_are_labelled(monkeypatch):
    # the n = 100, m = 6 target made small: n = 6, m = 2, on the quick sizes
    import benchmarks.design as design
    from benchmarks._common import Config

    monkeypatch.setattr(design, "TARGET_N", 6)
    monkeypatch.setattr(design, "TARGET_M", 2)
    section = design.run(Config(quick=True, repeats=1))
    rows = [_cells(line) for line in section.lines if line.startswith("| ") and "---" not in line]
    header, body = rows[0], rows[1:]
    st, ff, total = (
        header.index(name) for name in ("state_trajectory", "MultirateFeedforward", "design total")
    )
    for row in body:
        # the shown (rounded) columns add up to the total within their rounding
        assert _seconds(row[total]) == pytest.approx(
            _seconds(row[st]) + _seconds(row[ff]), rel=0.01, abs=2e-4
        )
    explicit, default = section.targets
    assert explicit.name == default.name == "design n = 6, m = 2"
    assert explicit.note == "explicit indices (3, 3)"
    assert default.note.startswith("default index search, picks (")
    assert "explicit indices" not in explicit.name and explicit.note.count("explicit") == 1
    note = next(line for line in section.lines if line.startswith("**Default index search"))
    assert "candidates with N from 3 to" in note and "budget of" in note


def test_the_startup_benchmark_times_each_command_against_numpy_and_scipy(capsys):
    from benchmarks import startup

    assert startup.main(["1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split("  ")[0].strip() for line in lines] == list(startup.COMMANDS)
    assert lines[0].endswith("1.00x numpy+scipy")
