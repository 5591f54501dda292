"""The search's turn-and-run block: windowed metrics, shared runs, bounds on the final keys.

:func:`rank_open_loop` ranks the turn-and-run candidates against a non-reactive obstacle.
Candidates that start later follow the mission until their start: those of one encounter and
start time are one run until then, stepped once. Once every candidate steers, a turn-and-run
robot that has reached its heading and speed (``reference._SETTLED``) runs in a straight line
at that speed to the end of the run, and a non-reactive obstacle's states at every step are
known (``reference._Track``). So the candidate's future range and range rate can be predicted
without stepping the robot: the prediction differs from the stepped run only by the settling
tolerance and rounding (far below :data:`EPS_POS` / :data:`EPS_VEL`). Widened by those
tolerances it bounds the run's ``reference_key`` from both sides:

* from above over a subsample of the future steps (a minimum over fewer steps is larger): a
  candidate whose upper bound is below a key some candidate reaches cannot be chosen;
* from below over every future step: a key the encounter's best candidate reaches at least (it
  raises the floor against which the others are dropped).

Neither bound is taken as a key (the search keeps the exact keys of the candidates that can be
chosen), so the choices are those of the exhaustive search.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .angles import wrap_angle
from .batch import BatchSpec
from .reference_lean import range_rate_loom_margin, step_robot, t_of
from .tracking import tracking_command
from .unicycle import UnicycleState

__all__ = ['EPS_POS', 'EPS_VEL', 'STRIDE', 'key_bounds', 'rank_open_loop', 'stand_ins',
           'accumulate_window']

EPS_POS = 1e-5
"""[m] bound on the predicted positions' error (settled within 1e-9: < 1e-6 m over 30 s)."""
EPS_VEL = 1e-7
"""[m/s] bound on the predicted velocities' error."""
STRIDE = 25
"""Steps between the future samples of the upper bound (0.5 s at 50 Hz)."""
_COLUMNS = 1024   # elements bounded together
_ENTER_GAP = 1e-6   # [m] margin kept off 0 so that the loom test agrees with the margin's sign


def _future(track: Any, enc: np.ndarray, x: np.ndarray, y: np.ndarray, heading: np.ndarray,
            speed: np.ndarray, i: int, dt: float, stride: int) -> tuple[np.ndarray, ...]:
    """Predicted range and range rate at steps i + stride, i + 2 stride, ... (rows)."""
    steps = np.arange(i + stride, track.x.shape[0], stride)
    lag = ((steps - i) * dt)[:, None]
    cos_h, sin_h = np.cos(heading), np.sin(heading)
    dx = track.x[steps][:, enc] - (x + lag * (speed * cos_h))
    dy = track.y[steps][:, enc] - (y + lag * (speed * sin_h))
    dvx = track.vx[steps][:, enc] - speed * cos_h
    dvy = track.vy[steps][:, enc] - speed * sin_h
    rho = np.hypot(dx, dy)
    with np.errstate(divide='ignore', invalid='ignore'):
        rho_dot = (dx * dvx + dy * dvy) / rho
        # |error of rho_dot| <= velocity error + 2 |dv| position error / rho
        slack = EPS_VEL + 2.0 * np.hypot(dvx, dvy) * EPS_POS / np.maximum(rho - EPS_POS, 1e-3)
    return rho, np.nan_to_num(rho_dot, nan=0.0), slack


