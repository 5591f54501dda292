"""avoidance in-process on sim time: inputs it may use, commands, validation, fail-safes."""

from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, Float64, String
from std_srvs.srv import SetBool

from conftest import spin_until
from loom_avoid_ros.core import (PAPER_PARAMS, ControllerConfig, LoomAvoidError, TrackingGains,
                                 WaypointTrajectory, tracking_command)
from loom_avoid_ros.core.perception import Measurement
from loom_avoid_ros.core.session import ControlLoop
from loom_avoid_ros.nodes.avoidance import AvoidanceNode
from loom_avoid_ros.nodes.common import latched_qos, reliable_qos, to_seconds, to_stamp
from rosutil import Collector, finite, odometry

pytestmark = pytest.mark.ros
LINE = {'trajectory.type': 'line', 'trajectory.points': [0.0, 0.0, 20.0, 0.0],
        'trajectory.speed': 0.4}
ALLOWED = {'/perception', '/odom', '/estop', '/clock', '/parameter_events',
           '/perception/frame', '/mission/path'}
DEADLINE = 30.0
"""Deadline [s] of a wait for the node (a condition; a loaded CI machine took > 5 s once)."""


class Rig:
    """An avoidance node on sim time plus a test node driving its inputs."""

    def __init__(self, ros, cmd_type=TwistStamped, wait=True, **params):
        context, self.executor = ros
        values = {'use_sim_time': True, **LINE, **params}
        self.node = AvoidanceNode(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()])
        self.test = Node('avoidance_test', context=context)
        for n in (self.node, self.test):
            self.executor.add_node(n)
        self.clock = self.test.create_publisher(Clock, '/clock', 10)
        self.odom = self.test.create_publisher(Odometry, 'odom', reliable_qos())
        self.perception = self.test.create_publisher(Vector3Stamped, 'perception',
                                                     reliable_qos())
        self.estop = self.test.create_publisher(Bool, 'estop', reliable_qos())
        self.cmd = Collector(self.test, cmd_type, 'cmd_vel')
        self.u_ca = Collector(self.test, Float64, 'avoidance/u_ca')
        self.engaged = Collector(self.test, Bool, 'avoidance/engaged')
        self.state = Collector(self.test, String, 'avoidance/state', latched_qos())
        pubs = (self.clock, self.odom, self.perception, self.estop)
        if wait:
            # ~/state too: a state test's 5 s wait must not be spent on discovery under load
            spin_until(self.executor, lambda: all(p.get_subscription_count() for p in pubs)
                       and self.cmd.sub.get_publisher_count()
                       and self.state.sub.get_publisher_count(), 10)
        self.t = 0.0

    def tick(self, *, odom=True, x=0.0, y=0.0, yaw=0.0, speed=0.3, perception=None,
             frame='map'):
        """Advance sim time by one control period (20 ms) and return the new command."""
        self.t = round(self.t + 0.02, 9)
        seen = dict(self.node.received)
        if odom:
            self.odom.publish(odometry(self.t, x, y, yaw, speed))
        if perception is not None:
            msg = Vector3Stamped()
            msg.header.stamp = to_stamp(self.t)
            msg.header.frame_id = frame
            msg.vector.x, msg.vector.y, msg.vector.z = perception
            self.perception.publish(msg)
        # let the inputs land (accepted or rejected) before the clock moves
        spin_until(self.executor, lambda: self.node.received['odom'] >= seen['odom'] + odom
                   and self.node.received['perception'] >= seen['perception']
                   + (perception is not None), DEADLINE)
        count = len(self.cmd)
        self.clock.publish(Clock(clock=to_stamp(self.t)))
        spin_until(self.executor, lambda: len(self.cmd) > count, DEADLINE)
        # the debug topics of the same period (published before cmd_vel, other topics)
        spin_until(self.executor, lambda: len(self.engaged) == len(self.u_ca) == len(self.cmd),
                   DEADLINE)
        return self.cmd.last


def wait_state(rig, prefix):
    spin_until(rig.executor, lambda: len(rig.state) and rig.state.last.data.startswith(prefix),
               DEADLINE)


def twist(msg):
    t = msg.twist if isinstance(msg, TwistStamped) else msg
    return t.linear.x, t.angular.z


def subscriptions_of_a_fresh_node(ros, **params):
    # lockstep inputs are transient-local: the volatile test publishers do not match them
    rig = Rig(ros, wait=False, **params)

    def topics():
        return dict(rig.test.get_subscriber_names_and_types_by_node('avoidance', '/'))

    spin_until(rig.executor, lambda: 'avoidance' in rig.test.get_node_names(), 10)
    spin_until(rig.executor, lambda: len(topics()) >= 4, 10)
    found = topics()
    for n in (rig.node, rig.test):
        rig.executor.remove_node(n)
        n.destroy_node()
    return found


