"""``python -m benchmarks.published_plants``: the "validated on" table of published plants.

For every plant of :mod:`mrff.models.published`, in its published realization: the state
trajectory, the multirate design at the plant's ``T_u`` and an independent simulation (ZOH
pair from one ``scipy.linalg.expm`` of ``[[A, B], [0, 0]] T_u``, then a plain loop from rest).
Prints a Markdown table (plant, source, n, m, zeros stable/unstable, T_u, indices,
cond(lifted B), max |C x_d - y_d| / stroke, frame error / stroke); a plant mrff refuses
gets its error in the table instead of numbers. ``--output PATH`` also writes the table.
Also usable as a topic of ``python -m benchmarks`` through :func:`run`.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np
import scipy.linalg

import mrff
from mrff.models.published import PUBLISHED_PLANTS, PublishedPlant

HEADER = [
    "plant",
    "source",
    "n",
    "m",
    "zeros (stable/unstable)",
    "T_u [s]",
    "indices",
    "cond(lifted B)",
    "max abs(C x_d - y_d) / stroke",
    "frame error / stroke",
]


def _zoh(A, B, T):
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A * T, B * T
    exponential = scipy.linalg.expm(block)
    return exponential[:n, :n], exponential[:n, n:]


def _short_source(case: PublishedPlant) -> str:
    if case.source.startswith("F. Leibfritz, COMPleib"):
        return f"COMPleib {case.name.removesuffix('-plant')}"
    return case.source.split("(")[0].strip()


def measure(case: PublishedPlant) -> dict:
    """Run the pipeline on one plant; numbers or the error it raised."""
    row = {
        "plant": case.name,
        "source": _short_source(case),
        "n": case.n_states,
        "m": case.n_inputs,
        "zeros": f"{case.stable_zeros}/{case.unstable_zeros}",
        "T_u": case.T_u,
    }
    reference = case.reference()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            plant = case.plant()
            xd = mrff.state_trajectory(plant, reference)
            design = mrff.MultirateFeedforward(plant, T_u=case.T_u)
            signal = design.input(xd, duration=1.25 * case.duration)
    except Exception as error:  # the table reports what mrff does with the plant today
        row["error"] = f"{type(error).__name__}: {str(error)[:90]}"
        return row
    t = np.linspace(xd.start, reference.end + case.duration, 2001)
    row["indices"] = design.indices
    row["condition_number"] = design.condition_number
    row["trajectory_error"] = np.abs(xd(t) @ case.C.T - reference(t)).max() / case.stroke
    Phi, Gamma = _zoh(case.A, case.B, case.T_u)
    x = np.zeros(case.n_states)
    N = design.samples_per_frame
    worst = 0.0
    for k, u in enumerate(signal.values):
        if k % N == 0:
            instant = signal.times[0] + k * case.T_u
            worst = max(worst, np.abs(case.C @ x - reference([instant])[0]).max())
        x = Phi @ x + Gamma @ u
    row["frame_error"] = worst / case.stroke
    return row


def table_rows(rows: list[dict]) -> list[list[str]]:
    cells = []
    for row in rows:
        first = [
            row["plant"],
            row["source"],
            str(row["n"]),
            str(row["m"]),
            row["zeros"],
            f"{row['T_u']:.4g}",
        ]
        if "error" in row:
            cells.append([*first, "refused", "-", row["error"].replace("|", "/"), "-"])
            continue
        cells.append(
            [
                *first,
                str(row["indices"]),
                f"{row['condition_number']:.2e}",
                f"{row['trajectory_error']:.1e}",
                f"{row['frame_error']:.1e}",
            ]
        )
    return cells


def markdown(rows: list[dict]) -> str:
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += ["| " + " | ".join(cells) + " |" for cells in table_rows(rows)]
    return "\n".join(lines) + "\n"


def run(config):
    """A :class:`benchmarks._common.Section` for ``python -m benchmarks``."""
    from benchmarks._common import Section

    section = Section("Published plants (validated on)")
    cases = list(PUBLISHED_PLANTS.values())
    section.table(HEADER, table_rows([measure(case) for case in config.pick(cases, cases[:2])]))
    return section


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.published_plants")
    parser.add_argument("--output", type=Path, help="also write the table to this file")
    parser.add_argument("--only", action="append", choices=sorted(PUBLISHED_PLANTS))
    arguments = parser.parse_args(argv)
    names = arguments.only or list(PUBLISHED_PLANTS)
    text = markdown([measure(PUBLISHED_PLANTS[name]) for name in names])
    print(text, end="")
    if arguments.output is not None:
        arguments.output.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
