"""The avoidance node's input callbacks beyond the single-obstacle stream (helpers).

Helpers of :mod:`.avoidance`: several obstacles' measurements, the mission path, the e-stop,
the two services and the run-time law parameters.

Several obstacles (``perception_input: multi``): the node subscribes ``perception/multi``
(sensor_msgs/JointState, :mod:`.multi_perception`: name = obstacle id, position = LOS angle
[rad], velocity = LOS rate [rad/s], effort = loom [1/s], one message per frame) instead of
``perception``. Each entry is checked by the session on its own (per-obstacle stamp order,
finite values, loom <= 0) and a message whose arrays disagree in length or repeat an id is
rejected whole. Every control step then hands the session the measurements new since the last
step (possibly none: the multi-obstacle rule's clock runs every step, as in ``simulate``).
Like ``perception``, the message carries no range or position: only what a camera measures.
"""

from __future__ import annotations

import math
from typing import Any

from nav_msgs.msg import Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

from ..core.node_params import LAW_PARAMETERS, law_from_parameters, law_update_error
from ..core.pairing import Rejection
from ..core.perception import Measurement
from .common import to_nanoseconds
from .multi_perception import measurements_from_message, message_error

__all__ = ['on_multi_perception', 'resolve_all', 'on_path', 'on_enable', 'on_arm', 'on_estop',
           'on_set_parameters', 'after_set_parameters']


def on_multi_perception(node: Any, msg: JointState) -> None:
    """A frame's measurements of several obstacles (``perception/multi``)."""
    node.received['perception'] += 1
    stamp_ns = to_nanoseconds(msg.header.stamp)
    error = message_error(msg)
    accepted: list[Measurement] = []
    if error is not None:
        node._rejects.reject('perception_malformed', error)
    else:
        for m in measurements_from_message(msg):
            rejection = node.session.check_measurement(m, node._check_clock())
            if rejection is not None:
                node._reject(rejection)
            else:
                accepted.append(m)
    if accepted:
        node._perception_events.add(node._now() if not node._lockstep else accepted[0].stamp)
    if node._lockstep:
        if accepted:
            node._lock.add_measurement(stamp_ns, tuple(accepted))
        node._lock.received(stamp_ns)  # a frame waits for its message, accepted or not
        node._run_lockstep()
    else:
        node._pending = (*(node._pending or ()), *accepted)


def resolve_all(node: Any, received: Any) -> list[Measurement]:
    """World-frame measurements of a step's received tuple (rejections counted and dropped)."""
    out = []
    for m in received or ():
        resolved = node.session.resolve(m)
        if isinstance(resolved, Rejection):
            node._reject(resolved)
        else:
            out.append(resolved)
    return out


def on_path(node: Any, msg: Path) -> None:
    """A mission path (``trajectory.type: path``)."""
    node.received['path'] += 1
    points = tuple((ps.pose.position.x, ps.pose.position.y) for ps in msg.poses)
    if len(points) < 2 or not all(math.isfinite(c) for p in points for c in p):
        node._rejects.reject('path_invalid', f'{len(points)} poses (need >= 2, finite)')
        return
    rejection = node.session.set_path(points, node._now(), msg.header.frame_id)
    if rejection is not None:
        node.get_logger().error(f'mission path rejected ({rejection.reason}): '
                                f'{rejection.detail}')
        node._reject(rejection)
        return
    node.get_logger().info(f'mission path with {len(points)} poses received '
                           f'(frame {msg.header.frame_id!r})')


def on_enable(node: Any, request: SetBool.Request, response: SetBool.Response
              ) -> SetBool.Response:
    """``~/enable``: false -> tracking only."""
    node._enabled = bool(request.data)
    response.success = True
    response.message = f'avoidance {"enabled" if node._enabled else "disabled"}'
    node.get_logger().info(response.message)
    return response


def on_arm(node: Any, request: SetBool.Request, response: SetBool.Response
           ) -> SetBool.Response:
    """``~/arm``: motion allowed or not."""
    node.received['arm'] += 1
    node.session.armed = bool(request.data)
    response.success = True
    response.message = 'armed: motion allowed' if request.data else 'disarmed: no motion'
    node.get_logger().warn(response.message)
    return response


def on_estop(node: Any, msg: Bool) -> None:
    """``estop``: true forces zero velocity."""
    node.received['estop'] += 1
    if msg.data != node._estop:
        node.get_logger().warn(f'e-stop {"asserted" if msg.data else "released"}')
    node._estop = bool(msg.data)


def _current_law(node: Any) -> dict[str, Any]:
    return {name: node.get_parameter(name).value for name in LAW_PARAMETERS}


def on_set_parameters(node: Any, changes: list[Parameter]) -> SetParametersResult:
    """Refuse law parameters that are invalid or (unless allowed) unproven."""
    reason = law_update_error({**_current_law(node), **{c.name: c.value for c in changes}},
                              node._allow_unproven)
    return SetParametersResult(successful=reason is None, reason=reason or '')


def after_set_parameters(node: Any, changes: list[Parameter]) -> None:
    """Apply accepted law parameters to the session's control loop."""
    if any(change.name in LAW_PARAMETERS for change in changes):
        loop = node.session.loop
        loop.params, loop.controller, loop.tracking = law_from_parameters(_current_law(node))
        node._unproven = loop.params.violations()
        node.get_logger().info('law parameters updated: '
                               + ', '.join(f'{c.name}={c.value}' for c in changes))
