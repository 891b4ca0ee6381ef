"""The descriptor split behind :func:`mrff.state_trajectory` (private).

Both methods reduce the plant to the same *core*: a slow part ``xi' = J xi + G1 y`` whose
eigenvalues are the invariant zeros, and a polynomial part ``sum_k P_k y^(k)``, so that the
state trajectory is ``x_d = X_slow xi + sum_k P_k y^(k)``. :mod:`mrff.state_trajectory`
evaluates that core in closed form.

Scale-invariant decisions
-------------------------
Every structural decision (ranks of ``B`` and ``C``, controllability, observability, the
staircase of the inverse, zeros at ``s = 0``) is taken on the *balanced* plant of
:func:`balance`: an exact diagonal state similarity and input/output scaling by powers of
two, chosen as the unique minimizer of a convex function (the Frobenius norm of the scaled
``[[A, B], [C, 0]]`` plus equivariant terms), so that the balanced plant is the same, up to
the rounding to powers of two, for a plant and for any rescaling of its states, inputs and
outputs (physical units, a track pitch, a modal normalization). The results are mapped
back into the user's realization exactly (a power of two times a float is exact).
Round-off entries are recognized entrywise against the same sums taken over absolute
values (:func:`_clean`), never against the largest entry of a block, so that states of
very different sizes do not hide each other.

Tolerances (the one place they are defined)
-------------------------------------------
``rtol`` (given by the caller: :func:`mrff.state_trajectory` ``rtol=1e-10``,
:func:`mrff.invariant_zeros` ``rtol=1e-9``) is relative to the norm of the balanced matrix
the tested block comes from:

- rank of ``B`` / ``C``: smallest singular value ``<= rtol *`` largest;
- controllability / observability staircase: the coupling ``B`` against ``rtol ||B_s||``,
  every later coupling block (rotated rows of ``A``) against ``rtol ||A_s||``;
- staircase of the inverse: a new row block's input part, after removing the rows that
  already fixed ``u``, against ``rtol ||B_s||``; a new constraint row, after removing the
  earlier constraints, against ``rtol max(||A_s||, ||rows||)``;
- zero at ``s = 0``: an eigenvalue of ``J`` with ``|z| <=`` :data:`ORIGIN_RTOL` times
  :func:`zero_scale` (the 1-norm of the diagonally balanced zero dynamics ``J``: the
  absolute error of a computed zero scales with it, and it depends neither on the units of
  the states nor on fast poles far from the zeros); likewise ``|Re z| <= axis_rtol``
  :func:`zero_scale` is "on the imaginary axis" (:func:`mrff.state_trajectory`).

A-posteriori check
------------------
The SVD core is verified against the user's plant before it is returned
(:func:`_core_residual`: ``C x = y`` and ``x' - A x`` in ``range B`` for every ``y`` and
zero-dynamics state, each row relative to its magnitude, at most :data:`_CORE_CHECK_RTOL`).
A wrong rank decision cannot pass it: on an allocated planar stage a round-off entry of
``B T`` (-6.9e-20, from an FMA in ``0.06 b - 0.06 b``) pulled the balancing so far
(input exponents 12, -31, 36) that the third singular value of ``C A B`` (0.043 of 3.6)
fell to 3e-14 of ``||B_s||``, and the staircase found 8 constraints and no zeros instead
of 6 and two; that core's residual is 1.0. A failed core is recomputed once without such
entries (:func:`_without_roundoff_entries`), and refused if it fails again.

:data:`CONTROLLABILITY_RTOL` is the threshold :mod:`mrff.multirate` uses for the same
staircase (it has no ``rtol`` argument).
"""

from __future__ import annotations

import hashlib
import threading
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from mrff.errors import UnsupportedPlantError

__all__ = [
    "CONTROLLABILITY_RTOL",
    "ORIGIN_RTOL",
    "Balancing",
    "Core",
    "balance",
    "canonical_core",
    "check_plant",
    "svd_core",
    "uncontrollable_modes",
    "zero_scale",
]

#: Relative threshold of the controllability staircase used by :mod:`mrff.multirate`.
CONTROLLABILITY_RTOL = 1e-10
#: Zeros with ``|z| <= ORIGIN_RTOL zero_scale(J)`` count as zeros at ``s = 0``
#: (the default ``axis_rtol`` of :func:`mrff.state_trajectory`).
ORIGIN_RTOL = 1e-8
#: Largest base-2 exponent of a balancing factor (``2^±400`` keeps products exact).
_EXPONENT_LIMIT = 400
#: Entries more than this many octaves below the largest are left out of the starting point
#: (2^-120 ~ 7e-37: well beyond the span of real models, e.g. ~1e24 for the HDD benchmark in
#: track units; a denormal such as a 1.4e-45 m offset is round-off, and weighing it like any
#: other entry once pulled the scaling far enough to make a rank test fail). Only the start
#: leaves them out; the least-Frobenius step sees every entry.
_START_RANGE = 120.0
#: The starting point's exponents are clipped to ``+-_START_LIMIT`` (scaled entries stay finite).
_START_LIMIT = 300.0
#: Weight ``mu`` of the pull towards the Curtis-Reid scaling in :func:`balance` (per
#: octave squared, against the natural log of the Frobenius norm squared): it only
#: decides directions the norm does not (states that no input reaches or no output sees).
_PROXIMAL_WEIGHT = 1e-4
#: Most Newton steps of :func:`balance` (it converges quadratically, in ~10-30 steps).
_NEWTON_STEPS = 200
#: Canonical method: refuse when ``eps`` times the condition number of the (balanced,
#: column-equilibrated) controllability matrix exceeds this (condition number ~4.5e7): the
#: canonical error is then ~1e-9 of x_d or worse where the SVD method keeps ~1e-12 (measured
#: on modal beams: canonical / svd error ~ cond / 10; a 14-state beam has cond ~1e9).
_CANONICAL_LOSS = 1e-8


