"""Column decoders of the loop's fixed-layout messages, straight from their CDR bytes.

``bag evaluate`` needs a few numbers of each message (stamp, frame, position, quaternion,
twist); building a rosbags message object per message costs more than the re-run itself.
These decoders read only those fields, with :func:`struct.unpack_from` at the offsets the
little-endian CDR encoding (XCDR1, as rclpy writes it) puts them, and return numpy columns. The
values are the same float64 bits a full decode gives (tested against rosbags on the sample
bags). Anything else -- a big-endian message, a type not listed, bytes that do not fit the
layout -- returns None, and the caller decodes with rosbags (which reports bad bytes).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np

__all__ = ['FAST_TYPES', 'decode_columns', 'leading_stamp_ns']

_LE = b'\x00\x01'  # CDR_LE encapsulation identifier (the first two bytes of every message)
_HEAD = struct.Struct('<iII')  # stamp.sec, stamp.nanosec, frame_id length (with its NUL)
_U32 = struct.Struct('<I')
_STAMP = {b'\x00\x01': struct.Struct('<iI'), b'\x00\x00': struct.Struct('>iI')}

# after the header (and, for Odometry, the child frame): float64 fields read, in order
_LAYOUTS: dict[str, tuple[str, ...]] = {
    'nav_msgs/msg/Odometry': ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw'),
    'geometry_msgs/msg/PoseStamped': ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw'),
    'geometry_msgs/msg/PoseWithCovarianceStamped': ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw'),
    'geometry_msgs/msg/TwistStamped': ('lx', 'ly', 'lz', 'ax', 'ay', 'az'),
    'geometry_msgs/msg/Vector3Stamped': ('x', 'y', 'z'),
    'geometry_msgs/msg/PointStamped': ('x', 'y', 'z'),
}
# Odometry: pose covariance (36) then the twist's linear x, y after the position/quaternion
_ODOM_TWIST = struct.Struct('<36d3d3d')

FAST_TYPES = (*_LAYOUTS, 'geometry_msgs/msg/Twist', 'std_msgs/msg/Float64',
              'std_msgs/msg/Bool', 'std_msgs/msg/Float64MultiArray')
"""Message types :func:`decode_columns` reads."""


def leading_stamp_ns(data: bytes) -> int | None:
    """The stamp [ns] of a message whose first field is a Header or a builtin Time (Clock).

    It is the first thing in the CDR body (int32 sec, uint32 nanosec, either byte order), so
    the recorder reads it without decoding the rest -- an image costs what a pose does. None
    if ``data`` is not plain CDR or too short to hold a stamp.
    """
    layout = _STAMP.get(bytes(data[:2]))
    if layout is None or len(data) < 4 + layout.size:
        return None
    sec, nanosec = layout.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


def _align(offset: int, n: int) -> int:
    """Offset rounded up to a multiple of ``n`` counted from the CDR body (after 4 bytes)."""
    return offset + (-(offset - 4) % n)


def decode_columns(msgtype: str, datas: Sequence[bytes]
                   ) -> dict[str, np.ndarray | list[str]] | None:
    """Columns of ``datas`` (serialised ``msgtype`` messages), or None if not covered.

    Returns:
        For stamped types: ``t_ns`` (int64, header stamp), ``frame_id`` (list) and one float
        column per field of the layout (``x``, ``y``, ``z``, ``qx``..``qw`` for poses;
        ``lx``..``az`` for TwistStamped; Odometry adds ``child_frame_id`` and ``vx_body``,
        ``vy_body``: twist.twist.linear x, y); Twist: ``lx``..``az``; Float64 / Bool: ``data``;
        Float64MultiArray: ``rows`` (messages x values; None unless every message has as
        many) and ``labels`` (the first message's first dimension label).
    """
    if any(d[:2] != _LE for d in datas):
        return None
    try:
        if msgtype == 'std_msgs/msg/Float64':
            if any(len(d) < 12 for d in datas):
                return None
            return {'data': np.frombuffer(b''.join(d[4:12] for d in datas), dtype='<f8')
                    .astype(float)}
        if msgtype == 'std_msgs/msg/Bool':
            if any(len(d) < 5 for d in datas):
                return None
            return {'data': np.array([d[4] != 0 for d in datas], dtype=bool)}
        if msgtype == 'std_msgs/msg/Float64MultiArray':
            return _multiarray(datas)
        if msgtype == 'geometry_msgs/msg/Twist':
            six = struct.Struct('<6d')
            rows = [six.unpack_from(d, 4) for d in datas]
            arr = np.array(rows, dtype=float).reshape(-1, 6)
            return {k: arr[:, i].copy() for i, k in enumerate(('lx', 'ly', 'lz', 'ax', 'ay',
                                                                'az'))}
        fields = _LAYOUTS.get(msgtype)
        if fields is None:
            return None
        uniform = _stamped_uniform(msgtype, fields, datas)
        return uniform if uniform is not None else _stamped(msgtype, fields, datas)
    except (struct.error, UnicodeDecodeError, IndexError):
        return None


def _string(data: bytes, offset: int) -> tuple[str, int]:
    """A CDR string at ``offset`` (4-aligned length with its NUL) -> (text, next offset)."""
    offset = _align(offset, 4)
    (length,) = _U32.unpack_from(data, offset)
    start = offset + 4
    end = start + length
    if length == 0 or end > len(data) or data[end - 1] != 0:
        raise IndexError('bad string')
    return data[start:end - 1].decode('utf-8'), end


def _stamped(msgtype: str, fields: tuple[str, ...], datas: Sequence[bytes]
             ) -> dict[str, np.ndarray | list[str]]:
    n = len(datas)
    odometry = msgtype == 'nav_msgs/msg/Odometry'
    values = struct.Struct(f'<{len(fields)}d')
    t_ns = np.empty(n, dtype=np.int64)
    rows = np.empty((n, len(fields)))
    frames: list[str] = []
    children: list[str] = []
    twist = np.empty((n, 2)) if odometry else None
    for i, data in enumerate(datas):
        sec, nsec, length = _HEAD.unpack_from(data, 4)
        start = 16
        end = start + length
        if length == 0 or end > len(data) or data[end - 1] != 0:
            raise IndexError('bad frame_id')
        frames.append(data[start:end - 1].decode('utf-8'))
        offset = end
        if odometry:
            child, offset = _string(data, offset)
            children.append(child)
        offset = _align(offset, 8)
        rows[i] = values.unpack_from(data, offset)
        if twist is not None:
            rest = _ODOM_TWIST.unpack_from(data, offset + 8 * len(fields))
            twist[i, 0], twist[i, 1] = rest[36], rest[37]
        t_ns[i] = sec * 1_000_000_000 + nsec
    out: dict[str, np.ndarray | list[str]] = {'t_ns': t_ns, 'frame_id': frames}
    for k, name in enumerate(fields):
        out[name] = rows[:, k].copy()
    if twist is not None:
        out['child_frame_id'] = children
        out['vx_body'], out['vy_body'] = twist[:, 0].copy(), twist[:, 1].copy()
    return out


def _stamped_uniform(msgtype: str, fields: tuple[str, ...], datas: Sequence[bytes]
                     ) -> dict[str, np.ndarray | list[str]] | None:
    """:func:`_stamped` in one pass of numpy, for messages of one layout; None otherwise.

    A loop's stream has one frame_id (and child frame) and so one length: then every field sits
    at the same offset in every message, and a structured dtype reads the columns from the
    joined bytes -- the same bytes, so the same float64 values. Messages that differ in length
    or in their strings return None (the per-message decoder handles them).
    """
    n = len(datas)
    if n == 0 or len(set(map(len, datas))) != 1:
        return None
    first = datas[0]
    size = len(first)
    (length,) = _U32.unpack_from(first, 12)
    end = 16 + length
    if length == 0 or end > size or first[end - 1] != 0:
        raise IndexError('bad frame_id')
    frame = first[16:end - 1].decode('utf-8')
    odometry = msgtype == 'nav_msgs/msg/Odometry'
    child = ''
    offset = end
    if odometry:
        child, offset = _string(first, offset)
    offset = _align(offset, 8)
    extra = 38 if odometry else 0  # Odometry: the pose covariance, then twist linear x, y
    if offset + 8 * (len(fields) + extra) > size:
        return None
    joined = b''.join(datas)
    rows = np.frombuffer(joined, dtype=np.uint8).reshape(n, size)
    if not (rows[:, 12:offset] == rows[0, 12:offset]).all():
        return None  # the strings differ somewhere
    names = ['sec', 'nsec', *fields]
    formats = ['<i4', '<u4', *(['<f8'] * len(fields))]
    offsets = [4, 8, *(offset + 8 * k for k in range(len(fields)))]
    if odometry:
        twist = offset + 8 * (len(fields) + 36)
        names += ['vx_body', 'vy_body']
        formats += ['<f8', '<f8']
        offsets += [twist, twist + 8]
    record = np.frombuffer(joined, dtype=np.dtype(
        {'names': names, 'formats': formats, 'offsets': offsets, 'itemsize': size}))
    out: dict[str, np.ndarray | list[str]] = {
        't_ns': record['sec'].astype(np.int64) * 1_000_000_000 + record['nsec'].astype(np.int64),
        'frame_id': [frame] * n}
    for name in fields:
        out[name] = record[name].astype(float)
    if odometry:
        out['child_frame_id'] = [child] * n
        out['vx_body'] = record['vx_body'].astype(float)
        out['vy_body'] = record['vy_body'].astype(float)
    return out


def _multiarray(datas: Sequence[bytes]) -> dict[str, np.ndarray | list[str]] | None:
    """Float64MultiArray: layout (dims: label, size, stride; data_offset), then data."""
    rows = []
    labels: list[str] = []
    for data in datas:
        (ndim,) = _U32.unpack_from(data, 4)
        offset = 8
        for k in range(ndim):
            label, offset = _string(data, offset)
            if k == 0 and not rows:
                labels.append(label)
            offset = _align(offset, 4) + 8  # size, stride
        offset = _align(offset, 4) + 4  # data_offset
        (count,) = _U32.unpack_from(data, offset)
        offset = _align(offset + 4, 8)
        if offset + 8 * count > len(data):
            raise IndexError('data past the end')
        rows.append(struct.unpack_from(f'<{count}d', data, offset))
    if len({len(r) for r in rows}) > 1:
        return None
    return {'rows': np.array(rows, dtype=float).reshape(len(rows), -1), 'labels': labels}
