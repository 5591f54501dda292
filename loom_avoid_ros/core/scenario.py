"""Scenarios: robot start, mission, obstacle, camera and limits, as YAML files.

A malformed file raises :class:`~loom_avoid_ros.core.errors.ScenarioError` naming the file, the
key (dotted path) and the expected type. See ``config/scenarios/README.md`` for the schema.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .camera import CameraConfig, camera_config_from_mapping
from .controller import ControllerConfig, check_limits
from .errors import ParameterError, ScenarioError
from .multi_threat import SelectionConfig
from .obstacles import (BoundedRandom, ConstantVelocity, ObstacleModel, ObstacleState, Pursuit,
                        WaypointFollower, ZigZag)
from .params import AvoidanceParams
from .perception import PerceptionConfig
from .tracking import PolynomialTrajectory, TrackingGains, Trajectory, WaypointTrajectory
from .unicycle import ROBOT_PROFILES, RobotLimits, UnicycleState

__all__ = ['Scenario', 'NamedObstacle', 'SINGLE_OBSTACLE_NAME', 'load_scenario',
           'scenario_from_mapping', 'dump_scenario',
           'SCENARIO_DIR', 'builtin_scenarios', 'resolve_scenario', 'obstacle_seed']

SCENARIO_DIR = Path(__file__).resolve().parents[2] / 'config' / 'scenarios'
"""Scenario folder of a source checkout (installed copies live under share/)."""

SINGLE_OBSTACLE_NAME = 'obstacle'
"""Name of the obstacle of a scenario with a single ``obstacle:`` section."""

_NAME_RE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')

_MISSING = object()
_TYPE_NAMES = {float: 'a number', int: 'an integer', str: 'a string', bool: 'true or false',
               list: 'a list', dict: 'a mapping'}


class _Node:
    """A mapping inside the file, with its dotted key path, for precise errors."""

    def __init__(self, source: str, data: Any, path: str) -> None:
        if not isinstance(data, Mapping):
            raise ScenarioError(source, path or '<top level>',
                                f'expected a mapping, got {type(data).__name__}')
        self.source, self.data, self.path = source, data, path
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f'{self.path}.{name}' if self.path else name

    def get(self, name: str, kind: type, default: Any = _MISSING) -> Any:
        self.used.add(name)
        if name not in self.data:
            if default is _MISSING:
                raise ScenarioError(self.source, self.key(name),
                                    f'missing (expected {_TYPE_NAMES[kind]})')
            return default
        value = self.data[name]
        ok = (isinstance(value, (int, float)) and not isinstance(value, bool)) if kind is float \
            else (isinstance(value, int) and not isinstance(value, bool)) if kind is int \
            else isinstance(value, kind)
        if not ok:
            raise ScenarioError(self.source, self.key(name),
                                f'expected {_TYPE_NAMES[kind]}, got {value!r} '
                                f'({type(value).__name__})')
        if kind is float:
            value = float(value)
            if math.isnan(value):
                raise ScenarioError(self.source, self.key(name), 'expected a number, got nan')
        return value

    def child(self, name: str, default: Any = _MISSING) -> _Node:
        value = self.get(name, dict, default)
        return _Node(self.source, value, self.key(name))

    def points(self, name: str) -> list[tuple[float, float]]:
        raw = self.get(name, list)
        out = []
        for i, p in enumerate(raw):
            if (not isinstance(p, list) or len(p) != 2 or not all(
                    isinstance(c, (int, float)) and not isinstance(c, bool) for c in p)):
                raise ScenarioError(self.source, f'{self.key(name)}[{i}]',
                                    f'expected a point [x, y], got {p!r}')
            out.append((float(p[0]), float(p[1])))
        return out

    def numbers(self, name: str) -> list[float]:
        raw = self.get(name, list)
        for i, c in enumerate(raw):
            if not isinstance(c, (int, float)) or isinstance(c, bool):
                raise ScenarioError(self.source, f'{self.key(name)}[{i}]',
                                    f'expected a number, got {c!r}')
        return [float(c) for c in raw]

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ScenarioError(self.source, self.key(str(unknown[0])),
                                f'unknown key (known here: {", ".join(sorted(self.used))})')


@dataclass(frozen=True)
class NamedObstacle:
    """One obstacle of a scenario.

    Attributes:
        name: Unique name, a valid ROS name token (ids of measurements, topics, columns).
        start: Initial state.
        model: Motion model.
    """

    name: str
    start: ObstacleState
    model: ObstacleModel


@dataclass(frozen=True)
class Scenario:
    """Everything a closed-loop run needs, validated.

    Attributes:
        name: Short identifier.
        description: What the scenario shows.
        duration: Simulated time [s].
        control_rate: Control (and simulation) rate [Hz].
        seed: Seed of every random stream of the run.
        robot_start: Initial robot state.
        limits: Robot velocity and acceleration limits.
        trajectory: Desired trajectory (the mission).
        obstacle_start: Initial state of the first obstacle (the only one of ``obstacle:``).
        obstacle: Motion model of the first obstacle.
        perception: Camera realism.
        params: Avoidance-law parameters.
        controller: Controller-layer tuning.
        tracking: Tracking-controller gains.
        source: File it came from (or ``<mapping>``).
        raw: The normalised mapping (what :func:`dump_scenario` writes).
        camera: The monocular camera of the ``camera:`` section (None: tracker perception).
        more_obstacles: The obstacles after the first (``obstacles:`` list entries 2..N).
        obstacle_name: Name of the first obstacle ('obstacle' for an ``obstacle:`` section).
        selection: Multi-obstacle threat selection (:class:`~.multi_threat.SelectionConfig`,
            the ``selection:`` section); it has no effect with one obstacle.
    """

    name: str
    description: str
    duration: float
    control_rate: float
    seed: int
    robot_start: UnicycleState
    limits: RobotLimits
    trajectory: Trajectory
    obstacle_start: ObstacleState
    obstacle: ObstacleModel
    perception: PerceptionConfig
    params: AvoidanceParams
    controller: ControllerConfig
    tracking: TrackingGains
    source: str = dataclasses.field(default='<mapping>', compare=False)
    raw: Mapping[str, Any] = dataclasses.field(default_factory=dict, repr=False, compare=False)
    camera: CameraConfig | None = None
    more_obstacles: tuple[NamedObstacle, ...] = ()
    obstacle_name: str = SINGLE_OBSTACLE_NAME
    selection: SelectionConfig = SelectionConfig()

    @property
    def obstacles(self) -> tuple[NamedObstacle, ...]:
        """Every obstacle, the first (``obstacle_start``, ``obstacle``) first."""
        return (NamedObstacle(self.obstacle_name, self.obstacle_start, self.obstacle),
                *self.more_obstacles)

    @property
    def obstacle_names(self) -> tuple[str, ...]:
        """The obstacles' names, in order."""
        return (self.obstacle_name,) + tuple(o.name for o in self.more_obstacles)

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate

    @property
    def steps(self) -> int:
        """Number of control steps in the run."""
        return int(round(self.duration * self.control_rate))

    def with_changes(self, **changes: Any) -> Scenario:
        """A copy with top-level sections replaced by mappings (re-validated)."""
        data = copy.deepcopy(dict(self.raw))
        data.update(changes)
        return scenario_from_mapping(data, self.source)


