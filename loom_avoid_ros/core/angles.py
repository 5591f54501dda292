"""Angle helpers following REP-103 (radians, counter-clockwise positive)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .errors import LoomAvoidError

__all__ = ['wrap_angle', 'yaw_from_quaternion', 'quaternion_from_yaw']

_TWO_PI = 2.0 * math.pi


def wrap_angle(angle: ArrayLike) -> np.ndarray | float:
    """Wrap an angle [rad] to the half-open interval (-pi, pi].

    Args:
        angle: Angle(s) in radians, float or array.

    Returns:
        The wrapped angle, float for a float input, array otherwise.
    """
    a = np.asarray(angle, dtype=float)
    # Subtract the nearest multiple of 2 pi: exact for angles already in range (the multiple
    # is 0) and several times cheaper than np.mod. The result lies in [-pi, pi] (up to one
    # rounding); the lower end moves up by a turn, so -pi becomes +pi.
    wrapped = a - _TWO_PI * np.rint(a * (1.0 / _TWO_PI))
    wrapped = np.where(wrapped <= -math.pi, wrapped + _TWO_PI, wrapped)
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] (rotation about +z, REP-103) of a quaternion, wrapped to (-pi, pi].

    Args:
        x: Quaternion x component.
        y: Quaternion y component.
        z: Quaternion z component.
        w: Quaternion w component.

    Returns:
        The yaw angle in radians.

    Raises:
        LoomAvoidError: The quaternion has a non-finite component or (near) zero norm.
    """
    values = (x, y, z, w)
    if not all(math.isfinite(v) for v in values):
        raise LoomAvoidError(f'quaternion has a non-finite component: {values}')
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm < 1e-9:
        raise LoomAvoidError('quaternion has zero norm')
    x, y, z, w = (v / norm for v in values)
    return _wrap_float(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def _wrap_float(a: float) -> float:
    """:func:`wrap_angle` of one finite float: the same operations, without 0-d arrays."""
    wrapped = a - _TWO_PI * float(np.rint(a * (1.0 / _TWO_PI)))
    return wrapped + _TWO_PI if wrapped <= -math.pi else wrapped


def quaternion_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a pure rotation by ``yaw`` [rad] about +z."""
    half = 0.5 * yaw
    return 0.0, 0.0, math.sin(half), math.cos(half)
