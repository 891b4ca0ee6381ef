"""State trajectory generation: the ``x_d(t)`` that goes with an output reference ``y_d(t)``.

``C x_d = y_d`` and ``x_d' - A x_d = B u_d`` for an input ``u_d(t)``, exactly, for any
piecewise-polynomial reference (:class:`mrff.Reference`). Two methods:

``"svd"``
    The paper's MIMO method, eqs. (7)-(19), for square plants in any realization. The
    pencil of eq. (16) is split numerically, by an orthogonal staircase deflation of its
    infinite eigenvalues (:func:`mrff.numerics.staircase.svd_core`; every rank decision an SVD —
    QZ finds an infinite eigenvalue of index k only to eps^(1/k)), into a polynomial part
    built from derivatives of ``y_d`` and a dynamic part whose poles are the plant's
    invariant zeros.
``"canonical"``
    The paper's SISO method, eqs. (1)-(4), on the controllable canonical form, mapped into
    the user's realization.

The dynamic part ``xi' = J xi + G1 y`` is split by speed. An ordered real Schur form,
after a diagonal balancing of ``J`` and of its Schur form (so that ``||J||`` is about
``max |z|`` in any realization) and decoupled by a Sylvester solve (as the
stable/anti-stable split), separates the zeros at the widest ratio gap in ``|z|`` near
``|z| L = _FAST`` (``L`` the shortest piece), so the decoupling is well conditioned; if
the fast side fails the test below, at the next wide gap above:

- **fast** zeros (``|z| L >~ 16``, and the particular solution's terms shrink on every
  piece): the full particular solution ``-sum_k J^-(k+1) G1 y^(k)`` has no cancellation
  (a polynomial, stored with the rest of ``x_d``), and the homogeneous corrections
  ``e^{J (t - t_b)} Delta_b`` decay away from their break points: both in closed form,
  the corrections evaluated per instant (modal, in real arithmetic), on no grid.
- **slow** zeros: the full particular solution would cancel catastrophically
  (``(|z| L)^-(d+1)`` of the digits), so a truncated one plus a Taylor series on
  sub-intervals with ``||J_slow|| l <= 1/4``; the split bounds ``|z_slow| L <= 64``, so
  the grid is coarse (about ``256 w / L`` sub-intervals on a piece of width ``w`` for a
  well-conditioned ``J``; 139 for the n = 100 random plant with zeros to 1.6e4 rad/s,
  5133 with everything on the grid).

Either way the error is round-off, checked against a 50-digit reference.
Stable zeros run forward (causal); unstable zeros run backward from the end of the
reference (stable inversion), so that ``x_d`` starts before the reference does
(preactuation), truncated where the anti-causal part has decayed to a stated tolerance.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import numpy as np
import scipy.interpolate
import scipy.linalg

from mrff._validate import positive_scalar, read_only, times_array
from mrff.errors import (
    DimensionError,
    MRFFTypeError,
    NonFiniteError,
    ParameterError,
    SmoothnessError,
    UnsupportedPlantError,
)
from mrff.numerics.allocation import allocation_matrix
from mrff.numerics.propagator import Propagator
from mrff.numerics.rows import fill_rows
from mrff.numerics.staircase import (
    Core,
    Memo,
    canonical_core,
    check_plant,
    content_key,
    svd_core,
    zero_scale,
)
from mrff.plant import PlantLike, _plant_and_matrices, plant_matrices
from mrff.reference import Reference, match_outputs

if TYPE_CHECKING:  # python-control loads only when a plant is built
    import control

__all__ = ["StateTrajectory", "state_trajectory"]

METHODS = ("svd", "canonical")


def state_trajectory(
    plant: PlantLike,
    reference: Reference,
    *,
    input_allocation=None,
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
        ``p`` outputs, ``n >= p`` states (``n = p``: ``x_d = C^-1 y_d``), ``D = 0``,
        minimal. Square (``m = p``, ``rank B = m``), or over-actuated (``m > p``, see
        ``input_allocation``). ``x_d`` is expressed in exactly this realization.
    reference : Reference
        The output reference ``y_d(t)`` with ``p`` outputs, SI units.
    input_allocation : array_like of shape (m, p), optional
        For plants with more inputs than outputs: the allocation ``T``, ``u = T v``. The
        state trajectory is made for the square plant ``(A, B T, C)`` (``rank B T = p``);
        it is one of the original plant too (``x_d' - A x_d = B (T v_d)``, same states),
        and :meth:`StateTrajectory.input` returns ``u_d = T v_d``. By default (None, and
        ``m > p``) the minimum-norm ``T = G^+`` of the decoupling matrix ``G`` (rows
        ``c_i A^(r_i - 1) B``: for a motion stage the force geometry, accelerations of the
        measured axes per actuator force), so that ``G T = I``: invariant under changes of
        the state coordinates and of the output units (:mod:`mrff.numerics.allocation`).
        For ``m = p`` None means no allocation (``T = I``).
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
        Zeros with ``|Re z| <= axis_rtol * ||J_b||_1`` count as on the imaginary axis
        (``J_b``: the diagonally balanced zero dynamics, whose eigenvalues are the zeros;
        :func:`mrff.numerics.staircase.zero_scale`), so the decision does not depend on the
        units of the states or on poles far from the zeros.

    Returns
    -------
    StateTrajectory

    Raises
    ------
    UnsupportedPlantError
        Fewer inputs than outputs, ``n < p``, ``D != 0``, rank-deficient ``B`` (or
        ``B T``: ``input_allocation``) or ``C``, a rank-deficient decoupling matrix (the
        default allocation),
        uncontrollable or unobservable modes, a non-invertible transfer matrix, zeros on
        or near the imaginary axis (including ``s = 0``); ``method="canonical"`` on a MIMO
        plant.
    SmoothnessError
        If the reference is not smooth enough: ``x_d`` or ``u_d`` would contain an impulse.
        The message names the derivative order needed.
    DimensionError
        If the reference's output count differs from the plant's, or
        ``input_allocation`` is not ``(m, p)``.
    NonFiniteError
        If ``input_allocation`` holds NaN or infinity.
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
    normalized, (A, B, C, D), checked = _plant_and_matrices(plant)  # as_plant, checked once
    if not isinstance(reference, Reference):
        raise MRFFTypeError(
            f"reference must be an mrff.Reference (e.g. point_to_point(...)), got "
            f"{type(reference).__name__}"
        )
    reference = match_outputs(reference, normalized.output_labels)  # by name: one rule
    if method not in METHODS:
        raise ParameterError(f"method must be one of {METHODS}, got {method!r}")
    for name, value in (
        ("preactuation_tol", preactuation_tol),
        ("rtol", rtol),
        ("axis_rtol", axis_rtol),
    ):
        if positive_scalar(value, name) >= 1.0:
            raise ParameterError(f"{name} must be in (0, 1), got {value}")
    _n, m = B.shape
    if reference.n_outputs != C.shape[0]:
        raise DimensionError(
            f"reference has {reference.n_outputs} outputs but the plant has {C.shape[0]}; "
            "give one reference output per plant output"
        )
    allocation = None
    if input_allocation is not None or m > C.shape[0]:
        # over-actuated: the square plant (A, B T, C) (mrff.numerics.allocation)
        allocation = allocation_matrix(A, B, C, D, input_allocation, rtol=rtol)
        core = _core(
            A, B @ allocation, C, D @ allocation, method, rtol, given=input_allocation is not None
        )
    else:
        core = _square_core(A, B, C, D, method, rtol, checked.key)
    return StateTrajectory(
        normalized,
        reference,
        core,
        method=method,
        preactuation_tol=float(preactuation_tol),
        axis_rtol=float(axis_rtol),
        input_allocation=allocation,
        _matrices=(A, B, C, D),
    )


#: The cores of the last few square plants :func:`state_trajectory` analysed (plant-level:
#: the checks of :func:`~mrff.numerics.staircase.check_plant` and the descriptor split),
#: keyed by the exact bytes of ``A, B, C, D``, the method and ``rtol``; the cores are
#: frozen with read-only arrays, the same object whether computed or recalled.
_CORES = Memo(8)


def _square_core(A, B, C, D, method: str, rtol, matrices_key=None) -> Core:
    """:func:`_core` of a plant without input allocation, from :data:`_CORES` when the
    same plant (bit for bit) was analysed with the same method and ``rtol``
    (``matrices_key``: ``content_key(A, B, C, D)`` if known)."""
    if matrices_key is None:
        matrices_key = content_key(A, B, C, D)
    key = (matrices_key, method, float(rtol))
    core = _CORES.get(key)
    if core is None:
        core = _frozen(_core(A, B, C, D, method, rtol, given=None))
        _CORES.put(key, core)
    return core


def _frozen(core: Core) -> Core:
    """``core`` with read-only copies of its arrays (it is shared through :data:`_CORES`)."""
    return Core(
        J=read_only(core.J),
        G1=read_only(core.G1),
        X_slow=read_only(core.X_slow),
        fast=read_only(core.fast),
        orders=read_only(core.orders),
    )


def _core(A, B, C, D, method: str, rtol, *, given: bool | None) -> Core:
    """The checks of :func:`~mrff.numerics.staircase.check_plant` and the core of the
    square plant ``(A, B, C, D)`` (with an allocation ``T`` already applied: ``B T`` and
    ``D T``; ``given`` says whether the user gave ``T``, None without one)."""
    m = B.shape[1]
    try:
        check_plant(A, B, C, D, rtol=rtol)
    except UnsupportedPlantError as exc:
        if given is None:
            raise
        raise UnsupportedPlantError(
            f"the allocated square plant (A, B T, C) (T = input_allocation"
            f"{'' if given else ', the minimum-norm default'}): {exc}; "
            "choose another input_allocation"
        ) from exc
    if method == "svd":
        return svd_core(A, B, C, rtol=rtol)
    if m != 1:
        raise UnsupportedPlantError(
            f"method='canonical' is the SISO method of eqs. (1)-(4); the plant has {m} "
            f"{'allocated ' if given is not None else ''}inputs: use method='svd'"
        )
    # deg b(s) = number of zeros, from the orthogonal deflation (QZ on the Rosenbrock
    # pencil finds spurious huge zeros for relative degrees >= 3)
    zero_count = svd_core(A, B, C, rtol=rtol).J.shape[0]
    return canonical_core(A, B, C, zero_count=zero_count)


def _check_smoothness(reference: Reference, orders: np.ndarray) -> None:
    """``u_d`` uses ``y_i^(orders_i)``: derivatives ``0..orders_i - 1`` must be continuous."""
    continuity = reference.continuity
    smoothness = continuity.min(axis=0).tolist()
    for output, order in enumerate(orders.tolist()):
        needed = order - 1
        have = smoothness[output]
        if have < needed:
            where = reference.breakpoints[int(np.argmin(continuity[:, output]))]
            raise SmoothnessError(
                f"reference output {reference.names[output]!r} is only C^{have} (derivative "
                f"{have + 1} jumps at t = {where:g} s), but this plant needs derivatives "
                f"0..{needed} of it continuous (C^{needed}) or x_d / u_d would contain an "
                f"impulse; use a smoother reference, e.g. point_to_point(..., "
                f"order={max(2 * needed + 1, 3)}){_profile_hint(needed)}"
            )


def _profile_hint(needed: int) -> str:
    """The motion_profile that is smooth enough: order ``k`` is C^(k-1) (k = 2, 3, 4)."""
    limits = {1: "velocity=..., acceleration=...", 2: "..., jerk=...", 3: "..., jerk=..., snap=..."}
    return f" or motion_profile({limits[needed]})" if needed in limits else ""


# Sub-intervals of the zero dynamics have ||J||_1 l <= _THETA; the Taylor series of eta is
# truncated where its tail is below 2^-64 of the natural scale (see _series_terms).
_THETA = 0.25
# Zeros with |z| times the shortest piece above about _FAST are evaluated in closed form.
_FAST = 16.0
# Fallback splits between slow and fast zeros only at gaps |z_fast| / |z_slow| >= _GAP.
_GAP = 1.25


def _powers(J: np.ndarray, G: np.ndarray, count: int) -> np.ndarray:
    """``M_q = J^-q G`` for ``q = 0..count``, shape ``(count + 1, k, m)`` (solves)."""
    M = np.zeros((count + 1, *G.shape))
    if J.size:
        factor = scipy.linalg.lu_factor(J)
        M[0] = G
        for order in range(1, count + 1):
            M[order] = scipy.linalg.lu_solve(factor, M[order - 1])
    return M


def _steady_map(J: np.ndarray, G: np.ndarray) -> np.ndarray:
    """``J^-1 G``: ``-J^-1 G y`` is the steady state of ``xi' = J xi + G y``."""
    return _powers(J, G, 1)[1]


