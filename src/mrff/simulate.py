"""Exact sampled-data simulation of a continuous plant driven by a zero-order-held signal.

For an input held on ``[t_k, t_k + T_u)`` the recursion ``x[k+1] = Phi x[k] + Gamma u[k]``
with ``Phi = expm(A T_u)`` and ``Gamma = int_0^T_u expm(A s) ds B`` (eqs. 22-25) is exact: no
ODE solver and no discretization error. States between samples come from ``Phi(tau)`` and
``Gamma(tau)`` at the offset ``tau``. The recursion itself is evaluated block by block, the
outputs from the same cache-sized products as the states (see
:func:`mrff.numerics.recursion.propagate_observed`), so 10^6 samples take a few tens of
milliseconds; the ZOH matrices and the block operators of a plant are kept for the next
call.

With an input delay ``tau`` (``input_delay``, by default the signal's own) the plant
receives ``u(t - tau)``: a zero-order hold on the grid ``t_k + tau``, on which the same
recursion is exact (:mod:`mrff.numerics.delay`). The result is then reported on that grid,
the instants at which the plant's input changes: ``times = signal.times + tau`` and the
end of the last hold, so its frame instants are where a delayed design tracks perfectly.
The one exception is the feedforward of a clock-aligned design
(``MultirateFeedforward(..., delay_alignment="clock")``, a
:class:`~mrff.numerics.delay.ClockAlignedSignal`): it is reported on its own issue instants,
the clock grid on which its frame instants lie.
"""

from __future__ import annotations

import html
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Integral
from typing import TYPE_CHECKING, overload

import numpy as np
import scipy.linalg

if TYPE_CHECKING:  # python-control is imported where the bridge is used
    import control

from mrff._validate import read_only, times_array
from mrff.errors import (
    DimensionError,
    MRFFTypeError,
    NonFiniteError,
    ParameterError,
    SimulationOverflowWarning,
)
from mrff.numerics.delay import ClockAlignedSignal, plant_side, split_delay
from mrff.numerics.recursion import blas_limit, one_blas_thread, propagate_observed
from mrff.numerics.staircase import Memo
from mrff.plant import (
    PlantLike,
    _checked_plant,
    as_plant,
    plant_matrices,
    zoh_matrices,
)
from mrff.reference import Reference, match_outputs
from mrff.signal import (
    FeedforwardSignal,
    _restore_frozen,
    after_end_rule,
    input_delay_value,
    numeric_array,
    sample_index,
    signal_names,
)

__all__ = [
    "MEMORY_LIMIT_BYTES",
    "SimulationResult",
    "TrackingErrors",
    "simulate",
    "tracking_errors",
]

#: Largest memory a simulation may allocate, estimated before it starts (4 GiB): beyond it
#: :func:`simulate` refuses rather than exhaust a workstation's memory or swap for minutes.
MEMORY_LIMIT_BYTES = 4 * 2**30


