"""Vectorised closed-loop simulation: thousands of encounters at once, one time loop.

Each step does, on arrays with one element per encounter, exactly what
:func:`~.simulate.simulate` does for one: the camera model (:class:`~.perception.PerceptionModel`
logic, with each encounter's own noise and dropout streams), the tracking controller
(:func:`~.tracking.tracking_command`), the controller the nodes run
(:func:`~.controller.controller_step`), the robot with its limits under a zero-order hold
(:func:`~.unicycle.robot_step`) and the obstacle model's ``step``. Nothing of the law is
re-implemented here, so encounter i of a batch gives the outcome of ``simulate()`` on scenario i.

Instead of per-step columns (which would not fit in memory for 10^4 encounters) the loop keeps
running metrics: those of :func:`~.metrics.summarize` plus what a safety campaign needs (whether
the theorem's assumptions hold, the anti-target margin, time to rejoin the path).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from .controller import ControlInputs, ControllerConfig, controller_step, initial_state
from .errors import ParameterError
from .geometry import los_geometry
from .metrics import SUMMARY_KEYS
from .obstacles import ObstacleModel, ObstacleState, stack_models, stack_states, take_model
from .obstacles import take_state
from .params import AvoidanceParams
from .perception import PerceptionConfig, PerceptionModel
from .regions import in_avoidance_set
from .scenario import Scenario
from .tracking import TrackingGains, Trajectory, tracking_command
from .unicycle import RobotLimits, UnicycleState, robot_step

__all__ = ['EXTRA_KEYS', 'BATCH_SUMMARY_KEYS', 'COLUMN_NAMES', 'BOUND_TOLERANCE', 'BatchSpec',
           'BatchSummary', 'CommandOverride', 'group_scenarios', 'run_spec', 'simulate_batch']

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

    @property
    def n(self) -> int:
        """Number of encounters."""
        return int(len(self.seeds))

    @classmethod
    def from_scenarios(cls, scenarios: Sequence[Scenario]) -> BatchSpec:
        """Stack compatible scenarios (same rate, duration, gains, camera, mission).

        Raises:
            ParameterError: No scenarios, or scenarios that differ in a shared part.
        """
        if not scenarios:
            raise ParameterError('scenarios', 'need at least one scenario')
        first = scenarios[0]
        for s in scenarios[1:]:
            if _shared_key(s) != _shared_key(first):
                raise ParameterError('scenarios', f'{s.name} cannot share a batch with '
                                                  f'{first.name} (see group_scenarios)')

        def column(states: Sequence[Any], name: str) -> np.ndarray:
            return np.array([float(getattr(x, name)) for x in states])

        robots = [s.robot_start for s in scenarios]
        return cls(
            dt=first.dt, steps=first.steps, params=first.params, controller=first.controller,
            tracking=first.tracking, limits=first.limits, perception=first.perception,
            trajectory=first.trajectory,
            robot_start=UnicycleState(*(column(robots, k) for k in ('x', 'y', 'yaw', 'v', 'w'))),
            obstacle_start=stack_states([s.obstacle_start for s in scenarios]),
            obstacle=stack_models([s.obstacle for s in scenarios]),
            seeds=np.array([s.seed for s in scenarios], dtype=np.int64))

    def take(self, index: np.ndarray) -> BatchSpec:
        """The encounters at ``index`` (a subset, or repeats: one encounter run many times)."""
        index = np.asarray(index, dtype=np.intp)
        robot = UnicycleState(*(np.asarray(getattr(self.robot_start, f.name))[index]
                                for f in dataclasses.fields(UnicycleState)))
        return dataclasses.replace(
            self, robot_start=robot, obstacle_start=take_state(self.obstacle_start, index),
            obstacle=take_model(self.obstacle, index, self.n), seeds=self.seeds[index])


def _shared_key(s: Scenario) -> tuple[Any, ...]:
    model = s.obstacle
    stackable = bool(getattr(type(model), 'stackable', False))
    return (s.dt, s.steps, s.params, s.controller, s.tracking, s.limits, s.perception,
            s.trajectory, type(model) if stackable else model)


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

    Attributes:
        columns: With ``record=True``: per-step arrays (n, steps) keyed by
            :data:`COLUMN_NAMES`; otherwise empty.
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

    @property
    def n(self) -> int:
        """Number of encounters."""
        return int(len(self.rho_min))

    def metrics(self) -> dict[str, np.ndarray]:
        """The metric arrays keyed by :data:`BATCH_SUMMARY_KEYS` (no columns)."""
        return {key: getattr(self, key) for key in BATCH_SUMMARY_KEYS}

    @classmethod
    def from_metrics(cls, metrics: dict[str, np.ndarray],
                     columns: dict[str, np.ndarray] | None = None) -> BatchSummary:
        """From arrays keyed by :data:`BATCH_SUMMARY_KEYS` (all of them)."""
        missing = [key for key in BATCH_SUMMARY_KEYS if key not in metrics]
        if missing:
            raise ParameterError('metrics', f'missing {", ".join(missing)}')
        return cls(**{key: np.asarray(metrics[key]) for key in BATCH_SUMMARY_KEYS},
                   columns=dict(columns or {}))

    @classmethod
    def concatenate(cls, parts: Sequence[BatchSummary]) -> BatchSummary:
        """Encounters of ``parts`` one after the other (columns only if every part has them)."""
        if not parts:
            raise ParameterError('parts', 'need at least one summary')
        columns = ({k: np.concatenate([p.columns[k] for p in parts]) for k in parts[0].columns}
                   if all(p.columns for p in parts) else {})
        return cls.from_metrics({k: np.concatenate([getattr(p, k) for p in parts])
                                 for k in BATCH_SUMMARY_KEYS}, columns)

    def take(self, index: np.ndarray) -> BatchSummary:
        """The encounters at ``index`` (metrics and columns)."""
        index = np.asarray(index, dtype=np.intp)
        return BatchSummary.from_metrics({k: v[index] for k, v in self.metrics().items()},
                                         {k: v[index] for k, v in self.columns.items()})

    def encounter_summary(self, i: int) -> dict[str, Any]:
        """Encounter ``i``'s metrics as plain Python values (``SUMMARY_KEYS`` first)."""
        out: dict[str, Any] = {}
        for key in BATCH_SUMMARY_KEYS:
            value = getattr(self, key)[i]
            out[key] = (bool(value) if value.dtype == bool else
                        int(value) if np.issubdtype(value.dtype, np.integer) else float(value))
        return out


