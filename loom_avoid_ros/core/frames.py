"""Frame sanity for tracker inputs: name accidents between frames, and tilted (y-up) trackers.

Two mistakes a tracker setup makes silently, both seen with the real drivers:

* **A frame that matches only by name.** The avoidance node pairs a world-frame perception
  message with its odometry when both carry the same ``frame_id``. vive_ros2 stamps its tracker
  Odometry with ``frame_id: odom`` by default -- the name of the Jackal's wheel/IMU odometry
  frame (REP-105) -- so LOS angles in the trackers' room frame would be taken for angles in the
  robot's odom frame although the two frames share nothing but the name.
  :func:`check_frame_pairing` tells a real pairing from such an accident where the inputs allow;
  :func:`reserved_frame_warning` flags a tracker world frame that uses a robot frame's name.
* **A tracker frame that is not z-up.** Raw OpenVR frames are y-up, and vive_ros2 publishes the
  tracker orientation in that frame; the yaw of such a quaternion is not a heading on the floor.
  :func:`tilt_warning` flags a pose whose roll or pitch exceeds what a tracker mounted flat on a
  ground robot can show.

Pure functions, no ROS: the perception emulator and the avoidance node call them on the
frame ids and quaternions they receive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ParameterError

__all__ = ['ROBOT_FRAMES', 'FramePairing', 'check_frame_pairing', 'reserved_frame_warning',
           'roll_pitch_from_quaternion', 'tilt_angle', 'tilt_warning', 'DEFAULT_TILT_LIMIT']

ROBOT_FRAMES = ('odom', 'base_link', 'base_footprint', 'map', 'earth')
"""REP-105 frame names a robot's own stack uses: a tracker world frame should not be one."""

DEFAULT_TILT_LIMIT = math.radians(30.0)
"""[rad] largest tilt of a tracker mounted flat on a ground robot before a warning."""


@dataclass(frozen=True)
class FramePairing:
    """How a perception message's frame relates to the odometry it is paired with.

    Attributes:
        kind: ``world`` (LOS angle in the odometry's frame), ``body`` (bearing relative to the
            heading, frame = the odometry's child frame), ``name_accident`` (equal names, but
            the frames are known to differ) or ``mismatch`` (no relation).
        accepted: Whether a node may use the pair.
        reason: Why, for a log line or an error (empty when accepted without remark).
    """

    kind: str
    accepted: bool
    reason: str = ''


def check_frame_pairing(perception_frame: str, odom_frame: str, odom_child_frame: str, *,
                        tracker_child_frame: str | None = None,
                        shared_frame: bool = False) -> FramePairing:
    """Whether a perception frame pairs with an odometry for a real reason or by a name accident.

    Args:
        perception_frame: The perception message's ``header.frame_id``.
        odom_frame: The odometry's ``header.frame_id``.
        odom_child_frame: The odometry's ``child_frame_id``.
        tracker_child_frame: The robot tracker's ``child_frame_id`` when the trackers publish
            nav_msgs/Odometry (None when unknown, e.g. pose messages). A world-frame pairing is
            real only when the odometry *is* the robot tracker's, i.e. has its child frame.
        shared_frame: The user declares that the trackers' world frame and the odometry frame
            are one frame (e.g. the robot's odometry is fused with the trackers): a name match
            in a robot frame name is then accepted.

    Returns:
        The pairing; ``accepted`` is False for a mismatch and for a detected name accident.

    Raises:
        ParameterError: An empty frame id (it can only ever match by accident).
    """
    for name, value in (('perception_frame', perception_frame), ('odom_frame', odom_frame),
                        ('odom_child_frame', odom_child_frame)):
        if not isinstance(value, str) or not value:
            raise ParameterError(name, f'must be a non-empty frame id, got {value!r}')
    if perception_frame == odom_child_frame and perception_frame != odom_frame:
        return FramePairing('body', True)
    if perception_frame != odom_frame:
        return FramePairing('mismatch', False,
                            f'perception in {perception_frame!r}, odometry in {odom_frame!r} '
                            f'(child {odom_child_frame!r}): neither its frame nor its child')
    if tracker_child_frame is not None and tracker_child_frame != odom_child_frame \
            and not shared_frame:
        return FramePairing(
            'name_accident', False,
            f'perception and odometry are both in a frame named {odom_frame!r}, but the '
            f'odometry is of {odom_child_frame!r} and the robot tracker of '
            f'{tracker_child_frame!r}: two different frames that share a name (vive_ros2 names '
            f'its frame odom by default; set its link_name, e.g. vive_world, or use '
            f'los_frame body)')
    if odom_frame in ROBOT_FRAMES and tracker_child_frame is None and not shared_frame:
        return FramePairing(
            'world', True,
            f'world-frame perception in {odom_frame!r}, a robot frame name (REP-105): correct '
            f'only if the trackers really publish in the robot odometry frame')
    return FramePairing('world', True)


