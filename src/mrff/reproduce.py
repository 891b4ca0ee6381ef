"""The paper's case study (Section III): three feedforward methods on the 2-DOF stage.

Two steps, kept apart so that the numbers can be used without writing anything:

- :func:`case_study` designs the proposed method (in the balanced realization, as the paper
  does) and the conventional methods 1 and 2 (on the second-order models G_2), simulates
  each one exactly on the physical plant with feedback 0, and returns a typed
  :class:`CaseStudy`: errors, inputs, every admissible index choice, and a breakdown of why
  the conventional methods miss perfect tracking (model mismatch, coupling, discretization
  of the precompensator).
- :func:`reproduce` writes ``results.json``, the figures (PNG and SVG) and ``report.md``
  into a folder, atomically: it builds a temporary sibling folder and renames it into place
  only when everything succeeded. The report is a list of :class:`Section` objects
  (:data:`SECTIONS`); a new part of the study is one more section.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
import shutil
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from numbers import Integral
from pathlib import Path

import control
import numpy as np
import scipy.linalg

from mrff._report import SECTIONS, Section, SectionContext, SectionOutput
from mrff._validate import finite_array, positive_scalar
from mrff.conventional import (
    decoupled_feedforward,
    decoupled_plant,
    diagonal_elements,
    precompensated_feedforward,
)
from mrff.errors import IllConditionedWarning, MRFFTypeError, ParameterError
from mrff.models.two_dof import SISO_NOMINAL_KINDS, TwoDofStage
from mrff.multirate import MultirateFeedforward, admissible_indices
from mrff.plant import balanced_realization, plant_matrices, zoh_matrices
from mrff.reference import Reference, point_to_point
from mrff.signal import FeedforwardSignal
from mrff.simulate import SimulationResult, TrackingErrors, simulate, tracking_errors
from mrff.state_trajectory import state_trajectory

__all__ = [
    "DEFAULT_OUT",
    "METHODS",
    "SECTIONS",
    "CaseStudy",
    "CaseStudyOptions",
    "ErrorBreakdown",
    "IndexChoiceRun",
    "MethodRun",
    "Reproduction",
    "Section",
    "SectionContext",
    "SectionOutput",
    "case_study",
    "reproduce",
]

#: Folder (relative to the working directory) that :func:`reproduce` writes by default.
DEFAULT_OUT = "mrff-results"

#: ``results.json["generator"]``: marks a folder that :func:`reproduce` may replace.
_GENERATOR = "mrff reproduce"

#: The three methods of the paper's Fig. 5, by the key used in ``results.json``.
METHODS: dict[str, str] = {
    "proposed": "proposed (MIMO multirate)",
    "conventional_1": "conventional 1 (SISO, couplings ignored)",
    "conventional_2": "conventional 2 (SISO + Tustin precompensator)",
}

#: Limits that keep the study meaningful and its memory bounded.
_MIN_FRAMES_PER_MOVE = 4
_MAX_SAMPLES = 20_000

Progress = Callable[[str], None]


def _quiet(message: str) -> None:
    """The default progress callback: say nothing."""


# ---- options ------------------------------------------------------------------------------
@dataclass(frozen=True)
class CaseStudyOptions:
    """Conditions of the case study; the defaults are the paper's (Section III-B).

    Parameters
    ----------
    T_u : float
        Input hold period in s (200 us).
    indices : tuple of int
        Generalized controllability indices of the proposed method, ``(2, 2)`` (eq. 53).
    g2 : {"decoupled", "dominant"}
        Which second-order nominal model G_2 the conventional methods use
        (:meth:`TwoDofStage.siso_nominal`).
    stroke : tuple of float
        Move length of ``x_m`` in m and ``theta_y`` in rad (100 um, 100 urad).
    move_duration : float
        Length of the 7th-order point-to-point move in s (20 ms).
    duration : float
        Simulated span after the move starts, s (40 ms); rounded up to whole frames.
    intersample : int
        Points inside each ``T_u`` at which the intersample error is evaluated (16).
    stage : TwoDofStage
        The stage (Table I).

    Raises
    ------
    ParameterError, NonFiniteError
        For a non-positive ``T_u``, ``duration`` or ``move_duration``; a ``T_u`` too long for
        4 frames per move or so short that the simulation exceeds 20 000 samples; an
        unknown ``g2``; a zero stroke; a negative ``intersample``.
    MRFFTypeError
        For non-integer ``indices`` or ``intersample``.
    """

    T_u: float = 200e-6
    indices: tuple[int, ...] = (2, 2)
    g2: str = "decoupled"
    stroke: tuple[float, float] = (1e-4, 1e-4)
    move_duration: float = 0.02
    duration: float = 0.04
    intersample: int = 16
    stage: TwoDofStage = field(default_factory=TwoDofStage)

    def __post_init__(self) -> None:
        T_u = positive_scalar(self.T_u, "T_u", unit="s")
        move = positive_scalar(self.move_duration, "move_duration", unit="s")
        duration = positive_scalar(self.duration, "duration", unit="s")
        if duration < move:
            raise ParameterError(
                f"duration = {duration:g} s is shorter than the move ({move:g} s); simulate at "
                "least the whole move"
            )
        try:
            indices = tuple(self.indices)
        except TypeError as exc:
            raise MRFFTypeError(
                f"indices must be a sequence of integers, got {self.indices!r}"
            ) from exc
        if not all(isinstance(v, Integral) and not isinstance(v, bool) for v in indices):
            raise MRFFTypeError(f"indices must be integers, got {self.indices!r}")
        indices = tuple(int(v) for v in indices)
        N = max(indices) if indices else 1
        if N * T_u * _MIN_FRAMES_PER_MOVE > move:
            raise ParameterError(
                f"T_u = {T_u:g} s is too long: with N = {N} the {move * 1e3:g} ms move spans "
                f"fewer than {_MIN_FRAMES_PER_MOVE} frames; use T_u <= "
                f"{move / (N * _MIN_FRAMES_PER_MOVE):g} s"
            )
        if duration / T_u > _MAX_SAMPLES:
            raise ParameterError(
                f"T_u = {T_u:g} s gives {duration / T_u:.3g} samples over {duration:g} s, more "
                f"than {_MAX_SAMPLES}; use T_u >= {duration / _MAX_SAMPLES:g} s"
            )
        if self.g2 not in SISO_NOMINAL_KINDS:
            raise ParameterError(f"g2 must be one of {SISO_NOMINAL_KINDS}, got {self.g2!r}")
        stroke = finite_array(self.stroke, "stroke").reshape(-1)
        if stroke.size != 2 or np.any(stroke == 0.0):
            raise ParameterError(
                f"stroke must be two non-zero move lengths (m, rad), got {self.stroke!r}"
            )
        if isinstance(self.intersample, bool) or not isinstance(self.intersample, Integral):
            raise MRFFTypeError(
                f"intersample must be an integer, got {type(self.intersample).__name__}"
            )
        if self.intersample < 1:
            raise ParameterError(f"intersample must be >= 1 point per T_u, got {self.intersample}")
        if not isinstance(self.stage, TwoDofStage):
            raise MRFFTypeError(f"stage must be a TwoDofStage, got {type(self.stage).__name__}")
        object.__setattr__(self, "T_u", T_u)
        object.__setattr__(self, "move_duration", move)
        object.__setattr__(self, "duration", duration)
        object.__setattr__(self, "indices", indices)
        object.__setattr__(self, "stroke", tuple(float(v) for v in stroke))
        object.__setattr__(self, "intersample", int(self.intersample))


# ---- results ------------------------------------------------------------------------------
@dataclass(frozen=True)
class MethodRun:
    """One feedforward signal simulated on the plant.

    Attributes
    ----------
    name : str
        Key (``"proposed"``, ``"conventional_1"``, ...).
    label : str
        Human-readable description.
    signal : FeedforwardSignal
        The input at ``T_u``; its frame instants are where PTC is claimed.
    simulation : SimulationResult
        Exact sampled-data simulation on the simulated plant, with an intersample grid.
    errors : TrackingErrors
        Max ``|y_d - y|`` per output at frame instants, every ``T_u`` and intersample.
    """

    name: str
    label: str
    signal: FeedforwardSignal = field(repr=False)
    simulation: SimulationResult = field(repr=False)
    errors: TrackingErrors

    @property
    def peak_inputs(self) -> dict[str, float]:
        """``max |u_l|`` of each input, in its unit (N, N m)."""
        peaks = np.abs(np.asarray(self.signal.values)).max(axis=0)
        return {name: float(v) for name, v in zip(self.signal.input_names, peaks, strict=True)}

    def as_dict(self) -> dict:
        return {
            "label": self.label,
            "T_f": self.signal.T_f,
            "samples_per_frame": self.signal.samples_per_frame,
            "simulated_span": [self.simulation.times[0], self.simulation.times[-1]],
            "errors": self.errors.as_dict(),
            "peak_inputs": self.peak_inputs,
        }


@dataclass(frozen=True)
class IndexChoiceRun:
    """The proposed method with one admissible index choice.

    Attributes
    ----------
    indices : tuple of int
    condition_number : float
        Of the lifted ``B`` in the design (balanced) realization.
    condition_number_physical : float or None
        Of the lifted ``B`` in physical coordinates; None when not admissible there.
    ill_conditioned : bool
        True when the design warned that digits are lost.
    run : MethodRun
    """

    indices: tuple[int, ...]
    condition_number: float
    condition_number_physical: float | None
    ill_conditioned: bool
    run: MethodRun

    @property
    def key(self) -> str:
        return ",".join(map(str, self.indices))

    def as_dict(self) -> dict:
        return {
            "indices": list(self.indices),
            "condition_number": self.condition_number,
            "condition_number_physical": self.condition_number_physical,
            "ill_conditioned": self.ill_conditioned,
            "T_f": self.run.signal.T_f,
            "errors": self.run.errors.as_dict(),
            "peak_inputs": self.run.peak_inputs,
        }


@dataclass(frozen=True)
class ErrorBreakdown:
    """A counterfactual variant of a conventional method that removes one error source.

    Attributes
    ----------
    method : str
        ``"conventional_1"`` or ``"conventional_2"``.
    name : str
        Key of the variant (``"as_in_paper"``, ``"model_mismatch_only"``, ...).
    description : str
        What was changed.
    feedforward_model : str
        The SISO models the feedforward was designed on (``"G_2"`` or ``"g_ii"``).
    simulated_plant : str
        What it was simulated on.
    errors : TrackingErrors
        Frame errors are at the frame instants of the SISO design used.
    samples_per_frame : int
    """

    method: str
    name: str
    description: str
    feedforward_model: str
    simulated_plant: str
    errors: TrackingErrors
    samples_per_frame: int

    def as_dict(self) -> dict:
        return {
            "method": self.method,
            "variant": self.name,
            "description": self.description,
            "feedforward_model": self.feedforward_model,
            "simulated_plant": self.simulated_plant,
            "samples_per_frame": self.samples_per_frame,
            "errors": self.errors.as_dict(),
        }


@dataclass(frozen=True)
class CaseStudy:
    """Everything :func:`case_study` computed.

    Attributes
    ----------
    options : CaseStudyOptions
    plant : control.StateSpace
        The physical stage G_4 (eqs. 50-52); every method is simulated on it.
    design_plant : control.StateSpace
        Its balanced realization, in which the proposed method is designed.
    nominal : tuple of control.StateSpace
        The G_2 models of the conventional methods.
    reference : Reference
        The two 7th-order moves.
    design : MultirateFeedforward
        The proposed design.
    methods : dict of str to MethodRun
        ``proposed``, ``conventional_1``, ``conventional_2``.
    index_choices : tuple of IndexChoiceRun
        Every admissible index choice, best conditioned first.
    breakdown : tuple of ErrorBreakdown
        Counterfactual variants of the conventional methods.
    g2_sensitivity : dict
        ``{kind: {method: errors}}`` of the conventional methods for each G_2 kind.
    discretization_zeros : dict
        Zeros of the ZOH-discretized plant and of its diagonal elements at ``T_u``, and the
        largest pole modulus of the Tustin precompensator.
    tustin_scaling : dict
        Frame-instant errors of method 2 with the exact ``g_ii`` (Tustin the only error
        source) at ``T_u`` and ``T_u / 2``, and the observed order ``log2`` of their ratio.
    """

    options: CaseStudyOptions
    plant: control.StateSpace = field(repr=False)
    design_plant: control.StateSpace = field(repr=False)
    nominal: tuple = field(repr=False)
    reference: Reference = field(repr=False)
    design: MultirateFeedforward = field(repr=False)
    methods: dict[str, MethodRun]
    index_choices: tuple[IndexChoiceRun, ...]
    breakdown: tuple[ErrorBreakdown, ...]
    g2_sensitivity: dict = field(repr=False)
    discretization_zeros: dict = field(repr=False)
    tustin_scaling: dict = field(repr=False)

    def variant(self, method: str, name: str) -> ErrorBreakdown:
        """The breakdown variant ``name`` of ``method``."""
        for entry in self.breakdown:
            if entry.method == method and entry.name == name:
                return entry
        raise ParameterError(f"no breakdown variant {name!r} of {method!r}")

    def conditions(self) -> dict:
        """The conditions used, JSON-ready (SI units)."""
        options = self.options
        return {
            "T_u": options.T_u,
            "T_f": self.design.T_f,
            "samples_per_frame": self.design.samples_per_frame,
            "indices": list(self.design.indices),
            "G_2": options.g2,
            "g": options.stage.g,
            "design_realization": "balanced",
            "simulated_plant": "physical (TwoDofStage().plant(), states x_g1, dx_g1, "
            "theta_y, dtheta_y)",
            "condition_number": self.design.condition_number,
            "condition_number_physical": _physical_condition(self),
            "stroke": {"x_m": options.stroke[0], "theta_y": options.stroke[1]},
            "move_duration": options.move_duration,
            "reference_order": 7,
            "duration": options.duration,
            "intersample_points_per_T_u": options.intersample,
            "feedback": 0,
        }


def _physical_condition(study: CaseStudy) -> float | None:
    for choice in study.index_choices:
        if choice.indices == study.design.indices:
            return choice.condition_number_physical
    return None


# ---- the computation ----------------------------------------------------------------------
def _run(name, label, plant, signal, reference, intersample) -> MethodRun:
    simulation = simulate(plant, signal, intersample=intersample)
    return MethodRun(name, label, signal, simulation, tracking_errors(simulation, reference))


def _block_diagonal(models: Sequence) -> control.StateSpace:
    """``diag(g_11, ..., g_mm)`` as one plant: the stage with its couplings removed."""
    matrices = [plant_matrices(model) for model in models]
    return control.ss(
        scipy.linalg.block_diag(*(M[0] for M in matrices)),
        scipy.linalg.block_diag(*(M[1] for M in matrices)),
        scipy.linalg.block_diag(*(M[2] for M in matrices)),
        scipy.linalg.block_diag(*(M[3] for M in matrices)),
        inputs=[model.input_labels[0] for model in models],
        outputs=[model.output_labels[0] for model in models],
        name="diagonal_of_plant",
    )


def _discrete_zeros(Phi, Gamma, C, D) -> np.ndarray:
    """Finite zeros of a square discrete system: generalized eigenvalues of the Rosenbrock
    pencil ``[[Phi - z I, Gamma], [C, D]]``, sorted by modulus."""
    n, m = Gamma.shape
    pencil = np.block([[Phi, Gamma], [C, D]])
    weight = scipy.linalg.block_diag(np.eye(n), np.zeros((m, m)))
    values = scipy.linalg.eigvals(pencil, weight)
    finite = values[np.isfinite(values) & (np.abs(values) < 1e8)]
    return finite[np.argsort(np.abs(finite))]


def _zeros_report(plant, T_u: float) -> dict:
    A, B, C, D = plant_matrices(plant)
    Phi, Gamma = zoh_matrices(A, B, T_u)
    result = {"plant": _complex_list(_discrete_zeros(Phi, Gamma, C, D))}
    for i, name in enumerate(plant.output_labels):
        zeros = _discrete_zeros(Phi, Gamma[:, [i]], C[[i]], D[[i]][:, [i]])
        result[f"g_{i + 1}{i + 1} ({name})"] = _complex_list(zeros)
    return result


def _complex_list(values: np.ndarray) -> list[dict[str, float]]:
    return [{"real": float(v.real), "imag": float(v.imag), "abs": float(abs(v))} for v in values]


def _tustin_pole_modulus(plant, T_u: float) -> float:
    from mrff.conventional import decoupling_precompensator

    A_k = plant_matrices(decoupling_precompensator(plant))[0]
    # Tustin maps s to (1 + s T/2) / (1 - s T/2)
    poles = np.linalg.eigvals(A_k)
    return float(np.max(np.abs((1 + poles * T_u / 2) / (1 - poles * T_u / 2))))


def case_study(
    options: CaseStudyOptions | None = None, *, progress: Progress = _quiet
) -> CaseStudy:
    """Run the paper's simulation (Section III-C) with all three methods, and analyse it.

    Parameters
    ----------
    options : CaseStudyOptions, optional
        The paper's conditions by default.
    progress : callable, optional
        Called with a short message before each step.

    Returns
    -------
    CaseStudy

    Raises
    ------
    InadmissibleIndicesError, FrameError
        If ``options.indices`` is not admissible for the stage at ``options.T_u``.

    Notes
    -----
    The proposed method is designed in the balanced realization (as in the paper) and its
    input applied to the physical plant: the input-output map does not depend on the
    realization, so nothing is mapped. Method 1 is :func:`decoupled_feedforward` on G_2;
    method 2 is :func:`precompensated_feedforward` (Tustin). The breakdown simulates
    counterfactual variants that each remove one error source: the SISO feedforward
    designed on the exact ``g_ii`` instead of G_2, the plant without couplings, and the
    precompensator implemented exactly (continuous), by Tustin or by a ZOH.
    """
    options = CaseStudyOptions() if options is None else options
    if not isinstance(options, CaseStudyOptions):
        raise MRFFTypeError(f"options must be CaseStudyOptions, got {type(options).__name__}")
    T_u, duration, q = options.T_u, options.duration, options.intersample
    stage = options.stage
    plant = stage.plant()
    design_plant = balanced_realization(plant).plant
    reference = point_to_point(
        list(options.stroke), options.move_duration, names=plant.output_labels
    )
    names = plant.input_labels

    progress("designing the proposed method (balanced realization) and methods 1 and 2")
    design = MultirateFeedforward(design_plant, T_u=T_u, indices=options.indices)
    trajectory = state_trajectory(design_plant, reference)
    nominal = stage.siso_nominal(options.g2)
    signals = {
        "proposed": design.input(trajectory, duration=duration),
        "conventional_1": decoupled_feedforward(
            nominal, reference, T_u=T_u, duration=duration, input_names=names
        ),
        "conventional_2": precompensated_feedforward(
            plant, nominal, reference, T_u=T_u, duration=duration
        ),
    }
    progress("simulating the three methods on the physical plant (feedback 0)")
    methods = {
        key: _run(key, METHODS[key], plant, signal, reference, q) for key, signal in signals.items()
    }

    progress("designing and simulating every admissible index choice")
    index_choices = _index_choices(plant, design_plant, trajectory, reference, options)

    progress("separating the error sources of the conventional methods")
    breakdown = _breakdown(plant, nominal, reference, methods, options)
    sensitivity = {}
    for kind in SISO_NOMINAL_KINDS:
        models = nominal if kind == options.g2 else stage.siso_nominal(kind)
        one = decoupled_feedforward(
            models, reference, T_u=T_u, duration=duration, input_names=names
        )
        two = precompensated_feedforward(plant, models, reference, T_u=T_u, duration=duration)
        sensitivity[kind] = {
            "conventional_1": tracking_errors(simulate(plant, one, intersample=q), reference),
            "conventional_2": tracking_errors(simulate(plant, two, intersample=q), reference),
        }
    scaling = _tustin_scaling(plant, reference, options)
    zeros = _zeros_report(plant, T_u)
    zeros["tustin_precompensator_max_pole_modulus"] = _tustin_pole_modulus(plant, T_u)
    return CaseStudy(
        options=options,
        plant=plant,
        design_plant=design_plant,
        nominal=tuple(nominal),
        reference=reference,
        design=design,
        methods=methods,
        index_choices=index_choices,
        breakdown=breakdown,
        g2_sensitivity=sensitivity,
        discretization_zeros=zeros,
        tustin_scaling=scaling,
    )


def _tustin_scaling(plant, reference, options) -> dict:
    """Method 2's Tustin-only error at ``T_u`` and ``T_u / 2``: how fast it vanishes."""
    exact = [balanced_realization(element).plant for element in diagonal_elements(plant)]
    errors = []
    for T in (options.T_u, options.T_u / 2):
        signal = precompensated_feedforward(
            plant, exact, reference, T_u=T, duration=options.duration
        )
        errors.append(tracking_errors(simulate(plant, signal), reference).frame)
    names = list(plant.output_labels)
    order = {
        name: float(np.log2(errors[0][j] / errors[1][j])) if errors[1][j] > 0 else None
        for j, name in enumerate(names)
    }
    return {
        "T_u": [options.T_u, options.T_u / 2],
        "frame": {name: [float(e[j]) for e in errors] for j, name in enumerate(names)},
        "order": order,
    }