# Per-encounter random streams of the camera --------------------------------------------------

class _Streams:
    """Stands in for the camera's ``numpy.random.Generator`` over a batch.

    Element e of every draw comes from encounter e's own generator, seeded as a scalar
    ``PerceptionModel(seed=e_seed)`` seeds it, so a batch sees the noise each scalar run sees.
    Draws are made ``block`` steps ahead.
    """

    def __init__(self, seeds: np.ndarray, which: int, width: int, block: int,
                 active: bool) -> None:
        self._n = len(seeds)
        self._width = width
        self._block = block
        self._active = active
        self._gens = ([np.random.default_rng(np.random.SeedSequence(int(s)).spawn(2)[which])
                       for s in seeds] if active else [])
        self._buffer = np.zeros((0, 0, 0))
        self._next = 0

    def _draw(self) -> np.ndarray:
        if not self._active:  # ideal camera: the values are multiplied by zero anyway
            return np.zeros((self._width, self._n))
        if self._buffer.size == 0 or self._next >= self._buffer.shape[1]:
            shape = (self._block, self._width)
            if self._width == 3:
                rows = [g.standard_normal(shape) for g in self._gens]
            else:
                rows = [g.random(self._block)[:, None] for g in self._gens]
            self._buffer = np.stack(rows)           # (n, block, width)
            self._next = 0
        out = self._buffer[:, self._next, :].T      # (width, n)
        self._next += 1
        return out

    def standard_normal(self, size: tuple[int, ...]) -> np.ndarray:
        """Next (3, n) normal draw (one triplet per encounter)."""
        return self._draw()

    def random(self, size: tuple[int, ...]) -> np.ndarray:
        """Next (n,) uniform draw in [0, 1) (one per encounter)."""
        return self._draw()[0]


