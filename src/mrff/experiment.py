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
"""

from __future__ import annotations

import ctypes
import dataclasses
import json
import math
import multiprocessing
import os
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from numbers import Integral
from pathlib import Path

import control
import numpy as np

from mrff._validate import finite_scalar, positive_scalar, read_only
from mrff.conventional import decoupled_feedforward, precompensated_feedforward
from mrff.errors import MRFFTypeError, ParameterError
from mrff.feedback import (
    ClosedLoopResult,
    PIDController,
    _prepare_loop,
    _run_loop,
    closed_loop,
    design_pid,
    nominal_output,
)
from mrff.models.two_dof import TwoDofStage
from mrff.multirate import MultirateFeedforward
from mrff.plant import as_plant, balanced_realization, plant_matrices
from mrff.reference import Reference, point_to_point
from mrff.signal import FeedforwardSignal
from mrff.simulate import SimulationResult, simulate, tracking_errors
from mrff.state_trajectory import state_trajectory

__all__ = [
    "DEFAULT_EXPERIMENT_PERTURBATION",
    "METHODS",
    "SWEPT_PARAMETERS",
    "ExperimentResult",
    "Perturbation",
    "SweepResult",
    "monte_carlo",
    "run_experiment",
    "write_experiment",
]

#: The three methods, in the order of the paper's figures.
METHODS = ("proposed", "conventional_1", "conventional_2")

#: Parameters of :class:`~mrff.models.TwoDofStage` the sweep draws errors for (not ``g``).
SWEPT_PARAMETERS = (
    "M_x1",
    "C_x1",
    "K_x1",
    "M_x2",
    "J_thetay",
    "C_thetay",
    "K_thetay",
    "L_m",
    "L_g2",
    "L_fx",
)

_PERCENTILES = (5, 25, 50, 75, 95)


# ---- the true plant ------------------------------------------------------------------------
@dataclass(frozen=True)
class Perturbation:
    """How the true plant differs from the design model.

    Parameters
    ----------
    parameter_scale : mapping of str to float
        Factor per model parameter: the true model is
        ``dataclasses.replace(model, name=factor * value, ...)``. Factors must be positive
        (a length keeps its sign). Stored as sorted ``(name, factor)`` pairs.
    resonance_hz : float or None
        An unmodelled flexible mode in series with every output,
        ``w_r^2 / (s^2 + 2 zeta w_r s + w_r^2)`` with ``w_r = 2 pi resonance_hz``: unit
        static gain, a peak of ``1 / (2 zeta)`` at ``w_r``, 2 extra states per output (the
        sensor sees the structure through a compliant mount).
    resonance_damping : float
        ``zeta > 0`` of that mode.
    sensor_noise : float or sequence of float
        Standard deviation of white measurement noise per output (m, rad).
    seed : int
        Seed of the noise.

    Raises
    ------
    ParameterError
        For a non-positive factor, frequency or damping, or negative noise.
    """

    parameter_scale: tuple[tuple[str, float], ...] = ()
    resonance_hz: float | None = None
    resonance_damping: float = 0.02
    sensor_noise: tuple[float, ...] = (0.0,)
    seed: int = 0

    def __post_init__(self) -> None:
        scale = self.parameter_scale
        try:
            items = tuple(scale.items() if isinstance(scale, Mapping) else scale)
        except TypeError as exc:
            raise MRFFTypeError(
                f"parameter_scale must map parameter names to factors, got {type(scale).__name__}"
            ) from exc
        pairs = []
        for entry in items:
            try:
                name, factor = entry
            except (TypeError, ValueError) as exc:
                raise MRFFTypeError(
                    "parameter_scale must map parameter names to factors, got "
                    f"{type(scale).__name__}"
                ) from exc
            factor = finite_scalar(factor, f"parameter_scale[{name!r}]")
            if factor <= 0.0:
                raise ParameterError(
                    f"parameter_scale[{name!r}] must be a positive factor, got {factor}"
                )
            pairs.append((str(name), factor))
        object.__setattr__(self, "parameter_scale", tuple(sorted(pairs)))
        if self.resonance_hz is not None:
            object.__setattr__(
                self, "resonance_hz", positive_scalar(self.resonance_hz, "resonance_hz", unit="Hz")
            )
        object.__setattr__(
            self, "resonance_damping", positive_scalar(self.resonance_damping, "resonance_damping")
        )
        noise = np.atleast_1d(np.asarray(self.sensor_noise, dtype=float))
        if noise.ndim != 1 or not np.all(np.isfinite(noise)) or np.any(noise < 0.0):
            raise ParameterError(
                f"sensor_noise must be finite standard deviations >= 0, got {self.sensor_noise}"
            )
        object.__setattr__(self, "sensor_noise", tuple(float(value) for value in noise))
        if isinstance(self.seed, bool) or not isinstance(self.seed, Integral):
            raise MRFFTypeError(f"seed must be an integer, got {type(self.seed).__name__}")

    @property
    def is_zero(self) -> bool:
        """True when the true plant is the design model and there is no noise."""
        return (
            all(factor == 1.0 for _, factor in self.parameter_scale)
            and self.resonance_hz is None
            and not any(self.sensor_noise)
        )

    def true_model(self, model):
        """The model dataclass with its parameters scaled.

        Raises
        ------
        ParameterError
            If a name is not a parameter of ``model`` (the message lists them).
        """
        if not dataclasses.is_dataclass(model):
            raise MRFFTypeError(
                f"model must be a model dataclass such as TwoDofStage, got {type(model).__name__}"
            )
        names = {item.name for item in dataclasses.fields(model)}
        unknown = [name for name, _ in self.parameter_scale if name not in names]
        if unknown:
            raise ParameterError(
                f"parameter_scale has {unknown}, which are not parameters of "
                f"{type(model).__name__}; use some of {sorted(names)}"
            )
        changes = {name: factor * getattr(model, name) for name, factor in self.parameter_scale}
        return dataclasses.replace(model, **changes)

    def true_plant(self, model) -> control.StateSpace:
        """The true plant: ``true_model(model).plant()``, then the flexible mode if any."""
        plant = as_plant(self.true_model(model).plant())
        if self.resonance_hz is None:
            return plant
        return add_output_resonance(plant, self.resonance_hz, self.resonance_damping)

    def noise_for(self, outputs: int) -> np.ndarray:
        """Noise standard deviation per output, shape ``(outputs,)``."""
        noise = np.asarray(self.sensor_noise, dtype=float)
        if noise.size == 1:
            return np.full(outputs, noise[0])
        if noise.size != outputs:
            raise ParameterError(
                f"sensor_noise has {noise.size} entries for a plant with {outputs} outputs"
            )
        return noise

    def as_dict(self) -> dict:
        """JSON-serializable description (what the report states)."""
        return {
            "parameter_scale": dict(self.parameter_scale),
            "resonance_hz": self.resonance_hz,
            "resonance_damping": self.resonance_damping if self.resonance_hz else None,
            "sensor_noise_std": list(self.sensor_noise),
            "seed": int(self.seed),
        }

    def describe(self) -> str:
        """One line for the report."""
        parts = []
        if self.parameter_scale:
            parts.append(
                "parameters "
                + ", ".join(f"{name} x{factor:g}" for name, factor in self.parameter_scale)
            )
        if self.resonance_hz is not None:
            parts.append(
                f"flexible mode {self.resonance_hz:g} Hz (zeta {self.resonance_damping:g}) on "
                "every output"
            )
        if any(self.sensor_noise):
            parts.append(
                "sensor noise std "
                + ", ".join(f"{value:.3g}" for value in self.sensor_noise)
                + f" (seed {self.seed})"
            )
        return "; ".join(parts) if parts else "none (the true plant is the design model)"


def add_output_resonance(plant, frequency_hz: float, damping: float) -> control.StateSpace:
    """``diag(w^2 / (s^2 + 2 zeta w s + w^2)) P(s)`` in state space, unit static gain.

    States: the plant's, then ``(q_i, dq_i)`` of each output's mode.
    """
    model = as_plant(plant)
    A, B, C, D = plant_matrices(model)
    if np.any(D != 0.0):
        raise ParameterError("add_output_resonance needs a plant without direct feedthrough")
    n, m = B.shape
    p = C.shape[0]
    omega = 2.0 * math.pi * positive_scalar(frequency_hz, "frequency_hz", unit="Hz")
    zeta = positive_scalar(damping, "damping")
    size = n + 2 * p
    A_t = np.zeros((size, size))
    A_t[:n, :n] = A
    B_t = np.zeros((size, m))
    B_t[:n] = B
    C_t = np.zeros((p, size))
    for i in range(p):
        q, dq = n + 2 * i, n + 2 * i + 1
        A_t[q, dq] = 1.0
        A_t[dq, q] = -(omega**2)
        A_t[dq, dq] = -2.0 * zeta * omega
        A_t[dq, :n] = omega**2 * C[i]
        C_t[i, q] = 1.0
    states = list(model.state_labels) + [
        f"{kind}_{name}" for name in model.output_labels for kind in ("flex", "dflex")
    ]
    return control.ss(
        A_t,
        B_t,
        C_t,
        0.0,
        inputs=model.input_labels,
        outputs=model.output_labels,
        states=states,
        name=f"{model.name}_flexible",
    )


#: The perturbation of the Fig. 7 analog: a few percent of parameter error, a lightly damped
#: flexible mode at 600 Hz and nanometre-level sensor noise.
DEFAULT_EXPERIMENT_PERTURBATION = Perturbation(
    parameter_scale={
        "M_x2": 1.05,
        "J_thetay": 1.10,
        "K_x1": 0.85,
        "K_thetay": 0.90,
        "C_x1": 1.20,
        "C_thetay": 1.20,
        "L_g2": 1.10,
        "L_fx": 1.20,
    },
    resonance_hz=600.0,
    resonance_damping=0.03,
    sensor_noise=(1e-9, 1e-8),
    seed=0,
)


# ---- the three designs ------------------------------------------------------------------
@dataclass(frozen=True)
class _Designs:
    """Feedforward and feedback reference of each method, and the PID (plant independent)."""

    reference: Reference
    signals: dict[str, FeedforwardSignal]
    references: dict[str, np.ndarray]
    controller: PIDController
    conditions: dict


def _designs(
    stage: TwoDofStage,
    *,
    T_u: float,
    indices,
    stroke,
    move_time: float,
    duration: float,
    pole_hz: float,
    filter_ratio: float,
    nominal_kind: str,
    feedback_reference: str,
) -> _Designs:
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
    controller = design_pid(axis_models, T_u=T_u, pole_hz=pole_hz, filter_ratio=filter_ratio)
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
    }
    return _Designs(reference, signals, references, controller, conditions)


# ---- one experiment ---------------------------------------------------------------------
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
    """

    perturbation: Perturbation
    controller: PIDController = field(repr=False)
    conditions: dict = field(repr=False)
    reference: Reference = field(repr=False)
    closed_loop: dict[str, ClosedLoopResult] = field(repr=False)
    feedforward_only: dict[str, SimulationResult] = field(repr=False)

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
            "conditions": dict(self.conditions),
            "units": {"x_m": "m", "theta_y": "rad", "f_x": "N", "tau_y": "N m"},
            "methods": methods,
        }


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
    """
    perturbation = DEFAULT_EXPERIMENT_PERTURBATION if perturbation is None else perturbation
    if not isinstance(perturbation, Perturbation):
        raise MRFFTypeError(
            f"perturbation must be a Perturbation, got {type(perturbation).__name__}"
        )
    stage = TwoDofStage() if stage is None else stage
    T_u, move_time, duration = _check_options(
        T_u=T_u,
        move_time=move_time,
        duration=duration,
        intersample=intersample,
    )
    designs = _designs(
        stage,
        T_u=T_u,
        indices=indices,
        stroke=stroke,
        move_time=move_time,
        duration=duration,
        pole_hz=pole_hz,
        filter_ratio=filter_ratio,
        nominal_kind=nominal_kind,
        feedback_reference=feedback_reference,
    )
    true_plant = perturbation.true_plant(stage)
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
    conditions = dict(designs.conditions, computation_delay=int(computation_delay))
    return ExperimentResult(
        perturbation=perturbation,
        controller=designs.controller,
        conditions=conditions,
        reference=designs.reference,
        closed_loop=loops,
        feedforward_only=alone,
    )


# ---- the Monte-Carlo sweep ----------------------------------------------------------------
@dataclass(frozen=True)
class SweepResult:
    """Peak errors over random parameter errors.

    Attributes
    ----------
    seed : int
    spread : float
        Each factor is uniform on ``[1 - spread, 1 + spread]``.
    parameters : tuple of str
        The scaled parameters.
    scales : ndarray of shape (S, P)
        The drawn factors, sample by sample.
    frame, sample : ndarray of shape (S, methods, p)
        Peak ``|y_d - y|`` at frame instants and at every ``T_u``, with feedback, per
        sample, method (:data:`METHODS`) and output.
    output_names : tuple of str
    base : Perturbation
        The flexible mode and noise added to every sample (its factors multiply the drawn
        ones).
    """

    seed: int
    spread: float
    parameters: tuple[str, ...]
    scales: np.ndarray = field(repr=False)
    frame: np.ndarray = field(repr=False)
    sample: np.ndarray = field(repr=False)
    output_names: tuple[str, ...]
    base: Perturbation
    conditions: dict = field(repr=False)

    @property
    def samples(self) -> int:
        return self.scales.shape[0]

    def percentiles(self, kind: str = "sample") -> dict:
        """``{method: {output: {"p5", "p25", "p50", "p75", "p95", "max", "mean"}}}``."""
        if kind not in ("sample", "frame"):
            raise ParameterError(f"kind must be 'sample' or 'frame', got {kind!r}")
        peaks = self.sample if kind == "sample" else self.frame
        result = {}
        for index, method in enumerate(METHODS):
            result[method] = {}
            for j, name in enumerate(self.output_names):
                values = peaks[:, index, j]
                entry = {f"p{q}": float(np.percentile(values, q)) for q in _PERCENTILES}
                entry["max"] = float(values.max())
                entry["mean"] = float(values.mean())
                result[method][name] = entry
        return result

    def summary(self) -> dict:
        """JSON-serializable: the set-up and the percentiles of the peak errors."""
        return {
            "samples": self.samples,
            "seed": self.seed,
            "spread": self.spread,
            "distribution": "each factor uniform on [1 - spread, 1 + spread], independent",
            "parameters": list(self.parameters),
            "base": self.base.as_dict(),
            "conditions": dict(self.conditions),
            "peak_error_sample": self.percentiles("sample"),
            "peak_error_frame": self.percentiles("frame"),
        }


class _Progress:
    """A plain-text progress bar on stderr: ``label  37/200 [#####.....]  18%``."""

    def __init__(self, total: int, label: str, enabled: bool, stream=None):
        self.total, self.label, self.enabled = total, label, enabled
        self.stream = sys.stderr if stream is None else stream
        self.done = 0
        self._last = -1.0

    def update(self, count: int) -> None:
        self.done += count
        if not self.enabled:
            return
        now = time.monotonic()
        if self.done < self.total and now - self._last < 0.1:
            return
        self._last = now
        width = 30
        filled = int(width * self.done / self.total)
        bar = "#" * filled + "." * (width - filled)
        percent = 100 * self.done // self.total
        self.stream.write(f"\r{self.label} {self.done:>5}/{self.total} [{bar}] {percent:3d}%")
        if self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


_BLAS_THREAD_SETTERS = (
    "openblas_set_num_threads",
    "openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads",
    "scipy_openblas_set_num_threads64_",
)


def _single_blas_thread() -> None:
    """Worker initializer: one BLAS thread per worker process, best effort.

    The matrices here are tiny. Several multi-threaded BLAS pools on a few cores spend their
    time waiting for each other: on a loaded 2-core machine a 4-state ZOH took 20 ms instead
    of 35 us. Only OpenBLAS (what numpy and scipy wheels ship) is handled, and nothing
    happens if it is not found. The thread count changes no result, only the speed.
    """
    try:
        with open("/proc/self/maps", encoding="utf-8") as maps:
            paths = {
                line.split()[-1]
                for line in maps
                if "openblas" in line.lower() and ".so" in line.rsplit("/", 1)[-1]
            }
    except OSError:
        return
    for path in sorted(paths):
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for symbol in _BLAS_THREAD_SETTERS:
            setter = getattr(library, symbol, None)
            if setter is not None:
                setter(1)
                break


def _sweep_chunk(payload) -> tuple[int, np.ndarray, np.ndarray]:
    """Worker: peak errors of samples ``start .. start + len(scales)`` (module level, so it
    pickles for the process pool)."""
    start, stage, base, parameters, scales, seeds, designs, delay = payload
    methods, p = len(METHODS), designs.reference.n_outputs
    frame = np.empty((len(scales), methods, p))
    sample = np.empty((len(scales), methods, p))
    base_scale = dict(base.parameter_scale)
    for row, (factors, noise_seed) in enumerate(zip(scales, seeds, strict=True)):
        scale = {
            name: base_scale.get(name, 1.0) * float(factor)
            for name, factor in zip(parameters, factors, strict=True)
        }
        perturbation = dataclasses.replace(base, parameter_scale=scale, seed=int(noise_seed))
        loop = _prepare_loop(perturbation.true_plant(stage), designs.controller, delay)
        noise = perturbation.noise_for(p)
        for index, method in enumerate(METHODS):
            result = _run_loop(
                loop,
                designs.signals[method],
                designs.reference,
                feedback_reference=designs.references[method],
                sensor_noise=noise,
                seed=perturbation.seed,
            )
            frame[row, index] = result.tracking.frame
            sample[row, index] = result.tracking.sample
    return start, frame, sample


def monte_carlo(
    samples: int = 200,
    *,
    seed: int = 0,
    spread: float = 0.1,
    parameters: Sequence[str] = SWEPT_PARAMETERS,
    base: Perturbation | None = None,
    jobs: int = 1,
    progress: bool = False,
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
) -> SweepResult:
    """Peak tracking errors of the three methods with feedback over random parameter errors.

    Parameters
    ----------
    samples : int
        Number of random plants ``S >= 1``.
    seed : int
        All draws (factors, and the noise seed of each sample) come from
        ``numpy.random.SeedSequence(seed)`` in the parent process, so the same seed gives
        identical numbers whatever ``jobs`` is.
    spread : float
        ``0 < spread < 1``: each factor is uniform on ``[1 - spread, 1 + spread]``.
    parameters : sequence of str
        Parameters of the stage to scale (:data:`SWEPT_PARAMETERS`).
    base : Perturbation, optional
        Flexible mode and noise for every sample, and factors multiplying the drawn ones;
        none by default (parameter errors only).
    jobs : int
        Number of worker processes (``concurrent.futures.ProcessPoolExecutor``); 1 runs in
        this process.
    progress : bool
        Show a progress bar on stderr.
    stage, T_u, indices, stroke, move_time, duration, pole_hz, filter_ratio, nominal_kind,
    feedback_reference, computation_delay
        As in :func:`run_experiment`.

    Returns
    -------
    SweepResult

    Raises
    ------
    ParameterError
        For ``samples < 1``, ``jobs < 1``, a spread outside ``(0, 1)`` or an unknown
        parameter name.
    """
    for name, value in (("samples", samples), ("jobs", jobs), ("seed", seed)):
        if isinstance(value, bool) or not isinstance(value, Integral):
            raise MRFFTypeError(f"{name} must be an integer, got {type(value).__name__}")
    if samples < 1:
        raise ParameterError(f"samples must be >= 1, got {samples}")
    if jobs < 1:
        raise ParameterError(f"jobs must be >= 1 worker processes, got {jobs}")
    spread = finite_scalar(spread, "spread")
    if not 0.0 < spread < 1.0:
        raise ParameterError(f"spread must be in (0, 1) (a relative error), got {spread}")
    stage = TwoDofStage() if stage is None else stage
    base = Perturbation() if base is None else base
    if not isinstance(base, Perturbation):
        raise MRFFTypeError(f"base must be a Perturbation, got {type(base).__name__}")
    parameters = tuple(str(name) for name in parameters)
    Perturbation(parameter_scale={name: 1.0 for name in parameters}).true_model(stage)
    T_u, move_time, duration = _check_options(
        T_u=T_u,
        move_time=move_time,
        duration=duration,
        intersample=0,
    )
    designs = _designs(
        stage,
        T_u=T_u,
        indices=indices,
        stroke=stroke,
        move_time=move_time,
        duration=duration,
        pole_hz=pole_hz,
        filter_ratio=filter_ratio,
        nominal_kind=nominal_kind,
        feedback_reference=feedback_reference,
    )
    sequence = np.random.SeedSequence(seed)
    factor_sequence, noise_sequence = sequence.spawn(2)
    scales = np.random.default_rng(factor_sequence).uniform(
        1.0 - spread, 1.0 + spread, size=(samples, len(parameters))
    )
    noise_seeds = noise_sequence.generate_state(samples, dtype=np.uint32).astype(np.int64)

    chunk = max(1, min(25, math.ceil(samples / (4 * jobs))))
    payloads = [
        (
            start,
            stage,
            base,
            parameters,
            scales[start : start + chunk],
            noise_seeds[start : start + chunk],
            designs,
            computation_delay,
        )
        for start in range(0, samples, chunk)
    ]
    p = designs.reference.n_outputs
    frame = np.empty((samples, len(METHODS), p))
    sample = np.empty((samples, len(METHODS), p))
    bar = _Progress(samples, "monte-carlo", progress)
    if jobs == 1:
        for payload in payloads:
            start, f, s = _sweep_chunk(payload)
            frame[start : start + len(f)], sample[start : start + len(s)] = f, s
            bar.update(len(f))
    else:
        # fork where available: spawned workers would re-import the caller's main module,
        # which breaks scripts without an ``if __name__ == "__main__"`` guard
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else None)
        pool = ProcessPoolExecutor(
            max_workers=jobs, mp_context=context, initializer=_single_blas_thread
        )
        try:
            futures = [pool.submit(_sweep_chunk, payload) for payload in payloads]
            for future in as_completed(futures):
                start, f, s = future.result()
                frame[start : start + len(f)], sample[start : start + len(s)] = f, s
                bar.update(len(f))
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    conditions = dict(designs.conditions, computation_delay=int(computation_delay))
    return SweepResult(
        seed=int(seed),
        spread=spread,
        parameters=parameters,
        scales=read_only(scales),
        frame=read_only(frame),
        sample=read_only(sample),
        output_names=tuple(designs.reference.names),
        base=base,
        conditions=conditions,
    )


