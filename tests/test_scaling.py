"""Scale-invariant decisions and the plants of issue 10 (mrff.numerics.staircase balancing).

Run ``PYTHONPATH=src:tests python tests/test_scaling.py`` to print the measured numbers of
each example plant (C x_d - y_d and the frame error of an independent simulation, both
relative to the stroke, and cond of the lifted B).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import mrff
from conftest import assert_same_roots
from mrff.errors import IllConditionedWarning, UnsupportedPlantError
from mrff.numerics.staircase import balance, check_plant, svd_core

EPS = np.finfo(float).eps
STROKE = 1.0


# ---- plants built for the tests ---------------------------------------------------------
def hdd_modal():
    """HDD-like seek model in a modal realization: rigid body plus six resonances
    3.1..16 kHz; states in tracks (1 track = 1e-7 m) and m/s, input in A, output in tracks,
    so the entries span ~1e-7 .. 1e17 (A[i+1, i] = -w^2 * pitch, B in m/s^2/A, C 1/pitch)."""
    pitch, gain = 1e-7, 1.2e3
    freqs = np.array([3.1e3, 4.6e3, 6.9e3, 9.3e3, 12.4e3, 16.0e3])
    zetas = np.array([0.02, 0.015, 0.03, 0.01, 0.02, 0.015])
    residues = np.array([0.3, -0.2, 0.15, -0.1, 0.05, 0.02])
    n = 2 + 2 * freqs.size
    A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    A[0, 1] = 1.0 / pitch  # position in tracks, velocity in m/s
    B[1, 0] = gain
    C[0, 0] = 1.0
    for i, (f, zeta, residue) in enumerate(zip(freqs, zetas, residues, strict=True)):
        w, k = 2 * np.pi * f, 2 + 2 * i
        A[k, k + 1] = 1.0 / pitch
        A[k + 1, k] = -(w**2) * pitch
        A[k + 1, k + 1] = -2 * zeta * w
        B[k + 1, 0] = gain * residue * 1e10  # modal participation in um/s^2 per nA-style units
        C[0, k] = 1e-10
    return A, B, C


def companion(poles, zeros):
    """Controllable companion form of prod(s + z) / prod(s + p)."""
    denominator, numerator = np.poly(-np.asarray(poles)), np.poly(-np.asarray(zeros))
    n = len(poles)
    A = np.zeros((n, n))
    A[np.arange(n - 1), np.arange(1, n)] = 1.0
    A[-1] = -denominator[1:][::-1]
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    C = np.zeros((1, n))
    C[0, : numerator.size] = numerator[::-1] * denominator[-1] / numerator[-1]  # unit DC gain
    return A, B, C


def lag_chain(poles=(1.0, 1e2, 1e4, 1e6)):
    """Unit-DC-gain first-order lags in series: x_i' = p_i (x_{i-1} - x_i)."""
    n = len(poles)
    A = np.diag(-np.asarray(poles, float))
    A[np.arange(1, n), np.arange(n - 1)] = poles[1:]
    B = np.zeros((n, 1))
    B[0, 0] = poles[0]
    C = np.zeros((1, n))
    C[0, -1] = 1.0
    return A, B, C


def non_decouplable():
    """G = [[0, 1/s], [1/s^3, 1/s^2]], det G = -1/s^4, det(C B) = 0 (issue 10)."""
    A = np.array([[0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0]], float)
    B = np.array([[0, 1], [0, 0], [0, 1], [1, 0]], float)
    return A, B, np.eye(2, 4)


def first_order_2x2():
    """A 2x2 first-order process model (n = m): time constants 20 s and 35 s, coupled."""
    A = np.diag([-1 / 20.0, -1 / 35.0])
    B = np.array([[0.8 / 20, 0.2 / 20], [0.3 / 35, 1.1 / 35]])
    C = np.array([[1.0, 0.5], [0.0, 2.0]])
    return A, B, C


COMPANION = companion([0.1, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5], [1e-2, 3.0, 300.0, 1e4 / 1.1])

