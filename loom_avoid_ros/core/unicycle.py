"""Unicycle kinematics: the exact step for constant (v, omega), and a robot with limits.

The robot's velocity limiter follows what a ROS 2 Jazzy ``diff_drive_controller`` does with
the Clearpath J100 configuration (``clearpath_control/config/j100/control/diff_4wd.yaml``):
per axis, the command is rate-limited from the previous velocity and then clipped, with a
speed-up limit ``a_max`` and a separate slow-down limit ``decel_max`` chosen by the sign of
the previous velocity (forward: dv in [-decel, +accel] dt; reverse: [-accel, +decel] dt; at
rest: +-accel dt). Optionally the two axes are limited together so that the turning radius
v/omega of the command is kept (``preserve_turning_radius``; see :func:`limit_velocity`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .angles import wrap_angle
from .arrays import clip
from .errors import ParameterError

__all__ = ['RobotLimits', 'JACKAL_LIMITS', 'JACKAL_J100_LIMITS', 'JACKAL_J100_COUPLED_LIMITS',
           'ROBOT_PROFILES', 'UnicycleState', 'unicycle_step', 'robot_step', 'limit_velocity']


@dataclass(frozen=True)
class RobotLimits:
    """Velocity and acceleration limits of a differential-drive robot (SI units).

    The defaults are the Clearpath J100 (Jackal) limits with a symmetric linear acceleration
    limit and independent clipping of v and omega (the model every committed bag and pinned
    test uses); :data:`JACKAL_J100_LIMITS` adds the J100's 4.0 m/s^2 braking limit.

    Attributes:
        v_max: |v| limit [m/s].
        w_max: |omega| limit [rad/s].
        a_max: Linear speed-up limit, |v| growing [m/s^2].
        alpha_max: |d omega/dt| limit [rad/s^2].
        decel_max: Linear slow-down limit, |v| shrinking [m/s^2]; None = ``a_max``.
        preserve_turning_radius: Limit v and omega together, keeping the command's v/omega.
    """

    v_max: float = 2.0
    w_max: float = 4.0
    a_max: float = 2.0
    alpha_max: float = 4.0
    decel_max: float | None = None
    preserve_turning_radius: bool = False

    def __post_init__(self) -> None:
        for name in ('v_max', 'w_max', 'a_max', 'alpha_max', 'decel_max'):
            value = getattr(self, name)
            if value is None and name == 'decel_max':
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    value > 0 and not math.isnan(value)):
                raise ParameterError(name, f'must be a positive number (inf allowed), '
                                           f'got {value!r}')
            object.__setattr__(self, name, float(value))
        if not isinstance(self.preserve_turning_radius, bool):
            raise ParameterError('preserve_turning_radius',
                                 f'expected true or false, got {self.preserve_turning_radius!r}')

    @property
    def brake_max(self) -> float:
        """The linear slow-down limit in force [m/s^2] (``decel_max``, else ``a_max``)."""
        return self.a_max if self.decel_max is None else self.decel_max

    @property
    def legacy(self) -> bool:
        """True for the original model: symmetric accel limit, v and omega clipped apart."""
        return self.decel_max is None and not self.preserve_turning_radius


JACKAL_LIMITS = RobotLimits()
"""The original J100 model (symmetric 2.0 m/s^2, independent clipping): bags and tests use it."""

JACKAL_J100_LIMITS = RobotLimits(decel_max=4.0)
"""What the J100's Jazzy diff_drive_controller does: 2.0 m/s^2 up, 4.0 m/s^2 braking, v and
omega clipped apart. Clearpath's ``preserve_turning_radius: true`` is not a parameter of the
Jazzy (nor the current) ros2_controllers diff_drive_controller, so it is ignored there."""

JACKAL_J100_COUPLED_LIMITS = RobotLimits(decel_max=4.0, preserve_turning_radius=True)
"""The J100 limits with the coupled limiter Clearpath's configuration asks for
(``preserve_turning_radius: true``), as a controller that implements it would behave."""

ROBOT_PROFILES = {'jackal': JACKAL_LIMITS, 'jackal_j100': JACKAL_J100_LIMITS,
                  'jackal_j100_coupled': JACKAL_J100_COUPLED_LIMITS}
"""Named limit sets a scenario can start from (``robot.limits.profile``)."""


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


def _rate_bounds(v0: np.ndarray, up: float, down: float, dt: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Allowed change [lo, hi] of a velocity in ``dt`` from ``v0`` (sign of v0 picks the side).

    Forward (v0 > 0): [-down, +up] dt; reverse (v0 < 0): [-up, +down] dt; at rest: +-up dt.
    """
    lo = np.where(v0 > 0.0, -down * dt, -up * dt)
    hi = np.where(v0 < 0.0, down * dt, up * dt)
    return lo, hi