def reserved_frame_warning(tracker_frame: str, los_frame: str = 'world') -> str | None:
    """A warning when the trackers' world frame carries a robot frame's name; None otherwise.

    Args:
        tracker_frame: ``header.frame_id`` of the tracker poses.
        los_frame: The emulator's output frame mode, ``world`` or ``body``. In ``body`` mode
            the tracker frame never reaches the avoidance node, so the name does no harm.
    """
    if los_frame not in ('world', 'body'):
        raise ParameterError('los_frame', f'expected world or body, got {los_frame!r}')
    if los_frame == 'world' and tracker_frame in ROBOT_FRAMES:
        return (f"tracker poses are in a frame named {tracker_frame!r}, a name the robot's own "
                f'stack uses (REP-105); world-frame LOS angles in it will pair with any '
                f"odometry of that frame name. Rename the driver's frame (vive_ros2: -p "
                f'link_name:=vive_world) unless the robot odometry really is in this frame')
    return None


def roll_pitch_from_quaternion(x: float, y: float, z: float, w: float) -> tuple[float, float]:
    """(roll, pitch) [rad] of a quaternion (ZYX Euler angles, REP-103), normalised first.

    Raises:
        ParameterError: A zero-norm or non-finite quaternion.
    """
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(norm) and norm > 0.0):
        raise ParameterError('quaternion', f'must be finite and non-zero, got {(x, y, z, w)}')
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch


def tilt_angle(x: float, y: float, z: float, w: float) -> float:
    """Angle [rad, 0..pi] between the pose's z axis and the frame's z axis (0 = level)."""
    norm2 = x * x + y * y + z * z + w * w
    if not (math.isfinite(norm2) and norm2 > 0.0):
        raise ParameterError('quaternion', f'must be finite and non-zero, got {(x, y, z, w)}')
    # z component of R e_z for the normalised quaternion: 1 - 2 (x^2 + y^2)
    cos_tilt = 1.0 - 2.0 * (x * x + y * y) / norm2
    return math.acos(max(-1.0, min(1.0, cos_tilt)))


def tilt_warning(quaternion: tuple[float, float, float, float],
                 limit: float = DEFAULT_TILT_LIMIT) -> str | None:
    """A warning when a tracker pose is tilted more than ``limit`` [rad]; None otherwise.

    A tracker mounted flat on a ground robot stays within a few degrees of level; 90 deg is what
    a y-up tracker frame (raw OpenVR, vive_ros2) gives, and then the yaw the emulator takes is
    not the heading on the floor.

    Args:
        quaternion: (x, y, z, w) of the pose orientation.
        limit: Largest accepted tilt [rad], in (0, pi].
    """
    if not (isinstance(limit, (int, float)) and 0.0 < limit <= math.pi):
        raise ParameterError('limit', f'must be in (0, pi] rad, got {limit!r}')
    tilt = tilt_angle(*quaternion)
    if tilt <= limit:
        return None
    roll, pitch = roll_pitch_from_quaternion(*quaternion)
    return (f'tracker pose tilted {math.degrees(tilt):.0f} deg (roll {math.degrees(roll):.0f}, '
            f'pitch {math.degrees(pitch):.0f} deg; limit {math.degrees(limit):.0f}): the tracker '
            f'frame is not z-up (a y-up OpenVR frame?) or the tracker is not mounted flat; its '
            f'yaw is not a heading on the floor')
