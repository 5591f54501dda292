"""Field-ready on a Jackal (issue 10, part 2), over DDS: the nodes as ``ros2 run`` starts them.

Each node runs as its console script (what ``ros2 run loom_avoid_ros <node>`` executes) in the
namespace /j100_0001 with config/jackal.yaml and the remaps of launch/robot.launch.py. A probe
node plays the J100: best-effort odometry on platform/odom/filtered from a unicycle that
integrates the commands it receives, the platform e-stop on platform/emergency_stop published
best effort as Clearpath's status node does (SensorDataQoS), perception and a mission path.
"""

from contextlib import contextmanager
import math
import os
from pathlib import Path
import signal
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path as PathMsg
import pytest
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data
from std_msgs.msg import Bool, Float64, String
from std_srvs.srv import SetBool

from conftest import spin_until
from loom_avoid_ros.core import quaternion_from_yaw
from loom_avoid_ros.nodes.common import latched_qos, reliable_qos, to_seconds, to_stamp
from rosutil import Collector, odometry

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
NS = '/j100_0001'
JACKAL = str(ROOT / 'config' / 'jackal.yaml')
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
AVOIDANCE_REMAPS = ['-r', 'odom:=platform/odom/filtered', '-r', 'estop:=platform/emergency_stop',
                    '-r', 'cmd_vel:=loom_avoid/cmd_vel']


@contextmanager
def ros2_run(executable, args, log_path):
    """Start ``executable`` (a console script) as ``ros2 run`` would; SIGINT it at the end."""
    with open(log_path, 'wb') as log:
        process = subprocess.Popen([str(BIN / executable), '--ros-args', '-r', f'__ns:={NS}',
                                    *args], stdout=log, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, start_new_session=True)
        try:
            yield process
        finally:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
                try:
                    process.wait(10)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()


class Jackal:
    """The probe: a J100 stand-in around one avoidance process."""

    def __init__(self, ros, process, log_path):
        context, self.executor = ros
        self.process, self.log_path = process, log_path
        self.node = Node('j100_probe', namespace=NS, context=context)
        self.executor.add_node(self.node)
        n = self.node
        self.odom = n.create_publisher(Odometry, 'platform/odom/filtered', qos_profile_sensor_data)
        self.perception = n.create_publisher(Vector3Stamped, 'perception', reliable_qos())
        self.path = n.create_publisher(PathMsg, 'mission/path', reliable_qos(1))
        self.cmd = Collector(n, TwistStamped, 'loom_avoid/cmd_vel', 10000)
        self.u_ca = Collector(n, Float64, 'avoidance/u_ca', 10000)
        self.target = Collector(n, PointStamped, 'avoidance/target', 10000)
        self.state = Collector(n, String, 'avoidance/state', latched_qos())
        self.diag = Collector(n, DiagnosticArray, 'diagnostics')
        self.arm_client = n.create_client(SetBool, 'avoidance/arm')
        self.x = self.y = self.yaw = self.v = 0.0
        self.perceive = False
        self.estop_value = None
        self.estop_pub = None
        n.create_timer(0.02, self._tick)
        self.wait(lambda: self.odom.get_subscription_count()
                  and self.cmd.sub.get_publisher_count(), 20)

    def wait(self, condition, timeout=15):
        def alive():
            assert self.process.poll() is None, self.log_path.read_text(errors='replace')
            return condition()
        spin_until(self.executor, alive, timeout)

    def now(self):
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _tick(self):
        dt = 0.02
        if self.cmd.messages:
            twist = self.cmd.last.twist
            self.v = twist.linear.x
            self.yaw += twist.angular.z * dt
        self.x += self.v * math.cos(self.yaw) * dt
        self.y += self.v * math.sin(self.yaw) * dt
        t = self.now()
        self.odom.publish(odometry(t, self.x, self.y, self.yaw, self.v, frame='odom'))
        if self.perceive:  # an obstacle abeam, not approaching: tracking goes on
            msg = Vector3Stamped()
            msg.header.stamp, msg.header.frame_id = to_stamp(t), 'base_link'
            msg.vector.x, msg.vector.y, msg.vector.z = math.pi / 2, 0.0, 0.0
            self.perception.publish(msg)
        if self.estop_pub is not None:
            self.estop_pub.publish(Bool(data=self.estop_value))

    def clearpath_estop(self, value):
        """The platform e-stop, published best effort as Clearpath's status node does."""
        if self.estop_pub is None:
            self.estop_pub = self.node.create_publisher(Bool, 'platform/emergency_stop',
                                                        qos_profile_sensor_data)
        self.estop_value = value

    def send_path(self, points, frame='odom'):
        msg = PathMsg()
        msg.header.frame_id = frame
        for x, y in points:
            pose = PoseStamped()
            pose.header.frame_id = frame
            pose.pose.position.x, pose.pose.position.y = x, y
            pose.pose.orientation.w = 1.0
            msg.poses.append(pose)
        self.wait(lambda: self.path.get_subscription_count(), 10)
        self.path.publish(msg)

    def arm(self, value=True):
        assert self.arm_client.wait_for_service(timeout_sec=10.0)
        future = self.arm_client.call_async(SetBool.Request(data=value))
        self.wait(future.done, 10)
        assert future.result().success

    def status(self, name, where=None):
        """Wait for a diagnostics status ``avoidance: name`` satisfying ``where``; return it."""
        found = []

        def seen():
            for array in self.diag.messages[-3:]:
                for s in array.status:
                    if s.name == name and (where is None or where(s)):
                        found.append(s)
                        return True
            return False
        self.wait(seen, 15)
        return found[0]

    def state_is(self, prefix, timeout=15):
        self.wait(lambda: len(self.state) and self.state.last.data.startswith(prefix), timeout)

    def log(self):
        return self.log_path.read_text(errors='replace')


