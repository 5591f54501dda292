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

import numpy as np

from .batch_spec import (BATCH_SUMMARY_KEYS, BOUND_TOLERANCE, COLUMN_NAMES, EXTRA_KEYS,
                         PER_OBSTACLE_KEYS, BatchSpec, BatchSummary, CommandOverride,
                         ObstacleTrack, group_scenarios)
from .controller import ControlInputs, ControllerConfig, controller_step, initial_state
from .errors import ParameterError
from .geometry import los_geometry
from .obstacles import ObstacleState
from .params import AvoidanceParams
from .perception import Measurement, PerceptionConfig, PerceptionModel
from .regions import in_avoidance_set
from .scenario import Scenario
from .tracking import tracking_command
from .unicycle import UnicycleState, robot_step

__all__ = ['EXTRA_KEYS', 'BATCH_SUMMARY_KEYS', 'PER_OBSTACLE_KEYS', 'COLUMN_NAMES',
           'BOUND_TOLERANCE', 'BatchSpec', 'BatchSummary', 'CommandOverride', 'ObstacleTrack',
           'group_scenarios', 'run_spec', 'simulate_batch']


# Per-encounter random streams of the camera --------------------------------------------------

class _Streams:
    """Stands in for the camera's ``numpy.random.Generator`` over a batch.

    Element e of every draw comes from encounter e's own generator, seeded as a scalar
    ``PerceptionModel(seed=e_seed)`` seeds it, so a batch sees the noise each scalar run sees.
    Draws are made ``block`` steps ahead.
    """

    def __init__(self, seeds: np.ndarray, which: int, width: int, block: int,
                 active: bool, obstacle: int = 0) -> None:
        self._n = len(seeds)
        self._width = width
        self._block = block
        self._active = active
        self._gens = ([np.random.default_rng(_obstacle_seeds(int(s), obstacle)[which])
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


def _obstacle_seeds(seed: int, obstacle: int) -> list[np.random.SeedSequence]:
    """(noise, dropout) seed sequences of obstacle ``obstacle`` of a run seeded ``seed``.

    Those of ``perception.obstacle_streams``: obstacle 0 has a single-obstacle run's.
    """
    if obstacle == 0:
        return np.random.SeedSequence(seed).spawn(2)
    return np.random.SeedSequence(seed, spawn_key=(1000 + obstacle,)).spawn(2)


def _batch_camera(config: PerceptionConfig, seeds: np.ndarray, block: int = 64,
                  obstacle: int = 0) -> PerceptionModel:
    """:class:`PerceptionModel` over a batch, with per-encounter noise and dropout streams.

    Same streams as a scalar ``PerceptionModel(seed=e_seed)``: SeedSequence(seed).spawn(2)
    gives noise, then dropouts (obstacle k > 0: those of ``perception.obstacle_streams``).
    """
    noisy = (config.los_noise_std > 0.0 or config.los_rate_noise_std > 0.0
             or config.loom_noise_std > 0.0)
    return PerceptionModel(config, shape=(len(seeds),), streams=(
        _Streams(seeds, 0, 3, block, noisy, obstacle),
        _Streams(seeds, 1, 1, block, config.dropout > 0.0, obstacle)))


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
        self.per: dict[str, np.ndarray] = {}   # (n, N) per-obstacle metrics, N > 1 only
        self.present = np.ones((n, 1), dtype=bool)   # (n, N) the encounter has obstacle k

    def start(self, rho: np.ndarray, rho_dot: np.ndarray, los: np.ndarray,
              robot: UnicycleState, present: np.ndarray | None = None) -> None:
        """Record whether the true initial state is outside the avoidance set A.

        Arrays (n,), or (n, N) with several obstacles: outside A w.r.t. every one.
        """
        with np.errstate(divide='ignore', invalid='ignore'):
            loom = np.where(rho > 0.0, np.minimum(rho_dot / rho, 0.0), np.nan)
        if rho.ndim == 1:
            self.outside_a = ~in_avoidance_set(self.p, rho=rho, loom=loom, heading=robot.yaw,
                                               los=los, speed=robot.v)
            return
        yaw, speed = np.asarray(robot.yaw)[:, None], np.asarray(robot.v)[:, None]
        inside = in_avoidance_set(self.p, rho=rho, loom=loom, heading=yaw, los=los,
                                  speed=speed)
        self.present = present
        self.outside_a = ~np.any(inside & present, axis=-1)
        inf = np.full(rho.shape, np.inf)
        self.per = {'rho_min': inf.copy(), 'tau_min': inf.copy(), 'min_margin': inf.copy(),
                    'entered_anti_target': np.zeros(rho.shape, dtype=bool),
                    'collided': np.zeros(rho.shape, dtype=bool)}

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
        hit = rho <= p.r
        inside = hit | (loom <= -1.0 / p.tau_safe)
        if rho.ndim == 2:   # several obstacles (axis 1): per obstacle, then over all
            absent = ~self.present
            rho, ttc, margin = (np.where(absent, np.inf, a) for a in (rho, ttc, margin))
            hit, inside = hit & ~absent, inside & ~absent
            per = self.per
            np.minimum(per['rho_min'], rho, out=per['rho_min'])
            np.minimum(per['tau_min'], ttc, out=per['tau_min'])
            np.minimum(per['min_margin'], margin, out=per['min_margin'])
            per['collided'] |= hit
            per['entered_anti_target'] |= hit | inside
            rho, ttc, margin = rho.min(axis=1), ttc.min(axis=1), margin.min(axis=1)
            hit, inside = hit.any(axis=1), inside.any(axis=1)
            speed, turn, acc = (np.where(absent, 0.0, np.abs(a)).max(axis=1) for a in (
                obstacle.speed, obstacle.turn_rate, obstacle.accel))
        else:
            speed, turn, acc = (np.abs(obstacle.speed), np.abs(obstacle.turn_rate),
                                np.abs(obstacle.accel))
        closer = rho < self.rho_min
        self.t_closest = np.where(closer, t, self.t_closest)
        self.rho_min = np.where(closer, rho, self.rho_min)
        np.minimum(self.tau_min, ttc, out=self.tau_min)
        np.minimum(self.margin, margin, out=self.margin)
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
        np.maximum(self.o_speed, speed, out=self.o_speed)
        np.maximum(self.o_turn, turn, out=self.o_turn)
        np.maximum(self.o_accel, acc, out=self.o_accel)
        np.minimum(self.r_vmin, robot.v, out=self.r_vmin)
        np.maximum(self.r_vmax, robot.v, out=self.r_vmax)

    def _per_obstacle(self) -> dict[str, np.ndarray]:
        """Per-obstacle metrics, nan (False) for absent obstacles."""
        return {k: np.where(self.present, v, False if v.dtype == bool else np.nan)
                for k, v in self.per.items()}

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
            # The paper's theorem is about one obstacle: it never applies to several.
            'theorem_applies': self.outside_a & obstacle_ok & robot_ok & (
                True if not self.per else self.present.sum(axis=1) == 1),
        }, per_obstacle=self._per_obstacle() if self.per else {
            'rho_min': self.rho_min[:, None], 'tau_min': self.tau_min[:, None],
            'min_margin': self.margin[:, None],
            'entered_anti_target': (self.collided | self.entered)[:, None],
            'collided': self.collided[:, None]})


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


