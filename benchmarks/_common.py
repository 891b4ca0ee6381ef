"""Shared pieces of the benchmarks: timing, the stage case, Markdown tables, targets."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import mrff


@dataclass
class Config:
    """What one run measures: ``quick`` shrinks every size to a smoke test."""

    quick: bool = False
    repeats: int = 5
    #: environment for a subprocess with the user's own BLAS threading (None: skip it)
    environment: dict | None = None

    def pick(self, full, quick):
        """``quick`` in a quick run, ``full`` otherwise."""
        return quick if self.quick else full


@dataclass
class Target:
    """A performance target of the issue, checked against a measured number."""

    name: str
    measured: str
    limit: str
    passed: bool
    note: str = ""


@dataclass
class Section:
    """One topic's results: Markdown tables and notes, plus the targets it checked."""

    title: str
    lines: list[str] = field(default_factory=list)
    targets: list[Target] = field(default_factory=list)
    seconds: float = 0.0

    def table(self, header: list[str], rows: list[list[str]]) -> None:
        self.lines.append("| " + " | ".join(header) + " |")
        self.lines.append("|" + "|".join("---" for _ in header) + "|")
        for row in rows:
            self.lines.append("| " + " | ".join(row) + " |")
        self.lines.append("")

    def text(self, paragraph: str) -> None:
        self.lines.append(paragraph)
        self.lines.append("")


def last_json_line(code: str, environment: dict, *, timeout: float, cwd=None):
    """Run ``code`` with ``python -c`` in a fresh process (``environment``) and return the
    JSON value of its last output line, or None if it fails or times out."""
    try:
        done = subprocess.run(
            [sys.executable, "-c", code],
            env=environment,
            capture_output=True,
            text=True,
            check=True,
            timeout=timeout,
            cwd=cwd,
        )
    except (subprocess.SubprocessError, OSError):
        return None
    return json.loads(done.stdout.strip().splitlines()[-1])


def best_of(function: Callable[[], object], repeats: int) -> tuple[float, object]:
    """Smallest wall time of ``repeats`` calls (s), and the last call's result. The best of
    several is the least disturbed by other load on the machine."""
    best, result = float("inf"), None
    for _ in range(max(1, repeats)):
        begin = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - begin)
    return best, result


def best_of_cold(
    function: Callable[..., object], repeats: int, *references
) -> tuple[float, object]:
    """:func:`best_of` for calls that analyse a plant: before each (untimed), mrff forgets
    every plant-level analysis it keeps (``clear_memos``) and ``function`` gets fresh
    copies of the ``references`` (unpickled: without the values a Reference keeps), so
    each call computes everything, as the first call on a new plant and move does."""
    from mrff.numerics.staircase import clear_memos

    best, result = float("inf"), None
    for _ in range(max(1, repeats)):
        clear_memos()
        copies = [pickle.loads(pickle.dumps(reference)) for reference in references]
        begin = time.perf_counter()
        result = function(*copies)
        best = min(best, time.perf_counter() - begin)
    return best, result


def repeats_for(seconds_per_call: float, budget: float, most: int) -> int:
    """How many repeats fit in ``budget`` seconds (at least 1, at most ``most``)."""
    if seconds_per_call <= 0.0:
        return most
    return int(max(1, min(most, budget // seconds_per_call)))


def seconds(value: float) -> str:
    """A duration for a table: ms below 1 s."""
    if value < 1e-3:
        return f"{value * 1e6:.0f} us"
    if value < 1.0:
        return f"{value * 1e3:.1f} ms"
    return f"{value:.2f} s"


def count(value: int) -> str:
    """10^k for powers of ten, else a plain integer with separators."""
    exponent = len(str(value)) - 1
    if value == 10**exponent and exponent >= 3:
        return f"10^{exponent}"
    if value % 10**exponent == 0 and exponent >= 3:
        return f"{value // 10**exponent}x10^{exponent}"
    return f"{value:,}"


def stage_case():
    """The paper's case: the 2-DOF stage (physical coordinates), a 100 um / 100 urad
    7th-order point-to-point move in 20 ms, ``T_u = 200 us``, indices (2, 2)."""
    plant = mrff.models.TwoDofStage().plant()
    reference = mrff.point_to_point([1e-4, 1e-4], 0.02, names=["x_m", "theta_y"])
    return plant, reference, 200e-6
