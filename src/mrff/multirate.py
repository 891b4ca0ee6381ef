"""Multirate feedforward for perfect tracking control, SISO and MIMO, eqs. (27)-(49).

The plant is discretized at the fast period ``T_u`` and lifted over a frame
``T_f = N T_u``: ``x[i+1] = A x[i] + B u[i]`` with ``x[i] = x(t_0 + i T_f)`` (eqs. 27, 43,
45, 46). With ``B`` square and invertible, ``u[i] = B^-1 (x_d[i+1] - A x_d[i])`` puts the
state exactly on the desired trajectory at every frame instant (eqs. 35, 44): that is
perfect tracking.

Hold pattern (the convention of this module)
-------------------------------------------
For the generalized controllability indices ``(sigma_1, ..., sigma_m)``, eqs. (40)-(42),
with ``sum sigma_l = n`` and ``N = max sigma_l``, input ``l`` is held on ``sigma_l`` equal
sub-intervals of the frame, each ``d_l = N / sigma_l`` fast periods long. With
``(A_l, b_l)`` the ZOH discretization of ``(A_c, b_cl)`` over ``d_l T_u``, its lifted
columns are ``[A_l^(sigma_l - 1) b_l, ..., A_l b_l, b_l]`` and the lifted input is stacked
input by input, eq. (47): ``u[i] = (u_11, ..., u_1 sigma_1, u_21, ..., u_m sigma_m)``, where
``u_lj`` is held on sub-interval ``j`` of the frame. For ``m = 1`` this is eq. (30); for the
paper's ``(2, 2)`` it is exactly eq. (53). ``sigma_l = 0`` means input ``l`` is not used (it
stays zero). A sub-interval that is not a whole number of ``T_u`` (``sigma_l`` does not
divide ``N``) raises :class:`~mrff.errors.FrameError`.

Input delay
-----------
With ``input_delay = tau > 0`` the plant receives ``u(t - tau)``. The design issues the
undelayed feedforward ``tau`` earlier (same values, hold instants shifted by ``-tau``), so
the plant still receives the undelayed input and meets ``x(t_f) = x_d(t_f)`` at every
frame instant of the reference, starting at rest; whole and fractional ``tau`` alike. Keeping
the hold instants on the frame instants instead would invert discrete zeros that leave the
unit circle from about half a sample of fraction on (:mod:`mrff.numerics.delay`); where
they are inside, ``delay_alignment="clock"`` does exactly that, for a fixed controller clock.
"""

from __future__ import annotations

import functools
import itertools
import math
import warnings
from dataclasses import dataclass, field
from numbers import Integral
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from mrff._validate import finite_array, finite_scalar, positive_scalar, read_only
from mrff.errors import (
    DimensionError,
    FrameError,
    IllConditionedWarning,
    InadmissibleIndicesError,
    MRFFTypeError,
    NonFiniteError,
    ParameterError,
    RealizationMismatchError,
    UnsupportedPlantError,
)
from mrff.numerics.delay import (
    advance,
    check_clock_alignment,
    clock_aligned_input,
    delay_alignment_value,
    without_delay,
)
from mrff.numerics.frame_polynomials import (
    exponential_minus_identity,
    polynomial_extremes,
    shift_difference,
    write_frames,
)
from mrff.numerics.recursion import blas_limit, one_blas_thread
from mrff.numerics.rows import repeat_row
from mrff.numerics.staircase import (
    CONTROLLABILITY_RTOL,
    Balancing,
    Memo,
    balance,
    content_key,
    norm2,
    svd,
    uncontrollable_modes,
)
from mrff.plant import (
    PlantLike,
    _checked_plant,
    _plant_and_matrices,
    check_period,
    same_realization,
    zoh_matrices,
)
from mrff.signal import FeedforwardSignal, input_delay_value
from mrff.state_trajectory import StateTrajectory, _finite

if TYPE_CHECKING:  # python-control loads only when a plant is built
    import control

__all__ = [
    "ILL_CONDITIONED_THRESHOLD",
    "INPUT_AMPLIFICATION_THRESHOLD",
    "MAX_FRAMES",
    "IndexChoice",
    "IndexChoices",
    "MultirateFeedforward",
    "admissible_indices",
]

#: Condition number of the lifted ``B`` above which :class:`IllConditionedWarning` is
#: given. Solving with ``B`` loses about ``log10(cond)`` of the 16 digits of a double, so
#: above 1e10 fewer than 6 digits are left: on a 100 um stroke the frame-instant error can
#: then reach ~0.1 nm, no longer the round-off level perfect tracking is about. Below it
#: (the stage's (2, 2) is ~5e5 in physical coordinates) the loss is invisible.
ILL_CONDITIONED_THRESHOLD = 1e10

#: Most frames :meth:`MultirateFeedforward.input` builds in one call (2e7 frames of a
#: 4-state plant take a few GB); longer horizons are refused with a FrameError instead of
#: exhausting memory, e.g. a plant with a very slow unstable zero needs hours of preactuation.
MAX_FRAMES = 20_000_000

#: Largest ratio between the state that the lifted inputs move through B within one frame,
#: ``max |B| |u[i]|``, and the state trajectory itself, ``max |x_d|``, above which
#: :meth:`MultirateFeedforward.input` warns. A large ratio means the sub-interval inputs
#: cancel each other (typical of index choices that leave an input unused): the frame
#: instants are still met in exact arithmetic, but in floating point the error grows like
#: ``ratio * eps`` to ``100 ratio * eps`` (measured on the stage: (0, 4) has a ratio of
#: 8e6 and frame errors of 4e-8 of the stroke). Below 1e4 the loss stays under ~1e-12.
INPUT_AMPLIFICATION_THRESHOLD = 1e4

#: Relative size (times n eps) below which a new Krylov direction, or the smallest singular
#: value of the union of the selected orthonormal Krylov bases, counts as dependent, eq.
#: (40). This catches dependence up to round-off (structural dependence); how close to
#: dependent a choice is, is judged by the lifted B's condition number, which is what
#: costs digits.
_INDEPENDENCE_FACTOR = 100.0

#: Bytes of the per-chunk work arrays of :meth:`MultirateFeedforward.input`: frames are
#: processed in chunks whose operands stay in the L2 cache (about 1 MB in all).
_CHUNK_BYTES = 1024 * 1024

#: Frames of a chunk up to which :meth:`MultirateFeedforward._frame_inputs` forms the
#: right-hand sides and gathers the held values by one call each (small temporaries);
#: longer chunks go column by column, in place.
_SHORT_CHUNK = 512


#: Fewest frames inside one polynomial sub-interval of ``x_d`` that
#: :meth:`MultirateFeedforward.input` solves as one polynomial (a few solves and root
#: findings, ~0.5 ms) instead of frame by frame (~0.2 us a frame).
_POLYNOMIAL_RUN_FRAMES = 2048

#: Largest ``max |B| |u| / max |x_d|`` over a run of frames for which
#: :meth:`MultirateFeedforward.input` solves the run as one polynomial; above it (index
#: choices whose sub-interval inputs cancel, which warn from
#: :data:`INPUT_AMPLIFICATION_THRESHOLD` on) the run is solved frame by frame.
_POLYNOMIAL_RUN_AMPLIFICATION = 1e3

#: Candidate index tuples admissible_indices evaluates for small plants (whole frame
#: lengths N, shortest first, are added while they fit; see ``_candidate_budget``).
_MAX_CANDIDATES = 2_000


@dataclass(frozen=True)
class IndexChoice:
    """One admissible choice of generalized controllability indices, eqs. (40)-(42).

    Attributes
    ----------
    indices : tuple of int
        ``(sigma_1, ..., sigma_m)``, summing to ``n``.
    condition_number : float
        2-norm condition number of the lifted ``B`` in the plant's realization.
    samples_per_frame : int
        ``N = max sigma_l``, so ``T_f = N T_u`` (eqs. 42, 49).
    """

    indices: tuple[int, ...]
    condition_number: float
    samples_per_frame: int

    @property
    def digits_lost(self) -> float:
        """``log10(condition_number)``: decimal digits a solve with this ``B`` can lose."""
        return math.log10(self.condition_number)

    def __repr__(self) -> str:
        return (
            f"IndexChoice(indices={self.indices}, condition_number={self.condition_number:.3g}, "
            f"samples_per_frame={self.samples_per_frame})"
        )


