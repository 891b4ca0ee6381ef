"""Bad inputs to mrff.conventional, mrff.feedback, mrff.models and mrff.experiment.

One table per module, in the style of python-control's ``statesp_test.py``: each row is
``(callable, args, kwargs, exception, match)``. Every row must raise an mrff exception
(an :class:`MRFFError` or :class:`MRFFTypeError`, never a raw Python or numpy one) whose
message matches ``match``, which names the parameter. Arguments that need a real object (a
plant, a signal, a controller) are placeholders resolved from module fixtures, so the
table stays readable. Rows fail fast: validation runs before any expensive design.
"""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest

from mrff import conventional, experiment, feedback
from mrff.errors import (
    DimensionError,
    FrameError,
    MRFFError,
    MRFFTypeError,
    NonFiniteError,
    ParameterError,
    UnsupportedPlantError,
)
from mrff.experiment import ExperimentConditions, Perturbation, SweepResult
from mrff.feedback import PIDGains
from mrff.models import NonCollocatedStage, SixDofStage, TwoDofStage, mass_spring_damper_plant
from mrff.reference import point_to_point
from mrff.signal import FeedforwardSignal

T_U = 200e-6
NAN, INF = float("nan"), float("inf")


class Use:
    """A placeholder for a fixture object, resolved when the row runs."""

    def __init__(self, key: str):
        self.key = key

    def __repr__(self) -> str:
        return self.key


PLANT, G2, G2_X, REF, SIGNAL, PID = (
    Use(key) for key in ("PLANT", "G2", "G2_X", "REF", "SIGNAL", "PID")
)
FEEDTHROUGH, THREE_OUTPUTS, UNSTABLE, OTHER_T_U, OFF_GRID, STAGE = (
    Use(key)
    for key in ("FEEDTHROUGH", "THREE_OUTPUTS", "UNSTABLE", "OTHER_T_U", "OFF_GRID", "STAGE")
)


@pytest.fixture(scope="module")
def objects() -> dict:
    stage = TwoDofStage()
    plant = stage.plant()
    g2 = stage.siso_nominal()
    reference = point_to_point((1e-4, 1e-4), 0.02, order=7, names=list(plant.output_labels))
    signal = conventional.decoupled_feedforward(g2, reference, T_u=T_U, duration=0.03)
    A, B, C = (np.asarray(matrix) for matrix in (plant.A, plant.B, plant.C))
    # states grow by e^100 per sample: they overflow within a few samples
    unstable = control.ss(5e5 * np.eye(4), B, C, 0)
    return {
        "PLANT": plant,
        "G2": g2,
        "G2_X": g2[0],
        "REF": reference,
        "SIGNAL": signal,
        "PID": feedback.design_pid(g2, T_u=T_U),
        "FEEDTHROUGH": control.ss(A, B, C, np.eye(2)),
        "THREE_OUTPUTS": control.ss(A, B, np.vstack([C, np.ones((1, 4))]), 0),
        "UNSTABLE": unstable,
        "OTHER_T_U": FeedforwardSignal.from_array(np.zeros((10, 1)), T_u=2 * T_U),
        "OFF_GRID": FeedforwardSignal.from_array(np.zeros((10, 1)), T_u=T_U, t0=0.3 * T_U),
        "STAGE": stage,
    }


def _resolve(value, objects):
    if isinstance(value, Use):
        return objects[value.key]
    if isinstance(value, list):
        return [_resolve(item, objects) for item in value]
    if isinstance(value, tuple):
        return tuple(_resolve(item, objects) for item in value)
    if isinstance(value, dict):
        return {key: _resolve(item, objects) for key, item in value.items()}
    return value


def _rows(function, cases):
    """Table rows ``(function, args, kwargs, error, match)`` from ``(args, kwargs, error,
    match)`` cases of one function."""
    return [(function, *case) for case in cases]


