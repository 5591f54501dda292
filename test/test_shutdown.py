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
def test_streams_commands_without_inputs_and_sends_zero_on_shutdown(ros, tmp_path, signum):
    context, executor = ros
    probe = Node('shutdown_probe', context=context)
    executor.add_node(probe)
    commands = Collector(probe, TwistStamped, 'cmd_vel', 1000)
    with ProcessGroup() as group:
        node = group.start('avoidance', 'avoidance', [
            '--ros-args', '-p', 'trajectory.type:=line', '-p',
            'trajectory.points:=[0.0, 0.0, 5.0, 0.0]'], tmp_path / 'avoidance.log')
        # no odometry at all: the node must still publish (zero) commands every period
        spin_until(executor, lambda: len(commands) >= 20, 20)
        assert all(m.twist.linear.x == 0.0 and m.twist.angular.z == 0.0
                   for m in commands.messages)
        before = len(commands)
        node.process.send_signal(signum)
        node.process.wait(10)
        assert node.process.returncode == 0, node.log_tail()
        spin_until(executor, lambda: len(commands) > before, 5)
    assert 'shut down: zero command sent' in node.log_path.read_text()
    last = commands.last
    assert last.twist.linear.x == 0.0 and last.twist.angular.z == 0.0
