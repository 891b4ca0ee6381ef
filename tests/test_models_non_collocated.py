"""Tests of mrff.models.NonCollocatedStage: a stage with continuous-time unstable zeros."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import assert_same_roots
from mrff import invariant_zeros
from mrff.errors import NonFiniteError, ParameterError
from mrff.models import NonCollocatedStage


def _newton_euler_transfer(stage: NonCollocatedStage) -> sympy.Expr:
    """x_m / f_x in sympy from Newton-Euler about the CoG (coordinates x_g, theta_y).

    Forces on the body: f_x at height L_fx, the x support ``-K_x x - C_x x'`` at the CoR
    (height 0, ``x = x_g - L_g theta``), the pitch support torque, gravity at the CoG and
    the canceller's reaction ``M g`` at the CoR. A horizontal force at height ``h`` gives
    the torque ``(h - L_g) F`` about the CoG; the vertical reaction at the CoR, which sits
    ``-L_g theta`` from the CoG horizontally, gives ``M g L_g theta``.
    """
    s, x_g, theta, force = sympy.symbols("s x_g theta f")
    p = {f.name: sympy.Rational(getattr(stage, f.name)) for f in dataclasses.fields(stage)}
    x_cor = x_g - p["L_g"] * theta
    support = -(p["K_x"] + p["C_x"] * s) * x_cor
    translation = sympy.Eq(p["M_x"] * s**2 * x_g, force + support)
    rotation = sympy.Eq(
        p["J_thetay"] * s**2 * theta,
        (p["L_fx"] - p["L_g"]) * force
        + (0 - p["L_g"]) * support
        - (p["K_thetay"] + p["C_thetay"] * s) * theta
        + p["M_x"] * p["g"] * p["L_g"] * theta,
    )
    solution = sympy.solve([translation, rotation], [x_g, theta], dict=True)[0]
    x_m = x_cor.subs(solution) + p["L_m"] * solution[theta]
    return sympy.cancel(sympy.together(x_m / force)), s


@pytest.fixture(scope="module")
def nc_stage() -> NonCollocatedStage:
    return NonCollocatedStage()


def test_default_has_unstable_real_zero_and_stable_poles(nc_stage):
    zeros = nc_stage.zeros
    assert zeros.size == 2 and np.all(zeros.imag == 0.0)
    unstable = zeros[zeros.real > 0.0].real
    assert unstable.size == 1
    assert 2 * np.pi * 10.0 < unstable[0] < 2 * np.pi * 300.0
    assert not nc_stage.is_minimum_phase
    poles = np.linalg.eigvals(nc_stage.plant().A)
    assert np.all(poles.real < 0.0)


def test_transfer_function_matches_newton_euler(nc_stage):
    transfer, s = _newton_euler_transfer(nc_stage)
    numerator, denominator = sympy.fraction(transfer)
    expected_zeros = np.array(sympy.Poly(numerator, s).nroots(n=30), dtype=complex)
    assert_same_roots(nc_stage.zeros, expected_zeros, rtol=1e-12)
    plant = nc_stage.plant()
    evaluate = sympy.lambdify(s, transfer, "mpmath")
    for point in (0.0, 3j, 2j * np.pi * 17.0, -5.0 + 40j, 2j * np.pi * 2500.0):
        expected = complex(evaluate(sympy.nsimplify(point)))
        actual = complex(np.asarray(plant(point)).squeeze())
        np.testing.assert_allclose(actual, expected, rtol=1e-10)
    # the numerator coefficients are the closed forms of the docstring, up to a common factor
    coefficients = sympy.Poly(numerator, s).all_coeffs()
    leading_ratio = float(coefficients[0]) / nc_stage.numerator[0]
    np.testing.assert_allclose(
        np.array(coefficients, dtype=float) / leading_ratio, nc_stage.numerator, rtol=1e-12
    )
    assert sympy.Poly(denominator, s).degree() == 4


def test_analytic_zeros_match_invariant_and_control_zeros(nc_stage):
    plant = nc_stage.plant()
    assert_same_roots(invariant_zeros(plant), nc_stage.zeros, rtol=1e-9)
    assert_same_roots(control.zeros(plant), nc_stage.zeros, rtol=1e-9)


def test_wrong_way_start(nc_stage):
    """Beyond the centre of percussion the first motion is opposite to the static one."""
    plant = nc_stage.plant()
    A, B, C = (np.asarray(m) for m in (plant.A, plant.B, plant.C))
    np.testing.assert_allclose(C @ B, 0.0, atol=1e-18)
    initial_acceleration = (C @ A @ B).item()
    np.testing.assert_allclose(
        initial_acceleration, nc_stage.numerator[0] / (nc_stage.M_x * nc_stage.J_thetay), rtol=1e-12
    )
    assert initial_acceleration < 0.0 < control.dcgain(plant)


def _routh_unstable_count(stage: NonCollocatedStage) -> int:
    """Right-half-plane roots of n_2 s^2 + n_1 s + n_0: sign changes in (n_2, n_1, n_0)."""
    signs = np.sign([c for c in stage.numerator if c != 0.0])
    return int(np.count_nonzero(signs[1:] != signs[:-1]))


@pytest.mark.parametrize(
    ("changes", "unstable_count", "complex_pair"),
    [
        ({}, 1, False),
        ({"L_m": 0.3}, 1, False),
        ({"L_m": 0.073}, 2, False),  # just below the centre of percussion: two real
        ({"L_m": 0.05}, 2, True),  # n_1 < 0 < n_2, n_0
        ({"L_m": 0.03}, 0, True),  # below L_fx L_m = -C_thetay / C_x
        ({"L_m": -0.20}, 0, True),  # the sensor at the actuation height: collocated
        ({"L_m": -0.028}, 0, True),  # Table I's sensor height
        ({"L_fx": -0.0026, "L_m": 0.16}, 0, True),  # force near the CoR
        ({"L_fx": -0.052, "L_m": 0.5, "K_x": 1e5}, 1, False),  # n_0 < 0 < n_2
        ({"L_fx": -1.0, "L_m": 1.0}, 0, True),  # all three coefficients negative
    ],
)
def test_regimes_of_the_zeros(changes, unstable_count, complex_pair):
    stage = NonCollocatedStage(**changes)
    zeros = stage.zeros
    assert_same_roots(invariant_zeros(stage.plant()), zeros, rtol=1e-9)
    assert np.count_nonzero(zeros.real > 0.0) == unstable_count == _routh_unstable_count(stage)
    assert bool(np.all(zeros.imag != 0.0)) == complex_pair
    assert stage.is_minimum_phase == (unstable_count == 0)


def test_zero_goes_through_infinity_at_the_centre_of_percussion():
    base = NonCollocatedStage()
    # n_2 = 0 at this sensor height
    critical = base.L_g + base.J_thetay / (base.M_x * (base.L_g - base.L_fx))
    above = [NonCollocatedStage(L_m=critical + d).zeros for d in (1e-2, 1e-3, 1e-4)]
    below = [NonCollocatedStage(L_m=critical - d).zeros for d in (1e-2, 1e-3, 1e-4)]
    stable_above = [z.real.min() for z in above]
    unstable_below = [z.real.max() for z in below]
    assert np.all(np.diff(stable_above) < 0.0) and stable_above[-1] < -1e4
    assert np.all(np.diff(unstable_below) > 0.0) and unstable_below[-1] > 1e4
    # the other zero stays unstable and finite on both sides
    np.testing.assert_allclose(above[-1].real.max(), below[-1].real.min(), rtol=0.2)


def test_relative_degree_three_at_the_centre_of_percussion():
    stage = NonCollocatedStage(M_x=1.0, J_thetay=0.25, J_thetax=0.25, L_g=0.0, L_fx=-0.5, L_m=0.5)
    assert stage.numerator[0] == 0.0
    assert stage.zeros.size == 1
    assert_same_roots(invariant_zeros(stage.plant()), stage.zeros, rtol=1e-9)


@settings(max_examples=25, deadline=None)
@given(
    L_fx=st.floats(-0.4, 0.4),
    L_m=st.floats(-0.4, 0.4),
    J_thetay=st.floats(0.02, 0.2),
    C_x=st.floats(10.0, 400.0),
)
def test_random_geometry_analytic_zeros_match_invariant_zeros(L_fx, L_m, J_thetay, C_x):
    stage = NonCollocatedStage(L_fx=L_fx, L_m=L_m, J_thetay=J_thetay, C_x=C_x)
    n_2 = stage.numerator[0]
    if abs(n_2) < 1e-6:
        return  # a zero near infinity: no finite reference to compare with
    assert_same_roots(invariant_zeros(stage.plant()), stage.zeros, rtol=1e-7)
    assert np.all(np.linalg.eigvals(stage.plant().A).real < 0.0)
    assert stage.is_minimum_phase == (_routh_unstable_count(stage) == 0)


def test_plant_labels(nc_stage):
    plant = nc_stage.plant()
    assert plant.state_labels == ["x", "dx", "theta_y", "dtheta_y"]
    assert plant.input_labels == ["f_x"] and plant.output_labels == ["x_m"]
    two_axis = nc_stage.plant_two_axis()
    assert two_axis.input_labels == ["f_x", "f_y"]
    assert two_axis.output_labels == ["x_m", "y_m"]
    assert two_axis.nstates == 8


def _two_axis_zeros_sympy(stage: NonCollocatedStage) -> np.ndarray:
    """Roots of det [[M s^2 + D s + K, -B_in], [C_out, 0]] for the x-y stage, in sympy.

    Written from the kinematics directly: CoG at (0, 0, L_g), forces and sensors on the z
    axis, a point at offset r moving by d + theta x r.
    """
    s = sympy.Symbol("s")
    p = {f.name: sympy.Rational(getattr(stage, f.name)) for f in dataclasses.fields(stage)}
    q = sympy.symbols("x y tx ty")
    dq = sympy.symbols("dx dy dtx dty")
    omega = sympy.Matrix([dq[2], dq[3], 0])

    def moved(r, coordinates):
        """Displacement d + theta x r of the body point r (or its rate, for rates)."""
        translation = sympy.Matrix([coordinates[0], coordinates[1], 0])
        return translation + sympy.Matrix([coordinates[2], coordinates[3], 0]).cross(
            sympy.Matrix(r)
        )

    r_g = [0, 0, p["L_g"]]
    v_g = moved(r_g, dq)
    inertia = sympy.Matrix(
        [[p["J_thetax"], p["J_xy"], 0], [p["J_xy"], p["J_thetay"], 0], [0, 0, 1]]
    )
    kinetic = (p["M_x"] * (v_g.T * v_g)[0] + (omega.T * inertia * omega)[0]) / 2
    mass = sympy.hessian(kinetic, dq)
    tilt = p["K_thetay"] - p["M_x"] * p["g"] * p["L_g"]
    stiffness = sympy.diag(p["K_x"], p["K_x"], tilt, tilt)
    damping = sympy.diag(p["C_x"], p["C_x"], p["C_thetay"], p["C_thetay"])
    force_point = [0, 0, p["L_fx"]]
    sensor_point = [0, 0, p["L_m"]]
    input_columns = []
    for axis in range(2):
        displacement = moved(force_point, q)[axis]
        input_columns.append([sympy.diff(displacement, qi) for qi in q])  # virtual work
    input_matrix = sympy.Matrix(input_columns).T
    output_matrix = sympy.Matrix(
        [[sympy.diff(moved(sensor_point, q)[axis], qi) for qi in q] for axis in range(2)]
    )
    pencil = mass * s**2 + damping * s + stiffness
    rosenbrock = sympy.BlockMatrix([[pencil, -input_matrix], [output_matrix, sympy.zeros(2, 2)]])
    determinant = sympy.Matrix(rosenbrock).det(method="berkowitz")
    return np.array(sympy.Poly(sympy.expand(determinant), s).nroots(n=30), dtype=complex)


def test_two_axis_zeros_match_sympy(nc_stage):
    plant = nc_stage.plant_two_axis()
    expected = _two_axis_zeros_sympy(nc_stage)
    assert expected.size == 4
    assert_same_roots(invariant_zeros(plant), expected, rtol=1e-8)
    assert np.count_nonzero(expected.real > 0.0) == 2
    assert np.all(np.linalg.eigvals(np.asarray(plant.A)).real < 0.0)
    response = np.asarray(plant(2j * np.pi * 20.0))
    assert abs(response[0, 1]) > 1e-3 * abs(response[0, 0])  # J_xy couples the planes


def test_two_axis_without_product_of_inertia_is_two_planes():
    stage = NonCollocatedStage(J_xy=0.0)
    roll_plane = NonCollocatedStage(J_thetay=stage.J_thetax)
    expected = np.concatenate([stage.zeros, roll_plane.zeros])
    assert_same_roots(invariant_zeros(stage.plant_two_axis()), expected, rtol=1e-9)


@pytest.mark.parametrize(
    ("changes", "error", "match"),
    [
        ({"M_x": 0.0}, ParameterError, "M_x must be positive"),
        ({"J_thetay": -0.1}, ParameterError, "J_thetay must be positive"),
        ({"J_thetax": 0.0}, ParameterError, "J_thetax must be positive"),
        ({"K_x": -1.0}, ParameterError, "K_x must be positive"),
        ({"K_thetay": 0.0}, ParameterError, "K_thetay must be positive"),
        ({"C_x": -1.0}, ParameterError, "C_x must be non-negative"),
        ({"C_thetay": -0.1}, ParameterError, "C_thetay must be non-negative"),
        ({"J_xy": 0.5}, ParameterError, "not positive definite"),
        ({"K_thetay": 1.0, "L_g": 0.5}, ParameterError, "gravity makes the pitch unstable"),
        ({"L_m": np.inf}, NonFiniteError, "L_m must be finite"),
    ],
)
def test_impossible_parameters(changes, error, match):
    with pytest.raises(error, match=match):
        NonCollocatedStage(**changes)


def test_docstring_examples():
    import doctest

    import mrff.models.non_collocated
    import mrff.models.six_dof

    for module in (mrff.models.non_collocated, mrff.models.six_dof):
        result = doctest.testmod(module)
        assert result.attempted > 0 and result.failed == 0, module.__name__


# ---- degenerate numerators: n_2 = n_1 = 0 (exact in binary floating point) -------------------
_DEGENERATE = {"M_x": 1.0, "L_g": 0.0, "L_fx": -0.5, "L_m": 0.5, "C_x": 0.0, "C_thetay": 0.0}


@pytest.mark.parametrize(
    ("changes", "count"),
    [
        ({"J_thetay": 0.25, "K_thetay": 1200.0}, 0),  # n_2 = n_1 = 0, n_0 = -50: no zeros
        ({"J_thetay": 0.5, "K_thetay": 1250.0}, 2),  # n_1 = n_0 = 0: a double zero at 0
    ],
)
def test_zeros_of_a_degenerate_numerator_match_numpy_roots(changes, count):
    stage = NonCollocatedStage(**_DEGENERATE, **changes)
    expected = np.roots(np.trim_zeros(np.array(stage.numerator), "f"))
    assert stage.zeros.size == count == expected.size
    np.testing.assert_allclose(np.sort_complex(stage.zeros), np.sort_complex(expected), atol=0)


def test_a_numerator_that_vanishes_is_refused():
    stage = NonCollocatedStage(**_DEGENERATE, J_thetay=0.25, K_thetay=1250.0)
    assert stage.numerator == (0.0, 0.0, 0.0)
    with pytest.raises(ParameterError, match="identically zero"):
        stage.zeros  # noqa: B018