def _index_choices(plant, design_plant, trajectory, reference, options) -> tuple:
    physical = {
        choice.indices: choice.condition_number
        for choice in admissible_indices(plant, T_u=options.T_u)
    }
    runs = []
    for choice in admissible_indices(design_plant, T_u=options.T_u):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", IllConditionedWarning)
            design = MultirateFeedforward(design_plant, T_u=options.T_u, indices=choice.indices)
        ill = any(issubclass(w.category, IllConditionedWarning) for w in caught)
        signal = design.input(trajectory, duration=options.duration)
        key = "(" + ", ".join(map(str, choice.indices)) + ")"
        run = _run(key, f"indices {key}", plant, signal, reference, options.intersample)
        runs.append(
            IndexChoiceRun(
                choice.indices, choice.condition_number, physical.get(choice.indices), ill, run
            )
        )
    return tuple(runs)


def _breakdown(plant, nominal, reference, methods, options) -> tuple[ErrorBreakdown, ...]:
    T_u, duration, q = options.T_u, options.duration, options.intersample
    names = plant.input_labels
    elements = diagonal_elements(plant)
    # the exact g_ii, designed in their own balanced realizations (physical: cond ~1e10)
    exact = [balanced_realization(element).plant for element in elements]
    diagonal = _block_diagonal(elements)
    ideal = decoupled_plant(plant)
    g2_input = methods["conventional_1"].signal
    exact_input = decoupled_feedforward(
        exact, reference, T_u=T_u, duration=duration, input_names=names
    )

    def entry(method, name, description, model, simulated, sim_plant, signal):
        errors = tracking_errors(simulate(sim_plant, signal, intersample=q), reference)
        return ErrorBreakdown(
            method, name, description, model, simulated, errors, signal.samples_per_frame
        )

    def through(discretization):
        return precompensated_feedforward(
            plant, exact, reference, T_u=T_u, duration=duration, discretization=discretization
        )

    paper_1 = methods["conventional_1"]
    paper_2 = methods["conventional_2"]
    return (
        ErrorBreakdown(
            "conventional_1",
            "as_in_paper",
            "SISO feedforward on G_2, applied to the coupled plant",
            "G_2",
            "plant",
            paper_1.errors,
            paper_1.signal.samples_per_frame,
        ),
        entry(
            "conventional_1",
            "model_mismatch_only",
            "SISO feedforward on G_2, applied to diag(g_11, g_22) (couplings removed)",
            "G_2",
            "diag(g_ii)",
            diagonal,
            g2_input,
        ),
        entry(
            "conventional_1",
            "coupling_only",
            "SISO feedforward on the exact 4th-order g_ii, applied to the coupled plant",
            "g_ii",
            "plant",
            plant,
            exact_input,
        ),
        entry(
            "conventional_1",
            "neither",
            "SISO feedforward on the exact g_ii, applied to diag(g_11, g_22) (check)",
            "g_ii",
            "diag(g_ii)",
            diagonal,
            exact_input,
        ),
        ErrorBreakdown(
            "conventional_2",
            "as_in_paper",
            "SISO feedforward on G_2 through the Tustin-discretized precompensator",
            "G_2",
            "plant",
            paper_2.errors,
            paper_2.signal.samples_per_frame,
        ),
        entry(
            "conventional_2",
            "model_mismatch_only",
            "SISO feedforward on G_2 through the exact continuous precompensator",
            "G_2",
            "P K (continuous K)",
            ideal,
            g2_input,
        ),
        entry(
            "conventional_2",
            "tustin_only",
            "SISO feedforward on the exact g_ii through the Tustin precompensator",
            "g_ii",
            "plant",
            plant,
            through("tustin"),
        ),
        entry(
            "conventional_2",
            "zoh_precompensator_only",
            "SISO feedforward on the exact g_ii through a ZOH-discretized precompensator",
            "g_ii",
            "plant",
            plant,
            through("zoh"),
        ),
        entry(
            "conventional_2",
            "neither",
            "SISO feedforward on the exact g_ii through the exact continuous precompensator "
            "(check)",
            "g_ii",
            "P K (continuous K)",
            ideal,
            exact_input,
        ),
    )