@dataclass(frozen=True)
class SimulationResult:
    """States, outputs and inputs of a sampled-data simulation, time-major, SI units.

    Attributes
    ----------
    times : ndarray of shape (K + 1,)
        The hold instants ``t_0 + k T_u`` of the signal and the instant ``t_0 + K T_u`` at
        which the last hold ends; with an input delay ``tau``, the instants at which the
        plant receives them, ``t_0 + tau + k T_u`` (:func:`simulate`), except for a
        clock-aligned signal (:class:`~mrff.numerics.delay.ClockAlignedSignal`), reported
        on its issue instants ``t_0 + k T_u`` (the clock grid). Either way ``times[::N]``
        are the frame instants at which the delayed design tracks perfectly.
    states : ndarray of shape (K + 1, n)
        ``x(times[k])``.
    outputs : ndarray of shape (K + 1, p)
        ``y = C x + D u`` at ``times``; the input at ``times[K]``, where the table has
        ended, is the signal's value after its end (``after_end``).
    inputs : ndarray of shape (K, m)
        The held values: ``inputs[k]`` acts on ``[times[k], times[k + 1])``.
        :meth:`to_time_response` pads them to ``K + 1`` rows with the value after the end.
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
    after_end : {"hold", "zero"}
        The signal's rule after its end (:attr:`mrff.FeedforwardSignal.after_end`): the
        input at ``times[K]`` is ``inputs[K - 1]`` (``"hold"``) or zero.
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
    after_end: str = "hold"

    def __post_init__(self) -> None:
        after_end_rule(self.after_end)

    def __setstate__(self, state: dict) -> None:
        """Unpickle with the arrays read-only again (pickle does not keep the flag). A
        result pickled before ``after_end`` existed had zero input at its end."""
        _restore_frozen(self, {"after_end": "zero", **state})

    @property
    def value_after_end(self) -> np.ndarray:
        """The input at ``times[K]`` and after, shape ``(m,)`` (the ``after_end`` rule)."""
        if self.after_end == "hold":
            return np.array(self.inputs[-1])
        return np.zeros(self.inputs.shape[1])

    def __repr__(self) -> str:
        """A one-line summary; the arrays are in the attributes."""
        extra = self.intersample_times
        between = "" if extra is None else f", intersample={extra.size} instants"
        return (
            f"SimulationResult(instants={self.times.size}, T_u={self.T_u!r} s, "
            f"samples_per_frame={self.samples_per_frame}, span=[{self.times[0]:.6g}, "
            f"{self.times[-1]:.6g}] s, states={len(self.state_names)}, "
            f"inputs={list(self.input_names)}, outputs={list(self.output_names)}{between})"
        )

    def _repr_html_(self) -> str:
        """A table for notebooks: the span and, per output, its first, last and peak value."""
        extra = self.intersample_times
        head = (
            f"SimulationResult: {self.times.size} instants at T_u = {self.T_u:.6g} s "
            f"(N = {self.samples_per_frame}), t in [{self.times[0]:.6g}, "
            f"{self.times[-1]:.6g}] s, {len(self.state_names)} states"
            + ("" if extra is None else f", {extra.size} intersample instants")
        )
        rows = [
            (name, self.outputs[0, j], self.outputs[-1, j], np.abs(self.outputs[:, j]).max())
            for j, name in enumerate(self.output_names)
        ]
        rows += [
            (name, self.inputs[0, l], self.inputs[-1, l], np.abs(self.inputs[:, l]).max())
            for l, name in enumerate(self.input_names)
        ]
        return _html_table(
            head,
            ("signal", "first", "last", "max |value|"),
            [(name, *(f"{value:.6g}" for value in numbers)) for name, *numbers in rows],
        )

    def to_time_response(self) -> control.TimeResponseData:
        """The simulation as a python-control ``TimeResponseData``, with signal names.

        Returns
        -------
        control.TimeResponseData
            ``time`` is :attr:`times` (``K + 1`` instants) or, when the simulation has an
            intersample grid, the sorted union of both (an intersample instant equal to a
            sample instant appears once). ``outputs``, ``states`` and ``inputs`` have one
            column per instant (python-control is signal-major): the inputs are the held
            value at every instant, :attr:`value_after_end` at ``times[K]`` (the
            ``after_end`` rule), so ``inputs`` has as many instants as ``outputs``. Labels
            are :attr:`output_names`, :attr:`state_names`, :attr:`input_names`. Without
            an intersample grid this is what ``control.forced_response`` gives for
            ``mrff.zoh(plant, T_u)`` driven by those inputs, to round-off.
        """
        import control  # python-control only when the bridge is used

        inputs = np.vstack([self.inputs, self.value_after_end])  # (K + 1, m)
        times, states, outputs = self.times, self.states, self.outputs
        if self.intersample_times is not None and self.intersample_times.size:
            K = self.inputs.shape[0]
            k = np.clip(sample_index(self.intersample_times, float(times[0]), self.T_u), 0, K)
            # sample instants first, so a stable sort keeps them ahead of equal extra ones
            merged = np.concatenate([times, self.intersample_times])
            order = np.argsort(merged, kind="stable")
            order = order[np.concatenate([[True], np.diff(merged[order]) != 0.0])]
            times = merged[order]
            assert self.intersample_states is not None and self.intersample_outputs is not None
            states = np.vstack([states, self.intersample_states])[order]
            outputs = np.vstack([outputs, self.intersample_outputs])[order]
            inputs = np.vstack([inputs, inputs[k]])[order]
        # TimeResponseData copies the signals (np.array) but not the time vector
        return control.TimeResponseData(
            np.array(times),
            outputs.T,
            states=states.T,
            inputs=inputs.T,
            output_labels=list(self.output_names),
            state_labels=list(self.state_names),
            input_labels=list(self.input_names),
            issiso=len(self.input_names) == 1 and len(self.output_names) == 1,
            title="mrff simulation",
        )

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
    plant: PlantLike,
    signal: FeedforwardSignal,
    *,
    x0=None,
    t_eval=None,
    intersample: int = 0,
    input_delay: float | None = None,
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
    input_delay : float, optional
        ``tau >= 0`` in s: the plant receives ``u(t - tau)``. By default the signal's own
        ``input_delay`` (0 unless a delayed design made it); a number overrides it (0
        simulates the signal undelayed). With ``tau > 0`` the plant moves freely (zero
        input) from ``x0`` at ``signal.times[0]`` for ``tau``, and every instant of the
        result is on the plant's side: ``times = signal.times + tau`` and
        ``signal.end + tau`` (``inputs[k]`` acts on ``[times[k], times[k + 1])``),
        ``intersample`` points inside those intervals, and ``t_eval`` must lie in
        ``[times[0], times[K]]``. A :class:`~mrff.numerics.delay.ClockAlignedSignal`
        (the feedforward of ``delay_alignment="clock"``) is reported on its own instants
        instead: ``times = signal.times`` and ``signal.end``, the clock grid with the
        reference's frame instants at ``times[::N]``; ``inputs[k]`` is issued at
        ``times[k]`` and acts ``tau`` later.

    Returns
    -------
    SimulationResult

    Raises
    ------
    MRFFTypeError
        If ``signal`` is not a :class:`FeedforwardSignal`, ``intersample`` is not an
        integer, or ``x0`` / ``t_eval`` are not real numbers.
    DimensionError
        If the input counts of the signal and the plant differ, or ``x0`` is not of shape
        ``(n,)``.
    NonFiniteError
        If ``x0``, ``t_eval`` or ``input_delay`` hold NaN or infinity, or
        ``expm(A T_u)`` overflows (``T_u`` far beyond the plant's time constants).
    ParameterError
        If ``t_eval`` leaves the simulated span, ``intersample`` is negative, both
        ``t_eval`` and ``intersample`` are given, ``input_delay`` is negative, or the
        simulation would need more than
        :data:`MEMORY_LIMIT_BYTES` (4 GiB) of memory (estimated before allocating:
        ``8 bytes x instants x (states, outputs, inputs)``; ask for fewer intersample
        points or pass the instants you need as ``t_eval``).

    Warns
    -----
    SimulationOverflowWarning
        If a state or output overflows double precision (an unstable plant over a long
        horizon): the message gives the first instant that is not finite; from there on the
        result holds infinity or NaN.

    Notes
    -----
    ``x[k+1] = Phi x[k] + Gamma u[k]``, eqs. (22)-(25), with ``Phi`` and ``Gamma`` from one
    matrix exponential; between samples ``x(t_k + tau) = Phi(tau) x[k] + Gamma(tau) u[k]``.
    No modal decomposition is used, so ill-conditioned eigenvectors cost no digits, and
    the block recursion agrees with the plain loop to a few ``eps`` without drift, also on
    undamped plants over 10^7 samples (:mod:`mrff.numerics.recursion`).
    """
    # the checked matrices (read-only copies, only read here) and names, without building
    # a python-control object; a plant passed before unchanged is not checked again
    checked = _checked_plant(plant)
    A, B, C, D = checked.matrices
    n, m = B.shape
    p = C.shape[0]
    if not isinstance(signal, FeedforwardSignal):
        raise MRFFTypeError(
            f"signal must be a FeedforwardSignal, got {type(signal).__name__}; build one with "
            "FeedforwardSignal.from_array(values, T_u=...)"
        )
    delay = (
        signal.input_delay if input_delay is None else input_delay_value(input_delay, "input_delay")
    )
    if delay:
        continuous = as_plant(plant)
        if isinstance(signal, ClockAlignedSignal):  # reported on its clock grid
            return _on_the_clock_grid(continuous, signal, delay, x0, t_eval, intersample)
        # the same motion on the plant's grid times + delay, undelayed
        shifted, x0 = plant_side(continuous, signal, delay, x0)
        return simulate(
            continuous, shifted, x0=x0, t_eval=t_eval, intersample=intersample, input_delay=0.0
        )
    input_names, output_names, state_names = checked.labels
    names = (state_names, input_names, output_names)
    if signal.n_inputs != m:
        raise DimensionError(
            f"signal has {signal.n_inputs} inputs but the plant has {m} ({list(names[1])})"
        )
    x0 = _initial_state(x0, n)
    if isinstance(intersample, bool) or not isinstance(intersample, Integral):
        raise MRFFTypeError(
            f"intersample must be an integer number of points per T_u, got {intersample!r} "
            f"({type(intersample).__name__})"
        )
    intersample = int(intersample)
    if intersample < 0:
        raise ParameterError(f"intersample must be >= 0 points per T_u, got {intersample}")
    if intersample and t_eval is not None:
        raise ParameterError(
            "give either t_eval or intersample, not both: t_eval lists instants, intersample "
            "asks for a uniform grid inside every hold interval"
        )
    if t_eval is not None:
        t_eval = times_array(numeric_array(t_eval, "t_eval"), "t_eval")
    K = signal.n_samples
    _check_memory(K, intersample, 0 if t_eval is None else t_eval.size, n, m, p)

    T_u = signal.T_u
    u = np.asarray(signal.values)
    t_start = float(signal.times[0])
    after_end = signal.value_after_end
    # BLAS threads only matter for big products: a short run skips the limit's cost (its
    # products are far below the sizes at which BLAS starts threads)
    points = K + 1 + K * intersample + (0 if t_eval is None else t_eval.size)
    with blas_limit(points * (n + m) ** 2):
        Phi, Gamma = _zoh(A, B, T_u)
        with np.errstate(over="ignore", invalid="ignore"):  # reported below, as one warning
            # states and outputs from the same chunk-sized operands (no pass over the
            # states for C x + D u; with D = 0 no D work at all)
            states, outputs, finite = propagate_observed(Phi, Gamma, C, D, u, x0, after_end)
            times = _sample_times(K + 1, t_start, T_u)
            extra_times = extra_states = extra_outputs = None
            if intersample:
                extra_times, extra_states, extra_outputs = _uniform_intersample(
                    A, B, C, D, states, u, t_start, T_u, intersample
                )
            elif t_eval is not None:
                held = np.vstack([u, after_end])  # the input at t_K: after_end
                extra_times, extra_states, extra_outputs = _at_instants(
                    A, B, C, D, states, held, t_start, T_u, t_eval
                )
    if not finite or extra_times is not None:
        _warn_if_not_finite(times, states, outputs, extra_times, extra_states, extra_outputs)

    return _result(names, signal, times, states, outputs, extra_times, extra_states, extra_outputs)


