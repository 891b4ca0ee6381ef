"""Shared fixtures and plant builders for the mrff tests."""

from __future__ import annotations

import os

import numpy as np
import pytest
import scipy.linalg
from hypothesis import settings
from threadpoolctl import threadpool_limits

from mrff.models import TwoDofStage

# CI replays the same examples on every run (no flaky draws); locally hypothesis explores.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(scope="session", autouse=True)
def _single_threaded_blas():
    """One BLAS thread per test process: the matrices here are small, and pytest-xdist
    already runs one process per core (oversubscribed BLAS threads make small LAPACK calls
    orders of magnitude slower)."""
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.fixture(scope="session")
def stage() -> TwoDofStage:
    return TwoDofStage()


@pytest.fixture(scope="session")
def stage_plant(stage):
    return stage.plant()


def random_stable_matrix(rng: np.random.Generator, n: int) -> np.ndarray:
    """A random matrix whose eigenvalues all have real part <= -0.1."""
    matrix = rng.standard_normal((n, n))
    shift = np.max(np.linalg.eigvals(matrix).real) + 0.1 + rng.uniform(0.0, 1.0)
    return matrix - shift * np.eye(n)


def assert_same_roots(actual, expected, *, rtol: float) -> None:
    """Two sets of complex roots agree, whatever their order (greedy nearest matching)."""
    actual = list(np.asarray(actual, dtype=complex))
    expected = np.asarray(expected, dtype=complex)
    assert len(actual) == expected.size, f"{len(actual)} roots, expected {expected.size}"
    for root in expected:
        distances = [abs(candidate - root) for candidate in actual]
        index = int(np.argmin(distances))
        assert distances[index] <= rtol * max(1.0, abs(root)), f"no root near {root}: {actual}"
        actual.pop(index)


def zoh_by_expm(A, B, T):
    """``Phi, Gamma`` from the augmented matrix exponential (independent of mrff.plant)."""
    n, m = B.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = A, B
    exponential = scipy.linalg.expm(augmented * T)
    return exponential[:n, :n], exponential[:n, n:]
