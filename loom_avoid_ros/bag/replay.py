"""Publish a bag's messages over ROS 2 with the recorded timing (``ros2 bag play`` for here).

Messages go out as the recorded bytes (``Publisher.publish(bytes)``: never re-serialised), in
log-time order, at ``rate`` times the recorded pace, from ``start`` seconds into the bag, on the
selected topics (all by default), renamed by ``remap``, once or in a loop. Each topic is
published with its recorded offered QoS: reliable if every recorded publisher was, transient
local if every one was, keep-last with a depth of :data:`REPLAY_DEPTH` (discovery does not
record the depth).

``/clock``: unless disabled, the player owns the clock: before each message it publishes the
message's log time, and in between it ticks at ``clock_rate`` Hz along the bag's time line, so
nodes with ``use_sim_time`` run on the bag's time (for our bags, the sim time of the run; for a
robot's, the tracker stamps). A recorded /clock topic is then not replayed (it would be a
second clock).
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..core.errors import BagError
from .read import NS_PER_S, Bag, absolute_topic
from .schema import message_class

__all__ = ['REPLAY_DEPTH', 'ReplayOptions', 'ReplayStats', 'parse_remap', 'replay']

REPLAY_DEPTH = 100
"""History depth of the replay publishers (the loop's latched depth)."""


@dataclass(frozen=True)
class ReplayOptions:
    """How to replay.

    Attributes:
        rate: Playback speed factor (2: twice as fast).
        start: Skip the first ``start`` seconds of the bag [s].
        duration: Replay at most this span of the bag [s] (None: to the end).
        topics: Topics to replay (None: all with messages).
        remap: Recorded topic -> published topic.
        loop: Start over at the end, until interrupted.
        clock: Publish /clock from the bag's time line.
        clock_rate: /clock ticks between messages [Hz].
        wait: Wait up to this long for every replayed topic to have a subscriber [s].
    """

    rate: float = 1.0
    start: float = 0.0
    duration: float | None = None
    topics: Sequence[str] | None = None
    remap: Mapping[str, str] = field(default_factory=dict)
    loop: bool = False
    clock: bool = True
    clock_rate: float = 100.0
    wait: float = 0.0


@dataclass
class ReplayStats:
    """What a replay published.

    Attributes:
        published: Messages per (published) topic.
        clock_ticks: /clock messages.
        loops: Passes over the bag.
        wall_time: Time spent replaying [s].
        unmatched: Topics that had no subscriber when playback started.
        interrupted: Stopped by SIGINT/SIGTERM (the normal end of a loop).
    """

    published: dict[str, int] = field(default_factory=dict)
    clock_ticks: int = 0
    loops: int = 0
    wall_time: float = 0.0
    unmatched: list[str] = field(default_factory=list)
    interrupted: bool = False


def parse_remap(items: Sequence[str]) -> dict[str, str]:
    """``FROM:=TO`` strings -> {absolute FROM: absolute TO}.

    Raises:
        BagError: An item is not of the form FROM:=TO.
    """
    out = {}
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep or not src.strip() or not dst.strip():
            raise BagError(f'--remap {item!r}: expected FROM:=TO')
        out[absolute_topic(src.strip())] = absolute_topic(dst.strip())
    return out


def _qos(topic: Any) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    offered = list(topic.offered_qos)
    reliable = all(q.get('reliability') == 'reliable' for q in offered) if offered else True
    latched = (all(q.get('durability') == 'transient_local' for q in offered) if offered
               else False)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=REPLAY_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _selection(bag: Bag, options: ReplayOptions, warn: Callable[[str], None]
               ) -> list[tuple[str, str, Any]]:
    """(recorded topic, published topic, message class) of every topic to replay."""
    if options.topics:
        names = [absolute_topic(t) for t in options.topics]
        for name in names:
            if not bag.has(name):
                raise BagError(f'{bag.path}: topic {name} has no messages in the bag (topics: '
                               f'{", ".join(bag.topics) or "none"})')
    else:
        names = [t for t, info in bag.topics.items() if info.count]
    if options.clock and '/clock' in names:
        if options.topics:
            warn('/clock is generated from the bag time line; the recorded /clock is not '
                 'replayed (pass --no-clock to replay it as recorded)')
        names.remove('/clock')
    out = []
    skipped = []
    for name in names:
        msgtype = bag.topics[name].msgtype
        cls = message_class(msgtype)
        if cls is None:
            why = (f'topic {name}: unknown message type {msgtype} (no Python message package '
                   'for it is installed)')
            if options.topics:
                raise BagError(f'{bag.path}: {why}')
            skipped.append(why)
            continue
        out.append((name, options.remap.get(name, name), cls))
    unknown_remaps = sorted(set(options.remap) - set(names))
    if unknown_remaps:
        raise BagError(f'--remap {unknown_remaps[0]}: not a replayed topic of {bag.path}')
    if not out:
        raise BagError(f'{bag.path}: nothing to replay'
                       + (': ' + '; '.join(skipped) if skipped else ' (no messages)'))
    for why in skipped:
        warn(f'{bag.path}: not replaying {why}')
    return out


def replay(bag: Bag, options: ReplayOptions, *, warn: Callable[[str], None] = print,
           info: Callable[[str], None] = print) -> ReplayStats:
    """Publish the bag over ROS 2 (own rclpy context); returns what was published.

    SIGINT and SIGTERM end the replay (``interrupted`` in the result).

    Raises:
        BagError: Bad options, unknown topics or types, nothing to replay.
    """
    if not options.rate > 0.0:
        raise BagError(f'--rate must be positive, got {options.rate!r}')
    if not options.start >= 0.0:
        raise BagError(f'--start must be >= 0 s, got {options.start!r}')
    if options.duration is not None and not options.duration > 0.0:
        raise BagError(f'--duration must be positive, got {options.duration!r}')
    if not options.clock_rate > 0.0:
        raise BagError(f'--clock-rate must be positive, got {options.clock_rate!r}')
    selection = _selection(bag, options, warn)
    begin = bag.start_ns + round(options.start * NS_PER_S)
    end = None if options.duration is None else begin + round(options.duration * NS_PER_S)
    recorded = {name for name, _, _ in selection}
    schedule = [(t, topic, data) for topic, t, data in bag.messages(recorded, begin)
                if end is None or t <= end]
    if not schedule:
        raise BagError(f'{bag.path}: no message between {options.start:g} s and the end of the '
                       f'bag ({bag.duration:.3f} s)')

    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)

    # The handlers only note the signal; _play stops at its next check. An exception raised
    # from a handler can land inside rclpy (a publish, a handle's context manager) and leave
    # the player hung on its way out (a CI run's SIGINT once did).
    signalled: list[int] = []

    def note(signum: int, frame: Any) -> None:
        signalled.append(signum)

    previous = {sig: signal.signal(sig, note) for sig in (signal.SIGINT, signal.SIGTERM)}
    stats = ReplayStats()
    node = None
    try:
        node = rclpy.create_node('bag_player', context=context)
        publishers = {name: node.create_publisher(cls, target, _qos(bag.topics[name]))
                      for name, target, cls in selection}
        targets = {name: target for name, target, _ in selection}
        clock = node.create_publisher(Clock, '/clock', 10) if options.clock else None
        if options.wait > 0.0:
            deadline = time.monotonic() + options.wait
            while time.monotonic() < deadline and not signalled and not all(
                    p.get_subscription_count() for p in publishers.values()):
                time.sleep(0.02)
        stats.unmatched = sorted(targets[n] for n, p in publishers.items()
                                 if not p.get_subscription_count())
        if options.wait > 0.0 and stats.unmatched:
            warn(f'no subscriber after {options.wait:g} s on: {", ".join(stats.unmatched)}')
        info(f'replaying {len(schedule)} messages on {len(publishers)} topics '
             f'({(schedule[-1][0] - schedule[0][0]) / NS_PER_S:.3f} s of bag time from '
             f'{options.start:g} s) at {options.rate:g}x'
             + (', with /clock' if clock else '') + (', looping' if options.loop else ''))
        wall_start = time.monotonic()

        def tick(ns: int) -> None:
            stats.clock_ticks += 1
            clock.publish(Clock(clock=Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)))

        stats.interrupted = _play(schedule, publishers, targets, clock, options, stats, tick,
                                  lambda: bool(signalled))
        stats.wall_time = time.monotonic() - wall_start
        if not stats.interrupted:
            from ..nodes.common import flush_publishers

            # let reliable subscribers take the tail: 2 s in all, a signal cuts it short
            flush_publishers(publishers.values(), 2.0, stopped=lambda: bool(signalled))
        return stats
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if node is not None:
            node.destroy_node()
        context.try_shutdown()


