"""Fast exact evaluation of ``x[k+1] = Phi x[k] + Gamma u[k]`` (block-recursive).

A Python loop over 10^6 samples takes seconds. Here the samples are cut into blocks of
``L`` and no Python loop runs over more than a handful of steps:

1. the forced part of every block boundary, ``f_b = sum_i Phi^(L-1-i) Gamma u[bL+i]``,
   comes from one product per chunk of blocks;
2. the boundaries ``x[(b+1)L] = Phi^L x[bL] + f_b`` are the same kind of recursion, on
   ``(Phi^L, I, f)``: it is solved by the same method, nested, until at most
   :data:`_SHORT_LOOP` boundaries are left, which a short loop steps with ``Phi^L`` in
   double-double;
3. every state inside every block, and with :func:`propagate_observed` every output
   ``C x + D u``, comes from one product per chunk, ``[x[bL] | u[bL..bL+L-1]]`` against
   the powers ``[Phi^j]`` and the block-Toeplitz impulse response ``[Phi^(j-1-i) Gamma]``,
   taken by half blocks: the first half from ``[x[bL] | u[bL..bL+L/2-1]]``, the second by
   the same operator from ``[x[bL+L/2] | u[bL+L/2..]]``, its state from one thin product
   (for the stage, n = 4, m = 2, L = 16: 40 % fewer multiply-adds than whole blocks). The
   chunks are cache-sized and the products write straight into the result.

Runs longer than :data:`_SEGMENT_SAMPLES` are cut into segments, each started from the last
state of the one before, so the temporaries (``f``, the boundaries) stay small and the time
per sample does not grow with ``K``. No modal diagonalization is used (it would lose digits
when the eigenvectors are ill-conditioned). The operators of a ``(Phi, Gamma, L, C, D)``
are built once and cached (:func:`_operators`).

Why the powers are computed in double-double
--------------------------------------------
The boundary recursion on ``Phi^L`` (and, nested, on ``Phi^(L^2)``, ...) spans the whole
run. A ``Phi^L`` formed by ``L`` rounded products differs from the exact power of the
double matrix ``Phi`` by a *fixed* ``delta ~ L eps``; on an undamped plant (a double
integrator, an undamped mode) nothing damps that error, so it adds up coherently,
``(K / L) delta ~ K eps``: 1.7e-12 of the state after 2x10^5 samples of an undamped 50 Hz
mode, where the plain loop, whose roundings are independent from step to step, stays at
5e-14 (about ``sqrt(K) eps``). So the powers are formed as unevaluated sums ``hi + lo`` of
two doubles, with error-free matrix products (Ozaki's splitting, :func:`_dd_product`),
accurate to ``~2^-72``, and each level's ``Phi^L`` is handed to the next in double-double;
the boundary steps of the short loops apply ``hi + lo``, every product uses ``hi``, the
correctly rounded power, and a state computed from a boundary does not feed any later
boundary. The error is then a few ``eps`` per level of nesting (plus, over very long runs,
a few ``eps`` per segment): no drift.
"""

from __future__ import annotations

import contextlib
import functools
import math
import threading
from typing import ClassVar

import numpy as np

from mrff.numerics.staircase import Memo

__all__ = [
    "blas_limit",
    "one_blas_thread",
    "propagate",
    "propagate_observed",
    "propagate_sequential",
]

#: Bits of each factor that the slices of :func:`_slices` capture in total: what is left,
#: and the slice products below it, are ``<= 2^-72`` of the largest entries (``1e-6 eps``).
_CAPTURED_BITS = 72


#: Rows of the in-block product computed at a time: the chunk's operands and result stay
#: in the L2 cache (a few hundred KB), so every output byte is written once, in place.
_CHUNK_BYTES = 512 * 1024


