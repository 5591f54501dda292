"""nav_msgs/Odometry straight to and from its CDR bytes, for the lockstep simulation's hot path.

An rclpy Odometry is ~40 nested Python objects with two 36-element covariance arrays: building
one, converting it for ``publish`` and converting a received one back cost more than the rest
of a lockstep step's Python (profiled). In lockstep the sim publishes its tracker and odometry
streams as the serialised bytes :func:`odometry_bytes` packs (``Publisher.publish`` takes
bytes), and the perception emulator and the avoidance node subscribe with ``raw=True`` and read
the few fields they use with :func:`odometry_fields`. The bytes are the little-endian CDR
(XCDR1) rclpy writes -- tested equal to ``rclpy.serialization.serialize_message`` -- so every
other subscriber (a recorder, ``ros2 topic echo``) sees ordinary messages. Anything the reader
does not expect (big-endian, a short or malformed message) returns None and the caller
deserialises the usual way. Real-robot (non-lockstep) nodes do not use this module.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from ..core.angles import yaw_from_quaternion
from ..core.errors import LoomAvoidError
from .common import TrackerSample

__all__ = ['OdometryFields', 'odometry_bytes', 'odometry_fields', 'tracker_from_fields']

_HEAD = struct.Struct('<4siI')  # encapsulation, stamp.sec, stamp.nanosec
_U32 = struct.Struct('<I')
_POSE = struct.Struct('<7d')  # position x, y, z, orientation x, y, z, w
_TWIST_AT = 8 * (7 + 36)  # twist.twist.linear after the pose and its covariance [bytes]
_TWIST = struct.Struct('<6d')  # linear x, y, z, angular x, y, z
_BODY = 8 * (7 + 36 + 6 + 36)  # the doubles after the strings [bytes]
_ZERO_COV = bytes(8 * 36)
_ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR little endian, no options


def _pad(offset: int, n: int) -> int:
    """Padding that aligns ``offset`` to ``n``, counted from the CDR body (after 4 bytes)."""
    return -(offset - 4) % n


def _string(text: str, offset: int) -> bytes:
    """A CDR string (length with its NUL, the bytes, the NUL) written at ``offset``."""
    raw = text.encode('utf-8') + b'\x00'
    return bytes(_pad(offset, 4)) + _U32.pack(len(raw)) + raw


def odometry_bytes(stamp_ns: int, frame_id: str, child_frame_id: str, x: float, y: float,
                   quaternion: tuple[float, float, float, float], speed: float,
                   turn_rate: float) -> bytes:
    """A serialised Odometry, as the sim's tracker message holds it.

    Pose x, y [m] and ``quaternion``; twist linear.x [m/s] and angular.z [rad/s] (body frame);
    z, the other twist components and the covariances zero.
    """
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    out = bytearray(_HEAD.pack(_ENCAPSULATION, sec, nanosec))
    out += _string(frame_id, len(out))
    out += _string(child_frame_id, len(out))
    out += bytes(_pad(len(out), 8))
    qx, qy, qz, qw = quaternion
    out += _POSE.pack(float(x), float(y), 0.0, qx, qy, qz, qw) + _ZERO_COV
    out += _TWIST.pack(float(speed), 0.0, 0.0, 0.0, 0.0, float(turn_rate)) + _ZERO_COV
    return bytes(out)


@dataclass(frozen=True)
class OdometryFields:
    """The fields of an Odometry the nodes read (see :func:`odometry_fields`).

    Attributes:
        sec: header.stamp.sec.
        nanosec: header.stamp.nanosec.
        frame_id: header.frame_id.
        child_frame_id: child_frame_id.
        pose: position x, y, z [m], orientation x, y, z, w.
        linear: twist.twist.linear x, y, z [m/s] (child frame).
    """

    sec: int
    nanosec: int
    frame_id: str
    child_frame_id: str
    pose: tuple[float, ...]
    linear: tuple[float, float, float]

    @property
    def stamp_ns(self) -> int:
        """The stamp as integer nanoseconds."""
        return self.sec * 1_000_000_000 + self.nanosec


def _read_string(data: bytes, offset: int) -> tuple[str, int]:
    offset += _pad(offset, 4)
    (length,) = _U32.unpack_from(data, offset)
    start = offset + 4
    end = start + length
    if length == 0 or end > len(data) or data[end - 1] != 0:
        raise ValueError('bad string')
    return data[start:end - 1].decode('utf-8'), end


def odometry_fields(data: bytes) -> OdometryFields | None:
    """A serialised Odometry's stamp, frames, pose and linear twist.

    None if it is not readable here (big-endian, truncated or malformed): deserialise it the
    usual way then.
    """
    try:
        if data[:2] != _ENCAPSULATION[:2]:
            return None
        _, sec, nanosec = _HEAD.unpack_from(data, 0)
        frame_id, offset = _read_string(data, 12)
        child, offset = _read_string(data, offset)
        offset += _pad(offset, 8)
        if offset + _BODY > len(data):
            return None
        pose = _POSE.unpack_from(data, offset)
        linear = _TWIST.unpack_from(data, offset + _TWIST_AT)[:3]
    except (struct.error, ValueError):  # UnicodeDecodeError is a ValueError
        return None
    return OdometryFields(sec, nanosec, frame_id, child, pose, linear)


def tracker_from_fields(f: OdometryFields) -> TrackerSample:
    """:func:`~.common.tracker_from_msg` of the Odometry ``f`` was read from (same operations).

    Raises:
        LoomAvoidError: Non-finite values or a zero-norm quaternion.
    """
    px, py, _, qx, qy, qz, qw = f.pose
    if not (math.isfinite(px) and math.isfinite(py)):
        raise LoomAvoidError(f'non-finite position ({px}, {py})')
    yaw = yaw_from_quaternion(qx, qy, qz, qw)
    stamp = f.sec + f.nanosec * 1e-9
    lx, ly, _ = f.linear
    if not (math.isfinite(lx) and math.isfinite(ly)):
        raise LoomAvoidError(f'non-finite twist ({lx}, {ly})')
    c, s = math.cos(yaw), math.sin(yaw)
    return TrackerSample(stamp, f.frame_id, px, py, yaw, c * lx - s * ly, s * lx + c * ly, lx)