def _dataclass_from(node: _Node, cls: type, *, strings: tuple[str, ...] = (),
                    bools: tuple[str, ...] = (), base: Any = None) -> Any:
    kwargs = {}
    for f in dataclasses.fields(cls):
        if not f.init or f.name not in node.data:
            continue
        kind = str if f.name in strings else bool if f.name in bools else float
        kwargs[f.name] = node.get(f.name, kind)
    node.finish()
    try:
        return dataclasses.replace(base, **kwargs) if base is not None else cls(**kwargs)
    except ParameterError as exc:
        raise ScenarioError(node.source, node.key(exc.field) if exc.field else node.path,
                            exc.reason) from None


def _limits(node: _Node) -> RobotLimits:
    """``robot.limits``: an optional named ``profile`` (ROBOT_PROFILES), then field overrides."""
    profile = node.get('profile', str, '')
    if profile and profile not in ROBOT_PROFILES:
        raise ScenarioError(node.source, node.key('profile'),
                            f'expected one of {", ".join(ROBOT_PROFILES)}; got {profile!r}')
    return _dataclass_from(node, RobotLimits, bools=('preserve_turning_radius',),
                           base=ROBOT_PROFILES[profile] if profile else None)


def _trajectory(node: _Node) -> Trajectory:
    kind = node.get('type', str)
    try:
        if kind == 'polynomial':
            traj = PolynomialTrajectory(tuple(node.numbers('cx')), tuple(node.numbers('cy')),
                                        node.get('t_end', float))
        elif kind in ('line', 'waypoints'):
            if kind == 'line':
                start = node.numbers('start')
                end = node.numbers('end')
                if len(start) != 2 or len(end) != 2:
                    raise ScenarioError(node.source, node.key('start'),
                                        'expected start and end as [x, y]')
                points = [tuple(start), tuple(end)]
            else:
                points = node.points('points')
            traj = WaypointTrajectory(tuple(points), node.get('speed', float),
                                      node.get('start_time', float, 0.0))
        else:
            raise ScenarioError(node.source, node.key('type'),
                                f'expected one of polynomial, line, waypoints; got {kind!r}')
    except ParameterError as exc:
        raise ScenarioError(node.source, node.key(exc.field), exc.reason) from None
    node.finish()
    return traj