@dataclass(frozen=True)
class Balancing:
    """A plant scaled by powers of two: ``A_s = D^-1 A D``, ``B_s = D^-1 B D_u``,
    ``C_s = D_y^-1 C D`` with ``D = diag(2^state)``, ``D_u = diag(2^inputs)``,
    ``D_y = diag(2^outputs)``, so ``x = D x_s``, ``u = D_u u_s``, ``y = D_y y_s``.

    Attributes
    ----------
    A, B, C : ndarray of shapes (n, n), (n, m), (p, n)
        The balanced matrices.
    state, inputs, outputs : ndarray of float (integer values), shapes (n,), (m,), (p,)
        The base-2 exponents of ``D``, ``D_u``, ``D_y``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    state: np.ndarray
    inputs: np.ndarray
    outputs: np.ndarray

    @property
    def state_scale(self) -> np.ndarray:
        return np.ldexp(1.0, self.state.astype(int))

    @property
    def input_scale(self) -> np.ndarray:
        return np.ldexp(1.0, self.inputs.astype(int))

    @property
    def output_scale(self) -> np.ndarray:
        return np.ldexp(1.0, self.outputs.astype(int))

    def scale_D(self, D: np.ndarray) -> np.ndarray:
        """``D_y^-1 D D_u`` (the feedthrough in balanced units)."""
        return D * self.input_scale[None, :] / self.output_scale[:, None]


def _scaled(A, B, C, state, inputs, outputs, *, exact=True):
    """The matrices scaled by the exponents (exact for integer exponents: powers of two)."""
    if exact:
        s, u, y = (np.ldexp(1.0, e.astype(int)) for e in (state, inputs, outputs))
    else:
        s, u, y = (np.exp2(e) for e in (state, inputs, outputs))
    return (
        A * (s[None, :] / s[:, None]),
        B * (u[None, :] / s[:, None]),
        C * (s[None, :] / y[:, None]),
    )


def balance(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> Balancing:
    r"""Diagonal power-of-two scaling of states, inputs and outputs, the same (up to the
    rounding to powers of two) for a plant and for every diagonal rescaling of it.

    The base-2 exponents ``x = (d, e, f)`` of states, inputs and outputs minimize the
    strictly convex function

    .. math:: \Phi(x) = \ln \Big(\sum_{\text{entries}} |m_{rc}|^2 4^{x_c - x_r}\Big)
              + \mu \|x - x_0\|^2

    over the nonzero entries ``m_rc`` of ``[[A, B], [C, 0]]`` (row node ``r``, column node
    ``c``; the diagonal of ``A`` is invariant and left out), i.e. the Frobenius norm of the
    scaled matrix, as the Osborne iteration of SLICOT TB01ID / LAPACK gebal does, but solved
    to convergence (Newton's method on the convex ``Phi``) instead of stopped at one of many
    power-of-two fixed points (on a lag chain those were up to ``2^47`` apart). Small
    entries (round-off) carry no weight. Two terms make the minimizer unique and bounded,
    both equivariant:

    - ``x_0``, the Curtis-Reid scaling (least squares of ``log2|m_rc| + x_c - x_r``, a
      graph Laplacian; its solution moves by exactly ``-log2 t`` when the plant is
      rescaled by ``diag(t)``), with the small weight ``mu`` (:data:`_PROXIMAL_WEIGHT`);
    - a virtual entry from each output back to an input (``y_l -> u_k``, ``k = l mod m``
      and ``l = k mod p``), of the median size of the Curtis-Reid scaled entries, which
      closes every input-to-output path into a cycle (without it, shrinking ``B`` and
      ``C`` would lower the norm without bound).

    So the balanced matrices of a plant and of any diagonal rescaling of its states,
    inputs and outputs agree entry by entry to within a factor 4 (the rounding of the two
    exponents of each entry), and so does every decision taken on them. For example, a
    modal HDD model whose entries span 1e-7 ... 1e17 becomes one whose entries span about
    the range of its natural frequencies.

    Parameters
    ----------
    A, B, C : ndarray of shapes (n, n), (n, m), (p, n)

    Returns
    -------
    Balancing

    Notes
    -----
    A. R. Curtis and J. K. Reid, "On the automatic scaling of matrices for Gaussian
    elimination", J. Inst. Maths Applics 10 (1972) 118-124; E. E. Osborne, "On
    pre-conditioning of matrices", J. ACM 7 (1960) 338-345 (the scaled matrix of least
    Frobenius norm is unique for an irreducible matrix).
    """
    n, m = B.shape
    exponents = _exponents(A, B, C)
    state, inputs, outputs = exponents[:n], exponents[n : n + m], exponents[n + m :]
    As, Bs, Cs = _scaled(A, B, C, state, inputs, outputs)
    return Balancing(As, Bs, Cs, state, inputs, outputs)


#: The exponents of the last few plants :func:`balance` saw, keyed by their shapes and a
#: 256-bit BLAKE2 digest of their exact bytes (``state_trajectory``,
#: ``MultirateFeedforward`` and ``admissible_indices`` all balance the same plant; the
#: Newton iteration costs ~2 ms for n = 4 and ~150 ms for n = 200).
_EXPONENT_CACHE: dict = {}
_EXPONENT_CACHE_SIZE = 8


def _exponents(A, B, C) -> np.ndarray:
    """The rounded exponents of :func:`balance` (a fresh array), from the cache when the
    same matrices (bit for bit) were balanced recently."""
    A, B, C = (np.asarray(matrix, dtype=float) for matrix in (A, B, C))
    digest = hashlib.blake2b(digest_size=32)  # the key stays small for large plants
    for matrix in (A, B, C):
        digest.update(np.ascontiguousarray(matrix).data)
    key = (A.shape, B.shape, C.shape, digest.digest())
    cached = _EXPONENT_CACHE.pop(key, None)
    if cached is None:
        cached = _computed_exponents(A, B, C)
        while len(_EXPONENT_CACHE) >= _EXPONENT_CACHE_SIZE:
            try:  # least recently used first (another thread may have changed it)
                _EXPONENT_CACHE.pop(next(iter(_EXPONENT_CACHE)), None)
            except (RuntimeError, StopIteration):
                break
    _EXPONENT_CACHE[key] = cached  # most recently used last
    return cached.copy()


def svd(matrix: np.ndarray, *, compute_uv: bool = True, full_matrices: bool = True):
    """``numpy.linalg.svd`` by the same LAPACK driver (``gesdd``), called directly: the
    same factors (bit for bit where numpy and scipy load the same LAPACK) without numpy's
    wrapper, which costs more than the factorization of the small matrices here. Empty
    matrices go to numpy.

    Raises
    ------
    numpy.linalg.LinAlgError
        If the SVD does not converge, as numpy does.
    """
    if matrix.size == 0 or matrix.dtype != np.float64:
        if compute_uv:
            return np.linalg.svd(matrix, full_matrices=full_matrices)
        return np.linalg.svd(matrix, compute_uv=False)
    U, singular_values, Vt, info = _GESDD(
        matrix, compute_uv=int(compute_uv), full_matrices=int(full_matrices)
    )
    if info > 0:
        raise np.linalg.LinAlgError("SVD did not converge")
    return (U, singular_values, Vt) if compute_uv else singular_values


def norm2(matrix: np.ndarray) -> np.float64:
    """``numpy.linalg.norm(matrix, 2)``: the largest singular value (:func:`svd`), a numpy
    float as numpy's (so that products with it promote as before)."""
    if matrix.size == 0:
        return np.float64(np.linalg.norm(matrix, 2))
    return np.float64(svd(matrix, compute_uv=False)[0])


