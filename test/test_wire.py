"""nodes/wire.py: Odometry bytes equal rclpy's serialisation; reading them equals the message path.

Also the bag column decoder's one-layout pass (bag/cdr.py) against its per-message decoder.
"""

import math
import struct

from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.serialization import serialize_message

from loom_avoid_ros.bag import cdr
from loom_avoid_ros.core.angles import quaternion_from_yaw
from loom_avoid_ros.core.errors import LoomAvoidError
from loom_avoid_ros.nodes.common import tracker_from_msg
from loom_avoid_ros.nodes.wire import odometry_bytes, odometry_fields, tracker_from_fields

frame = st.text(st.characters(codec='utf-8', exclude_characters='\x00'), max_size=9)


def bits(x):
    return struct.pack('<d', float(x))


value = st.one_of(st.floats(-1e3, 1e3), st.sampled_from([0.0, -0.0, math.nan, math.inf]))


def odometry(stamp_ns, frame_id, child, x, y, q, vx, vy, wz):
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id, msg.child_frame_id = frame_id, child
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = vx, vy
    msg.twist.twist.angular.z = wz
    return msg


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**40), frame, frame, value, value, st.floats(-7.0, 7.0), value, value)
def test_odometry_bytes_are_the_message_rclpy_serialises(stamp_ns, frame_id, child, x, y, yaw,
                                                         speed, turn_rate):
    """Same length, and the same bytes except the CDR padding (rclpy leaves it unset)."""
    q = quaternion_from_yaw(yaw)
    data = odometry_bytes(stamp_ns, frame_id, child, x, y, q, speed, turn_rate)
    reference = serialize_message(odometry(stamp_ns, frame_id, child, x, y, q, speed, 0.0,
                                           turn_rate))
    assert len(data) == len(reference)
    end_frame = 16 + len(frame_id.encode()) + 1
    child_at = end_frame + (-(end_frame - 4) % 4)
    end_child = child_at + 4 + len(child.encode()) + 1
    padding = set(range(end_frame, child_at)) | set(
        range(end_child, end_child + (-(end_child - 4) % 8)))
    assert [b for i, b in enumerate(data) if i not in padding] == [
        b for i, b in enumerate(reference) if i not in padding]
    assert all(data[i] == 0 for i in padding)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**40), frame, frame, value, value,
       st.tuples(value, value, value, value), value, value)
def test_reading_odometry_bytes_equals_tracker_from_msg(stamp_ns, frame_id, child, x, y, q,
                                                        vx, vy):
    """odometry_fields + tracker_from_fields == tracker_from_msg, value for value or error."""
    msg = odometry(stamp_ns, frame_id, child, x, y, q, vx, vy, 0.3)
    fields = odometry_fields(serialize_message(msg))
    assert fields is not None
    assert (fields.frame_id, fields.child_frame_id) == (frame_id, child)
    assert fields.stamp_ns == stamp_ns
    try:
        expected = tracker_from_msg(msg)
    except LoomAvoidError as exc:
        try:
            tracker_from_fields(fields)
        except LoomAvoidError as got:
            assert str(got) == str(exc)
        else:
            raise AssertionError('tracker_from_fields accepted what tracker_from_msg rejects')
        return
    assert tracker_from_fields(fields) == expected


def test_unreadable_bytes_return_none():
    data = serialize_message(odometry(5, 'map', 'base_link', 1.0, 2.0, (0, 0, 0, 1), 0, 0, 0))
    assert odometry_fields(data) is not None
    assert odometry_fields(b'\x01\x00' + data[2:]) is None  # big-endian
    assert odometry_fields(data[:60]) is None  # truncated
    assert odometry_fields(data[:12] + b'\xff\xff\x00\x00' + data[16:]) is None  # bad string


def test_one_layout_columns_equal_the_per_message_decoder():
    """bag/cdr.py's numpy pass == its message-by-message pass; mixed layouts take the latter."""
    msgs = [serialize_message(odometry(k * 20_000_000, 'map', 'base_link', 0.1 * k, -0.2 * k,
                                       quaternion_from_yaw(0.01 * k), 0.4, 0.01, 0.2))
            for k in range(40)]
    mixed = msgs[:20] + [serialize_message(odometry(
        k, 'odom', 'base', 1.0, 2.0, (0.0, 0.0, 0.0, 1.0), 0.1, 0.0, 0.0)) for k in range(5)]
    fields = cdr._LAYOUTS['nav_msgs/msg/Odometry']
    assert cdr._stamped_uniform('nav_msgs/msg/Odometry', fields, mixed) is None
    for datas in (msgs, mixed):
        fast = cdr.decode_columns('nav_msgs/msg/Odometry', datas)
        slow = cdr._stamped('nav_msgs/msg/Odometry', fields, datas)
        assert fast.keys() == slow.keys()
        for key, column in slow.items():
            if isinstance(column, np.ndarray):
                assert fast[key].dtype == column.dtype
                assert fast[key].tobytes() == column.tobytes(), key
            else:
                assert fast[key] == column, key