def _batch_camera(config: PerceptionConfig, seeds: np.ndarray, block: int = 64
                  ) -> PerceptionModel:
    """:class:`PerceptionModel` over a batch, with per-encounter noise and dropout streams.

    Same streams as a scalar ``PerceptionModel(seed=e_seed)``: SeedSequence(seed).spawn(2)
    gives noise, then dropouts.
    """
    noisy = (config.los_noise_std > 0.0 or config.los_rate_noise_std > 0.0
             or config.loom_noise_std > 0.0)
    return PerceptionModel(config, shape=(len(seeds),), streams=(
        _Streams(seeds, 0, 3, block, noisy), _Streams(seeds, 1, 1, block, config.dropout > 0.0)))


# Running metrics -------------------------------------------------------------------------------

class _Metrics:
    """Per-encounter metrics accumulated step by step (same definitions as ``summarize``)."""

    def __init__(self, n: int, params: AvoidanceParams, dt: float, steps: int,
                 rejoin_tolerance: float) -> None:
        self.p, self.dt, self.steps, self.tol = params, dt, steps, rejoin_tolerance
        inf = np.full(n, np.inf)
        self.rho_min, self.tau_min, self.margin = inf.copy(), inf.copy(), inf.copy()
        self.t_closest = np.zeros(n)
        self.t_enter = np.full(n, np.nan)
        self.collided = np.zeros(n, dtype=bool)
        self.entered = np.zeros(n, dtype=bool)
        self.u_ca = np.zeros(n)
        self.n_engaged = np.zeros(n, dtype=np.int64)
        self.n_sat_engaged = np.zeros(n, dtype=np.int64)
        self.n_saturated = np.zeros(n, dtype=np.int64)
        self.starts = np.zeros(n, dtype=np.int64)
        self.prev_engaged = np.zeros(n, dtype=bool)
        self.err_max = np.zeros(n)
        self.last_bad = np.full(n, -np.inf)
        self.err_last = np.zeros(n)
        self.o_speed = np.zeros(n)
        self.o_turn = np.zeros(n)
        self.o_accel = np.zeros(n)
        self.r_vmin, self.r_vmax = inf.copy(), -inf
        self.outside_a = np.zeros(n, dtype=bool)

    def start(self, rho: np.ndarray, rho_dot: np.ndarray, los: np.ndarray,
              robot: UnicycleState) -> None:
        """Record whether the true initial state is outside the avoidance set A."""
        with np.errstate(divide='ignore', invalid='ignore'):
            loom = np.where(rho > 0.0, np.minimum(rho_dot / rho, 0.0), np.nan)
        self.outside_a = ~in_avoidance_set(self.p, rho=rho, loom=loom, heading=robot.yaw,
                                           los=los, speed=robot.v)

    def update(self, t: float, rho: np.ndarray, rho_dot: np.ndarray, robot: UnicycleState,
               obstacle: ObstacleState, u_ca: np.ndarray, engaged: np.ndarray,
               saturated: np.ndarray, err: np.ndarray) -> None:
        p = self.p
        with np.errstate(divide='ignore', invalid='ignore'):
            approaching = rho_dot < 0.0
            ttc = np.where(approaching, rho / -rho_dot, np.inf)
            loom = np.where(rho > 0.0, np.minimum(rho_dot / rho, 0.0), -np.inf)
            margin = np.where(np.isfinite(rho_dot),
                              rho - np.maximum(p.r, -p.tau_safe * rho_dot), -p.r)
        closer = rho < self.rho_min
        self.t_closest = np.where(closer, t, self.t_closest)
        self.rho_min = np.where(closer, rho, self.rho_min)
        np.minimum(self.tau_min, ttc, out=self.tau_min)
        np.minimum(self.margin, margin, out=self.margin)
        hit = rho <= p.r
        inside = hit | (loom <= -1.0 / p.tau_safe)
        self.t_enter = np.where(inside & ~(self.collided | self.entered), t, self.t_enter)
        self.collided |= hit
        self.entered |= inside
        np.maximum(self.u_ca, np.abs(u_ca), out=self.u_ca)
        self.n_engaged += engaged
        self.n_sat_engaged += saturated & engaged
        self.n_saturated += saturated
        self.starts += engaged & ~self.prev_engaged
        self.prev_engaged = engaged
        np.maximum(self.err_max, err, out=self.err_max)
        self.last_bad = np.where(err > self.tol, t, self.last_bad)
        self.err_last = err
        np.maximum(self.o_speed, np.abs(obstacle.speed), out=self.o_speed)
        np.maximum(self.o_turn, np.abs(obstacle.turn_rate), out=self.o_turn)
        np.maximum(self.o_accel, np.abs(obstacle.accel), out=self.o_accel)
        np.minimum(self.r_vmin, robot.v, out=self.r_vmin)
        np.maximum(self.r_vmax, robot.v, out=self.r_vmax)

    def result(self) -> BatchSummary:
        p, dt, tol = self.p, self.dt, BOUND_TOLERANCE
        n_eng = self.n_engaged
        with np.errstate(divide='ignore', invalid='ignore'):
            sat_frac = np.where(n_eng > 0, self.n_sat_engaged / np.maximum(n_eng, 1), 0.0)
        rejoined = np.maximum(self.last_bad + dt - self.t_closest, 0.0)
        rejoin = np.where(self.err_last > self.tol, np.inf, rejoined)
        obstacle_ok = ((self.o_speed <= p.v_o_max + tol) & (self.o_turn <= p.psi_dot_o_max + tol)
                       & (self.o_accel <= p.a_o_max + tol))
        robot_ok = (self.r_vmin >= p.v_r_min - tol) & (self.r_vmax <= p.v_r_max + tol)
        t_last = (self.steps - 1) * dt
        return BatchSummary.from_metrics({
            'rho_min': self.rho_min, 'tau_min': self.tau_min,
            'entered_anti_target': self.collided | self.entered, 'collided': self.collided,
            'max_abs_u_ca': self.u_ca, 'engaged_time': n_eng * dt, 'engagements': self.starts,
            'saturated_fraction': sat_frac, 'max_tracking_error': self.err_max,
            'sim_duration': np.full(len(n_eng), t_last - 0.0 + dt),
            'min_margin': self.margin, 't_closest': self.t_closest, 't_enter': self.t_enter,
            'saturated_time_fraction': self.n_saturated / self.steps,
            'rejoin_time': rejoin, 'outside_avoidance_set': self.outside_a,
            'obstacle_max_speed': self.o_speed, 'obstacle_max_turn_rate': self.o_turn,
            'obstacle_max_accel': self.o_accel, 'obstacle_within_bounds': obstacle_ok,
            'robot_min_speed': self.r_vmin, 'robot_max_speed': self.r_vmax,
            'robot_speed_within_bounds': robot_ok,
            'theorem_applies': self.outside_a & obstacle_ok & robot_ok,
        })