# ---- writing ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Reproduction:
    """What :func:`reproduce` wrote.

    Attributes
    ----------
    directory : Path
        The output folder (absolute).
    study : CaseStudy
    files : tuple of str
        Names of the files in ``directory``.
    results : dict
        The content of ``results.json``.
    """

    directory: Path
    study: CaseStudy = field(repr=False)
    files: tuple[str, ...]
    results: dict = field(repr=False)


def reproduce(
    out: str | os.PathLike | None = None,
    options: CaseStudyOptions | None = None,
    *,
    sections: Iterable[Section] | None = None,
    progress: Progress = _quiet,
    command: str = "mrff reproduce",
) -> Reproduction:
    """Run the case study and write ``results.json``, the figures and ``report.md``.

    Parameters
    ----------
    out : path, optional
        Output folder, :data:`DEFAULT_OUT` in the working directory by default. Missing
        parent folders are created. An existing folder is replaced, but only if it is empty
        or was written by :func:`reproduce` (it holds its ``results.json``).
    options : CaseStudyOptions, optional
        The paper's conditions by default.
    sections : iterable of Section, optional
        The report's sections, :data:`SECTIONS` by default.
    progress : callable, optional
        Called with a message before each step.
    command : str
        The command line shown in the report.

    Returns
    -------
    Reproduction

    Raises
    ------
    ParameterError
        If ``out`` exists and is a file, or a folder that :func:`reproduce` did not write,
        or cannot be written.

    Notes
    -----
    Atomic: everything is written into a temporary sibling folder that is renamed to
    ``out`` at the end; on any failure it is removed and an existing ``out`` is untouched.
    """
    from mrff import __version__

    target = Path(DEFAULT_OUT if out is None else out).expanduser().absolute()
    _check_target(target)
    sections = SECTIONS if sections is None else tuple(sections)
    study = case_study(options, progress=progress)
    with _staging(target) as staging:
        context = SectionContext(study, staging, progress)
        results: dict = {
            "generator": _GENERATOR,
            "mrff_version": __version__,
            "units": {
                "x_m": "m",
                "theta_y": "rad",
                "f_x": "N",
                "tau_y": "N m",
                "T_u": "s",
                "T_f": "s",
            },
        }
        markdown = [_header(study, command, __version__)]
        for section in sections:
            output = section.write(context)
            clash = set(output.results) & set(results)
            if clash:
                raise ValueError(f"section {section.name!r} overwrites results {sorted(clash)}")
            results.update(output.results)
            markdown.append(output.markdown)
        progress("writing results.json and report.md")
        results["files"] = sorted([*context.files, "results.json", "report.md"])
        (staging / "results.json").write_text(
            json.dumps(_jsonable(results), indent=2, allow_nan=False) + "\n", encoding="utf-8"
        )
        (staging / "report.md").write_text("\n".join(markdown), encoding="utf-8")
    return Reproduction(target, study, tuple(results["files"]), results)


