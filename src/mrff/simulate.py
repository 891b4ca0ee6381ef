"""Exact sampled-data simulation of a continuous plant driven by a zero-order-held signal.

For an input held on ``[t_k, t_k + T_u)`` the recursion ``x[k+1] = Phi x[k] + Gamma u[k]``
with ``Phi = expm(A T_u)`` and ``Gamma = int_0^T_u expm(A s) ds B`` (eqs. 22-25) is exact: no
ODE solver and no discretization error. States between samples come from ``Phi(tau)`` and
``Gamma(tau)`` at the offset ``tau``. The recursion itself is evaluated block by block (see
:func:`mrff._recursion.propagate`), so 10^6 samples take a few tens of milliseconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Integral

import numpy as np
import scipy.linalg

from mrff._recursion import propagate
from mrff._validate import finite_array, read_only, times_array
from mrff.errors import DimensionError, MRFFTypeError, ParameterError
from mrff.plant import as_plant, plant_matrices, zoh_matrices
from mrff.reference import Reference
from mrff.signal import FeedforwardSignal, sample_index

__all__ = ["SimulationResult", "TrackingErrors", "simulate", "tracking_errors"]


@dataclass(frozen=True)
class SimulationResult:
    """States, outputs and inputs of a sampled-data simulation, time-major, SI units.

    Attributes
    ----------
    times : ndarray of shape (K + 1,)
        The hold instants ``t_0 + k T_u`` of the signal and the instant ``t_0 + K T_u`` at
        which the last hold ends.
    states : ndarray of shape (K + 1, n)
        ``x(times[k])``.
    outputs : ndarray of shape (K + 1, p)
        ``y = C x + D u`` at ``times``; the input at ``times[K]`` is zero (the signal has
        ended).
    inputs : ndarray of shape (K, m)
        The held values: ``inputs[k]`` acts on ``[times[k], times[k + 1])``.
    T_u : float
        Hold period in s.
    samples_per_frame : int
        ``N`` of the signal: the frame instants are ``times[::N]``.
    state_names, input_names, output_names : tuple of str
        Signal names from the plant.
    intersample_times : ndarray of shape (M,) or None
        Instants of the intersample grid, present when ``t_eval`` or ``intersample`` was
        given.
    intersample_states : ndarray of shape (M, n) or None
    intersample_outputs : ndarray of shape (M, p) or None
    """

    times: np.ndarray
    states: np.ndarray = field(repr=False)
    outputs: np.ndarray = field(repr=False)
    inputs: np.ndarray = field(repr=False)
    T_u: float
    samples_per_frame: int
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    intersample_times: np.ndarray | None = field(default=None, repr=False)
    intersample_states: np.ndarray | None = field(default=None, repr=False)
    intersample_outputs: np.ndarray | None = field(default=None, repr=False)

    @property
    def frame_times(self) -> np.ndarray:
        """``times[::N]``, shape ``(F,)``."""
        return self.times[:: self.samples_per_frame]

    @property
    def frame_outputs(self) -> np.ndarray:
        """``outputs[::N]``, shape ``(F, p)``."""
        return self.outputs[:: self.samples_per_frame]

    @property
    def frame_states(self) -> np.ndarray:
        """``states[::N]``, shape ``(F, n)``."""
        return self.states[:: self.samples_per_frame]


def simulate(
    plant,
    signal: FeedforwardSignal,
    *,
    x0=None,
    t_eval=None,
    intersample: int = 0,
) -> SimulationResult:
    """Simulate a continuous plant driven by a zero-order-held signal, exactly.

    Parameters
    ----------
    plant : plant
        Continuous-time plant in any realization (anything :func:`mrff.plant.as_plant`
        accepts), with as many inputs as the signal.
    signal : FeedforwardSignal
        The held input, ``K`` values at period ``T_u``.
    x0 : array_like of shape (n,), optional
        State at ``signal.times[0]``; zero (rest) by default.
    t_eval : array_like of shape (M,), optional
        Extra instants in ``[times[0], times[K]]`` at which to return states and outputs
        (``intersample_*``), in any order.
    intersample : int
        ``q >= 0``: return the states and outputs at ``q`` uniform points strictly inside
        each hold interval, ``t_k + j T_u / (q + 1)`` for ``j = 1..q`` (``K q`` instants,
        in time order). Exclusive with ``t_eval``.

    Returns
    -------
    SimulationResult

    Raises
    ------
    MRFFTypeError
        If ``signal`` is not a :class:`FeedforwardSignal`.
    DimensionError
        If the input counts of the signal and the plant differ, or ``x0`` has the wrong
        shape.
    ParameterError
        If ``t_eval`` leaves the simulated span, ``intersample`` is negative, or both
        ``t_eval`` and ``intersample`` are given.

    Notes
    -----
    ``x[k+1] = Phi x[k] + Gamma u[k]``, eqs. (22)-(25), with ``Phi`` and ``Gamma`` from one
    matrix exponential; between samples ``x(t_k + tau) = Phi(tau) x[k] + Gamma(tau) u[k]``.
    No modal decomposition is used, so ill-conditioned eigenvectors cost no digits.
    """
    continuous = as_plant(plant)
    if not isinstance(signal, FeedforwardSignal):
        raise MRFFTypeError(
            f"signal must be a FeedforwardSignal, got {type(signal).__name__}; build one with "
            "FeedforwardSignal.from_array(values, T_u=...)"
        )
    A, B, C, D = plant_matrices(continuous)
    n, m = B.shape
    if signal.n_inputs != m:
        raise DimensionError(
            f"signal has {signal.n_inputs} inputs but the plant has {m} ({continuous.input_labels})"
        )
    if x0 is None:
        x0 = np.zeros(n)
    else:
        x0 = finite_array(x0, "x0").reshape(-1)
        if x0.shape != (n,):
            raise DimensionError(f"x0 has {x0.size} entries but the plant has {n} states")
    if isinstance(intersample, bool) or not isinstance(intersample, Integral):
        raise MRFFTypeError(f"intersample must be an integer, got {type(intersample).__name__}")
    if intersample < 0:
        raise ParameterError(f"intersample must be >= 0 points per T_u, got {intersample}")
    if intersample and t_eval is not None:
        raise ParameterError("give either t_eval or intersample, not both")

    T_u = signal.T_u
    K = signal.n_samples
    u = np.asarray(signal.values)
    t_start = float(signal.times[0])
    Phi, Gamma = zoh_matrices(A, B, T_u)
    states = propagate(Phi, Gamma, u, x0)
    held = np.vstack([u, np.zeros((1, m))])
    C_T, D_T = C.T, D.T
    outputs = states @ C_T + held @ D_T
    times = t_start + np.arange(K + 1) * T_u

    extra_times = extra_states = extra_outputs = None
    if intersample:
        offsets = np.arange(1, intersample + 1) * (T_u / (intersample + 1))
        Phis, Gammas = _zoh_batch(A, B, offsets)  # (q, n, n), (q, n, m)
        # (K, q, n): Phi(tau_j) x[k] + Gamma(tau_j) u[k] for every k and j at once
        Phis_T = Phis.reshape(-1, n).T
        Gammas_T = Gammas.reshape(-1, m).T
        extra_states = (states[:-1] @ Phis_T + u @ Gammas_T).reshape(K * intersample, n)
        extra_inputs = np.repeat(u, intersample, axis=0)
        steps = np.arange(K)[:, None] + np.arange(1, intersample + 1)[None, :] / (intersample + 1)
        extra_times = (t_start + steps * T_u).reshape(-1)
        extra_outputs = extra_states @ C_T + extra_inputs @ D_T
    elif t_eval is not None:
        extra_times = times_array(t_eval, "t_eval")
        end = float(times[-1])
        outside = (extra_times < t_start) | (extra_times > end)
        if np.any(outside):
            raise ParameterError(
                f"t_eval has instants outside the simulated span [{t_start:g}, {end:g}] s, "
                f"e.g. {extra_times[outside][0]:g} s"
            )
        k = np.clip(sample_index(extra_times, t_start, T_u), 0, K)
        offsets = extra_times - (t_start + k * T_u)
        Phis, Gammas = _zoh_batch(A, B, offsets)
        extra_inputs = held[k]
        extra_states = np.einsum("kij,kj->ki", Phis, states[k]) + np.einsum(
            "kij,kj->ki", Gammas, extra_inputs
        )
        extra_outputs = extra_states @ C_T + extra_inputs @ D_T

    return SimulationResult(
        times=_freeze(times),
        states=_freeze(states),
        outputs=_freeze(outputs),
        inputs=u,  # the signal's own read-only array
        T_u=T_u,
        samples_per_frame=signal.samples_per_frame,
        state_names=tuple(continuous.state_labels),
        input_names=tuple(continuous.input_labels),
        output_names=tuple(continuous.output_labels),
        intersample_times=_freeze(extra_times),
        intersample_states=_freeze(extra_states),
        intersample_outputs=_freeze(extra_outputs),
    )


def _freeze(array: np.ndarray | None) -> np.ndarray | None:
    """Make an array this module created read-only, without a copy."""
    if array is not None:
        array.setflags(write=False)
    return array


def _zoh_batch(A: np.ndarray, B: np.ndarray, offsets: np.ndarray):
    """``Phi(tau), Gamma(tau)`` for each offset, shapes ``(M, n, n)`` and ``(M, n, m)``."""
    n, m = B.shape
    augmented = np.zeros((offsets.size, n + m, n + m))
    augmented[:, :n, :n] = A[None] * offsets[:, None, None]
    augmented[:, :n, n:] = B[None] * offsets[:, None, None]
    exponential = scipy.linalg.expm(augmented)  # batched over the first axis
    return exponential[:, :n, :n], exponential[:, :n, n:]


# ---- tracking errors -----------------------------------------------------------------------
@dataclass(frozen=True)
class TrackingErrors:
    """Largest absolute tracking error ``|y_d - y|`` of each output, in output units.

    Attributes
    ----------
    output_names : tuple of str
    frame : ndarray of shape (p,)
        Max over the frame instants ``times[::N]`` (where perfect tracking holds).
    sample : ndarray of shape (p,)
        Max over every ``T_u`` instant.
    intersample : ndarray of shape (p,) or None
        Max over the intersample grid, when the simulation has one.
    stroke : ndarray of shape (p,) or None
        ``|final - initial|`` of the reference of each output, the default for
        :meth:`relative`.
    scale : ndarray of shape (p,) or None
        What the errors were divided by (see :meth:`relative`); None for absolute errors.
    """

    output_names: tuple[str, ...]
    frame: np.ndarray
    sample: np.ndarray
    intersample: np.ndarray | None = None
    stroke: np.ndarray | None = None
    scale: np.ndarray | None = None

    def relative(self, stroke=None) -> TrackingErrors:
        """The same errors divided by the stroke of each output.

        Parameters
        ----------
        stroke : float or array_like of shape (p,), optional
            Move length of each output; by default the one of the reference the errors were
            computed against (``|final - initial|``).
        """
        if self.scale is not None:
            raise ParameterError("these errors are already relative")
        if stroke is None:
            if self.stroke is None:
                raise ParameterError("give the stroke: these errors carry no reference stroke")
            stroke = self.stroke
        stroke = finite_array(stroke, "stroke").reshape(-1)
        if stroke.size == 1:
            stroke = np.full(len(self.output_names), float(stroke[0]))
        if stroke.size != len(self.output_names):
            raise DimensionError(
                f"stroke has {stroke.size} entries for {len(self.output_names)} outputs"
            )
        if np.any(stroke <= 0.0):
            raise ParameterError(f"stroke must be positive for every output, got {stroke}")
        return TrackingErrors(
            output_names=self.output_names,
            frame=read_only(self.frame / stroke),
            sample=read_only(self.sample / stroke),
            intersample=None if self.intersample is None else read_only(self.intersample / stroke),
            stroke=self.stroke,
            scale=read_only(stroke),
        )

    def as_dict(self) -> dict[str, dict[str, float]]:
        """``{output_name: {"frame": ..., "sample": ..., "intersample": ...}}``."""
        result = {}
        for j, name in enumerate(self.output_names):
            entry = {"frame": float(self.frame[j]), "sample": float(self.sample[j])}
            if self.intersample is not None:
                entry["intersample"] = float(self.intersample[j])
            result[name] = entry
        return result


def tracking_errors(
    result: SimulationResult, reference, *, output_names: Sequence[str] | None = None
) -> TrackingErrors:
    """Max ``|y_d(t) - y(t)|`` per output at frame instants, every ``T_u``, intersample.

    Parameters
    ----------
    result : SimulationResult
    reference : Reference
        The desired outputs ``y_d(t)``, evaluated exactly at the simulated instants.
    output_names : sequence of str, optional
        Names for the report; the simulation's output names by default.

    Returns
    -------
    TrackingErrors
        Absolute errors; ``.relative()`` divides by the reference's stroke.

    Raises
    ------
    DimensionError
        If the reference has another number of outputs than the simulation.
    """
    if not isinstance(result, SimulationResult):
        raise MRFFTypeError(f"result must be a SimulationResult, got {type(result).__name__}")
    if not isinstance(reference, Reference):
        raise MRFFTypeError(
            f"reference must be an mrff Reference (e.g. mrff.point_to_point), got "
            f"{type(reference).__name__}"
        )
    p = result.outputs.shape[1]
    if reference.n_outputs != p:
        raise DimensionError(
            f"reference has {reference.n_outputs} outputs but the simulation has {p}"
        )
    names = result.output_names if output_names is None else tuple(map(str, output_names))
    if len(names) != p:
        raise DimensionError(f"{len(names)} output_names given for {p} outputs")
    errors = np.abs(reference(result.times) - result.outputs)
    N = result.samples_per_frame
    intersample = None
    if result.intersample_times is not None and result.intersample_times.size:
        extra = np.abs(reference(result.intersample_times) - result.intersample_outputs)
        intersample = read_only(extra.max(axis=0))
    stroke = np.abs(np.asarray(reference.final_value) - np.asarray(reference.initial_value))
    return TrackingErrors(
        output_names=names,
        frame=read_only(errors[::N].max(axis=0)),
        sample=read_only(errors.max(axis=0)),
        intersample=intersample,
        stroke=read_only(stroke),
    )
