"""The paper's avoidance law, eq. ``ca_control``, exactly as printed.

No gating, no side hysteresis and no saturation here: those belong to the controller a robot
runs (:mod:`loom_avoid_ros.core.controller`). Only the three camera quantities (loom, LOS angle,
LOS rate) and the robot's own heading, speed and acceleration enter -- never the range.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .angles import wrap_angle
from .params import AvoidanceParams

__all__ = ['u_ca', 'u_ca_magnitude', 'magnitude', 'raw_side']


def raw_side(heading: ArrayLike, los: ArrayLike) -> np.ndarray | float:
    """alpha_0 of eq. ``ca_control``: +1 where wrap(x5 - x2) >= 0, else -1."""
    side = np.where(np.asarray(wrap_angle(np.subtract(heading, los))) >= 0.0, 1.0, -1.0)
    return float(side) if side.ndim == 0 else side


def magnitude(params: AvoidanceParams, rel: np.ndarray, loom: ArrayLike, los_rate: ArrayLike,
               speed: ArrayLike, accel: ArrayLike) -> np.ndarray:
    """gamma^2/beta (x1^2 + alpha_1) + alpha_2 of eq. ``ca_control``, given rel = wrap(x5 - x2).

    The controller layer (``core.controller``) calls it with its own side rule; ``rel`` [rad]
    must already be wrapped to (-pi, pi].
    """
    x1 = np.asarray(loom, dtype=float)
    x3 = np.asarray(los_rate, dtype=float)
    x6 = np.asarray(speed, dtype=float)
    a_r = np.asarray(accel, dtype=float)
    delta_t = (math.pi - np.abs(rel)) / params.beta                       # Delta_t(x)
    buffer = params.r + (x6 + params.v_o_max) * delta_t                   # r + (x6+V_o)Dt
    alpha_1 = (params.k * x1 * x1
               + x6 * np.maximum(0.0, -x3 * np.sin(rel))
               - np.minimum(0.0, -a_r * np.cos(rel))) / buffer
    alpha_2 = -2.0 * params.beta * params.omega * x1 / (x6 + params.v_o_max)
    g = params.gamma
    return g * g / params.beta * (x1 * x1 + alpha_1) + alpha_2


def u_ca_magnitude(params: AvoidanceParams, *, loom: ArrayLike, los: ArrayLike,
                   los_rate: ArrayLike, heading: ArrayLike, speed: ArrayLike,
                   accel: ArrayLike) -> np.ndarray:
    """gamma^2/beta (x1^2 + alpha_1) + alpha_2 of eq. ``ca_control`` (>= 0 when loom <= 0).

    Same arguments as :func:`u_ca`; always returns an array.
    """
    rel = np.asarray(wrap_angle(np.subtract(heading, los)), dtype=float)  # x5 - x2
    return magnitude(params, rel, loom, los_rate, speed, accel)


def u_ca(params: AvoidanceParams, *, loom: ArrayLike, los: ArrayLike, los_rate: ArrayLike,
         heading: ArrayLike, speed: ArrayLike, accel: ArrayLike) -> np.ndarray | float:
    """Raw avoidance turn rate u_ca [rad/s] of eq. ``ca_control``.

    u_ca = alpha_0 (gamma^2/beta (x1^2 + alpha_1) + alpha_2) + x3, with x1 = loom,
    x2 = LOS angle, x3 = LOS rate, x5 = heading, x6 = speed, a_r = acceleration and
    x5 - x2 wrapped to (-pi, pi]. Inputs broadcast against each other.

    Args:
        params: Law parameters.
        loom: Loom l = min(rho_dot/rho, 0) [1/s].
        los: LOS angle lambda, world frame [rad].
        los_rate: LOS rate lambda-dot [rad/s].
        heading: Robot heading psi_r, world frame [rad].
        speed: Robot speed V_r [m/s].
        accel: Robot acceleration a_r = dV_r/dt [m/s^2].

    Returns:
        u_ca, a float when every input is a scalar, an array otherwise.
    """
    arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in
                                   (loom, los, los_rate, heading, speed, accel)))
    if arrays[0].ndim == 0:
        return float(_u_ca(params, *arrays))
    if arrays[0].size <= _CHUNK:
        return _u_ca(params, *arrays)
    # Large batches are evaluated in cache-sized slices: the same arithmetic, about twice as
    # fast on 10^6 states because the temporaries stay in cache.
    flat = [a.reshape(-1) for a in arrays]
    out = np.empty(flat[0].size)
    for start in range(0, out.size, _CHUNK):
        part = slice(start, start + _CHUNK)
        out[part] = _u_ca(params, *(a[part] for a in flat))
    return out.reshape(arrays[0].shape)


_CHUNK = 65536


def _u_ca(params: AvoidanceParams, loom: np.ndarray, los: np.ndarray, los_rate: np.ndarray,
          heading: np.ndarray, speed: np.ndarray, accel: np.ndarray) -> np.ndarray:
    rel = np.asarray(wrap_angle(heading - los), dtype=float)             # x5 - x2
    alpha_0 = np.where(rel >= 0.0, 1.0, -1.0)
    return alpha_0 * magnitude(params, rel, loom, los_rate, speed, accel) + los_rate
