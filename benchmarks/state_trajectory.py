"""Evaluation time of mrff.state_trajectory at 10^6 instants.

Run: ``.venv/bin/python benchmarks/bench_state_trajectory.py``. Cases: the paper's
reference on the 2-DOF stage (physical and balanced coordinates, no zeros), and a SISO plant
with one stable and one unstable zero (modal and grid+Taylor evaluators of the zero dynamics).
"""

from __future__ import annotations

import time

import control
import numpy as np

import mrff


def best_of(function, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        begin = time.perf_counter()
        function()
        times.append(time.perf_counter() - begin)
    return min(times)


def main() -> None:
    count = 1_000_000
    stage = mrff.models.TwoDofStage().plant()
    reference = mrff.point_to_point([1e-4, 1e-4], 0.02)
    t = np.linspace(-0.01, 0.04, count)
    cases = {
        "stage, physical": mrff.state_trajectory(stage, reference),
        "stage, balanced": mrff.state_trajectory(mrff.balanced_realization(stage).plant, reference),
    }
    zeros_plant = control.ss(control.tf([1.0, 100.0, -30000.0], np.poly([-50, -80, -120, -200])))
    siso = mrff.point_to_point(1e-4, 0.02)
    trajectory = mrff.state_trajectory(zeros_plant, siso)
    cases["SISO stable + unstable zero (modal)"] = trajectory
    t_zeros = np.linspace(trajectory.start - 0.005, 0.04, count)
    print(f"{count} instants, best of 5")
    for name, xd in cases.items():
        instants = t_zeros if "zero" in name else t
        seconds = best_of(lambda xd=xd, instants=instants: xd(instants))
        derivative = best_of(lambda xd=xd, instants=instants: xd(instants, derivative=1))
        print(f"  {name:40s} x_d {seconds * 1e3:7.1f} ms   x_d' {derivative * 1e3:7.1f} ms")
    for block in (trajectory._stable, trajectory._unstable):
        block.__init__(block.J, block.X, force="taylor")
    seconds = best_of(lambda: trajectory(t_zeros), repeats=3)
    print(f"  {'SISO stable + unstable zero (Taylor)':40s} x_d {seconds * 1e3:7.1f} ms")


if __name__ == "__main__":
    main()