_GESDD = scipy.linalg.lapack.dgesdd


def content_key(*arrays: np.ndarray) -> tuple:
    """A key for the exact contents of ``arrays``: their shapes and dtypes and a 256-bit
    BLAKE2 digest of their bytes (two plants share a key only if every entry is the same
    bit for bit; ``-0.0`` and ``0.0`` differ)."""
    digest = hashlib.blake2b(digest_size=32)
    layout = []
    for array in arrays:
        array = np.ascontiguousarray(array)
        layout.append((array.shape, array.dtype.str))
        digest.update(array.data)
    return (tuple(layout), digest.digest())


#: Every :class:`Memo` made (for :func:`clear_memos`).
_MEMOS: list = []


def register_memo(memo) -> None:
    """Have :func:`clear_memos` forget ``memo`` too (anything with a ``clear()``)."""
    _MEMOS.append(memo)


def clear_memos() -> None:
    """Forget every plant-level analysis kept (every :class:`Memo` and the balancing
    exponents), e.g. to time the analyses themselves: the next call computes them anew.
    (A :class:`mrff.Reference` keeps its own derived values; a new one has none.)"""
    for memo in list(_MEMOS):
        memo.clear()
    _EXPONENT_CACHE.clear()


class Memo:
    """A small, thread-safe, least-recently-used memo of plant-level analyses.

    Keys are :func:`content_key` of the matrices plus every option that changes the
    result; values must be immutable (frozen objects with read-only arrays), since every
    caller with the same key gets the same value. Only results are stored: a plant that
    is refused raises on every call, as without the memo.
    """

    def __init__(self, size: int):
        self._size = size
        self._entries: dict = {}
        self._lock = threading.Lock()
        register_memo(self)

    def get(self, key):
        """The value stored under ``key`` (now the most recently used), or None."""
        with self._lock:
            value = self._entries.pop(key, None)
            if value is not None:
                self._entries[key] = value
            return value

    def put(self, key, value) -> None:
        """Store ``value`` under ``key``, dropping the least recently used beyond the size."""
        with self._lock:
            self._entries.pop(key, None)
            while len(self._entries) >= self._size:
                self._entries.pop(next(iter(self._entries)))
            self._entries[key] = value

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()

    def __len__(self) -> int:
        return len(self._entries)


def _computed_exponents(A, B, C) -> np.ndarray:
    """:func:`balance`'s exponents, computed (no cache)."""
    n, m = B.shape
    p = C.shape[0]
    row, column, log = _entry_graph(A, B, C)
    exponents = np.zeros(n + m + p)
    if row.size and np.all(np.isfinite(log)):
        # the starting point ignores entries below 2^-120 of the largest one (1e-36:
        # residue such as a denormal or a 1e-118 offset, which the least squares would
        # otherwise weigh like any other entry); the Frobenius norm ignores them anyway
        kept = log >= log.max() - _START_RANGE
        start = np.clip(
            _curtis_reid(row[kept], column[kept], log[kept], n + m + p),
            -_START_LIMIT,
            _START_LIMIT,
        )
        row, column, log = _with_virtual_entries(row, column, log, start, A, B, C)
        exponents = _least_frobenius(row, column, log, start)
        exponents = np.round(exponents)
        exponents[~np.isfinite(exponents)] = 0.0
        # powers of two that stay representable (keeps the scaling exact)
        exponents = np.clip(exponents, -_EXPONENT_LIMIT, _EXPONENT_LIMIT)
    return exponents


def _entry_graph(A, B, C):
    """Row node, column node and ``log2|entry|`` of every nonzero entry of
    ``[[A, B], [C, 0]]`` off the diagonal of ``A``; nodes are states ``0..n-1``, inputs
    ``n..n+m-1``, outputs ``n+m..n+m+p-1``."""
    n, m = B.shape
    rows, columns, logs = [], [], []
    for matrix, row_offset, column_offset in ((A, 0, 0), (B, 0, n), (C, n + m, 0)):
        i, j = np.nonzero(matrix)
        if matrix is A:
            keep = i != j
            i, j = i[keep], j[keep]
        rows.append(i + row_offset)
        columns.append(j + column_offset)
        with np.errstate(divide="ignore"):
            logs.append(np.log2(np.abs(matrix[i, j])))
    return tuple(np.concatenate(parts) for parts in (rows, columns, logs))


def _laplacian(row, column, weight, size):
    """``sum_e weight_e (e_c - e_r)(e_c - e_r)^T``."""
    return _LaplacianIndex(row, column, size)(weight)


class _LaplacianIndex:
    """The flat indices of the four terms of every edge of :func:`_laplacian`, computed
    once for the repeated Laplacians of the Newton steps.

    One ``np.bincount`` over the terms in the order ``(r, r), (c, c), (r, c), (c, r)``
    accumulates every cell in the same sequence as four ``np.add.at`` passes would (so
    the sums are bitwise the same), in one fast pass instead of four unbuffered ones.
    """

    def __init__(self, row, column, size):
        self.size = size
        self.index = np.concatenate(
            [row * (size + 1), column * (size + 1), row * size + column, column * size + row]
        )
        self.weights = np.empty(self.index.size)  # reused: [w, w, -w, -w]

    def __call__(self, weight):
        count = weight.size
        weights = self.weights
        weights[:count] = weight
        weights[count : 2 * count] = weight
        np.negative(weight, out=weights[2 * count : 3 * count])
        weights[3 * count :] = weights[2 * count : 3 * count]
        return np.bincount(self.index, weights, minlength=self.size**2).reshape(
            self.size, self.size
        )


def _node_sums(plus, minus, value, size):
    """``sum_e value_e (e_plus - e_minus)`` (one ``np.bincount``, accumulated in the same
    order as ``np.add.at`` over ``plus`` then over ``minus``)."""
    return np.bincount(
        np.concatenate([plus, minus]), np.concatenate([value, -value]), minlength=size
    )


def _curtis_reid(row, column, log, size):
    """Minimum-norm ``x`` of ``sum_e (log_e + x_c - x_r)^2`` (normal equations with the
    graph Laplacian)."""
    rhs = _node_sums(row, column, log, size)
    laplacian = _laplacian(row, column, np.ones(row.size), size)
    return scipy.linalg.lstsq(laplacian, rhs, lapack_driver="gelsd")[0]