@pytest.mark.parametrize('params', [{}, {'trajectory.type': 'path'}, {'lockstep': True}],
                         ids=['timer', 'path mission', 'lockstep'])
def test_subscribes_only_to_distance_free_inputs(ros, params):
    topics = subscriptions_of_a_fresh_node(ros, **params)
    assert set(topics) <= ALLOWED, set(topics) - ALLOWED
    assert '/perception' in topics and '/odom' in topics
    for name in topics:
        assert not any(w in name for w in ('obstacle', 'ground_truth', 'range', 'pose'))
    assert topics['/perception'] == ['geometry_msgs/msg/Vector3Stamped']
    assert topics['/odom'] == ['nav_msgs/msg/Odometry']


@pytest.mark.parametrize('params', [{'perception_input': 'multi'},
                                    {'perception_input': 'multi', 'lockstep': True}],
                         ids=['timer', 'lockstep'])
def test_with_several_obstacles_it_subscribes_only_to_distance_free_inputs(ros, params):
    # several obstacles: the LOS, LOS rate and loom of each, by id; still no range or pose
    topics = subscriptions_of_a_fresh_node(ros, **params)
    assert set(topics) <= ALLOWED | {'/perception/multi'}, set(topics) - ALLOWED
    assert '/perception/multi' in topics and '/perception' not in topics
    for name in topics:
        assert not any(w in name for w in ('obstacle', 'ground_truth', 'range', 'pose'))
    assert topics['/perception/multi'] == ['sensor_msgs/msg/JointState']


def test_without_obstacle_the_command_is_exactly_tracking(ros):
    rig = Rig(ros)
    first = rig.tick(x=0.0, y=0.1, yaw=0.2, speed=0.3)
    second = rig.tick(x=0.01, y=0.1, yaw=0.2, speed=0.3)
    traj = WaypointTrajectory(((0.0, 0.0), (20.0, 0.0)), 0.4)
    u, v = tracking_command(TrackingGains(), PAPER_PARAMS, x=0.0, y=0.1, heading=0.2,
                            target=traj.position(0.0), v_prev=0.3, dt=0.02)
    assert twist(first) == (float(v), float(u))
    u2, v2 = tracking_command(TrackingGains(), PAPER_PARAMS, x=0.01, y=0.1, heading=0.2,
                              target=traj.position(0.02), v_prev=float(v), dt=0.02)
    assert twist(second) == (float(v2), float(u2))
    assert first.header.stamp == to_stamp(0.02) and first.header.frame_id == 'base_link'
    assert rig.engaged.last.data is False and rig.u_ca.last.data == 0.0


def test_engaged_command_matches_the_core_loop(ros):
    rig = Rig(ros)
    loop = ControlLoop(params=PAPER_PARAMS, controller=ControllerConfig(),
                       tracking=TrackingGains(),
                       trajectory=WaypointTrajectory(((0.0, 0.0), (20.0, 0.0)), 0.4), dt=0.02,
                       v_prev=0.3)
    inputs = [(0.0, 0.3, None), (0.006, 0.31, (0.05, 0.01, -0.2)),
              (0.012, 0.32, (0.06, 0.02, -0.25)), (0.018, 0.33, None)]
    previous = None
    for k, (x, speed, meas) in enumerate(inputs):
        t = 0.02 * (k + 1)
        got = twist(rig.tick(x=x, speed=speed, perception=meas))
        accel = 0.0 if previous is None else (speed - previous) / 0.02
        previous = speed
        want = loop.step(t, measurement=Measurement.detected(t, *meas) if meas else None,
                         x=x, y=0.0, heading=0.0, speed=speed, accel=accel,
                         odometry_stamp=t, target=loop.trajectory.position(t - 0.02))
        assert got == pytest.approx((want.v, want.omega), abs=1e-12), k
    assert rig.engaged.last.data is True


def test_body_frame_perception_is_rotated_by_the_heading(ros):
    rig = Rig(ros)
    rig.tick(yaw=0.5)
    rig.tick(yaw=0.5, perception=(0.1, 0.0, -0.5), frame='base_link')
    assert rig.node._loop.state.los == pytest.approx(0.6)
    rig.tick(yaw=0.5, perception=(0.1, 0.0, -0.5), frame='camera')
    assert rig.node.rejected.get('perception_frame') == 1


