"""Hot paths against the machine's limits (issue 12), measured in the same run.

- **write limit**: ``np.empty(shape).fill(0.0)`` of every array the call returns (for
  ``ff.input`` the signal's values and times; for ``simulate`` times, states and outputs;
  for ``x_d`` its values): the time to write the result once. Each hot path is reported
  as a multiple of it, the two timed in alternating rounds (best of each), every result
  dropped before the next call.
- **memory**: tracemalloc's peak during the call (numpy reports its buffers to it) over
  the bytes of the returned arrays.
- **per frame / per sample** at 10^5, 10^6 and 10^7 (the last once; ``--quick`` shrinks
  all sizes).
- **threads**: the same user script in fresh processes, once with the BLAS library's
  default thread count and once with ``OPENBLAS_NUM_THREADS=1``: mrff limits BLAS to one
  thread itself (``mrff.numerics.recursion.one_blas_thread``), so the two should agree.
- **frame exactness**: for every admissible index choice of the stage, physical and
  balanced, the chunked ``ff.input`` against an independent backward-stable solve of eq.
  (44) over all frames at once (``scipy.linalg.solve`` with the lifted ``B``), both
  simulated exactly: the frame-instant errors must be the same size.
- the n = 200, m = 8 design and the paper's 20 ms chain.

Every time is the best of several runs (the machine is shared).
"""

from __future__ import annotations

import gc
import os
import pickle
import time
import tracemalloc
import warnings

import numpy as np
import scipy.linalg

import mrff
from benchmarks._common import (
    Config,
    Section,
    Target,
    best_of_cold,
    count,
    last_json_line,
    seconds,
    stage_case,
)
from benchmarks.design import random_plant
from mrff.plant import balanced_realization

INPUT_RATIO = 6.0  # ff.input at 10^6 frames <= 6x its write limit
SIMULATE_RATIO = 4.0  # simulate at 2x10^6 samples <= 4x
MEMORY_RATIO = 1.5  # peak <= 1.5x the returned arrays
SCALING_RATIO = 1.2  # per-frame time at 10^7 <= 1.2x that at 10^6
THREADS_RATIO = 1.3  # default BLAS threads <= 1.3x one thread
DESIGN_SECONDS = 0.5  # MultirateFeedforward, n = 200, m = 8, indices (25,...,25)
CHAIN_SECONDS = 1e-3  # the 20 ms move: state_trajectory .. tracking_errors


def _fill(shapes) -> None:
    """Write fresh arrays of these shapes once, each freed at once (the write limit)."""
    for shape in shapes:
        np.empty(shape).fill(0.0)


