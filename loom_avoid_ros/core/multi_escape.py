"""Several obstacles at once: one escape heading that respects every threat (distance-free).

The ``threat`` controller flees the obstacle it acts on (:mod:`.multi_threat` picks it) by
turning to that obstacle's escape heading lambda + alpha_0 (pi/2 + phi). With a second threat
close by, that heading can lead straight into it. Here every threatening obstacle j (the one
acted on and each other one whose engage condition holds) accepts the arc of headings from its
own escape heading lambda_j + s_j (pi/2 + phi) on to straight away, lambda_j + pi: those widen
its miss or move away from it. The heading the robot turns to is, of the arcs' end points and
the escape heading of the obstacle acted on, the one with the smallest urgency-weighted sum of
angular distances to the arcs; the escape heading of the obstacle acted on wins every tie, so
where it already satisfies every threat nothing changes, and with one obstacle it never
changes.

Weights: 1 / max(time to the closest approach, :data:`URGENCY_FLOOR`) (the sooner the pass,
the more its arc counts). The inputs are LOS angles, escape sides and weights: no range.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from typing import Any

from .angles import wrap_angle
from .multi_threat import threat_scores
from .threat import escape_side

__all__ = ['URGENCY_FLOOR', 'urgency', 'arc_distance', 'combined_goal', 'other_threats',
           'combines']

URGENCY_FLOOR = 0.5
"""Smallest time to the closest approach a weight is computed from [s] (bounds the weight)."""

_TIE = 1e-9
"""Cost difference [rad * 1/s] below which the escape heading of the obstacle acted on wins."""


def urgency(time_to_cpa: ArrayLike) -> np.ndarray:
    """Weight of a threat: 1 / max(time to the closest approach, URGENCY_FLOOR) [1/s]."""
    return 1.0 / np.maximum(np.asarray(time_to_cpa, dtype=float), URGENCY_FLOOR)


def arc_distance(heading: ArrayLike, los: ArrayLike, side: ArrayLike, hi: float) -> np.ndarray:
    """Angular distance [rad] from ``heading`` to the arc a threat accepts (0 inside it).

    The arc runs from lambda + side * hi to lambda + pi, turning the way ``side`` says.

    Args:
        heading: Heading(s) [rad].
        los: The threat's LOS angle lambda [rad].
        side: Its escape side (+1 / -1).
        hi: pi/2 + escape_angle [rad], in (0, pi].
    """
    length = np.pi - hi
    start = np.asarray(los, dtype=float) + np.asarray(side, dtype=float) * hi
    x = np.mod(np.asarray(side, dtype=float) * (np.asarray(heading, dtype=float) - start),
               2.0 * np.pi)
    return np.where(x <= length, 0.0, np.minimum(x - length, 2.0 * np.pi - x))


def combined_goal(goal: ArrayLike, los: ArrayLike, side: ArrayLike, weight: ArrayLike,
                  hi: float) -> tuple[np.ndarray, np.ndarray]:
    """The heading to turn to with every threat's arc in view.

    Args:
        goal: Escape heading of the obstacle acted on [rad], shape (...).
        los: LOS angle of every threat [rad], shape (..., M) (the obstacle acted on included).
        side: Escape side of every threat (+1 / -1), shape (..., M).
        weight: Urgency of every threat (0: not a threat), shape (..., M).
        hi: pi/2 + escape_angle [rad].

    Returns:
        (heading [rad], shape (...): ``goal`` itself, bit for bit, where it is kept, else the
        chosen end point wrapped to (-pi, pi]; whether it differs from ``goal``).
    """
    goal = np.asarray(goal, dtype=float)
    los = np.asarray(los, dtype=float)
    side = np.asarray(side, dtype=float)
    weight = np.asarray(weight, dtype=float)
    threat = np.isfinite(weight) & (weight > 0.0)
    weight = np.where(threat, weight, 0.0)
    ends = np.concatenate([los + side * hi, los + np.pi], axis=-1)      # (..., 2M)
    candidates = np.concatenate([goal[..., None], ends], axis=-1)      # (..., K)
    dist = arc_distance(candidates[..., :, None], los[..., None, :], side[..., None, :], hi)
    cost = np.sum(np.where(threat[..., None, :], dist * weight[..., None, :], 0.0),
                  axis=-1)                                              # (..., K)
    # Only a threat's own end points are candidates (not those of a weight-0 column).
    usable = np.concatenate([np.ones_like(goal, dtype=bool)[..., None], threat, threat],
                            axis=-1)
    cost = np.where(usable, cost, np.inf)
    best = np.argmin(cost, axis=-1)
    best_cost = np.take_along_axis(cost, best[..., None], axis=-1)[..., 0]
    moved = best_cost < cost[..., 0] - _TIE
    chosen = np.take_along_axis(candidates, best[..., None], axis=-1)[..., 0]
    return np.where(moved, np.asarray(wrap_angle(chosen), dtype=float), goal), moved


def other_threats(controller: Any, *, loom: ArrayLike, los: ArrayLike, los_rate: ArrayLike,
                  valid: ArrayLike, acted: ArrayLike, heading: ArrayLike, speed: ArrayLike
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The threats besides the obstacle acted on: (LOS [rad], escape side, urgency [1/s]).

    An obstacle counts when it is not the one acted on, its measurement is fresh and the
    controller's engage condition holds on it (threat class 3 of
    :func:`~.multi_threat.threat_scores`); the others weigh 0. Its side is
    :func:`~.threat.escape_side` of its own measurement. Arrays of shape (..., N), the obstacle
    axis last (the batch simulator and the one-robot selector call this same function).

    Args:
        controller: :class:`~.controller.ControllerConfig`.
        loom: Newest loom per obstacle [1/s].
        los: Newest LOS angle per obstacle [rad].
        los_rate: Newest LOS rate per obstacle [rad/s].
        valid: Fresh measurement per obstacle.
        acted: The obstacle the controller acts on (bool, one per row at most).
        heading: Robot heading [rad], shape (...).
        speed: Robot speed [m/s], shape (...).
    """
    c = controller
    los = np.asarray(los, dtype=float)
    rate = np.asarray(los_rate, dtype=float)
    scores = threat_scores(c, loom=loom, los=los, los_rate=rate, valid=valid,
                           heading=heading, speed=speed)
    rel = np.asarray(wrap_angle(np.asarray(heading, dtype=float)[..., None] - los))
    side = escape_side(rate, rel, rate_threshold=c.side_rate, angle_threshold=c.side_angle)
    threat = np.asarray(valid, dtype=bool) & (scores.level >= 3) & ~np.asarray(acted, dtype=bool)
    return los, side, np.where(threat, urgency(scores.time_to_cpa), 0.0)


def combines(selection: Any, controller: Any) -> bool:
    """Whether the combined heading applies (``combine_escape`` and the escape side rule).

    Only the escape side rule steers to an escape heading, so only it can combine them.
    """
    return bool(selection.combine_escape) and controller.side_rule.value == 'escape'
