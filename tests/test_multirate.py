"""Tests of mrff.multirate: lifting, admissible indices, perfect tracking at frame instants."""

from __future__ import annotations

import contextlib
import math
import warnings

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from conftest import random_stable_matrix
from mrff.errors import (
    DimensionError,
    FrameError,
    IllConditionedWarning,
    InadmissibleIndicesError,
    MRFFTypeError,
    NonFiniteError,
    ParameterError,
    RealizationMismatchError,
    UnsupportedPlantError,
)
from mrff.multirate import MultirateFeedforward, admissible_indices
from mrff.plant import balanced_realization, plant_matrices
from mrff.reference import Reference, point_to_point
from mrff.signal import FeedforwardSignal
from mrff.simulate import simulate, tracking_errors
from mrff.state_trajectory import state_trajectory

T_U = 200e-6
STAGE_CHOICES = {(2, 2), (1, 3), (3, 1), (4, 0), (0, 4)}


# ---- stand-ins for the state trajectory (exact by construction) ----------
class PhysicalStageTrajectory:
    """x_d of the stage from q = C_out^-1 y_d: (q1, q1', q2, q2'), optionally mapped by T."""

    def __init__(self, stage, plant, reference, transform=None, start=None):
        self.plant = plant
        self.reference = reference
        self.start = reference.start if start is None else start
        self._inverse_output = np.linalg.inv(stage.output_matrix)  # 2 x 2, exact enough
        self._transform = transform

    def __call__(self, t, derivative=0):
        q = self.reference(t, derivative) @ self._inverse_output.T
        dq = self.reference(t, derivative + 1) @ self._inverse_output.T
        x = np.column_stack([q[:, 0], dq[:, 0], q[:, 1], dq[:, 1]])
        return x if self._transform is None else x @ np.asarray(self._transform).T


@pytest.fixture(scope="module")
def reference():
    return point_to_point([100e-6, 100e-6], 0.02, names=["x_m", "theta_y"])


@pytest.fixture(scope="module")
def balanced(stage_plant):
    return balanced_realization(stage_plant)


