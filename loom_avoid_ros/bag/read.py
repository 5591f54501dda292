"""Reading rosbag2 MCAP bags -- ours, ``ros2 bag record``'s, or a bare ``.mcap`` -- and recovery.

:func:`open_bag` reads a bag folder (``metadata.yaml`` plus its ``.mcap`` files), a folder with
only ``.mcap`` files, or one ``.mcap`` file. It scans each file sequentially with
``mcap.stream_reader.StreamReader`` (chunk CRCs checked), so it does not depend on the summary
at the end of the file, and classifies what it finds:

* closed cleanly: the footer is there (and metadata.yaml, for a folder);
* not closed cleanly: no metadata.yaml and the ``.mcap`` ends without its summary -- what a
  killed recorder leaves. Every complete chunk is recovered; a warning says so and what span
  of time is there, and the tools carry on (their output says it is partial);
* truncated: metadata.yaml says the bag was closed, but the ``.mcap`` ends inside a record;
  a metadata.yaml without its file list (``files``), as ``ros2 bag reindex`` of a killed
  recording leaves it, says nothing of the kind: such a bag is read as not closed cleanly;
* corrupt: a record does not parse or a chunk fails its CRC.

Truncated and corrupt files are errors (:class:`~loom_avoid_ros.core.errors.BagError`, one line
naming the file, the byte offset and what is recoverable) unless ``recover=True``, which keeps
every message before the damage.
"""

from __future__ import annotations

import bisect
import copy
import functools
import operator
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..core.errors import BagError
from .scan import Scan, scan_file
from .schema import typestore_for

__all__ = ['BagTopic', 'Bag', 'open_bag', 'absolute_topic', 'NS_PER_S']

NS_PER_S = 1_000_000_000

_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)  # libyaml: ~10x faster on metadata


