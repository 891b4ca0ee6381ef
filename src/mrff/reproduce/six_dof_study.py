"""Beyond the paper: perfect tracking on all six outputs of the 6-DOF stage.

:func:`six_dof_study` runs the proposed method on :class:`~mrff.models.SixDofStage` with
the same API as the paper's 2-DOF case (``state_trajectory`` + ``MultirateFeedforward`` on
the 6x6 plant, designed in its balanced realization and simulated on the physical plant),
against the decoupled SISO method (conventional method 1 on ``siso_nominal()``: one SISO
multirate feedforward per axis, couplings ignored).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from math import comb

import control
import numpy as np

from mrff._validate import positive_scalar
from mrff.conventional import decoupled_feedforward
from mrff.errors import MRFFTypeError, ParameterError
from mrff.models.six_dof import SixDofStage
from mrff.multirate import IndexChoice, MultirateFeedforward, admissible_indices
from mrff.plant import balanced_realization
from mrff.reference import Reference, point_to_point
from mrff.reproduce.case_study import MethodRun, Progress, _quiet, _run
from mrff.state_trajectory import state_trajectory

__all__ = ["SIX_DOF_METHODS", "SixDofStudy", "six_dof_study"]

#: The two methods of the 6-DOF comparison, by their ``results.json`` key.
SIX_DOF_METHODS: dict[str, str] = {
    "proposed": "proposed (6x6 multirate)",
    "decoupled": "decoupled SISO (method 1 on siso_nominal)",
}

#: Default strokes: 100 um for the translations, 100 urad for the rotations.
DEFAULT_STROKES = (1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4)


@dataclass(frozen=True)
class SixDofStudy:
    """Everything :func:`six_dof_study` computed.

    Attributes
    ----------
    stage : SixDofStage
    plant : control.StateSpace
        The physical 12-state plant; both methods are simulated on it.
    design_plant : control.StateSpace
        Its balanced realization, in which the proposed method is designed.
    reference : Reference
        Six 7th-order point-to-point moves.
    design : MultirateFeedforward
        The proposed design (6x6, the best-conditioned admissible indices).
    choices : tuple of IndexChoice
        Every admissible index choice of the balanced plant, best conditioned first.
    candidates : int
        Number of compositions of ``n = 12`` into ``m = 6`` parts the search examined.
    search_seconds : float
        Wall time of :func:`mrff.admissible_indices` on the balanced plant.
    methods : dict of str to MethodRun
        ``proposed`` and ``decoupled``.
    T_u, move_duration, duration : float
        s.
    """

    stage: SixDofStage = field(repr=False)
    plant: control.StateSpace = field(repr=False)
    design_plant: control.StateSpace = field(repr=False)
    reference: Reference = field(repr=False)
    design: MultirateFeedforward = field(repr=False)
    choices: tuple[IndexChoice, ...] = field(repr=False)
    candidates: int
    search_seconds: float
    methods: dict[str, MethodRun]
    T_u: float
    move_duration: float
    duration: float

    @property
    def strokes(self) -> dict[str, float]:
        """``|final - initial|`` of each output's move (m, rad)."""
        values = np.asarray(self.reference.final_value) - np.asarray(self.reference.initial_value)
        return dict(zip(self.reference.names, np.abs(values).tolist(), strict=True))

    def as_dict(self) -> dict:
        """JSON-ready numbers (SI units)."""
        return {
            "conditions": {
                "T_u": self.T_u,
                "T_f": self.design.T_f,
                "indices": list(self.design.indices),
                "condition_number": self.design.condition_number,
                "design_realization": "balanced",
                "simulated_plant": "physical (SixDofStage().plant(), 12 states)",
                "stroke": self.strokes,
                "move_duration": self.move_duration,
                "duration": self.duration,
                "reference_order": 7,
                "feedback": 0,
            },
            "index_search": {
                "candidates": self.candidates,
                "admissible": len(self.choices),
                "seconds": self.search_seconds,
                "best": [
                    {"indices": list(c.indices), "condition_number": c.condition_number}
                    for c in self.choices[:5]
                ],
            },
            "methods": {key: run.as_dict() for key, run in self.methods.items()},
        }


