"""The content-keyed memos of plant-level analyses (issue 12: latency of the 20 ms chain).

state_trajectory keeps the checked core of a square plant, MultirateFeedforward its design
(lifted A and B, LU factors, scalings, slots) and the admissible index choices, the
staircase the uncontrollable modes of a balanced pair; a Reference keeps its Taylor
coefficients and values at given instants. Every result recalled must be bitwise the one
computed, a plant that differs in one bit must miss, shared arrays must be read-only, and a
refused plant must raise (and an ill-conditioned design warn) on every call.
"""

from __future__ import annotations

import importlib
import math
import warnings

import control
import numpy as np
import pytest

import mrff
from mrff.errors import IllConditionedWarning, InadmissibleIndicesError, UnsupportedPlantError
from mrff.numerics import staircase
from mrff.plant import as_plant, plant_matrices

trajectory_module = importlib.import_module("mrff.state_trajectory")
multirate_module = importlib.import_module("mrff.multirate")

T_U = 200e-6


def _stage():
    return mrff.models.TwoDofStage().plant()


def _move():
    return mrff.point_to_point([1e-4, 1e-4], 0.02, names=["x_m", "theta_y"])


def _with_zeros():
    """A square plant with a stable and an unstable invariant zero (the slow and fast
    parts and the preactuation all in play)."""
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-40.0, -0.8, 10.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [12.0, 0.0, -50.0, -1.2],
        ]
    )
    B = np.array([[0.0, 0.0], [1.0, 0.2], [0.0, 0.0], [0.1, 1.0]])
    C = np.array([[1.0, 0.3, 0.0, 0.0], [0.0, 0.0, 1.0, -0.05]])
    return control.ss(A, B, C, np.zeros((2, 2)), name="zeros")


def _clear_plant_memos():
    staircase.clear_memos()
    for memo in (
        trajectory_module._CORES,
        multirate_module._DESIGNS,
        multirate_module._CHOICES,
        staircase._MODES,
    ):
        assert len(memo) == 0
    assert not staircase._EXPONENT_CACHE


def _trajectory_values(trajectory, instants):
    return [
        trajectory(instants),
        trajectory(instants, derivative=1),
        trajectory.input(instants),
        trajectory.zeros,
        trajectory.orders,
        np.array([trajectory.start, trajectory.preactuation]),
    ]


@pytest.mark.parametrize("make_plant", [_stage, _with_zeros])
def test_recalled_state_trajectory_is_bitwise_the_computed_one(make_plant):
    plant = make_plant()
    _clear_plant_memos()
    computed = mrff.state_trajectory(plant, _move())  # fresh reference: nothing kept
    assert len(trajectory_module._CORES) == 1
    recalled = mrff.state_trajectory(plant, _move())  # the core from the memo
    again = mrff.state_trajectory(plant, recalled.reference)  # and the reference's own
    assert recalled._core is computed._core
    instants = np.linspace(computed.start - 1e-3, 0.03, 977)
    for first, second, third in zip(
        _trajectory_values(computed, instants),
        _trajectory_values(recalled, instants),
        _trajectory_values(again, instants),
        strict=True,
    ):
        np.testing.assert_array_equal(first, second)
        np.testing.assert_array_equal(first, third)


def test_a_plant_changed_in_one_bit_misses_the_memo():
    plant = _stage()
    _clear_plant_memos()
    first = mrff.state_trajectory(plant, _move())
    A = np.array(plant.A)
    A[1, 0] = np.nextafter(A[1, 0], 0.0)  # one ulp
    changed = control.ss(A, plant.B, plant.C, plant.D)
    second = mrff.state_trajectory(changed, _move())
    assert len(trajectory_module._CORES) == 2
    assert second._core is not first._core
    design = mrff.MultirateFeedforward(plant, T_u=T_U)
    other = mrff.MultirateFeedforward(changed, T_u=T_U)
    assert other.B is not design.B
    assert len(multirate_module._DESIGNS) == 2
    # and each is its own plant's uncached result
    _clear_plant_memos()
    np.testing.assert_array_equal(mrff.MultirateFeedforward(changed, T_u=T_U).B, other.B)
    np.testing.assert_array_equal(
        mrff.state_trajectory(changed, _move())(np.linspace(0, 0.02, 101)),
        second(np.linspace(0, 0.02, 101)),
    )


