"""Tests of mrff.profiles: time-optimal set-points of order 2-4 from motion limits."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import ruckig
import scipy.optimize
from hypothesis import given, settings
from hypothesis import strategies as st

import mrff
from mrff.cli import main
from mrff.errors import (
    DimensionError,
    MRFFTypeError,
    NonFiniteError,
    ParameterError,
    SmoothnessError,
)

EPS = float(np.finfo(float).eps)
NAMES = ("velocity", "acceleration", "jerk", "snap")


def _limits(order: int, v=1.0, a=2.0, j=10.0, s=200.0) -> dict:
    return dict(zip(NAMES[:order], (v, a, j, s)[:order], strict=True))


# ---- independent durations --------------------------------------------------------------
def _second_order_time(d, v, a):
    """Trapezoidal velocity: T = d/v + v/a if v^2/a < d, else 2 sqrt(d/a)."""
    return d / v + v / a if v * v / a < d else 2.0 * math.sqrt(d / a)


def _third_order_time(d, v, a, j):
    """Jerk-limited move, case by case (hand-derived)."""
    if v * j >= a * a:  # acceleration reached on the way to v
        jerk_time, hold = a / j, v / a - a / j
    else:
        jerk_time, hold = math.sqrt(v / j), 0.0
    accelerating = 2.0 * jerk_time + hold
    if d >= v * accelerating:  # velocity reached: cruise
        return accelerating + d / v
    if d >= 2.0 * a**3 / j**2:  # acceleration reached, velocity not
        jerk_time = a / j
        hold = 0.5 * (-3.0 * jerk_time + math.sqrt(jerk_time**2 + 4.0 * d / a))
        return 2.0 * (2.0 * jerk_time + hold)
    return 4.0 * (d / (2.0 * j)) ** (1.0 / 3.0)


def _largest(functions, upper):
    """The largest x in [0, upper] with every f(x) <= 0 (each increasing): brentq."""
    best = upper
    for f in functions:
        if f(0.0) >= 0.0:
            return 0.0
        if f(best) > 0.0:
            best = scipy.optimize.brentq(f, 0.0, best, xtol=1e-15 * upper, rtol=4 * EPS)
    return best


def _fourth_order_time(d, v, a, j, s):
    """Lambrechts et al. 2005's procedure with numerical root finding (brentq)."""
    ts = min(j / s, math.sqrt(a / s), (v / (2 * s)) ** (1 / 3), (d / (8 * s)) ** 0.25)
    J = s * ts
    upper = 10.0 * (d / v + v / a + a / j + j / s)
    tj = _largest(
        [
            lambda x: J * (ts + x) - a,
            lambda x: J * (ts + x) * (2 * ts + x) - v,
            lambda x: 2 * J * (ts + x) * (2 * ts + x) ** 2 - d,
        ],
        upper,
    )
    A = J * (ts + tj)
    ta = _largest(
        [
            lambda x: A * (2 * ts + tj + x) - v,
            lambda x: A * (2 * ts + tj + x) * (4 * ts + 2 * tj + x) - d,
        ],
        upper,
    )
    V = A * (2 * ts + tj + ta)
    return 8 * ts + 4 * tj + 2 * ta + (d / V - (4 * ts + 2 * tj + ta))


def _ruckig_time(d, v, a, j):
    """ruckig's single-DOF time-optimal rest-to-rest duration."""
    parameters = ruckig.InputParameter(1)
    parameters.current_position = [0.0]
    parameters.current_velocity = [0.0]
    parameters.current_acceleration = [0.0]
    parameters.target_position = [d]
    parameters.target_velocity = [0.0]
    parameters.target_acceleration = [0.0]
    parameters.max_velocity = [v]
    parameters.max_acceleration = [a]
    parameters.max_jerk = [j]
    trajectory = ruckig.Trajectory(1)
    result = ruckig.Ruckig(1).calculate(parameters, trajectory)
    assert result == ruckig.Result.Working
    return trajectory.duration


# ---- evaluation bounds --------------------------------------------------------------------
def _quantum(reference) -> float:
    """The float spacing the phase durations are rounded up to (motion_profile's notes):
    break points and widths are exact multiples of it."""
    start, length = reference.start, reference.end - reference.start
    return float(np.spacing(2.0 * (abs(start) + 2.0 * length)))


