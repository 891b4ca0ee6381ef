"""x_d is one number at every break point: left and right limits agree on modal beams.

Lightly damped collocated beams (modes spread over three decades; collocated, so minimum phase,
with zeros near the imaginary axis) with n = 30, 60 and 100 states. At the end of a piece the
left limit comes from the pieces' polynomials and the right from the held steady state
plus the decaying homogeneous part; they must meet to round-off of ``max|x_d|``.

``PYTHONPATH=src python tests/test_state_trajectory_continuity.py`` prints the jumps.
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import control
import numpy as np
import pytest

import mrff
from mrff.plant import same_realization

# the target (10): the jump at a piece end within 1e-13 of max|x_d| up to n = 100;
# the round-off bound is a few eps times ||X_eta|| |eta| (about 150 max|x_d| here)
JUMP_LIMIT = 1e-13


def modal_beam(n: int, *, inputs: int = 1, zeta: float = 0.02, seed: int = 0):
    """A collocated modal beam: ``n / 2`` modes at 10..1e4 rad/s, ``C = B^T`` in modal
    position/velocity coordinates (minimum phase), ``inputs`` actuators."""
    modes = n // 2
    frequencies = np.geomspace(10.0, 1e4, modes)
    gains = np.random.default_rng(seed).uniform(0.5, 1.5, (modes, inputs))
    A = np.zeros((n, n))
    B = np.zeros((n, inputs))
    C = np.zeros((inputs, n))
    for i, w in enumerate(frequencies):
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -(w**2)
        A[2 * i + 1, 2 * i + 1] = -2.0 * zeta * w
        B[2 * i + 1] = gains[i]
        C[:, 2 * i] = gains[i]
    return control.ss(A, B, C, np.zeros((inputs, inputs)))


def beam_trajectory(n: int, inputs: int = 1):
    plant = modal_beam(n, inputs=inputs)
    moves = [mrff.point_to_point(1e-3, 0.02, order=9)]
    if inputs == 2:
        moves.append(mrff.point_to_point(-5e-4, 0.013, order=9, t0=0.004))
    reference = mrff.Reference.stack(moves)
    # zeros at |Re z| ~ 0.3 rad/s against ||A|| ~ 1e8: below the default axis_rtol
    return mrff.state_trajectory(plant, reference, axis_rtol=1e-12)


def jumps(xd) -> np.ndarray:
    """``max_i |x_i(t_b-) - x_i(t_b)| / max|x_d|`` at every break point of the reference."""
    breakpoints = np.asarray(xd.reference.breakpoints)
    grid = np.linspace(xd.start, breakpoints[-1] + 0.05, 4001)
    scale = np.abs(xd(grid)).max()
    left, right = xd(np.nextafter(breakpoints, -np.inf)), xd(breakpoints)
    return np.abs(left - right).max(axis=1) / scale


@pytest.mark.parametrize(("n", "inputs"), [(30, 1), (60, 1), (100, 1)])
def test_left_and_right_limits_agree_at_every_break_point(n, inputs):
    xd = beam_trajectory(n, inputs)
    assert np.all(jumps(xd) <= JUMP_LIMIT), jumps(xd)
    # and C x_d = y_d there (a jump could hide in the unobserved states only)
    t = np.concatenate([xd.reference.breakpoints, np.linspace(0.0, 0.04, 401)])
    C = np.asarray(xd.plant.C)
    assert np.abs(xd(t) @ C.T - xd.reference(t)).max() <= 1e-12 * 1e-3


@pytest.mark.slow
def test_beam_against_the_50_digit_solution():
    """n = 30: x_d against mpmath (the zero dynamics solved mode by mode at 50 digits)."""
    sys.path.insert(0, str(Path(__file__).parent))
    from test_state_trajectory_exact import mp_state_trajectory

    xd = beam_trajectory(30)
    end = xd.reference.end
    t = np.array([0.3 * end, np.nextafter(end, -np.inf), end, 1.5 * end])
    expected, _ = mp_state_trajectory(xd, t)
    scale = np.abs(xd(np.linspace(0.0, 0.04, 2001))).max()
    # round-off of ||X_eta|| |eta| ~ 150 max|x_d| over ~500 sub-interval steps
    assert np.abs(xd(t) - expected).max() <= 1e-11 * scale


def test_state_trajectory_pickles_with_read_only_flags():
    plant = mrff.models.NonCollocatedStage().plant()
    xd = mrff.state_trajectory(plant, mrff.point_to_point(1e-4, 0.02))
    again = pickle.loads(pickle.dumps(xd))
    t = np.linspace(xd.start - 0.01, 0.05, 301)
    np.testing.assert_array_equal(again(t), xd(t))
    np.testing.assert_array_equal(again(t, derivative=1), xd(t, derivative=1))
    np.testing.assert_array_equal(again.input(t), xd.input(t))
    assert same_realization(again.plant, xd.plant)
    assert again.plant.input_labels == xd.plant.input_labels
    for array in (again.zeros, again.orders, again.reference.breakpoints):
        assert not array.flags.writeable
    assert again.preactuation == xd.preactuation


if __name__ == "__main__":
    for size in (30, 60, 100):
        print(f"n = {size:3d}: largest jump / max|x_d| = {jumps(beam_trajectory(size)).max():.2e}")
