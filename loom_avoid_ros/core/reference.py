"""Full-information reference: which encounters can a robot with these limits avoid at all?

The reference is an oracle, not a controller a robot could run: it knows the true range, the
obstacle's position and velocity and -- because every candidate is simulated against the true
obstacle model -- its whole future, including how a pursuer reacts to the robot. For each
encounter it searches an exhaustive grid of escape manoeuvres, all flown through the robot's
limits (``robot_step``) at the control rate:

* **turn-and-run** (open loop): follow the mission until t_s, then turn toward a fixed world
  heading as fast as the turn-rate and turn-acceleration limits allow and hold it at a fixed
  speed in [V_r,min, V_r,max] to the end of the run;
* **dodge** (closed loop on range and the obstacle's velocity): while the obstacle is closer
  than a trigger distance and approaching, run at V_r,max perpendicular to the obstacle's
  velocity (to its left, to its right, or to whichever side the robot already is); otherwise
  follow the mission, or flee straight away from the obstacle. This is the manoeuvre that beats
  a pursuer with a larger turning radius (Isaacs' homicidal chauffeur), which no fixed heading
  does.

"Tracking only" (no avoidance) is candidate 0. The reference keeps the best candidate by (no
collision, outside T, then the largest rho_min among collisions or the largest anti-target
margin min_t rho - max(r, -tau_safe rho_dot) otherwise), ties going to the earliest candidate,
so it is never worse than no avoidance by construction. With several obstacles a manoeuvre is
ranked on the metrics over all of them (it is good if it stays out of T with respect to every
obstacle), and a dodge runs from the nearest obstacle (the override gets its true state each
step). An encounter the reference keeps outside T is avoidable by this robot (a witness
manoeuvre exists); one it cannot is unavoidable *within the searched class* -- a finer or
cleverer manoeuvre might exist, so "unavoidable" is an estimate from below of what a robot
could do.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from .angles import wrap_angle
from .batch import BatchSpec, BatchSummary, ObstacleTrack, run_spec
from .errors import ParameterError
from .obstacles import BoundedRandomBatch, ObstacleState
from .params import AvoidanceParams
from .reference_lean import (ENCOUNTERS, chosen_runs, rank_recorded, run_lean,
                             split_reference, summarize_flight, targets_of, track_columns)
from .reference_open_loop import rank_open_loop
from .reference_rank import _rank
from .reference_shared import Paths, fly_paths, rank_paths, shared_pays, start_classes
from .reference_track import random_columns
from .unicycle import RobotLimits, UnicycleState

__all__ = ['TRACK', 'TURN_AND_RUN', 'DODGE', 'EscapeGrid', 'EscapePlan', 'ReferenceResult',
           'reference_key', 'run_reference']

TRACK = 0
"""Candidate kind: follow the mission (no avoidance)."""
TURN_AND_RUN = 1
"""Candidate kind: turn to a fixed heading at t_s and run."""
DODGE = 2
"""Candidate kind: range-triggered dodge perpendicular to the obstacle's velocity."""