class IndexChoices(list):
    """The list :func:`admissible_indices` returns: a plain ``list`` of
    :class:`IndexChoice` (equal to one, ``isinstance(x, list)``), with a table as its
    notebook repr."""

    def _repr_html_(self) -> str:
        from html import escape

        rows = "".join(
            f"<tr><td>{rank}</td><td>{escape(str(choice.indices))}</td>"
            f"<td>{choice.samples_per_frame}</td><td>{choice.condition_number:.3g}</td>"
            f"<td>{choice.digits_lost:.1f}</td></tr>"
            for rank, choice in enumerate(self, start=1)
        )
        return (
            f"<table><caption>{len(self)} admissible index choices, best first</caption>"
            "<thead><tr><th>rank</th><th>indices (sigma)</th><th>N</th>"
            "<th>cond(lifted B)</th><th>digits lost</th></tr></thead>"
            f"<tbody>{rows}</tbody></table>"
        )


# ---- lifting ----------------------------------------------------------------------------
#: Attributes :class:`MultirateFeedforward` computes on first use (functools.cached_property);
#: they are not pickled.
_CACHED_ATTRIBUTES = frozenset({"_substitution", "_exp_minus_identity", "_magnitude"})


def _same_matrices(first, second) -> bool:
    """The same python-control object, or bitwise the same four matrices: the cheap
    sufficient test for :func:`mrff.plant.same_realization` on normalized plants."""
    if first is second:
        return True
    try:
        for name in "ABCD":
            a, b = np.asarray(getattr(first, name)), np.asarray(getattr(second, name))
            if a.shape != b.shape or a.dtype != b.dtype or a.tobytes() != b.tobytes():
                return False  # bitwise different (same_realization decides then)
        return True
    except (AttributeError, TypeError, ValueError):
        return False


def _frame_at_or_after(instant: float, t0: float, T_f: float, first: int) -> int:
    """Smallest ``i >= 0`` with ``t0 + (first + i) T_f >= instant``, on the frame grid as
    it rounds."""
    i = max(0, math.ceil((instant - t0) / T_f) - first)
    while i > 0 and t0 + float(first + i - 1) * T_f >= instant:
        i -= 1
    while t0 + float(first + i) * T_f < instant:
        i += 1
    return i


def _polynomial_runs(breaks: np.ndarray, t0: float, T_f: float, first: int, frames: int):
    """Runs ``(begin, stop, piece)`` of frames ``1 <= i < frames`` whose instants ``t_i``
    and ``t_{i+1}`` both lie in the sub-interval ``[x_piece, x_piece+1)`` of ``x_d``, at
    least :data:`_POLYNOMIAL_RUN_FRAMES` long (frame 0 is the rest start)."""
    runs = []
    for piece in range(breaks.size - 1):
        begin = max(1, _frame_at_or_after(float(breaks[piece]), t0, T_f, first))
        stop = min(frames, _frame_at_or_after(float(breaks[piece + 1]), t0, T_f, first) - 1)
        if stop - begin >= _POLYNOMIAL_RUN_FRAMES:
            runs.append((begin, stop, piece))
    return runs


def _check_indices(indices, n: int, m: int) -> tuple[int, ...]:
    try:
        values = tuple(indices)
    except TypeError as exc:
        raise MRFFTypeError(
            f"indices must be a sequence of {m} integers, got {type(indices).__name__}"
        ) from exc
    for value in values:
        if isinstance(value, bool) or not isinstance(value, Integral):
            raise MRFFTypeError(f"indices must be integers, got {indices!r}")
    values = tuple(int(value) for value in values)
    if len(values) != m:
        raise InadmissibleIndicesError(
            f"indices {values} has {len(values)} entries but the plant has {m} inputs: give "
            "one sigma_l per input"
        )
    if any(value < 0 for value in values):
        raise InadmissibleIndicesError(f"indices {values} has a negative entry; sigma_l >= 0")
    if sum(values) != n:
        raise InadmissibleIndicesError(
            f"indices {values} sum to {sum(values)} but must sum to the plant order n = {n}, "
            "eq. (41)"
        )
    return values


