"""Tests of mrff.models.SixDofStage against an independent Lagrangian derivation in sympy."""

from __future__ import annotations

import dataclasses
import functools

import control
import numpy as np
import pytest
import sympy
from hypothesis import example, given, settings
from hypothesis import strategies as st

from mrff import invariant_zeros
from mrff.errors import DimensionError, NonFiniteError, ParameterError, UnsupportedPlantError
from mrff.models import SixDofStage


@functools.cache
def _lagrangian_model():
    """Linearized M, D, K, B_in, C_out of a rigid body, from exact kinematics in sympy.

    The attitude is parametrized by Z-Y-X Euler angles (R = Rz Ry Rx), not by the small
    rotation vector of the model. Positions of body points are ``d + R r``; the kinetic
    energy uses the body angular velocity ``vee(R^T R')``; the potential contains the
    supports and gravity with the canceller's upward force ``M g`` acting at the body point
    ``(r_gx, r_gy, 0)``. Everything is differentiated exactly and evaluated at rest. Returns
    a function of a SixDofStage giving the five numeric matrices.
    """
    q = sympy.symbols("x y z a b c")  # a, b, c: roll, pitch, yaw Euler angles
    dq = sympy.symbols("dx dy dz da db dc")
    mass, gravity = sympy.symbols("M g")
    J = sympy.Matrix(3, 3, lambda i, j: sympy.Symbol(f"J{min(i, j)}{max(i, j)}"))
    r_g = sympy.Matrix(sympy.symbols("rg0:3"))
    r_f = [sympy.Matrix(sympy.symbols(f"rf{i}_0:3")) for i in range(3)]
    r_m = [sympy.Matrix(sympy.symbols(f"rm{i}_0:3")) for i in range(3)]
    k = sympy.symbols("k0:6")
    damping = sympy.symbols("c0:6")
    a, b, c = q[3:]
    Rx = sympy.Matrix(
        [[1, 0, 0], [0, sympy.cos(a), -sympy.sin(a)], [0, sympy.sin(a), sympy.cos(a)]]
    )
    Ry = sympy.Matrix(
        [[sympy.cos(b), 0, sympy.sin(b)], [0, 1, 0], [-sympy.sin(b), 0, sympy.cos(b)]]
    )
    Rz = sympy.Matrix(
        [[sympy.cos(c), -sympy.sin(c), 0], [sympy.sin(c), sympy.cos(c), 0], [0, 0, 1]]
    )
    R = Rz * Ry * Rx
    d = sympy.Matrix(q[:3])
    at_rest = {symbol: 0 for symbol in q}

    def point(r):
        return d + R * r

    def rate(expression):
        return sum(
            (sympy.diff(expression, qi) * dqi for qi, dqi in zip(q, dq, strict=True)),
            0 * expression,
        )

    # kinetic energy T = 1/2 M |v_g|^2 + 1/2 w_b^T J w_b; its dq-Hessian at rest is M
    v_g = rate(point(r_g))
    omega_skew = R.T * rate(R)
    omega_body = sympy.Matrix([omega_skew[2, 1], omega_skew[0, 2], omega_skew[1, 0]])
    kinetic = (mass * (v_g.T * v_g)[0] + (omega_body.T * J * omega_body)[0]) / 2
    kinetic = kinetic.subs(at_rest)
    mass_matrix = sympy.hessian(kinetic, dq)
    # potential: supports about the CoR, gravity at the CoG, the canceller's force M g up
    support = sympy.Matrix([r_g[0], r_g[1], 0])
    potential = sum(ki * qi**2 for ki, qi in zip(k, q, strict=True)) / 2 + mass * gravity * (
        point(r_g)[2] - point(support)[2]
    )
    gradient = sympy.Matrix([sympy.diff(potential, qi) for qi in q]).subs(at_rest)
    stiffness = sympy.hessian(potential, q).subs(at_rest)
    # virtual work: force f_i e_i at r_fi; pure torques through the world angular velocity
    omega_world_skew = rate(R) * R.T
    omega_world = sympy.Matrix(
        [omega_world_skew[2, 1], omega_world_skew[0, 2], omega_world_skew[1, 0]]
    )
    columns = []
    for i in range(3):
        velocity = rate(point(r_f[i]))[i]
        columns.append([sympy.diff(velocity, dqj).subs(at_rest) for dqj in dq])
    for i in range(3):
        columns.append([sympy.diff(omega_world[i], dqj).subs(at_rest) for dqj in dq])
    input_matrix = sympy.Matrix(columns).T
    rows = []
    for i in range(3):
        displacement = (point(r_m[i]) - r_m[i])[i]
        rows.append([sympy.diff(displacement, qj).subs(at_rest) for qj in q])
    for i in range(3):  # small Euler angles are the angles about x, y, z to first order
        rows.append([1 if j == 3 + i else 0 for j in range(6)])
    output_matrix = sympy.Matrix(rows)
    parameters = [
        mass,
        gravity,
        *J.values(),
        *r_g,
        *[s for r in r_f + r_m for s in r],
        *k,
        *damping,
    ]
    parameters = list(dict.fromkeys(parameters))  # J is symmetric: unique symbols
    functions = {
        name: sympy.lambdify(parameters, matrix, "numpy")
        for name, matrix in {
            "M": mass_matrix,
            "K": stiffness,
            "D": sympy.diag(*damping),
            "B_in": input_matrix,
            "C_out": output_matrix,
            "gradient": gradient,
        }.items()
    }
    symbol_names = [str(s) for s in parameters]

    def evaluate(stage: SixDofStage) -> dict[str, np.ndarray]:
        values = {"M": stage.mass, "g": stage.g}
        for i in range(3):
            for j in range(i, 3):
                values[f"J{i}{j}"] = stage.inertia[i][j]
            values[f"rg{i}"] = stage.cog[i]
            for j in range(3):
                values[f"rf{i}_{j}"] = stage.force_points[i][j]
                values[f"rm{i}_{j}"] = stage.sensor_points[i][j]
        for i in range(6):
            values[f"k{i}"] = stage.stiffness[i]
            values[f"c{i}"] = stage.damping[i]
        arguments = [values[name] for name in symbol_names]
        return {name: np.array(f(*arguments), dtype=float) for name, f in functions.items()}

    return evaluate


