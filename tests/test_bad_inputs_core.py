"""Table-driven bad inputs of the core modules (plant, multirate), python-control style:
each row is (callable, args, kwargs, exception, match)."""

from __future__ import annotations

import pickle

import control
import numpy as np
import pytest

import mrff
from mrff.errors import (
    ContinuousTimeError,
    MRFFTypeError,
    NonFiniteError,
    ParameterError,
    UnsupportedPlantError,
)
from mrff.plant import as_plant

A2 = np.array([[0.0, 1.0], [-2.0, -3.0]])
B2 = np.array([[0.0], [1.0]])
C2 = np.array([[1.0, 0.0]])
PLANT = (A2, B2, C2)
MIMO = (np.diag([-1.0, -2.0, -3.0]), np.eye(3)[:, :2], np.eye(3)[:2])
INTEGRATORS = (np.zeros((2, 2)), 1e10 * np.eye(2), np.eye(2))

CASES = [
    (as_plant, (PLANT,), {"name": 5}, MRFFTypeError, "name must be a string"),
    (as_plant, (MIMO,), {"inputs": ["a", "a"]}, ParameterError, "repeated names"),
    (as_plant, (MIMO,), {"inputs": "ab"}, MRFFTypeError, "sequence of names"),
    (as_plant, (MIMO,), {"outputs": [1, 2]}, MRFFTypeError, "every name must be a string"),
    (as_plant, (("abc", B2, C2),), {}, MRFFTypeError, "A must be a real numeric array"),
    (as_plant, ((A2, [[True], [False]], C2),), {}, MRFFTypeError, "B must be a real numeric"),
    (as_plant, ((A2, B2, [["1", "0"]]),), {}, MRFFTypeError, "C must be a real numeric"),
    (as_plant, ((A2, B2, C2, True),), {}, MRFFTypeError, "D must be a real numeric"),
    (as_plant, (control.ss(A2, B2, C2, 0, None),), {}, ContinuousTimeError, "dt=None"),
    (mrff.zoh, (PLANT, 1e300), {}, ParameterError, "far outside the plant's time scales"),
    (mrff.zoh, ((np.array([[50.0]]), [[1.0]], [[1.0]]), 20.0), {}, NonFiniteError, "overflows"),
    (mrff.invariant_zeros, (PLANT,), {"rtol": float("nan")}, NonFiniteError, "rtol"),
    (mrff.invariant_zeros, (PLANT,), {"rtol": 2.0}, ParameterError, "rtol"),
    (mrff.invariant_zeros, (PLANT,), {"rtol": "small"}, MRFFTypeError, "rtol"),
    (mrff.balanced_realization, (PLANT,), {"rtol": -1.0}, ParameterError, "rtol"),
    (mrff.balanced_realization, (PLANT,), {"rtol": float("inf")}, NonFiniteError, "rtol"),
    (mrff.admissible_indices, (PLANT,), {"T_u": 1e300}, ParameterError, "far outside"),
    (mrff.MultirateFeedforward, (PLANT,), {"T_u": 1e300}, ParameterError, "far outside"),
    (mrff.admissible_indices, (PLANT,), {"T_u": 1e-300}, UnsupportedPlantError, "far below"),
    # integrators (A = 0) pass the time-scale test at any period, but B T overflows
    (mrff.zoh, (INTEGRATORS, 1e300), {}, NonFiniteError, "overflows"),
    (mrff.admissible_indices, (INTEGRATORS,), {"T_u": 1e300}, NonFiniteError, "overflows"),
    (mrff.MultirateFeedforward, (INTEGRATORS,), {"T_u": 1e300}, NonFiniteError, "overflows"),
    (
        mrff.state_trajectory,
        ((A2, B2, C2, [[1.0]]), mrff.point_to_point(1.0, 1.0)),
        {},
        UnsupportedPlantError,
        "direct feedthrough",
    ),
    (
        mrff.state_trajectory,
        (
            (np.eye(2) * -1.0, [[1.0, 1.0], [1.0, 1.0]], np.eye(2)),
            mrff.point_to_point([1.0, 1.0], 1.0),
        ),
        {},
        UnsupportedPlantError,
        "rank deficient",
    ),
    (
        mrff.state_trajectory,
        (
            control.ss(control.tf([1.0, 0.0], np.poly([-1.0, -2.0, -3.0]))),
            mrff.point_to_point(1.0, 1.0),
        ),
        {},
        UnsupportedPlantError,
        "zero at s = 0.*causal inverse exists",
    ),
]


@pytest.mark.parametrize(
    ("function", "args", "kwargs", "error", "match"),
    CASES,
    ids=[f"{case[0].__name__}-{case[4][:24]}" for case in CASES],
)
def test_bad_inputs_raise_mrff_errors(function, args, kwargs, error, match):
    with pytest.raises(error, match=match):
        function(*args, **kwargs)


def test_admissible_indices_budget_is_checked_before_generation():
    # 40 states, 20 inputs: millions of hold-rule tuples per frame length; the count comes
    # first, so only the budget is generated
    from mrff.multirate import _composition_count, _hold_rule_compositions

    assert _composition_count(40, 20, 4) > 1_000_000
    for n, m, frame in [(4, 2, 2), (7, 3, 3), (12, 6, 4)]:
        assert _composition_count(n, m, frame) == sum(
            1 for _ in _hold_rule_compositions(n, m, frame)
        )


@pytest.mark.slow
def test_admissible_indices_on_a_large_input_count_stays_small():
    rng = np.random.default_rng(3)
    n, m = 40, 20
    A = np.diag(-np.linspace(1.0, 40.0, n)) + 0.01 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((m, n))
    choices = mrff.admissible_indices((A, B, C), T_u=1e-2)
    assert choices and all(sum(choice.indices) == n for choice in choices)


def test_design_and_index_choice_pickle_with_read_only_arrays(stage_plant):
    design = mrff.MultirateFeedforward(stage_plant, T_u=2e-4)
    again = pickle.loads(pickle.dumps(design))
    assert again.indices == design.indices and again.T_f == design.T_f
    np.testing.assert_array_equal(again.B, design.B)
    assert not again.B.flags.writeable and not again.A.flags.writeable
    assert again.plant.input_labels == design.plant.input_labels
    choice = mrff.admissible_indices(stage_plant, T_u=2e-4)[0]
    assert pickle.loads(pickle.dumps(choice)) == choice
