"""PID feedback per axis and the exact closed-loop sampled-data simulation.

The paper's experiment (Fig. 7) runs every method with "PID controllers tuned to have 20 Hz
closed loop pole" on each axis. This module gives that controller a stated design rule
(:func:`design_pid`) and simulates feedforward plus feedback on a continuous plant, exact
between samples (:func:`closed_loop`).

Design rule (pole placement on G_2)
-----------------------------------
For the axis model ``G_2(s) = 1 / (M s^2 + D s + K)`` and the PID with a first-order
derivative filter ``C(s) = K_p + K_i / s + K_d s / (tau s + 1)``, the closed-loop
characteristic polynomial ``(M s^2 + D s + K) s (tau s + 1) + K_p s (tau s + 1) +
K_i (tau s + 1) + K_d s^2`` is of degree four. Its ``s^4`` and ``s^3`` coefficients,
``M tau`` and ``M + D tau``, do not depend on the gains, so the rule is::

    M tau s^4 + (M + D tau) s^3 + ... = M tau (s + w_c)^3 (s + p),
    tau = 1 / (r w_c),     p = 1 / tau + D / M - 3 w_c,

three closed-loop poles exactly at ``-w_c = -2 pi f_c`` (``f_c`` = 20 Hz in the paper) and
the fourth, fast one at ``-p`` (about ``(r - 3) w_c``). The remaining three coefficients are
linear in the gains and give, with ``(s + w_c)^3 (s + p) = s^4 + c_3 s^3 + c_2 s^2 + c_1 s
+ c_0``::

    K_i = M tau c_0,   K_p = M tau c_1 - K - K_i tau,   K_d = M tau c_2 - D - K tau - K_p tau.

Without the filter (``tau -> 0``) this is the textbook ``M s^3 + (D + K_d) s^2 + (K + K_p) s +
K_i = M (s + w_c)^3``. The continuous controller, in state space (an integrator and a
low-pass state per axis), is discretized by Tustin (bilinear) at ``T_u``.

Sampled-data loop
-----------------
At every ``T_u`` (``T_y = T_u``) the controller reads the measured output ``y[k] + v[k]``
(``v`` seeded sensor noise) and the feedback reference ``r[k]``, and the plant receives the
held ``u[k] = u_ff[k] + u_fb[k]``. The plant's ZOH matrices and the controller are merged into
one discrete closed-loop system that is propagated once (:func:`mrff._recursion.propagate`),
so the result is exact between samples and there is no Python loop over samples.

Computation delay: by default none. ``u_fb[k]`` uses ``y[k]`` (the paper's Fig. 2 has no
delay block, and the pole-placement rule assumes none). ``computation_delay=1`` applies
``u_fb[k]`` one sample later, as a controller that computes during the period would.

Feedback reference: the nominal output
--------------------------------------
By default the feedback compares the measurement with the *nominal output*: the output that
the method's own design model produces when driven by its feedforward. For the proposed
method it is G_4 under ``u_ff``. At frame instants this equals ``y_d`` (perfect tracking on
the model), and between frames it is the motion the design intends. The feedback therefore
acts on model error, disturbances and noise only. On a perfect model it adds nothing, so
perfect tracking survives closing the loop, and it never fights the intended intersample
motion. This is the two-degree-of-freedom structure of perfect tracking control (Fujimoto et
al., 2001). The alternative, ``"desired"``, is the sampled ``y_d(k T_y)``. It makes the
feedback also correct a method's own modelling shortcuts, the way the paper's conventional
method 1 relies on feedback to suppress the coupling.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Integral

import control
import numpy as np
import scipy.signal

from mrff._recursion import propagate
from mrff._validate import finite_array, positive_scalar, read_only
from mrff.errors import (
    DimensionError,
    FrameError,
    MRFFTypeError,
    ParameterError,
    UnsupportedPlantError,
)
from mrff.plant import as_plant, plant_matrices, zoh_matrices
from mrff.reference import Reference
from mrff.signal import FeedforwardSignal
from mrff.simulate import SimulationResult, TrackingErrors, simulate, tracking_errors

__all__ = [
    "FEEDBACK_REFERENCES",
    "ClosedLoopResult",
    "PIDController",
    "closed_loop",
    "closed_loop_matrices",
    "design_pid",
    "nominal_output",
    "pid_gains",
    "second_order_coefficients",
]

#: The feedback references :func:`closed_loop` accepts by name.
FEEDBACK_REFERENCES = ("nominal", "desired")


# ---- design ------------------------------------------------------------------------------
def second_order_coefficients(model, *, rtol: float = 1e-9) -> tuple[float, float, float]:
    """``(M, D, K)`` with ``model(s) = 1 / (M s^2 + D s + K)`` for a 2-state SISO model.

    Read from the realization without polynomials of ``s``: the characteristic polynomial
    is ``s^2 - trace(A) s + det(A)`` and, for relative degree two (``C B = 0``), the
    numerator is the Markov parameter ``C A B``.

    Parameters
    ----------
    model : plant
        SISO, two states, no feedthrough, relative degree two (``TwoDofStage.siso_nominal()``).
    rtol : float
        ``|C B|`` counts as zero below ``rtol |C| |A| |B|``.

    Raises
    ------
    UnsupportedPlantError
        If the model is not SISO of order two with relative degree two.
    """
    plant = as_plant(model)
    A, B, C, D = plant_matrices(plant)
    if A.shape != (2, 2) or B.shape[1] != 1 or C.shape[0] != 1:
        raise UnsupportedPlantError(
            f"the PID rule needs a SISO second-order model G_2, got {C.shape[0]} outputs, "
            f"{B.shape[1]} inputs and {A.shape[0]} states"
        )
    markov_1 = float((C @ B)[0, 0])
    markov_2 = float((C @ A @ B)[0, 0])
    scale = np.linalg.norm(C) * np.linalg.norm(B)
    if abs(D[0, 0]) > 0.0 or abs(markov_1) > rtol * scale * max(np.linalg.norm(A), 1.0):
        raise UnsupportedPlantError(
            "the PID rule needs G_2 = 1 / (M s^2 + D s + K): relative degree two, but this "
            f"model has C B = {markov_1:.3g}, D = {D[0, 0]:.3g}"
        )
    if markov_2 == 0.0:
        raise UnsupportedPlantError("the model's input does not reach its output (C A B = 0)")
    mass = 1.0 / markov_2
    return mass, -float(np.trace(A)) * mass, float(np.linalg.det(A)) * mass


@dataclass(frozen=True)
class PIDGains:
    """Gains of one axis: ``C(s) = K_p + K_i / s + K_d s / (tau s + 1)``, SI units."""

    proportional: float
    integral: float
    derivative: float
    filter_time_constant: float
    fourth_pole: float


def pid_gains(
    mass: float,
    damping: float,
    stiffness: float,
    *,
    pole_hz: float,
    filter_ratio: float = 10.0,
) -> PIDGains:
    """PID gains placing three closed-loop poles of ``1 / (M s^2 + D s + K)`` at ``-2 pi f_c``.

    Parameters
    ----------
    mass, damping, stiffness : float
        ``M > 0``, ``D``, ``K`` of the axis model (kg, N s/m, N/m, or their rotary analogs).
    pole_hz : float
        ``f_c`` in Hz: the triple closed-loop pole is at ``s = -2 pi f_c``.
    filter_ratio : float
        ``r > 3``: the derivative filter's corner is ``r w_c`` (``tau = 1 / (r w_c)``).

    Returns
    -------
    PIDGains
        ``K_p``, ``K_i``, ``K_d``, ``tau`` and the fourth closed-loop pole ``p`` (rad/s, the
        pole is at ``-p``). See the module notes for the rule.

    Raises
    ------
    ParameterError
        If ``M <= 0``, ``f_c <= 0`` or the filter is too slow for a stable fourth pole.
    """
    mass = positive_scalar(mass, "mass")
    pole_hz = positive_scalar(pole_hz, "pole_hz", unit="Hz")
    filter_ratio = positive_scalar(filter_ratio, "filter_ratio")
    omega = 2.0 * math.pi * pole_hz
    tau = 1.0 / (filter_ratio * omega)
    fourth = 1.0 / tau + damping / mass - 3.0 * omega
    if fourth <= 0.0:
        raise ParameterError(
            f"filter_ratio = {filter_ratio:g} puts the fourth closed-loop pole at "
            f"{-fourth:.3g} rad/s (unstable); use filter_ratio > 3 + D / (M w_c)"
        )
    # (s + w)^3 (s + p) = s^4 + c3 s^3 + c2 s^2 + c1 s + c0
    c2 = 3.0 * omega**2 + 3.0 * omega * fourth
    c1 = omega**3 + 3.0 * omega**2 * fourth
    c0 = omega**3 * fourth
    integral = mass * tau * c0
    proportional = mass * tau * c1 - stiffness - integral * tau
    derivative = mass * tau * c2 - damping - stiffness * tau - proportional * tau
    return PIDGains(float(proportional), float(integral), float(derivative), tau, float(fourth))


@dataclass(frozen=True)
class PIDController:
    """Decentralized discrete PID: axis ``i`` drives input ``i`` from the error of output ``i``.

    Attributes
    ----------
    T_u : float
        Controller period in s (``T_y = T_u``).
    pole_hz : float
        Requested closed-loop pole ``f_c`` in Hz, on every axis.
    filter_ratio : float
        Derivative filter corner over ``w_c``.
    gains : tuple of PIDGains
        One per axis.
    axis_models : ndarray of shape (m, 3)
        ``(M, D, K)`` of each axis' ``G_2``.
    continuous_matrices : tuple of ndarray
        ``(A, B, C, D)`` of ``C(s)`` (see :attr:`continuous`).
    A, B, C, D : ndarray
        Tustin discretization at ``T_u``: ``xi[k+1] = A xi[k] + B e[k]``,
        ``u_fb[k] = C xi[k] + D e[k]``; shapes ``(2m, 2m)``, ``(2m, m)``, ``(m, 2m)``,
        ``(m, m)``.
    input_names, output_names : tuple of str
        Plant inputs driven and outputs measured, axis by axis.
    """

    T_u: float
    pole_hz: float
    filter_ratio: float
    gains: tuple[PIDGains, ...]
    axis_models: np.ndarray = field(repr=False)
    continuous_matrices: tuple[np.ndarray, ...] = field(repr=False)
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    C: np.ndarray = field(repr=False)
    D: np.ndarray = field(repr=False)
    input_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()

    @property
    def n_axes(self) -> int:
        return len(self.gains)

    @property
    def continuous(self) -> control.StateSpace:
        """``C(s)`` block-diagonal: ``2 m`` states (integral and derivative low-pass of each
        axis), inputs the errors ``e_<output>``, outputs the plant inputs."""
        return control.ss(
            *self.continuous_matrices,
            inputs=[f"e_{name}" for name in self.output_names],
            outputs=list(self.input_names),
            states=[f"{kind}_{name}" for name in self.output_names for kind in ("int", "lp")],
            name="pid",
        )

    def as_dict(self) -> dict:
        """JSON-serializable description: the rule, ``f_c``, and the gains of each axis."""
        return {
            "rule": "three closed-loop poles at -2 pi f_c on G_2 = 1/(M s^2 + D s + K), "
            "fourth at -(1/tau + D/M - 3 w_c); derivative filter tau = 1/(r w_c); "
            "Tustin at T_u; no computation delay unless stated",
            "pole_hz": self.pole_hz,
            "filter_ratio": self.filter_ratio,
            "T_u": self.T_u,
            "axes": {
                name: {
                    "input": self.input_names[i],
                    "M": float(self.axis_models[i, 0]),
                    "D": float(self.axis_models[i, 1]),
                    "K": float(self.axis_models[i, 2]),
                    "K_p": gain.proportional,
                    "K_i": gain.integral,
                    "K_d": gain.derivative,
                    "tau": gain.filter_time_constant,
                    "fourth_pole_rad_s": gain.fourth_pole,
                }
                for i, (name, gain) in enumerate(zip(self.output_names, self.gains, strict=True))
            },
        }


def design_pid(
    axis_models: Sequence,
    *,
    T_u: float,
    pole_hz: float = 20.0,
    filter_ratio: float = 10.0,
) -> PIDController:
    """Design a discrete PID per axis by pole placement on ``G_2`` (see the module notes).

    Parameters
    ----------
    axis_models : sequence of plant
        One SISO second-order ``G_2`` per axis, e.g. ``TwoDofStage().siso_nominal()``; axis
        ``i`` drives plant input ``i`` from plant output ``i``.
    T_u : float
        Controller period in s; Tustin discretization at this period.
    pole_hz : float
        Closed-loop pole ``f_c`` in Hz (the paper: 20 Hz for all axes).
    filter_ratio : float
        Derivative filter corner as a multiple of ``w_c = 2 pi f_c``.

    Returns
    -------
    PIDController

    Raises
    ------
    UnsupportedPlantError
        If an axis model is not ``1 / (M s^2 + D s + K)``.
    ParameterError
        For a non-positive ``T_u`` or ``pole_hz``, a ``filter_ratio`` too small, or a
        filter corner above the Nyquist frequency ``pi / T_u``.
    """
    T_u = positive_scalar(T_u, "T_u", unit="s")
    pole_hz = positive_scalar(pole_hz, "pole_hz", unit="Hz")
    filter_ratio = positive_scalar(filter_ratio, "filter_ratio")
    if isinstance(axis_models, (control.StateSpace, scipy.signal.StateSpace)):
        axis_models = [axis_models]
    models = [as_plant(model) for model in axis_models]
    if not models:
        raise DimensionError("axis_models is empty: give one G_2 per axis")
    corner = filter_ratio * 2.0 * math.pi * pole_hz
    if corner >= math.pi / T_u:
        raise ParameterError(
            f"the derivative filter corner {corner / (2 * math.pi):.4g} Hz is above the "
            f"Nyquist frequency {0.5 / T_u:.4g} Hz of T_u = {T_u:g} s; lower pole_hz or "
            "filter_ratio"
        )
    coefficients = np.array([second_order_coefficients(model) for model in models])
    gains = tuple(
        pid_gains(M, D, K, pole_hz=pole_hz, filter_ratio=filter_ratio) for M, D, K in coefficients
    )
    m = len(gains)
    # per axis: z1' = e (integral), z2' = (e - z2) / tau (low-pass of e), and, since
    # K_d s / (tau s + 1) = (K_d / tau) (1 - 1 / (tau s + 1)),
    # u = K_i z1 - (K_d / tau) z2 + (K_p + K_d / tau) e
    A = np.zeros((2 * m, 2 * m))
    B = np.zeros((2 * m, m))
    C = np.zeros((m, 2 * m))
    D = np.zeros((m, m))
    for i, gain in enumerate(gains):
        tau = gain.filter_time_constant
        A[2 * i + 1, 2 * i + 1] = -1.0 / tau
        B[2 * i, i] = 1.0
        B[2 * i + 1, i] = 1.0 / tau
        C[i, 2 * i] = gain.integral
        C[i, 2 * i + 1] = -gain.derivative / tau
        D[i, i] = gain.proportional + gain.derivative / tau
    input_names = tuple(model.input_labels[0] for model in models)
    output_names = tuple(model.output_labels[0] for model in models)
    A_d, B_d, C_d, D_d, _ = scipy.signal.cont2discrete((A, B, C, D), T_u, method="bilinear")
    return PIDController(
        T_u=T_u,
        pole_hz=pole_hz,
        filter_ratio=filter_ratio,
        gains=gains,
        axis_models=read_only(coefficients),
        continuous_matrices=tuple(read_only(matrix) for matrix in (A, B, C, D)),
        A=read_only(A_d),
        B=read_only(B_d),
        C=read_only(C_d),
        D=read_only(D_d),
        input_names=input_names,
        output_names=output_names,
    )


# ---- the closed loop ---------------------------------------------------------------------
def _check_delay(computation_delay) -> int:
    if isinstance(computation_delay, bool) or not isinstance(computation_delay, Integral):
        raise MRFFTypeError(
            f"computation_delay must be the integer 0 or 1, got {type(computation_delay).__name__}"
        )
    if computation_delay not in (0, 1):
        raise ParameterError(f"computation_delay must be 0 or 1 samples, got {computation_delay}")
    return int(computation_delay)


def closed_loop_matrices(
    plant, controller: PIDController, *, computation_delay: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The discrete closed loop at ``T_u``: plant (ZOH, exact) plus controller.

    State ``chi = (x, xi)`` (plus ``d``, the delayed feedback input, when
    ``computation_delay = 1``) and input ``w = (u_ff, r - v)``::

        chi[k+1] = F chi[k] + G w[k],     u[k] = H chi[k] + J w[k]

    Without delay, with ``e = r - v - C_p x`` and ``u = u_ff + C xi + D e``::

        F = [[Phi - Gamma D C_p, Gamma C], [-B C_p, A]],   G = [[Gamma, Gamma D], [0, B]].

    Parameters
    ----------
    plant : plant
        Continuous plant without feedthrough, ``m`` inputs and ``p = m`` outputs, axis ``i``
        measured by output ``i``.
    controller : PIDController
    computation_delay : int
        0 or 1 sample.

    Returns
    -------
    F, G, H, J : ndarray
        Shapes ``(n_c, n_c)``, ``(n_c, m + p)``, ``(m, n_c)``, ``(m, m + p)``.

    Raises
    ------
    MRFFTypeError
        If ``controller`` is not a :class:`PIDController`.
    DimensionError
        If the plant's input or output counts differ from the controller's axes.
    UnsupportedPlantError
        If the plant has direct feedthrough (an algebraic loop with the controller's ``D``).
    """
    loop = _prepare_loop(plant, controller, computation_delay)
    return loop.F, loop.G, loop.H, loop.J


