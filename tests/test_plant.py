"""Tests of mrff.plant: normalizer, ZOH, balanced realization, invariant zeros."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import mrff
from conftest import assert_same_roots, random_stable_matrix
from mrff.errors import (
    ContinuousTimeError,
    DimensionError,
    MRFFTypeError,
    NonFiniteError,
    ParameterError,
    UnsupportedPlantError,
)
from mrff.plant import as_plant, plant_matrices, same_realization, zoh_matrices

A2 = np.array([[0.0, 1.0], [-2.0, -3.0]])
B2 = np.array([[0.0], [1.0]])
C2 = np.array([[1.0, 0.0]])


class TestAsPlant:
    def test_python_control_names_and_matrices_kept(self, stage_plant):
        plant = as_plant(stage_plant)
        assert plant.input_labels == ["f_x", "tau_y"]
        assert plant.output_labels == ["x_m", "theta_y"]
        assert plant.state_labels == ["x_g1", "dx_g1", "theta_y", "dtheta_y"]
        for mine, theirs in zip(plant_matrices(plant), plant_matrices(stage_plant), strict=True):
            np.testing.assert_array_equal(mine, theirs)
        assert plant is not stage_plant

    @pytest.mark.parametrize(
        "given",
        [
            (A2, B2, C2),
            (A2, B2, C2, np.zeros((1, 1))),
            (A2, B2, C2, 0.0),
            [A2, B2.ravel(), C2.ravel()],
            scipy.signal.StateSpace(A2, B2, C2, np.zeros((1, 1))),
            control.ss(A2, B2, C2, 0),
        ],
        ids=["tuple3", "tuple4", "scalar-D", "list-1d", "scipy", "control"],
    )
    def test_accepted_forms_give_identical_matrices(self, given):
        plant = as_plant(given)
        A, B, C, D = plant_matrices(plant)
        np.testing.assert_array_equal(A, A2)
        np.testing.assert_array_equal(B, B2)
        np.testing.assert_array_equal(C, C2)
        np.testing.assert_array_equal(D, np.zeros((1, 1)))
        assert plant.dt == 0

    def test_default_names(self):
        plant = as_plant((A2, B2, C2))
        assert plant.input_labels == ["u[0]"]
        assert plant.output_labels == ["y[0]"]
        assert plant.state_labels == ["x[0]", "x[1]"]

    @pytest.mark.parametrize(
        ("given", "error", "match"),
        [
            ((np.ones((2, 3)), B2, C2), DimensionError, r"A has shape \(2, 3\)"),
            ((A2, np.ones((3, 1)), C2), DimensionError, r"B has shape \(3, 1\)"),
            ((A2, B2, np.ones((1, 3))), DimensionError, r"C has shape \(1, 3\)"),
            ((A2, B2, C2, np.ones((2, 2))), DimensionError, r"D has shape \(2, 2\)"),
            ((A2 * np.nan, B2, C2), NonFiniteError, "A contains NaN"),
            ((A2, np.full((2, 1), np.inf), C2), NonFiniteError, "B contains NaN or infinity"),
            ((A2, B2, C2 + 1j), MRFFTypeError, "C must be real"),
            (control.ss(A2, B2, C2, 0, 0.1), ContinuousTimeError, "discrete-time"),
            (scipy.signal.StateSpace(A2, B2, C2, 0, dt=0.1), ContinuousTimeError, "discrete"),
            (control.tf([1], [1, 2]), MRFFTypeError, "transfer function"),
            ("plant", MRFFTypeError, "got str"),
            ((A2, B2), MRFFTypeError, "tuple"),
            ((A2, B2, [[1.0, 0.0], [0.0, 0.0, 1.0]]), MRFFTypeError, "C must be a rectangular"),
        ],
    )
    def test_bad_plants(self, given, error, match):
        with pytest.raises(error, match=match):
            as_plant(given)

    @pytest.mark.parametrize("kind", ["inputs", "outputs", "states"])
    def test_wrong_name_count_names_the_argument(self, stage_plant, kind):
        with pytest.raises(DimensionError, match=rf"^{kind}: 1 names given but the plant has"):
            as_plant(stage_plant, **{kind: ["a"]})

    def test_errors_are_value_errors(self):
        with pytest.raises(ValueError):
            as_plant((np.ones((2, 3)), B2, C2))
        with pytest.raises(TypeError):
            as_plant("plant")

    def test_same_realization(self, stage_plant):
        balanced = mrff.balanced_realization(stage_plant).plant
        assert same_realization(stage_plant, stage_plant)
        assert not same_realization(stage_plant, balanced)


class TestZoh:
    @pytest.mark.parametrize("seed", range(4))
    def test_matches_scipy_cont2discrete(self, seed):
        rng = np.random.default_rng(seed)
        n, m, p = 5, 2, 3
        A = random_stable_matrix(rng, n)
        B = rng.standard_normal((n, m))
        C = rng.standard_normal((p, n))
        T = 0.05
        expected = scipy.signal.cont2discrete((A, B, C, np.zeros((p, m))), T, method="zoh")
        discrete = mrff.zoh((A, B, C), T)
        np.testing.assert_allclose(discrete.A, expected[0], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(discrete.B, expected[1], rtol=1e-12, atol=1e-14)
        np.testing.assert_array_equal(discrete.C, C)
        assert discrete.dt == T

    def test_double_integrator_closed_form(self):
        T = 2e-4
        Phi, Gamma = zoh_matrices(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), T)
        np.testing.assert_allclose(Phi, [[1.0, T], [0.0, 1.0]], rtol=1e-15, atol=0)
        np.testing.assert_allclose(Gamma, [[T**2 / 2], [T]], rtol=1e-14, atol=0)

    def test_labels_kept(self, stage_plant):
        discrete = mrff.zoh(stage_plant, 2e-4)
        assert discrete.input_labels == ["f_x", "tau_y"]
        assert discrete.state_labels == stage_plant.state_labels

    @pytest.mark.parametrize(
        ("T", "error"), [(0.0, ParameterError), (-1e-3, ParameterError), (np.nan, NonFiniteError)]
    )
    def test_bad_period(self, T, error):
        with pytest.raises(error, match="T"):
            mrff.zoh((A2, B2, C2), T)


def _frequency_response(plant, s):
    A, B, C, D = plant_matrices(plant)
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


class TestBalancedRealization:
    def test_gramians_equal_and_diagonal(self, stage_plant):
        result = mrff.balanced_realization(stage_plant)
        A, B, C, _ = plant_matrices(result.plant)
        controllability = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
        observability = scipy.linalg.solve_continuous_lyapunov(A.T, -C.T @ C)
        expected = np.diag(result.hankel_singular_values)
        scale = result.hankel_singular_values[0]
        np.testing.assert_allclose(controllability, expected, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(observability, expected, rtol=0, atol=1e-9 * scale)
        assert np.all(np.diff(result.hankel_singular_values) < 0)

    def test_transfer_function_unchanged(self, stage_plant):
        balanced = mrff.balanced_realization(stage_plant).plant
        for s in 2j * np.pi * np.array([0.1, 5.0, 17.0, 300.0, 5000.0]):
            expected = _frequency_response(stage_plant, s)
            np.testing.assert_allclose(_frequency_response(balanced, s), expected, rtol=1e-9)

    def test_transform_maps_realizations(self, stage_plant):
        result = mrff.balanced_realization(stage_plant)
        A = plant_matrices(stage_plant)[0]
        T, T_inv = result.transform, result.inverse_transform
        np.testing.assert_allclose(T @ T_inv, np.eye(4), atol=1e-10)
        np.testing.assert_allclose(T @ A @ T_inv, result.plant.A, rtol=1e-10, atol=1e-8)

    def test_hankel_values_match_python_control(self, stage_plant):
        pytest.importorskip("slycot")
        expected = control.hsvd(stage_plant)
        result = mrff.balanced_realization(stage_plant)
        np.testing.assert_allclose(result.hankel_singular_values, expected, rtol=1e-9)

    def test_matches_balred_up_to_state_signs(self, stage_plant):
        pytest.importorskip("slycot")
        reference = control.balred(stage_plant, 4, method="truncate")
        balanced = mrff.balanced_realization(stage_plant).plant
        np.testing.assert_allclose(np.abs(balanced.A), np.abs(reference.A), rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(np.abs(balanced.B), np.abs(reference.B), rtol=1e-8, atol=1e-10)

    def test_unstable_plant_refused(self):
        with pytest.raises(UnsupportedPlantError, match="stable"):
            mrff.balanced_realization((np.array([[1.0]]), [[1.0]], [[1.0]]))

    def test_nonminimal_plant_refused(self):
        A = np.diag([-1.0, -2.0])
        with pytest.raises(UnsupportedPlantError, match="minimal"):
            mrff.balanced_realization((A, [[1.0], [0.0]], [[1.0, 1.0]]))


class TestInvariantZeros:
    def test_siso_analytic(self):
        # (s + 2) / ((s + 1)(s + 3)(s + 4)): one zero at -2
        plant = control.ss(control.tf([1, 2], np.poly([-1, -3, -4])))
        np.testing.assert_allclose(mrff.invariant_zeros(plant), [-2.0], rtol=1e-10)

    def test_nonminimum_phase_analytic(self):
        plant = control.ss(control.tf([-1, 3], np.poly([-1, -2])))
        np.testing.assert_allclose(mrff.invariant_zeros(plant), [3.0], rtol=1e-10)

    @pytest.mark.parametrize("relative_degree", [3, 4, 6])
    def test_high_relative_degree_gives_no_spurious_zeros(self, relative_degree):
        # (s + 2)(s - 3) / (s + 1)^(2 + relative_degree) in a random realization
        denominator = np.poly(-np.ones(2 + relative_degree))
        canonical = control.ss(control.tf(np.poly([-2.0, 3.0]), denominator))
        rng = np.random.default_rng(relative_degree)
        T = rng.standard_normal((canonical.nstates, canonical.nstates)) + 3 * np.eye(
            canonical.nstates
        )
        A = T @ canonical.A @ np.linalg.inv(T)
        plant = (A, T @ canonical.B, canonical.C @ np.linalg.inv(T))
        assert_same_roots(mrff.invariant_zeros(plant), [-2.0, 3.0], rtol=1e-7)

    def test_stage_has_no_zeros(self, stage_plant):
        assert mrff.invariant_zeros(stage_plant).size == 0

    @pytest.mark.parametrize("seed", range(6))
    def test_square_random_against_python_control(self, seed):
        rng = np.random.default_rng(seed)
        A = random_stable_matrix(rng, 6)
        B = rng.standard_normal((6, 2))
        C = rng.standard_normal((2, 6))
        expected = control.ss(A, B, C, 0).zeros()
        assert_same_roots(mrff.invariant_zeros((A, B, C)), expected, rtol=1e-7)

    @pytest.mark.parametrize(("p", "m"), [(3, 2), (2, 3)])
    def test_nonsquare_decoupling_zero(self, p, m):
        # A mode that no output sees (p > m) or no input moves (p < m) is an invariant zero.
        # The truth is computed independently: the exact rational Rosenbrock matrix (sympy)
        # drops below its normal rank n + min(m, p) exactly at s = -5. (slycot's AB08ND
        # misses this zero on some CPUs, so it is not the reference here.)
        sympy = pytest.importorskip("sympy")
        rng = np.random.default_rng(7)
        A = np.diag([-1.0, -2.0, -3.0, -5.0])
        B = np.round(rng.standard_normal((4, m)), 3)
        C = np.round(rng.standard_normal((p, 4)), 3)
        if p > m:
            C[:, 3] = 0.0
        else:
            B[3, :] = 0.0
        s = sympy.Symbol("s")
        exact = [sympy.Matrix(M.tolist()).applyfunc(sympy.nsimplify) for M in (A, B, C)]
        rosenbrock = sympy.Matrix(
            sympy.BlockMatrix(
                [[exact[0] - s * sympy.eye(4), exact[1]], [exact[2], sympy.zeros(p, m)]]
            )
        )
        # the zeros are the roots of the gcd of the maximal (order n + min(m, p)) minors
        size = 4 + min(m, p)
        wide = rosenbrock if rosenbrock.shape[0] == size else rosenbrock.T
        minors = []
        for dropped in range(wide.shape[1]):
            keep = [j for j in range(wide.shape[1]) if j != dropped]
            minors.append(sympy.expand(wide[:, keep].det(method="berkowitz")))
        divisor = sympy.Poly(minors[0], s)
        for minor in minors[1:]:
            divisor = sympy.gcd(divisor, sympy.Poly(minor, s))
        assert divisor.degree() >= 0 and any(minors)  # full normal rank
        truth = [complex(root) for root in sympy.Poly(divisor, s).all_roots()]
        zeros = mrff.invariant_zeros((A, B, C))
        assert_same_roots(zeros, truth, rtol=1e-8)

    def test_degenerate_plant_refused(self):
        B = np.array([[1.0, 1.0], [1.0, 1.0]])
        with pytest.raises(UnsupportedPlantError, match="normal rank"):
            mrff.invariant_zeros((np.diag([-1.0, -2.0]), B, np.eye(2)))


@pytest.mark.parametrize(
    "A, B, T",
    [
        (np.zeros((1, 1)), np.array([[1e10]]), 1e300),  # B T overflows
        (np.array([[1e10]]), np.array([[1.0]]), 1e300),  # A T overflows
    ],
)
def test_zoh_matrices_refuses_periods_beyond_the_float_range(A, B, T):
    with pytest.raises(NonFiniteError, match="overflows"):
        zoh_matrices(A, B, T)


def test_zoh_refuses_a_discretization_that_overflows():
    with pytest.raises(NonFiniteError, match="overflows"):
        mrff.zoh((np.array([[50.0]]), [[1.0]], [[1.0]]), 20.0)  # e^1000
