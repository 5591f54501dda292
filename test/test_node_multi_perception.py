"""Several obstacles in-process: the emulator's perception/multi (sensor_msgs/JointState) and
the avoidance node reading it."""

import math

from nav_msgs.msg import Odometry
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState, TimeReference

from conftest import spin_until
from loom_avoid_ros.core import LoomAvoidError, los_geometry
from loom_avoid_ros.nodes.common import reliable_qos, to_seconds
from loom_avoid_ros.nodes.multi_perception import multi_message
from loom_avoid_ros.nodes.perception_emulator import PerceptionEmulator
from rosutil import Collector, odometry
from test_node_avoidance import Rig

pytestmark = pytest.mark.ros
IDS = ['left', 'right', 'far']
TOPICS = ['obstacles/left/pose', 'obstacles/right/pose', 'obstacles/far/pose']


def emulator(ros, **params):
    context, executor = ros
    values = {'pairing': 'exact', 'obstacle_ids': IDS, 'obstacle_topics': TOPICS, **params}
    node = PerceptionEmulator(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in values.items()])
    test = Node('multi_test', context=context)
    for n in (node, test):
        executor.add_node(n)
    pubs = {t: test.create_publisher(Odometry, t, reliable_qos()) for t in ['robot/pose', *TOPICS]}
    out = {'multi': Collector(test, JointState, 'perception/multi'),
           'frame': Collector(test, TimeReference, 'perception/frame')}
    spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs.values())
               and all(c.sub.get_publisher_count() for c in out.values()), 10)
    return node, pubs, out, executor


def test_one_message_per_frame_with_every_detected_obstacle_by_id(ros):
    node, pubs, out, ex = emulator(ros, max_range=5.0)
    robot = odometry(2.0, 0.0, 0.0, 0.0, speed=0.4)
    positions = {'left': (3.0, 1.0), 'right': (2.0, -2.0), 'far': (40.0, 0.0)}
    for topic, name in zip(TOPICS, IDS):
        pubs[topic].publish(odometry(2.0, *positions[name], math.pi, speed=1.0))
    pubs['robot/pose'].publish(robot)
    spin_until(ex, lambda: len(out['frame']) and len(out['multi']), 5)
    (m,) = out['multi'].messages
    assert to_seconds(m.header.stamp) == 2.0 and m.header.frame_id == 'map'
    assert list(m.name) == ['left', 'right']  # far is out of range: omitted
    for k, name in enumerate(m.name):
        g = los_geometry([0, 0], [0.4, 0], positions[name], [-1.0, 0.0])
        assert (m.position[k], m.velocity[k], m.effort[k]) == pytest.approx(
            (g.los, g.los_rate, g.loom), abs=1e-12)
    frame = out['frame'].last
    assert frame.source == 'detected' and frame.time_ref == m.header.stamp
    assert node.published == 2 and node.frames == 1


@pytest.mark.parametrize('params, match', [
    ({'obstacle_topics': TOPICS[:2]}, '2 topic.*3 obstacle id'),
    ({'obstacle_ids': ['a', 'a', 'b']}, 'a appears more than once'),
    ({'perception_output': 'single'}, 'carries one obstacle, 3'),
])
def test_bad_obstacle_lists_are_refused(ros, params, match):
    context, _ = ros
    values = {'obstacle_ids': IDS, 'obstacle_topics': TOPICS, **params}
    with pytest.raises(LoomAvoidError, match=match):
        PerceptionEmulator(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()])


def test_the_avoidance_node_takes_every_obstacle_and_rejects_a_malformed_message(ros):
    rig = Rig(ros, wait=False, perception_input='multi')
    pub = rig.test.create_publisher(JointState, 'perception/multi', reliable_qos())
    spin_until(rig.executor, lambda: pub.get_subscription_count()
               and rig.odom.get_subscription_count() and rig.clock.get_subscription_count(), 10)
    rig.tick()  # odometry first (the LOS angle needs the heading)
    # two obstacles closing head-on and from the left: both accepted, by id
    msg = multi_message(rig.t, 'map', [('a', 0.0, 0.0, -0.9), ('b', 1.0, -0.2, -0.5)])
    seen = rig.node.received['perception']
    pub.publish(msg)
    spin_until(rig.executor, lambda: rig.node.received['perception'] > seen, 5)
    assert rig.node._pending is not None and [m.obstacle_id for m in rig.node._pending] == ['a',
                                                                                          'b']
    cmd = rig.tick()
    assert rig.node.session.loop.acting_on in ('a', 'b')
    perception = {kv.key: kv.value for kv in rig.node.diagnostics()[0].values}
    assert perception['acting_on'] == rig.node.session.loop.acting_on
    assert math.isfinite(cmd.twist.angular.z)
    bad = multi_message(rig.t, 'map', [('a', 0.0, 0.0, -0.9)])
    bad.effort = []
    seen = rig.node.received['perception']
    pub.publish(bad)
    spin_until(rig.executor, lambda: rig.node.received['perception'] > seen, 5)
    assert rig.node.rejected.get('perception_malformed') == 1


def test_the_sim_publishes_every_obstacle_and_draws_it(ros):
    from loom_avoid_ros.nodes.common import to_stamp
    from loom_avoid_ros.nodes.sim import SimNode

    context, executor = ros
    sim = SimNode(context=context, parameter_overrides=[
        Parameter('scenario', value='crowd_crossing')])
    try:
        names = sim.scenario.obstacle_names
        assert sim._multi is not None and sim._multi.topics == tuple(
            f'obstacles/{n}/pose' for n in names)
        assert {t for t, _ in sim.get_topic_names_and_types()} >= {
            f'/obstacles/{n}/pose' for n in names} | {'/ground_truth/ranges'}
        states = [o.start for o in sim.scenario.obstacles]
        drawn = sim._multi.markers(to_stamp(0.0), states).markers
        # a disc and a safety circle for every obstacle after the first (the first: sim_view)
        assert sorted((m.ns, m.id) for m in drawn) == sorted(
            (ns, k) for k in range(1, len(names)) for ns in ('obstacle', 'safety_radius'))
        disc = next(m for m in drawn if m.ns == 'obstacle' and m.id == 2)
        assert (disc.pose.position.x, disc.pose.position.y) == (states[2].x, states[2].y)
    finally:
        sim.destroy_node()
