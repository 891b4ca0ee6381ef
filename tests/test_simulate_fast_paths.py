"""The fused, segmented simulation path (issue 12) against independent references.

``simulate`` computes states and outputs from the same chunk-sized operands
(:func:`mrff.numerics.recursion.propagate_observed`), in segments started from the last
state of the previous one, with the block boundaries from nested recursions down to a
single product, an overflow bound instead of a pass over the result, cached operators and
ZOH matrices, and the sample times written chunk by chunk. Segments, chunks and blocks are
shrunk (monkeypatched) so that short runs cross many of their boundaries, at sizes that are
not multiples of them.

References: the plain loop ``x[k+1] = Phi x[k] + Gamma u[k]`` with ``Phi, Gamma`` from
scipy's ``expm`` of the augmented matrix (not mrff.plant), ``scipy.signal.dlsim``, the
same loop in ``np.longdouble`` for drift, and ``t0 + np.arange(K + 1) * T_u`` for the
times. Tolerances are rounding bounds (``c eps`` times the magnitudes involved).
"""

from __future__ import annotations

import importlib
import math
import warnings

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import mrff.numerics.recursion as recursion
from conftest import zoh_by_expm
from mrff.errors import SimulationOverflowWarning
from mrff.numerics.recursion import propagate, propagate_observed, propagate_sequential
from mrff.signal import FeedforwardSignal
from mrff.simulate import simulate

simulate_module = importlib.import_module("mrff.simulate")

EPS = np.finfo(float).eps
T_U = 200e-6


@pytest.fixture
def tiny_pieces(monkeypatch):
    """Chunks of 1-3 blocks, segments of 400 samples (25 blocks of 16: a nested recursion
    and its short loop), half blocks from 2 blocks on, the overflow bound from 51 samples
    on, times in chunks of 7: a few hundred samples cross every kind of boundary."""
    monkeypatch.setattr(recursion, "_CHUNK_BYTES", 8 * 400)
    monkeypatch.setattr(recursion, "_SEGMENT_SAMPLES", 400)
    monkeypatch.setattr(recursion, "_EXACT_CHECK_SAMPLES", 50)
    monkeypatch.setattr(recursion, "_HALVES_FROM", 2)  # half blocks from 2 blocks on
    monkeypatch.setattr(simulate_module, "_TIMES_CHUNK", 7)


def _plant(rng, n, m, p, feedthrough):
    A = rng.standard_normal((n, n)) * 300.0
    A -= (np.max(np.linalg.eigvals(A).real) + 50.0) * np.eye(n)  # stable
    B = rng.standard_normal((n, m)) * 100.0
    C = rng.standard_normal((p, n))
    C[0, 1:] = 0.0  # a row that picks one state, as on the stage
    D = rng.standard_normal((p, m)) if feedthrough else np.zeros((p, m))
    return A, B, C, D


def _bounds(states, held, C, D, factor=64):
    """Per-column rounding bounds of the states and the outputs."""
    state_bound = factor * EPS * np.abs(states).max(axis=0)
    output_bound = (
        factor
        * EPS
        * (
            np.abs(states).max() * np.abs(C).sum(axis=1)
            + np.abs(held).max() * np.abs(D).sum(axis=1)
        )
    )
    return state_bound, output_bound


# ---- propagate_observed --------------------------------------------------------------------
@pytest.mark.usefixtures("tiny_pieces")
@pytest.mark.parametrize("block", [None, 4, 7])
@pytest.mark.parametrize("feedthrough", [False, True])
@pytest.mark.parametrize("K", [1, 6, 7, 8, 15, 16, 17, 143, 144, 145, 399, 400, 401, 1001, 2500])
def test_observed_states_and_outputs_match_the_plain_loop(K, feedthrough, block):
    rng = np.random.default_rng(K + 7 * feedthrough)
    A, B, C, D = _plant(rng, 4, 2, 3, feedthrough)
    Phi, Gamma = zoh_by_expm(A, B, T_U)
    u = rng.standard_normal((K, 2))
    x0 = rng.standard_normal(4)
    u_end = rng.standard_normal(2)
    states, outputs, finite = propagate_observed(Phi, Gamma, C, D, u, x0, u_end, block=block)
    expected = propagate_sequential(Phi, Gamma, u, x0)
    held = np.vstack([u, u_end])
    expected_outputs = expected @ C.T + held @ D.T
    state_bound, output_bound = _bounds(expected, held, C, D)
    assert finite
    assert states.shape == (K + 1, 4) and outputs.shape == (K + 1, 3)
    assert np.all(np.abs(states - expected).max(axis=0) <= state_bound)
    assert np.all(np.abs(outputs - expected_outputs).max(axis=0) <= output_bound)