def _top_rtol(reference, order: int) -> float:
    """Relative tolerance of the top derivative's level: 1e-12, or the rounding up of the
    shortest phase to the quantum (the level is lowered by about order * quantum / h)."""
    shortest = float(np.diff(reference.breakpoints).min())
    return 1e-12 + 4.0 * order * _quantum(reference) / shortest


def _evaluation_bound(reference, derivative: int) -> np.ndarray:
    """Per piece and output, a bound on the rounding of the evaluated derivative: the
    normalized coefficients carry a few ``d`` eps of their size, amplified by the
    differences ``2^r d!/(d-r)!`` and ``h^-r``; the break points' own rounding (one spacing
    of the end) changes ``h`` by a relative ``spacing / h``, the derivative by ``r`` times it."""
    b = np.abs(reference.bernstein)
    degree = reference.degree
    widths = np.diff(reference.breakpoints)[:, None]
    size = b.max(axis=0)  # (K, p)
    scale = 2.0**derivative * math.perm(degree, derivative) / widths**derivative
    rounding = 16.0 * (degree + 1) * EPS * size * scale
    width_rounding = derivative * np.spacing(abs(reference.end)) / widths
    return rounding + width_rounding * size * scale


def _peaks(reference, order: int):
    """Max |derivative r| (r = 1..order) per output on a dense grid and both sides of every
    break point, and the evaluation bound there."""
    t = np.unique(
        np.concatenate(
            [np.linspace(reference.start, reference.end, 4001), reference.breakpoints[:-1]]
        )
    )
    peaks, bounds = [], []
    for r in range(1, order + 1):
        values = np.abs(reference(t, derivative=r)).max(axis=0)
        left = np.array(
            [
                np.abs(reference.derivatives_at(x, r + 1, side="left")[r])
                for x in reference.breakpoints[1:]
            ]
        ).max(axis=0)
        peaks.append(np.maximum(values, left))
        bounds.append(_evaluation_bound(reference, r).max(axis=0))
    return np.array(peaks), np.array(bounds)


def _check_within_limits(reference, order, limits):
    peaks, bounds = _peaks(reference, order)
    limits = np.asarray(limits, dtype=float)
    limits = np.broadcast_to(limits[:, None] if limits.ndim == 1 else limits.T, peaks.shape)
    assert np.all(peaks <= limits * (1 + 1e-12) + bounds), (peaks, limits, bounds)
    return peaks, limits, bounds


# ---- durations ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("d", "v", "a"),
    [(1.0, 1.0, 2.0), (0.1, 1.0, 2.0), (0.5, 1.0, 2.0), (3e-3, 0.05, 1.0), (2.0, 0.3, 0.1)],
)
def test_second_order_duration_and_peaks(d, v, a):
    reference = mrff.motion_profile(d, velocity=v, acceleration=a)
    assert reference.degree == 2
    assert reference.end == pytest.approx(_second_order_time(d, v, a), rel=1e-14)
    peaks, _, bounds = _check_within_limits(reference, 2, [v, a])
    assert peaks[1, 0] == pytest.approx(a, rel=1e-12)  # the top is always reached
    if v * v / a < d:
        assert abs(peaks[0, 0] - v) <= 1e-12 * v + bounds[0, 0]


@pytest.mark.parametrize(
    ("d", "v", "a", "j", "reached"),
    [
        (1.0, 1.0, 2.0, 10.0, {"velocity", "acceleration"}),
        (1.0, 0.2, 2.0, 10.0, {"velocity"}),  # a^2/j > v: acceleration not reached
        (0.3, 1.0, 2.0, 10.0, {"acceleration"}),  # too short to cruise
        (1e-3, 1.0, 2.0, 10.0, set()),  # jerk only
        (2e-3, 0.05, 1.0, 100.0, {"acceleration"}),  # v^2/a + v a/j > d
        (4e-3, 0.05, 1.0, 100.0, {"velocity", "acceleration"}),
    ],
)
def test_third_order_duration_cases(d, v, a, j, reached):
    reference = mrff.motion_profile(d, velocity=v, acceleration=a, jerk=j)
    assert reference.end == pytest.approx(_third_order_time(d, v, a, j), rel=1e-13)
    assert reference.end == pytest.approx(_ruckig_time(d, v, a, j), rel=1e-9)
    peaks, _, bounds = _check_within_limits(reference, 3, [v, a, j])
    assert peaks[2, 0] == pytest.approx(j, rel=1e-12)
    for index, name in enumerate(("velocity", "acceleration")):
        limit = (v, a)[index]
        if name in reached:
            assert abs(peaks[index, 0] - limit) <= 1e-12 * limit + bounds[index, 0]
        else:
            assert peaks[index, 0] < limit * (1 - 1e-6)


