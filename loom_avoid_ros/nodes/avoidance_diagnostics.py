"""What the avoidance node reports about itself: diagnostic statuses, RViz markers, mode texts.

diagnostics (diagnostic_msgs/DiagnosticArray, every ``diagnostics_period``; a relative topic, so
``/<namespace>/diagnostics`` where Clearpath's aggregator listens; ``hardware_id`` from the
parameter, default the namespace): perception age and rate, control mode, saturation share and
loop jitter, the theorem's conditions for the active gains, odometry age, rejected inputs, the
e-stop input (publishers connected) and arming / mission state.

~/markers (visualization_msgs/MarkerArray, ``marker_rate``): LOS ray (a bearing: its length is
not a range), heading, safety radius r and the mode, for RViz/Foxglove.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray

from ..core.controller import Mode
from ..core.monitor import Level, LoopStats
from ..core.session import AvoidanceSession, Command, Hold, OdometrySample
from .common import to_stamp

if TYPE_CHECKING:
    from .avoidance import AvoidanceNode

__all__ = ['MODE_TEXT', 'HOLD_TEXT', 'state_text', 'hardware_id', 'status', 'diagnostics',
           'markers']

MODE_TEXT = {
    Mode.WAITING: 'waiting: no odometry or no mission trajectory',
    Mode.TRACKING: 'tracking: no approaching obstacle perceived',
    Mode.AVOIDING: 'avoiding: u = u_tr + u_ca',
    Mode.STOP_STALE_PERCEPTION: 'STOP: engaged and perception is stale',
    Mode.STOP_STALE_ODOMETRY: 'STOP: odometry is stale',
    Mode.STOP_ESTOP: 'STOP: e-stop asserted',
    Mode.TRACKING_AVOIDANCE_DISABLED: 'tracking only: avoidance disabled by service',
    Mode.STOP_INVALID_INPUT: 'STOP: non-finite command suppressed',
}
"""The ~/state text of each mode."""

HOLD_TEXT = {
    Hold.DISARMED: 'disarmed: no motion until armed (~/arm)',
    Hold.MISSION_COMPLETE: 'mission complete: at the end of the mission, stopped',
    Hold.NO_PERCEPTION: 'STOP: no perception (perception_required)',
}
"""The ~/state text of each session hold."""


def state_text(cmd: Command, session: AvoidanceSession) -> str:
    """The ~/state text of a command."""
    if cmd.hold is not Hold.NONE:
        return HOLD_TEXT[cmd.hold]
    if cmd.mode is Mode.WAITING:
        return 'waiting for odometry' if session.odometry is None else 'no mission trajectory'
    return 'non-finite command suppressed' if cmd.suppressed else MODE_TEXT[cmd.mode]


def hardware_id(node: Any, p: Mapping[str, Any]) -> str:
    """The diagnostics hardware_id: the ``hardware_id`` parameter, or the node's namespace."""
    return p['hardware_id'] or node.get_namespace()


def status(node: Any, name: str, level: int, message: str, **values: Any) -> DiagnosticStatus:
    """One DiagnosticStatus named ``<node>: <name>`` with the node's ``hardware_id``."""
    return DiagnosticStatus(
        level=bytes([level]), name=f'{node.get_name()}: {name}', message=message,
        hardware_id=node.hardware_id,
        values=[KeyValue(key=k, value=f'{v:.4g}' if isinstance(v, float) else str(v))
                for k, v in values.items()])