def _scale_interval(c: np.ndarray, low: np.ndarray, high: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Interval [s_lo, s_hi] of scales s with low <= s c <= high (empty when s_lo > s_hi)."""
    safe = np.where(c == 0.0, 1.0, c)
    with np.errstate(over='ignore'):  # a tiny c gives +-inf: still the right interval
        a, b = low / safe, high / safe
    s_lo = np.where(c > 0.0, a, b)
    s_hi = np.where(c > 0.0, b, a)
    # c == 0: every s works if 0 is reachable this step, none otherwise
    zero_ok = (low <= 0.0) & (high >= 0.0)
    s_lo = np.where(c == 0.0, np.where(zero_ok, -np.inf, np.inf), s_lo)
    s_hi = np.where(c == 0.0, np.where(zero_ok, np.inf, -np.inf), s_hi)
    return s_lo, s_hi


def limit_velocity(v_cmd: ArrayLike, w_cmd: ArrayLike, v_old: ArrayLike, w_old: ArrayLike,
                   dt: float, limits: RobotLimits = JACKAL_LIMITS
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Velocities (v [m/s], omega [rad/s]) a limited robot reaches in one step of ``dt`` [s].

    Independent (``preserve_turning_radius`` false): per axis, saturate the command to the
    velocity limit and slew toward it within the acceleration limits (linear: ``a_max`` while
    |v| grows, ``decel_max`` while it shrinks, picked by the sign of ``v_old``).

    Coupled (``preserve_turning_radius`` true):

    1. the command is scaled by one factor so that both |v| <= v_max and |omega| <= w_max
       (a turn command above w_max slows the robot in proportion: the radius is kept);
    2. of the scales s >= 0 whose (s v, s omega) both axes reach this step within their
       velocity and acceleration limits, the one nearest 1 is taken: the command itself when
       reachable, else the fastest approach along the command's radius (s < 1 speeding up,
       s > 1 slowing down along the radius);
    3. when no such s exists (the radius cannot be reached in one step, e.g. a sharp turn
       from a straight run), each axis slews toward the scaled target at its own limit.

    Never above any velocity or acceleration limit, whichever branch.
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ParameterError('dt', f'must be a positive period, got {dt!r}')
    v_cmd = np.asarray(v_cmd, dtype=float)
    w_cmd = np.asarray(w_cmd, dtype=float)
    v_old = np.asarray(v_old, dtype=float)
    w_old = np.asarray(w_old, dtype=float)
    if limits.legacy:
        # The original model, kept operation for operation (bit-identical bags and tests).
        v_target = clip(v_cmd, -limits.v_max, limits.v_max)
        w_target = clip(w_cmd, -limits.w_max, limits.w_max)
        v = v_old + clip(v_target - v_old, -limits.a_max * dt, limits.a_max * dt)
        w = w_old + clip(w_target - w_old, -limits.alpha_max * dt, limits.alpha_max * dt)
        return v, w
    v_lo, v_hi = _rate_bounds(v_old, limits.a_max, limits.brake_max, dt)
    w_lo, w_hi = _rate_bounds(w_old, limits.alpha_max, limits.alpha_max, dt)
    if not limits.preserve_turning_radius:
        v_target = clip(v_cmd, -limits.v_max, limits.v_max)
        w_target = clip(w_cmd, -limits.w_max, limits.w_max)
        return v_old + clip(v_target - v_old, v_lo, v_hi), w_old + clip(w_target - w_old,
                                                                         w_lo, w_hi)
    # 1. one factor for both velocity limits
    with np.errstate(divide='ignore'):
        ratio = np.maximum(np.abs(v_cmd) / limits.v_max, np.abs(w_cmd) / limits.w_max)
    scale = np.where(ratio > 1.0, 1.0 / np.where(ratio > 1.0, ratio, 1.0), 1.0)
    v_target, w_target = v_cmd * scale, w_cmd * scale
    # 2. the common scale nearest 1 that both axes reach this step
    sv_lo, sv_hi = _scale_interval(v_target, np.maximum(v_old + v_lo, -limits.v_max),
                                   np.minimum(v_old + v_hi, limits.v_max))
    sw_lo, sw_hi = _scale_interval(w_target, np.maximum(w_old + w_lo, -limits.w_max),
                                   np.minimum(w_old + w_hi, limits.w_max))
    s_lo = np.maximum(np.maximum(sv_lo, sw_lo), 0.0)
    s_hi = np.minimum(sv_hi, sw_hi)
    feasible = s_lo <= s_hi
    s = np.where(feasible, clip(1.0, s_lo, s_hi), 0.0)
    # 3. otherwise each axis slews toward the scaled target alone
    v_alone = v_old + clip(v_target - v_old, v_lo, v_hi)
    w_alone = w_old + clip(w_target - w_old, w_lo, w_hi)
    # clip once more: s is a quotient, its product may overshoot a bound by one ulp
    v = np.where(feasible, clip(clip(s * v_target, v_old + v_lo, v_old + v_hi),
                                -limits.v_max, limits.v_max), v_alone)
    w = np.where(feasible, clip(clip(s * w_target, w_old + w_lo, w_old + w_hi),
                                -limits.w_max, limits.w_max), w_alone)
    return v, w


def robot_step(state: UnicycleState, v_cmd: ArrayLike, w_cmd: ArrayLike, dt: float,
               limits: RobotLimits = JACKAL_LIMITS) -> UnicycleState:
    """Advance a robot that follows (v_cmd, w_cmd) within its limits for ``dt`` [s].

    The velocities follow :func:`limit_velocity` (the platform controller's limiter), and the
    pose follows the exact arc for the new velocities held over ``dt`` (a zero-order hold, as
    a 50 Hz diff-drive controller does).
    """
    v, w = limit_velocity(v_cmd, w_cmd, state.v, state.w, dt, limits)
    x, y, yaw = unicycle_step(state.x, state.y, state.yaw, v, w, dt)
    return UnicycleState(x, y, yaw, v, w)