#: ``(Phi, Gamma)`` of recent ``(A, B, T_u)``, keyed by their bytes: repeated simulations
#: of one plant skip the matrix exponential.
_ZOH_CACHE_ENTRIES = 16
_ZOH_CACHE_SIZE = 4096  # entries of A and B
_ZOH_CACHE = Memo(_ZOH_CACHE_ENTRIES)  # forgotten by mrff.numerics.staircase.clear_memos


def _zoh(A: np.ndarray, B: np.ndarray, T_u: float) -> tuple[np.ndarray, np.ndarray]:
    """``zoh_matrices(A, B, T_u)`` (read-only, cached), refused when not finite."""
    key = (A.shape, B.shape, float(T_u), A.tobytes(), B.tobytes())
    found = _ZOH_CACHE.get(key)
    if found is not None:
        return found
    # expm's LAPACK calls start BLAS threads even at this size: one thread (a short run
    # skips the limit around the rest of simulate, not here)
    with one_blas_thread(), np.errstate(over="ignore", invalid="ignore"):  # refused below
        Phi, Gamma = zoh_matrices(A, B, T_u)
    if not (np.all(np.isfinite(Phi)) and np.all(np.isfinite(Gamma))):
        raise NonFiniteError(
            f"the ZOH matrices expm(A T_u) over T_u = {T_u:g} s are not finite "
            f"(||A|| T_u = {np.linalg.norm(A, 1) * T_u:.3g}): the plant grows beyond "
            "double precision within one hold period; use a shorter T_u"
        )
    found = (read_only(np.ascontiguousarray(Phi)), read_only(np.ascontiguousarray(Gamma)))
    if A.size + B.size <= _ZOH_CACHE_SIZE:  # small plants, where expm is the main cost
        _ZOH_CACHE.put(key, found)
    return found