def lifted_B_by_scipy(A, B, indices, T_u):
    """The lifted B of the module convention, from scipy's ZOH at each sub-interval."""
    N = max(indices)
    columns = []
    for l, sigma in enumerate(indices):
        if sigma == 0:
            continue
        Ad, Bd, *_ = scipy.signal.cont2discrete(
            (A, B[:, [l]], np.eye(A.shape[0]), np.zeros((A.shape[0], 1))),
            (N // sigma) * T_u,
            method="zoh",
        )
        columns += [np.linalg.matrix_power(Ad, sigma - 1 - j) @ Bd for j in range(sigma)]
    return np.hstack(columns)


def design(plant, *, indices=None):
    ff = MultirateFeedforward(plant, T_u=T_U, indices=indices)
    return ff


# ---- lifting ----------
def test_stage_22_is_eq_53(stage_plant):
    ff = MultirateFeedforward(stage_plant, T_u=T_U, indices=(2, 2))
    A, B, C, D = plant_matrices(stage_plant)
    As, Bs, *_ = scipy.signal.cont2discrete((A, B, C, D), T_U, method="zoh")
    expected = np.column_stack([As @ Bs[:, 0], Bs[:, 0], As @ Bs[:, 1], Bs[:, 1]])  # eq. (53)
    np.testing.assert_allclose(ff.B, expected, rtol=1e-12, atol=1e-14 * np.abs(expected).max())
    np.testing.assert_allclose(ff.A, np.linalg.matrix_power(As, 2), rtol=1e-12, atol=1e-13)
    assert ff.T_f == pytest.approx(2 * T_U, rel=1e-15)
    assert ff.samples_per_frame == 2
    assert ff.indices == (2, 2)
    assert ff.condition_number == pytest.approx(np.linalg.cond(ff.B), rel=1e-8)


def test_siso_is_eqs_29_30():
    rng = np.random.default_rng(0)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6000.0, -1100.0, -60.0]])
    b = np.array([[0.0], [0.0], [1.0]])
    c = rng.standard_normal((1, 3))
    ff = MultirateFeedforward((A, b, c), T_u=1e-3)
    assert ff.indices == (3,)
    As, bs, *_ = scipy.signal.cont2discrete((A, b, c, np.zeros((1, 1))), 1e-3, method="zoh")
    expected = np.column_stack([np.linalg.matrix_power(As, 2) @ bs, As @ bs, bs])  # eq. (30)
    np.testing.assert_allclose(ff.B, expected, rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(ff.A, np.linalg.matrix_power(As, 3), rtol=1e-11, atol=1e-14)


@pytest.mark.parametrize("indices", sorted(STAGE_CHOICES))
def test_every_hold_pattern_matches_scipy(stage_plant, indices):
    with _maybe_warns(indices, "physical"):
        ff = MultirateFeedforward(stage_plant, T_u=T_U, indices=indices)
    A, B, _, _ = plant_matrices(stage_plant)
    expected = lifted_B_by_scipy(A, B, indices, T_U)
    np.testing.assert_allclose(ff.B, expected, rtol=1e-11, atol=1e-13 * np.abs(expected).max())


@pytest.mark.parametrize("indices", sorted(STAGE_CHOICES))
def test_lifted_model_reproduces_simulate_over_one_frame(stage_plant, balanced, indices):
    rng = np.random.default_rng(1)
    for name, plant in (("physical", stage_plant), ("balanced", balanced.plant)):
        with _maybe_warns(indices, name):
            ff = MultirateFeedforward(plant, T_u=T_U, indices=indices)
        x0 = rng.standard_normal(4) * 1e-4
        lifted = rng.standard_normal((1, 4))
        signal = ff.unlift(lifted, start=0.1)
        result = simulate(plant, signal, x0=x0)
        expected = ff.A @ x0 + ff.B @ lifted[0]
        np.testing.assert_allclose(
            result.states[-1], expected, rtol=0, atol=1e-13 * np.abs(expected).max()
        )
        np.testing.assert_array_equal(ff.lift(signal), lifted)


def test_hold_pattern_of_31_holds_input_2_over_the_frame(stage_plant):
    ff = MultirateFeedforward(stage_plant, T_u=T_U, indices=(3, 1))
    lifted = np.array([[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]])
    signal = ff.unlift(lifted, start=0.0)
    expected = np.array([[1, 4], [2, 4], [3, 4], [5, 8], [6, 8], [7, 8]], dtype=float)
    np.testing.assert_array_equal(signal.values, expected)
    assert signal.samples_per_frame == 3
    assert signal.input_names == ("f_x", "tau_y")
    ff40 = MultirateFeedforward(stage_plant, T_u=T_U, indices=(4, 0))
    signal40 = ff40.unlift(lifted, start=0.0)
    np.testing.assert_array_equal(signal40.values[:, 1], 0.0)  # sigma_2 = 0: input unused
    np.testing.assert_array_equal(signal40.values[:4, 0], [1, 2, 3, 4])


def test_hold_rule_refuses_sub_intervals_off_the_grid():
    # n = 5, two inputs: (3, 2) has N = 3, and 3 T_u / 2 is not a whole number of T_u
    rng = np.random.default_rng(2)
    A = 300.0 * rng.standard_normal((5, 5)) - 1200.0 * np.eye(5)
    B = rng.standard_normal((5, 2))
    C = rng.standard_normal((2, 5))
    with pytest.raises(FrameError, match="whole number of T_u"):
        MultirateFeedforward((A, B, C), T_u=1e-3, indices=(3, 2))
    choices = {c.indices for c in admissible_indices((A, B, C), T_u=1e-3)}
    assert (3, 2) not in choices and (2, 3) not in choices
    assert {(4, 1), (1, 4), (5, 0), (0, 5)} <= choices


# ---- admissible indices ---------------------------------------------------------------
def test_stage_admissible_indices_and_pick(stage_plant, balanced):
    for plant, bounds in ((stage_plant, (1e5, 1e6)), (balanced.plant, (1e2, 1e4))):
        choices = admissible_indices(plant, T_u=T_U)
        assert {c.indices for c in choices} == STAGE_CHOICES
        assert choices[0].indices == (2, 2)
        assert bounds[0] < choices[0].condition_number < bounds[1]
        # all inputs used first, each group by condition number
        keys = [(0 in c.indices, c.condition_number) for c in choices]
        assert keys == sorted(keys)
        A, B, _, _ = plant_matrices(plant)
        for choice in choices:
            independent = np.linalg.cond(lifted_B_by_scipy(A, B, choice.indices, T_U))
            assert choice.condition_number == pytest.approx(independent, rel=1e-6)
            assert choice.samples_per_frame == max(choice.indices)
        assert design(plant).indices == (2, 2)  # default pick; no warning (warnings are errors)


def test_choices_that_leave_an_input_unused_come_last():
    rng = np.random.default_rng(11)
    A = random_stable_matrix(rng, 6)
    plant = (A, rng.standard_normal((6, 3)), rng.standard_normal((3, 6)))
    choices = admissible_indices(plant, T_u=0.05)
    unused = [0 in c.indices for c in choices]
    assert unused == sorted(unused) and not unused[0] and any(unused)
    assert all(sigma >= 1 for sigma in MultirateFeedforward(plant, T_u=0.05).indices)


def test_dependent_selection_is_not_admissible():
    # input 2 drives only x_2, and A x_2 = 0: {b_2, A b_2} is dependent
    A = np.array([[-1.0, 0.0], [0.0, 0.0]])
    B = np.array([[1.0, 0.0], [0.0, 1.0]])
    choices = {c.indices for c in admissible_indices((A, B, np.eye(2)), T_u=1e-2)}
    assert (0, 2) not in choices
    assert (1, 1) in choices and (2, 0) not in choices  # A b_1 = -b_1: dependent too
    with pytest.raises(InadmissibleIndicesError, match="dependent"):
        MultirateFeedforward((A, B, np.eye(2)), T_u=1e-2, indices=(0, 2))


def test_ill_conditioned_choice_warns_with_its_condition_number(stage_plant):
    with pytest.warns(IllConditionedWarning, match=r"condition number 1\.2e\+10"):
        ff = MultirateFeedforward(stage_plant, T_u=T_U, indices=(0, 4))
    assert ff.condition_number > 1e10


def _maybe_warns(indices, realization):
    if indices == (0, 4) and realization == "physical":
        return pytest.warns(IllConditionedWarning)
    return contextlib.nullcontext()


# ---- perfect tracking ----------
def _frame_tolerance(ff, errors):
    """1e-12 of the stroke when cond <= 1e6 (the issue's bound); otherwise round-off of
    the motion's own size, cond * eps relative to the largest excursion."""
    if ff.condition_number <= 1e6:
        return 1e-12
    return 1e-15 * ff.condition_number * max(1.0, float(np.max(errors.relative().sample)))


@pytest.mark.parametrize("indices", sorted(STAGE_CHOICES))
@pytest.mark.parametrize("realization", ["physical", "balanced"])
def test_stage_tracks_perfectly_at_frame_instants(
    stage_plant, balanced, reference, indices, realization
):
    """Every admissible choice meets the frame instants to 1e-12 of the stroke, or mrff
    says, with an IllConditionedWarning, that it cannot (never a silently wrong answer)."""
    design_plant = stage_plant if realization == "physical" else balanced.plant
    other_plant = balanced.plant if realization == "physical" else stage_plant
    xd = state_trajectory(design_plant, reference)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", IllConditionedWarning)
        ff = MultirateFeedforward(design_plant, T_u=T_U, indices=indices)
        signal = ff.input(xd, duration=0.04)
    warned = [w for w in caught if issubclass(w.category, IllConditionedWarning)]
    result = simulate(other_plant, signal, intersample=3)  # another realization
    errors = tracking_errors(result, reference)
    relative = errors.relative()
    if not warned:
        assert np.all(relative.frame <= 1e-12), (ff.condition_number, relative)
    else:  # the warning's estimate is the right order of magnitude
        assert np.all(relative.frame <= 1e-6), relative
    if indices == (2, 2):
        assert not warned and np.all(relative.frame <= 1e-12)
    # between frames the error is not zero: PTC is a frame-instant property
    assert np.all(relative.intersample > 1e3 * relative.frame)
    assert result.times[-1] >= reference.start + 0.04 - 1e-12


def test_stage_with_the_physical_stand_in(stage, stage_plant, balanced, reference):
    """Independent of the state-trajectory module: x_d from q = C_out^-1 y_d."""
    for plant, transform, other in (
        (stage_plant, None, balanced.plant),
        (balanced.plant, balanced.transform, stage_plant),
    ):
        xd = PhysicalStageTrajectory(stage, plant, reference, transform)
        ff = MultirateFeedforward(plant, T_u=T_U)
        result = simulate(other, ff.input(xd, duration=0.03))
        relative = tracking_errors(result, reference).relative()
        assert np.all(relative.frame <= 1e-12), relative


def chain_plant(rng, lengths):
    """Chains of integrators z_i, z_i', ..., z_i^(k_i - 1) with stable last rows and a
    random coupling; y = M z. No zeros (minimum phase), x_d known exactly from z."""
    n = sum(lengths)
    m = len(lengths)
    A = np.zeros((n, n))
    ends, starts = [], []
    position = 0
    for k in lengths:
        A[position : position + k - 1, position + 1 : position + k] = np.eye(k - 1)
        roots = -rng.uniform(20.0, 300.0, k)
        A[position + k - 1, position : position + k] = -np.poly(roots)[1:][::-1]
        starts.append(position)
        ends.append(position + k - 1)
        position += k
    # coupling of chain i's last derivative to state j (derivative order d_j), scaled
    # like 300^(k_i - d_j) so that every term has the size of the chain's own terms
    orders = np.concatenate([np.arange(k) for k in lengths])
    powers = np.array(lengths)[:, None] - orders[None, :]
    A[ends] += 0.05 * rng.standard_normal((m, n)) * 300.0**powers
    B = np.zeros((n, m))
    B[ends] = np.eye(m) + 0.3 * rng.standard_normal((m, m))
    M = np.eye(m) + 0.3 * rng.standard_normal((m, m))
    C = np.zeros((m, n))
    C[:, starts] = M
    return A, B, C, starts, M


class ChainTrajectory:
    """x_d = derivatives of z = M^-1 y_d, in a realization x' = T x."""

    def __init__(self, plant, reference, lengths, M, transform):
        self.plant, self.reference, self.start = plant, reference, reference.start
        self._lengths, self._M, self._T = lengths, M, transform

    def __call__(self, t, derivative=0):
        columns = []
        for i, k in enumerate(self._lengths):
            for order in range(k):
                z = np.linalg.solve(self._M, self.reference(t, derivative + order).T).T
                columns.append(z[:, i])
        return np.column_stack(columns) @ self._T.T


def lifted_round_off_bound(ff, frame_states, values):
    """A bound on the state error at the frame instants that round-off alone can cause.

    Each frame solves ``B_l u_i = x[i+1] - A_l x[i]`` by a backward-stable (equilibrated
    LU) solve and is simulated through a ZOH pair accurate to round-off, so frame ``i``
    adds a state error of at most ``gamma eps (||B_l|| ||u_i|| + ||A_l|| ||x_i|| +
    ||x_{i+1}||)`` with ``gamma = 10 (n + N m)`` (the dimension of the solve and the
    discretization, with a factor 10 for the LU growth and the matrix exponentials). The
    error of frame ``i`` is carried to the later frames by ``A_l``: the total is at most
    ``sum_k ||A_l^k||`` times the largest local error. ``cond(B_l)`` enters through
    ``||u_i||`` (an ill-conditioned B_l needs large inputs for the same motion).

    Parameters
    ----------
    ff : MultirateFeedforward
    frame_states : ndarray of shape (F + 1, n)
        The exact x_d at the frame instants, in ff's coordinates.
    values : ndarray of shape (F N, m)
        The held inputs.
    """
    n = ff.A.shape[0]
    N, m = ff.samples_per_frame, values.shape[1]
    frames = frame_states.shape[0] - 1
    inputs = values[: frames * N].reshape(frames, N * m)
    norms = np.linalg.norm(frame_states, axis=1)
    local = (
        np.linalg.norm(ff.B, 2) * np.linalg.norm(inputs, axis=1)
        + np.linalg.norm(ff.A, 2) * norms[:-1]
        + norms[1:]
    )
    gamma = 10.0 * (n + N * m)
    carried, power = 0.0, np.eye(n)
    for _ in range(frames):
        carried += np.linalg.norm(power, 2)
        power = power @ ff.A
    return gamma * np.finfo(float).eps * float(local.max(initial=0.0)) * carried


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    lengths=st.lists(st.integers(1, 3), min_size=1, max_size=3),
    T_u=st.floats(1e-4, 5e-4),
)
def test_random_minimum_phase_plants_track_perfectly(seed, lengths, T_u):
    """The claim of eq. (44): at every frame instant the output equals the reference up to
    the round-off bound of the lifted solve (:func:`lifted_round_off_bound`), or the design
    has warned that its lifted B is ill-conditioned."""
    assume(sum(lengths) > len(lengths))  # n > m: the plant has dynamics to invert
    rng = np.random.default_rng(seed)
    A, B, C, _, M = chain_plant(rng, lengths)
    assume(np.max(np.linalg.eigvals(A).real) < -1.0)
    n, m = B.shape
    # simulate in the time-scaled states z^(j) / 300^j (so that no state dwarfs the
    # outputs) and design in a random well-conditioned realization of those
    orders = np.concatenate([np.arange(k) for k in lengths])
    scaling = 300.0 ** (-orders)
    A, B, C = scaling[:, None] * A / scaling[None, :], scaling[:, None] * B, C / scaling
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    mixing = Q * 10.0 ** rng.uniform(-0.5, 0.5, n)[None, :]
    T = mixing * scaling[None, :]  # x_designed = T x_chain
    T_inv = np.linalg.inv(mixing)  # from designed to the scaled states
    designed = control.ss(mixing @ A @ T_inv, mixing @ B, C @ T_inv, 0.0)
    stroke = rng.uniform(0.5, 2.0, m) * 1e-4
    order = max(7, 2 * max(lengths) + 3)
    reference = point_to_point(stroke, 0.02, order=order)
    exact = ChainTrajectory(designed, reference, lengths, M, T)
    duration = 0.03
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", IllConditionedWarning)
        ff = MultirateFeedforward(designed, T_u=T_u)
        signal = ff.input(exact, duration=duration)  # may warn of cancelling inputs
    if any(issubclass(w.category, IllConditionedWarning) for w in caught):
        return  # mrff said it cannot promise round-off here: no exactness claimed
    result = simulate((A, B, C), signal, intersample=1)
    instants = frame_instants(ff, exact, duration)
    x_frames = exact(instants)  # designed coordinates
    bound = lifted_round_off_bound(ff, x_frames, np.asarray(signal.values))
    output_bound = np.linalg.norm(np.asarray(designed.C), 2) * bound
    frame_error = np.abs(result.frame_states @ C.T - reference(instants)).max()
    assert frame_error <= output_bound, (ff.indices, ff.condition_number, frame_error, output_bound)
    # with the state-trajectory module: x_d itself is met at every frame instant, to the
    # same bound plus the error of x_d (C x_d - y_d, that module's own round-off)
    xd = state_trajectory(designed, reference)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)  # decided above, same design
        signal = ff.input(xd, duration=duration)
    result = simulate((A, B, C), signal, intersample=1)
    x_frames = xd(instants)
    bound = lifted_round_off_bound(ff, x_frames, np.asarray(signal.values))
    own = np.abs(x_frames @ np.asarray(designed.C).T - reference(instants)).max()
    frame_error = np.abs(result.frame_states @ C.T - reference(instants)).max()
    assert frame_error <= np.linalg.norm(np.asarray(designed.C), 2) * bound + own


