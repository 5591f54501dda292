"""Motion models of the uncooperative obstacle: unicycles bounded in speed and turn rate.

Every model is a frozen dataclass whose :meth:`step` is a pure function of the obstacle's state,
the time, the step and the robot's position (pursuit needs it). Parameters may be floats or
arrays, so one model object can drive a whole batch of encounters.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import ClassVar, Protocol

import numpy as np
from numpy.typing import ArrayLike

from .angles import wrap_angle
from .errors import ParameterError
from .unicycle import unicycle_step

__all__ = ['ObstacleState', 'ObstacleModel', 'ConstantVelocity', 'WaypointFollower', 'ZigZag',
           'Pursuit', 'BoundedRandom', 'BoundedRandomBatch', 'MODEL_TYPES', 'stack_models',
           'take_model', 'stack_states', 'take_state']


@dataclass(frozen=True)
class ObstacleState:
    """Obstacle pose and motion (floats or arrays of one shape).

    Attributes:
        x: Position x [m].
        y: Position y [m].
        heading: Heading psi_o [rad].
        speed: Speed V_o [m/s].
        turn_rate: Heading rate over the last step [rad/s].
        accel: Speed change rate over the last step [m/s^2].
        index: Model-specific integer (current waypoint of WaypointFollower).
    """

    x: np.ndarray | float
    y: np.ndarray | float
    heading: np.ndarray | float
    speed: np.ndarray | float = 0.0
    turn_rate: np.ndarray | float = 0.0
    accel: np.ndarray | float = 0.0
    index: np.ndarray | int = 0

    def velocity_xy(self) -> np.ndarray:
        """World-frame velocity [m/s], shape (..., 2)."""
        return np.stack([np.multiply(self.speed, np.cos(self.heading)),
                         np.multiply(self.speed, np.sin(self.heading))], axis=-1)

    def position_xy(self) -> np.ndarray:
        """World-frame position [m], shape (..., 2)."""
        return np.stack(np.broadcast_arrays(np.asarray(self.x, dtype=float),
                                            np.asarray(self.y, dtype=float)), axis=-1)


class ObstacleModel(Protocol):
    """Interface of an obstacle motion model.

    A model class may set ``stackable: ClassVar[bool] = True`` when :func:`stack_models` can
    merge models of that class with different parameters into one batch model (the batch
    simulator then groups them by class); without it only equal models share a batch. A class
    may set ``reactive: ClassVar[bool] = False`` when :meth:`step` ignores ``robot_xy`` (the
    full-information reference then steps the obstacle once for all its candidate escapes).
    """

    def max_speed(self) -> float:
        """Largest speed the model can reach [m/s]."""

    def max_turn_rate(self) -> float:
        """Largest turn rate the model can use [rad/s]."""

    def step(self, state: ObstacleState, t: float, dt: float,
             robot_xy: np.ndarray) -> ObstacleState:
        """State after ``dt`` [s] from time ``t`` [s]."""


def _check(name: str, value: ArrayLike, *, low: float = 0.0, inclusive: bool = True) -> None:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or (np.any(arr < low) if inclusive else np.any(arr <= low)):
        bound = f'>= {low:g}' if inclusive else f'> {low:g}'
        raise ParameterError(name, f'must be finite and {bound}, got {value!r}')


def _advance(state: ObstacleState, t: float, dt: float, *, start_time: ArrayLike,
             speed: ArrayLike, accel: ArrayLike, desired_heading: ArrayLike | None,
             turn_rate: ArrayLike, turn_rate_cmd: ArrayLike | None = None,
             index: ArrayLike | None = None) -> ObstacleState:
    """Slew speed and heading toward their targets within the model's bounds, then move."""
    moving = t >= np.asarray(start_time, dtype=float)
    target_speed = np.where(moving, speed, 0.0)
    old_speed = np.asarray(state.speed, dtype=float)
    step_v = np.asarray(accel, dtype=float) * dt
    new_speed = old_speed + np.clip(target_speed - old_speed, -step_v, step_v)
    limit = np.asarray(turn_rate, dtype=float)
    if desired_heading is not None:
        error = np.asarray(wrap_angle(np.asarray(desired_heading) - state.heading))
        rate = np.clip(error / dt, -limit, limit)
    else:
        rate = np.clip(np.asarray(turn_rate_cmd, dtype=float), -limit, limit)
    rate = np.where(moving, rate, 0.0)
    x, y, heading = unicycle_step(state.x, state.y, state.heading, new_speed, rate, dt)
    return ObstacleState(x, y, heading, new_speed, rate, (new_speed - old_speed) / dt,
                         state.index if index is None else index)


