"""Open-loop runs the encounters of a batch share: fly each robot path once, rank by windows.

Tracking only and a turn-and-run do not look at the obstacle: the robot's command is a function
of its own state, the mission (one trajectory per batch) and the plan. Encounters whose robots
start in the same state (bit for bit) therefore fly the same path under the same plan -- a
campaign's robots all start at the origin, so one path per candidate serves every encounter.
:func:`start_classes` finds the encounters that start alike, :func:`fly_paths` flies tracking
only and every turn-and-run once per class (the same functions on the same numbers as
``reference_lean.fly`` and ``reference_open_loop.rank_open_loop``), and
:func:`rank_paths` ranks the turn-and-run candidates of each encounter on those paths: what
``rank_open_loop`` does between its checks, the windowed metrics, the retirements and the key
bounds, without a step loop (the robot's states are looked up, not stepped), so the same keys.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .batch import BatchSpec
from .fast_step import scalar_tracking
from .fast_unicycle import scalar_robot_step
from .reference_lean import arc, slew, step_robot, t_of
from .reference_open_loop import _expand, _retire, accumulate_window, stand_ins
from .tracking import tracking_command
from .unicycle import UnicycleState

__all__ = ['SHARE', 'SHARE_BYTES', 'Paths', 'fly_paths', 'rank_paths', 'shared_pays',
           'start_classes']

SHARE = 16
"""Shared paths pay off when the classes are at most 1/SHARE of the encounters (a path runs
every step, a per-encounter run retires early: ~1/17 of the steps at 1,000 head-on)."""
SHARE_BYTES = 64 * 2**20
"""Largest memory the shared paths may take [bytes]: a batch with many start classes runs per
encounter instead (a campaign's batch has one class: 49 paths x 1,500 steps are 4 MB)."""
_POSE = ('x', 'y', 'yaw', 'v', 'w')


def shared_pays(classes: int, n: int, width: int, steps: int) -> bool:
    """Whether ``classes`` start classes of ``n`` encounters should share their paths.

    Args:
        classes: Start classes (:func:`start_classes`).
        n: Encounters in the batch.
        width: Paths per class (tracking only and each turn-and-run candidate).
        steps: Control steps of a path.
    """
    # 7 float64 arrays (steps, classes * width): x, y, yaw, v, w, vx, vy
    return (classes * SHARE <= max(n, SHARE)
            and classes * width * steps * 7 * 8 <= SHARE_BYTES)


def start_classes(spec: BatchSpec) -> tuple[np.ndarray, np.ndarray]:
    """Encounters whose robots start in the same state, bit for bit.

    Returns:
        (first, of): the first encounter of each class, and each encounter's class.
    """
    rows = np.stack([np.broadcast_to(np.asarray(getattr(spec.robot_start, k), dtype=float),
                                     (spec.n,)) for k in _POSE], axis=1)
    # bits, not values: 0.0 and -0.0 (or two nans) need not fly the same path
    _, first, of = np.unique(np.ascontiguousarray(rows).view(np.uint64), axis=0,
                             return_index=True, return_inverse=True)
    return first, np.ravel(of)


class Paths:
    """Robot states at every step of shared open-loop runs (arrays (steps, m)).

    Attributes:
        states: 'x', 'y', 'yaw', 'v', 'w' and the velocity 'vx', 'vy' (``v cos yaw``,
            ``v sin yaw``, as ``batch._range_and_rate`` computes them).
        width: Paths per class: tracking only (column 0) and one per turn-and-run candidate.
    """

    def __init__(self, states: dict[str, np.ndarray], width: int) -> None:
        self.states = states
        self.width = width

    def column(self, cls: np.ndarray, j: np.ndarray | int) -> np.ndarray:
        """The path of class ``cls`` and plan column ``j`` (0: tracking only)."""
        return np.asarray(cls) * self.width + j

    def flight(self, columns: np.ndarray) -> dict[str, np.ndarray]:
        """The states of ``columns`` as ``reference_lean.fly`` records them."""
        return {k: self.states[k][:, columns] for k in ('x', 'y', 'yaw', 'v')}

    def by_column(self, columns: np.ndarray, targets: np.ndarray) -> dict[str, Any]:
        """A flight of ``columns`` for ``reference_lean.summarize_flight``, gathered there."""
        return {**self.states, 'columns': np.asarray(columns), 'target_x': targets[:, 0],
                'target_y': targets[:, 1]}


def fly_paths(spec: BatchSpec, first: np.ndarray, plan: Any, targets: np.ndarray) -> Paths:
    """Fly tracking only and each turn-and-run of ``plan`` from each class's start.

    ``plan``: turn-and-run elements (an ``EscapePlan``, possibly empty). Column
    ``c * (1 + len(plan)) + j`` is class ``c`` under tracking only (j = 0) or plan element
    j - 1. Each step is ``rank_open_loop``'s (the tracking command on the rows that have not
    started, the plan's command, ``step_robot``), tracking only a plan that never starts.
    """
    p, dt, limits, steps = spec.params, spec.dt, spec.limits, spec.steps
    width = 1 + len(plan.kind)
    never = type(plan)(*(np.concatenate([np.array([value], dtype=getattr(plan, f).dtype),
                                         getattr(plan, f)]) for f, value in (
        ('kind', 1), ('start', np.inf), ('heading', 0.0), ('speed', 0.0), ('trigger', 0.0),
        ('side', 0.0), ('flee', False))))
    every = never.take(np.tile(np.arange(width), first.size))
    index = np.repeat(first, width)
    robot = UnicycleState(*(np.asarray(getattr(spec.robot_start, k), dtype=float)[index]
                            for k in _POSE))
    v_prev = robot.v.copy()
    out = {k: np.empty((steps, index.size)) for k in _POSE}
    active = np.arange(index.size)   # the columns still stepped
    known = _tracking_paths(spec, first, targets)
    if known is not None:   # tracking only flown on floats (checked): step the others
        for k in _POSE:
            out[k][:, ::width] = known[k]
        active = np.flatnonzero(np.arange(index.size) % width != 0)
        every, v_prev = every.take(active), v_prev[active]
        robot = UnicycleState(*(getattr(robot, k)[active] for k in _POSE))
    opens = bool(np.isfinite(every.start).any())   # some column steers (or will)
    for i in range(steps):
        for k in _POSE:
            if active.size == index.size:
                out[k][i] = getattr(robot, k)
            else:
                out[k][i, active] = getattr(robot, k)
        if i == steps - 1 or not active.size:
            break
        t = t_of(i, dt)
        v, omega = v_prev.copy(), v_prev.copy()   # steering: overridden below
        rows = np.flatnonzero(~(t >= every.start))
        if rows.size:
            omega[rows], v[rows] = tracking_command(
                spec.tracking, p, x=robot.x[rows], y=robot.y[rows], heading=robot.yaw[rows],
                target=targets[i], v_prev=v_prev[rows], dt=dt)
        if opens:   # else only tracking only is left: the command is the tracking one
            v, omega = every.turn_and_run_command(t, robot, v, omega, limits, dt)
        v_prev = np.asarray(v, dtype=float)
        if limits.preserve_turning_radius:
            robot = step_robot(robot, v_prev, np.asarray(omega, dtype=float), dt, limits)
            continue
        v_new, w_new = slew(robot, v_prev, np.asarray(omega, dtype=float), dt, limits)
        dx, dy, yaw = arc(robot.yaw, v_new, w_new, dt)
        new = UnicycleState(robot.x + dx, robot.y + dy, yaw, v_new, w_new)
        # A steering turn-and-run's next state is a function of its heading, speed and turn
        # rate alone: once a step leaves them as they were (bit for bit), they stay so, and
        # the position gains the same increment every step (running sums, in step order).
        fixed = (t >= every.start) & _same_bits(robot, new) if opens else None
        if fixed is not None and fixed.any():
            cols, tail = active[fixed], slice(i + 1, steps)
            for k in ('yaw', 'v', 'w'):
                out[k][tail, cols] = getattr(new, k)[fixed]
            for k, step in (('x', dx), ('y', dy)):
                rows_k = np.empty((steps - i - 1, cols.size))
                rows_k[0], rows_k[1:] = getattr(new, k)[fixed], step[fixed]
                out[k][tail, cols] = np.add.accumulate(rows_k, axis=0)
            keep = ~fixed
            active, every, v_prev = active[keep], every.take(np.flatnonzero(keep)), v_prev[keep]
            new = UnicycleState(*(getattr(new, k)[keep] for k in _POSE))
            opens = bool(np.isfinite(every.start).any())
            if not active.size:
                break
        robot = new
    out['vx'] = np.multiply(out['v'], np.cos(out['yaw']))
    out['vy'] = np.multiply(out['v'], np.sin(out['yaw']))
    return Paths(out, width)


_FLOATS = 4
"""Most classes whose tracking-only path is flown on floats (one Python loop each)."""


def _tracking_paths(spec: BatchSpec, first: np.ndarray,
                    targets: np.ndarray) -> dict[str, np.ndarray] | None:
    """Tracking only from each class's start, (steps, classes), on floats; None: not here.

    A lone path on numpy arrays costs ~50 us a step in call overhead; ``fast_step`` and
    ``fast_unicycle`` repeat the same operations on floats. Their result is then checked
    against the array path, every step at once (each step's tracking command and
    ``step_robot`` on the recorded states, as arrays): equal bit for bit, the path is the
    array path's by induction from the start; otherwise (or with a limiter those do not
    cover) None, and the caller steps it on arrays.
    """
    if first.size > _FLOATS or not spec.limits.legacy or spec.steps < 2:
        return None
    p, dt, steps, limits = spec.params, spec.dt, spec.steps, spec.limits
    out = {k: np.empty((steps, first.size)) for k in (*_POSE, 'v_prev')}
    tx, ty = targets[:, 0].tolist(), targets[:, 1].tolist()
    for c, e in enumerate(first):
        state = UnicycleState(*(float(np.asarray(getattr(spec.robot_start, k))[e])
                                for k in _POSE))
        v_prev = state.v
        rows = []
        for i in range(steps):
            rows.append((state.x, state.y, state.yaw, state.v, state.w, v_prev))
            if i == steps - 1:
                break
            w_cmd, v_prev = scalar_tracking(spec.tracking, p, x=state.x, y=state.y,
                                            heading=state.yaw, target_x=tx[i],
                                            target_y=ty[i], v_prev=v_prev, dt=dt)
            state = scalar_robot_step(state, v_prev, w_cmd, dt, limits)
            if state is None:
                return None
        for k, column in zip((*_POSE, 'v_prev'), zip(*rows)):
            out[k][:, c] = column
    # the check: every step's array command and step on the recorded states
    now = UnicycleState(*(out[k][:-1] for k in _POSE))
    w_cmd, v_cmd = tracking_command(spec.tracking, p, x=now.x, y=now.y, heading=now.yaw,
                                    target=targets[:-1, None, :], v_prev=out['v_prev'][:-1],
                                    dt=dt)
    after = step_robot(now, np.asarray(v_cmd, dtype=float), np.asarray(w_cmd, dtype=float),
                       dt, limits)
    same = _same_bits(UnicycleState(*(out[k][1:] for k in _POSE)), after)
    for old, new in ((out['x'][1:], after.x), (out['y'][1:], after.y),
                     (out['v_prev'][1:], v_cmd)):
        same &= np.asarray(old).view(np.uint64) == np.asarray(new, dtype=float).view(np.uint64)
    return out if bool(np.all(same)) else None


def _same_bits(a: UnicycleState, b: UnicycleState) -> np.ndarray:
    """Heading, speed and turn rate equal bit for bit (and finite)."""
    same = np.ones(np.shape(a.yaw), dtype=bool)
    for k in ('yaw', 'v', 'w'):
        old, now = np.asarray(getattr(a, k), dtype=float), np.asarray(getattr(b, k), dtype=float)
        same &= (old.view(np.uint64) == now.view(np.uint64)) & np.isfinite(now)
    return same


def rank_paths(spec: BatchSpec, plan: Any, track: Any, enc: np.ndarray, path: np.ndarray,
               floor: np.ndarray, paths: Paths, *, tracking_until: float) -> np.ndarray:
    """``rank_open_loop``'s keys of turn-and-run elements that fly shared ``paths``.

    Element e is ``plan`` element e against column ``enc[e]`` of ``track``; its robot flies
    column ``path[e]`` of ``paths``. ``rank_open_loop`` computes the window's metrics at its
    checks (every ``reference._FINISH_EVERY`` steps, the last step, and where a later start
    falls due) and retires elements there; between them it only steps the robots. Here the
    robots' states are the paths', so only those steps run: the same windows, stand-ins,
    retirements and bounds (its helpers), on the same numbers, give the same keys.
    """
    from .reference import _FINISH_EVERY, _key   # noqa: PLC0415
    p, dt, steps = spec.params, spec.dt, spec.steps
    n = enc.size
    keys = np.zeros(n)
    el = {k: np.zeros(n) for k in _POSE}   # the pose at the last check, for _retire
    el.update(rho_min=np.full(n, np.inf), margin_min=np.full(n, np.inf),
              collided=np.zeros(n, dtype=bool), entered=np.zeros(n, dtype=bool),
              probed=np.zeros(n, dtype=bool), upper=np.full(n, np.inf),
              enc=np.asarray(enc), id=np.arange(n), path=np.asarray(path))
    floor = np.array(floor, dtype=float)
    rep_of, hidden, shown = stand_ins(plan, el['enc'], dt)   # as rank_open_loop
    all_plan = plan
    el = {k: a[shown] for k, a in el.items()}
    plan = all_plan.take(shown)
    times = np.array([t_of(i, dt) for i in range(steps)])
    events = set(range(0, steps, _FINISH_EVERY)) | {steps - 1}
    for start in np.unique(all_plan.start[hidden]):   # the first step each start falls due
        due_at = np.flatnonzero(times >= start)
        events |= {int(due_at[0])} if due_at.size else set()
    s = paths.states
    first = 0   # the window's first step
    for i in sorted(events):
        t = times[i]
        due = hidden[t >= all_plan.start[hidden]]
        span, cols, own = slice(first, i + 1), el['enc'], el['path']
        dx, dy = track.x[span][:, cols] - s['x'][span][:, own], \
            track.y[span][:, cols] - s['y'][span][:, own]
        dvx, dvy = track.vx[span][:, cols] - s['vx'][span][:, own], \
            track.vy[span][:, cols] - s['vy'][span][:, own]
        rho_dot = accumulate_window(el, dx, dy, dvx, dvy, p)
        first = i + 1
        if i == steps - 1:
            break
        if i % _FINISH_EVERY == 0:
            for k in _POSE:
                el[k] = s[k][i, own]
            frozen = np.isin(el['id'], rep_of[due]) if due.size else None
            el, plan = _retire(el, plan, keys, floor, track, i, dt, p, rho_dot[-1],
                               t >= tracking_until, _key, frozen)
        if due.size:
            size = el['id'].size
            el, plan = _expand(el, plan, all_plan, due, rep_of, keys, n)
            el['path'][size:] = path[el['id'][size:]]   # copies fly their own paths on
            hidden = hidden[~(t >= all_plan.start[hidden])]
        if not el['id'].size:
            break
    if el['id'].size:
        keys[el['id']] = _key(el['collided'], el['entered'], el['rho_min'], el['margin_min'])
    keys[hidden] = keys[rep_of[hidden]]   # never started: their representative's run
    return keys
