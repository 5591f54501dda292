"""perception_emulator: tracker poses of robot and obstacle -> LOS angle, LOS rate and loom.

Stands in for a monocular camera (as the paper's experiments did with Vive trackers): it is the
only node that sees the obstacle's position, and it publishes only what a camera could measure.

Subscriptions (type chosen by parameter, QoS by ``tracker_qos``):
    robot/pose, obstacle/pose: nav_msgs/Odometry | geometry_msgs/PoseStamped |
        geometry_msgs/PoseWithCovarianceStamped. Velocities come from the Odometry twist, or,
        for pose types, from successive poses (finite difference through a first-order
        low-pass, ``velocity_time_constant``).
    Several obstacles: one tracker topic per id instead of obstacle/pose (``obstacle_ids``,
        ``obstacle_topics``; the default is the one obstacle ``obstacle`` on obstacle/pose).

Publications:
    perception (geometry_msgs/Vector3Stamped): the avoidance node's input, one message per
        measurement: x = LOS angle lambda [rad], y = LOS rate lambda-dot [rad/s] (inertial),
        z = loom l = min(rho_dot/rho, 0) [1/s]; header.stamp = time of the poses it came from,
        header.frame_id = the frame lambda is expressed in (``los_frame``).
    perception/los, perception/los_rate, perception/loom (std_msgs/Float64): the same values,
        one topic each, for plotting (``value_topics``, on by default; the lockstep simulation
        turns them off).
    perception/frame (sensor_msgs/TimeReference): one per processed pose pair, measurement or
        not: header.stamp = the pair's time, time_ref = stamp of the newest measurement
        released by this frame (time_ref.sec = -1 if none), source = the frame's outcome
        (``detected``, ``invalid_input``, ``out_of_range``, ``out_of_fov``, ``dropout``, or
        ``delayed``).
        Lockstep simulation uses it to know a frame is complete; it carries no geometry.
    perception/multi (sensor_msgs/JointState): instead of perception with several obstacles
        (``perception_output``: auto, multi): one message per frame, name = obstacle id,
        position = LOS angle [rad], velocity = LOS rate [rad/s], effort = loom [1/s]; only
        obstacles detected in the frame (:mod:`.multi_perception`). No perception/los etc.
    diagnostics (diagnostic_msgs/DiagnosticArray, relative: the robot namespace's, every
        ``diagnostics_period``): tracker input rates, pairing rejections, output rate, tracker
        frame and tilt warnings; ``hardware_id`` from the parameter (default the namespace).

Frame checks (:mod:`~loom_avoid_ros.core.frames`): a tracker pose tilted more than
``tilt_limit`` is warned about and kept; with ``los_frame: world`` a tracker frame named like a
robot frame (odom, base_link, map, ...) is warned about once (vive_ros2's default ``odom``).
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import TimeReference
from std_msgs.msg import Float64, Header

from ..core.angles import wrap_angle
from ..core.errors import LoomAvoidError, ParameterError
from ..core.frames import reserved_frame_warning, tilt_warning
from ..core.monitor import EventWindow, Level
from ..core.node_params import (CAMERA_PARAMETERS, PERCEPTION_EMULATOR, max_range_from_parameter,
                                 obstacle_trackers, perception_output)
from ..core.pairing import PosePairer, PoseSample, Rejection
from ..core.perception import PerceptionConfig, PerceptionModel, Reason
from .avoidance_diagnostics import hardware_id, status
from .common import (EXIT_FLUSH, LOCKSTEP_DEPTH, TRACKER_TYPES, ThrottledCounter, declare_table,
                     latched_qos, reliable_qos, run_node, sensor_qos, time_reference, to_stamp,
                     tracker_from_msg)
from .wire import (odometry_fields, time_reference_bytes, tracker_from_fields,
                   vector3_stamped_bytes)

__all__ = ['PerceptionEmulator', 'main']


class PerceptionEmulator(Node):
    """Pairs robot and obstacle tracker samples and publishes camera-like measurements."""

    def __init__(self, **kwargs) -> None:
        super().__init__('perception_emulator', **kwargs)
        p = declare_table(self, PERCEPTION_EMULATOR)
        self._robot_type, self._obstacle_type = p['robot_input_type'], p['obstacle_input_type']
        qos_name = p['tracker_qos']
        self._pairing, self._max_pair_age = p['pairing'], p['max_pair_age']
        tau = p['velocity_time_constant']
        self._los_frame, self._body_frame = p['los_frame'], p['body_frame_id']
        lockstep, seed = p['lockstep'], p['seed']
        self._lockstep = lockstep
        camera = {name: p[name] for name in CAMERA_PARAMETERS}
        camera['max_range'] = max_range_from_parameter(camera['max_range'])
        self._model = PerceptionModel(PerceptionConfig(**camera), seed=seed)
        self._rejects = ThrottledCounter(self)
        self._pairer = PosePairer(self._pairing, self._max_pair_age, tau)
        self.frames = 0
        self.published = 0
        self.outcomes: dict[str, int] = {}
        self.hardware_id = hardware_id(self, p)
        self._tilt_limit = math.radians(p['tilt_limit'])
        self._events = {name: EventWindow(2.0) for name in ('robot', 'obstacle', 'perception')}
        self._frames_seen: set[str] = set()
        self.tilted = {'robot': 0, 'obstacle': 0}
        self._frame_warnings: list[str] = []
        self._rejected_reported = 0

        try:
            trackers = obstacle_trackers(p['obstacle_ids'], p['obstacle_topics'])
            output = perception_output(p['perception_output'], len(trackers))
        except ParameterError as exc:
            raise LoomAvoidError(f'parameter {exc}') from None
        qos = sensor_qos() if qos_name == 'sensor_data' else reliable_qos(100)
        out = latched_qos(LOCKSTEP_DEPTH) if lockstep else reliable_qos(100)
        self.exit_flush = EXIT_FLUSH if lockstep else 0.0  # run_node: readers ack the tail
        self._multi = None  # several obstacles (perception_output multi): .multi_perception
        if output == 'multi':  # it subscribes every tracker and publishes perception/multi
            from .multi_perception import MultiEmulator
            self._multi = MultiEmulator(self, trackers, TRACKER_TYPES[self._robot_type],
                                        TRACKER_TYPES[self._obstacle_type], qos, out,
                                        self._model.config, seed, tau)
        else:
            # lockstep: Odometry taken as bytes and read by nodes/wire.py (the sim's hot path)
            raw = {which: lockstep and kind == 'odometry' for which, kind in (
                ('robot', self._robot_type), ('obstacle', self._obstacle_type))}
            self.create_subscription(TRACKER_TYPES[self._robot_type], 'robot/pose',
                                     (lambda d: self._on_pose_bytes('robot', d)) if raw['robot']
                                     else lambda m: self._on_pose('robot', m), qos,
                                     raw=raw['robot'])
            self.create_subscription(TRACKER_TYPES[self._obstacle_type], trackers[0][1],
                                     (lambda d: self._on_pose_bytes('obstacle', d))
                                     if raw['obstacle']
                                     else lambda m: self._on_pose('obstacle', m),
                                     qos, raw=raw['obstacle'])
            self._pub = self.create_publisher(Vector3Stamped, 'perception', out)
        self._value_topics = p['value_topics']
        if self._value_topics:
            self._pub_los = self.create_publisher(Float64, 'perception/los', out)
            self._pub_rate = self.create_publisher(Float64, 'perception/los_rate', out)
            self._pub_loom = self.create_publisher(Float64, 'perception/loom', out)
        self._pub_frame = self.create_publisher(TimeReference, 'perception/frame', out)
        # relative: <namespace>/diagnostics, where Clearpath's aggregator listens
        self._pub_diag = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        if p['diagnostics_period'] > 0:
            self.create_timer(p['diagnostics_period'], self._publish_diagnostics)

    # input -------------------------------------------------------------------------------

    def _on_pose(self, which: str, msg) -> None:
        try:
            tracked = tracker_from_msg(msg)
        except LoomAvoidError as exc:
            self._rejects.reject(f'{which}_invalid', str(exc))
            return
        self._events[which].add(self._now())
        self._check_frames(which, msg, tracked.frame_id)
        result = self._pairer.add(which, tracked)
        if isinstance(result, Rejection):
            self._rejects.reject(result.reason, result.detail)
        elif result is not None:
            self._frame(*result)

    def _on_pose_bytes(self, which: str, data: bytes) -> None:
        """:meth:`_on_pose` of a serialised Odometry (lockstep), read by :mod:`.wire`."""
        fields = odometry_fields(data)
        if fields is None:  # not the layout wire.py reads: the ordinary conversion
            return self._on_pose(which, deserialize_message(data, Odometry))
        try:
            tracked = tracker_from_fields(fields)
        except LoomAvoidError as exc:
            self._rejects.reject(f'{which}_invalid', str(exc))
            return
        self._events[which].add(tracked.stamp)  # lockstep: time is the stamps (no clock read)
        self._check_frames(which, None, tracked.frame_id, fields.pose[3:])
        result = self._pairer.add(which, tracked)
        if isinstance(result, Rejection):
            self._rejects.reject(result.reason, result.detail)
        elif result is not None:
            self._frame(*result)

    def _check_frames(self, which: str, msg, frame_id: str,
                      quaternion: tuple[float, ...] | None = None) -> None:
        """Warn (once per frame) about a robot frame name, and (throttled) about tilt.

        ``quaternion`` (x, y, z, w): the pose's orientation, when ``msg`` is None.
        """
        if frame_id not in self._frames_seen:
            self._frames_seen.add(frame_id)
            warning = reserved_frame_warning(frame_id, self._los_frame)
            if warning is not None:
                self._frame_warnings.append(warning)
                self.get_logger().warn(warning)
        if quaternion is None:
            pose = msg.pose.pose if hasattr(msg.pose, 'pose') else msg.pose  # *WithCovariance
            q = pose.orientation
            quaternion = (q.x, q.y, q.z, q.w)
        try:
            warning = tilt_warning(tuple(quaternion), self._tilt_limit)
        except LoomAvoidError:
            return  # a zero quaternion was already rejected by tracker_from_msg
        if warning is not None:
            self.tilted[which] += 1
            self.get_logger().warn(f'{which} tracker: {warning} (pose kept)',
                                   throttle_duration_sec=5.0)

    # output ------------------------------------------------------------------------------

    def _frame(self, robot: PoseSample, obstacle: PoseSample) -> None:
        self.frames += 1
        released = self._model.observe(robot.stamp, (robot.x, robot.y), (robot.vx, robot.vy),
                                       robot.yaw, (obstacle.x, obstacle.y),
                                       (obstacle.vx, obstacle.vy))
        newest = None
        for m in released:
            if not bool(m.valid):
                continue
            los = float(m.los)
            frame_id = robot.frame_id
            if self._los_frame == 'body':
                los = float(wrap_angle(los - robot.yaw))
                frame_id = self._body_frame
            if self._lockstep:  # the same message as bytes (nodes/wire.py): cheaper
                self._pub.publish(vector3_stamped_bytes(round(m.stamp * 1e9), frame_id, los,
                                                        float(m.los_rate), float(m.loom)))
            else:
                msg = Vector3Stamped()
                msg.header.stamp = to_stamp(m.stamp)
                msg.header.frame_id = frame_id
                msg.vector.x, msg.vector.y, msg.vector.z = los, float(m.los_rate), float(m.loom)
                self._pub.publish(msg)
            if self._value_topics:
                self._pub_los.publish(Float64(data=los))
                self._pub_rate.publish(Float64(data=float(m.los_rate)))
                self._pub_loom.publish(Float64(data=float(m.loom)))
            self.published += 1
            self._events['perception'].add(m.stamp if self._lockstep else self._now())
            newest = m.stamp
        this = Reason(int(self._model.last_reason))
        delayed = this is Reason.DETECTED and self._model.config.delay > 0.0
        outcome = 'delayed' if delayed else this.name.lower()
        if this is Reason.INVALID_INPUT:
            self._rejects.reject('invalid_geometry', 'robot and obstacle at the same point '
                                                     'or non-finite geometry')
        self.outcomes[outcome] = self.outcomes.get(outcome, 0) + 1
        if self._lockstep:  # as bytes (nodes/wire.py); sec = -1: nothing released
            ref = divmod(round(newest * 1e9), 1_000_000_000) if newest is not None else (-1, 0)
            self._pub_frame.publish(time_reference_bytes(round(robot.stamp * 1e9),
                                                         robot.frame_id, *ref, outcome))
            return
        # sec = -1: nothing released (0 is a valid sim time)
        self._pub_frame.publish(time_reference(robot.stamp, robot.frame_id, newest, outcome))

    @property
    def rejected(self) -> dict[str, int]:
        """Rejected inputs by reason."""
        return dict(self._rejects.counts)

    # observability -----------------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def diagnostics(self, now: float | None = None) -> list[DiagnosticStatus]:
        """The emulator's health: input rates, pairing rejections, output rate, frame checks."""
        now = self._now() if now is None else now
        rates = {name: window.rate(now) for name, window in self._events.items()}
        missing = [name for name in ('robot', 'obstacle') if rates[name] == 0.0]
        inputs = ((Level.ERROR, f'no {" and no ".join(missing)} tracker pose for 2 s')
                  if missing else (Level.OK, f'robot {rates["robot"]:.1f} Hz, obstacle '
                                             f'{rates["obstacle"]:.1f} Hz'))
        total = self._rejects.total
        new, self._rejected_reported = total - self._rejected_reported, total
        pairing = ((Level.WARN, f'{new} input(s) rejected since the last report')
                   if new else (Level.OK, 'no rejected inputs'))
        output = ((Level.WARN, 'no perception published for 2 s') if rates['perception'] == 0
                  else (Level.OK, f'{rates["perception"]:.1f} Hz'))
        tilted = sum(self.tilted.values())
        frames = ((Level.WARN, self._frame_warnings[-1]) if self._frame_warnings
                  else (Level.WARN, f'{tilted} tilted tracker pose(s)') if tilted
                  else (Level.OK, 'tracker frames look right'))
        return [
            status(self, 'inputs', *inputs, robot_rate=rates['robot'],
                   obstacle_rate=rates['obstacle']),
            status(self, 'pairing', *pairing, frames=self.frames, **self._rejects.counts),
            status(self, 'output', *output, rate=rates['perception'], published=self.published,
                   **self.outcomes),
            status(self, 'frames', *frames, tilted_robot=self.tilted['robot'],
                   tilted_obstacle=self.tilted['obstacle'],
                   tracker_frames=','.join(sorted(self._frames_seen))),
        ]

    def _publish_diagnostics(self) -> None:
        self._pub_diag.publish(DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()),
                                               status=self.diagnostics()))


def main(args=None) -> int:
    """Entry point of ``ros2 run loom_avoid_ros perception_emulator``."""
    return run_node(PerceptionEmulator, args)


if __name__ == '__main__':
    raise SystemExit(main())
