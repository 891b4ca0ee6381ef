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
    ):
        assert heading in text
    assert "numpy " in text and "mrff " in text and "python -m benchmarks --quick" in text
    # the sympy eq. (19) comparison produced a number, and mrff agreed with it
    row = next(line for line in text.splitlines() if line.startswith("| mrff.state_trajectory"))
    deviation = float(row.rstrip(" |").rsplit("|", 1)[1])
    assert deviation < 1e-9
    # the simulation table has its rows with agreement figures against dlsim
    sim_rows = [line for line in text.splitlines() if line.startswith("| 10^3 |")]
    assert sim_rows and "e-1" in sim_rows[-1]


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