def _latest(released: Sequence[Measurement], n: int) -> tuple[np.ndarray, ...]:
    """(new, stamp, loom, los, los_rate) of the latest valid frame per element, as simulate()."""
    zeros, falses = np.zeros(n), np.zeros(n, dtype=bool)
    new, stamp, loom, los, los_rate = falses, zeros, zeros, zeros, zeros
    for m in released:
        ok = m.valid
        new = new | ok
        stamp = np.where(ok, m.stamp, stamp)
        loom = np.where(ok, m.loom, loom)
        los = np.where(ok, m.los, los)
        los_rate = np.where(ok, m.los_rate, los_rate)
    return new, stamp, loom, los, los_rate


def _nearest(states: Sequence[ObstacleState], rho: np.ndarray) -> ObstacleState:
    """Per element, the state of the nearest obstacle (rho (n, N))."""
    pick = np.argmin(np.where(np.isnan(rho), np.inf, rho), axis=1)[:, None]
    return ObstacleState(*(np.take_along_axis(
        np.stack([np.broadcast_to(np.asarray(getattr(o, f.name)), rho.shape[:1])
                  for o in states], axis=1), pick, axis=1)[:, 0]
        for f in dataclasses.fields(ObstacleState)))


def _run_chunk_multi(spec: BatchSpec, *, avoidance: bool, controller: ControllerConfig,
                     override: CommandOverride | None, record: bool, rejoin_tolerance: float,
                     tracking_only: bool) -> BatchSummary:
    """:func:`_run_chunk` with N >= 2 obstacles per encounter (``simulate`` on N obstacles).

    Per obstacle: range, rate and LOS, its own camera streams; the selection rule
    (:class:`~.batch_multi.BatchSelector`) picks the measurement the one controller gets.
    An ``override`` gets the nearest obstacle's true state.
    """
    from .batch_multi import MEASUREMENT_FIELDS, BatchSelector   # the N-obstacle rule
    from .multi_threat import SelectionConfig
    n, dt, steps, params, width = spec.n, spec.dt, spec.steps, spec.params, spec.n_obstacles
    tracks = spec.tracks()
    present = np.stack([tr.presence(n) for tr in tracks], axis=1)
    cameras = (None if tracking_only else
               [_batch_camera(spec.perception, spec.seeds, obstacle=k) for k in range(width)])
    selector = BatchSelector(spec.selection or SelectionConfig(), controller, n, width)
    state = initial_state((n,))
    robot, obstacles = spec.robot_start, [tr.start for tr in tracks]
    v_prev = np.asarray(robot.v, dtype=float).copy()
    metrics = _Metrics(n, params, dt, steps, rejoin_tolerance)
    cols = {k: np.zeros((n, steps)) for k in COLUMN_NAMES} if record else {}
    zeros, falses = np.zeros(n), np.zeros(n, dtype=bool)
    accel, last_t, last_v = zeros, 0.0, v_prev
    for i in range(steps):
        t = i * dt
        robot_xy, robot_vxy = robot.position_xy(), robot.velocity_xy()
        geometry = [(o.position_xy(), o.velocity_xy()) for o in obstacles]
        ranges = [_range_and_rate(robot_xy, robot_vxy, xy, vxy) for xy, vxy in geometry]
        rho = np.stack([r for r, _ in ranges], axis=1)
        rho_dot = np.stack([r for _, r in ranges], axis=1)
        target = spec.trajectory.position(t)
        speed = np.asarray(robot.v, dtype=float)
        if i > 0:
            accel = (speed - last_v) / (t - last_t)
        last_t, last_v = t, speed
        u_tr, v_tr = tracking_command(spec.tracking, params, x=robot.x, y=robot.y,
                                      heading=robot.yaw, target=target, v_prev=v_prev, dt=dt)
        if cameras is None:
            v_cmd, w_cmd, u_ca, engaged, saturated = v_tr, u_tr, zeros, falses, falses
        else:
            frames = [_latest(cam.observe(t, robot_xy, robot_vxy, robot.yaw, xy, vxy), n)
                      for cam, (xy, vxy) in zip(cameras, geometry)]
            new, *values = (np.stack(c, axis=1) for c in zip(*frames))
            new = new & present   # an absent obstacle is never seen
            fresh, m, switched = selector.update(t, new, dict(zip(MEASUREMENT_FIELDS, values)),
                                                 robot.yaw, speed)
            state = selector.reset(state, switched, robot.yaw, m)
            o_los, o_side, o_weight = (selector.others(t, robot.yaw, speed)
                                       if selector.combines else (None, None, None))
            state, out = controller_step(controller, params, state, ControlInputs(
                t=t, new_measurement=fresh, stamp=m['stamp'], loom=m['loom'], los=m['los'],
                los_rate=m['los_rate'], heading=robot.yaw, speed=speed, accel=accel,
                odometry_age=t - t, u_tr=u_tr, v_tr=v_tr, v_prev=v_prev, dt=dt, estop=False,
                enabled=avoidance, others_los=o_los, others_side=o_side,
                others_weight=o_weight))
            v_cmd, w_cmd, u_ca = out.v, out.omega, out.u_ca
            engaged, saturated = out.engaged, out.saturated
        if override is not None:
            v_cmd, w_cmd = override.command(t, robot, _nearest(obstacles,
                                                               np.where(present, rho, np.inf)),
                                            v_cmd, w_cmd, spec.limits, params, dt)
        v_prev = np.asarray(v_cmd, dtype=float)
        error = np.hypot(target[0] - robot.x, target[1] - robot.y)
        if i == 0:
            los = np.stack([los_geometry(robot_xy, robot_vxy, xy, vxy).los
                            for xy, vxy in geometry], axis=1)
            metrics.start(rho, rho_dot, los, robot, present)
        stacked = ObstacleState(*(np.stack([np.broadcast_to(np.asarray(getattr(o, f)), (n,))
                                            for o in obstacles], axis=1)
                                  for f in ('x', 'y', 'heading', 'speed', 'turn_rate',
                                            'accel')))
        metrics.update(t, rho, rho_dot, robot, stacked, u_ca, engaged, saturated, error)
        if record:
            first = obstacles[0]
            row = (t, robot.x, robot.y, robot.yaw, robot.v, robot.w, first.x, first.y,
                   first.heading, first.speed, rho[:, 0], rho_dot[:, 0], u_ca, v_cmd,
                   w_cmd, engaged, saturated)
            for name, value in zip(COLUMN_NAMES, row):
                cols[name][:, i] = value
        following = [tr.model.step(o, t, dt, robot_xy) for tr, o in zip(tracks, obstacles)]
        robot = robot_step(robot, v_cmd, w_cmd, dt, spec.limits)
        obstacles = following
    return dataclasses.replace(metrics.result(), columns=cols)


