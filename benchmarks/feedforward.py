"""Feedforward generation throughput: ``MultirateFeedforward.input`` for 10^3..10^7 frames.

The stage's (2, 2) design (``T_f = 400 us``); the frame count is set through ``duration``,
so most frames of the long runs lie after the move (where ``x_d`` is constant: the work per
frame is the same, the state trajectory is evaluated at every frame instant). The target
of the issue times the whole chain: state trajectory + feedforward for 10^6 frames.
"""

from __future__ import annotations

import mrff
from benchmarks._common import (
    Config,
    Section,
    Target,
    best_of,
    best_of_cold,
    count,
    repeats_for,
    seconds,
    stage_case,
)

TARGET_FRAMES = 1_000_000
TARGET_SECONDS = 0.2


def run(config: Config) -> Section:
    section = Section("Feedforward generation")
    plant, reference, T_u = stage_case()
    design = mrff.MultirateFeedforward(plant, T_u=T_u)
    trajectory = mrff.state_trajectory(plant, reference)
    sizes = config.pick([10**3, 10**4, 10**5, 10**6, 10**7], [10**3, 10**4])
    rows = []
    for frames in sizes:
        duration = frames * design.T_f
        first, _ = best_of(lambda d=duration: design.input(trajectory, duration=d), 1)
        repeats = repeats_for(first, 2.0, config.repeats)
        elapsed, signal = best_of(lambda d=duration: design.input(trajectory, duration=d), repeats)
        elapsed = min(elapsed, first)
        rows.append(
            [
                count(frames),
                f"{signal.n_samples:,}",
                seconds(elapsed),
                f"{signal.n_samples // design.samples_per_frame / elapsed:,.3g}",
                str(repeats + 1),
            ]
        )
    section.text(
        f"{design.indices} design of the stage, T_u = {T_u * 1e6:g} us, N = "
        f"{design.samples_per_frame}; `design.input(x_d, duration=frames * T_f)`, best of the "
        "repeats (one for 10^7 frames):"
    )
    section.table(["frames", "samples", "time", "frames/s", "runs"], rows)

    frames = config.pick(TARGET_FRAMES, 10**4)

    def chain(move):
        xd = mrff.state_trajectory(plant, move)
        return mrff.MultirateFeedforward(plant, T_u=T_u).input(xd, duration=frames * design.T_f)

    # every analysis computed in each run (no memo of the plant or the move)
    elapsed, _ = best_of_cold(chain, config.pick(config.repeats, 2), reference)
    section.text(
        f"Whole chain for {count(frames)} frames (state_trajectory + MultirateFeedforward "
        f"(default index search) + input): {seconds(elapsed)}."
    )
    if not config.quick:
        section.targets.append(
            Target(
                "state trajectory + feedforward, 10^6 frames",
                seconds(elapsed),
                f"<= {seconds(TARGET_SECONDS)}",
                elapsed <= TARGET_SECONDS,
            )
        )
    return section