# The loop ------------------------------------------------------------------------------------

def _range_and_rate(robot_xy: np.ndarray, robot_vxy: np.ndarray, obstacle_xy: np.ndarray,
                    obstacle_vxy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """True rho [m] and rho_dot [m/s], with the operations of ``los_geometry`` (same bits).

    The LOS angle and rate, which the metrics do not need, are left out.
    """
    dx = obstacle_xy[..., 0] - robot_xy[..., 0]
    dy = obstacle_xy[..., 1] - robot_xy[..., 1]
    dvx = obstacle_vxy[..., 0] - robot_vxy[..., 0]
    dvy = obstacle_vxy[..., 1] - robot_vxy[..., 1]
    rho = np.hypot(dx, dy)
    with np.errstate(divide='ignore', invalid='ignore'):
        rho_dot = np.where(rho > 0.0, (dx * dvx + dy * dvy) / rho, np.nan)
    return rho, rho_dot


def _run_chunk(spec: BatchSpec, *, avoidance: bool, controller: ControllerConfig,
               override: CommandOverride | None, record: bool, rejoin_tolerance: float,
               tracking_only: bool) -> BatchSummary:
    n, dt, steps, params = spec.n, spec.dt, spec.steps, spec.params
    camera = None if tracking_only else _batch_camera(spec.perception, spec.seeds)
    state = initial_state((n,))
    robot, obstacle = spec.robot_start, spec.obstacle_start
    v_prev = np.asarray(robot.v, dtype=float).copy()
    metrics = _Metrics(n, params, dt, steps, rejoin_tolerance)
    cols = {k: np.zeros((n, steps)) for k in COLUMN_NAMES} if record else {}
    zeros, falses = np.zeros(n), np.zeros(n, dtype=bool)
    accel, last_t, last_v = zeros, 0.0, v_prev
    for i in range(steps):
        t = i * dt
        robot_xy, robot_vxy = robot.position_xy(), robot.velocity_xy()
        obstacle_xy, obstacle_vxy = obstacle.position_xy(), obstacle.velocity_xy()
        rho, rho_dot = _range_and_rate(robot_xy, robot_vxy, obstacle_xy, obstacle_vxy)
        target = spec.trajectory.position(t)
        # OdometryDifferentiator: 0 for the first sample, then the finite difference.
        speed = np.asarray(robot.v, dtype=float)
        if i > 0:
            accel = (speed - last_v) / (t - last_t)
        last_t, last_v = t, speed
        u_tr, v_tr = tracking_command(spec.tracking, params, x=robot.x, y=robot.y,
                                      heading=robot.yaw, target=target, v_prev=v_prev, dt=dt)
        if camera is None:
            v_cmd, w_cmd, u_ca, engaged, saturated = v_tr, u_tr, zeros, falses, falses
        else:
            released = camera.observe(t, robot_xy, robot_vxy, robot.yaw, obstacle_xy,
                                      obstacle_vxy)
            new, stamp, loom, los, los_rate = falses, zeros, zeros, zeros, zeros
            for m in released:  # the latest valid frame wins, as in simulate()
                ok = m.valid
                new = new | ok
                stamp = np.where(ok, m.stamp, stamp)
                loom = np.where(ok, m.loom, loom)
                los = np.where(ok, m.los, los)
                los_rate = np.where(ok, m.los_rate, los_rate)
            state, out = controller_step(controller, params, state, ControlInputs(
                t=t, new_measurement=new, stamp=stamp, loom=loom, los=los, los_rate=los_rate,
                heading=robot.yaw, speed=speed, accel=accel, odometry_age=t - t, u_tr=u_tr,
                v_tr=v_tr, v_prev=v_prev, dt=dt, estop=False, enabled=avoidance))
            v_cmd, w_cmd, u_ca = out.v, out.omega, out.u_ca
            engaged, saturated = out.engaged, out.saturated
        if override is not None:
            v_cmd, w_cmd = override.command(t, robot, obstacle, v_cmd, w_cmd, spec.limits,
                                            params, dt)
        v_prev = np.asarray(v_cmd, dtype=float)
        error = np.hypot(target[0] - robot.x, target[1] - robot.y)
        if i == 0:
            metrics.start(rho, rho_dot, los_geometry(robot_xy, robot_vxy, obstacle_xy,
                                                     obstacle_vxy).los, robot)
        metrics.update(t, rho, rho_dot, robot, obstacle, u_ca, engaged, saturated, error)
        if record:
            row = (t, robot.x, robot.y, robot.yaw, robot.v, robot.w, obstacle.x, obstacle.y,
                   obstacle.heading, obstacle.speed, rho, rho_dot, u_ca, v_cmd,
                   w_cmd, engaged, saturated)
            for name, value in zip(COLUMN_NAMES, row):
                cols[name][:, i] = value
        next_obstacle = spec.obstacle.step(obstacle, t, dt, robot_xy)
        robot = robot_step(robot, v_cmd, w_cmd, dt, spec.limits)
        obstacle = next_obstacle
    return dataclasses.replace(metrics.result(), columns=cols)


def run_spec(spec: BatchSpec, *, avoidance: bool = True,
             controller: ControllerConfig | None = None,
             override: CommandOverride | None = None, record: bool = False,
             rejoin_tolerance: float = 0.5, tracking_only: bool = False,
             chunk_size: int = 16384) -> BatchSummary:
    """Run one batch; see :func:`simulate_batch`.

    Args:
        spec: The encounters.
        avoidance: False runs the tracking controller alone (controller_step with
            ``enabled=False``, as ``simulate(avoidance=False)``).
        controller: Override of the batch's controller tuning.
        override: Replaces the command of some encounters after the controller ran.
        record: Also return per-step columns, arrays (n, steps).
        rejoin_tolerance: Tracking error [m] within which the robot has rejoined its mission.
        tracking_only: Skip the camera and the avoidance controller altogether: the tracking
            command goes to the robot (what ``avoidance=False`` commands, without its cost;
            u_ca, engaged and saturated are zero). For the reference's manoeuvres.
        chunk_size: Encounters simulated together (memory and cache locality).

    Returns:
        The per-encounter metrics (and, with ``record``, the columns).
    """
    if not (math.isfinite(rejoin_tolerance) and rejoin_tolerance > 0.0):
        raise ParameterError('rejoin_tolerance', f'must be a positive distance [m], got '
                                                 f'{rejoin_tolerance!r}')
    if not (isinstance(chunk_size, int) and chunk_size > 0):
        raise ParameterError('chunk_size', f'must be a positive integer, got {chunk_size!r}')
    ctl = controller or spec.controller
    parts = []
    for lo in range(0, spec.n, chunk_size):
        index = np.arange(lo, min(lo + chunk_size, spec.n))
        part = spec if (lo == 0 and len(index) == spec.n) else spec.take(index)
        parts.append(_run_chunk(part, avoidance=avoidance, controller=ctl,
                                override=None if override is None else (
                                    override if part is spec else override.take(index)),
                                record=record, rejoin_tolerance=rejoin_tolerance,
                                tracking_only=tracking_only))
    return parts[0] if len(parts) == 1 else BatchSummary.concatenate(parts)


def simulate_batch(scenarios: Sequence[Scenario], *, avoidance: bool = True,
                   controller: ControllerConfig | None = None, record: bool = False,
                   rejoin_tolerance: float = 0.5, chunk_size: int = 16384) -> BatchSummary:
    """Run many scenarios in closed loop at once; element i matches ``simulate(scenarios[i])``.

    Scenarios that differ in rate, duration, gains, camera or mission run in separate batches
    (:func:`group_scenarios`); the results come back in the scenarios' order.

    Args:
        scenarios: The encounters (each with its own seed).
        avoidance: False: the tracking controller alone (the "no avoidance" baseline).
        controller: Override of every scenario's controller tuning.
        record: Also keep per-step columns (only for small batches of one duration).
        rejoin_tolerance: Tracking error [m] counted as back on the mission.
        chunk_size: Encounters simulated together.

    Returns:
        The per-encounter metrics (and columns).

    Raises:
        ParameterError: Bad arguments, or ``record`` with scenarios of different lengths.
    """
    if not scenarios:
        raise ParameterError('scenarios', 'need at least one scenario')
    groups = group_scenarios(scenarios)
    if record and len({spec.steps for _, spec in groups}) > 1:
        raise ParameterError('record', 'per-step columns need scenarios of one length')
    if len(groups) == 1:
        return run_spec(groups[0][1], avoidance=avoidance, controller=controller,
                        record=record, rejoin_tolerance=rejoin_tolerance,
                        chunk_size=chunk_size)
    n = len(scenarios)
    metrics: dict[str, np.ndarray] = {}
    columns: dict[str, np.ndarray] = {}
    for index, spec in groups:
        part = run_spec(spec, avoidance=avoidance, controller=controller, record=record,
                        rejoin_tolerance=rejoin_tolerance, chunk_size=chunk_size)
        for key, value in part.metrics().items():
            metrics.setdefault(key, np.zeros(n, dtype=value.dtype))[index] = value
        for key, value in part.columns.items():
            columns.setdefault(key, np.zeros((n, spec.steps), dtype=value.dtype))[index] = value
    return BatchSummary.from_metrics(metrics, columns)