@dataclass(frozen=True)
class _Loop:
    """The discrete closed loop of one plant and controller (see closed_loop_matrices)."""

    plant: control.StateSpace
    controller: PIDController
    delay: int
    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    J: np.ndarray
    C_p: np.ndarray


def _prepare_loop(plant, controller, computation_delay) -> _Loop:
    if not isinstance(controller, PIDController):
        raise MRFFTypeError(
            f"controller must be a PIDController (from design_pid), got {type(controller).__name__}"
        )
    delay = _check_delay(computation_delay)
    true_plant = as_plant(plant)
    A_p, B_p, C_p, D_p = plant_matrices(true_plant)
    n, m = B_p.shape
    p = C_p.shape[0]
    if m != controller.n_axes or p != controller.n_axes:
        raise DimensionError(
            f"the plant has {m} inputs and {p} outputs but the controller has "
            f"{controller.n_axes} axes; give one G_2 per input/output pair"
        )
    if np.any(D_p != 0.0):
        raise UnsupportedPlantError(
            "the closed loop needs a plant without direct feedthrough (D = 0)"
        )
    Phi, Gamma = zoh_matrices(A_p, B_p, controller.T_u)
    A_c, B_c, C_c, D_c = controller.A, controller.B, controller.C, controller.D
    q = A_c.shape[0]
    # feedback law: u_fb = C_c xi + D_c (r - v) - D_c C_p x
    law_state = np.hstack([-D_c @ C_p, C_c])  # (m, n + q)
    law_input = np.hstack([np.zeros((m, m)), D_c])  # (m, m + p)
    controller_rows = np.hstack([-B_c @ C_p, A_c])
    controller_input = np.hstack([np.zeros((q, m)), B_c])
    feedforward_input = np.hstack([np.eye(m), np.zeros((m, p))])
    if delay == 0:
        H = law_state
        J = feedforward_input + law_input
        F = np.vstack([np.hstack([Phi, np.zeros((n, q))]) + Gamma @ H, controller_rows])
        G = np.vstack([Gamma @ J, controller_input])
    else:
        # d[k+1] = u_fb computed at k; the plant gets u[k] = u_ff[k] + d[k]
        size = n + q + m
        F = np.zeros((size, size))
        F[:n, :n] = Phi
        F[:n, n + q :] = Gamma
        F[n : n + q, : n + q] = controller_rows
        F[n + q :, : n + q] = law_state
        G = np.zeros((size, m + p))
        G[:n] = Gamma @ feedforward_input
        G[n : n + q] = controller_input
        G[n + q :] = law_input
        H = np.hstack([np.zeros((m, n + q)), np.eye(m)])
        J = feedforward_input
    return _Loop(true_plant, controller, delay, F, G, H, J, C_p)


