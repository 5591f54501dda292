"""The column decoders give the bits rosbags gives, and decline what they do not cover."""

from pathlib import Path

import numpy as np
import pytest

from loom_avoid_ros.bag.cdr import FAST_TYPES, decode_columns
from loom_avoid_ros.bag.read import open_bag

BAGS = sorted((Path(__file__).resolve().parent.parent / 'bags').glob('paper_scenario_*/'))
FIELDS = {
    'nav_msgs/msg/Odometry': {'x': 'pose.pose.position.x', 'y': 'pose.pose.position.y',
                              'z': 'pose.pose.position.z', 'qx': 'pose.pose.orientation.x',
                              'qy': 'pose.pose.orientation.y', 'qz': 'pose.pose.orientation.z',
                              'qw': 'pose.pose.orientation.w',
                              'vx_body': 'twist.twist.linear.x',
                              'vy_body': 'twist.twist.linear.y'},
    'geometry_msgs/msg/TwistStamped': {'lx': 'twist.linear.x', 'ly': 'twist.linear.y',
                                       'lz': 'twist.linear.z', 'ax': 'twist.angular.x',
                                       'ay': 'twist.angular.y', 'az': 'twist.angular.z'},
    'geometry_msgs/msg/Vector3Stamped': {'x': 'vector.x', 'y': 'vector.y', 'z': 'vector.z'},
    'geometry_msgs/msg/PointStamped': {'x': 'point.x', 'y': 'point.y', 'z': 'point.z'},
    'std_msgs/msg/Float64': {'data': 'data'},
    'std_msgs/msg/Bool': {'data': 'data'},
}


def _get(msg, path):
    for part in path.split('.'):
        msg = getattr(msg, part)
    return msg


@pytest.mark.parametrize('bag_path', BAGS, ids=[b.name for b in BAGS])
def test_columns_equal_rosbags_decode_bit_for_bit(bag_path):
    bag = open_bag(bag_path)
    checked = set()
    for name, info in bag.topics.items():
        if info.msgtype not in FIELDS:
            continue
        cols = bag.columns(name)
        assert cols is not None, name
        msgs = bag.decode(name)
        for key, path in FIELDS[info.msgtype].items():
            want = np.array([_get(m, path) for m in msgs], dtype=cols[key].dtype)
            if want.dtype == float:  # the same bits, not merely equal values
                assert cols[key].view(np.int64).tolist() == want.view(np.int64).tolist()
            else:
                assert cols[key].tolist() == want.tolist(), (name, key)
        if 't_ns' in cols:
            stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs]
            assert cols['t_ns'].tolist() == stamps
            assert cols['frame_id'] == [m.header.frame_id for m in msgs]
        if 'child_frame_id' in cols:
            assert cols['child_frame_id'] == [m.child_frame_id for m in msgs]
        checked.add(info.msgtype)
    assert {'nav_msgs/msg/Odometry', 'geometry_msgs/msg/TwistStamped',
            'std_msgs/msg/Float64', 'std_msgs/msg/Bool'} <= checked


def test_declines_what_it_does_not_cover():
    bag = open_bag(BAGS[0])
    odom = bag.raw('/odom')[1]
    assert decode_columns('sensor_msgs/msg/Range', odom[:3]) is None       # type not covered
    big_endian = [b'\x00\x00' + d[2:] for d in odom[:3]]
    assert decode_columns('nav_msgs/msg/Odometry', big_endian) is None     # CDR_BE
    assert decode_columns('nav_msgs/msg/Odometry', [odom[0][:40]]) is None  # cut short
    assert decode_columns('std_msgs/msg/Float64', [b'\x00\x01\x00\x00\x01']) is None
    assert set(FIELDS) <= set(FAST_TYPES)


@pytest.mark.parametrize('bag_path', BAGS, ids=[b.name for b in BAGS])
def test_pose_series_from_columns_equals_the_message_path(bag_path, monkeypatch):
    from loom_avoid_ros.bag import data

    fast = {k: data._poses(open_bag(bag_path), f'/{t}', 'x') for k, t in
            (('robot', 'robot/pose'), ('odom', 'odom'))}
    bag = open_bag(bag_path)
    monkeypatch.setattr(bag, 'columns', lambda topic: None)  # the rosbags message path
    for key, topic in (('robot', 'robot/pose'), ('odom', 'odom')):
        slow = data._poses(bag, f'/{topic}', 'x')
        for name in ('t_ns', 'x', 'y', 'yaw', 'vx', 'vy', 'speed'):
            assert getattr(fast[key], name).tobytes() == getattr(slow, name).tobytes(), name
        assert fast[key].frame_ids == slow.frame_ids


def test_yaw_of_bad_quaternions_is_nan_as_the_message_path():
    from loom_avoid_ros.bag.data import _yaw, _yaws

    q = np.array([[0, 0, 0.3, 0.95], [0, 0, 0, 0], [np.nan, 0, 0, 1], [0, 0, 1e-10, 0],
                  [0.1, -0.2, 0.97, -0.1], [0, 0, 1.0, -0.0]]).T
    got = _yaws(*q)
    want = np.array([_yaw(*map(float, col)) for col in q.T])
    assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize('little_endian', [True, False], ids=['le', 'be'])
def test_leading_stamp_is_the_stamp_rosbags_decodes(little_endian):
    from loom_avoid_ros.bag.cdr import leading_stamp_ns
    from loom_avoid_ros.bag.schema import jazzy_typestore

    store = jazzy_typestore()
    types = store.types
    time = types['builtin_interfaces/msg/Time']
    header = types['std_msgs/msg/Header']
    stamps = [(0, 0), (7, 999_999_999), (-3, 5), (2**31 - 1, 1)]
    for sec, nanosec in stamps:
        stamp = time(sec=sec, nanosec=nanosec)
        image = types['sensor_msgs/msg/Image'](
            header=header(stamp=stamp, frame_id='camera'), height=1, width=3,
            encoding='mono8', is_bigendian=0, step=3, data=np.arange(3, dtype=np.uint8))
        for msg, msgtype in ((image, 'sensor_msgs/msg/Image'),
                             (types['rosgraph_msgs/msg/Clock'](clock=stamp),
                              'rosgraph_msgs/msg/Clock')):
            data = bytes(store.serialize_cdr(msg, msgtype, little_endian=little_endian))
            assert leading_stamp_ns(data) == sec * 1_000_000_000 + nanosec, (msgtype, sec)


def test_leading_stamp_declines_bytes_that_are_not_plain_cdr():
    from loom_avoid_ros.bag.cdr import leading_stamp_ns

    assert leading_stamp_ns(b'') is None
    assert leading_stamp_ns(b'\x00\x01\x00\x00\x01\x00') is None  # too short for a stamp
    assert leading_stamp_ns(b'\x00\x03\x00\x00' + bytes(8)) is None  # not CDR_LE / CDR_BE
