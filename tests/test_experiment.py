"""Tests of mrff.experiment: perturbed plants, the Fig. 7 analog and the Monte-Carlo sweep."""

from __future__ import annotations

import concurrent.futures
import dataclasses
import io
import json
import math
import os
import typing

import numpy as np
import pytest

import mrff.experiment.sweep
from _pickling import arrays_of, assert_pickle_round_trip
from mrff.errors import MRFFTypeError, ParameterError
from mrff.experiment import (
    DEFAULT_EXPERIMENT_PERTURBATION,
    METHODS,
    Perturbation,
    _Progress,
    add_output_resonance,
    available_cpus,
    monte_carlo,
    run_experiment,
    worker_processes,
    write_experiment,
)
from mrff.models import TwoDofStage
from mrff.plant import plant_matrices

STROKE = 1e-4


def _response(plant, s):
    A, B, C, D = plant_matrices(plant)
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


@pytest.fixture(scope="module")
def nominal_run():
    return run_experiment(Perturbation(), intersample=2)


@pytest.fixture(scope="module")
def default_run():
    return run_experiment(intersample=2)


# ---- perturbations -----------------------------------------------------------------------
def test_parameter_scale_is_dataclass_replace(stage):
    perturbation = Perturbation(parameter_scale={"M_x2": 1.1, "L_m": 0.5})
    expected = dataclasses.replace(stage, M_x2=1.1 * stage.M_x2, L_m=0.5 * stage.L_m).plant()
    for got, want in zip(
        plant_matrices(perturbation.true_plant(stage)), plant_matrices(expected), strict=True
    ):
        np.testing.assert_allclose(got, want, rtol=1e-15)
    assert perturbation.parameter_scale == (("L_m", 0.5), ("M_x2", 1.1))
    assert not perturbation.is_zero and Perturbation().is_zero


def test_output_resonance_multiplies_each_output(stage_plant):
    """Frequency response: diag(w^2 / (s^2 + 2 zeta w s + w^2)) P(s), by independent solves."""
    hz, zeta = 600.0, 0.03
    flexible = add_output_resonance(stage_plant, hz, zeta)
    w = 2 * math.pi * hz
    for f in (0.0, 50.0, 600.0, 2000.0):
        s = 2j * math.pi * f
        H = w**2 / (s**2 + 2 * zeta * w * s + w**2)
        np.testing.assert_allclose(_response(flexible, s), H * _response(stage_plant, s), rtol=1e-9)
    poles = np.linalg.eigvals(np.asarray(flexible.A))
    resonance = -zeta * w + 1j * w * math.sqrt(1 - zeta**2)
    assert np.sum(np.abs(poles - resonance) < 1e-6 * w) == 2  # one mode per output
    assert flexible.nstates == stage_plant.nstates + 4


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"parameter_scale": {"M_x2": 0.0}}, ParameterError, "positive factor"),
        ({"parameter_scale": {"M_x2": float("inf")}}, Exception, "M_x2"),
        ({"parameter_scale": 3}, MRFFTypeError, "parameter_scale must map"),
        ({"resonance_hz": -5.0}, ParameterError, "resonance_hz"),
        ({"resonance_damping": 0.0}, ParameterError, "resonance_damping"),
        ({"sensor_noise": -1e-9}, ParameterError, "sensor_noise"),
        ({"seed": 1.5}, MRFFTypeError, "seed must be an integer"),
    ],
)
def test_perturbation_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        Perturbation(**kwargs)


def test_unknown_parameter_names_the_valid_ones(stage):
    with pytest.raises(ParameterError, match=r"not parameters of TwoDofStage.*M_x1"):
        Perturbation(parameter_scale={"mass": 1.1}).true_plant(stage)


def test_noise_per_output():
    assert list(Perturbation(sensor_noise=2e-9).noise_for(2)) == [2e-9, 2e-9]
    with pytest.raises(ParameterError, match="3 entries for a plant with 2 outputs"):
        Perturbation(sensor_noise=(1.0, 2.0, 3.0)).noise_for(2)


# ---- the Fig. 7 analog ---------------------------------------------------------------------
def test_without_perturbation_the_proposed_method_tracks_perfectly(nominal_run):
    proposed = nominal_run.closed_loop["proposed"]
    assert proposed.tracking.frame.max() <= 1e-12 * STROKE
    assert np.abs(proposed.feedback).max() <= 1e-10 * np.abs(proposed.feedforward).max()
    for method in ("conventional_1", "conventional_2"):
        assert nominal_run.closed_loop[method].tracking.frame.max() > 1e-3 * STROKE