#: Instants computed per step of :func:`_sample_times` (a few hundred KB, in the cache).
_TIMES_CHUNK = 32768


def _sample_times(count: int, t_start: float, T_u: float) -> np.ndarray:
    """``t_start + k T_u`` for ``k = 0..count-1``, rounded as ``float(k) * T_u + t_start``,
    written once, chunk by chunk (no full-size temporary, no second pass). Adding a start
    of zero changes no instant (``x + 0.0 == x``, also for ``-0.0``), so it is skipped."""
    shifted = t_start != 0.0
    if count <= _TIMES_CHUNK:
        times = np.arange(count, dtype=float)
        times *= T_u
        if shifted:
            times += t_start
        return times
    times = np.empty(count)
    counting = np.arange(_TIMES_CHUNK, dtype=float)  # k of the chunk: exact integers
    for first in range(0, count, _TIMES_CHUNK):
        part = times[first : first + _TIMES_CHUNK]
        size = part.size
        np.multiply(counting[:size], T_u, out=part)
        if shifted:
            part += t_start
        counting += _TIMES_CHUNK  # exact below 2^53
    return times


def _on_the_clock_grid(plant, signal, delay, x0, t_eval, intersample) -> SimulationResult:
    """:func:`simulate` of a delayed :class:`~mrff.numerics.delay.ClockAlignedSignal`,
    reported on its own issue instants ``times`` (the clock grid, whose ``times[::N]`` are
    the reference's frame instants), ``intersample`` points inside ``[times[k],
    times[k + 1])`` and ``t_eval`` in ``[times[0], times[K]]``.

    The motion is computed on the plant's side (the undelayed recursion on
    ``times + delay``, as for any delayed signal); an instant ``t`` of the clock grid is
    then reached exactly from the last plant-side instant ``s <= t``,
    ``x(t) = Phi(t - s) x(s) + Gamma(t - s) u``, or, before the first value arrives, by the
    free motion ``expm(A (t - times[0])) x0``. ``inputs[k]`` is issued at ``times[k]`` and
    acts on ``[times[k] + delay, times[k + 1] + delay)``; ``outputs`` use the input the
    plant receives.
    """
    A, B, C, D = plant_matrices(plant)
    n, m = B.shape
    x0 = _initial_state(x0, n)
    shifted, moved = plant_side(plant, signal, delay, x0)
    on_plant_side = simulate(plant, shifted, x0=moved, input_delay=0.0)  # checks m, memory
    if isinstance(intersample, bool) or not isinstance(intersample, Integral):
        raise MRFFTypeError(
            f"intersample must be an integer number of points per T_u, got {intersample!r} "
            f"({type(intersample).__name__})"
        )
    if intersample < 0:
        raise ParameterError(f"intersample must be >= 0 points per T_u, got {intersample}")
    if intersample and t_eval is not None:
        raise ParameterError(
            "give either t_eval or intersample, not both: t_eval lists instants, intersample "
            "asks for a uniform grid inside every hold interval"
        )
    T_u, K, start = signal.T_u, signal.n_samples, signal.start
    whole, theta = split_delay(delay, T_u)
    p = np.asarray(on_plant_side.states)
    u = np.vstack([np.asarray(signal.values), signal.value_after_end])  # after_end rule
    _check_memory(K, int(intersample), 0 if t_eval is None else np.size(t_eval), n, m, C.shape[0])

    def at(k: np.ndarray, a: np.ndarray, absolute: np.ndarray | None = None):
        """States, received inputs at ``start + k T_u + a`` (``0 <= a < T_u``)."""
        # plant-side sample i with start + delay + i T_u <= t: offset a - theta (+ T_u)
        late = a >= theta
        i = np.where(late, k - whole, k - whole - 1)
        offset = np.where(late, a - theta, a - theta + T_u)
        states = np.zeros((k.size, n))
        received = np.where((i >= 0)[:, None], u[np.clip(i, 0, K)], 0.0)  # row K: after end
        free = i < 0
        since = k * T_u + a if absolute is None else absolute - start
        for values, rows, use in ((offset, ~free, True), (since, free, np.any(x0))):
            if not (use and rows.any()):
                continue
            unique, inverse = np.unique(values[rows], return_inverse=True)
            Phis, Gammas = _zoh_batch(A, B, unique)
            selected = np.flatnonzero(rows)
            for j in range(unique.size):
                where = selected[inverse.reshape(-1) == j]
                if values is offset:
                    states[where] = p[i[where]] @ Phis[j].T + u[i[where]] @ Gammas[j].T
                else:
                    states[where] = x0[None, :] @ Phis[j].T
        return states, received

    with np.errstate(over="ignore", invalid="ignore"):
        k = np.arange(K + 1)
        states, received = at(k, np.zeros(K + 1))
        outputs = states @ C.T + received @ D.T
        times = start + k * T_u
        extra_times = extra_states = extra_outputs = None
        if intersample:
            q = int(intersample)
            steps = np.repeat(np.arange(K), q)
            a = np.tile(np.arange(1, q + 1) * (T_u / (q + 1)), K)
            extra_times = start + steps * T_u + a
            extra_states, extra_received = at(steps, a)
        elif t_eval is not None:
            extra_times = times_array(numeric_array(t_eval, "t_eval"), "t_eval")
            outside = (extra_times < start) | (extra_times > times[-1])
            if np.any(outside):
                raise ParameterError(
                    f"t_eval has instants outside the simulated span [{start:g}, "
                    f"{times[-1]:g}] s, e.g. {extra_times[outside][0]:g} s; give instants "
                    "between the signal's start and end"
                )
            steps = np.clip(sample_index(extra_times, start, T_u), 0, K)
            a = np.clip(extra_times - (start + steps * T_u), 0.0, None)
            extra_states, extra_received = at(steps, a, extra_times)
        if extra_times is not None:
            extra_outputs = extra_states @ C.T + extra_received @ D.T
    _warn_if_not_finite(times, states, outputs, extra_times, extra_states, extra_outputs)
    return _result(plant, signal, times, states, outputs, extra_times, extra_states, extra_outputs)