@dataclass(frozen=True)
class ClosedLoopResult:
    """A closed-loop run, time-major, SI units.

    Attributes
    ----------
    times : ndarray of shape (K + 1,)
        ``t_0 + k T_u``; the last instant ends the last hold.
    outputs : ndarray of shape (K + 1, p)
        True plant outputs ``y(t_k)`` (without sensor noise).
    measured : ndarray of shape (K, p)
        What the controller read: ``y[k] + v[k]``.
    feedback_reference : ndarray of shape (K, p)
        ``r[k]``, the reference the feedback compared ``measured`` with.
    desired : ndarray of shape (K + 1, p)
        ``y_d(t_k)``.
    errors : ndarray of shape (K + 1, p)
        ``y_d(t_k) - y(t_k)``.
    feedforward, feedback, inputs : ndarray of shape (K, m)
        ``u_ff``, ``u_fb`` and their sum, held on ``[t_k, t_{k+1})``.
    tracking : TrackingErrors
        Peak ``|y_d - y|`` at frame instants, every sample and (if asked) intersample.
    simulation : SimulationResult
        The plant driven by ``inputs`` (states, intersample outputs).
    reference_kind : str
        ``"nominal"``, ``"desired"`` or ``"given"``.
    computation_delay : int
    sensor_noise : ndarray of shape (p,)
        Standard deviation of ``v`` per output.
    seed : int or None
    """

    times: np.ndarray
    outputs: np.ndarray = field(repr=False)
    measured: np.ndarray = field(repr=False)
    feedback_reference: np.ndarray = field(repr=False)
    desired: np.ndarray = field(repr=False)
    errors: np.ndarray = field(repr=False)
    feedforward: np.ndarray = field(repr=False)
    feedback: np.ndarray = field(repr=False)
    inputs: np.ndarray = field(repr=False)
    tracking: TrackingErrors
    simulation: SimulationResult = field(repr=False)
    reference_kind: str
    computation_delay: int
    sensor_noise: np.ndarray
    seed: int | None

    @property
    def samples_per_frame(self) -> int:
        return self.simulation.samples_per_frame

    @property
    def frame_times(self) -> np.ndarray:
        """``times[::N]``."""
        return self.times[:: self.samples_per_frame]

    @property
    def frame_errors(self) -> np.ndarray:
        """``errors[::N]``, shape ``(F, p)``."""
        return self.errors[:: self.samples_per_frame]

    @property
    def output_names(self) -> tuple[str, ...]:
        return self.tracking.output_names