def absolute_topic(name: str) -> str:
    """``robot/pose`` -> ``/robot/pose`` (names in bags are fully qualified)."""
    return name if name.startswith('/') else '/' + name


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag.

    Attributes:
        name: Fully qualified topic name.
        msgtype: ``pkg/msg/Name``.
        count: Messages read (after recovery, what is really there).
        offered_qos: The recorded publishers' offered QoS profiles (rosbag2 v9 mappings).
        encoding: Message encoding (``cdr``).
        type_hash: ``RIHS01_...`` when recorded, else empty.
    """

    name: str
    msgtype: str
    count: int
    offered_qos: tuple[Mapping[str, Any], ...]
    encoding: str
    type_hash: str


class Bag:
    """A bag read into memory: topics, serialised messages, custom data and its state.

    Attributes:
        path: What was opened (folder or file).
        files: The .mcap files read.
        metadata: metadata.yaml's ``rosbag2_bagfile_information`` (None if absent).
        topics: Topics by fully qualified name.
        custom_data: metadata.yaml custom_data, else the recorder's MCAP metadata record.
        closed_cleanly: Every .mcap ends with its footer (nothing was lost). A folder without
            metadata.yaml but with complete files is closed cleanly, with a warning.
        problems: Human-readable warnings (not closed cleanly, recovered data, ...).
        start_ns: First log time [ns] (0 for an empty bag).
        end_ns: Last log time [ns].
        storage_metadata: The bag information of the last ``rosbag2`` MCAP metadata record
            (rosbag2 writes one at open and one at close; None if there is none).
        backwards: Messages whose log time is earlier than the previous one's in file order
            (0 in a bag rosbag2 or the recorder writes; a reader without the summary replays
            those out of order).

    Log time (:meth:`raw`, :meth:`messages`) is when the recorder received a message;
    :meth:`publish_times` is its source stamp. The read tools pair stamped messages by their
    header stamps (decoded), which neither of the two has to equal.
    """

    def __init__(self, path: Path, files: list[Path], metadata: dict[str, Any] | None,
                 scans: list[Scan], problems: list[str]) -> None:
        self.path = path
        self.files = files
        self.metadata = metadata
        self.problems = problems
        self.closed_cleanly = all(s.complete and not s.damage for s in scans)
        schemas: list[tuple[str, str, str]] = []
        topics: dict[str, dict[str, Any]] = {}
        per_topic: dict[str, tuple[list[int], list[bytes]]] = {}
        publish: dict[str, list[int]] = {}
        names: list[str] = []  # topic of each code
        codes: list[np.ndarray] = []  # per scan: topic code of each message (-1: skipped)
        indexes: list[np.ndarray] = []  # per scan: its index in the topic's lists
        log_times: list[np.ndarray] = []
        backwards = 0
        for scan in scans:
            for topic, schema_id, encoding, meta in scan.channels.values():
                name, schema_encoding, text = scan.schemas.get(schema_id, ('', '', ''))
                if topic not in topics:
                    topics[topic] = {'msgtype': name, 'encoding': encoding,
                                     'qos': meta.get('offered_qos_profiles', ''),
                                     'hash': meta.get('topic_type_hash', '')}
                    schemas.append((name, schema_encoding, text))
                    per_topic[topic] = ([], [])
                    publish[topic] = []
                    names.append(topic)
            code, index, t = _split_by_topic(scan, names, per_topic, publish)
            backwards += int(np.count_nonzero(np.diff(t) < 0))
            codes.append(code)
            indexes.append(index)
            log_times.append(t)
        self._raw = per_topic
        self._publish = publish
        self._storage_texts = _storage_texts(scans)  # parsed when first asked for
        self._storage: list[dict[str, Any] | None] = []
        self.backwards = backwards
        code_all = np.concatenate(codes) if codes else np.zeros(0, dtype=np.int64)
        keep = code_all >= 0  # a message before its channel: damaged, and counted below
        times_all = (np.concatenate(log_times) if log_times else np.zeros(0, np.int64))[keep]
        self._order_parts = (names, code_all[keep], (
            np.concatenate(indexes) if indexes else np.zeros(0, np.int64))[keep], times_all)
        self._order_list: list[tuple[str, int]] | None = None
        self.start_ns = int(times_all.min()) if times_all.size else 0
        self.end_ns = int(times_all.max()) if times_all.size else 0
        self.message_count = int(times_all.size)
        declared = _declared_qos(metadata)
        self.topics = {
            name: BagTopic(name, t['msgtype'], len(per_topic[name][0]),
                           tuple(_parse_qos(t['qos']) or declared.get(name, ())),
                           t['encoding'], t['hash'])
            for name, t in sorted(topics.items())}
        self.custom_data = _custom_data(metadata, scans)
        self._schemas = schemas
        self._store: Any = None
        self._undecodable: dict[str, str] = {}
        self._decoded: dict[str, list[Any]] = {}
        self._columns: dict[str, Any] = {}

    @property
    def storage_metadata(self) -> dict[str, Any] | None:
        """The last readable ``rosbag2`` MCAP metadata record's bag information, or None."""
        if not self._storage:
            self._storage.append(_parse_storage(self._storage_texts))
        return self._storage[0]

    @property
    def _order(self) -> list[tuple[str, int]]:
        """(topic, index) of every message in log-time order (file order among equal times)."""
        if self._order_list is None:
            names, code, index, times = self._order_parts
            order = np.argsort(times, kind='stable')
            self._order_list = [(names[c], i) for c, i in zip(code[order].tolist(),
                                                               index[order].tolist())]
        return self._order_list

    # topics ---------------------------------------------------------------------------------

    @property
    def duration(self) -> float:
        """Span of the log times [s]."""
        return (self.end_ns - self.start_ns) / NS_PER_S

    def has(self, topic: str) -> bool:
        """Whether the bag has messages on ``topic``."""
        t = self.topics.get(absolute_topic(topic))
        return t is not None and t.count > 0

    def require(self, topic: str, purpose: str, types: Sequence[str] | None = None) -> BagTopic:
        """The topic, or a :class:`BagError` naming it, why it is needed and what the bag has."""
        name = absolute_topic(topic)
        info = self.topics.get(name)
        if info is None or info.count == 0:
            have = ', '.join(self.topics) or 'none'
            state = 'has no messages' if info is not None else 'is missing'
            raise BagError(f'{self.path}: topic {name} {state} (needed for {purpose}); topics in '
                           f'the bag: {have}')
        if types is not None and info.msgtype not in types:
            self._typestore()
            unknown = self._undecodable.get(info.msgtype)
            if unknown is not None:
                raise BagError(f'{self.path}: topic {name}: {unknown}; {purpose} needs '
                               f'{" or ".join(types)}')
            raise BagError(f'{self.path}: topic {name} has type {info.msgtype}; {purpose} needs '
                           f'{" or ".join(types)}')
        return info

    def raw(self, topic: str) -> tuple[np.ndarray, list[bytes]]:
        """(log times [ns] as int64, serialised messages) of a topic, in file order."""
        times, datas = self._raw.get(absolute_topic(topic), ([], []))
        return np.asarray(times, dtype=np.int64), datas

    def publish_times(self, topic: str) -> np.ndarray:
        """Publish times [ns] (int64) of a topic's messages, in file order (see :meth:`raw`).

        The recorder writes the message's header stamp (or Clock.clock) there, else its log
        time; ``ros2 bag record`` writes the DDS source timestamp.
        """
        return np.asarray(self._publish.get(absolute_topic(topic), []), dtype=np.int64)

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None
                 ) -> Iterator[tuple[str, int, bytes]]:
        """(topic, log time [ns], data) in log-time order (file order among equal times)."""
        wanted = None if topics is None else {absolute_topic(t) for t in topics}
        order = self._order
        begin = 0
        if start_ns is not None:
            begin = bisect.bisect_left(
                order, start_ns, key=lambda e: self._raw[e[0]][0][e[1]])
        for topic, index in order[begin:]:
            if wanted is None or topic in wanted:
                times, datas = self._raw[topic]
                yield topic, times[index], datas[index]

    # decoding -------------------------------------------------------------------------------

    def _typestore(self) -> Any:
        if self._store is None:
            self._store, self._undecodable = typestore_for(self._schemas, str(self.path))
        return self._store

    def decode(self, topic: str) -> list[Any]:
        """Every message of ``topic`` decoded (rosbags message objects), in file order.

        Raises:
            BagError: Unknown type, non-CDR encoding, or a message that does not decode.
        """
        name = absolute_topic(topic)
        if name in self._decoded:
            return self._decoded[name]
        info = self.topics.get(name)
        if info is None:
            raise BagError(f'{self.path}: topic {name} is missing')
        store = self._typestore()
        if info.msgtype in self._undecodable:
            raise BagError(f'{self.path}: topic {name}: {self._undecodable[info.msgtype]}')
        if info.encoding != 'cdr':
            raise BagError(f'{self.path}: topic {name}: message encoding {info.encoding!r} is '
                           'not cdr (not a ROS 2 bag?)')
        deserialize = store.deserialize_cdr
        out = []
        for k, data in enumerate(self._raw[name][1]):
            try:
                out.append(deserialize(data, info.msgtype))
            except Exception as exc:  # noqa: BLE001 - rosbags raises many types on bad bytes
                raise BagError(f'{self.path}: topic {name}: message {k} does not decode as '
                               f'{info.msgtype} ({type(exc).__name__}: {exc})') from None
        self._decoded[name] = out
        return out

    def columns(self, topic: str) -> dict[str, Any] | None:
        """The topic's fields as numpy columns (:func:`.cdr.decode_columns`), or None.

        None when the type is not one the column decoders cover or a message does not fit
        the layout: then use :meth:`decode`, which also reports bad bytes.
        """
        from .cdr import decode_columns

        name = absolute_topic(topic)
        if name not in self._columns:
            info = self.topics.get(name)
            self._columns[name] = (None if info is None or info.encoding != 'cdr' else
                                   decode_columns(info.msgtype, self._raw[name][1]))
        return self._columns[name]

    def describe(self) -> str:
        """A short multi-line description (as ``ros2 bag info`` gives)."""
        lines = [f'bag: {self.path}',
                 f'files: {", ".join(str(f.name) for f in self.files)}',
                 f'closed cleanly: {"yes" if self.closed_cleanly else "no"}',
                 f'duration: {self.duration:.3f} s (log time {self.start_ns / NS_PER_S:.3f} .. '
                 f'{self.end_ns / NS_PER_S:.3f} s)',
                 f'messages: {self.message_count}',
                 f'topics ({len(self.topics)}):']
        width = max((len(t) for t in self.topics), default=0)
        for topic in self.topics.values():
            qos = topic.offered_qos[0] if topic.offered_qos else {}
            q = (f'{qos.get("reliability", "?")}, {qos.get("durability", "?")}' if qos else
                 'no QoS recorded')
            lines.append(f'  {topic.name:<{width}}  {topic.count:6d}  {topic.msgtype}  [{q}]')
        if self.custom_data:
            lines.append('custom data: ' + ', '.join(sorted(self.custom_data)))
        distro = (self.metadata or {}).get('ros_distro') or (
            self.storage_metadata or {}).get('ros_distro')
        if distro:
            lines.append(f'ros distro: {distro}')
        if self.backwards:
            lines.append(f'log time goes back {self.backwards} times in file order (a reader '
                         'without the summary replays those messages out of order)')
        return '\n'.join(lines)