# ---- mrff.conventional ------------------------------------------------------------------------
DECOUPLED = {"T_u": T_U, "duration": 0.03}
CONVENTIONAL = [
    *_rows(
        conventional.relative_degrees,
        [
            (("plant",), {}, MRFFTypeError, "plant must be"),
            ((PLANT,), {"rtol": "tiny"}, MRFFTypeError, "rtol must be a real number"),
            ((PLANT,), {"rtol": True}, MRFFTypeError, "rtol must be a real number"),
            ((PLANT,), {"rtol": NAN}, NonFiniteError, "rtol must be finite"),
            ((PLANT,), {"rtol": 0.0}, ParameterError, "rtol must be positive"),
            ((PLANT,), {"rtol": -1e-9}, ParameterError, "rtol must be positive"),
            ((PLANT,), {"rtol": 1.5}, ParameterError, r"rtol must be a relative tolerance in \(0"),
        ],
    ),
    *_rows(
        conventional.decoupling_precompensator,
        [
            ((None,), {}, MRFFTypeError, "plant must be"),
            ((PLANT,), {"rtol": INF}, NonFiniteError, "rtol must be finite"),
            ((PLANT,), {"rtol": 2.0}, ParameterError, "rtol must be a relative tolerance"),
            ((THREE_OUTPUTS,), {}, UnsupportedPlantError, "square plant, got 3x2"),
            ((FEEDTHROUGH,), {}, UnsupportedPlantError, "without direct feedthrough"),
        ],
    ),
    *_rows(
        conventional.diagonal_elements,
        [
            ((5,), {}, MRFFTypeError, "plant must be"),
            (("abc",), {}, MRFFTypeError, "plant must be"),
            ((THREE_OUTPUTS,), {}, UnsupportedPlantError, "square plant, got 3x2"),
        ],
    ),
    *_rows(
        conventional.decoupled_plant,
        [
            (([],), {}, MRFFTypeError, "plant must be"),
            ((PLANT,), {"rtol": "x"}, MRFFTypeError, "rtol must be a real number"),
            ((THREE_OUTPUTS,), {}, UnsupportedPlantError, "square"),
        ],
    ),
    *_rows(
        conventional.combine_signals,
        [
            ((5,), {}, MRFFTypeError, "signals must be a sequence of FeedforwardSignal, got int"),
            (("ab",), {}, MRFFTypeError, "signals must be a sequence.*got str"),
            (([],), {}, DimensionError, "signals is empty"),
            (([1],), {}, MRFFTypeError, r"signals\[0\] must be a FeedforwardSignal, got int"),
            (([SIGNAL, "x"],), {}, MRFFTypeError, r"signals\[1\] must be a FeedforwardSignal"),
            (([SIGNAL, OTHER_T_U],), {}, DimensionError, "must share T_u"),
            (([SIGNAL, OFF_GRID],), {}, FrameError, "not on one grid"),
            (([SIGNAL],), {"input_names": 5}, MRFFTypeError, "input_names must be a sequence"),
            (([SIGNAL],), {"input_names": "pq"}, MRFFTypeError, "input_names must be.*got str"),
            (([SIGNAL],), {"input_names": ["p"]}, DimensionError, "input_names has 1 entries"),
            (([SIGNAL],), {"input_names": [1, 2]}, MRFFTypeError, r"input_names\[0\] must be a"),
        ],
    ),
    *_rows(
        conventional.decoupled_feedforward,
        [
            ((5, REF), DECOUPLED, MRFFTypeError, "nominal models must be a sequence"),
            (("ab", REF), DECOUPLED, MRFFTypeError, "nominal models must be a sequence"),
            (([G2_X], REF), DECOUPLED, DimensionError, "1 nominal models for a reference with 2"),
            (([PLANT, PLANT], REF), DECOUPLED, DimensionError, "nominal model 0 must be SISO"),
            (([G2_X, "g"], REF), DECOUPLED, MRFFTypeError, "plant must be"),
            ((G2, "ref"), DECOUPLED, MRFFTypeError, "reference must be a Reference"),
            ((G2, None), DECOUPLED, MRFFTypeError, "reference must be a Reference"),
            ((G2, REF), {"T_u": 0.0, "duration": 0.03}, ParameterError, "T_u must be positive"),
            ((G2, REF), {"T_u": NAN, "duration": 0.03}, NonFiniteError, "T_u must be finite"),
            ((G2, REF), {"T_u": "fast", "duration": 0.03}, MRFFTypeError, "T_u must be a real"),
            ((G2, REF), {"T_u": T_U, "duration": -1.0}, ParameterError, "duration must be pos"),
            ((G2, REF), {"T_u": T_U, "duration": INF}, NonFiniteError, "duration must be finite"),
            ((G2, REF), {**DECOUPLED, "input_names": 5}, MRFFTypeError, "input_names must be"),
            ((G2, REF), {**DECOUPLED, "input_names": "ab"}, MRFFTypeError, "got str 'ab'"),
            ((G2, REF), {**DECOUPLED, "input_names": ["a"]}, DimensionError, "has 1 entries"),
            ((G2, REF), {**DECOUPLED, "input_names": [1, 2]}, MRFFTypeError, r"input_names\[0\]"),
        ],
    ),
    *_rows(
        conventional.precompensated_feedforward,
        [
            (("plant", G2, REF), DECOUPLED, MRFFTypeError, "plant must be"),
            (
                (PLANT, G2, REF),
                {**DECOUPLED, "discretization": 5},
                MRFFTypeError,
                "discretization must be one of",
            ),
            (
                (PLANT, G2, REF),
                {**DECOUPLED, "discretization": ["zoh"]},
                MRFFTypeError,
                "discretization must be one of.*got list",
            ),
            (
                (PLANT, G2, REF),
                {**DECOUPLED, "discretization": "euler"},
                ParameterError,
                "discretization must be one of.*'euler'",
            ),
            ((PLANT, G2, REF), {"T_u": -T_U, "duration": 0.03}, ParameterError, "T_u must be"),
            ((PLANT, 5, REF), DECOUPLED, MRFFTypeError, "nominal models must be a sequence"),
            ((PLANT, G2, 3.0), DECOUPLED, MRFFTypeError, "reference must be a Reference"),
            ((THREE_OUTPUTS, G2, REF), DECOUPLED, UnsupportedPlantError, "square"),
        ],
    ),
]