def nominal_output(models, signal: FeedforwardSignal) -> np.ndarray:
    """The design model's output under its feedforward at every ``T_u``: ``(K, p)``.

    Parameters
    ----------
    models : plant or sequence of SISO plants
        The model the feedforward was designed on: the MIMO G_4 of the proposed method, or
        one G_2 per axis for the conventional methods (axis ``i`` driven by column ``i``).
    signal : FeedforwardSignal
        The design's feedforward (for conventional method 2, the SISO signal *before* the
        precompensator, since that is what G_2 was designed for).

    Returns
    -------
    ndarray of shape (K, p)
        ``y_nom(t_k)`` for ``k = 0 .. K-1``: the feedback reference of the nominal kind.
    """
    if not isinstance(signal, FeedforwardSignal):
        raise MRFFTypeError(f"signal must be a FeedforwardSignal, got {type(signal).__name__}")
    if isinstance(models, (list, tuple)) and not (
        len(models) in (3, 4) and all(isinstance(item, np.ndarray) for item in models)
    ):
        plants = [as_plant(model) for model in models]
        if len(plants) != signal.n_inputs:
            raise DimensionError(
                f"{len(plants)} axis models for a signal with {signal.n_inputs} inputs"
            )
        columns = []
        for axis, model in enumerate(plants):
            if model.ninputs != 1 or model.noutputs != 1:
                raise DimensionError(
                    f"axis model {axis} must be SISO, got {model.noutputs}x{model.ninputs}"
                )
            axis_signal = FeedforwardSignal.from_array(
                signal.values[:, axis : axis + 1],
                T_u=signal.T_u,
                t0=signal.start,
                samples_per_frame=signal.samples_per_frame,
            )
            columns.append(simulate(model, axis_signal).outputs[:-1])
        return np.hstack(columns)
    return np.array(simulate(models, signal).outputs[:-1])


