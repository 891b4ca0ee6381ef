"""The descriptor split behind :func:`mrff.state_trajectory` (private).

Both methods reduce the plant to the same *core*: a slow part ``xi' = J xi + G1 y`` whose
eigenvalues are the invariant zeros, and a polynomial part ``sum_k P_k y^(k)``, so that the
state trajectory is ``x_d = X_slow xi + sum_k P_k y^(k)``. :mod:`mrff.state_trajectory`
evaluates that core in closed form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from mrff.errors import UnsupportedPlantError

__all__ = ["Core", "canonical_core", "check_plant", "svd_core"]


@dataclass(frozen=True)
class Core:
    """``x_d = X_slow xi + sum_k fast[k] y^(k)`` with ``xi' = J xi + G1 y``.

    Attributes
    ----------
    J : ndarray of shape (k, k)
        Zero dynamics; its eigenvalues are the invariant zeros.
    G1 : ndarray of shape (k, m)
    X_slow : ndarray of shape (n, k)
    fast : ndarray of shape (nu, n, m)
        Coefficients of ``y, y', ..., y^(nu-1)`` in ``x_d`` (the polynomial part).
    orders : ndarray of int, shape (m,)
        Per output, the number of its derivatives the polynomial part uses.
    """

    J: np.ndarray
    G1: np.ndarray
    X_slow: np.ndarray
    fast: np.ndarray
    orders: np.ndarray


def check_plant(A, B, C, D, *, rtol: float) -> None:
    """Refuse the plants neither method handles, with a message saying why.

    Raises
    ------
    UnsupportedPlantError
        Non-square plant, direct feedthrough, rank-deficient ``B`` or ``C``, uncontrollable
        or unobservable modes (an orthogonal staircase form, equivalent to the PBH rank test
        at every eigenvalue of ``A``, in ``O(n^3)``).
    """
    n, m = B.shape
    p = C.shape[0]
    if p != m:
        raise UnsupportedPlantError(
            f"plant has {m} inputs and {p} outputs; state_trajectory needs a square plant "
            "(as many inputs as outputs): select outputs or inputs first"
        )
    if m >= n:
        raise UnsupportedPlantError(
            f"plant has {n} states and {m} inputs; state_trajectory needs more states than "
            "inputs (m < n), as in the paper's eq. (7)"
        )
    if np.any(D != 0.0):
        raise UnsupportedPlantError(
            "plant has direct feedthrough (D != 0); state_trajectory needs a strictly proper "
            "plant (D = 0)"
        )
    for name, matrix in (("B", B), ("C", C.T)):
        singular_values = np.linalg.svd(matrix, compute_uv=False)
        if singular_values[-1] <= rtol * singular_values[0]:
            raise UnsupportedPlantError(
                f"{name} is rank deficient (singular values {singular_values}); the method needs "
                f"rank {name} = {m}: remove redundant {'inputs' if name == 'B' else 'outputs'}"
            )
    for kind, (state, entry) in (("uncontrollable", (A, B)), ("unobservable", (A.T, C.T))):
        scale = np.linalg.norm(np.hstack([state, entry]), 2)
        hidden = _hidden_part(state, entry, rtol * scale)
        if hidden.size:
            modes = ", ".join(f"{value:.6g}" for value in _sorted_eigenvalues(hidden))
            raise UnsupportedPlantError(
                f"plant has an {kind} mode at s = {modes}; remove it "
                "(control.minreal) before computing a state trajectory"
            )


def _hidden_part(A: np.ndarray, B: np.ndarray, tol: float) -> np.ndarray:
    """The block of ``A`` that ``B`` does not reach, by the orthogonal staircase
    (controllability Hessenberg) form; empty for a controllable pair.

    Each step finds the range of the coupling into the not-yet-reached states (``B``, then
    the sub-diagonal block of ``A``) by an SVD with the absolute threshold ``tol``, rotates
    those states by Householder reflectors whose first columns span that range, and splits
    off the reached ones. When the coupling vanishes, the remaining diagonal block is not
    reached: its eigenvalues are the uncontrollable modes, those where the PBH matrix
    ``[A - s I, B]`` loses rank. A step that reaches ``rho`` of ``r`` states costs
    ``O(rho r^2)`` (reflectors applied, never formed), ``O(n^3)`` in all.
    """
    remaining, coupling = A, B
    while remaining.shape[0]:
        U, singular_values, _ = np.linalg.svd(coupling, full_matrices=False)
        rank = int(np.count_nonzero(singular_values > tol))
        if rank == 0:
            return remaining
        if rank == remaining.shape[0]:
            return remaining[:0, :0]
        reflectors, tau, _, _ = scipy.linalg.lapack.dgeqrf(U[:, :rank])
        work = 64 * remaining.shape[0] + 1
        rotated, _, _ = scipy.linalg.lapack.dormqr(b"L", b"T", reflectors, tau, remaining, work)
        rotated, _, _ = scipy.linalg.lapack.dormqr(b"R", b"N", reflectors, tau, rotated, work)
        remaining, coupling = rotated[rank:, rank:], rotated[rank:, :rank]
    return remaining


def _sorted_eigenvalues(matrix: np.ndarray) -> np.ndarray:
    values = np.linalg.eigvals(matrix)
    return values[np.lexsort((values.imag, values.real))]


def _clean(coefficients: np.ndarray, rtol: float) -> np.ndarray:
    """Set round-off entries to exactly zero, per derivative order: an entry of the
    coefficient of ``y^(k)`` below ``rtol`` times the largest one of that order is the
    residue of a rotation, not a dependence on ``y^(k)``."""
    cleaned = coefficients.copy()
    for order in range(cleaned.shape[0]):
        largest = np.abs(cleaned[order]).max(initial=0.0)
        cleaned[order][np.abs(cleaned[order]) <= rtol * largest] = 0.0
    return cleaned


def _not_invertible(detail: str) -> UnsupportedPlantError:
    return UnsupportedPlantError(
        "the pencil [C U; W_l(s)] of eq. (16) is singular: the plant's transfer matrix is not "
        f"invertible ({detail}), so the output cannot fix the state"
    )


def svd_core(A, B, C, *, rtol: float) -> Core:
    """The paper's MIMO method, eqs. (7)-(19), by an orthogonal deflation of the pencil.

    Eq. (16) pairs the output equation with the state equations that the input does not
    reach (the rows of ``U^T`` orthogonal to ``range B``, eq. 13). Applied repeatedly this
    is a staircase deflation of the pencil's infinite eigenvalues (the structure algorithm):
    rows ``H x = sum_k Z_k y^(k)`` (orthonormal ``H``) are differentiated,
    ``H x' = H A x + H B u``; the SVD of ``H B`` (eq. 7 for the current rows) splits them
    into rows that fix ``u`` and rows ``(H A) x = sum_k Z_k y^(k+1)`` free of ``u``, which
    are new constraints, until ``u`` is fixed. Every rank decision is an SVD of a
    well-scaled matrix, so infinite eigenvalues of any index are found exactly (QZ would
    give them only to ``eps^(1/index)``).

    The constraints ``S x = sum_k Y_k y^(k)`` fix ``x`` up to ``ker S``; on ``ker S`` the
    state follows the zero dynamics, whose eigenvalues are the invariant zeros (the finite
    eigenvalues of the pencil).
    """
    n, m = B.shape
    norm_B = np.linalg.norm(B, 2)
    Q, R = np.linalg.qr(C.T)  # C = R^T Q^T: orthonormal rows H = Q^T, H x = R^-T y
    H = Q.T
    Z = np.zeros((1, m, m))
    Z[0] = scipy.linalg.solve_triangular(R, np.eye(m), trans="T")
    constraints, constraint_coefficients = [], []
    finished_C, finished_D, finished_V = [], [], []
    for _ in range(n + 1):
        constraints.append(H)
        constraint_coefficients.append(Z)
        Um, singular_values, _ = np.linalg.svd(H @ B)
        rank = int(np.count_nonzero(singular_values > rtol * norm_B))
        H = Um.T @ H
        Z = _clean(np.einsum("qr,krm->kqm", Um.T, Z), rtol)
        shifted = np.concatenate([np.zeros((1, *Z.shape[1:])), Z])  # coefficients of z'
        finished_C.append(H[:rank] @ A)
        finished_D.append(H[:rank] @ B)
        finished_V.append(shifted[:, :rank])
        if rank == H.shape[0]:
            break
        # the rows free of u: new constraints (H_bot A) x = sum_k Z_bot[k] y^(k+1)
        new_rows = H[rank:] @ A
        Q, R = np.linalg.qr(new_rows.T)
        if np.abs(np.diag(R)).min(initial=np.inf) <= rtol * np.linalg.norm(A, 2):
            raise _not_invertible("a combination of output derivatives is identically zero")
        H = Q.T
        Z = _clean(
            np.einsum(
                "rq,kqm->krm",
                scipy.linalg.solve_triangular(R, np.eye(R.shape[0]), trans="T"),
                shifted[:, rank:],
            ),
            rtol,
        )
    else:
        raise _not_invertible("the input is never fixed by output derivatives")
    Cbar = np.vstack(finished_C)
    Dbar = np.vstack(finished_D)
    if Dbar.shape[0] != m:
        raise _not_invertible(f"only {Dbar.shape[0]} of {m} inputs are fixed")
    orders = max(block.shape[0] for block in finished_V)
    V = np.concatenate([_pad(block, orders) for block in finished_V], axis=1)
    S = np.vstack(constraints)
    Y = np.concatenate([_pad(block, orders) for block in constraint_coefficients], axis=1)
    if S.shape[0] > n:
        raise _not_invertible("more output constraints than states")
    # x = N eta + Qs Rs^-T sum_k Y_k y^(k), with N an orthonormal basis of ker S
    Qfull, Rs = np.linalg.qr(S.T, mode="complete")
    constrained = S.shape[0]
    if constrained and np.abs(np.diag(Rs[:constrained])).min() <= rtol * np.linalg.norm(S, 2):
        raise _not_invertible("the output constraints are dependent")
    Qs, N = Qfull[:, :constrained], Qfull[:, constrained:]
    W = np.einsum("nc,kcm->knm", Qs, _solve_lower(Rs[:constrained].T, Y))
    # u = Dbar^-1 (-Cbar x + sum_k V_k y^(k)); the zero dynamics eta' = N^T (A x + B u)
    lu = scipy.linalg.lu_factor(Dbar)
    closed = A - B @ scipy.linalg.lu_solve(lu, Cbar)
    J = N.T @ closed @ N
    input_map = N.T @ B
    G = np.einsum("kn,jnm->jkm", N.T @ closed, W) + np.einsum(
        "kp,jpm->jkm", input_map, np.array([scipy.linalg.lu_solve(lu, block) for block in V])
    )
    # eta = zeta + sum_k L_k y^(k) removes the derivative inputs:
    # L_{K-1} = G_K, L_{k-1} = G_k + J L_k, and zeta' = J zeta + (G_0 + J L_0) y
    count = G.shape[0]
    L = np.zeros((max(count - 1, 1), J.shape[0], m))
    for order in range(count - 1, 0, -1):
        L[order - 1] = G[order] + (J @ L[order] if order < count - 1 else 0.0)
    G1 = G[0] + J @ L[0]
    fast = W.copy()
    fast[: L.shape[0]] += np.einsum("nk,jkm->jnm", N, L)
    fast = _clean(fast, rtol)
    used = np.nonzero(np.any(fast != 0.0, axis=1))
    derivative_orders = np.zeros(m, dtype=int)
    for order, output in zip(*used, strict=True):
        derivative_orders[output] = max(derivative_orders[output], order + 1)
    return Core(J=J, G1=G1, X_slow=N, fast=fast, orders=derivative_orders)


def _pad(block: np.ndarray, orders: int) -> np.ndarray:
    padded = np.zeros((orders, *block.shape[1:]))
    padded[: block.shape[0]] = block
    return padded


def _solve_lower(lower: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """``lower^-1 blocks[k]`` for every k (triangular solves, no inverse)."""
    if lower.size == 0:
        return np.zeros((blocks.shape[0], 0, blocks.shape[2]))
    stacked = np.concatenate(list(blocks), axis=1)
    solved = scipy.linalg.solve_triangular(lower, stacked, lower=True)
    return np.stack(np.split(solved, blocks.shape[0], axis=1))


def canonical_core(A, B, C, *, zero_count: int) -> Core:
    """The paper's SISO method, eqs. (1)-(4), mapped into the user's realization.

    The controllable canonical form (eqs. 2-3) has ``x_c = (x_1, x_1', ..., x_1^(n-1))`` and
    ``b(d/dt) x_1 = y`` (eq. 4, a filter ``1 / B(s)``). With ``r = deg b`` (the number of
    finite zeros) and ``z = (x_1, ..., x_1^(r-1))``, ``z' = J_b z + e_r y / b_r`` (the
    companion matrix of ``b``), and ``x_1^(j) = e_1^T z^(j)`` gives every canonical state
    from ``z`` and ``y, ..., y^(n-r-1)``. The canonical form is mapped into the user's one
    by ``T = W_c,user W_c,canon^-1`` (controllability matrices), computed with a solve.
    """
    n = A.shape[0]
    b = B[:, 0]
    W_user = np.empty((n, n))
    column = b.copy()
    for j in range(n):
        W_user[:, j] = column
        column = A @ column
    # A^n b = -sum a_i A^i b: the characteristic polynomial from the controllability matrix
    a = -np.linalg.solve(W_user, column)
    A_canon = np.zeros((n, n))
    A_canon[np.arange(n - 1), np.arange(1, n)] = 1.0
    A_canon[-1] = -a
    W_canon = np.empty((n, n))
    column = np.zeros(n)
    column[-1] = 1.0
    for j in range(n):
        W_canon[:, j] = column
        column = A_canon @ column
    # T W_canon = W_user, solved as W_canon^T T^T = W_user^T
    T = np.linalg.solve(W_canon.T, W_user.T).T
    numerator = (C @ T)[0]  # eq. (3): [b_0, ..., b_r, 0, ..., 0]
    r = zero_count
    b_r = numerator[r]
    if r:
        J = np.zeros((r, r))
        J[np.arange(r - 1), np.arange(1, r)] = 1.0
        J[-1] = -numerator[:r] / b_r
        G1 = np.zeros((r, 1))
        G1[-1, 0] = 1.0 / b_r
    else:
        J = np.zeros((0, 0))
        G1 = np.zeros((0, 1))
    # x_1^(j) = e_1^T J^j z + sum_{l<j} e_1^T J^(j-1-l) G1 y^(l)
    nu = n - r
    observe = np.zeros((n, r))
    fast = np.zeros((max(nu, 1), n, 1))
    if r:
        row = np.zeros(r)
        row[0] = 1.0
        rows = [row]
        for _ in range(n - 1):
            rows.append(rows[-1] @ J)
        observe = np.array(rows)
        markov = observe @ G1  # e_1^T J^i G1, shape (n, 1)
        for j in range(n):
            for l in range(min(j - r + 1, nu)):
                fast[l, j] += markov[j - 1 - l]
    else:
        # b(s) = b_0: x_1 = y / b_0 and x_1^(j) = y^(j) / b_0
        for j in range(n):
            fast[j, j, 0] = 1.0 / b_r
    X_slow = T @ observe
    fast = np.einsum("ij,kjm->kim", T, fast)
    return Core(J=J, G1=G1, X_slow=X_slow, fast=fast, orders=np.array([nu]))
