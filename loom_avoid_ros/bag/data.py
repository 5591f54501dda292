"""The loop's topics of a bag as numpy arrays, and the parameters of the run that made it.

Topic names: each quantity has a key (``robot``, ``odom``, ``u_ca``, ...) whose default topic is
the loop's (``robot/pose``, ``odom``, ``avoidance/u_ca``, ...); :func:`topic_map` applies a
namespace and per-key overrides, so a bag recorded on a robot under other names still works.

Time base: poses, perception, commands and targets carry header stamps, used as they are. The
Float64/Bool debug topics have no header; the k-th message on each belongs to the k-th control
step (the avoidance node publishes them in order with the command, over reliable QoS), so they
are given the stamps of the recorded commands when the counts agree, and their log times
otherwise.

Parameters (:func:`run_parameters`): the recorder embeds the run's ROS params file in the bag
(custom data ``loom_avoid_ros.params``); a params file and single ``name:=value`` overrides are
applied on top. The avoidance section gives the law, controller, tracking gains, mission
(``trajectory.*``), ``control_rate`` and ``lockstep``; the perception_emulator section the camera
model, its seed and the pose pairing -- the same names and defaults as the nodes' parameters.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..core.angles import wrap_angle, yaw_from_quaternion
from ..core.config import read_parameters, split_parameters
from ..core.controller import ControllerConfig
from ..core.errors import BagError, LoomAvoidError, ParameterError
from ..core.params import AvoidanceParams
from ..core.perception import PerceptionConfig
from ..core.multi_threat import SelectionConfig
from ..core.node_params import (AVOIDANCE, CAMERA_PARAMETERS, DEBUG_FIELDS, PERCEPTION_EMULATOR,
                                 defaults, max_range_from_parameter, mission_from_parameters,
                                 obstacle_trackers, selection_from_parameters)
from ..core.session import PathMission
from ..core.tracking import TrackingGains, Trajectory
from .read import NS_PER_S, Bag, absolute_topic
from .record import PARAMS_KEY, SCENARIO_KEY

__all__ = ['TOPICS', 'POSE_TYPES', 'topic_map', 'seconds', 'PoseSeries', 'RunData',
           'RunParameters', 'run_parameters', 'parse_assignment']

TOPICS: dict[str, str] = {
    'robot': 'robot/pose', 'obstacle': 'obstacle/pose', 'odom': 'odom', 'cmd': 'cmd_vel',
    'perception': 'perception', 'frame': 'perception/frame', 'u_ca': 'avoidance/u_ca',
    'u_tr': 'avoidance/u_tr', 'engaged': 'avoidance/engaged', 'target': 'avoidance/target',
    'range': 'ground_truth/range', 'state': 'avoidance/state', 'debug': 'avoidance/debug',
}
"""Quantity key -> the loop's (relative) topic name."""

POSE_TYPES = ('nav_msgs/msg/Odometry', 'geometry_msgs/msg/PoseStamped',
              'geometry_msgs/msg/PoseWithCovarianceStamped')
"""Tracker message types the perception emulator accepts."""

_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)  # libyaml: the same data, faster
_ODOMETRY_KEYS = {'accel_time_constant', 'accel_min_dt'}
_BATCHED = {'u_ca', 'u_tr', 'engaged', 'target'}  # also in avoidance/debug (DEBUG_FIELDS)
# the emulator's parameters that shape what the re-run perceives (its table's camera part and
# the pairing); 'lockstep' is read from the avoidance section
_PERCEPTION_KEYS = set(CAMERA_PARAMETERS) | {
    'seed', 'pairing', 'max_pair_age', 'velocity_time_constant', 'los_frame', 'obstacle_ids',
    'obstacle_topics'}


def topic_map(namespace: str = '', overrides: Mapping[str, str] | None = None
              ) -> dict[str, str]:
    """Key -> fully qualified topic, under ``namespace``, with ``overrides`` (key -> topic).

    Raises:
        BagError: An override names an unknown key.
    """
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    out = {key: ns + absolute_topic(name) for key, name in TOPICS.items()}
    for key, topic in (overrides or {}).items():
        if key not in TOPICS:
            raise BagError(f'--map {key}:={topic}: unknown quantity {key!r} (known: '
                           f'{", ".join(TOPICS)})')
        out[key] = absolute_topic(topic)
    return out


