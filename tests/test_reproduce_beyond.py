"""End-to-end tests of ``mrff reproduce --experiment --six-dof`` (beyond the paper)."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest
import scipy.signal

import mrff.reproduce.report as report_module
import mrff.reproduce.six_dof_study as six_dof_module
import mrff.reproduce.unstable_zeros_study as unstable_module
from _cli_errors import assert_reproduce_usage_error
from mrff.cli import main
from mrff.errors import MRFFTypeError, ParameterError
from mrff.experiment import DEFAULT_EXPERIMENT_PERTURBATION, monte_carlo
from mrff.feedback import design_pid
from mrff.models import NonCollocatedStage, TwoDofStage
from mrff.reproduce import ExperimentOptions
from mrff.reproduce.output_folder import jsonable

SAMPLES, SEED = 6, 3
SIX_DOF_OUTPUTS = ("x_m", "y_m", "z_m", "theta_x", "theta_y", "theta_z")
NEW_FIGURES = (
    "experiment_errors",
    "experiment_inputs",
    "experiment_sweep",
    "six_dof_errors",
    "unstable_zeros_siso",
    "unstable_zeros_two_axis",
)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One real run through the CLI; the 6-DOF and unstable-zeros studies are recorded.

    The paper's four sections (tested in test_reproduce.py) are left out to save their
    figures' drawing time, so the new sections are numbered from 1.
    """
    recorded = {}
    monkeypatch = pytest.MonkeyPatch()
    monkeypatch.setattr(report_module, "PAPER_SECTIONS", ())
    for module, name in (
        (six_dof_module, "six_dof_study"),
        (unstable_module, "unstable_zeros_study"),
    ):
        real = getattr(module, name)

        def recording(*args, _real=real, _name=name, **kwargs):
            recorded[_name] = _real(*args, **kwargs)
            return recorded[_name]

        monkeypatch.setattr(module, name, recording)
    out = tmp_path_factory.mktemp("beyond") / "results"
    argv = ["reproduce", "--experiment", "--six-dof", "--samples", str(SAMPLES)]
    try:
        code = main([*argv, "--seed", str(SEED), "--jobs", "1", "--out", str(out)])
    finally:
        monkeypatch.undo()
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    return {"out": out, "results": results, **recorded}


def _frame_outputs_by_dlsim(plant, signal):
    """Independent simulation: scipy's ZOH discretization and dlsim, at the frame instants."""
    A, B, C = (np.asarray(getattr(plant, name)) for name in "ABC")
    system = scipy.signal.cont2discrete((A, B, C, np.zeros((C.shape[0], B.shape[1]))), signal.T_u)
    _, outputs, _ = scipy.signal.dlsim((*system[:4], signal.T_u), np.asarray(signal.values))
    N = signal.samples_per_frame
    times = signal.start + np.arange(signal.n_samples) * signal.T_u
    return times[::N], outputs[::N]


# ---- 6 DOF ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_six_dof_tracks_all_six_outputs_perfectly_and_decoupled_does_not(run):
    section = run["results"]["six_dof"]
    methods = section["methods"]
    assert section["conditions"]["indices"] == [2] * 6
    assert section["index_search"]["candidates"] == math.comb(17, 5)
    for name in SIX_DOF_OUTPUTS:
        stroke = section["conditions"]["stroke"][name]
        assert stroke == pytest.approx(1e-4)
        assert methods["proposed"]["errors"][name]["frame"] <= 1e-12 * stroke
        assert methods["decoupled"]["errors"][name]["frame"] >= 1e-4 * stroke


@pytest.mark.slow
def test_six_dof_frame_errors_against_scipy_dlsim(run):
    study = run["six_dof_study"]
    signal = study.methods["proposed"].signal
    times, outputs = _frame_outputs_by_dlsim(study.plant, signal)
    desired = study.reference(times)
    # dlsim accumulates its own round-off over 200 samples: allow 1e-11 of the stroke
    np.testing.assert_allclose(outputs, desired, rtol=0, atol=1e-11 * 1e-4)
    decoupled = study.methods["decoupled"].signal
    times, outputs = _frame_outputs_by_dlsim(study.plant, decoupled)
    assert np.abs(outputs - study.reference(times)).max() > 1e-6


# ---- the feedback experiment -------------------------------------------------------------
@pytest.mark.slow
def test_closed_loop_is_stable_by_python_control(run):
    """Independent: the poles of python-control's feedback of the ZOH plant and the PID."""
    experiment = run["results"]["experiment"]
    assert experiment["closed_loop_stable"] is True
    plant = DEFAULT_EXPERIMENT_PERTURBATION.true_plant(TwoDofStage())
    controller = design_pid(TwoDofStage().siso_nominal(), T_u=200e-6, pole_hz=20.0)
    sampled = control.c2d(plant, 200e-6, method="zoh")
    pid = control.ss(controller.A, controller.B, controller.C, controller.D, 200e-6)
    loop = control.feedback(sampled, pid, sign=-1)
    radius = np.abs(control.poles(loop)).max()
    assert radius < 1.0
    assert experiment["closed_loop_spectral_radius"] == pytest.approx(radius, rel=1e-9)
    sweep = run["results"]["monte_carlo"]["closed_loop_spectral_radius"]
    assert sweep["stable"] == SAMPLES and sweep["max"] < 1.0