def _with_virtual_entries(row, column, log, start, A, B, C):
    """Add one entry ``y_l -> u_j`` per output (row: input node, column: output node) that
    closes the shortest input-output path of ``y_l`` into a cycle whose entries all have
    the size of the spectral radius ``rho`` of ``A`` once balanced: ``y_l`` first sees
    the inputs through the Markov parameter ``C_l A^(r-1) B`` (relative degree ``r``); with
    ``j`` its largest entry the virtual one is ``rho^(r+2) / |C_l A^(r-1) b_j|``. Then the
    structure algorithm's steps (one power of ``A`` each) are as well conditioned as the
    plant allows, whatever units the user chose. Computed in the Curtis-Reid scaling
    ``start`` (only invariant quantities and argmaxes of equivariant ones)."""
    n, m = B.shape
    p = C.shape[0]
    A0, B0, C0 = _scaled(A, B, C, start[:n], start[n : n + m], start[n + m :], exact=False)
    rho = float(np.abs(np.linalg.eigvals(A0)).max(initial=0.0)) if n else 0.0
    if not rho > 0.0:
        rho = float(np.linalg.norm(A0, 2)) or 1.0
    inputs, outputs, logs = [], [], []
    rows, magnitudes = C0.copy(), np.abs(C0)
    found = np.zeros(p, dtype=bool)
    for order in range(n):
        markov = rows @ B0
        # nonzero beyond the round-off of the same products over absolute values
        significant = np.abs(markov) > 1e-12 * (magnitudes @ np.abs(B0))
        for l in range(p):
            if found[l]:
                continue
            if np.any(significant[l]):
                j = int(np.argmax(np.abs(markov[l])))
                found[l] = True
                inputs.append(n + j)
                outputs.append(n + m + l)
                virtual = (order + 3) * np.log2(rho) - np.log2(np.abs(markov[l, j]))
                logs.append(virtual - (start[n + m + l] - start[n + j]))
        if found.all():
            break
        rows, magnitudes = rows @ A0, magnitudes @ np.abs(A0)
    typical = float(np.median(log + start[column] - start[row]))
    for l in np.nonzero(~found)[0]:  # an output that sees no input: close it anyhow
        for j in range(m):
            inputs.append(n + j)
            outputs.append(n + m + l)
            logs.append(typical - (start[n + m + l] - start[n + j]))
    return (
        np.concatenate([row, np.array(inputs, dtype=int)]),
        np.concatenate([column, np.array(outputs, dtype=int)]),
        np.concatenate([log, np.array(logs, dtype=float)]),
    )


def _least_frobenius(row, column, log, start):
    """Newton's method with backtracking on the convex ``Phi`` of :func:`balance`."""
    size = start.size
    factor = 2.0 * np.log(2.0)  # |m|^2 4^r = exp(factor (log2|m| + r))
    direction = np.zeros(size)

    # the reductions called as ufunc methods: the same sums as .max() / .sum(), without
    # their wrappers' overhead (this runs ~20 times per balancing, mostly on small plants)
    maximum, add = np.maximum.reduce, np.add.reduce

    def objective(x):
        exponent = factor * (log + x[column] - x[row])
        top = maximum(exponent)
        weights = np.exp(exponent - top)
        total = add(weights)
        value = top + np.log(total) + _PROXIMAL_WEIGHT * float(add((x - start) ** 2))
        return value, weights / total

    x = start.copy()
    value, probability = objective(x)
    laplacian = _LaplacianIndex(row, column, size)
    # the node sums sum_e p_e (e_c - e_r), as _node_sums(column, row, p, size)
    ends = np.concatenate([column, row])
    signed = np.empty(ends.size)
    edges = row.size
    for _ in range(_NEWTON_STEPS):
        # gradient and Hessian of ln sum exp(factor v_e^T x + ...) + mu ||x - x0||^2
        signed[:edges] = probability
        np.negative(probability, out=signed[edges:])
        mean = np.bincount(ends, signed, minlength=size)
        gradient = factor * mean + 2.0 * _PROXIMAL_WEIGHT * (x - start)
        hessian = factor**2 * (laplacian(probability) - np.outer(mean, mean))
        hessian.flat[:: size + 1] += 2.0 * _PROXIMAL_WEIGHT
        direction = -np.linalg.solve(hessian, gradient)
        decrement = -float(gradient @ direction)
        if decrement <= 1e-14 or np.abs(direction).max() <= 1e-9:
            break
        step = 1.0
        while step > 1e-10:
            trial_value, trial_probability = objective(x + step * direction)
            if trial_value <= value - 0.25 * step * decrement:
                break
            step *= 0.5
        else:
            break
        x, value, probability = x + step * direction, trial_value, trial_probability
    return x


@dataclass(frozen=True)
class Core:
    """``x_d = X_slow xi + sum_k fast[k] y^(k)`` with ``xi' = J xi + G1 y``.

    Attributes
    ----------
    J : ndarray of shape (k, k)
        Zero dynamics; its eigenvalues are the invariant zeros (``k = 0`` for ``n = m``
        and for plants without zeros).
    G1 : ndarray of shape (k, m)
    X_slow : ndarray of shape (n, k)
    fast : ndarray of shape (nu, n, m)
        Coefficients of ``y, y', ..., y^(nu-1)`` in ``x_d`` (the polynomial part; for
        ``n = m`` it is ``fast[0] = C^-1``).
    orders : ndarray of int, shape (m,)
        Per output, the number of its derivatives the polynomial part uses.
    """

    J: np.ndarray
    G1: np.ndarray
    X_slow: np.ndarray
    fast: np.ndarray
    orders: np.ndarray


def _to_user(core: Core, balanced: Balancing) -> Core:
    """Map a core of the balanced plant back into the user's realization (exact):
    ``x = D x_s`` and ``y_s = D_y^-1 y``."""
    state, output = balanced.state_scale, balanced.output_scale
    return Core(
        J=core.J,
        G1=core.G1 / output[None, :],
        X_slow=state[:, None] * core.X_slow,
        fast=state[None, :, None] * core.fast / output[None, None, :],
        orders=core.orders,
    )