def _hold_lengths(indices: tuple[int, ...]) -> list[int] | None:
    """``d_l = N / sigma_l`` fast periods per sub-interval, or None if one is not whole."""
    N = max(indices)
    if any(sigma and N % sigma for sigma in indices):
        return None
    return [N // sigma if sigma else 0 for sigma in indices]


class _Lifter:
    """Lifted columns of each input, cached by (sub-interval length, count)."""

    def __init__(self, A: np.ndarray, B: np.ndarray, T_u: float):
        self.A, self.B, self.T_u = A, B, T_u
        self._zoh: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._columns: dict[tuple[int, int, int], np.ndarray] = {}

    def zoh(self, d: int) -> tuple[np.ndarray, np.ndarray]:
        if d not in self._zoh:
            Phi, Gamma = zoh_matrices(self.A, self.B, d * self.T_u)
            if not (np.all(np.isfinite(Phi)) and np.all(np.isfinite(Gamma))):
                raise NonFiniteError(
                    f"the ZOH discretization over {d} T_u = {d * self.T_u:g} s overflows (the "
                    "plant grows beyond the float range within one sub-interval); choose a "
                    "shorter T_u"
                )
            self._zoh[d] = Phi, Gamma
        return self._zoh[d]

    def columns(self, l: int, sigma: int, d: int) -> np.ndarray:
        """``[A_l^(sigma-1) b_l, ..., A_l b_l, b_l]``, shape ``(n, sigma)``."""
        key = (l, sigma, d)
        if key not in self._columns:
            Phi, Gamma = self.zoh(d)
            columns = [Gamma[:, l]]
            for _ in range(sigma - 1):
                columns.append(Phi @ columns[-1])
            self._columns[key] = np.column_stack(columns[::-1])
        return self._columns[key]

    def lifted_B(self, indices: tuple[int, ...], lengths: list[int]) -> np.ndarray:
        """The lifted ``B`` of eq. (47) for these indices.

        Raises
        ------
        NonFiniteError
            If it overflows (``T_u`` far too long for an unstable plant or a large ``B``).
        """
        blocks = [
            self.columns(l, sigma, d)
            for l, (sigma, d) in enumerate(zip(indices, lengths, strict=True))
            if sigma
        ]
        lifted = np.hstack(blocks)
        if not np.all(np.isfinite(lifted)):
            raise NonFiniteError(
                f"the lifted B for indices {indices} overflows at T_u = {self.T_u:g} s (the "
                "held inputs' effect over a frame exceeds the float range); choose a "
                "shorter T_u"
            )
        return lifted


def _krylov(A: np.ndarray, B: np.ndarray, depths=None) -> list[np.ndarray]:
    """Per input ``l``, an orthonormal basis ``V_l`` of the Krylov spaces of eq. (40):
    ``V_l[:, :k]`` spans ``{b_l, A b_l, ..., A^(k-1) b_l}`` for every ``k`` up to the
    dimension where the sequence becomes dependent (fewer than ``n`` columns then), or up
    to ``depths[l]`` columns when given (all that :func:`_independent` needs for one
    choice of indices).

    Call it with the balanced pair (:func:`mrff.numerics.staircase.balance`: a diagonal
    similarity, which changes neither independence nor the spans' dimensions, and removes
    the effect of the states' physical units). Raw powers ``A^k b_l`` are useless
    numerically (they all turn towards the fastest mode), so the basis is built by Arnoldi
    with re-orthogonalization, in a preallocated Fortran-ordered basis (its leading
    columns are contiguous): ``O(n k^2)`` per input, ``O(n^3)`` in all.
    """
    n, m = B.shape
    norm = max(norm2(A), 1e-300)
    tol = _INDEPENDENCE_FACTOR * n * np.finfo(float).eps
    result = []
    for l in range(m):
        depth = n if depths is None else min(n, int(depths[l]))
        length = np.linalg.norm(B[:, l])
        if length == 0.0 or depth == 0:
            result.append(np.zeros((n, 0)))
            continue
        basis = np.empty((n, depth), order="F")
        basis[:, 0] = B[:, l] / length
        k = 1
        while k < depth:
            w = A @ basis[:, k - 1]
            V = basis[:, :k]
            for _ in range(2):  # twice is enough (Kahan-Parlett)
                w -= V @ (V.T @ w)
            size = np.linalg.norm(w)
            if size <= tol * norm:
                break  # A^k b_l lies in the span of the earlier vectors
            basis[:, k] = w / size
            k += 1
        result.append(basis[:, :k])
    return result


def _independent(krylov: list[np.ndarray], indices: tuple[int, ...]) -> bool:
    """True when ``{A^k b_l : k < sigma_l}`` are linearly independent, eq. (40)."""
    if any(sigma > basis.shape[1] for sigma, basis in zip(indices, krylov, strict=True)):
        return False
    selected = np.hstack([krylov[l][:, :sigma] for l, sigma in enumerate(indices) if sigma])
    singular_values = svd(selected, compute_uv=False)
    tol = _INDEPENDENCE_FACTOR * selected.shape[0] * np.finfo(float).eps
    return bool(singular_values[-1] > tol * singular_values[0])


def _condition(matrix: np.ndarray) -> float:
    singular_values = svd(matrix, compute_uv=False)
    if singular_values[-1] == 0.0:
        return math.inf
    return float(singular_values[0] / singular_values[-1])


def _invertible(condition_number: float, n: int) -> bool:
    """Numerically invertible: a solve keeps at least a few digits."""
    return bool(condition_number * n * np.finfo(float).eps < 1e-2)


def _power_of_two_inverse(sizes: np.ndarray) -> np.ndarray:
    """``2^-round(log2 size)`` per entry (1 where the size is 0)."""
    safe = np.where(sizes > 0.0, sizes, 1.0)
    return np.ldexp(1.0, (-np.round(np.log2(safe))).astype(int))


def _equilibration(lifted_B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row and column scalings (powers of two) that give every row, then every column, of
    the lifted ``B`` a largest entry near 1. A rescaling of the states scales the rows of
    the lifted ``B`` and one of the inputs its columns, and these scalings undo both, so
    ``cond`` of the equilibrated matrix does not depend on units: admissibility
    (:func:`_invertible`) is decided on it, and eq. (44) is solved with it."""
    rows = _power_of_two_inverse(np.abs(lifted_B).max(axis=1))
    columns = _power_of_two_inverse(np.abs(lifted_B * rows[:, None]).max(axis=0))
    return rows, columns


def _balanced_condition(lifted_B: np.ndarray) -> float:
    rows, columns = _equilibration(lifted_B)
    return _condition(lifted_B * rows[:, None] * columns[None, :])


def _hold_rule_compositions(n: int, m: int, frame: int):
    """Every ``(sigma_1, ..., sigma_m)`` summing to ``n`` with ``max sigma_l = frame`` and
    each nonzero ``sigma_l`` a divisor of ``frame`` (the hold rule), in lexicographic order.
    """
    allowed = [0] + [d for d in range(1, frame + 1) if frame % d == 0]

    def extend(prefix: tuple[int, ...], remaining: int, slots: int):
        if slots == 0:
            if remaining == 0 and frame in prefix:
                yield prefix
            return
        for value in allowed:
            rest = remaining - value
            if 0 <= rest <= (slots - 1) * frame:
                yield from extend((*prefix, value), rest, slots - 1)

    yield from extend((), n, m)


def _composition_count(n: int, m: int, frame: int) -> int:
    """How many tuples :func:`_hold_rule_compositions` yields, counted without generating
    them (dynamic programming over the sum): tuples of ``m`` allowed values summing to
    ``n``, minus those that never reach ``frame``."""
    allowed = [0] + [d for d in range(1, frame + 1) if frame % d == 0]

    def count(values: list[int]) -> int:
        ways = [1] + [0] * n  # ways[s]: tuples so far with sum s
        for _ in range(m):
            ways = [sum(ways[s - v] for v in values if v <= s) for s in range(n + 1)]
        return ways[n]

    return count(allowed) - count(allowed[:-1])


def _frame_lengths(n: int, m: int):
    """``(N, count)`` of the frame lengths whose hold-rule set is not empty, shortest first.

    Choices breaking the hold rule cannot be built, so they are never generated: this keeps
    the enumeration small (for the stage, 5 of 5; for n = 12, m = 6, a few hundred instead of
    the 6188 compositions). The counts come before any tuple is generated, so a budget
    check never materializes a huge set (n = 40, m = 20 has millions per frame length).
    """
    for frame in range(-(-n // m), n + 1):
        count = _composition_count(n, m, frame)
        if count:
            yield frame, count


def _frame_batches(n: int, m: int):
    """The hold-rule tuples, one list per frame length, shortest first (for the design
    benchmark; :func:`admissible_indices` counts first and generates lazily)."""
    for frame, _count in _frame_lengths(n, m):
        yield list(_hold_rule_compositions(n, m, frame))


def _candidate_budget(n: int) -> int:
    """How many candidates :func:`admissible_indices` evaluates before it stops adding frame
    lengths: :data:`_MAX_CANDIDATES` for small plants, fewer for large ones, since each
    costs an SVD of the ``n x n`` lifted B (at n = 100 the full hold-rule set takes ~2 s)."""
    return max(64, int(_MAX_CANDIDATES * min(1.0, (12.0 / n) ** 3)))


@one_blas_thread()
def admissible_indices(plant: PlantLike, *, T_u: float) -> IndexChoices:
    """Every admissible choice of generalized controllability indices, best first.

    A choice ``(sigma_1, ..., sigma_m)`` is admissible when (eqs. 40-42)

    - ``sum sigma_l = n`` and every ``sigma_l >= 0``;
    - the continuous-time vectors ``{A^k b_l : k < sigma_l}`` are linearly independent;
    - the hold rule is satisfiable: every nonzero ``sigma_l`` divides ``N = max sigma_l``,
      so each sub-interval is a whole number of ``T_u``;
    - the lifted ``B`` (module notes) is numerically invertible:
      ``cond(B) * n * eps < 1e-2``.

    Parameters
    ----------
    plant : plant
        Anything :func:`mrff.plant.as_plant` accepts; its realization is used as given.
    T_u : float
        Fast (input hold) period in s, > 0.

    Returns
    -------
    IndexChoices
        A ``list`` of :class:`IndexChoice` (its subclass :class:`IndexChoices` only adds
        a table for notebooks). Choices that use every input (all ``sigma_l >= 1``)
        first, then those that leave an input unused (their sub-interval inputs cancel
        each other and their intersample motion is orders of magnitude larger); within
        each group by the 2-norm condition
        number of the lifted ``B`` in the plant's own realization (the quantity that
        decides how many digits the solve of eq. (44) keeps), then by ``N`` (shorter frames
        first), then by the indices.

    Raises
    ------
    ParameterError, NonFiniteError
        If ``T_u`` is not a positive finite number.
    UnsupportedPlantError
        If the plant is not controllable, or no candidate is admissible (typical of modal
        models with many modes spread over decades: the message suggests
        :func:`mrff.reduced_design`, which designs on a balanced truncation).

    Notes
    -----
    Only tuples that satisfy the hold rule are generated, shortest frames ``N`` first. For
    large plants not every frame length is searched: frame lengths are added while the
    candidates fit a budget (2000 up to n = 12, shrinking like ``n^-3`` beyond, at least
    64), and beyond it only while no choice using every input has been found.

    For the paper's stage (``TwoDofStage().plant()``, ``T_u = 200 us``) the condition
    numbers are about 2.7e8 (4, 0), 5.9e8 (3, 1), 5.4e5 (2, 2), 5.7e7 (1, 3) and 1.2e10
    (0, 4) in physical coordinates, and 5.3e6, 2.3e6, 1.2e3, 1.3e5 and 7.5e7 in the
    balanced realization: (2, 2) is first in both.
    """
    checked = _checked_plant(plant)
    A, B, C, _ = checked.matrices  # read-only: the analyses only read them
    T_u = positive_scalar(T_u, "T_u", unit="s")
    plant_key = (checked.design_key, float(T_u))
    return IndexChoices(_admissible_choices(A, B, C, T_u, plant_key))


def _admissible(
    A: np.ndarray, B: np.ndarray, balanced: Balancing, T_u: float, lifter: _Lifter | None = None
):
    """:func:`admissible_indices` for the plant's matrices and their balancing (the design
    has both already: no second balancing; its ``lifter`` keeps the ZOH matrices and the
    lifted columns for the chosen indices)."""
    n, m = B.shape
    _check_controllable(balanced)
    check_period(balanced.A, T_u, "T_u")
    lifter = _Lifter(A, B, T_u) if lifter is None else lifter
    krylov = _krylov(balanced.A, balanced.B)
    choices: list[IndexChoice] = []
    budget, evaluated = _candidate_budget(n), 0
    limit = 8 * budget
    for frame, count in _frame_lengths(n, m):
        uses_every_input = any(0 not in choice.indices for choice in choices)
        if evaluated and evaluated + count > budget and uses_every_input:
            break  # over budget, and a choice that uses every input exists already
        if evaluated >= limit:
            break
        batch = itertools.islice(_hold_rule_compositions(n, m, frame), limit - evaluated)
        evaluated += min(count, limit - evaluated)
        for indices in batch:
            lengths = _hold_lengths(indices)
            if not _independent(krylov, indices):
                continue
            lifted_B = lifter.lifted_B(indices, lengths)  # type: ignore[arg-type]
            if _invertible(_balanced_condition(lifted_B), n):
                choices.append(IndexChoice(indices, _condition(lifted_B), max(indices)))
    # choices that use every input first: an unused input leaves the others to move the
    # state alone, and their sub-interval inputs then cancel each other
    # (INPUT_AMPLIFICATION_THRESHOLD) with orders of magnitude more intersample motion
    choices.sort(key=lambda c: (0 in c.indices, c.condition_number, c.samples_per_frame, c.indices))
    if not choices:
        raise UnsupportedPlantError(
            "no choice of controllability indices gives an invertible lifted B at "
            f"T_u = {T_u:g} s; the plant may be (numerically) uncontrollable or T_u may hit "
            "a pathological sampling period (try a longer T_u, the balanced realization, or "
            f"explicit indices){_time_scale_hint(balanced.A, T_u)}; with many flexible modes "
            f"(n = {n}: a Krylov matrix of N = n/m columns), design on a reduced model: "
            "mrff.reduced_design(plant, reference, T_u=..., order=...)"
        )
    return IndexChoices(choices)


def _time_scale_hint(A: np.ndarray, T_u: float) -> str:
    """A note when ``T_u`` is far from the plant's time scales (``1 / ||A_s||``)."""
    product = T_u * np.linalg.norm(A, 1)
    if 0.0 < product < 1e-6:
        return (
            f"; T_u = {T_u:g} s is far below the plant's time scales (T_u ||A|| = "
            f"{product:.2g}, balanced): the lifted columns coincide, choose T_u nearer "
            f"1 / ||A|| = {1.0 / np.linalg.norm(A, 1):.3g} s"
        )
    return ""


