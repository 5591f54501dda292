"""Unicycle kinematics: the exact step for constant (v, omega), and a robot with limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .angles import wrap_angle
from .arrays import clip
from .errors import ParameterError

__all__ = ['RobotLimits', 'JACKAL_LIMITS', 'UnicycleState', 'unicycle_step', 'robot_step']


@dataclass(frozen=True)
class RobotLimits:
    """Velocity and acceleration limits of a differential-drive robot (SI units).

    Defaults are the Clearpath J100 (Jackal) controller limits on Jazzy.

    Attributes:
        v_max: |v| limit [m/s].
        w_max: |omega| limit [rad/s].
        a_max: |dv/dt| limit [m/s^2].
        alpha_max: |d omega/dt| limit [rad/s^2].
    """

    v_max: float = 2.0
    w_max: float = 4.0
    a_max: float = 2.0
    alpha_max: float = 4.0

    def __post_init__(self) -> None:
        for name in ('v_max', 'w_max', 'a_max', 'alpha_max'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    value > 0 and not math.isnan(value)):
                raise ParameterError(name, f'must be a positive number (inf allowed), '
                                           f'got {value!r}')
            object.__setattr__(self, name, float(value))


JACKAL_LIMITS = RobotLimits()


@dataclass(frozen=True)
class UnicycleState:
    """Pose and velocity of a unicycle (floats or arrays of one shape).

    Attributes:
        x: Position x [m].
        y: Position y [m].
        yaw: Heading [rad], wrapped to (-pi, pi].
        v: Forward speed [m/s].
        w: Turn rate [rad/s].
    """

    x: np.ndarray | float
    y: np.ndarray | float
    yaw: np.ndarray | float
    v: np.ndarray | float = 0.0
    w: np.ndarray | float = 0.0

    def velocity_xy(self) -> np.ndarray:
        """World-frame velocity [m/s], shape (..., 2)."""
        return np.stack([np.multiply(self.v, np.cos(self.yaw)),
                         np.multiply(self.v, np.sin(self.yaw))], axis=-1)

    def position_xy(self) -> np.ndarray:
        """World-frame position [m], shape (..., 2)."""
        return np.stack(np.broadcast_arrays(np.asarray(self.x, dtype=float),
                                            np.asarray(self.y, dtype=float)), axis=-1)


def unicycle_step(x: ArrayLike, y: ArrayLike, yaw: ArrayLike, v: ArrayLike, w: ArrayLike,
                  dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact pose after ``dt`` [s] at constant speed ``v`` [m/s] and turn rate ``w`` [rad/s].

    The robot moves on a circular arc (a straight line when w == 0).

    Returns:
        (x, y, yaw) with yaw wrapped to (-pi, pi].
    """
    yaw = np.asarray(yaw, dtype=float)
    dtheta = np.asarray(w, dtype=float) * dt
    small = np.abs(dtheta) < 1e-9
    safe = np.where(small, 1.0, dtheta)
    # chord factors sin(d)/d and (1 - cos(d))/d, with their series near d = 0
    s_fac = np.where(small, 1.0 - dtheta * dtheta / 6.0, np.sin(safe) / safe)
    c_fac = np.where(small, dtheta / 2.0, (1.0 - np.cos(safe)) / safe)
    dist = np.asarray(v, dtype=float) * dt
    cos_y, sin_y = np.cos(yaw), np.sin(yaw)
    nx = np.asarray(x, dtype=float) + dist * (s_fac * cos_y - c_fac * sin_y)
    ny = np.asarray(y, dtype=float) + dist * (s_fac * sin_y + c_fac * cos_y)
    return nx, ny, np.asarray(wrap_angle(yaw + dtheta))


def robot_step(state: UnicycleState, v_cmd: ArrayLike, w_cmd: ArrayLike, dt: float,
               limits: RobotLimits = JACKAL_LIMITS) -> UnicycleState:
    """Advance a robot that follows (v_cmd, w_cmd) within its limits for ``dt`` [s].

    The commands are saturated to the velocity limits, the velocities slew toward them within
    the acceleration limits, and the pose follows the exact arc for the new velocities held
    over ``dt`` (a zero-order hold, as a 50 Hz diff-drive controller does).
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ParameterError('dt', f'must be a positive period, got {dt!r}')
    v_target = clip(np.asarray(v_cmd, dtype=float), -limits.v_max, limits.v_max)
    w_target = clip(np.asarray(w_cmd, dtype=float), -limits.w_max, limits.w_max)
    v_old = np.asarray(state.v, dtype=float)
    w_old = np.asarray(state.w, dtype=float)
    v = v_old + clip(v_target - v_old, -limits.a_max * dt, limits.a_max * dt)
    w = w_old + clip(w_target - w_old, -limits.alpha_max * dt, limits.alpha_max * dt)
    x, y, yaw = unicycle_step(state.x, state.y, state.yaw, v, w, dt)
    return UnicycleState(x, y, yaw, v, w)