def check_plant(A, B, C, D, *, rtol: float) -> Balancing:
    """Refuse the plants neither method handles, with a message that names the cause.

    The rank, controllability and observability decisions are taken on the balanced
    plant (:func:`balance`), so they do not depend on the units of states, inputs or
    outputs.

    Returns
    -------
    Balancing
        The balanced plant (for callers that want to reuse it).

    Raises
    ------
    UnsupportedPlantError
        Non-square plant, more inputs than states, direct feedthrough, rank-deficient ``B``
        or ``C``, uncontrollable or unobservable modes (an orthogonal staircase form,
        equivalent to the PBH rank test at every eigenvalue of ``A``, in ``O(n^3)``).
    """
    n, m = B.shape
    p = C.shape[0]
    if p != m:
        raise UnsupportedPlantError(
            f"plant has {m} inputs and {p} outputs; state_trajectory needs a square plant "
            "(as many inputs as outputs): select outputs or inputs first"
        )
    if m > n:
        raise UnsupportedPlantError(
            f"plant has {n} states and {m} inputs; with more inputs than states B cannot have "
            f"rank {m} (some inputs act on the same states): remove redundant inputs and "
            "outputs"
        )
    if np.any(D != 0.0):
        raise UnsupportedPlantError(
            f"plant has direct feedthrough (D != 0, largest |D| = {np.abs(D).max():.3g}); "
            "state_trajectory needs a strictly proper plant (D = 0), where y_d fixes x_d: "
            "model the actuator or sensor dynamics that make D nonzero, or subtract D u "
            "from the measured output"
        )
    balanced = balance(A, B, C)
    for name, matrix, signals in (("B", balanced.B, "inputs"), ("C", balanced.C.T, "outputs")):
        singular_values = svd(matrix, compute_uv=False)
        if singular_values[-1] <= rtol * singular_values[0]:
            raise UnsupportedPlantError(
                f"{name} is rank deficient (singular values of the balanced {name}: "
                f"{np.array2string(singular_values, precision=3)}); the method needs rank "
                f"{name} = {m}: two {signals} act on the same states (or see the same "
                f"combination of states); remove redundant {signals}"
            )
    pairs = (
        ("uncontrollable", balanced.A, balanced.B),
        ("unobservable", balanced.A.T, balanced.C.T),
    )
    for kind, state, entry in pairs:
        hidden = uncontrollable_modes(state, entry, rtol=rtol)
        if hidden.size:
            modes = ", ".join(f"{value:.6g}" for value in hidden)
            raise UnsupportedPlantError(
                f"plant has an {kind} mode at s = {modes}; remove it "
                "(control.minreal) before computing a state trajectory"
            )
    return balanced


#: The uncontrollable modes of the last few balanced pairs (read-only), keyed by their
#: exact bytes and ``rtol``: :func:`check_plant` and :mod:`mrff.multirate` test the same
#: balanced pair of a plant (its controllability), the staircase runs once.
_MODES = Memo(16)


def uncontrollable_modes(A: np.ndarray, B: np.ndarray, *, rtol: float) -> np.ndarray:
    """Eigenvalues of the part of ``A`` that ``B`` does not reach (empty if controllable).

    Call it with a balanced pair (:func:`balance`). The orthogonal staircase
    (controllability Hessenberg form): each step finds the range of the coupling into the
    not-yet-reached states (``B``, then the sub-diagonal block of ``A``) by an SVD,
    rotates those states by Householder reflectors whose first columns span that range,
    and splits off the reached ones. When the coupling vanishes, the remaining diagonal
    block is not reached: its eigenvalues are the uncontrollable modes, those where the PBH
    matrix ``[A - s I, B]`` loses rank. The first coupling is judged against
    ``rtol ||B||``, the later ones (rotated rows of ``A``) against ``rtol ||A||``. A step
    that reaches ``rho`` of ``r`` states costs ``O(rho r^2)``, ``O(n^3)`` in all.

    Returns
    -------
    ndarray of complex, sorted by real then imaginary part (read-only)
    """
    key = (content_key(A, B), float(rtol))
    modes = _MODES.get(key)
    if modes is None:
        modes = _uncontrollable_modes(A, B, rtol)
        modes.setflags(write=False)
        _MODES.put(key, modes)
    return modes


def _uncontrollable_modes(A: np.ndarray, B: np.ndarray, rtol: float) -> np.ndarray:
    """:func:`uncontrollable_modes`, computed."""
    remaining, coupling = A, B
    tol = rtol * norm2(B)
    tol_A = rtol * norm2(A)
    while remaining.shape[0]:
        U, singular_values, _ = svd(coupling, full_matrices=False)
        rank = int(np.count_nonzero(singular_values > tol))
        if rank == 0:
            return _sorted_eigenvalues(remaining)
        if rank == remaining.shape[0]:
            break
        reflectors, tau, _, _ = scipy.linalg.lapack.dgeqrf(U[:, :rank])
        work = 64 * remaining.shape[0] + 1
        rotated, _, _ = scipy.linalg.lapack.dormqr(b"L", b"T", reflectors, tau, remaining, work)
        rotated, _, _ = scipy.linalg.lapack.dormqr(b"R", b"N", reflectors, tau, rotated, work)
        remaining, coupling = rotated[rank:, rank:], rotated[rank:, :rank]
        tol = tol_A
    return np.zeros(0, dtype=complex)


def _sorted_eigenvalues(matrix: np.ndarray) -> np.ndarray:
    values = np.linalg.eigvals(matrix).astype(complex)
    return values[np.lexsort((values.imag, values.real))]


def _clean(coefficients: np.ndarray, magnitudes: np.ndarray, rtol: float) -> np.ndarray:
    """Set round-off entries to exactly zero: an entry below ``rtol`` times its own
    magnitude bound (``magnitudes``: the same sums and products taken over absolute
    values, the elementwise scale of their round-off) is the residue of a cancellation,
    not a dependence on that output derivative. Entrywise, so it does not depend on how
    differently the states (rows) are scaled."""
    cleaned = coefficients.copy()
    cleaned[np.abs(cleaned) <= rtol * magnitudes] = 0.0
    return cleaned


def _not_invertible(detail: str) -> UnsupportedPlantError:
    return UnsupportedPlantError(
        "the pencil [C U; W_l(s)] of eq. (16) is singular: the plant's transfer matrix is not "
        f"invertible ({detail}), so the output cannot fix the state"
    )


def _pad(block: np.ndarray, orders: int) -> np.ndarray:
    padded = np.zeros((orders, *block.shape[1:]))
    padded[: block.shape[0]] = block
    return padded