def _result(plant, signal, times, states, outputs, extra_times, extra_states, extra_outputs):
    """The :class:`SimulationResult` of ``signal`` on ``plant`` (arrays frozen in place; the
    inputs are the signal's own read-only values). ``plant`` may be given as its
    ``(state, input, output)`` names."""
    if isinstance(plant, tuple):
        state_names, input_names, output_names = plant
    else:
        state_names = tuple(plant.state_labels)
        input_names = tuple(plant.input_labels)
        output_names = tuple(plant.output_labels)
    return SimulationResult(
        times=_freeze(times),
        states=_freeze(states),
        outputs=_freeze(outputs),
        inputs=np.asarray(signal.values),
        T_u=signal.T_u,
        samples_per_frame=signal.samples_per_frame,
        state_names=state_names,
        input_names=input_names,
        output_names=output_names,
        intersample_times=_freeze(extra_times),
        intersample_states=_freeze(extra_states),
        intersample_outputs=_freeze(extra_outputs),
        after_end=signal.after_end,
    )


def _initial_state(x0, n: int) -> np.ndarray:
    """``x0`` as a float array of shape ``(n,)``, zero when not given."""
    if x0 is None:
        return np.zeros(n)
    x0 = numeric_array(x0, "x0")
    if x0.ndim > 1 and x0.size != n:
        raise DimensionError(
            f"x0 has {x0.size} entries (shape {x0.shape}) but the plant has {n} states; give "
            f"a 1-D array of shape ({n},)"
        )
    if x0.ndim > 1:
        raise DimensionError(
            f"x0 must be a 1-D array of shape ({n},), one entry per state, got shape {x0.shape}"
        )
    x0 = x0.reshape(-1)
    if x0.shape != (n,):
        raise DimensionError(
            f"x0 has {x0.size} entries but the plant has {n} states; give a 1-D array of "
            f"shape ({n},)"
        )
    return x0


