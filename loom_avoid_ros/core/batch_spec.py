"""What a batch of encounters is (:class:`BatchSpec`) and what it gives (:class:`BatchSummary`).

Split from :mod:`.batch` (the time loop); every public name here is importable from there too.
A batch has one or more obstacles per encounter: ``obstacle_start``/``obstacle`` is the first
(what a single-obstacle batch has always had), ``more_obstacles`` the others, all encounters of
one batch having the same number (:func:`group_scenarios` groups them by it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from .controller import ControllerConfig
from .errors import ParameterError
from .metrics import SUMMARY_KEYS
from .obstacles import ObstacleModel, ObstacleState, stack_models, stack_states, take_model
from .obstacles import take_state
from .params import AvoidanceParams
from .perception import PerceptionConfig
from .scenario import Scenario
from .tracking import TrackingGains, Trajectory
from .unicycle import RobotLimits, UnicycleState

__all__ = ['EXTRA_KEYS', 'BATCH_SUMMARY_KEYS', 'PER_OBSTACLE_KEYS', 'COLUMN_NAMES',
           'BOUND_TOLERANCE', 'BatchSpec', 'BatchSummary', 'CommandOverride',
           'ObstacleTrack', 'group_scenarios', 'scenario_obstacles']

EXTRA_KEYS = (
    'min_margin', 't_closest', 't_enter', 'saturated_time_fraction', 'rejoin_time',
    'outside_avoidance_set', 'obstacle_max_speed', 'obstacle_max_turn_rate',
    'obstacle_max_accel', 'obstacle_within_bounds', 'robot_min_speed', 'robot_max_speed',
    'robot_speed_within_bounds', 'theorem_applies')
"""Per-encounter metrics beyond :data:`~.metrics.SUMMARY_KEYS`:

* min_margin [m]: min over the run of rho - max(r, -tau_safe rho_dot); <= 0 iff T was entered
  (T = {rho <= r} U {loom <= -1/tau_safe}).
* t_closest [s]: time of rho_min; t_enter [s]: first time in T (nan: never).
* saturated_time_fraction: saturated steps / all steps.
* rejoin_time [s]: from t_closest until the tracking error (distance to the virtual target)
  is back within the rejoin tolerance for good; inf if it is not by the end of the run.
* outside_avoidance_set: the true initial state is outside A (regions.in_avoidance_set).
* obstacle_max_speed [m/s], obstacle_max_turn_rate [rad/s], obstacle_max_accel [m/s^2]: over
  the obstacle states the run observed; obstacle_within_bounds: all within V_o,max,
  psi_dot_o,max and a_o,max (Assumptions 1 and 4).
