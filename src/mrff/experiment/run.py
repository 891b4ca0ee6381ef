"""Feedback on a perturbed plant: the analog of the paper's experiment (Fig. 7), and a sweep.

The paper's experiment runs the proposed method and conventional methods 1 and 2 on the real
stage with a 20 Hz PID per axis. Its x_m errors grow "due to the effect of modeling error",
while the proposed method keeps the smallest theta_y error. Here the "real stage" is a
:class:`Perturbation` of the design model:

- parameter errors, the model's parameters scaled by factors (``dataclasses.replace``);
- an unmodelled flexible mode on each output;
- seeded sensor noise.

:func:`run_experiment` gives one such run. :func:`monte_carlo` repeats it over random
parameter errors (seeded, ``jobs`` processes) and reports the distribution of the peak
errors. :func:`write_experiment` writes both, as JSON, figures and a report section.

Feedback reference: each method's *nominal output*, the output of its own design model
driven by its own feedforward (see :mod:`mrff.feedback`). The proposed method's design model
is G_4, in balanced coordinates as in the paper. The conventional methods' design model is
G_2 per axis, driven by the SISO multirate signal (for method 2, the signal before the
precompensator). Every method's nominal output equals ``y_d`` at frame instants, so the
feedback acts on what the method did not model.

The pieces live in private modules: :mod:`mrff.experiment.perturbation` (the true plant),
:mod:`mrff.experiment.designs` (the three designs), :mod:`mrff.experiment.sweep` (the sweep).
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mrff._validate import restore_read_only
from mrff.errors import MRFFTypeError, ParameterError
from mrff.experiment.designs import METHODS, ExperimentConditions, _designs
from mrff.experiment.perturbation import (
    DEFAULT_EXPERIMENT_PERTURBATION,
    Perturbation,
    add_output_resonance,
)
from mrff.experiment.sweep import (
    MAX_SWEEP_SAMPLES,
    SWEPT_PARAMETERS,
    SweepResult,
    _Progress,  # noqa: F401 (the progress bar, used by the tests)
    available_cpus,
    check_sweep_options,
    monte_carlo,
    worker_processes,
)
from mrff.feedback import ClosedLoopResult, PIDController, closed_loop, closed_loop_matrices
from mrff.files.atomic import write_all
from mrff.models.two_dof import TwoDofStage
from mrff.reference import Reference
from mrff.simulate import SimulationResult, simulate, tracking_errors

__all__ = [
    "DEFAULT_EXPERIMENT_PERTURBATION",
    "MAX_SWEEP_SAMPLES",
    "METHODS",
    "SWEPT_PARAMETERS",
    "ExperimentConditions",
    "ExperimentResult",
    "Perturbation",
    "SweepResult",
    "add_output_resonance",
    "available_cpus",
    "monte_carlo",
    "run_experiment",
    "worker_processes",
    "write_experiment",
]


@dataclass(frozen=True)
class ExperimentResult:
    """The Fig. 7 analog: every method with PID feedback on one perturbed plant.

    Attributes
    ----------
    perturbation : Perturbation
    controller : PIDController
    conditions : dict
        T_u, T_f, indices, strokes, times, G_2 choice, feedback reference, delay.
    reference : Reference
        ``y_d``.
    closed_loop : dict of str to ClosedLoopResult
        Per method (:data:`METHODS`): feedforward plus feedback on the true plant.
    feedforward_only : dict of str to SimulationResult
        Per method: the same feedforward on the true plant without feedback.
    spectral_radius : float
        Largest ``|eig|`` of the discrete closed loop (true plant ZOH + PID,
        :func:`mrff.feedback.closed_loop_matrices`); below 1 means stable.
    """

    perturbation: Perturbation
    controller: PIDController = field(repr=False)
    conditions: dict = field(repr=False)
    reference: Reference = field(repr=False)
    closed_loop: dict[str, ClosedLoopResult] = field(repr=False)
    feedforward_only: dict[str, SimulationResult] = field(repr=False)
    spectral_radius: float = float("nan")

    def __setstate__(self, state: dict) -> None:
        # unpickled numpy arrays (inside the nested results) are writeable: keep them read-only
        restore_read_only(self, state)

    @property
    def output_names(self) -> tuple[str, ...]:
        return self.closed_loop[METHODS[0]].output_names

    def summary(self) -> dict:
        """JSON-serializable numbers: peak errors per method and output, peak inputs."""
        methods = {}
        for method, result in self.closed_loop.items():
            alone = tracking_errors(self.feedforward_only[method], self.reference)
            inputs = result.simulation.input_names
            methods[method] = {
                "closed_loop": result.tracking.as_dict(),
                "feedforward_only": alone.as_dict(),
                "peak_input": {
                    name: float(np.abs(result.inputs[:, j]).max()) for j, name in enumerate(inputs)
                },
                "peak_feedforward": {
                    name: float(np.abs(result.feedforward[:, j]).max())
                    for j, name in enumerate(inputs)
                },
                "peak_feedback": {
                    name: float(np.abs(result.feedback[:, j]).max())
                    for j, name in enumerate(inputs)
                },
            }
        return {
            "perturbation": self.perturbation.as_dict(),
            "perturbation_text": self.perturbation.describe(),
            "controller": self.controller.as_dict(),
            "closed_loop_spectral_radius": float(self.spectral_radius),
            "closed_loop_stable": bool(self.spectral_radius < 1.0),
            "conditions": dict(self.conditions),
            "units": {"x_m": "m", "theta_y": "rad", "f_x": "N", "tau_y": "N m"},
            "methods": methods,
        }


def run_experiment(
    perturbation: Perturbation | None = None,
    *,
    stage: TwoDofStage | None = None,
    T_u: float = 200e-6,
    indices: Sequence[int] | None = (2, 2),
    stroke: Sequence[float] = (1e-4, 1e-4),
    move_time: float = 0.02,
    duration: float = 0.04,
    pole_hz: float = 20.0,
    filter_ratio: float = 10.0,
    nominal_kind: str = "decoupled",
    feedback_reference: str = "nominal",
    computation_delay: int = 0,
    intersample: int = 8,
) -> ExperimentResult:
    """Run the three methods with PID feedback on a perturbed stage (the analog of Fig. 7).

    Parameters
    ----------
    perturbation : Perturbation, optional
        The true plant; :data:`DEFAULT_EXPERIMENT_PERTURBATION` by default.
        ``Perturbation()`` is the design model itself without noise.
    stage : TwoDofStage, optional
        The design model; the paper's Table I by default.
    T_u : float
        Input and controller period in s (the paper: 200 us).
    indices : sequence of int or None
        Controllability indices of the proposed method (the paper: (2, 2)).
    stroke : sequence of float
        Move of x_m (m) and theta_y (rad) (the paper: 100 um, 100 urad).
    move_time, duration : float
        Move time and simulated span in s (20 ms and 40 ms).
    pole_hz, filter_ratio : float
        The PID rule, :func:`mrff.feedback.design_pid` (20 Hz, corner 10 w_c).
    nominal_kind : str
        The G_2 of the conventional methods and of the PID, ``TwoDofStage.siso_nominal``.
    feedback_reference : {"nominal", "desired"}
        What the feedback compares the measurement with (module notes).
    computation_delay : int
        0 or 1 sample.
    intersample : int
        Points per ``T_u`` for the intersample error.

    Returns
    -------
    ExperimentResult

    Raises
    ------
    MRFFTypeError
        For a ``perturbation`` or ``stage`` of the wrong type, or a non-numeric option.
    ParameterError, NonFiniteError, DimensionError
        For options outside their ranges (:class:`ExperimentConditions`), an
        ``intersample`` that is negative or gives more than
        :data:`mrff.feedback.MAX_INTERSAMPLE_POINTS` points.
    NonFiniteError
        If a closed loop diverges until its states overflow.
    """
    conditions = ExperimentConditions.from_arguments(locals())
    perturbation = DEFAULT_EXPERIMENT_PERTURBATION if perturbation is None else perturbation
    if not isinstance(perturbation, Perturbation):
        raise MRFFTypeError(
            f"perturbation must be a Perturbation, got {type(perturbation).__name__}"
        )
    designs = _designs(conditions, intersample=intersample)
    true_plant = perturbation.true_plant(conditions.stage)
    noise = perturbation.noise_for(true_plant.noutputs)
    loops = {}
    alone = {}
    for method in METHODS:
        signal = designs.signals[method]
        result = closed_loop(
            true_plant,
            designs.controller,
            signal,
            designs.reference,
            feedback_reference=designs.references[method],
            sensor_noise=noise,
            seed=perturbation.seed,
            computation_delay=computation_delay,
            intersample=intersample,
        )
        loops[method] = dataclasses.replace(result, reference_kind=feedback_reference)
        alone[method] = simulate(true_plant, signal, intersample=intersample)
    F = closed_loop_matrices(true_plant, designs.controller, computation_delay=computation_delay)[0]
    return ExperimentResult(
        perturbation=perturbation,
        controller=designs.controller,
        conditions=designs.conditions,
        reference=designs.reference,
        closed_loop=loops,
        feedforward_only=alone,
        spectral_radius=float(np.abs(np.linalg.eigvals(F)).max()),
    )


# ---- files and the report section ----------------------------------------------------------
def write_experiment(
    out_dir,
    *,
    jobs: int = 1,
    samples: int = 200,
    seed: int = 0,
    progress: bool = True,
    perturbation: Perturbation | None = None,
    spread: float = 0.1,
) -> dict:
    """Run :func:`run_experiment` and :func:`monte_carlo`, and write their files to ``out_dir``.

    Writes ``experiment.json`` (the numbers of both) and the figures
    ``experiment_errors``, ``experiment_inputs`` and ``experiment_sweep`` as PNG and SVG.

    Parameters
    ----------
    out_dir : path
        An existing folder.
    jobs, samples, seed, spread : int, int, int, float
        The sweep (:func:`monte_carlo`).
    progress : bool
        Progress bar for the sweep on stderr.
    perturbation : Perturbation, optional
        The true plant of the single experiment (:data:`DEFAULT_EXPERIMENT_PERTURBATION`).

    Returns
    -------
    dict
        ``{"json": name, "figures": [names], "markdown": report section, "summary": numbers}``;
        file names are relative to ``out_dir``.

    Raises
    ------
    MRFFTypeError
        For an ``out_dir`` that is not a path, a ``perturbation`` that is not a
        :class:`Perturbation`, or sweep options of the wrong type.
    ParameterError
        If ``out_dir`` is not an existing folder, or for sweep options out of range (all
        checked before anything runs).
    """
    if not isinstance(out_dir, (str, os.PathLike)):
        raise MRFFTypeError(f"out_dir must be a path (str or Path), got {type(out_dir).__name__}")
    check_sweep_options(samples=samples, jobs=jobs, seed=seed, spread=spread, progress=progress)
    if perturbation is not None and not isinstance(perturbation, Perturbation):
        raise MRFFTypeError(
            f"perturbation must be a Perturbation, got {type(perturbation).__name__}"
        )
    from mrff import plots  # figures are a leaf: matplotlib is only imported here

    folder = Path(out_dir)
    if not folder.is_dir():
        raise ParameterError(f"out_dir {str(folder)!r} is not an existing folder")
    experiment = run_experiment(perturbation)
    sweep = monte_carlo(samples, seed=seed, spread=spread, jobs=jobs, progress=progress)
    summary = experiment.summary()
    sweep_summary = sweep.summary()
    names = {
        "errors": "experiment_errors",
        "inputs": "experiment_inputs",
        "sweep": "experiment_sweep",
    }
    figures = {
        "errors": plots.experiment_errors_figure(experiment),
        "inputs": plots.experiment_inputs_figure(experiment),
        "sweep": plots.sweep_figure(sweep),
    }
    written = []
    for key, figure in figures.items():
        figure.savefig(folder / f"{names[key]}.png", dpi=130, metadata={"Software": "mrff"})
        # keep the layout the PNG solved (most of the drawing time) and write no date, so
        # the same run gives the same SVG
        figure.set_layout_engine("none")
        figure.savefig(folder / f"{names[key]}.svg", metadata={"Date": None})
        written += [f"{names[key]}.png", f"{names[key]}.svg"]
    document = {"experiment": summary, "monte_carlo": sweep_summary}
    write_all([folder / "experiment.json"], [(json.dumps(document, indent=2) + "\n").encode()])
    from mrff.reproduce.report.experiment import experiment_markdown

    markdown = experiment_markdown(
        summary,
        sweep_summary,
        {key: f"![{key}]({stem}.png)\n" for key, stem in names.items()},
        "## Feedback and model error (the analog of Fig. 7)\n",
    )
    return {
        "json": "experiment.json",
        "figures": written,
        "markdown": markdown,
        "summary": document,
    }
