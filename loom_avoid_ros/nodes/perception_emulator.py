"""perception_emulator: tracker poses of robot and obstacle -> LOS angle, LOS rate and loom.

Stands in for a monocular camera (as the paper's experiments did with Vive trackers): it is the
only node that sees the obstacle's position, and it publishes only what a camera could measure.

Subscriptions (type chosen by parameter, QoS by ``tracker_qos``):
    robot/pose, obstacle/pose: nav_msgs/Odometry | geometry_msgs/PoseStamped |
        geometry_msgs/PoseWithCovarianceStamped. Velocities come from the Odometry twist, or,
        for pose types, from successive poses (finite difference through a first-order
        low-pass, ``velocity_time_constant``).

Publications:
    perception (geometry_msgs/Vector3Stamped): the avoidance node's input, one message per
        measurement: x = LOS angle lambda [rad], y = LOS rate lambda-dot [rad/s] (inertial),
        z = loom l = min(rho_dot/rho, 0) [1/s]; header.stamp = time of the poses it came from,
        header.frame_id = the frame lambda is expressed in (``los_frame``).
    perception/los, perception/los_rate, perception/loom (std_msgs/Float64): the same values,
        one topic each, for plotting.
    perception/frame (sensor_msgs/TimeReference): one per processed pose pair, measurement or
        not: header.stamp = the pair's time, time_ref = stamp of the newest measurement
        released by this frame (time_ref.sec = -1 if none), source = the frame's outcome
        (``detected``, ``invalid_input``, ``out_of_range``, ``out_of_fov``, ``dropout``, or
        ``delayed``).
        Lockstep simulation uses it to know a frame is complete; it carries no geometry.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import TimeReference
from std_msgs.msg import Float64

from ..core.angles import wrap_angle
from ..core.errors import LoomAvoidError
from ..core.pairing import PAIRINGS, PosePairer, PoseSample, Rejection
from ..core.perception import PerceptionConfig, PerceptionModel, Reason
from .common import (TRACKER_TYPES, ThrottledCounter, describe, latched_qos,
                     reliable_qos, require_choice, run_node, sensor_qos, to_stamp,
                     tracker_from_msg)

__all__ = ['PerceptionEmulator', 'main']

_CAMERA_FIELDS = {
    'los_noise_std': ('Gaussian noise std on the LOS angle [rad]', 0.0, 1.0),
    'los_rate_noise_std': ('Gaussian noise std on the LOS rate [rad/s]', 0.0, 10.0),
    'loom_noise_std': ('Gaussian noise std on the expansion rate rho_dot/rho [1/s]', 0.0, 10.0),
    'delay': ('transport delay of every measurement [s]', 0.0, 5.0),
    'dropout': ('probability that a frame yields no measurement', 0.0, 0.999),
    'max_range': ('detection range [m]; 0 means unlimited', 0.0, 1e4),
    'fov': ('full horizontal field of view, centred on heading + camera_yaw [rad]', 1e-3,
            2.0 * math.pi),
    'camera_yaw': ('camera yaw relative to the robot heading [rad]', -math.pi, math.pi),
}


class PerceptionEmulator(Node):
    """Pairs robot and obstacle tracker samples and publishes camera-like measurements."""

    def __init__(self, **kwargs) -> None:
        super().__init__('perception_emulator', **kwargs)
        p = self.declare_parameter
        types = ', '.join(TRACKER_TYPES)
        self._robot_type = p('robot_input_type', 'odometry', describe(
            f'message type of robot/pose: {types}', read_only=True)).value
        self._obstacle_type = p('obstacle_input_type', 'odometry', describe(
            f'message type of obstacle/pose: {types}', read_only=True)).value
        qos_name = p('tracker_qos', 'sensor_data', describe(
            'tracker subscription QoS: sensor_data (best effort, takes any driver) or '
            'reliable (lockstep simulation)', read_only=True)).value
        self._pairing = p('pairing', 'latest', describe(
            'latest: each robot pose pairs with the newest obstacle pose within max_pair_age, '
            'extrapolated to the robot stamp; exact: only poses with equal stamps pair (sources '
            'stamped together, the simulator)', read_only=True)).value
        self._max_pair_age = p('max_pair_age', 0.1, describe(
            'latest pairing: largest stamp difference of a pair [s]', low=0.0, high=10.0,
            read_only=True)).value
        tau = p('velocity_time_constant', 0.1, describe(
            'low-pass time constant of velocities estimated from poses [s]', low=0.0, high=10.0,
            read_only=True)).value
        self._los_frame = p('los_frame', 'world', describe(
            "frame of the published LOS angle: world (the trackers' frame, the paper's "
            'lambda) or body (bearing relative to the robot heading, frame body_frame_id)',
            read_only=True)).value
        self._body_frame = p('body_frame_id', 'base_link', describe(
            'frame_id of body-frame measurements', read_only=True)).value
        lockstep = p('lockstep', False, describe(
            'simulation: outputs are transient-local, so a late-matched subscriber still gets '
            'every frame', read_only=True)).value
        seed = p('seed', 0, describe('seed of the noise and dropout streams', low=0,
                                     high=2**31 - 1, integer=True, read_only=True)).value
        camera = {}
        for name, (text, low, high) in _CAMERA_FIELDS.items():
            default = getattr(PerceptionConfig(), name)
            if name == 'max_range':
                default = 0.0
            camera[name] = p(name, float(default), describe(text, low=low, high=high,
                                                            read_only=True)).value
        camera['max_range'] = camera['max_range'] or math.inf
        for name, value, allowed in (
                ('robot_input_type', self._robot_type, TRACKER_TYPES),
                ('obstacle_input_type', self._obstacle_type, TRACKER_TYPES),
                ('tracker_qos', qos_name, ('sensor_data', 'reliable')),
                ('pairing', self._pairing, PAIRINGS),
                ('los_frame', self._los_frame, ('world', 'body'))):
            require_choice(name, value, allowed)
        self._model = PerceptionModel(PerceptionConfig(**camera), seed=seed)
        self._rejects = ThrottledCounter(self)
        self._pairer = PosePairer(self._pairing, self._max_pair_age, tau)
        self.frames = 0
        self.published = 0
        self.outcomes: dict[str, int] = {}

        qos = sensor_qos() if qos_name == 'sensor_data' else reliable_qos(100)
        self.create_subscription(TRACKER_TYPES[self._robot_type], 'robot/pose',
                                 lambda m: self._on_pose('robot', m), qos)
        self.create_subscription(TRACKER_TYPES[self._obstacle_type], 'obstacle/pose',
                                 lambda m: self._on_pose('obstacle', m), qos)
        out = latched_qos(100) if lockstep else reliable_qos(100)
        self._pub = self.create_publisher(Vector3Stamped, 'perception', out)
        self._pub_los = self.create_publisher(Float64, 'perception/los', out)
        self._pub_rate = self.create_publisher(Float64, 'perception/los_rate', out)
        self._pub_loom = self.create_publisher(Float64, 'perception/loom', out)
        self._pub_frame = self.create_publisher(TimeReference, 'perception/frame', out)

    # input -------------------------------------------------------------------------------

    def _on_pose(self, which: str, msg) -> None:
        try:
            tracked = tracker_from_msg(msg)
        except LoomAvoidError as exc:
            self._rejects.reject(f'{which}_invalid', str(exc))
            return
        result = self._pairer.add(which, tracked)
        if isinstance(result, Rejection):
            self._rejects.reject(result.reason, result.detail)
        elif result is not None:
            self._frame(*result)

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
            msg = Vector3Stamped()
            msg.header.stamp = to_stamp(m.stamp)
            msg.header.frame_id = frame_id
            msg.vector.x, msg.vector.y, msg.vector.z = los, float(m.los_rate), float(m.loom)
            self._pub.publish(msg)
            self._pub_los.publish(Float64(data=los))
            self._pub_rate.publish(Float64(data=float(m.los_rate)))
            self._pub_loom.publish(Float64(data=float(m.loom)))
            self.published += 1
            newest = m.stamp
        this = Reason(int(self._model.last_reason))
        delayed = this is Reason.DETECTED and self._model.config.delay > 0.0
        outcome = 'delayed' if delayed else this.name.lower()
        if this is Reason.INVALID_INPUT:
            self._rejects.reject('invalid_geometry', 'robot and obstacle at the same point '
                                                     'or non-finite geometry')
        self.outcomes[outcome] = self.outcomes.get(outcome, 0) + 1
        frame = TimeReference()
        frame.header.stamp = to_stamp(robot.stamp)
        frame.header.frame_id = robot.frame_id
        # sec = -1: nothing released (0 is a valid sim time)
        frame.time_ref = to_stamp(newest) if newest is not None else Time(sec=-1)
        frame.source = outcome
        self._pub_frame.publish(frame)

    @property
    def rejected(self) -> dict[str, int]:
        """Rejected inputs by reason."""
        return dict(self._rejects.counts)


def main(args=None) -> int:
    """Entry point of ``ros2 run loom_avoid_ros perception_emulator``."""
    return run_node(PerceptionEmulator, args)


if __name__ == '__main__':
    raise SystemExit(main())
