"""recorder: record topics to a rosbag2 MCAP bag, as ``ros2 bag record -s mcap`` would.

Subscribes, as publishers appear, to every topic of ``topics`` (default: all topics of the
simulated loop, resolved in the node's namespace) or to everything with ``all_topics``. Each
subscription takes the type the graph reports and adapts to the offered QoS as rosbag2 does:
reliable if every publisher offers reliable, transient-local if every publisher offers it (so
latched and late-joined history is recorded too), best effort / volatile otherwise, with a deep
local queue (``queue_depth``). The offered profiles go into the bag.

Messages are written as the bytes that arrived (``raw=True``: never re-serialised), in the
order they are taken from the queues. Times, as ``ros2 bag record`` (Jazzy) writes them:

* log time = the receive time: the node clock when the message is taken from its queue -- sim
  time under ``use_sim_time``, as rosbag2's recorder does with ``use_sim_time`` -- never
  earlier than the previous message's (the file is in log-time order, so a reader without
  the summary, e.g. after ``ros2 bag reindex`` of a killed bag, replays in the right order);
* publish time = the message's own source stamp: ``header.stamp``, or ``clock`` for
  rosgraph_msgs/Clock; the log time for a message without one (and, on wall time, for a zero
  stamp, which then means "not stamped"). rosbag2 takes the DDS source timestamp there (wall
  clock); the header stamp is the same instant in the publisher's clock -- sim time in a
  simulated run -- and is what the read tools pair messages by.

``log_time: header`` restores the old layout (log time = the source stamp; messages then go
back in time in file order whenever they arrive out of stamp order). In a lockstep run, the
receive time lags or leads a message's stamp by the recorder's backlog (up to about 1 s at
the start of a busy simulated run); the read tools pair stamped messages by their header
stamps and headerless debug topics by message index, never by log time.

SIGINT and SIGTERM stop discovery, drain what already arrived and close the bag (summary,
footer, metadata.yaml). The chunk in progress is flushed every ``flush_period`` seconds (wall
clock), so after a SIGKILL the bag is readable up to the last flush; it has no metadata.yaml,
and the read tools report it as not closed cleanly and recover it.

Parameters: output (bag folder, required), topics, all_topics, log_time, params_file (the run's
ROS params file, embedded in the bag), compression, chunk_size, flush_period,
discovery_period, queue_depth, overwrite, executor (as every executable).
"""

from __future__ import annotations

import signal
import time
from dataclasses import dataclass
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..bag.cdr import leading_stamp_ns
from ..bag.record import (DEFAULT_CHUNK_SIZE, DEFAULT_FLUSH_PERIOD, LOOP_TOPICS, BagWriter,
                          qos_dict, run_custom_data)
from ..bag.schema import jazzy_typestore, message_class, message_definition
from ..core.errors import BagError, LoomAvoidError
from .common import check_stop, describe, make_executor, run_node, to_nanoseconds

__all__ = ['RecorderNode', 'main']

_NAMES = {
    'history': {HistoryPolicy.KEEP_LAST: 'keep_last', HistoryPolicy.KEEP_ALL: 'keep_all',
                HistoryPolicy.SYSTEM_DEFAULT: 'system_default'},
    'reliability': {ReliabilityPolicy.RELIABLE: 'reliable',
                    ReliabilityPolicy.BEST_EFFORT: 'best_effort',
                    ReliabilityPolicy.SYSTEM_DEFAULT: 'system_default'},
    'durability': {DurabilityPolicy.TRANSIENT_LOCAL: 'transient_local',
                   DurabilityPolicy.VOLATILE: 'volatile',
                   DurabilityPolicy.SYSTEM_DEFAULT: 'system_default'},
}