def _check_memory(K: int, intersample: int, instants: int, n: int, m: int, p: int) -> None:
    """Refuse, before allocating, a simulation estimated above :data:`MEMORY_LIMIT_BYTES`.

    The estimate counts 8-byte floats: the recursion's arrays and the result (about
    ``3 n + p + 2 m`` per sample), the intersample grid (``3 n + m + p + 2`` per point:
    states, two products of that size, inputs, outputs, times) and, for ``t_eval``, the
    batch of matrix exponentials (``8 (n + m)^2`` per instant, expm's work space included).
    """
    per_sample = 3 * n + p + 2 * m
    grid_points = K * intersample
    per_point = 3 * n + m + p + 2
    per_instant = 8 * (n + m) ** 2 + 2 * n + m + p
    estimate = 8 * (K * per_sample + grid_points * per_point + instants * per_instant)
    if estimate <= MEMORY_LIMIT_BYTES:
        return
    if intersample:
        what = (
            f"{K} samples x intersample = {intersample} points ({grid_points:.3g} instants, "
            f"n = {n} states, p = {p} outputs, m = {m} inputs, 8 bytes each)"
        )
        advice = "lower intersample, or pass only the instants you need as t_eval"
    elif instants:
        what = f"{instants} t_eval instants (a matrix exponential of size {n + m} each)"
        advice = "pass fewer t_eval instants, or a few at a time"
    else:
        what = f"{K} samples of {n} states and {p} outputs"
        advice = "simulate the signal in shorter pieces (x0 = the last state of the previous)"
    raise ParameterError(
        f"simulate would need about {estimate / 1e9:.3g} GB for {what}, above the limit of "
        f"{MEMORY_LIMIT_BYTES / 1e9:.3g} GB (MEMORY_LIMIT_BYTES of the module mrff.simulate, "
        f"which keeps a simulation within a workstation's memory); {advice}"
    )


def _uniform_intersample(A, B, C, D, states, u, t_start: float, T_u: float, q: int):
    """Times, states and outputs at ``t_k + j T_u / (q + 1)``, ``j = 1..q``, every ``k``."""
    n, m = B.shape
    K = u.shape[0]
    offsets = np.arange(1, q + 1) * (T_u / (q + 1))
    Phis, Gammas = _zoh_batch(A, B, offsets)  # (q, n, n), (q, n, m)
    # (K, q, n): Phi(tau_j) x[k] + Gamma(tau_j) u[k] for every k and j at once
    Phis_T = Phis.reshape(-1, n).T
    Gammas_T = Gammas.reshape(-1, m).T
    extra_states = (states[:-1] @ Phis_T + u @ Gammas_T).reshape(K * q, n)
    extra_inputs = np.repeat(u, q, axis=0)
    steps = np.arange(K)[:, None] + np.arange(1, q + 1)[None, :] / (q + 1)
    extra_times = (t_start + steps * T_u).reshape(-1)
    extra_outputs = extra_states @ C.T + extra_inputs @ D.T
    return extra_times, extra_states, extra_outputs