@dataclass(frozen=True)
class EscapeGrid:
    """The searched manoeuvres.

    Attributes:
        start_times: Turn-and-run: times at which the escape may start [s].
        headings: Turn-and-run: number of escape headings, evenly spaced over the circle
            (world frame, 0 along the path).
        speed_fractions: Turn-and-run: speeds as fractions of [V_r,min, V_r,max] (0: V_r,min,
            1: V_r,max).
        triggers: Dodge: ranges below which the robot dodges [m].
    """

    start_times: tuple[float, ...] = (0.0, 2.0)
    headings: int = 12
    speed_fractions: tuple[float, ...] = (1.0, 0.0)
    triggers: tuple[float, ...] = (1.0, 1.75, 2.5, 4.0)

    def __post_init__(self) -> None:
        times = tuple(float(t) for t in self.start_times)
        if not all(math.isfinite(t) and t >= 0.0 for t in times):
            raise ParameterError('start_times', f'need finite times >= 0 s, got {times!r}')
        if not (isinstance(self.headings, int) and self.headings >= 0):
            raise ParameterError('headings', f'must be an integer >= 0, got {self.headings!r}')
        fractions = tuple(float(f) for f in self.speed_fractions)
        if not all(0.0 <= f <= 1.0 for f in fractions):
            raise ParameterError('speed_fractions', f'need fractions in [0, 1], got '
                                                    f'{fractions!r}')
        triggers = tuple(float(d) for d in self.triggers)
        if not all(math.isfinite(d) and d > 0.0 for d in triggers):
            raise ParameterError('triggers', f'need positive ranges [m], got {triggers!r}')
        object.__setattr__(self, 'start_times', times)
        object.__setattr__(self, 'speed_fractions', fractions)
        object.__setattr__(self, 'triggers', triggers)

    @property
    def size(self) -> int:
        """Number of candidates, tracking only included."""
        return (1 + len(self.start_times) * self.headings * len(self.speed_fractions)
                + len(self.triggers) * 3 * 2)

    def plan(self, params: AvoidanceParams) -> EscapePlan:
        """Every candidate as one :class:`EscapePlan`; candidate 0 is tracking only."""
        rows = [(TRACK, math.inf, 0.0, params.v_r_min, 0.0, 0.0, False)]
        for t in self.start_times:
            for j in range(self.headings):
                heading = float(wrap_angle(2.0 * math.pi * j / self.headings))
                for f in self.speed_fractions:
                    speed = params.v_r_min + f * (params.v_r_max - params.v_r_min)
                    rows.append((TURN_AND_RUN, t, heading, speed, 0.0, 0.0, False))
        for d in self.triggers:
            for side in (1.0, -1.0, 0.0):
                for flee in (False, True):
                    rows.append((DODGE, 0.0, 0.0, params.v_r_max, d, side, flee))
        cols = list(zip(*rows))
        return EscapePlan(np.array(cols[0], dtype=np.int8), *(np.array(c, dtype=float)
                                                               for c in cols[1:6]),
                          np.array(cols[6], dtype=bool))