# ---- files and the report section ----------------------------------------------------------
def _write_atomic(path: Path, text: str) -> None:
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _markdown(summary: dict, sweep: dict, figures: dict[str, str]) -> str:
    units = summary["units"]
    outputs = list(next(iter(summary["methods"].values()))["closed_loop"])
    controller = summary["controller"]
    lines = [
        "## Feedback and model error (the analog of Fig. 7)",
        "",
        "The paper's experiment closes a 20 Hz PID loop on every axis. Here the true plant is "
        "the model with these errors: "
        f"{summary['perturbation_text']}.",
        "",
        f"**PID.** Per axis, on G_2 = 1/(M s^2 + D s + K): three closed-loop poles at "
        f"-2 pi {controller['pole_hz']:g} Hz. A derivative filter "
        f"tau = 1/({controller['filter_ratio']:g} w_c) "
        "puts the fourth pole at -(1/tau + D/M - 3 w_c). Tustin at T_u, no computation delay.",
        "",
        "**Feedback reference.** Each method's nominal output: its design model driven by its "
        "own feedforward. It equals y_d at frame instants and is the intended motion between "
        "them, so the feedback acts only on model error and noise.",
        "",
        "Peak |y_d - y| at every T_u (frame instants in parentheses), with feedback and with "
        "the feedforward alone on the same perturbed plant:",
        "",
        "| method | "
        + " | ".join(f"{name} with PID [{units.get(name, '')}]" for name in outputs)
        + " | "
        + " | ".join(f"{name} feedforward only" for name in outputs)
        + " |",
        "|---" * (1 + 2 * len(outputs)) + "|",
    ]
    for method, entry in summary["methods"].items():
        peaks = entry["closed_loop"]
        closed = [f"{peaks[name]['sample']:.3g} ({peaks[name]['frame']:.3g})" for name in outputs]
        alone = [f"{entry['feedforward_only'][name]['sample']:.3g}" for name in outputs]
        lines.append(f"| {method} | " + " | ".join(closed + alone) + " |")
    lines += [
        "",
        f"![closed-loop errors]({figures['errors']})",
        "",
        f"![inputs]({figures['inputs']})",
        "",
        f"**Monte-Carlo sweep.** {sweep['samples']} plants. Each of "
        f"{', '.join(sweep['parameters'])} is scaled by an independent factor, uniform on "
        f"[{1 - sweep['spread']:g}, {1 + sweep['spread']:g}] (seed {sweep['seed']}). "
        "Median (95th percentile) of the peak error at every T_u, with feedback:",
        "",
        "| method | " + " | ".join(f"{name} [{units.get(name, '')}]" for name in outputs) + " |",
        "|---" * (1 + len(outputs)) + "|",
    ]
    for method, entry in sweep["peak_error_sample"].items():
        cells = [f"{entry[name]['p50']:.3g} ({entry[name]['p95']:.3g})" for name in outputs]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    lines += ["", f"![sweep]({figures['sweep']})", ""]
    return "\n".join(lines)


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
    """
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
    _write_atomic(folder / "experiment.json", json.dumps(document, indent=2) + "\n")
    markdown = _markdown(summary, sweep_summary, {k: f"{v}.png" for k, v in names.items()})
    return {
        "json": "experiment.json",
        "figures": written,
        "markdown": markdown,
        "summary": document,
    }