def frame_instants(ff, xd, duration):
    first, last = ff.frame_range(xd, duration=duration)
    return xd.reference.start + np.arange(first, last + 1) * ff.T_f


def assert_meets_state_trajectory(ff, xd, simulation_plant, to_simulation, *, duration=0.03):
    """PTC against x_d: the simulated state equals x_d at each frame instant to round-off,
    and the output error at frames is no more than 1e-12 of the stroke plus the error of
    x_d itself (C x_d - y_d, the state-trajectory module's own round-off)."""
    signal = ff.input(xd, duration=duration)
    result = simulate(simulation_plant, signal, intersample=1)
    instants = frame_instants(ff, xd, duration)
    desired = xd(instants) @ np.asarray(to_simulation).T
    assert result.frame_states.shape == desired.shape
    scale = np.abs(desired).max()
    digits = max(1e-12, 50.0 * ff.condition_number * np.finfo(float).eps)
    np.testing.assert_allclose(result.frame_states, desired, rtol=0, atol=digits * scale)
    reference = xd.reference
    stroke = np.abs(np.asarray(reference.final_value)).max()
    own = np.abs(xd(instants) @ np.asarray(xd.plant.C).T - reference(instants)).max(axis=0)
    relative = tracking_errors(result, reference).relative(stroke)
    excursion = max(1.0, float(relative.sample.max()))
    bound = 1e-12 * excursion + own / stroke
    assert np.all(relative.frame <= bound), (relative, own / stroke)
    return signal, result


