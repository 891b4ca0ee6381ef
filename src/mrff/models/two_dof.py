"""The paper's 2-DOF fine stage: translation x and pitch theta_y, eqs. (50)-(52), Table I."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import control
import numpy as np
import scipy.linalg

from mrff._validate import finite_result, finite_scalar, one_of
from mrff.errors import ParameterError
from mrff.models._mechanics import mass_spring_damper_plant, second_order

__all__ = ["TwoDofStage", "mass_spring_damper_plant"]

SISO_NOMINAL_KINDS = ("decoupled", "dominant")


@dataclass(frozen=True)
class TwoDofStage:
    """The 2-DOF fine stage of the paper (translation ``x``, pitch ``theta_y``), Table I, SI.

    Attributes
    ----------
    M_x1 : float
        Mass of the planar air bearing and air gyro, kg.
    C_x1 : float
        Viscosity in the ``x_g1`` motion, N/(m/s).
    K_x1 : float
        Spring coefficient in the ``x_g1`` motion, N/m.
    M_x2 : float
        Mass of the fine stage, kg.
    J_thetay : float
        Moment of inertia of the fine stage, kg m^2 (Table I's ``J_gy``).
    C_thetay : float
        Viscosity in the ``theta_y`` motion, N m/(rad/s) (Table I's ``C_gy``).
    K_thetay : float
        Spring coefficient in the ``theta_y`` motion, N m/rad (Table I's ``K_gy``).
    L_m : float
        Distance from the centre of rotation to the measurement point of ``x_m``, m.
    L_g2 : float
        Distance from the centre of rotation to the centre of gravity, m.
    L_fx : float
        Distance from the centre of rotation to the actuation point, m.
    g : float
        Gravitational acceleration, m/s^2.

    Notes
    -----
    With ``q = (x_g1, theta_y)`` and ``u = (f_x, tau_y)``, eqs. (50)-(51) read
    ``M q'' + D q' + K q = B_in u`` with::

        M    = [[M_x1 + M_x2, M_x2 L_g2], [M_x2 L_g2, M_x2 L_g2^2 + J_thetay]]
        D    = diag(C_x1, C_thetay)
        K    = diag(K_x1, K_thetay - M_x2 L_g2 g)      (gravity term of (51))
        B_in = [[1, 0], [L_fx, 1]]

    and eq. (52) gives ``y = (x_m, theta_y) = C_out q`` with ``C_out = [[1, L_m], [0, 1]]``.
    """

    M_x1: float = 0.077
    C_x1: float = 200.0
    K_x1: float = 5000.0
    M_x2: float = 5.3
    J_thetay: float = 0.10
    C_thetay: float = 1.6
    K_thetay: float = 1200.0
    L_m: float = -0.028
    L_g2: float = -0.051
    L_fx: float = -0.0026
    g: float = 9.80665

    def __post_init__(self) -> None:
        for field in fields(self):
            object.__setattr__(
                self, field.name, finite_scalar(getattr(self, field.name), field.name)
            )
        for name in ("M_x1", "M_x2", "J_thetay", "K_x1", "K_thetay"):
            value = getattr(self, name)
            if value <= 0.0:
                raise ParameterError(f"{name} must be positive, got {value}")
        for name in ("C_x1", "C_thetay", "g"):
            value = getattr(self, name)
            if value < 0.0:
                raise ParameterError(f"{name} must be non-negative, got {value}")
        if self.pitch_stiffness <= 0.0:
            raise ParameterError(
                f"K_thetay - M_x2 L_g2 g = {self.pitch_stiffness:g} N m/rad is not positive: "
                "gravity makes the pitch unstable; increase K_thetay"
            )
        for label in ("mass_matrix", "stiffness_matrix", "input_matrix", "output_matrix"):
            finite_result(
                getattr(self, label),
                f"the {label} of the stage",
                advice="a parameter is of an extreme size; give SI values of plausible size",
            )

    # ---- the matrices of the mass-matrix form ---------------------------------------
    @property
    def pitch_stiffness(self) -> float:
        """``K_thetay - M_x2 L_g2 g``: the pitch stiffness with the gravity term of (51)."""
        return self.K_thetay - self.M_x2 * self.L_g2 * self.g

    @property
    def mass_matrix(self) -> np.ndarray:
        coupling = self.M_x2 * self.L_g2
        return np.array(
            [
                [self.M_x1 + self.M_x2, coupling],
                [coupling, self.M_x2 * self.L_g2**2 + self.J_thetay],
            ]
        )

    @property
    def damping_matrix(self) -> np.ndarray:
        return np.diag([self.C_x1, self.C_thetay])

    @property
    def stiffness_matrix(self) -> np.ndarray:
        return np.diag([self.K_x1, self.pitch_stiffness])

    @property
    def input_matrix(self) -> np.ndarray:
        return np.array([[1.0, 0.0], [self.L_fx, 1.0]])

    @property
    def output_matrix(self) -> np.ndarray:
        return np.array([[1.0, self.L_m], [0.0, 1.0]])

    # ---- models -----------------------------------------------------------------
    def plant(self) -> control.StateSpace:
        """The 4-state MIMO model G_4 of eqs. (50)-(52) in physical coordinates.

        States ``x_g1, dx_g1, theta_y, dtheta_y`` (m, m/s, rad, rad/s); inputs ``f_x``
        (N) and ``tau_y`` (N m); outputs ``x_m`` (m) and ``theta_y`` (rad). Derived from
        the mass-matrix form ``M q'' + D q' + K q = B_in u``, ``y = C_out q`` (see the
        class notes).
        """
        return mass_spring_damper_plant(
            self.mass_matrix,
            self.damping_matrix,
            self.stiffness_matrix,
            self.input_matrix,
            self.output_matrix,
            coordinates=["x_g1", "theta_y"],
            inputs=["f_x", "tau_y"],
            outputs=["x_m", "theta_y"],
            name="two_dof_stage",
        )

    def siso_nominal(
        self, kind: str = "decoupled"
    ) -> tuple[control.StateSpace, control.StateSpace]:
        """Second-order nominal models G_2 of each axis: ``x_m/f_x`` and ``theta_y/tau_y``.

        The paper does not define G_2. Two derivations are offered:

        ``"decoupled"`` (default)
            The single-axis model of each coordinate with the other one locked:
            ``1 / (M_ii s^2 + D_ii s + K_ii)`` from the diagonal of the mass-matrix form.
            It is what an engineer writes down for one axis.
        ``"dominant"``
            The dominant resonance of the MIMO diagonal element ``g_ii``, matched at DC:
            ``g_ii(0) w^2 / (s^2 + 2 z w s + w^2)``, where ``(w, z)`` belong to the pole
            pair of ``g_ii`` with the largest modal peak ``|residue| / |Re(pole)|``.

        Returns
        -------
        tuple of control.StateSpace
            ``(G2_x, G2_theta)``, each with states ``q, dq``.

        Raises
        ------
        MRFFTypeError
            If ``kind`` is not a string.
        ParameterError
            For an unknown ``kind``, or ``"dominant"`` on a stage whose diagonal element has
            no resonance.
        """
        kind = one_of(kind, "kind", SISO_NOMINAL_KINDS)
        signals = [("f_x", "x_m"), ("tau_y", "theta_y")]
        models = []
        for axis, (input_name, output_name) in enumerate(signals):
            if kind == "decoupled":
                mass = self.mass_matrix[axis, axis]
                omega = math.sqrt(self.stiffness_matrix[axis, axis] / mass)
                zeta = self.damping_matrix[axis, axis] / (2.0 * mass * omega)
                gain = 1.0 / self.stiffness_matrix[axis, axis]
            else:
                gain, omega, zeta = self._dominant_pair(axis)
            models.append(
                second_order(
                    gain,
                    omega,
                    zeta,
                    inputs=[input_name],
                    outputs=[output_name],
                    name=f"G2_{output_name}",
                )
            )
        return models[0], models[1]

    def _dominant_pair(self, axis: int) -> tuple[float, float, float]:
        plant = self.plant()
        A = np.asarray(plant.A)
        b = np.asarray(plant.B)[:, axis]
        c = np.asarray(plant.C)[axis]
        poles, right = scipy.linalg.eig(A)
        try:
            left = np.linalg.solve(right, b)  # modal input coefficients, no explicit inverse
        except np.linalg.LinAlgError as exc:
            raise ParameterError(
                f"kind='dominant': the modes of this stage are not independent (a repeated "
                f"pole), so g_{axis + 1}{axis + 1} has no modal residues; use kind='decoupled'"
            ) from exc
        residues = (c @ right) * left
        upper = poles.imag > 0
        peaks = np.abs(residues[upper]) / np.abs(poles[upper].real)
        if peaks.size == 0:
            raise ParameterError(
                f"kind='dominant': g_{axis + 1}{axis + 1} has no resonance (all its poles are "
                "real: the stage is overdamped), so there is no dominant pole pair to match; "
                "use kind='decoupled'"
            )
        pole = poles[upper][int(np.argmax(peaks))]
        omega = abs(pole)
        zeta = -pole.real / omega
        gain = float(-(c @ np.linalg.solve(A, b[:, None]))[0])
        return gain, omega, zeta
