"""Tests of mrff.numerics.recursion: error-free products, double-double powers, no drift.

Truth: exact rational arithmetic (fractions) for the products and powers, and the plain
recursion evaluated in np.longdouble for the long runs on undamped plants.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrff.numerics.recursion import _dd_powers, _slices, propagate, propagate_sequential
from mrff.plant import zoh_matrices

EPS = np.finfo(float).eps
T_U = 200e-6


def exact_matrix(matrix: np.ndarray) -> list[list[Fraction]]:
    return [[Fraction(float(entry)) for entry in row] for row in matrix]


def exact_product(left, right):
    inner = range(len(right))
    return [
        [sum(row[k] * right[k][j] for k in inner) for j in range(len(right[0]))] for row in left
    ]


def matrix_of(n, seed, spread):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, n)) * np.exp(rng.uniform(-spread, spread, (n, n)))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 9), spread=st.floats(0.0, 8.0))
def test_slices_add_up_and_their_products_are_exact(seed, n, spread):
    """Ozaki's splitting: sum(slices) == matrix, and every slice product is exact."""
    left, right = matrix_of(n, seed, spread), matrix_of(n, seed + 1, spread)
    left_slices, right_slices = _slices(left, axis=-1), _slices(right, axis=-2)
    exact_left = exact_matrix(left)
    rest = [[exact_left[i][j] - sum(Fraction(float(s[i, j])) for s in left_slices)
             for j in range(n)] for i in range(n)]  # fmt: skip
    largest = np.abs(left).max(axis=1)
    for i in range(n):  # what no slice holds is below 2^-72 of the row's largest entry
        assert all(abs(entry) <= 2.0**-72 * largest[i] for entry in rest[i])
    for a in left_slices[:2]:
        for b in right_slices[:2]:
            computed = exact_matrix(a @ b)
            assert computed == exact_product(exact_matrix(a), exact_matrix(b))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 6), L=st.integers(1, 20))
def test_double_double_powers_match_exact_rational_powers(seed, n, L):
    base = np.random.default_rng(seed).standard_normal((n, n)) * (0.9 / np.sqrt(n))
    hi, lo = _dd_powers(base, np.zeros_like(base), L)
    exact_base = exact_matrix(base)
    power = exact_matrix(np.eye(n))
    for j in range(L + 1):
        # |error| <= (bits dropped per product, 2^-72, plus round-off) x |base|^j, j products
        bound = 4 * (j + 1) * 2.0**-72 * np.linalg.norm(base, 2) ** j * n
        error = max(
            abs(Fraction(float(hi[j, r, c])) + Fraction(float(lo[j, r, c])) - power[r][c])
            for r in range(n)
            for c in range(n)
        )
        assert float(error) <= bound
        # hi is the power rounded to double, to within one unit in its last place
        rounded = np.array([[float(entry) for entry in row] for row in power])
        np.testing.assert_allclose(hi[j], rounded, rtol=2 * EPS, atol=bound)
        power = exact_product(exact_base, power)


def test_an_exact_power_of_two_recursion_is_reproduced_exactly():
    """x[k] = 2^k exactly in double until it overflows; the block recursion must agree."""
    K = 990  # 2^990 < the largest double; every block boundary too (31 blocks of 32)
    states = propagate(np.array([[2.0]]), np.array([[0.0]]), np.zeros((K, 1)), np.ones(1))
    np.testing.assert_array_equal(states[:, 0], 2.0 ** np.arange(K + 1))


# ---- no drift on undamped plants ---------------------------------------------------------------
def undamped_plants():
    omega = 2 * np.pi * 50.0
    stiffness = np.array([[2.0, -1.0], [-1.0, 2.0]]) * (2 * np.pi * 30.0) ** 2
    coupled = np.block([[np.zeros((2, 2)), np.eye(2)], [-stiffness, np.zeros((2, 2))]])
    return [
        ("double integrator", np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])),
        ("undamped 50 Hz", np.array([[0.0, 1.0], [-(omega**2), 0.0]]), np.array([[0.0], [1.0]])),
        ("2x2 undamped", coupled, np.vstack([np.zeros((2, 2)), np.eye(2)])),
    ]


def loop(Phi, Gamma, u, x0, dtype):
    P, G, inputs = Phi.astype(dtype), Gamma.astype(dtype), u.astype(dtype)
    states = np.empty((u.shape[0] + 1, Phi.shape[0]), dtype=dtype)
    states[0] = x0
    for k in range(u.shape[0]):
        states[k + 1] = P @ states[k] + G @ inputs[k]
    return states


@pytest.mark.slow
@pytest.mark.skipif(
    np.finfo(np.longdouble).eps >= 1e-18, reason="needs an extended-precision np.longdouble"
)
@pytest.mark.parametrize(
    ("name", "A", "B"), undamped_plants(), ids=[plant[0] for plant in undamped_plants()]
)
def test_no_drift_against_a_long_double_loop(name, A, B):
    """Issue 10 item 7: the block recursion's error over 3x10^4 samples of an undamped
    plant is at most 3x the plain double loop's (~sqrt(K) eps), plus a floor of 64 eps for
    a few roundings per nesting level. Powers by repeated rounded products (the previous
    scheme) drift like K eps: 6-10x the plain loop on the two oscillators here."""
    K = 30_000
    Phi, Gamma = zoh_matrices(A, B, T_U)
    rng = np.random.default_rng(11)
    u = rng.standard_normal((K, B.shape[1]))
    x0 = rng.standard_normal(A.shape[0])
    exact = loop(Phi, Gamma, u, x0, np.longdouble)
    scale = np.abs(exact).max(axis=0).astype(float)

    def error(states):
        return float((np.abs(states - exact).astype(float) / scale).max())

    plain = error(propagate_sequential(Phi, Gamma, u, x0))
    fast = error(propagate(Phi, Gamma, u, x0))
    assert fast <= 3.0 * plain + 64 * EPS, (name, fast, plain)