def test_observed_without_samples_is_the_initial_state():
    rng = np.random.default_rng(3)
    A, B, C, D = _plant(rng, 3, 2, 2, True)
    Phi, Gamma = zoh_by_expm(A, B, T_U)
    x0, u_end = rng.standard_normal(3), rng.standard_normal(2)
    states, outputs, finite = propagate_observed(Phi, Gamma, C, D, np.zeros((0, 2)), x0, u_end)
    np.testing.assert_array_equal(states, x0[None, :])
    np.testing.assert_allclose(outputs[0], C @ x0 + D @ u_end, rtol=4 * EPS, atol=0.0)
    assert finite


@pytest.mark.usefixtures("tiny_pieces")
@pytest.mark.parametrize("K", [399, 400, 401, 799, 800, 1300])
def test_segments_observe_every_row_once_in_order(K):
    rng = np.random.default_rng(K)
    A, B, _, _ = _plant(rng, 4, 2, 2, False)
    Phi, Gamma = zoh_by_expm(A, B, T_U)
    u = rng.standard_normal((K, 2))
    x0 = rng.standard_normal(4)
    seen = []
    states = propagate(Phi, Gamma, u, x0, observe=lambda s, a, b: seen.append((a, b)))
    expected = propagate_sequential(Phi, Gamma, u, x0)
    assert np.all(np.abs(states - expected).max(axis=0) <= 64 * EPS * np.abs(expected).max(axis=0))
    rows = [row for first, stop in seen for row in range(first, stop)]
    assert rows == list(range(K + 1))


def test_deep_nesting_stays_within_a_few_eps_per_level(monkeypatch):
    """Blocks of 2 at every level: about log2(K) nested recursions; the error grows at most
    by a few eps per level, not with K."""
    monkeypatch.setattr(recursion, "_BLOCK", 2)
    monkeypatch.setattr(recursion, "_NESTED_BLOCK", 2)
    rng = np.random.default_rng(21)
    A, B, C, D = _plant(rng, 3, 1, 2, True)
    Phi, Gamma = zoh_by_expm(A, B, T_U)
    K = 3000
    u = rng.standard_normal((K, 1))
    x0 = rng.standard_normal(3)
    states, outputs, _ = propagate_observed(Phi, Gamma, C, D, u, x0, u[-1])
    expected = propagate_sequential(Phi, Gamma, u, x0)
    held = np.vstack([u, u[-1:]])
    levels = math.ceil(math.log2(K))
    state_bound, output_bound = _bounds(expected, held, C, D, factor=8 * (levels + 2))
    assert np.all(np.abs(states - expected).max(axis=0) <= state_bound)
    assert np.all(np.abs(outputs - (expected @ C.T + held @ D.T)).max(axis=0) <= output_bound)


# ---- simulate --------------------------------------------------------------------------------
@pytest.mark.usefixtures("tiny_pieces")
@pytest.mark.parametrize("after_end", ["hold", "zero"])
@pytest.mark.parametrize("K", [17, 400, 901])
def test_simulate_with_feedthrough_and_x0_matches_dlsim(K, after_end):
    rng = np.random.default_rng(50 + K)
    A, B, C, D = _plant(rng, 4, 2, 2, True)
    u = rng.standard_normal((K, 2))
    x0 = rng.standard_normal(4)
    signal = FeedforwardSignal.from_array(u, T_u=T_U, t0=0.37, after_end=after_end)
    result = simulate((A, B, C, D), signal, x0=x0)
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, D), T_U, method="zoh")
    last = u[-1:] if after_end == "hold" else np.zeros((1, 2))
    held = np.vstack([u, last])
    _, y, x = scipy.signal.dlsim((Ad, Bd, Cd, Dd, T_U), held, x0=x0)
    # dlsim's own Phi (another expm evaluation) differs by a few eps, propagated over K
    state_bound, output_bound = _bounds(x, held, C, D, factor=64 * math.sqrt(K))
    assert np.all(np.abs(result.states - x).max(axis=0) <= state_bound)
    assert np.all(np.abs(result.outputs - y).max(axis=0) <= output_bound)
    np.testing.assert_array_equal(result.times, 0.37 + np.arange(K + 1) * T_U)


