"""The chunked, in-place hot paths (issue 12) against independent references.

Chunk sizes are shrunk (monkeypatched) so that a few dozen frames or samples cross many
chunk boundaries: sizes that are not a multiple of the chunk, one frame, exactly one chunk.
References: one ``scipy.linalg.solve`` of eq. (44) over all frames, the plain loop
``x[k+1] = Phi x[k] + Gamma u[k]`` with ``Phi, Gamma`` from scipy's ``expm`` of the
augmented matrix, scipy's PPoly. Tolerances are rounding bounds (``c n eps`` times the
relevant magnitudes), not measured numbers.
"""

from __future__ import annotations

import importlib
import threading
import warnings

import numpy as np
import pytest
import scipy.interpolate
import scipy.linalg
from threadpoolctl import threadpool_info, threadpool_limits

import mrff.multirate as multirate
import mrff.numerics.recursion as recursion
from conftest import random_stable_matrix, zoh_by_expm
from mrff.errors import IllConditionedWarning
from mrff.multirate import MultirateFeedforward, _krylov
from mrff.numerics.recursion import one_blas_thread, propagate, propagate_sequential
from mrff.numerics.staircase import balance
from mrff.reference import point_to_point
from mrff.signal import FeedforwardSignal
from mrff.simulate import simulate
from mrff.state_trajectory import state_trajectory

EPS = np.finfo(float).eps
T_U = 200e-6


@pytest.fixture(scope="module")
def move():
    return point_to_point([1e-4, 1e-4], 0.02, names=["x_m", "theta_y"])


@pytest.fixture
def small_chunks(monkeypatch):
    """Chunks of a few frames / samples, so short runs cross many chunk boundaries."""
    monkeypatch.setattr(multirate, "_CHUNK_BYTES", 8 * 7 * 24)  # 7 frames of the stage
    monkeypatch.setattr(recursion, "_CHUNK_BYTES", 8 * 3 * 16 * 6)  # 3 blocks of L = 16
    module = importlib.import_module("mrff.state_trajectory")
    monkeypatch.setattr(module, "_VANDERMONDE_ROWS", 5)
    monkeypatch.setattr(module, "_VANDERMONDE_MIN_RUN", 1)


def _one_solve(design, trajectory, signal, frames):
    """Eq. (44) for all frames in one scipy solve with the lifted B, and its right side."""
    first = round((signal.times[0] - trajectory.reference.start) / design.T_f)
    instants = trajectory.reference.start + np.arange(first, first + frames + 1) * design.T_f
    desired = trajectory(instants)
    right = desired[1:] - desired[:-1] @ design.A.T
    right[0] = desired[1]
    return scipy.linalg.solve(design.B, right.T).T, right, desired


@pytest.mark.usefixtures("small_chunks")
@pytest.mark.parametrize("frames", [1, 6, 7, 8, 20, 21, 53])
@pytest.mark.parametrize("indices", [(2, 2), (1, 3), (4, 0)])
def test_chunked_input_is_a_backward_stable_solve_across_chunks(stage_plant, move, frames, indices):
    trajectory = state_trajectory(stage_plant, move)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)  # (4, 0): inputs cancel
        design = MultirateFeedforward(stage_plant, T_u=T_U, indices=indices)
        signal = design.input(trajectory, duration=frames * design.T_f)
    assert signal.n_samples == frames * design.samples_per_frame
    lifted = design.lift(signal)
    reference, right, desired = _one_solve(design, trajectory, signal, frames)
    n = design.n_states
    # backward stability: the residual of every frame is round-off of |B| |u| plus that
    # of forming r = x_d[i+1] - A x_d[i] (in another order than here)
    residual = np.abs(lifted @ design.B.T - right)
    formed = np.abs(desired[1:]) + np.abs(desired[:-1]) @ np.abs(design.A).T
    formed[0] = np.abs(desired[1])
    scale = np.abs(lifted) @ np.abs(design.B).T + formed
    assert np.all(residual <= 8 * n * EPS * scale)
    # and the same solution as one LU solve, within cond(B) round-offs of |u|
    bound = 8 * n * EPS * design.condition_number * np.abs(reference).max(axis=0)
    assert np.all(np.abs(lifted - reference).max(axis=0) <= bound)
    # the unlift put every lifted value in its hold slots (eq. 47)
    np.testing.assert_array_equal(design.unlift(lifted, start=signal.start).values, signal.values)


def test_chunked_input_matches_one_chunk_bitwise(stage_plant, move, monkeypatch):
    design = MultirateFeedforward(stage_plant, T_u=T_U)
    trajectory = state_trajectory(stage_plant, move)
    whole = design.input(trajectory, duration=0.05)
    monkeypatch.setattr(multirate, "_CHUNK_BYTES", 8 * 5 * 24)
    chunked = design.input(trajectory, duration=0.05)
    np.testing.assert_array_equal(chunked.values, whole.values)
    np.testing.assert_array_equal(chunked.times, whole.times)


