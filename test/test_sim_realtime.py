"""The sim in real time with a foreign controller, its live view and the Foxglove layout.

The pattern a user copies to test their own stack against the package's scenarios and metrics:
start the sim with ``mode: realtime`` and a ``rate_factor`` k, run your controller (here a tiny
wall-clock node that steers straight at the obstacle), wait for the sim to exit, and assert on
its ``summary.json``. Every wait has a condition and a deadline; the outcome asserted (a
collision) holds with margin even when the machine falls behind real time (the summary says by
how much: ``late_steps``, ``max_lag``, ``real_time_factor``).
"""

import json
import math
from pathlib import Path
import re
import time

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry, Path as PathMsg
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.qos import QoSProfile, DurabilityPolicy, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray
import yaml

from loom_avoid_ros.core import load_scenario
from loom_avoid_ros.core.angles import yaw_from_quaternion, wrap_angle
from loom_avoid_ros.core.scenario import builtin_scenarios
from loom_avoid_ros.launcher import ProcessGroup, write_params_file

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ROOT / 'config' / 'foxglove_layout.json'
RATE_FACTOR = 5.0  # 250 steps per wall second: a loaded 2-core machine keeps up
DEMO_DURATION = 12.0  # the real-time demo's run [s of sim time]
SPEED = 1.0  # the foreign controller's forward speed [m/s]


class PursuitController(Node):
    """A foreign controller: drives at SPEED straight at the obstacle, on the wall clock.

    It knows nothing of this package: it reads the two pose topics, publishes plain
    geometry_msgs/Twist on cmd_vel at 50 Hz wall time (not use_sim_time).
    """

    def __init__(self, **kwargs):
        super().__init__('pursuit_controller', **kwargs)
        self.robot = self.obstacle = None
        self.create_subscription(Odometry, 'robot/pose', lambda m: setattr(self, 'robot', m),
                                 10)
        self.create_subscription(Odometry, 'obstacle/pose',
                                 lambda m: setattr(self, 'obstacle', m), 10)
        self.pub = self.create_publisher(Twist, 'cmd_vel', 10)
        self.sent = 0
        self.create_timer(0.02, self._on_timer)

    def _on_timer(self):
        if self.robot is None or self.obstacle is None:
            return
        r, o = self.robot.pose.pose, self.obstacle.pose.pose
        q = r.orientation
        bearing = math.atan2(o.position.y - r.position.y, o.position.x - r.position.x)
        error = wrap_angle(bearing - yaw_from_quaternion(q.x, q.y, q.z, q.w))
        cmd = Twist()
        cmd.linear.x = SPEED
        cmd.angular.z = max(-4.0, min(4.0, 4.0 * error))
        self.pub.publish(cmd)
        self.sent += 1


def spin_while(executor, condition, timeout, what):
    deadline = time.monotonic() + timeout
    while condition():
        if time.monotonic() > deadline:
            pytest.fail(f'{what}: not done within {timeout} s')
        executor.spin_once(timeout_sec=0.02)


def stationary_rho_min(scenario):
    """Closest approach if the robot stood still at its start (no controller at all)."""
    obstacle, robot_xy = scenario.obstacle_start, scenario.robot_start.position_xy()
    rho = []
    for n in range(scenario.steps):
        rho.append(float(np.hypot(*(obstacle.position_xy() - robot_xy))))
        obstacle = scenario.obstacle.step(obstacle, n * scenario.dt, scenario.dt, robot_xy)
    return min(rho)


