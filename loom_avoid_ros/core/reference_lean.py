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

from typing import Any

import numpy as np

from .batch import BatchSpec, BatchSummary, _Metrics
from .geometry import los_geometry
from .obstacles import ObstacleState
from .tracking import tracking_command
from .unicycle import robot_step

__all__ = ['fly', 'summarize_flight', 'run_lean']

_CHUNK = 1024
"""Encounters flown together (bounds the recorded (steps, n) arrays)."""


def fly(spec: BatchSpec, track: Any, plan: Any = None) -> dict[str, np.ndarray]:
    """The robot's states at every step (arrays (steps, n)) and the target's (steps, 2).

    Args:
        spec: The encounters (one non-reactive obstacle each).
        track: Their obstacle's states (``reference._Track``, columns in the order of ``spec``).
        plan: The override of every encounter (an ``EscapePlan``), or None (tracking only).
    """
    p, dt, limits, steps, n = spec.params, spec.dt, spec.limits, spec.steps, spec.n
    out = {k: np.empty((steps, n)) for k in ('x', 'y', 'yaw', 'v')}
    target_xy = np.empty((steps, 2))
    robot = spec.robot_start
    v_prev = np.asarray(robot.v, dtype=float).copy()
    for i in range(steps):
        t = i * dt
        out['x'][i], out['y'][i], out['yaw'][i], out['v'][i] = (robot.x, robot.y, robot.yaw,
                                                                 robot.v)
        target = spec.trajectory.position(t)
        target_xy[i] = target
        u_tr, v_tr = tracking_command(spec.tracking, p, x=robot.x, y=robot.y,
                                      heading=robot.yaw, target=target, v_prev=v_prev, dt=dt)
        v_cmd, w_cmd = v_tr, u_tr
        if plan is not None:
            obstacle = ObstacleState(track.x[i], track.y[i], track.heading[i], track.speed[i])
            v_cmd, w_cmd = plan.command(t, robot, obstacle, v_cmd, w_cmd, limits, p, dt)
        v_prev = np.asarray(v_cmd, dtype=float)
        robot = robot_step(robot, v_cmd, w_cmd, dt, limits)
    out['target_x'], out['target_y'] = target_xy[:, 0], target_xy[:, 1]
    return out


def _first(mask: np.ndarray) -> np.ndarray:
    """Index of the first True along axis 0 (0 where none)."""
    return np.argmax(mask, axis=0)


def summarize_flight(spec: BatchSpec, track: Any, flight: dict[str, np.ndarray],
                     rejoin_tolerance: float) -> BatchSummary:
    """``run_spec``'s metrics of a flight (tracking only: no u_ca, never engaged)."""
    p, dt, steps, n = spec.params, spec.dt, spec.steps, spec.n
    x, y, yaw, v = flight['x'], flight['y'], flight['yaw'], flight['v']
    # batch._range_and_rate (robot.velocity_xy, obstacle states as the loop sees them)
    rvx, rvy = np.multiply(v, np.cos(yaw)), np.multiply(v, np.sin(yaw))
    dx, dy = track.x - x, track.y - y
    dvx, dvy = track.vx - rvx, track.vy - rvy
    rho = np.hypot(dx, dy)
    with np.errstate(divide='ignore', invalid='ignore'):
        rho_dot = np.where(rho > 0.0, (dx * dvx + dy * dvy) / rho, np.nan)
    metrics = _Metrics(n, p, dt, steps, rejoin_tolerance)
    start = spec.robot_start
    metrics.start(rho[0], rho_dot[0], los_geometry(
        start.position_xy(), start.velocity_xy(), np.stack([track.x[0], track.y[0]], axis=-1),
        np.stack([track.vx[0], track.vy[0]], axis=-1)).los, start)
    # batch._Metrics.update, every step at once
    with np.errstate(divide='ignore', invalid='ignore'):
        ttc = np.where(rho_dot < 0.0, rho / -rho_dot, np.inf)
        loom = np.where(rho > 0.0, np.minimum(rho_dot / rho, 0.0), -np.inf)
        margin = np.where(np.isfinite(rho_dot),
                          rho - np.maximum(p.r, -p.tau_safe * rho_dot), -p.r)
    hit = rho <= p.r
    inside = hit | (loom <= -1.0 / p.tau_safe)
    closest = np.argmin(rho, axis=0)   # the first minimum: the loop keeps strict decreases
    metrics.rho_min = np.minimum(metrics.rho_min, rho.min(axis=0))
    metrics.t_closest = np.where(np.isfinite(metrics.rho_min), closest * dt, 0.0)
    np.minimum(metrics.tau_min, ttc.min(axis=0), out=metrics.tau_min)
    np.minimum(metrics.margin, margin.min(axis=0), out=metrics.margin)
    metrics.collided = hit.any(axis=0)
    metrics.entered = inside.any(axis=0)
    metrics.t_enter = np.where(metrics.entered, _first(inside) * dt, np.nan)
    err = np.hypot(flight['target_x'][:, None] - x, flight['target_y'][:, None] - y)
    np.maximum(metrics.err_max, err.max(axis=0), out=metrics.err_max)
    bad = err > metrics.tol
    last = steps - 1 - _first(bad[::-1])
    metrics.last_bad = np.where(bad.any(axis=0), last * dt, -np.inf)
    metrics.err_last = err[-1]
    for name, field in (('o_speed', 'speed'), ('o_turn', 'turn_rate'), ('o_accel', 'accel')):
        np.maximum(getattr(metrics, name), np.abs(getattr(track, field)).max(axis=0),
                   out=getattr(metrics, name))
    np.minimum(metrics.r_vmin, v.min(axis=0), out=metrics.r_vmin)
    np.maximum(metrics.r_vmax, v.max(axis=0), out=metrics.r_vmax)
    return metrics.result()


def run_lean(spec: BatchSpec, track: Any, plan: Any = None, *,
             rejoin_tolerance: float = 0.5) -> BatchSummary:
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
        parts.append(summarize_flight(part, part_track, fly(part, part_track, part_plan),
                                      rejoin_tolerance))
    return parts[0] if len(parts) == 1 else BatchSummary.concatenate(parts)
