"""State trajectory generation: the ``x_d(t)`` that goes with an output reference ``y_d(t)``.

``C x_d = y_d`` and ``x_d' - A x_d = B u_d`` for an input ``u_d(t)``, exactly, for any
piecewise-polynomial reference (:class:`mrff.Reference`). Two methods:

``"svd"``
    The paper's MIMO method, eqs. (7)-(19), for square plants in any realization. The
    pencil of eq. (16) is split numerically (ordered QZ and a generalized Sylvester
    equation) into a polynomial part built from derivatives of ``y_d`` and a dynamic part
    whose poles are the plant's invariant zeros.
``"canonical"``
    The paper's SISO method, eqs. (1)-(4), on the controllable canonical form, mapped into
    the user's realization.

The dynamic part is evaluated in closed form: on each polynomial piece a particular
solution, plus matrix exponentials of the zero dynamics started at the break points.
Stable zeros run forward (causal); unstable zeros run backward from the end of the
reference (stable inversion), so that ``x_d`` starts before the reference does
(preactuation), truncated where the anti-causal part has decayed to a stated tolerance.
"""

from __future__ import annotations

import math

import control
import numpy as np
import scipy.interpolate
import scipy.linalg

from mrff._descriptor import Core, canonical_core, check_plant, svd_core
from mrff._propagator import Propagator
from mrff._validate import positive_scalar, read_only, times_array
from mrff.errors import (
    DimensionError,
    MRFFTypeError,
    ParameterError,
    SmoothnessError,
    UnsupportedPlantError,
)
from mrff.plant import as_plant, plant_matrices
from mrff.reference import Reference

__all__ = ["StateTrajectory", "state_trajectory"]

METHODS = ("svd", "canonical")


def state_trajectory(
    plant,
    reference: Reference,
    *,
    method: str = "svd",
    preactuation_tol: float = 1e-12,
    rtol: float = 1e-10,
    axis_rtol: float = 1e-8,
) -> StateTrajectory:
    """The state trajectory ``x_d(t)`` of a plant that tracks ``reference`` exactly.

    Parameters
    ----------
    plant : plant
        A continuous-time plant (anything :func:`mrff.as_plant` accepts) with ``m`` inputs,
        ``m`` outputs, ``n > m`` states, ``D = 0``, ``rank B = m``, minimal. ``x_d`` is
        expressed in exactly this realization.
    reference : Reference
        The output reference ``y_d(t)`` with ``m`` outputs, SI units.
    method : {"svd", "canonical"}
        ``"svd"``: the paper's MIMO method, eqs. (7)-(19). ``"canonical"``: the SISO
        method of eqs. (1)-(4) (SISO plants only).
    preactuation_tol : float
        For plants with unstable zeros: the anti-causal part is cut where it has decayed
        to ``preactuation_tol`` times its largest value at a break point; ``x_d`` is exactly
        its initial steady state (zero for a reference starting at rest) before that.
    rtol : float
        Relative threshold for infinite generalized eigenvalues, rank decisions and
        round-off terms of the polynomial part.
    axis_rtol : float
        Zeros with ``|Re z| <= axis_rtol * ||A||_1`` count as on the imaginary axis.

    Returns
    -------
    StateTrajectory

    Raises
    ------
    UnsupportedPlantError
        Non-square plants, ``n <= m``, ``D != 0``, rank-deficient ``B`` or ``C``,
        uncontrollable or unobservable modes, a non-invertible transfer matrix, zeros on
        or near the imaginary axis (including ``s = 0``); ``method="canonical"`` on a MIMO
        plant.
    SmoothnessError
        If the reference is not smooth enough: ``x_d`` or ``u_d`` would contain an impulse.
        The message names the derivative order needed.
    DimensionError
        If the reference's output count differs from the plant's.
    ParameterError
        For an unknown ``method`` or a tolerance outside ``(0, 1)``.

    Notes
    -----
    With the split of eq. (16) into ``xi' = J xi + G1 y`` (``eig J`` = invariant zeros) and
    ``N xi2' = xi2 + G2 y`` (``N`` nilpotent), ``xi2 = -sum_k N^k G2 y^(k)`` and, on a
    polynomial piece of degree ``d``, ``xi_p = -sum_{k<=d} J^-(k+1) G1 y^(k)``. The jump
    ``Delta_b`` of ``xi_p`` at break point ``t_b`` is undone by ``-e^{J (t - t_b)} Delta_b``
    for ``t >= t_b`` in the stable block and by ``+e^{J (t - t_b)} Delta_b`` for ``t < t_b``
    in the anti-stable block. This is the inverse Laplace transform of eq. (19) in closed
    form.
    """
    normalized = as_plant(plant)
    if not isinstance(reference, Reference):
        raise MRFFTypeError(
            f"reference must be an mrff.Reference (e.g. point_to_point(...)), got "
            f"{type(reference).__name__}"
        )
    if method not in METHODS:
        raise ParameterError(f"method must be one of {METHODS}, got {method!r}")
    for name, value in (
        ("preactuation_tol", preactuation_tol),
        ("rtol", rtol),
        ("axis_rtol", axis_rtol),
    ):
        if positive_scalar(value, name) >= 1.0:
            raise ParameterError(f"{name} must be in (0, 1), got {value}")
    A, B, C, D = plant_matrices(normalized)
    _n, m = B.shape
    if reference.n_outputs != C.shape[0]:
        raise DimensionError(
            f"reference has {reference.n_outputs} outputs but the plant has {C.shape[0]}; "
            "give one reference output per plant output"
        )
    check_plant(A, B, C, D, rtol=rtol)
    if method == "svd":
        core = svd_core(A, B, C, rtol=rtol)
    else:
        if m != 1:
            raise UnsupportedPlantError(
                f"method='canonical' is the SISO method of eqs. (1)-(4); the plant has {m} "
                "inputs: use method='svd'"
            )
        # deg b(s) = number of zeros, from the orthogonal deflation (QZ on the Rosenbrock
        # pencil finds spurious huge zeros for relative degrees >= 3)
        zero_count = svd_core(A, B, C, rtol=rtol).J.shape[0]
        core = canonical_core(A, B, C, zero_count=zero_count)
    return StateTrajectory(
        normalized,
        reference,
        core,
        method=method,
        preactuation_tol=float(preactuation_tol),
        axis_rtol=float(axis_rtol),
    )