def key_bounds(track: Any, enc: np.ndarray, state: tuple[np.ndarray, ...], params: Any,
               i: int, dt: float, so_far: tuple[np.ndarray, ...], *, lower: bool,
               key: Any) -> np.ndarray:
    """Upper (``lower=False``, every ``STRIDE`` steps) or lower bounds of the final keys.

    Args:
        track: The obstacle's states at every step (``reference._Track``).
        enc: Each element's column of ``track``.
        state: The elements' (x, y, heading, speed) at step ``i`` (settled: heading and speed
            the plan's).
        params: Avoidance parameters (r, tau_safe).
        i: The step of ``state`` (its metrics are in ``so_far``).
        dt: Control period [s].
        so_far: (collided, entered, rho_min, margin_min) over steps 0..i.
        lower: Which bound.
        key: ``reference._key``.
    """
    r, tau = params.r, params.tau_safe
    collided, entered, rho_min, margin_min = so_far
    if i + 1 >= track.x.shape[0]:
        return key(collided, entered, rho_min, margin_min)
    sign = -1.0 if lower else 1.0
    low_rho, low_margin = np.empty(enc.size), np.empty(enc.size)
    hit, inside = collided.copy(), entered.copy()
    for lo in range(0, enc.size, _COLUMNS):   # (future steps, columns) arrays that fit a cache
        part = slice(lo, lo + _COLUMNS)
        rho, rho_dot, slack = _future(track, enc[part], *(a[part] for a in state), i, dt,
                                      1 if lower else STRIDE)
        rho_b = rho + sign * EPS_POS
        margin_b = rho_b - np.maximum(r, -tau * (rho_dot + sign * slack))
        if lower:   # the worst the run can do: every doubt counts against it
            hit[part] |= (rho_b <= r).any(axis=0)
            inside[part] |= (margin_b <= _ENTER_GAP).any(axis=0)
        else:       # the best it can do: only what surely happens counts
            hit[part] |= (rho_b < r).any(axis=0)
            inside[part] |= (margin_b < -_ENTER_GAP).any(axis=0)
        low_rho[part], low_margin[part] = rho_b.min(axis=0), margin_b.min(axis=0)
    return key(hit, inside | hit, np.minimum(rho_min, low_rho),
               np.minimum(margin_min, low_margin))


_POSE = ('x', 'y', 'yaw', 'v', 'w')


def _robot(el: dict[str, np.ndarray]) -> UnicycleState:
    return UnicycleState(*(el[k] for k in _POSE))


def accumulate_window(el: dict[str, np.ndarray], dx: np.ndarray, dy: np.ndarray,
                      dvx: np.ndarray, dvy: np.ndarray, p: Any) -> np.ndarray:
    """Fold a window of relative states (steps, elements) into the running metrics of ``el``.

    ``rho_min``, ``margin_min``, ``collided`` and ``entered`` (T: rho <= r or TTC <= tau_safe)
    are updated in place. Returns the window's range rate rho_dot [m/s].
    """
    rho, rho_dot, loom, margin = range_rate_loom_margin(dx, dy, dvx, dvy, p.r, p.tau_safe)
    low = np.fmin.reduce(rho, axis=0)   # a nan step leaves rho_min as it was
    el['rho_min'] = np.where(low < el['rho_min'], low, el['rho_min'])
    np.minimum(el['margin_min'], margin.min(axis=0), out=el['margin_min'])
    hit = rho <= p.r
    el['collided'] |= hit.any(axis=0)
    el['entered'] |= (hit | (loom <= -1.0 / p.tau_safe)).any(axis=0)
    return rho_dot


