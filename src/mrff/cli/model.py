"""``mrff model``: print the paper's 2-DOF stage model."""

from __future__ import annotations

import argparse

import numpy as np


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--balanced",
        action="store_true",
        help="print the balanced realization (the one the paper designs in) instead of the "
        "physical coordinates",
    )
    parser.add_argument("--g", type=float, default=None, help="gravity in m/s^2 (default 9.80665)")


def run(arguments: argparse.Namespace) -> int:
    from mrff.models import TwoDofStage
    from mrff.plant import balanced_realization, invariant_zeros

    stage = TwoDofStage() if arguments.g is None else TwoDofStage(g=arguments.g)
    plant = stage.plant()
    balanced = balanced_realization(plant)
    shown = balanced.plant if arguments.balanced else plant
    with np.printoptions(precision=6, suppress=False, linewidth=100):
        print(shown)
        print()
        print("poles (rad/s):", np.linalg.eigvals(np.asarray(plant.A)))
        zeros = invariant_zeros(plant)
        print("invariant zeros (rad/s):", zeros if zeros.size else "none")
        print("Hankel singular values:", balanced.hankel_singular_values)
    return 0
