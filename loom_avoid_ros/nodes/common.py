"""Shared edge code of the nodes: message conversion, QoS, parameters and the ``main`` idiom."""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import TimeReference

from ..core.angles import yaw_from_quaternion
from ..core.errors import LoomAvoidError
from ..core.node_params import ParamSpec
from ..core.pairing import PoseSample

__all__ = ['TrackerSample', 'TRACKER_TYPES', 'tracker_from_msg', 'to_seconds', 'to_stamp',
           'to_nanoseconds', 'time_reference', 'require_choice',
           'sensor_qos', 'reliable_qos', 'latched_qos', 'describe', 'build_node', 'run_node',
           'ThrottledCounter', 'spin_interruptibly', 'EXECUTORS', 'declare_executor',
           'make_executor', 'stop_requested', 'check_stop', 'declare_table',
           'unrecorded_topics', 'LOCKSTEP_DEPTH', 'EXIT_FLUSH', 'flush_publishers',
           'stop_requested_twice']

TRACKER_TYPES = {
    'odometry': Odometry,
    'pose': PoseStamped,
    'pose_with_covariance': PoseWithCovarianceStamped,
}
"""Tracker input types by parameter value (the drivers in the README publish these)."""


def to_seconds(stamp: Time) -> float:
    """builtin_interfaces/Time to seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def to_nanoseconds(stamp: Any) -> int:
    """A builtin_interfaces/Time (or any object with sec, nanosec) as integer nanoseconds.

    Exact, unlike :func:`to_seconds`: use it to match stamps.
    """
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def require_choice(name: str, value: str, allowed: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``allowed``.

    Raises:
        LoomAvoidError: It is not; the message names the parameter and the choices.
    """
    allowed = tuple(allowed)
    if value not in allowed:
        raise LoomAvoidError(f'parameter {name}: {value!r} is not one of {", ".join(allowed)}')
    return value


