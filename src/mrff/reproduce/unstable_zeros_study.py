"""Beyond the paper: preactuation perfect tracking on a stage with unstable zeros.

:func:`unstable_zeros_study` runs the proposed method on the non-collocated stage
(:class:`~mrff.models.NonCollocatedStage`: SISO ``f_x -> x_m`` with a zero at about +177
rad/s, and its two-axis variant with zeros at about +136 and +178 rad/s). The state
trajectory runs the unstable zero dynamics backward in time (stable inversion), so ``x_d``
and the input start before the reference does: the preactuation.

For comparison, the same design without preactuation: the feedforward starts at the
reference start with the plant at rest. Because the lifted ``B`` is invertible, the first
frame still drives the state to ``x_d(t_0 + T_f)`` (eq. 44 with ``x[0] = 0``), so the frame
instants stay exact; the preactuation is compressed into one deadbeat frame, whose input and
intersample error are what the table shows. A causal inverse (the zero dynamics run
forward) is no alternative: it grows like ``exp(z t)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg

from mrff._validate import positive_scalar
from mrff.errors import MRFFTypeError, ParameterError
from mrff.models.non_collocated import NonCollocatedStage
from mrff.multirate import MultirateFeedforward
from mrff.plant import balanced_realization
from mrff.reference import Reference, point_to_point
from mrff.reproduce.case_study import MethodRun, Progress, _quiet, _run
from mrff.signal import FeedforwardSignal
from mrff.state_trajectory import StateTrajectory, state_trajectory

__all__ = ["PreactuationRun", "UnstableZerosStudy", "unstable_zeros_study"]


@dataclass(frozen=True)
class PreactuationRun:
    """One non-minimum-phase plant with and without preactuation.

    Attributes
    ----------
    name : str
        ``"siso"`` or ``"two_axis"``.
    label : str
    plant : control.StateSpace
        The physical plant; both signals are simulated on it.
    design : MultirateFeedforward
        Designed in the balanced realization.
    trajectory : StateTrajectory
        ``x_d`` with preactuation (``trajectory.preactuation`` s before the reference).
    first_frame : int
        Index of the first frame relative to the reference start (``<= 0``):
        ``-first_frame`` frames of preactuation.
    preactuated : MethodRun
        The perfect-tracking feedforward, from ``t_0 + first_frame T_f``.
    truncated : MethodRun
        The same design started at the reference start from rest (no preactuation).
    """

    name: str
    label: str
    plant: control.StateSpace = field(repr=False)
    design: MultirateFeedforward = field(repr=False)
    trajectory: StateTrajectory = field(repr=False)
    first_frame: int
    preactuated: MethodRun
    truncated: MethodRun

    @property
    def reference(self) -> Reference:
        return self.trajectory.reference

    @property
    def zeros(self) -> np.ndarray:
        """Invariant zeros, rad/s."""
        return np.asarray(self.trajectory.zeros)

    @property
    def preactuation_frames(self) -> int:
        """Frames of input before the reference starts."""
        return -self.first_frame

    @property
    def strokes(self) -> np.ndarray:
        reference = self.reference
        return np.abs(np.asarray(reference.final_value) - np.asarray(reference.initial_value))

    def as_dict(self) -> dict:
        unstable = self.zeros[self.zeros.real > 0]
        slowest = float(unstable.real.min()) if unstable.size else None
        return {
            "label": self.label,
            "zeros": [{"real": float(z.real), "imag": float(z.imag)} for z in self.zeros],
            "indices": list(self.design.indices),
            "T_f": self.design.T_f,
            "condition_number": self.design.condition_number,
            "preactuation": self.trajectory.preactuation,
            "preactuation_frames": self.preactuation_frames,
            "preactuation_from_slowest_zero": (
                math.log(1e12) / slowest if slowest is not None else None
            ),
            "stroke": dict(zip(self.reference.names, self.strokes.tolist(), strict=True)),
            "preactuated": self.preactuated.as_dict(),
            "truncated": self.truncated.as_dict(),
        }


@dataclass(frozen=True)
class UnstableZerosStudy:
    """Both non-minimum-phase plants (:func:`unstable_zeros_study`).

    Attributes
    ----------
    stage : NonCollocatedStage
    runs : tuple of PreactuationRun
        The SISO stage and its two-axis variant.
    T_u, move_duration, duration : float
    preactuation_tol : float
        Where the anti-causal part is cut, relative to its largest value.
    """

    stage: NonCollocatedStage = field(repr=False)
    runs: tuple[PreactuationRun, ...]
    T_u: float
    move_duration: float
    duration: float
    preactuation_tol: float

    def as_dict(self) -> dict:
        return {
            "conditions": {
                "T_u": self.T_u,
                "move_duration": self.move_duration,
                "duration": self.duration,
                "reference_order": 7,
                "preactuation_tol": self.preactuation_tol,
                "design_realization": "balanced",
                "feedback": 0,
            },
            **{run.name: run.as_dict() for run in self.runs},
        }


def _truncated_input(
    design: MultirateFeedforward, trajectory: StateTrajectory, *, duration: float
) -> FeedforwardSignal:
    """Eq. (44) from the reference start with ``x[0] = 0``: no preactuation."""
    _, last = design.frame_range(trajectory, duration=duration)
    t0 = float(trajectory.reference.start)
    instants = t0 + np.arange(last + 1) * design.T_f
    desired = np.asarray(trajectory(instants))
    previous = desired[:-1].copy()
    previous[0] = 0.0
    right = desired[1:] - previous @ np.asarray(design.A).T
    lifted = scipy.linalg.lu_solve(scipy.linalg.lu_factor(np.asarray(design.B)), right.T).T
    return design.unlift(lifted, start=t0)


def _plant_run(name, label, plant, reference, *, T_u, duration, tol, intersample):
    design_plant = balanced_realization(plant).plant
    trajectory = state_trajectory(design_plant, reference, preactuation_tol=tol)
    design = MultirateFeedforward(design_plant, T_u=T_u)
    first, _ = design.frame_range(trajectory, duration=duration)
    full = design.input(trajectory, duration=duration)
    truncated = _truncated_input(design, trajectory, duration=duration)
    return PreactuationRun(
        name=name,
        label=label,
        plant=plant,
        design=design,
        trajectory=trajectory,
        first_frame=int(first),
        preactuated=_run(name, "with preactuation", plant, full, reference, intersample),
        truncated=_run(
            name,
            "without preactuation (from rest at t_0)",
            plant,
            truncated,
            reference,
            intersample,
        ),
    )


def unstable_zeros_study(
    stage: NonCollocatedStage | None = None,
    *,
    T_u: float = 200e-6,
    stroke: float = 1e-4,
    move_duration: float = 0.02,
    duration: float = 0.04,
    preactuation_tol: float = 1e-12,
    intersample: int = 8,
    progress: Progress = _quiet,
) -> UnstableZerosStudy:
    """Preactuation perfect tracking on the non-collocated stage (SISO and two-axis).

    Parameters
    ----------
    stage : NonCollocatedStage, optional
        The default stage (zeros +177 and -289 rad/s) by default.
    T_u : float
        Input hold period in s.
    stroke : float
        Move of every measured output, m (the two-axis moves are ``stroke`` and
        ``-stroke / 2``).
    move_duration, duration : float
        Move time and simulated span after the move starts, s.
    preactuation_tol : float
        :func:`mrff.state_trajectory`'s cut of the anti-causal part.
    intersample : int
        Points inside each ``T_u`` for the intersample error.
    progress : callable

    Returns
    -------
    UnstableZerosStudy

    Raises
    ------
    ParameterError
        For non-positive times, a zero stroke or a duration shorter than the move.
    MRFFTypeError
        If ``stage`` is not a :class:`NonCollocatedStage`.
    """
    stage = NonCollocatedStage() if stage is None else stage
    if not isinstance(stage, NonCollocatedStage):
        raise MRFFTypeError(f"stage must be a NonCollocatedStage, got {type(stage).__name__}")
    T_u = positive_scalar(T_u, "T_u", unit="s")
    move_duration = positive_scalar(move_duration, "move_duration", unit="s")
    duration = positive_scalar(duration, "duration", unit="s")
    stroke = positive_scalar(abs(stroke), "stroke", unit="m") * (1.0 if stroke > 0 else -1.0)
    if duration < move_duration:
        raise ParameterError(
            f"duration = {duration:g} s is shorter than the move ({move_duration:g} s)"
        )
    progress("unstable zeros: preactuated designs for the non-collocated stage")
    options = {"T_u": T_u, "duration": duration, "tol": preactuation_tol}
    siso = _plant_run(
        "siso",
        "non-collocated stage, f_x -> x_m",
        stage.plant(),
        point_to_point([stroke], move_duration, names=["x_m"]),
        intersample=intersample,
        **options,
    )
    two_axis = _plant_run(
        "two_axis",
        "two-axis non-collocated stage, (f_x, f_y) -> (x_m, y_m)",
        stage.plant_two_axis(),
        point_to_point([stroke, -stroke / 2], move_duration, names=["x_m", "y_m"]),
        intersample=intersample,
        **options,
    )
    return UnstableZerosStudy(
        stage=stage,
        runs=(siso, two_axis),
        T_u=T_u,
        move_duration=move_duration,
        duration=duration,
        preactuation_tol=float(preactuation_tol),
    )
