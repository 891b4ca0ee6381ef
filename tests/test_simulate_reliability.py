"""Reliability of mrff.simulate and FeedforwardSignal (issue 11): no silent NaN, no runaway
allocation, zero strokes, float resolution of the time grid, pickling."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

import mrff
from mrff.errors import NonFiniteError, ParameterError, SimulationOverflowWarning
from mrff.reference import point_to_point
from mrff.signal import FeedforwardSignal
from mrff.simulate import (
    MEMORY_LIMIT_BYTES,
    SimulationResult,
    TrackingErrors,
    simulate,
    tracking_errors,
)

UNSTABLE = (np.array([[1.0]]), np.array([[1.0]]), np.array([[1.0]]))  # x' = x + u, 1/s


# ---- an unstable plant over a long horizon -----------------------------------------------------
def test_overflow_warns_with_the_instant_it_happens():
    """x' = x from x0 = 1: x(t) = e^t passes the largest double at t = ln(1.8e308) = 709.8 s."""
    signal = FeedforwardSignal.from_array(np.zeros(2000), T_u=0.5)
    with pytest.warns(
        SimulationOverflowWarning, match=r"overflows double precision at t = "
    ) as seen:
        result = simulate(UNSTABLE, signal, x0=[1.0])
    message = str(seen[0].message)
    instant = float(message.split("at t = ")[1].split(" s")[0])
    overflow = math.log(np.finfo(float).max)
    assert overflow <= instant <= overflow + 0.5  # the first sample past it
    assert np.all(np.isfinite(result.states[result.times < overflow]))
    with pytest.raises(NonFiniteError, match="not finite from t = 710"):
        tracking_errors(result, point_to_point(1.0, 1.0))


def test_overflow_between_samples_is_reported_at_the_intersample_instant():
    """With 4 points inside each 0.5 s hold, e^t overflows first at t = 709.8 s, an
    intersample point, before the sample instant 710 s."""
    signal = FeedforwardSignal.from_array(np.zeros(2000), T_u=0.5)
    with pytest.warns(SimulationOverflowWarning) as seen:
        simulate(UNSTABLE, signal, x0=[1.0], intersample=4)
    instant = float(str(seen[0].message).split("at t = ")[1].split(" s")[0])
    overflow = math.log(np.finfo(float).max)
    assert overflow <= instant <= overflow + 0.1 + 1e-9


def test_a_stable_long_simulation_does_not_warn(stage_plant):
    signal = FeedforwardSignal.from_array(np.ones((20_000, 2)), T_u=200e-6)
    result = simulate(stage_plant, signal)  # MRFFWarning is an error in the suite
    assert np.all(np.isfinite(result.outputs))


def test_zoh_matrices_that_overflow_are_refused():
    signal = FeedforwardSignal.from_array(np.zeros(3), T_u=1e3)
    with pytest.raises(NonFiniteError, match=r"T_u = 1000 s .* shorter T_u"):
        simulate(UNSTABLE, signal)


# ---- size guards before allocating --------------------------------------------------------------
def test_a_huge_intersample_grid_is_refused_before_allocating(stage_plant):
    signal = FeedforwardSignal.from_array(np.zeros((400, 2)), T_u=200e-6)
    # 400 x 10^6 points x (3 n + m + p + 2 = 18) x 8 bytes = 57.6 GB > 4 GiB
    with pytest.raises(ParameterError, match=r"57\.6 GB .* intersample = 1000000 .* t_eval"):
        simulate(stage_plant, signal, intersample=10**6)


def test_the_memory_limit_is_the_documented_one(stage_plant):
    """Just below the limit runs (checked by the estimate alone), just above refuses."""
    assert MEMORY_LIMIT_BYTES == 4 * 2**30
    per_point = 8 * (3 * 4 + 2 + 2 + 2)
    K = 10
    q_over = MEMORY_LIMIT_BYTES // (K * per_point) + 1
    signal = FeedforwardSignal.from_array(np.zeros((K, 2)), T_u=200e-6)
    with pytest.raises(ParameterError, match=r"4\.29 GB"):
        simulate(stage_plant, signal, intersample=int(q_over))
    assert simulate(stage_plant, signal, intersample=1000).intersample_times.size == K * 1000