class _Wrapped:
    """A duck-typed state trajectory (not a StateTrajectory): the general path."""

    def __init__(self, trajectory):
        self._trajectory = trajectory
        self.plant, self.reference, self.start = (
            trajectory.plant,
            trajectory.reference,
            trajectory.start,
        )

    def __call__(self, t, derivative=0):
        return self._trajectory(t, derivative)


@pytest.mark.usefixtures("small_chunks")
def test_duck_typed_trajectory_gives_the_same_feedforward(stage_plant, move):
    design = MultirateFeedforward(stage_plant, T_u=T_U)
    trajectory = state_trajectory(stage_plant, move)
    own = design.input(trajectory, duration=0.03)
    wrapped = design.input(_Wrapped(trajectory), duration=0.03)
    # the same equations; mrff's own trajectory solves its steady tail once and copies it
    # (another rounding of the same backward-stable solve), a duck type solves every frame
    bound = 8 * design.n_states * EPS * design.condition_number * np.abs(own.values).max()
    np.testing.assert_allclose(wrapped.values, own.values, rtol=0, atol=bound)
    np.testing.assert_array_equal(wrapped.times, own.times)


@pytest.mark.usefixtures("small_chunks")
@pytest.mark.parametrize("frames", [1, 49, 50, 51, 52, 60, 123])
def test_steady_tail_copy_equals_solving_every_frame(stage_plant, move, frames):
    # the move ends at frame 50 of T_f = 400 us: durations before, at and after it
    design = MultirateFeedforward(stage_plant, T_u=T_U)
    trajectory = state_trajectory(stage_plant, move)
    own = design.input(trajectory, duration=frames * design.T_f)
    every = design.input(_Wrapped(trajectory), duration=frames * design.T_f)
    bound = 8 * design.n_states * EPS * design.condition_number * np.abs(own.values).max()
    np.testing.assert_allclose(own.values, every.values, rtol=0, atol=bound)
    tail = own.values.reshape(frames, -1)[51:]
    assert np.all(tail == tail[:1])  # the steady tail is one frame, repeated


@pytest.mark.usefixtures("small_chunks")
def test_blocked_amplification_check_still_warns(stage_plant, move):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)  # cond(B) 1.2e10
        design = MultirateFeedforward(stage_plant, T_u=T_U, indices=(0, 4))
    trajectory = state_trajectory(stage_plant, move)
    with pytest.warns(IllConditionedWarning, match="cancel each other"):
        design.input(trajectory, duration=0.03)


# ---- the block recursion and simulate ---------------------------------------------------
def _plant(rng, n, m, p, feedthrough):
    A = random_stable_matrix(rng, n) * 300.0
    B, C = rng.standard_normal((n, m)), rng.standard_normal((p, n))
    D = rng.standard_normal((p, m)) if feedthrough else np.zeros((p, m))
    return A, B, C, D


@pytest.mark.usefixtures("small_chunks")
@pytest.mark.parametrize("K", [1, 15, 16, 17, 47, 48, 49, 200, 1001])
def test_chunked_propagate_matches_the_plain_loop_and_observes_every_row_once(K):
    rng = np.random.default_rng(K)
    A, B, _, _ = _plant(rng, 4, 2, 2, False)
    Phi, Gamma = zoh_by_expm(A, B, T_U)
    u = rng.standard_normal((K, 2))
    x0 = rng.standard_normal(4)
    seen = []
    states = propagate(Phi, Gamma, u, x0, observe=lambda s, a, b: seen.append((a, b)))
    expected = propagate_sequential(Phi, Gamma, u, x0)
    scale = np.abs(expected).max(axis=0)
    assert np.all(np.abs(states - expected).max(axis=0) <= 64 * EPS * scale)
    rows = [row for first, stop in seen for row in range(first, stop)]
    assert rows == list(range(K + 1))


@pytest.mark.usefixtures("small_chunks")
@pytest.mark.parametrize("after_end", ["hold", "zero"])
@pytest.mark.parametrize("feedthrough", [False, True])
@pytest.mark.parametrize("K", [1, 17, 95, 301])
def test_simulate_outputs_per_chunk_match_an_independent_loop(K, feedthrough, after_end):
    import control

    rng = np.random.default_rng(100 + K)
    A, B, C, D = _plant(rng, 4, 2, 3, feedthrough)
    values = rng.standard_normal((K, 2))
    signal = FeedforwardSignal.from_array(values, T_u=T_U, after_end=after_end)
    result = simulate(control.ss(A, B, C, D), signal)
    Phi, Gamma = zoh_by_expm(A, B, T_U)
    states = propagate_sequential(Phi, Gamma, values, np.zeros(4))
    last = values[-1:] if after_end == "hold" else np.zeros((1, 2))  # the input at t_K
    held = np.vstack([values, last])
    outputs = states @ C.T + held @ D.T
    state_scale = np.abs(states).max(axis=0)
    assert np.all(np.abs(result.states - states).max(axis=0) <= 64 * EPS * state_scale)
    output_scale = np.abs(states).max() * np.abs(C).sum(axis=1) + np.abs(D).sum(axis=1)
    assert np.all(np.abs(result.outputs - outputs).max(axis=0) <= 64 * EPS * output_scale)
    np.testing.assert_array_equal(result.times, signal.times[0] + np.arange(K + 1) * T_U)