# ---- mrff.feedback ----------------------------------------------------------------------------
G2_CB = control.ss([[0.0, 1.0], [-1.0, -1.0]], [[0.0], [1.0]], [[1.0, 1.0]], 0)
GAINS = {
    "proportional": 1.0,
    "integral": 1.0,
    "derivative": 1.0,
    "filter_time_constant": 1e-3,
    "fourth_pole": 100.0,
}
FEEDBACK = [
    *_rows(
        feedback.second_order_coefficients,
        [
            (("G2",), {}, MRFFTypeError, "plant must be"),
            ((PLANT,), {}, UnsupportedPlantError, "SISO second-order model"),
            ((G2_CB,), {}, UnsupportedPlantError, "relative degree two"),
            ((G2_X,), {"rtol": NAN}, NonFiniteError, "rtol must be finite"),
            ((G2_X,), {"rtol": 0.0}, ParameterError, "rtol must be positive"),
            ((G2_X,), {"rtol": "x"}, MRFFTypeError, "rtol must be a real number"),
        ],
    ),
    *_rows(
        feedback.pid_gains,
        [
            ((0.0, 1.0, 1.0), {"pole_hz": 20.0}, ParameterError, "mass must be positive"),
            ((-1.0, 1.0, 1.0), {"pole_hz": 20.0}, ParameterError, "mass must be positive"),
            ((NAN, 1.0, 1.0), {"pole_hz": 20.0}, NonFiniteError, "mass must be finite"),
            (("1", 1.0, 1.0), {"pole_hz": 20.0}, MRFFTypeError, "mass must be a real number"),
            ((True, 1.0, 1.0), {"pole_hz": 20.0}, MRFFTypeError, "mass must be a real number"),
            ((1.0, NAN, 1.0), {"pole_hz": 20.0}, NonFiniteError, "damping must be finite"),
            ((1.0, INF, 1.0), {"pole_hz": 20.0}, NonFiniteError, "damping must be finite"),
            ((1.0, "a", 1.0), {"pole_hz": 20.0}, MRFFTypeError, "damping must be a real"),
            ((1.0, None, 1.0), {"pole_hz": 20.0}, MRFFTypeError, "damping must be a real"),
            ((1.0, 1.0, INF), {"pole_hz": 20.0}, NonFiniteError, "stiffness must be finite"),
            ((1.0, 1.0, "a"), {"pole_hz": 20.0}, MRFFTypeError, "stiffness must be a real"),
            ((1.0, 1.0, 1.0), {"pole_hz": 0.0}, ParameterError, "pole_hz must be positive"),
            ((1.0, 1.0, 1.0), {"pole_hz": NAN}, NonFiniteError, "pole_hz must be finite"),
            ((1.0, 1.0, 1.0), {"pole_hz": "20"}, MRFFTypeError, "pole_hz must be a real"),
            (
                (1.0, 1.0, 1.0),
                {"pole_hz": 20.0, "filter_ratio": 0.0},
                ParameterError,
                "filter_ratio must be positive",
            ),
            (
                (1.0, 1.0, 1.0),
                {"pole_hz": 20.0, "filter_ratio": 2.0},
                ParameterError,
                "fourth closed-loop pole.*use filter_ratio > 3",
            ),
            (
                (1.0, 1.0, 1.0),
                {"pole_hz": 20.0, "filter_ratio": NAN},
                NonFiniteError,
                "filter_ratio must be finite",
            ),
            (
                (1e300, 1.0, 1.0),
                {"pole_hz": 1e100},
                NonFiniteError,
                "PID gains of M = 1e\\+300.*non-finite",
            ),
            ((1.0, 1.0, 1.0), {"pole_hz": 1e200}, NonFiniteError, "PID gains.*non-finite"),
        ],
    ),
    *_rows(
        PIDGains,
        [
            ((), {**GAINS, "proportional": NAN}, NonFiniteError, "proportional must be finite"),
            ((), {**GAINS, "integral": "1"}, MRFFTypeError, "integral must be a real number"),
            ((), {**GAINS, "filter_time_constant": 0.0}, ParameterError, "filter_time_constant"),
            ((), {**GAINS, "fourth_pole": -5.0}, ParameterError, "fourth_pole must be positive"),
        ],
    ),
    *_rows(
        feedback.design_pid,
        [
            ((5,), {"T_u": T_U}, MRFFTypeError, "axis_models must be a sequence.*got int"),
            (("ab",), {"T_u": T_U}, MRFFTypeError, "axis_models must be a sequence.*got str"),
            (([],), {"T_u": T_U}, DimensionError, "axis_models is empty"),
            (([5],), {"T_u": T_U}, MRFFTypeError, "plant must be"),
            (([PLANT],), {"T_u": T_U}, UnsupportedPlantError, "SISO second-order"),
            ((G2,), {"T_u": 0.0}, ParameterError, "T_u must be positive"),
            ((G2,), {"T_u": "fast"}, MRFFTypeError, "T_u must be a real number"),
            ((G2,), {"T_u": T_U, "pole_hz": -20.0}, ParameterError, "pole_hz must be positive"),
            ((G2,), {"T_u": T_U, "filter_ratio": NAN}, NonFiniteError, "filter_ratio must be"),
            ((G2,), {"T_u": 0.01}, ParameterError, "above the Nyquist frequency"),
        ],
    ),
    *_rows(
        dataclasses.replace,
        [
            ((PID,), {"T_u": -1.0}, ParameterError, "T_u must be positive"),
            ((PID,), {"pole_hz": NAN}, NonFiniteError, "pole_hz must be finite"),
            ((PID,), {"filter_ratio": "10"}, MRFFTypeError, "filter_ratio must be a real"),
            ((PID,), {"gains": ()}, DimensionError, "gains is empty"),
            ((PID,), {"gains": 5}, MRFFTypeError, "gains must be a sequence of PIDGains"),
            ((PID,), {"gains": ("x", "y")}, MRFFTypeError, r"gains\[0\] must be a PIDGains"),
            ((PID,), {"A": np.zeros((3, 3))}, DimensionError, r"A has shape \(3, 3\).*\(4, 4\)"),
            ((PID,), {"D": np.full((2, 2), NAN)}, NonFiniteError, "D contains NaN"),
            ((PID,), {"B": "matrix"}, MRFFTypeError, "B must be a rectangular real"),
            ((PID,), {"axis_models": np.zeros((2, 2))}, DimensionError, "axis_models has shape"),
            ((PID,), {"continuous_matrices": (1, 2)}, DimensionError, "continuous_matrices must"),
            ((PID,), {"input_names": ("f_x",)}, DimensionError, "input_names has 1 names"),
            ((PID,), {"output_names": "xy"}, MRFFTypeError, "output_names must be a sequence"),
        ],
    ),
    *_rows(
        feedback.closed_loop_matrices,
        [
            ((PLANT, "pid"), {}, MRFFTypeError, "controller must be a PIDController"),
            (("plant", PID), {}, MRFFTypeError, "plant must be"),
            ((PLANT, PID), {"computation_delay": 2}, ParameterError, "computation_delay must"),
            ((PLANT, PID), {"computation_delay": 0.5}, MRFFTypeError, "computation_delay must"),
            ((PLANT, PID), {"computation_delay": True}, MRFFTypeError, "computation_delay must"),
            ((THREE_OUTPUTS, PID), {}, DimensionError, "controller has 2 axes"),
            ((FEEDTHROUGH, PID), {}, UnsupportedPlantError, "direct feedthrough"),
        ],
    ),
    *_rows(
        feedback.nominal_output,
        [
            ((G2, "signal"), {}, MRFFTypeError, "signal must be a FeedforwardSignal"),
            (([G2_X], SIGNAL), {}, DimensionError, "1 axis models for a signal with 2 inputs"),
            (([G2_X, PLANT], SIGNAL), {}, DimensionError, "axis model 1 must be SISO"),
            (("model", SIGNAL), {}, MRFFTypeError, "plant must be"),
        ],
    ),
    *_rows(
        feedback.closed_loop,
        [
            ((PLANT, "pid", SIGNAL, REF), {}, MRFFTypeError, "controller must be"),
            ((PLANT, PID, np.zeros((4, 2)), REF), {}, MRFFTypeError, "feedforward must be"),
            ((PLANT, PID, SIGNAL, "y_d"), {}, MRFFTypeError, "desired must be a Reference"),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": "measured"},
                ParameterError,
                "feedback_reference must be one of",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": None},
                MRFFTypeError,
                "feedback_reference must be one of.*got NoneType",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": {"x": 1}},
                MRFFTypeError,
                "feedback_reference must be one of.*got dict",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": 5.0},
                DimensionError,
                "feedback_reference has shape",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": "nominal"},
                ParameterError,
                "needs nominal_model",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"nominal_model": G2, "nominal_input": "u"},
                MRFFTypeError,
                "nominal_input must be a FeedforwardSignal",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": "desired", "seed": -1},
                ParameterError,
                "seed must be >= 0",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": "desired", "seed": 1.5},
                MRFFTypeError,
                "seed must be an integer",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": "desired", "intersample": -1},
                ParameterError,
                "intersample must be >= 0",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": "desired", "intersample": 2.0},
                MRFFTypeError,
                "intersample must be an integer",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": "desired", "intersample": 10**9},
                ParameterError,
                "more than the limit 5000000",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": "desired", "sensor_noise": "loud"},
                MRFFTypeError,
                "sensor_noise must be",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": "desired", "sensor_noise": NAN},
                NonFiniteError,
                "sensor_noise contains NaN",
            ),
            (
                (PLANT, PID, SIGNAL, REF),
                {"feedback_reference": "desired", "sensor_noise": -1.0},
                ParameterError,
                "sensor_noise must be >= 0",
            ),
            (
                (UNSTABLE, PID, SIGNAL, REF),
                {"feedback_reference": "desired"},
                NonFiniteError,
                r"closed loop diverges: its states overflow at t = .* s \(spectral radius",
            ),
        ],
    ),
]