def six_dof_study(
    stage: SixDofStage | None = None,
    *,
    T_u: float = 200e-6,
    stroke=DEFAULT_STROKES,
    move_duration: float = 0.02,
    duration: float = 0.04,
    intersample: int = 8,
    progress: Progress = _quiet,
) -> SixDofStudy:
    """Perfect tracking on all six outputs of the 6-DOF stage, against decoupled SISO.

    Parameters
    ----------
    stage : SixDofStage, optional
        The default stage by default.
    T_u : float
        Input hold period in s.
    stroke : sequence of 6 float
        Move of ``x_m, y_m, z_m`` (m) and ``theta_x, theta_y, theta_z`` (rad), all at once.
    move_duration, duration : float
        Length of the 7th-order moves and of the simulation after their start, s.
    intersample : int
        Points inside each ``T_u`` for the intersample error.
    progress : callable
        Called with a message before each step.

    Returns
    -------
    SixDofStudy

    Raises
    ------
    ParameterError
        For a non-positive period, a stroke that is not 6 non-zero numbers, or a duration
        shorter than the move.
    MRFFTypeError
        If ``stage`` is not a :class:`SixDofStage`.

    Notes
    -----
    The indices are the first of :func:`mrff.admissible_indices` on the balanced plant: a
    search over all ``C(17, 5) = 6188`` compositions of 12 into 6 parts (eqs. 40-42), which
    takes well under a second; its time is reported. The proposed input is eq. (44) on the
    6x6 lifted system; the decoupled method is :func:`mrff.conventional.decoupled_feedforward`
    on the six second-order models of :meth:`SixDofStage.siso_nominal`.
    """
    stage = SixDofStage() if stage is None else stage
    if not isinstance(stage, SixDofStage):
        raise MRFFTypeError(f"stage must be a SixDofStage, got {type(stage).__name__}")
    T_u = positive_scalar(T_u, "T_u", unit="s")
    move_duration = positive_scalar(move_duration, "move_duration", unit="s")
    duration = positive_scalar(duration, "duration", unit="s")
    if duration < move_duration:
        raise ParameterError(
            f"duration = {duration:g} s is shorter than the move ({move_duration:g} s)"
        )
    strokes = np.asarray(stroke, dtype=float).reshape(-1)
    if strokes.size != 6 or not np.all(np.isfinite(strokes)) or np.any(strokes == 0.0):
        raise ParameterError(f"stroke must be 6 finite non-zero move lengths, got {stroke!r}")
    plant = stage.plant()
    design_plant = balanced_realization(plant).plant
    reference = point_to_point(strokes, move_duration, names=list(plant.output_labels))

    progress("6-DOF: searching the admissible indices (12 states, 6 inputs)")
    started = time.perf_counter()
    choices = tuple(admissible_indices(design_plant, T_u=T_u))
    seconds = time.perf_counter() - started
    n, m = design_plant.nstates, design_plant.ninputs
    progress(f"6-DOF: designing {choices[0].indices} and the decoupled SISO method, simulating")
    design = MultirateFeedforward(design_plant, T_u=T_u, indices=choices[0].indices)
    proposed = design.input(state_trajectory(design_plant, reference), duration=duration)
    decoupled = decoupled_feedforward(
        stage.siso_nominal(),
        reference,
        T_u=T_u,
        duration=duration,
        input_names=plant.input_labels,
    )
    methods = {
        key: _run(key, SIX_DOF_METHODS[key], plant, signal, reference, intersample)
        for key, signal in (("proposed", proposed), ("decoupled", decoupled))
    }
    return SixDofStudy(
        stage=stage,
        plant=plant,
        design_plant=design_plant,
        reference=reference,
        design=design,
        choices=choices,
        candidates=comb(n + m - 1, m - 1),
        search_seconds=seconds,
        methods=methods,
        T_u=T_u,
        move_duration=move_duration,
        duration=duration,
    )