def test_unstable_zero_plant_tracks_perfectly_with_preactuation():
    """A 2x2 plant with a right-half-plane transmission zero: x_d starts before the
    reference (stable inversion) and the first frame is at or before that start."""
    A = np.diag([-20.0, -50.0, -80.0, -120.0])
    A[0, 1], A[2, 3] = 10.0, 15.0
    B = np.array([[0.0, 1.0], [1.0, 0.0], [1.0, 1.0], [0.5, -1.0]])
    C = np.array([[1.0, 1.0, 0.0, 0.5], [0.0, 1.0, 1.0, -1.0]])
    plant = control.ss(A, B, C, 0.0)
    reference = point_to_point([1e-4, -5e-5], 0.02, order=9)
    xd = state_trajectory(plant, reference)
    assert np.max(xd.zeros.real) > 0, xd.zeros
    assert xd.start < reference.start
    ff = MultirateFeedforward(plant, T_u=T_U)
    balanced = balanced_realization(plant)
    signal, _ = assert_meets_state_trajectory(
        ff, xd, balanced.plant, balanced.transform, duration=0.03
    )
    assert signal.times[0] <= xd.start
    assert np.abs(signal(np.array([reference.start - 1e-2]))).max() > 0  # preactuation


class ExponentialPreactuation:
    """SISO x1' = x2, x2' = -a0 x1 - a1 x2 + u, y = b0 x1 + b1 x2 with the zero
    z = -b0/b1 > 0. Before t0, x1 = c e^{z (t - t0)} gives y = 0 exactly; after t0 x1 is
    a cubic to rest. x_d is exact; ``start`` truncates the exponential tail."""

    def __init__(self, plant, b0, b1, z, c, final, t1, start):
        self.plant, self.start = plant, start
        self.z, self.c = z, c
        # cubic x1(t0 + s) with x1 = c, x1' = c z at s = 0 and x1 = final, x1' = 0 at s = t1
        M = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [1, t1, t1**2, t1**3], [0, 1, 2 * t1, 3 * t1**2]])
        self.p = np.linalg.solve(M, [c, c * z, final, 0.0])  # lowest power first
        self.t1 = t1
        dp = self.p[1:] * np.arange(1, 4)
        y = b0 * self.p + b1 * np.append(dp, 0.0)
        coefficients = y[::-1][:, None, None]  # PPoly order
        self.reference = Reference([0.0, t1], coefficients)

    def __call__(self, t, derivative=0):
        t = np.atleast_1d(t).astype(float)
        x = np.zeros((t.size, 2))
        before = t < 0.0
        x[before, 0] = self.c * np.exp(self.z * t[before])
        x[before, 1] = self.c * self.z * np.exp(self.z * t[before])
        s = np.clip(t[~before], 0.0, self.t1)
        p = np.polynomial.Polynomial(self.p)
        x[~before, 0] = p(s)
        x[~before, 1] = np.where(t[~before] < self.t1, p.deriv()(s), 0.0)
        return x