@dataclass(frozen=True)
class EscapePlan:
    """Per-element escape manoeuvre (a :class:`~.batch.CommandOverride`).

    Attributes:
        kind: :data:`TRACK`, :data:`TURN_AND_RUN` or :data:`DODGE`.
        start: Turn-and-run start time [s].
        heading: Turn-and-run heading [rad].
        speed: Escape speed command [m/s].
        trigger: Dodge trigger range [m].
        side: Dodge side: +1 to the left of the obstacle's velocity, -1 to its right, 0 the side
            the robot already is.
        flee: Dodge: outside the trigger, flee straight away instead of following the mission.
    """

    kind: np.ndarray
    start: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    trigger: np.ndarray
    side: np.ndarray
    flee: np.ndarray

    def take(self, index: np.ndarray) -> EscapePlan:
        return EscapePlan(*(getattr(self, f.name)[index] for f in fields(self)))

    def describe(self, i: int) -> str:
        """Human-readable manoeuvre of element ``i``."""
        kind = int(self.kind[i])
        if kind == TRACK:
            return 'tracking only'
        if kind == TURN_AND_RUN:
            return (f'turn-and-run: at t = {self.start[i]:g} s turn to '
                    f'{math.degrees(self.heading[i]):.0f} deg, run at {self.speed[i]:.2f} m/s')
        side = {1.0: 'left of', -1.0: 'right of', 0.0: 'away from'}[float(self.side[i])]
        return (f"dodge: within {self.trigger[i]:g} m run {side} the obstacle's course, "
                + ('else flee' if self.flee[i] else 'else track the mission'))

    def command(self, t: float, robot: UnicycleState, obstacle: ObstacleState, v: np.ndarray,
                omega: np.ndarray, limits: RobotLimits, params: AvoidanceParams,
                dt: float) -> tuple[np.ndarray, np.ndarray]:
        yaw = np.asarray(robot.yaw, dtype=float)
        dx = np.asarray(obstacle.x, dtype=float) - np.asarray(robot.x, dtype=float)
        dy = np.asarray(obstacle.y, dtype=float) - np.asarray(robot.y, dtype=float)
        o_heading = np.asarray(obstacle.heading, dtype=float)
        o_speed = np.asarray(obstacle.speed, dtype=float)
        rho = np.hypot(dx, dy)
        # rho_dot from the true velocities (full information).
        rvx = np.asarray(robot.v) * np.cos(yaw)
        rvy = np.asarray(robot.v) * np.sin(yaw)
        ovx, ovy = o_speed * np.cos(o_heading), o_speed * np.sin(o_heading)
        with np.errstate(invalid='ignore', divide='ignore'):
            rho_dot = np.where(rho > 0, (dx * (ovx - rvx) + dy * (ovy - rvy)) / rho, 0.0)
        return self.steer(t, yaw, dx, dy, rho, rho_dot, o_heading, np.cos(o_heading),
                          np.sin(o_heading), v, omega, limits, dt)

    def steer(self, t: float, yaw: np.ndarray, dx: np.ndarray, dy: np.ndarray,
              rho: np.ndarray, rho_dot: np.ndarray, o_heading: np.ndarray, cos_h: np.ndarray,
              sin_h: np.ndarray, v: np.ndarray, omega: np.ndarray, limits: RobotLimits,
              dt: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`command` given the true geometry.

        Args:
            t: Time [s].
            yaw: Robot heading [rad].
            dx: Obstacle x - robot x [m].
            dy: Obstacle y - robot y [m].
            rho: Range [m].
            rho_dot: Range rate [m/s] (any value that is not negative where rho = 0).
            o_heading: Obstacle heading [rad]; cos_h, sin_h its cosine and sine.
            cos_h: cos(o_heading).
            sin_h: sin(o_heading).
            v: Speed command to replace [m/s].
            omega: Turn-rate command to replace [rad/s].
            limits: Robot limits.
            dt: Control period [s].
        """
        # Which side of the obstacle's course the robot is on (+1: its left).
        lateral = np.sign(cos_h * -dy - sin_h * -dx)
        side = np.where(self.side == 0.0, np.where(lateral == 0.0, 1.0, lateral), self.side)
        dodge_heading = o_heading + side * (math.pi / 2.0)
        away = np.arctan2(-dy, -dx)
        dodging = (rho <= self.trigger) & (rho_dot < 0.0)
        kind = self.kind
        target = np.where(kind == TURN_AND_RUN, self.heading,
                          np.where(dodging, dodge_heading, away))
        steer = ((kind == TURN_AND_RUN) & (t >= self.start)) | (
            (kind == DODGE) & (dodging | self.flee))
        error, rate = _turn_toward(target, yaw, limits, dt)
        return (np.where(steer, self.speed, v), np.where(steer, np.sign(error) * rate, omega))

    def turn_and_run_command(self, t: float, robot: UnicycleState, v: np.ndarray,
                             omega: np.ndarray, limits: RobotLimits,
                             dt: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`command` for plans of TURN_AND_RUN elements only.

        The same numbers, cheaper: no obstacle geometry.
        """
        error, rate = _turn_toward(self.heading, np.asarray(robot.yaw, dtype=float), limits,
                                   dt)
        steer = t >= self.start
        return (np.where(steer, self.speed, v), np.where(steer, np.sign(error) * rate, omega))


def _turn_toward(target: np.ndarray, yaw: np.ndarray, limits: RobotLimits,
                 dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Heading error [rad] and the fastest turn rate [rad/s] that can still stop on it."""
    error = np.asarray(wrap_angle(target - yaw))
    # |w| <= sqrt(2 alpha_max |error|): the turn decelerates onto the heading.
    rate = np.minimum(np.minimum(limits.w_max, np.sqrt(2.0 * limits.alpha_max
                                                       * np.abs(error))),
                      np.abs(error) / dt)
    return error, rate


def reference_key(summary: BatchSummary) -> np.ndarray:
    """Ranking of outcomes in one float, larger is better.

    Lexicographic: no collision first, then outside T; among collisions the larger rho_min
    [m], otherwise the larger anti-target margin min_margin [m].
    """
    return _key(summary.collided, summary.entered_anti_target, summary.rho_min,
                summary.min_margin)


def _key(collided: np.ndarray, entered: np.ndarray, rho_min: np.ndarray,
         margin: np.ndarray) -> np.ndarray:
    grade = np.where(collided, 0.0, np.where(entered, 1.0, 2.0))
    second = np.where(collided, rho_min, margin)
    second = np.clip(np.nan_to_num(second, nan=-1e3, neginf=-1e3, posinf=1e3), -1e3, 1e3)
    return grade * 1e4 + second


@dataclass
class ReferenceResult:
    """The reference's outcome per encounter.

    Attributes:
        summary: Metrics of the chosen manoeuvre.
        plan: The chosen manoeuvre per encounter (kind TRACK: tracking only was best).
        searched: Whether the escape grid was searched for the encounter.
        candidates: Number of candidates per searched encounter.
    """

    summary: BatchSummary
    plan: EscapePlan
    searched: np.ndarray
    candidates: int

    @property
    def avoidable(self) -> np.ndarray:
        """The chosen manoeuvre stays outside the anti-target set T."""
        return ~self.summary.entered_anti_target


_GROUP = 1024
"""Searched encounters whose candidates are ranked together (bounds the obstacle tracks; one
time loop per group and block, so fewer groups cost fewer numpy calls: at 1,000 encounters 256
took 1.2x the time of 1,024)."""
_RECEDING = 1e-3   # [m/s] range rate above which a straight passage is over for good
_SETTLED = 1e-9    # [rad], [rad/s], [m/s] a turn-and-run robot this close has settled
_FINISH_EVERY = 25  # steps between retirements of finished candidates


@dataclass(frozen=True)
class _Track:
    """A non-reactive obstacle's states at every step, one column per encounter."""

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    cos_h: np.ndarray
    sin_h: np.ndarray
    straight_from: np.ndarray   # (g,) first step from which it moves in a straight line
    turn_rate: np.ndarray   # (g,) the largest |turn rate| and |accel| over the run (all the
    accel: np.ndarray       # metrics read of them: two (steps, g) arrays fewer to keep)

    def take(self, index: np.ndarray) -> _Track:
        """The columns (encounters) at ``index``."""
        return _Track(*(getattr(self, f.name)[..., index] for f in fields(self)))

    @classmethod
    def of(cls, spec: BatchSpec, obstacle: ObstacleTrack | None = None) -> _Track:
        """Step the batch's (first) obstacle alone (it does not react to the robot)."""
        start = spec.obstacle_start if obstacle is None else obstacle.start
        model = spec.obstacle if obstacle is None else obstacle.model
        if isinstance(model, BoundedRandomBatch):   # vectorised over time, the same bits
            x, y, heading, speed, vx, vy, turn_rate, accel, cos_h, sin_h = random_columns(
                spec.steps, spec.n, spec.dt, start, model)
        else:
            x, y, heading, speed, vx, vy, turn_rate, accel = track_columns(spec, start, model)
            cos_h, sin_h = np.cos(heading), np.sin(heading)
        changed = np.vstack([np.ones((1, spec.n), dtype=bool),
                             (heading[1:] != heading[:-1]) | (speed[1:] != speed[:-1])])
        last = spec.steps - 1 - np.argmax(changed[::-1], axis=0)
        return cls(x, y, heading, speed, vx, vy, cos_h, sin_h, last,
                   np.abs(turn_rate).max(axis=0), np.abs(accel).max(axis=0))


def _search_fast(spec: BatchSpec, which: np.ndarray, candidates: EscapePlan,
                 floor: np.ndarray, track: _Track | None = None,
                 flights: dict[str, np.ndarray] | None = None,
                 shared: tuple[Paths, np.ndarray] | None = None) -> np.ndarray:
    """Keys (len(which), size - 1) of every escape candidate, by :func:`_rank`.

    ``floor``: tracking only's key of each searched encounter; ``track``: the (single,
    non-reactive) obstacle's states of every encounter of ``spec``, if known. Keys of
    candidates that cannot be chosen (below tracking only's or an earlier candidate's) are
    upper bounds, the others exact. ``flights``: arrays (steps, len(which)) that get the
    chosen candidate's robot states where the search recorded them (``recorded``: where).
    ``shared``: the tracking-only and turn-and-run paths of the encounters' start classes
    (``reference_shared.fly_paths`` of every turn-and-run, in order) and each encounter's
    class, if flown: the turn-and-run block is ranked on them and its winners' states taken
    from them.
    """
    m = len(candidates.kind) - 1
    keys = np.zeros((which.size, m))
    tnr, dodge = candidates.kind == TURN_AND_RUN, candidates.kind == DODGE
    # Two blocks, each one time loop: every turn-and-run (tracking until the latest start,
    # then each from its own), then every dodge. Turn-and-run first: it is the cheap block (no
    # obstacle geometry in the command, settled candidates retire), it wins most searched
    # encounters (62 of 63 crossing, 12 of 13 random at n 100), and the floor it sets drops
    # the dodges that cannot beat it early (dodges never retire otherwise). Any order and
    # grouping chooses the same: a candidate is dropped only below a key another candidate
    # reaches, and ties go to the lowest index in the end.
    blocks = [(np.flatnonzero(tnr), float(np.max(candidates.start[tnr], initial=0.0)), True),
              (np.flatnonzero(dodge), math.inf, False)]
    for rows in np.array_split(np.arange(which.size), -(-which.size // _GROUP)):
        group = spec.take(which[rows])
        rank: Callable[..., np.ndarray]
        if group.n_obstacles > 1:   # non-reactive obstacles only (run_reference)
            from .reference_multi import rank_multi   # noqa: PLC0415
            rank = functools.partial(
                rank_multi, tracks=[_Track.of(group, o) for o in group.tracks()],
                present=np.stack([o.presence(group.n) for o in group.tracks()], axis=1))
        else:
            group_track = track.take(which[rows]) if track else None
            rank = functools.partial(_rank, track=group_track or (
                None if getattr(type(group.obstacle), 'reactive', True) else _Track.of(group)),
                targets=targets_of(group))
        best = floor[rows].copy()
        open_loop = None
        for block, until, turn_and_run in blocks:
            if not block.size:
                continue
            enc = np.repeat(np.arange(rows.size), block.size)
            if turn_and_run and shared is not None:   # on the shared paths
                paths, cls = shared
                path = paths.column(cls[which[rows]][enc],
                                    np.tile(np.arange(1, block.size + 1), rows.size))
                ranked = rank_paths(group, candidates.take(np.tile(block, rows.size)),
                                    group_track, enc, path, best, paths, tracking_until=until)
                open_loop = (block, ranked.reshape(rows.size, block.size))
            elif turn_and_run and track is not None:   # metrics by windows (reference_lean)
                ranked = rank_open_loop(group.take(enc), candidates.take(
                    np.tile(block, rows.size)), group_track, enc, best,
                    tracking_until=until, targets=targets_of(group))
                open_loop = (block, ranked.reshape(rows.size, block.size))
            elif flights is not None and track is not None and open_loop is not None:
                ranked = rank_recorded(rank, group, candidates, block, open_loop, best,
                                       floor[rows], flights, rows, extra=shared is None)
            else:
                ranked = rank(group.take(enc), candidates.take(np.tile(block, rows.size)),
                              enc=enc, floor=best, tracking_until=until,
                              turn_and_run=turn_and_run)
            ranked = ranked.reshape(rows.size, block.size)
            keys[rows[:, None], block[None, :] - 1] = ranked
            best = np.maximum(best, ranked.max(axis=1))   # exact where it rises
        if shared is not None and flights is not None and tnr.any():
            # run_reference's choice; a turn-and-run winner's states are its shared path's
            chosen = np.argmax(np.column_stack([floor[rows], keys[rows]]), axis=1)
            won = np.flatnonzero(tnr[chosen] & (chosen > 0))
            if won.size:
                paths, cls = shared
                column = np.cumsum(tnr)[chosen[won]]   # the winner's column in its class
                for name, values in paths.flight(paths.column(cls[which[rows[won]]],
                                                              column)).items():
                    flights[name][:, rows[won]] = values
                flights['recorded'][rows[won]] = True
    return keys


def run_reference(spec: BatchSpec, grid: EscapeGrid | None = None, *,
                  search: np.ndarray | None = None, rejoin_tolerance: float = 0.5,
                  chunk_size: int = 16384, exhaustive: bool = False) -> ReferenceResult:
    """Search the escape grid for every encounter of a batch.

    Args:
        spec: The encounters.
        grid: The manoeuvres searched (default :class:`EscapeGrid`).
        search: Mask of the encounters to search; the others keep tracking only. Default: the
            encounters in which tracking only enters T (elsewhere it is already outside T).
        rejoin_tolerance: As :func:`~.batch.run_spec`.
        chunk_size: Elements simulated together.
        exhaustive: Run every candidate through ``run_spec`` with all its metrics (the
            reference implementation of the search); by default candidates are ranked with
            the ranking metrics only (:func:`_rank`) and only the chosen ones are run in full
            (one non-reactive obstacle: flown on its track, ``reference_lean``, or taken from
            the search's recording), which chooses the same manoeuvres with the same metrics
            (tests compare) several times faster. Encounters with several obstacles that
            react to the robot always run the exhaustive search.

    Returns:
        The chosen manoeuvre and its metrics per encounter.
    """
    grid = grid or EscapeGrid()
    if not exhaustive and spec.n > ENCOUNTERS:   # independent encounters: bounded memory
        return split_reference(functools.partial(
            run_reference, grid=grid, rejoin_tolerance=rejoin_tolerance,
            chunk_size=chunk_size), spec, search)
    # Several obstacles that react to the robot: every candidate runs in full against all of
    # them (the fast ranking of several obstacles steps their tracks once per encounter).
    exhaustive = exhaustive or (spec.n_obstacles > 1 and any(
        getattr(type(o.model), 'reactive', True) for o in spec.tracks()))
    # One obstacle that does not react to the robot: its states are stepped once and the full
    # runs (tracking only, the winners) fly the robot alone (core/reference_lean.py).
    track = (_Track.of(spec) if not exhaustive and spec.n_obstacles == 1
             and not getattr(type(spec.obstacle), 'reactive', True) else None)

    targets = targets_of(spec) if track is not None else None
    candidates = grid.plan(spec.params)
    shared = None
    if track is not None:   # encounters that start alike share their open-loop paths
        first, cls = start_classes(spec)
        turns = candidates.take(np.flatnonzero(candidates.kind == TURN_AND_RUN))
        if shared_pays(first.size, spec.n, 1 + len(turns.kind), spec.steps):
            shared = (fly_paths(spec, first, turns, targets), cls)

    def full(index: np.ndarray | None, plan: EscapePlan | None) -> BatchSummary:
        if index is None and plan is None and shared is not None:   # tracking only
            paths, cls = shared
            return summarize_flight(spec, track, paths.by_column(paths.column(cls, 0), targets),
                                    rejoin_tolerance)
        part = spec if index is None else spec.take(index)
        if track is not None:
            return run_lean(part, track if index is None else track.take(index), plan,
                            rejoin_tolerance=rejoin_tolerance, targets=targets)
        return run_spec(part, avoidance=False, tracking_only=True, override=plan,
                        rejoin_tolerance=rejoin_tolerance, chunk_size=chunk_size)

    base = full(None, None)
    if search is None:
        search = base.entered_anti_target
    search = np.asarray(search, dtype=bool)
    if search.shape != (spec.n,):
        raise ParameterError('search', f'expected a mask of {spec.n} encounters')
    summary = base
    best_all = np.zeros(spec.n, dtype=np.intp)
    which = np.flatnonzero(search)
    m = grid.size - 1                          # escapes only; candidate 0 is `base`
    if which.size and m:
        if exhaustive:
            tiled = spec.take(np.repeat(which, m))
            plan = candidates.take(np.tile(np.arange(1, grid.size), which.size))
            runs = run_spec(tiled, avoidance=False, tracking_only=True, override=plan,
                            rejoin_tolerance=rejoin_tolerance, chunk_size=chunk_size)
            escape_keys = reference_key(runs).reshape(which.size, m)
        else:
            flights = None if track is None else {   # the chosen ones' states, if recorded
                'recorded': np.zeros(which.size, dtype=bool),
                **{k: np.zeros((spec.steps, which.size)) for k in ('x', 'y', 'yaw', 'v')}}
            escape_keys = _search_fast(spec, which, candidates, reference_key(base)[which],
                                       track, flights, shared)
        keys = np.concatenate([reference_key(base)[which][:, None], escape_keys], axis=1)
        best = np.argmax(keys, axis=1)         # first maximum: tracking only wins ties
        escaped = best > 0
        if exhaustive:
            chosen = runs.take(np.arange(which.size) * m + np.maximum(best - 1, 0))
        else:
            chosen = base.take(which)
            if escaped.any():
                won = np.flatnonzero(escaped)
                winners = chosen_runs(spec, track, which[won], won, flights, lambda again: full(
                    which[won[again]], candidates.take(best[won[again]])), rejoin_tolerance)
                metrics = chosen.metrics()
                for key, value in winners.items():
                    metrics[key][escaped] = value
                chosen = BatchSummary.from_metrics(metrics)
        metrics = {k: v.copy() for k, v in base.metrics().items()}
        for key, value in chosen.metrics().items():
            metrics[key][which] = np.where(escaped, value, metrics[key][which])
        summary = BatchSummary.from_metrics(metrics)
        best_all[which] = best
    return ReferenceResult(summary, candidates.take(best_all), search, grid.size)
