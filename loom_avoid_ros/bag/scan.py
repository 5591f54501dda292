"""The sequential scan of one MCAP file behind :func:`.read.open_bag` (chunk CRCs checked).

:func:`scan_file` reads every record in file order without the summary at the end of the file,
so a file a killed recorder left is read up to its last complete chunk; message records are
cut out of each decompressed chunk directly (no per-message objects).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


from ..core.errors import BagError

__all__ = ['Scan', 'scan_file']


@dataclass
class Scan:
    """What one sequential pass over an .mcap file found."""

    path: Path
    size: int
    profile: str = ''
    library: str = ''
    schemas: dict[int, tuple[str, str, str]] = field(default_factory=dict)
    channels: dict[int, tuple[str, int, str, dict[str, str]]] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)  # channel, t, data
    publish: list[int] = field(default_factory=list)  # publish time [ns] of each message
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = False
    damage: str = ''        # '' | 'truncated' | 'corrupt'
    damage_at: int = 0      # byte offset where the readable part ends
    detail: str = ''


_RECORD = struct.Struct('<BQ')       # opcode, record length
_MESSAGE = struct.Struct('<HIQQ')    # channel id, sequence, log time, publish time
_MESSAGE_OPCODE = 0x05
_RECORD_MESSAGE = struct.Struct('<BQHIQQ')  # a message record's opcode, length and header


def _take_chunk(chunk: Any, scan: Scan, take: Any) -> None:
    """Every record of a chunk (CRC checked), or none of them if one does not parse.

    Message records -- nearly all of a bag -- are cut out of the decompressed chunk with
    :mod:`struct` (what ``mcap``'s ``breakup_chunk`` builds a record object for); schemas and
    channels go through ``mcap``'s own record readers.
    """
    from io import BytesIO

    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Schema
    from mcap.stream_reader import get_chunk_data_stream

    stream, size = get_chunk_data_stream(chunk, validate_crc=True)
    data = stream.read(size)
    messages: list[tuple[int, int, bytes]] = []
    publish: list[int] = []
    others: list[Any] = []
    offset, end = 0, len(data)
    unpack_record, unpack_message = _RECORD.unpack_from, _RECORD_MESSAGE.unpack_from
    add_message, add_publish = messages.append, publish.append
    while offset < end:
        if data[offset] == _MESSAGE_OPCODE and offset + 31 <= end:
            # a message record's opcode, length and header in one unpack
            _, length, channel, _, log_time, publish_time = unpack_message(data, offset)
            body = offset + 9
            offset = body + length
            if offset > end:
                raise ValueError(f'chunk record of {length} bytes runs past the chunk')
            if length < 22:
                raise ValueError(f'message record of {length} bytes')
            add_message((channel, log_time, data[body + 22:offset]))
            add_publish(publish_time)
            continue
        opcode, length = unpack_record(data, offset)
        body = offset + 9
        offset = body + length
        if offset > end:
            raise ValueError(f'chunk record of {length} bytes runs past the chunk')
        if opcode == _MESSAGE_OPCODE:
            raise ValueError(f'message record of {length} bytes')  # shorter than its header
        if opcode in (0x03, 0x04):  # schema, channel
            reader = ReadDataStream(BytesIO(data[body:offset]))
            others.append((Schema if opcode == 0x03 else Channel).read(reader))
    for record in others:  # a chunk lists a channel before its messages
        take(record)
    scan.messages.extend(messages)
    scan.publish.extend(publish)


_READER: list[Any] = []


def _reader_class(base: Any) -> Any:
    """``mcap``'s StreamReader, skipping the bytes of message index records unparsed.

    A bag has one message index per channel after each chunk, and the scan never uses them
    (it reads the chunks themselves); parsing them was a quarter of ``open_bag``. Their bytes
    still go through the data-section CRC, and a file that ends inside one is still truncated.
    """
    if not _READER:
        from mcap.opcode import Opcode

        class Reader(base):  # type: ignore[misc, valid-type]
            def _read_record(self, opcode: int, length: int) -> Any:
                if opcode == Opcode.MESSAGE_INDEX:
                    self._stream.read(length)
                    return None
                return super()._read_record(opcode, length)

        _READER.append(Reader)
    return _READER[0]


def scan_file(path: Path) -> Scan:
    """Read every record of ``path`` up to its footer or the first damaged record."""
    from mcap.exceptions import EndOfFile, InvalidMagic
    from mcap.records import (Channel, Chunk, DataEnd, Footer, Header, Message, Metadata,
                              Schema)
    from mcap.stream_reader import StreamReader

    try:
        size = path.stat().st_size
        handle = open(path, 'rb')  # noqa: SIM115 - closed below
    except OSError as exc:
        raise BagError(f'{path}: cannot read: {exc.strerror or exc}') from None
    scan = Scan(path, size)
    good = 0
    in_summary = False
    with handle:
        reader = _reader_class(StreamReader)(handle, emit_chunks=True, validate_crcs=True,
                                             record_size_limit=max(size, 1))

        def take(record: Any) -> None:
            if isinstance(record, Schema):
                scan.schemas[record.id] = (record.name, record.encoding,
                                           record.data.decode('utf-8', errors='replace'))
            elif isinstance(record, Channel):
                scan.channels[record.id] = (record.topic, record.schema_id,
                                            record.message_encoding, dict(record.metadata))
            elif isinstance(record, Message):
                scan.messages.append((record.channel_id, record.log_time, record.data))
                scan.publish.append(record.publish_time)

        try:
            for record in reader.records:
                if isinstance(record, Header):
                    scan.profile, scan.library = record.profile, record.library
                elif isinstance(record, Chunk):
                    _take_chunk(record, scan, take)
                elif isinstance(record, Metadata):
                    scan.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, DataEnd):
                    in_summary = True  # schemas and channels repeated in the summary: skip
                elif isinstance(record, Footer):
                    scan.complete = True
                elif not in_summary:
                    take(record)
                good = handle.tell()
        except InvalidMagic as exc:
            scan.damage, scan.damage_at, scan.detail = 'corrupt', good, str(exc)
            if good == 0:
                raise BagError(f'{path}: not an MCAP file (bad magic bytes)') from None
        except EndOfFile:
            scan.damage, scan.damage_at = 'truncated', good
            scan.detail = f'the file ends inside a record after byte {good} of {size}'
        except Exception as exc:  # noqa: BLE001 - parsers and decompressors of damaged data
            # raise struct.error, ValueError, zstd and lz4 errors, UnicodeDecodeError, ...
            at_end = handle.tell() >= size
            scan.damage = 'truncated' if at_end else 'corrupt'
            scan.damage_at = good
            scan.detail = (f'the file ends inside a record after byte {good} of {size}'
                           if at_end else
                           f'damaged record after byte {good} ({type(exc).__name__}: {exc})')
    if scan.complete and scan.damage == '':
        scan.damage_at = size
    return scan

