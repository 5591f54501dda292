"""Scalar fast path of the camera model's frame for one robot and one obstacle.

:meth:`~.perception.PerceptionModel.observe` on 0-d numpy arrays costs ~100 µs a frame (the
perception emulator's largest share of a lockstep step); this is the same frame on Python
floats, bit for bit: :func:`~.geometry.los_geometry`, :func:`~.perception.frame_outcome` and
:func:`~.angles.wrap_angle` for one element, in the same operations and order. The elementary
functions whose rounding ``math`` and numpy may not share (hypot, arctan2, rint, minimum) are
numpy's own ufuncs, called on floats. Inputs that are not all finite, or a zero range, return
None: the caller runs the array path, which owns those cases (and their warnings). Tested equal
to the array path on random frames (``test/test_fast_perception.py``).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from .geometry import los_geometry

__all__ = ['RangeTruth', 'range_truth', 'scalar_frame', 'scalar_range']

_TWO_PI = 2.0 * math.pi
_INV_TWO_PI = 1.0 / _TWO_PI
_hypot, _arctan2, _rint, _minimum = np.hypot, np.arctan2, np.rint, np.minimum
_isfinite = math.isfinite
# reason codes of perception.Reason (not imported: perception imports this module)
_DETECTED, _INVALID_INPUT, _OUT_OF_RANGE, _OUT_OF_FOV, _DROPOUT = 0, 1, 2, 3, 4


def _wrap(a: float) -> float:
    """:func:`~.angles.wrap_angle` of one finite float (same operations)."""
    wrapped = a - _TWO_PI * float(_rint(a * _INV_TWO_PI))
    return wrapped + _TWO_PI if wrapped <= -math.pi else wrapped


def _pair(value: Any) -> tuple[float, float] | None:
    """Two floats from an (x, y) pair (tuple, list or shape-(2,) array), else None."""
    if isinstance(value, np.ndarray) and value.shape != (2,):
        return None
    try:
        x, y = value
        return float(x), float(y)
    except (TypeError, ValueError):
        return None


def scalar_frame(cfg: Any, robot_xy: Any, robot_vxy: Any, robot_yaw: Any, obstacle_xy: Any,
                 obstacle_vxy: Any, noise: tuple[float, float, float], drop: float
                 ) -> tuple[int, float, float, float] | None:
    """One frame's (reason, LOS [rad], LOS rate [rad/s], loom [1/s]) on floats, or None.

    Args:
        cfg: The :class:`~.perception.PerceptionConfig`.
        robot_xy: Robot position (x, y) [m].
        robot_vxy: Robot velocity [m/s].
        robot_yaw: Robot heading [rad] (a float or 0-d array).
        obstacle_xy: Obstacle position [m].
        obstacle_vxy: Obstacle velocity [m/s].
        noise: The frame's three standard normals (LOS, LOS rate, loom).
        drop: The frame's uniform draw (dropout).

    Returns:
        What :func:`~.perception.frame_outcome` gives for this frame (values meaningful where
        the reason is DETECTED), or None when the inputs are not a finite single frame with a
        positive range: then use the array path.
    """
    if isinstance(robot_yaw, np.ndarray) and robot_yaw.ndim != 0:
        return None
    parts = [_pair(v) for v in (robot_xy, robot_vxy, obstacle_xy, obstacle_vxy)]
    if any(p is None for p in parts):
        return None
    (rx, ry), (rvx, rvy), (ox, oy), (ovx, ovy) = parts  # type: ignore[misc]
    yaw = float(robot_yaw)
    values = (rx, ry, rvx, rvy, ox, oy, ovx, ovy, yaw)
    if not all(_isfinite(v) for v in values):
        return None
    # los_geometry
    dx, dy = ox - rx, oy - ry
    dvx, dvy = ovx - rvx, ovy - rvy
    rho = float(_hypot(dx, dy))
    rho2 = rho * rho
    if not (rho > 0.0 and rho2 > 0.0 and _isfinite(rho2)):
        return None  # coincident, or a range whose square under- or overflows
    los = float(_arctan2(dy, dx))
    if los == -math.pi:
        los = math.pi
    los_rate = (dx * dvy - dy * dvx) / rho2
    rho_dot = (dx * dvx + dy * dvy) / rho
    # frame_outcome
    finite = _isfinite(los_rate) and _isfinite(rho_dot)
    reason = _DETECTED
    if drop < cfg.dropout:
        reason = _DROPOUT
    if abs(_wrap(los - yaw - cfg.camera_yaw)) > cfg.fov / 2.0:
        reason = _OUT_OF_FOV
    if rho > cfg.max_range:
        reason = _OUT_OF_RANGE
    if not finite:
        return None  # the array path owns non-finite geometry
    m_los = los + cfg.los_noise_std * noise[0]
    if not _isfinite(m_los):
        return None
    m_los = _wrap(m_los)
    m_rate = los_rate + cfg.los_rate_noise_std * noise[1]
    m_loom = float(_minimum(rho_dot / rho + cfg.loom_noise_std * noise[2], 0.0))
    if reason == _DETECTED and not (_isfinite(m_rate) and _isfinite(m_loom)):
        reason = _INVALID_INPUT
    return reason, m_los, m_rate, m_loom


def scalar_range(robot_xy: Any, robot_vxy: Any, obstacle_xy: Any, obstacle_vxy: Any
                 ) -> tuple[float, float] | None:
    """(rho [m], rho_dot [m/s]) of :func:`~.geometry.los_geometry` for one pair, on floats.

    None unless every input is finite and the range positive (then use ``los_geometry``).
    """
    parts = [_pair(v) for v in (robot_xy, robot_vxy, obstacle_xy, obstacle_vxy)]
    if any(p is None for p in parts):
        return None
    (rx, ry), (rvx, rvy), (ox, oy), (ovx, ovy) = parts  # type: ignore[misc]
    if not all(_isfinite(v) for v in (rx, ry, rvx, rvy, ox, oy, ovx, ovy)):
        return None
    dx, dy = ox - rx, oy - ry
    rho = float(_hypot(dx, dy))
    if not (rho > 0.0 and _isfinite(rho)):
        return None
    return rho, (dx * (ovx - rvx) + dy * (ovy - rvy)) / rho


class RangeTruth(NamedTuple):
    """True range [m] and range rate [m/s] of one step."""

    rho: float
    rho_dot: float


def range_truth(robot: Any, obstacle: Any) -> Any:
    """The sim's ground truth: true range and range rate (``rho``, ``rho_dot``).

    On floats where it can (:func:`.scalar_range`: the same bits), else :func:`.los_geometry`.
    """
    try:
        v, yaw, s, h = (float(a) for a in (robot.v, robot.yaw, obstacle.speed, obstacle.heading))
    except (TypeError, ValueError):
        v = None
    if v is not None:
        cos, sin = np.cos, np.sin  # velocity_xy's own ufuncs, on floats
        out = scalar_range((robot.x, robot.y), (v * float(cos(yaw)), v * float(sin(yaw))),
                           (obstacle.x, obstacle.y),
                           (s * float(cos(h)), s * float(sin(h))))
        if out is not None:
            return RangeTruth(*out)
    return los_geometry(robot.position_xy(), robot.velocity_xy(), obstacle.position_xy(),
                        obstacle.velocity_xy())
