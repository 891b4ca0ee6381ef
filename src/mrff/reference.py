"""Reference trajectories: piecewise-polynomial multi-output signals.

A :class:`Reference` is defined for all real t. Between its first and last break point it
is a piecewise polynomial; before the first break point it holds its initial value and
after the last one its final value. Derivatives are exact and analytic, of any order. All
series are time-major: ``reference(t)`` has shape ``(len(t), p)``.

Each piece ``[t_k, t_{k+1}]`` is stored in normalized time ``tau = (t - t_k) / h_k`` in
``[0, 1]``, ``h_k = t_{k+1} - t_k``, in the Bernstein basis
``B_{i,d}(tau) = C(d, i) tau^i (1 - tau)^(d - i)``. Values come from a Horner scheme in
``tau / (1 - tau)`` (as stable as de Casteljau's algorithm: about ``d`` round-offs of the
largest coefficient, at any order), the ``j``-th derivative from the ``j``-th differences
of the coefficients times
``d! / (d - j)! h_k^-j``. A rest-to-rest move has the coefficients ``0`` and ``stroke``
only, so it is zero before and holds exactly its stroke after the move, and its joins are
judged exactly; for any reference, continuity at a break point is decided against an error
bound of each derivative's own scale (see :attr:`Reference.continuity`).
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Sequence
from math import comb

import numpy as np
import scipy.interpolate

from mrff._validate import (
    finite_array,
    finite_scalar,
    integer_in_range,
    positive_scalar,
    read_only,
    times_array,
)
from mrff.errors import (
    DimensionError,
    MRFFTypeError,
    NameMismatchError,
    NonFiniteError,
    ParameterError,
)

__all__ = ["Reference", "match_outputs", "point_to_point", "rest_to_rest_polynomial"]

# point_to_point orders: beyond 39 the move's coefficients in t (the power basis that
# Reference.coefficients, the knot tables and state_trajectory use) exceed 2^53 and are no
# longer exact integers times the stroke
MAX_ORDER = 39
# any reference: a size guard (binomial weights up to C(101, 50) ~ 1e29 stay finite)
MAX_DEGREE = 101
# Reference._values_at keeps the values at sets of at most this many instants (64 KB each
# for p = 1)
_MEMO_INSTANTS = 8192
# a piece must span at least this many float spacings of its break points, so that
# instants inside it resolve tau = (t - t_k) / h_k to about 1e-6
_RESOLUTION = 2.0**20


def _default_names(count: int) -> tuple[str, ...]:
    return tuple(f"y[{i}]" for i in range(count))


# a default output name: mrff's (_default_names) and python-control's are both "y[i]"
_DEFAULT_NAME = re.compile(r"y\[\d+\]")


def _unnamed(names: Sequence[str]) -> bool:
    """True when every name is a default ``y[i]`` (nobody named these outputs)."""
    return all(_DEFAULT_NAME.fullmatch(name) for name in names)


def match_outputs(reference: Reference, output_names: Sequence[str]) -> Reference:
    """The reference with its outputs in the order of a plant's ``output_names``.

    The one rule by which every mrff function that puts a reference beside a plant (or a
    simulation) pairs their outputs:

    - the same names in the same order: the reference as it is;
    - either side unnamed (every name a default ``y[i]``, as :class:`Reference` and
      python-control name outputs nobody named): by position, as before names existed;
    - the same names in another order: the reference reordered to the plant's order,
      exactly (:meth:`Reference.reordered`);
    - otherwise: :class:`~mrff.errors.NameMismatchError`.

    Parameters
    ----------
    reference : Reference
    output_names : sequence of str
        The plant's output names, e.g. ``plant.output_labels``.

    Returns
    -------
    Reference

    Raises
    ------
    NameMismatchError
        If both sides carry names and they are not the same set.

    Notes
    -----
    A different number of outputs is left to the caller, whose message says what the
    counts are for; the reference is then returned unchanged.
    """
    names, outputs = tuple(reference.names), tuple(str(name) for name in output_names)
    if names == outputs or len(names) != len(outputs) or _unnamed(names) or _unnamed(outputs):
        return reference
    if sorted(names) == sorted(outputs):
        return reference.reordered(outputs)
    missing = [name for name in outputs if name not in names]
    extra = [name for name in names if name not in outputs]
    raise NameMismatchError(
        f"the reference's outputs {list(names)} are not the plant's outputs {list(outputs)}: "
        f"{missing} have no reference and {extra} are no output of the plant; name the "
        "reference's outputs like the plant's (point_to_point(..., names=...)), in any "
        "order, or leave them unnamed to match by position"
    )


class Reference:
    """A piecewise-polynomial reference ``y_d(t)`` for ``p`` outputs.

    Build one with :func:`point_to_point`, :meth:`from_ppoly` or :meth:`stack`.

    Parameters
    ----------
    breakpoints : array_like of shape (K + 1,)
        Strictly increasing break points in s; each piece at least ``2^20`` float spacings
        long (so that the instants inside it are resolved).
    coefficients : array_like of shape (d + 1, K, p) or (d + 1, K)
        Coefficients of each piece in scipy ``PPoly`` order: highest power first, in the
        local variable ``t - breakpoints[j]``. Stored in normalized time (see the module
        notes); ``d <= MAX_DEGREE``.
    names : sequence of str, optional
        Output names, ``y[i]`` by default.

    Raises
    ------
    DimensionError
        Fewer than two break points, empty coefficients or a shape that does not match.
    ParameterError
        Break points not strictly increasing, a piece below the float resolution of its
        break points, a degree above ``MAX_DEGREE``.
    NonFiniteError
        NaN or infinite data, or coefficients whose normalized form overflows.
    """

    def __init__(self, breakpoints, coefficients, *, names: Sequence[str] | None = None):
        breakpoints = _checked_breakpoints(breakpoints)
        coefficients = _checked_coefficients(coefficients, breakpoints.size - 1)
        bernstein, uncertainty = _power_to_bernstein(coefficients, np.diff(breakpoints))
        self._setup(breakpoints, bernstein, uncertainty, names, power=coefficients)

    @classmethod
    def _from_bernstein(
        cls, breakpoints, bernstein, names, uncertainty=None, *, degrees=None, power=None
    ) -> Reference:
        """A reference from normalized Bernstein coefficients ``(d + 1, K, p)``."""
        reference = cls.__new__(cls)
        if uncertainty is None:
            uncertainty = _rounding(bernstein, np.abs(bernstein).max(axis=0))
        reference._setup(breakpoints, bernstein, uncertainty, names, degrees=degrees, power=power)
        return reference

    def _setup(self, breakpoints, bernstein, uncertainty, names, *, degrees=None, power=None):
        """``degrees``: per output, the degree of its polynomials (lower after a degree
        elevation); ``power``: the power-basis coefficients if given (kept exactly)."""
        p = bernstein.shape[2]
        names = _default_names(p) if names is None else tuple(str(name) for name in names)
        if len(names) != p:
            raise DimensionError(f"{len(names)} names given for a reference with {p} outputs")
        self._x = read_only(breakpoints)
        self._widths = read_only(np.diff(breakpoints))
        self._bernstein = read_only(bernstein)
        self._uncertainty = read_only(uncertainty)
        self._names = names
        if power is not None:
            used = np.any(power != 0.0, axis=1)  # (d + 1, p), highest power first
            degrees = np.where(used.any(axis=0), power.shape[0] - 1 - np.argmax(used, axis=0), 0)
            power = read_only(power)
        elif degrees is None:
            degrees = np.full(p, bernstein.shape[0] - 1)
        self._degrees = read_only(np.asarray(degrees, dtype=int))
        self._power = power
        self._differences = {}
        self._continuity = read_only(_continuity(self))

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_differences"] = {}  # caches are rebuilt on demand
        state.pop("_cached_ppoly", None)
        return state

    def __setstate__(self, state: dict) -> None:
        for key, value in state.items():
            if isinstance(value, np.ndarray):
                value = read_only(value)  # pickling drops the read-only flag
            self.__dict__[key] = value

    # ---- construction -------------------------------------------------------------
    @classmethod
    def from_ppoly(cls, ppoly, *, names: Sequence[str] | None = None) -> Reference:
        """Wrap a scipy ``PPoly`` (or ``BPoly``) whose values are scalars or 1-D vectors.

        The reference holds the polynomial's value at its first break point before it and
        at its last break point after it. A ``BPoly`` is used as it is (its Bernstein
        coefficients are already in normalized time).
        """
        if not isinstance(ppoly, (scipy.interpolate.PPoly, scipy.interpolate.BPoly)):
            raise MRFFTypeError(f"ppoly must be a scipy PPoly or BPoly, got {type(ppoly).__name__}")
        coefficients = np.asarray(ppoly.c)
        if coefficients.ndim > 3:
            raise DimensionError("ppoly values must be scalars or 1-D vectors")
        if isinstance(ppoly, scipy.interpolate.PPoly):
            return cls(ppoly.x, coefficients, names=names)
        breakpoints = _checked_breakpoints(ppoly.x)
        bernstein = _checked_coefficients(coefficients, breakpoints.size - 1)
        return cls._from_bernstein(breakpoints, bernstein, names)

    @classmethod
    def stack(
        cls, references: Sequence[Reference], *, names: Sequence[str] | None = None
    ) -> Reference:
        """Stack references output-wise, on the union of their break points (break points
        within a few float spacings of each other count as one)."""
        if isinstance(references, Reference):
            raise MRFFTypeError("stack needs a sequence of Reference objects, got one Reference")
        try:
            references = list(references)
        except TypeError as exc:
            raise MRFFTypeError(
                f"stack needs a sequence of Reference objects, got {type(references).__name__}"
            ) from exc
        if not references or not all(isinstance(ref, Reference) for ref in references):
            raise MRFFTypeError("stack needs a non-empty sequence of Reference objects")
        breakpoints = _merged(np.concatenate([ref._x for ref in references]))
        breakpoints = _checked_breakpoints(breakpoints)
        degree = max(ref.degree for ref in references)
        parts = [ref._bernstein_on(breakpoints, degree) for ref in references]
        if names is None:
            names = [name for ref in references for name in ref.names]
            if len(set(names)) != len(names):
                names = None  # clashing names (e.g. two default "y[0]"): renumber
        power = None
        if all(np.array_equal(ref._x, breakpoints) for ref in references):
            # same pieces: the power coefficients too are stacked exactly (zero-padded)
            power = np.zeros(
                (degree + 1, breakpoints.size - 1, sum(r.n_outputs for r in references))
            )
            column = 0
            for ref in references:
                power[degree - ref.degree :, :, column : column + ref.n_outputs] = ref.coefficients
                column += ref.n_outputs
        return cls._from_bernstein(
            breakpoints,
            np.concatenate([part[0] for part in parts], axis=2),
            names,
            np.concatenate([part[1] for part in parts], axis=1),
            degrees=np.concatenate([ref._degrees for ref in references]),
            power=power,
        )

    def _bernstein_on(self, breakpoints: np.ndarray, degree: int):
        """Bernstein coefficients ``(degree + 1, K', p)`` and their uncertainty ``(K', p)``
        on the pieces of ``breakpoints`` (which contain this reference's, up to merging):
        pieces unchanged are copied, others restricted by de Casteljau subdivision
        (convex combinations, stable), then degree-elevated."""
        x = self._x
        pieces = breakpoints.size - 1
        result = np.zeros((degree + 1, pieces, self.n_outputs))
        uncertainty = np.zeros((pieces, self.n_outputs))
        for j in range(pieces):
            a, b = breakpoints[j], breakpoints[j + 1]
            middle = 0.5 * (a + b)
            if middle < x[0] or middle >= x[-1]:
                held = self.initial_value if middle < x[0] else self.final_value
                result[:, j] = held[None, :]
                uncertainty[j] = _rounding(held[None, None, :], np.abs(held))[0]
                continue
            k = int(np.searchsorted(x, middle, side="right") - 1)
            own = np.array(self._bernstein[:, k])
            width = self._widths[k]
            alpha = 0.0 if a <= x[k] else (a - x[k]) / width
            beta = 1.0 if b >= x[k + 1] else (b - x[k]) / width
            own = _restrict(own, alpha, beta)
            result[:, j] = _elevate(own, degree)
            uncertainty[j] = 2.0 * (degree + 1) * self._uncertainty[k]
        return result, uncertainty

    # ---- evaluation -------------------------------------------------------------
    def _scaled_differences(self, derivative: int) -> np.ndarray:
        """``d! / (d - j)! Delta^j b``, shape ``(d + 1 - j, K, p)``: the ``j``-th
        tau-derivative of each piece in the Bernstein basis of degree ``d - j``."""
        if derivative not in self._differences:
            degree = self.degree
            values = np.array(self._bernstein)
            for order in range(derivative):
                values = (degree - order) * np.diff(values, axis=0)
            self._differences[derivative] = values
        return self._differences[derivative]

    def _pieces(self, piece: np.ndarray, tau: np.ndarray, derivative: int) -> np.ndarray:
        """Derivative ``derivative`` (in t) of piece ``piece[i]`` at ``tau[i]``, ``(N, p)``."""
        result = np.zeros((tau.size, self.n_outputs))
        if derivative > self.degree or tau.size == 0:
            return result
        differences = self._scaled_differences(derivative)
        key = ("weighted", derivative)
        weighted = self._differences.get(key)
        if weighted is None:
            weighted = self._differences[key] = _weighted(differences)
        result = _bernstein_values(differences, piece, tau, weighted)
        if derivative:
            with np.errstate(over="ignore", under="ignore"):
                factor = np.float_power(self._widths, -derivative)
                result = result * factor[piece][:, None]
            if not np.all(np.isfinite(result)):
                width = float(self._widths[piece].min())
                raise NonFiniteError(
                    f"derivative {derivative} of the reference overflows a float on a piece "
                    f"of {width:g} s (it scales as width^-{derivative}); use a lower "
                    "derivative or a longer piece"
                )
        return result

    def _taylor(self, piece: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Taylor coefficients ``y^(j)(t_i) / j!``, ``j = 0..d``, of piece ``piece[i]`` at
        ``tau[i]``, shape ``(N, d + 1, p)``, read-only: bitwise what
        ``_pieces(piece, tau, j) / j!`` gives order by order, in ``d`` array passes for
        all orders at once (the Horner schemes of :func:`_bernstein_values`, each order's
        coefficients padded with zeros in front of its first term, so every order's steps
        are the same operations). The last few results are kept with the reference (it is
        immutable), keyed by the exact bytes of ``piece`` and ``tau``.

        Raises
        ------
        NonFiniteError
            As :meth:`_pieces`, for the lowest order that overflows.
        """
        piece = np.ascontiguousarray(piece, dtype=np.intp)
        tau = np.ascontiguousarray(tau, dtype=float)
        return self._kept(
            ("taylor", piece.tobytes(), tau.tobytes()),
            lambda: self._computed_taylor(piece, tau),
            most=8,
        )

    def _kept(self, key: tuple, compute, *, most: int) -> np.ndarray:
        """``compute()`` made read-only and kept under ``key`` among this reference's
        derived values, at most ``most`` of the same kind (``key[0]``), oldest dropped."""
        memo = self._differences
        result = memo.get(key)
        if result is None:
            result = compute()
            result.setflags(write=False)
            same = [entry for entry in list(memo) if isinstance(entry, tuple)]
            same = [entry for entry in same if entry[0] == key[0]]
            for entry in same[: max(0, len(same) - (most - 1))]:
                memo.pop(entry, None)
            memo[key] = result
        return result

    def _computed_taylor(self, piece: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """:meth:`_taylor`, computed."""
        degree, p = self.degree, self.n_outputs
        result = np.zeros((degree + 1, tau.size, p))
        if tau.size:
            lower, upper = _horner_terms(self)
            for low, rows in ((True, tau <= 0.5), (False, tau > 0.5)):
                if not rows.any():
                    continue
                x = tau[rows]
                near, far = (1.0 - x, x) if low else (x, 1.0 - x)  # near >= 1/2 >= far
                terms = (lower if low else upper)[:, :, piece[rows]]  # (step, order, N, p)
                # the ratio as a full array: same-shape products are the fast ones
                ratio = np.empty(terms.shape[1:])
                ratio[...] = (far / near)[None, :, None]
                total = terms[0].copy()
                for step in range(1, degree + 1):
                    np.multiply(total, ratio, out=total)
                    np.add(total, terms[step], out=total)
                for order in range(degree):  # near^0 = 1: the last order is done
                    total[order] *= (near ** (degree - order))[:, None]  # numpy's own powers
                result[:, rows] = total
            if degree:
                with np.errstate(over="ignore", under="ignore"):
                    orders = -np.arange(1, degree + 1, dtype=float)[:, None]
                    factors = np.float_power(self._widths[None, :], orders)  # (d, K)
                    result[1:] *= factors[:, piece][:, :, None]
            if not np.isfinite(result[1:]).all():  # the values themselves: as _pieces
                order = 1 + int(np.argmin(np.isfinite(result[1:]).all(axis=(1, 2))))
                width = float(self._widths[piece].min())
                raise NonFiniteError(
                    f"derivative {order} of the reference overflows a float on a piece "
                    f"of {width:g} s (it scales as width^-{order}); use a lower "
                    "derivative or a longer piece"
                )
            result /= _factorials(degree)[:, None, None]
        return np.ascontiguousarray(result.transpose(1, 0, 2))

    def _evaluate_right(self, t: np.ndarray, derivative: int) -> np.ndarray:
        """Right-continuous evaluation (the value of the piece that starts at t)."""
        x = self._x
        piece = np.searchsorted(x, t, side="right") - 1
        inside = (piece >= 0) & (piece < self._widths.size)
        result = np.zeros((t.size, self.n_outputs))
        if np.any(inside):
            k = piece[inside]
            tau = np.clip((t[inside] - x[k]) / self._widths[k], 0.0, 1.0)
            result[inside] = self._pieces(k, tau, derivative)
        if derivative == 0:
            result[t < x[0]] = self.initial_value
            result[t >= x[-1]] = self.final_value
        return result

    def _values_at(self, t: np.ndarray) -> np.ndarray:
        """``self(t)`` for checked 1-D float instants, read-only; the values at the last few
        sets of at most :data:`_MEMO_INSTANTS` instants are kept with the reference (it is
        immutable), keyed by the exact bytes of ``t`` (e.g. the simulated instants that
        :func:`mrff.tracking_errors` compares against, the same for every plant simulated
        with one signal grid)."""
        if t.size > _MEMO_INSTANTS:
            values = self._evaluate_right(t, 0)
            values.setflags(write=False)
            return values
        key = ("values", np.ascontiguousarray(t).tobytes())
        return self._kept(key, lambda: self._evaluate_right(t, 0), most=4)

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

        Raises
        ------
        ParameterError
            For a negative or non-integer derivative.
        NonFiniteError
            For non-finite instants, or a derivative that overflows a float.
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
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
            raise ParameterError(f"count must be a non-negative integer, got {count!r}")
        values = np.zeros((count, self.n_outputs))
        index = self._piece_index(t, side)
        if index is None:
            if count:
                values[0] = self.initial_value if t <= self.start else self.final_value
            return values
        tau = np.clip(np.array([(t - self._x[index]) / self._widths[index]]), 0.0, 1.0)
        for order in range(count):
            values[order] = self._pieces(np.array([index]), tau, order)[0]
        return values

    def _piece_index(self, t: float, side: str) -> int | None:
        x = self._x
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
        """The scipy ``PPoly`` between the first and last break points (power basis in
        ``t - t_k``, from :attr:`coefficients`)."""
        if "_cached_ppoly" not in self.__dict__:
            self._cached_ppoly = scipy.interpolate.PPoly(
                np.array(self.coefficients), np.array(self._x), extrapolate=False
            )
        return self._cached_ppoly

    def output(self, index: int) -> Reference:
        """The reference of output ``index`` alone, exactly (the same normalized coefficients).

        Raises
        ------
        MRFFTypeError, ParameterError
            If ``index`` is not an integer in ``[0, p)``.
        """
        p = self._bernstein.shape[2]
        axis = integer_in_range(index, "index", minimum=0, maximum=p - 1, why=f"{p} outputs")
        power = None if self._power is None else self._power[:, :, axis : axis + 1]
        return Reference._from_bernstein(
            self._x,
            self._bernstein[:, :, axis : axis + 1],
            [self._names[axis]],
            self._uncertainty[:, axis : axis + 1],
            degrees=None if power is not None else self._degrees[axis : axis + 1],
            power=power,
        )

    def reordered(self, names: Sequence[str]) -> Reference:
        """The same reference with its outputs in the order of ``names``, exactly.

        Parameters
        ----------
        names : sequence of str
            A permutation of :attr:`names`.

        Returns
        -------
        Reference
            Output ``i`` is this reference's output ``names[i]``: the same coefficients,
            rounding bounds and degrees, permuted (so everything computed from it is the
            same as for a reference built in that order).

        Raises
        ------
        NameMismatchError
            If ``names`` is not a permutation of :attr:`names`.
        """
        if isinstance(names, (str, bytes)):
            raise MRFFTypeError(f"names must be a sequence of output names, got {names!r}")
        names = tuple(names)
        if sorted(names, key=str) != sorted(self._names) or len(set(names)) != len(names):
            raise NameMismatchError(
                f"names {list(names)} are not a reordering of the reference's outputs "
                f"{list(self._names)}"
            )
        order = [self._names.index(name) for name in names]
        return Reference._from_bernstein(
            self._x,
            self._bernstein[:, :, order],
            names,
            self._uncertainty[:, order],
            degrees=self._degrees[order],
            power=None if self._power is None else self._power[:, :, order],
        )

    @property
    def breakpoints(self) -> np.ndarray:
        """Break points in s, shape ``(K + 1,)``."""
        return self._x

    @property
    def bernstein(self) -> np.ndarray:
        """Normalized coefficients, shape ``(degree + 1, K, p)``: piece ``k`` is
        ``sum_i b[i, k] C(d, i) tau^i (1 - tau)^(d - i)``, ``tau = (t - t_k) / h_k``."""
        return self._bernstein

    @property
    def coefficients(self) -> np.ndarray:
        """Piece coefficients in ``t - t_k``, shape ``(degree + 1, K, p)``, highest power
        first (scipy ``PPoly`` order), from the normalized ones (``h_k^-j`` scaling).

        Raises
        ------
        NonFiniteError
            If a coefficient overflows a float (a very short piece of high degree).
        """
        if self._power is None:
            self._power = read_only(_bernstein_to_power(self))
        return self._power

    @property
    def degree(self) -> int:
        return self._bernstein.shape[0] - 1

    @property
    def n_outputs(self) -> int:
        return self._bernstein.shape[2]

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def start(self) -> float:
        """First break point: the reference is constant before it."""
        return float(self._x[0])

    @property
    def end(self) -> float:
        """Last break point: the reference is constant after it."""
        return float(self._x[-1])

    @property
    def initial_value(self) -> np.ndarray:
        """Value held before :attr:`start`, shape ``(p,)``."""
        return np.array(self._bernstein[0, 0])

    @property
    def final_value(self) -> np.ndarray:
        """Value held after :attr:`end`, shape ``(p,)`` (exactly the last coefficient)."""
        return np.array(self._bernstein[-1, -1])

    @property
    def continuity(self) -> np.ndarray:
        """Integer array of shape ``(K + 1, p)``: at each break point and for each output,
        the highest derivative order ``k`` such that derivatives ``0..k`` are continuous
        there (``-1`` when the value itself jumps). The first and last break points count
        the joins with the constant values outside the reference. A value of
        ``degree + 1`` means the join is smooth (C-infinity).

        A derivative counts as continuous when its jump is within the error bound of its
        two one-sided values: ``2^j d! / (d - j)! delta_k h_k^-j`` per side, ``delta_k``
        the rounding bound of the piece's normalized coefficients (a few ``d`` eps of
        their size, or of the power-basis data they were converted from)."""
        return self._continuity

    @property
    def smoothness(self) -> np.ndarray:
        """Per output, the minimum of :attr:`continuity` over all break points: the
        reference is ``C^k`` everywhere with ``k = smoothness``."""
        return read_only(self._continuity.min(axis=0))

    def starts_at_rest(self, *, rtol: float = 1e-12) -> bool:
        """True when the reference is zero before its start (the plant can be at rest)."""
        key = ("at rest", float(rtol))
        answer = self._differences.get(key)  # kept with its derived values
        if answer is None:
            initial = np.abs(self.initial_value)
            scale = max(np.abs(self.final_value).max(), initial.max(), 1e-300)
            answer = self._differences[key] = bool(np.all(initial <= rtol * scale))
        return answer

    def __repr__(self) -> str:
        return (
            f"Reference(outputs={list(self.names)}, degree={self.degree}, "
            f"pieces={self._widths.size}, start={self.start:g} s, end={self.end:g} s)"
        )


# ---- checks -------------------------------------------------------------------------
def _checked_breakpoints(breakpoints) -> np.ndarray:
    """Finite, strictly increasing break points, each piece resolvable in float."""
    breakpoints = finite_array(breakpoints, "breakpoints", ndim=1)
    if breakpoints.size < 2:
        raise DimensionError(f"a reference needs at least two break points, got {breakpoints.size}")
    widths = np.diff(breakpoints)
    if np.any(widths <= 0.0):
        j = int(np.argmax(widths <= 0.0))
        raise ParameterError(
            f"breakpoints must be strictly increasing; breakpoints[{j}] = {breakpoints[j]!r} "
            f"and breakpoints[{j + 1}] = {breakpoints[j + 1]!r} are not"
        )
    spacing = np.spacing(np.maximum(np.abs(breakpoints[:-1]), np.abs(breakpoints[1:])))
    short = widths < _RESOLUTION * spacing
    if np.any(short):
        j = int(np.argmax(short))
        raise ParameterError(
            f"piece {j} of the reference, [{breakpoints[j]!r}, {breakpoints[j + 1]!r}] s, is "
            f"{widths[j]:g} s long: below the float resolution there (2^20 spacings of "
            f"{spacing[j]:g} s = {_RESOLUTION * spacing[j]:g} s; its instants could not be "
            "told apart); move the time origin nearer to the move or lengthen the piece"
        )
    return breakpoints


def _checked_coefficients(coefficients, pieces: int) -> np.ndarray:
    """Coefficients as ``(d + 1, K, p)`` with ``0 <= d <= MAX_DEGREE``, ``p >= 1``."""
    coefficients = finite_array(coefficients, "coefficients")
    if coefficients.ndim == 2:
        coefficients = coefficients[:, :, None]
    if (
        coefficients.ndim != 3
        or coefficients.shape[1] != pieces
        or coefficients.shape[0] == 0
        or coefficients.shape[2] == 0
    ):
        raise DimensionError(
            f"coefficients have shape {coefficients.shape} but should be "
            f"(degree + 1, {pieces}, p) with degree + 1 >= 1 and p >= 1 (one piece per pair "
            "of break points)"
        )
    if coefficients.shape[0] - 1 > MAX_DEGREE:
        raise ParameterError(
            f"coefficients have degree {coefficients.shape[0] - 1}; at most {MAX_DEGREE} is "
            "supported (a size guard)"
        )
    return coefficients


def _merged(breakpoints: np.ndarray) -> np.ndarray:
    """Sorted unique break points, those within 8 float spacings of the previous one
    dropped (two references ending at 0.3 and 0.1 + 0.2 end together)."""
    values = np.unique(breakpoints)
    kept = [values[0]]
    for value in values[1:]:
        if value - kept[-1] > 8.0 * np.spacing(max(abs(kept[-1]), abs(value))):
            kept.append(value)
    if len(kept) < values.size and kept[-1] != values[-1]:
        kept[-1] = values[-1]  # the last break point stays the latest end
    return np.array(kept)


# ---- bases ----------------------------------------------------------------------------
def _rounding(bernstein: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Rounding bound ``(K, p)`` of normalized coefficients of magnitude ``size``."""
    degree = bernstein.shape[0] - 1
    return 4.0 * (degree + 1) * np.finfo(float).eps * size


def _power_to_bernstein(coefficients: np.ndarray, widths: np.ndarray):
    """Bernstein coefficients in ``tau`` ``(d + 1, K, p)`` from power coefficients in
    ``t - t_k`` (highest first): ``u_j = c_j h^j``, ``b_i = sum_{j<=i} C(i,j)/C(d,j) u_j``
    (weights in [0, 1]: no amplification); the uncertainty is a few ``d`` eps of
    ``sum_j |u_j|``, the rounding of the data in normalized time."""
    degree = coefficients.shape[0] - 1
    powers = np.arange(degree + 1)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        normalized = (
            coefficients[::-1] * np.float_power(widths[None, :], powers[:, None])[:, :, None]
        )
    if not np.all(np.isfinite(normalized)):
        raise NonFiniteError(
            "coefficients times piece width^power overflow a float: the pieces are too long "
            "for these coefficients (the reference would be infinite)"
        )
    weights = np.zeros((degree + 1, degree + 1))
    for i in range(degree + 1):
        for j in range(i + 1):
            weights[i, j] = comb(i, j) / comb(degree, j)
    bernstein = np.einsum("ij,jkp->ikp", weights, normalized)
    return bernstein, _rounding(bernstein, np.abs(normalized).sum(axis=0))


def _bernstein_to_power(reference: Reference) -> np.ndarray:
    """Power coefficients in ``t - t_k``, highest first: ``u_j = C(d,j) sum_{i<=j}
    (-1)^(j-i) C(j,i) b_i`` (integers for a rest-to-rest move, applied to ``b / a`` with
    ``a`` its largest coefficient, so ``stroke * integer`` is rounded once), ``c_j =
    u_j h^-j``."""
    bernstein = np.array(reference._bernstein)
    degree = bernstein.shape[0] - 1
    weights = _power_weights(degree)
    amplitude = np.abs(bernstein).max(axis=0)
    amplitude = np.where(amplitude > 0.0, amplitude, 1.0)
    normalized = np.einsum("ji,ikp->jkp", weights, bernstein / amplitude) * amplitude
    powers = np.arange(degree + 1)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        scale = np.float_power(reference._widths[None, :], -powers[:, None])
        coefficients = normalized * scale[:, :, None]
    # above an output's own degree (a degree elevation in stack) the powers are zero
    for output, own in enumerate(reference._degrees):
        coefficients[own + 1 :, :, output] = 0.0
    if not np.all(np.isfinite(coefficients)):
        raise NonFiniteError(
            f"the reference's coefficients in t overflow a float (pieces as short as "
            f"{float(reference._widths.min()):g} s at degree {degree}: they scale as "
            "width^-degree); use the normalized Reference.bernstein coefficients"
        )
    return coefficients[::-1]


@functools.lru_cache(maxsize=16)
def _power_weights(degree: int) -> np.ndarray:
    """``(-1)^(j-i) C(d, j) C(j, i)`` for ``i <= j`` (zero above), the integer map from
    Bernstein to power coefficients of degree ``d`` (read-only)."""
    weights = np.zeros((degree + 1, degree + 1))
    for j in range(degree + 1):
        for i in range(j + 1):
            weights[j, i] = (-1) ** (j - i) * comb(degree, j) * comb(j, i)
    weights.setflags(write=False)
    return weights


@functools.lru_cache(maxsize=64)
def _binomials(degree: int) -> np.ndarray:
    """``C(d, i)``, ``i = 0..d``, as floats (read-only)."""
    values = np.array([float(comb(degree, i)) for i in range(degree + 1)])
    values.setflags(write=False)
    return values


def _bernstein_values(
    coefficients: np.ndarray, piece: np.ndarray, tau: np.ndarray, weighted=None
) -> np.ndarray:
    """``sum_i c[i, piece] B_{i,d}(tau)`` for ``c`` of shape ``(d + 1, K, p)``, shape
    ``(N, p)``: Horner in ``s = tau / (1 - tau)`` for ``tau <= 1/2`` and in
    ``r = (1 - tau) / tau`` above (both in [0, 1]), scaled by ``(1 - tau)^d`` or
    ``tau^d``. The error is a few ``d`` round-offs of ``sum_i |c_i| B_i(tau)``, as de
    Casteljau's, in ``d`` array passes instead of ``d^2 / 2``; at ``tau = 1`` the value is
    exactly ``c[d]``, at ``tau = 0`` exactly ``c[0]``. ``weighted``: the terms
    ``C(d, i) c_i`` (:func:`_weighted`) if the caller keeps them."""
    degree = coefficients.shape[0] - 1
    if weighted is None:
        weighted = _weighted(coefficients)
    result = np.empty((tau.size, coefficients.shape[2]))
    for lower, rows in ((True, tau <= 0.5), (False, tau > 0.5)):
        if not rows.any():
            continue
        x = tau[rows]
        near, far = (1.0 - x, x) if lower else (x, 1.0 - x)  # near >= 1/2 >= far
        terms = weighted.take(piece[rows], axis=1)  # (d + 1, N, p)
        if lower:
            terms = terms[::-1]  # from c_d down to c_0
        ratio = np.empty(terms.shape[1:])  # same-shape products are the fast ones
        ratio[...] = (far / near)[:, None]
        total = terms[0].copy()
        for step in range(1, degree + 1):
            np.multiply(total, ratio, out=total)
            np.add(total, terms[step], out=total)
        result[rows] = total * (near**degree)[:, None]
    return result


def _weighted(coefficients: np.ndarray) -> np.ndarray:
    """``C(d, i) c_i`` for ``c`` of shape ``(d + 1, K, p)``: the terms of
    :func:`_bernstein_values`."""
    degree = coefficients.shape[0] - 1
    return _binomials(degree)[:, None, None] * coefficients


@functools.lru_cache(maxsize=8)
def _factorials(degree: int) -> np.ndarray:
    """``0!, 1!, ..., degree!`` as floats (read-only)."""
    values = np.array([float(math.factorial(order)) for order in range(degree + 1)])
    values.setflags(write=False)
    return values


def _horner_terms(reference: Reference) -> tuple[np.ndarray, np.ndarray]:
    """The terms ``C(d - j, i) Delta^j b_i`` (``d! / (d - j)!`` scaled differences, order
    ``j``, index ``i``) of the Horner schemes of :func:`_bernstein_values`, in the order
    of their steps, for every order ``j`` at once: ``(lower, upper)``, each of shape
    ``(d + 1 steps, d + 1 orders, K, p)``. ``lower`` (``tau <= 1/2``) runs ``i`` from
    ``d - j`` down to 0, ``upper`` from 0 up to ``d - j``; order ``j`` starts at step
    ``j`` (zeros before: ``0 * ratio + term`` is ``term`` exactly). Kept per reference."""
    cached = reference._differences.get("horner")
    if cached is None:
        degree = reference.degree
        shape = (degree + 1, degree + 1, *reference._bernstein.shape[1:])
        lower, upper = np.zeros(shape), np.zeros(shape)
        for order in range(degree + 1):
            differences = reference._scaled_differences(order)
            own = degree - order
            terms = _binomials(own)[:, None, None] * differences  # C(own, i) Delta^j b_i
            steps = np.arange(own + 1)
            lower[order + own - steps, order] = terms
            upper[order + steps, order] = terms
        cached = reference._differences["horner"] = (lower, upper)
    return cached


def _restrict(bernstein: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """Bernstein coefficients ``(d + 1, p)`` of the piece restricted to ``[alpha, beta]``
    of its ``tau`` range, reparametrized to [0, 1] (two de Casteljau subdivisions)."""
    if beta < 1.0:
        bernstein = _subdivide(bernstein, beta)[0]
        alpha = alpha / beta
    if alpha > 0.0:
        bernstein = _subdivide(bernstein, alpha)[1]
    return bernstein


def _subdivide(bernstein: np.ndarray, split: float):
    """Left and right parts at ``split`` of a Bernstein polynomial ``(d + 1, p)``."""
    levels = [np.array(bernstein)]
    for _ in range(bernstein.shape[0] - 1):
        previous = levels[-1]
        levels.append((1.0 - split) * previous[:-1] + split * previous[1:])
    left = np.array([level[0] for level in levels])
    right = np.array([level[-1] for level in reversed(levels)])
    return left, right


def _elevate(bernstein: np.ndarray, degree: int) -> np.ndarray:
    """Degree elevation of ``(d + 1, p)`` Bernstein coefficients to ``degree``."""
    while bernstein.shape[0] - 1 < degree:
        d = bernstein.shape[0] - 1
        ratio = (np.arange(1, d + 1) / (d + 1))[:, None]
        inner = ratio * bernstein[:-1] + (1.0 - ratio) * bernstein[1:]
        bernstein = np.concatenate([bernstein[:1], inner, bernstein[-1:]])
    return bernstein


def _continuity(reference: Reference) -> np.ndarray:
    """Continuity order at each break point (see :attr:`Reference.continuity`)."""
    bernstein = reference._bernstein
    widths = reference._widths
    uncertainty = reference._uncertainty  # (K, p)
    degree = bernstein.shape[0] - 1
    pieces, p = bernstein.shape[1], bernstein.shape[2]
    result = np.full((pieces + 1, p), degree + 1, dtype=int)
    # one-sided limits in units of the shorter neighbouring piece (ratios <= 1: no overflow)
    left_width = np.concatenate([[widths[0]], widths])
    right_width = np.concatenate([widths, [widths[-1]]])
    shortest = np.minimum(left_width, right_width)
    for order in range(degree + 1):
        differences = reference._scaled_differences(order)  # (d + 1 - j, K, p)
        bound = (2.0**order) * math.perm(degree, order) * uncertainty  # (K, p), tau units
        left = np.zeros((pieces + 1, p))  # at tau = 1 of the piece to the left
        right = np.zeros((pieces + 1, p))
        left_bound = np.zeros((pieces + 1, p))
        right_bound = np.zeros((pieces + 1, p))
        with np.errstate(under="ignore"):
            to_left = np.float_power(shortest[1:] / widths, order)[:, None]
            to_right = np.float_power(shortest[:-1] / widths, order)[:, None]
        left[1:] = differences[-1] * to_left
        left_bound[1:] = bound * to_left
        right[:-1] = differences[0] * to_right
        right_bound[:-1] = bound * to_right
        if order == 0:  # the held values equal the end values exactly
            left[0], right[-1] = right[0], left[-1]
        broken = np.abs(left - right) > left_bound + right_bound
        result = np.where(broken & (result > order - 1), order - 1, result)
    return result


def rest_to_rest_polynomial(order: int) -> np.ndarray:
    """Coefficients (lowest power first) of the normalized rest-to-rest polynomial ``P(s)``
    of odd order ``2k + 1`` on ``[0, 1]``: ``P(0) = 0``, ``P(1) = 1`` and derivatives
    ``1..k`` zero at both ends. ``P(s) = sum_i (-1)^i C(k+i, i) C(2k+1, k-i) s^(k+1+i)``.
    For order 7: ``35 s^4 - 84 s^5 + 70 s^6 - 20 s^7``. In the Bernstein basis of degree
    ``2k + 1`` its coefficients are 0 (``i <= k``) and 1 (``i > k``)."""
    k = (order - 1) // 2
    coefficients = np.zeros(order + 1)
    for i in range(k + 1):
        coefficients[k + 1 + i] = (-1) ** i * comb(k + i, i) * comb(2 * k + 1, k - i)
    return coefficients


def _checked_order(order) -> int:
    """An odd integer order in ``[3, MAX_ORDER]``, checked before anything is allocated."""
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)):
        raise MRFFTypeError(f"order must be an integer, got {type(order).__name__}")
    if order < 3 or order % 2 == 0:
        raise ParameterError(
            f"order must be odd and at least 3 (rest to rest: order 2k+1 has derivatives "
            f"1..k zero at both ends), got {order}"
        )
    if order > MAX_ORDER:
        raise ParameterError(
            f"order must be at most {MAX_ORDER}, got {order}: beyond it the move's "
            "coefficients in t (Reference.coefficients, used by state_trajectory and the "
            "knot tables) exceed 2^53 and are no longer exact; order "
            f"{MAX_ORDER} already has derivatives 1..{(MAX_ORDER - 1) // 2} zero at both ends"
        )
    return int(order)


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
        Move time in s, > 0, at least ``2^20`` float spacings of ``t0``.
    order : int
        Odd polynomial order ``2k + 1``, ``3 <= order <= MAX_ORDER`` (39); derivatives
        ``1..k`` are zero at both ends (order 7, the paper's: zero velocity, acceleration
        and jerk).
    t0 : float
        Start of the move in s.
    names : sequence of str, optional
        Output names.

    Returns
    -------
    Reference
        One polynomial piece on ``[t0, t0 + duration]``, ``C^k`` everywhere, stored as
        ``stroke * P(tau)`` with Bernstein coefficients 0 and ``stroke`` (exact: it holds
        exactly ``stroke`` after the move).

    Raises
    ------
    ParameterError
        For a non-positive duration, one below the float resolution at ``t0``, or an
        even, too low or too high order.
    MRFFTypeError
        For a non-integer order.
    NonFiniteError
        For NaN or infinite data, or ``t0 + duration`` beyond the float range.
    """
    stroke = finite_array(stroke, "stroke")
    if stroke.ndim > 1:
        raise DimensionError(f"stroke must be a scalar or 1-D array, got shape {stroke.shape}")
    stroke = stroke.reshape(-1)
    if stroke.size == 0:
        raise DimensionError("stroke is empty: give one value per output")
    duration = positive_scalar(duration, "duration", unit="s")
    t0 = finite_scalar(t0, "t0")
    order = _checked_order(order)
    end = t0 + duration
    if not math.isfinite(end):
        raise NonFiniteError(f"t0 + duration = {t0:g} + {duration:g} s overflows a float")
    spacing = float(np.spacing(max(abs(t0), abs(end))))
    if duration < _RESOLUTION * spacing:
        raise ParameterError(
            f"duration {duration:g} s is below the float resolution at t0 = {t0:g} s (float "
            f"spacing {spacing:g} s there; a move needs at least 2^20 spacings, "
            f"{_RESOLUTION * spacing:g} s); move t0 nearer to 0 or lengthen the move"
        )
    k = (order - 1) // 2
    bernstein = np.zeros((order + 1, 1, stroke.size))
    bernstein[k + 1 :, 0, :] = stroke[None, :]
    return Reference._from_bernstein(np.array([t0, end]), bernstein, names)
