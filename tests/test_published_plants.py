"""Published benchmark plants in their published realizations: exact perfect tracking.

Each plant of :mod:`mrff.models.published` goes through ``state_trajectory`` ->
``MultirateFeedforward`` -> an independent sampled-data simulation written here (the ZOH
pair from ``scipy.linalg.expm`` of the augmented matrix ``[[A, B], [0, 0]] T_u``, then a plain
loop ``x[k+1] = Phi x[k] + Gamma u[k]``). The acceptance thresholds are issue 10's
specification of "exact": ``C x_d = y_d`` to ``1e-12`` of the stroke, and the plant's
output at every frame instant equal to the reference to ``1e-10`` of the stroke wherever the
lifted ``B`` has condition number ``<= 1e10`` (above that the design must say so with an
``IllConditionedWarning``).

Plants that main refuses or gets wrong today are marked ``xfail(strict=True)`` with the
error they raise: once the core is fixed the mark turns the test red and must be removed.
"""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import pytest
import scipy.linalg

import mrff
from mrff.errors import IllConditionedWarning
from mrff.models.published import PUBLISHED_PLANTS, PublishedPlant, published_plant

#: issue 10, "Done when": C x_d = y_d to this fraction of the stroke
STATE_TRAJECTORY_RTOL = 1e-12
#: issue 10, "Done when": frame error of an independent simulation, fraction of the stroke
FRAME_RTOL = 1e-10
#: above this condition number of the lifted B, mrff must warn (mrff.multirate)
ILL_CONDITIONED = 1e10

#: what current main does wrong with these plants (exact type and message start); empty
#: since the equivariant balancing and the joint-compression staircase (NN12: singular
#: decoupling matrix; HDD: published modal realization, entries 1e-7 ... 1e10)
KNOWN_FAILURES: dict[str, tuple[type, str]] = {}


def _with_known_failures(names):
    params = []
    for name in names:
        marks = []
        if name in KNOWN_FAILURES:
            error, reason = KNOWN_FAILURES[name]
            marks.append(pytest.mark.xfail(strict=True, raises=error, reason=reason))
        params.append(pytest.param(name, marks=marks, id=name))
    return params


def _zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """``Phi = e^{A T}``, ``Gamma = int_0^T e^{A s} ds B`` from one expm of the block
    matrix ``[[A, B], [0, 0]] T`` (Van Loan)."""
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A * T
    block[:n, n:] = B * T
    exponential = scipy.linalg.expm(block)
    return exponential[:n, :n], exponential[:n, n:]


def _simulate_from_rest(A, B, T_u, values) -> np.ndarray:
    """States ``x[0..K]`` of the held input ``values`` (K, m) from ``x[0] = 0``: a plain loop."""
    Phi, Gamma = _zoh(A, B, T_u)
    states = np.zeros((len(values) + 1, A.shape[0]))
    for k, u in enumerate(values):
        states[k + 1] = Phi @ states[k] + Gamma @ u
    return states


