"""A 6-DOF rigid-body fine stage on air bearings: eqs. (50)-(52) generalized to six axes."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import control
import numpy as np

from mrff._validate import finite_array, finite_result, finite_scalar
from mrff.errors import DimensionError, ParameterError
from mrff.models._mechanics import mass_spring_damper_plant, second_order

__all__ = ["SixDofStage"]

COORDINATES = ("x", "y", "z", "theta_x", "theta_y", "theta_z")
INPUTS = ("f_x", "f_y", "f_z", "tau_x", "tau_y", "tau_z")
OUTPUTS = ("x_m", "y_m", "z_m", "theta_x", "theta_y", "theta_z")

# Relative tolerance for the symmetry of the inertia tensor (its entries are ~0.1 kg m^2).
_SYMMETRY_RTOL = 1e-9


def skew(vector: np.ndarray) -> np.ndarray:
    """The cross-product matrix ``[r]x`` of a 3-vector: ``skew(r) @ v == np.cross(r, v)``."""
    r_x, r_y, r_z = vector
    return np.array([[0.0, -r_z, r_y], [r_z, 0.0, -r_x], [-r_y, r_x, 0.0]])


def _as_tuple(value, name: str, shape: tuple[int, ...]) -> tuple:
    array = finite_array(value, name)
    if array.shape != shape:
        raise DimensionError(f"{name} must have shape {shape}, got shape {array.shape}")
    return tuple(map(tuple, array.tolist())) if array.ndim == 2 else tuple(array.tolist())


@dataclass(frozen=True)
class SixDofStage:
    """A rigid fine stage floating in six DOF on air bearings and a gravity canceller, SI.

    The body frame is fixed at the centre of rotation (CoR) and aligned with the world axes
    at rest. The coordinates are the CoR's small displacement ``d = (x, y, z)`` and the
    small rotation ``theta = (theta_x, theta_y, theta_z)``; a body point at offset ``r``
    from the CoR then moves by ``d + theta x r`` (linearized kinematics).

    Attributes
    ----------
    mass : float
        Mass ``M`` of the fine stage, kg.
    inertia : tuple of shape ``(3, 3)``
        Inertia tensor ``J_g`` about the centre of gravity (CoG) in body axes, kg m^2:
        symmetric, positive definite, and a rigid body's (each principal moment at most the
        sum of the other two). Table I's ``J_gy`` is its ``(y, y)`` entry.
    cog : tuple of shape ``(3,)``
        Offset ``r_g`` of the CoG from the CoR, m. Its ``z`` entry is eq. (51)'s ``L_g2``.
    stiffness : tuple of shape ``(6,)``
        Support stiffnesses ``k_x, k_y, k_z`` (N/m) and ``k_thetax, k_thetay, k_thetaz``
        (N m/rad) of the bearings about the CoR, gravity not included.
    damping : tuple of shape ``(6,)``
        Support viscosities ``c_x, c_y, c_z`` (N/(m/s)) and ``c_thetax, c_thetay,
        c_thetaz`` (N m/(rad/s)) about the CoR.
    force_points : tuple of shape ``(3, 3)``
        Row ``i`` is the offset ``r_fi`` from the CoR of the (resultant) actuation point of
        the force ``f_i`` along axis ``i`` (``i = x, y, z``), m. The entry along axis ``i``
        itself has no effect. The ``z`` entry of the first row is eq. (51)'s ``L_fx``.
    sensor_points : tuple of shape ``(3, 3)``
        Row ``i`` is the offset ``r_mi`` from the CoR of the point whose displacement
        along axis ``i`` is measured, m. The ``z`` entry of the first row is eq. (52)'s
        ``L_m``. The angles are measured directly (they are the same at every point).
    g : float
        Gravitational acceleration, m/s^2.

    Notes
    -----
    With ``q = (d, theta)`` and ``u = (f_x, f_y, f_z, tau_x, tau_y, tau_z)``, where the
    forces act at ``force_points`` and the torques are pure couples, Lagrange's equations
    linearized about rest give ``M q'' + D q' + K q = B_in u``, ``y = C_out q`` with::

        M     = [[M I,    -M S_g                      ],
                 [M S_g,   J_g + M (|r_g|^2 I - r_g r_g^T)]]    S_g = [r_g]x
        D     = diag(damping)
        K     = diag(stiffness) - M g r_gz diag(0, 0, 0, 1, 1, 0)
        B_in  = [[I, 0], [F, I]],     F[:, i] = r_fi x e_i
        C_out = [[I, P], [0, I]],     P[i, :] = (r_mi x e_i)^T

    The CoG moves by ``d + theta x r_g = d - S_g theta``, which gives the coupling blocks
    ``-M S_g`` (eq. (50)'s ``M_x2 L_g2``) and the parallel-axis theorem in the rotation
    block (eq. (51)'s ``M_x2 L_g2^2 + J_thetay``). The force ``f_i e_i`` at ``r_fi`` adds
    the torque ``r_fi x e_i f_i`` (eq. (51)'s ``f_x L_fx``), and the ``i``-th displacement
    at ``r_mi`` is ``e_i . (d + theta x r_mi) = d_i + (r_mi x e_i) . theta`` (eq. (52)).

    The gravity canceller carries the weight ``M g`` along the vertical through the CoG at
    the height of the CoR, so the stage is in equilibrium at rest; tilting lifts the CoG by
    ``-r_gz (theta_x^2 + theta_y^2) / 2`` relative to the support, which is the
    ``-M_x2 L_g2 g`` term of eq. (51) on both tilt axes.

    ``B_in`` and ``C_out`` are unit block-triangular, hence invertible, so the plant has
    vector relative degree ``(2, ..., 2)``, its decoupling matrix ``C_out M^-1 B_in`` is
    invertible and it has no invariant zeros: perfect tracking of all six outputs is
    possible. The default values are near Table I; the products of inertia and the
    offsets in ``x`` and ``y`` are made up, of plausible size, to couple all axes.

    Examples
    --------
    >>> stage = SixDofStage()
    >>> plant = stage.plant()
    >>> plant.nstates, plant.ninputs, plant.noutputs
    (12, 6, 6)
    """

    mass: float = 5.4
    inertia: tuple = ((0.08, 0.002, -0.001), (0.002, 0.10, 0.003), (-0.001, 0.003, 0.15))
    cog: tuple = (0.004, -0.003, -0.051)
    stiffness: tuple = (5000.0, 5000.0, 8000.0, 1200.0, 1200.0, 800.0)
    damping: tuple = (200.0, 200.0, 300.0, 1.6, 1.6, 1.2)
    force_points: tuple = ((0.0, 0.002, -0.0026), (0.003, 0.0, -0.004), (0.006, -0.004, 0.0))
    sensor_points: tuple = ((0.0, 0.02, -0.028), (0.03, 0.0, -0.025), (0.01, -0.02, 0.0))
    g: float = 9.80665

    def __post_init__(self) -> None:
        shapes = {
            "inertia": (3, 3),
            "cog": (3,),
            "stiffness": (6,),
            "damping": (6,),
            "force_points": (3, 3),
            "sensor_points": (3, 3),
        }
        for field in fields(self):
            value = getattr(self, field.name)
            if field.name in shapes:
                # stored as nested tuples so that the stage stays hashable and immutable
                object.__setattr__(
                    self, field.name, _as_tuple(value, field.name, shapes[field.name])
                )
            else:
                object.__setattr__(self, field.name, finite_scalar(value, field.name))
        if self.mass <= 0.0:
            raise ParameterError(f"mass must be positive, got {self.mass} kg")
        self._check_inertia()
        for axis, value in zip(COORDINATES, self.stiffness, strict=True):
            if value <= 0.0:
                raise ParameterError(
                    f"stiffness of axis {axis} must be positive, got {value}; an air-bearing "
                    "stage needs some support stiffness on every axis"
                )
        for axis, value in zip(COORDINATES, self.damping, strict=True):
            if value < 0.0:
                raise ParameterError(f"damping of axis {axis} must be non-negative, got {value}")
        for axis, value in zip(COORDINATES[3:5], np.diag(self.stiffness_matrix)[3:5], strict=True):
            if value <= 0.0:
                raise ParameterError(
                    f"tilt stiffness of {axis} with gravity, k - M g r_gz = {value:g} N m/rad, "
                    "is not positive: gravity makes the tilt unstable; increase the stiffness "
                    "or lower the CoG (cog[2])"
                )
        self._check_representable()

    def _check_representable(self) -> None:
        """The matrices of the mass-matrix form must be finite and ``M`` numerically positive
        definite (it is in exact arithmetic: its Schur complement is the inertia)."""
        for label in ("mass_matrix", "stiffness_matrix", "input_matrix", "output_matrix"):
            finite_result(
                getattr(self, label),
                f"the {label} of the stage",
                advice="a parameter is of an extreme size; give SI values of plausible size",
            )
        try:
            np.linalg.cholesky(self.mass_matrix)
        except np.linalg.LinAlgError as exc:
            raise ParameterError(
                f"the mass matrix about the CoR is not numerically positive definite: mass = "
                f"{self.mass:g} kg and cog = {self.cog} m swamp the inertia "
                f"(largest principal moment {np.linalg.eigvalsh(np.array(self.inertia))[-1]:g} "
                "kg m^2) in double precision; give values of plausible relative size"
            ) from exc

    def _check_inertia(self) -> None:
        inertia = np.array(self.inertia)
        scale = np.max(np.abs(inertia))
        if not np.allclose(inertia, inertia.T, rtol=0.0, atol=_SYMMETRY_RTOL * scale):
            raise ParameterError(f"inertia must be symmetric, got {self.inertia}")
        principal = np.linalg.eigvalsh(inertia)
        if principal[0] <= 0.0:
            raise ParameterError(
                f"inertia must be positive definite, got principal moments {principal} kg m^2"
            )
        # A rigid body's principal moments satisfy J_1 + J_2 >= J_3 (largest).
        if principal[0] + principal[1] < principal[2] * (1.0 - _SYMMETRY_RTOL):
            raise ParameterError(
                f"inertia is not that of a rigid body: principal moments {principal} kg m^2 "
                "violate J_1 + J_2 >= J_3"
            )

    # ---- the matrices of the mass-matrix form ---------------------------------------
    @property
    def mass_matrix(self) -> np.ndarray:
        """``M`` of shape ``(6, 6)`` about the CoR (kg, kg m, kg m^2), symmetric positive
        definite."""
        r_g = np.array(self.cog)
        S_g = skew(r_g)
        rotation = np.array(self.inertia) + self.mass * (r_g @ r_g * np.eye(3) - np.outer(r_g, r_g))
        return np.block([[self.mass * np.eye(3), -self.mass * S_g], [self.mass * S_g, rotation]])

    @property
    def damping_matrix(self) -> np.ndarray:
        """``D = diag(damping)`` of shape ``(6, 6)``."""
        return np.diag(self.damping)

    @property
    def stiffness_matrix(self) -> np.ndarray:
        """``K`` of shape ``(6, 6)``: the supports and the gravity term ``-M g r_gz`` on both
        tilts (eq. (51))."""
        gravity = -self.mass * self.g * self.cog[2] * np.array([0, 0, 0, 1.0, 1.0, 0])
        return np.diag(np.array(self.stiffness) + gravity)

    @property
    def input_matrix(self) -> np.ndarray:
        """``B_in`` of shape ``(6, 6)``: generalized forces of ``u`` at the CoR."""
        torques = np.column_stack(
            [
                np.cross(point, axis)
                for point, axis in zip(self.force_points, np.eye(3), strict=True)
            ]
        )
        return np.block([[np.eye(3), np.zeros((3, 3))], [torques, np.eye(3)]])

    @property
    def output_matrix(self) -> np.ndarray:
        """``C_out`` of shape ``(6, 6)``: measured displacements and angles from ``q``."""
        lever_arms = np.vstack(
            [
                np.cross(point, axis)
                for point, axis in zip(self.sensor_points, np.eye(3), strict=True)
            ]
        )
        return np.block([[np.eye(3), lever_arms], [np.zeros((3, 3)), np.eye(3)]])

    # ---- models -----------------------------------------------------------------
    def plant(self) -> control.StateSpace:
        """The 12-state MIMO model in physical coordinates.

        States ``x, dx, y, dy, z, dz, theta_x, dtheta_x, ...`` of the CoR (m, m/s, rad,
        rad/s); inputs ``f_x, f_y, f_z`` (N) and ``tau_x, tau_y, tau_z`` (N m); outputs
        ``x_m, y_m, z_m`` (m) and ``theta_x, theta_y, theta_z`` (rad). Built from the
        mass-matrix form of the class notes, the generalization of eqs. (50)-(52).
        """
        return mass_spring_damper_plant(
            self.mass_matrix,
            self.damping_matrix,
            self.stiffness_matrix,
            self.input_matrix,
            self.output_matrix,
            coordinates=list(COORDINATES),
            inputs=list(INPUTS),
            outputs=list(OUTPUTS),
            name="six_dof_stage",
        )

    def siso_nominal(self) -> tuple[control.StateSpace, ...]:
        """Second-order single-axis models ``1 / (M_ii s^2 + D_ii s + K_ii)``, one per axis.

        Axis ``i`` is modelled with the other five locked and the offsets of actuators and
        sensors ignored: input ``i`` to output ``i``, the model of the decoupled SISO
        method (the ``"decoupled"`` kind of :meth:`TwoDofStage.siso_nominal`).

        Returns
        -------
        tuple of 6 control.StateSpace
            In the order of the outputs, each with states ``q, dq`` and named ``G2_<output>``.
        """
        M, D, K = self.mass_matrix, self.damping_matrix, self.stiffness_matrix
        models = []
        for axis, (input_name, output_name) in enumerate(zip(INPUTS, OUTPUTS, strict=True)):
            omega = math.sqrt(K[axis, axis] / M[axis, axis])
            models.append(
                second_order(
                    1.0 / K[axis, axis],
                    omega,
                    D[axis, axis] / (2.0 * M[axis, axis] * omega),
                    inputs=[input_name],
                    outputs=[output_name],
                    name=f"G2_{output_name}",
                )
            )
        return tuple(models)