def _offered(profile: QoSProfile) -> dict[str, Any]:
    """A discovered publisher's QoS as rosbag2 v9 writes it."""
    def name(kind: str, value: Any) -> str:
        return _NAMES[kind].get(value, 'unknown')

    return qos_dict(history=name('history', profile.history), depth=int(profile.depth),
                    reliability=name('reliability', profile.reliability),
                    durability=name('durability', profile.durability),
                    deadline_ns=profile.deadline.nanoseconds,
                    lifespan_ns=profile.lifespan.nanoseconds,
                    liveliness=str(profile.liveliness.name).lower(),
                    liveliness_lease_ns=profile.liveliness_lease_duration.nanoseconds,
                    avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


@dataclass
class _Recorded:
    channel: int
    msgtype: str
    stamp_field: str | None  # 'leading' (first field) | 'header' (elsewhere) | None
    count: int = 0


class RecorderNode(Node):
    """Records topics to a bag; :func:`main` runs it until SIGINT/SIGTERM."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        p = self.declare_parameter
        output = p('output', '', describe('bag folder to create (required)',
                                          read_only=True)).value
        topics = p('topics', list(LOOP_TOPICS), describe(
            'topics to record (relative names resolve in this namespace)',
            read_only=True)).value
        self._all = p('all_topics', False, describe('record every topic that appears',
                                                    read_only=True)).value
        self._log_time = p('log_time', 'receive', describe(
            "log time: receive (the node clock, as rosbag2) | header (the message's stamp; "
            'node clock if it has none)', read_only=True)).value
        params_file = p('params_file', '', describe(
            "the run's ROS params file, embedded in the bag (custom_data)",
            read_only=True)).value
        compression = p('compression', 'zstd', describe('chunk compression: zstd | lz4 | none',
                                                        read_only=True)).value
        chunk_size = p('chunk_size', DEFAULT_CHUNK_SIZE, describe(
            'largest uncompressed chunk [bytes]', low=1024, high=2**30, integer=True,
            read_only=True)).value
        flush_period = p('flush_period', DEFAULT_FLUSH_PERIOD, describe(
            'finish the chunk in progress at least this often [s, wall clock]; a SIGKILL loses '
            'at most this much', low=0.01, high=3600.0, read_only=True)).value
        discovery = p('discovery_period', 0.05, describe(
            'how often to look for new topics [s, wall clock]', low=0.01, high=60.0,
            read_only=True)).value
        self._depth = p('queue_depth', 1000, describe(
            'local queue of each subscription [messages]', low=1, high=100000, integer=True,
            read_only=True)).value
        overwrite = p('overwrite', False, describe(
            'replace an existing bag folder (only one that holds nothing but a bag)',
            read_only=True)).value
        if not output:
            raise LoomAvoidError('parameter output: the bag folder to create is required')
        if self._log_time not in ('header', 'receive'):
            raise LoomAvoidError(f'parameter log_time: {self._log_time!r} is not header or '
                                 'receive')
        try:
            self._writer = BagWriter(output, compression=compression, chunk_size=chunk_size,
                                     custom_data=run_custom_data(params_file or None),
                                     overwrite=overwrite)
        except BagError as exc:
            raise LoomAvoidError(str(exc)) from None
        self._wanted = {self.resolve_topic_name(t) for t in topics}
        self._recorded: dict[str, _Recorded] = {}
        self._skipped: set[str] = set()
        self._store = jazzy_typestore()
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._last_receive_ns = 0
        self.received = 0
        self.exit_status = 0
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery_timer = self.create_timer(discovery, self._discover, clock=steady)
        self._flush_timer = self.create_timer(flush_period, self._flush, clock=steady)
        self.get_logger().info(f'recording to {self._writer.path} '
                               f'({"all topics" if self._all else f"{len(self._wanted)} topics"},'
                               f' log time: {self._log_time})')
        self._discover()

    # discovery -------------------------------------------------------------------------------

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or topic in self._skipped:
                continue
            if not (self._all or topic in self._wanted):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: the offered QoS is not known yet
            if len(set(types)) != 1:
                self._skip(topic, f'several types on one topic ({", ".join(types)})')
                continue
            self._subscribe(topic, types[0], [i.qos_profile for i in infos])

    def _skip(self, topic: str, why: str) -> None:
        self._skipped.add(topic)
        self.get_logger().warn(f'not recording {topic}: {why}')

    def _subscribe(self, topic: str, msgtype: str, offered: list[QoSProfile]) -> None:
        cls = message_class(msgtype)
        if cls is None:
            self._skip(topic, f'message type {msgtype} is not installed')
            return
        try:
            definition = message_definition(msgtype)
        except BagError as exc:
            self._skip(topic, str(exc))
            return
        fields = cls.get_fields_and_field_types()
        # a Header first (the convention) or Clock: the stamp leads the CDR body
        first = next(iter(fields.values()), None)
        stamp_field = ('leading' if first == 'std_msgs/Header'
                       or msgtype == 'rosgraph_msgs/msg/Clock'
                       else 'header' if fields.get('header') == 'std_msgs/Header' else None)
        reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
        latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self._depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                        else DurabilityPolicy.VOLATILE))
        channel = self._writer.add_topic(topic, msgtype, [_offered(q) for q in offered],
                                         definition=definition)
        entry = _Recorded(channel, msgtype, stamp_field)
        self._recorded[topic] = entry
        self.create_subscription(cls, topic, lambda raw, e=entry: self._on_message(e, raw), qos,
                                 raw=True)
        self.get_logger().info(
            f'recording {topic} ({msgtype}, {"reliable" if reliable else "best effort"}, '
            f'{"transient local" if latched else "volatile"})')

    # messages --------------------------------------------------------------------------------

    def _source_stamp_ns(self, entry: _Recorded, raw: bytes) -> int | None:
        """The message's own stamp [ns] (header.stamp or Clock.clock), None if it has none."""
        if entry.stamp_field is None:
            return None
        if entry.stamp_field == 'leading':  # read in place: a slow recorder loses messages
            ns = leading_stamp_ns(raw)
        else:
            try:
                ns = to_nanoseconds(self._store.deserialize_cdr(raw, entry.msgtype).header.stamp)
            except Exception:  # noqa: BLE001 - rosbags raises many types on malformed bytes
                ns = None
        if ns is None:
            return None  # recorded as it came, at the node clock
        return ns if ns > 0 or self._sim_time else None  # t = 0 is a real time in simulation

    def _receive_ns(self) -> int:
        """The node clock [ns], never below the previous receive time (log-time order)."""
        now = max(self.get_clock().now().nanoseconds, self._last_receive_ns)
        self._last_receive_ns = now
        return now

    def _on_message(self, entry: _Recorded, raw: bytes) -> None:
        if self._writer.closed:
            return
        try:
            stamp = self._source_stamp_ns(entry, raw)
            if self._log_time == 'header' and stamp is not None:
                log_time = max(stamp, 0)
            else:
                log_time = self._receive_ns()
            self._writer.write(entry.channel, log_time, raw,
                               publish_time_ns=stamp if stamp is not None else log_time)
        except (BagError, OSError, ValueError) as exc:
            self.exit_status = 1
            self.get_logger().error(f'cannot write to {self._writer.path}: {exc}; stopping')
            raise KeyboardInterrupt from None  # stop the spin; the bag is closed on the way out
        entry.count += 1
        self.received += 1

    def _flush(self) -> None:
        if self._writer.unflushed and not self._writer.closed:
            try:
                self._writer.flush()
            except OSError as exc:
                self.exit_status = 1
                self.get_logger().error(f'cannot write to {self._writer.path}: {exc}')
                raise KeyboardInterrupt from None

    # shutdown --------------------------------------------------------------------------------

    def drain(self, executor: Executor, idle: float = 0.2,
              limit: float = 3.0) -> None:
        """Take what already arrived: spin until idle for ``idle`` s (``limit`` s at most)."""
        self._discovery_timer.cancel()
        self._flush_timer.cancel()
        deadline = time.monotonic() + limit
        while time.monotonic() < deadline:
            before = self.received
            executor.spin_once(timeout_sec=idle)
            if self.received == before:
                return

    def close(self) -> None:
        """Close the bag (idempotent) and log what it holds."""
        if self._writer.closed:
            return
        path = self._writer.close()
        counts = self._writer.topic_counts()
        self.get_logger().info(f'closed {path}: {self._writer.message_count} messages on '
                               f'{len(counts)} topics')

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close()
        super().destroy_node()


def _spin(node: RecorderNode) -> None:
    """Spin with a timeout (so signals are seen at once); on a stop, drain and close.

    The executor is the process-wide ``executor`` parameter's (:func:`.common.make_executor`):
    with a few dozen topics, ``events`` takes about half the recorder's CPU, which the
    single-threaded executor spends rebuilding its wait set of every subscription and its QoS
    events for each message.
    """
    executor = make_executor(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=0.1)
            check_stop()
    except KeyboardInterrupt:
        pass
    finally:
        # A second signal must not abort the close half-way.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if node.exit_status == 0 and node.context.ok():
            node.drain(executor)
        node.close()
        executor.remove_node(node)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run loom_avoid_ros recorder``."""
    return run_node(RecorderNode, args, spin=_spin)


if __name__ == '__main__':
    raise SystemExit(main())