# ---- mrff.models ------------------------------------------------------------------------------
EYE = np.eye(2)
MSD_NAMES = {"coordinates": ["q1", "q2"], "inputs": ["u1", "u2"], "outputs": ["y1", "y2"]}
MODELS = [
    *_rows(
        TwoDofStage,
        [
            ((), {"M_x1": "heavy"}, MRFFTypeError, "M_x1 must be a real number"),
            ((), {"M_x1": True}, MRFFTypeError, "M_x1 must be a real number"),
            ((), {"M_x1": NAN}, NonFiniteError, "M_x1 must be finite"),
            ((), {"M_x1": -0.1}, ParameterError, "M_x1 must be positive"),
            ((), {"J_thetay": 0.0}, ParameterError, "J_thetay must be positive"),
            ((), {"C_x1": -1.0}, ParameterError, "C_x1 must be non-negative"),
            ((), {"g": INF}, NonFiniteError, "g must be finite"),
            ((), {"L_m": None}, MRFFTypeError, "L_m must be a real number"),
            ((), {"K_thetay": 1.0, "L_g2": 0.5}, ParameterError, "gravity makes the pitch"),
            (
                (),
                {"M_x1": 1e308, "M_x2": 1e308},
                NonFiniteError,
                "mass_matrix of the stage came out non-finite",
            ),
        ],
    ),
    *_rows(
        TwoDofStage.siso_nominal,
        [
            ((STAGE, 5), {}, MRFFTypeError, "kind must be one of.*got int"),
            ((STAGE, None), {}, MRFFTypeError, "kind must be one of.*got NoneType"),
            ((STAGE, "exact"), {}, ParameterError, "kind must be one of.*'exact'"),
            (
                (TwoDofStage(C_x1=2000.0, C_thetay=100.0), "dominant"),
                {},
                ParameterError,
                "no resonance",
            ),
        ],
    ),
    *_rows(
        SixDofStage,
        [
            ((), {"mass": 0.0}, ParameterError, "mass must be positive"),
            ((), {"mass": "5"}, MRFFTypeError, "mass must be a real number"),
            ((), {"mass": NAN}, NonFiniteError, "mass must be finite"),
            ((), {"inertia": "diag"}, MRFFTypeError, "inertia must be a rectangular"),
            ((), {"inertia": np.full((3, 3), NAN)}, NonFiniteError, "inertia contains NaN"),
            ((), {"inertia": np.eye(2)}, DimensionError, r"inertia must have shape \(3, 3\)"),
            ((), {"inertia": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]}, ParameterError, "symmetric"),
            ((), {"inertia": -np.eye(3)}, ParameterError, "positive definite"),
            ((), {"inertia": np.diag([0.1, 0.1, 0.5])}, ParameterError, "not that of a rigid"),
            ((), {"cog": (0.0, 0.0)}, DimensionError, r"cog must have shape \(3,\)"),
            ((), {"stiffness": (0.0,) * 6}, ParameterError, "stiffness of axis x must be pos"),
            ((), {"damping": (-1.0,) * 6}, ParameterError, "damping of axis x must be non-neg"),
            ((), {"cog": (0.0, 0.0, 30.0)}, ParameterError, "gravity makes the tilt unstable"),
            ((), {"force_points": [[1, 2, 3]]}, DimensionError, "force_points must have shape"),
            ((), {"sensor_points": np.full((3, 3), INF)}, NonFiniteError, "sensor_points"),
            ((), {"mass": 1e300}, ParameterError, "not numerically positive definite"),
        ],
    ),
    *_rows(
        NonCollocatedStage,
        [
            ((), {"M_x": -1.0}, ParameterError, "M_x must be positive"),
            ((), {"M_x": "5"}, MRFFTypeError, "M_x must be a real number"),
            ((), {"L_m": NAN}, NonFiniteError, "L_m must be finite"),
            ((), {"C_x": -1.0}, ParameterError, "C_x must be non-negative"),
            ((), {"J_xy": 1.0}, ParameterError, "J_xy.*not positive definite"),
            ((), {"K_thetay": 1.0, "L_g": 0.5}, ParameterError, "gravity makes the pitch"),
            ((), {"L_fx": 1e200, "L_m": 1e200}, NonFiniteError, "numerator of the stage"),
        ],
    ),
    *_rows(
        mass_spring_damper_plant,
        [
            (("m", EYE, EYE, EYE, EYE), MSD_NAMES, MRFFTypeError, "mass must be a rectangular"),
            ((np.ones(2), EYE, EYE, EYE, EYE), MSD_NAMES, DimensionError, "mass must be 2-dim"),
            ((np.ones((2, 3)), EYE, EYE, EYE, EYE), MSD_NAMES, DimensionError, "non-empty square"),
            ((EYE, np.eye(3), EYE, EYE, EYE), MSD_NAMES, DimensionError, "damping has shape"),
            ((EYE, EYE, EYE * NAN, EYE, EYE), MSD_NAMES, NonFiniteError, "stiffness contains"),
            ((EYE, EYE, EYE, np.ones((3, 2)), EYE), MSD_NAMES, DimensionError, "input_matrix"),
            ((EYE, EYE, EYE, EYE, np.ones((2, 3))), MSD_NAMES, DimensionError, "output_matrix"),
            (
                ([[1.0, 0.5], [0.0, 1.0]], EYE, EYE, EYE, EYE),
                MSD_NAMES,
                ParameterError,
                "mass must be a symmetric",
            ),
            ((-EYE, EYE, EYE, EYE, EYE), MSD_NAMES, ParameterError, "mass must be a positive def"),
            (
                (EYE, EYE, EYE, EYE, EYE),
                {**MSD_NAMES, "coordinates": ["q"]},
                DimensionError,
                "coordinates has 1 entries",
            ),
            (
                (EYE, EYE, EYE, EYE, EYE),
                {**MSD_NAMES, "inputs": "uv"},
                MRFFTypeError,
                "inputs must be a sequence of strings",
            ),
            (
                (EYE, EYE, EYE, EYE, EYE),
                {**MSD_NAMES, "outputs": [1, 2]},
                MRFFTypeError,
                r"outputs\[0\] must be a string",
            ),
            (
                (EYE, EYE, EYE, EYE, EYE),
                {**MSD_NAMES, "name": 5},
                MRFFTypeError,
                "name must be a string",
            ),
            (
                (1e-300 * EYE, EYE, 1e10 * EYE, EYE, EYE),
                MSD_NAMES,
                NonFiniteError,
                "state space matrix A",
            ),
        ],
    ),
]

