"""Writing rosbag2 bags (MCAP storage, metadata version 9), and the recorder node's defaults.

:class:`BagWriter` writes what Jazzy's ``ros2 bag record -s mcap`` writes: a folder ``NAME/``
with ``NAME_0.mcap`` (profile ``ros2``; per type a ``ros2msg`` schema; per topic a ``cdr``
channel whose metadata holds ``offered_qos_profiles`` and ``topic_type_hash``; a ``rosbag2``
metadata record with the serialised bag information, written when the bag opens and again when
it closes, as rosbag2's MCAP plugin does) and, when it is closed, ``metadata.yaml``. Messages
are written as the serialised bytes they arrived as (never re-serialised), with the log time
(rosbag2: the receive time) and publish time (rosbag2: the source time stamp) the caller chose.

The record at open holds the bag information known then -- no messages yet, but
``custom_data`` and ``ros_distro`` -- so a killed recording still carries them: ``ros2 bag
reindex`` rebuilds metadata.yaml from the last ``rosbag2`` record it finds, and the read tools
fall back on it too.

Crash safety: the MCAP writer keeps the chunk in progress in memory. :meth:`BagWriter.flush`
(the recorder calls it every ``flush_period``) finishes that chunk and hands it to the OS, so
after a SIGKILL the ``.mcap`` is readable up to the last flushed chunk; ``metadata.yaml`` is only
written by :meth:`BagWriter.close`, so its absence marks a bag that was not closed cleanly
(:mod:`.read` then recovers what is there). The OS buffers survive a killed process; only a
power cut needs fsync, which the writer does not do.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from .. import __version__
from ..core.errors import BagError
from .schema import message_definition

__all__ = ['LOOP_TOPICS', 'PARAMS_KEY', 'SCENARIO_KEY', 'VERSION_KEY', 'METADATA_RECORD',
           'ROSBAG2_RECORD',
           'DEFAULT_CHUNK_SIZE', 'DEFAULT_FLUSH_PERIOD', 'BagWriter', 'qos_dict',
           'recorder_arguments', 'run_custom_data']

LOOP_TOPICS: dict[str, str] = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    'robot/pose': 'nav_msgs/msg/Odometry',
    'obstacle/pose': 'nav_msgs/msg/Odometry',
    'odom': 'nav_msgs/msg/Odometry',
    'ground_truth/range': 'sensor_msgs/msg/Range',
    'ground_truth/collision': 'std_msgs/msg/Bool',
    'perception': 'geometry_msgs/msg/Vector3Stamped',
    'perception/los': 'std_msgs/msg/Float64',
    'perception/los_rate': 'std_msgs/msg/Float64',
    'perception/loom': 'std_msgs/msg/Float64',
    'perception/frame': 'sensor_msgs/msg/TimeReference',
    'perception/multi': 'sensor_msgs/msg/JointState',
    'ground_truth/ranges': 'sensor_msgs/msg/JointState',
    'cmd_vel': 'geometry_msgs/msg/TwistStamped',
    'avoidance/u_ca': 'std_msgs/msg/Float64',
    'avoidance/u_tr': 'std_msgs/msg/Float64',
    'avoidance/engaged': 'std_msgs/msg/Bool',
    'avoidance/target': 'geometry_msgs/msg/PointStamped',
    'avoidance/debug': 'std_msgs/msg/Float64MultiArray',
    'avoidance/state': 'std_msgs/msg/String',
}
"""The simulated loop's topics (relative names resolve in the recorder's namespace) and the types
the loop publishes on them. The recorder records the types it discovers, so a robot whose
trackers publish PoseStamped on ``robot/pose`` is recorded as such. With several obstacles the
demo adds their tracker topics (``obstacles/<name>/pose``, see
:func:`~loom_avoid_ros.launcher.multi_obstacle_topics`)."""

PARAMS_KEY = 'loom_avoid_ros.params'
"""custom_data key: the run's ROS params file (YAML text, one section per node)."""
SCENARIO_KEY = 'loom_avoid_ros.scenario'
"""custom_data key: the scenario file the sim ran (YAML text), when the params name one."""
VERSION_KEY = 'loom_avoid_ros.version'
"""custom_data key: the package version that recorded the bag."""
METADATA_RECORD = 'loom_avoid_ros'
"""Name of the MCAP metadata record that repeats the custom data at the start of the file."""
ROSBAG2_RECORD = 'rosbag2'
"""Name of rosbag2's MCAP metadata record (key ``serialized_metadata``: the bag information)."""

