"""nav_msgs/Odometry straight to and from its CDR bytes, for the lockstep simulation's hot path.

An rclpy Odometry is ~40 nested Python objects with two 36-element covariance arrays: building
one, converting it for ``publish`` and converting a received one back cost more than the rest
of a lockstep step's Python (profiled). In lockstep the sim publishes its tracker and odometry
streams as the serialised bytes :func:`odometry_bytes` packs (``Publisher.publish`` takes
bytes), and the perception emulator and the avoidance node subscribe with ``raw=True`` and read
the few fields they use with :func:`odometry_fields`. The lockstep's small messages
(perception, perception/frame, cmd_vel) go the same way: :func:`vector3_stamped_bytes`,
:func:`time_reference_bytes` and :func:`twist_stamped_bytes` out, :func:`read_message` in (a
read-only view with the fields the callbacks use). The bytes are the little-endian CDR
(XCDR1) rclpy writes -- tested equal to ``rclpy.serialization.serialize_message`` -- so every
other subscriber (a recorder, ``ros2 topic echo``) sees ordinary messages. Anything the reader
does not expect (big-endian, a short or malformed message) returns None and the caller
deserialises the usual way. Real-robot (non-lockstep) nodes do not use this module.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any, NamedTuple

from rclpy.serialization import deserialize_message

from ..core.angles import yaw_from_quaternion
from ..core.errors import LoomAvoidError
from .common import TrackerSample

__all__ = ['OdometryFields', 'odometry_bytes', 'odometry_fields', 'tracker_from_fields',
           'vector3_stamped_bytes', 'time_reference_bytes', 'twist_stamped_bytes',
           'read_message', 'Stamp', 'HeaderView', 'Vector3View', 'Vector3StampedView',
           'TimeReferenceView', 'TwistView', 'TwistStampedView', 'MultiArrayView',
           'float64_multiarray_bytes']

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


# the small lockstep messages: bytes out, and read-only views in (the fields the callbacks use)

class Stamp(NamedTuple):
    """builtin_interfaces/Time as the callbacks read it."""

    sec: int
    nanosec: int


class HeaderView(NamedTuple):
    """std_msgs/Header as the callbacks read it."""

    stamp: Stamp
    frame_id: str


class Vector3View(NamedTuple):
    """geometry_msgs/Vector3 as the callbacks read it."""

    x: float
    y: float
    z: float


class Vector3StampedView(NamedTuple):
    """geometry_msgs/Vector3Stamped as the callbacks read it."""

    header: HeaderView
    vector: Vector3View


class TimeReferenceView(NamedTuple):
    """sensor_msgs/TimeReference as the callbacks read it."""

    header: HeaderView
    time_ref: Stamp
    source: str


class TwistView(NamedTuple):
    """geometry_msgs/Twist as the callbacks read it."""

    linear: Vector3View
    angular: Vector3View


class TwistStampedView(NamedTuple):
    """geometry_msgs/TwistStamped as the callbacks read it."""

    header: HeaderView
    twist: TwistView


_TIME = struct.Struct('<iI')
_THREE = struct.Struct('<3d')
_SIX = struct.Struct('<6d')


def _header_bytes(stamp_ns: int, frame_id: str) -> bytearray:
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    out = bytearray(_HEAD.pack(_ENCAPSULATION, sec, nanosec))
    out += _string(frame_id, len(out))
    return out


def _read_header(data: bytes) -> tuple[HeaderView, int]:
    if data[:2] != _ENCAPSULATION[:2]:
        raise ValueError('not little-endian CDR')
    _, sec, nanosec = _HEAD.unpack_from(data, 0)
    frame_id, offset = _read_string(data, 12)
    return HeaderView(Stamp(sec, nanosec), frame_id), offset


def vector3_stamped_bytes(stamp_ns: int, frame_id: str, x: float, y: float, z: float) -> bytes:
    """A serialised geometry_msgs/Vector3Stamped."""
    out = _header_bytes(stamp_ns, frame_id)
    out += bytes(_pad(len(out), 8)) + _THREE.pack(float(x), float(y), float(z))
    return bytes(out)


def time_reference_bytes(stamp_ns: int, frame_id: str, ref_sec: int, ref_nanosec: int,
                         source: str) -> bytes:
    """A serialised sensor_msgs/TimeReference."""
    out = _header_bytes(stamp_ns, frame_id)
    out += bytes(_pad(len(out), 4)) + _TIME.pack(int(ref_sec), int(ref_nanosec))
    out += _string(source, len(out))
    return bytes(out)


def twist_stamped_bytes(stamp_ns: int, frame_id: str, linear_x: float,
                        angular_z: float) -> bytes:
    """A serialised geometry_msgs/TwistStamped: linear.x [m/s], angular.z [rad/s], rest zero."""
    out = _header_bytes(stamp_ns, frame_id)
    out += bytes(_pad(len(out), 8)) + _SIX.pack(float(linear_x), 0.0, 0.0, 0.0, 0.0,
                                                 float(angular_z))
    return bytes(out)


def read_message(data: bytes, msg_type: Any) -> Any:
    """A received lockstep message as a read-only view (or, if unreadable here, the message).

    Vector3Stamped, TimeReference, TwistStamped and Float64MultiArray (its values) are read
    with :mod:`struct`; anything that
    does not fit their layout is deserialised by rclpy (which reports bad bytes).
    """
    try:
        name = msg_type.__name__
        if name == 'Float64MultiArray':
            if data[:2] == _ENCAPSULATION[:2]:
                return _read_multiarray(data)
            return deserialize_message(data, msg_type)
        header, offset = _read_header(data)
        if name == 'Vector3Stamped':
            offset += _pad(offset, 8)
            if offset + 24 <= len(data):
                return Vector3StampedView(header, Vector3View(*_THREE.unpack_from(data, offset)))
        elif name == 'TimeReference':
            offset += _pad(offset, 4)
            ref = Stamp(*_TIME.unpack_from(data, offset))
            source, _ = _read_string(data, offset + 8)
            return TimeReferenceView(header, ref, source)
        elif name == 'TwistStamped':
            offset += _pad(offset, 8)
            if offset + 48 <= len(data):
                v = _SIX.unpack_from(data, offset)
                return TwistStampedView(header, TwistView(Vector3View(*v[:3]),
                                                          Vector3View(*v[3:])))
    except (struct.error, ValueError):  # UnicodeDecodeError is a ValueError
        pass
    return deserialize_message(data, msg_type)


class MultiArrayView(NamedTuple):
    """std_msgs/Float64MultiArray as the callbacks read it (the values only)."""

    data: tuple[float, ...]


def float64_multiarray_bytes(label: str, values: tuple[float, ...]) -> bytes:
    """A serialised std_msgs/Float64MultiArray.

    One dimension (``label``, size = stride = the number of values), data_offset 0, then the
    values.
    """
    n = len(values)
    out = bytearray(_ENCAPSULATION) + _U32.pack(1)
    out += _string(label, len(out))
    out += bytes(_pad(len(out), 4)) + struct.pack('<III', n, n, 0) + _U32.pack(n)
    out += bytes(_pad(len(out), 8)) + struct.pack(f'<{n}d', *values)
    return bytes(out)


def _read_multiarray(data: bytes) -> MultiArrayView:
    (ndim,) = _U32.unpack_from(data, 4)
    offset = 8
    for _ in range(ndim):
        _, offset = _read_string(data, offset)
        offset += _pad(offset, 4) + 8  # size, stride
    offset += _pad(offset, 4) + 4  # data_offset
    (count,) = _U32.unpack_from(data, offset)
    offset += 4
    offset += _pad(offset, 8)
    if offset + 8 * count > len(data):
        raise ValueError('data past the end')
    return MultiArrayView(struct.unpack_from(f'<{count}d', data, offset))