def closed_loop(
    plant,
    controller: PIDController,
    feedforward: FeedforwardSignal,
    desired: Reference,
    *,
    feedback_reference="nominal",
    nominal_model=None,
    nominal_input: FeedforwardSignal | None = None,
    sensor_noise=0.0,
    seed: int | None = 0,
    computation_delay: int = 0,
    intersample: int = 0,
) -> ClosedLoopResult:
    """Feedforward plus PID feedback on a continuous plant, exact at and between samples.

    Parameters
    ----------
    plant : plant
        The *true* plant (it may differ from every design model), continuous, ``D = 0``,
        output ``i`` measured for axis ``i``.
    controller : PIDController
        From :func:`design_pid`, period ``T_u`` equal to the feedforward's.
    feedforward : FeedforwardSignal
        ``u_ff``, ``K`` samples; the run covers exactly its ``K`` hold intervals.
    desired : Reference
        ``y_d(t)``, for the errors (and for ``feedback_reference="desired"``).
    feedback_reference : {"nominal", "desired"} or array_like of shape (K, p)
        ``r[k]`` of the feedback, see the module notes. ``"nominal"`` (default) is the
        output of ``nominal_model`` driven by ``nominal_input``; ``"desired"`` is
        ``y_d(t_k)``; an array is used as given.
    nominal_model : plant or sequence of SISO plants
        The design model, needed for ``"nominal"`` (see :func:`nominal_output`).
    nominal_input : FeedforwardSignal, optional
        What drives ``nominal_model``; ``feedforward`` by default. It must start at the same
        instant and have as many samples.
    sensor_noise : float or array_like of shape (p,)
        Standard deviation of white Gaussian measurement noise per output, output units.
    seed : int or None
        Seed of the noise (``numpy.random.default_rng(seed)``).
    computation_delay : int
        0 (default): ``u_fb[k]`` uses ``y[k]``. 1: it is applied at ``k + 1``.
    intersample : int
        Points per hold interval at which to also evaluate the outputs (for
        ``tracking.intersample``).

    Returns
    -------
    ClosedLoopResult

    Raises
    ------
    MRFFTypeError
        For a feedforward that is not a FeedforwardSignal or a desired that is not a
        Reference.
    DimensionError
        If the signal, the plant, the controller, the reference or ``feedback_reference``
        do not fit together.
    FrameError
        If the controller's ``T_u`` differs from the feedforward's, or ``nominal_input``
        is on another grid.
    ParameterError
        For an unknown ``feedback_reference``, a missing ``nominal_model``, negative noise or
        a delay other than 0 or 1.
    UnsupportedPlantError
        For a plant with direct feedthrough.
    """
    loop = _prepare_loop(plant, controller, computation_delay)
    return _run_loop(
        loop,
        feedforward,
        desired,
        feedback_reference=feedback_reference,
        nominal_model=nominal_model,
        nominal_input=nominal_input,
        sensor_noise=sensor_noise,
        seed=seed,
        intersample=intersample,
    )