def test_truncated_preactuation_costs_nothing_at_frame_instants():
    a0, a1, b0, b1 = 400.0, 30.0, -100.0, 1.0
    z = -b0 / b1  # 100 rad/s, unstable zero
    plant = control.ss([[0.0, 1.0], [-a0, -a1]], [[0.0], [1.0]], [[b0, b1]], 0.0)
    final = 1e-4 / b0
    for start in (-0.05, -0.013, -0.0031):  # long, medium and badly truncated tails
        xd = ExponentialPreactuation(plant, b0, b1, z, 2e-5, final, 0.02, start)
        reference = xd.reference
        assert reference.starts_at_rest()
        ff = MultirateFeedforward(plant, T_u=1e-3)
        signal = ff.input(xd, duration=0.03)
        first = math.floor(start / ff.T_f)
        assert signal.times[0] == pytest.approx(first * ff.T_f, abs=1e-15)
        result = simulate(plant, signal)
        frames = result.frame_states[1:]
        expected = xd(result.frame_times[1:])
        scale = np.abs(expected).max()
        np.testing.assert_allclose(frames, expected, rtol=0, atol=1e-12 * scale)
        # the output at frame instants from the reference start on is exact
        relative = tracking_errors(result, reference).relative(1e-4)
        assert relative.frame[0] <= 1e-10 * (1 + np.exp(z * start) * 1e3)