# ---- zero strokes --------------------------------------------------------------------------------
def test_relative_errors_are_nan_for_an_axis_held_still(stage_plant):
    reference = point_to_point([1e-4, 0.0], 0.004)  # theta_y held at zero
    signal = FeedforwardSignal.from_array(np.full((20, 2), 1e-3), T_u=200e-6)
    errors = tracking_errors(simulate(stage_plant, signal, intersample=1), reference)
    relative = errors.relative()
    for absolute, divided in [
        (errors.frame, relative.frame),
        (errors.sample, relative.sample),
        (errors.intersample, relative.intersample),
    ]:
        assert divided[0] == absolute[0] / errors.stroke[0]
        assert np.isnan(divided[1])
        assert absolute[1] > 0.0  # the absolute error is still there, in errors
    np.testing.assert_array_equal(relative.scale, errors.stroke)
    assert errors.stroke[1] == 0.0
    both = errors.relative([0.0, 2.0])
    assert np.isnan(both.frame[0]) and both.frame[1] == errors.frame[1] / 2.0


# ---- float resolution of the time grid -----------------------------------------------------------
@pytest.mark.parametrize(("t0", "T_u"), [(1e20, 1e-3), (1e9, 200e-6), (-1e12, 1e-2)])
def test_a_grid_below_float_resolution_is_refused(t0, T_u):
    with pytest.raises(ParameterError, match=r"too small for instants near t0 .* float spacing"):
        FeedforwardSignal.from_array(np.ones(4), T_u=T_u, t0=t0)
    with pytest.raises(ParameterError, match="float spacing"):
        FeedforwardSignal(times=t0 + np.arange(4) * T_u, values=np.ones(4), T_u=T_u)


def test_a_grid_far_from_the_origin_but_resolved_is_accepted():
    """At t0 = 10^6 s doubles are 1.2e-10 s apart: 200 us is 1.7e6 spacings."""
    signal = FeedforwardSignal.from_array(np.ones(5), T_u=200e-6, t0=1e6)
    assert np.all(np.diff(signal.times) > 0)
    assert signal(signal.times[2:3])[0, 0] == 1.0
    # instants computed elsewhere, a few ulps off the grid, are snapped to it
    nudged = 1e6 + np.arange(5) * 200e-6 + 1e-10
    np.testing.assert_array_equal(
        FeedforwardSignal(times=nudged, values=np.ones(5), T_u=200e-6).times,
        nudged[0] + np.arange(5) * 200e-6,
    )


# ---- pickling (for worker processes) -------------------------------------------------------------
def _assert_same_and_read_only(original, copy):
    assert type(copy) is type(original)
    for name, value in vars(original).items():
        other = getattr(copy, name)
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(other, value)
            assert not other.flags.writeable, name
        else:
            assert other == value, name


def test_signals_results_and_errors_pickle_with_read_only_arrays(stage_plant):
    signal = FeedforwardSignal.from_array(
        np.random.default_rng(1).standard_normal((30, 2)), T_u=200e-6, samples_per_frame=2
    )
    result = simulate(stage_plant, signal, intersample=2)
    errors = tracking_errors(result, point_to_point([1e-4, 1e-4], 0.004))
    for original in (signal, result, errors, errors.relative()):
        for protocol in (2, pickle.HIGHEST_PROTOCOL):
            copy = pickle.loads(pickle.dumps(original, protocol=protocol))
            _assert_same_and_read_only(original, copy)
    again = pickle.loads(pickle.dumps(result))
    assert isinstance(again, SimulationResult)
    np.testing.assert_array_equal(again.frame_outputs, result.frame_outputs)
    assert isinstance(pickle.loads(pickle.dumps(errors)), TrackingErrors)
    copy = pickle.loads(pickle.dumps(signal))
    np.testing.assert_array_equal(copy(signal.times), signal.values)
    assert mrff.simulate(stage_plant, copy).states.shape == (31, 4)
