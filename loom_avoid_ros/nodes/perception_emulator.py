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
        one topic each, for plotting (``value_topics``, on by default; the lockstep simulation
        turns them off).
    perception/frame (sensor_msgs/TimeReference): one per processed pose pair, measurement or
        not: header.stamp = the pair's time, time_ref = stamp of the newest measurement
        released by this frame (time_ref.sec = -1 if none), source = the frame's outcome
        (``detected``, ``invalid_input``, ``out_of_range``, ``out_of_fov``, ``dropout``, or
        ``delayed``).
        Lockstep simulation uses it to know a frame is complete; it carries no geometry.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import TimeReference
from std_msgs.msg import Float64

from ..core.angles import wrap_angle
from ..core.errors import LoomAvoidError
from ..core.node_params import CAMERA_PARAMETERS, PERCEPTION_EMULATOR, max_range_from_parameter
from ..core.pairing import PosePairer, PoseSample, Rejection
from ..core.perception import PerceptionConfig, PerceptionModel, Reason
from .common import (TRACKER_TYPES, ThrottledCounter, declare_table, latched_qos, reliable_qos,
                     run_node, sensor_qos, to_stamp, tracker_from_msg)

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
        camera = {name: p[name] for name in CAMERA_PARAMETERS}
        camera['max_range'] = max_range_from_parameter(camera['max_range'])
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
        self._value_topics = p['value_topics']
        if self._value_topics:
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
            if self._value_topics:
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