def diagnostics(node: AvoidanceNode, now: float) -> list[DiagnosticStatus]:
    """The node's health at ``now`` [s] as diagnostic statuses."""
    session = node.session
    ctl = session.loop.controller
    engaged = bool(session.loop.state.engaged)
    age = now - node.session.last_measurement_stamp
    rate = node._perception_events.rate(now)
    if session.perception_required and age > ctl.perception_timeout:
        perception = (Level.ERROR, 'no perception for perception_timeout (perception_required)'
                      if math.isinf(age) else f'perception is stale ({age:.2f} s old; '
                      'perception_required)')
    elif engaged and age > ctl.perception_timeout:
        perception = (Level.ERROR, f'engaged and perception is stale ({age:.2f} s old)')
    elif math.isinf(age):
        perception = (Level.OK, 'no obstacle perceived yet')
    else:
        perception = (Level.OK, f'last measurement {age:.2f} s ago, {rate:.1f} Hz')
    stats = LoopStats.of(node._control_events, now, node.dt)
    saturated = node._control_events.flagged_fraction(now)
    mode = int(node.last.mode)
    text = node._out.state_text
    if text.startswith('STOP'):
        control = (Level.ERROR, text)
    elif saturated > 0.5:
        control = (Level.WARN, f'turn rate saturated {100 * saturated:.0f} % of the time')
    elif not node._lockstep and math.isfinite(stats.jitter_max) \
            and stats.jitter_max > 0.5 * node.dt:
        control = (Level.WARN, f'control loop jitter {1e3 * stats.jitter_max:.1f} ms')
    else:
        control = (Level.OK, text)
    gains = ((Level.WARN, 'unproven gains: ' + '; '.join(node._unproven))
             if node._unproven else (Level.OK, "the theorem's sufficient conditions hold"))
    odom = session.odometry
    odom_age = now - odom.stamp if odom is not None else math.inf
    odometry = ((Level.ERROR, f'odometry stale ({odom_age:.2f} s old)')
                if odom_age > ctl.odometry_timeout else (Level.OK, 'odometry fresh'))
    rejects = node._rejects
    total = rejects.total
    new = total - node._rejected_reported
    node._rejected_reported = total
    inputs = ((Level.WARN, f'{new} input(s) rejected since the last report')
              if new else (Level.OK, 'no rejected inputs'))
    publishers = node.estop_publishers
    if node._estop:
        estop = (Level.ERROR, 'e-stop asserted')
    elif publishers == 0 and node._estop_required:
        estop = (Level.WARN, 'no e-stop publisher connected (remap estop to the platform '
                             'e-stop, e.g. platform/emergency_stop)')
    else:
        estop = (Level.OK, f'{publishers} e-stop publisher(s) connected')
    hold = node.last.hold
    mission = ((Level.OK, 'mission complete') if session.complete
               else (Level.OK, 'disarmed') if not session.armed
               else (Level.OK, 'armed'))
    return [
        status(node, 'perception', *perception, age=age, rate=rate, engaged=engaged,
               **({'acting_on': session.loop.acting_on or '',
                   'switches': session.loop.switches} if node._multi_input else {})),
        status(node, 'control', *control, mode=mode, engaged=engaged,
                saturated_fraction=saturated, rate=stats.rate, period_mean=stats.period_mean,
                jitter_max=stats.jitter_max),
        status(node, 'gains', *gains, **{c.name: f'{c.value:.6g} {c.relation} {c.bound:.6g}'
                                          for c in session.loop.params.conditions()}),
        status(node, 'odometry', *odometry, age=odom_age),
        status(node, 'inputs', *inputs, **rejects.counts),
        status(node, 'estop', *estop, publishers=publishers, asserted=node._estop),
        status(node, 'mission', *mission, armed=session.armed, complete=session.complete,
                hold=hold.value, mission_time=(session.mission_time(now)
                                               if session.origin is not None else 0.0),
                paused=session.paused),
    ]


def markers(node: AvoidanceNode, now: float, odom: OdometrySample, cmd: Command) -> MarkerArray:
    """LOS ray, heading, safety radius and mode label at the robot's odometry pose."""
    stamp, frame = to_stamp(now), node.session.frames[0]
    engaged = cmd.engaged
    loop = node.session.loop

    def marker(mid: int, kind: int, rgba: tuple[float, float, float, float]) -> Marker:
        m = Marker()
        m.header.stamp, m.header.frame_id = stamp, frame
        m.ns, m.id, m.type, m.action = 'loom_avoid_ros', mid, kind, Marker.ADD
        m.color.r, m.color.g, m.color.b, m.color.a = rgba
        m.lifetime.nanosec = 500_000_000
        m.pose.orientation.w = 1.0
        return m

    origin = Point(x=odom.x, y=odom.y, z=0.1)
    fresh = now - node.session.last_measurement_stamp <= loop.controller.perception_timeout
    los = marker(0, Marker.ARROW, (1.0, 0.1, 0.1, 0.9) if engaged else (1.0, 0.8, 0.1, 0.7))
    if fresh:
        lam = float(loop.state.los)
        length = node._los_length
        los.points = [origin, Point(x=odom.x + length * math.cos(lam),
                                    y=odom.y + length * math.sin(lam), z=0.1)]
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
    radius.scale.x = radius.scale.y = 2.0 * loop.params.r
    radius.scale.z = 0.02
    label = marker(3, Marker.TEXT_VIEW_FACING, (1.0, 1.0, 1.0, 0.9))
    label.pose.position = Point(x=odom.x, y=odom.y, z=0.6)
    label.scale.z = 0.15
    loom = float(loop.state.loom)
    ttc = f', TTC {-1.0 / loom:.1f} s' if fresh and loom < 0 else ''
    label.text = ('AVOIDING' if engaged else node._out.state_text.split(':')[0]) + ttc
    return MarkerArray(markers=[los, heading, radius, label])
