"""Safety and mission metrics of a closed-loop run (the demo's ``summary.json``)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .angles import wrap_angle
from .params import AvoidanceParams

__all__ = ['SUMMARY_KEYS', 'summarize', 'saturated_commands', 'theorem_assumptions',
           'format_summary', 'format_table', 'json_safe', 'obstacle_summaries',
           'multi_obstacle_assumptions', 'OBSTACLE_KEYS']

SUMMARY_KEYS = ('rho_min', 'tau_min', 'entered_anti_target', 'collided', 'max_abs_u_ca',
                'engaged_time', 'engagements', 'saturated_fraction', 'max_tracking_error',
                'sim_duration')
"""Keys of :func:`summarize` in order (``wall_time`` is added by whoever measured it)."""

OBSTACLE_KEYS = ('name', 'rho_min', 'tau_min', 'entered_anti_target')
"""Keys of each ``per_obstacle`` entry of a multi-obstacle summary (:func:`obstacle_summaries`).

A single-obstacle summary has no ``per_obstacle`` (its keys stay :data:`SUMMARY_KEYS`, so bags
and summaries of one obstacle compare as before); with several obstacles ``rho_min``,
``tau_min``, ``entered_anti_target`` and ``collided`` are over all of them."""

_UNITS = {'rho_min': 'm', 'tau_min': 's', 'max_abs_u_ca': 'rad/s', 'engaged_time': 's',
          'max_tracking_error': 'm', 'sim_duration': 's', 'wall_time': 's'}


def summarize(params: AvoidanceParams, *, t: ArrayLike, rho: ArrayLike, rho_dot: ArrayLike,
              u_ca: ArrayLike, engaged: ArrayLike, saturated: ArrayLike,
              tracking_error: ArrayLike, dt: float) -> dict[str, Any]:
    """Metrics of one run from its per-step ground truth and controller outputs.

    Args:
        params: Supplies r and tau_safe of the anti-target set.
        t: Step times [s].
        rho: True range per step [m]; shape (steps, N) for N obstacles (the safety metrics are
            then over all of them).
        rho_dot: True range rate per step [m/s], the shape of ``rho``.
        u_ca: Applied avoidance turn rate per step [rad/s].
        engaged: Avoidance engaged per step.
        saturated: Turn rate saturated per step.
        tracking_error: Distance robot to virtual target per step [m].
        dt: Step [s].

    Returns:
        rho_min [m]; tau_min [s] (smallest time-to-collision while approaching, inf if never);
        entered_anti_target (rho <= r or loom <= -1/tau_safe at some step); collided
        (rho <= r); max_abs_u_ca [rad/s]; engaged_time [s]; engagements (count);
        saturated_fraction (of engaged steps); max_tracking_error [m]; sim_duration [s].
    """
    rho = np.asarray(rho, dtype=float)
    rho_dot = np.asarray(rho_dot, dtype=float)
    engaged = np.asarray(engaged, dtype=bool)
    saturated = np.asarray(saturated, dtype=bool)
    approaching = rho_dot < 0.0
    with np.errstate(divide='ignore', invalid='ignore'):
        ttc = np.where(approaching, rho / -rho_dot, np.inf)
        loom = np.where(rho > 0.0, np.minimum(rho_dot / rho, 0.0), -np.inf)
    collided = bool(np.any(rho <= params.r))
    entered = collided or bool(np.any(loom <= -1.0 / params.tau_safe))
    starts = int(np.count_nonzero(engaged[1:] & ~engaged[:-1]) + (1 if engaged[:1].any() else 0))
    n_engaged = int(np.count_nonzero(engaged))
    t = np.asarray(t, dtype=float)
    return {
        'rho_min': float(np.min(rho)) if rho.size else math.inf,
        'tau_min': float(np.min(ttc)) if ttc.size else math.inf,
        'entered_anti_target': entered,
        'collided': collided,
        'max_abs_u_ca': float(np.max(np.abs(u_ca))) if np.size(u_ca) else 0.0,
        'engaged_time': n_engaged * dt,
        'engagements': starts,
        'saturated_fraction': (float(np.count_nonzero(saturated & engaged)) / n_engaged
                               if n_engaged else 0.0),
        'max_tracking_error': float(np.max(tracking_error)) if np.size(tracking_error) else 0.0,
        'sim_duration': float(t[-1] - t[0] + dt) if t.size else 0.0,
    }


def obstacle_summaries(params: AvoidanceParams, names: tuple[str, ...] | list[str],
                       rho: ArrayLike, rho_dot: ArrayLike) -> list[dict[str, Any]]:
    """``per_obstacle`` of a summary: name, rho_min [m], tau_min [s], entered_anti_target.

    Args:
        params: Supplies r and tau_safe.
        names: Obstacle names, in column order.
        rho: True range [m], shape (steps, N).
        rho_dot: True range rate [m/s], shape (steps, N).
    """
    rho = np.asarray(rho, dtype=float)
    rho_dot = np.asarray(rho_dot, dtype=float)
    out = []
    for j, name in enumerate(names):
        one = summarize(params, t=np.zeros(0), rho=rho[:, j], rho_dot=rho_dot[:, j],
                        u_ca=np.zeros(0), engaged=np.zeros(0, dtype=bool),
                        saturated=np.zeros(0, dtype=bool), tracking_error=np.zeros(0), dt=0.0)
        out.append({'name': name, 'rho_min': one['rho_min'], 'tau_min': one['tau_min'],
                    'entered_anti_target': one['entered_anti_target']})
    return out


def saturated_commands(omega: ArrayLike, engaged: ArrayLike,
                       turn_rate_limit: float) -> np.ndarray:
    """Steps whose turn-rate command sits on the limit while engaged.

    For records that hold the commands but not the controller's own flag (the sim's trace, a
    bag): the controller clips |u_tr + u_ca| to the limit exactly, so |omega| reaches it only
    when saturated (the 1e-12 absorbs a round trip through a message).
    """
    return np.asarray(engaged, dtype=bool) & (np.abs(np.asarray(omega, dtype=float))
                                              >= turn_rate_limit - 1e-12)


ASSUMPTION_TOLERANCE = 1e-6
"""Slack on the assumption bounds [SI], for finite differences of sampled states."""


def theorem_assumptions(params: AvoidanceParams, columns: Mapping[str, ArrayLike],
                        dt: float) -> dict[str, Any]:
    """Whether the theorem's assumptions hold over a run, and which fail (for ``summary.json``).

    Checked on the true states, every step: Assumption 1 (V_r in [V_r,min, V_r,max],
    V_o <= V_o,max, |psi_dot_o| <= psi_dot_o,max), Assumption 4 (|a_r| <= a_r,max,
    |a_o| <= a_o,max) and the theorem's start outside A (at step 0). The gains' own sufficient
    conditions are :meth:`AvoidanceParams.violations`; they are listed here too.

    Args:
        params: The law's bounds.
        columns: Per-step true states ``robot_x``, ``robot_y``, ``robot_yaw``, ``robot_v``,
            ``obstacle_x``, ``obstacle_y``, ``obstacle_heading``, ``obstacle_speed``, ``rho``
            and ``rho_dot`` (the obstacle's own speed and heading: finite differences of its
            positions would report chord speeds that vary while it turns).
        dt: Step [s].

    Returns:
        ``theorem_applies`` (bool) and ``theorem_violations`` (one string per failed
        assumption, with the measured extreme).
    """
    from .regions import in_avoidance_set  # regions imports nothing from here: no cycle

    c = {k: np.asarray(v, dtype=float) for k, v in columns.items()}
    tol = ASSUMPTION_TOLERANCE
    o_speed, o_heading = c['obstacle_speed'], c['obstacle_heading']
    o_accel = np.abs(np.diff(o_speed)) / dt
    o_turn = np.abs(np.asarray(wrap_angle(np.diff(o_heading)))) / dt
    moving = (o_speed[1:] > 0.0) & (o_speed[:-1] > 0.0)  # a parked obstacle's heading may jump
    o_turn = np.where(moving & np.isfinite(o_turn), o_turn, 0.0)
    v = c['robot_v']
    r_accel = np.abs(np.diff(v)) / dt
    p = params
    out: list[str] = []

    def bound(name: str, values: np.ndarray, limit: float, unit: str, what: str) -> None:
        peak = float(np.max(values)) if values.size else 0.0
        if peak > limit + tol:
            out.append(f'{what}: {name} reaches {peak:.4g} {unit} > {limit:g} {unit}')

    if v.size and (v.min() < p.v_r_min - tol or v.max() > p.v_r_max + tol):
        out.append(f'Assumption 1: robot speed spans [{v.min():.4g}, {v.max():.4g}] m/s, '
                   f'outside [V_r,min, V_r,max] = [{p.v_r_min:g}, {p.v_r_max:g}] m/s')
    bound('obstacle speed', o_speed, p.v_o_max, 'm/s', 'Assumption 1 (V_o,max)')
    bound('obstacle turn rate', o_turn, p.psi_dot_o_max, 'rad/s', 'Assumption 1 (psi_dot_o,max)')
    bound('robot acceleration', r_accel, p.a_r_max, 'm/s^2', 'Assumption 4 (a_r,max)')
    bound('obstacle acceleration', o_accel, p.a_o_max, 'm/s^2', 'Assumption 4 (a_o,max)')
    if c['rho'].size:
        rho0, rho_dot0 = float(c['rho'][0]), float(c['rho_dot'][0])
        los0 = math.atan2(c['obstacle_y'][0] - c['robot_y'][0],
                          c['obstacle_x'][0] - c['robot_x'][0])
        loom0 = min(rho_dot0 / rho0, 0.0) if rho0 > 0.0 else -math.inf
        if bool(in_avoidance_set(p, rho=rho0, loom=loom0, heading=c['robot_yaw'][0],
                                 los=los0, speed=v[0])):
            out.append(f'Theorem: the run starts inside A (rho {rho0:.3g} m, loom '
                       f'{loom0:.3g} 1/s)')
    out += [f'Sufficient condition {text}' for text in p.violations()]
    return {'theorem_applies': not out, 'theorem_violations': out}


def multi_obstacle_assumptions(params: AvoidanceParams, columns: Mapping[str, ArrayLike],
                               dt: float, names: tuple[str, ...] | list[str]
                               ) -> dict[str, Any]:
    """:func:`theorem_assumptions` of every obstacle (``obstacles_*`` columns), merged.

    The theorem is about one obstacle, so with several it never applies; each obstacle's own
    failed assumptions are listed with its name.
    """
    out = [f'Theorem: {len(names)} obstacles (the theorem covers one)']
    for j, name in enumerate(names):
        one = dict(columns)
        for key in ('x', 'y', 'heading', 'speed', 'rho', 'rho_dot'):
            target = f'obstacle_{key}' if key in ('x', 'y', 'heading', 'speed') else key
            one[target] = np.asarray(columns[f'obstacles_{key}'])[:, j]
        for text in theorem_assumptions(params, one, dt)['theorem_violations']:
            if not text.startswith('Sufficient condition') or j == 0:
                out.append(text if text.startswith('Sufficient') else f'{name}: {text}')
    return {'theorem_applies': False, 'theorem_violations': out}


def _safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {k: _safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_safe(v) for v in value]
    return value


def json_safe(summary: Mapping[str, Any]) -> dict[str, Any]:
    """Copy with non-finite floats replaced by None (JSON has no inf), also in nested lists."""
    return {k: _safe(v) for k, v in summary.items()}


def format_summary(summary: Mapping[str, Any], title: str = '') -> str:
    """A short human-readable table of a summary."""
    lines = [title] if title else []
    width = max(len(k) for k in summary)
    for key, value in summary.items():
        unit = _UNITS.get(key, '')
        if isinstance(value, bool) or value is None:
            text = str(value).lower() if value is not None else 'n/a'
        elif isinstance(value, float):
            text = 'inf' if math.isinf(value) else f'{value:.4g}'
        elif isinstance(value, (list, tuple)) and value and all(
                isinstance(v, Mapping) for v in value):
            lines.append(f'  {key}')
            for entry in value:
                cells = [str(entry.get('name', ''))] + [
                    f'{k} {_text(v)} {_UNITS.get(k, "")}'.rstrip()
                    for k, v in entry.items() if k != 'name']
                lines.append('    ' + '  '.join(cells))
            continue
        elif isinstance(value, (list, tuple)):
            text = '; '.join(str(v) for v in value) or 'none'
        else:
            text = str(value)
        lines.append(f'  {key:<{width}}  {text} {unit}'.rstrip())
    return '\n'.join(lines)


def _text(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return str(value).lower() if value is not None else 'n/a'
    if isinstance(value, float):
        return 'inf' if math.isinf(value) else f'{value:.4g}'
    return str(value)


def format_table(columns: Mapping[str, Mapping[str, Any]], title: str = '') -> str:
    """Several summaries side by side, one column each (keys in first-seen order, units last).

    A key missing from a summary shows as ``-``.
    """
    names = list(columns)
    keys: list[str] = []
    for summary in columns.values():
        keys += [k for k in summary if k not in keys]
    cells = [[_text(columns[n][k]) if k in columns[n] else '-' for n in names] for k in keys]
    width = max((len(k) for k in keys), default=0)
    widths = [max([len(n)] + [len(row[i]) for row in cells]) for i, n in enumerate(names)]
    lines = [title] if title else []
    lines.append('  ' + ' ' * width + ''.join(f'  {n:>{w}}' for n, w in zip(names, widths)))
    for key, row in zip(keys, cells):
        lines.append((f'  {key:<{width}}' + ''.join(f'  {c:>{w}}' for c, w in zip(row, widths))
                      + f' {_UNITS.get(key, "")}').rstrip())
    return '\n'.join(lines)