def _against_write_limit(function, arrays_of, config: Config, budget: float = 3.0):
    """Best time of ``function()`` and best time of its write limit (filling fresh arrays
    of the shapes it returns), in alternating rounds, and the number of rounds.

    Alternating, so that a slow spell of the shared machine weighs on both alike; every
    result is dropped before the next call, as the write limit's arrays are, so that both
    find the same memory in the allocator (instead of the call paying fresh pages for its
    results while earlier ones are still held)."""
    begin = time.perf_counter()
    result = function()
    first = time.perf_counter() - begin
    shapes = [array.shape for array in arrays_of(result)]
    del result
    begin = time.perf_counter()
    _fill(shapes)
    limit = time.perf_counter() - begin
    rounds = int(max(2, min(3 * config.repeats, budget // max(first + limit, 1e-9))))
    best = first
    for _ in range(rounds):
        begin = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - begin)
        begin = time.perf_counter()
        _fill(shapes)
        limit = min(limit, time.perf_counter() - begin)
    return best, limit, rounds + 1


def _peak_ratio(function, arrays_of) -> float:
    """tracemalloc peak during ``function()`` over the bytes of the arrays it returns."""
    gc.collect()
    tracemalloc.start()
    try:
        result = function()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    returned = sum(array.nbytes for array in arrays_of(result))
    return peak / returned


def _signal_arrays(signal):
    return (signal.values, signal.times)


def _result_arrays(result):
    return (result.times, result.states, result.outputs)


def _size_row(
    size: int, elapsed: float, limit: float, peak: float, runs: int, *, per_limit: bool = False
) -> list[str]:
    """A table row for one size: the time, the write limit, their ratio, the time per item
    (and the limit's, with ``per_limit``), the memory peak (blank when not measured) and
    the runs."""
    row = [count(size), seconds(elapsed), seconds(limit), f"{elapsed / limit:.1f}x"]
    row.append(f"{elapsed / size * 1e9:.0f} ns")
    if per_limit:
        row.append(f"{limit / size * 1e9:.1f} ns")
    row += ["" if np.isnan(peak) else f"{peak:.2f}x", str(runs)]
    return row


def _input_rows(section: Section, config: Config):
    """ff.input for the 20 ms move then the steady state, and for one move lasting all the
    frames, at 10^5, 10^6 and 10^7 frames; returns per-frame times, ratios to the write
    limit and memory peaks keyed by ``(case, frames)``."""
    plant, reference, T_u = stage_case()
    design = mrff.MultirateFeedforward(plant, T_u=T_u)
    trajectory = mrff.state_trajectory(plant, reference)
    sizes = config.pick([10**5, 10**6, 10**7], [10**3, 10**4])
    rows, per_frame, ratios, peaks = [], {}, {}, {}
    for case in ("move", "long move"):
        for frames in sizes:
            if case == "long move":  # every frame solved: the move lasts the horizon
                move = mrff.point_to_point(
                    [1e-4, 1e-4], frames * design.T_f, names=["x_m", "theta_y"]
                )
                xd = mrff.state_trajectory(plant, move)
            else:
                xd = trajectory
            call = lambda f=frames, x=xd: design.input(x, duration=f * design.T_f)  # noqa: E731
            elapsed, limit, runs = _against_write_limit(call, _signal_arrays, config)
            peak = _peak_ratio(call, _signal_arrays) if frames <= 10**6 else float("nan")
            key = (case, frames)
            per_frame[key] = elapsed / frames
            ratios[key], peaks[key] = elapsed / limit, peak
            name = "20 ms move, steady tail" if case == "move" else "one move over all frames"
            rows.append([name, *_size_row(frames, elapsed, limit, peak, runs, per_limit=True)])
    section.text(
        "Two cases: the paper's 20 ms move, then the steady state (the frames after the move "
        "are one solve and a block copy); and one move as long as the horizon, where every "
        "frame is solved (inside each polynomial sub-interval of x_d, as one polynomial of "
        "the frame instant; frame by frame across the breaks)."
    )
    section.text(
        f"`design.input(x_d, duration=frames * T_f)`, the stage's {design.indices} design "
        f"(N = {design.samples_per_frame}); write limit = filling the returned values and "
        "times (fresh arrays, as the call returns), timed alternately with the call (best of "
        "each); memory = tracemalloc peak / returned arrays:"
    )
    section.table(
        [
            "case",
            "frames",
            "ff.input",
            "write limit",
            "ratio",
            "per frame",
            "limit per frame",
            "memory",
            "runs",
        ],
        rows,
    )
    return per_frame, ratios, peaks


def _simulate_rows(section: Section, config: Config):
    plant, _, T_u = stage_case()
    sizes = config.pick([10**5, 2 * 10**6, 10**7], [10**3, 2 * 10**4])
    rows, per_sample, ratios, peaks = [], {}, {}, {}

    for K in sizes:
        values = np.random.default_rng(7).standard_normal((K, 2))
        signal = mrff.FeedforwardSignal.from_array(values, T_u=T_u, samples_per_frame=2)
        del values
        call = lambda s=signal: mrff.simulate(plant, s)  # noqa: E731
        elapsed, limit, runs = _against_write_limit(call, _result_arrays, config)
        peak = _peak_ratio(call, _result_arrays) if K <= 2 * 10**6 else float("nan")
        per_sample[K] = elapsed / K
        ratios[K], peaks[K] = elapsed / limit, peak
        rows.append(_size_row(K, elapsed, limit, peak, runs))
        del signal
    section.text(
        "`mrff.simulate(stage, signal)`, seeded random input, alternating with its write limit "
        "(best of each, every result dropped before the next call); write limit = filling "
        "the returned times, states and outputs:"
    )
    section.table(
        ["samples", "simulate", "write limit", "ratio", "per sample", "memory", "runs"], rows
    )
    return per_sample, ratios, peaks


def _trajectory_row(section: Section, config: Config) -> None:
    plant, reference, _ = stage_case()
    trajectory = mrff.state_trajectory(plant, reference)
    K = config.pick(10**6, 10**4)
    instants = np.linspace(reference.start, reference.end, K, endpoint=False)
    elapsed, limit, _ = _against_write_limit(
        lambda: trajectory(instants), lambda values: (values,), config
    )
    peak = _peak_ratio(lambda: trajectory(instants), lambda v: (v,))
    section.text(
        f"`x_d(t)` at {count(K)} instants inside the move: {seconds(elapsed)}, write limit "
        f"{seconds(limit)} ({elapsed / limit:.1f}x), memory {peak:.2f}x the result."
    )


def _exactness(section: Section, config: Config, long_move: bool = False) -> list[str]:
    """Frame errors of the chunked ff.input and of one backward-stable solve over all
    frames, every admissible index choice, physical and balanced; returns the failures.

    ``long_move``: the move lasts all the frames (every polynomial sub-interval of x_d is
    thousands of frames long, solved as one polynomial by ff.input); the bound then grows
    with sqrt(frames), the random walk of the per-frame residuals."""
    plant, reference, T_u = stage_case()
    frames = 12_345  # more than two chunks, not a multiple of the chunk
    if long_move:
        frames = config.pick(100_000, 12_000)
    rows, failures = [], []
    for name, realization in (("physical", plant), ("balanced", balanced_realization(plant).plant)):
        if long_move:
            reference = mrff.point_to_point(
                [1e-4, 1e-4], frames * 2 * T_u, names=list(realization.output_labels)
            )
        stroke = float(np.abs(reference.final_value - reference.initial_value).max())
        trajectory = mrff.state_trajectory(realization, reference)
        for choice in mrff.admissible_indices(realization, T_u=T_u):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # unused inputs warn: measured anyway
                design = mrff.MultirateFeedforward(realization, T_u=T_u, indices=choice.indices)
                signal = design.input(trajectory, duration=frames * design.T_f)
            first = round((signal.times[0] - reference.start) / design.T_f)
            instants = reference.start + np.arange(first, first + frames + 1) * design.T_f
            desired = trajectory(instants)
            right = desired[1:] - desired[:-1] @ design.A.T
            right[0] = desired[1]
            lifted = scipy.linalg.solve(design.B, right.T).T  # independent: one LU solve
            solved = design.unlift(lifted, start=float(signal.times[0]))
            errors = []
            for candidate in (signal, solved):
                result = mrff.simulate(realization, candidate)
                scale = np.abs(desired).max(axis=0)
                deviation = np.abs(result.frame_states - desired).max(axis=0) / scale
                errors.append(float(deviation.max()))
            mine, reference_error = errors
            # a backward-stable solve leaves a residual |B u - r| <= ~n eps |B| |u|: relative
            # to x_d that is n eps times the input amplification (the state the inputs move
            # through B over the trajectory, INPUT_AMPLIFICATION_THRESHOLD); allow 16x that
            # (plus the exact simulation's own round-off), or 4x the one-solve reference
            moved = (np.abs(design.B) @ np.abs(lifted).max(axis=0)).max() / np.abs(desired).max()
            bound = 16 * design.n_states * np.finfo(float).eps * (1.0 + moved)
            if long_move:
                bound *= np.sqrt(frames)
            ok = mine <= max(4.0 * reference_error, bound)
            if not ok:
                failures.append(f"{name} {choice.indices}")
            rows.append(
                [
                    name,
                    str(choice.indices),
                    f"{choice.condition_number:.1e}",
                    f"{mine:.1e}",
                    f"{reference_error:.1e}",
                    f"{bound:.1e}",
                    "ok" if ok else "LARGER",
                ]
            )
    if long_move:
        section.text(
            f"The same over one move of {frames:,} frames (T_f = 2 T_u): every polynomial "
            "sub-interval of x_d is solved by `ff.input` as one polynomial of the frame "
            "instant, except for index choices whose inputs cancel (amplification > 1e3), "
            "solved frame by frame; bound = 16 n eps (1 + amplification) sqrt(frames):"
        )
        section.table(
            ["realization", "indices", "cond(B)", "ff.input", "one solve", "bound", "ok"], rows
        )
        return failures
    section.text(
        f"Frame exactness, {frames:,} frames (several chunks, not a multiple of one): max "
        "over states of max |x(t_i) - x_d(t_i)| / max |x_d|, simulated exactly, for the "
        "chunked `ff.input` and for `scipy.linalg.solve(B, r)` over all frames at once (stroke "
        f"{stroke:g}); bound = 16 n eps (1 + amplification), the residual of a "
        "backward-stable solve relative to x_d (amplification: max |B| |u| / max |x_d|):"
    )
    section.table(
        ["realization", "indices", "cond(B)", "ff.input", "one solve", "bound", "ok"], rows
    )
    return failures


def _in_fresh_process(code: str, environment: dict, *, timeout: float):
    """The JSON result of ``code`` run from the repository root in a fresh process with
    ``environment`` (the repository put first on ``PYTHONPATH``), or None if it fails."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    environment = dict(environment)
    environment["PYTHONPATH"] = os.pathsep.join(
        [root, *filter(None, [environment.get("PYTHONPATH")])]
    )
    return last_json_line(code, environment, timeout=timeout, cwd=root)


#: The start of the scripts run in fresh processes: the stage case and a best-of timer.
_PRELUDE = """
import json, time, numpy as np, mrff
from benchmarks._common import stage_case
def best(f, r):
    b = float('inf')
    for _ in range(r):
        t = time.perf_counter(); f(); b = min(b, time.perf_counter() - t)
    return b
plant, reference, T_u = stage_case()
"""

_SCRIPT = (
    _PRELUDE
    + """
from benchmarks.design import random_plant
from mrff.numerics.staircase import clear_memos
def chain():
    xd = mrff.state_trajectory(plant, reference)
    ff = mrff.MultirateFeedforward(plant, T_u=T_u)
    result = mrff.simulate(plant, ff.input(xd, duration=0.02))
    return mrff.tracking_errors(result, reference)
def design():  # the plant analysed anew each call (no memo)
    clear_memos()
    return mrff.MultirateFeedforward(big, T_u=200e-6, indices={indices})
xd = mrff.state_trajectory(plant, reference)
ff = mrff.MultirateFeedforward(plant, T_u=T_u)
signal = mrff.FeedforwardSignal.from_array(
    np.random.default_rng(7).standard_normal(({samples}, 2)), T_u=T_u, samples_per_frame=2)
big = random_plant({order}, 6, np.random.default_rng(2024))
out = {{
    "chain": best(chain, 200),  # ~1 ms a call: a big sample on a shared machine
    "input": best(lambda: ff.input(xd, duration={frames} * ff.T_f), 5),
    "simulate": best(lambda: mrff.simulate(plant, signal), 5),
    "design": best(design, 3),
}}
print(json.dumps(out))
"""
)


#: Pages of one size at every size: no transparent huge pages for the measuring process.
_NO_HUGE_PAGES = """
import ctypes
try:
    ctypes.CDLL(None).prctl(41, 1, 0, 0, 0)  # PR_SET_THP_DISABLE (Linux)
except (AttributeError, OSError):
    pass
"""

_SCALING_SCRIPT = (
    _NO_HUGE_PAGES
    + _PRELUDE
    + """
ff = mrff.MultirateFeedforward(plant, T_u=T_u)
xd = mrff.state_trajectory(plant, reference)
out = {{}}
for frames in {sizes}:
    long = mrff.state_trajectory(plant, mrff.point_to_point(
        [1e-4, 1e-4], frames * ff.T_f, names=["x_m", "theta_y"]))
    signal = mrff.FeedforwardSignal.from_array(np.random.default_rng(7).standard_normal(
        (2 * frames, 2)), T_u=T_u, samples_per_frame=2)
    fill = lambda k=frames: (np.empty((2 * k, 2)).fill(0.0), np.empty(2 * k + 1).fill(0.0))
    out[frames] = {{
        "move": best(lambda: ff.input(xd, duration=frames * ff.T_f), {repeats}) / frames,
        "long move": best(lambda: ff.input(long, duration=frames * ff.T_f), {repeats}) / frames,
        "simulate": best(lambda: mrff.simulate(plant, signal), {repeats}) / (2 * frames),
        "fill": best(fill, {repeats}) / frames,
    }}
    del long, signal
print(json.dumps(out))
"""
)

#: glibc settings under which freed memory stays in the process and is handed out again
#: (no array is ever a fresh mmap): the per-frame cost without the kernel's first touch
#: of new pages, which glibc's defaults charge to every returned array above 32 MiB
_REUSED_HEAP = {"MALLOC_MMAP_THRESHOLD_": str(2**32), "MALLOC_TRIM_THRESHOLD_": str(2**36)}


#: Fresh processes :func:`_scaling` takes the best of.
_SCALING_PROCESSES = 3


def _scaling(section: Section, config: Config) -> dict[str, float] | None:
    """Per-frame time at 10^7 frames over 10^6 (simulate: per sample, 2x10^7 over 2x10^6)
    in a fresh process whose allocator reuses freed memory (:data:`_REUSED_HEAP`);
    returns the growth per path, or None when subprocesses are off."""
    if config.environment is None:
        return None
    small, large = config.pick((10**6, 10**7), (10**3, 10**4))
    code = _SCALING_SCRIPT.format(sizes=[small, large], repeats=config.pick(5, 1))
    environment = dict(config.environment)
    environment.update(_REUSED_HEAP)
    # the best of several processes, each with transparent huge pages off: whether the
    # kernel has huge pages to give changes simulate's time per sample by up to ~40 %
    # (30 against 40 ns on this machine), at either size, from process to process
    best: dict[str, dict[str, float]] = {}
    for _ in range(config.pick(_SCALING_PROCESSES, 1)):
        result = _in_fresh_process(code, environment, timeout=900)
        if result is None:
            return None
        for size, times in result.items():
            kept = best.setdefault(size, {})
            for key, value in times.items():
                kept[key] = min(kept.get(key, float("inf")), value)
    per_small, per_large = best[str(small)], best[str(large)]
    growth = {key: per_large[key] / per_small[key] for key in per_small}
    rows = [
        [
            what,
            f"{per_small[key] * 1e9:.1f} ns",
            f"{per_large[key] * 1e9:.1f} ns",
            f"{growth[key]:.2f}x",
        ]
        for key, what in (
            ("move", "ff.input, 20 ms move and steady tail"),
            ("long move", "ff.input, one move over all frames"),
            ("simulate", "simulate (per sample, N = 2 per frame)"),
            ("fill", "write limit (filling the returned arrays)"),
        )
    ]
    section.text(
        f"Per-frame time at {count(small)} and {count(large)} frames in a fresh process whose "
        "allocator hands freed memory out again (`MALLOC_MMAP_THRESHOLD_=2^32 "
        "MALLOC_TRIM_THRESHOLD_=2^36`, glibc): with glibc's defaults every array above 32 MiB "
        "is a fresh mapping whose pages the kernel zeroes on first touch, which doubles the "
        "cost of merely filling the 10^7-frame result; here that cost is gone, and with "
        "transparent huge pages off for the process (`prctl(PR_SET_THP_DISABLE)`: whether "
        "the kernel has huge pages to give changes simulate's time per sample by up to "
        "40 % at either size) every size has pages of one size; what remains is the "
        "library's own growth, best of "
        f"{config.pick(5, 1)} calls in each of {config.pick(_SCALING_PROCESSES, 1)} processes:"
    )
    section.table(
        ["path", f"per frame at {count(small)}", f"per frame at {count(large)}", "growth"], rows
    )
    return growth


def _threads(section: Section, config: Config) -> float | None:
    """Default BLAS threads over one thread, per call of a user script (fresh processes)."""
    if config.environment is None:
        return None
    frames, samples = config.pick((10**6, 2 * 10**6), (10**3, 10**4))
    order, indices = config.pick((100, (20, 20, 20, 20, 10, 10)), (12, (2, 2, 2, 2, 2, 2)))
    code = _SCRIPT.format(frames=frames, samples=samples, order=order, indices=indices)
    results: dict[str, dict[str, float]] = {"default": {}, "one": {}}
    # alternating rounds, best per call: other jobs on the machine then weigh on both alike
    for _ in range(config.pick(3, 1)):
        for label, extra in (("default", {}), ("one", {"OPENBLAS_NUM_THREADS": "1"})):
            environment = {key: value for key, value in config.environment.items()}
            for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
                environment.pop(variable, None)
            environment.update(extra)
            result = _in_fresh_process(code, environment, timeout=600)
            if result is None:
                return None
            for key, value in result.items():
                results[label][key] = min(results[label].get(key, float("inf")), value)
    rows, worst = [], 0.0
    for key, what in (
        ("chain", "20 ms chain"),
        ("input", f"ff.input, {count(frames)} frames"),
        ("simulate", f"simulate, {count(samples)} samples"),
        ("design", f"design n = {order}, m = 6"),
    ):
        default, one = results["default"][key], results["one"][key]
        worst = max(worst, default / one)
        rows.append([what, seconds(default), seconds(one), f"{default / one:.2f}x"])
    section.text(
        "A user script in fresh processes: BLAS library default threads (no limit set by "
        "the user) against `OPENBLAS_NUM_THREADS=1`, three alternating rounds of each, best "
        "of 3-200 calls per round (200 of the 1 ms chain), the best round:"
    )
    section.table(["call", "default threads", "one thread", "ratio"], rows)
    return worst


def _design(section: Section, config: Config) -> float:
    n, m = config.pick((200, 8), (16, 2))
    plant = random_plant(n, m, np.random.default_rng(2024))
    indices = (n // m,) * m
    elapsed, design = best_of_cold(  # each call analyses the plant anew (no memo)
        lambda: mrff.MultirateFeedforward(plant, T_u=200e-6, indices=indices),
        config.pick(3, 1),
    )
    section.text(
        f"`MultirateFeedforward` for a random n = {n}, m = {m} plant (modes over the Nyquist "
        f"band), indices {indices}: {seconds(elapsed)} (cond B = {design.condition_number:.1e})."
    )
    return elapsed


class _Chain:
    """The paper's 20 ms chain, timed in three cases: warm (the same plant and move each
    call: the analyses come from their memos), with a new copy of the move each call (the
    move's own preparation computed), and cold (a new plant each call, one bit of B
    changed, and a new move: every analysis computed).

    Each round times every case in turn (a burst of load on the shared machine then
    weighs on all alike), and :meth:`measure` is called at several points of the section,
    so the best of each case is taken over rounds spread across a minute or more rather
    than over one burst of a few seconds."""

    def __init__(self, config: Config, sittings: int):
        import control

        self.plant, self.reference, self.T_u = stage_case()
        rounds, self.per_round = config.pick((4, 30), (1, 3))
        self.rounds, self.cold_per_round = rounds, config.pick(3, 3)
        plant = self.plant
        total = rounds * sittings * self.cold_per_round
        # the same stage, B changed in its last bits: plants no memo has seen
        self.plants = iter(
            [
                control.ss(
                    plant.A,
                    plant.B * (1.0 + k * 2.0**-50),
                    plant.C,
                    plant.D,
                    inputs=plant.input_labels,
                    outputs=plant.output_labels,
                    states=plant.state_labels,
                    name=plant.name,
                )
                for k in range(1, total + 1)
            ]
        )
        self.found: dict[str, tuple[float, dict[str, float]]] = {}
        self.counts: dict[str, int] = {}

    def _new_move(self):
        # a fresh copy of the move: none of the values a Reference keeps
        return pickle.loads(pickle.dumps(self.reference))

    def _timed(self, cases):
        # garbage collection off while timing, as timeit does: a collection pass over the
        # objects earlier sections left behind would land in whichever call triggers it
        gc.collect()
        gc.disable()
        try:
            return self._timed_calls(cases)
        finally:
            gc.enable()

    def _timed_calls(self, cases):
        parts: dict[str, float] = {}
        best = float("inf")
        for case, move in cases:
            begin = time.perf_counter()
            xd = mrff.state_trajectory(case, move)
            middle = time.perf_counter()
            ff = mrff.MultirateFeedforward(case, T_u=self.T_u)
            designed = time.perf_counter()
            signal = ff.input(xd, duration=0.02)
            fed = time.perf_counter()
            result = mrff.simulate(case, signal)
            simulated = time.perf_counter()
            mrff.tracking_errors(result, move)
            end = time.perf_counter()
            best = min(best, end - begin)
            for key, value in (
                ("state_trajectory", middle - begin),
                ("MultirateFeedforward", designed - middle),
                ("input", fed - designed),
                ("simulate", simulated - fed),
                ("tracking_errors", end - simulated),
            ):
                parts[key] = min(parts.get(key, float("inf")), value)
        return best, parts

    def measure(self) -> None:
        """One sitting: :attr:`rounds` rounds of every case."""
        plant, reference, count = self.plant, self.reference, self.per_round
        for _ in range(self.rounds):
            for name, cases in (
                ("warm", [(plant, reference)] * count),
                ("moved", [(plant, self._new_move()) for _ in range(count)]),
                (
                    "cold",
                    [(next(self.plants), self._new_move()) for _ in range(self.cold_per_round)],
                ),
            ):
                best, parts = self._timed(cases)
                if name in self.found:
                    previous, kept = self.found[name]
                    best = min(best, previous)
                    parts = {key: min(value, kept[key]) for key, value in parts.items()}
                self.found[name] = (best, parts)
                self.counts[name] = self.counts.get(name, 0) + len(cases)

    def report(self, section: Section) -> tuple[float, float, float]:
        """The section's text; returns the best warm, new-move and cold times."""
        (warm, warm_parts), (moved, moved_parts), (cold, cold_parts) = (
            self.found[name] for name in ("warm", "moved", "cold")
        )

        def steps(parts):
            return ", ".join(f"{key} {seconds(value)}" for key, value in parts.items())

        section.text(
            f"The paper's 20 ms move, whole chain, best of {self.counts['warm']} runs warm, "
            f"{self.counts['moved']} with a new move and {self.counts['cold']} cold, in rounds "
            "that alternate the cases, at the start, middle and end of this section: warm "
            f"(the same plant and move each call) {seconds(warm)} ({steps(warm_parts)}); the "
            "same plant with a new copy of the move each call (the move's own preparation "
            "computed: Taylor coefficients, values at the samples) "
            f"{seconds(moved)} ({steps(moved_parts)}); cold (a new plant and a new copy of the "
            f"move each call, so every analysis is computed) {seconds(cold)} ({steps(cold_parts)})."
        )
        return warm, moved, cold


def run(config: Config) -> Section:
    section = Section("Hot paths")
    chain = _Chain(config, sittings=3)
    chain.measure()
    input_per_frame, input_ratio, input_peak = _input_rows(section, config)
    sim_per_sample, sim_ratio, sim_peak = _simulate_rows(section, config)
    chain.measure()
    _trajectory_row(section, config)
    failures = _exactness(section, config) + _exactness(section, config, long_move=True)
    design_seconds = _design(section, config)
    threads = _threads(section, config)
    reused = _scaling(section, config)
    chain.measure()
    chain_seconds, moved_chain_seconds, cold_chain_seconds = chain.report(section)
    if config.quick:
        return section
    # per-frame growth from 10^6 to 10^7 over that of the write limit itself: returned
    # arrays above 32 MiB are fresh pages from the kernel (glibc's largest mmap threshold),
    # smaller ones reuse freed heap, so filling them alone costs ~2x more per element
    scaling = []  # (scaled, raw, the write limit's own) per-frame growth
    for ratio, per, small, large in (
        (input_ratio, input_per_frame, ("move", 10**6), ("move", 10**7)),
        (input_ratio, input_per_frame, ("long move", 10**6), ("long move", 10**7)),
        (sim_ratio, sim_per_sample, 2 * 10**6, 10**7),
    ):
        raw, scaled = per[large] / per[small], ratio[large] / ratio[small]
        scaling.append((scaled, raw, raw / scaled))
    section.targets += [
        Target(
            "ff.input, 10^6 frames, over its write limit",
            f"{input_ratio['move', 10**6]:.1f}x",
            f"<= {INPUT_RATIO:g}x",
            input_ratio["move", 10**6] <= INPUT_RATIO,
        ),
        Target(
            "ff.input, 10^6 frames inside one long move (every frame solved)",
            f"{input_ratio['long move', 10**6]:.1f}x",
            f"<= {INPUT_RATIO:g}x",
            input_ratio["long move", 10**6] <= INPUT_RATIO,
        ),
        Target(
            "simulate, 2x10^6 samples, over its write limit",
            f"{sim_ratio[2 * 10**6]:.1f}x",
            f"<= {SIMULATE_RATIO:g}x",
            sim_ratio[2 * 10**6] <= SIMULATE_RATIO,
        ),
        Target(
            "peak memory over the returned arrays (ff.input 10^6, long move, simulate 2x10^6)",
            f"{input_peak['move', 10**6]:.2f}x, {input_peak['long move', 10**6]:.2f}x, "
            f"{sim_peak[2 * 10**6]:.2f}x",
            f"<= {MEMORY_RATIO:g}x",
            max(input_peak["move", 10**6], input_peak["long move", 10**6], sim_peak[2 * 10**6])
            <= MEMORY_RATIO,
        ),
        Target(
            "per-frame time at 10^7 over 10^6, as multiples of the write limit at each size "
            "(ff.input; long move; simulate per sample vs 2x10^6); in brackets the raw "
            "per-frame ratio, and the write limit's own",
            ", ".join(f"{scaled:.2f}x ({raw:.2f}x; {own:.2f}x)" for scaled, raw, own in scaling),
            f"<= {SCALING_RATIO:g}x",
            max(scaled for scaled, _, _ in scaling) <= SCALING_RATIO,
        ),
        Target(
            "frame error of the chunked ff.input vs one backward-stable solve",
            "all choices the same size" if not failures else "larger: " + ", ".join(failures),
            "<= max(4x one solve, 16 n eps (1 + amplification))",
            not failures,
        ),
        Target(
            "MultirateFeedforward n = 200, m = 8, indices (25,...,25)",
            seconds(design_seconds),
            f"<= {seconds(DESIGN_SECONDS)}",
            design_seconds <= DESIGN_SECONDS,
        ),
        Target(
            "the paper's 20 ms chain (state trajectory .. tracking errors), the same stage "
            "and move again (analyses recalled); in brackets a new copy of the move each "
            "call, and a new plant and move each call",
            f"{seconds(chain_seconds)} ({seconds(moved_chain_seconds)} new move, "
            f"{seconds(cold_chain_seconds)} cold)",
            f"<= {seconds(CHAIN_SECONDS)}",
            chain_seconds <= CHAIN_SECONDS,
        ),
    ]
    if reused is not None:
        library = [reused[key] for key in ("move", "long move", "simulate")]
        section.targets.insert(
            5,
            Target(
                "per-frame time at 10^7 over 10^6, freed memory reused by the allocator and "
                "pages of one size (no fresh pages, no huge pages: ff.input; long move; "
                "simulate per sample); in brackets the write limit's own",
                ", ".join(f"{value:.2f}x" for value in library) + f" ({reused['fill']:.2f}x)",
                f"<= {SCALING_RATIO:g}x",
                max(library) <= SCALING_RATIO,
            ),
        )
    if threads is not None:
        section.targets.append(
            Target(
                "default BLAS threads over one thread (worst call of a user script)",
                f"{threads:.2f}x",
                f"<= {THREADS_RATIO:g}x",
                threads <= THREADS_RATIO,
            )
        )
    return section
