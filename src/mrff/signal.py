"""Zero-order-held input signals at the fast period ``T_u``.

A :class:`FeedforwardSignal` is what the multirate feedforward produces and what
:func:`mrff.simulate` consumes: values held constant on ``[t_k, t_k + T_u)``, with the
instants derived from integers, ``t_k = t_0 + k T_u``. Outside ``[t_0, t_K)`` the signal is
zero.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Integral

import numpy as np

from mrff._validate import finite_array, finite_scalar, positive_scalar, read_only, times_array
from mrff.errors import DimensionError, FrameError, MRFFTypeError, ParameterError

__all__ = ["FeedforwardSignal", "sample_index"]


def sample_index(t: np.ndarray, t0: float, period: float) -> np.ndarray:
    """Integer ``k`` with ``t0 + k * period <= t < t0 + (k + 1) * period`` for each ``t``.

    The floor of ``(t - t0) / period`` is corrected by comparing ``t`` with the instants
    computed exactly as everywhere else (``t0 + k * period``), so an instant that is a
    sample instant maps to its own sample, never to the previous one.
    """
    k = np.floor((t - t0) / period).astype(np.int64)
    k = np.where(t < t0 + k * period, k - 1, k)
    return np.where(t >= t0 + (k + 1) * period, k + 1, k)


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise MRFFTypeError(f"{name} must be an integer, got {type(value).__name__}")
    if value < 1:
        raise ParameterError(f"{name} must be a positive integer, got {value}")
    return int(value)


@dataclass(frozen=True)
class FeedforwardSignal:
    """A multi-input signal held constant over each fast period ``T_u``.

    Parameters
    ----------
    times : array_like of shape (K,)
        Hold instants in s: ``times[k] = times[0] + k T_u``. ``times[0]`` is a frame
        instant. They are checked against that grid (to ``1e-9 T_u``) and then replaced by
        the grid itself, so every instant is derived from its integer index.
    values : array_like of shape (K, m)
        ``values[k]`` is held on ``[times[k], times[k] + T_u)``; units of the plant's
        inputs (N, N m, ...). A 1-D array is one input.
    T_u : float
        Hold (input) period in s, > 0.
    samples_per_frame : int
        ``N``: the frame period is ``T_f = N T_u`` and the frame instants are
        ``times[::N]`` (eq. 49).
    input_names : sequence of str, optional
        One name per input, ``u[l]`` by default.

    Notes
    -----
    The arrays are copied and made read-only. The signal is zero before ``times[0]`` and
    from ``times[0] + K T_u`` on; :meth:`__call__` evaluates it anywhere.

    Raises
    ------
    DimensionError
        If ``values`` does not have one row per instant, or there are no instants.
    FrameError
        If ``times`` is not the uniform grid ``times[0] + k T_u``.
    ParameterError, NonFiniteError
        For a non-positive or non-finite ``T_u`` or a non-positive ``samples_per_frame``.
    """

    times: np.ndarray
    values: np.ndarray = field(repr=False)
    T_u: float
    samples_per_frame: int = 1
    input_names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        T_u = positive_scalar(self.T_u, "T_u", unit="s")
        N = _positive_int(self.samples_per_frame, "samples_per_frame")
        times = times_array(self.times, "times")
        values = finite_array(self.values, "values")
        if values.ndim == 1:
            values = values[:, None]
        if values.ndim != 2:
            raise DimensionError(f"values must be 2-D (K, m), got shape {values.shape}")
        if times.size == 0:
            raise DimensionError("times is empty: a signal needs at least one held value")
        if values.shape[0] != times.size or values.shape[1] == 0:
            raise DimensionError(
                f"values has shape {values.shape} but should be ({times.size}, m) with m >= 1: "
                "one row per instant in times"
            )
        grid = times[0] + np.arange(times.size) * T_u
        deviation = np.abs(times - grid).max()
        if deviation > 1e-9 * T_u:
            raise FrameError(
                f"times must be the uniform grid times[0] + k T_u with T_u = {T_u:g} s; they "
                f"deviate from it by up to {deviation:.3g} s"
            )
        m = values.shape[1]
        if self.input_names is None:
            names = tuple(f"u[{l}]" for l in range(m))
        else:
            names = tuple(str(name) for name in self.input_names)
        if len(names) != m:
            raise DimensionError(f"{len(names)} input_names given for {m} inputs")
        object.__setattr__(self, "T_u", T_u)
        object.__setattr__(self, "samples_per_frame", N)
        # grid and values are fresh arrays (finite_array copies): freeze them in place
        # rather than copying again, which costs ~10 ms per 10^6 samples
        grid.setflags(write=False)
        values.setflags(write=False)
        object.__setattr__(self, "times", grid)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "input_names", names)

    @classmethod
    def from_array(
        cls,
        values,
        *,
        T_u: float,
        t0: float = 0.0,
        samples_per_frame: int = 1,
        input_names: Sequence[str] | None = None,
    ) -> FeedforwardSignal:
        """Build a signal from its values, starting at ``t0``: ``times = t0 + k T_u``.

        Parameters
        ----------
        values : array_like of shape (K, m) or (K,)
            Held values, one row per fast period.
        T_u : float
            Hold period in s, > 0.
        t0 : float
            First instant (a frame instant) in s.
        samples_per_frame : int
            ``N`` with ``T_f = N T_u``.
        input_names : sequence of str, optional
            Input names.
        """
        T_u = positive_scalar(T_u, "T_u", unit="s")
        t0 = finite_scalar(t0, "t0")
        values = finite_array(values, "values")
        count = values.shape[0] if values.ndim >= 1 else 0
        return cls(
            times=t0 + np.arange(count) * T_u,
            values=values,
            T_u=T_u,
            samples_per_frame=samples_per_frame,
            input_names=None if input_names is None else tuple(input_names),
        )

    @classmethod
    def _on_grid(
        cls,
        values: np.ndarray,
        *,
        T_u: float,
        t0: float,
        samples_per_frame: int,
        input_names: tuple[str, ...],
    ) -> FeedforwardSignal:
        """Internal constructor for values mrff has just computed (finite, shape (K, m),
        names checked): the instants are built on the grid, nothing is re-validated, and
        ``values`` is frozen in place (the caller must not keep a writable reference)."""
        signal = object.__new__(cls)
        times = t0 + np.arange(values.shape[0]) * T_u
        times.setflags(write=False)
        values.setflags(write=False)
        object.__setattr__(signal, "times", times)
        object.__setattr__(signal, "values", values)
        object.__setattr__(signal, "T_u", float(T_u))
        object.__setattr__(signal, "samples_per_frame", int(samples_per_frame))
        object.__setattr__(signal, "input_names", tuple(input_names))
        return signal

    # ---- derived quantities ---------------------------------------------------------
    @property
    def T_f(self) -> float:
        """Frame period ``N T_u`` in s (eq. 49)."""
        return self.samples_per_frame * self.T_u

    @property
    def n_inputs(self) -> int:
        """``m``, the number of inputs."""
        return self.values.shape[1]

    @property
    def n_samples(self) -> int:
        """``K``, the number of held values."""
        return self.values.shape[0]

    @property
    def start(self) -> float:
        """``times[0]`` in s."""
        return float(self.times[0])

    @property
    def end(self) -> float:
        """``times[0] + K T_u`` in s: the end of the last hold interval."""
        return float(self.times[0] + self.n_samples * self.T_u)

    @property
    def frame_times(self) -> np.ndarray:
        """The frame instants ``times[::N]``, shape ``(ceil(K / N),)``."""
        return read_only(self.times[:: self.samples_per_frame])

    def __call__(self, t) -> np.ndarray:
        """The held value at instants ``t``: shape ``(len(t), m)``, zero outside the signal.

        At a hold instant ``t_k`` the value is ``values[k]`` (the hold is right-continuous).
        """
        t = times_array(t)
        k = sample_index(t, float(self.times[0]), self.T_u)
        inside = (k >= 0) & (k < self.n_samples)
        result = np.zeros((t.size, self.n_inputs))
        result[inside] = self.values[k[inside]]
        return result

    def __len__(self) -> int:
        return self.n_samples
