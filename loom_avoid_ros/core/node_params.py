"""One declarative parameter table per node, and the mission's ``trajectory.*`` schema.

The nodes declare their ROS parameters (with descriptors) from these tables, ``bag evaluate``
reads a bag's parameters back with the same names and defaults, and the launcher writes them:
one owner per schema. Also the two conventions that used to be spelled out in several places:
the mission parameters (:func:`mission_from_parameters`, :func:`mission_parameters`) and
"``max_range`` 0 means unlimited" (:func:`max_range_from_parameter`,
:func:`max_range_parameter`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .config import split_parameters
from .controller import ControllerConfig
from .errors import ParameterError
from .multi_threat import SelectionConfig, SelectionRule
from .pairing import PAIRINGS
from .params import AvoidanceParams
from .perception import PerceptionConfig
from .session import AvoidanceSession, PathMission
from .tracking import PolynomialTrajectory, TrackingGains, Trajectory, WaypointTrajectory

__all__ = ['ParamSpec', 'AVOIDANCE', 'DEBUG_TOPICS', 'DEBUG_FIELDS', 'PERCEPTION_EMULATOR',
           'LAW_PARAMETERS',
           'CAMERA_PARAMETERS', 'MISSION_TYPES', 'TRACKER_INPUT_TYPES', 'defaults',
           'mission_from_parameters', 'mission_parameters', 'max_range_from_parameter',
           'max_range_parameter', 'law_from_parameters', 'law_update_error',
           'session_from_parameters', 'PERCEPTION_INPUTS', 'MULTI_PERCEPTION_TOPIC',
           'obstacle_trackers', 'perception_output', 'obstacle_pose_topics',
           'selection_from_parameters', 'selection_parameters']


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter.

    Attributes:
        name: Parameter name (``trajectory.cx``: the nested ``trajectory: {cx: ...}``).
        default: Default value; its type is the parameter's type (bool, int, float, str or a
            list of floats).
        description: What it means, with its unit.
        low: Inclusive lower bound of a number, None: unbounded.
        high: Inclusive upper bound.
        read_only: Fixed once the node runs.
        choices: Allowed values of a string parameter (empty: any).
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = True
    choices: tuple[str, ...] = ()

    @property
    def integer(self) -> bool:
        """An integer parameter (its range is an integer range)."""
        return isinstance(self.default, int) and not isinstance(self.default, bool)

    def check_choice(self, value: Any) -> None:
        """Raises ParameterError when ``value`` is not one of :attr:`choices`."""
        if self.choices and value not in self.choices:
            raise ParameterError(self.name, f'{value!r} is not one of {", ".join(self.choices)}')


def _law() -> tuple[ParamSpec, ...]:
    out = [ParamSpec(name, spec['default'], f'{spec["description"]} [{spec["unit"]}] '
                     f'(paper: {spec["default"]:g})', spec['low'], spec['high'], False)
           for name, spec in AvoidanceParams.field_specs().items()]
    c, g = ControllerConfig(), TrackingGains()
    out += [
        ParamSpec('engagement', c.engagement.value, 'when u_ca is applied: always | approaching '
                  '| conflict | hysteresis | threat', read_only=False),
        ParamSpec('engage_ttc', c.engage_ttc, 'hysteresis: engage at time-to-collision <= '
                  'this [s]', 0.01, 1e6, False),
        ParamSpec('release_ttc', c.release_ttc, 'hysteresis: release at time-to-collision > '
                  'this [s] (inf: once receding)', 0.01, math.inf, False),
        ParamSpec('release_hold', c.release_hold, 'release only after the release condition '
                  'held this long [s]', 0.0, 60.0, False),
        ParamSpec('side_rule', c.side_rule.value, 'alpha_0 side: raw (as printed) | hold '
                  '(kept through psi = lambda) | escape', read_only=False),
        ParamSpec('side_fade', c.side_fade, 'hold: band below |psi - lambda| = pi where '
                  'alpha_0 fades to 0 [rad]', 0.0, math.pi / 2, False),
        ParamSpec('speed_policy', c.speed_policy.value, 'speed while engaged: tracking (paper) '
                  '| max (V_r,max) | adaptive | widen', read_only=False),
        ParamSpec('turn_rate_limit', c.turn_rate_limit, '|u| saturation, the robot turn-rate '
                  'limit [rad/s]', 1e-3, 100.0, False),
        ParamSpec('perception_timeout', c.perception_timeout, 'engaged and no perception this '
                  'long -> stop [s]', 1e-3, 60.0, False),
        ParamSpec('odometry_timeout', c.odometry_timeout, 'no odometry this long -> stop [s]',
                  1e-3, 60.0, False),
    ]
    # the threat controller's fields (core.controller.ControllerConfig documents each)
    threat = {
        'threat_miss': ('threat: engage below this slowest-obstacle miss [m]', 1e-3, 100.0),
        'threat_ttc': ('threat: engage below this smallest TTC of the pass [s]', 1e-3, 100.0),
        'release_margin': ('threat: release above the engage thresholds times this', 1.0,
                           100.0),
        'side_rate': ('escape: |LOS rate| from which the miss is widened [rad/s]', 1e-6, 10.0),
        'side_angle': ('escape: |sin(psi - lambda)| from which it passes behind', 0.0, 1.0),
        'side_flip_rate': ('escape: re-choose the side when the LOS rate opposes it faster '
                           '[rad/s]', 1e-6, math.inf),
        'escape_angle': ('escape: heading beyond perpendicular to the LOS [rad]', 0.0,
                         math.pi / 2),
        'escape_gain': ('escape: turn rate per heading error [1/s]', 1e-3, 100.0),
        'threat_filter': ('threat: low-pass time constant of loom and LOS rate [s]', 0.0, 10.0),
        'engage_hold': ('threat: engage only after the condition held this long [s]', 0.0,
                        10.0),
        'escape_cone': ('escape: band short of the escape heading that keeps tracking [rad]',
                        0.0, math.pi),
        'rear_angle': ('escape: an obstacle behind is left at this angle off straight away '
                       '[rad]', 0.0, math.pi / 2),
        'side_memory': ('escape: a re-engagement this soon after a release keeps the side '
                        '[s]', 0.0, 60.0),
    }
    out += [ParamSpec(name, float(getattr(c, name)), text, low, high, False)
            for name, (text, low, high) in threat.items()]
    out += [
        ParamSpec('k_heading', g.k_heading, 'tracking gain: u_tr = -k_heading sin(psi_e) '
                  '[rad/s]', 1e-3, 100.0, False),
        ParamSpec('k_speed', g.k_speed, 'tracking gain: V_r = k_speed D cos(psi_e) [1/s]', 1e-3,
                  100.0, False),
    ]
    return tuple(out)


MISSION_TYPES = ('polynomial', 'line', 'waypoints', 'path', 'none')
"""Values of ``trajectory.type``."""

_MISSION = (
    ParamSpec('trajectory.type', 'none', 'mission: polynomial | line | waypoints | path '
              '(nav_msgs/Path on mission/path) | none (hold position: zero command)',
              choices=MISSION_TYPES),
    ParamSpec('trajectory.cx', [0.0], 'polynomial: x(t) coefficients, ascending'),
    ParamSpec('trajectory.cy', [0.0], 'polynomial: y(t) coefficients, ascending'),
    ParamSpec('trajectory.t_end', 1.0, 'polynomial: end time [s]', 1e-3, 1e6),
    ParamSpec('trajectory.points', [0.0, 0.0, 1.0, 0.0], 'line / waypoints: flat list x0, y0, '
              'x1, y1, ... [m]'),
    ParamSpec('trajectory.speed', 0.3, 'line / waypoints / path: target speed [m/s]', 1e-3,
              100.0),
    ParamSpec('trajectory.start_time', 0.0, 'mission time at which the target starts moving '
              '[s]; mission time 0 is the first odometry message', 0.0, 1e6),
)

PERCEPTION_INPUTS = ('single', 'multi')
"""Values of the avoidance node's ``perception_input`` (and, with ``auto``, of the emulator's
``perception_output``)."""

MULTI_PERCEPTION_TOPIC = 'perception/multi'
"""The multi-obstacle measurement topic (sensor_msgs/JointState, one message per frame)."""

DEBUG_TOPICS = ('separate', 'batched')
"""Values of the avoidance node's ``debug_topics``."""

