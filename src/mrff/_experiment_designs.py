"""The three feedforward designs of the feedback experiment, shared by one run and the sweep.

What each method's feedback compares the measurement with (its *nominal output*, or
``y_d``) is described in :mod:`mrff.experiment`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from numbers import Integral

import numpy as np

from mrff._validate import positive_scalar
from mrff.conventional import decoupled_feedforward, precompensated_feedforward
from mrff.errors import ParameterError
from mrff.feedback import PIDController, design_pid, nominal_output
from mrff.models.two_dof import TwoDofStage
from mrff.multirate import MultirateFeedforward
from mrff.plant import balanced_realization
from mrff.reference import Reference, point_to_point
from mrff.signal import FeedforwardSignal
from mrff.state_trajectory import state_trajectory

#: The three methods, in the order of the paper's figures.
METHODS = ("proposed", "conventional_1", "conventional_2")


@dataclass(frozen=True)
class ExperimentConditions:
    """The set-up shared by :func:`mrff.experiment.run_experiment` and
    :func:`mrff.experiment.monte_carlo` (their keyword arguments of the same names).

    ``stage=None`` becomes the paper's Table I stage (:class:`TwoDofStage`).
    """

    stage: TwoDofStage | None
    T_u: float
    indices: Sequence[int] | None
    stroke: Sequence[float]
    move_time: float
    duration: float
    pole_hz: float
    filter_ratio: float
    nominal_kind: str
    feedback_reference: str
    computation_delay: int

    def __post_init__(self):
        if self.stage is None:
            object.__setattr__(self, "stage", TwoDofStage())

    @classmethod
    def from_arguments(cls, arguments: Mapping) -> ExperimentConditions:
        """The conditions among a function's ``arguments`` (its ``locals()``); the rest is
        left out."""
        return cls(**{item.name: arguments[item.name] for item in dataclasses.fields(cls)})


@dataclass(frozen=True)
class _Designs:
    """Feedforward and feedback reference of each method, and the PID (plant independent)."""

    reference: Reference
    signals: dict[str, FeedforwardSignal]
    references: dict[str, np.ndarray]
    controller: PIDController
    conditions: dict


def _designs(conditions: ExperimentConditions, *, intersample: int) -> _Designs:
    """Check the options and design the three feedforwards and the PID."""
    T_u, move_time, duration = _check_options(
        T_u=conditions.T_u,
        move_time=conditions.move_time,
        duration=conditions.duration,
        intersample=intersample,
    )
    stage, indices, stroke = conditions.stage, conditions.indices, conditions.stroke
    nominal_kind, feedback_reference = conditions.nominal_kind, conditions.feedback_reference
    nominal_plant = stage.plant()
    # the paper designs the proposed method on the balanced realization of G_4
    design_plant = balanced_realization(nominal_plant).plant
    reference = point_to_point(stroke, move_time, order=7, names=list(nominal_plant.output_labels))
    axis_models = stage.siso_nominal(nominal_kind)
    proposed = MultirateFeedforward(design_plant, T_u=T_u, indices=indices)
    signal_proposed = proposed.input(state_trajectory(design_plant, reference), duration=duration)
    signal_1 = decoupled_feedforward(axis_models, reference, T_u=T_u, duration=duration)
    signal_2 = precompensated_feedforward(
        nominal_plant, axis_models, reference, T_u=T_u, duration=duration
    )
    signals = {
        "proposed": signal_proposed,
        "conventional_1": signal_1,
        "conventional_2": signal_2,
    }
    if feedback_reference == "nominal":
        references = {
            "proposed": nominal_output(design_plant, signal_proposed),
            "conventional_1": nominal_output(list(axis_models), signal_1),
            "conventional_2": nominal_output(list(axis_models), signal_1),
        }
    elif feedback_reference == "desired":
        references = {
            method: np.asarray(reference(signal.times)) for method, signal in signals.items()
        }
    else:
        raise ParameterError(
            f"feedback_reference must be 'nominal' or 'desired', got {feedback_reference!r}"
        )
    controller = design_pid(
        axis_models, T_u=T_u, pole_hz=conditions.pole_hz, filter_ratio=conditions.filter_ratio
    )
    conditions = {
        "T_u": T_u,
        "T_f": proposed.T_f,
        "indices": list(proposed.indices),
        "condition_number": proposed.condition_number,
        "stroke": [float(value) for value in np.atleast_1d(stroke)],
        "move_time": move_time,
        "duration": duration,
        "reference": "7th-order rest-to-rest polynomials",
        "G2": nominal_kind,
        "g": stage.g,
        "feedback_reference": feedback_reference,
        "samples": signal_proposed.n_samples,
        "computation_delay": int(conditions.computation_delay),
    }
    return _Designs(reference, signals, references, controller, conditions)


def _check_options(*, T_u, move_time, duration, intersample):
    T_u = positive_scalar(T_u, "T_u", unit="s")
    move_time = positive_scalar(move_time, "move_time", unit="s")
    duration = positive_scalar(duration, "duration", unit="s")
    if duration < move_time:
        raise ParameterError(
            f"duration = {duration:g} s is shorter than move_time = {move_time:g} s; the run "
            "must cover the move"
        )
    if isinstance(intersample, bool) or not isinstance(intersample, Integral) or intersample < 0:
        raise ParameterError(f"intersample must be an integer >= 0, got {intersample!r}")
    return T_u, move_time, duration
