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
errors. :func:`mrff.experiment.write_experiment` (on the report's side,
:mod:`mrff.reproduce.report.experiment`) writes both, as JSON, figures and a report section.

Feedback reference: each method's *nominal output*, the output of its own design model
driven by its own feedforward (see :mod:`mrff.feedback`). The proposed method's design model
is G_4, in balanced coordinates as in the paper. The conventional methods' design model is
G_2 per axis, driven by the SISO multirate signal (for method 2, the signal before the
precompensator). Every method's nominal output equals ``y_d`` at frame instants, so the
feedback acts on what the method did not model.

The pieces live in :mod:`mrff.experiment.perturbation` (the true plant),
:mod:`mrff.experiment.designs` (the three designs), :mod:`mrff.experiment.sweep` (the sweep).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mrff._validate import restore_read_only
from mrff.errors import MRFFTypeError
from mrff.experiment.designs import METHODS, ExperimentConditions, _designs
from mrff.experiment.perturbation import DEFAULT_EXPERIMENT_PERTURBATION, Perturbation
from mrff.feedback import ClosedLoopResult, PIDController, closed_loop, closed_loop_matrices
from mrff.models.two_dof import TwoDofStage
from mrff.reference import Reference
from mrff.simulate import SimulationResult, simulate, tracking_errors

__all__ = ["ExperimentResult", "run_experiment"]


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