def _check_smoothness(reference: Reference, orders: np.ndarray) -> None:
    """``u_d`` uses ``y_i^(orders_i)``: derivatives ``0..orders_i - 1`` must be continuous."""
    continuity = reference.continuity
    for output, order in enumerate(orders):
        needed = int(order) - 1
        have = int(continuity[:, output].min())
        if have < needed:
            where = reference.breakpoints[int(np.argmin(continuity[:, output]))]
            raise SmoothnessError(
                f"reference output {reference.names[output]!r} is only C^{have} (derivative "
                f"{have + 1} jumps at t = {where:g} s), but this plant needs derivatives "
                f"0..{needed} of it continuous (C^{needed}) or x_d / u_d would contain an "
                f"impulse; use a smoother reference, e.g. point_to_point(..., "
                f"order={max(2 * needed + 1, 3)})"
            )


def _derivative_coefficients(coefficients: np.ndarray, order: int) -> np.ndarray:
    """Lowest-power-first coefficients ``(d + 1, K, p)`` of the ``order``-th derivative."""
    degree = coefficients.shape[0] - 1
    result = np.zeros_like(coefficients)
    for power in range(order, degree + 1):
        result[power - order] = coefficients[power] * (
            math.factorial(power) / math.factorial(power - order)
        )
    return result


