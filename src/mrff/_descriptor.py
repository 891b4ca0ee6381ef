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
from scipy.linalg.lapack import dtgsyl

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
        or unobservable modes (PBH test at each eigenvalue of ``A``).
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
    eigenvalues = np.linalg.eigvals(A)
    scale_c = np.linalg.norm(np.hstack([A, B]), 2)
    scale_o = np.linalg.norm(np.vstack([A, C]), 2)
    identity = np.eye(n)
    for eigenvalue in eigenvalues:
        shifted = A - eigenvalue * identity
        if np.linalg.svd(np.hstack([shifted, B]), compute_uv=False)[-1] <= rtol * scale_c:
            raise UnsupportedPlantError(
                f"plant has an uncontrollable mode at s = {eigenvalue:.6g}; remove it "
                "(control.minreal) before computing a state trajectory"
            )
        if np.linalg.svd(np.vstack([shifted, C]), compute_uv=False)[-1] <= rtol * scale_o:
            raise UnsupportedPlantError(
                f"plant has an unobservable mode at s = {eigenvalue:.6g}; remove it "
                "(control.minreal) before computing a state trajectory"
            )


def _truncate_fast(G2: np.ndarray, N: np.ndarray, X_fast: np.ndarray, rtol: float):
    """Polynomial-part coefficients ``-X_fast N^k G2`` with round-off powers cut to zero.

    ``N`` is exactly strictly upper triangular, so ``N^q = 0``; its true nilpotency index
    is smaller, and the powers beyond it come out at round-off level. Column ``i`` of
    ``N^k G2`` is taken as zero (with all higher powers) when it is below ``rtol`` times
    ``||N||^k ||G2[:, i]||``.
    """
    q, m = G2.shape
    norm_N = np.linalg.norm(N, 2)
    column_norms = np.linalg.norm(G2, axis=0)
    orders = np.zeros(m, dtype=int)
    alive = column_norms > 0.0
    power = G2.copy()
    terms = []
    for k in range(q + 1):
        norms = np.linalg.norm(power, axis=0)
        alive &= norms > rtol * norm_N**k * column_norms
        if not np.any(alive):
            break
        power = np.where(alive[None, :], power, 0.0)
        orders[alive] = k + 1
        terms.append(-X_fast @ power)
        power = N @ power
    if not terms:
        return np.zeros((0, *X_fast.shape[:1], m)), orders
    return np.array(terms), orders


def svd_core(A, B, C, *, rtol: float) -> Core:
    """The paper's MIMO method, eqs. (7)-(19), as a descriptor split.

    With ``B = U Sigma V^T`` (eq. 7) and ``x~ = U^T x``, the lower ``n - m`` state equations
    (eq. 13) and the output equation (eq. 15) form the regular pencil
    ``E x~' = F x~ + G y`` with ``E = [0; [0 I]]``, ``F = [-C U; (U^T A U)_lower]``,
    ``G = [I; 0]`` (eq. 16). Ordered QZ puts the finite eigenvalues (the zeros) first;
    the generalized Sylvester equation (LAPACK ``tgsyl``) decouples the two blocks.
    """
    n, m = B.shape
    U, _, _ = np.linalg.svd(B)
    At = U.T @ A @ U
    E = np.zeros((n, n))
    E[m:, m:] = np.eye(n - m)
    F = np.vstack([-(C @ U), At[m:]])
    G = np.zeros((n, m))
    G[:m] = np.eye(m)
    norm_E, norm_F = np.linalg.norm(E, 1), np.linalg.norm(F, 1)

    def finite(alpha, beta):
        return np.abs(beta) * norm_F > rtol * np.abs(alpha) * norm_E

    AA, BB, alpha, beta, Q, Z = scipy.linalg.ordqz(F, E, sort=finite, output="real")
    singular = (np.abs(beta) <= rtol * norm_E) & (np.abs(alpha) <= rtol * norm_F)
    if np.any(singular):
        raise UnsupportedPlantError(
            "the pencil [C U; W_l(s)] of eq. (16) is singular: the plant's transfer matrix is "
            "not invertible (not of full normal rank), so the output cannot fix the state"
        )
    k = int(np.count_nonzero(finite(alpha, beta)))
    F11, F12, F22 = AA[:k, :k], AA[:k, k:], AA[k:, k:]
    # the infinite eigenvalues: their numerically zero beta is set to exactly zero, so that
    # N below is exactly nilpotent
    E11, E12, E22 = BB[:k, :k], BB[:k, k:], np.triu(BB[k:, k:], 1)
    if 0 < k < n:
        # F11 R - L' F22 = -F12, E11 R - L' E22 = -E12, with L = -L'
        R, L_neg, scale, _, info = dtgsyl(F11, F22, -F12, E11, E22, -E12)
        if info != 0 or scale == 0.0:
            raise UnsupportedPlantError(
                f"the generalized Sylvester equation (LAPACK dtgsyl) failed (info={info}): "
                "the zeros are too close to infinity to separate"
            )
        R = R / scale
        L = -L_neg / scale
    else:
        R = np.zeros((k, n - k))
        L = np.zeros((k, n - k))
    QG = Q.T @ G
    g1 = QG[:k] + L @ QG[k:]
    g2 = QG[k:]
    J = scipy.linalg.solve_triangular(E11, F11) if k else np.zeros((0, 0))
    G1 = scipy.linalg.solve_triangular(E11, g1) if k else np.zeros((0, m))
    N = np.triu(scipy.linalg.solve_triangular(F22, E22), 1)
    G2 = scipy.linalg.solve_triangular(F22, g2)
    X_slow = U @ Z[:, :k]
    X_fast = U @ (Z[:, :k] @ R + Z[:, k:])
    fast, orders = _truncate_fast(G2, N, X_fast, rtol)
    return Core(J=J, G1=G1, X_slow=X_slow, fast=fast, orders=orders)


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
