"""Tests of the conventional methods (the paper's Fig. 5 (a) and (b))."""

from __future__ import annotations

import control
import numpy as np
import pytest

import mrff
from conftest import random_stable_matrix
from mrff.conventional import (
    combine_signals,
    decoupled_feedforward,
    decoupled_plant,
    decoupling_precompensator,
    diagonal_elements,
    precompensated_feedforward,
    relative_degrees,
)
from mrff.errors import DimensionError, ParameterError, UnsupportedPlantError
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


# ---- end to end: methods 1 and 2 on the paper's case study ---------------------------------
T_U = 200e-6
STROKE = 1e-4


@pytest.fixture(scope="module")
def case():
    stage = mrff.models.TwoDofStage()
    reference = mrff.point_to_point([STROKE, STROKE], 0.02, names=["x_m", "theta_y"])
    return stage, stage.plant(), stage.siso_nominal(), reference


def _errors(plant, signal, reference):
    return mrff.tracking_errors(mrff.simulate(plant, signal, intersample=3), reference)


def test_method_1_is_ptc_on_each_g2_alone_but_not_on_the_plant(case):
    _, plant, nominal, reference = case
    signal = decoupled_feedforward(
        nominal, reference, T_u=T_U, duration=0.04, input_names=plant.input_labels
    )
    assert isinstance(signal, FeedforwardSignal)
    assert signal.T_u == T_U and signal.samples_per_frame == 2  # G_2 is 2nd order: N = 2
    assert signal.input_names == ("f_x", "tau_y")
    assert signal.start == 0.0 and signal.n_samples == 200
    # independent check of each SISO design: column i drives G_2 of axis i perfectly
    for axis in range(2):
        column = FeedforwardSignal.from_array(
            np.asarray(signal.values)[:, axis], T_u=T_U, samples_per_frame=2
        )
        result = mrff.simulate(nominal[axis], column)
        desired = reference(result.frame_times)[:, axis]
        np.testing.assert_allclose(result.frame_outputs[:, 0], desired, rtol=0, atol=1e-12 * STROKE)
    errors = _errors(plant, signal, reference)
    assert np.all(errors.frame >= 1e-8 * STROKE)  # the real plant is coupled and 4th order
    # f_x pitches the stage: the theta_y error exceeds the theta_y stroke
    assert errors.frame[1] > STROKE


def test_method_1_on_exact_diagonal_elements_without_coupling_is_ptc(case):
    _, plant, _, reference = case
    elements = diagonal_elements(plant)
    exact = [mrff.balanced_realization(element).plant for element in elements]
    signal = decoupled_feedforward(exact, reference, T_u=T_U, duration=0.04)
    assert signal.samples_per_frame == 4  # g_ii is 4th order
    for axis, element in enumerate(elements):
        column = FeedforwardSignal.from_array(
            np.asarray(signal.values)[:, axis], T_u=T_U, samples_per_frame=4
        )
        result = mrff.simulate(element, column)
        desired = reference(result.frame_times)[:, axis]
        np.testing.assert_allclose(result.frame_outputs[:, 0], desired, rtol=0, atol=1e-10 * STROKE)
    # on the coupled plant the same signal is not PTC: the couplings remain
    assert np.all(_errors(plant, signal, reference).frame >= 1e-8 * STROKE)


def test_method_2_misses_ptc_and_its_error_is_the_g2_mismatch(case):
    _, plant, nominal, reference = case
    signal = precompensated_feedforward(plant, nominal, reference, T_u=T_U, duration=0.04)
    assert isinstance(signal, FeedforwardSignal)
    assert signal.samples_per_frame == 2 and signal.input_names == ("f_x", "tau_y")
    paper = _errors(plant, signal, reference)
    assert np.all(paper.frame >= 1e-8 * STROKE)
    # the same SISO signal through the exact continuous precompensator: nearly the same error
    siso = decoupled_feedforward(nominal, reference, T_u=T_U, duration=0.04)
    ideal = _errors(decoupled_plant(plant), siso, reference)
    np.testing.assert_allclose(ideal.frame, paper.frame, rtol=1e-2)