def _ns(stamp: Any) -> int:
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def seconds(t_ns: np.ndarray) -> np.ndarray:
    """Stamps [ns] to seconds exactly as the nodes convert a stamp: sec + nanosec * 1e-9."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    return (t_ns // NS_PER_S).astype(float) + (t_ns % NS_PER_S).astype(float) * 1e-9


@dataclass(frozen=True)
class PoseSeries:
    """A tracker or odometry stream in the world frame.

    Attributes:
        topic: Topic name.
        msgtype: Message type.
        frame_id: header.frame_id of the first message.
        frame_ids: header.frame_id per message.
        t_ns: Header stamps [ns].
        x: Position x [m].
        y: Position y [m].
        yaw: Heading [rad].
        vx: World-frame velocity x [m/s] (nan without a twist).
        vy: World-frame velocity y [m/s] (nan without a twist).
        speed: Forward speed twist.linear.x [m/s] (nan without a twist).
    """

    topic: str
    msgtype: str
    frame_id: str
    frame_ids: tuple[str, ...]
    t_ns: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    speed: np.ndarray

    @property
    def t(self) -> np.ndarray:
        """Stamps [s], computed as the nodes do (sec + nanosec * 1e-9, same rounding)."""
        return seconds(self.t_ns)

    @property
    def valid(self) -> np.ndarray:
        """Samples the nodes accept (finite pose, and twist for Odometry)."""
        ok = np.isfinite(self.x) & np.isfinite(self.y) & np.isfinite(self.yaw)
        if self.has_velocity:
            ok &= np.isfinite(self.vx) & np.isfinite(self.vy)
        return ok

    @property
    def has_velocity(self) -> bool:
        """Whether the messages carry a twist (Odometry)."""
        return self.msgtype == 'nav_msgs/msg/Odometry'


def _yaw(x: float, y: float, z: float, w: float) -> float:
    try:
        return yaw_from_quaternion(x, y, z, w)
    except LoomAvoidError:
        return math.nan  # the nodes reject such a sample; so do the offline tools


def _yaws(x: np.ndarray, y: np.ndarray, z: np.ndarray, w: np.ndarray) -> np.ndarray:
    """:func:`_yaw` of each quaternion, on arrays (the same operations; atan2 from ``math``)."""
    with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
        finite = np.isfinite(x) & np.isfinite(y) & np.isfinite(z) & np.isfinite(w)
        norm = np.sqrt(x * x + y * y + z * z + w * w)
        ok = finite & (norm >= 1e-9)
        x, y, z, w = (np.where(ok, v, 0.0) / np.where(ok, norm, 1.0) for v in (x, y, z, w))
        a = 2.0 * (w * z + x * y)
        b = 1.0 - 2.0 * (y * y + z * z)
    raw = np.array([math.atan2(p, q) for p, q in zip(a.tolist(), b.tolist())],
                   dtype=float).reshape(x.shape)
    return np.where(ok, np.asarray(wrap_angle(raw), dtype=float), np.nan)


def _poses_from_columns(info: Any, c: Mapping[str, Any]) -> PoseSeries:
    """:func:`_poses` from :meth:`Bag.columns` (the same values, without message objects)."""
    t_ns = c['t_ns']
    n = t_ns.size
    yaw = _yaws(c['qx'], c['qy'], c['qz'], c['qw'])
    cols = {'x': c['x'], 'y': c['y'], 'yaw': yaw}
    if info.msgtype == 'nav_msgs/msg/Odometry':
        cos = np.array([math.cos(a) for a in yaw.tolist()], dtype=float).reshape(n)
        sin = np.array([math.sin(a) for a in yaw.tolist()], dtype=float).reshape(n)
        lx, ly = c['vx_body'], c['vy_body']
        cols.update(vx=cos * lx - sin * ly, vy=sin * lx + cos * ly, speed=lx)
    else:
        cols.update(vx=np.full(n, np.nan), vy=np.full(n, np.nan), speed=np.full(n, np.nan))
    frames = c['frame_id']
    order = np.argsort(t_ns, kind='stable')  # by stamp (file order is arrival order)
    return PoseSeries(info.name, info.msgtype, frames[0] if frames else '',
                      tuple(frames[i] for i in order), t_ns[order],
                      **{k: np.asarray(v, dtype=float)[order] for k, v in cols.items()})


def _poses(bag: Bag, topic: str, purpose: str) -> PoseSeries:
    info = bag.require(topic, purpose, POSE_TYPES)
    columns = bag.columns(topic)
    if columns is not None:
        return _poses_from_columns(info, columns)
    msgs = bag.decode(topic)
    n = len(msgs)
    cols = {k: np.full(n, np.nan) for k in ('x', 'y', 'yaw', 'vx', 'vy', 'speed')}
    t_ns = np.zeros(n, dtype=np.int64)
    frames = []
    odometry = info.msgtype == 'nav_msgs/msg/Odometry'
    for i, msg in enumerate(msgs):
        pose = msg.pose if info.msgtype == 'geometry_msgs/msg/PoseStamped' else msg.pose.pose
        p, q = pose.position, pose.orientation
        yaw = _yaw(q.x, q.y, q.z, q.w)
        t_ns[i] = _ns(msg.header.stamp)
        frames.append(msg.header.frame_id)
        cols['x'][i], cols['y'][i], cols['yaw'][i] = p.x, p.y, yaw
        if odometry:
            lin = msg.twist.twist.linear
            c, s = math.cos(yaw), math.sin(yaw)
            cols['vx'][i] = c * lin.x - s * lin.y
            cols['vy'][i] = s * lin.x + c * lin.y
            cols['speed'][i] = lin.x
    order = np.argsort(t_ns, kind='stable')  # by stamp (file order is arrival order)
    return PoseSeries(info.name, info.msgtype, frames[0] if frames else '',
                      tuple(frames[i] for i in order), t_ns[order],
                      **{k: v[order] for k, v in cols.items()})


class RunData:
    """Lazy, cached access to the loop's quantities in a bag.

    Args:
        bag: The bag.
        topics: Key -> topic (:func:`topic_map`).
    """

    def __init__(self, bag: Bag, topics: Mapping[str, str] | None = None) -> None:
        self.bag = bag
        self.topics = dict(topics or topic_map())
        self._cache: dict[str, Any] = {}

    def has(self, key: str) -> bool:
        """Whether the bag has messages for the quantity ``key``.

        u_ca, u_tr, engaged and target are also found in the batched ``avoidance/debug``
        (the avoidance node's ``debug_topics: batched``, the lockstep simulation's).
        """
        if self.bag.has(self.topics[key]):
            return True
        return key in _BATCHED and self._batched() is not None

    def _batched(self) -> dict[str, np.ndarray] | None:
        """avoidance/debug as columns (DEBUG_FIELDS), None without it."""
        if 'batched' not in self._cache:
            topic = self.topics['debug']
            out = None
            if self.bag.has(topic):
                self.bag.require(topic, 'the recorded controller outputs',
                                 ('std_msgs/msg/Float64MultiArray',))
                fast = self.bag.columns(topic)
                rows = (fast['rows'] if fast is not None else
                        np.array([list(m.data) for m in self.bag.decode(topic)], dtype=float))
                if rows.ndim == 2 and rows.shape[1] >= len(DEBUG_FIELDS):
                    out = {k: rows[:, i].copy() for i, k in enumerate(DEBUG_FIELDS)}
                    out['t_ns'] = self.bag.raw(topic)[0]
                    if self.bag.has(self.topics['cmd']):
                        cmd_t = self.commands()['t_ns']
                        if cmd_t.size == rows.shape[0]:
                            out['t_ns'] = cmd_t
            self._cache['batched'] = out
        return self._cache['batched']

    def missing(self, keys: tuple[str, ...]) -> list[str]:
        """Topics of ``keys`` the bag lacks."""
        return [self.topics[k] for k in keys if not self.has(k)]

    def poses(self, key: str, purpose: str = 'the perception emulator') -> PoseSeries:
        """``robot``, ``obstacle`` or ``odom`` as a :class:`PoseSeries`."""
        if key not in self._cache:
            self._cache[key] = _poses(self.bag, self.topics[key], purpose)
        return self._cache[key]

    def commands(self, purpose: str = 'the recorded commands') -> dict[str, np.ndarray]:
        """cmd_vel: t_ns (header stamp, or log time for Twist), v [m/s], omega [rad/s]."""
        if 'cmd' not in self._cache:
            topic = self.topics['cmd']
            info = self.bag.require(topic, purpose, ('geometry_msgs/msg/TwistStamped',
                                                     'geometry_msgs/msg/Twist'))
            fast = self.bag.columns(topic)
            if fast is not None:
                t_ns = (fast['t_ns'] if info.msgtype.endswith('TwistStamped')
                        else self.bag.raw(topic)[0])
                self._cache['cmd'] = {'t_ns': t_ns, 'v': fast['lx'], 'omega': fast['az']}
                return self._cache['cmd']
            msgs = self.bag.decode(topic)
            if info.msgtype.endswith('TwistStamped'):
                t_ns = np.array([_ns(m.header.stamp) for m in msgs], dtype=np.int64)
                twists = [m.twist for m in msgs]
            else:
                t_ns = self.bag.raw(topic)[0]
                twists = msgs
            self._cache['cmd'] = {'t_ns': t_ns,
                                  'v': np.array([w.linear.x for w in twists], dtype=float),
                                  'omega': np.array([w.angular.z for w in twists], dtype=float)}
        return self._cache['cmd']

    def debug(self, key: str, purpose: str = 'the recorded controller outputs'
              ) -> dict[str, np.ndarray]:
        """``u_ca``, ``u_tr`` (Float64) or ``engaged`` (Bool): t_ns and values, in order.

        t_ns are the recorded commands' stamps when cmd_vel has as many messages (the k-th
        debug message belongs to the k-th command), else the debug messages' log times.
        """
        batched = None if self.bag.has(self.topics[key]) else self._batched()
        if key not in self._cache and batched is not None:
            values = batched[key] != 0.0 if key == 'engaged' else batched[key]
            self._cache[key] = {'t_ns': batched['t_ns'], 'value': values}
        if key not in self._cache:
            topic = self.topics[key]
            kind = 'std_msgs/msg/Bool' if key == 'engaged' else 'std_msgs/msg/Float64'
            self.bag.require(topic, purpose, (kind,))
            fast = self.bag.columns(topic)
            values = (fast['data'] if fast is not None else
                      np.array([m.data for m in self.bag.decode(topic)],
                               dtype=bool if key == 'engaged' else float))
            t_ns = self.bag.raw(topic)[0]
            if self.has('cmd'):
                cmd_t = self.commands()['t_ns']
                if cmd_t.size == values.size:
                    t_ns = cmd_t
            self._cache[key] = {'t_ns': t_ns, 'value': values}
        return self._cache[key]

    def perception(self) -> dict[str, np.ndarray]:
        """perception: t_ns, los [rad], los_rate [rad/s], loom [1/s]."""
        if 'perception' not in self._cache:
            topic = self.topics['perception']
            self.bag.require(topic, 'the recorded perception',
                             ('geometry_msgs/msg/Vector3Stamped',))
            msgs = self.bag.decode(topic)
            self._cache['perception'] = {
                't_ns': np.array([_ns(m.header.stamp) for m in msgs], dtype=np.int64),
                'los': np.array([m.vector.x for m in msgs], dtype=float),
                'los_rate': np.array([m.vector.y for m in msgs], dtype=float),
                'loom': np.array([m.vector.z for m in msgs], dtype=float)}
        return self._cache['perception']

    def target(self) -> dict[str, np.ndarray]:
        """avoidance/target (the mission's virtual target): t_ns, x [m], y [m]."""
        batched = None if self.bag.has(self.topics['target']) else self._batched()
        if 'target' not in self._cache and batched is not None:
            ok = np.isfinite(batched['target_x'])  # none while the node waits
            self._cache['target'] = {'t_ns': batched['t_ns'][ok], 'x': batched['target_x'][ok],
                                     'y': batched['target_y'][ok]}
        if 'target' not in self._cache:
            topic = self.topics['target']
            self.bag.require(topic, 'the desired path', ('geometry_msgs/msg/PointStamped',))
            msgs = self.bag.decode(topic)
            self._cache['target'] = {
                't_ns': np.array([_ns(m.header.stamp) for m in msgs], dtype=np.int64),
                'x': np.array([m.point.x for m in msgs], dtype=float),
                'y': np.array([m.point.y for m in msgs], dtype=float)}
        return self._cache['target']

    def ground_range(self) -> dict[str, np.ndarray]:
        """ground_truth/range: t_ns, rho [m]."""
        if 'range' not in self._cache:
            topic = self.topics['range']
            self.bag.require(topic, 'the true range', ('sensor_msgs/msg/Range',))
            msgs = self.bag.decode(topic)
            self._cache['range'] = {
                't_ns': np.array([_ns(m.header.stamp) for m in msgs], dtype=np.int64),
                'rho': np.array([m.range for m in msgs], dtype=float)}
        return self._cache['range']


# parameters -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunParameters:
    """What the nodes of a run were configured with (avoidance and perception emulator).

    Attributes:
        source: Where the parameters came from (bag, file, overrides).
        law: Law parameters.
        controller: Controller-layer tuning.
        tracking: Tracking gains.
        trajectory: The mission (None: ``trajectory.type: none``, the node holds position).
        control_rate: Control rate [Hz].
        lockstep: One command per odometry + perception frame of equal stamp (simulation).
        camera: Camera model.
        seed: Seed of the camera's noise and dropout streams.
        pairing: ``exact`` or ``latest`` pose pairing.
        max_pair_age: Latest pairing: largest stamp difference of a pair [s].
        velocity_time_constant: Low-pass of velocities estimated from poses [s].
        scenario: Scenario name when the bag carries the scenario file, else empty.
        scenario_text: The scenario file's text, else empty.
        accel_time_constant: The avoidance node's low-pass of d(speed)/dt [s].
        accel_min_dt: Its smallest odometry spacing that is differentiated [s].
        obstacle_ids: The emulator's obstacle ids (several obstacles: more than one).
        obstacle_topics: Their tracker topics, in the same order.
        selection: The avoidance node's multi-obstacle rule (``selection.*``).
    """

    source: str
    law: AvoidanceParams
    controller: ControllerConfig
    tracking: TrackingGains
    trajectory: Trajectory | None
    control_rate: float
    lockstep: bool
    camera: PerceptionConfig
    seed: int
    pairing: str
    max_pair_age: float
    velocity_time_constant: float
    scenario: str = ''
    scenario_text: str = ''
    accel_time_constant: float = 0.0
    accel_min_dt: float = 0.005
    obstacle_ids: tuple[str, ...] = ('obstacle',)
    obstacle_topics: tuple[str, ...] = ('obstacle/pose',)
    selection: SelectionConfig = SelectionConfig()

    @property
    def multi(self) -> bool:
        """Several obstacles (the emulator's ``obstacle_ids``)."""
        return len(self.obstacle_ids) > 1

    @property
    def dt(self) -> float:
        """Control period [s], rounded to the nanosecond as the sim does."""
        return round(1e9 / self.control_rate) * 1e-9


def parse_assignment(text: str) -> tuple[str, Any]:
    """``name:=value`` (value parsed as YAML, as ROS does) -> (name, value).

    Raises:
        ParameterError: Not of the form name:=value.
    """
    name, sep, value = text.partition(':=')
    if not sep or not name.strip():
        raise ParameterError('', f'{text!r}: expected name:=value')
    try:
        parsed = yaml.safe_load(value) if value.strip() else ''
    except yaml.YAMLError:
        parsed = value
    return name.strip(), parsed


def _sections_from_text(text: str, source: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """(avoidance, perception_emulator) parameters of a ROS params file given as text."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'params.yaml'
        path.write_text(text, encoding='utf-8')
        try:
            return (read_parameters(path, 'avoidance'),
                    read_parameters(path, 'perception_emulator'))
        except ParameterError as exc:
            raise ParameterError('', f'{source}: {exc.reason.split(": ", 1)[-1]}') from None


def _sections_from_file(path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise ParameterError('', f'{path}: cannot read: {exc.strerror or exc}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParameterError('', f'{path}: not valid YAML: {exc}') from None
    if not isinstance(data, Mapping):
        raise ParameterError('', f'{path}: expected a mapping at the top level')
    if any(isinstance(v, Mapping) and 'ros__parameters' in v for v in data.values()):
        return read_parameters(path, 'avoidance'), read_parameters(path, 'perception_emulator')
    flat = read_parameters(path, 'avoidance')  # a plain mapping: split by name
    return ({k: v for k, v in flat.items() if k not in _PERCEPTION_KEYS},
            {k: v for k, v in flat.items() if k in _PERCEPTION_KEYS})


def _trajectory(values: Mapping[str, Any], source: str) -> Trajectory | None:
    """The mission, as the avoidance node builds it from its trajectory.* parameters."""
    try:
        mission = mission_from_parameters(values)
    except ParameterError as exc:
        raise ParameterError('', f'{source}: {exc}') from None
    if isinstance(mission, PathMission):
        raise ParameterError('', f'{source}: trajectory.type path (a nav_msgs/Path topic) is not '
                                 'supported offline; pass a params file with the mission')
    return mission


def run_parameters(bag: Bag | None, params_file: str | Path | None = None,
                   overrides: Mapping[str, Any] | None = None) -> RunParameters:
    """The run's parameters: the bag's, then ``params_file``, then ``overrides``.

    Args:
        bag: The bag (its embedded params file, if any).
        params_file: A ROS params file (sections avoidance / perception_emulator) or a plain
            mapping (perception names go to the camera, the rest to avoidance).
        overrides: Single values; perception names go to the camera, others to avoidance.

    Raises:
        BagError: No parameters at all (the bag has none and no file is given).
        ParameterError: A value is invalid.
    """
    avoid: dict[str, Any] = {}
    camera: dict[str, Any] = {}
    sources = []
    scenario_text = ''
    if bag is not None and PARAMS_KEY in bag.custom_data:
        a, c = _sections_from_text(bag.custom_data[PARAMS_KEY], f'{bag.path} (custom data)')
        avoid.update(a)
        camera.update(c)
        sources.append(f'{bag.path}')
        scenario_text = bag.custom_data.get(SCENARIO_KEY, '')
    if params_file is not None:
        a, c = _sections_from_file(Path(params_file))
        avoid.update(a)
        camera.update(c)
        sources.append(str(params_file))
    known = ({f.name for cls in (AvoidanceParams, ControllerConfig, TrackingGains)
              for f in dataclasses.fields(cls)} | {'control_rate', 'lockstep'} | _ODOMETRY_KEYS
             | _PERCEPTION_KEYS)
    for name, value in (overrides or {}).items():
        if name not in known and not name.startswith(('trajectory.', 'selection.')):
            camera_names = ', '.join(sorted(_PERCEPTION_KEYS))
            raise ParameterError(name, 'unknown parameter (known: law, controller and tracking '
                                       'parameters, control_rate, lockstep, accel_time_constant, '
                                       'accel_min_dt, trajectory.*, and '
                                       f"the camera's: {camera_names})")
        (camera if name in _PERCEPTION_KEYS else avoid)[name] = value
    if overrides:
        sources.append('overrides ' + ', '.join(f'{k}:={v}' for k, v in overrides.items()))
    if not sources:
        where = f'{bag.path}' if bag is not None else 'the bag'
        raise BagError(f'{where}: the bag carries no run parameters (not recorded by '
                       "loom_avoid_ros); pass --params FILE (the nodes' ROS params file)")
    source = ' + '.join(sources)
    law, controller, tracking, rest = split_parameters(avoid, source)
    try:
        cam_fields = {f.name for f in dataclasses.fields(PerceptionConfig)}
        cam = {k: float(v) for k, v in camera.items() if k in cam_fields}
        if 'max_range' in cam:
            cam['max_range'] = max_range_from_parameter(cam['max_range'])
        perception = PerceptionConfig(**cam)
        cam_values = {**defaults(PERCEPTION_EMULATOR), **camera}
        node_values = {**defaults(AVOIDANCE), **rest}
        seed = int(cam_values['seed'])
        pairing = str(cam_values['pairing'])
        max_pair_age = float(cam_values['max_pair_age'])
        tau = float(cam_values['velocity_time_constant'])
        rate = float(node_values['control_rate'])
        accel_tau = float(node_values['accel_time_constant'])
        accel_min_dt = float(node_values['accel_min_dt'])
        trackers = obstacle_trackers(cam_values['obstacle_ids'], cam_values['obstacle_topics'])
        selection = selection_from_parameters(rest)
    except (TypeError, ValueError) as exc:
        raise ParameterError('', f'{source}: {exc}') from None
    except ParameterError as exc:
        raise ParameterError(exc.field, f'{exc.reason} (in {source})') from None
    if pairing not in ('exact', 'latest'):
        raise ParameterError('pairing', f'{pairing!r} is not exact or latest (in {source})')
    if not (math.isfinite(rate) and 1.0 <= rate <= 1000.0):
        raise ParameterError('control_rate', f'must be in [1, 1000] Hz, got {rate!r} '
                                             f'(in {source})')
    name = ''
    if scenario_text:
        try:
            parsed = yaml.load(scenario_text, Loader=_LOADER)  # noqa: S506 - a safe loader
            name = str(parsed.get('name', '')) if isinstance(parsed, Mapping) else ''
        except yaml.YAMLError:
            name = ''
    return RunParameters(source, law, controller, tracking, _trajectory(rest, source), rate,
                         bool(node_values['lockstep']), perception, seed, pairing,
                         max_pair_age, tau, name, scenario_text, accel_tau, accel_min_dt,
                         tuple(i for i, _ in trackers), tuple(t for _, t in trackers),
                         selection)
