"""Fast exact evaluation of ``x[k+1] = Phi x[k] + Gamma u[k]`` (block-recursive).

A Python loop over 10^6 samples takes seconds. Here the samples are cut into blocks of
``L``: a short loop runs over the block boundaries only, and then every state inside every
block comes from one batched product with the precomputed powers ``[Phi^j]`` and the
block-Toeplitz impulse response ``[Phi^(j-1-i) Gamma]``. Each state is then a sum of at
most ``L`` products with matrices formed by repeated multiplication, so the result agrees
with the plain recursion to round-off (no modal diagonalization, which would lose digits
when the eigenvectors are ill-conditioned).
"""

from __future__ import annotations

import numpy as np

__all__ = ["propagate", "propagate_sequential"]

#: Longest loop over block boundaries; longer ones are cut into blocks again.
_LOOP_LIMIT = 256


def _block_length(n: int, m: int, K: int) -> int:
    # the in-block product costs K L n m flops and the boundary loop K / L Python steps;
    # L = 32 balances them for the sizes here (n m up to ~100), smaller for big systems
    length = 32 if n * m <= 64 else 16 if n * m <= 1024 else 8
    return max(1, min(length, K))


def propagate(
    Phi: np.ndarray, Gamma: np.ndarray, u: np.ndarray, x0: np.ndarray, *, block: int | None = None
) -> np.ndarray:
    """States ``x[0..K]`` of ``x[k+1] = Phi x[k] + Gamma u[k]``, ``x[0] = x0``.

    Parameters
    ----------
    Phi : ndarray of shape (n, n)
    Gamma : ndarray of shape (n, m)
    u : ndarray of shape (K, m)
    x0 : ndarray of shape (n,)
    block : int, optional
        Block length ``L``; chosen from the sizes by default.

    Returns
    -------
    ndarray of shape (K + 1, n)
    """
    n, m = Gamma.shape
    K = u.shape[0]
    if K == 0:
        return x0[None, :].copy()
    L = _block_length(n, m, K) if block is None else max(2, min(int(block), K))
    blocks = -(-K // L)
    padded = np.zeros((blocks * L, m))
    padded[:K] = u
    U = padded.reshape(blocks, L * m)  # row b: u[bL], ..., u[bL + L - 1]

    # powers[j] = Phi^j for j = 0..L; responses[j] = Phi^j Gamma for j = 0..L-1
    powers = np.empty((L + 1, n, n))
    powers[0] = np.eye(n)
    for j in range(1, L + 1):
        powers[j] = Phi @ powers[j - 1]
    responses = powers[:L] @ Gamma

    # block boundaries: x[(b+1)L] = Phi^L x[bL] + sum_i Phi^(L-1-i) Gamma u[bL+i]
    to_boundary = responses[::-1].transpose(1, 0, 2).reshape(n, L * m)
    forced = U @ to_boundary.T  # (blocks, n)
    Phi_L = powers[L]
    if blocks > _LOOP_LIMIT:
        # the boundary recursion has the same form (Phi^L, I, forced): recurse on it, so
        # no Python loop is longer than a few hundred steps
        boundary = propagate(Phi_L, np.eye(n), forced, x0, block=L)
    else:
        boundary = np.empty((blocks + 1, n))
        boundary[0] = x0
        for b in range(blocks):
            boundary[b + 1] = Phi_L @ boundary[b] + forced[b]

    # in-block states: x[bL + j] = Phi^j x[bL] + sum_{i<j} Phi^(j-1-i) Gamma u[bL+i]
    toeplitz = np.zeros((L, n, L, m))
    for j in range(1, L):
        toeplitz[j, :, :j, :] = responses[j - 1 :: -1].transpose(1, 0, 2)
    free = powers[:L].reshape(L * n, n)
    inside = boundary[:-1] @ free.T + U @ toeplitz.reshape(L * n, L * m).T
    states = np.empty((K + 1, n))
    states[:K] = inside.reshape(blocks * L, n)[:K]
    if K % L == 0:
        states[K] = boundary[-1]
    else:  # the boundary after the padded block saw zeros past K: step once instead
        states[K] = Phi @ states[K - 1] + Gamma @ u[K - 1]
    return states


def propagate_sequential(
    Phi: np.ndarray, Gamma: np.ndarray, u: np.ndarray, x0: np.ndarray
) -> np.ndarray:
    """The plain loop ``x[k+1] = Phi x[k] + Gamma u[k]``: the reference for tests."""
    states = np.empty((u.shape[0] + 1, Phi.shape[0]))
    states[0] = x0
    for k in range(u.shape[0]):
        states[k + 1] = Phi @ states[k] + Gamma @ u[k]
    return states