def _transfer(matrices, s: complex) -> np.ndarray:
    """G(s) = C_out (M s^2 + D s + K)^-1 B_in, solved at one complex frequency."""
    pencil = matrices["M"] * s**2 + matrices["D"] * s + matrices["K"]
    return matrices["C_out"] @ np.linalg.solve(pencil, matrices["B_in"])


@pytest.fixture(scope="module")
def six_dof() -> SixDofStage:
    return SixDofStage()


@pytest.fixture(scope="module")
def six_dof_plant(six_dof):
    return six_dof.plant()


def test_matrices_match_lagrangian_derivation(six_dof):
    reference = _lagrangian_model()(six_dof)
    np.testing.assert_allclose(reference["gradient"], 0.0, atol=1e-14)  # rest is an equilibrium
    for name, actual in (
        ("M", six_dof.mass_matrix),
        ("D", six_dof.damping_matrix),
        ("K", six_dof.stiffness_matrix),
        ("B_in", six_dof.input_matrix),
        ("C_out", six_dof.output_matrix),
    ):
        np.testing.assert_allclose(actual, reference[name], rtol=1e-12, atol=1e-15, err_msg=name)


def test_plant_matches_lagrangian_transfer_function(six_dof, six_dof_plant):
    reference = _lagrangian_model()(six_dof)
    for s in (0.0, 3j, 2j * np.pi * 17.0, -5.0 + 40j, 2j * np.pi * 2500.0):
        expected = _transfer(reference, s)
        actual = np.asarray(six_dof_plant(s))
        np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_reduces_to_two_dof_stage_equations(stage):
    """Planar data (CoG, force and sensor on the z axis) gives eqs. (50)-(52) in x, theta_y."""
    planar = SixDofStage(
        mass=stage.M_x2,
        inertia=np.diag([0.08, stage.J_thetay, 0.15]),
        cog=(0.0, 0.0, stage.L_g2),
        stiffness=(stage.K_x1, 5000.0, 8000.0, 1200.0, stage.K_thetay, 800.0),
        damping=(stage.C_x1, 200.0, 300.0, 1.6, stage.C_thetay, 1.2),
        force_points=((0.0, 0.0, stage.L_fx), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        sensor_points=((0.0, 0.0, stage.L_m), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        g=stage.g,
    )
    keep = [0, 4]  # x and theta_y
    M = planar.mass_matrix[np.ix_(keep, keep)]
    expected_M = stage.mass_matrix - np.diag([stage.M_x1, 0.0])  # one rigid body here
    np.testing.assert_allclose(M, expected_M, rtol=1e-14)
    np.testing.assert_allclose(planar.stiffness_matrix[np.ix_(keep, keep)], stage.stiffness_matrix)
    np.testing.assert_allclose(planar.input_matrix[np.ix_(keep, keep)], stage.input_matrix)
    np.testing.assert_allclose(planar.output_matrix[np.ix_(keep, keep)], stage.output_matrix)
    # x-theta_y decouples from the other axes
    others = [1, 2, 3, 5]
    np.testing.assert_array_equal(planar.mass_matrix[np.ix_(keep, others)], 0.0)


def test_labels_and_dimensions(six_dof_plant):
    assert (six_dof_plant.nstates, six_dof_plant.ninputs, six_dof_plant.noutputs) == (12, 6, 6)
    assert six_dof_plant.input_labels == ["f_x", "f_y", "f_z", "tau_x", "tau_y", "tau_z"]
    assert six_dof_plant.output_labels == ["x_m", "y_m", "z_m", "theta_x", "theta_y", "theta_z"]
    assert six_dof_plant.state_labels[:4] == ["x", "dx", "y", "dy"]
    assert six_dof_plant.state_labels[-2:] == ["theta_z", "dtheta_z"]
    assert six_dof_plant.dt == 0


def test_stable_poles_near_table_one(six_dof_plant):
    poles = np.linalg.eigvals(six_dof_plant.A)
    assert np.all(poles.real < 0.0)
    frequencies = np.abs(poles) / (2 * np.pi)
    assert 1.0 < frequencies.min() and frequencies.max() < 100.0


def test_axes_are_coupled(six_dof, six_dof_plant):
    assert np.count_nonzero(six_dof.input_matrix - np.diag(np.diag(six_dof.input_matrix))) > 0
    assert not np.allclose(six_dof.output_matrix, np.eye(6))
    response = np.abs(np.asarray(six_dof_plant(2j * np.pi * 10.0)))
    diagonal = np.diag(response)
    relative = response / np.sqrt(np.outer(diagonal, diagonal))
    np.fill_diagonal(relative, 0.0)
    # every output is influenced by some other input, and every input moves another output
    assert np.all(relative.max(axis=1) > 1e-2)
    assert np.all(relative.max(axis=0) > 1e-2)


def test_square_invertible_no_zeros(six_dof, six_dof_plant):
    assert np.linalg.cond(six_dof.input_matrix) < 1e3
    assert np.linalg.cond(six_dof.output_matrix) < 1e3
    A, B, C = (np.asarray(m) for m in (six_dof_plant.A, six_dof_plant.B, six_dof_plant.C))
    np.testing.assert_allclose(C @ B, 0.0, atol=1e-15)  # relative degree 2 on every output
    decoupling = C @ A @ B
    expected = six_dof.output_matrix @ np.linalg.solve(six_dof.mass_matrix, six_dof.input_matrix)
    np.testing.assert_allclose(decoupling, expected, rtol=1e-10, atol=1e-12)
    assert np.linalg.cond(decoupling) < 1e4
    assert invariant_zeros(six_dof_plant).size == 0
    assert np.linalg.matrix_rank(control.ctrb(A, B)) == 12
    assert np.linalg.matrix_rank(control.obsv(A, C)) == 12


def test_siso_nominal_models(six_dof):
    models = six_dof.siso_nominal()
    assert len(models) == 6
    M, D, K = six_dof.mass_matrix, six_dof.damping_matrix, six_dof.stiffness_matrix
    s = 2j * np.pi * 40.0
    for axis, model in enumerate(models):
        assert model.nstates == 2
        assert model.input_labels == [six_dof.plant().input_labels[axis]]
        assert model.output_labels == [six_dof.plant().output_labels[axis]]
        expected = 1.0 / (M[axis, axis] * s**2 + D[axis, axis] * s + K[axis, axis])
        np.testing.assert_allclose(complex(np.asarray(model(s)).squeeze()), expected, rtol=1e-12)


def test_parallel_axis_theorem(six_dof):
    r = np.array(six_dof.cog)
    rotation = six_dof.mass_matrix[3:, 3:]
    expected = np.array(six_dof.inertia) + six_dof.mass * (
        np.dot(r, r) * np.eye(3) - np.outer(r, r)
    )
    np.testing.assert_allclose(rotation, expected, rtol=1e-14)
    assert np.all(np.linalg.eigvalsh(six_dof.mass_matrix) > 0.0)


def test_frozen_hashable_and_array_arguments():
    stage = SixDofStage(inertia=np.diag([0.1, 0.1, 0.15]), cog=np.zeros(3))
    assert stage.inertia == ((0.1, 0.0, 0.0), (0.0, 0.1, 0.0), (0.0, 0.0, 0.15))
    assert hash(stage) == hash(SixDofStage(inertia=np.diag([0.1, 0.1, 0.15]), cog=(0, 0, 0)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        stage.mass = 1.0  # type: ignore[misc]


def test_gravity_term_on_tilts_only():
    stage = SixDofStage(cog=(0.0, 0.0, 0.05))
    expected = np.array(stage.stiffness) - stage.mass * stage.g * 0.05 * np.array(
        [0, 0, 0, 1, 1, 0]
    )
    np.testing.assert_allclose(np.diag(stage.stiffness_matrix), expected, rtol=1e-14)


_lengths = st.floats(-0.08, 0.08)


@settings(max_examples=15, deadline=None)
@given(
    cog=st.tuples(_lengths, _lengths, _lengths),
    forces=st.lists(_lengths, min_size=9, max_size=9),
    sensors=st.lists(_lengths, min_size=9, max_size=9),
    mass=st.floats(1.0, 20.0),
    principal=st.tuples(st.floats(0.05, 0.1), st.floats(0.05, 0.1), st.floats(0.05, 0.1)),
    angle=st.floats(0.0, np.pi),
)
# a centre of gravity a denormal away from the origin (1.4e-45 m): once refused as singular,
# because the balancing weighed that entry like any other
@example(
    cog=(0.0, 0.0625, 1.401298464324817e-45),
    forces=[0.0] * 9,
    sensors=[0.0, 0.0, 0.0, 0.0625, 0.0, 0.0, 0.0, 0.0, 0.0],
    mass=1.0,
    principal=(0.0625, 0.0625, 0.0625),
    angle=0.0,
)
@example(
    cog=(0.0, 0.0625, 1.401298464324817e-45),
    forces=[0.0] * 9,
    sensors=[0.0] * 9,
    mass=2.0,
    principal=(0.0625, 0.0625, 0.0625),
    angle=0.0,
)
def test_random_stages_match_lagrangian_and_have_no_zeros(
    cog, forces, sensors, mass, principal, angle
):
    rotation = np.array(
        [[np.cos(angle), -np.sin(angle), 0.0], [np.sin(angle), np.cos(angle), 0.0], [0, 0, 1.0]]
    )
    inertia = rotation @ np.diag(principal) @ rotation.T
    stage = SixDofStage(
        mass=mass,
        inertia=(inertia + inertia.T) / 2,
        cog=cog,
        force_points=np.reshape(forces, (3, 3)),
        sensor_points=np.reshape(sensors, (3, 3)),
    )
    plant = stage.plant()
    reference = _lagrangian_model()(stage)
    for s in (2j * np.pi * 7.0, -3.0 + 200j):
        expected = _transfer(reference, s)
        np.testing.assert_allclose(
            np.asarray(plant(s)), expected, rtol=1e-8, atol=1e-8 * np.abs(expected).max()
        )
    assert np.all(np.linalg.eigvals(plant.A).real < 0.0)
    assert invariant_zeros(plant).size == 0


@pytest.mark.parametrize(
    ("changes", "error", "match"),
    [
        ({"mass": 0.0}, ParameterError, "mass must be positive"),
        ({"mass": -5.4}, ParameterError, "mass must be positive"),
        ({"mass": np.inf}, NonFiniteError, "mass must be finite"),
        ({"inertia": np.diag([0.1, -0.1, 0.1])}, ParameterError, "positive definite"),
        ({"inertia": [[0.1, 0.05, 0], [0.0, 0.1, 0], [0, 0, 0.1]]}, ParameterError, "symmetric"),
        ({"inertia": np.diag([0.01, 0.01, 0.1])}, ParameterError, "rigid body"),
        ({"inertia": np.eye(2)}, DimensionError, r"inertia must have shape \(3, 3\)"),
        ({"cog": (0.0, 0.0)}, DimensionError, "cog must have shape"),
        ({"cog": (0.0, np.nan, 0.0)}, NonFiniteError, "cog"),
        ({"stiffness": (5000.0, 0.0, 8000.0, 1200.0, 1200.0, 800.0)}, ParameterError, "axis y"),
        ({"damping": (200.0, 200.0, -1.0, 1.6, 1.6, 1.2)}, ParameterError, "axis z"),
        ({"cog": (0.0, 0.0, 30.0)}, ParameterError, "gravity makes the tilt unstable"),
        ({"force_points": np.zeros((3, 2))}, DimensionError, "force_points"),
        ({"sensor_points": np.zeros(3)}, DimensionError, "sensor_points"),
        ({"g": np.nan}, NonFiniteError, "g must be finite"),
    ],
)
def test_impossible_parameters(changes, error, match):
    with pytest.raises(error, match=match):
        SixDofStage(**changes)


_NEGLIGIBLE_OFFSETS = [
    pytest.param(
        {"cog": (3.851859888774472e-34, 1.504632769052528e-36, 0.0)},
        id="centre of gravity 1e-34 m",
        marks=pytest.mark.xfail(
            strict=True,
            raises=UnsupportedPlantError,
            reason="known limitation of the balancing: a centre of gravity offset of ~1e-34 m "
            "(107 octaves below the other entries, inside the start's 120-octave range) still "
            "pulls the power-of-two scaling far enough that the staircase calls C rank "
            "deficient; the start needs a robust (e.g. Huber) loss instead of a range cut",
        ),
    ),
    pytest.param(
        {"force_points": np.reshape([0.0] * 6 + [2.220446049250313e-16, 0.0, 0.0], (3, 3))},
        id="force lever arm 2e-16 m",
        marks=pytest.mark.xfail(
            strict=True,
            raises=UnsupportedPlantError,
            reason="the same limitation (found by hypothesis exploring locally): a force point "
            "2.2e-16 m off the origin on one axis gives B entries ~eps of the others, and the "
            "staircase's rank decisions on the balanced plant come out ambiguous",
        ),
    ),
]


@pytest.mark.parametrize("offset", _NEGLIGIBLE_OFFSETS)
def test_a_negligible_offset_keeps_the_stage_invertible(offset):
    geometry = {"cog": (0.0, 0.0, 0.0), "force_points": np.zeros((3, 3)), **offset}
    stage = SixDofStage(
        mass=1.0,
        inertia=np.diag([0.0625, 0.0625, 0.0625]),
        sensor_points=np.reshape([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0625, 0.0], (3, 3)),
        **geometry,
    )
    assert invariant_zeros(stage.plant()).size == 0