DEBUG_FIELDS = ('u_ca', 'u_tr', 'engaged', 'target_x', 'target_y')
"""The values of one ``~/debug`` message (batched debug topics), in order."""

_AVOIDANCE_NODE = (
    ParamSpec('allow_unproven_gains', False, "run even if the gains violate the theorem's "
              'sufficient conditions (warns once)'),
    ParamSpec('control_rate', 50.0, 'command rate [Hz]', 1.0, 1000.0),
    ParamSpec('cmd_vel_type', 'twist_stamped', 'twist_stamped (Jazzy Jackal) or twist',
              choices=('twist_stamped', 'twist')),
    ParamSpec('cmd_frame_id', 'base_link', 'header.frame_id of TwistStamped commands'),
    ParamSpec('lockstep', False, 'simulation: compute one command per odometry + perception '
              'frame of equal stamp instead of on a timer'),
    ParamSpec('debug_topics', 'separate', 'separate: ~/u_ca, ~/u_tr (Float64), ~/engaged '
              '(Bool) and ~/target (PointStamped) every step; batched: one ~/debug '
              '(Float64MultiArray: u_ca, u_tr, engaged, target_x, target_y) instead (the '
              'lockstep simulation: 3 messages per step fewer)', choices=DEBUG_TOPICS),
    ParamSpec('input_qos', 'sensor_data', 'perception and odometry subscription QoS: '
              'sensor_data or reliable', choices=('sensor_data', 'reliable')),
    ParamSpec('diagnostics_period', 1.0, 'period of diagnostics (relative topic: '
              '<namespace>/diagnostics) [s]; 0 disables', 0.0, 60.0),
    ParamSpec('marker_rate', 10.0, 'rate of avoidance/markers [Hz]; 0 disables', 0.0, 100.0),
    ParamSpec('marker_los_length', 2.0, 'drawn length of the LOS ray [m] (the node does not '
              'know the range)', 0.1, 100.0),
    ParamSpec('max_future_stamp', 0.5, 'inputs stamped more than this ahead of the node clock '
              'are rejected [s] (clock skew; a future stamp would never turn stale)', 0.0,
              3600.0),
    ParamSpec('accel_time_constant', 0.0, 'low-pass time constant of the acceleration '
              'differentiated from odometry speeds [s]; 0: raw difference (noise-free '
              'simulation); noisy wheel odometry wants ~0.1', 0.0, 10.0),
    ParamSpec('accel_min_dt', 0.005, 'odometry samples closer than this are not '
              'differentiated [s]', 0.0, 1.0),
    ParamSpec('start_armed', True, 'armed at start (motion allowed); a robot config starts '
              'disarmed and is armed with the ~/arm service (std_srvs/SetBool)'),
    ParamSpec('perception_required', False, 'a continuous perception stream is expected '
              '(trackers): no perception for perception_timeout stops the robot, engaged or '
              'not, and diagnostics report ERROR'),
    ParamSpec('stop_at_goal', False, 'stop once the target is at the end of the mission and '
              'the robot within goal_tolerance of it (mission complete, until a new mission)'),
    ParamSpec('goal_tolerance', 0.3, 'stop_at_goal: distance to the end of the mission [m]',
              0.01, 100.0),
    ParamSpec('freeze_mission_clock', True, 'mission time stands still while the robot is '
              'stopped (e-stop, stale input, disarmed): on release the target is where it was'),
    ParamSpec('estop_required', False, 'diagnostics WARN while no e-stop publisher is '
              'connected (a robot config)'),
    ParamSpec('idle_zero_commands', 10, 'while disarmed or mission complete: publish this many '
              'zero commands, then nothing (twist_mux hands over to other inputs)', 0, 10000),
    ParamSpec('hardware_id', '', "diagnostics hardware_id; '' means the node's namespace"),
    ParamSpec('tracker_child_frame', '', "with world-frame perception: the robot tracker's "
              "child_frame_id; a perception frame that matches the odometry frame only by name "
              "(another child frame) is refused; '' unknown"),
    ParamSpec('shared_frame', False, "the trackers' world frame and the odometry frame are "
              'declared one frame (a name match in a robot frame name is then accepted)'),
    ParamSpec('perception_input', 'single', 'single: one obstacle, geometry_msgs/Vector3Stamped '
              'on perception; multi: several obstacles, sensor_msgs/JointState on '
              'perception/multi (name = obstacle id, position = LOS angle [rad], velocity = '
              'LOS rate [rad/s], effort = loom [1/s]; one message per frame)',
              choices=PERCEPTION_INPUTS),
)