def test_method_2_tustin_error_is_second_order_in_T_u(case):
    _, plant, _, reference = case
    exact = [mrff.balanced_realization(e).plant for e in diagonal_elements(plant)]
    frame = []
    for T_u in (T_U, T_U / 2):
        signal = precompensated_feedforward(plant, exact, reference, T_u=T_u, duration=0.04)
        frame.append(mrff.tracking_errors(mrff.simulate(plant, signal), reference).frame)
    assert np.all(frame[0] >= 1e-8 * STROKE)  # Tustin alone breaks PTC ...
    np.testing.assert_allclose(frame[0] / frame[1], 4.0, rtol=0.05)  # ... like T_u^2


def test_method_2_matches_python_control_tustin(case):
    """Independent reference: python-control's Tustin discretization and forced response."""
    _, plant, nominal, reference = case
    siso = decoupled_feedforward(nominal, reference, T_u=T_U, duration=0.04)
    signal = precompensated_feedforward(plant, nominal, reference, T_u=T_U, duration=0.04)
    K = control.sample_system(decoupling_precompensator(plant), T_U, method="tustin")
    response = control.forced_response(K, U=np.asarray(siso.values).T)
    scale = np.abs(signal.values).max(axis=0)  # N and N m: compare each input on its scale
    np.testing.assert_allclose(
        np.asarray(signal.values) / scale, response.outputs.T / scale, rtol=0, atol=1e-9
    )
    zoh = precompensated_feedforward(
        plant, nominal, reference, T_u=T_U, duration=0.04, discretization="zoh"
    )
    K = control.sample_system(decoupling_precompensator(plant), T_U, method="zoh")
    response = control.forced_response(K, U=np.asarray(siso.values).T)
    np.testing.assert_allclose(
        np.asarray(zoh.values) / scale, response.outputs.T / scale, rtol=0, atol=1e-9
    )


def test_precompensator_discretization_is_validated(case):
    _, plant, nominal, reference = case
    with pytest.raises(ParameterError, match="discretization must be one of"):
        precompensated_feedforward(
            plant, nominal, reference, T_u=T_U, duration=0.04, discretization="euler"
        )


@pytest.mark.parametrize(
    ("models", "match"),
    [
        (lambda nominal, plant: nominal[:1], r"1 nominal models for a reference with 2 outputs"),
        (lambda nominal, plant: [nominal[0], plant], r"nominal model 1 must be SISO, got 2x2"),
    ],
)
def test_method_1_needs_one_siso_model_per_axis(case, models, match):
    _, plant, nominal, reference = case
    with pytest.raises(DimensionError, match=match):
        decoupled_feedforward(models(nominal, plant), reference, T_u=T_U, duration=0.04)


@pytest.mark.parametrize("frequency", [0.5, 17.0, 300.0])
def test_diagonal_elements_and_decoupled_plant_responses(stage_plant, frequency):
    s = 2j * np.pi * frequency
    P = _response(stage_plant, s)
    for i, element in enumerate(diagonal_elements(stage_plant)):
        np.testing.assert_allclose(_response(element, s)[0, 0], P[i, i], rtol=1e-12)
        assert element.input_labels == [stage_plant.input_labels[i]]
    np.testing.assert_allclose(
        _response(decoupled_plant(stage_plant), s),
        np.diag(np.diag(P)),
        rtol=0,
        atol=1e-10 * np.abs(P).max(),
    )


def test_diagonal_elements_need_a_square_plant():
    with pytest.raises(UnsupportedPlantError, match="square"):
        diagonal_elements((np.array([[-1.0]]), np.array([[1.0, 2.0]]), np.array([[1.0]])))
