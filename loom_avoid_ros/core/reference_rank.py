"""The search's stepped ranking (``reference._rank``): every candidate kind, any obstacle.

The dodge block runs here (and every block of an obstacle that reacts to the robot). With a
non-reactive obstacle, the dodges of one encounter that flee (or do not) start as one run,
stood for by the first of them: each follows the same command on the same state. A dodge
leaves its stand-in at the first step where its command would differ (``EscapePlan.steer`` on
the stand-in's geometry: it dodges and the stand-in does not, or the other way round, or to the
other side); those that leave together with the same command become one run again, the first
of them standing for the rest. So each distinct robot state is stepped once.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

from .batch import BatchSpec
from .obstacles import take_model, take_state
from .reference_lean import (StepRecorder, keep_rows, range_rate_loom_margin, retire,
                             settled_runs, step_robot)
from .tracking import tracking_command
from .unicycle import UnicycleState

__all__ = ['_rank']


def _rank(spec: BatchSpec, plan: Any, track: Any, enc: np.ndarray,
          floor: np.ndarray, *, tracking_until: float, turn_and_run: bool,
          targets: np.ndarray | None = None,
          record: StepRecorder | None = None) -> np.ndarray:
    """:func:`reference_key` of every element's outcome, ranking metrics only.

    ``floor[e]`` is a key some earlier candidate of encounter ``e`` reaches (tracking only's,
    or the best found so far; earlier candidates win ties); it rises as candidates of this
    batch finish. A key is exact unless it fell below its encounter's floor, where it is an
    upper bound (keys only fall as the run goes on) -- such a candidate cannot be chosen.

    Runs what ``run_spec(spec, tracking_only=True, override=plan)`` runs, with the same
    operations on the same numbers (so the same keys), but skips what the ranking does not
    read: the tracking command once every element steers for good (``tracking_until`` [s]:
    fleeing dodges from the start, turn-and-run from its start time), the obstacle's own steps
    when ``track`` holds them (``enc``: each element's column), the other metrics; and it
    retires a turn-and-run element once nothing can change its key: the robot holds its
    heading and speed, the obstacle moves straight, and the range grows. ``targets``: the
    virtual target at every step (``reference_lean.targets_of``), if known; ``record``: gets the
    robot's x, y, yaw and v of every element still running, step by step.
    """
    from .reference import (DODGE, TRACK, TURN_AND_RUN, _FINISH_EVERY,   # noqa: PLC0415
                            _RECEDING, _SETTLED, _key)
    p, dt, limits = spec.params, spec.dt, spec.limits
    n = spec.n
    keys = np.zeros(n)
    alive = np.arange(n)
    robot, obstacle, model = spec.robot_start, spec.obstacle_start, spec.obstacle
    v_prev = np.asarray(robot.v, dtype=float).copy()
    floor = np.array(floor, dtype=float)   # own copy: it rises
    rho_min, margin_min = np.full(n, np.inf), np.full(n, np.inf)
    collided, entered = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    hidden = np.zeros(0, dtype=np.intp)   # dodges another one stands for (module docstring)
    rep_of = np.arange(n)   # who runs for each element (itself, or the group's stand-in)
    if track is not None and not turn_and_run:
        robot = UnicycleState(*(np.array(np.broadcast_to(np.asarray(
            getattr(robot, f.name), dtype=float), (n,))) for f in fields(UnicycleState)))
        v_prev = robot.v.copy()
        rep_of = _stand_ins(plan, enc, DODGE)
        hidden = np.flatnonzero(rep_of != np.arange(n))
        if hidden.size:
            alive = np.flatnonzero(rep_of == np.arange(n))
            all_plan, plan, enc = plan, plan.take(alive), enc[alive]
            reach = _reach(all_plan, rep_of, hidden, alive, n)
            robot = UnicycleState(*(getattr(robot, f.name)[alive]
                                    for f in fields(UnicycleState)))
            v_prev, rho_min, margin_min = v_prev[alive], rho_min[alive], margin_min[alive]
            collided, entered = collided[alive], entered[alive]
            if record is not None:
                record.moved(0, hidden, rep_of[hidden])
    for i in range(spec.steps):
        t = i * dt
        rx, ry = np.asarray(robot.x, dtype=float), np.asarray(robot.y, dtype=float)
        rvx = np.multiply(robot.v, np.cos(robot.yaw))
        rvy = np.multiply(robot.v, np.sin(robot.yaw))
        if track is not None:
            ox, oy, o_heading = track.x[i][enc], track.y[i][enc], track.heading[i][enc]
            ovx, ovy = track.vx[i][enc], track.vy[i][enc]
        else:   # ObstacleState.velocity_xy, keeping the cosine and sine for the command
            ox, oy = np.asarray(obstacle.x, dtype=float), np.asarray(obstacle.y, dtype=float)
            o_heading = np.asarray(obstacle.heading, dtype=float)
            cos_h, sin_h = np.cos(obstacle.heading), np.sin(obstacle.heading)
            ovx, ovy = np.multiply(obstacle.speed, cos_h), np.multiply(obstacle.speed, sin_h)
        # batch._range_and_rate and batch._Metrics.update, operation for operation
        dx, dy = ox - rx, oy - ry
        dvx, dvy = ovx - rvx, ovy - rvy
        rho, rho_dot, loom, margin = range_rate_loom_margin(dx, dy, dvx, dvy, p.r,
                                                              p.tau_safe)
        rho_min = np.where(rho < rho_min, rho, rho_min)
        np.minimum(margin_min, margin, out=margin_min)
        hit = rho <= p.r
        collided |= hit
        entered |= hit | (loom <= -1.0 / p.tau_safe)
        if i % _FINISH_EVERY == 0:
            # The key only falls as the run goes on (rho_min and the margin fall, collided and
            # entered turn on), so one already below the floor (tracking only's key) never
            # wins: drop it. The state at t is in the metrics. A turn-and-run robot that
            # holds its heading and speed keeps them; with the obstacle on a straight course
            # the range (convex along a straight relative path) only grows: its key is final.
            key_now = _key(collided, entered, rho_min, margin_min)
            pruned = key_now < floor[enc]
            done = pruned
            if track is not None and turn_and_run and t >= tracking_until:
                done = pruned | settled_runs(plan, robot, _SETTLED, rho_dot > _RECEDING,
                                             i >= track.straight_from[enc])
            if done.any():
                keep = retire(done, pruned, key_now, keys, floor, alive, enc)
                (plan, robot, alive, enc, v_prev, rho_min, margin_min, collided,
                 entered) = keep_rows(keep, plan, robot, alive, enc, v_prev, rho_min,
                                      margin_min, collided, entered)
                if hidden.size:
                    reach = reach[keep]
                    # the copies of a dropped stand-in are dropped with it (its key is theirs)
                    hidden = hidden[np.isin(rep_of[hidden], alive)]
                if not alive.size:
                    stood = np.flatnonzero(rep_of != np.arange(n))
                    keys[stood] = keys[rep_of[stood]]   # stood for to the end: its key
                    return keys
                kept = np.flatnonzero(keep)   # this step's geometry, for the command
                dx, dy, rho, rho_dot, o_heading, rx, ry = (
                    a[kept] for a in (dx, dy, rho, rho_dot, o_heading, rx, ry))
                if track is None:
                    cos_h, sin_h = cos_h[kept], sin_h[kept]
                    obstacle = take_state(obstacle, kept)
                    model = take_model(spec.obstacle, alive, spec.n)
        if hidden.size:
            with np.errstate(invalid='ignore'):
                near = (rho <= reach) & (rho_dot < 0.0)   # some element of the group dodges
            woken = np.zeros(0, dtype=np.intp)
            if near.any():
                woken, stand = _split(all_plan, plan, rep_of, hidden, alive, near, rho, rho_dot,
                                      np.sign(track.cos_h[i][enc] * -dy
                                              - track.sin_h[i][enc] * -dx), n)
            if woken.size:   # they start as copies (this step's geometry included)
                pos = np.full(n, -1)
                pos[alive] = np.arange(alive.size)
                starts = woken[stand == woken]   # the first of each new group runs for it
                src = np.concatenate([np.arange(alive.size), pos[rep_of[starts]]])
                rep_of[woken] = stand
                hidden = hidden[~np.isin(hidden, starts)]
                if record is not None:
                    record.moved(i, woken, stand)
                order = np.argsort(np.concatenate([alive, starts]))   # ascending ids
                src = src[order]
                alive = np.concatenate([alive, starts])[order]
                more = all_plan.take(starts)
                plan = type(plan)(*(np.concatenate([getattr(plan, f.name),
                                                    getattr(more, f.name)])[order]
                                    for f in fields(plan)))
                robot = UnicycleState(*(getattr(robot, f.name)[src]
                                        for f in fields(UnicycleState)))
                enc, v_prev, rho_min, margin_min, collided, entered = (
                    a[src] for a in (enc, v_prev, rho_min, margin_min, collided, entered))
                dx, dy, rho, rho_dot, o_heading, rx, ry = (
                    a[src] for a in (dx, dy, rho, rho_dot, o_heading, rx, ry))
                reach = _reach(all_plan, rep_of, hidden, alive, n)
        if record is not None:
            record.add(alive, robot)
        if t < tracking_until:
            target = spec.trajectory.position(t) if targets is None else targets[i]
            # only where the command may be the tracking one (elementwise: the same numbers)
            rows = np.flatnonzero((plan.kind == TRACK) | ((plan.kind == DODGE) & ~plan.flee)
                                  | ((plan.kind == TURN_AND_RUN) & (t < plan.start)))
            if rows.size == alive.size or np.ndim(robot.x) != 1 or v_prev.ndim != 1:
                omega, v = tracking_command(spec.tracking, p, x=robot.x, y=robot.y,
                                            heading=robot.yaw, target=target, v_prev=v_prev,
                                            dt=dt)
            else:   # the others steer: overridden below
                v, omega = v_prev.copy(), v_prev.copy()
                omega[rows], v[rows] = tracking_command(
                    spec.tracking, p, x=robot.x[rows], y=robot.y[rows],
                    heading=robot.yaw[rows], target=target, v_prev=v_prev[rows], dt=dt)
        else:
            v, omega = v_prev, v_prev   # every element steers: overridden below
        if turn_and_run:
            v, omega = plan.turn_and_run_command(t, robot, v, omega, limits, dt)
        else:   # the geometry computed above is the command's (same bits)
            if track is not None:
                cos_h, sin_h = track.cos_h[i][enc], track.sin_h[i][enc]
            v, omega = plan.steer(t, np.asarray(robot.yaw, dtype=float), dx, dy, rho, rho_dot,
                                  o_heading, cos_h, sin_h, v, omega, limits, dt)
        v_prev = np.asarray(v, dtype=float)
        if track is None:
            next_obstacle = model.step(obstacle, t, dt, np.stack([rx, ry], axis=-1))
        robot = step_robot(robot, v_prev, np.asarray(omega, dtype=float), dt, limits)
        if track is None:
            obstacle = next_obstacle
    keys[alive] = _key(collided, entered, rho_min, margin_min)
    stood = np.flatnonzero(rep_of != np.arange(n))   # to the end, or dropped with it
    keys[stood] = keys[rep_of[stood]]   # the stand-in's run is theirs
    return keys


def _stand_ins(plan: Any, enc: np.ndarray, dodge: int) -> np.ndarray:
    """Per element, the element whose run stands for it at the start.

    Dodges of one encounter that flee (or do not), at one speed, are one group stood for by
    its first element; other elements stand for themselves.
    """
    n = enc.size
    rep_of = np.arange(n)
    dodges = np.flatnonzero(plan.kind == dodge)
    if dodges.size:
        _, first_of, inverse = np.unique(
            np.stack([plan.flee[dodges].astype(float), plan.speed[dodges], enc[dodges]],
                     axis=1), axis=0, return_index=True, return_inverse=True)
        rep_of[dodges] = dodges[first_of][np.ravel(inverse)]
    return rep_of


def _reach(plan: Any, rep_of: np.ndarray, hidden: np.ndarray, alive: np.ndarray,
           n: int) -> np.ndarray:
    """Per running element, the largest trigger of its group (-inf: it stands for none).

    While the obstacle is beyond it or not approaching, no element of the group dodges: all
    follow the same command.
    """
    top = np.full(n, -np.inf)
    np.maximum.at(top, rep_of[hidden], plan.trigger[hidden])
    return np.where(top[alive] > -np.inf, np.maximum(top[alive], plan.trigger[alive]), -np.inf)


def _split(all_plan: Any, plan: Any, rep_of: np.ndarray, hidden: np.ndarray,
           alive: np.ndarray, near: np.ndarray, rho: np.ndarray, rho_dot: np.ndarray,
           lateral: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The stood-for dodges whose command now differs from their stand-in's.

    ``EscapePlan.steer``'s choice on the stand-in's geometry (``rho``, ``rho_dot``, the
    ``lateral`` side, per running element; ``near``: the groups where some element dodges): a
    dodge of the group (same flee, same speed) follows the stand-in's command while it dodges
    when the stand-in does, to the same side. The others start now, grouped by their command:
    the first of each group runs for the rest.

    Returns:
        (woken, stand): the dodges that leave their stand-in, and who runs for each from now.
    """
    pos = np.full(n, -1)
    pos[alive] = np.arange(alive.size)
    r = pos[rep_of[hidden]]
    members, r = hidden[near[r]], r[near[r]]
    with np.errstate(invalid='ignore'):
        theirs_dodging = (rho[r] <= plan.trigger[r]) & (rho_dot[r] < 0.0)
        dodging = (rho[r] <= all_plan.trigger[members]) & (rho_dot[r] < 0.0)
    lat = np.where(lateral[r] == 0.0, 1.0, lateral[r])   # steer's side for side 0
    own = np.where(all_plan.side[members] == 0.0, lat, all_plan.side[members])
    theirs = np.where(plan.side[r] == 0.0, lat, plan.side[r])
    differ = (dodging != theirs_dodging) | (dodging & (own != theirs))
    woken, r, dodging, own = members[differ], r[differ], dodging[differ], own[differ]
    if not woken.size:
        return woken, woken
    # group by (stand-in, dodging, side); lexsort is stable: the first of a group is its lowest
    order = np.lexsort((np.where(dodging, own, 0.0), dodging, alive[r]))
    columns = (np.where(dodging, own, 0.0)[order], dodging[order], alive[r][order])
    new = np.r_[True, np.any([c[1:] != c[:-1] for c in columns], axis=0)]
    stand = np.empty_like(woken)
    stand[order] = woken[order[new]][np.cumsum(new) - 1]
    return woken, stand