def _selection() -> tuple[ParamSpec, ...]:
    """The multi-obstacle rule (:class:`~.multi_threat.SelectionConfig`; no effect with one)."""
    c = SelectionConfig()
    return (
        ParamSpec('selection.rule', c.rule.value, 'several obstacles: which one the controller '
                  'acts on: hold (most threatening, switched with a margin and a dwell) | greedy '
                  '(most threatening every step) | loom (most negative loom every step)',
                  choices=tuple(r.value for r in SelectionRule)),
        ParamSpec('selection.switch_margin', c.switch_margin, 'hold: a challenger of the same '
                  'threat class must have its closest approach this much earlier [s]', 0.0,
                  1e6),
        ParamSpec('selection.switch_dwell', c.switch_dwell, 'hold: and be so this long before '
                  'the switch [s]', 0.0, 1e6),
        ParamSpec('selection.reselect_side', c.reselect_side, 'on a switch, re-choose the '
                  'escape side when the new obstacle needs the other one'),
        ParamSpec('selection.combine_escape', c.combine_escape, 'escape side rule: the heading '
                  'turned to also respects every other obstacle whose engage condition holds'),
    )


_SELECTION = _selection()

AVOIDANCE: tuple[ParamSpec, ...] = _law() + _AVOIDANCE_NODE + _MISSION + _SELECTION
"""The avoidance node's parameters: law, controller and tracker (settable at run time), node
options and the mission (read-only)."""