#: name -> (plant, reference, T_u)
EXAMPLES = {
    "hdd modal": (hdd_modal(), mrff.point_to_point(STROKE, 2e-3, order=5), 5e-5),
    "companion 0.1..1e5": (COMPANION, mrff.point_to_point(STROKE, 200.0, order=9), 1e-3),
    "lag chain 1..1e6": (lag_chain(), mrff.point_to_point(STROKE, 10.0, order=9), 1e-4),
    "non-decouplable 2x2": (
        non_decouplable(),
        mrff.point_to_point([STROKE, -STROKE], 1.0, order=9),
        1e-2,
    ),
    "first-order 2x2 (n = m)": (
        first_order_2x2(),
        mrff.point_to_point([STROKE, STROKE], 50.0, order=3),
        0.5,
    ),
}


def _measure(plant, reference, T_u):
    """C x_d - y_d and the frame error of an independent simulation (expm ZOH and a plain
    loop), both relative to the stroke, and cond of the lifted B."""
    A, B, C = plant
    xd = mrff.state_trajectory(plant, reference)
    t = np.linspace(reference.start, reference.end + 0.2 * (reference.end - reference.start), 4001)
    output_error = np.abs(xd(t) @ C.T - reference(t)).max() / STROKE
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)
        design = mrff.MultirateFeedforward(plant, T_u=T_u)
        signal = design.input(xd, duration=1.2 * (reference.end - reference.start))
    n, m = B.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = A * T_u, B * T_u
    exponential = scipy.linalg.expm(augmented)
    Phi, Gamma = exponential[:n, :n], exponential[:n, n:]
    values = np.asarray(signal.values)
    x = np.zeros(n)
    N = design.samples_per_frame
    frame_states = []
    for k in range(values.shape[0]):
        x = Phi @ x + Gamma @ values[k]
        if (k + 1) % N == 0:
            frame_states.append(x)
    instants = signal.start + N * T_u * np.arange(1, len(frame_states) + 1)
    outputs = np.array(frame_states) @ C.T
    worst = float(np.abs(outputs - reference(instants)).max())
    return output_error, worst / STROKE, design.condition_number


@pytest.mark.parametrize("name", list(EXAMPLES))
def test_issue_10_plants_are_accepted_and_exact(name):
    plant, reference, T_u = EXAMPLES[name]
    output_error, frame_error, condition = _measure(plant, reference, T_u)
    assert output_error <= 1e-12
    if condition <= 1e10:
        assert frame_error <= 1e-10, (frame_error, condition)


def test_hdd_entries_span_many_decades():
    A, B, C = hdd_modal()
    entries = np.abs(np.concatenate([A.ravel(), B.ravel(), C.ravel()]))
    entries = entries[entries > 0]
    assert entries.max() / entries.min() > 1e20


# ---- scale invariance ---------------------------------------------------------------------
def _rescaled(plant, seed):
    """A diagonal state similarity with factors 1e-8..1e8 and input/output scalings."""
    A, B, C = plant
    rng = np.random.default_rng(seed)
    n, m = B.shape
    T = 10.0 ** rng.uniform(-8, 8, n)
    inputs = 10.0 ** rng.uniform(-4, 4, m)
    outputs = 10.0 ** rng.uniform(-4, 4, C.shape[0])
    return (
        (
            T[:, None] * A / T[None, :],
            T[:, None] * B * inputs[None, :],
            outputs[:, None] * C / T[None, :],
        ),
        T,
        inputs,
        outputs,
    )


SCALED_PLANTS = {name: EXAMPLES[name][0] for name in EXAMPLES}