def _at_instants(A, B, C, D, states, held, t_start: float, T_u: float, t_eval: np.ndarray):
    """Times, states and outputs at the instants ``t_eval`` inside the simulated span."""
    K = held.shape[0] - 1
    end = t_start + K * T_u
    outside = (t_eval < t_start) | (t_eval > end)
    if np.any(outside):
        raise ParameterError(
            f"t_eval has instants outside the simulated span [{t_start:g}, {end:g}] s, "
            f"e.g. {t_eval[outside][0]:g} s; give instants between the signal's start and end"
        )
    k = np.clip(sample_index(t_eval, t_start, T_u), 0, K)
    offsets = t_eval - (t_start + k * T_u)
    Phis, Gammas = _zoh_batch(A, B, offsets)
    extra_inputs = held[k]
    extra_states = np.einsum("kij,kj->ki", Phis, states[k]) + np.einsum(
        "kij,kj->ki", Gammas, extra_inputs
    )
    extra_outputs = extra_states @ C.T + extra_inputs @ D.T
    return t_eval, extra_states, extra_outputs


def _first_not_finite(times: np.ndarray, *arrays: np.ndarray) -> float | None:
    """The earliest instant at which a row of any of ``arrays`` is not finite, or None."""
    bad = np.zeros(times.shape, dtype=bool)
    for array in arrays:
        bad |= ~np.isfinite(array).all(axis=1)
    return float(times[bad].min()) if bad.any() else None


def _warn_if_not_finite(times, states, outputs, extra_times, extra_states, extra_outputs):
    """Warn (never return NaN silently) when the simulated trajectory overflows."""
    first = _first_not_finite(times, states, outputs)
    if extra_times is not None and extra_times.size:
        between = _first_not_finite(extra_times, extra_states, extra_outputs)
        first = between if first is None else first if between is None else min(first, between)
    if first is None:
        return
    warnings.warn(
        f"the simulated state overflows double precision at t = {first:.6g} s (the signal "
        f"spans [{times[0]:.6g}, {times[-1]:.6g}] s): the plant is unstable over this horizon, "
        "and states and outputs are infinite or NaN from that instant on; simulate a shorter "
        "signal, or stabilize the plant with feedback",
        SimulationOverflowWarning,
        stacklevel=3,
    )


