"""The reference's full runs without the batch loop: fly the robot, then the metrics over time.

The full-information reference runs two kinds of complete runs: tracking only (candidate 0, for
every encounter) and each searched encounter's chosen manoeuvre. Both are
``run_spec(spec, avoidance=False, tracking_only=True, override=plan)``: no camera, no
controller, an oracle command on a limited unicycle. With one obstacle that does not react to
the robot, its states are known in advance (``reference._Track``), so :func:`fly` steps only the
robot -- the tracking command, the manoeuvre's override, ``robot_step``, the same functions on
the same numbers as the batch loop -- and records its states; :func:`summarize_flight` then
computes every metric of ``batch._Metrics`` at once over the (steps, n) arrays: the same
elementwise operations, and minima, maxima and first/last crossings in place of the running
updates, so the same numbers (a test compares them with ``run_spec``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .batch import BatchSpec, BatchSummary, _Metrics
from .errors import ParameterError
from .geometry import los_geometry
from .angles import wrap_angle
from .arrays import clip
from .obstacles import ConstantVelocity, ObstacleState
from .tracking import tracking_command
from .unicycle import RobotLimits, UnicycleState, _rate_bounds, robot_step

__all__ = ['ENCOUNTERS', 'StepRecorder', 'arc', 'chosen_runs', 'fly', 'slew',
           'rank_recorded', 'run_lean', 'split_reference', 'step_robot', 'summarize_flight',
           't_of', 'targets_of', 'track_columns', 'range_rate_loom_margin', 'retire',
           'settled_runs', 'take_robot', 'keep_rows']


def targets_of(spec: BatchSpec) -> np.ndarray:
    """The virtual target at every step, (steps, 2) (``trajectory.position(i dt)``)."""
    return np.asarray(spec.trajectory.position(np.arange(spec.steps) * spec.dt), dtype=float)


def step_robot(robot: UnicycleState, v_cmd: np.ndarray, w_cmd: np.ndarray, dt: float,
               limits: RobotLimits) -> UnicycleState:
    """``robot_step`` on arrays, the same operations without the generic limiter's cost.

    Limits that keep the turning radius take ``robot_step`` itself. Otherwise the limiter
    slews each axis alone (``limit_velocity``'s legacy and independent branches, which agree
    when the limits are symmetric: the rate bounds are then the same scalars whichever the
    sign of the old velocity) and the pose follows ``unicycle_step``'s exact arc.
    """
    if limits.preserve_turning_radius:
        return robot_step(robot, v_cmd, w_cmd, dt, limits)
    v, w = slew(robot, v_cmd, w_cmd, dt, limits)
    dx, dy, yaw = arc(robot.yaw, v, w, dt)
    return UnicycleState(robot.x + dx, robot.y + dy, yaw, v, w)


def slew(robot: UnicycleState, v_cmd: np.ndarray, w_cmd: np.ndarray, dt: float,
         limits: RobotLimits) -> tuple[np.ndarray, np.ndarray]:
    """:func:`step_robot`'s new speed and turn rate (limits that do not keep the radius)."""
    v_old, w_old = robot.v, robot.w
    if limits.legacy or limits.brake_max == limits.a_max:
        v_lo, v_hi = -limits.a_max * dt, limits.a_max * dt
    else:
        v_lo, v_hi = _rate_bounds(np.asarray(v_old, dtype=float), limits.a_max,
                                  limits.brake_max, dt)
    w_lo, w_hi = -limits.alpha_max * dt, limits.alpha_max * dt
    v = v_old + clip(clip(v_cmd, -limits.v_max, limits.v_max) - v_old, v_lo, v_hi)
    w = w_old + clip(clip(w_cmd, -limits.w_max, limits.w_max) - w_old, w_lo, w_hi)
    return v, w


