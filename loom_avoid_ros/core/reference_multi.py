"""The reference's fast escape ranking with several (non-reactive) obstacles per encounter.

:func:`rank_multi` is :func:`~.reference._rank` for N obstacles: per obstacle the range, rate,
loom and anti-target margin of ``batch._Metrics.update``, then the minimum (any) over the
obstacles the encounter has; a dodge steers from the nearest obstacle, as the batch loop hands
an override the nearest obstacle's state. Same operations on the same numbers as
``run_spec(spec, tracking_only=True, override=plan)``, so the same keys (a test compares the
choices with the exhaustive search).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .batch import BatchSpec
from .reference_lean import keep_rows, range_rate_loom_margin, retire, settled_runs
from .tracking import tracking_command
from .unicycle import robot_step

__all__ = ['rank_multi']


def rank_multi(spec: BatchSpec, plan: Any, tracks: Sequence[Any], present: np.ndarray,
               enc: np.ndarray, floor: np.ndarray, *, tracking_until: float,
               turn_and_run: bool) -> np.ndarray:
    """Keys of every element's outcome (see :func:`~.reference._rank`).

    Args:
        spec: The elements (encounters repeated, one per candidate).
        plan: Each element's :class:`~.reference.EscapePlan`.
        tracks: Each obstacle's precomputed states (``reference._Track``), columns per
            encounter of the group.
        present: (group, N) whether the encounter has the obstacle.
        enc: Each element's encounter (column of ``tracks``, row of ``present``).
        floor: Per encounter, a key an earlier candidate reaches (candidates below it retire).
        tracking_until: Time from which every element steers [s].
        turn_and_run: The plan holds turn-and-run candidates only.
    """
    from .reference import _FINISH_EVERY, _RECEDING, _SETTLED, _key   # noqa: PLC0415
    p, dt, limits = spec.params, spec.dt, spec.limits
    n = spec.n
    keys = np.zeros(n)
    alive = np.arange(n)
    robot = spec.robot_start
    v_prev = np.asarray(robot.v, dtype=float).copy()
    floor = np.array(floor, dtype=float)
    rho_min, margin_min = np.full(n, np.inf), np.full(n, np.inf)
    collided, entered = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    straight_from = np.max(np.stack([tr.straight_from for tr in tracks], axis=1), axis=1)
    for i in range(spec.steps):
        t = i * dt
        absent = ~present[enc]
        rx, ry = np.asarray(robot.x, dtype=float), np.asarray(robot.y, dtype=float)
        rvx = np.multiply(robot.v, np.cos(robot.yaw))
        rvy = np.multiply(robot.v, np.sin(robot.yaw))
        ox, oy, ovx, ovy = (_column(tracks, k, i, enc) for k in ('x', 'y', 'vx', 'vy'))
        # batch._range_and_rate and batch._Metrics.update, operation for operation
        dx, dy = ox - rx[:, None], oy - ry[:, None]
        dvx, dvy = ovx - rvx[:, None], ovy - rvy[:, None]
        rho, rho_dot, loom, margin = range_rate_loom_margin(dx, dy, dvx, dvy, p.r,
                                                              p.tau_safe)
        hit = rho <= p.r
        inside = hit | (loom <= -1.0 / p.tau_safe)
        rho_m, margin_m = np.where(absent, np.inf, rho), np.where(absent, np.inf, margin)
        hit, inside = hit & ~absent, inside & ~absent
        rho_all = rho_m.min(axis=1)
        rho_min = np.where(rho_all < rho_min, rho_all, rho_min)
        np.minimum(margin_min, margin_m.min(axis=1), out=margin_min)
        collided |= hit.any(axis=1)
        entered |= hit.any(axis=1) | inside.any(axis=1)
        if i % _FINISH_EVERY == 0:
            key_now = _key(collided, entered, rho_min, margin_min)
            pruned = key_now < floor[enc]
            done = pruned
            if turn_and_run and t >= tracking_until:
                receding = np.all((rho_dot > _RECEDING) | absent, axis=1)
                done = pruned | settled_runs(plan, robot, _SETTLED, receding,
                                             i >= straight_from[enc])
            if done.any():
                keep = retire(done, pruned, key_now, keys, floor, alive, enc)
                (plan, robot, alive, enc, v_prev, rho_min, margin_min, collided,
                 entered) = keep_rows(keep, plan, robot, alive, enc, v_prev, rho_min,
                                      margin_min, collided, entered)
                if not alive.size:
                    return keys
                dx, dy, rho_m, rho_dot = dx[keep], dy[keep], rho_m[keep], rho_dot[keep]
                rho = rho[keep]
        if t < tracking_until:
            target = spec.trajectory.position(t)
            omega, v = tracking_command(spec.tracking, p, x=robot.x, y=robot.y,
                                        heading=robot.yaw, target=target, v_prev=v_prev,
                                        dt=dt)
        else:
            v, omega = v_prev, v_prev   # every element steers: overridden below
        if turn_and_run:
            v, omega = plan.turn_and_run_command(t, robot, v, omega, limits, dt)
        else:   # the nearest obstacle's geometry (batch._nearest)
            near = np.argmin(np.where(np.isnan(rho_m), np.inf, rho_m), axis=1)[:, None]
            o_heading, cos_h, sin_h = (_pick(_column(tracks, k, i, enc), near)
                                       for k in ('heading', 'cos_h', 'sin_h'))
            v, omega = plan.steer(t, np.asarray(robot.yaw, dtype=float), _pick(dx, near),
                                  _pick(dy, near), _pick(rho, near), _pick(rho_dot, near),
                                  o_heading, cos_h, sin_h, v, omega, limits, dt)
        v_prev = np.asarray(v, dtype=float)
        robot = robot_step(robot, v, omega, dt, limits)
    keys[alive] = _key(collided, entered, rho_min, margin_min)
    return keys


def _column(tracks: Sequence[Any], name: str, i: int, enc: np.ndarray) -> np.ndarray:
    """(elements, N) field ``name`` of every obstacle at step ``i``."""
    return np.stack([getattr(tr, name)[i][enc] for tr in tracks], axis=1)


def _pick(a: np.ndarray, near: np.ndarray) -> np.ndarray:
    """Per row, the column ``near`` (elements, 1) of ``a`` (elements, N)."""
    return np.take_along_axis(a, near, axis=1)[:, 0]