# ---- mrff.experiment --------------------------------------------------------------------------
CONDITIONS = {
    "stage": None,
    "T_u": T_U,
    "indices": (2, 2),
    "stroke": (1e-4, 1e-4),
    "move_time": 0.02,
    "duration": 0.04,
    "pole_hz": 20.0,
    "filter_ratio": 10.0,
    "nominal_kind": "decoupled",
    "feedback_reference": "nominal",
    "computation_delay": 0,
}
RUN_OPTIONS = [
    ({"stage": 5}, MRFFTypeError, "stage must be a TwoDofStage"),
    ({"stage": SixDofStage()}, MRFFTypeError, "stage must be a TwoDofStage.*got SixDofStage"),
    ({"T_u": 0.0}, ParameterError, "T_u must be positive"),
    ({"T_u": "fast"}, MRFFTypeError, "T_u must be a real number"),
    ({"T_u": NAN}, NonFiniteError, "T_u must be finite"),
    ({"T_u": 1e-9}, ParameterError, "samples is more than the limit 1000000"),
    ({"indices": "ab"}, MRFFTypeError, "indices must be a sequence of integers"),
    ({"indices": (0, 2)}, ParameterError, r"indices\[0\] must be >= 1"),
    ({"indices": (1.5, 2)}, MRFFTypeError, r"indices\[0\] must be an integer"),
    ({"stroke": "ab"}, MRFFTypeError, "stroke must be a rectangular"),
    ({"stroke": (1e-4,)}, DimensionError, r"stroke must be one move per output.*\(1,\)"),
    ({"stroke": 1e-4}, DimensionError, "stroke must be one move per output"),
    ({"stroke": (NAN, 1e-4)}, NonFiniteError, "stroke contains NaN"),
    ({"move_time": -1.0}, ParameterError, "move_time must be positive"),
    ({"duration": 0.01}, ParameterError, "shorter than move_time"),
    ({"pole_hz": 0.0}, ParameterError, "pole_hz must be positive"),
    ({"filter_ratio": "ten"}, MRFFTypeError, "filter_ratio must be a real number"),
    ({"nominal_kind": 5}, MRFFTypeError, "nominal_kind must be one of"),
    ({"nominal_kind": "exact"}, ParameterError, "nominal_kind must be one of.*'exact'"),
    ({"feedback_reference": "measured"}, ParameterError, "feedback_reference must be one of"),
    ({"feedback_reference": 5}, MRFFTypeError, "feedback_reference must be one of"),
    ({"computation_delay": 2}, ParameterError, "computation_delay must be 0 or 1"),
    ({"computation_delay": 0.5}, MRFFTypeError, "computation_delay must be the integer"),
    ({"computation_delay": True}, MRFFTypeError, "computation_delay must be the integer"),
]
SWEEP_OPTIONS = [
    ({"samples": 0}, ParameterError, "samples must be >= 1"),
    ({"samples": 2.5}, MRFFTypeError, "samples must be an integer"),
    ({"samples": True}, MRFFTypeError, "samples must be an integer"),
    ({"samples": "3"}, MRFFTypeError, "samples must be an integer"),
    ({"samples": 10**6}, ParameterError, "samples must be at most 100000 \\(each sample runs"),
    ({"jobs": 0}, ParameterError, "jobs must be >= 1"),
    ({"jobs": -4}, ParameterError, "jobs must be >= 1"),
    ({"jobs": True}, MRFFTypeError, "jobs must be an integer"),
    ({"jobs": 2.0}, MRFFTypeError, "jobs must be an integer"),
    ({"jobs": "2"}, MRFFTypeError, "jobs must be an integer"),
    ({"seed": -1}, ParameterError, "seed must be >= 0"),
    ({"seed": 1.5}, MRFFTypeError, "seed must be an integer"),
    ({"spread": 0.0}, ParameterError, r"spread must be in \(0, 1\)"),
    ({"spread": 1.0}, ParameterError, r"spread must be in \(0, 1\)"),
    ({"spread": NAN}, NonFiniteError, "spread must be finite"),
    ({"spread": "10%"}, MRFFTypeError, "spread must be a real number"),
    ({"progress": "yes"}, MRFFTypeError, "progress must be True or False"),
]
EXPERIMENT = [
    *_rows(
        experiment.run_experiment,
        [
            (("true plant",), {}, MRFFTypeError, "perturbation must be a Perturbation"),
            ((), {"intersample": -1}, ParameterError, "intersample must be an integer >= 0"),
            ((), {"intersample": "8"}, ParameterError, "intersample must be an integer >= 0"),
            ((), {"intersample": 10**6}, ParameterError, "more than the limit 5000000"),
            *(((), kwargs, error, match) for kwargs, error, match in RUN_OPTIONS),
        ],
    ),
    *_rows(
        ExperimentConditions,
        [((), {**CONDITIONS, **kwargs}, error, match) for kwargs, error, match in RUN_OPTIONS],
    ),
    *_rows(
        experiment.monte_carlo,
        [
            *(((), kwargs, error, match) for kwargs, error, match in SWEEP_OPTIONS),
            ((2,), {"parameters": "M_x1"}, MRFFTypeError, "parameters must be a sequence.*str"),
            ((2,), {"parameters": 5}, MRFFTypeError, "parameters must be a sequence"),
            ((2,), {"parameters": (1,)}, MRFFTypeError, r"parameters\[0\] must be a string"),
            ((2,), {"parameters": ("mass",)}, ParameterError, "not parameters of TwoDofStage"),
            ((2,), {"parameters": ("M_x1", "M_x1")}, ParameterError, "more than once"),
            ((2,), {"base": "none"}, MRFFTypeError, "base must be a Perturbation"),
            ((2,), {"T_u": -1.0}, ParameterError, "T_u must be positive"),
            ((2,), {"stage": "stage"}, MRFFTypeError, "stage must be a TwoDofStage"),
        ],
    ),
    *_rows(
        Perturbation,
        [
            ((), {"parameter_scale": 3}, MRFFTypeError, "parameter_scale must map"),
            ((), {"parameter_scale": [("M_x1",)]}, MRFFTypeError, "parameter_scale must map"),
            ((), {"parameter_scale": {5: 1.0}}, MRFFTypeError, "keys must be parameter names"),
            ((), {"parameter_scale": {"M_x2": 0.0}}, ParameterError, "positive factor"),
            ((), {"parameter_scale": {"M_x2": NAN}}, NonFiniteError, r"\['M_x2'\] must be fin"),
            ((), {"parameter_scale": {"M_x2": "x"}}, MRFFTypeError, "must be a real number"),
            (
                (),
                {"parameter_scale": [("M_x2", 1.1), ("M_x2", 0.9)]},
                ParameterError,
                "more than once",
            ),
            ((), {"resonance_hz": -5.0}, ParameterError, "resonance_hz must be positive"),
            ((), {"resonance_hz": "600"}, MRFFTypeError, "resonance_hz must be a real"),
            ((), {"resonance_damping": 0.0}, ParameterError, "resonance_damping must be pos"),
            ((), {"resonance_damping": NAN}, NonFiniteError, "resonance_damping must be fin"),
            ((), {"sensor_noise": -1e-9}, ParameterError, "sensor_noise must be"),
            ((), {"sensor_noise": "quiet"}, MRFFTypeError, "sensor_noise must be a rectangular"),
            ((), {"sensor_noise": (NAN,)}, NonFiniteError, "sensor_noise contains NaN"),
            ((), {"sensor_noise": ()}, ParameterError, "one or more standard deviations"),
            ((), {"seed": 1.5}, MRFFTypeError, "seed must be an integer"),
            ((), {"seed": True}, MRFFTypeError, "seed must be an integer"),
            ((), {"seed": -3}, ParameterError, "seed must be >= 0"),
        ],
    ),
    *_rows(
        Perturbation.noise_for,
        [
            ((Perturbation(), 0), {}, ParameterError, "outputs must be >= 1"),
            ((Perturbation(), 1.5), {}, MRFFTypeError, "outputs must be an integer"),
            ((Perturbation(sensor_noise=(1.0, 2.0, 3.0)), 2), {}, ParameterError, "3 entries"),
        ],
    ),
    *_rows(
        Perturbation.true_model,
        [
            ((Perturbation(), "stage"), {}, MRFFTypeError, "model must be a model dataclass"),
            (
                (Perturbation(parameter_scale={"mass": 1.1}), STAGE),
                {},
                ParameterError,
                "not parameters of TwoDofStage",
            ),
        ],
    ),
    *_rows(
        Perturbation.true_plant,
        [((Perturbation(), 5), {}, MRFFTypeError, "model must be a model dataclass")],
    ),
    *_rows(
        experiment.add_output_resonance,
        [
            (("plant", 600.0, 0.03), {}, MRFFTypeError, "plant must be"),
            ((PLANT, "600", 0.03), {}, MRFFTypeError, "frequency_hz must be a real"),
            ((PLANT, 0.0, 0.03), {}, ParameterError, "frequency_hz must be positive"),
            ((PLANT, 600.0, -0.03), {}, ParameterError, "damping must be positive"),
            ((PLANT, 1e200, 0.03), {}, NonFiniteError, "flexible mode at 1e\\+200 Hz"),
            ((FEEDTHROUGH, 600.0, 0.03), {}, ParameterError, "without direct feedthrough"),
        ],
    ),
    *_rows(
        experiment.write_experiment,
        [
            ((5,), {}, MRFFTypeError, "out_dir must be a path"),
            (("/nonexistent/mrff",), {"progress": False}, ParameterError, "not an existing"),
            (("/nonexistent/mrff",), {"perturbation": "p"}, MRFFTypeError, "perturbation must"),
            *(
                (("/nonexistent/mrff",), kwargs, error, match)
                for kwargs, error, match in SWEEP_OPTIONS
            ),
        ],
    ),
]