@pytest.mark.ros
@pytest.mark.slow
def test_foreign_controller_in_realtime_collides_and_the_view_is_published(ros, tmp_path,
                                                                           record_property):
    context, executor = ros
    path = builtin_scenarios()['paper_scenario_1']
    scenario = load_scenario(path)
    r = scenario.params.r
    # without a controller the robot is not hit: a collision is the controller's doing
    assert stationary_rho_min(scenario) > 1.5 * r  # 0.94 m against r = 0.5 m
    summary_path = tmp_path / 'summary.json'
    params = write_params_file(tmp_path / 'params.yaml', {'sim': {
        'scenario': str(path), 'mode': 'realtime', 'rate_factor': RATE_FACTOR,
        'summary_path': str(summary_path), 'executor': 'single_threaded',
        # the controller publishes Twist: say so rather than take the type from the graph,
        # which can still list a publisher of a process an earlier test ended (until its
        # DDS lease expires)
        'cmd_vel_type': 'twist'}})

    controller = PursuitController(context=context)
    probe = Node('view_probe', context=context)
    markers, clocks, paths = [], [], []
    probe.create_subscription(MarkerArray, 'sim/markers', markers.append, 100)
    probe.create_subscription(Clock, '/clock', lambda m: clocks.append(m), 100)
    probe.create_subscription(PathMsg, 'sim/path', paths.append, QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    executor.add_node(controller)
    executor.add_node(probe)
    published = {}
    with ProcessGroup() as group:
        sim = group.start('sim', 'sim', ['--ros-args', '--params-file', str(params)],
                          tmp_path / 'sim.log')

        def running():
            # while it runs, note what the sim publishes (from the graph, once it is seen)
            # until both view topics are listed: the graph can show the sim with part of them
            if not {'/sim/markers', '/sim/path'} <= set(published) and (
                    'sim' in probe.get_node_names()):
                published.update(probe.get_publisher_names_and_types_by_node('sim', '/'))
            return sim.returncode is None

        # the run lasts duration / k = 4 s of wall time; the rest is start-up slack
        spin_while(executor, running, 60 + scenario.duration / RATE_FACTOR,
                   'the realtime sim run')
        assert sim.returncode == 0, sim.log_tail()
    summary = json.loads(summary_path.read_text())
    for key in ('real_time_factor', 'late_steps', 'max_lag', 'schedule_resets', 'rho_min',
                'first_collision_time'):
        record_property(key, summary[key])
    assert summary['mode'] == 'realtime' and summary['steps'] == scenario.steps
    cmd = summary['commands']['cmd_vel']
    assert cmd['type'] == 'twist' and cmd['received'] > 0 and cmd['steps_applied'] > 0
    assert summary['collided'] and summary['rho_min'] < r
    # at 1 m/s straight at it, the hit comes long before the obstacle's own pass
    assert summary['first_collision_time'] < 8.0
    assert controller.sent > 0

    # the live view: /clock, the latched path, markers of every kind
    assert clocks and paths and len(paths[-1].poses) > 10
    namespaces = {m.ns for array in markers for m in array.markers}
    assert {'robot', 'obstacle', 'safety_radius', 'path', 'trail', 'label'} <= namespaces
    hit = [m for array in markers for m in array.markers if m.ns == 'safety_radius'
           and m.color.r > 0.5 and m.color.g < 0.5]
    assert hit, 'the safety circle never turned red'
    # what the layout shows live is what the sim published
    live = {t for t in layout_topics(json.loads(LAYOUT.read_text())) if t.startswith('/sim/')}
    assert live and live <= set(published), (live, sorted(published))


def layout_topics(layout):
    """Every topic a Foxglove layout reads: 3D topics, message paths, user-script inputs."""
    topics = set()
    for cfg in layout['configById'].values():
        topics.update(cfg.get('topics', {}))
        for path in cfg.get('paths', []):
            topics.add(re.match(r'(/[^.{\[]+)', path['value']).group(1))
        if 'topicPath' in cfg:
            topics.add(re.match(r'(/[^.{\[]+)', cfg['topicPath']).group(1))
    for script in layout.get('userNodes', {}).values():
        inputs = re.search(r'inputs\s*=\s*\[([^\]]*)\]', script['sourceCode']).group(1)
        topics.update(re.findall(r'"(/[^"]+)"', inputs))
    return topics


def script_outputs(layout):
    return {re.search(r'output\s*=\s*"([^"]+)"', s['sourceCode']).group(1)
            for s in layout.get('userNodes', {}).values()}


def mosaic_leaves(node):
    if isinstance(node, str):
        return [node]
    return mosaic_leaves(node['first']) + mosaic_leaves(node['second'])


def test_foxglove_layout_parses_and_reads_only_topics_the_loop_publishes():
    layout = json.loads(LAYOUT.read_text())
    assert {'configById', 'layout', 'globalVariables', 'userNodes', 'playbackConfig'} <= set(
        layout)
    leaves = mosaic_leaves(layout['layout'])
    assert sorted(leaves) == sorted(layout['configById'])
    kinds = {leaf.split('!')[0] for leaf in leaves}
    assert {'3D', 'Plot', 'RawMessages'} <= kinds
    bag_topics = set()
    for bag in ('paper_scenario_1', 'paper_scenario_2'):
        meta = yaml.safe_load((ROOT / 'bags' / bag / 'metadata.yaml').read_text())
        bag_topics |= {t['topic_metadata']['name']
                       for t in meta['rosbag2_bagfile_information']['topics_with_message_count']}
    outputs = script_outputs(layout)
    # the sim's live-view topics (checked against the running sim's graph above)
    sim_view = {'/sim/markers', '/sim/path'}
    unknown = layout_topics(layout) - bag_topics - outputs - sim_view
    assert not unknown, unknown
    # the bags alone fill the 3D view (poses) and the u_ca, range and TTC plots
    plotted = {p['value'] for cfg in layout['configById'].values() for p in cfg.get('paths', [])}
    assert any(v.startswith('/avoidance/u_ca') for v in plotted)
    assert any(v.startswith('/ground_truth/range') for v in plotted)
    assert any(v.split('.')[0] in outputs and 'ttc' in v for v in plotted)
    three_d = next(cfg for pid, cfg in layout['configById'].items() if pid.startswith('3D!'))
    assert {'/robot/pose', '/obstacle/pose'} <= set(three_d['topics']) & bag_topics


@pytest.mark.ros
def test_realtime_inputs_hold_the_latest_command_drop_it_after_the_timeout_and_teleop_wins(
        ros):
    from geometry_msgs.msg import TwistStamped
    from rclpy.parameter import Parameter

    from loom_avoid_ros.nodes.common import to_stamp
    from loom_avoid_ros.nodes.sim import SimNode

    context, executor = ros
    sim = SimNode(context=context, parameter_overrides=[
        Parameter('mode', value='realtime'), Parameter('cmd_vel_type', value='auto')])
    driver = Node('driver', context=context)
    executor.add_node(sim)
    executor.add_node(driver)
    controller = driver.create_publisher(TwistStamped, 'cmd_vel', 10)
    teleop = driver.create_publisher(Twist, 'teleop/cmd_vel', 10)
    teleop_in, cmd_in = sim._inputs
    spin_while(executor, lambda: not (teleop_in.discover() and cmd_in.discover()), 20,
               'auto discovery of both command types')
    assert (teleop_in.kind, cmd_in.kind) == ('twist', 'twist_stamped')
    spin_while(executor, lambda: not (controller.get_subscription_count()
                                      and teleop.get_subscription_count()), 20, 'matching')

    def stamped(v, t):
        msg = TwistStamped()
        msg.header.stamp = to_stamp(t)
        msg.twist.linear.x = v
        return msg

    sim._t = 1.0
    controller.publish(stamped(0.3, 1.0))
    spin_while(executor, lambda: cmd_in.received < 1, 10, 'the controller command')
    assert sim._held_command(1.2) == ((0.3, 0.0), 1)
    assert sim._held_command(1.51) == ((0.0, 0.0), -1)  # older than 0.5 s: the robot stops
    teleop.publish(Twist())  # a hand driver's stop wins over the controller while fresh
    controller.publish(stamped(0.4, 1.0))
    spin_while(executor, lambda: teleop_in.received < 1 or cmd_in.received < 2, 10,
               'both commands')
    assert sim._held_command(1.3) == ((0.0, 0.0), 0)
    sim._t = 2.0  # the teleop command goes stale; the controller's newer one takes over
    controller.publish(stamped(0.5, 2.0))
    spin_while(executor, lambda: cmd_in.received < 3, 10, 'the third command')
    assert sim._held_command(2.1) == ((0.5, 0.0), 1)
    # a stamped command already older than the timeout on arrival is dropped
    controller.publish(stamped(0.9, 1.0))
    spin_while(executor, lambda: cmd_in.dropped_late < 1, 10, 'the late command')
    assert sim._held_command(2.1) == ((0.5, 0.0), 1)
    sim.destroy_node()
    driver.destroy_node()


def test_demo_realtime_parameters_leave_lockstep_everywhere():
    from loom_avoid_ros.core.errors import LoomAvoidError
    from loom_avoid_ros.demo import realtime_parameters
    from loom_avoid_ros.launcher import node_parameters

    path = builtin_scenarios()['paper_scenario_1']
    params = realtime_parameters(node_parameters(load_scenario(path), path), 4.0)
    assert params['sim']['mode'] == 'realtime' and params['sim']['rate_factor'] == 4.0
    assert not params['avoidance']['lockstep'] and not params['perception_emulator']['lockstep']
    assert params['avoidance']['use_sim_time'] and params['perception_emulator']['use_sim_time']
    # the sim is told the avoidance node's command type (not left to the graph)
    assert params['sim']['cmd_vel_type'] == params['avoidance'].get('cmd_vel_type',
                                                                    'twist_stamped')
    with pytest.raises(LoomAvoidError, match='rate factor'):
        realtime_parameters(node_parameters(load_scenario(path), path), 0.0)


@pytest.mark.ros
@pytest.mark.slow
def test_demo_in_realtime_avoids_and_records_the_live_view(tmp_path, record_property):
    from rclpy.serialization import deserialize_message

    from loom_avoid_ros.bag.read import open_bag
    from loom_avoid_ros.demo import run_loop

    # 1x: real time is not lockstep, so the outcome depends on how well the machine keeps up;
    # rho_min is about 2.0 m on an idle machine (as in lockstep) and fell to 0.87 m at x2 with
    # the load average near 6 (late perception, stale-perception stops), still outside r = 0.5 m.
    # The assertion is the one that matters: the run stays outside the safety radius.
    # Scenario 1 cut to 12 s of sim time (CI time): the obstacle starts at 3.5 s and the closest
    # approach is near 8 s, so the whole encounter is in the run.
    scenario = yaml.safe_load((ROOT / 'config' / 'scenarios' / 'paper_scenario_1.yaml')
                              .read_text())
    scenario['duration'] = DEMO_DURATION
    scenario_file = tmp_path / 'paper_scenario_1_short.yaml'
    scenario_file.write_text(yaml.safe_dump(scenario))
    summary = run_loop(str(scenario_file), tmp_path, record=True, rate_factor=1.0)
    for key in ('real_time_factor', 'late_steps', 'max_lag', 'rho_min'):
        record_property(key, summary[key])
    assert summary['mode'] == 'realtime' and summary['debug_complete']
    assert not summary['collided'] and summary['rho_min'] > 0.5
    assert summary['engagements'] >= 1
    assert summary['commands']['cmd_vel']['type'] == 'twist_stamped'
    bag = open_bag(tmp_path / 'bag')
    _, raw = bag.raw('/sim/markers')
    arrays = [deserialize_message(data, MarkerArray) for data in raw]
    # 10 Hz of sim time while the recorder listened (it may join a few seconds late under load:
    # 93 of 120 arrays once): distinct stamps, at least 90 % of 10 Hz between first and last
    stamps = sorted({a.markers[0].header.stamp.sec + 1e-9 * a.markers[0].header.stamp.nanosec
                     for a in arrays})
    assert len(stamps) == len(arrays) and stamps[-1] - stamps[0] > 0.5 * DEMO_DURATION
    assert len(stamps) >= 0.9 * 10.0 * (stamps[-1] - stamps[0])
    assert {'robot', 'obstacle', 'safety_radius', 'path'} <= {
        m.ns for a in arrays for m in a.markers}
    assert bag.has('/sim/path')