def _combine(first: np.ndarray, second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two coefficient arrays ``(orders, rows, m)`` padded to a common number of orders."""
    orders = max(first.shape[0], second.shape[0])
    return _pad(first, orders), _pad(second, orders)


def _left(matrix: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """``matrix @ coefficients[k]`` for every order ``k``."""
    return np.einsum("rq,kqm->krm", matrix, coefficients)


def _shift(coefficients: np.ndarray) -> np.ndarray:
    """Coefficients of ``z'`` from those of ``z = sum_k Z_k y^(k)``."""
    return np.concatenate([np.zeros((1, *coefficients.shape[1:])), coefficients])


def _dependent_part_vanishes(residual: np.ndarray, magnitudes: np.ndarray, rtol: float) -> bool:
    """``residual`` (coefficients of ``0 = residual(y)``) is zero up to round-off,
    entry by entry against its magnitude bound (see :func:`_clean`)."""
    return bool(np.all(np.abs(residual) <= 1e3 * rtol * magnitudes))


class _Staircase:
    """The structure algorithm with joint compressions, eqs. (13)-(16) applied repeatedly.

    Two sets of equations in ``x``, ``u`` and output derivatives are kept:

    - constraints ``S x = Y(y)`` with orthonormal rows ``S``;
    - input rows ``F_x x + F_u u = F(y)`` with orthonormal rows ``F_u``.

    The newest constraint rows ``H x = Z(y)`` are differentiated, ``H A x + H B u = Z'``.
    The part of ``H B`` in the row space of ``F_u`` is removed with the input rows
    already found (a joint compression: new rows together with the rows that already fix
    ``u``, so no pivot is ever divided by unchecked); the SVD of the rest gives new input
    rows (singular values ``> rtol ||B||``) and rows free of ``u``. Those are compressed
    jointly against ``S``: the part outside ``range S^T`` gives new constraints
    (singular values ``> rtol max(||A||, ||rows||)``); a part inside must be an identity
    between output derivatives that holds for every ``y`` (it is dropped), else the
    outputs are differentially dependent and the plant is not invertible. The algorithm
    ends when no new constraint appears; ``u`` must then be fixed (``F_u`` square).
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, rtol: float):
        n, m = B.shape
        self.A, self.B, self.rtol = A, B, rtol
        self.norm_A = norm2(A)
        self.norm_B = norm2(B)
        U, singular_values, Vt = svd(C, full_matrices=False)
        if singular_values[-1] <= rtol * singular_values[0]:
            raise _not_invertible("C is rank deficient")
        first = np.zeros((1, m, m))
        first[0] = U.T / singular_values[:, None]  # Vt x = S^-1 U^T y
        self.S, self.Y = Vt, first
        self.F_x, self.F_u, self.F = np.zeros((0, n)), np.zeros((0, m)), np.zeros((1, 0, m))
        pending, coefficients = Vt, first
        for _ in range(n + 1):
            if pending.shape[0] == 0:
                break
            pending, coefficients = self._step(pending, coefficients)
        else:
            raise _not_invertible("the staircase did not terminate")
        if self.F_u.shape[0] != m:
            raise _not_invertible(
                f"only {self.F_u.shape[0]} of {m} input directions are fixed by output derivatives"
            )

    def _step(self, H: np.ndarray, Z: np.ndarray):
        rows_x, rows_u, rhs = H @ self.A, H @ self.B, _shift(Z)
        # remove the input directions that the earlier input rows already fix
        K = rows_u @ self.F_u.T
        rhs, fixed = _combine(rhs, _left(K, self.F))
        magnitudes = np.abs(rhs) + _left(np.abs(K), np.abs(_pad(self.F, rhs.shape[0])))
        rows_x, rows_u, rhs = rows_x - K @ self.F_x, rows_u - K @ self.F_u, rhs - fixed
        U, singular_values, Wt = svd(rows_u)
        rank = int(np.count_nonzero(singular_values > self.rtol * self.norm_B))
        rhs = _clean(_left(U.T, rhs), _left(np.abs(U.T), magnitudes), self.rtol)
        rows_x = U.T @ rows_x
        scale = 1.0 / singular_values[:rank]
        F, new = _combine(self.F, rhs[:, :rank] * scale[None, :, None])
        self.F = np.concatenate([F, new], axis=1)
        self.F_x = np.vstack([self.F_x, rows_x[:rank] * scale[:, None]])
        self.F_u = np.vstack([self.F_u, Wt[:rank]])
        return self._new_constraints(rows_x[rank:], rhs[:, rank:])

    def _new_constraints(self, rows: np.ndarray, rhs: np.ndarray):
        n = self.A.shape[0]
        if rows.shape[0] == 0:
            return rows, rhs
        # the part of the rows inside range S^T is fixed already
        P = rows @ self.S.T
        rhs, known = _combine(rhs, _left(P, self.Y))
        magnitudes = np.abs(rhs) + _left(np.abs(P), np.abs(_pad(self.Y, rhs.shape[0])))
        outside, rhs_outside = rows - P @ self.S, rhs - known
        U, singular_values, Vt = svd(outside)
        scale = max(self.norm_A, norm2(rows))
        rank = int(np.count_nonzero(singular_values > self.rtol * scale))
        rhs_rotated = _left(U.T, rhs_outside)
        magnitudes = _left(np.abs(U.T), magnitudes)
        if not _dependent_part_vanishes(rhs_rotated[:, rank:], magnitudes[:, rank:], self.rtol):
            raise _not_invertible(
                "a combination of output derivatives is identically zero: the outputs are "
                "not independent"
            )
        if rank == 0:
            return np.zeros((0, n)), rhs[:, :0]
        new_rows = Vt[:rank]
        inverse = 1.0 / singular_values[None, :rank, None]
        new_rhs = _clean(rhs_rotated[:, :rank] * inverse, magnitudes[:, :rank] * inverse, self.rtol)
        Y, new = _combine(self.Y, new_rhs)
        self.S, self.Y = np.vstack([self.S, new_rows]), np.concatenate([Y, new], axis=1)
        return new_rows, new_rhs


def svd_core(A, B, C, *, rtol: float, refuse_zero_at_origin: bool = True) -> Core:
    """The paper's MIMO method, eqs. (7)-(19), by an orthogonal deflation of the pencil.

    Eq. (16) pairs the output equation with the state equations that the input does not
    reach (the rows of ``U^T`` orthogonal to ``range B``, eq. 13). Applied repeatedly this
    is a staircase deflation of the pencil's infinite eigenvalues (the structure algorithm,
    :class:`_Staircase`), done on the balanced plant (:func:`balance`) and with joint
    compressions, so it handles every invertible square plant, decouplable or not
    (``det(C B) = 0`` with ``det G(s) != 0``), and ``n = m`` (then ``x_d = C^-1 y_d``).
    Every rank decision is an SVD of a well-scaled matrix, so infinite eigenvalues of any
    index are found exactly (QZ would give them only to ``eps^(1/index)``).

    The constraints ``S x = sum_k Y_k y^(k)`` fix ``x`` up to ``ker S``; on ``ker S`` the
    state follows the zero dynamics, whose eigenvalues are the invariant zeros (the finite
    eigenvalues of the pencil). The core is mapped back into the user's realization exactly.

    The core is checked against the plant (:func:`_core_residual`); one that fails is
    recomputed without the entries of ``B`` and ``C`` that are round-off
    (:func:`_without_roundoff_entries`), and refused if it fails again.

    Raises
    ------
    UnsupportedPlantError
        If the transfer matrix is not invertible, or (``refuse_zero_at_origin``) the plant
        has an invariant zero at ``s = 0``, or the computed core fails its check (the rank
        decisions are ambiguous at this scale).
    """
    core = _checked_core(A, B, C, rtol)
    if core is None:
        # a round-off entry (e.g. -6.9e-20 from forming B T with an FMA) pulled the
        # balancing so far that a rank decision lost the digits it needed: retry on the
        # plant without such entries (a change far below the round-off of any product)
        cleaned_B, cleaned_C = _without_roundoff_entries(B), _without_roundoff_entries(C)
        if cleaned_B is not B or cleaned_C is not C:
            core = _checked_core(A, cleaned_B, cleaned_C, rtol, check=(B, C))
    if core is None:
        raise UnsupportedPlantError(
            "the structure algorithm's rank decisions are ambiguous at this scale: the "
            "computed state trajectory would not satisfy C x_d = y_d and x_d' = A x_d + B u_d "
            f"(relative residual above {_CORE_CHECK_RTOL:g}); rescale the plant's states, "
            "inputs and outputs to comparable sizes, or remove entries of B and C that are "
            "round-off"
        )
    if refuse_zero_at_origin and core.J.size:
        _refuse_zero_at_origin(core.J)
    return core


#: A-posteriori check of a core (:func:`_core_residual`): the largest residual of ``C x = y``
#: and of ``x' - A x in range B``, each row relative to its magnitude. A correct core meets
#: it to ~``eps cond`` (1e-13 on the paper's plants); a wrong rank decision misses it by
#: orders of magnitude (0.3 on an allocated planar stage).
_CORE_CHECK_RTOL = 1e-6


def _checked_core(A, B, C, rtol: float, check=None) -> Core | None:
    """The SVD core on the balanced plant mapped to the user's realization, or None when it
    fails the a-posteriori check :func:`_core_residual` (against the plant ``(A, *check)``,
    default ``(A, B, C)``)."""
    balanced = balance(A, B, C)
    core = _to_user(_balanced_svd_core(balanced.A, balanced.B, balanced.C, rtol), balanced)
    check_B, check_C = (B, C) if check is None else check
    if not _core_residual(A, check_B, check_C, core) <= _CORE_CHECK_RTOL:
        return None
    return core


def _core_residual(A, B, C, core: Core) -> float:
    """How far the core is from an exact inverse, for every ``y`` and ``xi`` at once.

    ``x = X_slow xi + sum_k fast[k] y^(k)`` with ``xi' = J xi + G1 y`` must give
    ``C x = y`` (``C X_slow = 0``, ``C fast[0] = I``, ``C fast[k] = 0``) and
    ``x' - A x = B u`` for some ``u``: ``x'`` has the coefficients ``X_slow J`` (of ``xi``),
    ``X_slow G1`` (of ``y``) and ``fast[k - 1]`` (of ``y^(k)``). Each residual row is
    taken relative to the largest magnitude (sums over absolute values) of its row, so
    states of very different sizes do not hide each other; ``u`` is the least-squares
    solution of the row-weighted, column-equilibrated system. Cost ``O(n^2 (k + nu m))``.
    """
    n, m = B.shape
    k = core.J.shape[0]
    nu = core.fast.shape[0]
    # coefficients of x (columns: xi, y, y', ..., y^(nu)) and of x'
    X = np.zeros((n, k + (nu + 1) * m))
    dX = np.zeros_like(X)
    X[:, :k] = core.X_slow
    dX[:, :k] = core.X_slow @ core.J
    dX[:, k : k + m] = core.X_slow @ core.G1
    for order in range(nu):
        X[:, k + order * m : k + (order + 1) * m] = core.fast[order]
        dX[:, k + (order + 1) * m : k + (order + 2) * m] += core.fast[order]
    target = np.zeros((C.shape[0], X.shape[1]))
    target[:, k : k + m] = np.eye(C.shape[0], m)
    output = C @ X - target
    output_size = np.abs(C) @ np.abs(X) + np.abs(target)
    residual = dX - A @ X
    residual_size = np.abs(dX) + np.abs(A) @ np.abs(X)
    worst = 0.0
    for value, size, in_range_B in ((output, output_size, False), (residual, residual_size, True)):
        rows = size.max(axis=1, initial=0.0)
        rows[rows == 0.0] = 1.0
        value = value / rows[:, None]
        if in_range_B:
            weighted_B = B / rows[:, None]
            columns = np.linalg.norm(weighted_B, axis=0)
            columns[columns == 0.0] = 1.0
            U = np.linalg.lstsq(weighted_B / columns[None, :], value, rcond=None)[0]
            value = value - (weighted_B / columns[None, :]) @ U
        worst = max(worst, float(np.abs(value).max(initial=0.0)))
    return worst


def _without_roundoff_entries(matrix: np.ndarray) -> np.ndarray:
    """``matrix`` with the entries at or below ``eps`` times both the largest entry of their
    row and of their column set to zero (the residue of a cancellation such as
    ``0.06 b - 0.06 b`` formed with a fused multiply-add; only used to retry a core that
    failed its check, and the retried core is checked against the original plant).
    Returns ``matrix`` itself when there is none."""
    magnitude = np.abs(matrix)
    eps = np.finfo(float).eps
    rows = magnitude.max(axis=1, initial=0.0)[:, None]
    columns = magnitude.max(axis=0, initial=0.0)[None, :]
    drop = (magnitude > 0.0) & (magnitude <= eps * rows) & (magnitude <= eps * columns)
    if not drop.any():
        return matrix
    cleaned = matrix.copy()
    cleaned[drop] = 0.0
    return cleaned


def zero_scale(J: np.ndarray) -> float:
    """The scale against which invariant zeros (eigenvalues of the zero dynamics ``J``)
    are judged: ``||J_b||_1`` of ``J_b = D^-1 J D``, ``D`` the diagonal power-of-two
    balancing of :func:`scipy.linalg.matrix_balance` (exact). A computed zero is accurate
    to about ``eps ||J_b||`` times its condition number, so this is the scale of the
    absolute error of the zeros; it is at least their largest modulus.

    Parameters
    ----------
    J : ndarray of shape (k, k)

    Returns
    -------
    float
        ``0.0`` for ``k = 0`` and for ``J = 0``, else positive.
    """
    if J.size == 0:
        return 0.0
    balanced, _ = scipy.linalg.matrix_balance(J, permute=False)
    return float(np.linalg.norm(balanced, 1))


def _refuse_zero_at_origin(J: np.ndarray) -> None:
    zeros = np.linalg.eigvals(J)
    at_origin = np.abs(zeros) <= ORIGIN_RTOL * zero_scale(J)
    if np.any(at_origin):
        raise UnsupportedPlantError(
            f"plant has an invariant zero at s = 0 (on the imaginary axis; |z| = "
            f"{np.abs(zeros[at_origin]).max():.3g}): a causal inverse exists, but it "
            "integrates y_d, so x_d would need the integral of the reference and would not "
            "settle at a steady state (the zero dynamics J is singular); mrff refuses it: "
            "track the derivative of that output instead (e.g. velocity for a plant that "
            "measures a rate), or remove the zero by choosing another output"
        )


def _balanced_svd_core(A, B, C, rtol: float) -> Core:
    n, m = B.shape
    stairs = _Staircase(A, B, C, rtol)
    S, F_x, F_u = stairs.S, stairs.F_x, stairs.F_u
    Y, V = _combine(stairs.Y, stairs.F)
    if S.shape[0] > n:
        raise _not_invertible("more output constraints than states")
    # x = N eta + S^T Y(y), with N an orthonormal basis of ker S (S has orthonormal rows)
    Qfull, _ = np.linalg.qr(S.T, mode="complete")
    N = Qfull[:, S.shape[0] :]
    W = np.einsum("nc,kcm->knm", S.T, Y)
    # u = F_u^T (F(y) - F_x x) (F_u orthogonal); the zero dynamics eta' = N^T (A x + B u)
    closed = A - B @ (F_u.T @ F_x)
    J = N.T @ closed @ N
    input_map = N.T @ B @ F_u.T
    G = np.einsum("kn,jnm->jkm", N.T @ closed, W) + np.einsum("kp,jpm->jkm", input_map, V)
    # eta = zeta + sum_k L_k y^(k) removes the derivative inputs:
    # L_{K-1} = G_K, L_{k-1} = G_k + J L_k, and zeta' = J zeta + (G_0 + J L_0) y
    count = G.shape[0]
    L = np.zeros((max(count - 1, 1), J.shape[0], m))
    for order in range(count - 1, 0, -1):
        L[order - 1] = G[order] + (J @ L[order] if order < count - 1 else 0.0)
    G1 = G[0] + J @ L[0]
    fast = W.copy()
    magnitudes = np.einsum("nc,kcm->knm", np.abs(S.T), np.abs(Y))
    fast[: L.shape[0]] += np.einsum("nk,jkm->jnm", N, L)
    magnitudes[: L.shape[0]] += np.einsum("nk,jkm->jnm", np.abs(N), np.abs(L))
    fast = _clean(fast, magnitudes, rtol)
    last = max(int(np.max(np.nonzero(np.any(fast != 0.0, axis=(1, 2)))[0], initial=0)) + 1, 1)
    fast = fast[:last]
    used = np.nonzero(np.any(fast != 0.0, axis=1))
    derivative_orders = np.zeros(m, dtype=int)
    for order, output in zip(*used, strict=True):
        derivative_orders[output] = max(derivative_orders[output], order + 1)
    return Core(J=J, G1=G1, X_slow=N, fast=fast, orders=derivative_orders)


def canonical_core(A, B, C, *, zero_count: int) -> Core:
    """The paper's SISO method, eqs. (1)-(4), mapped into the user's realization.

    The controllable canonical form (eqs. 2-3) has ``x_c = (x_1, x_1', ..., x_1^(n-1))`` and
    ``b(d/dt) x_1 = y`` (eq. 4, a filter ``1 / B(s)``). With ``r = deg b`` (the number of
    finite zeros) and ``z = (x_1, ..., x_1^(r-1))``, ``z' = J_b z + e_r y / b_r`` (the
    companion matrix of ``b``), and ``x_1^(j) = e_1^T z^(j)`` gives every canonical state
    from ``z`` and ``y, ..., y^(n-r-1)``. The canonical form is mapped into the (balanced)
    user's one by ``T = W_c,user W_c,canon^-1`` (controllability matrices), computed with a
    solve, then back into the user's units exactly.

    The controllability matrices are Krylov matrices: their condition numbers grow
    geometrically with ``n``, and so does the error of this method. It refuses (and names
    ``method="svd"``) when ``eps`` times their condition numbers exceeds
    :data:`_CANONICAL_LOSS`, i.e. where it would lose digits the SVD method keeps.

    Raises
    ------
    UnsupportedPlantError
        If the canonical form would lose digits.
    """
    balanced = balance(A, B, C)
    core = _balanced_canonical_core(balanced.A, balanced.B, balanced.C, zero_count)
    return _to_user(core, balanced)


def _controllability_matrix(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    n = A.shape[0]
    W = np.empty((n, n + 1))
    column = b.copy()
    for j in range(n + 1):
        W[:, j] = column
        column = A @ column
    return W


def _equilibrated_condition(matrix: np.ndarray) -> float:
    """2-norm condition number after scaling the columns to unit length (the solves with
    a Krylov matrix do not depend on its column scaling, only on this)."""
    lengths = np.linalg.norm(matrix, axis=0)
    if np.any(lengths == 0.0):
        return np.inf
    return float(np.linalg.cond(matrix / lengths[None, :]))


def _balanced_canonical_core(A, B, C, zero_count: int) -> Core:
    n = A.shape[0]
    krylov = _controllability_matrix(A, B[:, 0])
    W_user, column = krylov[:, :n], krylov[:, n]
    # A^n b = -sum a_i A^i b: the characteristic polynomial from the controllability matrix
    a = -np.linalg.solve(W_user, column)
    A_canon = np.zeros((n, n))
    A_canon[np.arange(n - 1), np.arange(1, n)] = 1.0
    A_canon[-1] = -a
    W_canon = _controllability_matrix(A_canon, np.eye(n)[-1])[:, :n]
    # the error of a, T and the core grows like eps cond(W_user) (measured on modal beams,
    # n = 4..14: canonical / svd residual ~ cond / 10); W_canon's condition number is not
    # informative (its columns carry the characteristic polynomial's coefficients)
    loss = np.finfo(float).eps * _equilibrated_condition(W_user)
    if not loss <= _CANONICAL_LOSS:
        raise UnsupportedPlantError(
            "method='canonical' would lose digits on this plant: its controllability "
            f"matrix has condition number {loss / np.finfo(float).eps:.2g} (balanced, "
            "columns equilibrated), so "
            f"the canonical form is accurate to only ~{loss:.0e}; use method='svd' (the "
            "default), which works with orthogonal transformations"
        )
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