def _split(J: np.ndarray, select) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``J = F blockdiag(T1, T2) F^-1`` with ``eig T1`` the eigenvalues ``select`` picks:
    an ordered real Schur form ``J = V [[T1, T12], [0, T2]] V^T`` decoupled by the
    Sylvester solution ``T1 Y - Y T2 = -T12``. Returns ``T1, T2, F^-1, F``."""
    k = J.shape[0]
    if k == 0:
        return J, J, np.eye(0), np.eye(0)
    T, V, count = scipy.linalg.schur(J, output="real", sort=select)
    T1, T12, T2 = T[:count, :count], T[:count, count:], T[count:, count:]
    Y = np.zeros((count, k - count))
    if 0 < count < k:
        Y = scipy.linalg.solve_sylvester(T1, -T2, -T12)
    to, back = np.eye(k), np.eye(k)
    to[:count, count:], back[:count, count:] = -Y, Y
    return T1, T2, to @ V.T, V @ back


def _speed_threshold(moduli: np.ndarray, shortest: float) -> float:
    """The ``|z|`` separating slow from fast zeros: the widest ratio gap in ``|z|`` with the
    fast side at ``_FAST <= |z| shortest <= 4 _FAST`` (``shortest`` the shortest piece),
    so that the Sylvester decoupling is well conditioned; ``inf`` if no zero is fast."""
    moduli = np.sort(moduli)
    low, high = _FAST / shortest, 4.0 * _FAST / shortest
    first = int(np.searchsorted(moduli, low))
    if first == moduli.size:
        return math.inf
    last = int(np.searchsorted(moduli, high, side="right"))
    candidates = np.arange(first, min(max(last, first + 1), moduli.size))  # fast: moduli[i:]
    below = np.concatenate([[0.0], moduli])[candidates]  # the fastest slow zero, per split
    with np.errstate(divide="ignore"):
        split = int(candidates[np.argmax(moduli[candidates] / below)])
    below = moduli[split - 1] if split else 0.5 * moduli[0]
    return math.sqrt(below * moduli[split])


def _fallback_limits(moduli: np.ndarray, threshold: float) -> list[float]:
    """The speed limits to try after ``threshold``, slowest first: the geometric means of
    the gaps in ``|z|`` above it that are wide (ratio >= ``_GAP``) so that the decoupling
    stays well conditioned, then ``inf`` (all zeros slow)."""
    moduli = np.sort(moduli[moduli > threshold])
    wide = moduli[1:] >= _GAP * moduli[:-1]
    return [*np.sqrt(moduli[1:] * moduli[:-1])[wide].tolist(), math.inf]


def _schur_balanced(J: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``J = W T W^-1`` with ``T`` a real Schur form of ``J``, diagonally balanced (exact
    powers of 2), and ``W = V D``: returns ``T, W^-1, W``.

    A plant whose state coordinates mix very different units (e.g. a dense orthogonal
    rotation of positions and velocities, which no diagonal balancing of the plant undoes)
    has a zero dynamics ``J`` far from normal: ``||J|| ~ w^2`` for zeros at ``|z| ~ w``.
    Its Schur form shows the cause as unbalanced 2x2 blocks ``[[a, b], [c, a]]`` with
    ``|b| >> |c|`` (``|b c| = w^2``) or large couplings, which a diagonal scaling of the
    Schur form removes; ``||T||`` is then about ``max |z|``, and so are the grid of the
    slow part and the speed test of the fast part, whatever the realization."""
    k = J.shape[0]
    if k == 0:
        return J, np.eye(0), np.eye(0)
    T, V = scipy.linalg.schur(J, output="real")
    T, (scaling, _) = scipy.linalg.matrix_balance(T, permute=False, separate=True)
    return T, V.T / scaling[:, None], V * scaling[None, :]


