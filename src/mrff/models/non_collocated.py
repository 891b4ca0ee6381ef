"""A non-collocated stage with pitching: continuous-time unstable zeros (cf. the paper's [9])."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import control
import numpy as np

from mrff._validate import finite_result, finite_scalar
from mrff.errors import ParameterError
from mrff.models._mechanics import mass_spring_damper_plant

__all__ = ["NonCollocatedStage"]


@dataclass(frozen=True)
class NonCollocatedStage:
    """A stage translating in ``x`` and pitching about ``y``, driven low and measured high, SI.

    The force ``f_x`` acts low, below the centre of gravity (CoG), and the position ``x_m``
    is measured high, above it, on opposite sides of the centre of percussion: a push first
    tilts the stage so that the measured point starts the wrong way. The transfer function
    ``x_m / f_x`` then has a real zero in the right half plane.

    Attributes
    ----------
    M_x : float
        Mass of the stage, kg.
    J_thetay : float
        Moment of inertia about the CoG for pitch (about ``y``), kg m^2.
    C_x, K_x : float
        Viscosity (N/(m/s)) and spring coefficient (N/m) of the ``x`` support.
    C_thetay, K_thetay : float
        Viscosity (N m/(rad/s)) and spring coefficient (N m/rad) of the pitch support.
    L_g : float
        Height of the CoG above the centre of rotation (CoR), m (eq. (51)'s ``L_g2``).
    L_fx : float
        Height of the actuation point of ``f_x`` above the CoR, m (eq. (51)'s ``L_fx``).
    L_m : float
        Height of the measurement point of ``x_m`` above the CoR, m (eq. (52)'s ``L_m``).
    J_thetax, J_xy : float
        Used by :meth:`plant_two_axis` only: the roll moment of inertia about the CoG and
        the ``(x, y)`` entry of the inertia tensor about the CoG, kg m^2.
    g : float
        Gravitational acceleration, m/s^2.

    Notes
    -----
    Eqs. (50)-(52) for one rigid body (no separate bearing mass), without the torque input:
    with ``q = (x, theta_y)`` of the CoR, ``M q'' + D q' + K q = b f_x``, ``x_m = c q``::

        M = [[M_x, M_x L_g], [M_x L_g, J_thetay + M_x L_g^2]]
        D = diag(C_x, C_thetay),   K = diag(K_x, K_thetay - M_x L_g g)
        b = [1, L_fx]^T,           c = [1, L_m]

    With ``P(s) = M s^2 + D s + K = [[a, h], [h, e]]``, the transfer function is
    ``x_m / f_x = c adj(P) b / det P = (e - h (L_fx + L_m) + L_fx L_m a) / det P``, whose
    numerator is ``n_2 s^2 + n_1 s + n_0`` with::

        n_2 = J_thetay + M_x (L_g - L_fx)(L_g - L_m)
        n_1 = C_thetay + L_fx L_m C_x
        n_0 = K_thetay - M_x L_g g + L_fx L_m K_x

    and ``det P = M_x J_thetay s^4 + ...``. Its zeros are the roots of the numerator
    (:attr:`zeros`). By Routh-Hurwitz, the number of right-half-plane zeros is the number
    of sign changes in ``(n_2, n_1, n_0)``. Lowering the sensor from the defaults:

    * ``n_2 < 0 < n_0``, ``n_1 < 0``: the points lie on opposite sides of the CoG with
      ``(L_g - L_fx)(L_m - L_g) > J_thetay / M_x``, beyond each other's centre of
      percussion. One real zero in each half plane (the default);
    * ``n_2 = 0``: the relative degree is 3, the stable zero has left through infinity;
    * ``n_2 > 0 > n_1``: it has come back at ``+infinity``: two unstable real zeros, which
      meet and become an unstable complex pair;
    * ``n_1 = 0`` (``L_fx L_m = -C_thetay / C_x``): the pair crosses the imaginary axis;
    * all ``n_k > 0``: a stable, lightly damped pair (an antiresonance), e.g. with the
      sensor at the actuation height (collocated) or Table I's ``L_m``.

    ``n_0 < 0`` (a very large ``-L_fx L_m K_x``) gives an unstable real zero at low
    frequency.

    The defaults are Table I's values for the fine stage with a tall stage's geometry:
    the force 20 cm below the CoR and the sensor 10 cm above it. The zeros are then about
    ``+177`` and ``-289`` rad/s (28 Hz and 46 Hz); the poles are stable (4.9 Hz and 17.4 Hz).

    Examples
    --------
    >>> stage = NonCollocatedStage()
    >>> [round(float(z.real), 1) for z in stage.zeros]
    [-289.1, 177.4]
    >>> NonCollocatedStage(L_m=stage.L_fx).is_minimum_phase  # collocated sensor
    True
    """

    M_x: float = 5.4
    J_thetay: float = 0.10
    C_x: float = 200.0
    K_x: float = 5000.0
    C_thetay: float = 1.6
    K_thetay: float = 1200.0
    L_g: float = -0.051
    L_fx: float = -0.20
    L_m: float = 0.10
    J_thetax: float = 0.08
    J_xy: float = 0.002
    g: float = 9.80665

    def __post_init__(self) -> None:
        for field in fields(self):
            object.__setattr__(
                self, field.name, finite_scalar(getattr(self, field.name), field.name)
            )
        for name in ("M_x", "J_thetay", "J_thetax", "K_x", "K_thetay"):
            value = getattr(self, name)
            if value <= 0.0:
                raise ParameterError(f"{name} must be positive, got {value}")
        for name in ("C_x", "C_thetay"):
            value = getattr(self, name)
            if value < 0.0:
                raise ParameterError(f"{name} must be non-negative, got {value}")
        if self.J_thetax * self.J_thetay <= self.J_xy**2:
            raise ParameterError(
                f"J_xy = {self.J_xy} kg m^2 makes the tilt inertia [[J_thetax, J_xy], [J_xy, "
                "J_thetay]] not positive definite; need J_xy^2 < J_thetax J_thetay"
            )
        if self.pitch_stiffness <= 0.0:
            raise ParameterError(
                f"K_thetay - M_x L_g g = {self.pitch_stiffness:g} N m/rad is not positive: "
                "gravity makes the pitch unstable; increase K_thetay or lower the CoG (L_g)"
            )
        for label in ("mass_matrix", "stiffness_matrix", "numerator"):
            finite_result(
                getattr(self, label),
                f"the {label} of the stage",
                advice="a parameter is of an extreme size; give SI values of plausible size",
            )

    @property
    def pitch_stiffness(self) -> float:
        """``K_thetay - M_x L_g g``: the pitch stiffness with the gravity term of (51)."""
        return self.K_thetay - self.M_x * self.L_g * self.g

    @property
    def mass_matrix(self) -> np.ndarray:
        coupling = self.M_x * self.L_g
        return np.array([[self.M_x, coupling], [coupling, self.J_thetay + self.M_x * self.L_g**2]])

    @property
    def damping_matrix(self) -> np.ndarray:
        return np.diag([self.C_x, self.C_thetay])

    @property
    def stiffness_matrix(self) -> np.ndarray:
        return np.diag([self.K_x, self.pitch_stiffness])

    @property
    def numerator(self) -> tuple[float, float, float]:
        """``(n_2, n_1, n_0)``: the numerator ``n_2 s^2 + n_1 s + n_0`` of ``x_m / f_x``."""
        product = self.L_fx * self.L_m
        return (
            self.J_thetay + self.M_x * (self.L_g - self.L_fx) * (self.L_g - self.L_m),
            self.C_thetay + product * self.C_x,
            self.pitch_stiffness + product * self.K_x,
        )

    @property
    def zeros(self) -> np.ndarray:
        """The zeros of ``x_m / f_x``, rad/s: the roots of :attr:`numerator`, sorted by
        real part (1 zero when ``n_2 = 0``, none when also ``n_1 = 0``, else 2).

        Raises
        ------
        ParameterError
            If the numerator vanishes (``x_m`` does not depend on ``f_x``).
        """
        n_2, n_1, n_0 = self.numerator
        if n_2 == 0.0 and n_1 == 0.0:
            if n_0 == 0.0:
                raise ParameterError(
                    "x_m / f_x is identically zero for these parameters (n_2 = n_1 = n_0 = 0): "
                    "the sensor does not see the force; move L_m or L_fx"
                )
            roots = np.zeros(0, dtype=complex)
        elif n_2 == 0.0:
            roots = np.array([-n_0 / n_1], dtype=complex)
        else:
            discriminant = n_1**2 - 4.0 * n_2 * n_0
            if discriminant >= 0.0:
                # the cancellation-free form of the quadratic formula
                q = -0.5 * (n_1 + math.copysign(math.sqrt(discriminant), n_1))
                # q = 0 only when n_1 = n_0 = 0: a double zero at s = 0
                roots = np.array([q / n_2, n_0 / q if q != 0.0 else 0.0], dtype=complex)
            else:
                imaginary = math.sqrt(-discriminant) / (2.0 * abs(n_2))
                real = -n_1 / (2.0 * n_2)
                roots = np.array([real - 1j * imaginary, real + 1j * imaginary])
        return roots[np.lexsort((roots.imag, roots.real))]

    @property
    def is_minimum_phase(self) -> bool:
        """True when every zero of ``x_m / f_x`` has a negative real part."""
        return bool(np.all(self.zeros.real < 0.0))

    def plant(self) -> control.StateSpace:
        """The SISO model ``f_x -> x_m`` of the class notes in physical coordinates.

        States ``x, dx, theta_y, dtheta_y`` of the CoR (m, m/s, rad, rad/s); input ``f_x``
        (N); output ``x_m`` (m).
        """
        return mass_spring_damper_plant(
            self.mass_matrix,
            self.damping_matrix,
            self.stiffness_matrix,
            np.array([[1.0], [self.L_fx]]),
            np.array([[1.0, self.L_m]]),
            coordinates=["x", "theta_y"],
            inputs=["f_x"],
            outputs=["x_m"],
            name="non_collocated_stage",
        )

    def plant_two_axis(self) -> control.StateSpace:
        """The stage in ``x`` and ``y``: ``(f_x, f_y) -> (x_m, y_m)``, 8 states.

        The ``y``-``theta_x`` plane repeats the ``x``-``theta_y`` plane (same supports and
        heights, roll inertia ``J_thetax``); the planes couple through the product of
        inertia ``J_xy``. With ``q = (x, y, theta_x, theta_y)`` (the ``SixDofStage``
        conventions with the CoG, forces and sensors on the ``z`` axis)::

            M     = [[M_x, 0, 0, M_x L_g], [0, M_x, -M_x L_g, 0],
                     [0, -M_x L_g, J_thetax + M_x L_g^2, J_xy],
                     [M_x L_g, 0, J_xy, J_thetay + M_x L_g^2]]
            B_in  = [[1, 0], [0, 1], [0, -L_fx], [L_fx, 0]]
            C_out = [[1, 0, 0, L_m], [0, 1, -L_m, 0]]

        with ``D`` and ``K`` diagonal as in the class notes. The plant is square with
        vector relative degree ``(2, 2)`` (when ``n_2 != 0``) and 4 invariant zeros; with
        ``J_xy = 0`` they are the zeros of the two planes, and the defaults give two in
        the right half plane.

        Returns
        -------
        control.StateSpace
            States ``x, dx, y, dy, theta_x, dtheta_x, theta_y, dtheta_y``.
        """
        m, h = self.M_x, self.L_g
        mass = np.array(
            [
                [m, 0.0, 0.0, m * h],
                [0.0, m, -m * h, 0.0],
                [0.0, -m * h, self.J_thetax + m * h**2, self.J_xy],
                [m * h, 0.0, self.J_xy, self.J_thetay + m * h**2],
            ]
        )
        tilt_stiffness = self.pitch_stiffness
        return mass_spring_damper_plant(
            mass,
            np.diag([self.C_x, self.C_x, self.C_thetay, self.C_thetay]),
            np.diag([self.K_x, self.K_x, tilt_stiffness, tilt_stiffness]),
            np.array([[1.0, 0.0], [0.0, 1.0], [0.0, -self.L_fx], [self.L_fx, 0.0]]),
            np.array([[1.0, 0.0, 0.0, self.L_m], [0.0, 1.0, -self.L_m, 0.0]]),
            coordinates=["x", "y", "theta_x", "theta_y"],
            inputs=["f_x", "f_y"],
            outputs=["x_m", "y_m"],
            name="non_collocated_stage_xy",
        )
