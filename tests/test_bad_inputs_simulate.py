"""Bad inputs to FeedforwardSignal, simulate, tracking_errors and TrackingErrors.relative.

One row per case, python-control ``statesp_test.py`` style: ``(callable, args, kwargs,
exception, match)``. Every case must raise an mrff exception whose message names the
parameter (and, where there is one, the value received).
"""

from __future__ import annotations

import numpy as np
import pytest

from mrff.errors import (
    DimensionError,
    FrameError,
    MRFFError,
    MRFFTypeError,
    NonFiniteError,
    ParameterError,
)
from mrff.reference import point_to_point
from mrff.signal import FeedforwardSignal
from mrff.simulate import simulate, tracking_errors

T_U = 200e-6
NAN, INF = float("nan"), float("inf")
PLANT = (  # a 2-state, 2-input, 2-output stable plant
    np.array([[-1.0, 0.5], [0.0, -2.0]]),
    np.eye(2),
    np.eye(2),
)


def signal(K=6, m=2, **options):
    return FeedforwardSignal.from_array(np.ones((K, m)), T_u=T_U, **options)


def result(**options):
    return simulate(PLANT, signal(), **options)


def errors():
    return tracking_errors(result(intersample=1), point_to_point([1e-4, 2e-4], 0.001))


Signal = FeedforwardSignal
from_array = FeedforwardSignal.from_array
GRID = [0.0, T_U]
TWO = [[1.0], [2.0]]

