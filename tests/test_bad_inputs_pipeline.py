"""Table-driven bad inputs along the pipeline (plant -> state trajectory -> lifted design ->
input), python-control ``statesp_test`` style: each row is (call, exception, match).

Complements ``test_bad_inputs_core.py`` (numerical range, tolerances, pickling): these rows
are the shapes, types and values a user gets wrong first.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

import mrff
from mrff.errors import (
    ContinuousTimeError,
    DimensionError,
    FrameError,
    InadmissibleIndicesError,
    MRFFTypeError,
    NonFiniteError,
    ParameterError,
    UnsupportedPlantError,
)

A2 = np.array([[0.0, 1.0], [-2.0, -3.0]])
B2 = np.array([[0.0], [1.0]])
C2 = np.array([[1.0, 0.0]])
PLANT = (A2, B2, C2)
STAGE = mrff.models.TwoDofStage().plant()
MOVE = mrff.point_to_point([1e-4, 1e-4], 0.02)


def _design():
    return mrff.MultirateFeedforward(STAGE, T_u=2e-4)


def _trajectory():
    return mrff.state_trajectory(STAGE, MOVE)


CASES = [
    # as_plant: shapes, values, kinds of system
    (lambda: mrff.as_plant((np.ones((2, 3)), B2, C2)), DimensionError, r"A has shape \(2, 3\)"),
    (lambda: mrff.as_plant((A2, np.ones((3, 1)), C2)), DimensionError, r"B has shape \(3, 1\)"),
    (lambda: mrff.as_plant((A2, B2, np.ones((1, 3)))), DimensionError, r"C has shape \(1, 3\)"),
    (lambda: mrff.as_plant((A2, B2, C2, np.ones((2, 2)))), DimensionError, r"D has shape"),
    (lambda: mrff.as_plant((A2 * np.nan, B2, C2)), NonFiniteError, "A contains NaN"),
    (lambda: mrff.as_plant((A2 + 1j, B2, C2)), MRFFTypeError, "A must be real"),
    (lambda: mrff.as_plant(control.ss(A2, B2, C2, 0, 0.1)), ContinuousTimeError, "dt=0.1"),
    (lambda: mrff.as_plant((A2, B2)), MRFFTypeError, r"\(A, B, C\) or \(A, B, C, D\) tuple"),
    (lambda: mrff.as_plant("plant"), MRFFTypeError, "got str"),
    (lambda: mrff.as_plant(PLANT, inputs=["a", "b"]), DimensionError, "2 names given"),
    # ZOH and the index search: the period
    (lambda: mrff.zoh(PLANT, -1.0), ParameterError, "T must be positive"),
    (lambda: mrff.zoh(PLANT, float("nan")), NonFiniteError, "T must be finite"),
    (lambda: mrff.zoh(PLANT, "1"), MRFFTypeError, "T must be a real number"),
    (lambda: mrff.admissible_indices(PLANT, T_u=float("nan")), NonFiniteError, "T_u"),
    (lambda: mrff.admissible_indices(PLANT, T_u=0.0), ParameterError, "T_u must be positive"),
    (lambda: mrff.admissible_indices(PLANT, T_u="1e-3"), MRFFTypeError, "T_u must be a real"),
    (lambda: mrff.MultirateFeedforward(STAGE, T_u=-2e-4), ParameterError, "T_u must be positive"),
    # index choices, eqs. (40)-(42)
    (
        lambda: mrff.MultirateFeedforward(STAGE, T_u=2e-4, indices=(2, 2, 0)),
        InadmissibleIndicesError,
        "3 entries but the plant has 2 inputs",
    ),
    (
        lambda: mrff.MultirateFeedforward(STAGE, T_u=2e-4, indices=(2, 1)),
        InadmissibleIndicesError,
        r"sum to 3 but must sum to the plant order n = 4, eq. \(41\)",
    ),
    (
        lambda: mrff.MultirateFeedforward(STAGE, T_u=2e-4, indices=(5, -1)),
        InadmissibleIndicesError,
        "negative entry",
    ),
    (
        lambda: mrff.MultirateFeedforward(STAGE, T_u=2e-4, indices=(2.0, 2)),
        MRFFTypeError,
        "indices must be integers",
    ),
    (
        lambda: mrff.MultirateFeedforward(STAGE, T_u=2e-4, indices="22"),
        MRFFTypeError,
        "indices must be integers",
    ),
    # the feedforward input and the lifting
    (lambda: _design().input("xd", duration=0.04), MRFFTypeError, "must be a StateTrajectory"),
    (lambda: _design().input(_trajectory(), duration=float("nan")), NonFiniteError, "duration"),
    (lambda: _design().input(_trajectory(), duration=-1.0), ParameterError, "duration must be"),
    (lambda: _design().input(_trajectory(), duration=1e9), FrameError, "frames of T_f"),
    (lambda: _design().unlift(np.ones((3, 5))), DimensionError, r"should be \(frames, 4\)"),
    (lambda: _design().unlift(np.full((3, 4), np.nan)), NonFiniteError, "lifted_inputs"),
    (lambda: _design().lift(np.ones((3, 2))), MRFFTypeError, "must be a FeedforwardSignal"),
    # the state trajectory
    (lambda: mrff.state_trajectory(STAGE, "ref"), MRFFTypeError, "must be an mrff.Reference"),
    (
        lambda: mrff.state_trajectory(STAGE, mrff.point_to_point(1e-4, 0.02)),
        DimensionError,
        "reference has 1 outputs but the plant has 2",
    ),
    (
        lambda: mrff.state_trajectory(
            (np.diag([-1.0, -2.0, -3.0]), np.eye(3)[:, :1], np.eye(3)[:2]),
            mrff.point_to_point([1.0, 1.0], 1.0),
        ),
        UnsupportedPlantError,
        "1 inputs and 2 outputs",
    ),
    (lambda: mrff.state_trajectory(STAGE, MOVE, method="qz"), ParameterError, "method"),
    (
        lambda: mrff.state_trajectory(STAGE, MOVE, method="canonical"),
        UnsupportedPlantError,
        "use method='svd'",
    ),
    # plant analysis and simulation
    (
        lambda: mrff.balanced_realization((np.array([[1.0]]), [[1.0]], [[1.0]])),
        UnsupportedPlantError,
        "not asymptotically stable",
    ),
    (lambda: mrff.invariant_zeros(5), MRFFTypeError, "got int"),
    (lambda: mrff.simulate(STAGE, "u"), MRFFTypeError, "must be a FeedforwardSignal"),
]


@pytest.mark.parametrize(("call", "error", "match"), CASES)
def test_bad_input_raises_an_mrff_error_that_says_what_is_wrong(call, error, match):
    with pytest.raises(error, match=match) as caught:
        call()
    assert isinstance(caught.value, (mrff.MRFFError, mrff.MRFFTypeError))