# ---- BLAS threads ----------------------------------------------------------------------------
class _OneBlasThread(contextlib.ContextDecorator):
    """Context manager (or decorator): BLAS limited to one thread while any mrff hot call
    runs.

    The products of the hot paths are tall and skinny (``(10^6, 4) @ (4, 4)``) or small
    (``n <= 200``): memory-bound or latency-bound, so a second BLAS thread gains nothing and,
    on a loaded machine, waits for a busy core (measured: 2-12x slower calls). The
    ``threadpoolctl`` controller is created once, at the first call (it scans the loaded
    libraries, ~10 ms); entering and leaving then costs a few ctypes calls (microseconds),
    and nothing when BLAS already runs one thread. A lock and a depth count make it safe
    for nested calls and for calls from several Python threads: the first one in saves and
    lowers the thread counts, the last one out restores them.
    """

    _lock: ClassVar[threading.Lock] = threading.Lock()
    _libraries: ClassVar[list | None] = None
    _depth: ClassVar[int] = 0
    _saved: ClassVar[list] = []

    @classmethod
    def _blas_libraries(cls) -> list:
        if cls._libraries is None:
            try:
                from threadpoolctl import ThreadpoolController

                libraries = ThreadpoolController().select(user_api="blas").lib_controllers
            except Exception:  # no control over the threads is not an error
                libraries = []
            cls._libraries = list(libraries)
        return cls._libraries

    def __enter__(self):
        cls = type(self)
        with cls._lock:
            if cls._depth == 0:
                saved = []
                for library in cls._blas_libraries():
                    threads = library.get_num_threads()
                    if threads is not None and threads != 1:
                        library.set_num_threads(1)
                        saved.append((library, threads))
                cls._saved = saved
            cls._depth += 1
        return self

    def __exit__(self, *exc_info):
        cls = type(self)
        with cls._lock:
            cls._depth -= 1
            if cls._depth == 0:
                for library, threads in cls._saved:
                    library.set_num_threads(threads)
                cls._saved = []
        return False


#: Work (items times the square of the matrices' size) below which :func:`blas_limit`
#: does not limit BLAS threads: the products are then far below the sizes for which BLAS
#: starts threads, and the limit costs ~20-30 us a call.
UNTHREADED_WORK = 65_536


def blas_limit(work: float):
    """:func:`one_blas_thread` for a call of this much work, or a no-op context below
    :data:`UNTHREADED_WORK`."""
    return contextlib.nullcontext() if work < UNTHREADED_WORK else one_blas_thread()


def one_blas_thread() -> _OneBlasThread:
    """``with one_blas_thread(): ...`` (or ``@one_blas_thread()`` on a function) runs the
    block with BLAS limited to one thread (see :class:`_OneBlasThread`); the user's thread
    counts are restored afterwards."""
    return _OneBlasThread()


def _block_length(n: int, m: int) -> int:
    # the in-block product costs about n (n + L m) multiply-adds per sample and the nested
    # boundary recursion (every level about as costly per row) 1 / L of the samples
    return _BLOCK if n * m <= 1024 else 8


_BLOCK = 16

#: Block length of the nested boundary recursions (their inputs are n-dimensional, so a
#: shorter block keeps their products as cheap per row as the top level's).
_NESTED_BLOCK = 8