DEFAULT_CHUNK_SIZE = 512 * 1024
"""Largest uncompressed chunk [bytes] before the writer finishes it."""
DEFAULT_FLUSH_PERIOD = 1.0
"""The recorder finishes the chunk in progress at least this often [s, wall clock]."""

_INFINITE_NS = 2**63 - 1


def qos_dict(*, history: str = 'unknown', depth: int = 0, reliability: str = 'reliable',
             durability: str = 'volatile', deadline_ns: int = _INFINITE_NS,
             lifespan_ns: int = _INFINITE_NS, liveliness: str = 'automatic',
             liveliness_lease_ns: int = _INFINITE_NS,
             avoid_ros_namespace_conventions: bool = False) -> dict[str, Any]:
    """One offered QoS profile as rosbag2 v9 writes it (names in lower case, times sec/nsec).

    Discovery does not carry a publisher's history and depth, so a recorder reports them as
    ``unknown`` and 0, as ``ros2 bag record`` does. An infinite duration (2^63 - 1 ns) comes out
    as sec 9223372036, nsec 854775807, as in Jazzy's bags.
    """
    def duration(ns: int) -> dict[str, int]:
        ns = min(int(ns), _INFINITE_NS)
        return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}

    return {'history': history, 'depth': int(depth), 'reliability': reliability,
            'durability': durability, 'deadline': duration(deadline_ns),
            'lifespan': duration(lifespan_ns), 'liveliness': liveliness,
            'liveliness_lease_duration': duration(liveliness_lease_ns),
            'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions)}


def _dump(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False)


def run_custom_data(params_file: str | Path | None) -> dict[str, str]:
    """custom_data describing a run: the package version, the params file and its scenario.

    The scenario is the ``sim`` section's ``scenario`` entry when it names a readable file.

    Raises:
        BagError: ``params_file`` is given but cannot be read.
    """
    data = {VERSION_KEY: __version__}
    if not params_file:
        return data
    path = Path(params_file)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise BagError(f'{path}: cannot read the run parameters: {exc.strerror or exc}') from None
    data[PARAMS_KEY] = text
    try:
        parsed = yaml.safe_load(text)
    except yaml.YAMLError:
        return data
    scenario = None
    if isinstance(parsed, Mapping):
        sim = parsed.get('sim')
        if isinstance(sim, Mapping) and isinstance(sim.get('ros__parameters'), Mapping):
            scenario = sim['ros__parameters'].get('scenario')
    if isinstance(scenario, str) and scenario:
        try:
            data[SCENARIO_KEY] = Path(scenario).read_text(encoding='utf-8')
        except OSError:
            pass  # a shipped scenario name, or a file that moved: the params are what counts
    return data


@dataclass
class _Channel:
    topic: str
    msgtype: str
    serialization_format: str
    offered_qos: list[dict[str, Any]]
    type_hash: str
    count: int = 0


def _remove_old_bag(path: Path) -> None:
    """Delete a previous bag folder, refusing anything that does not look like one."""
    if not path.is_dir():
        raise BagError(f'{path}: exists and is not a folder; not overwriting it')
    entries = list(path.iterdir())
    foreign = [p.name for p in entries
               if not (p.is_file() and (p.name == 'metadata.yaml' or p.suffix == '.mcap'
                                        or p.name.endswith('.tmp')))]
    if foreign:
        raise BagError(f'{path}: exists and holds more than a bag ({", ".join(sorted(foreign))});'
                       ' not overwriting it')
    for entry in entries:
        entry.unlink()
    path.rmdir()


class BagWriter:
    """Writes one rosbag2 bag (MCAP storage, metadata version 9).

    Args:
        path: The bag folder to create (must not exist, unless ``overwrite``).
        compression: Chunk compression: ``zstd``, ``lz4`` or ``none``. rosbag2 reads all
            three (compression inside MCAP chunks is not rosbag2 "compression", so
            metadata.yaml says none).
        chunk_size: Largest uncompressed chunk [bytes].
        custom_data: String pairs for metadata.yaml ``custom_data``; also written at once as
            the MCAP metadata record :data:`METADATA_RECORD`, so a killed recording keeps them.
        overwrite: Replace an existing bag folder (only one that holds nothing but a bag).

    Raises:
        BagError: The folder exists, cannot be created, or an option is invalid.
    """

    def __init__(self, path: str | Path, *, compression: str = 'zstd',
                 chunk_size: int = DEFAULT_CHUNK_SIZE,
                 custom_data: Mapping[str, str] | None = None, overwrite: bool = False) -> None:
        from mcap.writer import CompressionType, Writer

        kinds = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                 'none': CompressionType.NONE}
        if compression not in kinds:
            raise BagError(f'compression {compression!r} is not one of {", ".join(kinds)}')
        if not (isinstance(chunk_size, int) and chunk_size > 0):
            raise BagError(f'chunk_size must be a positive number of bytes, got {chunk_size!r}')
        self.path = Path(path)
        if self.path.exists():
            if not overwrite:
                raise BagError(f'{self.path}: exists already; a bag is never overwritten '
                               '(remove it, or choose another output)')
            _remove_old_bag(self.path)
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            raise BagError(f'{self.path}: cannot create the bag folder: '
                           f'{exc.strerror or exc}') from None
        self.file_name = f'{self.path.name}_0.mcap'
        self.mcap_path = self.path / self.file_name
        self._stream = open(self.mcap_path, 'xb')  # noqa: SIM115 - closed in close()
        self._mcap = Writer(self._stream, chunk_size=chunk_size, compression=kinds[compression],
                            enable_crcs=True)
        self._mcap.start(profile='ros2', library=f'loom_avoid_ros {__version__} (mcap-python)')
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, _Channel] = {}
        self._topics: dict[str, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.message_count = 0
        self.last_log_ns: int | None = None
        self.backwards = 0
        self._unflushed = 0
        self.closed = False
        if self.custom_data:
            self._mcap.add_metadata(METADATA_RECORD, self.custom_data)
        # rosbag2 writes its record at open too (mcap_storage): custom_data survives a kill
        self._mcap.add_metadata(ROSBAG2_RECORD, {'serialized_metadata': _dump(
            self.bag_information())})
        self.flush()

    # writing ---------------------------------------------------------------------------------

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Mapping[str, Any]] = (),
                  *, definition: tuple[str, str] | None = None,
                  serialization_format: str = 'cdr') -> int:
        """Register a topic; returns its channel id for :meth:`write`.

        Args:
            topic: Fully qualified topic name.
            msgtype: ``pkg/msg/Name``.
            offered_qos: The publishers' offered profiles (:func:`qos_dict`).
            definition: (ros2msg text, RIHS01 hash); default: from the Jazzy typestore.
            serialization_format: Always ``cdr`` on ROS 2.

        Raises:
            BagError: Topic already added, closed bag, or a type without a known definition.
        """
        if self.closed:
            raise BagError(f'{self.path}: bag is closed')
        if topic in self._topics:
            raise BagError(f'{self.path}: topic {topic} was added already')
        text, type_hash = definition if definition is not None else message_definition(msgtype)
        schema = self._schemas.get(msgtype)
        if schema is None:
            schema = self._mcap.register_schema(msgtype, 'ros2msg', text.encode('utf-8'))
            self._schemas[msgtype] = schema
        profiles = [dict(p) for p in offered_qos]
        channel = self._mcap.register_channel(topic, serialization_format, schema, {
            'offered_qos_profiles': _dump(profiles).rstrip('\n'),
            'topic_type_hash': type_hash})
        self._channels[channel] = _Channel(topic, msgtype, serialization_format, profiles,
                                           type_hash)
        self._topics[topic] = channel
        return channel

    def write(self, channel: int, log_time_ns: int, data: bytes,
              publish_time_ns: int | None = None) -> None:
        """Append one serialised message (the bytes as received).

        Args:
            channel: From :meth:`add_topic`.
            log_time_ns: Log time [ns]; rosbag2 logs the receive time. Write in log-time
                order: a reader without the summary (a killed bag, ``ros2 bag reindex``)
                replays in file order. Earlier than the previous one is written as given and
                counted in :attr:`backwards`.
            data: The serialised message.
            publish_time_ns: Publish time [ns] (rosbag2: the source time stamp); default:
                the log time.
        """
        if self.closed:
            raise BagError(f'{self.path}: bag is closed')
        info = self._channels.get(channel)
        if info is None:
            raise BagError(f'{self.path}: no channel {channel}')
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise BagError(f'{self.path}: negative log time {log_time_ns} ns on {info.topic}')
        publish = log_time_ns if publish_time_ns is None else max(int(publish_time_ns), 0)
        if self.last_log_ns is not None and log_time_ns < self.last_log_ns:
            self.backwards += 1
        self.last_log_ns = log_time_ns
        self._mcap.add_message(channel, log_time_ns, bytes(data), publish, info.count)
        info.count += 1
        self.message_count += 1
        self._unflushed += 1
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)

    def flush(self) -> None:
        """Finish the chunk in progress and hand everything to the OS (not fsync)."""
        if self.closed:
            return
        self._mcap.flush()
        self._unflushed = 0

    @property
    def unflushed(self) -> int:
        """Messages written since the last :meth:`flush` (lost if the process is killed)."""
        return self._unflushed

    def topic_counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return {c.topic: c.count for c in self._channels.values()}

    # closing ---------------------------------------------------------------------------------

    def bag_information(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping, in the order Jazzy writes it."""
        start = self.start_ns or 0
        duration = (self.end_ns - start) if self.end_ns is not None else 0
        return {
            'version': 9,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': self.message_count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': c.topic, 'type': c.msgtype,
                                    'serialization_format': c.serialization_format,
                                    'offered_qos_profiles': c.offered_qos,
                                    'type_description_hash': c.type_hash},
                 'message_count': c.count}
                for c in self._channels.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.file_name],
            'files': [{'path': self.file_name,
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration},
                       'message_count': self.message_count}],
            'custom_data': dict(self.custom_data) or None,
            'ros_distro': os.environ.get('ROS_DISTRO') or 'jazzy',
        }

    def close(self) -> Path:
        """Write the summary, the footer and metadata.yaml; returns the bag folder."""
        if self.closed:
            return self.path
        info = self.bag_information()
        self._mcap.add_metadata(ROSBAG2_RECORD, {'serialized_metadata': _dump(info)})
        self._mcap.finish()
        self._stream.close()
        self.closed = True
        meta = self.path / 'metadata.yaml'
        tmp = meta.with_name('metadata.yaml.tmp')
        tmp.write_text(_dump({'rosbag2_bagfile_information': info}), encoding='utf-8')
        tmp.replace(meta)
        return self.path

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def recorder_arguments(bag_dir: str | Path, *, params_file: str | Path | None = None,
                       topics: Sequence[str] | None = None, use_sim_time: bool = True,
                       overwrite: bool = True, executor: str | None = None) -> list[str]:
    """Command-line arguments of the recorder node for a run recorded into ``bag_dir``.

    Args:
        bag_dir: The bag folder to create.
        params_file: The run's ROS params file to embed in the bag; default: ``params.yaml``
            next to the bag folder (the demo's layout) when that file exists.
        topics: Topics to record; default: :data:`LOOP_TOPICS`.
        use_sim_time: Log headerless messages at sim time.
        overwrite: Replace a previous bag in ``bag_dir`` (the demo regenerates its folder).
        executor: The node's ``executor`` parameter (``events`` or ``single_threaded``);
            default: the node's default.

    Returns:
        ``['--ros-args', '-p', 'output:=...', ...]``.
    """
    bag_dir = Path(bag_dir)
    if params_file is None:
        sibling = bag_dir.parent / 'params.yaml'
        params_file = sibling if sibling.is_file() else None
    args = ['--ros-args', '-p', f'output:={bag_dir}',
            '-p', f'use_sim_time:={"true" if use_sim_time else "false"}',
            '-p', f'overwrite:={"true" if overwrite else "false"}']
    if params_file is not None:
        args += ['-p', f'params_file:={params_file}']
    if topics is not None:
        args += ['-p', 'topics:=[' + ', '.join(f'"{t}"' for t in topics) + ']']
    if executor is not None:
        args += ['-p', f'executor:={executor}']
    return args
