"""Line-of-sight (LOS) geometry between the robot and an obstacle.

This module is the *perception side* of the package: it uses the true relative position, which
the avoidance law never sees. The perception emulator and the simulators call it to produce the
three quantities a monocular camera could measure -- the LOS angle, its rate and the loom.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ['LosGeometry', 'los_geometry', 'loom_from_range']


@dataclass(frozen=True)
class LosGeometry:
    """Relative geometry of an obstacle seen from the robot (floats or arrays).

    Attributes:
        rho: Range rho = |p_o - p_r| [m].
        los: LOS angle lambda, world frame, wrapped to (-pi, pi] [rad].
        los_rate: LOS rate lambda-dot (eq. ``lambdadot``) [rad/s].
        rho_dot: Range rate rho-dot [m/s], negative while approaching.
        loom: Loom l = min(rho_dot / rho, 0) (eq. ``loom``) [1/s] = -1 / time-to-collision.
    """

    rho: np.ndarray | float
    los: np.ndarray | float
    los_rate: np.ndarray | float
    rho_dot: np.ndarray | float
    loom: np.ndarray | float


def loom_from_range(rho: ArrayLike, rho_dot: ArrayLike) -> np.ndarray | float:
    """Loom l = min(rho_dot / rho, 0) [1/s] (eq. ``loom``); nan where rho is not positive."""
    rho = np.asarray(rho, dtype=float)
    rho_dot = np.asarray(rho_dot, dtype=float)
    with np.errstate(divide='ignore', invalid='ignore'):
        loom = np.where(rho > 0.0, np.minimum(rho_dot / rho, 0.0), np.nan)
    return float(loom) if loom.ndim == 0 else loom


def los_geometry(robot_xy: ArrayLike, robot_vxy: ArrayLike,
                 obstacle_xy: ArrayLike, obstacle_vxy: ArrayLike) -> LosGeometry:
    """LOS geometry from world-frame positions [m] and velocities [m/s].

    All inputs have a trailing axis of length 2 (x, y) and broadcast against each other. The LOS
    rate is computed from the cross product of relative position and velocity, which equals eq.
    ``lambdadot`` (V_o sin(psi_o - lambda) - V_r sin(psi_r - lambda)) / rho for unicycles.

    Args:
        robot_xy: Robot position(s), shape (..., 2).
        robot_vxy: Robot velocity(ies), shape (..., 2).
        obstacle_xy: Obstacle position(s), shape (..., 2).
        obstacle_vxy: Obstacle velocity(ies), shape (..., 2).

    Returns:
        The geometry; fields are floats for 1-D inputs, arrays otherwise. Where robot and
        obstacle coincide (rho == 0), los_rate, rho_dot and loom are nan.
    """
    dp = np.asarray(obstacle_xy, dtype=float) - np.asarray(robot_xy, dtype=float)
    dv = np.asarray(obstacle_vxy, dtype=float) - np.asarray(robot_vxy, dtype=float)
    dp, dv = np.broadcast_arrays(dp, dv)
    dx, dy = dp[..., 0], dp[..., 1]
    dvx, dvy = dv[..., 0], dv[..., 1]
    rho = np.hypot(dx, dy)
    # atan2 returns [-pi, pi]; map -pi to +pi so the interval is (-pi, pi].
    los = np.arctan2(dy, dx)
    los = np.where(los == -np.pi, np.pi, los)
    with np.errstate(divide='ignore', invalid='ignore'):
        positive = rho > 0.0
        los_rate = np.where(positive, (dx * dvy - dy * dvx) / (rho * rho), np.nan)
        rho_dot = np.where(positive, (dx * dvx + dy * dvy) / rho, np.nan)
    loom = loom_from_range(rho, rho_dot)

    def out(a):
        a = np.asarray(a, dtype=float)
        return float(a) if a.ndim == 0 else a

    return LosGeometry(out(rho), out(los), out(los_rate), out(rho_dot), out(loom))