def test_stale_perception_while_engaged_stops_every_period_and_resumes(ros):
    rig = Rig(ros, perception_timeout=0.1)
    rig.tick()
    assert twist(rig.tick(perception=(0.0, 0.0, -0.5)))[0] > 0.0
    commands = [twist(rig.tick()) for _ in range(10)]         # no perception for 0.2 s
    assert commands[3] != (0.0, 0.0)                            # 0.08 s old: still fresh
    assert all(c == (0.0, 0.0) for c in commands[5:])           # > 0.1 s: stop, every period
    wait_state(rig, 'STOP: engaged and perception is stale')
    assert twist(rig.tick(perception=(0.0, 0.0, -0.5)))[0] > 0.0
    wait_state(rig, 'avoiding')


def test_stale_odometry_stops(ros):
    rig = Rig(ros, odometry_timeout=0.05)
    rig.tick()
    commands = [twist(rig.tick(odom=False)) for _ in range(5)]
    assert commands[0] != (0.0, 0.0) and commands[-1] == (0.0, 0.0)
    wait_state(rig, 'STOP: odometry is stale')
    assert twist(rig.tick())[0] > 0.0


def test_flood_of_bad_inputs_never_reaches_cmd_vel(ros):
    rig = Rig(ros)
    bad = [(float('nan'), 0.0, -0.5), (0.0, float('inf'), -0.5), (0.0, 0.0, float('-inf')),
           (0.0, 0.0, 0.7), (1e300, 1e300, -1e300)]
    for k in range(40):
        meas = bad[k % len(bad)] if k % 3 else (0.0, 0.0, -0.5)
        rig.tick(perception=meas, speed=float('nan') if k % 7 == 3 else 0.3)
    for msg in rig.cmd.messages:
        v, w = twist(msg)
        assert finite(v, w) and abs(w) <= 4.0 and 0.0 <= v <= 0.5
    assert rig.node.rejected['perception_non_finite'] > 0
    assert rig.node.rejected['perception_positive_loom'] > 0
    assert rig.node.rejected['odometry_invalid'] > 0


def test_refuses_gains_that_violate_the_theorem(ros):
    context, _ = ros
    with pytest.raises(LoomAvoidError) as info:
        AvoidanceNode(context=context, parameter_overrides=[Parameter('omega', value=1.7),
                                                            Parameter('k', value=0.5)])
    assert 'eq. omega' in str(info.value) and 'eq. kgain' in str(info.value)
    node = AvoidanceNode(context=context, parameter_overrides=[
        Parameter('omega', value=1.7), Parameter('allow_unproven_gains', value=True)])
    node.destroy_node()


def test_runtime_parameter_changes_are_checked(ros):
    rig = Rig(ros)
    result = rig.node.set_parameters([Parameter('omega', value=1.7)])[0]
    assert isinstance(result, SetParametersResult)
    assert not result.successful and 'eq. omega' in result.reason
    assert rig.node.get_parameter('omega').value == 1.75
    result = rig.node.set_parameters([Parameter('release_ttc', value=2.0)])[0]
    assert not result.successful and 'release_ttc' in result.reason
    result = rig.node.set_parameters([Parameter('k', value=2.0),
                                      Parameter('engage_ttc', value=5.0)])
    assert all(r.successful for r in result)
    assert rig.node._loop.params.k == 2.0 and rig.node._loop.controller.engage_ttc == 5.0
    result = rig.node.set_parameters([Parameter('control_rate', value=10.0)])[0]
    assert not result.successful                               # read-only


def test_plain_twist_output(ros):
    rig = Rig(ros, cmd_type=Twist, cmd_vel_type='twist')
    v, w = twist(rig.tick())
    assert v > 0.0


def test_estop_enable_service_and_shutdown_zero(ros):
    rig = Rig(ros)
    rig.tick()
    rig.estop.publish(Bool(data=True))
    spin_until(rig.executor, lambda: rig.node._estop, DEADLINE)
    assert twist(rig.tick(perception=(0.0, 0.0, -0.5))) == (0.0, 0.0)
    wait_state(rig, 'STOP: e-stop asserted')
    rig.estop.publish(Bool(data=False))
    spin_until(rig.executor, lambda: not rig.node._estop, DEADLINE)
    assert twist(rig.tick(perception=(0.0, 0.0, -0.5)))[0] > 0.0
    client = rig.test.create_client(SetBool, 'avoidance/enable')
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(SetBool.Request(data=False))
    spin_until(rig.executor, future.done, DEADLINE)
    assert future.result().success
    rig.tick(perception=(0.0, 0.0, -0.9))
    assert rig.engaged.last.data is False
    wait_state(rig, 'tracking only: avoidance disabled')
    count = len(rig.cmd)
    rig.node.on_shutdown()
    spin_until(rig.executor, lambda: len(rig.cmd) > count, DEADLINE)
    assert twist(rig.cmd.last) == (0.0, 0.0)


