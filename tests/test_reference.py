"""Tests of mrff.reference: point_to_point moves and piecewise-polynomial references."""

from __future__ import annotations

import functools
import math
import pickle

import numpy as np
import pytest
import scipy.interpolate
import sympy

import mrff
from mrff.errors import DimensionError, MRFFTypeError, NonFiniteError, ParameterError
from mrff.reference import Reference, rest_to_rest_polynomial


@functools.cache
def _symbolic_move(order: int):
    """The rest-to-rest polynomial derived in sympy from its boundary conditions (a linear
    system in the coefficients, solved in rationals)."""
    s = sympy.symbols("s")
    k = (order - 1) // 2
    coefficients = sympy.symbols(f"a0:{order + 1}")
    polynomial = sum(c * s**i for i, c in enumerate(coefficients))
    equations = [polynomial.subs(s, 0), polynomial.subs(s, 1) - 1]
    for derivative in range(1, k + 1):
        equations.append(sympy.diff(polynomial, s, derivative).subs(s, 0))
        equations.append(sympy.diff(polynomial, s, derivative).subs(s, 1))
    solution = sympy.solve_linear_system(
        sympy.Matrix(
            [
                [e.coeff(c) for c in coefficients] + [-e.subs(dict.fromkeys(coefficients, 0))]
                for e in equations
            ]
        ),
        *coefficients,
    )
    return s, sympy.expand(polynomial.subs(solution))


@pytest.mark.parametrize("order", [3, 5, 7, 9])
def test_normalized_polynomial_matches_sympy(order):
    s, polynomial = _symbolic_move(order)
    expected = [float(polynomial.coeff(s, i)) for i in range(order + 1)]
    np.testing.assert_array_equal(rest_to_rest_polynomial(order), expected)


def test_paper_move_values_and_derivatives_against_sympy():
    stroke, duration = np.array([1e-4, 2e-4]), 0.02
    reference = mrff.point_to_point(stroke, duration, names=["x_m", "theta_y"])
    s, polynomial = _symbolic_move(7)
    t = sympy.symbols("t")
    move = polynomial.subs(s, t / sympy.Rational(1, 50))
    instants = np.array([0.001, 0.0073, 0.01, 0.0155, 0.0199])
    for derivative in range(9):
        symbolic = sympy.lambdify(t, sympy.diff(move, t, derivative))
        expected = np.array([float(symbolic(sympy.Float(x, 30))) for x in instants])
        scale = np.max(np.abs(expected)) + duration ** (-derivative)
        np.testing.assert_allclose(
            reference(instants, derivative),
            expected[:, None] * stroke[None, :],
            rtol=1e-9,
            atol=1e-12 * scale * stroke.max(),
        )
    assert reference.names == ("x_m", "theta_y")


def test_rest_before_and_hold_after():
    reference = mrff.point_to_point(1e-4, 0.02, t0=0.005)
    before = np.array([-1.0, 0.0, 0.004999])
    after = np.array([0.025, 0.03, 10.0])
    np.testing.assert_array_equal(reference(before), 0.0)
    np.testing.assert_allclose(reference(after), 1e-4, rtol=1e-14)
    for derivative in (1, 2, 5):
        np.testing.assert_array_equal(reference(np.r_[before, after], derivative), 0.0)
    assert reference.start == 0.005 and reference.end == pytest.approx(0.025)
    assert reference.starts_at_rest()


@pytest.mark.parametrize(("order", "expected"), [(3, 1), (5, 2), (7, 3), (9, 4)])
def test_continuity_at_the_ends(order, expected):
    reference = mrff.point_to_point([1e-4, 1e-4], 0.02, order=order)
    np.testing.assert_array_equal(reference.continuity, expected)
    np.testing.assert_array_equal(reference.smoothness, [expected, expected])


def test_continuity_detects_a_jump_in_a_user_reference():
    # a ramp: its velocity jumps at both ends (value continuous), smooth across 1
    ppoly = scipy.interpolate.PPoly(np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([0.0, 1.0, 2.0]))
    reference = Reference.from_ppoly(ppoly)
    np.testing.assert_array_equal(reference.continuity[:, 0], [0, 2, 0])