def _play(schedule: list[tuple[int, str, bytes]], publishers: dict[str, Any],
          targets: dict[str, str], clock: Any, options: ReplayOptions, stats: ReplayStats,
          tick: Callable[[int], None], stopped: Callable[[], bool]) -> bool:
    """The timed publishing loop: one pass, or passes until ``stopped()``.

    Returns:
        True if it ended because ``stopped()`` (checked before every message and every
        sleep, at least every 1/clock_rate s).
    """
    period = 1.0 / options.clock_rate
    first = schedule[0][0]
    while True:
        stats.loops += 1
        wall0 = time.monotonic()
        last_clock = -1
        for t, topic, data in schedule:
            due = wall0 + (t - first) / NS_PER_S / options.rate
            while (remaining := due - time.monotonic()) > 0.0:
                if stopped():
                    return True
                time.sleep(min(remaining, period))
                if clock is not None and due - time.monotonic() > 0.0:
                    # tick along the bag's time line, never past the next message
                    now = min(t, first + round((time.monotonic() - wall0) * options.rate
                                               * NS_PER_S))
                    if now > last_clock:
                        tick(now)
                        last_clock = now
            if clock is not None and t > last_clock:
                tick(t)
                last_clock = t
            if stopped():
                return True
            publishers[topic].publish(data)
            name = targets[topic]
            stats.published[name] = stats.published.get(name, 0) + 1
        if not options.loop:
            return False
