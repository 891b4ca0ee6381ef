"""Eq. (44) solved per polynomial piece of x_d (mrff.numerics.frame_polynomials) and the
long-move path of ``MultirateFeedforward.input`` that uses it.

References: numpy.polynomial evaluation, sympy's exact matrix exponential, dense sampling,
and ``scipy.linalg.solve`` of eq. (44) frame by frame, all simulated exactly.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

import mrff
import mrff.multirate as multirate
from mrff.errors import IllConditionedWarning
from mrff.numerics.frame_polynomials import (
    exponential_minus_identity,
    polynomial_extremes,
    shift_difference,
    write_frames,
)
from mrff.plant import balanced_realization

EPS = np.finfo(float).eps


def _evaluate(coefficients, tau):
    return np.polynomial.polynomial.polyval(tau, coefficients).T  # (len(tau), k)


@given(seed=st.integers(0, 2**32 - 1), degree=st.integers(0, 8))
@settings(max_examples=40, deadline=None)
def test_shift_difference_is_the_forward_difference(seed, degree):
    rng = np.random.default_rng(seed)
    coefficients = rng.standard_normal((degree + 1, 3))
    step = float(rng.uniform(1e-3, 0.5))
    tau = rng.uniform(0.0, 1.0, 50)
    expected = _evaluate(coefficients, tau + step) - _evaluate(coefficients, tau)
    got = _evaluate(shift_difference(coefficients, step), tau)
    # rounding of both sides: a few eps times sum |c_q| (1 + tau + step)^q
    scale = _evaluate(np.abs(coefficients), np.abs(tau) + step + 1.0)
    assert np.all(np.abs(got - expected) <= 64 * (degree + 1) * EPS * scale)


def test_exponential_minus_identity_matches_sympy_and_is_relatively_accurate():
    A = np.array([[0.0, 1.0], [-4.0e4, -40.0]])  # a 32 Hz mode, 10 % damping
    for T_exact in (sympy.Rational(4, 10**4), sympy.Rational(1, 10**7)):
        T = float(T_exact)
        exact = (sympy.Matrix([[0, 1], [-40000, -40]]) * T_exact).exp()
        exact_minus_identity = np.array((exact - sympy.eye(2)).evalf(40).tolist(), float)
        got = exponential_minus_identity(A, T)
        # componentwise, relative to |M| |phi_1(M)| <= |M| (I + |M|), M = A T: not to
        # |expm| = O(1) (that is the point)
        M = np.abs(A * T)
        bound = 64 * EPS * M @ (np.eye(2) + M)
        assert np.all(np.abs(got - exact_minus_identity) <= bound)
        naive = scipy.linalg.expm(A * T) - np.eye(2)
    # the plain difference loses digits on the diagonal for a short T
    assert np.any(np.abs(naive - exact_minus_identity) > 1e3 * bound)


@given(seed=st.integers(0, 2**32 - 1), degree=st.integers(0, 7))
@settings(max_examples=40, deadline=None)
def test_polynomial_extremes_bound_and_meet_dense_samples(seed, degree):
    rng = np.random.default_rng(seed)
    coefficients = rng.standard_normal((degree + 1, 4))
    low, high = sorted(rng.uniform(-1.0, 2.0, 2))
    top, bottom = polynomial_extremes(coefficients, low, high)
    samples = _evaluate(coefficients, np.linspace(low, high, 20001))
    scale = _evaluate(np.abs(coefficients), np.full(1, max(abs(low), abs(high))))[0]
    tolerance = 1e3 * EPS * scale
    assert np.all(top >= samples.max(axis=0) - tolerance)
    assert np.all(bottom <= samples.min(axis=0) + tolerance)
    # and they are attained: an extreme between two samples exceeds the nearer one by at
    # most max |p''| spacing^2 / 8
    spacing = (high - low) / 20000
    radius = np.full(1, max(abs(low), abs(high)))
    curvature = (
        _evaluate(np.abs(np.polynomial.polynomial.polyder(coefficients, 2)), radius)[0]
        if degree > 1
        else np.zeros(4)
    )
    gap = curvature * spacing**2 / 8 + tolerance
    assert np.all(top <= samples.max(axis=0) + gap)
    assert np.all(bottom >= samples.min(axis=0) - gap)


@pytest.mark.parametrize("frames", [1, 8191, 8192, 8193, 20_001])
def test_write_frames_evaluates_at_the_frame_instants(frames):
    rng = np.random.default_rng(frames)
    coefficients = rng.standard_normal((8, 4)) / np.arange(1, 9)[:, None] ** 3
    T_f, t0, origin, start = 4e-4, 0.013, 0.02, 37
    out = np.empty((frames, 4))
    write_frames(out, coefficients, (start, start + frames), T_f, t0, origin)
    tau = (t0 + np.arange(start, start + frames) * T_f) - origin
    expected = _evaluate(coefficients, tau)
    # Horner's bound at the block's first instant plus the block's width, for both sides
    scale = _evaluate(np.abs(coefficients), np.abs(tau) + 8192 * T_f)
    assert np.all(np.abs(out - expected) <= 64 * 8 * EPS * scale)


# ---- the long-move path of MultirateFeedforward.input ---------------------------------
def _frame_error(plant, signal, trajectory) -> float:
    result = mrff.simulate(plant, signal)
    desired = trajectory(result.frame_times)
    return float(
        (np.abs(result.frame_states - desired).max(axis=0) / np.abs(desired).max(axis=0)).max()
    )


def _solved_frame_by_frame(design, trajectory, signal):
    """Eq. (44) by scipy.linalg.solve over all frames at once: the independent reference."""
    frames = signal.values.shape[0] // design.samples_per_frame
    instants = signal.times[0] + np.arange(frames + 1) * design.T_f
    desired = trajectory(instants)
    right = desired[1:] - desired[:-1] @ design.A.T
    right[0] = desired[1]
    lifted = scipy.linalg.solve(design.B, right.T).T
    return design.unlift(lifted, start=float(signal.times[0])), lifted, desired


@pytest.mark.parametrize("realization", ["physical", "balanced"])
def test_a_long_move_is_as_exact_as_one_solve_per_frame(realization, stage_plant):
    plant = stage_plant if realization == "physical" else balanced_realization(stage_plant).plant
    T_u = 200e-6
    frames = 16_000  # five polynomial sub-intervals of ~3200 frames: all solved as runs
    for choice in mrff.admissible_indices(plant, T_u=T_u):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # unused inputs warn: measured anyway
            design = mrff.MultirateFeedforward(plant, T_u=T_u, indices=choice.indices)
            move = mrff.point_to_point(
                [1e-4, 1e-4], frames * design.T_f, names=list(plant.output_labels)
            )
            trajectory = mrff.state_trajectory(plant, move)
            signal = design.input(trajectory, duration=(frames + 5) * design.T_f)
        reference_signal, lifted, desired = _solved_frame_by_frame(design, trajectory, signal)
        mine, theirs = (_frame_error(plant, s, trajectory) for s in (signal, reference_signal))
        moved = (np.abs(design.B) @ np.abs(lifted).max(axis=0)).max() / np.abs(desired).max()
        # the residual of a backward-stable solve, n eps (1 + amplification) of x_d, adds up
        # over the frames like a random walk (sqrt(frames)); or 4x the reference's own error
        bound = 16 * design.n_states * EPS * (1.0 + moved) * np.sqrt(frames)
        assert mine <= max(4.0 * theirs, bound), (choice.indices, mine, theirs, bound)


def test_runs_are_used_and_agree_with_the_frame_by_frame_path(stage_plant, monkeypatch):
    T_u = 200e-6
    design = mrff.MultirateFeedforward(stage_plant, T_u=T_u)  # (2, 2)
    frames = 12_000
    move = mrff.point_to_point([1e-4, -5e-5], frames * design.T_f, names=["x_m", "theta_y"])
    trajectory = mrff.state_trajectory(stage_plant, move)
    breaks = trajectory._poly.x
    runs = multirate._polynomial_runs(breaks, move.start, design.T_f, 0, frames)
    assert len(runs) == breaks.size - 1  # every sub-interval is long enough
    fused = design.input(trajectory, duration=frames * design.T_f)
    monkeypatch.setattr(multirate, "_POLYNOMIAL_RUN_FRAMES", 10**12)
    per_frame = design.input(trajectory, duration=frames * design.T_f)
    assert np.array_equal(fused.times, per_frame.times)
    # two backward-stable solutions of the same systems: they differ by at most
    # ~cond(B) eps relative (forward error), plus x_d's rounding through B^-1
    difference = np.abs(fused.values - per_frame.values).max() / np.abs(per_frame.values).max()
    assert difference <= 100 * design.condition_number * EPS
    # and both agree with the independent solve (frames across the breaks included)
    solved, _, _ = _solved_frame_by_frame(design, trajectory, fused)
    difference = np.abs(fused.values - solved.values).max() / np.abs(solved.values).max()
    assert difference <= 100 * design.condition_number * EPS


def test_inputs_that_cancel_are_solved_frame_by_frame(stage_plant, monkeypatch):
    T_u = 200e-6
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        design = mrff.MultirateFeedforward(
            stage_plant, T_u=T_u, indices=(0, 4)
        )  # amplification ~1e8
    frames = 12_000
    move = mrff.point_to_point([1e-4, 1e-4], frames * design.T_f, names=["x_m", "theta_y"])
    trajectory = mrff.state_trajectory(stage_plant, move)
    with pytest.warns(IllConditionedWarning):
        fused = design.input(trajectory, duration=frames * design.T_f)
    monkeypatch.setattr(multirate, "_POLYNOMIAL_RUN_FRAMES", 10**12)
    with pytest.warns(IllConditionedWarning):
        per_frame = design.input(trajectory, duration=frames * design.T_f)
    np.testing.assert_array_equal(fused.values, per_frame.values)


def test_the_amplification_warning_sees_the_runs(stage_plant):
    """max |u| and max |x_d| over the runs come from the polynomials' extremes: they agree
    with the values actually written (within the frames' sampling of a smooth curve)."""
    T_u = 200e-6
    design = mrff.MultirateFeedforward(stage_plant, T_u=T_u)
    frames = 12_000
    move = mrff.point_to_point([1e-4, 1e-4], frames * design.T_f, names=["x_m", "theta_y"])
    trajectory = mrff.state_trajectory(stage_plant, move)
    first, last = design.frame_range(trajectory, duration=frames * design.T_f)
    t0 = float(move.start)
    values, largest, size = design._frame_inputs(trajectory, t0, first, last)
    lifted = design.lift(mrff.FeedforwardSignal.from_array(values, T_u=T_u, samples_per_frame=2))
    written = np.abs(lifted).max(axis=0)
    assert np.all(largest >= written * (1 - 1e-12))
    assert np.all(largest <= written * (1 + 1e-3))  # frames sample the curve finely
    instants = t0 + np.arange(first, last + 1) * design.T_f
    sampled = np.abs(trajectory(instants)).max()
    assert sampled * (1 - 1e-12) <= size <= sampled * (1 + 1e-3)


def test_a_design_used_on_a_long_move_pickles_and_gives_the_same_input(stage_plant):
    import pickle

    design = mrff.MultirateFeedforward(stage_plant, T_u=200e-6)
    frames = 12_000  # sub-intervals of 2400 frames: solved as runs
    move = mrff.point_to_point([1e-4, 1e-4], frames * design.T_f, names=["x_m", "theta_y"])
    trajectory = mrff.state_trajectory(stage_plant, move)
    signal = design.input(trajectory, duration=frames * design.T_f)  # fills the caches
    assert {"_substitution", "_exp_minus_identity"} <= set(vars(design))
    copy = pickle.loads(pickle.dumps(design))
    again = copy.input(trajectory, duration=frames * design.T_f)
    np.testing.assert_array_equal(again.values, signal.values)


@pytest.mark.parametrize("huge", [{0: np.inf}, {-1: np.finfo(float).max, -2: 1e308}])
def test_x_d_that_overflows_inside_the_move_is_still_refused(stage_plant, huge):
    """x_d(t) skips the pass over its values inside the polynomial part only when the
    coefficients bound them far below the float range; otherwise it checks them."""
    from mrff.errors import NonFiniteError

    move = mrff.point_to_point([1e-4, 1e-4], 0.02, names=["x_m", "theta_y"])
    trajectory = mrff.state_trajectory(stage_plant, move)
    instants = np.linspace(move.start, move.end, 5000, endpoint=False)
    assert np.isfinite(trajectory(instants)).all()
    # the coefficients are read-only (shared with every x_d of this plant and move): a
    # private copy to break
    polynomial = trajectory._poly
    assert not polynomial.c.flags.writeable
    coefficients = polynomial.c.copy()
    for power, value in huge.items():  # an infinite coefficient, or finite ones whose
        coefficients[power, 2, 1] = value  # sum overflows, in one sub-interval
    trajectory._poly = type(polynomial).construct_fast(coefficients, polynomial.x)
    with pytest.raises(NonFiniteError, match="x_d is not finite"), np.errstate(over="ignore"):
        trajectory(instants)


@pytest.mark.parametrize("count", [0, 1, 2, 4095, 4096, 4097, 100_003])
@pytest.mark.parametrize("width", [1, 4, 9])
def test_fill_rows_writes_the_row_everywhere(count, width):
    from mrff.numerics.rows import fill_rows

    rows = np.full((count, width), np.nan)
    value = np.arange(1.0, width + 1.0)
    fill_rows(rows, value)
    np.testing.assert_array_equal(rows, np.broadcast_to(value, rows.shape))
    fill_rows(rows, 0.0)
    assert not rows.any()


def test_design_warnings_point_at_the_callers_line(stage_plant):
    """The ill-conditioning warning of a design (computed or recalled) names the line that
    built it, not mrff's internals."""
    for _ in range(2):  # computed, then recalled from the memo
        with pytest.warns(IllConditionedWarning) as caught:
            mrff.MultirateFeedforward(stage_plant, T_u=200e-6, indices=(0, 4))
        assert caught[0].filename == __file__
