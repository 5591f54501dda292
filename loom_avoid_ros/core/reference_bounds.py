"""Bounds on a settled turn-and-run candidate's final ranking key, from its straight future.

A turn-and-run robot that has reached its heading and speed (``reference._SETTLED``) runs in a
straight line at that speed to the end of the run, and a non-reactive obstacle's states at every
step are known (``reference._Track``). So the candidate's future range and range rate can be
predicted without stepping the robot: the prediction differs from the stepped run only by the
settling tolerance and rounding (far below :data:`EPS_POS` / :data:`EPS_VEL`). Widened by those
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

__all__ = ['EPS_POS', 'EPS_VEL', 'STRIDE', 'key_bounds']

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