def _design(plant_case: PublishedPlant):
    """The multirate design; checks that it warns exactly when the lifted B is ill-conditioned."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        design = mrff.MultirateFeedforward(plant_case.plant(), T_u=plant_case.T_u)
    ill = [w for w in caught if issubclass(w.category, IllConditionedWarning)]
    if design.condition_number > ILL_CONDITIONED:
        assert ill, f"cond(B) = {design.condition_number:.3g} > 1e10 but no IllConditionedWarning"
    else:
        assert not ill, f"warned although cond(B) = {design.condition_number:.3g} <= 1e10"
    return design


# ---- the catalogue itself -------------------------------------------------------------------
def test_catalogue_has_fifteen_square_strictly_proper_plants():
    assert len(PUBLISHED_PLANTS) >= 15
    for name, case in PUBLISHED_PLANTS.items():
        n, m = case.n_states, case.n_inputs
        assert case.A.shape == (n, n) and case.B.shape == (n, m) and case.C.shape == (m, n), name
        assert n > m, name
        assert case.source and case.title, name
        assert case.order % 2 == 1 and (case.order - 1) // 2 >= case.relative_degree, name
        assert not case.A.flags.writeable, name


def test_unknown_name_is_refused_with_the_known_names():
    with pytest.raises(mrff.MRFFError, match=r"name must be one of .*AC1"):
        published_plant("AC99")


@pytest.mark.parametrize("name", list(PUBLISHED_PLANTS))
def test_recorded_relative_degree_from_markov_parameters(name):
    case = PUBLISHED_PLANTS[name]
    degrees = []
    for row in case.C:
        power = row
        for k in range(1, case.n_states + 1):
            if np.any(power @ case.B != 0.0):  # exact: the matrices are the published digits
                degrees.append(k)
                break
            power = power @ case.A
    assert max(degrees) == case.relative_degree


@pytest.mark.parametrize("name", list(PUBLISHED_PLANTS))
def test_recorded_zero_counts_match_slycot(name):
    pytest.importorskip("slycot")
    case = PUBLISHED_PLANTS[name]
    zeros = np.asarray(control.ss(case.A, case.B, case.C, 0 * np.eye(case.n_inputs)).zeros())
    assert np.sum(zeros.real < 0) == case.stable_zeros
    assert np.sum(zeros.real > 0) == case.unstable_zeros


@pytest.mark.parametrize("name", _with_known_failures(PUBLISHED_PLANTS))
def test_mrff_zeros_match_the_recorded_counts(name):
    case = PUBLISHED_PLANTS[name]
    xd = mrff.state_trajectory(case.plant(), case.reference())
    zeros = np.asarray(xd.zeros)
    assert np.sum(zeros.real < 0) == case.stable_zeros
    assert np.sum(zeros.real > 0) == case.unstable_zeros


def test_hdd_poles_are_the_benchmark_modes():
    """The assembled HDD model has exactly the modes of hdd_plantparam_v1.m (seek mode)."""
    case = PUBLISHED_PLANTS["HDD"]
    frequencies = [4100, 8200, 12300, 16400, 3000, 5000]
    dampings = [0.02, 0.02, 0.02, 0.02, 0.005, 0.001]
    expected = [0.0, 0.0]
    for f, zeta in zip(frequencies, dampings, strict=True):
        omega = 2 * math.pi * f
        root = omega * math.sqrt(1 - zeta**2)
        expected += [complex(-zeta * omega, root), complex(-zeta * omega, -root)]
    poles = np.sort_complex(np.linalg.eigvals(case.A))
    scale = 2 * math.pi * 16400
    np.testing.assert_allclose(poles, np.sort_complex(np.array(expected)), atol=1e-9 * scale)
    # output in tracks: C = 1/Tp on every mode's position; input gain Kg = Kf/m on B
    np.testing.assert_array_equal(case.C[0, ::2], np.full(7, 1 / 2.54e-7))
    np.testing.assert_allclose(case.B[1::2, 0], np.array([1, -1, 1, -1, 1, 0.01, 0.03]) * 951.2)


# ---- the pipeline ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", _with_known_failures(PUBLISHED_PLANTS))
def test_state_trajectory_meets_the_reference(name):
    """C x_d(t) = y_d(t) to 1e-12 of the stroke, from the start of preactuation to past the end."""
    case = PUBLISHED_PLANTS[name]
    reference = case.reference()
    xd = mrff.state_trajectory(case.plant(), reference)
    t = np.linspace(xd.start, reference.end + case.duration, 2001)
    error = np.abs(xd(t) @ case.C.T - reference(t)).max()
    assert error <= STATE_TRAJECTORY_RTOL * case.stroke


@pytest.mark.parametrize("name", _with_known_failures(PUBLISHED_PLANTS))
def test_feedforward_tracks_at_every_frame_in_an_independent_simulation(name):
    case = PUBLISHED_PLANTS[name]
    reference = case.reference()
    xd = mrff.state_trajectory(case.plant(), reference)
    design = _design(case)
    signal = design.input(xd, duration=1.25 * case.duration)
    states = _simulate_from_rest(case.A, case.B, case.T_u, signal.values)
    N = design.samples_per_frame
    frames = np.arange(0, len(signal.values) + 1, N)
    instants = signal.times[0] + frames * case.T_u
    frame_error = np.abs(states[frames] @ case.C.T - reference(instants)).max()
    if design.condition_number <= ILL_CONDITIONED:
        assert frame_error <= FRAME_RTOL * case.stroke
