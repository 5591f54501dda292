"""perception_emulator in-process: outputs for known inputs, bad inputs, camera realism."""

import math

from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import TimeReference
from std_msgs.msg import Float64

from conftest import spin_until
from loom_avoid_ros.core import LoomAvoidError, los_geometry
from loom_avoid_ros.nodes.common import reliable_qos, to_seconds
from loom_avoid_ros.nodes.perception_emulator import PerceptionEmulator
from rosutil import Collector, odometry, pose

pytestmark = pytest.mark.ros


def make(ros, **params):
    context, executor = ros
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    node = PerceptionEmulator(context=context, parameter_overrides=overrides)
    test = node.__class__.__mro__[1]('perception_test', context=context)  # a plain Node
    executor.add_node(node)
    executor.add_node(test)
    msg_type = {'odometry': Odometry, 'pose': PoseStamped}[params.get('robot_input_type',
                                                                         'odometry')]
    pubs = {w: test.create_publisher(msg_type, f'{w}/pose', reliable_qos())
            for w in ('robot', 'obstacle')}
    out = {'perception': Collector(test, Vector3Stamped, 'perception'),
           'frame': Collector(test, TimeReference, 'perception/frame'),
           'loom': Collector(test, Float64, 'perception/loom'),
           'los': Collector(test, Float64, 'perception/los')}
    spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs.values())
               and all(c.sub.get_publisher_count() for c in out.values()), 10)
    return node, pubs, out, executor


def send(executor, pubs, out, robot, obstacle, expect_frames):
    """Publish a pose pair; wait for its frame marker and for every measurement it released."""
    pubs['obstacle'].publish(obstacle)
    pubs['robot'].publish(robot)
    spin_until(executor, lambda: len(out['frame']) >= expect_frames
               and out['frame'].last.header.stamp == robot.header.stamp, 5)
    want = out['frame'].last.time_ref
    if want.sec >= 0:
        spin_until(executor, lambda: len(out['perception'])
                   and out['perception'].last.header.stamp == want, 5)


def test_known_geometry(ros):
    node, pubs, out, ex = make(ros, pairing='exact')
    robot = odometry(1.5, 0.0, 0.0, 0.0, speed=0.4)
    obstacle = odometry(1.5, 3.0, 1.0, math.pi, speed=1.0)
    send(ex, pubs, out, robot, obstacle, 1)
    spin_until(ex, lambda: len(out['loom']) and len(out['los']) and len(out['perception']), 5)
    g = los_geometry([0, 0], [0.4, 0], [3, 1], [-1.0, 0.0])
    (m,) = out['perception'].messages
    assert to_seconds(m.header.stamp) == 1.5 and m.header.frame_id == 'map'
    assert m.vector.x == pytest.approx(g.los, abs=1e-12)
    assert m.vector.y == pytest.approx(g.los_rate, abs=1e-12)
    assert m.vector.z == pytest.approx(g.loom, abs=1e-12)
    assert out['loom'].last.data == m.vector.z and out['los'].last.data == m.vector.x
    frame = out['frame'].last
    assert frame.source == 'detected' and frame.time_ref == m.header.stamp


def test_body_frame_output(ros):
    node, pubs, out, ex = make(ros, pairing='exact', los_frame='body')
    send(ex, pubs, out, odometry(1.0, 0, 0, 0.5, 0.3), odometry(1.0, 0, 2, 0.0, 0.0), 1)
    m = out['perception'].last
    assert m.header.frame_id == 'base_link'
    assert m.vector.x == pytest.approx(math.pi / 2 - 0.5)


def test_pose_inputs_estimate_velocity(ros):
    node, pubs, out, ex = make(ros, pairing='exact', robot_input_type='pose',
                               obstacle_input_type='pose', velocity_time_constant=0.0)
    pubs['robot'].publish(pose(0.0, 0.0, 0.0, 0.0))
    pubs['obstacle'].publish(pose(0.0, 4.0, 0.0, math.pi))
    spin_until(ex, lambda: node._pairer.latest('robot') is not None
               and node._pairer.latest('obstacle') is not None, 5)
    assert len(out['frame']) == 0                       # no velocity yet: no frame
    send(ex, pubs, out, pose(0.1, 0.05, 0.0, 0.0), pose(0.1, 3.9, 0.0, math.pi), 1)
    # rho = 3.85, rho_dot = -(1.0 + 0.5) -> loom = -1.5 / 3.85
    assert out['perception'].last.vector.z == pytest.approx(-1.5 / 3.85)