LAW_PARAMETERS = tuple(s.name for s in AVOIDANCE if not s.read_only)
"""Names of the parameters that define the law, the controller layer and the tracker."""

_CAMERA_TEXT = {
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
def max_range_from_parameter(value: float) -> float:
    """The camera's detection range [m] from the ``max_range`` parameter: 0 means unlimited."""
    return math.inf if float(value) == 0.0 else float(value)


def max_range_parameter(max_range: float) -> float:
    """The ``max_range`` parameter for a detection range [m]: unlimited is written as 0."""
    return 0.0 if math.isinf(max_range) else float(max_range)


_CAMERA = tuple(ParamSpec(name, max_range_parameter(getattr(PerceptionConfig(), name))
                          if name == 'max_range' else float(getattr(PerceptionConfig(), name)),
                          text, low, high) for name, (text, low, high) in _CAMERA_TEXT.items())
CAMERA_PARAMETERS = tuple(s.name for s in _CAMERA)
"""Names of the camera model's parameters (the fields of PerceptionConfig)."""

TRACKER_INPUT_TYPES = ('odometry', 'pose', 'pose_with_covariance')
"""Values of the emulator's ``*_input_type`` (nav_msgs/Odometry, geometry_msgs/PoseStamped,
geometry_msgs/PoseWithCovarianceStamped)."""

PERCEPTION_EMULATOR: tuple[ParamSpec, ...] = (
    ParamSpec('robot_input_type', 'odometry', 'message type of robot/pose: odometry, pose, '
              'pose_with_covariance', choices=TRACKER_INPUT_TYPES),
    ParamSpec('obstacle_input_type', 'odometry', 'message type of obstacle/pose: odometry, '
              'pose, pose_with_covariance', choices=TRACKER_INPUT_TYPES),
    ParamSpec('tracker_qos', 'sensor_data', 'tracker subscription QoS: sensor_data (best '
              'effort, takes any driver) or reliable (lockstep simulation)',
              choices=('sensor_data', 'reliable')),
    ParamSpec('pairing', 'latest', 'latest: each robot pose pairs with the newest obstacle pose '
              'within max_pair_age, extrapolated to the robot stamp; exact: only poses with '
              'equal stamps pair (sources stamped together, the simulator)',
              choices=PAIRINGS),
    ParamSpec('max_pair_age', 0.1, 'latest pairing: largest stamp difference of a pair [s]',
              0.0, 10.0),
    ParamSpec('velocity_time_constant', 0.1, 'low-pass time constant of velocities estimated '
              'from poses [s]', 0.0, 10.0),
    ParamSpec('los_frame', 'world', "frame of the published LOS angle: world (the trackers' "
              "frame, the paper's lambda) or body (bearing relative to the robot heading, "
              'frame body_frame_id)', choices=('world', 'body')),
    ParamSpec('body_frame_id', 'base_link', 'frame_id of body-frame measurements'),
    ParamSpec('lockstep', False, 'simulation: outputs are transient-local, so a late-matched '
              'subscriber still gets every frame'),
    ParamSpec('seed', 0, 'seed of the noise and dropout streams', 0, 2**31 - 1),
    ParamSpec('diagnostics_period', 1.0, 'period of diagnostics (input and output rates, '
              'pairing rejections) [s]; 0 disables', 0.0, 60.0),
    ParamSpec('hardware_id', '', "diagnostics hardware_id; '' means the node's namespace"),
    ParamSpec('tilt_limit', 30.0, 'tracker poses tilted more than this warn (not z-up, or not '
              'mounted flat) [deg]', 1.0, 180.0),
    ParamSpec('obstacle_ids', ['obstacle'], 'stable id of each tracked obstacle, one per entry '
              'of obstacle_topics (the name[] of the multi-obstacle message); distinct, '
              'non-empty'),
    ParamSpec('obstacle_topics', ['obstacle/pose'], "tracker topic of each obstacle, in "
              "obstacle_ids' order (all of type obstacle_input_type)"),
    ParamSpec('perception_output', 'auto', 'single: geometry_msgs/Vector3Stamped on perception '
              '(one obstacle only); multi: sensor_msgs/JointState on perception/multi (one '
              'message per frame: name = obstacle id, position = LOS angle [rad], velocity = '
              'LOS rate [rad/s], effort = loom [1/s]; obstacles not detected in the frame are '
              'omitted); auto: single for one obstacle, multi for several',
              choices=('auto', *PERCEPTION_INPUTS)),
    ParamSpec('value_topics', True, 'also publish perception/los, perception/los_rate and '
              'perception/loom (Float64, for plotting; the same values as perception); the '
              'lockstep simulation turns them off (3 of its messages per step)'),
) + _CAMERA
"""The perception emulator's parameters (all read-only)."""


def obstacle_trackers(ids: Any, topics: Any) -> tuple[tuple[str, str], ...]:
    """(id, topic) of each tracked obstacle from ``obstacle_ids`` and ``obstacle_topics``.

    Raises:
        ParameterError: The lists differ in length, are empty, or an id is empty or repeated
            (a topic repeated too).
    """
    ids, topics = [str(i) for i in ids], [str(t) for t in topics]
    if not ids:
        raise ParameterError('obstacle_ids', 'needs at least one obstacle')
    if len(ids) != len(topics):
        raise ParameterError('obstacle_topics', f'{len(topics)} topic(s) for {len(ids)} '
                             f'obstacle id(s) {ids}: give one topic per id')
    for name, values in (('obstacle_ids', ids), ('obstacle_topics', topics)):
        if any(not v.strip() for v in values):
            raise ParameterError(name, f'empty entry in {values}')
        repeated = sorted({v for v in values if values.count(v) > 1})
        if repeated:
            raise ParameterError(name, f'{", ".join(repeated)} appears more than once: '
                                 'every obstacle needs its own id and tracker topic')
    return tuple(zip(ids, topics))


def obstacle_pose_topics(names: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """The sim's tracker topic of each obstacle.

    ``obstacle/pose`` for a single obstacle, ``obstacles/<name>/pose`` for each of several.
    """
    names = tuple(names)
    if len(names) == 1:
        return ('obstacle/pose',)
    return tuple(f'obstacles/{name}/pose' for name in names)


def perception_output(value: str, count: int) -> str:
    """``single`` or ``multi`` for the emulator's ``perception_output`` and ``count`` obstacles.

    Raises:
        ParameterError: ``single`` with more than one obstacle.
    """
    if value == 'auto':
        return 'single' if count == 1 else 'multi'
    if value == 'single' and count != 1:
        raise ParameterError('perception_output', f'single (Vector3Stamped) carries one '
                             f'obstacle, {count} are configured: use multi or auto')
    return value


def defaults(table: tuple[ParamSpec, ...]) -> dict[str, Any]:
    """Name -> default of a table."""
    return {s.name: s.default for s in table}


def mission_from_parameters(values: Mapping[str, Any]) -> Trajectory | PathMission | None:
    """The mission of ``trajectory.*`` values (missing ones take the table's defaults).

    Returns:
        A trajectory, a :class:`PathMission` (``path``: the mission arrives on a topic) or
        None (``none``: hold position).

    Raises:
        ParameterError: An unknown type or bad values (named by parameter).
    """
    v = {**defaults(_MISSION), **{k: x for k, x in values.items() if k.startswith('trajectory.')}}
    kind = v['trajectory.type']
    try:
        if kind == 'polynomial':
            return PolynomialTrajectory(tuple(v['trajectory.cx']), tuple(v['trajectory.cy']),
                                        float(v['trajectory.t_end']))
        if kind in ('line', 'waypoints'):
            points = list(v['trajectory.points'])
            if len(points) % 2 or len(points) < 4:
                raise ParameterError('trajectory.points',
                                     'needs an even number of values, at least 4')
            return WaypointTrajectory(tuple(zip(points[0::2], points[1::2])),
                                      float(v['trajectory.speed']),
                                      float(v['trajectory.start_time']))
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ParameterError):
            raise
        raise ParameterError('trajectory', str(exc)) from None
    if kind == 'path':
        return PathMission(float(v['trajectory.speed']))
    if kind == 'none':
        return None
    raise ParameterError('trajectory.type', f'{kind!r} is not polynomial, line, waypoints, path '
                                            'or none')


def mission_parameters(mission: Trajectory | PathMission | None) -> dict[str, Any]:
    """The nested ``trajectory`` parameters of a mission (inverse of mission_from_parameters).

    Raises:
        ParameterError: A trajectory type the node cannot take as parameters.
    """
    if mission is None:
        return {'type': 'none'}
    if isinstance(mission, PathMission):
        return {'type': 'path', 'speed': float(mission.speed)}
    if isinstance(mission, PolynomialTrajectory):
        return {'type': 'polynomial', 'cx': [float(c) for c in mission.cx],
                'cy': [float(c) for c in mission.cy], 't_end': float(mission.t_end)}
    if isinstance(mission, WaypointTrajectory):
        return {'type': 'waypoints', 'points': [float(c) for p in mission.points for c in p],
                'speed': float(mission.speed), 'start_time': float(mission.start_time)}
    raise ParameterError('trajectory', f'type {type(mission).__name__} cannot be given to the '
                                       'avoidance node as parameters')


def law_from_parameters(values: Mapping[str, Any], source: str = 'avoidance parameters'
                        ) -> tuple[AvoidanceParams, ControllerConfig, TrackingGains]:
    """The law, controller tuning and tracking gains of the :data:`LAW_PARAMETERS` in ``values``.

    Raises:
        ParameterError: A bad value (named by parameter and ``source``).
    """
    params, controller, tracking, _ = split_parameters(
        {k: values[k] for k in LAW_PARAMETERS if k in values}, source)
    return params, controller, tracking


def law_update_error(values: Mapping[str, Any], allow_unproven: bool) -> str | None:
    """Why law parameters ``values`` must be refused at run time, or None (accepted).

    Refused: a bad value, or gains that violate the theorem's sufficient conditions unless
    ``allow_unproven``.
    """
    try:
        params, _, _ = law_from_parameters(values)
    except (ParameterError, TypeError) as exc:
        return str(exc)
    violations = params.violations()
    if violations and not allow_unproven:
        return "rejected: violates the theorem's sufficient conditions: " + '; '.join(violations)
    return None


def selection_from_parameters(values: Mapping[str, Any]) -> SelectionConfig:
    """The multi-obstacle rule of ``selection.*`` values (missing: the table's defaults).

    Raises:
        ParameterError: A bad value (named ``selection.<field>``).
    """
    v = {**defaults(_SELECTION), **{k: x for k, x in values.items() if k.startswith('selection.')}}
    try:
        return SelectionConfig(**{k.split('.', 1)[1]: x for k, x in v.items()})
    except ParameterError as exc:
        raise ParameterError(f'selection.{exc.field}', exc.reason) from None


def selection_parameters(selection: SelectionConfig) -> dict[str, Any]:
    """The nested ``selection`` parameters of a rule (inverse of selection_from_parameters)."""
    return {'rule': selection.rule.value, 'switch_margin': float(selection.switch_margin),
            'switch_dwell': float(selection.switch_dwell),
            'reselect_side': bool(selection.reselect_side),
            'combine_escape': bool(selection.combine_escape)}


def session_from_parameters(values: Mapping[str, Any]) -> AvoidanceSession:
    """The avoidance node's session from its parameters (missing ones: the table's defaults).

    Raises:
        ParameterError: A bad value (named by parameter).
    """
    v = {**defaults(AVOIDANCE), **values}
    params, controller, tracking = law_from_parameters(v)
    return AvoidanceSession(params=params, controller=controller, tracking=tracking,
                            mission=mission_from_parameters(v), dt=1.0 / float(v['control_rate']),
                            accel_time_constant=float(v['accel_time_constant']),
                            accel_min_dt=float(v['accel_min_dt']),
                            max_future_stamp=float(v['max_future_stamp']),
                            armed=bool(v['start_armed']),
                            perception_required=bool(v['perception_required']),
                            stop_at_goal=bool(v['stop_at_goal']),
                            goal_tolerance=float(v['goal_tolerance']),
                            freeze_mission_clock=bool(v['freeze_mission_clock']),
                            tracker_child_frame=str(v['tracker_child_frame']),
                            shared_frame=bool(v['shared_frame']),
                            selection=selection_from_parameters(v))
