"""Tests of mrff.models.TwoDofStage against the equations of motion (50)-(52)."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
import sympy

from mrff.errors import NonFiniteError, ParameterError
from mrff.models import TwoDofStage


def _symbolic_transfer(stage: TwoDofStage, s: complex) -> np.ndarray:
    """G(s) from eqs. (50)-(52) written out in sympy (Laplace domain, zero initial state)."""
    x, th, fx, tau = sympy.symbols("x th fx tau")
    S = sympy.nsimplify(s) if isinstance(s, int) else s
    p = {f.name: sympy.Float(getattr(stage, f.name), 30) for f in dataclasses.fields(stage)}
    eq50 = (
        ((p["M_x1"] + p["M_x2"]) * S**2 + p["C_x1"] * S + p["K_x1"]) * x
        + p["M_x2"] * p["L_g2"] * S**2 * th
        - fx
    )
    eq51 = (
        ((p["M_x2"] * p["L_g2"] ** 2 + p["J_thetay"]) * S**2 + p["C_thetay"] * S + p["K_thetay"])
        * th
        + p["M_x2"] * p["L_g2"] * (S**2 * x - p["g"] * th)
        - tau
        - fx * p["L_fx"]
    )
    result = np.zeros((2, 2), dtype=complex)
    for column, inputs in enumerate(({fx: 1, tau: 0}, {fx: 0, tau: 1})):
        solution = sympy.solve([eq50.subs(inputs), eq51.subs(inputs)], [x, th])
        x_m = solution[x] + p["L_m"] * solution[th]
        result[0, column] = complex(sympy.N(x_m))
        result[1, column] = complex(sympy.N(solution[th]))
    return result


def test_plant_matches_equations_of_motion(stage):
    plant = stage.plant()
    for s in (0.0, 3j, 2j * np.pi * 17.0, -5.0 + 40j, 2j * np.pi * 2500.0):
        expected = _symbolic_transfer(stage, sympy.sympify(s))
        actual = np.asarray(plant(s))
        np.testing.assert_allclose(actual, expected, rtol=1e-10)


def test_plant_labels(stage):
    plant = stage.plant()
    assert plant.state_labels == ["x_g1", "dx_g1", "theta_y", "dtheta_y"]
    assert plant.input_labels == ["f_x", "tau_y"]
    assert plant.output_labels == ["x_m", "theta_y"]
    assert plant.dt == 0


def test_gravity_lowers_pitch_stiffness_when_cog_is_above():
    stage = TwoDofStage(L_g2=0.051)
    assert stage.pitch_stiffness == pytest.approx(1200.0 - 5.3 * 0.051 * 9.80665)
    no_gravity = TwoDofStage(g=0.0)
    assert no_gravity.stiffness_matrix[1, 1] == 1200.0


@pytest.mark.parametrize("kind", ["decoupled", "dominant"])
def test_siso_nominal_matches_diagonal_at_dc(stage, kind):
    plant = stage.plant()
    for axis, model in enumerate(stage.siso_nominal(kind)):
        assert model.nstates == 2
        if kind == "dominant":
            np.testing.assert_allclose(
                control.dcgain(model), control.dcgain(plant)[axis, axis], rtol=1e-12
            )
        else:
            expected = 1.0 / stage.stiffness_matrix[axis, axis]
            np.testing.assert_allclose(control.dcgain(model), expected, rtol=1e-12)


def test_decoupled_nominal_is_single_axis_model(stage):
    g2_x, g2_theta = stage.siso_nominal("decoupled")
    for model, axis in ((g2_x, 0), (g2_theta, 1)):
        s = 2j * np.pi * 40.0
        expected = 1.0 / (
            stage.mass_matrix[axis, axis] * s**2
            + stage.damping_matrix[axis, axis] * s
            + stage.stiffness_matrix[axis, axis]
        )
        np.testing.assert_allclose(complex(np.asarray(model(s)).squeeze()), expected, rtol=1e-12)
    assert g2_x.input_labels == ["f_x"] and g2_theta.output_labels == ["theta_y"]


def test_dominant_nominal_poles_are_poles_of_the_plant(stage):
    plant_poles = np.linalg.eigvals(stage.plant().A)
    for model in stage.siso_nominal("dominant"):
        for pole in np.linalg.eigvals(model.A):
            assert np.min(np.abs(plant_poles - pole)) < 1e-8 * abs(pole)


@pytest.mark.parametrize(
    ("changes", "error", "match"),
    [
        ({"M_x1": -0.1}, ParameterError, "M_x1 must be positive"),
        ({"M_x2": 0.0}, ParameterError, "M_x2 must be positive"),
        ({"J_thetay": -1.0}, ParameterError, "J_thetay"),
        ({"K_x1": 0.0}, ParameterError, "K_x1"),
        ({"C_x1": -1.0}, ParameterError, "C_x1 must be non-negative"),
        ({"K_thetay": 1.0, "L_g2": 0.5}, ParameterError, "gravity"),
        ({"g": np.nan}, NonFiniteError, "g must be finite"),
        ({"g": -9.8}, ParameterError, "g must be non-negative"),
    ],
)
def test_impossible_parameters(changes, error, match):
    with pytest.raises(error, match=match):
        TwoDofStage(**changes)


def test_bad_nominal_kind(stage):
    with pytest.raises(ParameterError, match="kind"):
        stage.siso_nominal("exact")


def test_dominant_nominal_of_an_overdamped_stage_is_refused():
    overdamped = TwoDofStage(C_x1=2000.0, C_thetay=100.0)
    with pytest.raises(ParameterError, match=r"no resonance.*decoupled"):
        overdamped.siso_nominal("dominant")
    assert len(overdamped.siso_nominal("decoupled")) == 2