def test_options_are_part_of_the_key():
    plant = _stage()
    _clear_plant_memos()
    mrff.state_trajectory(plant, _move())
    mrff.state_trajectory(plant, _move(), rtol=1e-9)
    assert len(trajectory_module._CORES) == 2
    mrff.MultirateFeedforward(plant, T_u=T_U)
    mrff.MultirateFeedforward(plant, T_u=T_U, indices=(2, 2))
    mrff.MultirateFeedforward(plant, T_u=2 * T_U)
    assert len(multirate_module._DESIGNS) == 3


@pytest.mark.parametrize("indices", [None, (2, 2), (3, 1)])
def test_recalled_design_is_bitwise_the_computed_one(indices):
    plant = _stage()
    _clear_plant_memos()
    computed = mrff.MultirateFeedforward(plant, T_u=T_U, indices=indices)
    recalled = mrff.MultirateFeedforward(plant, T_u=T_U, indices=indices)
    for name in ("A", "B", "_row_scale", "_column_scale", "_slots"):
        np.testing.assert_array_equal(getattr(computed, name), getattr(recalled, name))
        assert not getattr(recalled, name).flags.writeable
    for first, second in zip(computed._lu, recalled._lu, strict=True):
        np.testing.assert_array_equal(first, second)
        assert not second.flags.writeable
    assert computed.condition_number == recalled.condition_number
    assert computed.indices == recalled.indices
    trajectory = mrff.state_trajectory(plant, _move())
    np.testing.assert_array_equal(
        computed.input(trajectory, duration=0.02).values,
        recalled.input(trajectory, duration=0.02).values,
    )


def test_admissible_indices_recalled_equal_computed():
    plant = _stage()
    _clear_plant_memos()
    computed = mrff.admissible_indices(plant, T_u=T_U)
    recalled = mrff.admissible_indices(plant, T_u=T_U)
    assert isinstance(recalled, mrff.multirate.IndexChoices)
    assert computed == recalled
    recalled.clear()  # the caller's list is its own
    assert mrff.admissible_indices(plant, T_u=T_U) == computed


def test_cached_core_arrays_are_read_only():
    _clear_plant_memos()
    core = mrff.state_trajectory(_with_zeros(), _move())._core
    for value in (core.J, core.G1, core.X_slow, core.fast, core.orders):
        assert not value.flags.writeable


def test_a_refused_plant_raises_on_every_call():
    A = np.diag([-1.0, -2.0, -3.0])
    B = np.array([[1.0], [1.0], [0.0]])  # the mode at -3 is not reached
    C = np.array([[1.0, 1.0, 1.0]])
    plant = (A, B, C)
    reference = mrff.point_to_point([1.0], 1.0)
    for _ in range(2):
        with pytest.raises(UnsupportedPlantError, match="uncontrollable mode"):
            mrff.state_trajectory(plant, reference)
        with pytest.raises(UnsupportedPlantError, match="not controllable"):
            mrff.MultirateFeedforward(plant, T_u=T_U)
    for _ in range(2):
        with pytest.raises(InadmissibleIndicesError, match="sum to"):
            mrff.MultirateFeedforward(_stage(), T_u=T_U, indices=(2, 1))


def test_an_ill_conditioned_design_warns_on_every_call():
    plant = _stage()
    _clear_plant_memos()
    for _ in range(2):
        with pytest.warns(IllConditionedWarning, match="condition number"):
            mrff.MultirateFeedforward(plant, T_u=T_U, indices=(0, 4))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mrff.MultirateFeedforward(plant, T_u=T_U)  # (2, 2): no warning, recalled or not