@pytest.mark.usefixtures("tiny_pieces")
def test_intersample_points_across_segments_match_expm():
    rng = np.random.default_rng(8)
    A, B, C, D = _plant(rng, 3, 2, 2, True)
    K, q = 500, 3
    u = rng.standard_normal((K, 2))
    x0 = rng.standard_normal(3)
    result = simulate((A, B, C, D), FeedforwardSignal.from_array(u, T_u=T_U), x0=x0, intersample=q)
    Phi, Gamma = zoh_by_expm(A, B, T_U)
    states = propagate_sequential(Phi, Gamma, u, x0)
    expected = []
    for j in range(1, q + 1):
        Phi_j, Gamma_j = zoh_by_expm(A, B, j * T_U / (q + 1))
        expected.append(states[:-1] @ Phi_j.T + u @ Gamma_j.T)
    expected = np.stack(expected, axis=1).reshape(K * q, 3)
    scale = np.abs(states).max(axis=0) + np.abs(u).max()
    assert np.all(np.abs(result.intersample_states - expected).max(axis=0) <= 64 * EPS * scale)
    outputs = expected @ C.T + np.repeat(u, q, axis=0) @ D.T
    output_scale = scale.max() * (np.abs(C).sum(axis=1) + np.abs(D).sum(axis=1))
    assert np.all(
        np.abs(result.intersample_outputs - outputs).max(axis=0) <= 64 * EPS * output_scale
    )


@pytest.mark.parametrize("count", [1, 6, 7, 8, 14, 15, 100])
@pytest.mark.parametrize("t0", [0.0, -0.0, 0.37, -2.5, 1e4])
def test_sample_times_are_bitwise_the_uniform_grid(monkeypatch, count, t0):
    monkeypatch.setattr(simulate_module, "_TIMES_CHUNK", 7)
    times = simulate_module._sample_times(count, t0, T_U)
    np.testing.assert_array_equal(times, t0 + np.arange(count) * T_U)


# ---- the overflow bound ----------------------------------------------------------------------
@pytest.mark.usefixtures("tiny_pieces")
def test_a_huge_but_finite_trajectory_does_not_warn():
    """The bound cannot vouch for states near 1e300: the exact check runs and finds them
    finite, so no warning."""
    K = 300
    rate = math.log(1e300) / (K * 1e-3)  # x grows from 1 to about 1e300 over the signal
    signal = FeedforwardSignal.from_array(np.zeros((K, 1)), T_u=1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SimulationOverflowWarning)
        result = simulate(([[rate]], [[1.0]], [[1.0]]), signal, x0=[1.0])
    assert np.all(np.isfinite(result.states))
    np.testing.assert_allclose(result.states[-1, 0], np.exp(rate * K * 1e-3), rtol=1e-10)


@pytest.mark.usefixtures("tiny_pieces")
@pytest.mark.parametrize("K", [40, 400])  # the exact check (K <= 50) and the bound
def test_an_overflow_inside_the_blocks_warns(K):
    rate = math.log(1e300) / (0.7 * K * 1e-3)  # overflows at 70 % of the signal
    signal = FeedforwardSignal.from_array(np.ones((K, 1)), T_u=1e-3)
    with pytest.warns(SimulationOverflowWarning):
        result = simulate(([[rate]], [[1.0]], [[1.0]]), signal, x0=[1.0])
    assert not np.all(np.isfinite(result.states))


@pytest.mark.usefixtures("tiny_pieces")
def test_an_overflow_at_one_row_inside_a_block_warns_at_its_instant():
    """Phi = expm(-1000) = 0 exactly: x[k+1] = Gamma u[k], so one huge input overflows one
    row inside a block while every block boundary and the last rows stay finite; only the
    bound (not a check of the boundaries or of the end) can see it."""
    K = 400
    u = np.ones((K, 1))
    u[100] = 1e300  # row 101: inside the block of rows 96..111 (L = 16)
    signal = FeedforwardSignal.from_array(u, T_u=1e-3)
    with pytest.warns(SimulationOverflowWarning, match=r"t = 0\.101 s"):
        result = simulate(([[-1e6]], [[1e16]], [[1.0]]), signal)
    assert np.isinf(result.states[101, 0])
    assert np.all(np.isfinite(np.delete(result.states[:, 0], 101)))