def _decisions(plant, T_u):
    """Every structural decision mrff takes on a plant: derivative orders, the number of
    zeros, the admissible multirate indices (controllability of each lifted pair)."""
    A, B, C = plant
    D = np.zeros((C.shape[0], B.shape[1]))
    check_plant(A, B, C, D, rtol=1e-10)  # accepted (raises otherwise)
    core = svd_core(A, B, C, rtol=1e-10)
    indices = [choice.indices for choice in mrff.admissible_indices(plant, T_u=T_u)]
    return core, indices


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("name", list(SCALED_PLANTS))
def test_decisions_do_not_depend_on_scaling(name, seed):
    plant = SCALED_PLANTS[name]
    T_u = EXAMPLES[name][2]
    scaled, *_ = _rescaled(plant, seed)
    original, original_indices = _decisions(plant, T_u)
    rescaled, rescaled_indices = _decisions(scaled, T_u)
    np.testing.assert_array_equal(original.orders, rescaled.orders)
    assert original.J.shape == rescaled.J.shape  # the same number of zeros
    # the admissible set is a controllability decision (scale-invariant); their ranking
    # by cond(lifted B) is in the user's units and may legitimately differ
    assert sorted(original_indices) == sorted(rescaled_indices)
    if original.J.size:
        # eigenvalues of J: both computed from balanced plants, each accurate to about
        # eps * cond(zero) * ||J_b||; 1e-6 leaves room for cond(zero) up to ~1e7
        assert_same_roots(np.linalg.eigvals(rescaled.J), np.linalg.eigvals(original.J), rtol=1e-6)


@pytest.mark.parametrize("seed", range(2))
@pytest.mark.parametrize("name", list(SCALED_PLANTS))
def test_x_d_maps_with_the_scaling(name, seed):
    """x_d of the rescaled plant (x' = T x, y' = diag(outputs) y, for the reference scaled
    likewise) is T x_d, state by state."""
    plant = SCALED_PLANTS[name]
    scaled, T, _inputs, outputs = _rescaled(plant, seed)
    reference = EXAMPLES[name][1]
    xd = mrff.state_trajectory(plant, reference)
    scaled_reference = mrff.Reference(
        breakpoints=reference.breakpoints,
        coefficients=np.asarray(reference.coefficients) * outputs[None, None, :],
    )
    xs = mrff.state_trajectory(scaled, scaled_reference)
    t = np.linspace(reference.start, reference.end, 301)
    # compared in the balanced coordinates of the original plant (x = D x_b), where both
    # computations take place: the error bound there is eps * cond(J_b) (the zero
    # dynamics, solved on every piece) times a constant for the staircase and the
    # polynomial parts (n^2 * degree^2 ~ 1e4), relative to the largest balanced state
    state_scale = balance(*plant).state_scale
    actual, expected = xs(t) / T[None, :] / state_scale, xd(t) / state_scale
    core = svd_core(*plant, rtol=1e-10)
    conditioning = 1.0
    if core.J.size:
        conditioning = np.linalg.cond(scipy.linalg.matrix_balance(core.J, permute=False)[0])
    bound = 1e4 * EPS * max(conditioning, 1.0) * np.abs(expected).max()
    assert np.abs(actual - expected).max() <= bound, (np.abs(actual - expected).max(), bound)


def _assert_close_per_state(actual, expected, relative):
    """Each state within ``relative`` of its own largest value (states differ in units)."""
    for column in range(expected.shape[1]):
        scale = max(np.abs(expected[:, column]).max(), 1e-300)
        error = np.abs(actual[:, column] - expected[:, column]).max()
        assert error <= relative * scale, (column, error / scale)


@pytest.mark.parametrize("seed", range(4))
def test_uncontrollable_stays_refused_under_scaling(seed):
    A = np.diag([-1.0, -2.0, -3.0])
    B = np.array([[1.0], [1.0], [0.0]])
    C = np.ones((1, 3))
    scaled, *_ = _rescaled((A, B, C), seed)
    for plant in ((A, B, C), scaled):
        with pytest.raises(UnsupportedPlantError, match="uncontrollable"):
            check_plant(*plant, np.zeros((1, 1)), rtol=1e-10)
        with pytest.raises(UnsupportedPlantError, match="not controllable"):
            mrff.admissible_indices(plant, T_u=1e-2)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("name", list(SCALED_PLANTS))
def test_balancing_is_equivariant(name, seed):
    plant = SCALED_PLANTS[name]
    scaled, *_ = _rescaled(plant, seed)
    first, second = balance(*plant), balance(*scaled)
    # the continuous optimal exponents move exactly with the rescaling; each entry of a
    # balanced matrix carries two rounded exponents (each rounding error <= 1/2 octave),
    # so the two balanced plants agree entry by entry to within 2 octaves
    for a, b in ((first.A, second.A), (first.B, second.B), (first.C, second.C)):
        nonzero = a != 0
        ratio = np.abs(b[nonzero] / a[nonzero])
        assert np.all(np.abs(np.log2(ratio)) <= 2.0 + 1e-6), np.abs(np.log2(ratio)).max()