def _check_controllable(balanced: Balancing) -> None:
    """Controllability of the balanced pair by the orthogonal staircase
    (:func:`mrff.numerics.staircase.uncontrollable_modes`), with thresholds relative to the
    balanced norms (:data:`mrff.numerics.staircase.CONTROLLABILITY_RTOL`): one test in
    ``O(n^3)``, independent of the states' units. How close to uncontrollable the plant
    is, is then judged by the lifted B's condition number."""
    hidden = uncontrollable_modes(balanced.A, balanced.B, rtol=CONTROLLABILITY_RTOL)
    if hidden.size:
        modes = ", ".join(f"{value:.6g}" for value in hidden)
        raise UnsupportedPlantError(
            f"plant is not controllable: the mode at s = {modes} cannot be moved by any input "
            "(staircase form of the balanced plant); remove it (control.minreal) or add an "
            "actuator"
        )


# ---- the design --------------------------------------------------------------------------
@dataclass(frozen=True)
class _Design:
    """The plant-level part of a :class:`MultirateFeedforward` (every array read-only):
    what :func:`_designed` computes for one plant, ``T_u`` and index choice."""

    indices: tuple[int, ...]
    samples_per_frame: int
    A: np.ndarray
    B: np.ndarray
    condition_number: float
    lu: tuple[np.ndarray, np.ndarray]
    rows: np.ndarray
    columns: np.ndarray
    slots: np.ndarray
    substitution: tuple  # _substitution_factors
    magnitude: np.ndarray  # |B| (for the amplification warning)


#: The designs of the last few plants (:class:`_Design`), keyed by the exact bytes of
#: ``A, B, C`` (``C`` decides the balancing the admissibility tests use), ``T_u`` and the
#: indices given (None: the default choice).
_DESIGNS = Memo(8)

#: The admissible index choices of the last few plants (:func:`_admissible`), keyed like
#: :data:`_DESIGNS` without the indices.
_CHOICES = Memo(8)


def _substitution_factors(lu, row_scale, column_scale, lifted_A):
    """``(order, Lf, Uf, P^T A)``: the factors eq. (44) is substituted with, frame by frame.

    ``B = D P L U E^-1`` (the equilibrated LU, ``D`` and ``E`` powers of two) is
    ``B = P Lf Uf`` with ``Lf = (P^T D P) L`` and ``Uf = U E^-1``: power-of-two scalings
    of the factors, so the substitutions round exactly as with the scaled system
    ``(D^-1 B E) (E^-1 u) = D^-1 r``.
    """
    factors, pivots = lu
    n = factors.shape[0]
    order = np.arange(n)
    for i, j in enumerate(pivots):  # LAPACK's row interchanges as one permutation
        order[i], order[j] = order[j], order[i]
    lower = np.tril(factors, -1) + np.eye(n)
    lower *= (1.0 / row_scale[order])[:, None]
    upper = np.triu(factors) * column_scale[None, :] ** -1.0
    permuted_A = lifted_A[order]  # P^T A, exact
    return read_only(order), read_only(lower), read_only(upper), read_only(permuted_A)


def _designed(
    A_c, B_c, C_c, T_u: float, indices: tuple[int, ...] | None, matrices_key=None
) -> _Design:
    """The lifted ``A``, ``B`` and the factors of eq. (44) for checked ``indices`` (None:
    the first admissible choice), from :data:`_DESIGNS` for a plant designed before (the
    same matrices bit for bit, ``T_u`` and indices).

    Raises
    ------
    InadmissibleIndicesError, FrameError, UnsupportedPlantError, ParameterError,
    NonFiniteError
        As :class:`MultirateFeedforward` (nothing is stored for a refused plant).
    """
    if matrices_key is None:
        matrices_key = content_key(A_c, B_c, C_c)
    plant_key = (matrices_key, float(T_u))
    key = (*plant_key, indices)
    design = _DESIGNS.get(key)
    if design is not None:
        return design
    with one_blas_thread():  # a design recalled above needs no BLAS at all
        design = _computed_design(A_c, B_c, C_c, T_u, indices, plant_key)
    _DESIGNS.put(key, design)
    return design