def test_third_order_durations_equal_ruckig_on_random_moves():
    rng = np.random.default_rng(20050215)
    cases = 240
    worst = 0.0
    for _ in range(cases):
        d, v, a, j = 10.0 ** rng.uniform([-4, -2, -1, 0], [1, 1, 2, 4])
        distance = d * rng.choice([-1.0, 1.0])
        reference = mrff.motion_profile(distance, velocity=v, acceleration=a, jerk=j)
        expected = _ruckig_time(d, v, a, j)
        worst = max(worst, abs(reference.end - expected) / expected)
        assert reference.final_value[0] == distance
    assert worst <= 1e-9, worst


def test_fourth_order_durations_against_root_finding():
    rng = np.random.default_rng(2005)
    for _ in range(60):
        d, v, a, j, s = 10.0 ** rng.uniform([-4, -2, -1, 0, 1], [1, 1, 2, 4, 6])
        reference = mrff.motion_profile(d, velocity=v, acceleration=a, jerk=j, snap=s)
        assert reference.end == pytest.approx(_fourth_order_time(d, v, a, j, s), rel=1e-9)


def test_fourth_order_fifteen_phases_when_every_limit_is_reached():
    reference = mrff.motion_profile(1.0, **_limits(4))
    assert reference.breakpoints.size == 16
    assert reference.degree == 4
    peaks, limits, bounds = _check_within_limits(reference, 4, [1.0, 2.0, 10.0, 200.0])
    assert np.all(np.abs(peaks - limits) <= 1e-12 * limits + bounds)
    # the exact coefficients: snap / 4! on every piece, of sign + 0 - 0 - 0 + ...
    top = np.asarray(reference.coefficients)[0, :, 0] * 24.0
    rtol = _top_rtol(reference, 4)
    assert np.allclose(np.abs(top[top != 0.0]), 200.0, rtol=rtol, atol=0.0)
    assert np.count_nonzero(top) == 8


# ---- properties on random moves ----------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(
    order=st.integers(2, 4),
    exponents=st.lists(st.floats(-2.0, 2.0), min_size=5, max_size=5),
    negative=st.booleans(),
)
def test_random_moves_exact_smooth_and_within_limits(order, exponents, negative):
    d = (-1.0 if negative else 1.0) * 10.0 ** exponents[0]
    limits = [10.0 ** (e + k) for k, e in enumerate(exponents[1 : order + 1])]
    reference = mrff.motion_profile(d, **dict(zip(NAMES, limits, strict=False)))
    assert reference.initial_value[0] == 0.0
    assert reference.final_value[0] == d
    assert np.all(reference.continuity >= order - 1)  # C^(order-1) at every break point
    assert reference.smoothness[0] == order - 1  # the top derivative switches
    _check_within_limits(reference, order, limits)
    top = np.asarray(reference.coefficients)[0, :, 0] * math.factorial(order)
    rtol = _top_rtol(reference, order)
    assert np.allclose(np.abs(top[top != 0.0]), limits[-1], rtol=rtol, atol=0.0)
    assert np.all(np.abs(top) <= limits[-1])


@pytest.mark.parametrize("order", [2, 3, 4])
def test_negative_distance_mirrors_the_positive_move(order):
    forward = mrff.motion_profile(0.7, **_limits(order))
    backward = mrff.motion_profile(-0.7, **_limits(order))
    assert np.array_equal(forward.breakpoints, backward.breakpoints)
    assert np.array_equal(backward.bernstein, -forward.bernstein)


def test_zero_distance_is_a_constant_reference():
    reference = mrff.motion_profile(0.0, velocity=1.0, acceleration=1.0, jerk=1.0)
    assert reference.degree == 3
    t = np.linspace(-1.0, 2.0, 31)
    assert np.all(reference(t) == 0.0)
    assert np.all(reference(t, derivative=1) == 0.0)
    assert reference.end == 1.0
    assert mrff.motion_profile([0.0, 0.0], velocity=1.0, acceleration=1.0, grid=0.01).end == 0.01


def test_a_zero_axis_among_moving_ones_stays_at_zero():
    reference = mrff.motion_profile([0.4, 0.0], **_limits(3))
    t = np.linspace(0.0, reference.end, 201)
    assert np.all(reference(t)[:, 1] == 0.0)
    assert reference.final_value.tolist() == [0.4, 0.0]