def test_from_bpoly_hermite_data():
    # BPoly.from_derivatives: position, velocity, acceleration at knots -> exact quintic
    knots = [0.0, 0.5, 1.0]
    data = [[0.0, 0.0, 0.0], [0.5, 1.2, 0.0], [1.0, 0.0, 0.0]]
    bpoly = scipy.interpolate.BPoly.from_derivatives(knots, data)
    reference = Reference.from_ppoly(bpoly)
    t = np.linspace(0, 1, 11)[:-1]
    np.testing.assert_allclose(reference(t)[:, 0], bpoly(t), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(reference(t, 2)[:, 0], bpoly(t, 2), rtol=1e-10, atol=1e-12)
    assert reference.continuity[1, 0] >= 2


def test_stack_on_union_of_breakpoints():
    first = mrff.point_to_point(1e-4, 0.02)
    second = mrff.point_to_point(2e-4, 0.01, t0=0.015, order=5)
    stacked = Reference.stack([first, second], names=["a", "b"])
    np.testing.assert_allclose(stacked.breakpoints, [0.0, 0.015, 0.02, 0.025])
    t = np.linspace(-0.005, 0.03, 71)
    for derivative in range(4):
        expected = np.hstack([first(t, derivative), second(t, derivative)])
        np.testing.assert_allclose(
            stacked(t, derivative), expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max()
        )
    np.testing.assert_array_equal(stacked.smoothness, [3, 2])
    assert stacked.names == ("a", "b")


def test_stack_renumbers_clashing_default_names():
    stacked = Reference.stack([mrff.point_to_point(1.0, 1.0), mrff.point_to_point(1.0, 1.0)])
    assert stacked.names == ("y[0]", "y[1]")


def test_derivatives_at_one_sided():
    reference = mrff.point_to_point(1.0, 1.0)
    left = reference.derivatives_at(1.0, 6, side="left")
    right = reference.derivatives_at(1.0, 6, side="right")
    np.testing.assert_allclose(left[:4, 0], [1.0, 0.0, 0.0, 0.0], atol=1e-10)
    np.testing.assert_allclose(right[:, 0], [1.0, 0, 0, 0, 0, 0])
    assert abs(left[4, 0]) > 100.0  # the snap jumps at the end of an order-7 move


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: mrff.point_to_point(1.0, 0.0), ParameterError, "duration must be positive"),
        (lambda: mrff.point_to_point(1.0, -1.0), ParameterError, "duration"),
        (lambda: mrff.point_to_point(1.0, np.nan), NonFiniteError, "duration"),
        (lambda: mrff.point_to_point(1.0, 1.0, order=6), ParameterError, "order must be odd"),
        (lambda: mrff.point_to_point(1.0, 1.0, order=1), ParameterError, "at least 3"),
        (lambda: mrff.point_to_point(1.0, 1.0, order=7.0), MRFFTypeError, "order must be an int"),
        (lambda: mrff.point_to_point([np.nan], 1.0), NonFiniteError, "stroke"),
        (lambda: mrff.point_to_point([[1.0]], 1.0), DimensionError, "stroke must be"),
        (lambda: mrff.point_to_point([], 1.0), DimensionError, "stroke is empty"),
        (lambda: mrff.point_to_point([1.0, 2.0], 1.0, names=["a"]), DimensionError, "names"),
        (lambda: mrff.point_to_point(1.0, 1.0)([0.0], derivative=-1), ParameterError, "derivative"),
        (lambda: mrff.point_to_point(1.0, 1.0)([[0.0]]), DimensionError, "t must be"),
        (lambda: Reference([0.0, 0.0], np.zeros((2, 1, 1))), ParameterError, "increasing"),
        (lambda: Reference([0.0, 1.0], np.zeros((2, 3, 1))), DimensionError, "coefficients"),
        (lambda: Reference.from_ppoly([1, 2]), MRFFTypeError, "PPoly"),
        (lambda: Reference.stack([]), MRFFTypeError, "stack"),
    ],
)
def test_bad_input(call, error, match):
    with pytest.raises(error, match=match):
        call()


# ---- normalized time: exact holds, continuity at any order and duration ------------------
DURATIONS = [5.0, 0.02, 3e-3, 7.3e3]


def _bernstein_move(order: int) -> sympy.Poly:
    """The rest-to-rest polynomial in rationals, ``sum_{i > k} C(d, i) s^i (1 - s)^(d - i)``
    (sympy ``Poly``); its boundary conditions are checked where it is used."""
    s = sympy.symbols("s")
    k = (order - 1) // 2
    terms = sum(
        sympy.binomial(order, i) * s**i * (1 - s) ** (order - i) for i in range(k + 1, order + 1)
    )
    return sympy.Poly(sympy.expand(terms), s)


