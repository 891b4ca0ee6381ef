"""x_d against a 50-digit mpmath solution of the zero dynamics, and perfect tracking.

The reference solution takes the float core of the descriptor split (``xi' = J xi + G1 y``,
``x_d = X_slow xi + sum_k P_k y^(k)``) as exact data and solves it independently of
mrff's evaluation: mode by mode (eigenvectors of ``J`` at 50 digits), piece by piece in
closed form, ``int_0^tau e^{lambda (tau - s)} s^j ds = j! tau^(j+1) phi_{j+1}(lambda tau)``,
stable modes forward from rest, anti-stable ones backward from the final steady state.
The plants cover stable, unstable, slow (``|z| L << 1``) and fast (``|z| L >> 1``) zeros,
SISO and 2x2, single- and multi-piece references.
"""

from __future__ import annotations

import math

import control
import mpmath as mp
import numpy as np
import pytest
import scipy.interpolate

import mrff
from mrff.plant import plant_matrices

DIGITS = 50


def _phi(order: int, z):
    """``phi_k(z) = sum_i z^i / (i + k)!``: series for small ``|z|``, closed form else."""
    if abs(z) < 0.5:
        total, term, i = mp.mpf(0), mp.mpf(1) / mp.factorial(order), 0
        while abs(term) > mp.mpf(10) ** (-DIGITS - 5) * abs(total) or i < 3:
            total += term
            i += 1
            term = term * z / (i + order)
        return total
    head = sum(z**i / mp.factorial(i) for i in range(order))
    return (mp.exp(z) - head) / z**order


def _forced(rate, coefficients, tau):
    """``int_0^tau e^{rate (tau - s)} sum_j c_j s^j ds``."""
    return sum(
        c * mp.factorial(j) * tau ** (j + 1) * _phi(j + 1, rate * tau)
        for j, c in enumerate(coefficients)
    )


def _about_right_end(coefficients, width):
    """Coefficients of ``p(width - r)`` in powers of ``r``."""
    d = len(coefficients) - 1
    return [
        (-1) ** j
        * sum(coefficients[q] * math.comb(q, j) * width ** (q - j) for q in range(j, d + 1))
        for j in range(d + 1)
    ]


