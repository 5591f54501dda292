"""The avoidance node never sees the range -- not only at start-up: its subscriptions are checked
again after it has run a closed loop against a moving obstacle (engaged, turning away) and
after a parameter change, both in the node itself and in the ROS graph.
"""

import math

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, Float64

from conftest import spin_until
from loom_avoid_ros.core.geometry import los_geometry
from loom_avoid_ros.nodes.avoidance import AvoidanceNode
from loom_avoid_ros.nodes.common import reliable_qos, to_stamp
from rosutil import Collector, odometry

pytestmark = pytest.mark.ros
DT = 0.02  # [s], the node's default control period
# what a distance-free avoidance node may subscribe to (no obstacle pose, no ground truth)
ALLOWED = {'/perception', '/odom', '/estop', '/clock', '/parameter_events',
           '/perception/frame', '/mission/path'}
FORBIDDEN = ('obstacle', 'ground_truth', 'range', 'rho', 'pose', 'tf')


class ClosedLoop:
    """The node against a kinematic robot and a head-on obstacle, one control period a tick.

    The test node integrates the robot (unicycle) with the node's commands and publishes what
    the node may see: odometry and the camera-like perception (LOS angle, LOS rate, loom).
    """

    def __init__(self, ros):
        context, self.executor = ros
        self.node = AvoidanceNode(context=context, parameter_overrides=[
            Parameter('use_sim_time', value=True),
            Parameter('trajectory.type', value='line'),
            Parameter('trajectory.points', value=[0.0, 0.0, 20.0, 0.0]),
            Parameter('trajectory.speed', value=0.4),
            Parameter('diagnostics_period', value=0.0)])
        self.probe = Node('graph_runtime_probe', context=context)
        for n in (self.node, self.probe):
            self.executor.add_node(n)
        self.clock = self.probe.create_publisher(Clock, '/clock', 10)
        self.odom = self.probe.create_publisher(Odometry, 'odom', reliable_qos())
        self.perception = self.probe.create_publisher(Vector3Stamped, 'perception',
                                                      reliable_qos())
        self.cmd = Collector(self.probe, TwistStamped, 'cmd_vel')
        self.engaged = Collector(self.probe, Bool, 'avoidance/engaged')
        self.u_ca = Collector(self.probe, Float64, 'avoidance/u_ca')
        pubs = (self.clock, self.odom, self.perception)
        spin_until(self.executor, lambda: all(p.get_subscription_count() for p in pubs)
                   and self.cmd.sub.get_publisher_count(), 10)
        self.t = 0.0
        self.robot = [0.0, 0.0, 0.0, 0.4]           # x [m], y [m], yaw [rad], speed [m/s]
        self.obstacle = [4.0, 0.05, math.pi, 1.0]    # x, y, heading, speed: head-on at 1 m/s

    def tick(self):
        x, y, yaw, v = self.robot
        ox, oy, oh, ov = self.obstacle
        self.t = round(self.t + DT, 9)
        seen = dict(self.node.received)
        truth = los_geometry((x, y), (v * math.cos(yaw), v * math.sin(yaw)), (ox, oy),
                             (ov * math.cos(oh), ov * math.sin(oh)))
        msg = Vector3Stamped()
        msg.header.stamp = to_stamp(self.t)
        msg.header.frame_id = 'map'
        msg.vector.x = float(truth.los)
        msg.vector.y = float(truth.los_rate)
        msg.vector.z = float(truth.loom)
        self.odom.publish(odometry(self.t, x, y, yaw, v))
        self.perception.publish(msg)
        spin_until(self.executor, lambda: self.node.received['odom'] > seen['odom']
                   and self.node.received['perception'] > seen['perception'], 5)
        count = len(self.cmd)
        self.clock.publish(Clock(clock=to_stamp(self.t)))
        spin_until(self.executor, lambda: len(self.cmd) > count
                   and len(self.engaged) == len(self.u_ca) == len(self.cmd), 5)
        v_cmd, w_cmd = self.cmd.last.twist.linear.x, self.cmd.last.twist.angular.z
        self.robot = [x + v_cmd * math.cos(yaw) * DT, y + v_cmd * math.sin(yaw) * DT,
                      yaw + w_cmd * DT, v_cmd]
        self.obstacle = [ox + ov * math.cos(oh) * DT, oy + ov * math.sin(oh) * DT, oh, ov]
        return float(truth.rho)

    def subscriptions(self):
        """(topics in the node's own list, topics the ROS graph shows for the node)."""
        own = {sub.topic_name for sub in self.node.subscriptions}
        graph = dict(self.probe.get_subscriber_names_and_types_by_node('avoidance', '/'))
        return own, graph

    def close(self):
        for n in (self.node, self.probe):
            self.executor.remove_node(n)
            n.destroy_node()


def assert_distance_free(loop, when):
    # the node's own subscription list is exact; the graph must show at least its inputs
    spin_until(loop.executor, lambda: {'/perception', '/odom'} <= set(loop.subscriptions()[1]),
               10)
    own, graph = loop.subscriptions()
    for topics in (own, set(graph)):
        assert topics <= ALLOWED, (when, sorted(topics - ALLOWED))
        for name in topics:
            assert not any(w in name for w in FORBIDDEN), (when, name)
    assert own - {'/parameter_events'} == set(graph) - {'/parameter_events'}, (when, own, graph)
    assert graph['/perception'] == ['geometry_msgs/msg/Vector3Stamped'], when
    assert graph['/odom'] == ['nav_msgs/msg/Odometry'], when


def test_no_range_input_appears_while_running_or_after_a_parameter_change(ros):
    loop = ClosedLoop(ros)
    try:
        assert_distance_free(loop, 'fresh node')
        rho = [loop.tick() for _ in range(120)]                      # 2.4 s of closed loop
        engaged = [m.data for m in loop.engaged.messages]
        # it did avoid: engaged, turned off the line, the obstacle passed without contact
        assert sum(engaged) >= 20, sum(engaged)
        assert max(abs(m.data) for m in loop.u_ca.messages) > 0.1
        assert abs(loop.robot[1]) > 0.05 and min(rho) > 0.5, (loop.robot, min(rho))
        assert_distance_free(loop, 'after a closed loop')

        result = loop.node.set_parameters([Parameter('omega', value=2.5)])
        assert result[0].successful, result[0].reason
        assert loop.node._loop.params.omega == 2.5  # the change reached the law
        for _ in range(25):
            loop.tick()
        assert_distance_free(loop, 'after a parameter change')
    finally:
        loop.close()