def test_latest_pairing_extrapolates_the_obstacle(ros):
    node, pubs, out, ex = make(ros, pairing='latest', max_pair_age=0.1)
    pubs['obstacle'].publish(odometry(0.96, 3.0, 0.0, math.pi, 1.0))
    spin_until(ex, lambda: node._pairer.latest('obstacle') is not None, 5)
    pubs['robot'].publish(odometry(1.0, 0.0, 0.0, 0.0, 0.0))
    spin_until(ex, lambda: len(out['frame']) >= 1, 5)
    # obstacle moved 0.04 s at 1 m/s toward the robot: rho = 2.96
    assert out['perception'].last.vector.z == pytest.approx(-1.0 / 2.96)


@pytest.mark.parametrize('bad', ['nan_position', 'zero_quaternion', 'same_point',
                                 'backwards', 'nan_twist'])
def test_bad_inputs_publish_nothing_and_are_counted(ros, bad):
    node, pubs, out, ex = make(ros, pairing='exact')
    send(ex, pubs, out, odometry(1.0, 0, 0, 0, 0.3), odometry(1.0, 3, 0, math.pi, 0.5), 1)
    robot, obstacle = odometry(2.0, 0, 0, 0, 0.3), odometry(2.0, 3, 0, math.pi, 0.5)
    if bad == 'nan_position':
        obstacle.pose.pose.position.x = float('nan')
    elif bad == 'zero_quaternion':
        q = robot.pose.pose.orientation
        q.x = q.y = q.z = q.w = 0.0
    elif bad == 'same_point':
        obstacle.pose.pose.position.x = 0.0
    elif bad == 'backwards':
        robot, obstacle = odometry(0.5, 0, 0, 0, 0.3), odometry(0.5, 3, 0, math.pi, 0.5)
    elif bad == 'nan_twist':
        robot.twist.twist.linear.x = float('inf')
    pubs['obstacle'].publish(obstacle)
    pubs['robot'].publish(robot)
    spin_until(ex, lambda: sum(node.rejected.values()) >= 1, 5)
    # a good pair afterwards still works: the node did not crash
    send(ex, pubs, out, odometry(3.0, 0, 0, 0, 0.3), odometry(3.0, 2, 0, math.pi, 0.5),
         len(out['frame']) + 1)
    stamps = [to_seconds(m.header.stamp) for m in out['perception'].messages]
    assert stamps == [1.0, 3.0], (bad, stamps, node.rejected)
    assert all(math.isfinite(c) for m in out['perception'].messages
               for c in (m.vector.x, m.vector.y, m.vector.z))


def test_field_of_view_and_range(ros):
    node, pubs, out, ex = make(ros, pairing='exact', fov=math.radians(90), max_range=5.0)
    send(ex, pubs, out, odometry(1.0, 0, 0, 0, 0.3), odometry(1.0, -3, 0, 0, 0.5), 1)
    assert out['frame'].last.source == 'out_of_fov' and len(out['perception']) == 0
    send(ex, pubs, out, odometry(2.0, 0, 0, 0, 0.3), odometry(2.0, 6, 0, math.pi, 0.5), 2)
    assert out['frame'].last.source == 'out_of_range' and len(out['perception']) == 0
    send(ex, pubs, out, odometry(3.0, 0, 0, 0, 0.3), odometry(3.0, 4, 0, math.pi, 0.5), 3)
    assert out['frame'].last.source == 'detected' and len(out['perception']) == 1


def test_delay_keeps_the_pose_stamp(ros):
    node, pubs, out, ex = make(ros, pairing='exact', delay=0.1)
    for k in range(8):
        t = 1.0 + 0.05 * k
        send(ex, pubs, out, odometry(t, 0, 0, 0, 0.3), odometry(t, 3, 0, math.pi, 0.5), k + 1)
    stamps = [round(to_seconds(m.header.stamp), 6) for m in out['perception'].messages]
    assert stamps == [1.0, 1.05, 1.1, 1.15, 1.2, 1.25]
    assert out['frame'].messages[0].source == 'delayed'
    assert to_seconds(out['frame'].messages[2].time_ref) == pytest.approx(1.0)


def test_noise_is_seeded(ros):
    values = []
    for _ in range(2):
        node, pubs, out, ex = make(ros, pairing='exact', los_noise_std=0.1, seed=9)
        for k in range(5):
            t = 1.0 + 0.02 * k
            send(ex, pubs, out, odometry(t, 0, 0, 0, 0.3), odometry(t, 3, 0, math.pi, 0.5),
                 k + 1)
        values.append([m.vector.x for m in out['perception'].messages])
        ex.remove_node(node)
        node.destroy_node()
    assert values[0] == values[1] and len(set(values[0])) == 5


@pytest.mark.parametrize('name, value', [('robot_input_type', 'twist'), ('pairing', 'best'),
                                         ('los_frame', 'camera')])
def test_invalid_parameters_are_refused(ros, name, value):
    context, _ = ros
    with pytest.raises(LoomAvoidError, match=name):
        PerceptionEmulator(context=context, parameter_overrides=[Parameter(name, value=value)])
