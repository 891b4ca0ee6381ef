"""Hypothesis tests of mrff.state_trajectory on random square plants.

The plants are built in a normal form whose relative degrees and zeros are known by
construction (Byrnes-Isidori): output chains ``y_i, ..., y_i^(r_i - 1)`` with Hurwitz
top rows (coupled lower-triangularly, so the poles stay those of the chains), zero dynamics
``eta' = Q eta + P xi`` with chosen eigenvalues of ``Q`` (the invariant zeros), and an
invertible decoupling matrix. A random similarity transform and an optional orthogonal
mixing of the outputs (which makes the relative degrees of the rows mixed) hide the form.
"""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg
import scipy.signal
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import mrff
from conftest import assert_same_roots
from mrff.plant import plant_matrices


def normal_form_plant(seed: int, degrees: list[int], zero_count: int, *, unstable: bool, mix: bool):
    rng = np.random.default_rng(seed)
    m = len(degrees)
    n = sum(degrees) + zero_count
    A = np.zeros((n, n))
    B = np.zeros((n, m))
    C = np.zeros((m, n))
    tops = []
    first = 0
    for i, r in enumerate(degrees):
        rows = np.arange(first, first + r)
        A[rows[:-1], rows[1:]] = 1.0
        poles = -rng.uniform(0.5, 3.0, r)
        A[rows[-1], rows] = -np.poly(poles)[1:][::-1]  # Hurwitz chain
        for earlier in tops:  # lower-triangular coupling keeps the chain poles
            A[rows[-1], earlier] += 0.3 * rng.standard_normal(earlier.size)
        C[i, rows[0]] = 1.0
        tops.append(rows)
        first += r
    decoupling = np.eye(m) + 0.3 * rng.standard_normal((m, m))
    for i, rows in enumerate(tops):
        B[rows[-1]] = decoupling[i]
    zeros = -rng.uniform(0.5, 6.0, zero_count)
    if unstable and zero_count:
        zeros[0] = rng.uniform(0.5, 3.0)
    if zero_count:
        orthogonal, _ = np.linalg.qr(rng.standard_normal((zero_count, zero_count)))
        upper = np.triu(0.3 * rng.standard_normal((zero_count, zero_count)), 1)
        eta = np.arange(first, n)
        A[np.ix_(eta, eta)] = orthogonal @ (np.diag(zeros) + upper) @ orthogonal.T
        A[np.ix_(eta, np.arange(first))] = rng.standard_normal((zero_count, first))
    # the zero dynamics must act on the outputs (or eta would be unobservable)
    for rows in tops:
        A[rows[-1], first:] += rng.standard_normal(zero_count)
    # state feedback keeps zeros and relative degrees and makes the plant stable
    poles = -np.linspace(0.5, 3.0, n) * rng.uniform(0.9, 1.1)
    gain = scipy.signal.place_poles(A, B, poles).gain_matrix
    A = A - B @ gain
    T = scipy.linalg.expm(0.3 * rng.standard_normal((n, n))) @ np.diag(rng.uniform(0.5, 2.0, n))
    A_t = T @ np.linalg.solve(T.T, A.T).T  # T A T^-1
    B_t = T @ B
    C_t = np.linalg.solve(T.T, C.T).T  # C T^-1
    if mix:
        mixing, _ = np.linalg.qr(rng.standard_normal((m, m)))
        C_t = mixing @ C_t
    return control.ss(A_t, B_t, C_t, 0), zeros


plants = (
    st.integers(1, 4)
    .flatmap(
        lambda m: st.tuples(
            st.integers(0, 2**31),
            st.lists(st.integers(1, 3), min_size=m, max_size=m),
            st.integers(0, 3),
            st.booleans(),
        )
    )
    .filter(lambda case: sum(case[1]) + case[2] <= 10 and sum(case[1]) + case[2] > len(case[1]))
)


def check(plant, zeros, degrees, *, rtol: float):
    m = len(degrees)
    reference = mrff.point_to_point(np.linspace(1e-4, -2e-4, m), 2.0, order=2 * max(degrees) + 1)
    xd = mrff.state_trajectory(plant, reference)
    assert_same_roots(xd.zeros, zeros, rtol=1e-6)
    A, B, C, _ = plant_matrices(plant)
    t = np.linspace(xd.start - 0.5, reference.end + 3.0, 1201)
    x = xd(t)
    y = reference(t)
    np.testing.assert_allclose(x @ C.T, y, rtol=0, atol=rtol * np.abs(y).max())
    derivative = xd(t, derivative=1)
    residual = derivative - x @ A.T
    projector = np.eye(len(A)) - B @ np.linalg.pinv(B)
    scale = np.abs(derivative).max() + np.abs(x @ A.T).max()
    np.testing.assert_allclose(residual @ projector.T, 0.0, rtol=0, atol=rtol * scale)
    np.testing.assert_allclose(xd.input(t) @ B.T, residual, rtol=0, atol=rtol * scale)
    return xd


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(plants)
def test_random_minimum_phase_plants(case):
    seed, degrees, zero_count, mix = case
    plant, zeros = normal_form_plant(seed, degrees, zero_count, unstable=False, mix=mix)
    xd = check(plant, zeros, degrees, rtol=1e-9)
    assert xd.preactuation == 0.0
    if not mix:  # unmixed rows keep their relative degrees
        np.testing.assert_array_equal(xd.orders, degrees)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(plants.filter(lambda case: case[2] > 0))
def test_random_plants_with_an_unstable_zero(case):
    seed, degrees, zero_count, mix = case
    plant, zeros = normal_form_plant(seed, degrees, zero_count, unstable=True, mix=mix)
    xd = check(plant, zeros, degrees, rtol=1e-9)
    assert xd.start < xd.reference.start


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 4), st.integers(0, 3), st.booleans())
def test_svd_and_canonical_agree_on_random_siso_plants(seed, degree, zero_count, unstable):
    assume(degree + zero_count >= 2)  # n > m
    plant, zeros = normal_form_plant(seed, [degree], zero_count, unstable=unstable, mix=False)
    reference = mrff.point_to_point(1e-4, 2.0, order=2 * degree + 1)
    svd = mrff.state_trajectory(plant, reference)
    canonical = mrff.state_trajectory(plant, reference, method="canonical")
    assert_same_roots(canonical.zeros, zeros, rtol=1e-6)
    t = np.linspace(svd.start - 0.5, reference.end + 3.0, 601)
    expected = canonical(t)
    np.testing.assert_allclose(svd(t), expected, rtol=0, atol=1e-8 * np.abs(expected).max())
