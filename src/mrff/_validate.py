"""Argument checks shared by every module: one place for the wording of errors."""

from __future__ import annotations

import math
from numbers import Real

import numpy as np

from mrff.errors import DimensionError, MRFFTypeError, NonFiniteError, ParameterError


def finite_array(value, name: str, *, ndim: int | None = None) -> np.ndarray:
    """Return ``value`` as a float array, refusing complex, NaN and infinity."""
    try:
        is_complex = bool(np.iscomplexobj(value))
        array = None if is_complex else np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:  # ragged nested lists, strings, objects
        raise MRFFTypeError(
            f"{name} must be a rectangular real numeric array, got {type(value).__name__}"
        ) from exc
    if is_complex:
        raise MRFFTypeError(f"{name} must be real, got complex values")
    if ndim is not None and array.ndim != ndim:
        raise DimensionError(f"{name} must be {ndim}-dimensional, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise NonFiniteError(f"{name} contains NaN or infinity; give finite values")
    return array


def positive_scalar(value, name: str, *, unit: str = "") -> float:
    """Return ``value`` as a finite float > 0."""
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise MRFFTypeError(f"{name} must be a real number, got {type(value).__name__}")
    number = float(value)
    if math.isnan(number) or math.isinf(number):
        raise NonFiniteError(f"{name} must be finite, got {number}")
    if number <= 0.0:
        suffix = f" {unit}" if unit else ""
        raise ParameterError(f"{name} must be positive, got {number}{suffix}")
    return number


def finite_scalar(value, name: str) -> float:
    """Return ``value`` as a finite float."""
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise MRFFTypeError(f"{name} must be a real number, got {type(value).__name__}")
    number = float(value)
    if not math.isfinite(number):
        raise NonFiniteError(f"{name} must be finite, got {number}")
    return number


def times_array(t, name: str = "t") -> np.ndarray:
    """Return evaluation instants as a finite 1-D float array (a scalar becomes length 1)."""
    array = finite_array(t, name)
    if array.ndim == 0:
        array = array.reshape(1)
    if array.ndim != 1:
        raise DimensionError(
            f"{name} must be a scalar or 1-D array of instants, got shape {array.shape}"
        )
    return array


def read_only(array: np.ndarray) -> np.ndarray:
    """Copy ``array`` and make the copy read-only (for frozen result objects)."""
    copy = np.array(array, copy=True)
    copy.setflags(write=False)
    return copy


def relative_tolerance(value, name: str) -> float:
    """Return ``value`` as a float in ``(0, 1)`` (a relative tolerance)."""
    number = positive_scalar(value, name)
    if number >= 1.0:
        raise ParameterError(f"{name} must be a relative tolerance in (0, 1), got {number}")
    return number