def _blocks(J, G, lowest, widths):
    """The decoupled blocks ``[slow stable, slow anti-stable, fast stable, fast
    anti-stable]`` of ``J`` and the maps ``to_eta``, ``from_eta`` (``eta = to_eta xi``).

    Fast: ``|z| >= ~_FAST / shortest piece``, and on every piece the particular solution
    ``-sum_q J^-(q+1) G y^(q)`` has decreasing terms (:func:`_particular_orders` keeps
    them all). If the fast side of the first split fails that test (e.g. a zero with
    ``|z| L ~ 25`` whose terms still grow on a degree-15 piece), the split moves up to the
    next wide gap in ``|z|`` (:func:`_fallback_limits`), so that zeros far faster than the
    reference (a balanced truncation's ``~1e6`` rad/s) stay in closed form; only when no
    split passes are all zeros slow (exact, only slower)."""
    degree = lowest.shape[0] - 1
    # a diagonal (exact, power-of-2) balancing first: companion matrices (the canonical
    # method's J) are badly scaled, and the Sylvester decoupling would amplify it; then
    # the balanced Schur form (non-normality that no diagonal scaling of J removes)
    J, scaling = scipy.linalg.matrix_balance(J, permute=False, separate=True)
    scaling = scaling[0]
    J, to_schur, from_schur = _schur_balanced(J)
    G = to_schur @ (G / scaling[:, None])
    moduli = np.abs(np.linalg.eigvals(J))
    threshold = _speed_threshold(moduli, float(widths.min()))
    for limit in (threshold, *_fallback_limits(moduli, threshold)):
        slow, fast, to, back = _split(J, lambda re, im, limit=limit: np.hypot(re, im) < limit)
        parts = [_split(block, "lhp") for block in (slow, fast)]
        to = scipy.linalg.block_diag(parts[0][2], parts[1][2]) @ to
        back = back @ scipy.linalg.block_diag(parts[0][3], parts[1][3])
        blocks = [parts[0][0], parts[0][1], parts[1][0], parts[1][1]]
        count = fast.shape[0]
        if count == 0:
            break
        M = _powers(scipy.linalg.block_diag(blocks[2], blocks[3]), (to @ G)[-count:], degree + 1)
        if np.all(_particular_orders(M, lowest, widths) == degree):
            break
    to, back = to @ to_schur, from_schur @ back
    return blocks, to / scaling[None, :], scaling[:, None] * back


