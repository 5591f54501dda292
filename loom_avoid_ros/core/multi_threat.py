"""Several obstacles at once: which obstacle the one controller acts on (distance-free).

API summary
-----------
* :class:`SelectionConfig` -- the rule and its hysteresis (scenario section ``selection:``).
* :class:`SelectionState` / :func:`initial_selection` -- the rule's memory, arrays of the
  robots' shape ``(...)`` (``()`` for one robot, ``(n_encounters,)`` for a batch).
* :func:`threat_scores` -- per-obstacle threat class, time to the closest approach and score,
  arrays of shape ``(..., N)`` (the obstacle axis LAST).
* :func:`select_threat` -- one step of the rule: ``(index (...), new state)``; with ``N == 1``
  the index is 0 whatever the inputs, and the state is returned unchanged.
* :func:`switch_side` -- on a switch, the escape side kept unless the new obstacle needs the
  other one.
* :class:`ThreatSelector` -- the stateful one-robot wrapper :class:`~.control_loop.ControlLoop`
  uses: it takes each frame's measurements (with their ``obstacle_id``), remembers the newest
  one per obstacle and says which measurement to feed the controller.

The rule (``rule='hold'``, the default)
---------------------------------------
Every obstacle's newest measurement gives, through :func:`~.threat.threat_geometry` (loom,
LOS rate, the robot's heading relative to the LOS and its speed; never the range), a *threat
class*:

* 3 -- the controller's engage condition holds (approaching, closest approach at most
  ``engage_ttc`` ahead, slowest-obstacle miss below ``threat_miss`` or the pass's smallest TTC
  below ``threat_ttc``);
* 2 -- an engagement on it would be kept (approaching, closest approach within
  ``release_ttc``, not clear by ``release_margin``);
* 1 -- approaching; 0 -- not approaching; -1 -- no fresh measurement (older than the
  controller's ``perception_timeout``).

The most threatening obstacle is the highest class, then the earliest closest approach
(-l / w^2). The rule keeps the obstacle it acts on (the *incumbent*) until another one is
*clearly* more threatening -- a higher class, or the same class with its closest approach at
least ``switch_margin`` seconds earlier -- and has been so for ``switch_dwell`` seconds; a stale
incumbent is replaced at once. On a switch the controller keeps its engaged state; the escape
side is re-chosen only when the new obstacle's own escape side is decided (its LOS turns, or it
is on a collision course with the robot moving across the LOS) and differs from the held one.

``rule='greedy'`` is the most threatening obstacle every step (no margin, no dwell);
``rule='loom'`` the obstacle with the most negative loom (smallest time-to-collision), every
step. Both are kept for comparison (``bench/multi_obstacle_rules.py``).

Measured
--------
``bench/multi_obstacle_rules.py --n 150 --duration 16`` (random 2-4 obstacle encounters,
ideal perception, the default ``threat`` controller under every rule; 143 of the 150 collide
without avoidance). T entries / switches of the obstacle acted on per encounter (while
engaged) / u_ca sign flips per encounter:

==========================  =========  ===============  =====
rule                        T entries  switches (eng.)  flips
==========================  =========  ===============  =====
hold (default, dwell 0.2)   13         6.4 (3.1)        4.0
hold, side always kept      16         6.4 (3.1)        3.7
hold, dwell 0.5 s           13         3.9 (1.4)        3.0
greedy                      12         17.5 (10.5)      6.4
loom                        12         6.8 (4.0)        4.2
blend                       27         -                3.6
==========================  =========  ===============  =====

(``blend``: every obstacle its own controller, the mean of the engaged ones' turn rates.)
Leaving out the 27 encounters with an obstacle starting within 2 m (``--min-start-range 2``):
hold 6, side kept 6, dwell 0.5 s 7, greedy 4, loom 6, blend 19 of 123. So the selection rules
do not differ measurably in T entries (hold vs greedy: 7 encounters only hold enters, 6 only
greedy); the blend is rejected (twice the T entries), greedy for its chatter (2.7 times the
switches, 1.6 times the flips), loom for more switches and flips at no fewer T entries. A
dwell of 0.5 s cuts switches and flips further at the same T entries in this sample.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .angles import wrap_angle
from .errors import ParameterError
from .threat import escape_side, threat_geometry

__all__ = ['SelectionRule', 'SelectionConfig', 'SelectionState', 'initial_selection',
           'ThreatScores', 'threat_scores', 'select_threat', 'switch_side', 'ThreatSelector',
           'Selection', 'reset_for_switch']


class SelectionRule(str, enum.Enum):
    """Which obstacle the controller acts on."""

    HOLD = 'hold'      # most threatening, switched with a margin and a dwell time
    GREEDY = 'greedy'  # most threatening, every step
    LOOM = 'loom'      # most negative loom (smallest TTC), every step


@dataclass(frozen=True)
class SelectionConfig:
    """Tuning of the multi-obstacle selection (no effect with one obstacle).

    Attributes:
        rule: :class:`SelectionRule`.
        switch_margin: HOLD: within a class, the challenger's closest approach must be this
            much earlier than the incumbent's [s].
        switch_dwell: HOLD: the challenger must be clearly more threatening this long [s].
        reselect_side: On a switch, re-choose the escape side when the new obstacle needs
            the other one (False: always keep the held side).
        combine_escape: Escape side rule: the heading turned to also respects every other
            obstacle whose engage condition holds (:mod:`.multi_escape`); False: the escape
            heading of the obstacle acted on alone.
    """

    rule: SelectionRule = SelectionRule.HOLD
    switch_margin: float = 0.5
    switch_dwell: float = 0.2
    reselect_side: bool = True
    combine_escape: bool = True

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, 'rule', SelectionRule(self.rule))
        except ValueError as exc:
            raise ParameterError('rule', str(exc)) from None
        for name in ('switch_margin', 'switch_dwell'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    0.0 <= value < math.inf):
                raise ParameterError(name, f'must be finite and >= 0 s, got {value!r}')
            object.__setattr__(self, name, float(value))
        for name in ('reselect_side', 'combine_escape'):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(name, 'must be true or false')


@dataclass(frozen=True)
class SelectionState:
    """Memory of the selection rule (arrays of the robots' shape).

    Attributes:
        index: Obstacle acted on (-1: none chosen yet).
        since: Since when some obstacle has been clearly more threatening than the incumbent
            [s] (inf: none is).
    """

    index: np.ndarray
    since: np.ndarray


def initial_selection(shape: tuple[int, ...] = ()) -> SelectionState:
    """No obstacle chosen yet."""
    return SelectionState(index=np.full(shape, -1, dtype=np.int64),
                          since=np.full(shape, np.inf))


@dataclass(frozen=True)
class ThreatScores:
    """Per-obstacle threat, arrays of shape (..., N).

    Attributes:
        level: Threat class (3 engage, 2 keep, 1 approaching, 0 not, -1 no measurement).
        time_to_cpa: Time to the closest approach [s] (inf below class 1).
        score: level + 0.5 / (1 + time_to_cpa): larger is more threatening (-1 invalid).
    """

    level: np.ndarray
    time_to_cpa: np.ndarray
    score: np.ndarray


def threat_scores(controller: Any, *, loom: ArrayLike, los: ArrayLike, los_rate: ArrayLike,
                  valid: ArrayLike, heading: ArrayLike, speed: ArrayLike) -> ThreatScores:
    """Threat class and score of every obstacle (obstacle axis last).

    Args:
        controller: :class:`~.controller.ControllerConfig` (its threat thresholds).
        loom: Loom per obstacle [1/s], shape (..., N).
        los: LOS angle per obstacle [rad].
        los_rate: LOS rate per obstacle [rad/s].
        valid: Fresh measurement per obstacle (bool).
        heading: Robot heading [rad], shape (...).
        speed: Robot speed [m/s], shape (...).
    """
    ok = np.asarray(valid, dtype=bool)
    l_ = np.where(ok, np.asarray(loom, dtype=float), 0.0)
    rate = np.where(ok, np.asarray(los_rate, dtype=float), 0.0)
    rel = np.asarray(wrap_angle(np.asarray(heading, dtype=float)[..., None]
                                - np.where(ok, np.asarray(los, dtype=float), 0.0)))
    geo = threat_geometry(l_, rate, rel, np.asarray(speed, dtype=float)[..., None])
    c = controller
    approaching = l_ < 0.0
    near = (geo.slow_miss < c.threat_miss) | (2.0 * geo.miss_time < c.threat_ttc)
    k = c.release_margin
    clear = (geo.slow_miss >= k * c.threat_miss) & (2.0 * geo.miss_time >= k * c.threat_ttc)
    tcpa = geo.time_to_cpa
    level = np.where(approaching, 1, 0)
    level = np.where(approaching & ~clear & (tcpa <= c.release_ttc), 2, level)
    level = np.where(approaching & near & (tcpa <= c.engage_ttc), 3, level)
    level = np.where(ok, level, -1).astype(np.int8)
    time = np.where(level >= 1, tcpa, np.inf)
    with np.errstate(invalid='ignore'):
        score = np.where(level >= 0, level + 0.5 / (1.0 + time), -1.0)
    return ThreatScores(level=level, time_to_cpa=time, score=score)


def select_threat(config: SelectionConfig, controller: Any, state: SelectionState, *,
                  t: ArrayLike, loom: ArrayLike, los: ArrayLike, los_rate: ArrayLike,
                  valid: ArrayLike, heading: ArrayLike, speed: ArrayLike
                  ) -> tuple[np.ndarray, SelectionState]:
    """One step of the selection rule (obstacle axis last; see the module docstring).

    Args:
        config: The rule.
        controller: :class:`~.controller.ControllerConfig` (threat thresholds).
        state: Memory from the previous step (:func:`initial_selection`).
        t: Time [s], shape (...) or scalar.
        loom: Newest loom per obstacle [1/s], shape (..., N).
        los: Newest LOS angle per obstacle [rad], shape (..., N).
        los_rate: Newest LOS rate per obstacle [rad/s], shape (..., N).
        valid: The obstacle has a fresh measurement, shape (..., N).
        heading: Robot heading [rad], shape (...).
        speed: Robot speed [m/s], shape (...).

    Returns:
        (index of the obstacle to act on, int array (...); the new state). With N == 1 the
        index is 0 and ``state`` is returned as it is.
    """
    n = np.shape(loom)[-1]
    shape = np.shape(loom)[:-1]
    if n == 1:
        return np.zeros(shape, dtype=np.int64), state
    s = threat_scores(controller, loom=loom, los=los, los_rate=los_rate, valid=valid,
                      heading=heading, speed=speed)
    best = np.argmax(s.score, axis=-1)
    any_valid = np.any(s.level >= 0, axis=-1)
    inc = np.asarray(state.index)
    if config.rule is SelectionRule.LOOM:
        loom_ = np.where(np.asarray(valid, dtype=bool), np.asarray(loom, dtype=float), np.inf)
        best = np.argmin(loom_, axis=-1)
    if config.rule is not SelectionRule.HOLD:
        index = np.where(any_valid, best, np.where(inc >= 0, inc, 0))
        return index.astype(np.int64), SelectionState(index.astype(np.int64),
                                                      np.full(shape, np.inf))
    t = np.broadcast_to(np.asarray(t, dtype=float), shape)
    safe = np.where(inc >= 0, inc, 0)[..., None]
    inc_level = np.take_along_axis(s.level, safe, axis=-1)[..., 0]
    inc_time = np.take_along_axis(s.time_to_cpa, safe, axis=-1)[..., 0]
    best_level = np.take_along_axis(s.level, best[..., None], axis=-1)[..., 0]
    best_time = np.take_along_axis(s.time_to_cpa, best[..., None], axis=-1)[..., 0]
    lost = (inc < 0) | (inc_level < 0)
    with np.errstate(invalid='ignore'):
        better = (best_level > inc_level) | ((best_level == inc_level)
                                             & (best_time < inc_time - config.switch_margin))
    better = better & ~lost & (best != inc)
    since = np.where(better, np.minimum(np.asarray(state.since, dtype=float), t), np.inf)
    dwell = better & (t - since >= config.switch_dwell - 1e-9)
    switch = (lost & any_valid) | dwell
    index = np.where(switch, best, np.where(inc >= 0, inc, 0)).astype(np.int64)
    since = np.where(switch, np.inf, since)
    return index, SelectionState(index, since)


def _scalar_level(c: Any, l_: float, rate: float, rel: float, v: float) -> tuple[int, float]:
    """(threat class, time to CPA) of one valid obstacle, as :func:`threat_scores` (floats)."""
    w2 = l_ * l_ + rate * rate
    if w2 > 0.0:
        ratio = abs(rate) / math.sqrt(w2)
        tcpa = -l_ / w2
        miss_time = abs(rate) / w2
        rho_slow = max(0.0, -v * (l_ * math.cos(rel) + rate * math.sin(rel))) / w2
        slow_miss = rho_slow * ratio if rho_slow > 0.0 else math.inf
    else:
        tcpa = miss_time = slow_miss = math.inf
    approaching = l_ < 0.0
    if not approaching:
        return 0, math.inf
    near = slow_miss < c.threat_miss or 2.0 * miss_time < c.threat_ttc
    if near and tcpa <= c.engage_ttc:
        return 3, tcpa
    k = c.release_margin
    clear = slow_miss >= k * c.threat_miss and 2.0 * miss_time >= k * c.threat_ttc
    return (2 if not clear and tcpa <= c.release_ttc else 1), tcpa


def _select_one(config: SelectionConfig, controller: Any, index: int, since: float, t: float,
                values: list[tuple[float, float, float, bool]], heading: float,
                speed: float) -> tuple[int, float]:
    """:func:`select_threat` for one robot on floats: (index, since); values (l, los, rate, ok).

    The same decisions as the array form (tested); used by :class:`ThreatSelector`.
    """
    levels, times, scores = [], [], []
    for l_, los, rate, ok in values:
        if ok:
            level, time = _scalar_level(controller, l_, rate, _wrap(heading - los), speed)
            score = level + 0.5 / (1.0 + time)
        else:
            level, time, score = -1, math.inf, -1.0
        levels.append(level)
        times.append(time)
        scores.append(score)
    best = max(range(len(scores)), key=lambda j: (scores[j], -j))
    any_valid = any(level >= 0 for level in levels)
    if config.rule is SelectionRule.LOOM:
        looms = [v[0] if v[3] else math.inf for v in values]
        best = min(range(len(looms)), key=lambda j: (looms[j], j))
    keep = index if index >= 0 else 0
    if config.rule is not SelectionRule.HOLD:
        return (best if any_valid else keep), math.inf
    lost = index < 0 or levels[keep] < 0
    better = (levels[best] > levels[keep] or (levels[best] == levels[keep]
                                              and times[best] < times[keep]
                                              - config.switch_margin))
    better = better and not lost and best != index
    since = min(since, t) if better else math.inf
    dwell = better and t - since >= config.switch_dwell - 1e-9
    if (lost and any_valid) or dwell:
        return best, math.inf
    return keep, since


def _wrap(a: float) -> float:
    """:func:`~.angles.wrap_angle` on a float (np.rint: round half to even)."""
    if a - a != 0.0:
        return math.nan
    x = a * (0.5 / math.pi)
    wrapped = a - 2.0 * math.pi * math.copysign(float(round(x)), x)
    return wrapped + 2.0 * math.pi if wrapped <= -math.pi else wrapped


def switch_side(controller: Any, held_side: float, los_rate: float, rel: float) -> float:
    """The escape side after a switch to an obstacle with LOS rate ``los_rate`` [rad/s].

    The held side stays unless the new obstacle's escape side is decided by its own
    measurement (:func:`~.threat.escape_side` rules 1 and 2: its LOS turns faster than
    ``side_rate``, or the robot moves across its LOS) and differs.

    Args:
        controller: :class:`~.controller.ControllerConfig`.
        held_side: The side the controller holds (+1 / -1).
        los_rate: The new obstacle's LOS rate [rad/s].
        rel: wrap(psi - lambda) to the new obstacle [rad].
    """
    decided = (abs(los_rate) > controller.side_rate
               or abs(math.sin(rel)) > controller.side_angle)
    if not decided:
        return float(held_side)
    return float(escape_side(los_rate, rel, rate_threshold=controller.side_rate,
                             angle_threshold=controller.side_angle))


@dataclass(frozen=True)
class Selection:
    """What :meth:`ThreatSelector.update` decided for one step.

    Attributes:
        measurement: The measurement to feed the controller (None: nothing new for it).
        obstacle_id: The obstacle acted on ('' before any measurement).
        switched: The obstacle acted on changed at this step (the controller's filter
            restarts on it, the side may be re-chosen).
    """

    measurement: Any
    obstacle_id: str
    switched: bool


class ThreatSelector:
    """One robot's selection: newest measurement per obstacle id, and the rule's memory.

    Obstacles are known by ``Measurement.obstacle_id`` in the order they first appear ('' is
    a valid id: the single obstacle of a stream without ids). While only one id has been seen
    :meth:`update` returns that obstacle's new measurement (the single-obstacle path, exactly).

    Args:
        config: The rule.
        controller: :class:`~.controller.ControllerConfig` (thresholds, perception timeout).
    """

    def __init__(self, config: SelectionConfig, controller: Any) -> None:
        self.config = config
        self.controller = controller
        self.ids: list[str] = []
        self.latest: dict[str, Any] = {}
        self.state = initial_selection()
        self.current: str | None = None  # the obstacle acted on

    def update(self, t: float, measurements: Iterable[Any], heading: float,
               speed: float) -> Selection:
        """Take this step's measurements (world-frame LOS); decide what the controller gets.

        Args:
            t: Current time [s].
            measurements: Measurements new since the last step (any obstacles, oldest first).
            heading: Robot heading [rad].
            speed: Robot speed [m/s].
        """
        new: dict[str, Any] = {}
        for m in measurements:
            key = m.obstacle_id
            if key not in self.latest:
                self.ids.append(key)
            self.latest[key] = m
            new[key] = m
        if not self.ids:
            return Selection(None, '', False)
        if len(self.ids) == 1:
            self.current = self.ids[0]
            if int(self.state.index) != 0:  # the incumbent once a second obstacle appears
                self.state = SelectionState(np.asarray(0, dtype=np.int64), np.asarray(np.inf))
            return Selection(new.get(self.current), self.current, False)
        timeout = self.controller.perception_timeout
        values = [(float(m.loom), float(m.los), float(m.los_rate),
                   t - float(m.stamp) <= timeout) for m in (self.latest[k] for k in self.ids)]
        index, since = _select_one(self.config, self.controller, int(self.state.index),
                                   float(self.state.since), float(t), values, float(heading),
                                   float(speed))
        self.state = SelectionState(np.asarray(index, dtype=np.int64), np.asarray(since))
        chosen = self.ids[index]
        switched = self.current is not None and chosen != self.current
        self.current = chosen
        if switched:
            return Selection(self.latest[chosen], chosen, True)
        return Selection(new.get(chosen), chosen, False)

    def threats(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(loom, los, los_rate, valid) of every obstacle seen, in :attr:`ids` order, (N,).

        The newest measurement of each; valid: younger than the controller's
        ``perception_timeout`` at ``t`` [s]. What :func:`~.multi_escape.other_threats` takes.
        """
        ms = [self.latest[k] for k in self.ids]
        return (np.array([float(m.loom) for m in ms]), np.array([float(m.los) for m in ms]),
                np.array([float(m.los_rate) for m in ms]),
                np.array([t - float(m.stamp) <= self.controller.perception_timeout
                          for m in ms]))


def reset_for_switch(state: Any, side: float | None) -> Any:
    """Controller memory after a switch: filter restarts on the new obstacle, side as given.

    ``state`` is a :class:`~.controller.ControllerState` or a fast-path ``ScalarState``;
    engaged state and timers are kept, but not the last release (``side_memory`` keeps the
    side for a re-engagement on the same obstacle only).
    """
    if isinstance(state.has_measurement, np.ndarray):
        changes: dict[str, Any] = {'has_measurement': np.zeros_like(state.has_measurement)}
        if getattr(state, 'released_at', None) is not None:
            changes['released_at'] = np.full_like(np.asarray(state.released_at, dtype=float),
                                                  -np.inf)
        if side is not None:
            changes['side'] = np.full_like(np.asarray(state.side, dtype=float), side)
    else:
        changes = {'has_measurement': False, 'released_at': -np.inf}
        if side is not None:
            changes['side'] = float(side)
    return replace(state, **changes)