@pytest.mark.slow
def test_sweep_is_reproducible_and_independent_of_jobs(run):
    stored = run["results"]["monte_carlo"]
    assert stored["samples"] == SAMPLES and stored["seed"] == SEED
    parallel = jsonable(monte_carlo(SAMPLES, seed=SEED, jobs=2).summary())
    assert parallel == stored
    other = jsonable(monte_carlo(SAMPLES, seed=SEED + 1).summary())
    assert other["peak_error_sample"] != stored["peak_error_sample"]


@pytest.mark.slow
def test_experiment_numbers_and_perturbation_are_stated(run):
    experiment = run["results"]["experiment"]
    assert experiment["perturbation"]["resonance_hz"] == 600.0
    for method in ("proposed", "conventional_1", "conventional_2"):
        entry = experiment["methods"][method]
        for name in ("x_m", "theta_y"):
            assert entry["closed_loop"][name]["sample"] < entry["feedforward_only"][name]["sample"]
    report = (run["out"] / "report.md").read_text()
    assert DEFAULT_EXPERIMENT_PERTURBATION.describe() in report
    assert "spectral radius" in report and "**stable**" in report


# ---- unstable zeros ------------------------------------------------------------------------
@pytest.mark.slow
def test_preactuation_length_and_round_off_frame_error(run):
    section = run["results"]["unstable_zeros"]
    siso = section["siso"]
    # independent: the closed-form zeros of the stage (roots of its numerator)
    slowest = min(z.real for z in NonCollocatedStage().zeros if z.real > 0)
    assert siso["preactuation"] == pytest.approx(math.log(1e12) / slowest, rel=1e-6)
    assert siso["preactuation_frames"] == math.ceil(siso["preactuation"] / siso["T_f"] - 1e-9)
    assert siso["preactuation_frames"] > 0
    for key in ("siso", "two_axis"):
        entry = section[key]
        assert entry["preactuation"] > 0 and entry["preactuation_frames"] > 0
        for name, stroke in entry["stroke"].items():
            assert entry["preactuated"]["errors"][name]["frame"] <= 1e-12 * stroke
        preactuated = max(entry["preactuated"]["peak_inputs"].values())
        assert max(entry["truncated"]["peak_inputs"].values()) > 1e3 * preactuated


@pytest.mark.slow
def test_preactuated_signal_against_scipy_dlsim(run):
    study = run["unstable_zeros_study"]
    for entry in study.runs:
        signal = entry.preactuated.signal
        assert signal.start < entry.reference.start  # the input starts before the move
        times, outputs = _frame_outputs_by_dlsim(entry.plant, signal)
        np.testing.assert_allclose(outputs, entry.reference(times), rtol=0, atol=1e-11 * 1e-4)


# ---- the report ----------------------------------------------------------------------------
@pytest.mark.slow
def test_report_has_the_new_sections_and_figures(run):
    out = run["out"]
    report = (out / "report.md").read_text()
    for heading in (
        "## 1. Beyond the paper: feedback and model error",
        "## 2. Beyond the paper: the 6-DOF stage",
        "## 3. Beyond the paper: a stage with unstable zeros",
        "### Monte-Carlo sweep over parameter errors",
    ):
        assert heading in report
    for stem in NEW_FIGURES:
        assert f"({stem}.png)" in report and f"({stem}.svg)" in report
        png = (out / f"{stem}.png").read_bytes()
        assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000
    assert sorted(run["results"]["files"]) == sorted(p.name for p in out.iterdir())
    for block in report.split("\n\n"):
        lines = [line for line in block.splitlines() if line.startswith("|")]
        if lines:
            assert len({line.count("|") for line in lines}) == 1, lines[0]


# ---- options ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--experiment", "--samples", "0"], "--samples must be >= 1"),
        (["--experiment", "--jobs", "0"], "--jobs must be >= 1"),
        (["--experiment", "--seed", "-1"], "--seed must be >= 0"),
        (["--experiment", "--seed", "x"], "invalid int value"),
        (["--samples", "5"], "add --experiment"),
        (["--jobs", "2", "--seed", "1"], "--seed, --jobs only apply to the sweep"),
        (["--six-dof", "--T-u", "abc"], "--T-u must be a number"),
    ],
)
def test_bad_options_exit_2_with_one_line(tmp_path, argv, message, capsys):
    assert_reproduce_usage_error(tmp_path, argv, message, capsys)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"samples": 0}, ParameterError, "samples must be >= 1"),
        ({"samples": 2.5}, MRFFTypeError, "samples must be an integer"),
        ({"jobs": True}, MRFFTypeError, "jobs must be an integer"),
        ({"seed": -2}, ParameterError, "seed must be >= 0"),
        ({"spread": 1.0}, ParameterError, "spread must be in"),
    ],
)
def test_experiment_options_validation(kwargs, error, match):
    with pytest.raises(error, match=match):
        ExperimentOptions(**kwargs)
