"""RESULTS.md: the machine, the versions, the command, the targets and every table."""

from __future__ import annotations

import datetime
import os
import platform
import sys
from importlib import metadata


def _cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo", encoding="utf-8"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory() -> str:
    try:
        for line in open("/proc/meminfo", encoding="utf-8"):
            if line.startswith("MemTotal"):
                return f"{int(line.split()[1]) / 2**20:.1f} GiB"
    except OSError:
        pass
    return "unknown"


def _load() -> str:
    try:
        one, five, fifteen = os.getloadavg()
        return f"{one:.2f} / {five:.2f} / {fifteen:.2f}"
    except OSError:
        return "unknown"


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def render(sections, config, arguments, command: str, total: float) -> str:
    cores = os.cpu_count() or 0
    load = _load()
    lines = [
        "# mrff benchmarks",
        "",
        f"Written by `{command}` on {datetime.datetime.now().astimezone():%Y-%m-%d %H:%M %Z}"
        f" in {total:.0f} s{' (quick sizes: a smoke run, not results)' if config.quick else ''}.",
        "",
        "## Machine and versions",
        "",
        f"- machine: {cores} cores, {_cpu_model()}, {_memory()} RAM, {platform.system()} "
        f"{platform.release()}",
        f"- load average (1 / 5 / 15 min) at the end of the run: {load}. Other jobs (test "
        "suites of other engineers) ran during the measurements when it exceeds ~1; every "
        "time is the best of several repeats to reduce their effect.",
        f"- Python {platform.python_version()} ({sys.executable})",
        "- "
        + ", ".join(
            f"{name} {_version(name)}" for name in ("numpy", "scipy", "control", "slycot", "sympy")
        )
        + f", mrff {_version('mrff')}",
        "- BLAS threads: "
        + (
            f"{arguments.blas_threads} (threadpoolctl, as the CLI and the test suite do)"
            if arguments.blas_threads > 0
            else "library default"
        ),
        "",
        "Why one BLAS thread: the products of mrff's hot paths are tall and skinny "
        "(`(10^6, 4) @ (4, 4)`) or small, so a second BLAS thread gains nothing and, on a "
        "loaded machine, waits for a busy core. mrff limits BLAS to one thread inside its "
        "hot calls itself (`mrff.numerics.recursion.one_blas_thread`, threadpoolctl), "
        "whatever the user's setting; Hot paths compares a user script with the BLAS "
        "library's default threads against one thread.",
        "",
    ]
    targets = [target for section in sections for target in section.targets]
    if targets:
        lines += ["## Targets", "", "| target | measured | limit | result |", "|---|---|---|---|"]
        for target in targets:
            note = f" ({target.note})" if target.note else ""
            lines.append(
                f"| {target.name}{note} | {target.measured} | {target.limit} | "
                f"{'PASS' if target.passed else 'MISS'} |"
            )
        lines.append("")
    for section in sections:
        lines += [f"## {section.title}", "", f"_{section.seconds:.1f} s_", ""]
        lines += section.lines
    return "\n".join(lines).rstrip() + "\n"