def _obstacle(node: _Node, duration: float, seed: int) -> ObstacleModel:
    kind = node.get('model', str)
    try:
        if kind == 'constant_velocity':
            model: ObstacleModel = ConstantVelocity(
                node.get('speed', float), node.get('start_time', float, 0.0),
                node.get('accel', float, math.inf))
        elif kind == 'waypoints':
            model = WaypointFollower(
                tuple(node.points('points')), node.get('speed', float),
                node.get('turn_rate', float), node.get('start_time', float, 0.0),
                node.get('accel', float, math.inf), node.get('tolerance', float, 0.2))
        elif kind == 'zigzag':
            model = ZigZag(node.get('speed', float), node.get('base_heading', float),
                           node.get('amplitude', float), node.get('half_period', float),
                           node.get('turn_rate', float), node.get('start_time', float, 0.0),
                           node.get('accel', float, math.inf))
        elif kind == 'pursuit':
            model = Pursuit(node.get('speed', float), node.get('turn_rate', float),
                            node.get('start_time', float, 0.0), node.get('accel', float, math.inf))
        elif kind == 'random':
            model = BoundedRandom(
                node.get('speed_min', float), node.get('speed_max', float),
                node.get('turn_rate', float), node.get('accel', float),
                node.get('segment', float), duration, node.get('seed', int, seed),
                node.get('start_time', float, 0.0))
        else:
            raise ScenarioError(node.source, node.key('model'),
                                'expected one of constant_velocity, waypoints, zigzag, '
                                f'pursuit, random; got {kind!r}')
    except ParameterError as exc:
        raise ScenarioError(node.source, node.key(exc.field), exc.reason) from None
    return model


def _named_obstacle(obs: _Node, name: str, duration: float, seed: int) -> NamedObstacle:
    ostart = obs.child('start')
    start = ObstacleState(ostart.get('x', float), ostart.get('y', float),
                          ostart.get('heading', float), ostart.get('speed', float, 0.0))
    ostart.finish()
    model = _obstacle(obs, duration, seed)
    obs.finish()
    return NamedObstacle(name, start, model)


def obstacle_seed(seed: int, index: int) -> int:
    """Default ``seed`` of the ``index``-th obstacle's random model (0: the scenario's own)."""
    if index == 0:
        return seed
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def _obstacles(top: _Node, duration: float, seed: int) -> list[NamedObstacle]:
    """``obstacle:`` (one, named 'obstacle') or ``obstacles:`` (a list, not both)."""
    if 'obstacle' in top.data and 'obstacles' in top.data:
        top.used.update(('obstacle', 'obstacles'))
        raise ScenarioError(top.source, 'obstacles',
                            'give either obstacle: (one) or obstacles: (a list), not both')
    if 'obstacles' not in top.data:
        obs = top.child('obstacle')
        if 'name' in obs.data:
            raise ScenarioError(top.source, 'obstacle.name',
                                "a single obstacle: is named 'obstacle'; use an obstacles: "
                                'list to name obstacles')
        return [_named_obstacle(obs, SINGLE_OBSTACLE_NAME, duration, seed)]
    entries = top.get('obstacles', list)
    if not entries:
        raise ScenarioError(top.source, 'obstacles', 'expected a non-empty list of obstacles')
    out: list[NamedObstacle] = []
    for i, entry in enumerate(entries):
        obs = _Node(top.source, entry, f'obstacles[{i}]')
        name = obs.get('name', str, f'obstacle_{i + 1}')
        if not _NAME_RE.match(name) or '__' in name:
            raise ScenarioError(top.source, obs.key('name'),
                                f'expected a ROS name token (a letter, then letters, digits '
                                f'and single underscores), got {name!r}')
        if name in (o.name for o in out):
            raise ScenarioError(top.source, obs.key('name'), f'duplicate obstacle name {name!r}')
        out.append(_named_obstacle(obs, name, duration, obstacle_seed(seed, i)))
    return out