def test_simulate_still_warns_on_overflow_with_the_chunked_check():
    import control

    from mrff.errors import SimulationOverflowWarning

    A = np.array([[2000.0]])
    signal = FeedforwardSignal.from_array(np.ones((400_000, 1)), T_u=1e-3)
    with pytest.warns(SimulationOverflowWarning):
        simulate(control.ss(A, [[1.0]], [[1.0]], 0), signal)


# ---- x_d by Vandermonde products -----------------------------------------------------------
@pytest.mark.usefixtures("small_chunks")
@pytest.mark.parametrize("derivative", [0, 1])
def test_vandermonde_pieces_match_ppoly_within_the_horner_bound(stage_plant, move, derivative):
    trajectory = state_trajectory(stage_plant, move)
    polynomial = trajectory._poly_derivative if derivative else trajectory._poly
    breaks = polynomial.x
    t = np.sort(np.concatenate([np.linspace(0.0, 0.02, 233, endpoint=False), breaks[1:-1], [0.0]]))
    values = trajectory(t, derivative=derivative)
    expected = polynomial(t)
    # |error| <= 4 (d + 1) eps sum_q |c_q| tau^q, for both evaluations
    magnitude = scipy.interpolate.PPoly(np.abs(polynomial.c), breaks)(t)
    degree = polynomial.c.shape[0] - 1
    assert np.all(np.abs(values - expected) <= 8 * (degree + 1) * EPS * magnitude + 1e-300)
    single = trajectory(t[7:8], derivative=derivative)
    np.testing.assert_allclose(single, expected[7:8], rtol=8 * (degree + 1) * EPS, atol=0)


# ---- the design ------------------------------------------------------------------------------
def test_krylov_cut_at_the_indices_equals_the_leading_columns():
    rng = np.random.default_rng(5)
    A, B = random_stable_matrix(rng, 9), rng.standard_normal((9, 3))
    balanced = balance(A, B, np.eye(9))
    full = _krylov(balanced.A, balanced.B)
    cut = _krylov(balanced.A, balanced.B, (4, 0, 5))
    for basis, depth, whole in zip(cut, (4, 0, 5), full, strict=True):
        np.testing.assert_array_equal(basis, whole[:, :depth])
    np.testing.assert_allclose(full[0].T @ full[0], np.eye(full[0].shape[1]), atol=64 * 9 * EPS)