# ---- the feedforward's frames --------------------------------------------------------
def test_rest_start_and_frame_range(stage, stage_plant, reference):
    ff = MultirateFeedforward(stage_plant, T_u=T_U, indices=(1, 3))  # N = 3
    xd = PhysicalStageTrajectory(
        stage, stage_plant, reference, start=reference.start - 2.5 * 3 * T_U
    )
    signal = ff.input(xd, duration=0.04)
    assert ff.frame_range(xd, duration=0.04) == (-3, 67)  # 40 ms is 66.67 frames of 600 us
    assert signal.n_samples == (67 + 3) * 3
    assert signal.times[0] == pytest.approx(-3 * ff.T_f, abs=1e-15)
    lifted = ff.lift(signal)
    first_target = xd(np.array([signal.times[0] + ff.T_f]))[0]
    np.testing.assert_allclose(lifted[0], scipy.linalg.solve(ff.B, first_target), rtol=1e-12)
    # eq. (44) on every frame: B u[i] = x_d[i+1] - A x_d[i]
    frames = signal.times[0] + np.arange(71) * ff.T_f
    x = xd(frames)
    np.testing.assert_allclose(
        lifted[1:] @ ff.B.T, x[2:] - x[1:-1] @ ff.A.T, rtol=0, atol=1e-12 * np.abs(x).max()
    )


