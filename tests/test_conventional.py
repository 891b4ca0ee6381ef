"""Tests of the conventional methods (the paper's Fig. 5 (a) and (b))."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_stable_matrix

import mrff
from mrff.conventional import (
    combine_signals,
    decoupling_precompensator,
    relative_degrees,
)
from mrff.errors import UnsupportedPlantError
from mrff.signal import FeedforwardSignal


def _response(plant, s):
    A, B, C, D = (np.asarray(M) for M in (plant.A, plant.B, plant.C, plant.D))
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


@pytest.mark.parametrize("frequency", [0.1, 4.0, 17.0, 250.0, 2500.0])
def test_precompensator_decouples_the_stage(stage_plant, frequency):
    K = decoupling_precompensator(stage_plant)
    s = 2j * np.pi * frequency
    P = _response(stage_plant, s)
    np.testing.assert_allclose(
        P @ _response(K, s), np.diag(np.diag(P)), rtol=0, atol=1e-10 * np.abs(P).max()
    )


def test_precompensator_is_stable_and_proper(stage_plant):
    K = decoupling_precompensator(stage_plant)
    assert np.max(np.linalg.eigvals(K.A).real) < 0
    assert K.output_labels == ["f_x", "tau_y"]


def test_precompensator_random_plants_with_mixed_relative_degree():
    rng = np.random.default_rng(3)
    # a chain realization with relative degrees (1, 2): x1' = x2 + ..., outputs see x1 and x3
    for _ in range(5):
        n = 3
        A = random_stable_matrix(rng, n)
        B = rng.standard_normal((n, 2))
        C = rng.standard_normal((2, n))
        # make output 1 relative degree 2: c_1 B = 0
        C[1] -= (C[1] @ B) @ np.linalg.lstsq(B, np.eye(n), rcond=None)[0]
        plant = (A, B, C)
        degrees = relative_degrees(plant)
        if degrees.sum() != n:
            with pytest.raises(UnsupportedPlantError, match="zero dynamics"):
                decoupling_precompensator(plant)
            continue
        K = decoupling_precompensator(plant)
        s = 3.0j
        P = _response(mrff.as_plant(plant), s)
        np.testing.assert_allclose(P @ _response(K, s), np.diag(np.diag(P)), atol=1e-9)


def test_relative_degrees_of_the_stage(stage_plant):
    np.testing.assert_array_equal(relative_degrees(stage_plant), [2, 2])


def test_zero_dynamics_refused():
    # (s + 2) / ((s + 1)(s + 3)): relative degree 1 < n = 2
    A = np.array([[0.0, 1.0], [-3.0, -4.0]])
    with pytest.raises(UnsupportedPlantError, match="zero dynamics"):
        decoupling_precompensator((A, [[0.0], [1.0]], [[2.0, 1.0]]))


def test_combine_signals_pads_and_holds():
    a = FeedforwardSignal.from_array(np.array([1.0, 2.0, 3.0, 4.0]), T_u=0.1, samples_per_frame=2)
    b = FeedforwardSignal.from_array(np.array([5.0, 6.0]), T_u=0.1, t0=0.1)
    combined = combine_signals([a, b], input_names=["p", "q"])
    np.testing.assert_allclose(combined.values, [[1, 0], [2, 5], [3, 6], [4, 6]])
    assert combined.input_names == ("p", "q")
    np.testing.assert_allclose(combined.times, [0.0, 0.1, 0.2, 0.3])