@pytest.fixture
def jackal(ros, tmp_path):
    log = tmp_path / 'avoidance.log'
    with ros2_run('avoidance', ['--params-file', JACKAL, *AVOIDANCE_REMAPS], log) as process:
        yield Jackal(ros, process, log)


def values(status):
    return {kv.key: kv.value for kv in status.values}


def test_best_effort_platform_estop_stops_and_the_mission_clock_waits(jackal):
    j = jackal
    # no e-stop publisher yet: a robot config warns, in the namespace's diagnostics topic
    warn = j.status('avoidance: estop', lambda s: s.level == WARN)
    assert 'no e-stop publisher' in warn.message and warn.hardware_id == NS
    j.perceive = True
    j.send_path([(0.0, 0.0), (20.0, 0.0)])
    j.arm()
    j.wait(lambda: j.cmd.messages and j.cmd.last.twist.linear.x > 0.0)
    j.clearpath_estop(False)
    assert j.estop_pub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    j.wait(lambda: j.estop_pub.get_subscription_count() == 1)     # the two QoS match
    ok = j.status('avoidance: estop', lambda s: s.level == OK)
    assert values(ok)['publishers'] == '1'
    j.clearpath_estop(True)
    j.state_is('STOP: e-stop asserted')
    stop_at = len(j.target)
    j.wait(lambda: len(j.target) >= stop_at + 60)                 # >= 1.2 s of e-stop
    j.wait(lambda: j.cmd.last.twist.linear.x == 0.0)
    assert j.status('avoidance: estop', lambda s: s.level == ERROR).message == 'e-stop asserted'
    during = [m.point.x for m in j.target.messages[stop_at + 5:]]
    j.clearpath_estop(False)
    j.wait(lambda: j.cmd.last.twist.linear.x > 0.0)
    released = len(j.target)
    j.wait(lambda: len(j.target) >= released + 10)
    xs = [m.point.x for m in j.target.messages]
    ts = [to_seconds(m.header.stamp) for m in j.target.messages]     # node clock [s]
    # frozen mission clock: the target stood still through the stop ...
    assert max(during) - min(during) == 0.0
    k0 = stop_at + 5
    kr = next(k for k in range(k0, len(xs)) if xs[k] != xs[k0])   # first move after release
    assert ts[kr - 1] - ts[k0] >= 1.0                             # >= 1 s of stop (node time)
    # ... and after the release it moved on by one period's worth, not by the stop's length
    # (a running clock would have jumped >= 1 s x 0.3 m/s = 0.3 m)
    assert 0.0 < xs[kr] - xs[kr - 1] <= 0.3 * (ts[kr] - ts[kr - 1]) + 1e-6


def test_no_perception_at_all_stops_the_robot_and_is_an_error(jackal):
    j = jackal
    j.send_path([(0.0, 0.0), (20.0, 0.0)])
    j.arm()
    j.state_is('STOP: no perception')
    start = len(j.cmd)
    j.wait(lambda: len(j.cmd) >= start + 50)                      # 1 s armed, odometry, path
    assert all(m.twist.linear.x == 0.0 for m in j.cmd.messages)   # never drove
    err = j.status('avoidance: perception', lambda s: s.level == ERROR)
    assert 'perception_required' in err.message
    assert j.status('avoidance: control', lambda s: s.level == ERROR)
    j.perceive = True
    j.wait(lambda: j.cmd.last.twist.linear.x > 0.0)
    j.perceive = False
    j.state_is('STOP: no perception')
    j.wait(lambda: j.cmd.last.twist.linear.x == 0.0)