def scenario_from_mapping(data: Any, source: str = '<mapping>') -> Scenario:
    """Validate a scenario mapping (as read from YAML).

    Raises:
        ScenarioError: Naming ``source``, the key and the expected type.
    """
    top = _Node(source, data, '')
    name = top.get('name', str)
    description = top.get('description', str, '')
    duration = top.get('duration', float)
    control_rate = top.get('control_rate', float, 50.0)
    seed = top.get('seed', int, 0)
    if not (math.isfinite(duration) and duration > 0):
        raise ScenarioError(source, 'duration', f'expected a positive time [s], got {duration!r}')
    if not (math.isfinite(control_rate) and 1.0 <= control_rate <= 1000.0):
        raise ScenarioError(source, 'control_rate',
                            f'expected a rate in [1, 1000] Hz, got {control_rate!r}')

    robot = top.child('robot')
    start = robot.child('start')
    robot_start = UnicycleState(start.get('x', float), start.get('y', float),
                                start.get('yaw', float), start.get('speed', float, 0.0), 0.0)
    start.finish()
    limits = _limits(robot.child('limits', {}))
    robot.finish()

    trajectory = _trajectory(top.child('trajectory'))

    obstacles = _obstacles(top, duration, seed)

    perception = _dataclass_from(top.child('perception', {}), PerceptionConfig)
    params = _dataclass_from(top.child('params', {}), AvoidanceParams)
    controller = _dataclass_from(top.child('controller', {}), ControllerConfig,
                                 strings=('engagement', 'side_rule', 'speed_policy'))
    tracking = _dataclass_from(top.child('tracking', {}), TrackingGains)
    selection = _dataclass_from(top.child('selection', {}), SelectionConfig, strings=('rule',),
                                bools=('reselect_side', 'combine_escape'))
    camera_section = top.get('camera', dict, None)
    try:
        camera = None if camera_section is None else camera_config_from_mapping(camera_section)
    except ParameterError as exc:
        raise ScenarioError(source, exc.field, exc.reason) from None
    top.finish()
    try:
        check_limits(params, controller)
    except ParameterError as exc:
        raise ScenarioError(source, f'params.{exc.field}', exc.reason) from None
    first = obstacles[0]
    return Scenario(name, description, duration, control_rate, seed, robot_start, limits,
                    trajectory, first.start, first.model, perception, params, controller,
                    tracking, source, copy.deepcopy(dict(data)), camera, tuple(obstacles[1:]),
                    first.name, selection)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file.

    Raises:
        ScenarioError: The file is missing, not YAML, or malformed (names file and key).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise ScenarioError(str(path), '', f'cannot read: {exc.strerror or exc}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(str(path), '', f'not valid YAML: {exc}') from None
    return scenario_from_mapping(data, str(path))


def dump_scenario(scenario: Scenario, path: str | Path) -> Path:
    """Write a scenario's mapping as YAML; :func:`load_scenario` reads it back equal."""
    path = Path(path)
    path.write_text(yaml.safe_dump(dict(scenario.raw), sort_keys=False), encoding='utf-8')
    return path


def builtin_scenarios() -> dict[str, Path]:
    """Scenario files shipped with the package, by name (file stem)."""
    from .config import share_dir

    folder = share_dir() / 'scenarios'
    return {p.stem: p for p in sorted(folder.glob('*.yaml'))}


def resolve_scenario(name_or_path: str) -> Path:
    """A scenario file from a path or the name of a shipped scenario.

    Raises:
        ScenarioError: Neither a file nor a known name.
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    known = builtin_scenarios()
    if name_or_path in known:
        return known[name_or_path]
    raise ScenarioError(name_or_path, '', 'no such file, and not a shipped scenario '
                                          f'(shipped: {", ".join(known) or "none"})')