# ---- bad input ----------
def _not_at_rest():
    base = point_to_point([1e-4, 1e-4], 0.02)
    coefficients = np.array(base.coefficients)
    coefficients[-1] += 1e-5  # a constant offset: the reference starts at 1e-5
    return Reference(base.breakpoints, coefficients)


BAD_DESIGNS = [
    (dict(T_u=0.0), ParameterError, "T_u must be positive"),
    (dict(T_u=-1e-4), ParameterError, "T_u must be positive"),
    (dict(T_u=float("nan")), NonFiniteError, "T_u"),
    (dict(T_u=T_U, indices=(2, 1)), InadmissibleIndicesError, "sum to 3"),
    (dict(T_u=T_U, indices=(2, 2, 0)), InadmissibleIndicesError, "3 entries"),
    (dict(T_u=T_U, indices=(5, -1)), InadmissibleIndicesError, "negative"),
    (dict(T_u=T_U, indices=(2.0, 2.0)), MRFFTypeError, "integers"),
    (dict(T_u=T_U, indices=4), MRFFTypeError, "sequence"),
]


@pytest.mark.parametrize(("kwargs", "error", "match"), BAD_DESIGNS)
def test_bad_designs_are_refused(stage_plant, kwargs, error, match):
    with pytest.raises(error, match=match):
        MultirateFeedforward(stage_plant, **kwargs)


@pytest.mark.parametrize("T_u", [0.0, -1.0, float("nan")])
def test_admissible_indices_refuses_bad_T_u(stage_plant, T_u):
    with pytest.raises((ParameterError, NonFiniteError), match="T_u"):
        admissible_indices(stage_plant, T_u=T_u)


