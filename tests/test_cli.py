"""Tests of the mrff command line entry point."""

from __future__ import annotations

import subprocess
import sys

import pytest

from mrff.cli import main


def test_model_prints_labelled_stage(capsys):
    assert main(["model"]) == 0
    out = capsys.readouterr().out
    for label in ("x_g1", "dtheta_y", "f_x", "tau_y", "x_m", "Hankel"):
        assert label in out


@pytest.mark.parametrize(
    "argv",
    [["nonsense"], ["model", "--bogus"], [], ["model", "--g", "abc"], ["model", "--g", "nan"]],
)
def test_bad_invocations_one_line_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as raised:
        code = main(argv)
        raise SystemExit(code)
    assert raised.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err
    assert "Traceback" not in err


def test_console_script_runs_as_module():
    completed = subprocess.run(
        [sys.executable, "-m", "mrff", "model", "--balanced"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert completed.returncode == 0
    assert "xb[0]" in completed.stdout


def test_import_prints_labelled_model():
    completed = subprocess.run(
        [sys.executable, "-c", "import mrff; print(mrff.models.TwoDofStage().plant())"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert completed.returncode == 0
    assert "['x_m', 'theta_y']" in completed.stdout
