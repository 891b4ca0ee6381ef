"""Bad inputs to the reference and state-trajectory API: one row per case,
(callable, exception, message pattern), in python-control's table style."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.interpolate

import mrff
from mrff.errors import (
    DimensionError,
    MRFFTypeError,
    NonFiniteError,
    ParameterError,
    SmoothnessError,
    UnsupportedPlantError,
)
from mrff.reference import Reference

MOVE = mrff.point_to_point(1.0, 1.0)
STAGE = mrff.models.TwoDofStage().plant()
PAPER = mrff.point_to_point([1e-4, 1e-4], 0.02)
TRIPLE_LAG = control.ss(control.tf([1.0], [1.0, 3.0, 3.0, 1.0]))  # relative degree 3


def _trajectory():
    return mrff.state_trajectory(STAGE, PAPER)


def _call(function, *args, **kwargs):
    return lambda: function(*args, **kwargs)


POINT_TO_POINT = [
    (_call(mrff.point_to_point, 1.0, 0.0), ParameterError, "duration must be positive"),
    (_call(mrff.point_to_point, 1.0, -1.0), ParameterError, "duration must be positive"),
    (_call(mrff.point_to_point, 1.0, np.inf), NonFiniteError, "duration"),
    (_call(mrff.point_to_point, 1.0, "1"), MRFFTypeError, "duration must be a real"),
    (_call(mrff.point_to_point, 1.0, True), MRFFTypeError, "duration"),
    (_call(mrff.point_to_point, "a", 1.0), MRFFTypeError, "stroke"),
    (_call(mrff.point_to_point, 1j, 1.0), MRFFTypeError, "stroke must be real"),
    (_call(mrff.point_to_point, [np.inf], 1.0), NonFiniteError, "stroke"),
    (_call(mrff.point_to_point, np.ones((2, 2)), 1.0), DimensionError, "stroke must be"),
    (_call(mrff.point_to_point, [], 1.0), DimensionError, "stroke is empty"),
    (_call(mrff.point_to_point, 1.0, 1.0, order=8), ParameterError, "order must be odd"),
    (_call(mrff.point_to_point, 1.0, 1.0, order=-3), ParameterError, "at least 3"),
    (_call(mrff.point_to_point, 1.0, 1.0, order=41), ParameterError, "at most 39"),
    (_call(mrff.point_to_point, 1.0, 1.0, order=10**9 + 1), ParameterError, "at most 39"),
    (_call(mrff.point_to_point, 1.0, 1.0, order=7.0), MRFFTypeError, "order must be an int"),
    (_call(mrff.point_to_point, 1.0, 1.0, order=True), MRFFTypeError, "order"),
    (_call(mrff.point_to_point, 1.0, 1.0, t0=np.nan), NonFiniteError, "t0"),
    (_call(mrff.point_to_point, 1.0, 1.0, t0=1e17), ParameterError, "below the float resolution"),
    (_call(mrff.point_to_point, 1.0, 1e-9, t0=1e3), ParameterError, r"t0 = 1000 s"),
    (_call(mrff.point_to_point, 1.0, 1e308, t0=1e308), NonFiniteError, "overflows"),
    (_call(mrff.point_to_point, [1.0, 2.0], 1.0, names=["a"]), DimensionError, "names"),
]

REFERENCE = [
    (_call(Reference, [0.0, 1.0], []), DimensionError, r"coefficients have shape \(0,\)"),
    (_call(Reference, [0.0, 1.0], np.zeros((0, 1, 1))), DimensionError, "degree \\+ 1 >= 1"),
    (_call(Reference, [0.0, 1.0], np.zeros((2, 1, 0))), DimensionError, "p >= 1"),
    (_call(Reference, [0.0, 1.0], np.zeros((2, 2, 1))), DimensionError, r"\(degree \+ 1, 1, p\)"),
    (_call(Reference, [0.0, 1.0], np.zeros(3)), DimensionError, "coefficients"),
    (_call(Reference, [0.0, 1.0], np.zeros((2, 1, 1, 1))), DimensionError, "coefficients"),
    (_call(Reference, [0.0], np.zeros((2, 0, 1))), DimensionError, "at least two break points"),
    (_call(Reference, [[0.0, 1.0]], np.zeros((2, 1, 1))), DimensionError, "1-dimensional"),
    (_call(Reference, [1.0, 0.0], np.zeros((2, 1, 1))), ParameterError, "strictly increasing"),
    (_call(Reference, [0.0, np.nan], np.zeros((2, 1, 1))), NonFiniteError, "breakpoints"),
    (_call(Reference, [0.0, 1.0], [[np.inf]]), NonFiniteError, "coefficients"),
    (_call(Reference, [0.0, 1.0], "ab"), MRFFTypeError, "coefficients"),
    (_call(Reference, [1e17, 1e17 + 32], np.ones((1, 1))), ParameterError, "float resolution"),
    (_call(Reference, [0.0, 1.0], np.ones((103, 1))), ParameterError, "at most 101"),
    (_call(Reference, [0.0, 1e300], np.ones((3, 1))), NonFiniteError, "overflow"),
    (_call(Reference, [0.0, 1.0], np.ones((2, 1, 2)), names=["a"]), DimensionError, "names"),
    (_call(Reference.from_ppoly, [1, 2]), MRFFTypeError, "PPoly"),
    (_call(Reference.from_ppoly, None), MRFFTypeError, "PPoly"),
    (
        _call(Reference.from_ppoly, scipy.interpolate.PPoly(np.zeros((2, 1, 2, 2)), [0.0, 1.0])),
        DimensionError,
        "scalars or 1-D",
    ),
    (_call(Reference.stack, []), MRFFTypeError, "non-empty"),
    (_call(Reference.stack, [MOVE, 3]), MRFFTypeError, "Reference objects"),
    (_call(Reference.stack, MOVE), MRFFTypeError, "one Reference"),
    (_call(Reference.stack, 5), MRFFTypeError, "sequence"),
    (_call(Reference.stack, [MOVE, MOVE], names=["a"]), DimensionError, "names"),
    (_call(MOVE, [0.0], derivative=-1), ParameterError, "derivative"),
    (_call(MOVE, [0.0], derivative=1.5), ParameterError, "derivative"),
    (_call(MOVE, [0.0], derivative=True), ParameterError, "derivative"),
    (_call(MOVE, [[0.0]]), DimensionError, "t must be"),
    (_call(MOVE, [np.nan]), NonFiniteError, "t"),
    (_call(MOVE, "now"), MRFFTypeError, "t"),
    (_call(MOVE, [1j]), MRFFTypeError, "real"),
    (
        _call(mrff.point_to_point(1.0, 1e-300), [0.5e-300], 3),
        NonFiniteError,
        "derivative 3 of the reference overflows",
    ),
    (_call(MOVE.derivatives_at, 0.5, 3, side="middle"), ParameterError, "side"),
    (_call(MOVE.derivatives_at, 0.5, -1), ParameterError, "count"),
    (_call(MOVE.derivatives_at, np.nan, 2), NonFiniteError, "t"),
]

STATE_TRAJECTORY = [
    (_call(mrff.state_trajectory, STAGE, PAPER, method="qz"), ParameterError, "method"),
    (_call(mrff.state_trajectory, STAGE, PAPER, method="canonical"), UnsupportedPlantError, "SISO"),
    (_call(mrff.state_trajectory, STAGE, PAPER, preactuation_tol=0.0), ParameterError, "positive"),
    (_call(mrff.state_trajectory, STAGE, PAPER, preactuation_tol=1.0), ParameterError, r"\(0, 1\)"),
    (
        _call(mrff.state_trajectory, STAGE, PAPER, preactuation_tol=np.nan),
        NonFiniteError,
        "preactuation_tol",
    ),
    (_call(mrff.state_trajectory, STAGE, PAPER, preactuation_tol="x"), MRFFTypeError, "real"),
    (_call(mrff.state_trajectory, STAGE, PAPER, rtol=2.0), ParameterError, "rtol"),
    (_call(mrff.state_trajectory, STAGE, PAPER, axis_rtol=-1.0), ParameterError, "axis_rtol"),
    (_call(mrff.state_trajectory, STAGE, "ref"), MRFFTypeError, "mrff.Reference"),
    (_call(mrff.state_trajectory, STAGE, MOVE), DimensionError, "1 outputs but the plant has 2"),
    (
        _call(mrff.state_trajectory, TRIPLE_LAG, mrff.point_to_point(1.0, 1.0, order=3)),
        SmoothnessError,
        r"only C\^1.*order=5",
    ),
]


def _bad_call(method, *args, **kwargs):
    return lambda: getattr(_trajectory(), method)(*args, **kwargs)


TRAJECTORY_CALLS = [
    (lambda: _trajectory()([0.0], derivative=2), ParameterError, "derivative must be 0 or 1"),
    (lambda: _trajectory()([0.0], derivative=True), ParameterError, "derivative"),
    (lambda: _trajectory()([0.0], derivative=0.0), ParameterError, "derivative"),
    (lambda: _trajectory()([[0.0]]), DimensionError, "t must be"),
    (lambda: _trajectory()([np.inf]), NonFiniteError, "t"),
    (lambda: _trajectory()(None), MRFFTypeError, "t must be"),
    (_bad_call("input", [np.nan]), NonFiniteError, "t"),
    (_bad_call("input", [[0.0, 1.0]]), DimensionError, "t must be"),
    (_bad_call("input", "zero"), MRFFTypeError, "t"),
]

CASES = POINT_TO_POINT + REFERENCE + STATE_TRAJECTORY + TRAJECTORY_CALLS


@pytest.mark.parametrize(("call", "error", "match"), CASES)
def test_bad_input_raises_a_clear_error(call, error, match):
    with pytest.raises(error, match=match):
        call()
