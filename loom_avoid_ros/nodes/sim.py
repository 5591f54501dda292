"""sim: kinematic simulator of robot and obstacle, owner of /clock; lockstep or real time.

``mode: lockstep`` (default, the tests' mode): each step n it publishes the state at
t_n = n dt, waits (with a wall-clock deadline) for the command stamped t_n, then integrates the
robot (unicycle within its limits) and the obstacle (the scenario's motion model) by dt. The
loop runs as fast as the nodes answer, and the same scenario and seed give the same commands
whatever the machine's load. A missed deadline is counted and logged; the last command is held
for that step.

``mode: realtime``: the sim integrates at the control rate on its own clock, ``rate_factor``
times faster than the wall clock (1: watch a run; k > 1: a user's CI), and never waits for a
command: it holds the latest one from any publisher on cmd_vel (Twist or TwistStamped, see
``cmd_vel_type``) and drops it once older than ``cmd_timeout`` (0.5 s, the Jackal's
diff_drive_controller), stopping the robot. A fresh command on ``teleop_topic`` overrides
cmd_vel (as the Jackal's twist_mux lets the joystick override). /clock is published every step
for use_sim_time nodes. If the machine cannot keep up, the steps run late: the summary reports
``late_steps`` and ``max_lag`` and the achieved ``real_time_factor``, and a lag over
``max_lag`` is dropped (the schedule restarts from now, counted in ``schedule_resets``).

Publications (all stamped t_n):
    /clock (rosgraph_msgs/Clock); in lockstep published after the three pose streams (the
        nodes work on stamps there, and the step need not wait on their clock callbacks).
        Lockstep publishes the poses first, then /clock, ground truth and camera images.
    robot/pose, obstacle/pose: tracker-like streams (``tracker_type``), world frame; in
        lockstep, Odometry is published as its serialised bytes (:mod:`.wire`: the same
        messages on the wire, without building rclpy message objects).
    odom (nav_msgs/Odometry): the robot's own odometry (world frame, child base_link).
    ground_truth/range (sensor_msgs/Range): true range [m]; ground_truth/collision
        (std_msgs/Bool, latched): range <= r, in lockstep only at step 0 and when it changes.
        For tests and bags only: no controller may use them.
    sim/markers (visualization_msgs/MarkerArray, ``marker_rate``) and sim/path (nav_msgs/Path,
        latched): the live view for RViz/Foxglove (:mod:`.sim_view`; on by default in real
        time only, so a lockstep step does the same work as before).

Several obstacles (a scenario's ``obstacles:`` list; the camera renders them all): their poses
on obstacles/<name>/pose, ground_truth/ranges per obstacle and per_obstacle in the summary;
see :mod:`.sim_obstacles`.

Subscriptions:
    cmd_vel (lockstep: geometry_msgs/TwistStamped; realtime: ``cmd_vel_type``) and, in real
    time, ``teleop_topic``; avoidance/u_ca, avoidance/u_tr (std_msgs/Float64) and
    avoidance/engaged (std_msgs/Bool), or the same batched in avoidance/debug
    (std_msgs/Float64MultiArray), to write the run's summary.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry, Path as PathMsg
import numpy as np
from rclpy.executors import Executor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range
from std_msgs.msg import Bool, Float64, Float64MultiArray
from visualization_msgs.msg import MarkerArray

from ..bag.record import LOOP_TOPICS
from ..core.angles import quaternion_from_yaw
from ..core.errors import LoomAvoidError
from ..core.fast_perception import range_truth
from ..core.fast_unicycle import scalar_robot_step
from ..core.geometry import los_geometry
from ..core.metrics import json_safe, saturated_commands, summarize, theorem_assumptions
from ..core.scenario import load_scenario, resolve_scenario
from ..core.unicycle import robot_step
from .common import (EXIT_FLUSH, LOCKSTEP_DEPTH, TRACKER_TYPES, check_stop, describe, latched_qos,
                     make_executor, reliable_qos, require_choice, run_node, sensor_qos,
                     to_nanoseconds, to_stamp, unrecorded_topics)
from .sim_view import (CMD_TYPES, CommandInput, RealtimeLag, ViewState, path_message, path_points,
                       view_markers)
from .wire import odometry_bytes, read_message

__all__ = ['SimNode', 'main', 'MODES']

MODES = ('lockstep', 'realtime')
"""Values of the ``mode`` parameter."""


class SimNode(Node):
    """Lockstep or real-time simulator; :meth:`run` drives the loop (it is the node's spin)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('sim', **kwargs)
        p = self.declare_parameter
        name = p('scenario', 'paper_scenario_1', describe(
            'scenario YAML file or the name of a shipped scenario', read_only=True)).value
        self.scenario = load_scenario(resolve_scenario(name))
        self._deadline = p('step_deadline', 10.0, describe(
            'wall-clock time a step waits for its command [s] (a dead-node guard)', low=1e-3,
            high=3600.0, read_only=True)).value
        self._startup_timeout = p('startup_timeout', 30.0, describe(
            'wall-clock time to wait for the other nodes [s]', low=0.1, high=3600.0,
            read_only=True)).value
        self._expected = p('expected_subscribers', 1, describe(
            'subscriptions each state topic needs before step 0 (2 with a recorder; realtime '
            'may take 0: start without waiting for a subscriber)', low=0,
            high=100, integer=True, read_only=True)).value
        self._recorder = p('recorder_node', '', describe(
            'lockstep: step 0 also waits (up to startup_timeout, then warns and starts) until '
            "this node (a recorder in this namespace, its name only) subscribes to every loop "
            "topic (bag.record's LOOP_TOPICS) that has a publisher; empty: no recorder to wait "
            'for', read_only=True)).value
        self._tracker = p('tracker_type', 'odometry', describe(
            'tracker message type: odometry | pose | pose_with_covariance',
            read_only=True)).value
        self._world = p('world_frame', 'map', describe('world frame id', read_only=True)).value
        self._summary_path = p('summary_path', '', describe(
            'write the run summary (JSON) here; empty: do not', read_only=True)).value
        self._trace_path = p('trace_path', '', describe(
            'write the per-step record (.npz) here; empty: do not', read_only=True)).value
        self.mode = p('mode', 'lockstep', describe(
            'lockstep (wait for the command stamped t_n: deterministic, the tests) or realtime '
            '(own clock, hold the latest command of any publisher)', read_only=True)).value
        realtime = self.mode == 'realtime'
        self._rate_factor = p('rate_factor', 1.0, describe(
            'realtime: sim seconds per wall-clock second (1: watch a run; k > 1: CI)',
            low=0.01, high=100.0, read_only=True)).value
        self._cmd_timeout = p('cmd_timeout', 0.5, describe(
            'realtime: a command older than this is dropped and the robot stops [s, sim time] '
            "(the Jackal's diff_drive_controller cmd_vel_timeout)", low=1e-3, high=60.0,
            read_only=True)).value
        cmd_type = p('cmd_vel_type', 'auto', describe(
            "realtime: type of cmd_vel and teleop_topic: auto (the first publisher's type) | "
            'twist_stamped | twist', read_only=True)).value
        teleop = p('teleop_topic', 'teleop/cmd_vel', describe(
            'realtime: commands here override cmd_vel while fresh (a hand driver); empty: none',
            read_only=True)).value
        self._wait_controller = p('wait_for_controller', True, describe(
            'realtime: step 0 waits (up to startup_timeout) for a command publisher and the '
            'state subscribers, then starts anyway', read_only=True)).value
        self._max_lag = p('max_lag', 0.25, describe(
            'realtime: a lag behind the schedule beyond this is dropped [s, wall clock]',
            low=1e-3, high=60.0, read_only=True)).value
        self._marker_rate = p('marker_rate', 10.0 if realtime else 0.0, describe(
            'rate of sim/markers [Hz, sim time]; 0: none (default 10 in realtime, 0 in '
            'lockstep)', low=0.0, high=1000.0, read_only=True)).value
        require_choice('tracker_type', self._tracker, TRACKER_TYPES)
        require_choice('mode', self.mode, MODES)
        require_choice('cmd_vel_type', cmd_type, ('auto', *CMD_TYPES))
        if '/' in self._recorder or '~' in self._recorder:
            raise LoomAvoidError(f'parameter recorder_node: {self._recorder!r} is not a node '
                                 'name (a recorder in this namespace: its name only)')
        perception = p('perception', '', describe(
            'tracker | camera: render camera images (nodes/sim_camera.py); empty: camera if '
            'the scenario has a camera: section', read_only=True)).value
        self._camera = self._make_camera(perception, p('camera_compressed', False, describe(
            'also publish PNG CompressedImage (for bags)', read_only=True)).value)
        lockstep = not realtime
        qos = latched_qos(LOCKSTEP_DEPTH if lockstep else 100)
        self._pub_clock = self.create_publisher(Clock, '/clock',
                                                LOCKSTEP_DEPTH if lockstep else 10)
        self.exit_flush = EXIT_FLUSH if lockstep else 0.0  # run_node: a recorder acks the tail
        tracker_type = TRACKER_TYPES[self._tracker]
        self._pub_robot = self.create_publisher(tracker_type, 'robot/pose', qos)
        self._multi = None  # several obstacles: nodes/sim_obstacles.py runs the loop
        if len(self.scenario.obstacles) > 1:
            from .sim_obstacles import MultiObstacleSim
            self._multi = MultiObstacleSim(self, tracker_type, qos)
            self._pub_obstacle = self._multi.pubs[0]
        else:
            self._pub_obstacle = self.create_publisher(tracker_type, 'obstacle/pose', qos)
        self._pub_odom = self.create_publisher(Odometry, 'odom', qos)
        self._pub_range = self.create_publisher(Range, 'ground_truth/range', qos)
        self._pub_collision = self.create_publisher(Bool, 'ground_truth/collision', qos)
        self._commands: dict[int, tuple[float, float]] = {}
        self._collided: bool | None = None  # last published ground_truth/collision
        self._debug: dict[str, list[float]] = {'u_ca': [], 'u_tr': [], 'engaged': []}
        self._pub_markers = self.create_publisher(MarkerArray, 'sim/markers', 10)
        self._pub_path = self.create_publisher(PathMsg, 'sim/path', latched_qos(1))
        self._t = 0.0  # sim time of the last published state [s]
        self._inputs: list[CommandInput] = []
        if realtime:
            # best effort, volatile: matches every publisher (teleop, Nav2, avoidance)
            self._inputs = [CommandInput(self, topic, cmd_type, self._cmd_timeout,
                                         lambda: self._t, sensor_qos(10))
                            for topic in (teleop, 'cmd_vel') if topic]
        else:
            self.create_subscription(TwistStamped, 'cmd_vel', lambda d: self._on_cmd(
                read_message(d, TwistStamped)), qos, raw=True)  # read by nodes/wire.py
        # the avoidance node's outputs are latched only in lockstep
        debug_qos = reliable_qos(100) if realtime else qos
        for topic, msg_type in (('u_ca', Float64), ('u_tr', Float64), ('engaged', Bool)):
            self.create_subscription(msg_type, f'avoidance/{topic}',
                                     lambda m, k=topic: self._debug[k].append(float(m.data)),
                                     debug_qos)
        # or the three in one message per step (the avoidance node's debug_topics: batched)
        self.create_subscription(Float64MultiArray, 'avoidance/debug', self._on_debug if realtime
                                 else lambda d: self._on_debug(read_message(
                                     d, Float64MultiArray)), debug_qos, raw=not realtime)
        self.missed_deadlines = 0
        self.exit_status = 0

    def _make_camera(self, perception: str, compressed: bool) -> Any:
        """The simulated cameras, or None on the tracker path."""
        from ..core.camera_estimation import perception_source
        from .sim_camera import SimCamera
        self.perception_source = perception_source(self.scenario, perception or None)[0]
        if self.perception_source != 'camera':
            return None
        from ..core.camera import CameraConfig
        return SimCamera(self, self.scenario.camera or CameraConfig(), self.scenario.seed,
                         latched_qos(5), compressed)
    def _on_debug(self, msg: Float64MultiArray) -> None:
        u_ca, u_tr, engaged = msg.data[:3]
        self._debug['u_ca'].append(float(u_ca))
        self._debug['u_tr'].append(float(u_tr))
        self._debug['engaged'].append(float(engaged))

    def _on_cmd(self, msg: TwistStamped) -> None:
        twist = msg.twist
        self._commands[to_nanoseconds(msg.header.stamp)] = (twist.linear.x, twist.angular.z)

    # publishing one state ----------------------------------------------------------------

    def _tracker_msg(self, stamp, frame: str, x: float, y: float, yaw: float, speed: float,
                     turn_rate: float, kind: str | None = None):
        """A pose message of ``kind`` (default: the tracker type) in the world frame."""
        kind = kind or self._tracker
        qx, qy, qz, qw = quaternion_from_yaw(yaw)
        msg = TRACKER_TYPES[kind]()
        pose = msg.pose if kind == 'pose' else msg.pose.pose
        if kind == 'odometry':
            msg.child_frame_id = frame
            msg.twist.twist.linear.x = float(speed)
            msg.twist.twist.angular.z = float(turn_rate)
        msg.header.stamp = stamp
        msg.header.frame_id = self._world
        pose.position.x, pose.position.y = float(x), float(y)
        pose.orientation.x, pose.orientation.y = qx, qy
        pose.orientation.z, pose.orientation.w = qz, qw
        return msg

    def _tracker_bytes(self, stamp, frame: str, x: float, y: float, yaw: float, speed: float,
                       turn_rate: float) -> bytes:
        """:meth:`_tracker_msg` of an Odometry, serialised (:mod:`.wire`; lockstep)."""
        return odometry_bytes(to_nanoseconds(stamp), self._world, frame, x, y,
                              quaternion_from_yaw(yaw), speed, turn_rate)

    def _publish_state(self, stamp, robot, obstacle, rho: float) -> None:
        self._pub_clock.publish(Clock(clock=stamp))
        self._publish_poses(stamp, robot, obstacle, self._tracker_msg)
        self._publish_truth(stamp, rho)
        if self._camera is not None:
            self._camera.publish(stamp, robot, obstacle)

    def _publish_poses(self, stamp, robot, obstacle, make) -> None:
        """obstacle/pose, robot/pose and odom; ``make`` builds a tracker message (or bytes)."""
        self._pub_obstacle.publish(make(
            stamp, 'obstacle', obstacle.x, obstacle.y, obstacle.heading, obstacle.speed,
            obstacle.turn_rate))
        tracker = make(stamp, 'base_link', robot.x, robot.y, robot.yaw, robot.v, robot.w)
        self._pub_robot.publish(tracker)
        # the robot's own odometry is the same Odometry an odometry-type tracker gives
        self._pub_odom.publish(tracker if self._tracker == 'odometry' else self._tracker_msg(
            stamp, 'base_link', robot.x, robot.y, robot.yaw, robot.v, robot.w, 'odometry'))

    def _publish_truth(self, stamp, rho: float) -> None:
        """ground_truth/range, and ground_truth/collision (in lockstep: when it changes)."""
        rng = Range()
        rng.header.stamp = stamp
        rng.header.frame_id = 'base_link'
        rng.radiation_type = Range.INFRARED
        rng.field_of_view = float(2 * math.pi)
        rng.min_range, rng.max_range = 0.0, float('inf')
        rng.range = float(rho)
        self._pub_range.publish(rng)
        collided = bool(rho <= self.scenario.params.r)
        # lockstep: on change only (a transient-local state topic; one message per step less)
        if self.mode == 'realtime' or collided is not self._collided:
            self._collided = collided
            self._pub_collision.publish(Bool(data=collided))

    def _publish_lockstep(self, stamp, robot, obstacle) -> Any:
        """A lockstep state: what the nodes wait for first, then the rest; returns the truth.

        The Odometry streams go out as bytes (:mod:`.wire`: the same messages, a fraction of
        the cost); the ground truth is computed after them, and /clock follows them too (the
        nodes work on stamps in lockstep: the step need not wait on their clock callbacks).
        """
        make = self._tracker_bytes if self._tracker == 'odometry' else self._tracker_msg
        self._publish_poses(stamp, robot, obstacle, make)
        truth = range_truth(robot, obstacle)
        self._pub_clock.publish(Clock(clock=stamp))
        self._publish_truth(stamp, truth.rho)
        if self._camera is not None:
            self._camera.publish(stamp, robot, obstacle)
        return truth

    # the loop ----------------------------------------------------------------------------

    def _wait_for_peers(self, executor: Executor) -> bool:
        deadline = time.monotonic() + self._startup_timeout
        pubs = (self._pub_robot, self._pub_obstacle, self._pub_odom)
        if self._camera is not None:  # the poses are ground truth only; images are perceived
            pubs = (self._pub_odom,)
        unrecorded: list[str] = []
        while time.monotonic() < deadline:
            if (all(pub.get_subscription_count() >= self._expected for pub in pubs)
                    and (self._camera is None or self._camera.ready())
                    and self.count_publishers('cmd_vel') >= 1):
                unrecorded = self._unrecorded()
                if not unrecorded:
                    return True
            executor.spin_once(timeout_sec=0.05)
            check_stop()
        if unrecorded:  # the loop is up; a recorder told to record less must not stop it
            self.get_logger().warn(
                f'after {self._startup_timeout:g} s {self._recorder} does not record '
                f'{", ".join(unrecorded)}; starting anyway (its bag lacks them, or their first '
                'messages)')
            return True
        self.get_logger().error(
            f'peers not up after {self._startup_timeout:g} s: robot/pose has '
            f'{self._pub_robot.get_subscription_count()} subscriber(s), odom '
            f'{self._pub_odom.get_subscription_count()}, cmd_vel '
            f'{self.count_publishers("cmd_vel")} publisher(s)')
        return False

    def _unrecorded(self) -> list[str]:
        """Loop topics with a publisher that the recorder (``recorder_node``) misses."""
        if not self._recorder:
            return []
        # this node's own topics count the recorder among expected_subscribers
        return unrecorded_topics(self, self._recorder,
                                 [self.resolve_topic_name(t) for t in LOOP_TOPICS])

    def run(self) -> None:
        """Run the scenario to its end (the node's spin)."""
        executor = make_executor(self)
        if self._marker_rate > 0:
            self._view = ViewState(self._world, self.scenario.params.r, path_points(
                self.scenario.trajectory, self.scenario.duration))
            self._pub_path.publish(path_message(to_stamp(0.0), self._world,
                                                self._view.path_xy))
        if self._multi is not None:
            (self._multi.run_realtime if self.mode == 'realtime'
             else self._multi.run_lockstep)(executor)
        elif self.mode == 'realtime':
            self._run_realtime(executor)
        else:
            self._run_lockstep(executor)

    def _run_lockstep(self, executor: Executor) -> None:
        sc = self.scenario
        if not self._wait_for_peers(executor):
            self.exit_status = 1
            return
        dt_ns = round(1e9 / sc.control_rate)
        dt = dt_ns * 1e-9
        robot, obstacle = sc.robot_start, sc.obstacle_start
        names = ('t', 'robot_x', 'robot_y', 'robot_yaw', 'robot_v', 'obstacle_x', 'obstacle_y',
                 'rho', 'rho_dot', 'v_cmd', 'w_cmd', 'obstacle_heading', 'obstacle_speed')
        rows = []
        command = (0.0, 0.0)
        wall_start = time.perf_counter()
        for n in range(sc.steps):
            t_ns = n * dt_ns
            stamp = to_stamp(t_ns * 1e-9)
            truth = self._publish_lockstep(stamp, robot, obstacle)
            # the obstacle's next state needs no command: computed while the nodes work
            next_obstacle = sc.obstacle.step(obstacle, t_ns * 1e-9, dt, robot.position_xy())
            command = self._await_command(executor, n, t_ns, command)
            rows.append((t_ns * 1e-9, robot.x, robot.y, robot.yaw, robot.v, obstacle.x,
                         obstacle.y, truth.rho, truth.rho_dot, *command, obstacle.heading,
                         obstacle.speed))
            if self._marker_rate > 0:
                self._publish_view(n, stamp, robot, obstacle, truth.rho)
            # on floats where it can (core/fast_unicycle.py: the same bits), else on arrays
            robot = (scalar_robot_step(robot, command[0], command[1], dt, sc.limits)
                     or robot_step(robot, command[0], command[1], dt, sc.limits))
            obstacle = next_obstacle
        wall = time.perf_counter() - wall_start
        # the debug topics of the last steps may still be in flight
        deadline = time.monotonic() + self._deadline
        while len(self._debug['engaged']) < sc.steps and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            check_stop()
        self._finish(names, rows, wall, dt)

    # real time ---------------------------------------------------------------------------

    def _publish_view(self, n: int, stamp: Any, robot: Any, obstacle: Any, rho: float) -> None:
        """Markers (and a point of each track) every control_rate / marker_rate steps."""
        sc = self.scenario
        every = max(1, round(sc.control_rate / self._marker_rate))
        if n % every == 0 or n == sc.steps - 1:
            self._view.add((robot.x, robot.y), (obstacle.x, obstacle.y))
            t = n * sc.dt
            target = (sc.trajectory.position(t) if hasattr(sc.trajectory, 'position')
                      else None)
            self._pub_markers.publish(view_markers(stamp, self._view, t=t, robot=robot,
                                                   obstacle=obstacle, target_xy=target,
                                                   rho=rho))

    def _wait_realtime(self, executor: Executor) -> None:
        """Wait (bounded) for a command publisher and the state subscribers; never fatal."""
        deadline = time.monotonic() + self._startup_timeout
        pubs = (self._pub_robot, self._pub_obstacle)
        while time.monotonic() < deadline:
            found = [inp.discover() for inp in self._inputs]
            if any(found) and all(pub.get_subscription_count() >= self._expected
                                  for pub in pubs):
                return
            executor.spin_once(timeout_sec=0.05)
            check_stop()
        self.get_logger().warn(
            f'after {self._startup_timeout:g} s: no command publisher on '
            f'{", ".join(i.topic for i in self._inputs)} or fewer than {self._expected} '
            'subscriber(s) on robot/pose, obstacle/pose; starting anyway (the robot stands '
            'until a command arrives)')

    def _await_command(self, executor: Executor, n: int, t_ns: int,
                       command: tuple[float, float]) -> tuple[float, float]:
        """The command of lockstep step ``n`` (stamp ``t_ns``), or ``command`` held.

        Spins ``executor`` until the command stamped ``t_ns`` arrived or the deadline passed
        (the start-up timeout for the first step); a miss is counted and logged.
        """
        deadline = time.monotonic() + (self._deadline if n else self._startup_timeout)
        while t_ns not in self._commands:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self.missed_deadlines += 1
                self.get_logger().error(
                    f'step {n} (t = {t_ns * 1e-9:.3f} s): no command within the deadline; '
                    f'holding ({command[0]:.3f} m/s, {command[1]:.3f} rad/s) '
                    f'[{self.missed_deadlines} missed]')
                break
            executor.spin_once(timeout_sec=min(remaining, 0.1))
            check_stop()
        return self._commands.pop(t_ns, command)

    def _held_command(self, t: float) -> tuple[tuple[float, float], int]:
        """The command at sim time ``t`` and its source (index of the input; -1: none)."""
        for k, inp in enumerate(self._inputs):
            command = inp.command(t)
            if command is not None:
                return command, k
        return (0.0, 0.0), -1

    def _realtime_steps(self, executor: Executor, dt: float, lag: RealtimeLag
                        ) -> Iterator[int]:
        """The step indices ``0 .. steps - 1``, each when its wall-clock time is due.

        Spins ``executor`` until then (callbacks run even when behind), counts the lag in
        ``lag``, restarts the schedule from now once a step is more than ``max_lag`` late
        (warning at most every 5 s) and re-discovers the command inputs every 25 steps.

        Args:
            executor: The executor to spin while waiting.
            dt: Sim time of one step [s] (``rate_factor`` times its wall-clock time).
            lag: Where the lag statistics go (updated before each index is yielded).

        Yields:
            The index of the step that is due.
        """
        period = dt / self._rate_factor  # wall-clock time of one step [s]
        logged = -math.inf
        start = time.monotonic()
        for n in range(self.scenario.steps):
            due = start + n * period
            executor.spin_once(timeout_sec=0.0)  # callbacks run even when behind
            while (remaining := due - time.monotonic()) > 0:
                executor.spin_once(timeout_sec=remaining)
                check_stop()
            behind = -remaining
            lag.max_lag = max(lag.max_lag, behind)
            lag.late += behind > period
            if behind > self._max_lag:
                start += behind  # drop the debt: restart the schedule from now
                lag.resets += 1
                if time.monotonic() - logged > 5.0:
                    logged = time.monotonic()
                    self.get_logger().warn(
                        f'step {n}: {behind:.3f} s behind real time x{self._rate_factor:g} '
                        f'({lag.resets} schedule reset(s)); this machine cannot keep up')
            if n % 25 == 0:
                for inp in self._inputs:
                    inp.discover()
            yield n

    def _run_realtime(self, executor: Executor) -> None:
        sc = self.scenario
        if self._wait_controller:
            self._wait_realtime(executor)
        dt_ns = round(1e9 / sc.control_rate)
        dt = dt_ns * 1e-9
        robot, obstacle = sc.robot_start, sc.obstacle_start
        names = ('t', 'robot_x', 'robot_y', 'robot_yaw', 'robot_v', 'obstacle_x', 'obstacle_y',
                 'rho', 'rho_dot', 'v_cmd', 'w_cmd', 'command_source', 'held_u_ca',
                 'held_engaged', 'obstacle_heading', 'obstacle_speed')
        rows = []
        idle = 0
        sources = [0] * len(self._inputs)
        lag = RealtimeLag()
        wall_start = time.perf_counter()
        for n in self._realtime_steps(executor, dt, lag):
            t_ns = n * dt_ns
            self._t = t_ns * 1e-9
            stamp = to_stamp(self._t)
            truth = los_geometry(robot.position_xy(), robot.velocity_xy(),
                                 obstacle.position_xy(), obstacle.velocity_xy())
            self._publish_state(stamp, robot, obstacle, truth.rho)
            if self._marker_rate > 0:
                self._publish_view(n, stamp, robot, obstacle, truth.rho)
            command, source = self._held_command(self._t)
            if source < 0:
                idle += 1
            else:
                sources[source] += 1
            debug = [float(self._debug[k][-1]) if self._debug[k] else 0.0
                     for k in ('u_ca', 'engaged')]
            rows.append((self._t, robot.x, robot.y, robot.yaw, robot.v, obstacle.x, obstacle.y,
                         truth.rho, truth.rho_dot, *command, source, *debug, obstacle.heading,
                         obstacle.speed))
            next_obstacle = sc.obstacle.step(obstacle, self._t, dt, robot.position_xy())
            robot = robot_step(robot, command[0], command[1], dt, sc.limits)
            obstacle = next_obstacle
        wall = time.perf_counter() - wall_start
        cols = {k: np.array([float(r[i]) for r in rows]) for i, k in enumerate(names)}
        hits = np.flatnonzero(cols['rho'] <= sc.params.r)
        extra = {
            'mode': 'realtime', 'rate_factor': self._rate_factor,
            'late_steps': lag.late, 'max_lag': lag.max_lag, 'schedule_resets': lag.resets,
            'first_collision_time': float(cols['t'][hits[0]]) if hits.size else None,
            'steps_without_command': idle,
            'commands': {inp.topic: {'type': inp.kind if inp.subscription else None,
                                     'received': inp.received,
                                     'dropped_late': inp.dropped_late, 'steps_applied': k}
                         for inp, k in zip(self._inputs, sources)},
        }
        got = all(self._debug[k] for k in ('u_ca', 'engaged'))
        self._finish(names, rows, wall, dt, extra=extra, debug={
            'u_ca': cols['held_u_ca'], 'u_tr': np.zeros(len(rows)),
            'engaged': cols['held_engaged']} if got else None)

    # the summary -------------------------------------------------------------------------

    def _finish(self, names, rows, wall: float, dt: float, *,
                extra: dict[str, Any] | None = None,
                debug: dict[str, np.ndarray] | None = None,
                more: dict[str, Any] | None = None) -> None:
        """Write the summary (and trace); ``debug`` per step, default: the lockstep record."""
        sc = self.scenario
        cols = {k: np.array([float(r[i]) for r in rows]) for i, k in enumerate(names)}
        n = len(rows)
        if debug is None and extra is None:
            debug = {k: np.array(v[:n]) for k, v in self._debug.items()}
            complete = all(len(v) >= n for v in self._debug.values())
        else:
            complete = debug is not None
            debug = debug if complete else {k: np.zeros(n) for k in self._debug}
        target = None
        error = np.zeros(n)
        if hasattr(sc.trajectory, 'position'):
            target = sc.trajectory.position(cols['t'])
            error = np.hypot(target[:, 0] - cols['robot_x'], target[:, 1] - cols['robot_y'])
        engaged = debug['engaged'].astype(bool) if complete else np.zeros(n, dtype=bool)
        saturated = saturated_commands(cols['w_cmd'], engaged, sc.controller.turn_rate_limit)
        summary = summarize(sc.params, t=cols['t'], rho=cols['rho'], rho_dot=cols['rho_dot'],
                            u_ca=debug['u_ca'] if complete else np.zeros(n), engaged=engaged,
                            saturated=saturated, tracking_error=error, dt=dt)
        summary.update(theorem_assumptions(sc.params, cols, dt))
        summary.update(wall_time=wall, real_time_factor=(n * dt / wall if wall > 0 else None),
                       missed_deadlines=self.missed_deadlines, steps=n,
                       debug_complete=complete, perception_source=self.perception_source)
        summary.update(extra or {})
        summary.update(more or {})  # several obstacles: per_obstacle and the overall metrics
        self.summary = summary
        late = (f', {summary["late_steps"]} late step(s), max lag {summary["max_lag"]:.3f} s'
                if extra else f', missed deadlines {self.missed_deadlines}')
        self.get_logger().info(
            f'{sc.name}: {n} steps in {wall:.2f} s wall ({n * dt / max(wall, 1e-9):.1f}x real '
            f'time), rho_min {summary["rho_min"]:.3f} m{late}')
        if self._summary_path:
            Path(self._summary_path).write_text(json.dumps(json_safe(summary), indent=2) + '\n')
        if self._trace_path:
            np.savez(self._trace_path, **cols, **{f'debug_{k}': v for k, v in debug.items()})
        if self.missed_deadlines:
            self.exit_status = 3


def main(args=None) -> int:
    """Entry point of ``ros2 run loom_avoid_ros sim``."""
    return run_node(SimNode, args, spin=lambda node: node.run())


if __name__ == '__main__':
    raise SystemExit(main())