def _same_but_padding(ours, reference, padding):
    assert len(ours) == len(reference)
    assert [b for i, b in enumerate(ours) if i not in padding] == [
        b for i, b in enumerate(reference) if i not in padding]


def _after_string(start, text):
    """Offset after a CDR string whose length field is at ``start``."""
    return start + 4 + len(text.encode()) + 1


def _pad_range(offset, n):
    return set(range(offset, offset + (-(offset - 4) % n)))


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**40), frame, frame, value, value, value)
def test_small_lockstep_messages_are_rclpys_and_read_back(stamp_ns, frame_id, source, x, y, z):
    """Vector3Stamped, TimeReference, TwistStamped, Float64MultiArray: bytes == rclpy's but the
    padding, and read_message gives the fields the callbacks use."""
    from geometry_msgs.msg import TwistStamped, Vector3Stamped
    from sensor_msgs.msg import TimeReference
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

    from loom_avoid_ros.nodes import wire

    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    end = _after_string(12, frame_id)
    v = Vector3Stamped()
    v.header.stamp.sec, v.header.stamp.nanosec, v.header.frame_id = sec, nanosec, frame_id
    v.vector.x, v.vector.y, v.vector.z = x, y, z
    ours = wire.vector3_stamped_bytes(stamp_ns, frame_id, x, y, z)
    _same_but_padding(ours, serialize_message(v), _pad_range(end, 8))
    view = wire.read_message(serialize_message(v), Vector3Stamped)
    assert (view.header.stamp.sec, view.header.stamp.nanosec, view.header.frame_id) == (
        sec, nanosec, frame_id)
    assert [bits(a) for a in view.vector] == [bits(a) for a in (x, y, z)]

    r = TimeReference()
    r.header.stamp.sec, r.header.stamp.nanosec, r.header.frame_id = sec, nanosec, frame_id
    r.time_ref.sec, r.source = -1, source
    ours = wire.time_reference_bytes(stamp_ns, frame_id, -1, 0, source)
    ref_at = end + (-(end - 4) % 4)
    _same_but_padding(ours, serialize_message(r), _pad_range(end, 4) | _pad_range(ref_at + 8, 4))
    view = wire.read_message(serialize_message(r), TimeReference)
    assert (view.time_ref.sec, view.time_ref.nanosec, view.source) == (-1, 0, source)

    t = TwistStamped()
    t.header.stamp.sec, t.header.stamp.nanosec, t.header.frame_id = sec, nanosec, frame_id
    t.twist.linear.x, t.twist.angular.z = x, z
    ours = wire.twist_stamped_bytes(stamp_ns, frame_id, x, z)
    _same_but_padding(ours, serialize_message(t), _pad_range(end, 8))
    view = wire.read_message(serialize_message(t), TwistStamped)
    assert (bits(view.twist.linear.x), bits(view.twist.angular.z)) == (bits(x), bits(z))

    values = (x, y, z, 1.0, -0.0)
    m = Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension(
        label=frame_id, size=5, stride=5)]), data=list(values))
    ours = wire.float64_multiarray_bytes(frame_id, values)
    at = _after_string(8, frame_id)
    count_at = at + (-(at - 4) % 4) + 12
    _same_but_padding(ours, serialize_message(m), _pad_range(at, 4) | _pad_range(count_at + 4, 8))
    view = wire.read_message(serialize_message(m), Float64MultiArray)
    assert [bits(a) for a in view.data] == [bits(a) for a in values]


def test_read_message_falls_back_to_rclpy_on_other_bytes():
    from geometry_msgs.msg import Vector3Stamped

    from loom_avoid_ros.nodes import wire

    data = wire.vector3_stamped_bytes(5, 'map', 1.0, 2.0, 3.0)
    short = data[:20]
    try:
        wire.read_message(short, Vector3Stamped)
    except Exception as exc:  # noqa: BLE001 - rclpy's own error on bad bytes
        assert 'wire' not in type(exc).__module__
    else:
        raise AssertionError('truncated bytes were read')
