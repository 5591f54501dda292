"""Sliding-window statistics for diagnostics: event rates, loop jitter, saturation share."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from .errors import ParameterError

__all__ = ['EventWindow', 'LoopStats', 'Level']


class EventWindow:
    """Times of events (and a flag per event) within the last ``window`` seconds.

    Args:
        window: Length of the window [s].
    """

    def __init__(self, window: float = 2.0) -> None:
        if not (math.isfinite(window) and window > 0):
            raise ParameterError('window', f'must be a positive time, got {window!r}')
        self.window = window
        self._events: deque[tuple[float, bool]] = deque()

    def add(self, t: float, flag: bool = False) -> None:
        """Record an event at time ``t`` [s]."""
        self._events.append((t, flag))

    def _trim(self, now: float) -> None:
        while self._events and self._events[0][0] < now - self.window:
            self._events.popleft()

    def rate(self, now: float) -> float:
        """Events per second over the window ending at ``now`` [s]."""
        self._trim(now)
        return len(self._events) / self.window

    def flagged_fraction(self, now: float) -> float:
        """Share of the window's events that were flagged (0 when there are none)."""
        self._trim(now)
        if not self._events:
            return 0.0
        return sum(flag for _, flag in self._events) / len(self._events)

    def intervals(self, now: float) -> list[float]:
        """Time between successive events in the window [s]."""
        self._trim(now)
        times = [t for t, _ in self._events]
        return [b - a for a, b in zip(times, times[1:])]


@dataclass(frozen=True)
class LoopStats:
    """Timing of a periodic loop over a window.

    Attributes:
        rate: Iterations per second [Hz].
        period_mean: Mean period [s] (nan with fewer than two iterations).
        jitter_max: Largest |period - nominal| [s] (nan likewise).
    """

    rate: float
    period_mean: float
    jitter_max: float

    @classmethod
    def of(cls, window: EventWindow, now: float, nominal: float) -> LoopStats:
        """Statistics of ``window`` for a loop of ``nominal`` period [s]."""
        periods = window.intervals(now)
        if not periods:
            return cls(window.rate(now), math.nan, math.nan)
        return cls(window.rate(now), sum(periods) / len(periods),
                   max(abs(p - nominal) for p in periods))


class Level:
    """diagnostic_msgs/DiagnosticStatus levels (as plain ints, so the core needs no ROS)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3