* robot_min_speed, robot_max_speed [m/s]; robot_speed_within_bounds: in [V_r,min, V_r,max].
* theorem_applies: outside A at the start, obstacle within bounds, robot speed within bounds.
"""

BATCH_SUMMARY_KEYS = SUMMARY_KEYS + EXTRA_KEYS
"""Fields of :class:`BatchSummary` (its per-encounter metrics), in order."""

COLUMN_NAMES = ('t', 'robot_x', 'robot_y', 'robot_yaw', 'robot_v', 'robot_w', 'obstacle_x',
                'obstacle_y', 'obstacle_heading', 'obstacle_speed', 'rho', 'rho_dot', 'u_ca',
                'v_cmd', 'w_cmd', 'engaged', 'saturated')
"""Per-step columns recorded with ``record=True`` (names as in :class:`~.simulate.SimResult`)."""

PER_OBSTACLE_KEYS = ('rho_min', 'tau_min', 'min_margin', 'entered_anti_target', 'collided')
"""Per-obstacle metrics of :attr:`BatchSummary.per_obstacle` (arrays (n, N), obstacle axis
last; the metrics of the same name are over all obstacles)."""

BOUND_TOLERANCE = 1e-9
"""Slack on the assumption checks (rounding of the models' own clipping) [SI units]."""


class CommandOverride(Protocol):
    """Replaces the command of some encounters (the full-information reference's manoeuvres)."""

    def take(self, index: np.ndarray) -> CommandOverride:
        """The override restricted to, or repeated along, ``index``."""

    def command(self, t: float, robot: UnicycleState, obstacle: ObstacleState, v: np.ndarray,
                omega: np.ndarray, limits: RobotLimits, params: AvoidanceParams,
                dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(v [m/s], omega [rad/s]) to send at time ``t`` [s] instead of (v, omega).

        ``robot`` and ``obstacle`` are the true states (the reference has full information).
        """


@dataclass(frozen=True)
class BatchSpec:
    """A group of encounters as arrays of one length n.

    They share everything but their initial states, obstacle parameters and seeds.

    Attributes:
        dt: Control period [s].
        steps: Number of control steps.
        params: Law parameters.
        controller: Controller tuning.
        tracking: Tracking gains.
        limits: Robot limits.
        perception: Camera realism.
        trajectory: The mission.
        robot_start: Initial robot states, arrays (n,).
        obstacle_start: Initial obstacle states, arrays (n,).
        obstacle: Obstacle model with per-element parameters (see ``obstacles.stack_models``).
        seeds: Per-encounter seeds, (n,) integers.
        more_obstacles: The obstacles after the first, each a track of arrays (n,) (empty for
            single-obstacle encounters, which run exactly as they always have).
        selection: The multi-obstacle rule (a ``multi_threat.SelectionConfig``; None: its
            defaults; unused with one obstacle).
    """

    dt: float
    steps: int
    params: AvoidanceParams
    controller: ControllerConfig
    tracking: TrackingGains
    limits: RobotLimits
    perception: PerceptionConfig
    trajectory: Trajectory
    robot_start: UnicycleState
    obstacle_start: ObstacleState
    obstacle: ObstacleModel
    seeds: np.ndarray
    more_obstacles: tuple[ObstacleTrack, ...] = ()
    selection: Any = None

    @property
    def n(self) -> int:
        """Number of encounters."""
        return int(len(self.seeds))

    @property
    def n_obstacles(self) -> int:
        """Number of obstacles per encounter."""
        return 1 + len(self.more_obstacles)

    def tracks(self) -> tuple[ObstacleTrack, ...]:
        """Every obstacle, the first included."""
        return (ObstacleTrack(self.obstacle_start, self.obstacle),) + self.more_obstacles

    @classmethod
    def from_scenarios(cls, scenarios: Sequence[Scenario]) -> BatchSpec:
        """Stack compatible scenarios (same rate, duration, gains, camera, mission).

        Scenarios may have different numbers of obstacles (see :class:`ObstacleTrack`), whose
        models must stack track by track.

        Raises:
            ParameterError: No scenarios, or scenarios that differ in a shared part.
        """
        if not scenarios:
            raise ParameterError('scenarios', 'need at least one scenario')
        first = scenarios[0]
        for s in scenarios[1:]:
            if _shared_key(s)[:_BASE] != _shared_key(first)[:_BASE]:
                raise ParameterError('scenarios', f'{s.name} cannot share a batch with '
                                                  f'{first.name} (see group_scenarios)')

        def column(states: Sequence[Any], name: str) -> np.ndarray:
            return np.array([float(getattr(x, name)) for x in states])

        robots = [s.robot_start for s in scenarios]
        obstacles = [scenario_obstacles(s) for s in scenarios]
        width = max(len(o) for o in obstacles)
        # An encounter with fewer obstacles is padded with copies of its first one, marked
        # absent (never seen by the camera, left out of every metric).
        padded = [o + [o[0]] * (width - len(o)) for o in obstacles]
        tracks = tuple(ObstacleTrack(
            stack_states([o[k][0] for o in padded]), stack_models([o[k][1] for o in padded]),
            None if k == 0 or all(len(o) > k for o in obstacles) else
            np.array([len(o) > k for o in obstacles])) for k in range(width))
        return cls(
            dt=first.dt, steps=first.steps, params=first.params, controller=first.controller,
            tracking=first.tracking, limits=first.limits, perception=first.perception,
            trajectory=first.trajectory,
            robot_start=UnicycleState(*(column(robots, k) for k in ('x', 'y', 'yaw', 'v', 'w'))),
            obstacle_start=tracks[0].start, obstacle=tracks[0].model,
            seeds=np.array([s.seed for s in scenarios], dtype=np.int64),
            more_obstacles=tracks[1:], selection=getattr(first, 'selection', None))

    def take(self, index: np.ndarray) -> BatchSpec:
        """The encounters at ``index`` (a subset, or repeats: one encounter run many times)."""
        index = np.asarray(index, dtype=np.intp)
        robot = UnicycleState(*(np.asarray(getattr(self.robot_start, f.name))[index]
                                for f in dataclasses.fields(UnicycleState)))
        return dataclasses.replace(
            self, robot_start=robot, obstacle_start=take_state(self.obstacle_start, index),
            obstacle=take_model(self.obstacle, index, self.n), seeds=self.seeds[index],
            more_obstacles=tuple(o.take(index, self.n) for o in self.more_obstacles))


@dataclass(frozen=True)
class ObstacleTrack:
    """One obstacle of every encounter of a batch.

    Attributes:
        start: Initial states, arrays (n,).
        model: Motion model with per-element parameters (see ``obstacles.stack_models``).
        present: (n,) whether the encounter has this obstacle (None: all have it); an absent
            one is a placeholder the camera never sees and the metrics leave out.
    """

    start: ObstacleState
    model: ObstacleModel
    present: np.ndarray | None = None

    def take(self, index: np.ndarray, n: int) -> ObstacleTrack:
        """The elements at ``index`` of a track of ``n``."""
        return ObstacleTrack(take_state(self.start, index), take_model(self.model, index, n),
                             None if self.present is None else self.present[index])

    def presence(self, n: int) -> np.ndarray:
        """(n,) whether each encounter has this obstacle."""
        return np.ones(n, dtype=bool) if self.present is None else self.present


def scenario_obstacles(s: Scenario) -> list[tuple[ObstacleState, ObstacleModel]]:
    """(start, model) of every obstacle of a scenario, the first (``obstacle``) first."""
    more = getattr(s, 'more_obstacles', ())
    return [(s.obstacle_start, s.obstacle)] + [(o.start, o.model) for o in more]


def _model_key(model: ObstacleModel) -> Any:
    return type(model) if bool(getattr(type(model), 'stackable', False)) else model


_BASE = 10   # _shared_key: rate ... mission, the selection rule, the first obstacle's model


def _shared_key(s: Scenario) -> tuple[Any, ...]:
    return (s.dt, s.steps, s.params, s.controller, s.tracking, s.limits, s.perception,
            s.trajectory, getattr(s, 'selection', None)) + tuple(
        _model_key(m) for _, m in scenario_obstacles(s))


def group_scenarios(scenarios: Sequence[Scenario]) -> list[tuple[np.ndarray, BatchSpec]]:
    """Split scenarios into batches that can run together.

    Returns:
        (indices into ``scenarios``, batch) pairs, in order of first appearance.
    """
    groups: dict[Any, list[int]] = {}
    for i, s in enumerate(scenarios):
        try:
            key = _shared_key(s)
            hash(key)
        except TypeError:  # an unhashable custom model: run it alone
            key = ('alone', i)
        groups.setdefault(key, []).append(i)
    return [(np.array(idx), BatchSpec.from_scenarios([scenarios[i] for i in idx]))
            for idx in groups.values()]


@dataclass(frozen=True)
class BatchSummary:
    """Outcome of a batch: per-encounter metrics, one element per encounter, in order.

    Metrics of :func:`~.metrics.summarize` first, then :data:`EXTRA_KEYS` (units and meaning
    there); every metric is an array (n,).

    With several obstacles per encounter, rho_min, tau_min, min_margin, t_closest and t_enter
    are over all obstacles, entered_anti_target and collided hold if they hold for any
    obstacle, the obstacle bounds are checked on every obstacle, and outside_avoidance_set
    means outside A with respect to every obstacle.

    Attributes:
        columns: With ``record=True``: per-step arrays (n, steps) keyed by
            :data:`COLUMN_NAMES` (the first obstacle's); otherwise empty.
        per_obstacle: :data:`PER_OBSTACLE_KEYS` -> arrays (n, N) (a simulated batch has them;
            empty where a summary was assembled from the metrics alone).
    """

    rho_min: np.ndarray
    tau_min: np.ndarray
    entered_anti_target: np.ndarray
    collided: np.ndarray
    max_abs_u_ca: np.ndarray
    engaged_time: np.ndarray
    engagements: np.ndarray
    saturated_fraction: np.ndarray
    max_tracking_error: np.ndarray
    sim_duration: np.ndarray
    min_margin: np.ndarray
    t_closest: np.ndarray
    t_enter: np.ndarray
    saturated_time_fraction: np.ndarray
    rejoin_time: np.ndarray
    outside_avoidance_set: np.ndarray
    obstacle_max_speed: np.ndarray
    obstacle_max_turn_rate: np.ndarray
    obstacle_max_accel: np.ndarray
    obstacle_within_bounds: np.ndarray
    robot_min_speed: np.ndarray
    robot_max_speed: np.ndarray
    robot_speed_within_bounds: np.ndarray
    theorem_applies: np.ndarray
    columns: dict[str, np.ndarray] = field(default_factory=dict)
    per_obstacle: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of encounters."""
        return int(len(self.rho_min))

    def metrics(self) -> dict[str, np.ndarray]:
        """The metric arrays keyed by :data:`BATCH_SUMMARY_KEYS` (no columns)."""
        return {key: getattr(self, key) for key in BATCH_SUMMARY_KEYS}

    @classmethod
    def from_metrics(cls, metrics: dict[str, np.ndarray],
                     columns: dict[str, np.ndarray] | None = None,
                     per_obstacle: dict[str, np.ndarray] | None = None) -> BatchSummary:
        """From arrays keyed by :data:`BATCH_SUMMARY_KEYS` (all of them)."""
        missing = [key for key in BATCH_SUMMARY_KEYS if key not in metrics]
        if missing:
            raise ParameterError('metrics', f'missing {", ".join(missing)}')
        return cls(**{key: np.asarray(metrics[key]) for key in BATCH_SUMMARY_KEYS},
                   columns=dict(columns or {}), per_obstacle=dict(per_obstacle or {}))

    @classmethod
    def concatenate(cls, parts: Sequence[BatchSummary]) -> BatchSummary:
        """Encounters of ``parts`` one after the other (columns only if every part has them).

        Per-obstacle metrics are kept if every part has them; parts with fewer obstacles are
        padded (nan, or False for the flags).
        """
        if not parts:
            raise ParameterError('parts', 'need at least one summary')
        columns = ({k: np.concatenate([p.columns[k] for p in parts]) for k in parts[0].columns}
                   if all(p.columns for p in parts) else {})
        per: dict[str, np.ndarray] = {}
        if all(p.per_obstacle for p in parts):
            width = max(p.per_obstacle['rho_min'].shape[1] for p in parts)
            per = {k: np.concatenate([_pad(p.per_obstacle[k], width) for p in parts])
                   for k in PER_OBSTACLE_KEYS}
        return cls.from_metrics({k: np.concatenate([getattr(p, k) for p in parts])
                                 for k in BATCH_SUMMARY_KEYS}, columns, per)

    def take(self, index: np.ndarray) -> BatchSummary:
        """The encounters at ``index`` (metrics, columns and per-obstacle metrics)."""
        index = np.asarray(index, dtype=np.intp)
        return BatchSummary.from_metrics({k: v[index] for k, v in self.metrics().items()},
                                         {k: v[index] for k, v in self.columns.items()},
                                         {k: v[index] for k, v in self.per_obstacle.items()})

    def obstacle_summaries(self, i: int) -> list[dict[str, Any]]:
        """Encounter ``i``'s per-obstacle metrics as plain values, one dict per obstacle."""
        if not self.per_obstacle:
            return []
        width = self.per_obstacle['rho_min'].shape[1]
        return [{k: (bool(self.per_obstacle[k][i, j]) if self.per_obstacle[k].dtype == bool
                     else float(self.per_obstacle[k][i, j])) for k in PER_OBSTACLE_KEYS}
                for j in range(width) if not np.isnan(self.per_obstacle['rho_min'][i, j])]

    def encounter_summary(self, i: int) -> dict[str, Any]:
        """Encounter ``i``'s metrics as plain Python values (``SUMMARY_KEYS`` first)."""
        out: dict[str, Any] = {}
        for key in BATCH_SUMMARY_KEYS:
            value = getattr(self, key)[i]
            out[key] = (bool(value) if value.dtype == bool else
                        int(value) if np.issubdtype(value.dtype, np.integer) else float(value))
        return out




def _pad(a: np.ndarray, width: int) -> np.ndarray:
    """(n, k) -> (n, width): nan (or False) in the missing obstacle columns."""
    if a.shape[1] == width:
        return a
    shape = (a.shape[0], width - a.shape[1])
    fill = np.zeros(shape, dtype=bool) if a.dtype == bool else np.full(shape, np.nan)
    return np.concatenate([a, fill], axis=1)