def mp_state_trajectory(xd, t):
    """``x_d(t)`` and ``x_d'(t)`` (shape ``(len(t), n)``) from ``xd``'s core at 50 digits,
    with the same truncated preactuation (the initial steady state before ``xd.start``)."""
    core, reference = xd._core, xd.reference
    with mp.workdps(DIGITS):
        k, m = core.G1.shape
        breaks = [mp.mpf(float(b)) for b in reference.breakpoints]
        pieces = len(breaks) - 1
        # y on piece j, output i, lowest power first in t - t_j: from the reference's
        # normalized Bernstein coefficients (its exact data), converted at 50 digits
        bernstein = np.asarray(reference.bernstein)
        d = bernstein.shape[0] - 1
        y = [
            [
                [
                    mp.binomial(d, q)
                    * sum(
                        (-1) ** (q - r) * mp.binomial(q, r) * mp.mpf(float(bernstein[r, j, i]))
                        for r in range(q + 1)
                    )
                    / (breaks[j + 1] - breaks[j]) ** q
                    for q in range(d + 1)
                ]
                for i in range(m)
            ]
            for j in range(pieces)
        ]
        y0 = [mp.mpf(float(v)) for v in reference.initial_value]
        y1 = [mp.mpf(float(v)) for v in reference.final_value]
        fast = [mp.matrix(block.tolist()) for block in core.fast]
        if k:
            eigenvalues, right = mp.eig(mp.matrix(core.J.tolist()))
            G = mp.inverse(right) * mp.matrix(core.G1.tolist())
            X = mp.matrix(core.X_slow.tolist()) * right
        modes = []
        for a in range(k):
            rate = eigenvalues[a]
            g = [
                [sum(G[a, i] * y[j][i][q] for i in range(m)) for q in range(d + 1)]
                for j in range(pieces)
            ]
            g0 = sum(G[a, i] * y0[i] for i in range(m))
            g1 = sum(G[a, i] * y1[i] for i in range(m))
            at = [None] * (pieces + 1)  # the mode at the break points
            if mp.re(rate) < 0:
                at[0] = -g0 / rate
                for j in range(pieces):
                    width = breaks[j + 1] - breaks[j]
                    at[j + 1] = mp.exp(rate * width) * at[j] + _forced(rate, g[j], width)
            else:
                at[pieces] = -g1 / rate
                for j in range(pieces - 1, -1, -1):
                    width = breaks[j + 1] - breaks[j]
                    at[j] = mp.exp(-rate * width) * at[j + 1] - _forced(
                        -rate, _about_right_end(g[j], width), width
                    )
            modes.append((rate, g, g0, g1, at))
        values, derivatives = [], []
        for instant in np.asarray(t, dtype=float):
            s = mp.mpf(float(instant))
            if instant < xd.start:
                s = breaks[0] - 1  # truncated preactuation: the initial steady state
            if s < breaks[0] or s >= breaks[-1]:
                held = y0 if s < breaks[0] else y1
                ders = [held] + [[mp.mpf(0)] * m for _ in range(len(fast))]
                j = None
            else:
                j = max(i for i in range(pieces) if breaks[i] <= s)
                u = s - breaks[j]
                ders = [
                    [
                        sum(
                            y[j][i][q]
                            * mp.factorial(q)
                            / mp.factorial(q - order)
                            * u ** (q - order)
                            for q in range(order, d + 1)
                        )
                        for i in range(m)
                    ]
                    for order in range(len(fast) + 1)
                ]
            x = sum(
                (fast[o] * mp.matrix(ders[o]) for o in range(len(fast))),
                mp.matrix(len(core.fast[0]), 1),
            )
            dx = sum(
                (fast[o] * mp.matrix(ders[o + 1]) for o in range(len(fast))),
                mp.matrix(len(core.fast[0]), 1),
            )
            if k:
                w, dw = mp.matrix(k, 1), mp.matrix(k, 1)
                for a, (rate, g, g0, g1, at) in enumerate(modes):
                    stable = mp.re(rate) < 0
                    if j is None and s < breaks[0]:
                        sigma = breaks[0] - s
                        w[a] = (
                            -g0 / rate
                            if stable
                            else (
                                mp.exp(-rate * sigma) * at[0] - sigma * _phi(1, -rate * sigma) * g0
                            )
                        )
                        now = g0
                    elif j is None:
                        tau = s - breaks[-1]
                        w[a] = (
                            mp.exp(rate * tau) * at[-1] + tau * _phi(1, rate * tau) * g1
                            if stable
                            else -g1 / rate
                        )
                        now = g1
                    else:
                        width = breaks[j + 1] - breaks[j]
                        if stable:
                            tau = s - breaks[j]
                            w[a] = mp.exp(rate * tau) * at[j] + _forced(rate, g[j], tau)
                        else:
                            sigma = breaks[j + 1] - s
                            w[a] = mp.exp(-rate * sigma) * at[j + 1] - _forced(
                                -rate, _about_right_end(g[j], width), sigma
                            )
                        now = sum(g[j][q] * (s - breaks[j]) ** q for q in range(d + 1))
                    dw[a] = rate * w[a] + now
                x += X * w
                dx += X * dw
            values.append([float(mp.re(v)) for v in x])
            derivatives.append([float(mp.re(v)) for v in dx])
    return np.array(values), np.array(derivatives)


# ---- plants and references -------------------------------------------------------------
def siso(numerator, poles):
    return control.ss(control.tf(numerator, np.poly(poles)))


def two_by_two():
    """n = 4, invariant zeros -73.47 and +53.47 rad/s."""
    A = np.diag([-20.0, -50.0, -80.0, -120.0])
    A[0, 1], A[2, 3] = 10.0, 15.0
    B = np.array([[0.0, 1.0], [1.0, 0.0], [1.0, 1.0], [0.5, -1.0]])
    C = np.array([[1.0, 1.0, 0.0, 0.5], [0.0, 1.0, 1.0, -1.0]])
    return control.ss(A, B, C, 0.0)