class StateTrajectory:
    """The state trajectory ``x_d(t)`` and input ``u_d(t)`` for one plant and reference.

    Built by :func:`state_trajectory`. Callable: ``xd(t)`` returns ``x_d`` at the instants
    ``t`` with shape ``(len(t), n)``, ``xd(t, derivative=1)`` the exact ``x_d'``.

    Attributes
    ----------
    plant : control.StateSpace
        The plant, in exactly the realization ``x_d`` is expressed in.
    reference : Reference
    method : str
    zeros : ndarray of complex
        The plant's invariant zeros (the eigenvalues of the zero dynamics).
    start : float
        Earliest instant (s) at which ``x_d`` differs from its initial steady state;
        before the reference's start when unstable zeros need preactuation.
    preactuation : float
        ``reference.start - start`` in s (0 without unstable zeros).
    orders : ndarray of int, shape (m,)
        Per output ``i``, ``x_d`` uses ``y_i, ..., y_i^(orders_i - 1)`` and ``u_d`` one more.
    n_states, n_inputs, n_outputs : int
    """

    def __init__(
        self,
        plant: control.StateSpace,
        reference: Reference,
        core: Core,
        *,
        method: str,
        preactuation_tol: float,
        axis_rtol: float,
    ):
        A, B, C, _ = plant_matrices(plant)
        self.plant = plant
        self.reference = reference
        self.method = method
        self.n_states, self.n_inputs = B.shape
        self.n_outputs = C.shape[0]
        self.orders = read_only(core.orders)
        self._A = A
        U, singular_values, Vt = np.linalg.svd(B, full_matrices=False)
        self._B_pinv = (Vt.T / singular_values[None, :]) @ U.T
        zeros = np.linalg.eigvals(core.J) if core.J.size else np.zeros(0, dtype=complex)
        self.zeros = read_only(zeros[np.lexsort((zeros.imag, zeros.real))])
        scale = max(np.linalg.norm(A, 1), 1e-300)
        on_axis = np.abs(zeros.real) <= axis_rtol * scale
        if np.any(on_axis):
            raise UnsupportedPlantError(
                f"plant has invariant zeros on or near the imaginary axis ({zeros[on_axis]}); "
                "neither a causal nor an anti-causal inverse exists for them"
            )
        _check_smoothness(reference, core.orders)
        self._build(core, preactuation_tol)

    # ---- construction -------------------------------------------------------------
    def _build(self, core: Core, tol: float) -> None:
        n, m = self.n_states, self.n_inputs
        reference = self.reference
        breakpoints = np.array(reference.breakpoints)
        degree = reference.degree
        k = core.J.shape[0]
        # ordered real Schur form, stable block first, then decouple (Sylvester)
        if k:
            T, V, stable = scipy.linalg.schur(core.J, output="real", sort="lhp")
        else:
            T, V, stable = np.zeros((0, 0)), np.zeros((0, 0)), 0
        T11, T12, T22 = T[:stable, :stable], T[:stable, stable:], T[stable:, stable:]
        if 0 < stable < k:
            Y = scipy.linalg.solve_sylvester(T11, -T22, -T12)
        else:
            Y = np.zeros((stable, k - stable))
        to_eta = np.eye(k)
        to_eta[:stable, stable:] = -Y
        to_eta = to_eta @ V.T  # eta = to_eta xi
        from_eta = np.eye(k)
        from_eta[:stable, stable:] = Y
        X_eta = core.X_slow @ (V @ from_eta)
        # particular solution xi_p = sum_k Q_k y^(k), Q_k = -J^-(k+1) G1 (solves, no inverse)
        Q = np.zeros((degree + 1, k, m))
        if k:
            factor = scipy.linalg.lu_factor(core.J)
            current = -scipy.linalg.lu_solve(factor, core.G1)
            for order in range(degree + 1):
                Q[order] = current
                current = scipy.linalg.lu_solve(factor, current)
        total = np.einsum("ij,kjm->kim", core.X_slow, Q)
        nu = core.fast.shape[0]
        for order in range(min(nu, degree + 1)):
            total[order] += core.fast[order]
        # x_poly on each piece as one PPoly (lowest-first coefficients, then reversed)
        lowest = np.array(reference.coefficients)[::-1]
        x_coefficients = np.zeros((degree + 1, lowest.shape[1], n))
        for order in range(degree + 1):
            x_coefficients += np.einsum(
                "nm,dkm->dkn", total[order], _derivative_coefficients(lowest, order)
            )
        self._poly = scipy.interpolate.PPoly(x_coefficients[::-1], breakpoints, extrapolate=False)
        self._poly_derivative = self._poly.derivative()
        self._x_initial = total[0] @ reference.initial_value
        self._x_final = total[0] @ reference.final_value
        # jumps of eta_p at the break points
        Q_eta = np.einsum("ij,kjm->kim", to_eta, Q)
        jumps = np.zeros((breakpoints.size, k))
        for index, instant in enumerate(breakpoints):
            right = reference.derivatives_at(instant, degree + 1, side="right")
            left = reference.derivatives_at(instant, degree + 1, side="left")
            jumps[index] = np.einsum("kim,km->i", Q_eta, right - left)
        widths = np.diff(breakpoints)
        Js, Ju = T11, T22
        # stable: h_j = e^{Js w_{j-1}} h_{j-1} + Delta_j, used for t >= t_j
        self._stable = Propagator(Js, X_eta[:, :stable])
        self._h = np.zeros((breakpoints.size, stable))
        for index in range(breakpoints.size):
            carried = (
                scipy.linalg.expm(Js * widths[index - 1]) @ self._h[index - 1] if index else 0.0
            )
            self._h[index] = carried + jumps[index, :stable]
        # anti-stable: a_b = e^{-Ju w_b} a_{b+1} + Delta_b, used for t < t_b
        self._unstable = Propagator(Ju, X_eta[:, stable:])
        self._a = np.zeros((breakpoints.size, k - stable))
        for index in range(breakpoints.size - 1, -1, -1):
            carried = 0.0
            if index < breakpoints.size - 1:
                carried = scipy.linalg.expm(-Ju * widths[index]) @ self._a[index + 1]
            self._a[index] = carried + jumps[index, stable:]
        self._breakpoints = breakpoints
        self.preactuation = self._preactuation_length(Ju, tol)
        self.start = float(breakpoints[0] - self.preactuation)

    def _preactuation_length(self, Ju: np.ndarray, tol: float) -> float:
        """Length before the reference's start after which the anti-causal part is below
        ``tol`` times its largest break-point value: first from the slowest unstable zero,
        ``ln(1/tol) / min Re z``, then lengthened until the actual tail meets it (this
        covers non-normal and repeated zeros)."""
        if Ju.size == 0:
            return 0.0
        largest = np.linalg.norm(self._a, axis=1).max()
        tail = self._a[0]
        if largest == 0.0 or np.linalg.norm(tail) <= tol * largest:
            return 0.0
        slowest = np.linalg.eigvals(Ju).real.min()
        length = math.log(1.0 / tol) / slowest
        for _ in range(200):
            if np.linalg.norm(scipy.linalg.expm(-Ju * length) @ tail) <= tol * largest:
                break
            length *= 1.25
        return float(length)

    # ---- evaluation -------------------------------------------------------------
    def __call__(self, t, derivative: int = 0) -> np.ndarray:
        """``x_d(t)`` (``derivative=0``) or the exact ``x_d'(t)`` (``derivative=1``).

        Parameters
        ----------
        t : float or array_like of shape (K,)
            Instants in s.
        derivative : {0, 1}

        Returns
        -------
        ndarray of shape (K, n)
            In the plant's realization (units of its states). At a break point of the
            reference, ``x_d'`` is the right-hand value.
        """
        t = times_array(t)
        if isinstance(derivative, bool) or derivative not in (0, 1):
            raise ParameterError(f"derivative must be 0 or 1, got {derivative!r}")
        breakpoints = self._breakpoints
        last = breakpoints.size - 1
        piece = np.searchsorted(breakpoints, t, side="right") - 1
        result = np.zeros((t.size, self.n_states))
        inside = (piece >= 0) & (piece < last)
        polynomial = self._poly_derivative if derivative else self._poly
        if np.any(inside):
            result[inside] = polynomial(t[inside])
        if derivative == 0:
            result[piece < 0] = self._x_initial
            result[piece == last] = self._x_final
        if not (self._h.shape[1] or self._a.shape[1]):
            return result  # no zero dynamics: x_d is the polynomial part alone
        active = t >= self.start
        order = np.argsort(piece, kind="stable")
        sorted_piece = piece[order]
        for group in range(-1, last + 1):
            lo, hi = np.searchsorted(sorted_piece, [group, group + 1])
            if lo == hi:
                continue
            members = order[lo:hi]
            if group >= 0 and self._h.shape[1]:
                tau = t[members] - breakpoints[group]
                result[members] -= self._stable.apply(tau, self._h[group], derivative)
            if group < last and self._a.shape[1]:
                members = members[active[members]]
                tau = np.minimum(t[members] - breakpoints[group + 1], 0.0)
                result[members] += self._unstable.apply(tau, self._a[group + 1], derivative)
        return result

    def input(self, t) -> np.ndarray:
        """The continuous-time input ``u_d(t) = B^+ (x_d' - A x_d)``, shape ``(len(t), m)``,
        in the plant's input units; ``x_d' - A x_d`` lies in the range of ``B`` exactly."""
        t = times_array(t)
        residual = self(t, derivative=1) - self(t) @ self._A.T
        return residual @ self._B_pinv.T

    def __repr__(self) -> str:
        return (
            f"StateTrajectory(method={self.method!r}, states={self.n_states}, "
            f"outputs={self.n_outputs}, zeros={self.zeros.size}, start={self.start:g} s, "
            f"preactuation={self.preactuation:g} s)"
        )
