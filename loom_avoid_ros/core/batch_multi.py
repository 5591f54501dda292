"""Several obstacles per encounter in the batch simulator: the selection rule over arrays.

:class:`BatchSelector` is :class:`~.multi_threat.ThreatSelector` plus what
:meth:`~.control_loop.ControlLoop.select` does on a switch, for n encounters at once: the
newest measurement of every obstacle, the obstacles in the order each encounter first saw them,
:func:`~.multi_threat.select_threat` on arrays (n, N) (obstacle axis last) and, on a switch,
the controller's threat filter restarted and the escape side re-chosen as
:func:`~.multi_threat.switch_side` says. Nothing of the rule is re-implemented: an encounter of
a batch makes the choices its scalar run makes.

Obstacles an encounter has not seen yet go after the seen ones with no fresh measurement: they
score lowest, so :func:`~.multi_threat.select_threat` chooses as it does on the seen ones
alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .angles import wrap_angle
from .controller import ControllerConfig, ControllerState, SideRule
from .multi_escape import combines, other_threats
from .multi_threat import SelectionConfig, SelectionState, initial_selection, select_threat
from .threat import escape_side

__all__ = ['MEASUREMENT_FIELDS', 'BatchSelector']

MEASUREMENT_FIELDS = ('stamp', 'loom', 'los', 'los_rate')
"""Fields of a measurement the selection keeps per obstacle ([s], [1/s], [rad], [rad/s])."""


class BatchSelector:
    """The multi-obstacle selection of n encounters with N obstacles each.

    Args:
        config: The rule.
        controller: The controller's tuning (thresholds, perception timeout, side rule).
        n: Encounters.
        obstacles: Obstacles per encounter (N >= 2).
    """

    def __init__(self, config: SelectionConfig, controller: ControllerConfig, n: int,
                 obstacles: int) -> None:
        self.config, self.controller = config, controller
        self.n, self.width = n, obstacles
        self.seen = np.zeros((n, obstacles), dtype=bool)
        self.first = np.full((n, obstacles), np.inf)   # step each obstacle was first seen
        self.order = np.tile(np.arange(obstacles), (n, 1))   # ids order -> obstacle index
        self.latest = {k: np.zeros((n, obstacles)) for k in MEASUREMENT_FIELDS}
        self.state: SelectionState = initial_selection((n,))
        self.current = np.full(n, -1, dtype=np.int64)   # obstacle acted on (-1: none)
        self.switches = np.zeros(n, dtype=np.int64)
        self._step = 0
        self.combines = combines(config, controller)   # core.multi_escape's heading

    def update(self, t: float, new: np.ndarray, values: dict[str, np.ndarray],
               heading: np.ndarray, speed: np.ndarray
               ) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
        """Take this step's measurements; what the controller gets.

        Args:
            t: Time [s].
            new: (n, N) a valid measurement of the obstacle arrived this step.
            values: :data:`MEASUREMENT_FIELDS` -> (n, N) its values (the newest).
            heading: Robot heading [rad], (n,).
            speed: Robot speed [m/s], (n,).

        Returns:
            (new measurement for the controller (n,), its values (n,) by field, switched (n,)).
        """
        n_obs = self.width
        newly = new & ~self.seen
        if newly.any():
            self.first = np.where(newly, float(self._step), self.first)
            self.seen |= newly
            rank = np.where(self.seen, self.first * n_obs + np.arange(n_obs), np.inf)
            self.order = np.argsort(rank, axis=1, kind='stable')
        self._step += 1
        for k in MEASUREMENT_FIELDS:
            self.latest[k] = np.where(new, values[k], self.latest[k])
        count = self.seen.sum(axis=1)
        one = count == 1
        chosen = np.where(one, np.argmax(self.seen, axis=1), self.current)
        if one.any():   # the obstacle seen first is the incumbent when a second one appears
            self.state = SelectionState(np.where(one, 0, self.state.index),
                                        np.where(one, np.inf, self.state.since))
        switched = np.zeros(self.n, dtype=bool)
        multi = count >= 2
        if multi.any():
            order, ordered = self.order, self._ordered
            valid = self._valid(t)
            index, state = select_threat(
                self.config, self.controller, self.state, t=t, loom=ordered(self.latest['loom']),
                los=ordered(self.latest['los']), los_rate=ordered(self.latest['los_rate']),
                valid=valid, heading=heading, speed=speed)
            picked = np.take_along_axis(order, index[:, None], axis=1)[:, 0]
            self.state = SelectionState(np.where(multi, state.index, self.state.index),
                                        np.where(multi, state.since, self.state.since))
            switched = multi & (self.current >= 0) & (picked != self.current)
            chosen = np.where(multi, picked, chosen)
        self.current = np.where(count >= 1, chosen, self.current)
        self.switches += switched
        column = np.maximum(self.current, 0)[:, None]
        out = {k: np.take_along_axis(v, column, axis=1)[:, 0] for k, v in self.latest.items()}
        fresh = np.take_along_axis(new, column, axis=1)[:, 0]
        return (fresh | switched) & (count >= 1), out, switched

    def others(self, t: float, heading: np.ndarray, speed: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The other threats after :meth:`update` (:func:`~.multi_escape.other_threats`).

        Obstacles in the order each encounter first saw them, as the one-robot selector has
        them; arrays (n, N).
        """
        ordered = self._ordered
        return other_threats(self.controller, loom=ordered(self.latest['loom']),
                             los=ordered(self.latest['los']),
                             los_rate=ordered(self.latest['los_rate']), valid=self._valid(t),
                             acted=self.order == self.current[:, None], heading=heading,
                             speed=speed)

    def _ordered(self, a: np.ndarray) -> np.ndarray:
        """(n, N) values in the order each encounter first saw its obstacles."""
        return np.take_along_axis(a, self.order, axis=1)

    def _valid(self, t: float) -> np.ndarray:
        """(n, N), that order: seen, and the newest measurement fresh at ``t`` [s]."""
        stamp = self._ordered(self.latest['stamp'])
        return self._ordered(self.seen) & (t - stamp <= self.controller.perception_timeout)

    def reset(self, state: ControllerState, switched: np.ndarray, heading: np.ndarray,
              measured: dict[str, np.ndarray]) -> ControllerState:
        """Controller memory after this step's switches (``reset_for_switch`` per element)."""
        if not switched.any():
            return state
        side = np.asarray(state.side, dtype=float)
        c = self.controller
        if self.config.reselect_side and c.side_rule is SideRule.ESCAPE:
            rel = np.asarray(wrap_angle(np.asarray(heading, dtype=float) - measured['los']))
            rate = measured['los_rate']
            decided = (np.abs(rate) > c.side_rate) | (np.abs(np.sin(rel)) > c.side_angle)
            chosen = escape_side(rate, rel, rate_threshold=c.side_rate,
                                 angle_threshold=c.side_angle)
            side = np.where(switched & np.asarray(state.engaged, dtype=bool) & decided, chosen,
                            side)
        changes = {}
        if state.released_at is not None:   # side_memory: the same obstacle only
            changes['released_at'] = np.where(switched, -np.inf, state.released_at)
        return dataclasses.replace(
            state, has_measurement=np.where(switched, False, state.has_measurement),
            side=side.astype(np.asarray(state.side).dtype), **changes)