def test_uncontrollable_plant_is_refused():
    A = np.diag([-1.0, -2.0, -3.0])
    B = np.array([[1.0], [1.0], [0.0]])  # the mode at -3 is not driven
    C = np.ones((1, 3))
    with pytest.raises(UnsupportedPlantError, match="not controllable"):
        admissible_indices((A, B, C), T_u=1e-2)
    with pytest.raises(UnsupportedPlantError, match="not controllable"):
        MultirateFeedforward((A, B, C), T_u=1e-2)
    with pytest.raises(UnsupportedPlantError, match="not controllable"):
        MultirateFeedforward((A, B, C), T_u=1e-2, indices=(3,))


def test_bad_feedforward_calls_are_refused(stage, stage_plant, balanced, reference):
    ff = MultirateFeedforward(stage_plant, T_u=T_U)
    xd = PhysicalStageTrajectory(stage, stage_plant, reference)
    with pytest.raises(RealizationMismatchError, match="realization"):
        ff.input(PhysicalStageTrajectory(stage, balanced.plant, reference), duration=0.02)
    with pytest.raises(ParameterError, match="rest"):
        ff.input(PhysicalStageTrajectory(stage, stage_plant, _not_at_rest()), duration=0.02)
    for duration in (0.0, -1.0):
        with pytest.raises(ParameterError, match="duration"):
            ff.input(xd, duration=duration)
    good = ff.input(xd, duration=0.01)
    with pytest.raises(DimensionError, match="inputs"):
        ff.lift(FeedforwardSignal.from_array(np.ones((4, 3)), T_u=T_U, samples_per_frame=2))
    with pytest.raises(FrameError, match="T_u"):
        ff.lift(FeedforwardSignal.from_array(good.values, T_u=2 * T_U, samples_per_frame=2))
    with pytest.raises(FrameError, match="samples per frame"):
        ff.lift(FeedforwardSignal.from_array(good.values, T_u=T_U, samples_per_frame=1))
    with pytest.raises(FrameError, match="whole number of frames"):
        ff.lift(FeedforwardSignal.from_array(good.values[:3], T_u=T_U, samples_per_frame=2))
    with pytest.raises(FrameError, match="piecewise constant"):
        ff31 = MultirateFeedforward(stage_plant, T_u=T_U, indices=(3, 1))
        ff31.lift(
            FeedforwardSignal.from_array(np.arange(6.0).reshape(3, 2), T_u=T_U, samples_per_frame=3)
        )
    with pytest.raises(DimensionError, match="lifted_inputs"):
        ff.unlift(np.ones((2, 3)))
    with pytest.raises(DimensionError, match="3 inputs"):
        simulate(stage_plant, FeedforwardSignal.from_array(np.ones((4, 3)), T_u=T_U))


def test_cancelling_inputs_warn_with_the_expected_error(stage_plant, reference):
    """(4, 0) drives the 2-DOF stage with f_x alone: its sub-interval forces cancel, and
    the loss of digits is announced (its lifted B alone is not ill-conditioned enough)."""
    ff = MultirateFeedforward(stage_plant, T_u=T_U, indices=(4, 0))
    assert ff.condition_number < 1e10
    xd = state_trajectory(stage_plant, reference)
    with pytest.warns(IllConditionedWarning, match=r"cancel each other.*expect frame-instant"):
        ff.input(xd, duration=0.04)
    with warnings.catch_warnings():
        warnings.simplefilter("error", IllConditionedWarning)
        MultirateFeedforward(stage_plant, T_u=T_U, indices=(2, 2)).input(xd, duration=0.04)


def test_input_refuses_what_is_not_a_state_trajectory(stage_plant):
    ff = MultirateFeedforward(stage_plant, T_u=T_U)
    with pytest.raises(MRFFTypeError, match="state_trajectory must be a StateTrajectory"):
        ff.input("xd", duration=0.04)


def test_horizon_beyond_the_frame_limit_is_refused(stage_plant, reference):
    ff = MultirateFeedforward(stage_plant, T_u=T_U)
    xd = state_trajectory(stage_plant, reference)
    with pytest.raises(FrameError, match=r"frames of T_f.*shorten duration"):
        ff.input(xd, duration=1e5)
