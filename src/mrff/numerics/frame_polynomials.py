"""Eq. (44) on a polynomial piece of ``x_d``, solved once for all its frames.

Inside one sub-interval of mrff's state trajectory (no fast zero dynamics), ``x_d`` is a
polynomial ``x_d(t_p + tau) = sum_q c_q tau^q``. With the frame instants ``tau_i`` in it,
the right-hand side of eq. (44),

    r(tau) = x_d(tau + T_f) - A x_d(tau) = ((S - I) c)(tau) - (A - I) x_d(tau),

is a polynomial of the same degree (``S`` shifts by ``T_f``), and so is the lifted input
``u(tau) = B^-1 r(tau)``: its coefficients are ``degree + 1`` solves with ``B``, made once
per sub-interval, and the frames' inputs are one Vandermonde product each, written
straight into the unlifted output (eq. 47). Nothing of the size of the result is made but
the result, and there is no per-frame solve.

Rounding. ``(S - I) c`` has no cancellation (its terms are the ``T_f^k`` terms of the
shift only), and ``A - I = M phi_1(M)``, ``M = A_c T_f``, is formed from the exponential of
an augmented matrix, accurate relative to ``|A - I|`` rather than to ``|A| = O(1)``: the
right-hand side carries an error ``~eps |A - I| |x_d|`` where the per-frame route
``fl(x_d[i+1] - A x_d[i])`` carries ``~eps |x_d|``. The solves are backward stable; the
evaluation is Horner's bound ``~2 d eps sum_q |g_q| tau^q``, as for ``x_d`` itself.
The per-frame errors are then smooth rather than random, so they add up coherently over
a sub-interval, but from a ``T_f |x_d'|``-sized error instead of an ``|x_d|``-sized one.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.linalg

#: Rows of one Vandermonde block (512 kB: stays in the cache with the rows it writes).
VANDERMONDE_ROWS = 8192


def shift_difference(coefficients: np.ndarray, step: float) -> np.ndarray:
    """Coefficients of ``p(tau + step) - p(tau)`` from those of ``p`` (lowest power first,
    shape ``(d + 1, k)``): ``sum_{j > q} C(j, q) step^(j - q) c_j``, no cancellation."""
    order = coefficients.shape[0]
    shift = np.zeros((order, order))
    for q in range(order):
        for j in range(q + 1, order):
            shift[q, j] = math.comb(j, q) * step ** (j - q)
    return shift @ coefficients


def exponential_minus_identity(A_c: np.ndarray, T: float) -> np.ndarray:
    """``expm(A_c T) - I`` accurate relative to itself: ``M phi_1(M)`` with ``M = A_c T``
    and ``phi_1(M) = sum_k M^k / (k + 1)!``, the top-right block of the exponential of
    ``[[M, I], [0, 0]]`` (no ``1 - 1`` cancellation on the diagonal for a small ``M``)."""
    n = A_c.shape[0]
    augmented = np.zeros((2 * n, 2 * n))
    augmented[:n, :n] = A_c * T
    augmented[:n, n:] = np.eye(n)
    phi = scipy.linalg.expm(augmented)[:n, n:]
    return (A_c * T) @ phi


def _derivative_roots(coefficients: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roots of the derivative of each column polynomial (lowest power first): the
    eigenvalues of the companion matrices, one batched call per effective degree.

    Returns ``(columns, roots)``: a column index per root and the roots (complex)."""
    order = coefficients.shape[0]
    derivative = coefficients[1:] * np.arange(1, order, dtype=float)[:, None]
    nonzero = derivative != 0.0
    degrees = np.where(nonzero.any(axis=0), order - 2 - np.argmax(nonzero[::-1], axis=0), 0)
    columns, roots = [np.empty(0, int)], [np.empty(0, complex)]
    for degree in sorted(set(degrees.tolist()) - {0}):
        group = np.nonzero(degrees == degree)[0]
        companion = np.zeros((group.size, degree, degree))
        companion[:, np.arange(1, degree), np.arange(degree - 1)] = 1.0
        companion[:, :, -1] = -(derivative[:degree, group] / derivative[degree, group]).T
        columns.append(np.repeat(group, degree))
        roots.append(np.linalg.eigvals(companion).reshape(-1))
    return np.concatenate(columns), np.concatenate(roots)


