"""The multi-obstacle measurement message: one sensor_msgs/JointState per camera frame.

Why JointState (common_interfaces, no custom .msg in an ament_python package): it is the one
stamped message with a variable-length list of string ids and three parallel float64 arrays,
which is exactly a frame of N (id, LOS angle, LOS rate, loom) measurements, bit for bit:

    header.stamp     time of the poses the measurements came from (the frame's time)
    header.frame_id  frame of the LOS angles (``los_frame``: the trackers' world frame or the
                     body frame), as in the single-obstacle Vector3Stamped
    name[i]          obstacle id (stable across frames: the emulator's ``obstacle_ids``)
    position[i]      LOS angle lambda [rad]
    velocity[i]      LOS rate lambda-dot [rad/s]
    effort[i]        loom l = min(rho_dot/rho, 0) [1/s]

Only obstacles detected in the frame are listed (out of range, out of the field of view,
dropped or invalid ones are omitted, so every entry is a measurement); a frame that detects
none publishes no message (its frame marker says so, as for one obstacle). Rejected
alternatives: Float64MultiArray (no header, ids would be floats), PoseArray / PolygonStamped
(no ids; float32 in PolygonStamped), MarkerArray (heavy, a drawing type), a Vector3Stamped per
obstacle with the id in frame_id (breaks the frame's one-message lockstep and the frame_id's
meaning).

Helpers of :mod:`.perception_emulator` (building) and :mod:`.avoidance` (reading).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from sensor_msgs.msg import JointState

from ..core.angles import wrap_angle
from ..core.errors import LoomAvoidError
from ..core.multi_pairing import MultiFrame, MultiPosePairer
from ..core.node_params import MULTI_PERCEPTION_TOPIC
from ..core.perception import Measurement, MultiPerception, PerceptionConfig, Reason
from .common import time_reference, to_seconds, to_stamp, tracker_from_msg

__all__ = ['multi_message', 'measurements_from_message', 'message_error', 'MultiEmulator']


def multi_message(stamp: float, frame_id: str,
                  entries: Sequence[tuple[str, float, float, float]]) -> JointState:
    """A frame's JointState: ``entries`` are (id, LOS [rad], LOS rate [rad/s], loom [1/s])."""
    msg = JointState()
    msg.header.stamp = to_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.name = [str(e[0]) for e in entries]
    msg.position = [float(e[1]) for e in entries]
    msg.velocity = [float(e[2]) for e in entries]
    msg.effort = [float(e[3]) for e in entries]
    return msg


def message_error(msg: JointState) -> str | None:
    """Why a received multi-obstacle message cannot be used as a whole, or None."""
    n = len(msg.name)
    if not (len(msg.position) == len(msg.velocity) == len(msg.effort) == n):
        return (f'{n} name(s) but {len(msg.position)} position(s), {len(msg.velocity)} '
                f'velocity(ies), {len(msg.effort)} effort(s): one of each per obstacle')
    if len(set(msg.name)) != n:
        return f'repeated obstacle id in {list(msg.name)}'
    if any(not name for name in msg.name):
        return 'empty obstacle id'
    return None


def measurements_from_message(msg: JointState) -> list[Measurement]:
    """The detected measurements of a (well-formed, see :func:`message_error`) message.

    Each carries its obstacle id (``Measurement.obstacle_id``); values are not checked here
    (the session refuses non-finite values and a positive loom, one by one).
    """
    stamp = to_seconds(msg.header.stamp)
    out = []
    for name, los, rate, loom in zip(msg.name, msg.position, msg.velocity, msg.effort):
        m = Measurement.detected(stamp, los, rate, loom, msg.header.frame_id)
        out.append(_with_id(m, str(name)))
    return out


def _with_id(m: Measurement, obstacle_id: str) -> Measurement:
    """``m`` tagged with its obstacle id (the core's ``obstacle_id`` field)."""
    return replace(m, obstacle_id=obstacle_id)


