"""Mechanics shared by the stage models: mass-spring-damper systems in state space."""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg

from mrff._validate import finite_array, finite_result, string_sequence
from mrff.errors import DimensionError, MRFFTypeError, ParameterError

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

    Parameters
    ----------
    mass, damping, stiffness : array_like of shape (k, k)
        ``M`` (symmetric positive definite), ``D`` and ``K`` in SI units.
    input_matrix : array_like of shape (k, m)
        ``B_in``: generalized forces of the ``m`` inputs.
    output_matrix : array_like of shape (p, k)
        ``C_out``: the ``p`` measured combinations of the coordinates.
    coordinates, inputs, outputs : sequence of str
        ``k``, ``m`` and ``p`` names; the states are ``q`` and ``"d" + q`` per coordinate.
    name : str, optional

    Returns
    -------
    control.StateSpace
        ``2 k`` states, ``m`` inputs, ``p`` outputs, no feedthrough.

    Raises
    ------
    MRFFTypeError
        For non-numeric matrices or names that are not strings.
    DimensionError
        For matrices or name lists whose sizes do not fit together.
    NonFiniteError
        For NaN or infinite entries, or a model whose matrices overflow.
    ParameterError
        If ``M`` is not symmetric positive definite.
    """
    mass, damping, stiffness, input_matrix, output_matrix = _checked_matrices(
        mass, damping, stiffness, input_matrix, output_matrix
    )
    coordinates = list(string_sequence(coordinates, "coordinates", count=mass.shape[0]))
    inputs = list(string_sequence(inputs, "inputs", count=input_matrix.shape[1]))
    outputs = list(string_sequence(outputs, "outputs", count=output_matrix.shape[0]))
    if name is not None and not isinstance(name, str):
        raise MRFFTypeError(f"name must be a string or None, got {type(name).__name__}")
    k = mass.shape[0]
    try:
        factor = scipy.linalg.cho_factor(mass)
    except np.linalg.LinAlgError as exc:
        raise ParameterError(
            "mass must be a positive definite mass matrix, but its Cholesky factorization "
            "fails (numerically indefinite); check the masses and inertias, and that no "
            "parameter is of an extreme size"
        ) from exc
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
    for matrix, label in ((A, "A"), (B, "B")):
        finite_result(
            matrix,
            f"the state space matrix {label} of M q'' + D q' + K q = B_in u",
            advice="M is nearly singular or a parameter is of an extreme size",
        )
    states = [label for coordinate in coordinates for label in (coordinate, "d" + coordinate)]
    return control.ss(A, B, C, 0.0, inputs=inputs, outputs=outputs, states=states, name=name)


def second_order(gain: float, omega: float, zeta: float, *, inputs, outputs, name):
    """``gain omega^2 / (s^2 + 2 zeta omega s + omega^2)`` in position/velocity states."""
    omega_squared = omega * omega  # a float product overflows to inf, ** would raise
    A = np.array([[0.0, 1.0], [-omega_squared, -2.0 * zeta * omega]])
    B = np.array([[0.0], [gain * omega_squared]])
    finite_result(
        np.hstack([A, B]),
        f"the second-order model {name}",
        advice="a stage parameter is of an extreme size; use SI values of plausible size",
    )
    C = np.array([[1.0, 0.0]])
    return control.ss(A, B, C, 0.0, inputs=inputs, outputs=outputs, states=["q", "dq"], name=name)


def _checked_matrices(mass, damping, stiffness, input_matrix, output_matrix):
    """The five matrices as finite 2-D float arrays whose shapes fit ``(k, k)``, ``(k, m)``,
    ``(p, k)``; ``mass`` symmetric."""
    mass = finite_array(mass, "mass", ndim=2)
    k = mass.shape[0]
    if k == 0 or mass.shape != (k, k):
        raise DimensionError(f"mass must be a non-empty square matrix, got shape {mass.shape}")
    damping = finite_array(damping, "damping", ndim=2)
    stiffness = finite_array(stiffness, "stiffness", ndim=2)
    for matrix, label in ((damping, "damping"), (stiffness, "stiffness")):
        if matrix.shape != (k, k):
            raise DimensionError(
                f"{label} has shape {matrix.shape} but should be ({k}, {k}) like mass"
            )
    input_matrix = finite_array(input_matrix, "input_matrix", ndim=2)
    if input_matrix.shape[0] != k or input_matrix.shape[1] == 0:
        raise DimensionError(
            f"input_matrix has shape {input_matrix.shape} but should be ({k}, m), m >= 1"
        )
    output_matrix = finite_array(output_matrix, "output_matrix", ndim=2)
    if output_matrix.shape[1] != k or output_matrix.shape[0] == 0:
        raise DimensionError(
            f"output_matrix has shape {output_matrix.shape} but should be (p, {k}), p >= 1"
        )
    scale = np.max(np.abs(mass))
    # symmetric to round-off: the Cholesky factorization reads only one triangle
    if np.max(np.abs(mass - mass.T)) > 1e-12 * scale:
        raise ParameterError(f"mass must be a symmetric matrix, got {mass.tolist()}")
    return mass, damping, stiffness, input_matrix, output_matrix