def multi_piece(values, times):
    """A C^3 SISO reference through ``values`` at ``times`` (rest at the ends), degree 7."""
    derivatives = [
        [v, 0.0, 0.0, 0.0] if i in (0, len(values) - 1) else [v, 0.3 * v, 0.0, 0.0]
        for i, v in enumerate(values)
    ]
    return mrff.Reference.from_ppoly(scipy.interpolate.BPoly.from_derivatives(times, derivatives))


STAGE = mrff.models.NonCollocatedStage()
CASES = {
    # name: (plant, reference, zeros expected, method)
    "2x2, zeros -73.5/+53.5, order 9": (
        two_by_two(),
        mrff.point_to_point([1e-4, -5e-5], 0.02, order=9),
        [-73.471, 53.471],
    ),
    "2x2, slow against a 2 ms move": (
        two_by_two(),
        mrff.point_to_point([1e-4, -5e-5], 0.002, order=9),
        [-73.471, 53.471],
    ),
    "2x2, fast against a 1 s move, two pieces": (
        two_by_two(),
        mrff.Reference.stack(
            [mrff.point_to_point(1e-4, 1.0, order=9), mrff.point_to_point(-5e-5, 0.6, order=9)]
        ),
        [-73.471, 53.471],
    ),
    "non-collocated stage SISO": (STAGE.plant(), mrff.point_to_point(1e-4, 0.02), [-289.1, 177.4]),
    "non-collocated stage two-axis": (
        STAGE.plant_two_axis(),
        mrff.point_to_point([1e-4, 1e-4], 0.02),
        [-290.8, -193.9, 136.4, 178.1],
    ),
    "slow zeros -0.3/+0.1, order 9": (
        siso([1.0, 0.2, -0.03], [-1, -2, -4, -6]),
        mrff.point_to_point(1.0, 1.0, order=9),
        [-0.3, 0.1],
    ),
    "slow stable zeros -0.05/-0.2, order 9": (
        siso([1.0, 0.25, 0.01], [-1, -2, -4, -6]),
        mrff.point_to_point(1.0, 1.0, order=9),
        [-0.2, -0.05],
    ),
    # balanced: in python-control's realization one state is a 1e3-fold cancellation of
    # others, so its own relative error is 1e3 round-offs of the reference itself
    "fast zeros -3000/+2000": (
        mrff.balanced_realization(siso([1.0, 1000.0, -6e6], [-1000, -2000, -2500, -4000])).plant,
        mrff.point_to_point(1e-4, 0.02),
        [-3000.0, 2000.0],
    ),
    # one slow (|z| L = 1) and two fast zeros: the speed split (ordered Schur form, Sylvester), the
    # slow one on the sub-interval grid, the fast ones in closed form
    "mixed slow -50 and fast -3000/+2000": (
        mrff.balanced_realization(
            siso(np.poly([-3000.0, 2000.0, -50.0]), [-1000, -2000, -2500, -4000, -100])
        ).plant,
        mrff.point_to_point(1e-4, 0.02),
        [-3000.0, 2000.0, -50.0],
    ),
    "unstable complex zeros, multi-piece": (
        siso([1.0, -1.0, 10.0], [-1, -2, -4, -6]),
        multi_piece([0.0, 0.4, 0.9, 1.0], [0.0, 0.3, 0.7, 1.2]),
        [0.5 + 3.1225j, 0.5 - 3.1225j],
    ),
    "stable zeros -3/-5, multi-piece": (
        siso([1.0, 8.0, 15.0], [-1, -2, -4, -6]),
        multi_piece([0.0, 0.4, 0.9, 1.0], [0.0, 0.3, 0.7, 1.2]),
        [-5.0, -3.0],
    ),
}
IDS = list(CASES)


def _instants(xd, count=36):
    """Spread over the preactuation, the move and the settling, plus the break points and
    frame instants t0 + i T_f (integer i) of a 200 us x 2 frame."""
    reference = xd.reference
    span = reference.end - reference.start
    frames = reference.start + np.arange(-3, 8) * (span / 10)
    return np.concatenate(
        [
            np.linspace(xd.start, reference.end + 0.5 * span, count),
            reference.breakpoints,
            frames,
            np.nextafter(reference.breakpoints, np.inf),
            np.nextafter(reference.breakpoints, -np.inf),
        ]
    )


