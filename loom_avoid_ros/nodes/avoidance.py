"""avoidance: u = u_tr + u_ca from LOS angle, LOS rate and loom -- never the obstacle's range.

Subscriptions:
    perception (geometry_msgs/Vector3Stamped): x = LOS angle [rad], y = LOS rate [rad/s],
        z = loom [1/s]; header.frame_id must be the odometry's frame (world-frame LOS angle) or
        its child frame (body-frame bearing).
    odom (nav_msgs/Odometry): the robot's own heading, speed (twist.linear.x) and position;
        the acceleration comes from successive speeds. On a Jackal remap to
        platform/odom/filtered.
    estop (std_msgs/Bool): true forces zero velocity.
    mission/path (nav_msgs/Path, reliable, volatile): the mission when ``trajectory.type`` is
        ``path`` (the newest path replaces the mission).
    perception/frame (sensor_msgs/TimeReference): only with ``lockstep`` (simulation).

Publications:
    cmd_vel (geometry_msgs/TwistStamped, or Twist with ``cmd_vel_type: twist``):
        linear.x = V_r [m/s], angular.z = u [rad/s], every control period, stamped with the
        node clock (the Jazzy diff_drive_controller drops commands older than 0.5 s).
    ~/u_ca, ~/u_tr (std_msgs/Float64) [rad/s]; ~/engaged (std_msgs/Bool); ~/target
        (geometry_msgs/PointStamped): the virtual target of the mission; ~/state
        (std_msgs/String, latched): mode and why. (``~`` is the node's name: avoidance/...)
    /diagnostics (diagnostic_msgs/DiagnosticArray, every ``diagnostics_period``):
        perception age and rate, control mode, saturation share and loop jitter, the
        theorem's conditions for the active gains, odometry age, rejected inputs.
    ~/markers (visualization_msgs/MarkerArray, ``marker_rate``): LOS ray (a bearing:
        its length is not a range), heading, safety radius r and the mode, for RViz/Foxglove.

Service:
    ~/enable (std_srvs/SetBool): false -> tracking only.

Parameters are declared with descriptors (``ros2 param describe``). engage_ttc must stay below
release_ttc: change both with one ``set_parameters_atomically`` call when moving the band.
"""

from __future__ import annotations

from collections import deque
import math
from typing import Any, NamedTuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PointStamped, Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import TimeReference
from std_msgs.msg import Bool, Float64, String
from std_srvs.srv import SetBool
from visualization_msgs.msg import Marker, MarkerArray

from ..core.angles import wrap_angle
from ..core.config import split_parameters
from ..core.controller import ControllerConfig, Mode
from ..core.errors import LoomAvoidError, ParameterError
from ..core.monitor import EventWindow, Level, LoopStats
from ..core.params import AvoidanceParams
from ..core.simulate import ControlLoop, OdometryDifferentiator
from ..core.tracking import PolynomialTrajectory, TrackingGains, Trajectory, WaypointTrajectory
from .common import (ThrottledCounter, TrackerSample, describe, latched_qos, reliable_qos,
                     require_choice, run_node, sensor_qos, to_nanoseconds, to_seconds, to_stamp,
                     tracker_from_msg)

__all__ = ['AvoidanceNode', 'main', 'LAW_PARAMETERS']