# ---- caches ------------------------------------------------------------------------------------
def test_cached_operators_give_bitwise_the_same_states():
    rng = np.random.default_rng(4)
    A, B, _, _ = _plant(rng, 4, 2, 2, False)
    Phi, Gamma = zoh_by_expm(A, B, T_U)
    u = rng.standard_normal((5000, 2))
    recursion._CACHE.clear()
    built = propagate(Phi, Gamma, u, np.zeros(4))
    cached = propagate(Phi, Gamma, u, np.zeros(4))
    np.testing.assert_array_equal(cached, built)


def test_changing_the_matrices_in_place_is_not_hidden_by_the_caches():
    rng = np.random.default_rng(5)
    A, B, C, D = _plant(rng, 3, 1, 2, False)
    Phi, Gamma = zoh_by_expm(A, B, T_U)
    u = rng.standard_normal((700, 1))
    propagate(Phi, Gamma, u, np.ones(3))
    Phi *= 0.5  # the caller's array changes in place: the cache is keyed by its bytes
    expected = propagate_sequential(Phi, Gamma, u, np.ones(3))
    scale = np.abs(expected).max(axis=0)
    assert np.all(
        np.abs(propagate(Phi, Gamma, u, np.ones(3)) - expected).max(axis=0) <= 64 * EPS * scale
    )
    # C and D are kept by the operator cache: a change after the call must not leak into
    # the entry of the old numbers
    C_before = C.copy()
    propagate_observed(Phi, Gamma, C, D, u, np.ones(3), u[-1])
    C *= 3.0  # the array the entry of C_before was built from
    _, outputs, _ = propagate_observed(Phi, Gamma, C_before, D, u, np.ones(3), u[-1])
    output_bound = _bounds(expected, u, C, D)[1]
    assert np.all(np.abs(outputs - expected @ C_before.T).max(axis=0) <= output_bound)
    signal = FeedforwardSignal.from_array(u, T_u=T_U)
    plant = (A, B, C, D)
    simulate(plant, signal)
    A *= 2.0  # the same tuple, other numbers: a new ZOH
    Phi2, Gamma2 = zoh_by_expm(A, B, T_U)
    expected = propagate_sequential(Phi2, Gamma2, u, np.zeros(3))
    scale = np.abs(expected).max(axis=0)
    assert np.all(np.abs(simulate(plant, signal).states - expected).max(axis=0) <= 64 * EPS * scale)


# ---- no drift across segments ----------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.skipif(
    np.finfo(np.longdouble).eps >= 1e-18, reason="needs an extended-precision np.longdouble"
)
def test_no_drift_across_many_segments(monkeypatch):
    """An undamped 50 Hz mode over 3x10^4 samples in segments of 1024 (each started from
    the last state of the one before): the error stays at most 3x the plain double loop's
    (~sqrt(K) eps) plus 64 eps, as without segments (test_recursion)."""
    monkeypatch.setattr(recursion, "_SEGMENT_SAMPLES", 1024)
    omega = 2 * np.pi * 50.0
    A = np.array([[0.0, 1.0], [-(omega**2), 0.0]])
    B = np.array([[0.0], [1.0]])
    Phi, Gamma = zoh_by_expm(A, B, T_U)
    K = 30_000
    rng = np.random.default_rng(11)
    u = rng.standard_normal((K, 1))
    x0 = rng.standard_normal(2)
    P, G, inputs = Phi.astype(np.longdouble), Gamma.astype(np.longdouble), u.astype(np.longdouble)
    exact = np.empty((K + 1, 2), dtype=np.longdouble)
    exact[0] = x0
    for k in range(K):
        exact[k + 1] = P @ exact[k] + G @ inputs[k]
    scale = np.abs(exact).max(axis=0).astype(float)

    def error(states):
        return float((np.abs(states - exact).astype(float) / scale).max())

    plain = error(propagate_sequential(Phi, Gamma, u, x0))
    C, D = np.eye(2), np.zeros((2, 1))
    states, outputs, _ = propagate_observed(Phi, Gamma, C, D, u, x0, u[-1])
    assert error(states) <= 3.0 * plain + 64 * EPS
    assert error(outputs) <= 3.0 * plain + 64 * EPS


def test_clear_memos_forgets_the_simulation_caches():
    from mrff.numerics.staircase import clear_memos

    rng = np.random.default_rng(9)
    A, B, C, D = _plant(rng, 3, 1, 2, False)
    simulate((A, B, C, D), FeedforwardSignal.from_array(rng.standard_normal((50, 1)), T_u=T_U))
    assert len(recursion._CACHE) and len(simulate_module._ZOH_CACHE)
    clear_memos()
    assert not len(recursion._CACHE) and not len(simulate_module._ZOH_CACHE)