def arc(yaw: np.ndarray, v: np.ndarray, w: np.ndarray,
        dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``unicycle_step``'s position increments and new heading, operation for operation."""
    dtheta = w * dt
    small = np.abs(dtheta) < 1e-9
    if small.any():
        safe = np.where(small, 1.0, dtheta)
        s_fac = np.where(small, 1.0 - dtheta * dtheta / 6.0, np.sin(safe) / safe)
        c_fac = np.where(small, dtheta / 2.0, (1.0 - np.cos(safe)) / safe)
    else:   # the same numbers: every element takes the chord factors
        s_fac, c_fac = np.sin(dtheta) / dtheta, (1.0 - np.cos(dtheta)) / dtheta
    dist = v * dt
    cos_y, sin_y = np.cos(yaw), np.sin(yaw)
    return (dist * (s_fac * cos_y - c_fac * sin_y), dist * (s_fac * sin_y + c_fac * cos_y),
            np.asarray(wrap_angle(yaw + dtheta)))

_TURN_AND_RUN = 1   # reference.TURN_AND_RUN (that module imports this one)
_CHUNK = 1024
"""Encounters flown together (bounds the recorded (steps, n) arrays; the per-step numpy calls
of a loop cost as much as the arithmetic of ~1,000 elements, so smaller chunks are slower)."""
ENCOUNTERS = 1024
"""Encounters ``run_reference`` searches together (its obstacle tracks and recordings are
(steps, n) arrays, ~0.4 GB at 1,000 encounters of 30 s at 50 Hz); a larger batch is split (each
encounter's outcome is its own). The campaign's chunks (1,000) run in one part."""


def split_reference(run: Any, spec: BatchSpec, search: np.ndarray | None) -> Any:
    """``run`` (``run_reference``) on parts of ``ENCOUNTERS`` encounters, joined."""
    mask = None if search is None else np.asarray(search, dtype=bool)
    if mask is not None and mask.shape != (spec.n,):
        raise ParameterError('search', f'expected a mask of {spec.n} encounters')
    parts = [run(spec.take(index), search=None if mask is None else mask[index])
             for index in np.array_split(np.arange(spec.n), -(-spec.n // ENCOUNTERS))]
    first = parts[0]
    plan = type(first.plan)(*(np.concatenate([getattr(r.plan, f.name) for r in parts])
                              for f in dataclasses.fields(first.plan)))
    return type(first)(BatchSummary.concatenate([r.summary for r in parts]), plan,
                       np.concatenate([r.searched for r in parts]), first.candidates)


def track_columns(spec: BatchSpec, state: ObstacleState, model: Any) -> list[np.ndarray]:
    """A non-reactive obstacle's x, y, heading, speed, vx, vy, turn rate and accel, (steps, n).

    Steps ``model`` from ``state``. A :class:`~.obstacles.ConstantVelocity` obstacle that has
    settled (moving, and heading, speed, turn rate and accel as at the step before) is a fixed
    point of its step but for the position, which then gains the same increment each step:
    the rest of its columns are the settled row and the running sums of that increment
    (``np.add.accumulate`` adds in step order, as the loop does), so the same numbers.
    """
    steps, n, dt = spec.steps, spec.n, spec.dt
    cols = [np.empty((steps, n)) for _ in range(8)]
    robot_xy = spec.robot_start.position_xy()   # not used by a non-reactive model
    steady = isinstance(model, ConstantVelocity)
    start = float(np.max(model.start_time)) if steady else math.inf
    for i in range(steps):
        vxy = state.velocity_xy()
        for col, value in zip(cols, (state.x, state.y, state.heading, state.speed,
                                     vxy[..., 0], vxy[..., 1], state.turn_rate, state.accel)):
            col[i] = value
        if steady and i >= 1 and (i - 1) * dt >= start and i + 1 < steps and all(
                np.array_equal(c[i], c[i - 1]) for c in cols[2:]):
            if _settled_rest(cols, i, dt):
                break
            steady = False
        state = model.step(state, i * dt, dt, robot_xy)
    return cols


def _settled_rest(cols: list[np.ndarray], i: int, dt: float) -> bool:
    """Fill rows i + 1.. of a settled straight track (see :func:`track_columns`) if exact."""
    heading, speed, rate = cols[2][i], cols[3][i], cols[6][i]
    # unicycle_step's operations for a turn rate below its series threshold
    dtheta = rate * dt
    if not (np.all(np.abs(dtheta) < 1e-9) and np.array_equal(
            np.asarray(wrap_angle(heading + dtheta)), heading)):
        return False
    s_fac, c_fac = 1.0 - dtheta * dtheta / 6.0, dtheta / 2.0
    dist = speed * dt
    cos_y, sin_y = np.cos(heading), np.sin(heading)
    for col, step in ((cols[0], dist * (s_fac * cos_y - c_fac * sin_y)),
                      (cols[1], dist * (s_fac * sin_y + c_fac * cos_y))):
        col[i + 1:] = step   # row i stays the first term
        np.add.accumulate(col[i:], axis=0, out=col[i:])
    for col in cols[2:]:
        col[i + 1:] = col[i]
    return True


def fly(spec: BatchSpec, track: Any, plan: Any = None,
        targets: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The robot's states at every step (arrays (steps, n)) and the target's (steps, 2).

    Args:
        spec: The encounters (one non-reactive obstacle each).
        track: Their obstacle's states (``reference._Track``, columns in the order of ``spec``).
        plan: The override of every encounter (an ``EscapePlan``), or None (tracking only).
        targets: :func:`targets_of` ``spec``, if known.
    """
    p, dt, limits, steps, n = spec.params, spec.dt, spec.limits, spec.steps, spec.n
    out = {k: np.empty((steps, n)) for k in ('x', 'y', 'yaw', 'v')}
    target_xy = targets_of(spec) if targets is None else targets
    robot = spec.robot_start
    robot = UnicycleState(*(np.array(getattr(robot, k), dtype=float)
                            for k in ('x', 'y', 'yaw', 'v', 'w')))
    v_prev = np.asarray(robot.v, dtype=float).copy()
    # Turn-and-run elements take the plan's cheap command (no obstacle geometry, the same
    # numbers: EscapePlan.turn_and_run_command); the others its full command, on their rows.
    tracking_until = math.inf
    if plan is not None:
        open_loop = plan.kind == _TURN_AND_RUN
        others = np.flatnonzero(~open_loop)
        if others.size:
            closed, closed_track = plan.take(others), track.take(others)
        else:   # every element steers from its start time on: no tracking command then
            tracking_until = float(np.max(plan.start))
    for i in range(steps):
        t = i * dt
        out['x'][i], out['y'][i], out['yaw'][i], out['v'][i] = (robot.x, robot.y, robot.yaw,
                                                                 robot.v)
        if t < tracking_until:
            w_tr, v_tr = tracking_command(spec.tracking, p, x=robot.x, y=robot.y,
                                          heading=robot.yaw, target=target_xy[i],
                                          v_prev=v_prev, dt=dt)
        else:
            v_tr, w_tr = v_prev, v_prev   # every element steers: replaced below
        v_cmd, w_cmd = v_tr, w_tr
        if plan is not None:
            v_cmd, w_cmd = plan.turn_and_run_command(t, robot, v_tr, w_tr, limits, dt)
            if others.size:
                sub = UnicycleState(robot.x[others], robot.y[others], robot.yaw[others],
                                    robot.v[others], robot.w[others])
                obstacle = ObstacleState(closed_track.x[i], closed_track.y[i],
                                         closed_track.heading[i], closed_track.speed[i])
                v_cmd[others], w_cmd[others] = closed.command(
                    t, sub, obstacle, v_tr[others], w_tr[others], limits, p, dt)
        v_prev = np.asarray(v_cmd, dtype=float)
        robot = step_robot(robot, v_prev, np.asarray(w_cmd, dtype=float), dt, limits)
    out['target_x'], out['target_y'] = target_xy[:, 0], target_xy[:, 1]
    return out


def _first(mask: np.ndarray) -> np.ndarray:
    """Index of the first True along axis 0 (0 where none)."""
    return np.argmax(mask, axis=0)


def summarize_flight(spec: BatchSpec, track: Any, flight: dict[str, np.ndarray],
                     rejoin_tolerance: float) -> BatchSummary:
    """``run_spec``'s metrics of a flight (tracking only: no u_ca, never engaged).

    ``flight``: the robot's 'x', 'y', 'yaw', 'v' (steps, n) and the target's 'target_x',
    'target_y' (steps,); or shared paths' states (with 'vx', 'vy') and the encounters'
    'columns' of them.

    Computed over blocks of steps that fit a cache (the same elementwise operations; minima,
    maxima and first/last crossings joined across the blocks), so the same numbers.
    """
    p, dt, steps, n = spec.params, spec.dt, spec.steps, spec.n
    metrics = _Metrics(n, p, dt, steps, rejoin_tolerance)
    closest = np.zeros(n, dtype=np.intp)
    first_in = np.full(n, -1, dtype=np.intp)    # first step inside T (-1: none yet)
    last_bad = np.full(n, -1, dtype=np.intp)    # last step off the path (-1: none)
    block = max(1, _BLOCK_ELEMENTS // max(n, 1))
    for lo in range(0, steps, block):
        span = slice(lo, min(lo + block, steps))
        if 'columns' in flight:   # shared paths (reference_shared.Paths.states), by column
            cols = flight['columns']
            x, y, v, rvx, rvy = (flight[k][span][:, cols] for k in ('x', 'y', 'v', 'vx', 'vy'))
        else:
            x, y, yaw, v = (flight[k][span] for k in ('x', 'y', 'yaw', 'v'))
            # batch._range_and_rate (robot.velocity_xy, obstacle states as the loop sees them)
            rvx, rvy = np.multiply(v, np.cos(yaw)), np.multiply(v, np.sin(yaw))
        dx, dy = track.x[span] - x, track.y[span] - y
        dvx, dvy = track.vx[span] - rvx, track.vy[span] - rvy
        rho = np.hypot(dx, dy)
        with np.errstate(divide='ignore', invalid='ignore'):
            rho_dot = np.where(rho > 0.0, (dx * dvx + dy * dvy) / rho, np.nan)
        if lo == 0:
            start = spec.robot_start
            metrics.start(rho[0], rho_dot[0], los_geometry(
                start.position_xy(), start.velocity_xy(),
                np.stack([track.x[0], track.y[0]], axis=-1),
                np.stack([track.vx[0], track.vy[0]], axis=-1)).los, start)
        # batch._Metrics.update, every step of the block at once
        with np.errstate(divide='ignore', invalid='ignore'):
            ttc = np.where(rho_dot < 0.0, rho / -rho_dot, np.inf)
            loom = np.where(rho > 0.0, np.minimum(rho_dot / rho, 0.0), -np.inf)
            margin = np.where(np.isfinite(rho_dot),
                              rho - np.maximum(p.r, -p.tau_safe * rho_dot), -p.r)
        hit = rho <= p.r
        inside = hit | (loom <= -1.0 / p.tau_safe)
        low = rho.min(axis=0)
        lower = low < metrics.rho_min   # the first minimum: the loop keeps strict decreases
        closest = np.where(lower, lo + np.argmin(rho, axis=0), closest)
        metrics.rho_min = np.where(lower, low, metrics.rho_min)
        np.minimum(metrics.tau_min, ttc.min(axis=0), out=metrics.tau_min)
        np.minimum(metrics.margin, margin.min(axis=0), out=metrics.margin)
        metrics.collided |= hit.any(axis=0)
        now_in = inside.any(axis=0)
        first_in = np.where((first_in < 0) & now_in, lo + _first(inside), first_in)
        err = np.hypot(flight['target_x'][span, None] - x, flight['target_y'][span, None] - y)
        np.maximum(metrics.err_max, err.max(axis=0), out=metrics.err_max)
        bad = err > metrics.tol
        last_bad = np.where(bad.any(axis=0), span.stop - 1 - _first(bad[::-1]), last_bad)
        metrics.err_last = err[-1]
        np.minimum(metrics.r_vmin, v.min(axis=0), out=metrics.r_vmin)
        np.maximum(metrics.r_vmax, v.max(axis=0), out=metrics.r_vmax)
    metrics.t_closest = np.where(np.isfinite(metrics.rho_min), closest * dt, 0.0)
    metrics.entered = first_in >= 0
    metrics.t_enter = np.where(metrics.entered, first_in * dt, np.nan)
    metrics.last_bad = np.where(last_bad >= 0, last_bad * dt, -np.inf)
    for name, field in (('o_speed', 'speed'), ('o_turn', 'turn_rate'), ('o_accel', 'accel')):
        values = getattr(track, field)   # (steps, n), or its largest magnitudes (n,)
        np.maximum(getattr(metrics, name), values if values.ndim == 1
                   else np.abs(values).max(axis=0), out=getattr(metrics, name))
    return metrics.result()


_BLOCK_ELEMENTS = 32768
"""Steps x encounters of one block of :func:`summarize_flight` (its temporaries fit a cache)."""


def run_lean(spec: BatchSpec, track: Any, plan: Any = None, *,
             rejoin_tolerance: float = 0.5, targets: np.ndarray | None = None) -> BatchSummary:
    """``run_spec(spec, avoidance=False, tracking_only=True, override=plan)`` (its metrics).

    For one obstacle that does not react to the robot, whose states ``track`` holds.
    """
    parts = []
    for lo in range(0, spec.n, _CHUNK):
        index = np.arange(lo, min(lo + _CHUNK, spec.n))
        part = spec if index.size == spec.n else spec.take(index)
        part_track = track if index.size == spec.n else track.take(index)
        part_plan = None if plan is None else (plan if index.size == spec.n
                                               else plan.take(index))
        parts.append(summarize_flight(part, part_track, fly(part, part_track, part_plan,
                                                            targets),
                                      rejoin_tolerance))
    return parts[0] if len(parts) == 1 else BatchSummary.concatenate(parts)


def t_of(i: int, dt: float) -> float:
    """Time of step ``i`` [s], as the batch loop computes it."""
    return i * dt


def range_rate_loom_margin(dx: np.ndarray, dy: np.ndarray, dvx: np.ndarray, dvy: np.ndarray,
                           r: float, tau_safe: float) -> tuple[np.ndarray, ...]:
    """Range [m], range rate [m/s], loom [1/s] and margin to T [m] of relative states.

    batch._range_and_rate and batch._Metrics.update, operation for operation, so the
    reference's ranking keys are the batch loop's bit for bit.
    """
    rho = np.hypot(dx, dy)
    with np.errstate(divide='ignore', invalid='ignore'):
        rho_dot = np.where(rho > 0.0, (dx * dvx + dy * dvy) / rho, np.nan)
        loom = np.where(rho > 0.0, np.minimum(rho_dot / rho, 0.0), -np.inf)
        margin = np.where(np.isfinite(rho_dot),
                          rho - np.maximum(r, -tau_safe * rho_dot), -r)
    return rho, rho_dot, loom, margin


def retire(done: np.ndarray, pruned: np.ndarray, key_now: np.ndarray, keys: np.ndarray,
           floor: np.ndarray, alive: np.ndarray, enc: np.ndarray) -> np.ndarray:
    """Retire the ``done`` elements of a ranking: write their keys, raise the floors.

    An encounter's floor rises to the keys of its retired elements that were not pruned
    (exact keys: the encounter's best is at least that).

    Returns:
        The mask of the elements kept.
    """
    keys[alive[done]] = key_now[done]
    final = done & ~pruned
    np.maximum.at(floor, enc[final], key_now[final])
    return ~done


def settled_runs(plan: Any, robot: UnicycleState, tol: float, receding: np.ndarray,
                 started: np.ndarray) -> np.ndarray:
    """Turn-and-run elements on their heading and speed, not turning, their passage over."""
    error = np.abs(np.asarray(wrap_angle(plan.heading - robot.yaw)))
    return ((error <= tol) & (np.abs(robot.w) <= tol) & (np.abs(robot.v - plan.speed) <= tol)
            & receding & started)


def take_robot(robot: UnicycleState, keep: np.ndarray) -> UnicycleState:
    """The robot states of the kept elements (a mask or indices)."""
    return UnicycleState(*(np.asarray(getattr(robot, f.name))[keep]
                           for f in dataclasses.fields(UnicycleState)))


def keep_rows(keep: np.ndarray, plan: Any, robot: UnicycleState, *arrays: np.ndarray
              ) -> tuple[Any, ...]:
    """What the candidates still running keep after a retirement (``keep``: a mask).

    Returns:
        ``plan`` and ``robot`` at ``keep``, then each of ``arrays`` at ``keep``, in order.
    """
    return (plan.take(np.flatnonzero(keep)), take_robot(robot, keep),
            *(a[keep] for a in arrays))


_RECORD_BYTES = 400e6
"""Largest recording of a dodge block's states (else the chosen candidates are flown again)."""
_STATES = ('x', 'y', 'yaw', 'v')


class StepRecorder:
    """The robot states of the elements still running at each step, within a memory budget.

    Memory follows the elements the search actually steps (dropped candidates cost nothing
    after they are dropped); past the budget the recording is abandoned (``steps`` None).
    """

    def __init__(self, budget: float | None = None) -> None:
        self.steps: list[tuple[Any, ...]] | None = []
        self.left = _RECORD_BYTES if budget is None else budget   # read now: tests patch it
        self.moves: list[tuple[int, np.ndarray, np.ndarray]] = []   # (step, elements, who)

    def add(self, alive: np.ndarray, robot: UnicycleState) -> None:
        """Record step ``len(steps)``: the states of elements ``alive`` (ascending)."""
        if self.steps is None:
            return
        self.left -= 40.0 * alive.size
        if self.left < 0.0:
            self.steps = None
            return
        self.steps.append((alive, *(getattr(robot, k) for k in _STATES)))

    def moved(self, step: int, elements: np.ndarray, runs_for: np.ndarray) -> None:
        """From step ``step`` on, ``runs_for[k]`` runs for ``elements[k]`` (itself: it runs)."""
        self.moves.append((step, np.array(elements), np.array(runs_for)))

    def states(self, elements: np.ndarray) -> dict[str, np.ndarray] | None:
        """Arrays (steps, len(elements)) of elements that ran to the end (None: abandoned)."""
        if self.steps is None:
            return None
        steps = len(self.steps)
        who = np.tile(elements, (steps, 1))   # the element that ran for each, step by step
        for step, moved, runs_for in self.moves:
            order = np.argsort(moved)
            at = np.minimum(np.searchsorted(moved[order], elements), moved.size - 1)
            hit = moved[order][at] == elements
            who[step:, hit] = runs_for[order][at[hit]]
        out = {k: np.empty((steps, elements.size)) for k in _STATES}
        for i, (alive, *values) in enumerate(self.steps):
            pos = np.searchsorted(alive, who[i])
            for k, value in zip(_STATES, values):
                if np.shape(value) != alive.shape:   # a state shared by every element
                    value = np.broadcast_to(np.asarray(value, dtype=float), alive.shape)
                out[k][i] = value[pos]
        return out


def rank_recorded(rank: Any, group: BatchSpec, candidates: Any, block: np.ndarray,
                  open_loop: tuple[np.ndarray, np.ndarray], floor: np.ndarray,
                  base_keys: np.ndarray, flights: dict[str, np.ndarray],
                  rows: np.ndarray, *, extra: bool = True) -> np.ndarray:
    """Rank the dodges ``block`` of a group, recording the states of the chosen candidates.

    Each encounter's best turn-and-run (the first maximum of ``open_loop``'s keys) runs beside
    its dodges through the same ``rank`` (``reference._rank``: an element's command and steps
    are its own, and the floor does not rise in a dodge block, so the dodges' keys are those
    of a run without it), and every element's robot states are recorded. The candidate
    ``run_reference`` will choose -- the first maximum of (tracking only, turn-and-run,
    dodges), as there -- has run to the end (a dodge is never retired, only dropped below a
    key another candidate reaches): its states go to columns ``rows`` of ``flights``
    (``flights['recorded']`` marks them), so it needs no second run.

    Args:
        rank: ``reference._rank`` with the group's track and targets.
        group: The group's encounters.
        candidates: Every candidate (``EscapePlan``).
        block: The dodges' candidate indices.
        open_loop: (turn-and-run candidate indices, their keys (g, size)).
        floor: Per encounter, the best key so far.
        base_keys: Per encounter, tracking only's key.
        flights: Arrays (steps, searched) 'x', 'y', 'yaw', 'v' and (searched,) 'recorded'.
        rows: The group's columns of ``flights``.
        extra: Run each encounter's best turn-and-run beside the dodges (False: the caller
            has its states, ``reference_shared``; only the dodges are recorded).

    Returns:
        The dodges' keys, (g * block.size,), encounter by encounter.
    """
    g, steps = group.n, group.steps
    width = block.size + extra
    tnr_block, tnr_keys = open_loop
    best_tnr = tnr_block[np.argmax(tnr_keys, axis=1)]
    cand = np.concatenate([np.tile(block, (g, 1))] + [best_tnr[:, None]] * extra,
                          axis=1).ravel()
    enc = np.repeat(np.arange(g), width)
    record = StepRecorder()
    keys = rank(group.take(enc), candidates.take(cand), enc=enc, floor=floor,
                tracking_until=math.inf, turn_and_run=False, record=record).reshape(g, width)
    dodge_keys = keys[:, :block.size]
    every = np.full((g, len(candidates.kind)), -np.inf)
    every[:, 0] = base_keys
    every[:, tnr_block] = tnr_keys
    every[:, block] = dodge_keys
    chosen = np.argmax(every, axis=1)   # run_reference's choice
    is_dodge = np.isin(chosen, block)
    col = np.where(is_dodge, np.minimum(np.searchsorted(block, chosen), block.size - 1),
                   width - 1)
    ok = (chosen > 0) & (is_dodge | (extra & (chosen == best_tnr)))
    flat = np.arange(g) * width + col
    states = record.states(flat[ok]) if len(record.steps or ()) == steps else None
    if states is not None:
        for name, values in states.items():
            flights[name][:, rows[ok]] = values
        flights['recorded'][rows[ok]] = True
    return dodge_keys.ravel()


def chosen_runs(spec: BatchSpec, track: Any, index: np.ndarray, columns: np.ndarray,
                flights: dict[str, np.ndarray] | None, fly_again: Any,
                rejoin_tolerance: float) -> dict[str, np.ndarray]:
    """Metrics of the chosen manoeuvres of encounters ``index`` of ``spec``.

    From the search's recording (``flights`` columns ``columns``) where it has one, else
    ``fly_again(mask of index)`` (a :class:`BatchSummary`).
    """
    recorded = (np.zeros(index.size, dtype=bool) if flights is None
                else flights['recorded'][columns])
    parts = []
    if recorded.any():
        sel = columns[recorded]
        flight = {k: flights[k][:, sel] for k in ('x', 'y', 'yaw', 'v')}
        targets = targets_of(spec)
        flight['target_x'], flight['target_y'] = targets[:, 0], targets[:, 1]
        parts.append((recorded, summarize_flight(spec.take(index[recorded]),
                                                 track.take(index[recorded]), flight,
                                                 rejoin_tolerance)))
    if not recorded.all():
        parts.append((~recorded, fly_again(~recorded)))
    metrics: dict[str, np.ndarray] = {}
    for mask, part in parts:
        for key, value in part.metrics().items():
            metrics.setdefault(key, np.zeros(index.size, dtype=value.dtype))[mask] = value
    return metrics