def test_disarmed_start_is_quiet_then_it_drives_to_the_goal_and_stops(jackal):
    j = jackal
    j.perceive = True
    j.state_is('disarmed')
    j.wait(lambda: len(j.u_ca) >= 20)
    quiet = len(j.cmd)       # the start's burst of zeros may go out before discovery matched
    j.wait(lambda: len(j.u_ca) >= 80)                             # 60 periods, disarmed
    assert len(j.cmd) == quiet <= 10 and all(m.twist.linear.x == 0.0 for m in j.cmd.messages)
    # a map-frame path is refused (no tf2): clear log, nothing to follow
    j.send_path([(0.0, 0.0), (0.6, 0.0)], frame='map')
    j.wait(lambda: 'mission path rejected (path_frame)' in j.log())
    j.arm()
    j.wait(lambda: len(j.cmd) > 10)                               # armed: commands again
    j.state_is('no mission trajectory')
    j.send_path([(0.0, 0.0), (0.6, 0.0)])
    j.wait(lambda: j.cmd.last.twist.linear.x > 0.0)
    j.state_is('mission complete', 30)
    seen = len(j.u_ca)
    j.wait(lambda: len(j.u_ca) >= seen + 60)
    quiet = len(j.cmd)
    j.wait(lambda: len(j.u_ca) >= seen + 120)
    assert len(j.cmd) == quiet                                    # silent: twist_mux hands over
    speeds = [m.twist.linear.x for m in j.cmd.messages]
    trailing = len(speeds) - max(k for k, v in enumerate(speeds) if v != 0.0) - 1
    assert trailing == 10                                         # the burst of zeros, then none
    # within goal_tolerance when the node decided (its odometry), plus the probe's few ticks
    # until the zero command arrived
    assert math.hypot(j.x - 0.6, j.y) < 0.3 + 0.15
    mission = j.status('avoidance: mission', lambda s: values(s)['complete'] == 'True')
    assert mission.message == 'mission complete'
    # a new path: it drives again; disarming: a burst of zeros, then silence again
    j.send_path([(j.x, j.y), (j.x, j.y + 2.0)])
    j.wait(lambda: j.cmd.last.twist.linear.x > 0.0)
    j.arm(False)
    j.state_is('disarmed')
    seen = len(j.u_ca)
    j.wait(lambda: len(j.u_ca) >= seen + 60)
    speeds = [m.twist.linear.x for m in j.cmd.messages]
    trailing = len(speeds) - max(k for k, v in enumerate(speeds) if v != 0.0) - 1
    assert trailing == 10


def test_emulator_diagnostics_and_frame_warnings(ros, tmp_path):
    context, executor = ros
    log = tmp_path / 'perception_emulator.log'
    profile = str(ROOT / 'config' / 'trackers' / 'vive_ros2.yaml')
    args = ['--params-file', JACKAL, '--params-file', profile, '-p', 'los_frame:=world',
            '-r', 'robot/pose:=/vive/T_1/odom', '-r', 'obstacle/pose:=/vive/T_2/odom']
    with ros2_run('perception_emulator', args, log) as process:
        probe = Node('vive_probe', context=context)
        executor.add_node(probe)
        robot = probe.create_publisher(Odometry, '/vive/T_1/odom', qos_profile_sensor_data)
        obstacle = probe.create_publisher(Odometry, '/vive/T_2/odom', qos_profile_sensor_data)
        out = Collector(probe, Vector3Stamped, f'{NS}/perception')
        diag = Collector(probe, DiagnosticArray, f'{NS}/diagnostics')
        # vive_ros2 as published upstream: frame odom, y-up OpenVR orientation (90 deg tilt)
        tilt = (math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4))

        def publish():
            t = probe.get_clock().now().nanoseconds * 1e-9
            r = odometry(t, 0.0, 0.0, 0.0, 0.3, frame='odom', child='tracker_link')
            q = r.pose.pose.orientation
            q.x, q.y, q.z, q.w = tilt
            robot.publish(r)
            o = odometry(t, 3.0, 0.5, math.pi, 0.3, frame='odom', child='tracker_link')
            q = o.pose.pose.orientation
            q.x, q.y, q.z, q.w = quaternion_from_yaw(math.pi)
            obstacle.publish(o)

        probe.create_timer(0.02, publish)

        def statuses():
            assert process.poll() is None, log.read_text(errors='replace')
            return {s.name.split(': ')[1]: s for s in diag.last.status} if diag.messages else {}

        spin_until(executor, lambda: len(out) >= 20 and 'frames' in statuses()
                   and statuses()['output'].level == OK, 20)
        got = statuses()
        # rates are measured, not asserted to a number (the machine may be loaded): > 0 is seen
        assert got['inputs'].level == OK and float(values(got['inputs'])['robot_rate']) > 0
        assert float(values(got['output'])['rate']) > 0            # tilted poses are kept
        assert got['frames'].level == WARN and int(values(got['frames'])['tilted_robot']) > 0
        assert int(values(got['frames'])['tilted_obstacle']) == 0
        assert {s.hardware_id for s in diag.last.status} == {NS}
        text = log.read_text(errors='replace')
        assert 'tilted 90 deg' in text and "frame named 'odom'" in text
        assert out.last.header.frame_id == 'odom'
    assert os.path.exists(log)
