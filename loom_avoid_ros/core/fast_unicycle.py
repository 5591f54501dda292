"""Scalar fast path of :func:`~.unicycle.robot_step` for one robot with the legacy limiter.

The lockstep sim integrates its robot once per step, between the command's arrival and the
next state's publication: on 0-d numpy arrays that is ~20 ufunc calls. This is the same step on
Python floats, bit for bit: :func:`~.unicycle.limit_velocity`'s legacy branch (each axis
clipped to its limits, then slewed) and :func:`~.unicycle.unicycle_step` (the exact arc), the
same operations in the same order. ``np.clip``-like ties keep numpy's choice (``np.maximum``
and ``np.minimum`` return their second argument on equal values, which fixes the sign of a
zero), and sin, cos and the angle wrap are numpy's own on floats. Other limiters, and inputs
that are not finite, return None: the caller runs the array path. Tested equal to it in
``test/test_fast_perception.py``.
"""

from __future__ import annotations

import math

import numpy as np

from .angles import wrap_angle
from .unicycle import RobotLimits, UnicycleState

__all__ = ['scalar_robot_step']

_sin, _cos = np.sin, np.cos


def _clip(x: float, low: float, high: float) -> float:
    """``np.minimum(np.maximum(x, low), high)`` of finite floats."""
    x = x if x > low else low
    return x if x < high else high


def scalar_robot_step(state: UnicycleState, v_cmd: float, w_cmd: float, dt: float,
                      limits: RobotLimits) -> UnicycleState | None:
    """:func:`~.unicycle.robot_step` on floats, or None where only the array path applies."""
    if not limits.legacy or not (math.isfinite(dt) and dt > 0):
        return None
    try:
        x, y, yaw = float(state.x), float(state.y), float(state.yaw)
        v_old, w_old = float(state.v), float(state.w)
        v_cmd, w_cmd = float(v_cmd), float(w_cmd)
    except (TypeError, ValueError):
        return None  # arrays of several robots
    if not all(math.isfinite(a) for a in (x, y, yaw, v_old, w_old, v_cmd, w_cmd)):
        return None
    # limit_velocity, legacy branch
    v_target = _clip(v_cmd, -limits.v_max, limits.v_max)
    w_target = _clip(w_cmd, -limits.w_max, limits.w_max)
    v = v_old + _clip(v_target - v_old, -limits.a_max * dt, limits.a_max * dt)
    w = w_old + _clip(w_target - w_old, -limits.alpha_max * dt, limits.alpha_max * dt)
    # unicycle_step
    dtheta = w * dt
    if abs(dtheta) < 1e-9:
        s_fac = 1.0 - dtheta * dtheta / 6.0
        c_fac = dtheta / 2.0
    else:
        s_fac = float(_sin(dtheta)) / dtheta
        c_fac = (1.0 - float(_cos(dtheta))) / dtheta
    dist = v * dt
    cos_y, sin_y = float(_cos(yaw)), float(_sin(yaw))
    nx = x + dist * (s_fac * cos_y - c_fac * sin_y)
    ny = y + dist * (s_fac * sin_y + c_fac * cos_y)
    return UnicycleState(nx, ny, float(wrap_angle(yaw + dtheta)), v, w)