# ---- error-free products (double-double powers) --------------------------------------------
def _two_sum(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``s + e == a + b`` exactly with ``s = fl(a + b)`` (Knuth's TwoSum, no branches)."""
    s = a + b
    b_virtual = s - a
    e = (a - (s - b_virtual)) + (b - b_virtual)
    return s, e


def _slice_count(inner: int) -> tuple[int, int]:
    """``(beta, count)`` of :func:`_slices` for an inner dimension ``inner``."""
    beta = math.ceil((53 + math.log2(max(inner, 1))) / 2)
    return beta, math.ceil(_CAPTURED_BITS / (52 - beta))


def _slices(matrix: np.ndarray, axis: int) -> list[np.ndarray]:
    """Split ``matrix`` into ``sum(slices)`` such that every product of a row slice of the
    left factor and a column slice of the right factor is computed exactly by BLAS.

    Ozaki et al., "Error-free transformations of matrix multiplication by using fast
    routines of matrix multiplication", Numer. Algorithms 59 (2012): with
    ``sigma = 2^(e + beta)`` (``2^e`` above the largest entry of the row or column, taken
    along ``axis``, the summation index), ``(a + sigma) - sigma`` keeps the leading
    ``52 - beta`` bits of ``a`` on a grid common to the row; with
    ``beta = ceil((53 + log2 n) / 2)`` the ``n`` products of two such slices and all their
    partial sums are integers on a common grid below ``2^53``: no rounding, in any
    summation order (FMA included). Slice ``s`` is at most ``2^(-(52 - beta) s)`` of the
    largest entry; ``count`` slices capture :data:`_CAPTURED_BITS` bits.
    """
    beta, count = _slice_count(matrix.shape[axis])
    rest = matrix
    slices = []
    for _ in range(count):
        largest = np.abs(rest).max(axis=axis, keepdims=True)
        _, exponent = np.frexp(largest)  # largest < 2^exponent (exponent 0 for a zero row)
        sigma = np.ldexp(1.0, exponent + beta)
        high = (rest + sigma) - sigma
        slices.append(high)
        rest = rest - high  # exact: high holds the leading bits of rest
    return slices


#: Above this magnitude the slicing constant ``2^(e + beta)`` would overflow.
_SLICEABLE = 2.0**900


def _dd_product(
    left_hi: np.ndarray,
    left_lo: np.ndarray,
    left_slices: list[np.ndarray],
    right_hi: np.ndarray,
    right_lo: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``(left_hi + left_lo) @ (right_hi + right_lo)`` as ``hi + lo``, to ``~2^-72`` of
    ``|left| |right|`` (``right`` may be a stack of matrices).

    The product of the leading slices is exact and the largest term; every other slice
    product is exact too but at most ``2^-20`` of it, so those and the cross terms with
    the ``lo`` parts (``~eps`` of the product) are summed in plain double, and one
    error-free sum (Knuth's TwoSum) joins the two. Factors too large to slice (a plant
    whose states overflow anyway) get the plain product.
    """
    if not np.abs(right_hi).max() < _SLICEABLE:  # also for NaN
        return left_hi @ right_hi, np.zeros(np.broadcast_shapes(left_hi.shape, right_hi.shape))
    right_slices = _slices(right_hi, axis=-2)
    count = len(left_slices)
    leading = left_slices[0] @ right_slices[0]
    rest = left_hi @ right_lo + left_lo @ right_hi
    # slice pairs whose numbers add up past count are below 2^-72 of the product: dropped
    for s, left_slice in enumerate(left_slices):
        for right_slice in right_slices[1 if s == 0 else 0 : count - s]:
            rest = rest + left_slice @ right_slice
    return _two_sum(leading, rest)


def _dd_powers(base_hi: np.ndarray, base_lo: np.ndarray, L: int) -> tuple[np.ndarray, ...]:
    """``base^j = hi[j] + lo[j]`` for ``j = 0..L``, shapes ``(L + 1, n, n)``, each to
    ``~2^-72`` relative (``hi[j]`` is ``base^j`` rounded to double).

    By doubling: from the powers ``0..c``, ``base^(c+i) = base^c base^i`` for all
    ``i <= c`` in one batched product, so ``log2 L`` rounds instead of ``L`` products.
    """
    n = base_hi.shape[0]
    hi = np.empty((L + 1, n, n))
    lo = np.zeros((L + 1, n, n))
    hi[0] = np.eye(n)
    hi[1], lo[1] = base_hi, base_lo
    if n == 0 or not np.abs(base_hi).max() < _SLICEABLE:  # nothing to slice, or overflow
        for j in range(2, L + 1):
            hi[j] = base_hi @ hi[j - 1]
        return hi, lo
    known = 1
    while known < L:
        new = min(known, L - known)
        left_slices = _slices(hi[known], axis=-1)
        hi[known + 1 : known + new + 1], lo[known + 1 : known + new + 1] = _dd_product(
            hi[known], lo[known], left_slices, hi[1 : new + 1], lo[1 : new + 1]
        )
        known += new
    return hi, lo


# ---- the recursion -------------------------------------------------------------------------
class _Operators:
    """What the block recursion needs for one ``(Phi_hi + Phi_lo, Gamma, L)`` and, for
    :func:`propagate_observed`, one ``(C, D)``: built once per plant and period and kept
    in a small cache (:func:`_operators`), since the double-double powers alone cost
    about a millisecond. :meth:`nested` holds those of the boundary recursion
    ``(Phi^L, I)``, built at its first use."""

    __slots__ = (
        "C",
        "D",
        "Gamma",
        "L",
        "Phi_L",
        "Phi_L_lo",
        "_nested",
        "feedthrough",
        "free_T",
        "half",
        "halves",
        "mid_T",
        "nbytes",
        "reach",
        "stacked",
        "stacked_out",
        "to_boundary_T",
        "toeplitz_T",
    )

    def __init__(self, Phi_hi, Phi_lo, Gamma, L, C=None, D=None):
        n, m = Gamma.shape
        self.L, self.Gamma = L, Gamma.copy()  # a copy: the cache outlives the caller's
        # powers[j] = Phi^j (correctly rounded) for j = 0..L; responses[j] = Phi^j Gamma
        powers, powers_lo = _dd_powers(Phi_hi, Phi_lo, L)
        responses = powers[:L] @ Gamma
        # block boundaries: x[(b+1)L] = Phi^L x[bL] + sum_i Phi^(L-1-i) Gamma u[bL+i]
        self.to_boundary_T = np.ascontiguousarray(
            responses[::-1].transpose(1, 0, 2).reshape(n, L * m).T
        )
        self.Phi_L, self.Phi_L_lo = powers[L].copy(), powers_lo[L].copy()
        # in-block states: x[bL + j] = Phi^j x[bL] + sum_{i<j} Phi^(j-1-i) Gamma u[bL+i],
        # as one product [x[bL] | u[bL..bL+L-1]] @ [free; toeplitz]^T per block
        toeplitz = np.zeros((L, n, L, m))
        for j in range(1, L):
            toeplitz[j, :, :j, :] = responses[j - 1 :: -1].transpose(1, 0, 2)
        self.stacked = np.concatenate(
            [powers[:L].reshape(L * n, n).T, toeplitz.reshape(L * n, L * m).T], axis=0
        )  # (n + L m, L n)
        self.free_T, self.toeplitz_T = self.stacked[:n], self.stacked[n:]
        self.stacked_out = None
        self.C = None if C is None else C.copy()
        self.D = None if D is None else D.copy()
        self.feedthrough = D is not None and bool(np.any(D))
        if C is not None:
            # outputs y[bL + j] = C x[bL + j] + D u[bL + j] from the same operand: the
            # columns C [Phi^j | toeplitz_j], plus D at input j (none when D = 0)
            p = C.shape[0]
            out = (self.stacked.reshape(n + L * m, L, n) @ C.T).reshape(n + L * m, L * p)
            if self.feedthrough:
                for j in range(L):
                    out[n + j * m : n + (j + 1) * m, j * p : (j + 1) * p] += D.T
            self.stacked_out = out
        # the rows of a block come as two halves of H = L / 2 (L even): the first from
        # [x[bL] | u[bL..bL+H-1]], the second from [x[bL+H] | u[bL+H..bL+L-1]] by the same
        # operator (the block's first H columns, the Toeplitz part cut to H inputs), where
        # x[bL+H] comes from the first operand by one thin product (column block H). Half
        # the blocks, twice the rows: (n + H m) H instead of (n + L m) L multiply-adds per
        # output column and block (about 40 % fewer for the stage), one product per chunk
        # for the states (one for the outputs).
        # x[bL+H] feeds no later boundary (no drift); the second half's first row is
        # I x[bL+H] = x[bL+H] exactly
        self.half = L // 2 if L >= 4 and L % 2 == 0 else 0
        H = self.half
        widths = (n,) if C is None else (n, C.shape[0])
        if H:
            self.mid_T = np.ascontiguousarray(self.stacked[: n + H * m, H * n : (H + 1) * n])
            self.halves = [
                np.ascontiguousarray(c[: n + H * m, : H * w])
                for c, w in zip(_columns_of(self), widths, strict=True)
            ]
        else:
            self.mid_T, self.halves = None, None
        # the largest column sum of |operator|: with operands below M, every partial sum
        # of the products is below M times this (the overflow bound of _segment); with
        # halves, the second half's operand holds x[bL+H], below M times mid_T's sum
        reach = max(_column_reach(c) for c in _columns_of(self))
        if H:
            mid = _column_reach(self.mid_T)
            reach = max(reach, mid, max(1.0, mid) * max(_column_reach(c) for c in self.halves))
        self.reach = reach
        self.nbytes = 2 * sum(c.nbytes for c in _columns_of(self))
        self._nested = None

    def nested(self) -> _Operators:
        """The operators of the boundary recursion ``x[(b+1)L] = Phi^L x[bL] + forced``."""
        if self._nested is None:  # two threads may both build it: the same result
            n = self.Gamma.shape[0]
            self._nested = _build(self.Phi_L, self.Phi_L_lo, np.eye(n), min(self.L, _NESTED_BLOCK))
        return self._nested


def _columns_of(ops: _Operators) -> list[np.ndarray]:
    """The operators of one whole block: states, and outputs when observed."""
    return [ops.stacked] if ops.stacked_out is None else [ops.stacked, ops.stacked_out]


def _column_reach(operator: np.ndarray) -> float:
    """The largest column sum of ``|operator|`` (0 for an empty one)."""
    return float(np.abs(operator).sum(axis=0).max(initial=0.0))


def _build(Phi_hi, Phi_lo, Gamma, L, C=None, D=None) -> _Operators:
    # powers past the float range (an unstable plant, a deep level) are only used where
    # the states overflow too: they are built without warnings
    with np.errstate(over="ignore", invalid="ignore"):
        return _Operators(Phi_hi, Phi_lo, Gamma, L, C, D)


#: Recently built operators, keyed by the bytes of their matrices (least recently used
#: dropped first). Only those of small plants are kept (at most _CACHE_STATES states and
#: _CACHE_ENTRY_BYTES, each with its nested ones, ~1 MB at most): a bigger plant's
#: simulation costs far more than building them, once per call.
_CACHE_ENTRIES = 8
_CACHE_ENTRY_BYTES = 256 * 2**10
_CACHE_STATES = 16
_CACHE = Memo(_CACHE_ENTRIES)  # forgotten by mrff.numerics.staircase.clear_memos


def _kept(ops: _Operators) -> bool:
    """Whether operators like these stay in the cache (with the nested ones they build)."""
    return ops.nbytes <= _CACHE_ENTRY_BYTES and ops.Gamma.shape[0] <= _CACHE_STATES


def _operators(Phi, Gamma, L, C=None, D=None) -> _Operators:
    """The cached :class:`_Operators` of ``(Phi, Gamma, L, C, D)`` (built on a miss)."""
    key = (
        Phi.shape,
        Gamma.shape,
        L,
        Phi.tobytes(),
        Gamma.tobytes(),
        None if C is None else (C.shape, C.tobytes(), D.tobytes()),
    )
    found = _CACHE.get(key)
    if found is not None:
        return found
    with one_blas_thread():  # a short run's caller may not limit BLAS threads
        built = _build(Phi, np.zeros_like(Phi), Gamma, L, C, D)
    if _kept(built):
        _CACHE.put(key, built)
    return built


def _chunk_rows(blocks: int, width: int) -> int:
    """Blocks per chunk: the chunk's operand and results (``width`` doubles a block) stay
    within :data:`_CHUNK_BYTES`."""
    return max(1, min(blocks, _CHUNK_BYTES // (8 * width)))


def propagate(
    Phi: np.ndarray,
    Gamma: np.ndarray,
    u: np.ndarray,
    x0: np.ndarray,
    *,
    block: int | None = None,
    observe=None,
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
    observe : callable, optional
        ``observe(states, first, stop)`` is called once rows ``first:stop`` of the result
        are final, chunk by chunk in time order (every row exactly once), while they are
        still in the cache.

    Returns
    -------
    ndarray of shape (K + 1, n)

    Notes
    -----
    The result agrees with the recursion evaluated exactly (with the given double
    ``Phi`` and ``Gamma``) to a few ``eps`` of the state scale per level of nesting (about
    ``log_L K`` levels), plus a few ``eps`` per segment of :data:`_SEGMENT_SAMPLES`; the
    error does not grow like ``K eps`` on undamped plants (see the module notes). The
    states inside the blocks are written chunk by chunk straight into the result
    (:data:`_CHUNK_BYTES`): no temporary of the result's size.
    """
    n, m = Gamma.shape
    K = u.shape[0]
    if K == 0:
        states = x0[None, :].astype(float)
        if observe is not None:
            observe(states, 0, 1)
        return states
    L = _block_length(n, m) if block is None else max(2, min(int(block), K))
    ops = _operators(np.asarray(Phi, dtype=float), np.asarray(Gamma, dtype=float), L)
    return _propagate(ops, u, x0, observe)


def propagate_observed(
    Phi: np.ndarray,
    Gamma: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    u: np.ndarray,
    x0: np.ndarray,
    u_end: np.ndarray,
    *,
    block: int | None = None,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """States and outputs of ``x[k+1] = Phi x[k] + Gamma u[k]``, ``y[k] = C x[k] + D u[k]``.

    The outputs come from the same chunk-sized operands as the states (one extra product
    with ``C [Phi^j | toeplitz_j]`` per chunk, ``D`` folded in), so no pass over the
    states is needed for them.

    Parameters
    ----------
    Phi, Gamma : ndarray of shapes (n, n), (n, m)
    C, D : ndarray of shapes (p, n), (p, m)
    u : ndarray of shape (K, m)
    x0 : ndarray of shape (n,)
    u_end : ndarray of shape (m,)
        The input at ``k = K`` (after the last hold), for ``y[K]``.
    block : int, optional
        Block length ``L``; chosen from the sizes by default.

    Returns
    -------
    states : ndarray of shape (K + 1, n)
    outputs : ndarray of shape (K + 1, p)
    finite : bool
        True when every state and output is finite for sure; False when one may not be,
        for the caller's exact check. Short runs are checked exactly; longer ones by a
        bound (the largest operand, from sums of squares, times the operators' largest
        column sum stays far below the float range), which costs one BLAS product per
        chunk instead of a pass over the result.

    Notes
    -----
    The same error as :func:`propagate` for the states; an output row differs from
    ``C x[k] + D u[k]`` of the returned states by a few roundings of ``|C| |x| + |D| |u|``.
    """
    n, m = Gamma.shape
    K = u.shape[0]
    if K == 0:
        states = x0[None, :].astype(float)
        outputs = states @ C.T + u_end[None, :] @ D.T
        return states, outputs, bool(np.isfinite(states).all() and np.isfinite(outputs).all())
    L = _block_length(n, m) if block is None else max(2, min(int(block), K))
    Phi, Gamma = np.asarray(Phi, dtype=float), np.asarray(Gamma, dtype=float)
    C, D = np.asarray(C, dtype=float), np.asarray(D, dtype=float)
    ops = _operators(Phi, Gamma, L, C, D)
    return _propagate(ops, u, x0, output=np.asarray(u_end, dtype=float))


def _propagate(ops: _Operators, u: np.ndarray, x0: np.ndarray, observe=None, output=None):
    """:func:`propagate` with the operators of ``(Phi, Gamma, L)``; with ``output`` (the
    input after the end) :func:`propagate_observed`.

    The samples are taken in segments of :data:`_SEGMENT_SAMPLES` (a multiple of ``L``),
    each started from the last state of the one before: the temporaries (the block
    boundaries, their forced parts) stay the size of a segment, reused from one to the
    next, so the time per sample does not grow with ``K``.
    """
    n = ops.Gamma.shape[0]
    K = u.shape[0]
    u = np.ascontiguousarray(u, dtype=float)
    x = np.asarray(x0, dtype=float)
    states = np.empty((K + 1, n))
    outputs = None if output is None else np.empty((K + 1, ops.C.shape[0]))
    segment = max(1, _SEGMENT_SAMPLES // ops.L) * ops.L
    # a short run is checked for overflow exactly at the end (cheaper than the bound)
    bound = output is not None and K > _EXACT_CHECK_SAMPLES
    finite = True
    for first in range(0, K, segment):
        stop = min(first + segment, K)
        x, bounded = _segment(ops, u, x, states, outputs, first, stop, observe, output, bound)
        finite = finite and bounded
    if output is None:
        return states
    if not bound:
        assert outputs is not None  # output is not None here
        finite = bool(np.isfinite(states).all() and np.isfinite(outputs).all())
    return states, outputs, finite


def _segment(
    ops: _Operators, u, x0, states, outputs, first: int, stop: int, observe, u_end, bound=False
):
    """Rows ``first:stop`` of ``states`` (and ``outputs``) from ``x[first] = x0``, and the
    last row when ``stop == K``; returns ``x[stop]`` and, with ``bound``, whether the
    overflow bound holds (True otherwise)."""
    L, K = ops.L, u.shape[0]
    n, m = ops.Gamma.shape
    blocks = (stop - first) // L  # whole blocks (a last partial one: _last_rows)
    observed = outputs is not None
    if not blocks:  # fewer than L samples: one product from x0
        return _last_rows(ops, u, x0[None, :], states, outputs, first, observe, u_end, bound)
    U = u[first : first + blocks * L].reshape(blocks, L * m)  # row b: u[bL..bL+L-1], a view

    # pass 1, chunk by chunk: the forced part of every block boundary,
    # x[(b+1)L] = Phi^L x[bL] + sum_i Phi^(L-1-i) Gamma u[bL+i], and, for the overflow
    # bound, the inputs' sum of squares while the chunk is in the cache
    forced = np.empty((blocks, n))
    ranges = []
    step = _chunk_rows(blocks, L * m + n)
    for row in range(0, blocks, step):
        part = U[row : row + step]
        np.matmul(part, ops.to_boundary_T, out=forced[row : row + step])
        if bound:  # |u| <= sqrt(sum u^2): one BLAS product on data in the cache
            flat = part.reshape(-1)
            ranges.append(flat @ flat)
    # the boundaries x[bL] are the same recursion again, on (Phi^L, I, forced), down to
    # fewer than L of them (one product from x0); a handful of them (a short run, the
    # deepest level): for a small plant, whose nested operators are kept with its own in
    # the cache, by two products from x0 (the nested powers, rounded from double-double);
    # otherwise by steps with Phi^L in double-double, without building the nested
    # operators: no Python loop over more than _SHORT_LOOP boundaries
    if blocks > _SHORT_LOOP:
        boundary = _propagate(ops.nested(), forced, x0)
    elif _kept(ops) and blocks < min(L, _NESTED_BLOCK):
        boundary = np.empty((blocks + 1, n))
        _last_rows(ops.nested(), forced, x0[None, :], boundary, None, 0, None, None, False)
    else:
        boundary = np.empty((blocks + 1, n))
        boundary[0] = x0
        Phi_L, Phi_L_lo = ops.Phi_L, ops.Phi_L_lo
        for b in range(blocks):
            x = boundary[b]
            boundary[b + 1] = Phi_L @ x + (Phi_L_lo @ x + forced[b])

    # pass 2, the in-block rows chunk by chunk: [x[bL] | u[bL..bL+L-1]] (or each half
    # block's, see _Operators) joined in a chunk-sized buffer (in the cache), one product
    # straight into the states (and one into the outputs): no temporary of the result's size
    inside = states[first : first + blocks * L].reshape(blocks, L * n)
    width = n + L * m + L * n
    outside = None
    if observed:
        p = outputs.shape[1]
        outside = outputs[first : first + blocks * L].reshape(blocks, L * p)
        width += L * p
    rows = _chunk_rows(blocks, width)
    if ops.half and blocks >= _HALVES_FROM:
        _halves(ops, U, boundary, inside, outside, rows, states, first, observe)
    else:
        _whole_blocks(ops, U, boundary, inside, outside, rows, states, first, observe)
    # no overflow in the blocks: every partial sum of a product is at most the largest
    # operand entry (at most the root of a chunk's sum of squares) times the largest column
    # sum of |[Phi^j | toeplitz_j]| (and of the output columns), so that bound below the
    # float range means every state and output written there is finite (NaN or an
    # overflowing sum of squares fail the comparison: the caller's exact check runs)
    bounded = True
    if bound:
        flat = boundary.reshape(-1)
        ranges.append(flat @ flat)
        bounded = all(math.sqrt(value) * ops.reach <= _NO_OVERFLOW for value in ranges)
    if stop < K:  # row stop is the next segment's first row (segments are whole blocks)
        return boundary[-1], bounded
    start = first + blocks * L
    end_state, tail_bounded = _last_rows(
        ops, u, boundary[-1:], states, outputs, start, observe, u_end, bound
    )
    return end_state, bounded and tail_bounded


def _joined(rows: int, parts: tuple[int, int]):
    """A buffer of ``rows`` rows of ``sum(parts)`` doubles, and views of its two column
    ranges as single opaque items, one per row, so that joining copies one item per row
    instead of running numpy's strided loop over a few doubles at a time (a third of the
    cost of the join)."""
    first, second = parts
    row_bytes = 8 * (first + second)
    joined = np.empty((rows, first + second))
    left = np.ndarray((rows,), _void(8 * first), joined, 0, (row_bytes,))
    right = np.ndarray((rows,), _void(8 * second), joined, 8 * first, (row_bytes,))
    return joined, left, right


def _items(array: np.ndarray) -> np.ndarray:
    """The rows of a C-contiguous 2-D array as single opaque items (bitwise copies)."""
    return array.view(_void(array.itemsize * array.shape[1]))[:, 0]


def _whole_blocks(ops: _Operators, U, boundary, inside, outside, rows, states, first, observe):
    """Pass 2 of :func:`_segment` with one product per block: ``[x[bL] | U[b]]``."""
    L = ops.L
    n, m = ops.Gamma.shape
    blocks = U.shape[0]
    joined, x_items, u_items = _joined(rows, (n, L * m))
    boundary_items, U_items = _items(boundary), _items(U)
    for row in range(0, blocks, rows):
        end = min(row + rows, blocks)
        x_items[: end - row] = boundary_items[row:end]
        u_items[: end - row] = U_items[row:end]
        operand = joined[: end - row]
        np.matmul(operand, ops.stacked, out=inside[row:end])
        if outside is not None:
            np.matmul(operand, ops.stacked_out, out=outside[row:end])
        if observe is not None:
            observe(states, first + row * L, first + end * L)


def _halves(ops: _Operators, U, boundary, inside, outside, rows, states, first, observe):
    """Pass 2 of :func:`_segment` by half blocks (:class:`_Operators`): rows ``2b`` of the
    operand are ``[x[bL] | u[bL..bL+H-1]]``, rows ``2b + 1`` ``[x[bL+H] | u[bL+H..]]``."""
    L, H = ops.L, ops.half
    n, m = ops.Gamma.shape
    blocks = U.shape[0]
    halves = U.reshape(2 * blocks, H * m)  # row 2b + h: the inputs of half h of block b
    joined, x_items, u_items = _joined(2 * rows, (n, H * m))
    start_items, mid_items = x_items[0::2], x_items[1::2]  # x[bL] and x[bL+H]
    middle = np.empty((rows, n))
    boundary_items, half_items, middle_items = _items(boundary), _items(halves), _items(middle)
    states_op = ops.halves[0]
    outputs_op = ops.halves[1] if outside is not None else None
    for row in range(0, blocks, rows):
        end = min(row + rows, blocks)
        count = end - row
        u_items[: 2 * count] = half_items[2 * row : 2 * end]
        start_items[:count] = boundary_items[row:end]
        operand = joined[: 2 * count]
        np.matmul(operand[0::2], ops.mid_T, out=middle[:count])
        mid_items[:count] = middle_items[:count]
        np.matmul(operand, states_op, out=inside[row:end].reshape(2 * count, H * n))
        if outputs_op is not None:
            p = outputs_op.shape[1] // H
            np.matmul(operand, outputs_op, out=outside[row:end].reshape(2 * count, H * p))
        if observe is not None:
            observe(states, first + row * L, first + end * L)


def _last_rows(ops: _Operators, u, x, states, outputs, start: int, observe, u_end, bound):
    """Rows ``start..K`` (fewer than ``L`` samples and the last row) from ``x[start] = x``
    (shape ``(1, n)``): the in-block products cut to those rows and inputs."""
    K = u.shape[0]
    n, m = ops.Gamma.shape
    rest = K - start
    if rest:
        tail = (
            x @ ops.free_T[:, : (rest + 1) * n]
            + u[start:].reshape(1, rest * m) @ ops.toeplitz_T[: rest * m, : (rest + 1) * n]
        )
        states[start:] = tail.reshape(rest + 1, n)
    else:
        states[K] = x[0]
    if observe is not None:
        observe(states, start, K + 1)
    bounded = True
    if outputs is not None:
        # y = C x + D u on those rows (the input at K is u_end, the after-end rule)
        tail_outputs = np.matmul(states[start:], ops.C.T, out=outputs[start:])
        if ops.feedthrough:
            tail_outputs[:rest] += u[start:] @ ops.D.T
            tail_outputs[rest] += u_end @ ops.D.T
        if bound:
            bounded = bool(np.isfinite(states[start:]).all() and np.isfinite(tail_outputs).all())
    return states[K], bounded


#: Runs of at most this many samples are checked for overflow exactly, longer ones by the
#: bound of :func:`_segment` (a few reductions per chunk instead of a pass over the result).
_EXACT_CHECK_SAMPLES = 2**14


@functools.lru_cache(maxsize=64)
def _void(size: int) -> np.dtype:
    """An opaque item of ``size`` bytes (a row of doubles copied as one)."""
    return np.dtype((np.void, size))


#: Fewest blocks taken by half blocks (fewer: one product per whole block, the fewer numpy
#: calls of which cost less than the multiply-adds the halves save).
_HALVES_FROM = 64

#: Most block boundaries stepped by a Python loop (more: the nested recursion).
_SHORT_LOOP = 8

#: Samples per segment of :func:`_propagate` (the temporaries are ~1/L of a segment).
_SEGMENT_SAMPLES = 2**18

#: A partial sum below this magnitude cannot overflow in a product of a few thousand terms.
_NO_OVERFLOW = 2.0**1000


def propagate_sequential(
    Phi: np.ndarray, Gamma: np.ndarray, u: np.ndarray, x0: np.ndarray
) -> np.ndarray:
    """The plain loop ``x[k+1] = Phi x[k] + Gamma u[k]``: the reference for tests."""
    states = np.empty((u.shape[0] + 1, Phi.shape[0]))
    states[0] = x0
    for k in range(u.shape[0]):
        states[k + 1] = Phi @ states[k] + Gamma @ u[k]
    return states
