"""Desired trajectories and the paper's path-following controller (eq. ``tracking_controller``).

The tracking controller is the exogenous mission controller of the paper: u_tr = -3 sin(psi_e),
V_r = 1.5 D cos(psi_e), saturated to |u_tr| <= u_tr,max, V_r in [V_r,min, V_r,max] and
|dV_r/dt| <= a_r,max, the same bounds the theorem assumes (taken from AvoidanceParams); see
:func:`tracking_command` for the one exception (starting below V_r,min).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from .angles import wrap_angle
from .arrays import clip
from .errors import ParameterError
from .params import AvoidanceParams

__all__ = ['Trajectory', 'PolynomialTrajectory', 'LineTrajectory', 'WaypointTrajectory',
           'TrackingGains', 'tracking_command', 'path_distance']


class Trajectory(Protocol):
    """A desired trajectory: the virtual target the robot follows."""

    def position(self, t: ArrayLike) -> np.ndarray:
        """Return where the target is [m] at the time(s) ``t`` [s], shape (..., 2)."""

    def polyline(self, samples: int = 200) -> np.ndarray:
        """The path as a polyline, shape (samples, 2), for distances and plots."""


def _finite_points(points: Sequence[Sequence[float]], name: str, minimum: int) -> np.ndarray:
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < minimum:
        raise ParameterError(name, f'expected at least {minimum} [x, y] points, got {points!r}')
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, 'points must be finite')
    return arr


@dataclass(frozen=True)
class PolynomialTrajectory:
    """x(t) = sum_i cx[i] t^i, y(t) = sum_i cy[i] t^i for 0 <= t <= t_end, held after t_end.

    Attributes:
        cx: Coefficients of x(t), ascending powers [m, m/s, m/s^2, ...].
        cy: Coefficients of y(t), ascending powers.
        t_end: Time at which the target stops [s].
    """

    cx: tuple[float, ...]
    cy: tuple[float, ...]
    t_end: float

    def __post_init__(self) -> None:
        for name in ('cx', 'cy'):
            coeffs = tuple(float(c) for c in getattr(self, name))
            if not coeffs or not all(math.isfinite(c) for c in coeffs):
                raise ParameterError(name, 'needs at least one finite coefficient')
            object.__setattr__(self, name, coeffs)
        if not (math.isfinite(self.t_end) and self.t_end > 0):
            raise ParameterError('t_end', f'must be a positive time, got {self.t_end!r}')

    def position(self, t: ArrayLike) -> np.ndarray:
        if isinstance(t, float) and math.isfinite(t):  # one step of a node: floats, same bits
            return _polynomial_point(self, t)
        tau = clip(np.asarray(t, dtype=float), 0.0, self.t_end)
        poly = np.polynomial.polynomial.polyval
        return np.stack([poly(tau, self.cx), poly(tau, self.cy)], axis=-1)

    def polyline(self, samples: int = 200) -> np.ndarray:
        return self.position(np.linspace(0.0, self.t_end, samples))


def _polynomial_point(trajectory: PolynomialTrajectory, t: float) -> np.ndarray:
    """:meth:`PolynomialTrajectory.position` at one finite time [s], on floats.

    The same operations as the array path: the clip to [0, t_end] as ``np.maximum`` and
    ``np.minimum`` do it for a finite t (the second argument on a tie, so the sign of a zero is
    numpy's), and numpy's ``polyval`` Horner scheme on float coefficients
    (``c0 = c[-1] + x * 0``, then ``c0 = c[-i] + c0 * x``), so the point has the same bits.
    """
    tau = t if t > 0.0 else 0.0
    tau = tau if tau < trajectory.t_end else trajectory.t_end
    out = []
    for c in (trajectory.cx, trajectory.cy):
        c0 = c[-1] + tau * 0
        for i in range(2, len(c) + 1):
            c0 = c[-i] + c0 * tau
        out.append(c0)
    return np.array(out)


@dataclass(frozen=True)
class WaypointTrajectory:
    """A target moving along straight segments between waypoints at constant speed.

    Attributes:
        points: Waypoints [m], at least two.
        speed: Target speed [m/s].
        start_time: The target waits at the first point until this time [s].
    """

    points: tuple[tuple[float, float], ...]
    speed: float
    start_time: float = 0.0
    _cumulative: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        arr = _finite_points(self.points, 'points', 2)
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise ParameterError('speed', f'must be positive, got {self.speed!r}')
        if not (math.isfinite(self.start_time) and self.start_time >= 0):
            raise ParameterError('start_time', f'must be >= 0, got {self.start_time!r}')
        object.__setattr__(self, 'points', tuple(map(tuple, arr.tolist())))
        lengths = np.hypot(*np.diff(arr, axis=0).T)
        object.__setattr__(self, '_cumulative', np.concatenate([[0.0], np.cumsum(lengths)]))

    def position(self, t: ArrayLike) -> np.ndarray:
        arr = np.asarray(self.points)
        s = clip((np.asarray(t, dtype=float) - self.start_time) * self.speed, 0.0,
                    self._cumulative[-1])
        return np.stack([np.interp(s, self._cumulative, arr[:, 0]),
                         np.interp(s, self._cumulative, arr[:, 1])], axis=-1)

    def polyline(self, samples: int = 200) -> np.ndarray:
        return np.asarray(self.points, dtype=float)


def LineTrajectory(start: Sequence[float], end: Sequence[float], speed: float,  # noqa: N802
                   start_time: float = 0.0) -> WaypointTrajectory:
    """A straight line from ``start`` to ``end`` at ``speed`` [m/s] (a two-point waypoint list)."""
    return WaypointTrajectory((tuple(start), tuple(end)), speed, start_time)


def path_distance(trajectory: Trajectory, xy: ArrayLike) -> np.ndarray | float:
    """Distance [m] from point(s) to the trajectory's path (its polyline), not to the target."""
    line = trajectory.polyline()
    p = np.asarray(xy, dtype=float)[..., None, :]
    a, b = line[:-1], line[1:]
    ab = b - a
    denom = np.maximum(np.sum(ab * ab, axis=-1), 1e-18)
    s = clip(np.sum((p - a) * ab, axis=-1) / denom, 0.0, 1.0)
    d = np.min(np.linalg.norm(p - (a + s[..., None] * ab), axis=-1), axis=-1)
    return float(d) if d.ndim == 0 else d


@dataclass(frozen=True)
class TrackingGains:
    """Gains of eq. ``tracking_controller``.

    Attributes:
        k_heading: u_tr = -k_heading sin(psi_e) [rad/s].
        k_speed: V_r = k_speed D cos(psi_e) [1/s].
    """

    k_heading: float = 3.0
    k_speed: float = 1.5

    def __post_init__(self) -> None:
        for name in ('k_heading', 'k_speed'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(name, f'must be positive, got {value!r}')


def tracking_command(gains: TrackingGains, params: AvoidanceParams, *, x: ArrayLike,
                     y: ArrayLike, heading: ArrayLike, target: ArrayLike, v_prev: ArrayLike,
                     dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Path-following command of eq. ``tracking_controller``, saturated as in the paper.

    The speed slews from ``v_prev`` by at most a_r,max dt, then is clipped into
    [V_r,min, V_r,max]: the theorem assumes V_r >= V_r,min at all times, so a robot starting
    from rest (or resuming after a stop) is commanded V_r,min at once -- the one step where
    |dV/dt| exceeds a_r,max; the robot's own acceleration limit smooths it.

    Args:
        gains: Controller gains.
        params: Supplies u_tr,max, V_r,min, V_r,max and a_r,max.
        x: Robot x [m].
        y: Robot y [m].
        heading: Robot heading psi_r [rad].
        target: Virtual target position(s) [m], shape (..., 2).
        v_prev: Previous speed command [m/s] (for the acceleration limit).
        dt: Control period [s].

    Returns:
        (u_tr [rad/s], V_r [m/s]).
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ParameterError('dt', f'must be a positive period, got {dt!r}')
    target = np.asarray(target, dtype=float)
    ex = target[..., 0] - np.asarray(x, dtype=float)
    ey = target[..., 1] - np.asarray(y, dtype=float)
    distance = np.hypot(ex, ey)
    psi_e = np.asarray(wrap_angle(np.asarray(heading, dtype=float) - np.arctan2(ey, ex)))
    u_tr = clip(-gains.k_heading * np.sin(psi_e), -params.u_tr_max, params.u_tr_max)
    v_des = clip(gains.k_speed * distance * np.cos(psi_e), params.v_r_min, params.v_r_max)
    step = params.a_r_max * dt
    v_prev = np.asarray(v_prev, dtype=float)
    v_r = v_prev + clip(v_des - v_prev, -step, step)
    return u_tr, clip(v_r, params.v_r_min, params.v_r_max)