class MultiEmulator:
    """The perception emulator's several-obstacle path (``perception_output: multi``).

    Subscribes robot/pose and every obstacle's tracker topic, pairs the robot with each
    (:class:`~loom_avoid_ros.core.multi_pairing.MultiPosePairer`), measures each obstacle with
    its own camera model (:class:`~loom_avoid_ros.core.perception.MultiPerception`: the first
    obstacle's random streams are a single-obstacle run's) and publishes one JointState per
    released frame on ``perception/multi``, then the frame marker. An obstacle missing
    from a frame (``latest`` pairing, its pose too old) is measured as invalid input, so every
    obstacle's random streams stay aligned. The frame marker's ``source`` is ``detected`` (or
    ``delayed``) when any obstacle was detected in the frame, else the first obstacle's
    outcome.

    Args:
        node: The emulator node (its ``_pub_frame``, counters, pairing and camera settings).
        trackers: (id, topic) of each obstacle.
        robot_type: Tracker message type of robot/pose.
        msg_type: Tracker message type of the obstacle topics.
        qos: Their subscription QoS.
        out: QoS of the published messages.
    """

    def __init__(self, node: Any, trackers: tuple[tuple[str, str], ...], robot_type: type,
                 msg_type: type, qos: Any, out: Any, config: PerceptionConfig, seed: int,
                 tau: float) -> None:
        self.node = node
        self.ids = tuple(i for i, _ in trackers)
        self.pairer = MultiPosePairer(self.ids, node._pairing, node._max_pair_age, tau)
        self.model = MultiPerception(config, self.ids, seed)
        self.pub = node.create_publisher(JointState, MULTI_PERCEPTION_TOPIC, out)
        node.create_subscription(robot_type, 'robot/pose', self.on_pose, qos)
        for obstacle_id, topic in trackers:
            node.create_subscription(msg_type, topic,
                                     lambda m, i=obstacle_id: self.on_pose(m, i), qos)

    def on_pose(self, msg: Any, obstacle_id: str | None = None) -> None:
        """A tracker message of the robot (``obstacle_id`` None) or of an obstacle."""
        node = self.node
        which = 'robot' if obstacle_id is None else obstacle_id
        key = 'robot' if obstacle_id is None else 'obstacle'
        try:
            tracked = tracker_from_msg(msg)
        except LoomAvoidError as exc:
            node._rejects.reject(f'{key}_invalid', f'{which}: {exc}')
            return
        node._events[key].add(node._now())
        node._check_frames(key, msg, tracked.frame_id)
        if obstacle_id is None:
            frames, rejections = self.pairer.add_robot(tracked)
        else:
            frames, rejections = self.pairer.add_obstacle(obstacle_id, tracked)
        for r in rejections:
            node._rejects.reject(r.reason, r.detail)
        for frame in frames:
            self.frame(frame)

    def frame(self, frame: MultiFrame) -> None:
        """Measure every obstacle of one frame; publish what it releases and the marker."""
        node = self.node
        node.frames += 1
        r = frame.robot
        nan = (math.nan, math.nan)
        obstacles = [((o.x, o.y), (o.vx, o.vy)) if (o := frame.obstacles.get(i)) is not None
                     else (nan, nan) for i in self.ids]
        released = self.model.observe(r.stamp, (r.x, r.y), (r.vx, r.vy), r.yaw, obstacles)
        by_stamp: dict[float, list[tuple[str, float, float, float]]] = {}
        for m in released:
            if bool(m.valid):
                los = float(m.los)
                if node._los_frame == 'body':
                    los = float(wrap_angle(los - r.yaw))
                by_stamp.setdefault(float(m.stamp), []).append(
                    (m.obstacle_id, los, float(m.los_rate), float(m.loom)))
        frame_id = node._body_frame if node._los_frame == 'body' else r.frame_id
        newest = None
        for stamp in sorted(by_stamp):
            self.pub.publish(multi_message(stamp, frame_id, by_stamp[stamp]))
            node.published += len(by_stamp[stamp])
            node._events['perception'].add(node._now())
            newest = stamp
        reasons = [Reason(int(x)) for x in self.model.last_reason]
        this = Reason.DETECTED if Reason.DETECTED in reasons else reasons[0]
        delayed = this is Reason.DETECTED and node._model.config.delay > 0.0
        outcome = 'delayed' if delayed else this.name.lower()
        node.outcomes[outcome] = node.outcomes.get(outcome, 0) + 1
        node._pub_frame.publish(time_reference(r.stamp, r.frame_id, newest, outcome))
