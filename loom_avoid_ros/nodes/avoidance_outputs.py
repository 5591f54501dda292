"""The avoidance node's command outputs: cmd_vel, the debug topics, ~/state, and when to be quiet.

cmd_vel goes into a twist_mux input. A node that publishes zeros while it has nothing to do
holds that input and keeps every lower-priority input (Nav2, the platform's own ``cmd_vel``)
off the robot, so while the session holds the robot for a reason that is not a stop of a moving
robot -- disarmed, or the mission complete -- :class:`CommandOutputs` publishes
``idle_zero_commands`` zero commands (the robot brakes to rest) and then nothing, until the
hold ends. Stops (e-stop, stale inputs, no perception) keep publishing zeros every period: the
robot must not be handed to another input while it is unsafe. Lockstep (simulation) always
publishes: the sim waits for one command per instant.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import PointStamped, Twist, TwistStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile

from std_msgs.msg import (Bool, Float64, Float64MultiArray, MultiArrayDimension,
                          MultiArrayLayout, String)

from ..core.node_params import DEBUG_FIELDS
from ..core.session import Command, Hold
from .common import latched_qos, to_stamp
from .wire import float64_multiarray_bytes, twist_stamped_bytes

__all__ = ['IDLE_HOLDS', 'CommandOutputs']

IDLE_HOLDS = frozenset({Hold.DISARMED, Hold.MISSION_COMPLETE})
"""Holds during which the node goes quiet on cmd_vel after a burst of zeros."""


class CommandOutputs:
    """cmd_vel, ~/u_ca, ~/u_tr, ~/engaged (or one batched ~/debug) and the latched ~/state.

    Args:
        node: The avoidance node.
        qos: QoS of cmd_vel and the debug topics.
        stamped: Publish TwistStamped (else Twist).
        frame_id: header.frame_id of TwistStamped.
        idle_zero_commands: Zero commands sent at the start of an idle hold, then nothing.
        always: Publish every command regardless (lockstep).
        batched: One ~/debug Float64MultiArray (:data:`DEBUG_FIELDS`) per command instead of
            ~/u_ca, ~/u_tr and ~/engaged (the lockstep simulation: fewer messages per step).
    """

    def __init__(self, node: Node, qos: QoSProfile, *, stamped: bool, frame_id: str,
                 idle_zero_commands: int, always: bool, batched: bool = False) -> None:
        self._node = node
        self._stamped, self._frame = stamped, frame_id
        self._burst = int(idle_zero_commands)
        self._always = always
        self._idle = 0
        self.cmd = node.create_publisher(TwistStamped if stamped else Twist, 'cmd_vel', qos)
        self._batched = batched
        if batched:
            self._debug = node.create_publisher(Float64MultiArray, '~/debug', qos)
            self._layout = MultiArrayLayout(dim=[MultiArrayDimension(
                label=','.join(DEBUG_FIELDS), size=len(DEBUG_FIELDS), stride=len(DEBUG_FIELDS))])
        else:
            self._uca = node.create_publisher(Float64, '~/u_ca', qos)
            self._utr = node.create_publisher(Float64, '~/u_tr', qos)
            self._engaged = node.create_publisher(Bool, '~/engaged', qos)
            self._target = node.create_publisher(PointStamped, '~/target', qos)
        self._state = node.create_publisher(String, '~/state', latched_qos(1))
        self.state_text = ''
        self.sent = 0  # cmd_vel messages published

    @property
    def quiet(self) -> bool:
        """cmd_vel is silent now (an idle hold past its burst of zeros)."""
        return self._idle > self._burst

    def publish(self, now: float, cmd: Command) -> bool:
        """Publish one period's outputs at ``now`` [s]; return whether cmd_vel went out."""
        self._idle = self._idle + 1 if cmd.hold in IDLE_HOLDS and not self._always else 0
        sent = not self.quiet
        if sent:  # cmd_vel first: the debug topics are not in its path
            self._publish_cmd(now, cmd)
        if self._batched:
            tx, ty = cmd.target if cmd.target is not None else (math.nan, math.nan)
            values = (cmd.u_ca, cmd.u_tr, 1.0 if cmd.engaged else 0.0, tx, ty)
            self._debug.publish(float64_multiarray_bytes(self._layout.dim[0].label, values)
                                if self._always else  # lockstep: as bytes (nodes/wire.py)
                                Float64MultiArray(layout=self._layout, data=list(values)))
        else:
            self._uca.publish(Float64(data=cmd.u_ca))
            self._utr.publish(Float64(data=cmd.u_tr))
            self._engaged.publish(Bool(data=cmd.engaged))
        return sent

    def target(self, now: float, frame_id: str, xy: tuple[float, float]) -> None:
        """Publish the mission's virtual target ``xy`` [m] on ~/target (batched: in ~/debug)."""
        if self._batched:
            return
        point = PointStamped()
        point.header.stamp = to_stamp(now)
        point.header.frame_id = frame_id
        point.point.x, point.point.y = xy
        self._target.publish(point)

    def _publish_cmd(self, now: float, cmd: Command) -> None:
        if self._stamped and self._always:  # lockstep: the same message as bytes (wire.py)
            self.cmd.publish(twist_stamped_bytes(round(now * 1e9), self._frame, cmd.v,
                                                 cmd.omega))
            self.sent += 1
            return
        if self._stamped:
            msg = TwistStamped()
            msg.header.stamp = to_stamp(now)
            msg.header.frame_id = self._frame
            twist = msg.twist
        else:
            msg = twist = Twist()
        twist.linear.x, twist.angular.z = cmd.v, cmd.omega
        self.cmd.publish(msg)
        self.sent += 1

    def state(self, text: str) -> None:
        """Publish ``text`` on ~/state (and log it) when it changed."""
        if text == self.state_text:
            return
        self.state_text = text
        self._state.publish(String(data=text))
        # rclpy ties a severity to a call site: one call per severity
        if text.startswith('STOP'):
            self._node.get_logger().error(f'state: {text}')
        else:
            self._node.get_logger().info(f'state: {text}')