def polynomial_extremes(coefficients: np.ndarray, low, high) -> tuple[np.ndarray, np.ndarray]:
    """Largest and smallest value per column of a vector polynomial (lowest power first,
    shape ``(d + 1, k)``) on ``[low, high]`` (floats, or one interval per column): at the
    ends and at the real roots of its derivative inside (the extremes of the continuous
    polynomial, which bound those at any instants inside)."""
    columns = coefficients.shape[1]
    low = np.broadcast_to(np.asarray(low, dtype=float), (columns,))
    high = np.broadcast_to(np.asarray(high, dtype=float), (columns,))
    ends = np.stack([_columnwise_values(coefficients, low), _columnwise_values(coefficients, high)])
    top, bottom = ends.max(axis=0), ends.min(axis=0)
    if coefficients.shape[0] < 3:  # at most linear: the ends
        return top, bottom
    index, roots = _derivative_roots(coefficients)
    real = np.abs(roots.imag) <= 1e-9 * (np.abs(roots) + 1.0)
    at = roots.real
    inside = real & (at > low[index]) & (at < high[index])
    index, at = index[inside], at[inside]
    if at.size:
        values = _columnwise_values(coefficients[:, index], at)
        np.maximum.at(top, index, values)
        np.minimum.at(bottom, index, values)
    return top, bottom


def _columnwise_values(coefficients: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Column ``k``'s polynomial at ``at[k]`` (Horner), for every ``k``."""
    values = np.zeros(coefficients.shape[1])
    for row in coefficients[::-1]:
        values = values * at + row
    return values


@functools.lru_cache(maxsize=16)
def _block_powers(order: int) -> np.ndarray:
    """``[(j / R)^q]`` for ``j < R =`` :data:`VANDERMONDE_ROWS`, ``q < order`` (read-only,
    made once: the same for every block of every run)."""
    powers = np.vander(
        np.arange(VANDERMONDE_ROWS, dtype=float) / VANDERMONDE_ROWS, order, increasing=True
    )
    powers.setflags(write=False)
    return powers


def write_frames(
    out: np.ndarray,
    coefficients: np.ndarray,
    frame_numbers: tuple[int, int],
    T_f: float,
    t0: float,
    origin: float,
) -> None:
    """``out[i] = sum_q g_q tau_i^q`` at the frame instants ``tau_i = t0 + k T_f - origin``
    of the frames ``k = start .. stop - 1``; ``out`` has shape ``(stop - start, columns)``
    and ``coefficients`` ``(d + 1, columns)``, lowest power first.

    Block by block of ``R =`` :data:`VANDERMONDE_ROWS` frames: the coefficients are
    shifted to the block's first instant ``tau_b`` and scaled to ``s = j / R``,
    ``e_q = (R T_f)^q sum_{p >= q} C(p, q) tau_b^(p - q) g_p`` (a small product, the
    rounding of Horner's rule at ``tau_b``), and the block is one product of the fixed
    Vandermonde matrix ``[(j / R)^q]`` with ``e``, written in place: one pass over the
    result, nothing of its size made.
    """
    start, stop = frame_numbers
    order = coefficients.shape[0]
    rows = min(VANDERMONDE_ROWS, stop - start)
    powers = _block_powers(order)
    # every block's shifted coefficients at once: shift[b, q, p] = C(p, q) tau_b^(p - q) H^q
    firsts = np.arange(start, stop, rows)
    tau = (t0 + firsts.astype(float) * T_f) - origin
    exponents = np.arange(order)[None, :] - np.arange(order)[:, None]  # [q, p] = p - q
    above = exponents >= 0
    binomial = np.array(
        [[math.comb(p, q) if p >= q else 0 for p in range(order)] for q in range(order)], float
    )
    binomial *= ((VANDERMONDE_ROWS * T_f) ** np.arange(order))[:, None]
    tau_powers = tau[:, None] ** np.arange(order)[None, :]  # (blocks, order)
    shift = binomial * np.where(above, tau_powers[:, np.where(above, exponents, 0)], 0.0)
    shifted = shift @ coefficients  # (blocks, order, columns)
    for block, begin in enumerate(firsts.tolist()):
        count = min(rows, stop - begin)
        local = out[begin - start : begin - start + count]
        np.matmul(powers[:count], shifted[block], out=local)
