"""Fuzz the message -> command path of both nodes with arbitrary field values (hypothesis).

Callbacks are fed directly (no DDS round trip per example, so hundreds of examples stay fast);
every command the avoidance node publishes is then also checked as received over DDS.
"""

import math

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from conftest import spin_until
from loom_avoid_ros.nodes.avoidance import AvoidanceNode
from loom_avoid_ros.nodes.common import reliable_qos, to_stamp
from loom_avoid_ros.nodes.perception_emulator import PerceptionEmulator
from rosutil import Collector, odometry

pytestmark = pytest.mark.ros
anything = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                     st.floats(-10.0, 10.0), st.sampled_from([0.0, -0.0, 1e-300, 1e300]))
stamps = st.floats(0.0, 100.0)
FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


def odom_msg(t, x, y, qz, qw, speed, frame='map'):
    msg = odometry(0.0, 0.0, 0.0, 0.0)
    msg.header.stamp = to_stamp(t)
    msg.header.frame_id = frame
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y = x, y
    q.x, q.y, q.z, q.w = 0.0, 0.0, qz, qw
    msg.twist.twist.linear.x = speed
    return msg


@pytest.fixture
def avoidance(ros):
    context, executor = ros
    node = AvoidanceNode(context=context, parameter_overrides=[
        Parameter('trajectory.type', value='line'),
        Parameter('trajectory.points', value=[0.0, 0.0, 10.0, 0.0]),
        Parameter('diagnostics_period', value=0.0)])
    probe = Node('fuzz_probe', context=context)
    received = Collector(probe, TwistStamped, 'cmd_vel', reliable_qos(1000))
    executor.add_node(node)
    executor.add_node(probe)
    spin_until(executor, lambda: received.sub.get_publisher_count() > 0, 10)
    yield node, received, executor
    for n in (node, probe):
        executor.remove_node(n)
        n.destroy_node()


def check_command(node, v, w):
    limit = node._loop.controller.turn_rate_limit
    p = node._loop.params
    assert math.isfinite(v) and math.isfinite(w), (v, w)
    assert abs(w) <= limit + 1e-12, w
    assert v == 0.0 or p.v_r_min - 1e-12 <= v <= p.v_r_max + 1e-12, v


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(['odom', 'perception', 'control']), stamps,
                          anything, anything, anything, anything, anything,
                          st.sampled_from(['map', 'base_link', 'other', ''])),
                min_size=1, max_size=30))
def test_avoidance_commands_are_always_finite_and_within_limits(avoidance, events):
    node, received, executor = avoidance
    for kind, t, a, b, c, d, e, frame in events:
        if kind == 'odom':
            node._on_odom(odom_msg(t, a, b, c, d, e, frame))
        elif kind == 'perception':
            msg = Vector3Stamped()
            msg.header.stamp = to_stamp(t)
            msg.header.frame_id = frame
            msg.vector.x, msg.vector.y, msg.vector.z = a, b, c
            node._on_perception(msg)
        else:
            node.control_step(t)
            check_command(node, node.last_command['v'], node.last_command['omega'])


def test_every_fuzzed_command_also_arrives_clean_over_dds(avoidance):
    node, received, executor = avoidance
    values = [float('nan'), float('inf'), -1e300, 0.0, 0.3, -2.0]
    for k in range(60):
        a, b, c = values[k % 6], values[(k + 1) % 6], values[(k + 2) % 6]
        node._on_odom(odom_msg(0.02 * k, a, b, 0.0, 1.0, c))
        msg = Vector3Stamped()
        msg.header.stamp = to_stamp(0.02 * k)
        msg.header.frame_id = 'map'
        msg.vector.x, msg.vector.y, msg.vector.z = b, c, -abs(a) if a == a else a
        node._on_perception(msg)
        node.control_step(0.02 * k)
    spin_until(executor, lambda: len(received) >= 60, 10)
    for m in received.messages:
        check_command(node, m.twist.linear.x, m.twist.angular.z)


@pytest.fixture
def emulator(ros):
    """A factory of fresh emulators (hypothesis runs many examples on one fixture)."""
    context, executor = ros
    made = []

    def make():
        # no parameter services or rosout per example: a node's entities are most of the
        # cost of an example (150 nodes are made), and the callbacks under test use neither
        node = PerceptionEmulator(context=context, parameter_overrides=[
            Parameter('pairing', value='exact')], start_parameter_services=False,
            enable_rosout=False)
        published = []
        node._pub.publish = published.append          # capture what would go out
        made.append(node)
        return node, published

    yield make
    for node in made:
        node.destroy_node()


# A pose is either sane (finite, bounded, unit quaternion) or anything at all; the two poses of
# one camera frame carry the same stamp (as 'exact' pairing needs), frames at increasing stamps.
sane_pose = st.tuples(st.floats(-10.0, 10.0), st.floats(-10.0, 10.0),
                      st.floats(-math.pi, math.pi), st.floats(-2.0, 2.0)).map(
    lambda p: (p[0], p[1], math.sin(p[2] / 2.0), math.cos(p[2] / 2.0), p[3]))
any_pose = st.tuples(anything, anything, anything, anything, anything)
frames = st.lists(st.tuples(st.one_of(sane_pose, any_pose), st.one_of(sane_pose, any_pose),
                            st.booleans()), min_size=1, max_size=30)


def is_sane(pose):
    x, y, qz, qw, speed = pose
    return (all(math.isfinite(v) and abs(v) <= 10.0 for v in pose)
            and abs(math.hypot(qz, qw) - 1.0) < 1e-9)


@FUZZ
@given(frames)
def test_emulator_never_crashes_and_publishes_only_finite_measurements(emulator, events):
    node, published = emulator()
    clean = 0   # frames of two sane poses at least 0.1 m apart: each must give a measurement
    for k, (robot, obstacle, obstacle_first) in enumerate(events):
        t = 0.02 * (k + 1)
        order = [('obstacle', obstacle), ('robot', robot)]
        for which, (x, y, qz, qw, speed) in (order if obstacle_first else order[::-1]):
            node._on_pose(which, odom_msg(t, x, y, qz, qw, speed))
        clean += (is_sane(robot) and is_sane(obstacle)
                  and math.hypot(robot[0] - obstacle[0], robot[1] - obstacle[1]) >= 0.1)
    # no noise, delay, dropout or range limit, all-round view: every clean frame is measured,
    # and no frame gives more than one measurement
    assert clean <= len(published) <= len(events), (clean, len(published), node.outcomes)
    assert node.published == len(published)
    event('measured' if published else 'nothing measured')
    for m in published:
        v = m.vector
        assert math.isfinite(v.x) and math.isfinite(v.y) and math.isfinite(v.z)
        assert v.z <= 0.0 and -math.pi < v.x <= math.pi
        assert m.header.frame_id == 'map'


def test_emulator_fuzz_frames_do_produce_measurements(emulator):
    # the property above is not vacuous: sane frames are measured (one per frame)
    node, published = emulator()
    robot, obstacle = (0.0, 0.0, 0.0, 1.0, 0.3), (3.0, 1.0, 1.0, 0.0, 0.5)
    for k in range(5):
        for which, (x, y, qz, qw, speed) in (('robot', robot), ('obstacle', obstacle)):
            node._on_pose(which, odom_msg(0.02 * (k + 1), x, y, qz, qw, speed))
    assert len(published) == 5 and node.frames == 5
    assert published[0].vector.x == pytest.approx(math.atan2(1.0, 3.0))