def test_the_memo_is_bounded_and_least_recently_used():
    memo = staircase.Memo(3)
    for key in "abcd":
        memo.put(key, key.upper())
    assert len(memo) == 3 and memo.get("a") is None
    assert memo.get("b") == "B"  # now the most recent
    memo.put("e", "E")
    assert memo.get("c") is None and memo.get("b") == "B"


def test_content_key_tells_every_bit():
    a = np.array([[1.0, 0.0]])
    assert staircase.content_key(a) == staircase.content_key(a.copy())
    assert staircase.content_key(a) != staircase.content_key(np.array([[1.0, -0.0]]))
    assert staircase.content_key(a) != staircase.content_key(a.T)  # the shape counts
    assert staircase.content_key(np.asfortranarray(a.T @ a)) == staircase.content_key(a.T @ a)


def test_uncontrollable_modes_recalled_are_read_only_and_equal():
    staircase._MODES.clear()
    A = np.diag([-1.0, -2.0, -3.0])
    B = np.array([[1.0], [1.0], [0.0]])
    first = staircase.uncontrollable_modes(A, B, rtol=1e-10)
    second = staircase.uncontrollable_modes(A, B, rtol=1e-10)
    np.testing.assert_array_equal(first, [-3.0])
    assert second is first and not first.flags.writeable


def test_as_plant_copy_matches_control_ss():
    plant = _stage()
    copy = as_plant(plant)
    built = control.ss(
        plant.A,
        plant.B,
        plant.C,
        plant.D,
        inputs=plant.input_labels,
        outputs=plant.output_labels,
        states=plant.state_labels,
        name=plant.name,
    )
    assert copy.__dict__.keys() == built.__dict__.keys()
    for key, value in built.__dict__.items():
        if key in ("updfcn", "outfcn"):
            continue
        mine = copy.__dict__[key]
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(mine, value)
            assert not np.shares_memory(mine, plant.__dict__[key])
        else:
            assert mine == value, key
    assert copy.input_index is not plant.input_index
    x, u = np.arange(4.0), np.array([1.0, -2.0])
    np.testing.assert_array_equal(copy.dynamics(0.0, x, u), built.dynamics(0.0, x, u))
    np.testing.assert_array_equal(copy.output(0.0, x, u), built.output(0.0, x, u))
    copy.A[0, 0] = 5.0  # the copy's own functions follow its own matrices
    np.testing.assert_array_equal(copy.dynamics(0.0, x, u), copy.A @ x + copy.B @ u)
    assert plant.A[0, 0] == 0.0
    times = np.linspace(0.0, 0.01, 11)
    np.testing.assert_array_equal(
        control.input_output_response(as_plant(plant), times, np.ones((2, 11))).outputs,
        control.input_output_response(built, times, np.ones((2, 11))).outputs,
    )


def test_as_plant_keeps_its_errors_for_python_control_plants():
    plant = _stage()
    with pytest.raises(mrff.errors.DimensionError, match="2 names given"):
        as_plant(plant, states=["a", "b"])
    with pytest.raises(mrff.errors.ParameterError, match="repeated names"):
        as_plant(plant, inputs=["f", "f"])
    with pytest.raises(mrff.errors.ContinuousTimeError):
        as_plant(control.ss(plant.A, plant.B, plant.C, plant.D, 0.1))
    renamed = as_plant(plant, inputs=["a", "b"], name="other")
    assert renamed.input_labels == ["a", "b"] and renamed.name == "other"
    assert renamed.input_index == {"a": 0, "b": 1}


def _taylor_order_by_order(reference, piece, tau):
    result = np.zeros((piece.size, reference.degree + 1, reference.n_outputs))
    for order in range(reference.degree + 1):
        result[:, order] = reference._pieces(piece, tau, order) / math.factorial(order)
    return result