@dataclass(frozen=True)
class ConstantVelocity:
    """Straight line at constant speed once ``start_time`` [s] is reached.

    Attributes:
        speed: Cruise speed [m/s].
        start_time: The obstacle is parked before this time [s].
        accel: Speed ramp [m/s^2] when starting (inf: instantaneous).
    """

    reactive: ClassVar[bool] = False  # ignores the robot
    stackable: ClassVar[bool] = True  # parameters stack into arrays
    speed: ArrayLike
    start_time: ArrayLike = 0.0
    accel: ArrayLike = math.inf

    def __post_init__(self) -> None:
        _check('speed', self.speed)
        _check('start_time', self.start_time)
        _check('accel', np.where(np.isinf(self.accel), 1.0, self.accel), inclusive=False)

    def max_speed(self) -> float:
        return float(np.max(self.speed))

    def max_turn_rate(self) -> float:
        return 0.0

    def step(self, state: ObstacleState, t: float, dt: float,
             robot_xy: np.ndarray) -> ObstacleState:
        return _advance(state, t, dt, start_time=self.start_time, speed=self.speed,
                        accel=self.accel, desired_heading=None, turn_rate=0.0,
                        turn_rate_cmd=0.0)


@dataclass(frozen=True)
class WaypointFollower:
    """Steers toward each waypoint in turn within ``turn_rate``; stops after the last one.

    Attributes:
        points: Waypoints [m].
        speed: Cruise speed [m/s].
        turn_rate: Turn-rate bound [rad/s].
        start_time: Parked before this time [s].
        accel: Speed ramp [m/s^2].
        tolerance: A waypoint is reached within this distance [m].
    """

    reactive: ClassVar[bool] = False  # ignores the robot
    stackable: ClassVar[bool] = False  # waypoints cannot be arrays
    points: tuple[tuple[float, float], ...]
    speed: float
    turn_rate: float
    start_time: float = 0.0
    accel: float = math.inf
    tolerance: float = 0.2

    def __post_init__(self) -> None:
        arr = np.asarray(self.points, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 1 or not np.all(np.isfinite(arr)):
            raise ParameterError('points',
                                 f'expected a list of finite [x, y], got {self.points!r}')
        object.__setattr__(self, 'points', tuple(map(tuple, arr.tolist())))
        _check('speed', self.speed)
        _check('turn_rate', self.turn_rate, inclusive=False)
        _check('start_time', self.start_time)
        _check('tolerance', self.tolerance, inclusive=False)

    def max_speed(self) -> float:
        return float(self.speed)

    def max_turn_rate(self) -> float:
        return float(self.turn_rate)

    def step(self, state: ObstacleState, t: float, dt: float,
             robot_xy: np.ndarray) -> ObstacleState:
        pts = np.asarray(self.points)
        index = np.asarray(state.index)
        goal = pts[np.minimum(index, len(pts) - 1)]
        dist = np.hypot(goal[..., 0] - state.x, goal[..., 1] - state.y)
        index = np.where((dist < self.tolerance) & (index < len(pts)), index + 1, index)
        goal = pts[np.minimum(index, len(pts) - 1)]
        desired = np.arctan2(goal[..., 1] - state.y, goal[..., 0] - state.x)
        speed = np.where(index >= len(pts), 0.0, self.speed)
        return _advance(state, t, dt, start_time=self.start_time, speed=speed,
                        accel=self.accel, desired_heading=desired, turn_rate=self.turn_rate,
                        index=index)


@dataclass(frozen=True)
class ZigZag:
    """Heading alternates between base +/- amplitude every ``half_period``, slewing at turn_rate.

    Attributes:
        speed: Cruise speed [m/s].
        base_heading: Mean heading [rad].
        amplitude: Heading swing each side [rad].
        half_period: Time on each leg [s].
        turn_rate: Turn-rate bound [rad/s].
        start_time: Parked before this time [s].
        accel: Speed ramp [m/s^2].
    """

    reactive: ClassVar[bool] = False  # ignores the robot
    stackable: ClassVar[bool] = True  # parameters stack into arrays
    speed: ArrayLike
    base_heading: ArrayLike
    amplitude: ArrayLike
    half_period: ArrayLike
    turn_rate: ArrayLike
    start_time: ArrayLike = 0.0
    accel: ArrayLike = math.inf

    def __post_init__(self) -> None:
        _check('speed', self.speed)
        _check('amplitude', self.amplitude)
        _check('half_period', self.half_period, inclusive=False)
        _check('turn_rate', self.turn_rate, inclusive=False)
        _check('start_time', self.start_time)

    def max_speed(self) -> float:
        return float(np.max(self.speed))

    def max_turn_rate(self) -> float:
        return float(np.max(self.turn_rate))

    def step(self, state: ObstacleState, t: float, dt: float,
             robot_xy: np.ndarray) -> ObstacleState:
        leg = np.floor(np.maximum(t - np.asarray(self.start_time), 0.0) / self.half_period)
        sign = np.where(np.mod(leg, 2.0) == 0.0, 1.0, -1.0)
        desired = np.asarray(self.base_heading) + sign * np.asarray(self.amplitude)
        return _advance(state, t, dt, start_time=self.start_time, speed=self.speed,
                        accel=self.accel, desired_heading=desired, turn_rate=self.turn_rate)


@dataclass(frozen=True)
class Pursuit:
    """Pure pursuit of the robot: turns toward it within ``turn_rate``.

    Attributes:
        speed: Cruise speed [m/s].
        turn_rate: Turn-rate bound [rad/s].
        start_time: Parked before this time [s].
        accel: Speed ramp [m/s^2].
    """

    reactive: ClassVar[bool] = True  # steers toward the robot
    stackable: ClassVar[bool] = True  # parameters stack into arrays
    speed: ArrayLike
    turn_rate: ArrayLike
    start_time: ArrayLike = 0.0
    accel: ArrayLike = math.inf

    def __post_init__(self) -> None:
        _check('speed', self.speed)
        _check('turn_rate', self.turn_rate, inclusive=False)
        _check('start_time', self.start_time)

    def max_speed(self) -> float:
        return float(np.max(self.speed))

    def max_turn_rate(self) -> float:
        return float(np.max(self.turn_rate))

    def step(self, state: ObstacleState, t: float, dt: float,
             robot_xy: np.ndarray) -> ObstacleState:
        robot_xy = np.asarray(robot_xy, dtype=float)
        desired = np.arctan2(robot_xy[..., 1] - state.y, robot_xy[..., 0] - state.x)
        return _advance(state, t, dt, start_time=self.start_time, speed=self.speed,
                        accel=self.accel, desired_heading=desired, turn_rate=self.turn_rate)


@dataclass(frozen=True)
class BoundedRandom:
    """Random piecewise-constant turn rate and speed, within bounds, reproducible by seed.

    Every ``segment`` seconds a new turn rate in [-turn_rate, turn_rate] and a new target speed
    in [speed_min, speed_max] are drawn; speed slews at ``accel``. The draws are made once at
    construction (``duration`` long), so :meth:`step` is a pure function.

    Attributes:
        speed_min: Lowest target speed [m/s].
        speed_max: Highest target speed [m/s].
        turn_rate: Turn-rate bound [rad/s].
        accel: Speed slew bound [m/s^2].
        segment: Time between draws [s].
        duration: Time covered by the draws [s] (the last draw is held after it).
        seed: Seed of the draws.
        start_time: Parked before this time [s].
    """

    reactive: ClassVar[bool] = False  # ignores the robot
    stackable: ClassVar[bool] = True  # stacks into a BoundedRandomBatch
    speed_min: float
    speed_max: float
    turn_rate: float
    accel: float
    segment: float
    duration: float
    seed: int
    start_time: float = 0.0

    def __post_init__(self) -> None:
        _check('speed_min', self.speed_min)
        _check('speed_max', self.speed_max)
        if self.speed_max < self.speed_min:
            raise ParameterError('speed_max', 'must be >= speed_min')
        _check('turn_rate', self.turn_rate, inclusive=False)
        _check('accel', self.accel, inclusive=False)
        _check('segment', self.segment, inclusive=False)
        _check('duration', self.duration, inclusive=False)
        n = int(math.ceil(self.duration / self.segment)) + 1
        rng = np.random.default_rng(self.seed)
        object.__setattr__(self, '_rates', rng.uniform(-self.turn_rate, self.turn_rate, n))
        object.__setattr__(self, '_speeds', rng.uniform(self.speed_min, self.speed_max, n))

    def max_speed(self) -> float:
        return float(self.speed_max)

    def max_turn_rate(self) -> float:
        return float(self.turn_rate)

    def step(self, state: ObstacleState, t: float, dt: float,
             robot_xy: np.ndarray) -> ObstacleState:
        rates, speeds = self._rates, self._speeds  # type: ignore[attr-defined]
        k = min(int(max(t - self.start_time, 0.0) // self.segment), len(rates) - 1)
        return _advance(state, t, dt, start_time=self.start_time, speed=speeds[k],
                        accel=self.accel, desired_heading=None, turn_rate=self.turn_rate,
                        turn_rate_cmd=rates[k])


@dataclass(frozen=True)
class BoundedRandomBatch:
    """Many :class:`BoundedRandom` obstacles stepped at once, one per element.

    Each element keeps its own table of draws (its own seed), so element i behaves exactly as
    the scalar model it was stacked from. Build it with :meth:`stack`.

    Attributes:
        rates: Turn-rate draws per element, shape (n, m) [rad/s] (short tables are padded with
            their last draw, which the scalar model holds anyway).
        speeds: Target-speed draws per element, shape (n, m) [m/s].
        counts: Number of draws of each element's own table, shape (n,).
        turn_rate: Turn-rate bound per element [rad/s].
        accel: Speed slew bound per element [m/s^2].
        segment: Time between draws per element [s].
        start_time: Parked before this time, per element [s].
        speed_max: Highest target speed per element [m/s].
    """

    reactive: ClassVar[bool] = False  # ignores the robot

    rates: np.ndarray
    speeds: np.ndarray
    counts: np.ndarray
    turn_rate: np.ndarray
    accel: np.ndarray
    segment: np.ndarray
    start_time: np.ndarray
    speed_max: np.ndarray

    def __post_init__(self) -> None:
        n = np.shape(self.counts)[0] if np.ndim(self.counts) == 1 else -1
        if n < 0 or np.shape(self.rates)[:1] != (n,) or np.shape(self.rates) != np.shape(
                self.speeds):
            raise ParameterError('rates', 'rates and speeds must be (n, m) tables and counts '
                                          '(n,)')
        _check('turn_rate', self.turn_rate, inclusive=False)
        _check('accel', self.accel, inclusive=False)
        _check('segment', self.segment, inclusive=False)
        _check('start_time', self.start_time)

    @classmethod
    def stack(cls, models: Sequence[BoundedRandom]) -> BoundedRandomBatch:
        """One batch model from scalar :class:`BoundedRandom` models (one element each)."""
        if not models:
            raise ParameterError('models', 'need at least one model to stack')
        tables = [(m._rates, m._speeds) for m in models]  # type: ignore[attr-defined]
        width = max(len(r) for r, _ in tables)

        def pad(a: np.ndarray) -> np.ndarray:
            return np.concatenate([a, np.full(width - len(a), a[-1])])

        def column(name: str) -> np.ndarray:
            return np.array([float(getattr(m, name)) for m in models])

        return cls(rates=np.stack([pad(r) for r, _ in tables]),
                   speeds=np.stack([pad(s) for _, s in tables]),
                   counts=np.array([len(r) for r, _ in tables]),
                   turn_rate=column('turn_rate'), accel=column('accel'),
                   segment=column('segment'), start_time=column('start_time'),
                   speed_max=column('speed_max'))

    def max_speed(self) -> float:
        return float(np.max(self.speed_max))

    def max_turn_rate(self) -> float:
        return float(np.max(self.turn_rate))

    def step(self, state: ObstacleState, t: float, dt: float,
             robot_xy: np.ndarray) -> ObstacleState:
        # Same index as the scalar model: min(int(max(t - start, 0) // segment), len - 1).
        k = np.minimum(np.floor_divide(np.maximum(t - self.start_time, 0.0), self.segment),
                       self.counts - 1).astype(np.intp)
        rows = np.arange(len(self.counts))
        return _advance(state, t, dt, start_time=self.start_time, speed=self.speeds[rows, k],
                        accel=self.accel, desired_heading=None, turn_rate=self.turn_rate,
                        turn_rate_cmd=self.rates[rows, k])


_ARRAY_MODELS = (ConstantVelocity, ZigZag, Pursuit)


def stack_models(models: Sequence[ObstacleModel]) -> ObstacleModel:
    """One model driving element i as ``models[i]`` drives a single obstacle.

    ConstantVelocity, ZigZag and Pursuit stack their parameters into arrays; BoundedRandom
    becomes a :class:`BoundedRandomBatch`; WaypointFollower (whose waypoints cannot be arrays)
    and any other model stack only when all models are equal.

    Raises:
        ParameterError: Empty input, mixed model types, or unequal unstackable models.
    """
    if not models:
        raise ParameterError('models', 'need at least one model to stack')
    kind = type(models[0])
    if any(type(m) is not kind for m in models):
        raise ParameterError('models', 'cannot stack different obstacle model types: '
                                       + ', '.join(sorted({type(m).__name__ for m in models})))
    if kind is BoundedRandom:
        return BoundedRandomBatch.stack(models)  # type: ignore[arg-type]
    if kind in _ARRAY_MODELS:
        return kind(**{f.name: np.array([np.asarray(getattr(m, f.name), dtype=float)
                                         for m in models])
                       for f in fields(kind)})  # type: ignore[call-arg]
    if all(m == models[0] for m in models):
        return models[0]
    raise ParameterError('models', f'{kind.__name__} models with different parameters cannot '
                                   'be stacked')


def take_model(model: ObstacleModel, index: np.ndarray, n: int) -> ObstacleModel:
    """The stacked ``model`` (of ``n`` elements) restricted to, or repeated along, ``index``."""
    changes = {f.name: getattr(model, f.name)[index] for f in fields(model)  # type: ignore
               if isinstance(getattr(model, f.name), np.ndarray)
               and getattr(model, f.name).shape[:1] == (n,)}
    return replace(model, **changes) if changes else model  # type: ignore[type-var]


def stack_states(states: Sequence[ObstacleState]) -> ObstacleState:
    """One state of arrays (n,) from ``n`` scalar states."""
    def column(name: str, dtype: type = float) -> np.ndarray:
        return np.array([getattr(s, name) for s in states], dtype=dtype)

    return ObstacleState(column('x'), column('y'), column('heading'), column('speed'),
                         column('turn_rate'), column('accel'), column('index', int))


def take_state(state: ObstacleState, index: np.ndarray) -> ObstacleState:
    """A state of arrays restricted to, or repeated along, ``index``."""
    return ObstacleState(*(np.asarray(getattr(state, f.name))[index] for f in fields(state)))


MODEL_TYPES = {
    'constant_velocity': ConstantVelocity,
    'waypoints': WaypointFollower,
    'zigzag': ZigZag,
    'pursuit': Pursuit,
    'random': BoundedRandom,
}
"""Scenario-file names of the obstacle models."""
