"""Input allocation for over-actuated plants (more inputs than outputs, ``m > p``) (private).

:func:`mrff.state_trajectory` needs a square plant. A plant ``(A, B, C)`` with ``m > p``
is squared by an allocation matrix ``T`` of shape ``(m, p)``: the state trajectory is made
for ``(A, B T, C)``, whose input ``v`` (``p`` of them) the actuators share as
``u = T v``. Since ``x_d' - A x_d = B T v_d = B u_d``, ``x_d`` is a state trajectory of the
original plant, in its states; the multirate design then uses all ``m`` inputs.

The default allocation
----------------------
``T = G^+`` (the minimum-norm solution of ``G T = I``), where ``G`` is the plant's
decoupling matrix: row ``i`` is ``c_i A^(r_i - 1) B``, ``r_i`` the relative degree of
output ``i`` (the first nonzero Markov parameter of the row). For a motion stage with
position outputs, ``r_i = 2`` and ``G = C_out M^-1 B_in`` is the *force geometry*: the
accelerations of the measured axes per newton of each actuator. ``T = G^+`` is then the
least-squares actuator split, the one of least ``sum f_j^2`` (least ohmic heating for
motors of equal constants) that gives the commanded axis accelerations, the usual
choice of a stage's gain-balancing matrix. Why this one:

- ``G T = I``: the allocated plant is decoupled at high frequency, each allocated input
  accelerates its own output alone; its relative degrees are the rows' ``r_i`` and it has
  ``n - sum r_i`` invariant zeros. Every ``T`` with ``G T`` invertible does the same
  (up to the output map ``G T``); among the right inverses of ``G``, ``G^+`` is the one
  of least Frobenius norm;
- it does not depend on the state coordinates (Markov parameters are invariant under
  ``x -> S x``) nor on the output units or any invertible output map ``y -> W y``
  (``(W G)^+ = G^+ W^-1`` for full row rank ``G``: the actuator commands for a given
  physical reference are the same). It depends on the input units, as any minimum-norm
  choice must: give ``input_allocation`` for actuators of unequal strength.

The relative degrees are decided on the balanced plant
(:func:`mrff.numerics.staircase.balance`), like every other structural decision, and
``G`` is mapped back to the user's units exactly (powers of two).
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg

from mrff._validate import finite_array
from mrff.errors import DimensionError, IllConditionedWarning, UnsupportedPlantError
from mrff.numerics.staircase import balance, norm2, svd

__all__ = ["ALLOCATION_CONDITION_LIMIT", "allocation_matrix", "decoupling_matrix"]

#: Condition number of the decoupling matrix of the default allocation (rows and columns
#: equilibrated by powers of two, so independent of units) above which
#: :class:`IllConditionedWarning` is given: the actuators then nearly lose an axis.
ALLOCATION_CONDITION_LIMIT = 1e8


def decoupling_matrix(A, B, C, *, rtol: float) -> tuple[np.ndarray, np.ndarray]:
    """The decoupling matrix ``G`` (rows ``c_i A^(r_i - 1) B``) and the relative degrees.

    Row ``i``'s relative degree is the first ``k`` for which ``c_i A^(k - 1) B`` is not
    round-off: in the balanced plant, its norm above ``rtol ||c_i A^(k - 1)|| ||B||``.

    Returns
    -------
    G : ndarray of shape (p, m)
        In the user's units (outputs per input per s^r).
    relative_degrees : ndarray of int, shape (p,)

    Raises
    ------
    UnsupportedPlantError
        If some output is moved by no input (every Markov parameter of its row vanishes).
    """
    balanced = balance(A, B, C)
    n = A.shape[0]
    p = C.shape[0]
    B_norm = norm2(balanced.B)
    G_s = np.zeros((p, B.shape[1]))
    degrees = np.zeros(p, dtype=int)
    for i in range(p):
        row = balanced.C[i]
        for k in range(n):
            markov = row @ balanced.B
            if np.linalg.norm(markov) > rtol * np.linalg.norm(row) * B_norm:
                G_s[i], degrees[i] = markov, k + 1
                break
            row = row @ balanced.A
        else:
            raise UnsupportedPlantError(
                f"output {i} is moved by no input (all its Markov parameters c A^k B vanish): "
                "the plant has an unobservable or uncontrollable part; remove it "
                "(control.minreal)"
            )
    G = G_s * balanced.output_scale[:, None] / balanced.input_scale[None, :]
    return G, degrees


def allocation_matrix(A, B, C, D, allocation, *, rtol: float) -> np.ndarray:
    """The allocation ``T`` of shape ``(m, p)``: the given one, checked, or ``G^+``.

    Parameters
    ----------
    A, B, C, D : ndarray
        The plant, ``m >= p`` (more inputs than outputs, or as many), ``D = 0``.
    allocation : array_like of shape (m, p) or None
        The user's ``T`` (``u = T v``); None for the minimum-norm default (module notes).
    rtol : float
        Relative rank threshold (the state trajectory's ``rtol``).

    Raises
    ------
    MRFFTypeError, NonFiniteError, DimensionError
        If ``allocation`` is not a finite real matrix of shape ``(m, p)``.
    UnsupportedPlantError
        If ``m < p``, ``D != 0``, if ``B T`` has rank below ``p`` (two allocated inputs act
        on the same states) or, for the default, if the decoupling matrix has rank below
        ``p``.

    Warns
    -----
    IllConditionedWarning
        If the equilibrated decoupling matrix (default allocation) has a condition number
        above :data:`ALLOCATION_CONDITION_LIMIT`.
    """
    m = B.shape[1]
    p = C.shape[0]
    if m < p:
        raise UnsupportedPlantError(
            f"plant has {m} inputs and {p} outputs; state_trajectory needs a square plant "
            "(as many inputs as outputs), and input_allocation only helps with more inputs "
            "than outputs: select outputs first"
        )
    if np.any(D != 0.0):
        # checked on the original plant: the design drives all m inputs, not only T v
        raise UnsupportedPlantError(
            f"plant has direct feedthrough (D != 0, largest |D| = {np.abs(D).max():.3g}); "
            "state_trajectory needs a strictly proper plant (D = 0): model the actuator or "
            "sensor dynamics that make D nonzero"
        )
    if allocation is None:
        G, degrees = decoupling_matrix(A, B, C, rtol=rtol)
        singular_values = svd(_equilibrated(G), compute_uv=False)
        if singular_values[-1] <= rtol * singular_values[0]:
            raise UnsupportedPlantError(
                f"the plant's decoupling matrix (rows c_i A^(r_i - 1) B, relative degrees "
                f"{degrees.tolist()}) has rank below {p} (equilibrated singular values "
                f"{np.array2string(singular_values, precision=3)}): no static split of the "
                f"{m} inputs decouples the outputs at high frequency, so there is no "
                "minimum-norm default; give input_allocation (an m x p matrix T, u = T v)"
            )
        _warn_condition(singular_values, "the decoupling matrix of the default allocation")
        # the minimum-norm solution of G T = I (an orthogonal factorization, no inverse)
        T = scipy.linalg.lstsq(G, np.eye(p))[0]
        return T
    T = finite_array(allocation, "input_allocation", ndim=2)
    if T.shape != (m, p):
        raise DimensionError(
            f"input_allocation has shape {T.shape} but should be ({m}, {p}): one row per "
            f"plant input and one column per output (u = T v, v has {p} entries)"
        )
    balanced = balance(A, B @ T, C)
    singular_values = svd(balanced.B, compute_uv=False)
    if singular_values[-1] <= rtol * singular_values[0]:
        raise UnsupportedPlantError(
            f"B @ input_allocation has rank below {p} (balanced singular values "
            f"{np.array2string(singular_values, precision=3)}): two allocated inputs act on "
            "the same states, so the allocated plant is not invertible; give an allocation "
            "whose columns drive independent directions (e.g. the default, None)"
        )
    return T


def _equilibrated(G: np.ndarray) -> np.ndarray:
    """``G`` with every row, then every column, scaled by a power of two to a largest entry
    near 1: its rank and condition then do not depend on the output and input units."""
    rows = np.abs(G).max(axis=1)
    G = G * np.ldexp(1.0, -np.round(np.log2(np.where(rows > 0, rows, 1.0))).astype(int))[:, None]
    columns = np.abs(G).max(axis=0)
    scale = np.ldexp(1.0, -np.round(np.log2(np.where(columns > 0, columns, 1.0))).astype(int))
    return G * scale[None, :]


def _warn_condition(singular_values: np.ndarray, what: str) -> None:
    condition = singular_values[0] / singular_values[-1]
    if condition > ALLOCATION_CONDITION_LIMIT:
        warnings.warn(
            f"{what} has condition number {condition:.3g} (equilibrated) > "
            f"{ALLOCATION_CONDITION_LIMIT:.0e}: one allocated direction is nearly lost and "
            "its actuator commands are large; check the actuator layout or the allocation",
            IllConditionedWarning,
            stacklevel=4,
        )