def test_taylor_coefficients_are_bitwise_those_order_by_order():
    rng = np.random.default_rng(20261216)
    references = [_move(), mrff.point_to_point([3.0, -1.0, 2.0], 1.5, order=15)]
    for _ in range(30):
        pieces, degree, outputs = rng.integers(1, 6), rng.integers(0, 12), rng.integers(1, 4)
        breakpoints = np.cumsum(rng.uniform(0.01, 2.0, pieces + 1))
        shape = (degree + 1, pieces, outputs)
        coefficients = rng.standard_normal(shape) * 10.0 ** rng.uniform(-3, 3, shape)
        references.append(mrff.Reference(breakpoints, coefficients))
    for reference in references:
        piece = rng.integers(0, reference.breakpoints.size - 1, 40)
        tau = rng.uniform(0.0, 1.0, 40)
        tau[:5] = [0.0, 0.25, 0.5, 0.75, 1.0]
        expected = _taylor_order_by_order(reference, piece, tau)
        np.testing.assert_array_equal(reference._taylor(piece, tau), expected)
        recalled = reference._taylor(piece, tau)
        np.testing.assert_array_equal(recalled, expected)
        assert not recalled.flags.writeable


def test_tracking_errors_recalled_equal_the_reference_values():
    plant, reference = _stage(), _move()
    design = mrff.MultirateFeedforward(plant, T_u=T_U)
    result = mrff.simulate(
        plant, design.input(mrff.state_trajectory(plant, reference), duration=0.02)
    )
    first = mrff.tracking_errors(result, reference)
    second = mrff.tracking_errors(result, reference)
    errors = np.abs(reference(result.times) - result.outputs)
    for errors_of in (first, second):
        np.testing.assert_array_equal(errors_of.sample, errors.max(axis=0))
        np.testing.assert_array_equal(
            errors_of.frame, errors[:: result.samples_per_frame].max(axis=0)
        )
    recalled = reference._values_at(result.times)
    assert not recalled.flags.writeable
    np.testing.assert_array_equal(recalled, reference(result.times))


def test_direct_svd_agrees_with_numpy():
    rng = np.random.default_rng(7)
    for _ in range(200):
        rows, columns = rng.integers(1, 9, 2)
        matrix = rng.standard_normal((rows, columns)) * 10.0 ** rng.uniform(-6, 6, (rows, columns))
        expected = np.linalg.svd(matrix, compute_uv=False)
        scale = np.finfo(float).eps * 64 * expected[0]
        np.testing.assert_allclose(staircase.svd(matrix, compute_uv=False), expected, atol=scale)
        for full in (True, False):
            U, s, Vt = staircase.svd(matrix, full_matrices=full)
            k = s.size
            np.testing.assert_allclose((U[:, :k] * s) @ Vt[:k], matrix, atol=scale)
        assert staircase.norm2(matrix) == pytest.approx(np.linalg.norm(matrix, 2), rel=1e-13)


# ---- the checked python-control plants (mrff.plant._CHECKED_PLANTS) ----------------------
def _signal_for(plant):
    rng = np.random.default_rng(4)
    values = rng.standard_normal((40, plant.ninputs))
    return mrff.FeedforwardSignal.from_array(values, T_u=T_U, input_names=plant.input_labels)


