"""Design scaling: ``state_trajectory`` + ``MultirateFeedforward`` construction for random
stable plants, n = 4..200 states, m = 1..8 inputs (= outputs).

The design is timed with explicit indices (the most even admissible hold pattern: every
sigma_l divides N = max sigma_l) and, up to n = DEFAULT_SEARCH_MAX_N, also with the default
index search of ``admissible_indices`` (which generates only the tuples that satisfy the
hold rule, shortest frames first, and evaluates at most 2,000 of them). Each time is the
best of its repeats; "design total" is the sum of the two best-of columns beside it.
"""

from __future__ import annotations

import math
import warnings

import control
import numpy as np

import mrff
from benchmarks._common import Config, Section, Target, best_of, best_of_cold, seconds
from mrff.errors import MRFFError

TARGET_N, TARGET_M, TARGET_SECONDS = 100, 6, 1.0
T_U = 200e-6
DEFAULT_SEARCH_MAX_N = 100  # above this order the default search is not timed


def random_plant(n: int, m: int, rng: np.random.Generator) -> control.StateSpace:
    """A random stable, square, strictly proper plant with n states: lightly damped modes
    (damping ratio 0.005..0.2) with natural frequencies spread uniformly over
    [0.02, 0.9] pi / T_u, one real pole in [-1000, -100] rad/s when n is odd, in a random
    orthogonal basis, Gaussian B and C. Spreading the modes over the Nyquist band keeps the
    lifted B (a Krylov matrix of e^{A T}) invertible up to n = 200; bunched poles make any
    lifted B numerically singular, whatever the software."""
    blocks = []
    if n % 2:
        blocks.append(np.array([[-rng.uniform(100.0, 1000.0)]]))
    for _ in range(n // 2):
        omega = rng.uniform(0.02, 0.9) * np.pi / T_U
        zeta = 10 ** rng.uniform(np.log10(0.005), np.log10(0.2))
        real, imag = -zeta * omega, omega * np.sqrt(1.0 - zeta**2)
        blocks.append(np.array([[real, imag], [-imag, real]]))
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    A = Q @ scipy_block_diag(blocks) @ Q.T
    return control.ss(A, rng.standard_normal((n, m)), rng.standard_normal((m, n)), 0)


def scipy_block_diag(blocks):
    import scipy.linalg

    return scipy.linalg.block_diag(*blocks)


def even_indices(n: int, m: int) -> tuple[int, ...]:
    """The most even ``(sigma_1..sigma_m)``, all >= 1, summing to n, each dividing N = max."""
    for N in range(math.ceil(n / m), n + 1):
        divisors = [d for d in range(N, 0, -1) if N % d == 0]
        # greedy from the largest divisor, then fix up: try k copies of N first
        for copies in range(1, m + 1):
            rest, slots = n - copies * N, m - copies
            if rest < slots or (slots == 0 and rest != 0):
                continue
            chosen = _fill(rest, slots, divisors[1:] if copies else divisors)
            if chosen is not None:
                return tuple([N] * copies + chosen)
    raise ValueError(f"no index choice for n = {n}, m = {m}")


def _fill(total: int, slots: int, divisors: list[int]) -> list[int] | None:
    if slots == 0:
        return [] if total == 0 else None
    for d in divisors:
        if d * slots >= total >= slots and total - d >= slots - 1:
            rest = _fill(total - d, slots - 1, [x for x in divisors if x <= d])
            if rest is not None:
                return [d, *rest]
    return None


def run(config: Config) -> Section:
    section = Section("Design scaling")
    orders = config.pick([4, 10, 20, 50, 100, 200], [4, 6])
    inputs = config.pick([1, 2, 4, 6, 8], [1, 2])
    rng = np.random.default_rng(2024)
    rows, target_time = [], None
    target_indices, target_default = None, (None, None)
    for n in orders:
        for m in inputs:
            if m >= n:
                continue
            plant = random_plant(n, m, rng)
            reference = mrff.point_to_point([1e-4] * m, 0.02)
            indices = even_indices(n, m)
            repeats = 1 if n >= 100 and (n, m) != (TARGET_N, TARGET_M) else config.repeats
            repeats = min(repeats, 3) if n >= 50 else repeats
            try:
                st_time, trajectory = best_of_cold(lambda r, p=plant: _st(p, r), repeats, reference)
                ff_time, design = best_of_cold(lambda p=plant, i=indices: _ff(p, i), repeats)
                total = st_time + ff_time  # the same best-of runs as the two columns
                cond = f"{design.condition_number:.1e}"
            except MRFFError as exc:
                rows.append(
                    [str(n), str(m), str(indices), f"failed: {type(exc).__name__}: {str(exc)[:80]}"]
                )
                continue
            default_time, chosen = None, None
            if n <= DEFAULT_SEARCH_MAX_N:
                try:
                    # the default design: MultirateFeedforward picks the indices itself
                    search_time, chosen = best_of_cold(
                        lambda p=plant: _ff(p, None), 1 if n >= 50 else min(3, repeats)
                    )
                    default_time = st_time + search_time
                    default = f"{seconds(default_time)} -> {chosen.indices}"
                except MRFFError as exc:
                    default = f"failed: {type(exc).__name__}"
            else:
                default = "not timed"
            if (n, m) == (TARGET_N, TARGET_M):
                target_time, target_indices = total, indices
                target_default = (default_time, chosen.indices if default_time else None)
            rows.append(
                [
                    str(n),
                    str(m),
                    str(indices),
                    seconds(st_time),
                    seconds(ff_time),
                    seconds(total),
                    cond,
                    f"{trajectory.preactuation:.3g} s",
                    default,
                ]
            )
    section.text(
        f"Random stable plants (seeded), T_u = {T_U * 1e6:g} us, a 7th-order point-to-point "
        "reference on every output. Explicit even indices. Each time is the best of its "
        "repeats (fewer for n >= 50); design total = state_trajectory + MultirateFeedforward "
        "of those same best-of runs. The last column is the whole design with the default "
        f"admissible-index search instead (n <= {DEFAULT_SEARCH_MAX_N}): state_trajectory + "
        "`MultirateFeedforward(plant, T_u=T_u)` without indices (one run for n >= 50), and "
        "the choice it makes."
    )
    section.table(
        [
            "n",
            "m",
            "indices",
            "state_trajectory",
            "MultirateFeedforward",
            "design total",
            "cond(lifted B)",
            "preactuation",
            "with default index search",
        ],
        rows,
    )
    if target_time is not None:  # never in a quick run (n <= 6)
        section.targets.append(
            Target(
                f"design n = {TARGET_N}, m = {TARGET_M}",
                seconds(target_time),
                f"<= {seconds(TARGET_SECONDS)}",
                target_time <= TARGET_SECONDS,
                f"explicit indices {target_indices}",
            )
        )
        default_time, default_indices = target_default
        if default_time is not None:
            section.targets.append(
                Target(
                    f"design n = {TARGET_N}, m = {TARGET_M}",
                    seconds(default_time),
                    f"<= {seconds(TARGET_SECONDS)}",
                    default_time <= TARGET_SECONDS,
                    f"default index search, picks {default_indices}; see Design scaling",
                )
            )
        section.text(_default_search_note(TARGET_N, TARGET_M, default_time, default_indices))
    return section


def _default_search_note(n: int, m: int, default_time, default_indices) -> str:
    """How the default index search spends its time (see ``admissible_indices``)."""
    from mrff.multirate import _candidate_budget, _frame_batches

    budget = _candidate_budget(n)
    batches = list(_frame_batches(n, m))
    frames = [max(batch[0]) for batch in batches]
    sizes = [len(batch) for batch in batches]
    matrix = np.random.default_rng(0).standard_normal((n, n))
    svd_time, _ = best_of(lambda: np.linalg.svd(matrix, compute_uv=False), 20)
    measured = (
        f"takes {seconds(default_time)} and picks {default_indices}"
        if default_time is not None
        else "failed"
    )
    return (
        f"**Default index search, n = {n}, m = {m}.** The same design without `indices` "
        f"{measured}. `admissible_indices` generates only the tuples that satisfy the hold "
        f"rule, one batch per frame length N (here {sum(sizes):,} candidates with N from "
        f"{frames[0]} to {frames[-1]}; the shortest, N = {frames[0]}, has {sizes[0]}), and "
        f"evaluates batches, shortest first, while they fit its budget of {budget} candidates "
        f"for this n (2000 up to n = 12, shrinking like n^-3), then only while no choice using "
        f"every input has been found. Each candidate costs the rank test of eq. (40) and an "
        f"SVD of its {n} x {n} lifted B ({seconds(svd_time)} for one SVD). Giving `indices` "
        "skips the search."
    )


def _quiet(function):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mrff.MRFFWarning)
        return function()


def _st(plant, reference):
    return _quiet(lambda: mrff.state_trajectory(plant, reference))


def _ff(plant, indices):
    return _quiet(lambda: mrff.MultirateFeedforward(plant, T_u=T_U, indices=indices))