def to_stamp(seconds: float) -> Time:
    """Seconds to builtin_interfaces/Time (rounded to the nanosecond)."""
    ns = round(seconds * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def time_reference(stamp: float, frame_id: str, time_ref: float | None, source: str
                   ) -> TimeReference:
    """A sensor_msgs/TimeReference stamped ``stamp`` [s] that refers to ``time_ref`` [s].

    ``time_ref`` None (nothing to refer to) is ``sec = -1`` (0 is a valid sim time).
    """
    msg = TimeReference()
    msg.header.stamp = to_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.time_ref = to_stamp(time_ref) if time_ref is not None else Time(sec=-1)
    msg.source = source
    return msg


def sensor_qos(depth: int = 10) -> QoSProfile:
    """Best-effort, volatile: receives from both reliable and best-effort tracker drivers."""
    profile = QoSProfile(depth=depth)
    profile.reliability = qos_profile_sensor_data.reliability
    profile.history = HistoryPolicy.KEEP_LAST
    return profile


def reliable_qos(depth: int = 10) -> QoSProfile:
    """Reliable, volatile, keep-last ``depth``."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


LOCKSTEP_DEPTH = 1000
"""History of a lockstep node's outputs [messages]: what a reader that fell behind (a recorder
on a loaded machine, its transport's queue full) can still have re-sent while the loop runs on
at tens of steps per wall second; 100 lost a CI bag's middle steps."""
EXIT_FLUSH = 4.0
"""How long a lockstep node waits at exit for its readers to acknowledge what it published [s]:
a reliable writer re-sends on its heartbeat (Fast DDS: every 3 s), and a writer destroyed
before that loses what a slow reader has not taken yet (a bag's last steps)."""


def flush_publishers(publishers: Iterable[Any], budget: float,
                     stopped: Callable[[], bool] = lambda: False) -> bool:
    """Wait up to ``budget`` s in all until every reader acknowledged what ``publishers`` sent.

    Args:
        publishers: rclpy publishers (e.g. ``node.publishers``).
        budget: The whole wait [s].
        stopped: Checked before each publisher's wait; True ends the wait.

    Returns:
        True if all were acknowledged in time (best-effort publishers count as acknowledged).
    """
    from rclpy.duration import Duration

    deadline = time.monotonic() + budget
    for publisher in list(publishers):
        left = deadline - time.monotonic()
        if left <= 0.0 or stopped():
            return False
        try:
            if not publisher.wait_for_all_acked(Duration(seconds=left)):
                return False
        except Exception:  # noqa: BLE001 - a publisher torn down on the way out
            return False
    return True


def latched_qos(depth: int = 1) -> QoSProfile:
    """Reliable, transient-local: the last ``depth`` messages reach late joiners too."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass(frozen=True)
class TrackerSample(PoseSample):
    """A tracker pose converted at the edge: a core :class:`PoseSample` plus the forward speed.

    Attributes:
        speed: Forward speed [m/s] (Odometry twist.linear.x), None without twist.
    """

    speed: float | None = None


def tracker_from_msg(msg: Any) -> TrackerSample:
    """Convert PoseStamped, PoseWithCovarianceStamped or Odometry to a :class:`TrackerSample`.

    Raises:
        LoomAvoidError: Non-finite values or a zero-norm quaternion.
    """
    pose = msg.pose.pose if isinstance(msg, (Odometry, PoseWithCovarianceStamped)) else msg.pose
    p, q = pose.position, pose.orientation
    if not (math.isfinite(p.x) and math.isfinite(p.y)):
        raise LoomAvoidError(f'non-finite position ({p.x}, {p.y})')
    yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
    stamp = to_seconds(msg.header.stamp)
    if not isinstance(msg, Odometry):
        return TrackerSample(stamp, msg.header.frame_id, p.x, p.y, yaw)
    # Odometry's twist is in the child (body) frame: rotate it into the world frame.
    lin = msg.twist.twist.linear
    if not (math.isfinite(lin.x) and math.isfinite(lin.y)):
        raise LoomAvoidError(f'non-finite twist ({lin.x}, {lin.y})')
    c, s = math.cos(yaw), math.sin(yaw)
    return TrackerSample(stamp, msg.header.frame_id, p.x, p.y, yaw,
                         c * lin.x - s * lin.y, s * lin.x + c * lin.y, lin.x)


def describe(description: str, *, low: float | None = None, high: float | None = None,
             integer: bool = False, read_only: bool = False,
             constraints: str = '') -> ParameterDescriptor:
    """A ParameterDescriptor with an optional inclusive range."""
    d = ParameterDescriptor(description=description, read_only=read_only,
                            additional_constraints=constraints)
    if low is not None and high is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                         to_value=float(high), step=0.0)]
    return d



def declare_table(node: Node, table: Iterable[ParamSpec]) -> dict[str, Any]:
    """Declare every parameter of a core table (with its descriptor); return name -> value.

    Raises:
        LoomAvoidError: A string parameter is not one of its choices.
    """
    values = {}
    for spec in table:
        value = node.declare_parameter(spec.name, spec.default, describe(
            spec.description, low=spec.low, high=spec.high, integer=spec.integer,
            read_only=spec.read_only)).value
        if spec.choices:
            require_choice(spec.name, value, spec.choices)
        values[spec.name] = value
    return values


class ThrottledCounter:
    """Counts rejected inputs by reason and logs each reason at most every ``period`` seconds.

    The throttle is kept here per reason: rclpy's own ``throttle_duration_sec`` is per call
    site, and every reason goes through the one call below.
    """

    def __init__(self, node: Node, period: float = 5.0) -> None:
        self._node = node
        self._period = period
        self._logged: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def reject(self, reason: str, detail: str = '') -> None:
        """Count one rejected input and log it, throttled per reason (wall clock)."""
        self.counts[reason] = self.counts.get(reason, 0) + 1
        now = time.monotonic()
        if now - self._logged.get(reason, -math.inf) >= self._period:
            self._logged[reason] = now
            self._node.get_logger().warn(
                f'rejected input ({reason}): {detail} [{self.counts[reason]} so far]')

    @property
    def total(self) -> int:
        """All rejections so far."""
        return sum(self.counts.values())


EXECUTORS = ('single_threaded', 'events')
"""Values of the ``executor`` parameter every executable declares (see :func:`run_node`)."""


def declare_executor(node: Node) -> str:
    """Declare the process-wide ``executor`` parameter on ``node``; return its value.

    Raises:
        LoomAvoidError: An unknown executor name.
    """
    kind = node.declare_parameter('executor', 'single_threaded', describe(
        "executor of this process: single_threaded (rclpy's default) or events (rclpy's "
        'experimental EventsExecutor: about twice the message throughput; always spun with a '
        'timeout here, as it can hang in spin() without one)', read_only=True)).value
    return require_choice('executor', kind, EXECUTORS)


def make_executor(node: Node) -> Executor:
    """The executor chosen by ``node``'s ``executor`` parameter, with ``node`` added."""
    kind = (node.get_parameter('executor').value if node.has_parameter('executor')
            else 'single_threaded')
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor(context=node.context)
    else:
        executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    return executor


_STOP = threading.Event()
_SIGNALS = [0]  # how many stop signals arrived


def unrecorded_topics(node: Node, recorder: str, topics: Iterable[str]) -> list[str]:
    """``topics`` (full names) with a publisher but no subscription of node ``recorder``.

    ``recorder`` is a node name in ``node``'s namespace; the result is sorted.

    A recorder finds topics by polling the graph, so a loop that starts before it has
    subscribed loses the first messages of a late topic (beyond a latched history).
    """
    wanted = set(topics)
    published = {name for name, _ in node.get_topic_names_and_types()
                 if name in wanted and node.count_publishers(name) > 0}
    return sorted(name for name in published if not any(
        info.node_name == recorder and info.node_namespace == node.get_namespace()
        for info in node.get_subscriptions_info_by_topic(name)))


def stop_requested_twice() -> bool:
    """Whether a second SIGINT or SIGTERM arrived (it cuts the exit flush short)."""
    return _SIGNALS[0] >= 2


def stop_requested() -> bool:
    """Whether SIGINT or SIGTERM arrived (see :func:`run_node`)."""
    return _STOP.is_set()


def check_stop() -> None:
    """Raise KeyboardInterrupt, in plain Python code, once a stop has been requested."""
    if _STOP.is_set():
        raise KeyboardInterrupt


def spin_interruptibly(node: Node, period: float = 0.1) -> None:
    """Spin ``node`` like rclpy.spin, waking every ``period`` s to check for a stop request.

    The signal handler of :func:`run_node` only sets a flag: raising from it could land inside
    rclpy's C++ message conversion and turn into an unrelated RuntimeError.
    """
    executor = make_executor(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=period)
            check_stop()
    finally:
        executor.remove_node(node)


def build_node(node_class: type[Node]) -> Node:
    """Construct ``node_class()``; if its constructor raises, destroy what it had created.

    A constructor that fails on a bad parameter has already created the DDS participant (in
    rclpy's ``Node.__init__``). Left to the garbage collector at interpreter exit, its handles are
    torn down after ``rclpy.shutdown`` from a finalising interpreter, which can hang the process
    (a CI run timed out after the FATAL line); so it is destroyed here, while rclpy is alive.
    """
    node = node_class.__new__(node_class)
    try:
        node.__init__()
    except BaseException:
        for destroy in (node.destroy_node, lambda: Node.destroy_node(node)):
            try:
                destroy()  # the subclass's clean-up first; it may need what was not built
                break
            except Exception:  # noqa: BLE001 - Node.__init__ itself failed: nothing to destroy
                continue
        raise
    return node


def run_node(factory: type[Node], args: Iterable[str] | None = None,
             spin: Callable[[Node], None] = spin_interruptibly) -> int:
    """The Jazzy ``main`` idiom: init, spin, catch interrupts, destroy, try_shutdown.

    rclpy's own signal handlers are replaced: SIGINT and SIGTERM set a flag that the spin loop
    turns into KeyboardInterrupt while the context is still valid, so a node's
    ``on_shutdown()`` (if any) can still publish (e.g. a final zero velocity) before it is
    destroyed. A custom ``spin`` must call :func:`check_stop` between its waits.

    Args:
        factory: The node class, constructed without arguments after rclpy.init (a
            constructor that raises has what it created destroyed: :func:`build_node`).
        args: Command line (``--ros-args ...``); default sys.argv.
        spin: What runs the node; a simulator passes its own driver loop.

    Returns:
        The process exit status (0 on a clean stop, 1 on a start-up error, or the node's
        ``exit_status``).
    """
    rclpy.init(args=list(args) if args is not None else sys.argv,
               signal_handler_options=SignalHandlerOptions.NO)

    def interrupt(signum: int, frame: Any) -> None:
        _SIGNALS[0] += 1
        _STOP.set()

    signal.signal(signal.SIGINT, interrupt)
    signal.signal(signal.SIGTERM, interrupt)
    node = None
    status = 0
    try:
        node = build_node(factory)
        declare_executor(node)
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (LoomAvoidError, ParameterException) as exc:
        # bad parameters at start-up (ours, or rclpy's range/type checks): one line, exit 1
        rclpy.logging.get_logger('loom_avoid_ros').fatal(f'{type(exc).__name__}: {exc}')
        status = 1
    finally:
        if node is not None:
            finish = getattr(node, 'on_shutdown', None)
            if finish is not None and rclpy.ok():
                finish()
            status = max(status, getattr(node, 'exit_status', 0))
            budget = getattr(node, 'exit_flush', 0.0)   # lockstep nodes: EXIT_FLUSH
            if budget > 0.0 and rclpy.ok() and not flush_publishers(
                    node.publishers, budget, stopped=stop_requested_twice):
                node.get_logger().warn(f'not every reader acknowledged the last messages '
                                       f'within {budget:g} s (a recorder may lack them)')
            node.destroy_node()
        rclpy.try_shutdown()
    return status