@pytest.mark.parametrize("seed", range(3))
def test_zeros_do_not_depend_on_scaling(seed):
    plant = COMPANION
    scaled, *_ = _rescaled(plant, seed)
    assert_same_roots(mrff.invariant_zeros(scaled), mrff.invariant_zeros(plant), rtol=1e-7)
    assert_same_roots(mrff.invariant_zeros(plant), [-1e-2, -3.0, -300.0, -1e4 / 1.1], rtol=1e-7)


# ---- the non-decouplable plant against a symbolic solution ------------------------------
def test_non_decouplable_x_d_matches_sympy():
    sympy = pytest.importorskip("sympy")
    plant = non_decouplable()
    reference = mrff.point_to_point([STROKE, -STROKE], 1.0, order=9)
    xd = mrff.state_trajectory(plant, reference)
    # differential algebra in sympy: x1' = u2, x2' = x3, x3' = x4 + u2, x4' = u1,
    # y = (x1, x2): solve the state equations for x and u given y
    t = sympy.Symbol("t")
    y1, y2 = sympy.Function("y1")(t), sympy.Function("y2")(t)
    x3, x4, _u1, u2 = sympy.symbols("x3 x4 u1 u2")
    equations = [
        sympy.Eq(sympy.diff(y1, t), u2),
        sympy.Eq(sympy.diff(y2, t), x3),
        sympy.Eq(sympy.diff(x3 if False else sympy.diff(y2, t), t), x4 + u2),
    ]
    solution = sympy.solve(equations, [u2, x3, x4], dict=True)[0]
    states = [y1, y2, solution[x3], solution[x4]]
    # the reference's first piece as exact rationals
    breakpoints = np.asarray(reference.breakpoints)
    coefficients = np.asarray(reference.coefficients)  # (degree + 1, pieces, m), highest first
    times = np.linspace(breakpoints[0], breakpoints[1], 41)[1:-1]
    tau = t - sympy.nsimplify(breakpoints[0])
    polynomials = [
        sum(
            sympy.nsimplify(float(c)) * tau**power
            for power, c in enumerate(coefficients[::-1, 0, i])
        )
        for i in range(2)
    ]
    exact = [
        sympy.lambdify(t, state.subs({y1: polynomials[0], y2: polynomials[1]}).doit(), "mpmath")
        for state in states
    ]
    expected = np.array([[float(f(sympy.nsimplify(float(s)))) for f in exact] for s in times])
    # bound: round-off of a degree-9 polynomial and its derivatives, relative to their size
    _assert_close_per_state(xd(times), expected, 1e3 * EPS)
    assert_same_roots(mrff.invariant_zeros(plant), [], rtol=1e-9)


# ---- n = m --------------------------------------------------------------------------------
def test_n_equals_m_through_the_pipeline():
    plant = first_order_2x2()
    _A, _B, C = plant
    reference = mrff.point_to_point([STROKE, STROKE], 50.0, order=3)
    xd = mrff.state_trajectory(plant, reference)
    t = np.linspace(0.0, 60.0, 301)
    np.testing.assert_allclose(xd(t), np.linalg.solve(C, reference(t).T).T, rtol=0, atol=1e-14)
    first = mrff.admissible_indices(plant, T_u=0.5)[0]
    assert first.indices == (1, 1)
    design = mrff.MultirateFeedforward(plant, T_u=0.5)
    assert design.indices == (1, 1) and design.T_f == design.T_u
    _output, frame_error, _condition = _measure(plant, reference, 0.5)
    assert frame_error <= 1e-12


if __name__ == "__main__":
    for name, (plant, reference, T_u) in EXAMPLES.items():
        try:
            output_error, frame_error, condition = _measure(plant, reference, T_u)
        except UnsupportedPlantError as error:
            print(f"{name:26s} refused: {error}")
            continue
        print(
            f"{name:26s} |C x_d - y_d|/stroke = {output_error:.1e}   frame error/stroke = "
            f"{frame_error:.1e}   cond(lifted B) = {condition:.2e}"
        )