def _run_chunk(spec: BatchSpec, *, avoidance: bool, controller: ControllerConfig,
               override: CommandOverride | None, record: bool, rejoin_tolerance: float,
               tracking_only: bool) -> BatchSummary:
    if spec.n_obstacles > 1:
        return _run_chunk_multi(spec, avoidance=avoidance, controller=controller,
                                override=override, record=record,
                                rejoin_tolerance=rejoin_tolerance, tracking_only=tracking_only)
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
    per: dict[str, np.ndarray] = {}
    width = max(spec.n_obstacles for _, spec in groups)
    for index, spec in groups:
        part = run_spec(spec, avoidance=avoidance, controller=controller, record=record,
                        rejoin_tolerance=rejoin_tolerance, chunk_size=chunk_size)
        for key, value in part.metrics().items():
            metrics.setdefault(key, np.zeros(n, dtype=value.dtype))[index] = value
        for key, value in part.columns.items():
            columns.setdefault(key, np.zeros((n, spec.steps), dtype=value.dtype))[index] = value
        for key, value in part.per_obstacle.items():   # fewer obstacles: nan / False after
            per.setdefault(key, np.zeros((n, width), dtype=bool) if value.dtype == bool
                           else np.full((n, width), np.nan))[index, :value.shape[1]] = value
    return BatchSummary.from_metrics(metrics, columns, per)