# ---- several axes ------------------------------------------------------------------------
@pytest.mark.parametrize("order", [2, 3, 4])
def test_synchronized_axes_start_and_end_together_within_their_limits(order):
    distance = [1.0, -0.2, 0.05]
    limits = _limits(order)
    limits["velocity"] = [1.0, 2.0, 0.5]
    reference = mrff.motion_profile(distance, **limits, names=["x", "y", "z"])
    alone = [
        mrff.motion_profile(
            d, **{k: (v[i] if isinstance(v, list) else v) for k, v in limits.items()}
        )
        for i, d in enumerate(distance)
    ]
    assert reference.names == ("x", "y", "z")
    assert reference.end == pytest.approx(max(r.end for r in alone), rel=1e-14)
    assert np.array_equal(reference.final_value, distance)
    for axis in range(3):
        moving = reference.output(axis)
        assert moving.breakpoints[0] == 0.0
        # every axis moves until the common end
        assert abs(moving(reference.end * (1 - 1e-3), derivative=1)[0, 0]) > 0.0
    values = [limits[name] for name in NAMES[:order]]
    _check_within_limits(reference, order, np.array([np.broadcast_to(v, 3) for v in values]).T)
    # a time scaling: the stretched axis is its own move at t / k
    k = reference.end / alone[1].end
    t = np.linspace(0.0, reference.end, 101)
    assert np.allclose(reference(t)[:, 1], alone[1](t / k)[:, 0], rtol=0, atol=1e-12)


def test_unsynchronized_axes_take_their_own_times():
    reference = mrff.motion_profile([1.0, 0.1], **_limits(3), synchronize=False)
    alone = mrff.motion_profile(0.1, **_limits(3))
    assert reference.output(1).breakpoints[-1] == alone.end or np.isclose(
        reference(np.array([alone.end]))[0, 1], 0.1, rtol=1e-14
    )
    t = np.linspace(0.0, reference.end, 301)
    assert np.allclose(reference(t)[:, 1], alone(t)[:, 0], rtol=0, atol=1e-14)


# ---- the frame grid ----------------------------------------------------------------------
@pytest.mark.parametrize("order", [2, 3, 4])
@pytest.mark.parametrize("t0", [0.0, 0.0123])
def test_grid_puts_every_break_point_on_a_frame_within_the_limits(order, t0):
    T_f = 4e-4
    distance = [1e-3, -2.5e-3]
    limits = _limits(order, v=0.05, a=1.0, j=100.0, s=1e5)
    reference = mrff.motion_profile(distance, **limits, t0=t0, grid=T_f)
    frames = np.round((reference.breakpoints - t0) / T_f)
    # on the frame grid to float rounding: the frame period rounded up to the quantum, so
    # frame C is off by at most C + 1 quanta (and t0 rounded to one)
    drift = np.abs(reference.breakpoints - (t0 + frames * T_f))
    assert np.all(drift <= (frames + 2) * _quantum(reference)), drift
    assert np.array_equal(reference.final_value, distance)
    assert np.all(reference.continuity >= order - 1)
    _check_within_limits(reference, order, list(limits.values()))
    optimal = max(mrff.motion_profile(d, **limits).end for d in distance)
    duration = reference.end - t0
    assert optimal <= duration <= optimal + (2**order - 1) * T_f * (1 + 1e-12)


def test_grid_on_one_axis_rounds_up_every_phase():
    reference = mrff.motion_profile(1.0, **_limits(3), grid=0.03)
    widths = np.diff(reference.breakpoints) / 0.03
    assert np.allclose(widths, np.round(widths), rtol=0, atol=1e-9)
    assert reference.end == pytest.approx(0.03 * np.round(reference.end / 0.03), rel=1e-15)


# ---- exact tracking on the paper's stage ---------------------------------------------------
@pytest.mark.slow
def test_snap_limited_two_axis_move_gives_exact_ptc_on_the_stage():
    plant = mrff.models.TwoDofStage().plant()
    design = mrff.MultirateFeedforward(plant, T_u=200e-6)
    stroke = np.array([1e-3, 2e-3])
    profile = mrff.motion_profile(
        stroke, velocity=0.05, acceleration=1.0, jerk=100.0, snap=1e5, grid=design.T_f
    )
    xd = mrff.state_trajectory(plant, profile)
    signal = design.input(xd, duration=profile.end + 0.02)
    errors = mrff.tracking_errors(mrff.simulate(plant, signal), profile)
    assert np.all(errors.frame <= 1e-12 * stroke), errors.frame