class _FastPart:
    """The fast blocks (``|z| L >= ~_FAST`` on every piece) in closed form.

    On piece ``b`` the full particular solution ``p = -sum_{q <= d} J^-(q+1) G y^(q)``
    (terms decreasing: no cancellation; a polynomial, added to the PPoly) plus the
    homogeneous ``e^{J_s (t - t_b)} c_b`` (stable block, anchored at the piece's start,
    run forward from rest) and ``e^{J_u (t - t_{b+1})} d_b`` (anti-stable block, anchored
    at its end, run backward from the final steady state). Both decay away from their
    anchors, so no sub-interval grid: they are evaluated per instant by a
    :class:`~mrff.numerics.propagator.Propagator`."""

    def __init__(self, Ts, Tu, G, X, reference, widths, breakpoints, initial, final):
        degree = reference.degree
        stable = Ts.shape[0]
        self.size = stable + Tu.shape[0]
        self.breakpoints = breakpoints
        Q = -_powers(scipy.linalg.block_diag(Ts, Tu), G, degree + 1)[1:]
        self.polynomial = np.einsum("nk,qkm->qnm", X, Q)  # coefficients of y^(q) in x_d
        self.X_stable, self.X_unstable = X[:, :stable], X[:, stable:]
        self.stable, self.unstable = Propagator(Ts, self.X_stable), Propagator(Tu, X[:, stable:])
        pieces = widths.size
        full = np.full(pieces, degree)
        left = _taylor_shift(reference, np.arange(pieces), np.zeros(pieces))
        right = _taylor_shift(reference, np.arange(pieces), widths)
        at_start, at_end = _particular_value(Q, left, full), _particular_value(Q, right, full)
        initial_gap = _particular_value(Q, left[:1] - _constant(initial, left.shape), full[:1])[0]
        final_gap = _particular_value(Q, right[-1:] - _constant(final, right.shape), full[:1])[0]
        jumps = at_start[1:] - at_end[:-1]  # p(t_b+) - p(t_b-), b = 1..K-1
        self.c = np.zeros((pieces, stable))
        state = -initial_gap[:stable]
        for b in range(pieces):
            self.c[b] = state
            state = scipy.linalg.expm(Ts * widths[b]) @ state
            if b + 1 < pieces:
                state = state - jumps[b, :stable]
        self.stable_tail = state + final_gap[:stable]
        self.d = np.zeros((pieces, Tu.shape[0]))
        state = -final_gap[stable:]
        steps = [scipy.linalg.expm(-Tu * width) for width in widths]
        for b in range(pieces - 1, -1, -1):
            self.d[b] = state
            state = steps[b] @ state + (jumps[b - 1, stable:] if b else 0.0)
        self.unstable_tail = initial_gap[stable:] + steps[0] @ self.d[0]
        # eta_u at t_b+ and after the end, minus its initial steady state
        values = at_start[:, stable:] + np.einsum("bij,bj->bi", np.array(steps), self.d)
        steady = Q[0, stable:]
        self.deviations = np.vstack([values, steady @ final]) - steady @ initial

    def evaluate(self, t: np.ndarray, piece: int | np.integer, derivative: int) -> np.ndarray:
        """The homogeneous part on ``piece`` at ``t`` (all in that piece), ``(len(t), n)``."""
        start, end = self.breakpoints[piece], self.breakpoints[piece + 1]
        return self.stable.apply(t - start, self.c[piece], derivative) + self.unstable.apply(
            t - end, self.d[piece], derivative
        )


