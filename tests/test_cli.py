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


@pytest.mark.filterwarnings("always::mrff.errors.MRFFWarning")
def test_warnings_are_one_line_on_stderr(capsys, monkeypatch):
    import warnings

    import mrff.cli.model as model_command
    from mrff.errors import IllConditionedWarning

    def warn_and_succeed(arguments):
        warnings.warn("the lifted B\nhas condition 1e12", IllConditionedWarning, stacklevel=2)
        return 0

    monkeypatch.setattr(model_command, "run", warn_and_succeed)
    assert main(["model"]) == 0
    err = capsys.readouterr().err
    assert err == "mrff model: warning: the lifted B has condition 1e12 (IllConditionedWarning)\n"


def test_sigterm_unwinds_like_an_interrupt(capsys, monkeypatch):
    import os
    import signal

    import mrff.cli.model as model_command

    def terminated(arguments):
        os.kill(os.getpid(), signal.SIGTERM)
        return 0

    monkeypatch.setattr(model_command, "run", terminated)
    assert main(["model"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is not None