METHOD_CASES = [
    pytest.param(name, method, id=f"{name}-{method}")
    for name in IDS
    for method in ("svd", "canonical")
    if method == "svd" or CASES[name][0].ninputs == 1  # the canonical method is SISO
]


@pytest.mark.parametrize(("name", "method"), METHOD_CASES)
def test_matches_the_high_precision_solution(name, method):
    plant, reference, zeros = CASES[name]
    xd = mrff.state_trajectory(plant, reference, method=method)
    np.testing.assert_allclose(np.sort_complex(xd.zeros), np.sort_complex(zeros), rtol=1e-3)
    t = _instants(xd)
    x, dx = xd(t), xd(t, derivative=1)
    expected, expected_derivative = mp_state_trajectory(xd, t)
    # per state (units differ): round-off relative to that state's excursion
    scale = np.abs(expected).max(axis=0)
    np.testing.assert_array_less(np.abs(x - expected), np.broadcast_to(1e-12 * scale, x.shape))
    scale = np.abs(expected_derivative).max(axis=0)
    np.testing.assert_array_less(
        np.abs(dx - expected_derivative), np.broadcast_to(1e-12 * scale, dx.shape)
    )


@pytest.mark.parametrize("name", IDS)
def test_output_and_range_of_B_to_round_off(name):
    plant, reference, _ = CASES[name]
    xd = mrff.state_trajectory(plant, reference)
    A, B, C, _ = plant_matrices(plant)
    t = np.concatenate([_instants(xd, 2001), xd._poly.x])  # also every sub-interval start
    x, dx = xd(t), xd(t, derivative=1)
    stroke = np.abs(reference(t)).max()
    assert np.abs(x @ C.T - reference(t)).max() <= 1e-12 * stroke
    projector = np.eye(len(A)) - B @ np.linalg.pinv(B)
    scale = np.abs(dx).max() + np.abs(x @ A.T).max()
    assert np.abs((dx - x @ A.T) @ projector.T).max() <= 1e-12 * scale


@pytest.mark.parametrize(
    "name", [name for name in IDS if mrff.state_trajectory(*CASES[name][:2])._poly.x.size > 2]
)
def test_continuous_to_round_off_at_every_internal_break(name):
    """x_d is one piecewise polynomial on a grid finer than the reference's: its pieces
    join to round-off (one ulp in t moves x_d by about x_d' ulp)."""
    plant, reference, _ = CASES[name]
    xd = mrff.state_trajectory(plant, reference)
    grid = xd._poly.x[1:-1]
    jump = np.abs(xd(np.nextafter(grid, -np.inf)) - xd(grid))
    scale = np.abs(xd(np.linspace(reference.start, reference.end, 501))).max(axis=0)
    np.testing.assert_array_less(jump, np.broadcast_to(1e-12 * scale, jump.shape))


@pytest.mark.parametrize("plant", [STAGE.plant(), STAGE.plant_two_axis()], ids=["SISO", "2x2"])
def test_non_collocated_stage_tracks_perfectly_at_frame_instants(plant):
    """The whole pipeline: x_d with preactuation, multirate feedforward at T_u = 200 us,
    exact simulation: the output error at frame instants is round-off."""
    stroke = 1e-4
    reference = mrff.point_to_point([stroke] * plant.noutputs, 0.02)
    xd = mrff.state_trajectory(plant, reference)
    assert xd.preactuation > 0.0
    ff = mrff.MultirateFeedforward(plant, T_u=200e-6)
    result = mrff.simulate(plant, ff.input(xd, duration=0.04))
    errors = mrff.tracking_errors(result, reference)
    assert np.all(errors.frame <= 1e-12 * stroke), errors.frame / stroke
    # and not a vacuous bound: between frames the error is far larger
    assert np.all(errors.sample > 1e3 * errors.frame)