_CONTROLLER_TEXT = {
    'engagement': ('when u_ca is applied: always | approaching | conflict | hysteresis | threat',
                   None, None),
    'engage_ttc': ('hysteresis: engage at time-to-collision <= this [s]', 0.01, 1e6),
    'release_ttc': ('hysteresis: release at time-to-collision > this [s] (inf: once receding)',
                    0.01, math.inf),
    'release_hold': ('release only after the release condition held this long [s]', 0.0, 60.0),
    'side_rule': ('alpha_0 side: raw (as printed) | hold (kept through psi = lambda) | escape',
                  None, None),
    'side_fade': ('hold: band below |psi - lambda| = pi where alpha_0 fades to 0 [rad]', 0.0,
                  math.pi / 2),
    'speed_policy': ('speed while engaged: tracking (paper) | max (V_r,max) | adaptive', None,
                     None),
    'turn_rate_limit': ('|u| saturation, the robot turn-rate limit [rad/s]', 1e-3, 100.0),
    'perception_timeout': ('engaged and no perception this long -> stop [s]', 1e-3, 60.0),
    'odometry_timeout': ('no odometry this long -> stop [s]', 1e-3, 60.0),
    # the threat controller (core.controller.ControllerConfig documents each)
    'threat_miss': ('threat: engage below this slowest-obstacle miss [m]', 1e-3, 100.0),
    'threat_ttc': ('threat: engage below this smallest TTC of the pass [s]', 1e-3, 100.0),
    'release_margin': ('threat: release above the engage thresholds times this', 1.0, 100.0),
    'side_rate': ('escape: |LOS rate| from which the miss is widened [rad/s]', 1e-6, 10.0),
    'side_angle': ('escape: |sin(psi - lambda)| from which it passes behind', 0.0, 1.0),
    'side_flip_rate': ('escape: re-choose the side when the LOS rate opposes it faster [rad/s]',
                       1e-6, math.inf),
    'escape_angle': ('escape: heading beyond perpendicular to the LOS [rad]', 0.0, math.pi / 2),
    'escape_gain': ('escape: turn rate per heading error [1/s]', 1e-3, 100.0),
    'threat_filter': ('threat: low-pass time constant of loom and LOS rate [s]', 0.0, 10.0),
    'engage_hold': ('threat: engage only after the condition held this long [s]', 0.0, 10.0),
    'escape_cone': ('escape: band short of the escape heading that keeps tracking [rad]', 0.0,
                    math.pi),
}
_TRACKING_TEXT = {
    'k_heading': ('tracking gain: u_tr = -k_heading sin(psi_e) [rad/s]', 1e-3, 100.0),
    'k_speed': ('tracking gain: V_r = k_speed D cos(psi_e) [1/s]', 1e-3, 100.0),
}
LAW_PARAMETERS = (tuple(AvoidanceParams.field_specs()) + tuple(_CONTROLLER_TEXT)
                  + tuple(_TRACKING_TEXT))
"""Names of the parameters that define the law, the controller layer and the tracker."""