def _run_loop(
    loop: _Loop,
    feedforward,
    desired,
    *,
    feedback_reference,
    nominal_model=None,
    nominal_input=None,
    sensor_noise=0.0,
    seed=0,
    intersample: int = 0,
) -> ClosedLoopResult:
    """closed_loop on a prepared loop (the sweep reuses one loop for several signals)."""
    if not isinstance(feedforward, FeedforwardSignal):
        raise MRFFTypeError(
            f"feedforward must be a FeedforwardSignal, got {type(feedforward).__name__}"
        )
    if not isinstance(desired, Reference):
        raise MRFFTypeError(f"desired must be a Reference, got {type(desired).__name__}")
    controller = loop.controller
    F, G, H, J = loop.F, loop.G, loop.H, loop.J
    m = controller.n_axes
    p = m
    if feedforward.n_inputs != m:
        raise DimensionError(f"feedforward has {feedforward.n_inputs} inputs but the plant has {m}")
    if desired.n_outputs != p:
        raise DimensionError(f"desired has {desired.n_outputs} outputs but the plant has {p}")
    if abs(controller.T_u - feedforward.T_u) > 1e-12 * feedforward.T_u:
        raise FrameError(
            f"controller has T_u = {controller.T_u:g} s but the feedforward has "
            f"{feedforward.T_u:g} s; design the PID at the feedforward's T_u"
        )
    K = feedforward.n_samples
    times = feedforward.start + np.arange(K + 1) * feedforward.T_u
    desired_values = np.asarray(desired(times))

    kind, reference = _feedback_reference(
        feedback_reference, nominal_model, nominal_input, feedforward, desired_values, K, p
    )
    noise_std = finite_array(sensor_noise, "sensor_noise").reshape(-1)
    if noise_std.size == 1:
        noise_std = np.full(p, float(noise_std[0]))
    if noise_std.size != p:
        raise DimensionError(f"sensor_noise has {noise_std.size} entries for {p} outputs")
    if np.any(noise_std < 0.0):
        raise ParameterError(f"sensor_noise must be >= 0 (a standard deviation), got {noise_std}")
    if np.any(noise_std > 0.0):
        noise = np.random.default_rng(seed).standard_normal((K, p)) * noise_std
    else:
        noise = np.zeros((K, p))

    u_ff = np.asarray(feedforward.values)
    w = np.hstack([u_ff, reference - noise])
    states = propagate(F, G, w, np.zeros(F.shape[0]))
    u_total = states[:-1] @ H.T + w @ J.T
    n = loop.C_p.shape[1]
    plant_states = states[:, :n]
    outputs = plant_states @ loop.C_p.T
    extra = None
    if intersample:
        # the intersample grid needs Phi(tau), Gamma(tau): let simulate do it on u_total
        # (its sample-instant values agree with the closed loop's to round-off; the ones
        # kept below are the closed loop's)
        total_signal = FeedforwardSignal.from_array(
            u_total,
            T_u=feedforward.T_u,
            t0=feedforward.start,
            samples_per_frame=feedforward.samples_per_frame,
            input_names=feedforward.input_names,
        )
        extra = simulate(loop.plant, total_signal, intersample=intersample)
    simulation = SimulationResult(
        times=read_only(times),
        states=read_only(plant_states),
        outputs=read_only(outputs),
        inputs=read_only(u_total),
        T_u=feedforward.T_u,
        samples_per_frame=feedforward.samples_per_frame,
        state_names=tuple(loop.plant.state_labels),
        input_names=tuple(loop.plant.input_labels),
        output_names=tuple(loop.plant.output_labels),
        intersample_times=None if extra is None else extra.intersample_times,
        intersample_states=None if extra is None else extra.intersample_states,
        intersample_outputs=None if extra is None else extra.intersample_outputs,
    )
    measured = outputs[:-1] + noise
    return ClosedLoopResult(
        times=read_only(times),
        outputs=read_only(outputs),
        measured=read_only(measured),
        feedback_reference=read_only(reference),
        desired=read_only(desired_values),
        errors=read_only(desired_values - outputs),
        feedforward=read_only(u_ff),
        feedback=read_only(u_total - u_ff),
        inputs=read_only(u_total),
        tracking=tracking_errors(simulation, desired),
        simulation=simulation,
        reference_kind=kind,
        computation_delay=loop.delay,
        sensor_noise=read_only(noise_std),
        seed=seed,
    )


