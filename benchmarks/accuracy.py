"""Accuracy: the frame-instant tracking error relative to the stroke, as a function of T_u
(10 us to 10 ms) and of the lifted B's condition number, in physical and in balanced
coordinates.

For each T_u and realization, every admissible index choice of the stage
(``mrff.admissible_indices``) gives a design with its own condition number; the
feedforward is simulated exactly (``mrff.simulate``) and the error at the frame instants,
where perfect tracking holds, is divided by the 100 um / 100 urad stroke. Perfect tracking
leaves only round-off, which grows with the condition number.
"""

from __future__ import annotations

import warnings

import numpy as np

import mrff
from benchmarks._common import Config, Section, stage_case


def _frame_error(plant, reference, T_u: float, indices) -> tuple[float, float]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mrff.MRFFWarning)
        trajectory = mrff.state_trajectory(plant, reference)
        design = mrff.MultirateFeedforward(plant, T_u=T_u, indices=indices)
        signal = design.input(trajectory, duration=2 * (reference.end - reference.start))
    errors = mrff.tracking_errors(mrff.simulate(plant, signal), reference).relative()
    return design.condition_number, float(np.max(errors.frame))


def run(config: Config) -> Section:
    section = Section("Accuracy")
    physical, reference, _ = stage_case()
    realizations = {"physical": physical, "balanced": mrff.balanced_realization(physical).plant}
    periods = config.pick(
        [10e-6, 20e-6, 50e-6, 100e-6, 200e-6, 500e-6, 1e-3, 2e-3, 5e-3, 10e-3], [200e-6, 1e-3]
    )
    rows, pairs = [], []
    for T_u in periods:
        for name, plant in realizations.items():
            choices = mrff.admissible_indices(plant, T_u=T_u)
            cells = []
            for choice in sorted(choices, key=lambda c: c.indices, reverse=True):
                condition, error = _frame_error(plant, reference, T_u, choice.indices)
                cells.append(f"{choice.indices}: {condition:.1e} / {error:.1e}")
                pairs.append((name, condition, error))
            rows.append([f"{T_u * 1e6:g} us", name, "<br>".join(cells) or "none admissible"])
    section.text(
        "The stage, the paper's move, simulated for twice its length. Each cell: "
        "indices: cond(lifted B) / max over outputs of the frame-instant error divided by the "
        "stroke. Only admissible choices (mrff.admissible_indices) appear."
    )
    section.table(["T_u", "realization", "indices: condition / relative frame error"], rows)
    # error against the condition number, pooled over T_u and indices
    bands = [(1.0, 1e4), (1e4, 1e6), (1e6, 1e8), (1e8, 1e10), (1e10, 1e12), (1e12, np.inf)]
    band_rows = []
    for low, high in bands:
        for name in realizations:
            errors = [e for n, c, e in pairs if n == name and low <= c < high]
            if errors:
                band_rows.append(
                    [
                        f"[{low:.0e}, {high:.0e})",
                        name,
                        str(len(errors)),
                        f"{np.median(errors):.1e}",
                        f"{max(errors):.1e}",
                    ]
                )
    section.text("The same designs grouped by the condition number of the lifted B:")
    section.table(
        ["cond(lifted B)", "realization", "designs", "median error/stroke", "max error/stroke"],
        band_rows,
    )
    return section
