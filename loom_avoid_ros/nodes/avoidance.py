"""avoidance: u = u_tr + u_ca from LOS angle, LOS rate and loom -- never the obstacle's range.

Subscriptions:
    perception (geometry_msgs/Vector3Stamped): x = LOS angle [rad], y = LOS rate [rad/s],
        z = loom [1/s]; header.frame_id must be the odometry's frame (world-frame LOS angle) or
        its child frame (body-frame bearing).
    perception/multi (sensor_msgs/JointState): instead of perception with
        ``perception_input: multi`` (several obstacles, one message per frame: name = obstacle
        id, position = LOS angle [rad], velocity = LOS rate [rad/s], effort = loom [1/s]; see
        :mod:`.avoidance_inputs`); ``selection.*`` is the rule choosing the one acted on.
    odom (nav_msgs/Odometry): the robot's own heading, speed (twist.linear.x) and position;
        the acceleration comes from successive speeds. On a Jackal remap to
        platform/odom/filtered.
    estop (std_msgs/Bool, best effort: reliable and best-effort publishers both connect):
        true forces zero velocity. On a Jackal remap to platform/emergency_stop.
    mission/path (nav_msgs/Path, reliable, volatile): the mission when ``trajectory.type`` is
        ``path`` (the newest path replaces the mission); header.frame_id must be the
        odometry's frame (no tf2: any other path is rejected and logged).
    perception/frame (sensor_msgs/TimeReference): only with ``lockstep`` (simulation).

Publications:
    cmd_vel (geometry_msgs/TwistStamped, or Twist with ``cmd_vel_type: twist``):
        linear.x = V_r [m/s], angular.z = u [rad/s], every control period, stamped with the
        node clock (the Jazzy diff_drive_controller drops commands older than 0.5 s); quiet
        while disarmed or mission complete, see :mod:`.avoidance_outputs`.
    ~/u_ca, ~/u_tr (std_msgs/Float64) [rad/s]; ~/engaged (std_msgs/Bool); ~/target
        (geometry_msgs/PointStamped): the mission's virtual target (with ``debug_topics:
        batched``, the lockstep simulation's: one ~/debug std_msgs/Float64MultiArray [u_ca,
        u_tr, engaged, target_x, target_y] per command instead); ~/state (std_msgs/String,
        latched): mode and why; diagnostics (relative: in the robot's namespace), ~/markers:
        see :mod:`.avoidance_diagnostics`. (``~`` is the node's name: avoidance/...)

Services (std_srvs/SetBool): ~/arm: motion allowed (``start_armed``); ~/enable: false ->
tracking only.

The parameters are the table :data:`~loom_avoid_ros.core.node_params.AVOIDANCE` (declared with
descriptors: ``ros2 param describe``). engage_ttc must stay below release_ttc: change both with
one ``set_parameters_atomically`` call when moving the band.

This module only converts messages and runs timers: what happens between an input and a
command is :class:`~loom_avoid_ros.core.session.AvoidanceSession` (shared with ``simulate`` and
``bag evaluate``), the lockstep bookkeeping :class:`~loom_avoid_ros.core.lockstep.LockstepBuffer`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Bool, Header
from std_srvs.srv import SetBool
from visualization_msgs.msg import MarkerArray

from ..core.controller import Mode
from ..core.errors import LoomAvoidError, ParameterError
from ..core.lockstep import LockstepBuffer
from ..core.monitor import EventWindow
from ..core.node_params import (AVOIDANCE, LAW_PARAMETERS, MULTI_PERCEPTION_TOPIC,
                                 session_from_parameters)
from ..core.pairing import Rejection
from ..core.perception import Measurement
from ..core.session import WAITING, Command, ControlLoop, OdometrySample, PathMission
from .avoidance_diagnostics import diagnostics, hardware_id, markers, state_text
from .avoidance_inputs import (after_set_parameters, on_arm, on_enable, on_estop,
                               on_multi_perception, on_path, on_set_parameters, resolve_all)
from .avoidance_lockstep import odometry_bytes_callback
from .avoidance_outputs import CommandOutputs
from .common import (EXIT_FLUSH, LOCKSTEP_DEPTH, ThrottledCounter, declare_table, latched_qos,
                     reliable_qos, run_node, sensor_qos, to_nanoseconds, to_seconds,
                     tracker_from_msg)
from .wire import read_message

__all__ = ['AvoidanceNode', 'main', 'LAW_PARAMETERS']


class AvoidanceNode(Node):
    """The distance-free avoidance controller on top of a path follower."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('avoidance', **kwargs)
        p = declare_table(self, AVOIDANCE)
        self._allow_unproven = p['allow_unproven_gains']
        self._lockstep = lock = p['lockstep']
        self._estop_required, self.hardware_id = p['estop_required'], hardware_id(self, p)
        self._los_length = p['marker_los_length']
        try:
            self.session = session = session_from_parameters(p)
        except ParameterError as exc:
            raise LoomAvoidError(f'parameter {exc}') from None
        self.dt = session.loop.dt
        violations = session.loop.params.violations()
        if violations and not self._allow_unproven:
            raise LoomAvoidError(
                "refusing gains that violate the theorem's sufficient conditions "
                '(set allow_unproven_gains to run anyway):\n  ' + '\n  '.join(violations))
        if violations:
            self.get_logger().warn('running with unproven gains (allow_unproven_gains):\n  '
                                   + '\n  '.join(violations))
        self.add_on_set_parameters_callback(lambda c: on_set_parameters(self, c))
        self.add_post_set_parameters_callback(lambda c: after_set_parameters(self, c))
        self._rejects = ThrottledCounter(self)
        self._pending: Measurement | None = None
        self._lock = LockstepBuffer()
        self._estop, self._enabled = False, True
        self._perception_events = EventWindow(2.0)
        self._control_events = EventWindow(2.0)
        self._rejected_reported = 0
        marker_rate = p['marker_rate']
        self._marker_every = (max(1, round(p['control_rate'] / marker_rate)) if marker_rate > 0
                              else 0)
        self._unproven = violations
        self.received = {'odom': 0, 'perception': 0, 'frame': 0, 'estop': 0, 'path': 0,
                         'arm': 0}
        self.commands = 0
        self.last, self.last_time = WAITING, math.nan  # the last published command, its time [s]

        qos_in = (latched_qos(100) if lock else reliable_qos(100)
                  if p['input_qos'] == 'reliable' else sensor_qos())
        self._multi_input = p['perception_input'] == 'multi'  # several obstacles
        if self._multi_input:
            self.create_subscription(JointState, MULTI_PERCEPTION_TOPIC,
                                     lambda m: on_multi_perception(self, m), qos_in)
        else:
            self.create_subscription(Vector3Stamped, 'perception', (lambda d: self._on_perception(
                read_message(d, Vector3Stamped))) if lock else self._on_perception, qos_in,
                raw=lock)
        # lockstep: the sim's Odometry taken as bytes, read by nodes/wire.py (its hot path)
        self.create_subscription(Odometry, 'odom', odometry_bytes_callback(self) if lock else
                                 self._on_odom, qos_in, raw=lock)
        # best effort matches Clearpath's best-effort platform/emergency_stop and reliable ones
        self.estop_subscription = self.create_subscription(
            Bool, 'estop', lambda m: on_estop(self, m), sensor_qos(10))
        if lock:
            self.create_subscription(TimeReference, 'perception/frame', lambda d: self._on_frame(
                read_message(d, TimeReference)), qos_in, raw=True)
        if isinstance(session.mission, PathMission):  # the mission arrives on a topic
            # volatile: matches latched and volatile (e.g. Nav2 /plan) publishers alike
            self.create_subscription(Path, 'mission/path', lambda m: on_path(self, m),
                                     reliable_qos(1))
        out = latched_qos(LOCKSTEP_DEPTH) if lock else reliable_qos(10)
        self.exit_flush = EXIT_FLUSH if lock else 0.0  # run_node: readers ack the tail
        self._batched = p['debug_topics'] == 'batched'
        self._out = CommandOutputs(self, out, stamped=p['cmd_vel_type'] == 'twist_stamped',
                                   frame_id=p['cmd_frame_id'],
                                   idle_zero_commands=p['idle_zero_commands'], always=lock,
                                   batched=self._batched)
        # relative: <namespace>/diagnostics, where Clearpath's aggregator listens
        self._pub_diag = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        self._pub_markers = self.create_publisher(MarkerArray, '~/markers', 10)
        self.create_service(SetBool, '~/enable', lambda q, r: on_enable(self, q, r))
        self.create_service(SetBool, '~/arm', lambda q, r: on_arm(self, q, r))
        if lock:
            self.get_logger().info(
                'lockstep: one command per odometry + perception frame; inputs are '
                "transient-local (only transient-local publishers match, as the sim's)")
        else:
            self.create_timer(self.dt, lambda: self.control_step(self._now()))
        if p['diagnostics_period'] > 0:
            self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        self._out.state('waiting for odometry')
        if not session.armed:
            self.get_logger().warn(f'disarmed: no motion until {self.get_fully_qualified_name()}'
                                   '/arm (std_srvs/SetBool) is called with data: true')

    @property
    def estop_publishers(self) -> int:
        """Publishers connected to the e-stop subscription."""
        return self.estop_subscription.get_publisher_count()

    @property
    def _loop(self) -> ControlLoop:
        """The session's control loop (law, controller, tracker and controller memory)."""
        return self.session.loop

    @property
    def last_command(self) -> dict[str, Any]:
        """The last published command as a mapping (``t`` [s] added), for tests and tools."""
        return {**dataclasses.asdict(self.last), 't': self.last_time}

    # inputs ------------------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        self.received['odom'] += 1
        try:
            pose = tracker_from_msg(msg)
        except LoomAvoidError as exc:
            self._rejects.reject('odometry_invalid', str(exc))
            return
        sample = OdometrySample(pose.stamp, pose.x, pose.y, pose.yaw, pose.speed)
        rejection = self.session.check_odometry(sample, self._check_clock())
        if rejection is not None:
            return self._reject(rejection)
        accel = self.session.add_odometry(sample, (msg.header.frame_id, msg.child_frame_id))
        if self._lockstep:
            self._lock.add_odometry(to_nanoseconds(msg.header.stamp), sample, accel)
            self._run_lockstep()

    def _on_perception(self, msg: Vector3Stamped) -> None:
        self.received['perception'] += 1
        stamp_ns = to_nanoseconds(msg.header.stamp)
        v = msg.vector
        m = Measurement.detected(to_seconds(msg.header.stamp), v.x, v.y, v.z,
                                 msg.header.frame_id)
        rejection = self.session.check_measurement(m, self._check_clock())
        if rejection is not None:
            self._reject(rejection)
        else:
            self._perception_events.add(self._now() if not self._lockstep else m.stamp)
            if self._lockstep:
                self._lock.add_measurement(stamp_ns, m)
            else:
                self._pending = m
        if self._lockstep:  # a frame waits for the measurement it released, accepted or not
            self._lock.received(stamp_ns)
            self._run_lockstep()

    def _reject(self, rejection: Rejection) -> None:
        self._rejects.reject(rejection.reason, rejection.detail)

    def _check_clock(self) -> float | None:
        """The clock for the future-stamp checks; None in lockstep (time is the stamps)."""
        return None if self._lockstep else self._now()

    def _on_frame(self, msg: TimeReference) -> None:
        self.received['frame'] += 1
        self._lock.add_frame(to_nanoseconds(msg.header.stamp), to_nanoseconds(msg.time_ref))
        self._run_lockstep()

    # control -----------------------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def control_step(self, now: float) -> None:
        """One timer-driven control period at ``now`` [s] with the newest inputs."""
        measurement, self._pending = self._pending, None
        self._control(now, None, None, measurement)

    def _run_lockstep(self) -> None:
        """Run every complete instant, oldest first: odometry, frame and its measurement."""
        for instant in self._lock.ready():
            if instant.odometry is None:
                self._rejects.reject('lockstep_frame_without_odometry',
                                     f'{instant.frame_ns} ns')
                continue
            self._control(instant.odometry.stamp, instant.odometry, instant.accel,
                          instant.measurement)

    def _control(self, now: float, odom: OdometrySample | None, accel: float | None,
                 received: Any) -> None:
        measurement = measurements = None  # several obstacles: a tuple was received
        if self._multi_input:
            measurements = resolve_all(self, received)
        elif received is not None:
            measurement = self.session.resolve(received)
        if isinstance(measurement, Rejection):
            measurement = self._reject(measurement)
        while self.session.notices:
            self.get_logger().warn(self.session.notices.pop(0))
        cmd = self.session.step(now, measurement, odometry=odom, accel=accel, estop=self._estop,
                                enabled=self._enabled, measurements=measurements)
        why = state_text(cmd, self.session)
        if cmd.mode is Mode.WAITING:
            self._publish(now, cmd, why)
            return
        marker = bool(self._marker_every and self.commands % self._marker_every == 0)
        self._publish(now, cmd, why)  # cmd_vel first: the debug topics are not in its path
        self._out.target(now, self.session.frames[0], cmd.target)
        self._control_events.add(now, cmd.saturated)
        if marker:
            self._pub_markers.publish(markers(self, now, odom or self.session.odometry, cmd))

    def _publish(self, now: float, cmd: Command, why: str) -> None:
        self._out.publish(now, cmd)
        self.commands += 1
        self.last, self.last_time = cmd, now
        self._out.state(why)

    # observability -----------------------------------------------------------------------

    def diagnostics(self, now: float | None = None) -> list[DiagnosticStatus]:
        """The node's health as diagnostic statuses (also published on diagnostics)."""
        return diagnostics(self, self._now() if now is None else now)

    def _publish_diagnostics(self) -> None:
        self._pub_diag.publish(DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()),
                                               status=self.diagnostics()))

    def on_shutdown(self, ack_timeout: float = 0.5) -> None:
        """Publish a final zero command and wait (bounded) until subscribers acknowledge it.

        Without the wait the process could exit before DDS delivered the message.
        """
        self._publish(self._now(), WAITING, 'shut down: zero command sent')
        if not self._out.cmd.wait_for_all_acked(Duration(seconds=ack_timeout)):
            self.get_logger().warn(f'final zero command not acknowledged within '
                                   f'{ack_timeout:g} s')

    @property
    def rejected(self) -> dict[str, int]:
        """Rejected inputs by reason."""
        return dict(self._rejects.counts)


def main(args=None) -> int:
    """Entry point of ``ros2 run loom_avoid_ros avoidance``."""
    return run_node(AvoidanceNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