def _feedback_reference(choice, model, nominal_input, feedforward, desired_values, K, p):
    if isinstance(choice, str):
        if choice == "desired":
            return "desired", desired_values[:-1].copy()
        if choice != "nominal":
            raise ParameterError(
                f"feedback_reference must be one of {FEEDBACK_REFERENCES} or an array, got "
                f"{choice!r}"
            )
        if model is None:
            raise ParameterError(
                'feedback_reference="nominal" needs nominal_model= (the design model); or '
                'use feedback_reference="desired"'
            )
        driving = feedforward if nominal_input is None else nominal_input
        if not isinstance(driving, FeedforwardSignal):
            raise MRFFTypeError(
                f"nominal_input must be a FeedforwardSignal, got {type(driving).__name__}"
            )
        if driving.n_samples != K or abs(driving.start - feedforward.start) > 1e-9 * driving.T_u:
            raise FrameError(
                f"nominal_input has {driving.n_samples} samples from {driving.start:g} s but "
                f"the feedforward has {K} from {feedforward.start:g} s; they must share the grid"
            )
        values = nominal_output(model, driving)
        kind = "nominal"
    else:
        values = finite_array(choice, "feedback_reference")
        kind = "given"
    if values.shape != (K, p):
        raise DimensionError(
            f"feedback_reference has shape {values.shape} but should be ({K}, {p}): one row "
            "per feedforward sample"
        )
    return kind, values
