"""Mechanics shared by the stage models: mass-spring-damper systems in state space."""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg

__all__ = ["mass_spring_damper_plant", "second_order"]


def mass_spring_damper_plant(
    mass: np.ndarray,
    damping: np.ndarray,
    stiffness: np.ndarray,
    input_matrix: np.ndarray,
    output_matrix: np.ndarray,
    *,
    coordinates: list[str],
    inputs: list[str],
    outputs: list[str],
    name: str | None = None,
) -> control.StateSpace:
    """State space model of ``M q'' + D q' + K q = B_in u``, ``y = C_out q``.

    The states are ``(q_1, dq_1, q_2, dq_2, ...)``: each coordinate followed by its rate.
    ``M^-1`` is never formed: ``M X = [K, D, B_in]`` is solved once (Cholesky, M is SPD).
    """
    k = mass.shape[0]
    factor = scipy.linalg.cho_factor(mass)
    solved = scipy.linalg.cho_solve(factor, np.hstack([stiffness, damping, input_matrix]))
    minus_stiffness, minus_damping = -solved[:, :k], -solved[:, k : 2 * k]
    gain = solved[:, 2 * k :]
    n = 2 * k
    A = np.zeros((n, n))
    B = np.zeros((n, input_matrix.shape[1]))
    C = np.zeros((output_matrix.shape[0], n))
    positions, rates = np.arange(0, n, 2), np.arange(1, n, 2)
    A[positions, rates] = 1.0
    A[np.ix_(rates, positions)] = minus_stiffness
    A[np.ix_(rates, rates)] = minus_damping
    B[rates] = gain
    C[:, positions] = output_matrix
    states = [label for coordinate in coordinates for label in (coordinate, "d" + coordinate)]
    return control.ss(A, B, C, 0.0, inputs=inputs, outputs=outputs, states=states, name=name)


def second_order(gain: float, omega: float, zeta: float, *, inputs, outputs, name):
    """``gain omega^2 / (s^2 + 2 zeta omega s + omega^2)`` in position/velocity states."""
    A = np.array([[0.0, 1.0], [-(omega**2), -2.0 * zeta * omega]])
    B = np.array([[0.0], [gain * omega**2]])
    C = np.array([[1.0, 0.0]])
    return control.ss(A, B, C, 0.0, inputs=inputs, outputs=outputs, states=["q", "dq"], name=name)
