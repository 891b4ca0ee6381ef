"""Reference trajectories: piecewise-polynomial multi-output signals.

A :class:`Reference` is defined for all real t. Between its first and last break point it
is a piecewise polynomial (a scipy ``PPoly`` underneath); before the first break point it
holds its initial value and after the last one its final value. Derivatives are exact and
analytic, of any order. All series are time-major: ``reference(t)`` has shape
``(len(t), p)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from math import comb

import numpy as np
import scipy.interpolate

from mrff._validate import finite_array, finite_scalar, positive_scalar, read_only, times_array
from mrff.errors import DimensionError, MRFFTypeError, ParameterError

__all__ = ["Reference", "point_to_point", "rest_to_rest_polynomial"]


def _default_names(count: int) -> tuple[str, ...]:
    return tuple(f"y[{i}]" for i in range(count))


class Reference:
    """A piecewise-polynomial reference ``y_d(t)`` for ``p`` outputs.

    Build one with :func:`point_to_point`, :meth:`from_ppoly` or :meth:`stack`.

    Parameters
    ----------
    breakpoints : array_like of shape (K + 1,)
        Strictly increasing break points in s.
    coefficients : array_like of shape (d + 1, K, p)
        Coefficients of each piece in scipy ``PPoly`` order: highest power first, in the
        local variable ``t - breakpoints[j]``.
    names : sequence of str, optional
        Output names, ``y[i]`` by default.
    """

    def __init__(self, breakpoints, coefficients, *, names: Sequence[str] | None = None):
        breakpoints = finite_array(breakpoints, "breakpoints", ndim=1)
        coefficients = finite_array(coefficients, "coefficients")
        if coefficients.ndim == 2:
            coefficients = coefficients[:, :, None]
        if breakpoints.size < 2:
            raise DimensionError("a reference needs at least two break points")
        if np.any(np.diff(breakpoints) <= 0.0):
            raise ParameterError("breakpoints must be strictly increasing")
        if coefficients.ndim != 3 or coefficients.shape[1] != breakpoints.size - 1:
            raise DimensionError(
                f"coefficients have shape {coefficients.shape} but should be "
                f"(degree + 1, {breakpoints.size - 1}, p)"
            )
        p = coefficients.shape[2]
        names = _default_names(p) if names is None else tuple(str(name) for name in names)
        if len(names) != p:
            raise DimensionError(f"{len(names)} names given for a reference with {p} outputs")
        self._ppoly = scipy.interpolate.PPoly(coefficients, breakpoints, extrapolate=False)
        self._names = names
        self._continuity = _continuity(self._ppoly)

    # ---- construction -------------------------------------------------------------
    @classmethod
    def from_ppoly(cls, ppoly, *, names: Sequence[str] | None = None) -> Reference:
        """Wrap a scipy ``PPoly`` (or ``BPoly``) whose values are scalars or 1-D vectors.

        The reference holds the polynomial's value at its first break point before it and
        at its last break point after it.
        """
        if isinstance(ppoly, scipy.interpolate.BPoly):
            ppoly = scipy.interpolate.PPoly.from_bernstein_basis(ppoly)
        if not isinstance(ppoly, scipy.interpolate.PPoly):
            raise MRFFTypeError(f"ppoly must be a scipy PPoly or BPoly, got {type(ppoly).__name__}")
        coefficients = np.asarray(ppoly.c)
        if coefficients.ndim > 3:
            raise DimensionError("ppoly values must be scalars or 1-D vectors")
        return cls(ppoly.x, coefficients, names=names)

    @classmethod
    def stack(
        cls, references: Sequence[Reference], *, names: Sequence[str] | None = None
    ) -> Reference:
        """Stack references output-wise, on the union of their break points."""
        references = list(references)
        if not references or not all(isinstance(ref, Reference) for ref in references):
            raise MRFFTypeError("stack needs a non-empty sequence of Reference objects")
        breakpoints = np.unique(np.concatenate([ref.breakpoints for ref in references]))
        degree = max(ref.degree for ref in references)
        blocks = [ref._coefficients_on(breakpoints, degree) for ref in references]
        if names is None:
            names = [name for ref in references for name in ref.names]
            if len(set(names)) != len(names):
                names = None  # clashing names (e.g. two default "y[0]"): renumber
        return cls(breakpoints, np.concatenate(blocks, axis=2), names=names)

    def _coefficients_on(self, breakpoints: np.ndarray, degree: int) -> np.ndarray:
        """Coefficients of this reference on a finer set of break points (Taylor shift)."""
        left = breakpoints[:-1]
        coefficients = np.zeros((degree + 1, left.size, self.n_outputs))
        factorial = 1.0
        for order in range(degree + 1):
            if order > 0:
                factorial *= order
            coefficients[degree - order] = self._evaluate_right(left, order) / factorial
        return coefficients

    # ---- evaluation -------------------------------------------------------------
    def _evaluate_right(self, t: np.ndarray, derivative: int) -> np.ndarray:
        """Right-continuous evaluation (the value of the piece that starts at t)."""
        start, end = self.start, self.end
        inside = (t >= start) & (t < end)
        result = np.zeros((t.size, self.n_outputs))
        if np.any(inside):
            result[inside] = self._ppoly(t[inside], nu=derivative)
        if derivative == 0:
            result[t < start] = self._ppoly(np.array([start]))[0]
            result[t >= end] = self.final_value
        return result

    def __call__(self, t, derivative: int = 0) -> np.ndarray:
        """Evaluate the reference or its exact derivative.

        Parameters
        ----------
        t : float or array_like of shape (K,)
            Instants in s.
        derivative : int
            Derivative order, >= 0.

        Returns
        -------
        ndarray of shape (K, p)
            Time-major values; at a break point, the value of the piece to its right
            (the last break point belongs to the held final value).
        """
        t = times_array(t)
        if (
            isinstance(derivative, bool)
            or not isinstance(derivative, (int, np.integer))
            or derivative < 0
        ):
            raise ParameterError(f"derivative must be a non-negative integer, got {derivative!r}")
        return self._evaluate_right(t, int(derivative))

    def derivatives_at(self, t: float, count: int, *, side: str = "right") -> np.ndarray:
        """Derivatives 0..count-1 at one instant, shape ``(count, p)``; ``side`` picks the
        one-sided limit at a break point (``"left"`` or ``"right"``)."""
        t = finite_scalar(t, "t")
        if side not in ("left", "right"):
            raise ParameterError(f"side must be 'left' or 'right', got {side!r}")
        values = np.zeros((count, self.n_outputs))
        index = self._piece_index(t, side)
        if index is None:
            values[0] = self.initial_value if t <= self.start else self.final_value
            return values
        local = t - self.breakpoints[index]
        coefficients = self.coefficients[:, index, :]
        for order in range(count):
            values[order] = _polyval_derivative(coefficients, local, order)
        return values

    def _piece_index(self, t: float, side: str) -> int | None:
        x = self.breakpoints
        if side == "right":
            if t < x[0] or t >= x[-1]:
                return None
            return int(np.searchsorted(x, t, side="right") - 1)
        if t <= x[0] or t > x[-1]:
            return None
        return int(np.searchsorted(x, t, side="left") - 1)

    # ---- properties -------------------------------------------------------------
    @property
    def ppoly(self) -> scipy.interpolate.PPoly:
        """The scipy ``PPoly`` between the first and last break points."""
        return self._ppoly

    @property
    def breakpoints(self) -> np.ndarray:
        """Break points in s, shape ``(K + 1,)``."""
        return read_only(self._ppoly.x)

    @property
    def coefficients(self) -> np.ndarray:
        """Piece coefficients, shape ``(degree + 1, K, p)``, highest power first."""
        return read_only(self._ppoly.c)

    @property
    def degree(self) -> int:
        return self._ppoly.c.shape[0] - 1

    @property
    def n_outputs(self) -> int:
        return self._ppoly.c.shape[2]

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def start(self) -> float:
        """First break point: the reference is constant before it."""
        return float(self._ppoly.x[0])

    @property
    def end(self) -> float:
        """Last break point: the reference is constant after it."""
        return float(self._ppoly.x[-1])

    @property
    def initial_value(self) -> np.ndarray:
        return self._ppoly(np.array([self.start]))[0]

    @property
    def final_value(self) -> np.ndarray:
        return _polyval_derivative(self._ppoly.c[:, -1, :], self.end - self._ppoly.x[-2], 0)

    @property
    def continuity(self) -> np.ndarray:
        """Integer array of shape ``(K + 1, p)``: at each break point and for each output,
        the highest derivative order ``k`` such that derivatives ``0..k`` are continuous
        there (``-1`` when the value itself jumps). The first and last break points count
        the joins with the constant values outside the reference. A value of
        ``degree + 1`` means the join is smooth (C-infinity)."""
        return read_only(self._continuity)

    @property
    def smoothness(self) -> np.ndarray:
        """Per output, the minimum of :attr:`continuity` over all break points: the
        reference is ``C^k`` everywhere with ``k = smoothness``."""
        return read_only(self._continuity.min(axis=0))

    def starts_at_rest(self, *, rtol: float = 1e-12) -> bool:
        """True when the reference is zero before its start (the plant can be at rest)."""
        scale = max(np.abs(self.final_value).max(), np.abs(self.initial_value).max(), 1e-300)
        return bool(np.all(np.abs(self.initial_value) <= rtol * scale))

    def __repr__(self) -> str:
        return (
            f"Reference(outputs={list(self.names)}, degree={self.degree}, "
            f"pieces={self.breakpoints.size - 1}, start={self.start:g} s, end={self.end:g} s)"
        )


def _polyval_derivative(coefficients: np.ndarray, local: float, order: int) -> np.ndarray:
    """``order``-th derivative at ``local`` of polynomials with coefficients (d + 1, p)."""
    degree = coefficients.shape[0] - 1
    result = np.zeros(coefficients.shape[1])
    for power in range(order, degree + 1):
        falling = 1.0
        for j in range(order):
            falling *= power - j
        result = result + falling * coefficients[degree - power] * local ** (power - order)
    return result


def _continuity(ppoly: scipy.interpolate.PPoly, rtol: float = 1e-9) -> np.ndarray:
    """Continuity order at each break point (see :attr:`Reference.continuity`)."""
    x = ppoly.x
    c = ppoly.c
    degree = c.shape[0] - 1
    pieces = c.shape[1]
    p = c.shape[2]
    orders = degree + 1
    # left[j] and right[j]: one-sided derivatives at break point j, shape (orders, p)
    left = np.zeros((x.size, orders, p))
    right = np.zeros((x.size, orders, p))
    for j in range(pieces):
        width = x[j + 1] - x[j]
        for order in range(orders):
            right[j, order] = _polyval_derivative(c[:, j, :], 0.0, order)
            left[j + 1, order] = _polyval_derivative(c[:, j, :], width, order)
    left[0, 0] = right[0, 0]  # the held initial value
    right[-1, 0] = left[-1, 0]  # the held final value
    span = x[-1] - x[0]
    amplitude = np.maximum(np.abs(left[:, 0]).max(axis=0), np.abs(right[:, 0]).max(axis=0))
    result = np.full((x.size, p), degree + 1, dtype=int)
    jumps = np.abs(left - right)
    for order in range(orders):
        # the natural scale of the order-th derivative of a move of this size and length
        scale = np.maximum(
            np.maximum(np.abs(left[:, order]).max(axis=0), np.abs(right[:, order]).max(axis=0)),
            amplitude * span ** (-order),
        )
        scale = np.where(scale > 0.0, scale, 1.0)
        broken = jumps[:, order] > rtol * scale[None, :]
        result = np.where(broken & (result > order - 1), order - 1, result)
    # a polynomial piece of degree d is C^infinity inside; at a join the count saturates
    # at d (derivatives above d are zero on both sides)
    return np.minimum(result, 10**6)


def rest_to_rest_polynomial(order: int) -> np.ndarray:
    """Coefficients (lowest power first) of the normalized rest-to-rest polynomial ``P(s)``
    of odd order ``2k + 1`` on ``[0, 1]``: ``P(0) = 0``, ``P(1) = 1`` and derivatives
    ``1..k`` zero at both ends. ``P(s) = sum_i (-1)^i C(k+i, i) C(2k+1, k-i) s^(k+1+i)``.
    For order 7: ``35 s^4 - 84 s^5 + 70 s^6 - 20 s^7``."""
    k = (order - 1) // 2
    coefficients = np.zeros(order + 1)
    for i in range(k + 1):
        coefficients[k + 1 + i] = (-1) ** i * comb(k + i, i) * comb(2 * k + 1, k - i)
    return coefficients


def point_to_point(
    stroke,
    duration: float,
    *,
    order: int = 7,
    t0: float = 0.0,
    names: Sequence[str] | None = None,
) -> Reference:
    """A rest-to-rest polynomial move, zero before ``t0`` and held after ``t0 + duration``.

    Parameters
    ----------
    stroke : float or array_like of shape (p,)
        Move length of each output, SI units (m, rad).
    duration : float
        Move time in s, > 0.
    order : int
        Odd polynomial order ``2k + 1 >= 3``; derivatives ``1..k`` are zero at both ends
        (order 7, the paper's: zero velocity, acceleration and jerk).
    t0 : float
        Start of the move in s.
    names : sequence of str, optional
        Output names.

    Returns
    -------
    Reference
        One polynomial piece on ``[t0, t0 + duration]``, ``C^k`` everywhere.

    Raises
    ------
    ParameterError
        For a non-positive duration or an even or too low order.
    """
    stroke = finite_array(stroke, "stroke")
    if stroke.ndim > 1:
        raise DimensionError(f"stroke must be a scalar or 1-D array, got shape {stroke.shape}")
    stroke = stroke.reshape(-1)
    if stroke.size == 0:
        raise DimensionError("stroke is empty: give one value per output")
    duration = positive_scalar(duration, "duration", unit="s")
    t0 = finite_scalar(t0, "t0")
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)):
        raise MRFFTypeError(f"order must be an integer, got {type(order).__name__}")
    if order < 3 or order % 2 == 0:
        raise ParameterError(
            f"order must be odd and at least 3 (rest to rest: order 2k+1 has derivatives "
            f"1..k zero at both ends), got {order}"
        )
    normalized = rest_to_rest_polynomial(int(order))
    powers = np.arange(order + 1)
    scaled = normalized / duration**powers  # coefficients in (t - t0), lowest power first
    coefficients = scaled[::-1, None, None] * stroke[None, None, :]
    return Reference(np.array([t0, t0 + duration]), coefficients, names=names)