class AvoidanceNode(Node):
    """The distance-free avoidance controller on top of a path follower."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('avoidance', **kwargs)
        self._declare_law()
        p = self.declare_parameter
        self._allow_unproven = p('allow_unproven_gains', False, describe(
            "run even if the gains violate the theorem's sufficient conditions (warns once)",
            read_only=True)).value
        rate = p('control_rate', 50.0, describe('command rate [Hz]', low=1.0, high=1000.0,
                                                read_only=True)).value
        self._cmd_type = p('cmd_vel_type', 'twist_stamped', describe(
            'twist_stamped (Jazzy Jackal) or twist', read_only=True)).value
        self._cmd_frame = p('cmd_frame_id', 'base_link', describe(
            'header.frame_id of TwistStamped commands', read_only=True)).value
        self._lockstep = p('lockstep', False, describe(
            'simulation: compute one command per odometry + perception frame of equal stamp '
            'instead of on a timer', read_only=True)).value
        input_qos = p('input_qos', 'sensor_data', describe(
            'perception and odometry subscription QoS: sensor_data or reliable',
            read_only=True)).value
        self._diag_period = p('diagnostics_period', 1.0, describe(
            'period of /diagnostics [s]; 0 disables', low=0.0, high=60.0,
            read_only=True)).value
        marker_rate = p('marker_rate', 10.0, describe(
            'rate of avoidance/markers [Hz]; 0 disables', low=0.0, high=100.0,
            read_only=True)).value
        self._los_length = p('marker_los_length', 2.0, describe(
            'drawn length of the LOS ray [m] (the node does not know the range)', low=0.1,
            high=100.0, read_only=True)).value
        self._max_future = p('max_future_stamp', 0.5, describe(
            'inputs stamped more than this ahead of the node clock are rejected [s] (clock '
            'skew; a future stamp would never turn stale)', low=0.0, high=3600.0,
            read_only=True)).value
        self._accel_tau = p('accel_time_constant', 0.0, describe(
            'low-pass time constant of the acceleration differentiated from odometry speeds '
            '[s]; 0: raw difference (noise-free simulation); noisy wheel odometry wants ~0.1',
            low=0.0, high=10.0, read_only=True)).value
        self._accel_min_dt = p('accel_min_dt', 0.005, describe(
            'odometry samples closer than this are not differentiated [s]', low=0.0,
            high=1.0, read_only=True)).value
        self._trajectory = self._declare_trajectory()
        require_choice('cmd_vel_type', self._cmd_type, ('twist_stamped', 'twist'))
        require_choice('input_qos', input_qos, ('sensor_data', 'reliable'))

        params, controller, tracking = self._law_from(self._current_law())
        violations = params.violations()
        if violations and not self._allow_unproven:
            raise LoomAvoidError(
                "refusing gains that violate the theorem's sufficient conditions "
                '(set allow_unproven_gains to run anyway):\n  ' + '\n  '.join(violations))
        if violations:
            self.get_logger().warn('running with unproven gains (allow_unproven_gains):\n  '
                                   + '\n  '.join(violations))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

        self.dt = 1.0 / rate
        self._loop = ControlLoop(params=params, controller=controller, tracking=tracking,
                                 trajectory=self._trajectory, dt=self.dt)
        self._odometry = OdometryDifferentiator(self._accel_tau, self._accel_min_dt)
        self._rejects = ThrottledCounter(self)
        self._odom: TrackerSample | None = None
        self._odom_frames: tuple[str, str] = ('', '')
        self._pending: _Perception | None = None
        # lockstep: inputs buffered by stamp, so frames can be processed in order even when
        # the next instant's messages arrive before this one's are complete
        self._lock_odom: dict[int, tuple[TrackerSample, float]] = {}
        self._lock_frames: deque[tuple[int, int]] = deque()
        self._lock_measurements: deque[tuple[int, _Perception]] = deque()
        self._latest_received_ns = -1
        self._yaws: deque[tuple[float, float]] = deque(maxlen=256)  # (stamp, heading)
        self._mission_origin: float | None = None
        self._estop = False
        self._enabled = True
        self._state_text = ''
        self._started = False
        self._perception_events = EventWindow(2.0)
        self._control_events = EventWindow(2.0)
        self._last_measurement_stamp = -math.inf
        self._rejected_reported = 0
        self._marker_every = max(1, round(rate / marker_rate)) if marker_rate > 0 else 0
        self._unproven = violations
        self.received = {'odom': 0, 'perception': 0, 'frame': 0, 'estop': 0, 'path': 0}
        self.commands = 0
        self.last_command: dict[str, Any] = {}

        lock = self._lockstep
        qos_in = reliable_qos(100) if input_qos == 'reliable' or lock else sensor_qos()
        if lock:
            qos_in = latched_qos(100)
        self.create_subscription(Vector3Stamped, 'perception', self._on_perception, qos_in)
        self.create_subscription(Odometry, 'odom', self._on_odom, qos_in)
        self.create_subscription(Bool, 'estop', self._on_estop, reliable_qos(1))
        if lock:
            self.create_subscription(TimeReference, 'perception/frame', self._on_frame, qos_in)
        if isinstance(self._trajectory, str):  # 'path': mission arrives on a topic
            # volatile: matches latched and volatile (e.g. Nav2 /plan) publishers alike
            self.create_subscription(Path, 'mission/path', self._on_path, reliable_qos(1))
        out = latched_qos(100) if lock else reliable_qos(10)
        cmd_type = TwistStamped if self._cmd_type == 'twist_stamped' else Twist
        self._pub_cmd = self.create_publisher(cmd_type, 'cmd_vel', out)
        self._pub_uca = self.create_publisher(Float64, '~/u_ca', out)
        self._pub_utr = self.create_publisher(Float64, '~/u_tr', out)
        self._pub_engaged = self.create_publisher(Bool, '~/engaged', out)
        self._pub_target = self.create_publisher(PointStamped, '~/target', out)
        self._pub_state = self.create_publisher(String, '~/state', latched_qos(1))
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._pub_markers = self.create_publisher(MarkerArray, '~/markers', 10)
        self.create_service(SetBool, '~/enable', self._on_enable)
        if not lock:
            self.create_timer(self.dt, self._on_timer)
        else:
            self.get_logger().info(
                'lockstep: one command per odometry + perception frame; inputs are '
                "transient-local (only transient-local publishers match, as the sim's)")
        if self._diag_period > 0:
            self.create_timer(self._diag_period, self._publish_diagnostics)
        self._publish_state('waiting for odometry')

    # parameters --------------------------------------------------------------------------

    def _declare_law(self) -> None:
        for name, spec in AvoidanceParams.field_specs().items():
            self.declare_parameter(name, spec['default'], describe(
                f'{spec["description"]} [{spec["unit"]}] (paper: {spec["default"]:g})',
                low=spec['low'], high=spec['high']))
        defaults = ControllerConfig()
        for name, (text, low, high) in _CONTROLLER_TEXT.items():
            value = getattr(defaults, name)
            value = value.value if hasattr(value, 'value') else value
            self.declare_parameter(name, value, describe(text, low=low, high=high))
        gains = TrackingGains()
        for name, (text, low, high) in _TRACKING_TEXT.items():
            self.declare_parameter(name, getattr(gains, name), describe(text, low=low,
                                                                         high=high))

    def _declare_trajectory(self) -> Trajectory | str | None:
        p = self.declare_parameter
        kind = p('trajectory.type', 'none', describe(
            'mission: polynomial | line | waypoints | path (nav_msgs/Path on mission/path) | '
            'none (hold position: zero command)', read_only=True)).value
        cx = p('trajectory.cx', [0.0], describe('polynomial: x(t) coefficients, ascending',
                                                read_only=True)).value
        cy = p('trajectory.cy', [0.0], describe('polynomial: y(t) coefficients, ascending',
                                                read_only=True)).value
        t_end = p('trajectory.t_end', 1.0, describe('polynomial: end time [s]', low=1e-3,
                                                    high=1e6, read_only=True)).value
        points = p('trajectory.points', [0.0, 0.0, 1.0, 0.0], describe(
            'line / waypoints: flat list x0, y0, x1, y1, ... [m]', read_only=True)).value
        speed = p('trajectory.speed', 0.3, describe('line / waypoints / path: target speed '
                                                    '[m/s]', low=1e-3, high=100.0,
                                                    read_only=True)).value
        self._mission_speed = speed
        start = p('trajectory.start_time', 0.0, describe(
            'mission time at which the target starts moving [s]; mission time 0 is the first '
            'odometry message', low=0.0, high=1e6, read_only=True)).value
        try:
            if kind == 'polynomial':
                return PolynomialTrajectory(tuple(cx), tuple(cy), t_end)
            if kind in ('line', 'waypoints'):
                if len(points) % 2 or len(points) < 4:
                    raise ParameterError('trajectory.points',
                                         'needs an even number of values, at least 4')
                pts = tuple(zip(points[0::2], points[1::2]))
                return WaypointTrajectory(pts, speed, start)
        except ParameterError as exc:
            raise LoomAvoidError(f'parameter trajectory: {exc}') from None
        if kind == 'path':
            return 'path'
        if kind != 'none':
            raise LoomAvoidError(f'parameter trajectory.type: {kind!r} is not polynomial, '
                                 'line, waypoints, path or none')
        return None

    def _current_law(self) -> dict[str, Any]:
        return {name: self.get_parameter(name).value for name in LAW_PARAMETERS}

    @staticmethod
    def _law_from(values: dict[str, Any]
                  ) -> tuple[AvoidanceParams, ControllerConfig, TrackingGains]:
        params, controller, tracking, _ = split_parameters(values, 'avoidance parameters')
        return params, controller, tracking

    def _on_set_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        values = self._current_law()
        for change in changes:
            if change.name in values:
                values[change.name] = change.value
        try:
            params, controller, tracking = self._law_from(values)
        except (ParameterError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        violations = params.violations()
        if violations and not self._allow_unproven:
            return SetParametersResult(successful=False, reason=(
                "rejected: violates the theorem's sufficient conditions: "
                + '; '.join(violations)))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, changes: list[Parameter]) -> None:
        if any(change.name in LAW_PARAMETERS for change in changes):
            self._loop.params, self._loop.controller, self._loop.tracking = self._law_from(
                self._current_law())
            self._unproven = self._loop.params.violations()
            self.get_logger().info('law parameters updated: '
                                   + ', '.join(f'{c.name}={c.value}' for c in changes))

    # inputs ------------------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        self.received['odom'] += 1
        try:
            sample = tracker_from_msg(msg)
        except LoomAvoidError as exc:
            self._rejects.reject('odometry_invalid', str(exc))
            return
        if self._odom is not None and sample.stamp < self._odom.stamp:
            self._rejects.reject('odometry_stamp_backwards',
                                 f'{sample.stamp:.9f} after {self._odom.stamp:.9f}')
            return
        if self._from_future(sample.stamp):
            self._rejects.reject('odometry_stamp_in_future', f'{sample.stamp:.9f} s is more '
                                 f'than {self._max_future:g} s ahead of the node clock')
            return
        accel = self._odometry.update(sample.stamp, sample.speed)
        self._odom = sample
        self._yaws.append((sample.stamp, sample.yaw))
        self._odom_frames = (msg.header.frame_id, msg.child_frame_id)
        if self._mission_origin is None:
            self._mission_origin = sample.stamp
        if self._lockstep:
            self._lock_odom[to_nanoseconds(msg.header.stamp)] = (sample, accel)
            self._try_lockstep()

    def _on_perception(self, msg: Vector3Stamped) -> None:
        self.received['perception'] += 1
        stamp_ns = to_nanoseconds(msg.header.stamp)
        # lockstep: a frame waits for the measurement it released, accepted or not
        self._latest_received_ns = max(self._latest_received_ns, stamp_ns)
        v = msg.vector
        stamp = to_seconds(msg.header.stamp)
        if not (math.isfinite(v.x) and math.isfinite(v.y) and math.isfinite(v.z)):
            self._rejects.reject('perception_non_finite', f'({v.x}, {v.y}, {v.z})')
        elif v.z > 0.0:
            self._rejects.reject('perception_positive_loom', f'loom {v.z} > 0 (loom <= 0 by '
                                                            'definition)')
        elif stamp < self._last_measurement_stamp:
            self._rejects.reject('perception_stamp_backwards',
                                 f'{stamp:.9f} after {self._last_measurement_stamp:.9f}')
        elif self._from_future(stamp):
            self._rejects.reject('perception_stamp_in_future', f'{stamp:.9f} s is more than '
                                 f'{self._max_future:g} s ahead of the node clock')
        else:
            raw = _Perception(stamp, v.z, v.x, v.y, msg.header.frame_id)
            self._last_measurement_stamp = stamp
            self._perception_events.add(self._now() if not self._lockstep else stamp)
            if self._lockstep:
                self._lock_measurements.append((stamp_ns, raw))
            else:
                self._pending = raw
        if self._lockstep:
            self._try_lockstep()

    def _from_future(self, stamp: float) -> bool:
        """A stamp too far ahead of the clock would never turn stale.

        Not checked in lockstep (time comes from the stamps) or before a sim clock has
        started (the node clock then reads 0).
        """
        now = self._now()
        return not self._lockstep and now > 0.0 and stamp > now + self._max_future

    def _measurement(self, raw: _Perception | None, odom: TrackerSample | None
                     ) -> tuple[float, float, float, float] | None:
        """(stamp, loom, world-frame LOS angle, LOS rate) of a received measurement, or None.

        The LOS angle must be in the odometry's frame (header.frame_id) or be a bearing in its
        child frame; a bearing is turned into the odometry frame with the heading at the
        measurement's stamp (interpolated), so the robot's own turn during the transport delay
        is not mistaken for the obstacle's motion.
        """
        if raw is None:
            return None
        if odom is None:
            self._rejects.reject('perception_before_odometry',
                                 'the LOS angle cannot be related to the heading yet')
            return None
        world, body = self._odom_frames
        if raw.frame_id == world:
            los = raw.los
        elif raw.frame_id == body and body:
            los = float(wrap_angle(raw.los + _yaw_at(self._yaws, raw.stamp)))
        else:
            self._rejects.reject('perception_frame', f'frame {raw.frame_id!r} is neither the '
                                                     f'odometry frame {world!r} nor {body!r}')
            return None
        return raw.stamp, raw.loom, los, raw.los_rate

    def _on_frame(self, msg: TimeReference) -> None:
        self.received['frame'] += 1
        self._lock_frames.append((to_nanoseconds(msg.header.stamp), to_nanoseconds(msg.time_ref)))
        self._try_lockstep()

    def _on_estop(self, msg: Bool) -> None:
        self.received['estop'] += 1
        if msg.data != self._estop:
            self.get_logger().warn(f'e-stop {"asserted" if msg.data else "released"}')
        self._estop = bool(msg.data)

    def _on_path(self, msg: Path) -> None:
        self.received['path'] += 1
        points = [(ps.pose.position.x, ps.pose.position.y) for ps in msg.poses]
        if len(points) < 2 or not all(math.isfinite(c) for p in points for c in p):
            self._rejects.reject('path_invalid', f'{len(points)} poses (need >= 2, finite)')
            return
        now = self._now()
        origin = self._mission_origin if self._mission_origin is not None else now
        self._loop.trajectory = WaypointTrajectory(tuple(points), self._mission_speed,
                                                   max(now - origin, 0.0))
        self.get_logger().info(f'mission path with {len(points)} poses received')

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response
                   ) -> SetBool.Response:
        self._enabled = bool(request.data)
        response.success = True
        response.message = f'avoidance {"enabled" if self._enabled else "disabled"}'
        self.get_logger().info(response.message)
        return response

    # control -----------------------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_timer(self) -> None:
        self.control_step(self._now())

    def control_step(self, now: float) -> None:
        """One timer-driven control period at ``now`` [s] with the newest inputs."""
        measurement, self._pending = self._pending, None
        self._control(now, self._odom, self._odometry.accel, measurement)

    def _try_lockstep(self) -> None:
        """Run every complete instant, oldest first: odometry, frame and its measurement."""
        while self._lock_frames:
            frame_ns, ref_ns = self._lock_frames[0]
            if frame_ns not in self._lock_odom:
                if any(ns > frame_ns for ns in self._lock_odom):
                    self._lock_frames.popleft()  # that instant's odometry was rejected
                    self._rejects.reject('lockstep_frame_without_odometry', f'{frame_ns} ns')
                    continue
                return
            if ref_ns >= 0 and self._latest_received_ns < ref_ns:
                return  # the measurement this frame released is still in flight
            self._lock_frames.popleft()
            measurement = None
            while self._lock_measurements and (
                    ref_ns >= 0 and self._lock_measurements[0][0] <= ref_ns):
                measurement = self._lock_measurements.popleft()[1]
            odom, accel = self._lock_odom.pop(frame_ns)
            for ns in [ns for ns in self._lock_odom if ns < frame_ns]:
                del self._lock_odom[ns]
            self._control(odom.stamp, odom, accel, measurement)

    def _control(self, now: float, odom: TrackerSample | None, accel: float,
                 raw: _Perception | None) -> None:
        trajectory = self._loop.trajectory
        measurement = self._measurement(raw, odom)
        if odom is None or trajectory is None or isinstance(trajectory, str):
            why = 'waiting for odometry' if odom is None else 'no mission trajectory'
            self._publish(now, {'v': 0.0, 'omega': 0.0, 'u_ca': 0.0, 'u_tr': 0.0,
                                'engaged': False, 'mode': -1}, why)
            return
        if not self._started:
            self._started = True
            self._loop.v_prev = odom.speed  # slew the speed command from where the robot is
        mission_time = now - (self._mission_origin or 0.0)
        target = trajectory.position(mission_time)
        cmd = self._loop.step(now, measurement=measurement, x=odom.x, y=odom.y,
                              heading=odom.yaw, speed=odom.speed, accel=accel,
                              odometry_stamp=odom.stamp, target=target, estop=self._estop,
                              enabled=self._enabled)
        point = PointStamped()
        point.header.stamp = to_stamp(now)
        point.header.frame_id = self._odom_frames[0]
        point.point.x, point.point.y = float(target[0]), float(target[1])
        self._pub_target.publish(point)
        self._control_events.add(now, bool(cmd['saturated']))
        if self._marker_every and self.commands % self._marker_every == 0:
            self._publish_markers(now, odom, cmd)
        self._publish(now, cmd, _MODE_TEXT[Mode(cmd['mode'])])

    def _publish(self, now: float, cmd: dict[str, Any], why: str) -> None:
        v, omega = cmd['v'], cmd['omega']
        if not (math.isfinite(v) and math.isfinite(omega)):  # belt and braces: never NaN out
            v, omega, why = 0.0, 0.0, 'non-finite command suppressed'
        if self._cmd_type == 'twist_stamped':
            msg = TwistStamped()
            msg.header.stamp = to_stamp(now)
            msg.header.frame_id = self._cmd_frame
            twist = msg.twist
        else:
            msg = twist = Twist()
        twist.linear.x, twist.angular.z = float(v), float(omega)
        self._pub_uca.publish(Float64(data=float(cmd['u_ca'])))
        self._pub_utr.publish(Float64(data=float(cmd['u_tr'])))
        self._pub_engaged.publish(Bool(data=bool(cmd['engaged'])))
        self._pub_cmd.publish(msg)
        self.commands += 1
        self.last_command = dict(cmd, v=v, omega=omega, t=now)
        self._publish_state(why)

    def _publish_state(self, text: str) -> None:
        if text != self._state_text:
            self._state_text = text
            self._pub_state.publish(String(data=text))
            # rclpy ties a severity to a call site: one call per severity
            if text.startswith('STOP'):
                self.get_logger().error(f'state: {text}')
            else:
                self.get_logger().info(f'state: {text}')

    # observability -----------------------------------------------------------------------

    def _status(self, name: str, level: int, message: str, **values: Any) -> DiagnosticStatus:
        return DiagnosticStatus(
            level=bytes([level]), name=f'{self.get_name()}: {name}', message=message,
            hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key=k, value=f'{v:.4g}' if isinstance(v, float) else str(v))
                    for k, v in values.items()])

    def diagnostics(self, now: float | None = None) -> list[DiagnosticStatus]:
        """The node's health as diagnostic statuses (also published on /diagnostics)."""
        now = self._now() if now is None else now
        ctl = self._loop.controller
        engaged = bool(self._loop.state.engaged)
        age = now - self._last_measurement_stamp
        rate = self._perception_events.rate(now)
        if engaged and age > ctl.perception_timeout:
            perception = (Level.ERROR, f'engaged and perception is stale ({age:.2f} s old)')
        elif math.isinf(age):
            perception = (Level.OK, 'no obstacle perceived yet')
        else:
            perception = (Level.OK, f'last measurement {age:.2f} s ago, {rate:.1f} Hz')
        stats = LoopStats.of(self._control_events, now, self.dt)
        saturated = self._control_events.flagged_fraction(now)
        mode = self.last_command.get('mode', -1)
        text = self._state_text
        if text.startswith('STOP'):
            control = (Level.ERROR, text)
        elif saturated > 0.5:
            control = (Level.WARN, f'turn rate saturated {100 * saturated:.0f} % of the time')
        elif not self._lockstep and math.isfinite(stats.jitter_max) \
                and stats.jitter_max > 0.5 * self.dt:
            control = (Level.WARN, f'control loop jitter {1e3 * stats.jitter_max:.1f} ms')
        else:
            control = (Level.OK, text)
        gains = ((Level.WARN, 'unproven gains: ' + '; '.join(self._unproven))
                 if self._unproven else (Level.OK, "the theorem's sufficient conditions hold"))
        odom_age = now - self._odom.stamp if self._odom is not None else math.inf
        odometry = ((Level.ERROR, f'odometry stale ({odom_age:.2f} s old)')
                    if odom_age > ctl.odometry_timeout else (Level.OK, 'odometry fresh'))
        total = self._rejects.total
        new = total - self._rejected_reported
        self._rejected_reported = total
        inputs = ((Level.WARN, f'{new} input(s) rejected since the last report')
                  if new else (Level.OK, 'no rejected inputs'))
        return [
            self._status('perception', *perception, age=age, rate=rate, engaged=engaged),
            self._status('control', *control, mode=mode, engaged=engaged,
                         saturated_fraction=saturated, rate=stats.rate,
                         period_mean=stats.period_mean, jitter_max=stats.jitter_max),
            self._status('gains', *gains, **{c.name: f'{c.value:.6g} {c.relation} '
                                                      f'{c.bound:.6g}'
                                             for c in self._loop.params.conditions()}),
            self._status('odometry', *odometry, age=odom_age),
            self._status('inputs', *inputs, **self._rejects.counts),
        ]

    def _publish_diagnostics(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = self.diagnostics()
        self._pub_diag.publish(msg)

    def _publish_markers(self, now: float, odom: TrackerSample, cmd: dict[str, Any]) -> None:
        stamp, frame = to_stamp(now), self._odom_frames[0]
        engaged = bool(cmd['engaged'])

        def marker(mid: int, kind: int, rgba: tuple[float, float, float, float]) -> Marker:
            m = Marker()
            m.header.stamp, m.header.frame_id = stamp, frame
            m.ns, m.id, m.type, m.action = 'loom_avoid_ros', mid, kind, Marker.ADD
            m.color.r, m.color.g, m.color.b, m.color.a = rgba
            m.lifetime.nanosec = 500_000_000
            m.pose.orientation.w = 1.0
            return m

        origin = Point(x=odom.x, y=odom.y, z=0.1)
        markers = []
        fresh = now - self._last_measurement_stamp <= self._loop.controller.perception_timeout
        los = marker(0, Marker.ARROW, (1.0, 0.1, 0.1, 0.9) if engaged else (1.0, 0.8, 0.1, 0.7))
        if fresh:
            lam = float(self._loop.state.los)
            los.points = [origin, Point(x=odom.x + self._los_length * math.cos(lam),
                                        y=odom.y + self._los_length * math.sin(lam), z=0.1)]
            los.scale.x, los.scale.y, los.scale.z = 0.03, 0.08, 0.1
        else:
            los.action = Marker.DELETE
        heading = marker(1, Marker.ARROW, (0.2, 0.4, 1.0, 0.9))
        heading.points = [origin, Point(x=odom.x + 0.6 * math.cos(odom.yaw),
                                        y=odom.y + 0.6 * math.sin(odom.yaw), z=0.1)]
        heading.scale.x, heading.scale.y, heading.scale.z = 0.05, 0.1, 0.1
        radius = marker(2, Marker.CYLINDER, (1.0, 0.2, 0.2, 0.25) if engaged
                        else (0.5, 0.5, 0.5, 0.2))
        radius.pose.position = Point(x=odom.x, y=odom.y, z=0.01)
        radius.scale.x = radius.scale.y = 2.0 * self._loop.params.r
        radius.scale.z = 0.02
        label = marker(3, Marker.TEXT_VIEW_FACING, (1.0, 1.0, 1.0, 0.9))
        label.pose.position = Point(x=odom.x, y=odom.y, z=0.6)
        label.scale.z = 0.15
        loom = float(self._loop.state.loom)
        ttc = f', TTC {-1.0 / loom:.1f} s' if fresh and loom < 0 else ''
        label.text = ('AVOIDING' if engaged else self._state_text.split(':')[0]) + ttc
        markers = [los, heading, radius, label]
        self._pub_markers.publish(MarkerArray(markers=markers))

    def on_shutdown(self, ack_timeout: float = 0.5) -> None:
        """Publish a final zero command and wait (bounded) until subscribers acknowledge it.

        Without the wait the process could exit before DDS delivered the message.
        """
        now = self._now()
        self._publish(now, {'v': 0.0, 'omega': 0.0, 'u_ca': 0.0, 'u_tr': 0.0,
                            'engaged': False, 'mode': -1}, 'shut down: zero command sent')
        if not self._pub_cmd.wait_for_all_acked(Duration(seconds=ack_timeout)):
            self.get_logger().warn(f'final zero command not acknowledged within '
                                   f'{ack_timeout:g} s')

    @property
    def rejected(self) -> dict[str, int]:
        """Rejected inputs by reason."""
        return dict(self._rejects.counts)


class _Perception(NamedTuple):
    """A received measurement before its LOS angle is related to the odometry frame."""

    stamp: float
    loom: float
    los: float
    los_rate: float
    frame_id: str


def _yaw_at(history: deque[tuple[float, float]], t: float) -> float:
    """Heading at ``t`` [s], interpolated (through the wrap) in an (stamp, yaw) history."""
    newest_stamp, newest = history[-1]
    if t >= newest_stamp:
        return newest
    later = history[-1]
    for earlier in reversed(history):
        if earlier[0] <= t:
            span = later[0] - earlier[0]
            if span <= 0.0:
                return earlier[1]
            turn = float(wrap_angle(later[1] - earlier[1]))
            return float(wrap_angle(earlier[1] + turn * (t - earlier[0]) / span))
        later = earlier
    return history[0][1]


_MODE_TEXT = {
    Mode.TRACKING: 'tracking: no approaching obstacle perceived',
    Mode.AVOIDING: 'avoiding: u = u_tr + u_ca',
    Mode.STOP_STALE_PERCEPTION: 'STOP: engaged and perception is stale',
    Mode.STOP_STALE_ODOMETRY: 'STOP: odometry is stale',
    Mode.STOP_ESTOP: 'STOP: e-stop asserted',
    Mode.TRACKING_AVOIDANCE_DISABLED: 'tracking only: avoidance disabled by service',
    Mode.STOP_INVALID_INPUT: 'STOP: non-finite command suppressed',
}


def main(args=None) -> int:
    """Entry point of ``ros2 run loom_avoid_ros avoidance``."""
    return run_node(AvoidanceNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
