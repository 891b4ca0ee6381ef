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


def polynomial_values(coefficients: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """``sum_q c_q tau^q`` at the instants ``tau`` (coefficients lowest power first)."""
    powers = np.vander(tau, coefficients.shape[0], increasing=True)
    return powers @ coefficients


def _real_roots(coefficients: np.ndarray) -> list[np.ndarray]:
    """Real roots of each column polynomial (lowest power first), the eigenvalues of the
    companion matrices, computed in one batched call per effective degree."""
    order, columns = coefficients.shape
    nonzero = coefficients != 0.0
    degrees = np.where(nonzero.any(axis=0), order - 1 - np.argmax(nonzero[::-1], axis=0), 0)
    roots: list[np.ndarray] = [np.empty(0)] * columns
    for degree in set(degrees.tolist()) - {0}:
        group = np.nonzero(degrees == degree)[0]
        monic = coefficients[:degree, group] / coefficients[degree, group]
        companion = np.zeros((group.size, degree, degree))
        companion[:, np.arange(1, degree), np.arange(degree - 1)] = 1.0
        companion[:, :, -1] = -monic.T
        eigenvalues = np.linalg.eigvals(companion)
        for k, values in zip(group, eigenvalues, strict=True):
            keep = np.abs(values.imag) <= 1e-9 * (np.abs(values) + 1.0)
            roots[k] = values.real[keep]
    return roots


def polynomial_extremes(
    coefficients: np.ndarray, low: float, high: float
) -> tuple[np.ndarray, np.ndarray]:
    """Largest and smallest value per column of a vector polynomial (lowest power first)
    on ``[low, high]``: at the ends and at the real roots of its derivative inside (the
    extremes of the continuous polynomial, which bound those at any instants inside)."""
    order = coefficients.shape[0]
    ends = polynomial_values(coefficients, np.array([low, high]))
    top, bottom = ends.max(axis=0), ends.min(axis=0)
    if order < 3:  # at most linear: the ends
        return top, bottom
    derivative = coefficients[1:] * np.arange(1, order, dtype=float)[:, None]
    for k, roots in enumerate(_real_roots(derivative)):
        inside = roots[(roots > low) & (roots < high)]
        if inside.size:
            values = polynomial_values(coefficients[:, k : k + 1], inside)[:, 0]
            top[k] = max(top[k], values.max())
            bottom[k] = min(bottom[k], values.min())
    return top, bottom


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
    powers = np.vander(np.arange(rows, dtype=float) / VANDERMONDE_ROWS, order, increasing=True)
    exponents = np.arange(order)[None, :] - np.arange(order)[:, None]  # [q, p] = p - q
    above = exponents >= 0
    binomial = np.array(
        [[math.comb(p, q) if p >= q else 0 for p in range(order)] for q in range(order)], float
    )
    binomial *= ((VANDERMONDE_ROWS * T_f) ** np.arange(order))[:, None]
    exponents = np.where(above, exponents, 0)
    for begin in range(start, stop, rows):
        count = min(rows, stop - begin)
        tau = (t0 + float(begin) * T_f) - origin
        shift = binomial * np.where(above, tau**exponents, 0.0)
        local = out[begin - start : begin - start + count]
        np.matmul(powers[:count], shift @ coefficients, out=local)