def test_summary_is_json_and_matches_the_series(default_run):
    summary = json.loads(json.dumps(default_run.summary()))
    assert set(summary["methods"]) == set(METHODS)
    assert summary["perturbation"] == json.loads(
        json.dumps(DEFAULT_EXPERIMENT_PERTURBATION.as_dict())
    )
    for method in METHODS:
        loop = default_run.closed_loop[method]
        entry = summary["methods"][method]
        for j, name in enumerate(("x_m", "theta_y")):
            np.testing.assert_allclose(
                entry["closed_loop"][name]["sample"], np.abs(loop.errors[:, j]).max(), rtol=1e-15
            )
            np.testing.assert_allclose(
                entry["closed_loop"][name]["frame"], np.abs(loop.frame_errors[:, j]).max()
            )
        np.testing.assert_allclose(entry["peak_input"]["f_x"], np.abs(loop.inputs[:, 0]).max())
    assert summary["conditions"]["indices"] == [2, 2]
    assert summary["conditions"]["T_f"] == pytest.approx(400e-6)


def test_feedback_reduces_every_error_on_the_perturbed_plant(default_run):
    summary = default_run.summary()["methods"]
    for method in METHODS:
        for name in ("x_m", "theta_y"):
            closed = summary[method]["closed_loop"][name]["sample"]
            alone = summary[method]["feedforward_only"][name]["sample"]
            assert closed < alone, (method, name)


def test_the_proposed_method_has_the_smallest_theta_error(default_run):
    """The paper's Fig. 7 finding, on this perturbed plant."""
    errors = {method: default_run.closed_loop[method].tracking.sample[1] for method in METHODS}
    assert errors["proposed"] == min(errors.values())


def test_experiment_errors():
    with pytest.raises(MRFFTypeError, match="perturbation must be a Perturbation"):
        run_experiment({"M_x2": 1.1})
    with pytest.raises(ParameterError, match="shorter than move_time"):
        run_experiment(duration=0.01)
    with pytest.raises(ParameterError, match="feedback_reference must be"):
        run_experiment(feedback_reference="measured")


# ---- the sweep ---------------------------------------------------------------------------
def test_sweep_is_reproducible_and_independent_of_jobs():
    base = Perturbation(sensor_noise=(1e-9, 1e-8))
    first = monte_carlo(4, seed=7, base=base)
    again = monte_carlo(4, seed=7, base=base)
    parallel = monte_carlo(4, seed=7, base=base, jobs=2)
    other = monte_carlo(4, seed=8, base=base)
    for result in (again, parallel):
        np.testing.assert_array_equal(result.scales, first.scales)
        np.testing.assert_array_equal(result.sample, first.sample)
        np.testing.assert_array_equal(result.frame, first.frame)
    assert np.abs(other.scales - first.scales).max() > 0.0
    assert first.sample.shape == (4, len(METHODS), 2)
    assert np.all((first.scales >= 0.9) & (first.scales <= 1.1))