BAD_INPUTS = [
    # ---- FeedforwardSignal(times, values, T_u, samples_per_frame, input_names)
    (Signal, (), dict(times=GRID, values=TWO, T_u="2e-4"), MRFFTypeError, "T_u must be a real"),
    (Signal, (), dict(times=GRID, values=TWO, T_u=True), MRFFTypeError, "T_u"),
    (Signal, (), dict(times=GRID, values=TWO, T_u=NAN), NonFiniteError, "T_u must be finite"),
    (Signal, (), dict(times=GRID, values=TWO, T_u=-T_U), ParameterError, "T_u must be positive"),
    (Signal, (), dict(times=["0", "1"], values=TWO, T_u=1.0), MRFFTypeError, "times must be"),
    (Signal, (), dict(times=[0.0, NAN], values=TWO, T_u=1.0), NonFiniteError, "times"),
    (Signal, (), dict(times=[[0.0, 1.0]], values=TWO, T_u=1.0), DimensionError, "times must"),
    (Signal, (), dict(times=[0.0, 0.5], values=TWO, T_u=1.0), FrameError, "uniform grid"),
    (Signal, (), dict(times=GRID, values=[True, False], T_u=T_U), MRFFTypeError, "values must"),
    (Signal, (), dict(times=GRID, values=["1", "2"], T_u=T_U), MRFFTypeError, "values must"),
    (Signal, (), dict(times=GRID, values=[1j, 2], T_u=T_U), MRFFTypeError, "values must be real"),
    (Signal, (), dict(times=GRID, values=[[1.0], [INF]], T_u=T_U), NonFiniteError, "values"),
    (Signal, (), dict(times=GRID, values=[[1.0, 2.0], [3.0]], T_u=T_U), MRFFTypeError, "values"),
    (Signal, (), dict(times=GRID, values=np.ones((2, 0)), T_u=T_U), DimensionError, "m >= 1"),
    (Signal, (), dict(times=GRID, values=np.ones((3, 1)), T_u=T_U), DimensionError, "one row"),
    (
        Signal,
        (),
        dict(times=GRID, values=TWO, T_u=T_U, samples_per_frame=2.0),
        MRFFTypeError,
        "samples_per_frame must be a positive integer, got 2.0",
    ),
    (
        Signal,
        (),
        dict(times=GRID, values=TWO, T_u=T_U, samples_per_frame=True),
        MRFFTypeError,
        "samples_per_frame",
    ),
    (
        Signal,
        (),
        dict(times=GRID, values=TWO, T_u=T_U, samples_per_frame=-3),
        ParameterError,
        "samples_per_frame must be a positive integer, got -3",
    ),
    (
        Signal,
        (),
        dict(times=GRID, values=TWO, T_u=T_U, input_names="force"),
        MRFFTypeError,
        "input_names must be a sequence of names.*'force'",
    ),
    (
        Signal,
        (),
        dict(times=GRID, values=TWO, T_u=T_U, input_names=[3]),
        MRFFTypeError,
        "input_names must hold strings, got 3",
    ),
    (
        Signal,
        (),
        dict(times=GRID, values=TWO, T_u=T_U, input_names=["a", "b"]),
        DimensionError,
        "2 input_names given for 1 signals",
    ),
    (
        Signal,
        (),
        dict(times=GRID, values=np.ones((2, 2)), T_u=T_U, input_names=["f", "f"]),
        ParameterError,
        "input_names must be distinct, got 'f'",
    ),
    (
        Signal,
        (),
        dict(times=[1e20, 1e20], values=TWO, T_u=1e-3),
        ParameterError,
        "T_u = 0.001 s is too small for instants near t0 = 1e\\+20 s",
    ),
    # ---- FeedforwardSignal.from_array(values, *, T_u, t0, samples_per_frame, input_names)
    (from_array, (5.0,), dict(T_u=T_U), DimensionError, "values must be an array.*scalar"),
    (from_array, ("abc",), dict(T_u=T_U), MRFFTypeError, "values must be numbers"),
    (from_array, (TWO,), dict(T_u=0.0), ParameterError, "T_u must be positive"),
    (from_array, (TWO,), dict(T_u=T_U, t0=NAN), NonFiniteError, "t0 must be finite"),
    (from_array, (TWO,), dict(T_u=T_U, t0="0"), MRFFTypeError, "t0 must be a real"),
    (from_array, (TWO,), dict(T_u=1e-3, t0=1e20), ParameterError, "float spacing"),
    (from_array, (TWO,), dict(T_u=T_U, samples_per_frame=0), ParameterError, "samples_per"),
    (from_array, (TWO,), dict(T_u=T_U, input_names="u"), MRFFTypeError, "input_names"),
    # ---- simulate(plant, signal, *, x0, t_eval, intersample)
    (simulate, (PLANT, np.ones((4, 2))), {}, MRFFTypeError, "signal must be a FeedforwardSignal"),
    (simulate, (PLANT, signal(m=3)), {}, DimensionError, "signal has 3 inputs but the plant"),
    (simulate, (PLANT, signal()), dict(x0=[1.0, 2.0, 3.0]), DimensionError, "x0 has 3 entries"),
    (simulate, (PLANT, signal()), dict(x0=np.ones((2, 2))), DimensionError, "x0 has 4 entries"),
    (simulate, (PLANT, signal()), dict(x0=[[1.0], [2.0]]), DimensionError, "x0 must be a 1-D"),
    (simulate, (PLANT, signal()), dict(x0=[1.0, NAN]), NonFiniteError, "x0"),
    (simulate, (PLANT, signal()), dict(x0=[True, False]), MRFFTypeError, "x0 must be real"),
    (simulate, (PLANT, signal()), dict(x0="00"), MRFFTypeError, "x0 must be numbers"),
    (simulate, (PLANT, signal()), dict(intersample=-1), ParameterError, "intersample must be >="),
    (simulate, (PLANT, signal()), dict(intersample=2.0), MRFFTypeError, "intersample must be an"),
    (simulate, (PLANT, signal()), dict(intersample=True), MRFFTypeError, "intersample"),
    (simulate, (PLANT, signal()), dict(intersample=2, t_eval=[0.0]), ParameterError, "either"),
    (simulate, (PLANT, signal()), dict(t_eval=[-1e-3]), ParameterError, "t_eval has instants"),
    (simulate, (PLANT, signal()), dict(t_eval=[0.0, NAN]), NonFiniteError, "t_eval"),
    (simulate, (PLANT, signal()), dict(t_eval=[[0.0, 1e-4]]), DimensionError, "t_eval must be"),
    (simulate, (PLANT, signal()), dict(t_eval=["0.0"]), MRFFTypeError, "t_eval must be real"),
    (simulate, (PLANT, signal(K=400)), dict(intersample=10**6), ParameterError, "GB .* limit"),
    (  # 30 000 matrix exponentials of size 62: 8 x 62^2 x 8 bytes each, 7.4 GB
        simulate,
        ((-np.eye(60), np.ones((60, 2)), np.ones((2, 60))), signal(K=4)),
        dict(t_eval=np.zeros(30_000)),
        ParameterError,
        "30000 t_eval instants",
    ),
    # ---- tracking_errors(result, reference, *, output_names)
    (tracking_errors, ("result", point_to_point(1e-4, 1e-3)), {}, MRFFTypeError, "result must"),
    (tracking_errors, (result(), None), {}, MRFFTypeError, "reference must be an mrff Reference"),
    (tracking_errors, (result(), point_to_point(1e-4, 1e-3)), {}, DimensionError, "1 outputs"),
    (
        tracking_errors,
        (result(), point_to_point([1e-4, 1e-4], 1e-3)),
        dict(output_names="xy"),
        MRFFTypeError,
        "output_names must be a sequence of names.*'xy'",
    ),
    (
        tracking_errors,
        (result(), point_to_point([1e-4, 1e-4], 1e-3)),
        dict(output_names=["x"]),
        DimensionError,
        "1 output_names given for 2",
    ),
    (
        tracking_errors,
        (result(), point_to_point([1e-4, 1e-4], 1e-3)),
        dict(output_names=["x", "x"]),
        ParameterError,
        "output_names must be distinct",
    ),
    # ---- TrackingErrors.relative(stroke)
    (lambda stroke: errors().relative(stroke), ([1.0, -1.0],), {}, ParameterError, ">= 0"),
    (lambda stroke: errors().relative(stroke), ([1.0, NAN],), {}, NonFiniteError, "stroke"),
    (lambda stroke: errors().relative(stroke), ([1, 2, 3],), {}, DimensionError, "3 entries"),
    (lambda stroke: errors().relative(stroke), ("1",), {}, MRFFTypeError, "stroke must be"),
    (lambda stroke: errors().relative(stroke), (True,), {}, MRFFTypeError, "stroke must be"),
    (lambda: errors().relative().relative(), (), {}, ParameterError, "already relative"),
]


def _case_id(row):
    function, args, kwargs, error, _ = row
    name = getattr(function, "__name__", "call")
    keys = ",".join(kwargs) or ",".join(type(a).__name__ for a in args)
    return f"{name}-{keys}-{error.__name__}"


@pytest.mark.parametrize(
    ("function", "args", "kwargs", "error", "match"),
    BAD_INPUTS,
    ids=[f"{i}-{_case_id(row)}" for i, row in enumerate(BAD_INPUTS)],
)
def test_bad_input_raises_an_mrff_error(function, args, kwargs, error, match):
    with pytest.raises(error, match=match) as raised:
        function(*args, **kwargs)
    assert isinstance(raised.value, (MRFFError, MRFFTypeError))


def test_the_table_covers_every_public_callable_of_the_module():
    covered = {row[0] for row in BAD_INPUTS}
    assert {Signal, from_array, simulate, tracking_errors} <= covered
    assert len(BAD_INPUTS) >= 50