def _header(study: CaseStudy, command: str, version: str) -> str:
    return (
        "# Reproduction of the paper's case study\n\n"
        "*State Trajectory Generation of MIMO Multirate Feedforward for Perfect Tracking "
        "Control in High-Precision Stage*, Section III: the 2-DOF fine stage (translation "
        "x_m, pitch θ_y), the proposed MIMO multirate feedforward and the conventional "
        "methods 1 and 2, simulated with feedback 0.\n\n"
        f"Written by mrff {version} with `{command}`. All numbers are in `results.json` (SI "
        "units); every figure is also in SVG.\n"
    )


def _check_target(target: Path) -> None:
    if target.exists() and not target.is_dir():
        raise ParameterError(f"out = {str(target)!r} exists and is not a folder; choose a folder")
    if target.is_dir() and any(target.iterdir()) and not _written_by_reproduce(target):
        raise ParameterError(
            f"out = {str(target)!r} exists and was not written by mrff reproduce (no results.json "
            "of it); choose a new folder or remove this one"
        )


def _written_by_reproduce(folder: Path) -> bool:
    try:
        content = json.loads((folder / "results.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(content, dict) and content.get("generator") == _GENERATOR


@contextlib.contextmanager
def _staging(target: Path) -> Iterator[Path]:
    """A temporary sibling of ``target``, renamed onto it when the block succeeds and
    removed (with any parents this created) when it fails."""
    created = []
    for folder in reversed([target.parent, *target.parent.parents]):
        if not folder.exists():
            created.append(folder)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        staging = _new_sibling(target, "partial")
    except OSError as error:
        _remove_empty(created)
        raise ParameterError(
            f"cannot write into {str(target.parent)!r}: {error.strerror}; choose another --out"
        ) from error
    try:
        yield staging
        _swap(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        _remove_empty(created)
        raise


def _new_sibling(target: Path, kind: str) -> Path:
    """A new hidden folder next to ``target``; ``mkdir`` (unlike ``mkdtemp``) applies the
    umask, so the final folder gets the usual permissions."""
    for _ in range(100):
        folder = target.parent / f".{target.name}.{kind}-{secrets.token_hex(4)}"
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        return folder
    raise FileExistsError(f"cannot create a temporary folder next to {target}")


def _swap(staging: Path, target: Path) -> None:
    """Rename ``staging`` to ``target``; an existing ``target`` is replaced only then."""
    if not target.exists():
        staging.rename(target)
        return
    old = _new_sibling(target, "old")
    target.rename(old / "previous")
    try:
        staging.rename(target)
    except BaseException:
        (old / "previous").rename(target)
        shutil.rmtree(old, ignore_errors=True)
        raise
    shutil.rmtree(old, ignore_errors=True)


def _remove_empty(folders: list[Path]) -> None:
    for folder in reversed(folders):
        with contextlib.suppress(OSError):
            folder.rmdir()


def _jsonable(value):
    """Plain JSON types; non-finite floats become None."""
    if isinstance(value, dict):
        return {str(key): _jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(item) for item in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (Integral, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value