def test_state_trajectory_asks_for_a_jerk_limited_profile_at_relative_degree_three():
    # a triple lag: relative degree 3, so u_d uses y''' and y'' must be continuous
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -3.0, -3.0]])
    plant = (A, np.array([[0.0], [0.0], [1.0]]), np.array([[1.0, 0.0, 0.0]]))
    trapezoid = mrff.motion_profile(1.0, velocity=1.0, acceleration=2.0)
    with pytest.raises(SmoothnessError, match=r"C\^2"):
        mrff.state_trajectory(plant, trapezoid)
    mrff.state_trajectory(plant, mrff.motion_profile(1.0, **_limits(3)))


# ---- bad inputs --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("arguments", "error", "words"),
    [
        (dict(distance=1.0, velocity=0.0, acceleration=1.0), ParameterError, "velocity"),
        (dict(distance=1.0, velocity=1.0, acceleration=-2.0), ParameterError, "acceleration"),
        (dict(distance=1.0, velocity=1.0, acceleration=1.0, jerk=0.0), ParameterError, "jerk"),
        (dict(distance=1.0, velocity=1.0, acceleration=1.0, snap=1.0), ParameterError, "jerk"),
        (
            dict(distance=1.0, velocity=1.0, acceleration=1.0, jerk=1.0, snap=-1.0),
            ParameterError,
            "snap",
        ),
        (dict(distance=math.nan, velocity=1.0, acceleration=1.0), NonFiniteError, "distance"),
        (dict(distance=1.0, velocity=math.inf, acceleration=1.0), NonFiniteError, "velocity"),
        (dict(distance=1.0, velocity=1.0, acceleration=math.nan), NonFiniteError, "acceleration"),
        (dict(distance="1", velocity=1.0, acceleration=1.0), MRFFTypeError, "distance"),
        (dict(distance=1.0, velocity=None, acceleration=1.0), MRFFTypeError, "velocity"),
        (
            dict(distance=[1.0, 2.0], velocity=[1.0, 2.0, 3.0], acceleration=1.0),
            DimensionError,
            "velocity",
        ),
        (dict(distance=[[1.0]], velocity=1.0, acceleration=1.0), DimensionError, "distance"),
        (dict(distance=[], velocity=1.0, acceleration=1.0), DimensionError, "distance"),
        (dict(distance=1.0, velocity=1.0, acceleration=1.0, grid=0.0), ParameterError, "grid"),
        (dict(distance=1.0, velocity=1.0, acceleration=1.0, grid=math.nan), NonFiniteError, "grid"),
        (dict(distance=1.0, velocity=1.0, acceleration=1.0, t0=math.inf), NonFiniteError, "t0"),
        (
            dict(distance=1.0, velocity=1.0, acceleration=1.0, synchronize="yes"),
            MRFFTypeError,
            "synchronize",
        ),
        (
            dict(distance=[1.0, 2.0], velocity=1.0, acceleration=1.0, names=["x"]),
            DimensionError,
            "names",
        ),
        (
            dict(distance=1.0, velocity=1.0, acceleration=1.0, jerk=1e300, snap=1e300),
            ParameterError,
            "resolution",
        ),
    ],
)
def test_bad_inputs_are_refused_with_the_parameter_named(arguments, error, words):
    distance = arguments.pop("distance")
    with pytest.raises(error, match=words):
        mrff.motion_profile(distance, **arguments)


# ---- [reference] limits in the design file -------------------------------------------------
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _design_file(tmp_path, reference: str):
    """examples/stage.toml with its [reference] table replaced."""
    text = (EXAMPLES / "stage.toml").read_text()
    plant = text[: text.index("[reference]")]
    design = text[text.index("[design]") :] if "[design]" in text else ""
    path = tmp_path / "stage_limits.toml"
    path.write_text(plant + "[reference]\n" + reference + "\n" + design)
    return path


def test_design_file_reference_from_limits(tmp_path):
    path = _design_file(
        tmp_path,
        "stroke = [1e-4, 1e-4]\nvelocity = 0.02\nacceleration = [2.0, 3.0]\n"
        "jerk = 500.0\nsnap = 1e6\nt0 = 0.001",
    )
    reference = mrff.read_design_file(path).reference
    expected = mrff.motion_profile(
        [1e-4, 1e-4], velocity=0.02, acceleration=[2.0, 3.0], jerk=500.0, snap=1e6, t0=0.001
    )
    assert reference.names == ("x_m", "theta_y")
    assert np.array_equal(reference.breakpoints, expected.breakpoints)
    assert np.array_equal(reference.bernstein, expected.bernstein)