def stand_ins(plan: Any, enc: np.ndarray, dt: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Elements that start later share one run per (start, encounter) until they start.

    Args:
        plan: The candidates (an ``EscapePlan``), one per element.
        enc: Each element's encounter.
        dt: Control period [s].

    Returns:
        (rep_of, hidden, shown): the element whose run stands for each one until its start,
        the elements stood in for, and the ones run.
    """
    rep_of = np.arange(enc.size)
    later = np.flatnonzero(plan.start > t_of(0, dt))
    if later.size:
        _, first_of, inverse = np.unique(np.stack([plan.start[later], enc[later]], axis=1),
                                         axis=0, return_index=True, return_inverse=True)
        rep_of[later] = later[first_of][np.ravel(inverse)]
    return (rep_of, np.flatnonzero(rep_of != np.arange(enc.size)),
            np.flatnonzero(rep_of == np.arange(enc.size)))


def rank_open_loop(spec: BatchSpec, plan: Any, track: Any, enc: np.ndarray, floor: np.ndarray,
                   *, tracking_until: float, targets: np.ndarray) -> np.ndarray:
    """``reference._rank`` of turn-and-run elements against a non-reactive obstacle.

    The command of a turn-and-run needs no obstacle geometry, so the ranking metrics are not
    computed step by step: the robot's states are recorded between two retirement checks
    (``reference._FINISH_EVERY`` steps) and the metrics of the window computed at once at the
    check, with the same elementwise operations (minima and any() in place of the running
    updates), so the same keys. The elements of one encounter and one start time later than
    the first step run as one (the first of them) until that time, then as copies of its state
    (the same numbers: the same command on the same state); the tracking command is computed
    only for the elements that have not started. A settled element's key is bounded
    (:func:`key_bounds`): dropped below the floor, and raising it.
    """
    from .reference import _FINISH_EVERY, _key   # noqa: PLC0415
    p, dt, limits, steps = spec.params, spec.dt, spec.limits, spec.steps
    n = spec.n
    keys = np.zeros(n)
    el = {k: np.array(np.broadcast_to(np.asarray(getattr(spec.robot_start, k), dtype=float),
                                      (n,))) for k in _POSE}
    el.update(v_prev=el['v'].copy(), rho_min=np.full(n, np.inf), margin_min=np.full(n, np.inf),
              collided=np.zeros(n, dtype=bool), entered=np.zeros(n, dtype=bool),
              probed=np.zeros(n, dtype=bool), upper=np.full(n, np.inf), enc=np.asarray(enc),
              id=np.arange(n))
    floor = np.array(floor, dtype=float)
    rep_of, hidden, shown = stand_ins(plan, el['enc'], dt)
    all_plan = plan
    el = {k: a[shown] for k, a in el.items()}
    plan = all_plan.take(shown)
    window = {k: np.empty((_FINISH_EVERY, shown.size)) for k in ('x', 'y', 'yaw', 'v')}
    first = 0   # step of the window's first row
    for i in range(steps):
        row = i - first
        for k, rows in window.items():
            rows[row] = el[k]
        t = t_of(i, dt)
        due = hidden[t >= all_plan.start[hidden]]
        check = i % _FINISH_EVERY == 0
        if check or i == steps - 1 or due.size:
            # batch._range_and_rate and batch._Metrics.update over the window's steps
            w = {k: a[:row + 1] for k, a in window.items()}
            span, cols = slice(first, i + 1), el['enc']
            rvx = np.multiply(w['v'], np.cos(w['yaw']))
            rvy = np.multiply(w['v'], np.sin(w['yaw']))
            dx, dy = track.x[span][:, cols] - w['x'], track.y[span][:, cols] - w['y']
            dvx, dvy = track.vx[span][:, cols] - rvx, track.vy[span][:, cols] - rvy
            rho_dot = accumulate_window(el, dx, dy, dvx, dvy, p)
            first = i + 1
            if i == steps - 1:
                break
            size = el['id'].size
            if check:
                # a stand-in whose copies start now is judged once they exist: its own heading
                # settling says nothing of theirs
                frozen = np.isin(el['id'], rep_of[due]) if due.size else None
                el, plan = _retire(el, plan, keys, floor, track, i, dt, p, rho_dot[-1],
                                   t >= tracking_until, _key, frozen)
            if due.size:
                el, plan = _expand(el, plan, all_plan, due, rep_of, keys, n)
                hidden = hidden[~(t >= all_plan.start[hidden])]
            if not el['id'].size:
                break
            if el['id'].size != size:
                window = {k: np.empty((_FINISH_EVERY, el['id'].size)) for k in window}
        robot = _robot(el)
        v, omega = el['v_prev'].copy(), el['v_prev'].copy()   # steering: overridden below
        if t < tracking_until:
            rows = np.flatnonzero(~(t >= plan.start))
            if rows.size:
                omega[rows], v[rows] = tracking_command(
                    spec.tracking, p, x=el['x'][rows], y=el['y'][rows],
                    heading=el['yaw'][rows], target=targets[i], v_prev=el['v_prev'][rows],
                    dt=dt)
        v, omega = plan.turn_and_run_command(t, robot, v, omega, limits, dt)
        el['v_prev'] = np.asarray(v, dtype=float)
        robot = step_robot(robot, el['v_prev'], np.asarray(omega, dtype=float), dt, limits)
        el.update(zip(_POSE, (robot.x, robot.y, robot.yaw, robot.v, robot.w)))
    if el['id'].size:
        keys[el['id']] = _key(el['collided'], el['entered'], el['rho_min'], el['margin_min'])
    keys[hidden] = keys[rep_of[hidden]]   # never started: their representative's run
    return keys


def _retire(el: dict[str, np.ndarray], plan: Any, keys: np.ndarray, floor: np.ndarray,
            track: Any, i: int, dt: float, p: Any, rho_dot: np.ndarray, steering: bool,
            key: Any, frozen: np.ndarray | None = None) -> tuple[dict[str, np.ndarray], Any]:
    """The check at step ``i``: drop, finish and bound elements (``reference._rank``'s rules).

    ``frozen`` elements (stand-ins whose copies start at this step) are left as they are.
    """
    from .reference import _RECEDING, _SETTLED   # noqa: PLC0415
    so_far = (el['collided'], el['entered'], el['rho_min'], el['margin_min'])
    key_now = key(*so_far)
    finished = np.zeros(key_now.size, dtype=bool)
    if steering:   # every element steers from its start time on
        error = np.abs(np.asarray(wrap_angle(plan.heading - el['yaw'])))
        settled = ((error <= _SETTLED) & (np.abs(el['w']) <= _SETTLED)
                   & (np.abs(el['v'] - plan.speed) <= _SETTLED))
        if frozen is not None:
            settled &= ~frozen
        finished = settled & (rho_dot > _RECEDING) & (i >= track.straight_from[el['enc']])
        _bound_settled(settled & ~el['probed'], track, el['enc'], _robot(el), plan, p, i, dt,
                       so_far, el['upper'], floor, key)
        el['probed'] |= settled
    bound = np.minimum(key_now, el['upper'])   # both bound the final key from above
    pruned = bound < floor[el['enc']]
    done = pruned | finished
    if frozen is not None:
        done &= ~frozen
    if not done.any():
        return el, plan
    keys[el['id'][done]] = np.where(pruned, bound, key_now)[done]
    final = done & ~pruned   # exact keys: the encounter's best is at least that
    np.maximum.at(floor, el['enc'][final], key_now[final])
    keep = np.flatnonzero(~done)
    return {k: a[keep] for k, a in el.items()}, plan.take(keep)


def _expand(el: dict[str, np.ndarray], plan: Any, all_plan: Any, due: np.ndarray,
            rep_of: np.ndarray, keys: np.ndarray, n: int) -> tuple[dict[str, np.ndarray], Any]:
    """Elements ``due`` start: copies of their representative's state (or its key if gone)."""
    pos = np.full(n, -1)
    pos[el['id']] = np.arange(el['id'].size)
    src = pos[rep_of[due]]
    gone = src < 0
    keys[due[gone]] = keys[rep_of[due[gone]]]   # dropped before it started: the same key
    add, src = due[~gone], src[~gone]
    el = {k: np.concatenate([a, a[src]]) for k, a in el.items()}
    el['id'][el['id'].size - add.size:] = add
    more = all_plan.take(add)
    return el, type(plan)(*(np.concatenate([getattr(plan, f), getattr(more, f)])
                            for f in plan.__dataclass_fields__))


def _bound_settled(new: np.ndarray, track: Any, enc: np.ndarray, robot: UnicycleState,
                   plan: Any, params: Any, i: int, dt: float, so_far: tuple[np.ndarray, ...],
                   upper: np.ndarray, floor: np.ndarray, key: Any) -> None:
    """Bound the final keys of the elements ``new`` that have just settled (in place).

    ``upper`` gets their upper bounds; ``floor`` rises to the lower bound of each encounter's
    most promising one (the largest upper bound): a key the encounter's best reaches at least.
    """
    idx = np.flatnonzero(new)
    if not idx.size:
        return

    def bound(sel: np.ndarray, lower: bool) -> np.ndarray:
        state = (robot.x[sel], robot.y[sel], robot.yaw[sel], plan.speed[sel])
        return key_bounds(track, enc[sel], state, params, i, dt,
                          tuple(a[sel] for a in so_far), lower=lower, key=key)
    upper[idx] = bound(idx, False)
    by_enc = idx[np.lexsort((-upper[idx], enc[idx]))]   # by encounter, best bound first
    lead = by_enc[np.r_[True, enc[by_enc][1:] != enc[by_enc][:-1]]]
    lead = lead[upper[lead] >= floor[enc[lead]]]   # else its lower bound cannot raise it
    if lead.size:
        np.maximum.at(floor, enc[lead], bound(lead, True))