def test_a_plant_changed_in_place_is_checked_anew():
    """A plant passed again is recalled only while it holds the same bits: a changed
    entry, a NaN, new names or a discrete timebase set in place are seen at the next call."""
    from mrff.errors import ContinuousTimeError, DimensionError, NonFiniteError

    plant = _stage()
    first = as_plant(plant)
    assert as_plant(plant).A.tobytes() == first.A.tobytes()
    plant.A[1, 0] = np.nextafter(plant.A[1, 0], 0.0)  # one bit
    changed = as_plant(plant)
    assert changed.A[1, 0] == plant.A[1, 0] != first.A[1, 0]
    np.testing.assert_array_equal(plant_matrices(plant)[0], plant.A)
    plant.set_states(["s1", "s2", "s3", "s4"])
    assert as_plant(plant).state_labels == ["s1", "s2", "s3", "s4"]
    assert mrff.simulate(plant, _signal_for(plant)).state_names == ("s1", "s2", "s3", "s4")
    plant.set_inputs(["f", "f"])  # python-control keeps one name for two inputs
    for _ in range(2):
        with pytest.raises(DimensionError, match="inputs"):
            as_plant(plant)
    plant.set_inputs(["f1", "f2"])
    as_plant(plant)
    plant.B[0, 0] = np.nan
    for call in (as_plant, plant_matrices, lambda p: mrff.simulate(p, _signal_for(p))):
        with pytest.raises(NonFiniteError):
            call(plant)
    plant.B[0, 0] = 0.0
    as_plant(plant)
    plant.dt = 1e-3
    for _ in range(2):
        with pytest.raises(ContinuousTimeError):
            as_plant(plant)


def test_recalled_plants_give_arrays_of_their_own():
    """The matrices handed out for a recalled plant are fresh, writable copies: writing to
    one changes neither the record nor the next call's result, nor the user's plant."""
    plant = _stage()
    original = plant.A.copy()
    first = as_plant(plant)
    first.A[:] = 7.0
    matrices = plant_matrices(plant)
    matrices[0][:] = 3.0
    second = as_plant(plant)
    np.testing.assert_array_equal(second.A, original)
    np.testing.assert_array_equal(plant.A, original)
    assert second.A.flags.writeable and not np.shares_memory(second.A, plant.A)


def test_the_checked_plants_are_bounded_weak_and_cleared():
    """At most _CHECKED_PLANTS_KEPT plants are remembered, a plant's record goes with the
    plant (a new object at the same address is not taken for it), an equal but distinct
    plant is checked on its own, and clear_memos forgets them all."""
    import gc

    from mrff import plant as plant_module

    memo = plant_module._CHECKED_PLANTS
    plants = [_stage() for _ in range(plant_module._CHECKED_PLANTS_KEPT + 5)]
    for plant in plants:
        as_plant(plant)
    assert len(memo) == plant_module._CHECKED_PLANTS_KEPT
    last = plants[-1]
    assert memo.get(last) is not None
    assert memo.get(_stage()) is None  # same content, another object
    del plants, plant
    gc.collect()
    assert memo.get(last) is not None
    staircase.clear_memos()
    assert len(memo) == 0 and memo.get(last) is None
    # names or a name given explicitly are checked each call and not remembered
    renamed = as_plant(last, name="renamed")
    assert renamed.name == "renamed" and memo.get(last) is None


def test_the_polynomial_part_is_kept_with_the_reference():
    """x_d of the same plant and move again shares the read-only coefficients of its
    polynomial part (kept with the reference); a new reference computes them afresh (the
    same values), another plant gets its own."""
    import pickle

    plant, move = _stage(), _move()
    first = mrff.state_trajectory(plant, move)
    second = mrff.state_trajectory(plant, move)
    assert second._poly.c is first._poly.c and not first._poly.c.flags.writeable
    fresh = mrff.state_trajectory(plant, pickle.loads(pickle.dumps(move)))
    assert fresh._poly.c is not first._poly.c
    np.testing.assert_array_equal(fresh._poly.c, first._poly.c)
    # outputs in other units (y = 2 C x): the same move needs half the states
    scaled = control.ss(plant.A, plant.B, 2.0 * plant.C, plant.D, outputs=plant.output_labels)
    other = mrff.state_trajectory(scaled, move)
    assert other._poly.c is not first._poly.c
    instants = np.linspace(move.start, move.end, 7)
    np.testing.assert_allclose(other(instants), first(instants) / 2.0, rtol=1e-13, atol=0.0)