def _split_by_topic(scan: Scan, names: list[str],
                    per_topic: dict[str, tuple[list[int], list[bytes]]],
                    publish: dict[str, list[int]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Append a scan's messages to their topics' lists, in file order, without a loop over them.

    Returns:
        Per message of the scan, in file order: the topic's code (its index in ``names``; -1
        for a message whose channel the scan does not have), its index in that topic's lists,
        and its log time [ns] (int64).
    """
    n = len(scan.messages)
    if n == 0:
        return (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64),
                np.zeros(0, dtype=np.int64))
    channel_ids, times, datas = zip(*scan.messages)
    channels = np.fromiter(channel_ids, dtype=np.int64, count=n)
    t = np.fromiter(times, dtype=np.int64, count=n)
    code = np.full(n, -1, dtype=np.int64)
    for channel in np.unique(channels).tolist():
        info = scan.channels.get(channel)
        if info is not None:
            code[channels == channel] = names.index(info[0])
    index = np.zeros(n, dtype=np.int64)
    sent = scan.publish
    for c in np.unique(code[code >= 0]).tolist():
        rows = np.flatnonzero(code == c)
        topic_times, topic_datas = per_topic[names[c]]
        index[rows] = len(topic_times) + np.arange(rows.size)
        picked = rows.tolist()
        take = operator.itemgetter(*picked) if len(picked) > 1 else (
            lambda seq, i=picked[0]: (seq[i],))
        topic_times.extend(take(times))
        topic_datas.extend(take(datas))
        publish[names[c]].extend(take(sent))
    return code, index, t


def _parse_qos(text: str) -> list[Mapping[str, Any]]:
    if not text:
        return []
    return copy.deepcopy(_parse_qos_text(text))  # a bag's topics share a few QoS texts


@functools.lru_cache(maxsize=64)
def _parse_qos_text(text: str) -> list[Mapping[str, Any]]:
    try:
        data = yaml.load(text, Loader=_LOADER)  # noqa: S506 - a safe loader
    except yaml.YAMLError:
        return []
    return [d for d in data if isinstance(d, Mapping)] if isinstance(data, list) else []


def _declared_qos(metadata: Mapping[str, Any] | None) -> dict[str, tuple[Mapping[str, Any], ...]]:
    out: dict[str, tuple[Mapping[str, Any], ...]] = {}
    for entry in (metadata or {}).get('topics_with_message_count') or []:
        meta = entry.get('topic_metadata') if isinstance(entry, Mapping) else None
        if not isinstance(meta, Mapping):
            continue
        qos = meta.get('offered_qos_profiles')
        if isinstance(qos, str):
            qos = _parse_qos(qos)
        if isinstance(qos, list):
            out[str(meta.get('name'))] = tuple(q for q in qos if isinstance(q, Mapping))
    return out


def _custom_data(metadata: Mapping[str, Any] | None, scans: list[Scan]) -> dict[str, str]:
    from .record import METADATA_RECORD

    custom = (metadata or {}).get('custom_data')
    if isinstance(custom, Mapping) and custom:
        return {str(k): str(v) for k, v in custom.items()}
    for scan in scans:
        if METADATA_RECORD in scan.metadata:
            return dict(scan.metadata[METADATA_RECORD])
    stored = _storage_metadata(scans)
    custom = (stored or {}).get('custom_data')
    if isinstance(custom, Mapping):
        return {str(k): str(v) for k, v in custom.items()}
    return {}


def _storage_metadata(scans: list[Scan]) -> dict[str, Any] | None:
    """The last readable ``rosbag2`` record's bag information (what ``ros2 bag reindex`` uses)."""
    return _parse_storage(_storage_texts(scans))


def _storage_texts(scans: list[Scan]) -> list[str]:
    """The serialised bag information of each ``rosbag2`` record, in file order."""
    from .record import ROSBAG2_RECORD

    texts = [scan.metadata.get(ROSBAG2_RECORD, {}).get('serialized_metadata')
             for scan in scans]
    return [text for text in texts if text]


def _parse_storage(texts: list[str]) -> dict[str, Any] | None:
    """:func:`_storage_metadata` of the texts :func:`_storage_texts` found."""
    found = None
    for text in texts:
        try:
            data = yaml.load(text, Loader=_LOADER)  # noqa: S506 - a safe loader
        except yaml.YAMLError:
            continue
        if isinstance(data, Mapping):
            info = data.get('rosbag2_bagfile_information', data)
            if isinstance(info, Mapping):
                found = dict(info)
    return found


def _read_metadata(path: Path) -> dict[str, Any]:
    try:
        data = yaml.load(path.read_text(encoding='utf-8'), Loader=_LOADER)  # noqa: S506
    except OSError as exc:
        raise BagError(f'{path}: cannot read: {exc.strerror or exc}') from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise BagError(f'{path}: not valid YAML ({type(exc).__name__})') from None
    info = data.get('rosbag2_bagfile_information') if isinstance(data, Mapping) else None
    if not isinstance(info, Mapping):
        raise BagError(f'{path}: not a rosbag2 metadata file (no rosbag2_bagfile_information)')
    storage = info.get('storage_identifier')
    if storage not in ('mcap', '', None):  # ros2 bag reindex can leave it empty
        raise BagError(f'{path}: storage {storage!r} is not supported, only MCAP bags '
                       '(ros2 bag record -s mcap; convert with ros2 bag convert)')
    files = info.get('relative_file_paths')
    if files is None or files == []:
        files = []  # no file list (ros2 bag reindex can leave it so): open_bag globs *.mcap
    if not (isinstance(files, list) and all(isinstance(f, str) for f in files)):
        raise BagError(f'{path}: relative_file_paths is not a list of file names')
    if any(not f.endswith('.mcap') for f in files) and storage != 'mcap':
        raise BagError(f'{path}: storage {storage!r} and files {", ".join(files)}: only MCAP '
                       'bags are supported')
    info['relative_file_paths'] = files
    if info.get('compression_mode') not in (None, ''):
        raise BagError(f'{path}: rosbag2 {info["compression_mode"]} compression is not '
                       'supported (MCAP chunk compression is)')
    return dict(info)


def _span(scans: list[Scan]) -> str:
    times = [t for s in scans for _, t, _ in s.messages]
    if not times:
        return 'no messages'
    return (f'{len(times)} messages, log time {min(times) / NS_PER_S:.3f} .. '
            f'{max(times) / NS_PER_S:.3f} s')


def open_bag(path: str | Path, *, recover: bool = False) -> Bag:
    """Open a bag folder or an .mcap file.

    Args:
        path: Bag folder (with metadata.yaml, or only .mcap files), metadata.yaml, or .mcap.
        recover: Use what is readable of a truncated or corrupt file instead of failing.

    Returns:
        The bag, its problems listed in :attr:`Bag.problems`.

    Raises:
        BagError: Missing path, not a bag, unsupported storage, truncated or corrupt file
            (without ``recover``), or nothing readable at all.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such file or folder')
    metadata: dict[str, Any] | None = None
    if path.is_file() and path.name == 'metadata.yaml':
        path = path.parent
    if path.is_file():
        if path.suffix != '.mcap':
            raise BagError(f'{path}: not a bag (expected a rosbag2 bag folder or an .mcap file)')
        files = [path]
    else:
        meta_path = path / 'metadata.yaml'
        listed: list[str] = []
        if meta_path.is_file():
            metadata = _read_metadata(meta_path)
            listed = metadata['relative_file_paths']
            files = [path / f for f in listed]
            missing = [f.name for f in files if not f.is_file()]
            if missing:
                raise BagError(f'{path}: metadata.yaml lists {", ".join(missing)}, which is not '
                               'in the folder')
        if not listed:  # no metadata.yaml, or one that lists no files (ros2 bag reindex)
            files = sorted(path.glob('*.mcap'))
            if not files:
                raise BagError(f'{path}: ' + (
                    'metadata.yaml lists no files and the folder has no .mcap file'
                    if metadata is not None else 'not a bag (no metadata.yaml and no .mcap file)'))
    scans = [scan_file(f) for f in files]
    problems: list[str] = []
    # metadata.yaml without its file list: rebuilt by ros2 bag reindex (or by hand), which
    # reads the .mcap files as they are -- a killed recording's stay without their summary
    reindexed = metadata is not None and not (metadata['relative_file_paths']
                                              and metadata.get('files'))
    if reindexed:
        problems.append(f'{path}: metadata.yaml lists no files (as ros2 bag reindex leaves '
                        f'it); read {", ".join(f.name for f in files)}')
    for scan in scans:
        if not scan.damage:
            continue
        readable = _span([scan])
        if scan.damage == 'truncated' and (metadata is None or reindexed) and not path.is_file():
            problems.append(
                f'{scan.path}: not closed cleanly ('
                f'{"a reindexed" if reindexed else "no"} metadata.yaml, and the .mcap ends '
                f'without its summary, as a killed recorder leaves it); recovered up to the last '
                f'complete chunk: {readable}')
        elif scan.damage == 'truncated' and path.is_file():
            problems.append(f'{scan.path}: not closed cleanly ({scan.detail}); recovered up to '
                            f'the last complete chunk: {readable}')
        elif recover:
            problems.append(f'{scan.path}: {scan.damage}: {scan.detail}; recovered what precedes '
                            f'it: {readable}')
        else:
            what = ('truncated' if scan.damage == 'truncated' else 'corrupt')
            raise BagError(f'{scan.path}: {what}: {scan.detail}; {readable} before it are '
                           'readable (pass --recover to use them)')
    if metadata is None and path.is_dir() and all(s.complete for s in scans):
        problems.append(f'{path}: no metadata.yaml (not written by rosbag2?); read the .mcap '
                        'files alone')
    if metadata is not None and all(s.complete for s in scans):
        declared = metadata.get('message_count')
        found = sum(len(s.messages) for s in scans)
        if isinstance(declared, int) and declared != found:
            problems.append(f'{path}: metadata.yaml says {declared} messages, the .mcap holds '
                            f'{found}')
    bag = Bag(path, files, metadata, scans, problems)
    if bag.message_count == 0 and any(s.damage for s in scans):
        raise BagError(f'{files[0]}: {scans[0].damage or "damaged"} and no complete chunk: '
                       'nothing to recover')
    profiles = {s.profile for s in scans if s.profile}
    if profiles and profiles != {'ros2'}:
        problems.append(f'{path}: MCAP profile {", ".join(sorted(profiles))} (expected ros2)')
    return bag
