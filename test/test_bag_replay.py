"""Replay: a committed bag drives the avoidance node to the recorded commands; player options."""

import contextlib
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from loom_avoid_ros.bag.read import open_bag
from loom_avoid_ros.bag.record import PARAMS_KEY, BagWriter
from loom_avoid_ros.bag.schema import jazzy_typestore
from loom_avoid_ros.launcher import NodeProcess, _die_with_parent

from conftest import spin_until

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / 'bags'
CLI = [sys.executable, '-m', 'loom_avoid_ros']
TOLERANCE = 1e-9  # [rad/s], [m/s]: same bytes in, same code -> the same doubles out

pytestmark = pytest.mark.ros


@contextlib.contextmanager
def player(args, log_path):
    """The replay command as a process that never outlives the test."""
    with open(log_path, 'wb') as log:
        proc = subprocess.Popen([*CLI, 'replay', *map(str, args)], stdout=log,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True, preexec_fn=_die_with_parent)
        try:
            yield proc
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def recorded_commands(bag, until_s):
    store = jazzy_typestore()
    _, datas = bag.raw('/cmd_vel')
    out = {}
    for data in datas:
        msg = store.deserialize_cdr(data, 'geometry_msgs/msg/TwistStamped')
        ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        if ns <= until_s * 1e9 and ns not in out:
            out[ns] = (msg.twist.linear.x, msg.twist.angular.z)
    return out


def test_replayed_bag_drives_the_avoidance_node_to_the_recorded_commands(ros, tmp_path):
    """The controller's regression test: recorded perception + odometry in, same commands out."""
    from geometry_msgs.msg import TwistStamped
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    context, executor = ros
    bag_dir = BAGS / 'paper_scenario_1'
    bag = open_bag(bag_dir)
    until = 10.0  # the first 10 s hold both engagements (3.7-7.7 s and 7.8-8.9 s)
    expected = recorded_commands(bag, until)
    params = tmp_path / 'params.yaml'
    params.write_text(bag.custom_data[PARAMS_KEY])
    node = Node('collector', context=context)
    got = {}

    def on_cmd(msg):
        ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        got.setdefault(ns, (msg.twist.linear.x, msg.twist.angular.z))

    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(TwistStamped, '/cmd_vel', on_cmd, qos)
    executor.add_node(node)
    avoidance = NodeProcess('avoidance', ['--ros-args', '--params-file', str(params)],
                            tmp_path / 'avoidance.log')
    try:
        spin_until(executor, lambda: node.count_publishers('/cmd_vel') >= 1, 30)
        with player([bag_dir, '--topics', '/perception', '/perception/frame', '/odom',
                     '--rate', 2, '--duration', until, '--wait', 30],
                    tmp_path / 'player.log') as proc:
            spin_until(executor, lambda: len(got) >= len(expected) or proc.poll() not in (
                None, 0), 60)
            deadline = time.monotonic() + 10
            while proc.poll() is None and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            assert proc.returncode == 0, (tmp_path / 'player.log').read_text()
    finally:
        avoidance.stop()
        executor.remove_node(node)
        node.destroy_node()
    assert len(expected) == 501
    missing = sorted(set(expected) - set(got))
    assert not missing, f'{len(missing)} recorded steps without a command, first {missing[:3]}'
    worst_v = max(abs(got[t][0] - v) for t, (v, _) in expected.items())
    worst_w = max(abs(got[t][1] - w) for t, (_, w) in expected.items())
    assert worst_v <= TOLERANCE and worst_w <= TOLERANCE, (worst_v, worst_w)
    # the replay covered the avoidance manoeuvre, not only straight tracking
    assert max(abs(w) for _, w in expected.values()) >= 3.9


def synthetic_bag(path):
    """/a: Float64 every 0.1 s from t = 1 s (10 messages); /b: String at 1.05 s; /clock."""
    store = jazzy_typestore()
    from rosbags.typesys.stores.ros2_jazzy import (builtin_interfaces__msg__Time as Time,
                                                   rosgraph_msgs__msg__Clock as Clock,
                                                   std_msgs__msg__Float64 as Float64,
                                                   std_msgs__msg__String as String)
    from loom_avoid_ros.bag.record import qos_dict

    with BagWriter(path) as w:
        a = w.add_topic('/a', 'std_msgs/msg/Float64', [qos_dict(reliability='reliable')])
        b = w.add_topic('/b', 'std_msgs/msg/String', [qos_dict(reliability='reliable')])
        c = w.add_topic('/clock', 'rosgraph_msgs/msg/Clock', [qos_dict()])
        for k in range(10):
            ns = 10**9 + k * 10**8
            w.write(c, ns, store.serialize_cdr(Clock(clock=Time(sec=ns // 10**9,
                                                                nanosec=ns % 10**9)),
                                               'rosgraph_msgs/msg/Clock'))
            w.write(a, ns, store.serialize_cdr(Float64(data=float(k)), 'std_msgs/msg/Float64'))
        w.write(b, 1_050_000_000, store.serialize_cdr(String(data='hello'),
                                                      'std_msgs/msg/String'))
    return path


