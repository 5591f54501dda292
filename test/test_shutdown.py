"""The avoidance process: a continuous command stream, and a final zero command on SIGINT."""

import signal

from geometry_msgs.msg import TwistStamped
import pytest
from rclpy.node import Node

from conftest import spin_until
from loom_avoid_ros.launcher import ProcessGroup
from rosutil import Collector

pytestmark = pytest.mark.ros


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_streams_commands_and_sends_zero_on_shutdown(ros, tmp_path, signum):
    from nav_msgs.msg import Odometry

    from loom_avoid_ros.nodes.common import reliable_qos
    from rosutil import odometry

    context, executor = ros
    probe = Node('shutdown_probe', context=context)
    executor.add_node(probe)
    commands = Collector(probe, TwistStamped, 'cmd_vel', 1000)
    odom = probe.create_publisher(Odometry, 'odom', reliable_qos())
    with ProcessGroup() as group:
        node = group.start('avoidance', 'avoidance', [
            '--ros-args', '-p', 'trajectory.type:=line', '-p',
            'trajectory.points:=[0.0, 0.0, 5.0, 0.0]'], tmp_path / 'avoidance.log')
        # no inputs at all: the node must still publish (zero) commands every period
        spin_until(executor, lambda: len(commands) >= 10, 20)
        assert all(m.twist.linear.x == 0.0 for m in commands.messages)
        # with odometry the robot tracks its mission: non-zero commands
        probe.create_timer(0.02, lambda: odom.publish(odometry(
            probe.get_clock().now().nanoseconds * 1e-9, 0.0, 0.0, 0.0, 0.3)))
        spin_until(executor, lambda: commands.last.twist.linear.x > 0.0, 10)
        node.process.send_signal(signum)
        node.process.wait(10)
        assert node.process.returncode == 0, node.log_tail()
        # the last command is the shutdown's zero, after the non-zero stream
        spin_until(executor, lambda: commands.last.twist.linear.x == 0.0, 5)
    moving = [m.twist.linear.x > 0.0 for m in commands.messages]
    assert any(moving) and not moving[-1]
    assert 'shut down: zero command sent' in node.log_path.read_text()


@pytest.mark.parametrize('override', ['beta:=-1.0', 'trajectory.points:=[0,0,1,0]',
                                      'omega:=1.7', 'cmd_vel_type:=twist_mux'])
def test_bad_parameters_at_start_up_are_one_fatal_line_and_exit_1(override):
    import subprocess
    import sys
    result = subprocess.run([sys.executable, '-m', 'loom_avoid_ros.nodes.avoidance',
                             '--ros-args', '-p', override], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 1, result.stderr
    assert 'Traceback' not in result.stderr
    fatal = [line for line in result.stderr.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1, result.stderr
    assert override.split(':=')[0].split('.')[0] in result.stderr or 'eq. omega' in \
        result.stderr


def test_a_node_whose_constructor_raises_is_destroyed_before_shutdown(ros):
    # left to the garbage collector at interpreter exit, a half-built node's DDS handles can hang
    # the process after its FATAL line (seen once in CI): run_node's build_node destroys it
    from rclpy.exceptions import InvalidHandle
    from std_msgs.msg import String

    from loom_avoid_ros.core.errors import LoomAvoidError
    from loom_avoid_ros.nodes.common import build_node

    context, _ = ros
    built = []

    class RaisesAfterInit(Node):
        def __init__(self):
            super().__init__('raises_after_init', context=context)
            built.append(self)
            self.create_publisher(String, 'half_built', 1)
            raise LoomAvoidError('a bad parameter')

    with pytest.raises(LoomAvoidError, match='a bad parameter'):
        build_node(RaisesAfterInit)
    with pytest.raises(InvalidHandle):
        built[0].get_node_names()


def test_rejections_are_logged_per_reason():
    from loom_avoid_ros.nodes.common import ThrottledCounter

    class Logger:
        lines = []

        def warn(self, text):
            self.lines.append(text)

    class FakeNode:
        logger = Logger()

        def get_logger(self):
            return self.logger

    counter = ThrottledCounter(FakeNode(), period=60.0)
    for reason in ('a', 'b', 'a', 'c', 'b'):
        counter.reject(reason, 'detail')
    assert counter.counts == {'a': 2, 'b': 2, 'c': 1}
    assert [line.split(')')[0] for line in Logger.lines] == [
        'rejected input (a', 'rejected input (b', 'rejected input (c']