def _taylor_shift(reference: Reference, piece: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Taylor coefficients of the reference at ``breakpoints[piece] + offset``.

    The result, shape ``(len(piece), d + 1, m)``, holds ``y^(i)(t_s) / i!`` from the
    polynomial of ``piece[s]`` (``offset = width``: its left limit at the piece's end),
    evaluated from the reference's normalized Bernstein form (stable at any order; a Taylor
    shift of the power coefficients in ``t`` would cancel like ``sum |c_j| h^j``)."""
    widths = np.diff(np.asarray(reference.breakpoints))
    tau = np.clip(offset / widths[piece], 0.0, 1.0)
    return reference._taylor(piece, tau)  # all orders at once, as _pieces order by order


def _reference_counts(reference: Reference) -> np.ndarray:
    """Sub-intervals per piece so that x_d's power basis on each is well conditioned: on
    a sub-interval of ``sigma`` of a piece, the Taylor terms of a degree-``d`` polynomial
    are at most ``C(d, i) (2 sigma)^i max|b|`` (``b`` its Bernstein coefficients), their
    sum ``(1 + 2 sigma)^d max|b|``; ``sigma`` keeps that within 16 ``max|b|``."""
    degree = reference.degree
    if degree == 0:
        return np.ones(np.asarray(reference.breakpoints).size - 1, dtype=np.int64)
    sigma = 0.5 * (16.0 ** (1.0 / degree) - 1.0)
    count = max(1, math.ceil(1.0 / sigma))
    return np.full(np.asarray(reference.breakpoints).size - 1, count, dtype=np.int64)


def _grid(breakpoints: np.ndarray, counts: np.ndarray):
    """Equal sub-intervals, ``counts[j]`` on piece ``j``: their piece, starts and the grid."""
    widths = np.diff(breakpoints)
    piece = np.repeat(np.arange(widths.size), counts)
    first = np.cumsum(counts) - counts
    within = np.arange(piece.size) - np.repeat(first, counts)
    starts = breakpoints[piece] + widths[piece] * (within / counts[piece])
    return piece, starts, np.append(starts, breakpoints[-1])


def _reference_grid(reference: Reference) -> tuple[np.ndarray, np.ndarray]:
    """The grid of :func:`_grid` on the reference's own sub-intervals
    (:func:`_reference_counts`) and the reference's Taylor coefficients at their starts
    (:func:`_taylor_shift`), read-only, kept with the (immutable) reference."""
    kept = reference._differences.get("grid")
    if kept is None:
        breakpoints = np.array(reference.breakpoints)
        piece, starts, grid = _grid(breakpoints, _reference_counts(reference))
        grid.setflags(write=False)
        kept = (grid, _taylor_shift(reference, piece, starts - breakpoints[piece]))
        reference._differences["grid"] = kept
    return kept


@functools.lru_cache(maxsize=64)
@functools.lru_cache(maxsize=256)
def _derivative_scale(degree: int, order: int) -> np.ndarray:
    """``(i + order)! / i!``, ``i = 0..degree - order``: the Taylor coefficients of
    ``y^(order)`` from those of ``y`` (read-only)."""
    scale = np.array(
        [math.factorial(i + order) / math.factorial(i) for i in range(degree + 1 - order)]
    )
    scale.setflags(write=False)
    return scale


def _polynomial_part(fast: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """Taylor coefficients ``(S, d + 1, n)`` of ``sum_k fast[k] y^(k)`` from those of ``y``
    (``inputs``, shape ``(S, d + 1, m)``)."""
    degree = inputs.shape[1] - 1
    result = np.zeros((inputs.shape[0], degree + 1, fast.shape[1]))
    for order in range(min(fast.shape[0], degree + 1)):
        # y^(order) has Taylor coefficients c_{i + order} (i + order)! / i!
        shifted = inputs[:, order:]
        if order:
            shifted = shifted * _derivative_scale(degree, order)[None, :, None]
        result[:, : degree + 1 - order] += shifted @ fast[order].T
    return result


def _power_layout(coefficients: np.ndarray) -> np.ndarray:
    """Taylor coefficients ``(S, order, n)`` in PPoly's layout: ``(order, S, n)``, highest
    power first, C-contiguous."""
    return np.ascontiguousarray(coefficients.transpose(1, 0, 2)[::-1])


def _reference_polynomial(reference: Reference, fast: np.ndarray, inputs: np.ndarray):
    """:func:`_polynomial_part` in PPoly's layout (:func:`_power_layout`), read-only and
    kept with the reference for the last few ``fast`` (keyed by its bytes): the same
    plant and move again build their x_d without recomputing it."""
    return reference._kept(
        ("polynomial", fast.shape, fast.tobytes()),
        lambda: _power_layout(_polynomial_part(fast, inputs)),
        most=4,
    )


def _series_terms(theta: float, degree: int) -> int:
    """Number of Taylor coefficients ``N + 1`` of ``eta`` on a sub-interval with
    ``||J|| l = theta`` and an input of degree ``d``: beyond ``q = d + 1`` the coefficients
    are ``v_q = J^(q-d-1) v_{d+1} (d+1)! / q!``, so the tail after ``N`` is about
    ``theta^(N-d) (d+1)! / (N+1)!`` of the natural scale ``|v_{d+1}| l^(d+1)``."""
    last = degree + 1
    log_tail = -math.inf if theta == 0.0 else math.log(theta)
    while (last - degree) * log_tail + math.lgamma(degree + 2) - math.lgamma(
        last + 2
    ) > -64 * math.log(2.0):
        last += 1
    return last + 1


def _series(J: np.ndarray, start: np.ndarray, forced: np.ndarray, terms: int) -> np.ndarray:
    """Taylor coefficients ``v_q`` (shape ``(terms, S, k)``) of ``delta' = J delta + r`` about
    each sub-interval's start: ``v_0 = delta(t_s)``, ``q v_q = J v_{q-1} + r_{q-1}`` with
    ``r_i`` the input's Taylor coefficients (``forced``, shape ``(S, d + 1, k)``). Exact up
    to the truncation: the forced response is in the series, no particular solution."""
    v = np.empty((terms, *start.shape))
    v[0] = start
    JT = J.T
    for q in range(1, terms):
        current = v[q - 1] @ JT
        if q - 1 < forced.shape[1]:
            current += forced[:, q - 1]
        v[q] = current / q
    return v


def _taylor_step(J: np.ndarray, length: float, terms: int) -> np.ndarray:
    """``sum_{q < terms} (J length)^q / q!``: the homogeneous step of :func:`_series` over
    ``length`` (the same truncated series the pieces evaluate, not ``expm``)."""
    k = J.shape[0]
    rows = _series(J, np.eye(k), np.zeros((k, 1, k)), terms)
    return _horner(rows, np.full(k, length)).T


def _derivative_series(inputs: np.ndarray, order: int) -> np.ndarray:
    """Taylor coefficients of ``y^(order)`` from those of ``y`` (both ``(S, d + 1, m)``)."""
    degree = inputs.shape[1] - 1
    result = np.zeros_like(inputs)
    for i in range(degree + 1 - order):
        result[:, i] = inputs[:, i + order] * (math.factorial(i + order) / math.factorial(i))
    return result


def _pad_orders(fast: np.ndarray, count: int) -> np.ndarray:
    """``fast`` (``(nu, n, m)``) padded with zeros to at least ``count`` orders."""
    padded = np.zeros((max(fast.shape[0], count), *fast.shape[1:]))
    padded[: fast.shape[0]] = fast
    return padded


def _constant(value: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Taylor coefficients ``(1, d + 1, m)`` of the constant ``value``."""
    result = np.zeros((1, *shape[1:]))
    result[0, 0] = value
    return result


def _particular_value(QE: np.ndarray, inputs: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """``sum_{q <= kept_j} QE_q y^(q)`` at the expansion points of ``inputs`` (rows j)."""
    result = np.zeros((inputs.shape[0], QE.shape[1]))
    for order in range(int(kept.max(initial=-1)) + 1):
        rows = kept >= order
        result[rows] += (inputs[rows, order] * math.factorial(order)) @ QE[order].T
    return result


def _particular_orders(M: np.ndarray, lowest: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Per piece, the last order ``K_j`` of the particular solution kept (``-1``: none).

    The terms ``Q_q y^(q)`` are kept while their size bound ``||J^-(q+1) G1|| max|y^(q)|``
    does not grow, starting from the size ``||G1|| max|y| L`` of the forced response over
    the piece: with fast zeros all are kept (the old closed form, accurate there), with
    slow ones none (the sum would cancel catastrophically)."""
    degree = lowest.shape[0] - 1
    norms = np.array([np.linalg.norm(block, 1) for block in M])
    kept = np.full(widths.size, -1)
    for j, width in enumerate(widths):
        sizes = []
        for order in range(degree + 1):
            scale = [
                math.factorial(power) / math.factorial(power - order) * width ** (power - order)
                for power in range(order, degree + 1)
            ]
            sizes.append(np.abs(lowest[order:, j]).T @ np.array(scale))
        sizes = np.array(sizes).max(axis=1)  # max |y^(q)| bound on the piece, per order
        previous = norms[0] * sizes[0] * width
        for order in range(degree + 1):
            bound = norms[order + 1] * sizes[order]
            if bound > previous:
                break
            kept[j], previous = order, bound
    return kept


def _horner(v: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """``sum_q v[q] tau^q`` per sub-interval, shape ``(S, k)``."""
    total = v[-1].copy()
    for q in range(v.shape[0] - 2, -1, -1):
        total = total * tau[:, None] + v[q]
    return total


def _finite(values: np.ndarray, name: str) -> np.ndarray:
    """``values``, or NonFiniteError if any is NaN or infinite (never a silent NaN)."""
    # max and min propagate NaN: two passes, no temporary array
    if values.size and not (np.isfinite(values.max()) and np.isfinite(values.min())):
        raise NonFiniteError(
            f"{name} is not finite at some instants (it overflows a float): the reference's "
            "derivatives or the plant's scale exceed the float range; rescale the plant's "
            "units or use a longer, gentler reference"
        )
    return values


#: Rows of the Vandermonde products of :func:`_evaluate_pieces` at a time (in the cache).
_VANDERMONDE_ROWS = 4096

#: Fewest instants per sub-interval, on average, for which :func:`_evaluate_pieces` uses
#: Vandermonde products instead of scipy's PPoly (which searches every instant's
#: sub-interval and is faster when there are few instants per sub-interval).
_VANDERMONDE_MIN_RUN = 64


def _evaluate_pieces(polynomial, t: np.ndarray, first: int, last: int, out: np.ndarray) -> None:
    """``out[first:last] = polynomial(t[first:last])`` for nondecreasing ``t`` inside the
    polynomial's breakpoints.

    Many instants per sub-interval: each run of instants in one sub-interval is one matrix
    product ``[tau^q] @ c`` of a Vandermonde block (powers by repeated multiplication)
    with the sub-interval's local power coefficients, written in place, ``tau`` measured
    from the sub-interval's start as PPoly does (the rounding bound is the same as
    Horner's, ``~(2 d) eps sum_q |c_q| tau^q``). Few instants per sub-interval: PPoly.
    """
    breaks = polynomial.x
    coefficients = polynomial.c  # (degree + 1, S, n), highest power first
    if (last - first) < _VANDERMONDE_MIN_RUN * (breaks.size - 1):
        out[first:last] = polynomial(t[first:last])
        return
    cuts = np.searchsorted(t, breaks[1:-1], side="right")  # PPoly's intervals [x_i, x_i+1)
    bounds = np.concatenate([[first], np.clip(cuts, first, last), [last]])
    order = coefficients.shape[0]
    powers = np.empty((min(_VANDERMONDE_ROWS, last - first), order), order="F")
    for piece in range(breaks.size - 1):
        begin, end = int(bounds[piece]), int(bounds[piece + 1])
        local = coefficients[::-1, piece, :]  # lowest power first, (degree + 1, n)
        for row in range(begin, end, _VANDERMONDE_ROWS):
            stop = min(row + _VANDERMONDE_ROWS, end)
            block = powers[: stop - row]
            block[:, 0] = 1.0
            if order > 1:
                np.subtract(t[row:stop], breaks[piece], out=block[:, 1])
            for q in range(2, order):
                np.multiply(block[:, q - 1], block[:, 1], out=block[:, q])
            np.matmul(block, local, out=out[row:stop])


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
    orders : ndarray of int, shape (p,)
        Per output ``i``, ``x_d`` uses ``y_i, ..., y_i^(orders_i - 1)`` and ``u_d`` one more.
    input_allocation : ndarray of shape (m, p) or None
        The allocation ``T`` of an over-actuated plant (``u_d = T v_d``; ``zeros`` are
        then those of the square plant ``(A, B T, C)``), None without one.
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
        input_allocation: np.ndarray | None = None,
        _matrices: tuple | None = None,
    ):
        A, B, C, _ = plant_matrices(plant) if _matrices is None else _matrices
        self.plant = plant
        self.reference = reference
        self.method = method
        self.n_states, self.n_inputs = B.shape
        self.n_outputs = C.shape[0]
        self.orders = read_only(core.orders)
        self._core = core
        self._A = A
        self._B = B  # factored when u_d is first asked for (_B_factors)
        self.input_allocation = None if input_allocation is None else read_only(input_allocation)
        if core.J.size == 0:  # no zeros: none to sort or to judge
            self.zeros = read_only(np.zeros(0, dtype=complex))
        else:
            zeros = np.linalg.eigvals(core.J)
            self.zeros = read_only(zeros[np.lexsort((zeros.imag, zeros.real))])
            # judged against the balanced zero dynamics (scale-invariant,
            # mrff.numerics.staircase)
            on_axis = np.abs(zeros.real) <= axis_rtol * zero_scale(core.J)
            if np.any(on_axis):
                raise UnsupportedPlantError(
                    f"plant has invariant zeros on or near the imaginary axis "
                    f"({zeros[on_axis]}); neither a causal nor an anti-causal inverse "
                    "exists for them"
                )
        _check_smoothness(reference, core.orders)
        self._build(core, preactuation_tol)

    # ---- construction -------------------------------------------------------------
    def _build(self, core: Core, tol: float) -> None:
        reference = self.reference
        breakpoints = np.array(reference.breakpoints)
        k = core.J.shape[0]
        coefficients = reference.coefficients  # (d + 1, K, m), highest power first
        self._breakpoints = breakpoints
        # the held values: the first and last Bernstein coefficients, exactly
        bernstein = reference._bernstein
        self._x_initial = core.fast[0] @ bernstein[0, 0]
        self._x_final = core.fast[0] @ bernstein[-1, -1]
        if k == 0:
            # no zero dynamics: x_d is the polynomial part alone, on sub-intervals short
            # enough for its power basis (_reference_counts); the grid and the Taylor
            # coefficients on it depend on the reference alone (kept with it)
            grid, inputs = _reference_grid(reference)
            self._set_polynomial(_reference_polynomial(reference, core.fast, inputs), grid)
            self._stable = self._unstable = self._fast = None
            self.preactuation, self.start = 0.0, float(breakpoints[0])
            return
        widths = np.diff(breakpoints)
        lowest = np.array(coefficients)[::-1]  # (d + 1, K, m), lowest power first
        # eta = to_eta xi: decoupled blocks [slow stable, slow anti-stable, fast stable,
        # fast anti-stable] (ordered real Schur forms, Sylvester decoupling)
        blocks, to_eta, from_eta = _blocks(core.J, core.G1, lowest, widths)
        X_eta, G_eta = core.X_slow @ from_eta, to_eta @ core.G1
        # the steady states from the same decoupled (balanced) blocks the pieces use: an
        # unbalanced J (e.g. a modal beam, ||J|| ~ w_max^2) would lose cond(J) digits, and
        # the held values would not meet the pieces' ends
        Q0 = -_steady_map(scipy.linalg.block_diag(*blocks), G_eta)
        self._x_initial = self._x_initial + X_eta @ (Q0 @ reference.initial_value)
        self._x_final = self._x_final + X_eta @ (Q0 @ reference.final_value)
        slow = blocks[0].shape[0] + blocks[1].shape[0]
        fast_part = _FastPart(  # type: ignore[call-arg]  # blocks[2:] holds two blocks
            *blocks[2:],
            G_eta[slow:],
            X_eta[:, slow:],
            reference,
            widths,
            breakpoints,
            reference.initial_value,
            reference.final_value,
        )
        slow_part = self._slow_part(
            core, blocks[0], blocks[1], G_eta[:slow], X_eta[:, :slow], fast_part, lowest, widths
        )
        # outside the reference's span: homogeneous decay to the steady states
        stable_slow = blocks[0].shape[0]
        self._fast = fast_part if fast_part.size else None
        self._stable = Propagator(
            scipy.linalg.block_diag(blocks[0], blocks[2]),
            np.hstack([X_eta[:, :stable_slow], fast_part.X_stable]),
        )
        self._stable_tail = np.concatenate([slow_part["stable_tail"], fast_part.stable_tail])
        unstable_J = scipy.linalg.block_diag(blocks[1], blocks[3])
        self._unstable = Propagator(
            unstable_J, np.hstack([X_eta[:, stable_slow:slow], fast_part.X_unstable])
        )
        self._unstable_tail = np.concatenate([slow_part["unstable_tail"], fast_part.unstable_tail])
        deviations = np.hstack([slow_part["deviations"], fast_part.deviations])
        self.preactuation = self._preactuation_length(
            unstable_J, self._unstable_tail, deviations, tol
        )
        self.start = float(breakpoints[0] - self.preactuation)

    def _slow_part(self, core, T11, T22, G, X, fast_part, lowest, widths) -> dict:
        """The slow blocks (``|z| L`` small) on the refined grid, into the one PPoly.

        Per piece j, ``eta = p + delta`` with ``p = sum_{q <= K_j} Q_q y^(q)`` a truncated
        particular solution: the terms are kept while they decrease, none when ``|z|``
        times the piece is small (there the full sum cancels catastrophically).
        ``delta' = J delta + r`` with the polynomial ``r = M_{K_j + 1} y^(K_j + 1)`` is its
        Taylor series on sub-intervals with ``||J|| l <= _THETA`` (no particular solution
        in it), and ``eta`` is continuous. The fast blocks' particular solution, a
        polynomial, is added to the PPoly here too."""
        reference = self.reference
        breakpoints = self._breakpoints
        degree = reference.degree
        stable = T11.shape[0]
        k = stable + T22.shape[0]
        J_eta = scipy.linalg.block_diag(T11, T22)
        M = _powers(J_eta, G, degree + 1)  # M_q = J^-q G (solves); Q_q = -M_{q+1}
        Q = -M[1:]
        kept = _particular_orders(M, lowest, widths)
        norm = max(np.linalg.norm(block, 1) if block.size else 0.0 for block in (T11, T22))
        counts = np.maximum(_reference_counts(reference), np.ceil(norm * widths / _THETA))
        counts = counts.astype(np.int64)
        piece = np.repeat(np.arange(widths.size), counts)
        first = np.cumsum(counts) - counts  # the sub-interval starting each piece
        within = np.arange(piece.size) - np.repeat(first, counts)
        starts = breakpoints[piece] + widths[piece] * (within / counts[piece])
        grid = np.append(starts, breakpoints[-1])
        lengths = np.diff(grid)
        terms = _series_terms(norm * lengths.max(), degree)
        left = _taylor_shift(reference, piece, starts - breakpoints[piece])
        right = _taylor_shift(reference, piece, grid[1:] - breakpoints[piece])
        forced_left = np.zeros((piece.size, degree + 1, k))
        forced_right = np.zeros((piece.size, degree + 1, k))
        coefficients = np.zeros((piece.size, max(terms, degree + 1), self.n_states))
        polynomial = _pad_orders(core.fast, degree + 1)
        polynomial[: degree + 1] += fast_part.polynomial  # X_f p_f, all orders
        for order in np.unique(kept):
            members = np.nonzero(kept[piece] == order)[0]
            residual = M[order + 1]
            forced_left[members] = _derivative_series(left[members], order + 1) @ residual.T
            forced_right[members] = _derivative_series(right[members], order + 1) @ residual.T
            total = polynomial.copy()
            total[: order + 1] += np.einsum("ij,qjm->qim", X, Q[: order + 1])
            coefficients[members, : degree + 1] += _polynomial_part(total, left[members])
        # p at both ends of the pieces, minus the steady states there
        at_start = _particular_value(Q, left[first], kept)  # P(t_j+), (K, k)
        at_end = _particular_value(Q, right[np.append(first[1:], piece.size) - 1], kept)
        jumps = np.zeros((piece.size + 1, k))  # P(t_s+) - P(t_s-) at sub-interval starts
        jumps[first[1:]] = at_start[1:] - at_end[:-1]
        initial_gap = at_start[0] - Q[0] @ reference.initial_value  # P(t_0+) - eta(t_0-)
        if kept[0] >= 0:  # P(t_0+) - eq_0 without the cancellation of Q_0 y
            initial_gap = _particular_value(
                Q, left[:1] - _constant(reference.initial_value, left.shape), kept[:1]
            )[0]
        final_gap = at_end[-1] - Q[0] @ reference.final_value  # P(t_K-) - eta(t_K+)
        if kept[-1] >= 0:
            final_gap = _particular_value(
                Q, right[-1:] - _constant(reference.final_value, right.shape), kept[-1:]
            )[0]
        # delta at the sub-interval starts: stable block forward from rest, anti-stable
        # block backward from its final steady state (stable inversion); forced parts for
        # all sub-intervals at once, then the homogeneous recursion
        start = np.zeros((piece.size, k))
        end_stable = np.zeros(stable)
        if stable:
            block = slice(0, stable)
            forced = _horner(
                _series(T11, np.zeros((piece.size, stable)), forced_left[:, :, block], terms),
                lengths,
            )
            steps = [_taylor_step(T11, w / c, terms) for w, c in zip(widths, counts, strict=True)]
            state = -initial_gap[block]
            for index in range(piece.size):
                start[index, block] = state
                state = steps[piece[index]] @ state + forced[index] - jumps[index + 1, block]
            end_stable = state + jumps[piece.size, block]
        if stable < k:
            block = slice(stable, k)
            forced = _horner(
                _series(T22, np.zeros((piece.size, k - stable)), forced_right[:, :, block], terms),
                -lengths,
            )
            steps = [_taylor_step(T22, -w / c, terms) for w, c in zip(widths, counts, strict=True)]
            state = -final_gap[block]  # delta(t_s-) at the right end
            for index in range(piece.size - 1, -1, -1):
                start[index, block] = steps[piece[index]] @ state + forced[index]
                state = start[index, block] + jumps[index, block]
        if k:
            delta = _series(J_eta, start, forced_left, terms)  # (terms, S, k)
            coefficients[:, :terms] += np.einsum("nk,qsk->sqn", X, delta)
        self._set_polynomial(_power_layout(coefficients), grid)
        deviations = np.vstack(
            [start[first, stable:] + at_start[:, stable:], Q[0, stable:] @ reference.final_value]
        )
        deviations -= Q[0, stable:] @ reference.initial_value
        return {
            "stable_tail": end_stable + final_gap[:stable],
            "unstable_tail": start[0, stable:] + initial_gap[stable:],
            "deviations": deviations,
        }

    def _set_polynomial(self, coefficients: np.ndarray, grid: np.ndarray) -> None:
        """``x_d`` on ``[t_0, t_K)`` from its coefficients in PPoly's layout
        (:func:`_power_layout`; read-only arrays are shared, not copied)."""
        # the grid is increasing and the shapes fit by construction: no PPoly checks
        self._poly = scipy.interpolate.PPoly.construct_fast(
            coefficients, np.ascontiguousarray(grid, dtype=float), extrapolate=False
        )
        self.__dict__.pop("_poly_derivative", None)  # its derivative follows on first use

    @functools.cached_property
    def _poly_derivative(self) -> scipy.interpolate.PPoly:
        """The exact ``x_d'`` on ``[t_0, t_K)`` (pickles made before carry it)."""
        return self._poly.derivative()

    @staticmethod
    def _preactuation_length(
        Ju: np.ndarray, tail: np.ndarray, at_breaks: np.ndarray, tol: float
    ) -> float:
        """Length before the reference's start after which the anti-causal part is below
        ``tol`` times its largest deviation from the initial steady state at a break point:
        first from the slowest unstable zero, ``ln(1/tol) / min Re z``, then lengthened
        until the actual tail meets it (this covers non-normal and repeated zeros)."""
        if Ju.size == 0:
            return 0.0
        largest = np.linalg.norm(at_breaks, axis=1).max()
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
        if (
            isinstance(derivative, bool)
            or not isinstance(derivative, (int, np.integer))
            or derivative not in (0, 1)
        ):
            raise ParameterError(f"derivative must be 0 or 1, got {derivative!r}")
        if t.size > 1 and np.any(t[1:] < t[:-1]):
            order = np.argsort(t, kind="stable")
            result = np.empty((t.size, self.n_states))
            result[order] = self._checked(t[order], self._sorted(t[order], derivative), derivative)
            return result
        return self._checked(t, self._sorted(t, derivative), derivative)

    def _checked(self, t: np.ndarray, values: np.ndarray, derivative: int) -> np.ndarray:
        """``values`` at the sorted ``t``, or NonFiniteError (:func:`_finite`). Inside the
        polynomial part (no fast zero dynamics) no pass over the values is needed when
        ``sum_q |c_q| w^q``, which bounds every term and partial sum of each sub-interval
        of width ``w``, is far below the float range: only the rest is checked."""
        name = "x_d'" if derivative else "x_d"
        polynomial = self._poly_derivative if derivative else self._poly
        breakpoints = self._breakpoints
        covered = polynomial.x[0] <= breakpoints[0] and polynomial.x[-1] >= breakpoints[-1]
        if self._fast is not None or values.shape[0] < 1024 or not covered:
            return _finite(values, name)
        widths = np.diff(polynomial.x)
        order = polynomial.c.shape[0]
        powers = widths[None, :] ** np.arange(order - 1, -1, -1, dtype=float)[:, None]
        with np.errstate(over="ignore", invalid="ignore"):
            bound = (np.abs(polynomial.c) * powers[:, :, None]).sum(axis=0).max(initial=0.0)
        if not bound < 1e300:
            return _finite(values, name)
        first, last = np.searchsorted(t, [breakpoints[0], breakpoints[-1]])
        _finite(values[:first], name)
        _finite(values[last:], name)
        return values

    def _sorted(self, t: np.ndarray, derivative: int) -> np.ndarray:
        """``x_d`` (or ``x_d'``) at nondecreasing instants: contiguous runs before the
        preactuation, in it, per piece of the reference, and after its end."""
        breakpoints = self._breakpoints
        result = np.empty((t.size, self.n_states))
        early, first, last = np.searchsorted(t, [self.start, breakpoints[0], breakpoints[-1]])
        fill_rows(result[:first], 0.0 if derivative else self._x_initial)
        fill_rows(result[last:], 0.0 if derivative else self._x_final)
        if last > first:
            polynomial = self._poly_derivative if derivative else self._poly
            _evaluate_pieces(polynomial, t, first, last, result)
        if self._fast is not None:
            cuts = np.searchsorted(t, breakpoints)
            for piece in np.nonzero(cuts[1:] > cuts[:-1])[0]:
                run = slice(cuts[piece], cuts[piece + 1])
                result[run] += self._fast.evaluate(t[run], piece, derivative)
        if self._stable is not None and last < t.size:
            tau = t[last:] - breakpoints[-1]
            result[last:] += self._stable.apply(tau, self._stable_tail, derivative)
        if self._unstable is not None and first > early:
            tau = t[early:first] - breakpoints[0]
            result[early:first] += self._unstable.apply(tau, self._unstable_tail, derivative)
        return result

    def __getstate__(self) -> dict:
        # python-control's StateSpace does not pickle (a lambda in its __init__): store
        # its matrices and labels and rebuild it
        state = dict(self.__dict__)
        plant = state.pop("plant")
        A, B, C, D = plant_matrices(plant)
        state["_plant_data"] = {
            "matrices": (A, B, C, D),
            "inputs": list(plant.input_labels),
            "outputs": list(plant.output_labels),
            "states": list(plant.state_labels),
            "name": plant.name,
        }
        return state

    def __setstate__(self, state: dict) -> None:
        data = state.pop("_plant_data")
        import control

        state["plant"] = control.ss(
            *data["matrices"],
            inputs=data["inputs"],
            outputs=data["outputs"],
            states=data["states"],
            name=data["name"],
        )
        for key in ("orders", "zeros"):
            state[key] = read_only(state[key])  # pickling drops the read-only flag
        if state.get("input_allocation") is not None:
            state["input_allocation"] = read_only(state["input_allocation"])
        self.__dict__.update(state)

    @functools.cached_property
    def _B_factors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``B = U diag(s) V^T`` (eq. 7): :meth:`input` solves for ``u_d`` through these
        factors, no inverse formed; with an allocation ``T``, ``B T = U diag(s) V^T`` and
        ``u_d = T v_d``: the factors ``(U, s, V^T T^T)``. Computed on first use (pickles
        made before carry them)."""
        allocation = self.input_allocation
        if allocation is None:
            return tuple(np.linalg.svd(self._B, full_matrices=False))  # type: ignore[return-value]
        U, singular_values, Vt = np.linalg.svd(self._B @ allocation, full_matrices=False)
        return U, singular_values, Vt @ allocation.T

    def input(self, t) -> np.ndarray:
        """The continuous-time input ``u_d(t) = B^+ (x_d' - A x_d)``, shape ``(len(t), m)``,
        in the plant's input units; ``x_d' - A x_d`` lies in the range of ``B`` exactly.
        With an input allocation ``T``: ``u_d = T (B T)^+ (x_d' - A x_d)``."""
        t = times_array(t)
        residual = self(t, derivative=1) - self(t) @ self._A.T
        U, singular_values, Vt = self._B_factors
        return _finite(((residual @ U) / singular_values[None, :]) @ Vt, "u_d")

    def __repr__(self) -> str:
        return (
            f"StateTrajectory(method={self.method!r}, states={self.n_states}, "
            f"outputs={self.n_outputs}, zeros={self.zeros.size}, start={self.start:g} s, "
            f"preactuation={self.preactuation:g} s)"
        )