@overload
def _freeze(array: np.ndarray) -> np.ndarray: ...
@overload
def _freeze(array: None) -> None: ...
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
    with one_blas_thread():  # expm's LAPACK calls start BLAS threads even at this size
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

    def __setstate__(self, state: dict) -> None:
        """Unpickle with the arrays read-only again (pickle does not keep the flag)."""
        _restore_frozen(self, state)

    def _columns(self) -> list[tuple[str, np.ndarray]]:
        columns = [("frame", self.frame), ("sample", self.sample)]
        if self.intersample is not None:
            columns.append(("intersample", self.intersample))
        return columns

    def __repr__(self) -> str:
        """Errors per output, 3 digits (the exact values are in the attributes)."""
        parts = [f"outputs={list(self.output_names)}"]
        parts += [
            f"{name}=[{', '.join(f'{value:.3g}' for value in values)}]"
            for name, values in self._columns()
        ]
        if self.scale is not None:
            parts.append("relative to the stroke")
        return f"TrackingErrors({', '.join(parts)})"

    def _repr_html_(self) -> str:
        """A table for notebooks: one row per output, one column per set of instants."""
        kind = "relative to each output's stroke" if self.scale is not None else "absolute"
        columns = self._columns()
        return _html_table(
            f"Largest tracking error |y_d - y| per output ({kind})",
            ("output", *(f"{name} instants" for name, _ in columns)),
            [
                (name, *(f"{values[j]:.3g}" for _, values in columns))
                for j, name in enumerate(self.output_names)
            ],
        )

    def relative(self, stroke=None) -> TrackingErrors:
        """The same errors divided by the stroke of each output.

        Parameters
        ----------
        stroke : float or array_like of shape (p,), optional
            Move length of each output in its unit, ``>= 0``; by default the one of the
            reference the errors were computed against (``|final - initial|``).

        Returns
        -------
        TrackingErrors
            Errors divided by ``stroke``. An output with zero stroke (an axis held still)
            has no relative error: its entries are NaN, on purpose; its absolute error
            stays in this object.

        Raises
        ------
        ParameterError
            If the errors are already relative, no stroke is known, or a stroke is negative.
        DimensionError
            If ``stroke`` has neither one entry nor one per output.
        MRFFTypeError, NonFiniteError
            If ``stroke`` is not real numbers, or holds NaN or infinity.
        """
        if self.scale is not None:
            raise ParameterError("these errors are already relative; call relative() once")
        if stroke is None:
            if self.stroke is None:
                raise ParameterError("give the stroke: these errors carry no reference stroke")
            stroke = self.stroke
        stroke = numeric_array(stroke, "stroke").reshape(-1)
        if stroke.size == 1:
            stroke = np.full(len(self.output_names), float(stroke[0]))
        if stroke.size != len(self.output_names):
            raise DimensionError(
                f"stroke has {stroke.size} entries for {len(self.output_names)} outputs "
                f"{self.output_names}; give one per output or a single number"
            )
        if np.any(stroke < 0.0):
            raise ParameterError(
                f"stroke must be >= 0 for every output (a move length), got {stroke}"
            )
        held_still = stroke == 0.0
        divisor = np.where(held_still, 1.0, stroke)

        def divided(errors: np.ndarray) -> np.ndarray:
            return read_only(np.where(held_still, np.nan, errors / divisor))

        return TrackingErrors(
            output_names=self.output_names,
            frame=divided(self.frame),
            sample=divided(self.sample),
            intersample=None if self.intersample is None else divided(self.intersample),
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
        The desired outputs ``y_d(t)``, evaluated exactly at the simulated instants; its
        outputs are matched to the simulation's by name
        (:func:`mrff.reference.match_outputs`: reordered when the names are a
        permutation, positional when either side has default names ``y[i]``).
    output_names : sequence of str, optional
        Names for the report; the simulation's output names by default.

    Returns
    -------
    TrackingErrors
        Absolute errors; ``.relative()`` divides by the reference's stroke.

    Raises
    ------
    MRFFTypeError
        If ``result`` is not a :class:`SimulationResult`, ``reference`` not a
        :class:`~mrff.reference.Reference`, or ``output_names`` not a sequence of str.
    DimensionError
        If the reference has another number of outputs than the simulation, or the number
        of ``output_names`` differs from it.
    NameMismatchError
        If the reference's output names are not those of the simulation.
    NonFiniteError
        If the simulation overflowed (see :class:`~mrff.errors.SimulationOverflowWarning`):
        errors of an infinite or NaN trajectory mean nothing.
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
    reference = match_outputs(reference, result.output_names)
    names = result.output_names
    if output_names is not None:
        names = signal_names(output_names, p, "output_names", "y")
    outputs = result.outputs
    overflow = None
    if not (np.isfinite(outputs.max(initial=0.0)) and np.isfinite(outputs.min(initial=0.0))):
        overflow = _first_not_finite(result.times, outputs)  # max and min propagate NaN
    if result.intersample_times is not None and result.intersample_times.size:
        between = _first_not_finite(result.intersample_times, result.intersample_outputs)  # type: ignore[arg-type]
        if between is not None and (overflow is None or between < overflow):
            overflow = between
    if overflow is not None:
        raise NonFiniteError(
            f"the simulated outputs are not finite from t = {overflow:.6g} s on (the plant "
            "overflowed double precision): tracking errors need a finite simulation; "
            "simulate a shorter signal"
        )
    # the simulated instants are finite and 1-D: the reference's values there directly
    # (kept with the reference for the next simulation on the same grid)
    errors = reference._values_at(result.times) - outputs
    np.abs(errors, out=errors)
    N = result.samples_per_frame
    intersample = None
    if result.intersample_times is not None and result.intersample_times.size:
        extra = np.abs(reference(result.intersample_times) - result.intersample_outputs)
        intersample = _freeze(extra.max(axis=0))
    bernstein = reference._bernstein  # initial value: first coefficient, final: last
    stroke = np.abs(bernstein[-1, -1] - bernstein[0, 0])
    return TrackingErrors(
        output_names=names,
        frame=_freeze(errors[::N].max(axis=0)),
        sample=_freeze(errors.max(axis=0)),
        intersample=intersample,
        stroke=_freeze(stroke),
    )


def _html_table(caption: str, header: Sequence[str], rows) -> str:
    """A small HTML table (notebook reprs); every cell is escaped."""
    cells = "".join(f"<th>{html.escape(str(cell))}</th>" for cell in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(cell))}</td>" for cell in row) + "</tr>"
        for row in rows
    )
    return (
        f"<table><caption>{html.escape(caption)}</caption>"
        f"<thead><tr>{cells}</tr></thead><tbody>{body}</tbody></table>"
    )