def test_replay_rate_start_selection_remap_loop_and_clock(ros, tmp_path):
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64, String

    context, executor = ros
    bag = synthetic_bag(tmp_path / 'synthetic')
    node = Node('listener', context=context)
    received, strings, clocks = [], [], []
    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(Float64, '/x', lambda m: received.append((time.monotonic(),
                                                                        m.data)), reliable)
    node.create_subscription(String, '/b', lambda m: strings.append(m.data), reliable)
    node.create_subscription(Clock, '/clock', lambda m: clocks.append(
        (time.monotonic(), m.clock.sec * 10**9 + m.clock.nanosec)), reliable)
    node.create_subscription(Float64, '/a', lambda m: pytest.fail('/a was not remapped'),
                             reliable)
    executor.add_node(node)
    try:
        with player([bag, '--topics', '/a', '--remap', '/a:=/x', '--rate', 2, '--start', 0.3,
                     '--loop', '--wait', 30, '--clock-rate', 50],
                    tmp_path / 'player.log') as proc:
            spin_until(executor, lambda: len(received) >= 14 or proc.poll() is not None, 30)
            proc.send_signal(signal.SIGINT)
            deadline = time.monotonic() + 10
            while proc.poll() is None and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            assert proc.returncode == 0, (tmp_path / 'player.log').read_text()
    finally:
        executor.remove_node(node)
        node.destroy_node()
    log = (tmp_path / 'player.log').read_text()
    assert 'replaying 7 messages on 1 topics' in log and 'looping' in log
    values = [v for _, v in received]
    # start offset 0.3 s: the pass is 3.0 .. 9.0, then it starts over
    assert values[:7] == [3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0], values
    assert values[7:14] == [3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0], values
    assert strings == []  # not selected
    # rate 2: 0.6 s of bag per pass take 0.3 s of wall time; the bound tolerates load delays
    # yet separates rate 2 from rate 1 (0.6 s) and from no timing at all (~0 s)
    span = received[6][0] - received[0][0]
    assert 0.2 < span < 0.58, span
    # /clock follows the bag time line: at each message the clock is that message's log time
    stamps = [ns for _, ns in clocks]
    assert 1_300_000_000 in stamps and 1_900_000_000 in stamps
    first_pass = stamps[:stamps.index(1_900_000_000) + 1]
    assert first_pass == sorted(first_pass)
    assert all(1_300_000_000 <= ns <= 1_900_000_000 for ns in stamps)
    # ticks in between (50 Hz wall = every 0.04 s of bag at rate 2), not only per message
    assert len(set(first_pass)) > 7


def test_replay_publishes_the_recorded_bytes_with_the_recorded_qos(tmp_path):
    from loom_avoid_ros.bag.replay import _qos
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    bag = open_bag(BAGS / 'paper_scenario_1')
    latched = _qos(bag.topics['/odom'])
    assert latched.reliability == ReliabilityPolicy.RELIABLE
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL
    volatile = _qos(bag.topics['/clock'])
    assert volatile.durability == DurabilityPolicy.VOLATILE
    assert not math.isnan(bag.duration)


def test_a_stop_request_ends_the_play_loop_between_messages_not_inside_a_publish():
    """The player's signal handlers only note the signal; the loop checks it (a KeyboardInterrupt
    raised inside rclpy once left a player hung after SIGINT)."""
    from loom_avoid_ros.bag.replay import ReplayOptions, ReplayStats, _play

    class Publisher:
        def __init__(self):
            self.sent = []

        def publish(self, data):
            self.sent.append(data)

    schedule = [(k * 10_000_000, 'a', bytes([k])) for k in range(5)]  # 10 ms apart
    for loop in (False, True):
        publisher = Publisher()
        stats = ReplayStats()
        ended = _play(schedule, {'a': publisher}, {'a': '/a'}, None,
                      ReplayOptions(rate=10.0, loop=loop, clock=False), stats, lambda ns: None,
                      lambda p=publisher: len(p.sent) >= 3)  # a signal after the third message
        assert ended is True and publisher.sent == [bytes([0]), bytes([1]), bytes([2])]
        assert stats.published == {'/a': 3}
    publisher = Publisher()
    assert _play(schedule, {'a': publisher}, {'a': '/a'}, None,
                 ReplayOptions(rate=10.0, clock=False), ReplayStats(), lambda ns: None,
                 lambda: False) is False
    assert len(publisher.sent) == 5