def test_mrff_design_runs_with_a_limits_reference(tmp_path, capsys):
    path = _design_file(
        tmp_path, "stroke = [1e-4, -5e-5]\nvelocity = 0.02\nacceleration = 2.0\njerk = 500.0"
    )
    code = main(["design", str(path), "--T-u", "200e-6", "--out", str(tmp_path / "ff")])
    out = capsys.readouterr().out
    assert code == 0, out
    error = float(re.search(r"max relative frame error: (\S+)", out).group(1))
    assert error < 1e-12
    assert (tmp_path / "ff.csv").exists()


@pytest.mark.parametrize(
    ("reference", "words"),
    [
        ("stroke = [1e-4, 1e-4]\nduration = 0.02\nvelocity = 0.1\nacceleration = 1.0", "not both"),
        ("stroke = [1e-4, 1e-4]\norder = 5\nvelocity = 0.1\nacceleration = 1.0", "not both"),
        ("stroke = [1e-4, 1e-4]\nvelocity = 0.1", "missing acceleration"),
        ("stroke = [1e-4, 1e-4]", "missing duration"),
        ("stroke = [1e-4, 1e-4]\nvelocity = 0.1\nacceleration = -1.0", "acceleration"),
        ("stroke = [1e-4, 1e-4]\nvelocity = 0.1\nacceleration = 1.0\nsnap = 1e6", "jerk"),
        ("stroke = [1e-4, 1e-4]\nvelocity = [0.1, 0.2, 0.3]\nacceleration = 1.0", "velocity"),
        ("stroke = [1e-4, 1e-4]\nvelocity = 'fast'\nacceleration = 1.0", "velocity"),
        ("stroke = [1e-4, 1e-4]\nvelocity = 0.1\nacceleration = 1.0\njrek = 5.0", "jrek"),
    ],
)
def test_design_file_limits_errors(tmp_path, reference, words):
    path = _design_file(tmp_path, reference)
    with pytest.raises(mrff.errors.FileFormatError, match=words):
        mrff.read_design_file(path)


def test_random_multi_axis_moves_anywhere_in_time():
    # several axes, shifted starts, on and off a grid: exact ends, C^(order-1), within limits
    rng = np.random.default_rng(15)
    for _ in range(60):
        order, count = int(rng.integers(2, 5)), int(rng.integers(1, 4))
        distance = 10.0 ** rng.uniform(-4, 0, count) * rng.choice([-1.0, 1.0], count)
        limits = [10.0 ** (rng.uniform(-1.5, 1.5, count) + k) for k in range(order)]
        grid = None if rng.random() < 0.4 else 10.0 ** rng.uniform(-4, -2)
        t0 = 0.0 if rng.random() < 0.5 else rng.uniform(-1.0, 1.0)
        synchronize = bool(rng.random() < 0.8)
        reference = mrff.motion_profile(
            distance,
            **dict(zip(NAMES, limits, strict=False)),
            grid=grid,
            t0=t0,
            synchronize=synchronize,
        )
        assert np.array_equal(reference.final_value, distance)
        assert np.all(reference.continuity >= order - 1)
        _check_within_limits(reference, order, np.array(limits).T)
        if synchronize:
            for axis in range(count):
                assert reference.output(axis).end == reference.end


def test_knot_table_round_trip_keeps_the_profile(tmp_path):
    profile = mrff.motion_profile(
        [1e-4, -5e-5], velocity=0.02, acceleration=2.0, jerk=500.0, snap=1e6, t0=0.001
    )
    mrff.write_reference_csv(tmp_path / "profile.csv", profile)
    back = mrff.read_reference_csv(tmp_path / "profile.csv")
    assert np.array_equal(back.breakpoints, profile.breakpoints)
    assert np.all(back.continuity >= 3)
    t = np.linspace(0.0, profile.end + 1e-3, 2001)
    for r in range(3):  # knots to 17 digits: values and low derivatives to round-off
        bound = 4.0 * (_evaluation_bound(profile, r) + _evaluation_bound(back, r)).max(axis=0)
        assert np.all(np.abs(back(t, r) - profile(t, r)).max(axis=0) <= bound)