@pytest.mark.parametrize(
    ("cpus", "jobs", "samples", "expected"),
    [
        (8, 300, 4, (4, 1)),  # capped by the work: one sample per process
        (2, 300, 4, (2, 1)),  # capped by the CPUs
        (8, 300, 1000, (8, 25)),
        (8, 3, 200, (3, 17)),  # about four tasks per process
        (8, 1, 100, (1, 25)),
        (1, 16, 50, (1, 13)),  # one CPU: in this process
    ],
)
def test_worker_processes_are_capped_by_work_and_cpus(monkeypatch, cpus, jobs, samples, expected):
    monkeypatch.setattr(mrff.experiment.sweep, "available_cpus", lambda: cpus)
    processes, chunk = worker_processes(jobs, samples)
    assert (processes, chunk) == expected
    assert processes <= min(jobs, samples, cpus) and processes <= -(-samples // chunk)


def test_available_cpus_prefers_the_process_count(monkeypatch):
    assert 1 <= available_cpus() <= (os.cpu_count() or 1)
    monkeypatch.setattr(os, "process_cpu_count", lambda: 3, raising=False)
    assert available_cpus() == 3
    # process_cpu_count may not know (None): the affinity mask or cpu_count decides
    monkeypatch.setattr(os, "process_cpu_count", lambda: None, raising=False)
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert available_cpus() == 1


class _RecordingPool:
    """A stand-in for ProcessPoolExecutor that records max_workers and runs in-process."""

    started: typing.ClassVar[list[int]] = []

    def __init__(self, max_workers, mp_context=None, initializer=None):
        self.started.append(max_workers)

    def submit(self, function, *args):
        future = concurrent.futures.Future()
        future.set_result(function(*args))
        return future

    def shutdown(self, wait=True, cancel_futures=False):
        pass


def test_jobs_300_for_4_samples_starts_at_most_the_cpus(monkeypatch):
    serial = monte_carlo(4, seed=5)
    monkeypatch.setattr(mrff.experiment.sweep, "available_cpus", lambda: 2)
    monkeypatch.setattr(mrff.experiment.sweep, "ProcessPoolExecutor", _RecordingPool)
    _RecordingPool.started = []
    capped = monte_carlo(4, seed=5, jobs=300)
    assert _RecordingPool.started == [2]
    np.testing.assert_array_equal(capped.sample, serial.sample)


def test_sweep_and_experiment_results_pickle_read_only(default_run):
    copy = assert_pickle_round_trip(default_run)
    assert copy.summary() == default_run.summary()
    arrays = arrays_of(copy)
    assert any(path.startswith(".feedforward_only") for path in arrays)
    assert not copy.closed_loop["proposed"].outputs.flags.writeable
    sweep = monte_carlo(2, seed=1)
    sweep_copy = assert_pickle_round_trip(sweep)
    assert not sweep_copy.sample.flags.writeable
    assert sweep_copy.summary() == sweep.summary()


def test_sweep_sample_equals_a_single_experiment():
    """Sample 0 of the sweep is run_experiment on the same drawn plant."""
    sweep = monte_carlo(2, seed=3, parameters=("M_x2", "K_x1"))
    factors = dict(zip(sweep.parameters, sweep.scales[0], strict=True))
    single = run_experiment(Perturbation(parameter_scale=factors), intersample=0)
    for index, method in enumerate(METHODS):
        np.testing.assert_allclose(
            sweep.sample[0, index], single.closed_loop[method].tracking.sample, rtol=1e-12
        )


def test_percentiles_are_numpy_percentiles():
    sweep = monte_carlo(5, seed=1, parameters=("J_thetay",))
    table = sweep.percentiles()
    values = sweep.sample[:, METHODS.index("conventional_2"), 1]
    assert table["conventional_2"]["theta_y"]["p50"] == pytest.approx(np.median(values))
    assert table["conventional_2"]["theta_y"]["p95"] == pytest.approx(np.percentile(values, 95))
    assert table["proposed"]["x_m"]["max"] == pytest.approx(sweep.sample[:, 0, 0].max())
    json.dumps(sweep.summary())


def test_progress_bar_is_plain_text():
    stream = io.StringIO()
    bar = _Progress(4, "sweep", True, stream=stream)
    for _ in range(4):
        bar.update(1)
    text = stream.getvalue()
    assert text.endswith("   4/4 [" + "#" * 30 + "] 100%\n")
    silent = io.StringIO()
    _Progress(4, "sweep", False, stream=silent).update(4)
    assert silent.getvalue() == ""


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"samples": 0}, ParameterError, "samples must be >= 1"),
        ({"samples": 2.5}, MRFFTypeError, "samples must be an integer"),
        ({"jobs": 0}, ParameterError, "jobs must be >= 1"),
        ({"spread": 1.5}, ParameterError, r"spread must be in \(0, 1\)"),
        ({"parameters": ("mass",)}, ParameterError, "not parameters of TwoDofStage"),
        ({"base": "none"}, MRFFTypeError, "base must be a Perturbation"),
    ],
)
def test_sweep_errors(kwargs, error, match):
    arguments = {"samples": 2}
    arguments.update(kwargs)
    samples = arguments.pop("samples")
    with pytest.raises(error, match=match):
        monte_carlo(samples, **arguments)


# ---- files ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_write_experiment(tmp_path):
    result = write_experiment(tmp_path, samples=3, seed=2, progress=False)
    document = json.loads((tmp_path / "experiment.json").read_text())
    assert document["monte_carlo"]["samples"] == 3
    assert set(document["experiment"]["methods"]) == set(METHODS)
    for name in result["figures"]:
        assert (tmp_path / name).stat().st_size > 1000
    assert len(result["figures"]) == 6
    assert "| proposed (MIMO multirate) |" in result["markdown"]
    assert "spectral radius" in result["markdown"]
    assert "experiment_errors.png" in result["markdown"]


def test_write_experiment_needs_a_folder(tmp_path):
    with pytest.raises(ParameterError, match="not an existing folder"):
        write_experiment(tmp_path / "missing", samples=1, progress=False)


def test_stage_fixture_is_the_paper_stage(stage):
    assert stage == TwoDofStage()
