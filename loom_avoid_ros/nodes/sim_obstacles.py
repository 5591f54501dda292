"""The sim with several obstacles (a scenario's ``obstacles:`` list; helper of :mod:`.sim`).

A scenario with one obstacle runs the sim's own loop, unchanged (``obstacle/pose``,
``ground_truth/range``). With N > 1 obstacles the loops here (lockstep and real time) move
every obstacle (``scenario.obstacles``, each with its own motion model, stepped before the
robot from the robot's position, as the core ``simulate`` does) and publish, stamped t_n:

    obstacles/<name>/pose: each obstacle's tracker stream (``tracker_type``, world frame);
        :func:`~loom_avoid_ros.core.node_params.obstacle_pose_topics` names them (the
        launcher hands the same names to the perception emulator).
    ground_truth/range (sensor_msgs/Range): range to the nearest obstacle [m];
    ground_truth/ranges (sensor_msgs/JointState): name = obstacle names, position = true
        range rho [m], velocity = rho_dot [m/s] of each obstacle; ground_truth/collision
        (std_msgs/Bool): any obstacle within r. For tests and bags only.
    sim/markers (``marker_rate`` > 0): the single-obstacle view for the first obstacle plus a
        body disc and safety circle (namespaces ``obstacle``, ``safety_radius``, marker id =
        index) for every other one.

The real-time loop (``mode: realtime``) is the sim's, with every obstacle (without the
per-command-input statistics of its summary).

summary.json holds, over all obstacles, ``rho_min``, ``tau_min``, ``collided`` and
``entered_anti_target`` (rho = range to the nearest obstacle at each step), and
``per_obstacle``: one entry per obstacle (``name``, ``rho_min``, ``tau_min``,
``entered_anti_target``). The trace adds ``obs_<k>_x``, ``obs_<k>_y``,
``obs_<k>_rho``, ``obs_<k>_rho_dot`` per obstacle k (0-based, scenario order).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from rclpy.executors import Executor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Range
from std_msgs.msg import Bool
from visualization_msgs.msg import MarkerArray

from ..core.geometry import los_geometry
from ..core.metrics import multi_obstacle_assumptions, obstacle_summaries, summarize
from ..core.node_params import obstacle_pose_topics
from ..core.unicycle import robot_step
from .common import check_stop, to_stamp
from .sim_view import OBSTACLE_RADIUS, RealtimeLag, _disc, _marker, _points

__all__ = ['MultiObstacleSim', 'multi_summary']


class MultiObstacleSim:
    """Publishers and the lockstep loop of a sim node whose scenario has several obstacles."""

    def __init__(self, node: Any, tracker_type: type, qos: Any) -> None:
        self.node = node
        sc = node.scenario
        self.names = sc.obstacle_names
        self.topics = obstacle_pose_topics(self.names)
        self.pubs = [node.create_publisher(tracker_type, topic, qos) for topic in self.topics]
        self.pub_ranges = node.create_publisher(JointState, 'ground_truth/ranges', qos)

    # publishing one state ----------------------------------------------------------------

    def publish_state(self, stamp: Any, robot: Any, states: list[Any], truths: list[Any]
                      ) -> float:
        """Every pose and the ground truth of one instant; returns the nearest range [m]."""
        node = self.node
        node._pub_clock.publish(Clock(clock=stamp))
        for pub, s in zip(self.pubs, states):
            pub.publish(node._tracker_msg(stamp, 'obstacle', s.x, s.y, s.heading, s.speed,
                                          s.turn_rate))
        tracker = node._tracker_msg(stamp, 'base_link', robot.x, robot.y, robot.yaw, robot.v,
                                    robot.w)
        node._pub_robot.publish(tracker)
        node._pub_odom.publish(tracker if node._tracker == 'odometry' else node._tracker_msg(
            stamp, 'base_link', robot.x, robot.y, robot.yaw, robot.v, robot.w, 'odometry'))
        rho = [float(g.rho) for g in truths]
        ranges = JointState()
        ranges.header.stamp, ranges.header.frame_id = stamp, 'base_link'
        ranges.name = list(self.names)
        ranges.position = rho
        ranges.velocity = [float(g.rho_dot) for g in truths]
        self.pub_ranges.publish(ranges)
        nearest = min(rho)
        msg = Range()
        msg.header.stamp, msg.header.frame_id = stamp, 'base_link'
        msg.radiation_type = Range.INFRARED
        msg.field_of_view = float(2 * math.pi)
        msg.min_range, msg.max_range = 0.0, float('inf')
        msg.range = nearest
        node._pub_range.publish(msg)
        if node._camera is not None:   # the images last, as the single-obstacle loop's
            node._camera.publish_scene(stamp, robot, states)
        collided = bool(nearest <= node.scenario.params.r)
        if node.mode == 'realtime' or collided is not node._collided:
            node._collided = collided
            node._pub_collision.publish(Bool(data=collided))
        return nearest

    def markers(self, stamp: Any, states: list[Any]) -> MarkerArray:
        """Disc and safety circle of every obstacle after the first (ids 1..N-1)."""
        node = self.node
        w, r = node._world, node.scenario.params.r
        out = MarkerArray()
        angles = np.linspace(0.0, 2.0 * math.pi, 73)
        for k, s in enumerate(states[1:], start=1):
            disc = _disc(stamp, w, 'obstacle', (s.x, s.y), OBSTACLE_RADIUS, (0.5, 0.5, 0.5, 0.8))
            disc.id = k
            out.markers.append(disc)
            circle = _marker(stamp, w, 'safety_radius', 4, (0.1, 0.75, 0.2, 0.9), k)
            circle.points = _points(np.column_stack([s.x + r * np.cos(angles),
                                                     s.y + r * np.sin(angles)]), 0.02)
            circle.scale.x = 0.03
            out.markers.append(circle)
        return out

    # the loop ----------------------------------------------------------------------------

    def _wait_for_obstacle_subscribers(self, executor: Executor) -> bool:
        node = self.node
        deadline = time.monotonic() + node._startup_timeout
        while time.monotonic() < deadline:
            if node._camera is not None:   # the camera path perceives images, not poses
                return True
            if all(p.get_subscription_count() >= node._expected for p in self.pubs):
                return True
            executor.spin_once(timeout_sec=0.05)
            check_stop()
        node.get_logger().error('peers not up: obstacle pose subscribers '
                                f'{[p.get_subscription_count() for p in self.pubs]}')
        return False

    def run_lockstep(self, executor: Executor) -> None:
        """The lockstep loop with every obstacle (the sim's ``_run_lockstep`` for N > 1)."""
        node = self.node
        sc = node.scenario
        if not (node._wait_for_peers(executor)
                and self._wait_for_obstacle_subscribers(executor)):
            node.exit_status = 1
            return
        dt_ns = round(1e9 / sc.control_rate)
        dt = dt_ns * 1e-9
        obstacles = sc.obstacles
        robot = sc.robot_start
        states = [o.start for o in obstacles]
        k_count = len(obstacles)
        names = ('t', 'robot_x', 'robot_y', 'robot_yaw', 'robot_v', 'obstacle_x', 'obstacle_y',
                 'rho', 'rho_dot', 'v_cmd', 'w_cmd', 'obstacle_heading', 'obstacle_speed',
                 *(f'obs_{k}_{q}' for k in range(k_count)
                   for q in ('x', 'y', 'heading', 'speed', 'rho', 'rho_dot')))
        rows = []
        command = (0.0, 0.0)
        wall_start = time.perf_counter()
        for n in range(sc.steps):
            t_ns = n * dt_ns
            t = t_ns * 1e-9
            stamp = to_stamp(t)
            robot_xy, robot_vxy = robot.position_xy(), robot.velocity_xy()
            truths = [los_geometry(robot_xy, robot_vxy, s.position_xy(), s.velocity_xy())
                      for s in states]
            self.publish_state(stamp, robot, states, truths)
            command = node._await_command(executor, n, t_ns, command)
            near = int(np.argmin([float(g.rho) for g in truths]))
            first = states[0]
            rows.append((t, robot.x, robot.y, robot.yaw, robot.v, first.x, first.y,
                         truths[near].rho, truths[near].rho_dot, *command, first.heading,
                         first.speed, *(v for s, g in zip(states, truths) for v in (
                             s.x, s.y, s.heading, s.speed, g.rho, g.rho_dot))))
            if node._marker_rate > 0:
                node._publish_view(n, stamp, robot, first, float(truths[0].rho))
                every = max(1, round(sc.control_rate / node._marker_rate))
                if n % every == 0 or n == sc.steps - 1:
                    node._pub_markers.publish(self.markers(stamp, states))
            states = [o.model.step(s, t, dt, robot_xy) for o, s in zip(obstacles, states)]
            robot = robot_step(robot, command[0], command[1], dt, sc.limits)
        wall = time.perf_counter() - wall_start
        deadline = time.monotonic() + node._deadline
        while len(node._debug['engaged']) < sc.steps and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            check_stop()
        node._finish(names, rows, wall, dt,
                     more=multi_summary(sc.params, self.names, names, rows, dt))


    def run_realtime(self, executor: Executor) -> None:
        """The real-time loop with every obstacle (the sim's ``_run_realtime`` for N > 1)."""
        node = self.node
        sc = node.scenario
        if node._wait_controller:
            node._wait_realtime(executor)
        dt_ns = round(1e9 / sc.control_rate)
        dt = dt_ns * 1e-9
        obstacles = sc.obstacles
        robot, states = sc.robot_start, [o.start for o in obstacles]
        names = ('t', 'robot_x', 'robot_y', 'robot_yaw', 'robot_v', 'obstacle_x', 'obstacle_y',
                 'rho', 'rho_dot', 'v_cmd', 'w_cmd', 'command_source', 'held_u_ca',
                 'held_engaged', 'obstacle_heading', 'obstacle_speed',
                 *(f'obs_{k}_{q}' for k in range(len(obstacles))
                   for q in ('x', 'y', 'heading', 'speed', 'rho', 'rho_dot')))
        rows = []
        idle = 0
        lag = RealtimeLag()
        wall_start = time.perf_counter()
        for n in node._realtime_steps(executor, dt, lag):
            t = n * dt_ns * 1e-9
            node._t = t
            stamp = to_stamp(t)
            robot_xy, robot_vxy = robot.position_xy(), robot.velocity_xy()
            truths = [los_geometry(robot_xy, robot_vxy, o.position_xy(), o.velocity_xy())
                      for o in states]
            self.publish_state(stamp, robot, states, truths)
            first = states[0]
            if node._marker_rate > 0:
                node._publish_view(n, stamp, robot, first, float(truths[0].rho))
                every = max(1, round(sc.control_rate / node._marker_rate))
                if n % every == 0 or n == sc.steps - 1:
                    node._pub_markers.publish(self.markers(stamp, states))
            command, source = node._held_command(t)
            idle += source < 0
            debug = [float(node._debug[k][-1]) if node._debug[k] else 0.0
                     for k in ('u_ca', 'engaged')]
            near = int(np.argmin([float(g.rho) for g in truths]))
            rows.append((t, robot.x, robot.y, robot.yaw, robot.v, first.x, first.y,
                         truths[near].rho, truths[near].rho_dot, *command, source, *debug,
                         first.heading, first.speed, *(v for o, g in zip(states, truths)
                                                       for v in (o.x, o.y, o.heading, o.speed,
                                                                 g.rho, g.rho_dot))))
            states = [o.model.step(x, t, dt, robot_xy) for o, x in zip(obstacles, states)]
            robot = robot_step(robot, command[0], command[1], dt, sc.limits)
        wall = time.perf_counter() - wall_start
        cols = np.array(rows, dtype=float).reshape(len(rows), len(names))
        extra = {'mode': 'realtime', 'rate_factor': node._rate_factor, 'late_steps': lag.late,
                 'max_lag': lag.max_lag, 'schedule_resets': lag.resets,
                 'steps_without_command': idle}
        got = all(node._debug[k] for k in ('u_ca', 'engaged'))
        debug = ({'u_ca': cols[:, names.index('held_u_ca')], 'u_tr': np.zeros(len(rows)),
                  'engaged': cols[:, names.index('held_engaged')]} if got else None)
        node._finish(names, rows, wall, dt, extra=extra, debug=debug,
                     more=multi_summary(sc.params, self.names, names, rows, dt))

def multi_summary(params: Any, obstacle_names: tuple[str, ...], names: tuple[str, ...],
                  rows: list[tuple[float, ...]], dt: float) -> dict[str, Any]:
    """What summary.json adds or replaces with several obstacles (as the core ``simulate``).

    ``rho_min``, ``tau_min``, ``entered_anti_target`` and ``collided`` over every obstacle,
    ``per_obstacle`` and the theorem's assumptions of each obstacle.
    """
    cols = np.array(rows, dtype=float).reshape(len(rows), len(names))
    col = {k: cols[:, i] for i, k in enumerate(names)}
    k_count = len(obstacle_names)
    multi = {f'obstacles_{q}': np.stack([col[f'obs_{k}_{q}'] for k in range(k_count)], axis=-1)
             for q in ('x', 'y', 'heading', 'speed', 'rho', 'rho_dot')}
    n = cols.shape[0]
    overall = summarize(params, t=col['t'], rho=multi['obstacles_rho'],
                        rho_dot=multi['obstacles_rho_dot'], u_ca=np.zeros(n),
                        engaged=np.zeros(n, dtype=bool), saturated=np.zeros(n, dtype=bool),
                        tracking_error=np.zeros(n), dt=dt)
    out: dict[str, Any] = {k: overall[k] for k in ('rho_min', 'tau_min', 'entered_anti_target',
                                                   'collided')}
    out['obstacles'] = list(obstacle_names)
    out['per_obstacle'] = obstacle_summaries(params, obstacle_names, multi['obstacles_rho'],
                                             multi['obstacles_rho_dot'])
    out.update(multi_obstacle_assumptions(params, {**col, **multi}, dt, obstacle_names))
    return out