def _exact_continuity(order: int) -> int:
    """Continuity of the rest-to-rest polynomial at its ends, counted exactly in rationals."""
    polynomial = _bernstein_move(order)
    assert polynomial.eval(0) == 0 and polynomial.eval(1) == 1
    k = 0
    while all(polynomial.diff((polynomial.gens[0], k + 1)).eval(end) == 0 for end in (0, 1)):
        k += 1
    return k


@pytest.mark.parametrize("order", range(3, 22, 2))
def test_continuity_of_every_order_and_duration_against_sympy(order):
    expected = _exact_continuity(order)
    assert expected == (order - 1) // 2
    for duration in DURATIONS:
        move = mrff.point_to_point([1.0, -3e-4], duration, order=order, t0=0.1)
        np.testing.assert_array_equal(move.continuity, expected)
        # the same move given as power coefficients in t (rounded), and as a PPoly
        again = Reference(move.breakpoints, move.coefficients)
        np.testing.assert_array_equal(again.continuity, expected)
        np.testing.assert_array_equal(Reference.from_ppoly(move.ppoly).smoothness, expected)


@pytest.mark.parametrize("order", [23, 31, 39])
def test_high_orders_are_exact(order):
    """Beyond the power basis' reach (order 41 once ended at 0): values against rationals."""
    polynomial = _bernstein_move(order)
    assert _exact_continuity(order) == (order - 1) // 2
    move = mrff.point_to_point(1.0, 1.0, order=order)
    np.testing.assert_array_equal(move.continuity, (order - 1) // 2)
    tau = [sympy.Rational(v) for v in (0, 1, 37, 50, 90, 999)]
    tau = [v / 1000 if v > 1 else v for v in tau]
    for derivative in (0, 1, 2):
        exact = polynomial.diff((polynomial.gens[0], derivative)) if derivative else polynomial
        expected = np.array([float(exact.eval(v)) for v in tau])
        # de Casteljau on the j-th differences (|.| <= 2^j) times d!/(d-j)!: a few d
        # round-offs of that scale
        scale = 2.0**derivative * math.perm(order, derivative)
        bound = 4 * (order + 1) * np.finfo(float).eps * scale
        values = move(np.array([float(v) for v in tau]), derivative)[:, 0]
        np.testing.assert_allclose(values, expected, rtol=0, atol=bound)
    assert move([1.0, 2.0])[:, 0].tolist() == [1.0, 1.0]


@pytest.mark.parametrize("duration", [*DURATIONS, 1e300, 1e-200])
@pytest.mark.parametrize("stroke", [1e-4, 0.1, 3.3e-7])
def test_holds_exactly_its_stroke(duration, stroke):
    t0 = 0.25 * duration
    move = mrff.point_to_point(stroke, duration, order=13, t0=t0)
    after = t0 + duration * np.array([1.0, 1.5, 3.0])
    assert np.all(move(after) == stroke)
    assert np.all(move([0.0, t0]) == 0.0)
    assert np.all(np.isfinite(move(t0 + duration * np.linspace(0, 1, 11))))


def test_stack_merges_break_points_a_rounding_apart():
    first = mrff.point_to_point(1.0, 0.3)
    second = mrff.point_to_point(2.0, 0.2, t0=0.1)  # ends at 0.1 + 0.2 != 0.3
    stacked = Reference.stack([first, second])
    assert stacked.breakpoints.size == 3
    np.testing.assert_array_equal(stacked.smoothness, [3, 3])


def test_pickle_keeps_values_and_read_only_flags():
    move = Reference.stack([mrff.point_to_point(1e-4, 0.02), mrff.point_to_point(2e-4, 0.01)])
    again = pickle.loads(pickle.dumps(move))
    t = np.linspace(-0.01, 0.03, 41)
    np.testing.assert_array_equal(again(t, 2), move(t, 2))
    np.testing.assert_array_equal(again.coefficients, move.coefficients)
    for array in (again.breakpoints, again.bernstein, again.continuity, again.coefficients):
        assert not array.flags.writeable


def test_output_selects_one_output_exactly():
    reference = mrff.point_to_point([100e-6, -3e-3], 0.02, names=["x_m", "theta_y"])
    t = np.linspace(-0.01, 0.03, 401)
    for axis, name in enumerate(["x_m", "theta_y"]):
        single = reference.output(axis)
        assert single.names == (name,)
        np.testing.assert_array_equal(single.continuity[:, 0], reference.continuity[:, axis])
        for derivative in range(4):
            np.testing.assert_array_equal(
                single(t, derivative=derivative)[:, 0], reference(t, derivative=derivative)[:, axis]
            )
    with pytest.raises(mrff.errors.ParameterError, match="index"):
        reference.output(2)