# ---- BLAS threads ----------------------------------------------------------------------------
def _blas_threads():
    return [info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"]


def test_one_blas_thread_limits_and_restores_nested_and_from_threads(stage_plant):
    signal = FeedforwardSignal.from_array(np.ones((1000, 2)), T_u=T_U)
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        with one_blas_thread():
            assert set(_blas_threads()) <= {1}
            with one_blas_thread():  # nested: the inner exit keeps the limit
                pass
            assert set(_blas_threads()) <= {1}
        assert _blas_threads() == before
        barrier = threading.Barrier(4)
        errors = []

        def work():
            # overlapping calls from several threads: the first in saves, the last out
            # restores (what OpenBLAS reports inside a worker thread is its own business)
            try:
                with one_blas_thread():
                    barrier.wait(timeout=10)
                    simulate(stage_plant, signal)
            except Exception as exc:
                errors.append(exc)

        workers = [threading.Thread(target=work) for _ in range(4)]
        for worker in workers:
            worker.start()
        for worker in workers:
            worker.join()
        assert not errors
        assert _blas_threads() == before


def test_results_do_not_depend_on_the_users_blas_threads(stage_plant, move):
    trajectory = state_trajectory(stage_plant, move)
    results = []
    for limit in (1, 2, None):
        with threadpool_limits(limits=limit, user_api="blas"):
            design = MultirateFeedforward(stage_plant, T_u=T_U)
            signal = design.input(trajectory, duration=0.04)
            results.append((signal.values, simulate(stage_plant, signal).states))
    for values, states in results[1:]:
        np.testing.assert_array_equal(values, results[0][0])
        np.testing.assert_array_equal(states, results[0][1])


# ---- balancing: the bincount Laplacian and the exponent cache against np.add.at ----------
def _reference_laplacian(row, column, weight, size):
    laplacian = np.zeros((size, size))
    np.add.at(laplacian, (row, row), weight)
    np.add.at(laplacian, (column, column), weight)
    np.add.at(laplacian, (row, column), -weight)
    np.add.at(laplacian, (column, row), -weight)
    return laplacian


def _reference_exponents(A, B, C):
    """balance's exponents the straightforward way: np.add.at sums, no cache."""
    from mrff.numerics import staircase

    n, m = B.shape
    size = n + m + C.shape[0]
    row, column, log = staircase._entry_graph(A, B, C)
    if not row.size:
        return np.zeros(size)
    kept = log >= log.max() - staircase._START_RANGE
    rhs = np.zeros(size)
    np.add.at(rhs, row[kept], log[kept])
    np.add.at(rhs, column[kept], -log[kept])
    laplacian = _reference_laplacian(row[kept], column[kept], np.ones(kept.sum()), size)
    start = scipy.linalg.lstsq(laplacian, rhs, lapack_driver="gelsd")[0]
    start = np.clip(start, -staircase._START_LIMIT, staircase._START_LIMIT)
    row, column, log = staircase._with_virtual_entries(row, column, log, start, A, B, C)
    factor, mu = 2.0 * np.log(2.0), staircase._PROXIMAL_WEIGHT

    def objective(x):
        exponent = factor * (log + x[column] - x[row])
        weights = np.exp(exponent - exponent.max())
        value = exponent.max() + np.log(weights.sum()) + mu * float(np.sum((x - start) ** 2))
        return value, weights / weights.sum()

    x = start.copy()
    value, probability = objective(x)
    for _ in range(staircase._NEWTON_STEPS):
        mean = np.zeros(size)
        np.add.at(mean, column, probability)
        np.add.at(mean, row, -probability)
        gradient = factor * mean + 2.0 * mu * (x - start)
        hessian = factor**2 * (
            _reference_laplacian(row, column, probability, size) - np.outer(mean, mean)
        )
        hessian[np.diag_indices(size)] += 2.0 * mu
        direction = -np.linalg.solve(hessian, gradient)
        decrement = -float(gradient @ direction)
        if decrement <= 1e-14 or np.abs(direction).max() <= 1e-9:
            break
        step = 1.0
        while step > 1e-10:
            trial_value, trial_probability = objective(x + step * direction)
            if trial_value <= value - 0.25 * step * decrement:
                break
            step *= 0.5
        else:
            break
        x, value, probability = x + step * direction, trial_value, trial_probability
    exponents = np.round(x)
    exponents[~np.isfinite(exponents)] = 0.0
    return np.clip(exponents, -staircase._EXPONENT_LIMIT, staircase._EXPONENT_LIMIT)


def _random_sparse_plant(rng):
    n = int(rng.integers(2, 13))
    m = int(rng.integers(1, min(n, 3) + 1))

    def sparse(shape, density):
        matrix = rng.standard_normal(shape) * 10.0 ** rng.uniform(-6.0, 6.0, shape)
        matrix[rng.random(shape) > density] = 0.0
        return matrix

    return sparse((n, n), 0.4), sparse((n, m), 0.6), sparse((m, n), 0.6)


def _published_matrices():
    import mrff.models

    for model in mrff.models.PUBLISHED_PLANTS.values():
        plant = model.plant() if hasattr(model, "plant") else model
        yield tuple(np.asarray(matrix, dtype=float) for matrix in (plant.A, plant.B, plant.C))


def test_balance_exponents_equal_the_add_at_reference():
    from mrff.numerics import staircase

    rng = np.random.default_rng(20261216)
    cases = [_random_sparse_plant(rng) for _ in range(25)] + list(_published_matrices())
    for A, B, C in cases:
        expected = _reference_exponents(A, B, C)
        for _ in range(2):  # computed, then from the cache
            balanced = balance(A, B, C)
            got = np.concatenate([balanced.state, balanced.inputs, balanced.outputs])
            np.testing.assert_array_equal(got, expected)
            balanced.state[:] = 99.0  # the caller's arrays are its own: the cache is not hit
        staircase._EXPONENT_CACHE.clear()


def test_bincount_laplacian_is_bitwise_the_add_at_sum():
    from mrff.numerics import staircase

    rng = np.random.default_rng(3)
    size = 9
    row, column = rng.integers(0, size, 200), rng.integers(0, size, 200)
    weight = rng.standard_normal(200) * 10.0 ** rng.uniform(-8, 8, 200)
    np.testing.assert_array_equal(
        staircase._laplacian(row, column, weight, size),
        _reference_laplacian(row, column, weight, size),
    )
    expected = np.zeros(size)
    np.add.at(expected, row, weight)
    np.add.at(expected, column, -weight)
    np.testing.assert_array_equal(staircase._node_sums(row, column, weight, size), expected)
