"""Objects a user sends to worker processes pickle, keeping their values and read-only flags.

Designs, PID gains and controllers, closed-loop results, experiment conditions and
perturbations, and the model dataclasses. (The experiment and sweep results are checked in
``test_experiment.py``, on its fixtures.)
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from _pickling import arrays_of, assert_pickle_round_trip
from mrff.conventional import decoupled_feedforward
from mrff.experiment import DEFAULT_EXPERIMENT_PERTURBATION, ExperimentConditions, Perturbation
from mrff.feedback import closed_loop, design_pid, pid_gains
from mrff.models import NonCollocatedStage, SixDofStage, TwoDofStage
from mrff.reference import point_to_point

T_U = 200e-6


@pytest.fixture(scope="module")
def loop_parts():
    stage = TwoDofStage()
    plant = stage.plant()
    axis_models = stage.siso_nominal()
    reference = point_to_point((1e-4, 1e-4), 0.02, order=7, names=list(plant.output_labels))
    signal = decoupled_feedforward(axis_models, reference, T_u=T_U, duration=0.03)
    controller = design_pid(axis_models, T_u=T_U)
    return plant, axis_models, reference, signal, controller


@pytest.mark.parametrize(
    "value",
    [
        TwoDofStage(),
        TwoDofStage(M_x2=6.0, L_m=0.01),
        SixDofStage(),
        NonCollocatedStage(),
        Perturbation(),
        DEFAULT_EXPERIMENT_PERTURBATION,
        pid_gains(5.4, 200.0, 5000.0, pole_hz=20.0),
        ExperimentConditions(
            None, T_U, [2, 2], [1e-4, 1e-4], 0.02, 0.04, 20.0, 10.0, "decoupled", "nominal", 0
        ),
    ],
    ids=lambda value: type(value).__name__,
)
def test_value_objects_round_trip_equal(value):
    copy = assert_pickle_round_trip(value)
    assert copy == value
    assert hash(copy) == hash(value)


def test_controller_round_trip_keeps_read_only_arrays(loop_parts):
    *_, controller = loop_parts
    copy = assert_pickle_round_trip(controller)
    assert len(arrays_of(controller)) == 9  # axis_models, A, B, C, D and the 4 continuous ones
    assert all(not array.flags.writeable for array in arrays_of(controller).values())
    with pytest.raises(ValueError, match="read-only"):
        copy.A[0, 0] = 1.0
    assert copy.gains == controller.gains and copy.output_names == controller.output_names


def test_unpickled_controller_gives_the_same_closed_loop(loop_parts):
    plant, axis_models, reference, signal, controller = loop_parts
    copy = assert_pickle_round_trip(controller)
    options = {"nominal_model": list(axis_models), "sensor_noise": 1e-9, "seed": 3}
    expected = closed_loop(plant, controller, signal, reference, **options)
    actual = closed_loop(plant, copy, signal, reference, **options)
    np.testing.assert_array_equal(actual.outputs, expected.outputs)


def test_closed_loop_result_round_trip_keeps_read_only_arrays(loop_parts):
    plant, axis_models, reference, signal, controller = loop_parts
    result = closed_loop(
        plant, controller, signal, reference, nominal_model=list(axis_models), intersample=2
    )
    copy = assert_pickle_round_trip(result)
    arrays = arrays_of(copy)
    # the result's own arrays and those of its simulation, intersample grid included
    assert ".outputs" in arrays and ".simulation.intersample_outputs" in arrays
    for path in (".outputs", ".errors", ".inputs", ".sensor_noise", ".simulation.states"):
        assert not arrays[path].flags.writeable, path
    assert copy.tracking.output_names == result.tracking.output_names
    assert dataclasses.replace(copy, seed=1).seed == 1  # still a working frozen dataclass