SWEEP_RESULT = SweepResult(
    seed=0,
    spread=0.1,
    parameters=(),
    scales=np.zeros((1, 0)),
    frame=np.zeros((1, 3, 2)),
    sample=np.zeros((1, 3, 2)),
    spectral_radius=np.zeros(1),
    output_names=("x_m", "theta_y"),
    base=Perturbation(),
    conditions={},
)
EXPERIMENT += _rows(
    SweepResult.percentiles,
    [
        ((SWEEP_RESULT, "median"), {}, ParameterError, "kind must be one of"),
        ((SWEEP_RESULT, 5), {}, MRFFTypeError, "kind must be one of"),
    ],
)

TABLES = {
    "conventional": CONVENTIONAL,
    "feedback": FEEDBACK,
    "models": MODELS,
    "experiment": EXPERIMENT,
}
ROWS = [
    pytest.param(*row, id=f"{module}-{row[0].__qualname__}-{index}")
    for module, table in TABLES.items()
    for index, row in enumerate(table)
]


@pytest.mark.parametrize(("function", "args", "kwargs", "error", "match"), ROWS)
def test_bad_input_raises_an_mrff_error(objects, function, args, kwargs, error, match):
    args, kwargs = _resolve(args, objects), _resolve(kwargs, objects)
    assert issubclass(error, (MRFFError, MRFFTypeError))
    with pytest.raises(error, match=match):
        function(*args, **kwargs)


def test_every_public_callable_has_rows():
    """Each public function and class of the four modules appears in its table."""
    covered = {row[0] for table in TABLES.values() for row in table}
    public = {
        "conventional": [getattr(conventional, name) for name in conventional.__all__],
        "feedback": [getattr(feedback, name) for name in feedback.__all__],
        "experiment": [getattr(experiment, name) for name in experiment.__all__],
    }
    missing = [
        f"{module}.{item.__name__}"
        for module, items in public.items()
        for item in items
        if callable(item) and item not in covered
    ]
    # classes constructed only by mrff itself (results) are covered through their methods
    exempt = {
        "feedback.ClosedLoopResult",
        "feedback.PIDController",  # rows use dataclasses.replace on a designed controller
        "experiment.ExperimentResult",
        "experiment.SweepResult",
        "experiment.available_cpus",
        "experiment.worker_processes",
    }
    assert sorted(set(missing) - exempt) == []