def test_waits_with_zero_command_until_odometry(ros):
    rig = Rig(ros)
    assert twist(rig.tick(odom=False)) == (0.0, 0.0)
    wait_state(rig, 'waiting for odometry')
    assert to_seconds(rig.cmd.last.header.stamp) == pytest.approx(0.02)
    assert np.isfinite(twist(rig.tick())).all()


# input edge cases, fed straight into the callbacks --------------------------------------------

def perception_msg(t, x, y, z, frame='map'):
    msg = Vector3Stamped()
    msg.header.stamp = to_stamp(t)
    msg.header.frame_id = frame
    msg.vector.x, msg.vector.y, msg.vector.z = x, y, z
    return msg


def frame_msg(t, released=None):
    from sensor_msgs.msg import TimeReference
    from builtin_interfaces.msg import Time
    msg = TimeReference()
    msg.header.stamp = to_stamp(t)
    msg.time_ref = to_stamp(released) if released is not None else Time(sec=-1)
    return msg


def bare_node(ros, **params):
    context, _ = ros
    return AvoidanceNode(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in {**LINE, 'diagnostics_period': 0.0,
                                            **params}.items()])


def test_perception_before_any_odometry_is_rejected_not_guessed(ros):
    node = bare_node(ros, use_sim_time=True)
    node._on_perception(perception_msg(0.0, 0.0, 0.0, -0.9, frame='totally_wrong'))
    node.control_step(0.02)
    assert node.rejected == {'perception_before_odometry': 1}
    node._on_odom(odometry(0.02, 0, 0, 0, 0.3))
    node._on_perception(perception_msg(0.02, 0.0, 0.0, -0.9, frame='totally_wrong'))
    node.control_step(0.04)
    assert node.rejected['perception_frame'] == 1 and not node.last_command['engaged']
    node.destroy_node()


def test_future_stamps_are_rejected_so_they_cannot_latch(ros):
    node = bare_node(ros, max_future_stamp=0.5)       # node clock: wall time
    now = node._now()
    node._on_odom(odometry(now, 0, 0, 0, 0.3))
    node._on_perception(perception_msg(now + 1000.0, 0.0, 0.0, -0.9))
    node._on_odom(odometry(now + 1000.0, 0, 0, 0, 0.3))
    assert node.rejected == {'perception_stamp_in_future': 1, 'odometry_stamp_in_future': 1}
    node._on_perception(perception_msg(now, 0.0, 0.0, -0.9))
    node.control_step(now + 0.01)
    assert node.last_command['engaged']                # the good message still counts
    node.destroy_node()


def test_body_frame_bearing_uses_the_heading_at_its_stamp(ros):
    node = bare_node(ros, use_sim_time=True)
    node._on_odom(odometry(1.00, 0, 0, 0.0, 0.3))
    node._on_odom(odometry(1.02, 0, 0, 0.1, 0.3))
    node._on_odom(odometry(1.04, 0, 0, 0.2, 0.3))
    node._on_perception(perception_msg(1.01, 0.3, 0.0, -0.5, frame='base_link'))
    node.control_step(1.04)
    # heading at 1.01 s is 0.05 rad (not the newest 0.2): lambda = 0.3 + 0.05
    assert float(node._loop.state.los) == pytest.approx(0.35)
    node.destroy_node()


def test_lockstep_uses_a_measurement_stamped_zero_and_survives_a_rejected_one(ros):
    node = bare_node(ros, use_sim_time=True, lockstep=True)
    # step 0 at t = 0: the frame released the measurement stamped 0 (not "nothing")
    node._on_odom(odometry(0.0, 0, 0, 0, 0.3))
    node._on_perception(perception_msg(0.0, 0.0, 0.0, -0.5))
    node._on_frame(frame_msg(0.0, released=0.0))
    assert node.commands == 1 and node.last_command['engaged']
    # step 1: the released measurement is rejected (non-finite); the step must still run
    node._on_odom(odometry(0.02, 0.01, 0, 0, 0.3))
    node._on_frame(frame_msg(0.02, released=0.02))
    assert node.commands == 1                          # waits for the announced measurement
    node._on_perception(perception_msg(0.02, float('nan'), 0.0, -0.5))
    assert node.commands == 2 and node.rejected == {'perception_non_finite': 1}
    # step 2: nothing released
    node._on_odom(odometry(0.04, 0.02, 0, 0, 0.3))
    node._on_frame(frame_msg(0.04))
    assert node.commands == 3
    node.destroy_node()