def _computed_design(A_c, B_c, C_c, T_u: float, indices, plant_key) -> _Design:
    """:func:`_designed` for a plant, ``T_u`` and indices not designed before."""
    n = A_c.shape[0]
    balanced = balance(A_c, B_c, C_c)
    lifter = _Lifter(A_c, B_c, T_u)
    choice = None
    if indices is None:
        choice = _admissible_choices(A_c, B_c, C_c, T_u, plant_key, balanced, lifter)[0]
        indices = choice.indices
    else:
        lengths = _hold_lengths(indices)
        if lengths is None:
            N = max(indices)
            raise FrameError(
                f"indices {indices}: with N = max sigma_l = {N}, a sub-interval "
                f"T_f / sigma_l is not a whole number of T_u for sigma_l in "
                f"{[s for s in indices if s and N % s]}; choose indices that divide N"
            )
        _check_controllable(balanced)
        check_period(balanced.A, T_u, "T_u")
        if not _independent(_krylov(balanced.A, balanced.B, indices), indices):
            raise InadmissibleIndicesError(
                f"indices {indices}: the vectors A^k b_l, k < sigma_l, are linearly "
                "dependent, eq. (40); see mrff.admissible_indices for the valid choices"
            )
    lengths = _hold_lengths(indices)
    N = max(indices)
    lifted_B = lifter.lifted_B(indices, lengths)  # type: ignore[arg-type]
    rows, columns = _equilibration(lifted_B)
    equilibrated = lifted_B * rows[:, None] * columns[None, :]
    if choice is not None:
        # an admissible choice: its condition number is that of this very lifted B, and
        # its equilibrated B passed the invertibility test
        condition_number = choice.condition_number
    else:
        condition_number = _condition(lifted_B)
    if choice is None and not _invertible(_condition(equilibrated), n):
        raise InadmissibleIndicesError(
            f"indices {indices}: the lifted B is numerically singular (condition number "
            f"{_condition(equilibrated):.3g} after balancing); see mrff.admissible_indices "
            f"for the valid choices{_time_scale_hint(balanced.A, T_u)}, or design on a "
            "reduced model (mrff.reduced_design)"
        )
    lifted_A = scipy.linalg.expm(A_c * (N * T_u))
    # slots[s, l]: position in the lifted input u[i] of input l during fast period s of
    # the frame (eq. 47); n points at an appended zero for unused inputs (sigma_l = 0)
    offsets = np.concatenate([[0], np.cumsum(indices)[:-1]])
    s = np.arange(N)[:, None]
    held = np.asarray(lengths)[None, :]
    slots = np.where(held > 0, offsets[None, :] + s // np.maximum(held, 1), n)
    lu = tuple(read_only(part) for part in scipy.linalg.lu_factor(equilibrated))
    lifted_A = read_only(lifted_A)
    design = _Design(
        indices=tuple(indices),
        samples_per_frame=N,
        A=lifted_A,
        B=read_only(lifted_B),
        condition_number=condition_number,
        lu=lu,  # type: ignore[arg-type]
        rows=read_only(rows),
        columns=read_only(columns),
        slots=read_only(slots),
        substitution=_substitution_factors(lu, rows, columns, lifted_A),
        magnitude=read_only(np.abs(lifted_B)),
    )
    return design


def _admissible_choices(
    A, B, C, T_u: float, plant_key, balanced: Balancing | None = None, lifter=None
) -> tuple[IndexChoice, ...]:
    """:func:`_admissible` (a tuple: immutable), from :data:`_CHOICES` for a plant seen
    before (``plant_key``: :func:`_designed`'s key without the indices)."""
    choices = _CHOICES.get(plant_key)
    if choices is None:
        balanced = balance(A, B, C) if balanced is None else balanced
        choices = tuple(_admissible(A, B, balanced, T_u, lifter))
        _CHOICES.put(plant_key, choices)
    return choices


@dataclass(frozen=True, init=False)
class MultirateFeedforward:
    """A multirate feedforward design for perfect tracking control, eqs. (27)-(49).

    Parameters
    ----------
    plant : plant
        Continuous-time plant; anything :func:`mrff.plant.as_plant` accepts. The design is
        in this realization: the state trajectory must be too.
    T_u : float
        Fast (input hold) period in s, > 0.
    indices : sequence of int, optional
        Generalized controllability indices ``(sigma_1, ..., sigma_m)``. By default the
        first of :func:`admissible_indices`: among the choices that use every input, the
        smallest condition number of the lifted ``B`` in this realization. For the paper's
        stage this is ``(2, 2)``, in physical and in balanced coordinates.
    input_delay : float
        ``tau >= 0`` in s: the plant receives ``u(t - tau)`` (computation delay, amplifier
        lag), any whole or fractional multiple of ``T_u``. :meth:`input` then issues the
        feedforward ``tau`` earlier: the same values on the hold instants
        ``t_0 + first T_f - tau + k T_u``, as a signal carrying ``input_delay = tau`` (which
        :func:`mrff.simulate` applies), so the plant meets every frame instant of the
        reference, eq. (44), and starts at rest. See the module notes.
    delay_alignment : {"advance", "clock"}
        How a fractional delay ``tau = d T_u + theta`` is met. ``"advance"`` (default): as
        above, the controller's ticks lie ``theta`` before the frame instants. ``"clock"``:
        the hold instants stay on the reference's ``T_u`` grid (a fixed controller clock,
        the reference and any feedback sampled on it): the values are the exact recursion
        ``w[i] = B_0^-1 (r[i] - B_1 w[i-1])`` of the augmented discretization, which
        inverts the fraction's discrete zeros (:func:`mrff.numerics.delay.clock_aligned_zeros`,
        checked here); the signal (a :class:`~mrff.numerics.delay.ClockAlignedSignal`)
        starts at a frame instant, meets every frame instant exactly, and runs on after
        ``duration`` until the zeros' ringing has decayed below ``eps``
        (:func:`mrff.numerics.delay.clock_aligned_input`). For a whole-sample delay both
        give the same values (``"clock"`` pads zeros in front up to a frame instant).

    Attributes
    ----------
    plant : control.StateSpace
        The plant, normalized (same realization).
    T_u, T_f : float
        Fast and frame periods in s, ``T_f = N T_u`` (eq. 49).
    samples_per_frame : int
        ``N = max sigma_l`` (eq. 42).
    indices : tuple of int
        The controllability indices used.
    A : ndarray of shape (n, n)
        Lifted state matrix ``expm(A_c T_f)``, eqs. (29), (45).
    B : ndarray of shape (n, n)
        Lifted input matrix, eqs. (30), (43), (53); see the module notes for the columns.
    condition_number : float
        2-norm condition number of ``B``.
    input_delay : float
        ``tau`` in s.
    delay_alignment : str
        ``"advance"`` or ``"clock"``.

    Raises
    ------
    ParameterError, NonFiniteError
        If ``T_u`` is not a positive finite number, or ``input_delay`` is negative or not
        finite.
    InadmissibleIndicesError
        If ``indices`` has the wrong length, a negative entry, the wrong sum, dependent
        continuous-time vectors or a singular lifted ``B``.
    FrameError
        If a sub-interval ``T_f / sigma_l`` is not a whole number of ``T_u``.
    UnsupportedPlantError
        If the plant is not controllable.
    UnstableZerosError
        With ``delay_alignment="clock"``, if a zero of the fraction has a modulus
        ``>= 1 - 1e-4`` (:data:`mrff.numerics.delay.CLOCK_ZERO_MARGIN`); on the paper's stage
        with (2, 2) at 200 us from about ``theta = 0.5 T_u`` on.
    MRFFTypeError, ParameterError
        If ``delay_alignment`` is not one of ``"advance"``, ``"clock"``.

    Warns
    -----
    IllConditionedWarning
        If ``condition_number`` exceeds :data:`ILL_CONDITIONED_THRESHOLD` (1e10), or, with
        ``delay_alignment="clock"``, a zero's modulus exceeds 0.9 (the feedforward rings
        for hundreds of frames after the move).
    """

    plant: control.StateSpace = field(repr=False)
    T_u: float
    indices: tuple[int, ...]
    samples_per_frame: int
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    condition_number: float
    _lu: tuple = field(repr=False, compare=False)
    _row_scale: np.ndarray = field(repr=False, compare=False)
    _column_scale: np.ndarray = field(repr=False, compare=False)
    _slots: np.ndarray = field(repr=False, compare=False)
    input_delay: float = 0.0
    delay_alignment: str = "advance"  # also the value of pickles made before it existed

    def __init__(
        self,
        plant: PlantLike,
        *,
        T_u: float,
        indices=None,
        input_delay: float = 0.0,
        delay_alignment: str = "advance",
    ):
        continuous, (A_c, B_c, C_c, _), checked = _plant_and_matrices(plant)
        T_u = positive_scalar(T_u, "T_u", unit="s")
        input_delay = input_delay_value(input_delay, "input_delay")
        delay_alignment = delay_alignment_value(delay_alignment)
        n, m = B_c.shape
        if indices is not None:
            indices = _check_indices(indices, n, m)
        design = _designed(A_c, B_c, C_c, T_u, indices, checked.design_key)
        indices, N = design.indices, design.samples_per_frame
        condition_number = design.condition_number
        if condition_number > ILL_CONDITIONED_THRESHOLD:
            warnings.warn(
                f"the lifted B for indices {indices} has condition number "
                f"{condition_number:.3g} > {ILL_CONDITIONED_THRESHOLD:.0e}: about "
                f"{math.log10(condition_number):.0f} of 16 digits of the feedforward are "
                "lost; use a balanced realization or another index choice",
                IllConditionedWarning,
                stacklevel=2,  # the caller of __init__
            )
        object.__setattr__(self, "plant", continuous)
        object.__setattr__(self, "T_u", T_u)
        object.__setattr__(self, "indices", indices)
        object.__setattr__(self, "samples_per_frame", N)
        # the design's arrays are read-only and shared with every design of this plant
        # (_DESIGNS): A and B as before, read-only
        object.__setattr__(self, "A", design.A)
        object.__setattr__(self, "B", design.B)
        object.__setattr__(self, "condition_number", condition_number)
        # eq. (44) is solved with the equilibrated B: (D^-1 B E) (E^-1 u) = D^-1 r
        object.__setattr__(self, "_lu", design.lu)
        object.__setattr__(self, "_row_scale", design.rows)
        object.__setattr__(self, "_column_scale", design.columns)
        object.__setattr__(self, "_slots", design.slots)
        object.__setattr__(self, "_substitution", design.substitution)  # not a field
        object.__setattr__(self, "_magnitude", design.magnitude)  # not a field
        object.__setattr__(self, "input_delay", input_delay)
        object.__setattr__(self, "delay_alignment", delay_alignment)
        if delay_alignment == "clock" and input_delay:
            with one_blas_thread():
                check_clock_alignment(self, input_delay, stacklevel=2)

    # ---- pickling: python-control's StateSpace holds a lambda, so the plant travels as
    # its matrices and names; the arrays come back read-only
    def __reduce__(self):
        plant = self.plant
        data = (
            tuple(np.asarray(matrix) for matrix in (plant.A, plant.B, plant.C, plant.D)),
            (list(plant.input_labels), list(plant.output_labels), list(plant.state_labels)),
            plant.name,
        )
        state = {
            key: value
            for key, value in self.__dict__.items()
            if key != "plant" and key not in _CACHED_ATTRIBUTES  # recomputed on demand
        }
        return (_restore_design, (data, state))

    # ---- derived quantities ------------------------------------------------------------
    @property
    def T_f(self) -> float:
        """Frame period ``N T_u`` in s, eq. (49)."""
        return self.samples_per_frame * self.T_u

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return len(self.indices)

    # ---- lifting ------------------------------------------------------------------------
    def unlift(self, lifted_inputs, *, start: float = 0.0) -> FeedforwardSignal:
        """Inverse lifting: stacked frame inputs to a signal at ``T_u`` (the ``L^-1`` of
        Fig. 2).

        Parameters
        ----------
        lifted_inputs : array_like of shape (F, n)
            ``u[i]`` of eq. (47) for ``F`` consecutive frames, time-major.
        start : float
            The first frame instant in s.

        Returns
        -------
        FeedforwardSignal
            ``F N`` held values; input ``l`` holds ``u_lj[i]`` on sub-interval ``j`` of
            frame ``i``.
        """
        lifted = finite_array(lifted_inputs, "lifted_inputs")
        n = self.n_states
        if lifted.ndim != 2 or lifted.shape[1] != n:
            raise DimensionError(
                f"lifted_inputs has shape {lifted.shape} but should be (frames, {n})"
            )
        return self._unlift(lifted, start=finite_scalar(start, "start"))

    def _unlift(self, lifted: np.ndarray, *, start: float) -> FeedforwardSignal:
        """:meth:`unlift` for inputs this design has just computed (already checked)."""
        n = self.n_states
        # one gather along the contiguous rows (np.take is ~4x faster than fancy indexing
        # with a 2-D index); the zero column is appended only when an input is unused
        if np.any(self._slots == n):
            lifted = np.hstack([lifted, np.zeros((lifted.shape[0], 1))])
        values = lifted.take(self._slots.reshape(-1), axis=1).reshape(-1, self.n_inputs)
        return FeedforwardSignal._on_grid(
            values,
            T_u=self.T_u,
            t0=start,
            samples_per_frame=self.samples_per_frame,
            input_names=tuple(self.plant.input_labels),
        )

    def lift(self, signal: FeedforwardSignal) -> np.ndarray:
        """Lifting: a signal at ``T_u`` to the stacked frame inputs ``u[i]`` of eq. (47).

        Parameters
        ----------
        signal : FeedforwardSignal
            With this design's ``T_u``, ``N`` and input count, a whole number of frames
            long, and piecewise constant on the hold pattern.

        Returns
        -------
        ndarray of shape (F, n)

        Raises
        ------
        DimensionError
            If the input count differs from the design's.
        FrameError
            If ``T_u`` or ``N`` differ from the design's, the signal is not whole frames,
            or a value changes inside a hold sub-interval.
        """
        self._check_signal(signal)
        N, n, m = self.samples_per_frame, self.n_states, self.n_inputs
        if signal.n_samples % N:
            raise FrameError(
                f"signal has {signal.n_samples} samples, not a whole number of frames of N = {N}"
            )
        frames = signal.values.reshape(-1, N, m)
        lifted = np.zeros((frames.shape[0], n + 1))
        for l in range(m):
            lifted[:, self._slots[:, l]] = frames[:, :, l]  # last write per slot wins
        rebuilt = lifted[:, self._slots].reshape(-1, N, m)
        scale = max(np.abs(frames).max(), 1e-300)
        if np.abs(rebuilt - frames).max() > 1e-12 * scale:
            raise FrameError(
                f"signal is not piecewise constant on the hold pattern of indices {self.indices}"
            )
        return lifted[:, :n]

    def _check_signal(self, signal) -> None:
        if not isinstance(signal, FeedforwardSignal):
            raise MRFFTypeError(f"signal must be a FeedforwardSignal, got {type(signal).__name__}")
        if signal.n_inputs != self.n_inputs:
            raise DimensionError(
                f"signal has {signal.n_inputs} inputs but the design has {self.n_inputs}"
            )
        if abs(signal.T_u - self.T_u) > 1e-12 * self.T_u:
            raise FrameError(f"signal has T_u = {signal.T_u:g} s but the design has {self.T_u:g} s")
        if signal.samples_per_frame != self.samples_per_frame:
            raise FrameError(
                f"signal has N = {signal.samples_per_frame} samples per frame but the design "
                f"has {self.samples_per_frame}"
            )

    # ---- the feedforward ----------------------------------------------------------------
    def frame_range(self, state_trajectory, *, duration: float) -> tuple[int, int]:
        """Integer frame indices ``(first, last)``: frame instants ``t_0 + i T_f``.

        ``first = floor((start - t_0) / T_f)`` (negative with preactuation) and
        ``last = ceil(duration / T_f)``, where ``t_0`` is the reference start and ``start``
        the state trajectory's start.
        """
        duration = positive_scalar(duration, "duration", unit="s")
        t0 = float(state_trajectory.reference.start)
        start = float(state_trajectory.start)
        T_f = self.T_f
        first = math.floor((start - t0) / T_f)  # corrected on the grid as sample_index does
        if start < t0 + first * T_f:
            first -= 1
        elif start >= t0 + (first + 1) * T_f:
            first += 1
        last = math.ceil(duration / T_f)
        if (last - 1) * T_f >= duration:  # guard the ceil against round-off upward
            last -= 1
        return min(first, 0), max(last, 1)

    def input(self, state_trajectory, *, duration: float) -> FeedforwardSignal:
        """The perfect-tracking feedforward ``u_ff``, eqs. (35) and (44), at ``T_u``.

        Parameters
        ----------
        state_trajectory : StateTrajectory
            Desired state ``x_d(t)`` in this design's realization, used through
            ``x_d(t)`` (shape ``(len(t), n)``), ``.start``, ``.plant`` and ``.reference``.
        duration : float
            Length in s after the reference start ``t_0`` to cover; rounded up to whole
            frames.

        Returns
        -------
        FeedforwardSignal
            Frames ``i = first .. last - 1`` (:meth:`frame_range`), starting at the frame
            instant ``t_0 + first T_f`` (at or before the state trajectory's start, so
            preactuation is included). The plant is taken at rest at the first frame,
            ``x[first] = 0``, so ``u_ff[first] = B^-1 x_d[first + 1]``; from then on every
            frame instant is met exactly: ``x[i + 1] = x_d[i + 1]``. With an
            ``input_delay`` ``tau``, the same values issued ``tau`` earlier (instants
            ``t_0 + first T_f - tau + k T_u``, ``signal.input_delay = tau``); with
            ``delay_alignment="clock"`` the clock-aligned feedforward instead
            (:func:`mrff.numerics.delay.clock_aligned_input`: on the reference's ``T_u``
            grid, from a frame instant, longer than ``duration`` by the zeros' ring-down).

        Raises
        ------
        ParameterError
            If ``duration`` is not positive, or the reference does not start at rest.
        RealizationMismatchError
            If the state trajectory is in another realization than the design.
        """
        if self.input_delay and self.delay_alignment == "clock":  # on the clock grid
            return clock_aligned_input(
                self, state_trajectory, duration=duration, max_frames=MAX_FRAMES
            )
        if self.input_delay:  # the undelayed feedforward, issued input_delay earlier
            undelayed = without_delay(self).input(state_trajectory, duration=duration)
            return advance(undelayed, self.input_delay)
        duration = positive_scalar(duration, "duration", unit="s")
        missing = [
            name for name in ("plant", "reference", "start") if not hasattr(state_trajectory, name)
        ]
        if missing or not callable(state_trajectory):
            raise MRFFTypeError(
                "state_trajectory must be a StateTrajectory (mrff.state_trajectory(plant, "
                f"reference)), got {type(state_trajectory).__name__}"
            )
        if not _same_matrices(state_trajectory.plant, self.plant) and not same_realization(
            state_trajectory.plant, self.plant
        ):
            raise RealizationMismatchError(
                "state_trajectory was built for another realization than this design; build "
                "both from the same plant object (x_d must be in the design's coordinates)"
            )
        reference = state_trajectory.reference
        if not reference.starts_at_rest():
            raise ParameterError(
                f"the reference starts at {np.asarray(reference.initial_value)}, not at rest: "
                "multirate feedforward starts the plant at x = 0; shift the reference so it "
                "starts at zero"
            )
        first, last = self.frame_range(state_trajectory, duration=duration)
        if last - first > MAX_FRAMES:
            raise FrameError(
                f"the feedforward would have {last - first} frames of T_f = {self.T_f:g} s "
                f"({-first * self.T_f:g} s of preactuation and duration = {duration:g} s); at "
                f"most {MAX_FRAMES:.0e}: shorten duration, lengthen T_u, or loosen the state "
                "trajectory's preactuation_tol"
            )
        t0 = float(reference.start)
        # BLAS threads only matter for big products: a short horizon skips the limit's cost
        with blas_limit((last - first) * self.n_states**2):
            values, largest, trajectory_size = self._frame_inputs(state_trajectory, t0, first, last)
        self._warn_amplification(largest, trajectory_size, stacklevel=3)
        return FeedforwardSignal._on_grid(
            values,
            T_u=self.T_u,
            t0=t0 + first * self.T_f,  # the first frame instant, as in the frame grid below
            samples_per_frame=self.samples_per_frame,
            input_names=tuple(self.plant.input_labels),
        )

    def _frame_inputs(self, state_trajectory, t0: float, first: int, last: int):
        """Eq. (44) for frames ``first .. last - 1``, unlifted: the values at ``T_u``.

        ``B u[i] = x_d[i+1] - A x_d[i]`` is solved with the LU factors of the equilibrated
        ``B`` (backward stable, the same solve as one call over all frames), frame chunk by
        frame chunk: ``x_d`` at the chunk's frame instants, the right-hand sides, the solve
        and the gather into the output (eq. 47) all stay in the cache
        (:data:`_CHUNK_BYTES`), and the only array of the result's size is the result.

        Returns
        -------
        values : ndarray of shape ((last - first) N, m)
        largest : ndarray of shape (n,)
            ``max_i |u[i]|`` per lifted input (for :meth:`_warn_amplification`).
        trajectory_size : float
            ``max |x_d|`` over the frame instants.
        """
        n, N, m = self.n_states, self.samples_per_frame, self.n_inputs
        T_f = self.T_f
        frames = last - first
        if isinstance(state_trajectory, StateTrajectory):
            # sorted instants of mrff's own trajectory: no re-validation per chunk
            def evaluate(instants):
                return state_trajectory._sorted(instants, 0)
        else:

            def evaluate(instants):
                return np.asarray(state_trajectory(instants), dtype=float)

        order, lower, upper, permuted_A = self._substitution
        trsm = scipy.linalg.blas.dtrsm  # the factors are float64
        slots = self._slots.reshape(-1)
        columns = slots.size  # N m held values per frame
        values = np.empty((frames * N, m))
        grid = values.reshape(frames, columns)  # row i: the N held values of frame i
        chunk = max(1, min(frames, _CHUNK_BYTES // (8 * (4 * n + 2 * columns))))
        steps = np.arange(chunk + 1, dtype=float)
        instants = np.empty(chunk + 1)
        # the right-hand sides of eq. (44) as the columns of an (n, chunk) array, which BLAS
        # sees as the rows of a Fortran (chunk, n) matrix: u[i]^T Uf^T Lf^T = (P^T r[i])^T
        # for every frame by two triangular solves from the right (TRSM), in place; row n
        # stays zero: the slot of the inputs that are not used (sigma_l = 0)
        lifted = np.zeros((n + 1, chunk))
        gathered = np.empty((columns, chunk)) if columns > 16 else None
        high, low = np.zeros(n), np.zeros(n)  # running max / min per lifted input
        trajectory_size = 0.0
        # frames from `steady` on have x_d[i] = x_d[i+1] = the final steady state exactly
        # (mrff's trajectory after the reference's end, when no stable zero dynamics decay
        # there): their u[i] are all one solve, written by a block copy (no zero work)
        steady = frames
        if isinstance(state_trajectory, StateTrajectory) and state_trajectory._stable is None:
            end = float(state_trajectory._breakpoints[-1])
            steady = min(frames, max(1, math.ceil((end - t0) / T_f) - first))
            while steady > 1 and t0 + float(first + steady - 1) * T_f >= end:
                steady -= 1  # guard the ceil against round-off, on the frame grid itself
            while steady < frames and t0 + float(first + steady) * T_f < end:
                steady += 1
        # runs of frames inside one polynomial sub-interval of x_d: eq. (44) solved once
        # for the whole run (mrff.numerics.frame_polynomials), the rest frame by frame
        runs = []
        if (
            steady > _POLYNOMIAL_RUN_FRAMES
            and isinstance(state_trajectory, StateTrajectory)
            and state_trajectory._fast is None
        ):
            runs = _polynomial_runs(state_trajectory._poly.x, t0, T_f, first, steady)
        accepted, fused_high, fused_low = [], np.zeros(n), np.zeros(n)
        if runs:
            accepted, fused_high, fused_low, size = self._solve_runs(
                state_trajectory._poly, runs, first, t0
            )
            trajectory_size = max(trajectory_size, size)
        spans = []
        previous = 0
        for begin, stop, coefficients, origin in accepted:
            spans += [(row, min(row + chunk, begin)) for row in range(previous, begin, chunk)]
            previous = stop
            write_frames(
                grid[begin:stop], coefficients, (first + begin, first + stop), T_f, t0, origin
            )
        spans += [(row, min(row + chunk, steady)) for row in range(previous, steady, chunk)]
        if steady < frames:
            spans.append((steady, steady + 1))  # one frame of the steady tail, copied below
        for begin, stop in spans:
            count = stop - begin
            # t_0 + k T_f, rounded as np.arange(first, last + 1) * T_f + t_0
            times = instants[: count + 1]
            np.add(steps[: count + 1], float(first + begin), out=times)
            times *= T_f
            times += t0
            desired = evaluate(times)
            if desired.shape != (count + 1, n):
                raise DimensionError(
                    f"state_trajectory returned shape {desired.shape}, expected ({count + 1}, {n})"
                )
            top, bottom = desired.max(), desired.min()
            if not (np.isfinite(top) and np.isfinite(bottom)):
                _finite(desired, "x_d")  # raises NonFiniteError with its message
            trajectory_size = max(trajectory_size, top, -bottom)
            # P^T r[i] = P^T x_d[i+1] - (P^T A) x_d[i], as columns, in place
            work = lifted[:n, :count]
            np.matmul(permuted_A, desired[:-1].T, out=work)
            following = desired[1:]
            if count <= _SHORT_CHUNK:  # one call (a small temporary) instead of n
                np.subtract(following[:, order].T, work, out=work)
            else:
                for k in range(n):
                    np.subtract(following[:, order[k]], work[k], out=work[k])
            if begin == 0:
                work[:, 0] = desired[1, order]  # rest start: x = 0 at the first frame
            view = trsm(1.0, lower, work.T, side=1, lower=1, trans_a=1, overwrite_b=1)
            view = trsm(1.0, upper, view, side=1, lower=0, trans_a=1, overwrite_b=1)
            if not np.shares_memory(view, work):  # a last, shorter chunk is not contiguous
                work[...] = view.T
            np.maximum(high, work.max(axis=1), out=high)
            np.minimum(low, work.min(axis=1), out=low)
            # unlift (eq. 47): the held values of frame i are u[i][slots]
            target = grid[begin:stop]
            if count <= _SHORT_CHUNK:
                target[...] = lifted[slots, :count].T
            elif gathered is None:
                for k in range(columns):
                    target[:, k] = lifted[slots[k], :count]
            else:
                np.take(lifted[:, :count], slots, axis=0, out=gathered[:, :count], mode="clip")
                target[...] = gathered[:, :count].T
        if steady + 1 < frames:
            repeat_row(grid[steady:])  # the steady tail: block copies of its first frame
        largest_high = np.maximum(high, fused_high)
        largest_low = np.minimum(low, fused_low)
        return values, np.maximum(largest_high, -largest_low), float(trajectory_size)

    @functools.cached_property
    def _substitution(self):
        """The factors :meth:`_frame_inputs` substitutes with (:func:`_substitution_factors`),
        made once per design (with it, in :func:`_designed`, for a design built here)."""
        return _substitution_factors(self._lu, self._row_scale, self._column_scale, self.A)

    @functools.cached_property
    def _magnitude(self) -> np.ndarray:
        """``|B|`` of the lifted ``B`` (for :meth:`_warn_amplification`), made once per
        design (with it, in :func:`_designed`, for a design built here)."""
        return read_only(np.abs(self.B))

    @functools.cached_property
    def _exp_minus_identity(self) -> np.ndarray:
        """``A - I``, accurate relative to itself (for :meth:`_polynomial_run`)."""
        return read_only(exponential_minus_identity(np.asarray(self.plant.A, float), self.T_f))

    def _solve_runs(self, polynomial, runs, first: int, t0: float):
        """Eq. (44) for the frames of each run inside one sub-interval of ``x_d`` (a PPoly):
        the lifted input is a polynomial of the frame instant, its coefficients
        ``degree + 1`` solves with the equilibrated ``B`` per run, all in one call
        (:mod:`mrff.numerics.frame_polynomials`).

        Returns
        -------
        accepted : list of (begin, stop, coefficients, origin)
            The runs to write, with the coefficients of their unlifted held values
            (``(degree + 1, N m)``, eq. 47) in ``tau = t - origin``. A run is left out
            (solved frame by frame) if its inputs move the state through ``B`` more than
            :data:`_POLYNOMIAL_RUN_AMPLIFICATION` times ``max |x_d|``: their solve
            residuals, ``~eps |B| |u|``, are smooth along a run and would add up
            coherently, where frame by frame they add up like a random walk.
        high, low : ndarray of shape (n,)
            Largest and smallest lifted input per entry over the accepted runs.
        size : float
            ``max |x_d|`` over them (extremes of the continuous polynomials over the runs'
            instants, which bound those at the frame instants).
        """
        n, T_f = self.n_states, self.T_f
        pieces = [piece for _, _, piece in runs]
        local = polynomial.c[::-1][:, pieces, :]  # lowest power first, (degree + 1, runs, n)
        order = local.shape[0]
        right = shift_difference(local.reshape(order, -1), T_f).reshape(local.shape)
        right -= local @ self._exp_minus_identity.T
        # (D^-1 B E) (E^-1 g) = D^-1 r, as for every frame; all runs' coefficients at once
        stacked = (right * self._row_scale).reshape(-1, n).T
        solved = scipy.linalg.lu_solve(self._lu, stacked, check_finite=False)
        lifted = (solved * self._column_scale[:, None]).T.reshape(order, len(runs), n)
        if not np.isfinite(lifted).all():
            raise NonFiniteError(
                "the feedforward is not finite (it overflows a float): the reference's "
                "derivatives or the plant's scale exceed the float range; rescale the "
                "plant's units or use a longer, gentler reference"
            )
        origins = polynomial.x[pieces].astype(float)
        starts = np.array([first + begin for begin, _, _ in runs], dtype=float)
        stops = np.array([first + stop for _, stop, _ in runs], dtype=float)
        low = (t0 + starts * T_f) - origins
        high = (t0 + stops * T_f) - origins  # the last frame's following instant
        # the inputs' extremes over the states' interval (one frame longer): still a bound
        both = np.concatenate([lifted, local], axis=2).reshape(order, -1)
        top, bottom = polynomial_extremes(both, np.repeat(low, 2 * n), np.repeat(high, 2 * n))
        top, bottom = top.reshape(len(runs), 2 * n), bottom.reshape(len(runs), 2 * n)
        sizes = np.maximum(top[:, n:].max(axis=1), -bottom[:, n:].min(axis=1))
        moved = (np.maximum(top[:, :n], -bottom[:, :n]) @ np.abs(self.B).T).max(axis=1)
        keep = (sizes > 0.0) & (moved <= _POLYNOMIAL_RUN_AMPLIFICATION * sizes)
        extended = np.zeros((order, len(runs), n + 1))  # entry n: unused inputs (sigma_l = 0)
        extended[:, :, :n] = lifted
        slots = self._slots.reshape(-1)
        accepted = [
            (begin, stop, np.ascontiguousarray(extended[:, k, slots]), float(origins[k]))
            for k, (begin, stop, _) in enumerate(runs)
            if keep[k]
        ]
        if not keep.any():
            return accepted, np.zeros(n), np.zeros(n), 0.0
        high_inputs = np.maximum(top[keep, :n].max(axis=0), 0.0)
        low_inputs = np.minimum(bottom[keep, :n].min(axis=0), 0.0)
        return accepted, high_inputs, low_inputs, float(sizes[keep].max())

    def _warn_if_inputs_cancel(self, lifted: np.ndarray, desired: np.ndarray) -> None:
        """Warn when the inputs move the state far more than the trajectory itself does
        (see :data:`INPUT_AMPLIFICATION_THRESHOLD`)."""
        # max |.| as max(max, -min): no temporary array of the size of the trajectory
        trajectory_size = max(desired.max(initial=0.0), -desired.min(initial=0.0))
        largest = np.maximum(lifted.max(axis=0, initial=0.0), -lifted.min(axis=0, initial=0.0))
        self._warn_amplification(largest, float(trajectory_size), stacklevel=4)

    def _warn_amplification(
        self, largest: np.ndarray, trajectory_size: float, *, stacklevel: int
    ) -> None:
        """The warning of :meth:`_warn_if_inputs_cancel` from the reduced sizes:
        ``largest = max_i |u[i]|`` per lifted input and ``trajectory_size = max |x_d|``."""
        if trajectory_size == 0.0:
            return
        moved = self._magnitude @ largest
        amplification = float(moved.max() / trajectory_size)
        if amplification > INPUT_AMPLIFICATION_THRESHOLD:
            expected = amplification * np.finfo(float).eps
            warnings.warn(
                f"the feedforward of indices {self.indices} moves the state through B "
                f"{amplification:.2g} times more than the state trajectory itself (its "
                f"sub-interval inputs cancel each other): expect frame-instant errors of "
                f"{expected:.0e} to {100 * expected:.0e} of the trajectory instead of round-off; "
                "choose another index choice (mrff.admissible_indices)",
                IllConditionedWarning,
                stacklevel=stacklevel,
            )


def _restore_design(data, state) -> MultirateFeedforward:
    """Unpickle a :class:`MultirateFeedforward` (see its ``__reduce__``)."""
    matrices, (inputs, outputs, states), name = data
    design = object.__new__(MultirateFeedforward)
    import control

    plant = control.ss(*matrices, inputs=inputs, outputs=outputs, states=states, name=name)
    object.__setattr__(design, "plant", plant)
    for key, value in state.items():
        if isinstance(value, np.ndarray):
            value = read_only(value)
        elif key == "_lu":
            value = tuple(read_only(part) for part in value)
        object.__setattr__(design, key, value)
    return design
