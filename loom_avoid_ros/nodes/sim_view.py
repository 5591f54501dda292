"""The sim's live view and its real-time command inputs (helpers of :mod:`.sim`).

Live view (for RViz or Foxglove while a run happens), all in the world frame:
    sim/markers (visualization_msgs/MarkerArray), namespaces: ``robot`` (body disc and heading
        arrow), ``obstacle`` (body disc), ``safety_radius`` (circle of radius r around the
        obstacle: green outside r, red once rho <= r), ``path`` (the desired path),
        ``target`` (the virtual target at the current time), ``trail`` (robot and obstacle
        tracks so far), ``label`` (time, range, collision). The robot and obstacle poses
        themselves are the sim's robot/pose and obstacle/pose topics.
    sim/path (nav_msgs/Path, latched): the desired path, sampled over the scenario.

Real-time command inputs: :class:`CommandInput` holds the latest velocity command of one
topic, of either type (geometry_msgs/Twist or TwistStamped; ``auto`` takes the type the first
publisher offers), and drops it once older than a timeout, as the Jackal's
diff_drive_controller does with its 0.5 s ``cmd_vel_timeout``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from builtin_interfaces.msg import Duration as DurationMsg
from geometry_msgs.msg import Point, PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Path
import numpy as np
from rclpy.node import Node
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ..core.angles import quaternion_from_yaw
from .common import require_choice, to_nanoseconds

__all__ = ['CMD_TYPES', 'CommandInput', 'RealtimeLag', 'ViewState', 'path_message',
           'path_points', 'view_markers', 'ROBOT_RADIUS', 'OBSTACLE_RADIUS']

ROBOT_RADIUS = 0.25
"""Drawn radius of the robot [m] (about a Jackal's half width; drawing only)."""
OBSTACLE_RADIUS = 0.15
"""Drawn radius of the obstacle body [m] (drawing only: the sim's obstacle is a point)."""

CMD_TYPES: dict[str, type] = {'twist_stamped': TwistStamped, 'twist': Twist}
"""Command message types by parameter value (``auto`` picks one from the graph)."""
_TYPE_NAMES = {'geometry_msgs/msg/TwistStamped': 'twist_stamped',
               'geometry_msgs/msg/Twist': 'twist'}

_GREEN = (0.1, 0.75, 0.2, 0.9)
_RED = (0.9, 0.1, 0.1, 0.9)
_BLUE = (0.15, 0.35, 0.9, 1.0)
_ORANGE = (1.0, 0.55, 0.0, 1.0)
_GREY = (0.5, 0.5, 0.5, 0.8)


class CommandInput:
    """The latest (v [m/s], omega [rad/s]) command on one topic, dropped when stale.

    Ages are measured on the sim clock from the moment the command arrived. A TwistStamped
    whose stamp is already more than ``timeout`` behind the sim clock when it arrives is
    dropped at once (a sim-time controller that lags); stamps ahead of the sim clock (a
    wall-clock publisher) are accepted, as diff_drive_controller accepts them.

    Args:
        node: The sim node (owns the subscription).
        topic: Command topic.
        kind: ``twist_stamped``, ``twist`` or ``auto``.
        timeout: A command older than this is dropped [s, sim time].
        now: The sim clock [s].
        qos: Subscription QoS (depth or profile).
    """

    def __init__(self, node: Node, topic: str, kind: str, timeout: float,
                 now: Callable[[], float], qos: Any = 10) -> None:
        require_choice(f'{topic} type', kind, ('auto', *CMD_TYPES))
        self._node = node
        self.topic = topic
        self.kind = kind
        self.timeout = timeout
        self._now = now
        self._qos = qos
        self._latest: tuple[float, float] | None = None
        self._received_at = -math.inf
        self.received = 0
        self.dropped_late = 0
        self.subscription = None
        if kind != 'auto':
            self._subscribe(kind)

    def _subscribe(self, kind: str) -> None:
        self.kind = kind
        self.subscription = self._node.create_subscription(
            CMD_TYPES[kind], self.topic, self._on_msg, self._qos)

    def discover(self) -> bool:
        """With ``auto``: subscribe with the type of the topic's publishers, once known.

        Returns:
            Whether the input is subscribed.
        """
        if self.subscription is not None:
            return True
        names = {info.topic_type for info in self._node.get_publishers_info_by_topic(
            self._node.resolve_topic_name(self.topic))}
        kinds = sorted(_TYPE_NAMES[n] for n in names if n in _TYPE_NAMES)
        if not kinds:
            return False
        if len(kinds) > 1:
            self._node.get_logger().warn(
                f'{self.topic}: publishers of both Twist and TwistStamped; taking '
                f'{kinds[-1]} (one topic carries one type)')
        self._subscribe(kinds[-1])
        self._node.get_logger().info(f'{self.topic}: subscribed as {kinds[-1]}')
        return True

    def _on_msg(self, msg: Twist | TwistStamped) -> None:
        now = self._now()
        if isinstance(msg, TwistStamped):
            stamp = to_nanoseconds(msg.header.stamp) * 1e-9
            if stamp > 0.0 and now - stamp > self.timeout:
                self.dropped_late += 1
                return
            twist = msg.twist
        else:
            twist = msg
        self.received += 1
        self._latest = (float(twist.linear.x), float(twist.angular.z))
        self._received_at = now

    def command(self, t: float) -> tuple[float, float] | None:
        """The command held at sim time ``t`` [s], None if none arrived or it is stale."""
        if self._latest is None or t - self._received_at > self.timeout:
            return None
        return self._latest


@dataclass
class RealtimeLag:
    """How far the sim's real-time loop fell behind its schedule (``SimNode._realtime_steps``).

    Attributes:
        late: Steps that started more than one period late.
        resets: Times the schedule was restarted (a step more than ``max_lag`` late).
        max_lag: Largest lateness of a step [s] (0 if no step was late).
    """

    late: int = 0
    resets: int = 0
    max_lag: float = 0.0


class ViewState:
    """What the live view draws at one instant, and the tracks so far.

    Args:
        world: Frame id of every marker.
        r: Safety radius [m].
        path_xy: Desired path, shape (N, 2) [m].
        trail_points: Longest track kept per body (older points are thinned out).
        path_every: The (static) path marker goes into every ``path_every``-th array only
            (it stays drawn in between: markers live until replaced).
    """

    def __init__(self, world: str, r: float, path_xy: np.ndarray,
                 trail_points: int = 500, path_every: int = 10) -> None:
        self.world = world
        self.r = float(r)
        self.path_xy = np.asarray(path_xy, dtype=float)
        self.path_marker_points = _points(self.path_xy)  # built once: points are costly
        self.trail_points = trail_points
        self.path_every = path_every
        self.robot_trail: list[tuple[float, float]] = []
        self.obstacle_trail: list[tuple[float, float]] = []
        self.collided = False
        self.published = 0

    def add(self, robot_xy: Sequence[float], obstacle_xy: Sequence[float]) -> None:
        """Append the current positions to the tracks (halving a track that grew too long)."""
        for trail, xy in ((self.robot_trail, robot_xy), (self.obstacle_trail, obstacle_xy)):
            trail.append((float(xy[0]), float(xy[1])))
            if len(trail) > self.trail_points:
                del trail[1:-1:2]


def path_points(trajectory: Any, duration: float, samples: int = 200) -> np.ndarray:
    """The desired path sampled at ``samples`` instants of [0, duration], shape (N, 2) [m]."""
    t = np.linspace(0.0, float(duration), max(int(samples), 2))
    return np.asarray(trajectory.position(t), dtype=float).reshape(len(t), 2)


def path_message(stamp: Any, world: str, path_xy: np.ndarray) -> Path:
    """nav_msgs/Path of the desired path; each pose faces along the path."""
    msg = Path()
    msg.header.stamp = stamp
    msg.header.frame_id = world
    deltas = np.diff(path_xy, axis=0, append=path_xy[-1:] + (path_xy[-1:] - path_xy[-2:-1]))
    for (x, y), (dx, dy) in zip(path_xy, deltas):
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        q = pose.pose.orientation
        q.x, q.y, q.z, q.w = quaternion_from_yaw(math.atan2(dy, dx) if dx or dy else 0.0)
        msg.poses.append(pose)
    return msg


def _marker(stamp: Any, world: str, ns: str, kind: int, rgba: tuple[float, ...],
            mid: int = 0) -> Marker:
    m = Marker()
    m.header.stamp = stamp
    m.header.frame_id = world
    m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    m.lifetime = DurationMsg(sec=0, nanosec=0)  # until replaced
    return m


def _points(xy: Sequence[Sequence[float]], z: float = 0.0) -> list[Point]:
    return [Point(x=float(x), y=float(y), z=z) for x, y in xy]


def _disc(stamp: Any, world: str, ns: str, xy: Sequence[float], radius: float,
          rgba: tuple[float, ...], mid: int = 0) -> Marker:
    m = _marker(stamp, world, ns, Marker.CYLINDER, rgba, mid)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = float(xy[0]), float(xy[1]), 0.05
    m.scale.x = m.scale.y = 2.0 * radius
    m.scale.z = 0.1
    return m


def view_markers(stamp: Any, view: ViewState, *, t: float, robot: Any, obstacle: Any,
                 target_xy: Sequence[float] | None, rho: float) -> MarkerArray:
    """The live view at one instant (see the module docstring for the namespaces).

    Args:
        stamp: builtin_interfaces/Time of every marker.
        view: Frame, safety radius, path and tracks.
        t: Sim time [s] (for the label).
        robot: Robot state (x, y, yaw).
        obstacle: Obstacle state (x, y, heading).
        target_xy: Virtual target now [m], or None.
        rho: True range [m] (colours the safety circle, fills the label).
    """
    w = view.world
    view.collided = view.collided or rho <= view.r
    hit = rho <= view.r
    out = MarkerArray()
    robot_xy, obstacle_xy = (robot.x, robot.y), (obstacle.x, obstacle.y)
    out.markers.append(_disc(stamp, w, 'robot', robot_xy, ROBOT_RADIUS, _BLUE))
    arrow = _marker(stamp, w, 'robot', Marker.ARROW, _ORANGE, 1)
    arrow.pose.position.x, arrow.pose.position.y, arrow.pose.position.z = (
        float(robot.x), float(robot.y), 0.12)
    q = arrow.pose.orientation
    q.x, q.y, q.z, q.w = quaternion_from_yaw(float(robot.yaw))
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.5, 0.08, 0.08  # length, shaft, head [m]
    out.markers.append(arrow)
    out.markers.append(_disc(stamp, w, 'obstacle', obstacle_xy, OBSTACLE_RADIUS, _GREY))
    circle = _marker(stamp, w, 'safety_radius', Marker.LINE_STRIP, _RED if hit else _GREEN)
    angles = np.linspace(0.0, 2.0 * math.pi, 73)
    circle.points = _points(np.column_stack([obstacle.x + view.r * np.cos(angles),
                                             obstacle.y + view.r * np.sin(angles)]), 0.02)
    circle.scale.x = 0.03  # line width [m]
    out.markers.append(circle)
    if view.published % view.path_every == 0:
        path = _marker(stamp, w, 'path', Marker.LINE_STRIP, _GREY)
        path.points = view.path_marker_points
        path.scale.x = 0.02
        out.markers.append(path)
    view.published += 1
    if target_xy is not None:
        target = _marker(stamp, w, 'target', Marker.SPHERE, _ORANGE)
        target.pose.position.x, target.pose.position.y = float(target_xy[0]), float(target_xy[1])
        target.scale.x = target.scale.y = target.scale.z = 0.1
        out.markers.append(target)
    for mid, (trail, rgba) in enumerate(((view.robot_trail, _BLUE),
                                         (view.obstacle_trail, _GREY))):
        if len(trail) >= 2:
            line = _marker(stamp, w, 'trail', Marker.LINE_STRIP, rgba[:3] + (0.5,), mid)
            line.points = _points(trail, 0.01)
            line.scale.x = 0.015
            out.markers.append(line)
    label = _marker(stamp, w, 'label', Marker.TEXT_VIEW_FACING, _RED if view.collided
                    else (0.1, 0.1, 0.1, 1.0))
    label.pose.position.x, label.pose.position.y = float(robot.x), float(robot.y) + 0.6
    label.pose.position.z = 0.5
    label.scale.z = 0.25  # text height [m]
    label.text = (f't = {t:.1f} s   rho = {rho:.2f} m'
                  + ('   COLLISION' if view.collided else ''))
    out.markers.append(label)
    return out
