# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A small MCAP reader (https://mcap.dev/spec) that reads the data section
from the start, record by record, as ``ros2 bag reindex`` recovers a bag:
so that a recording that was killed (no summary, no footer) gives what its
chunks hold, a chunk whose checksum fails is skipped and counted rather than
ending the read, and channels nobody asked for (a service-event channel of
``ros2 bag record --all``) are passed over without their schemas being
parsed. Chunks may be uncompressed, zstd or lz4 (rosbag2's choices).

Every record is length-checked: a record too short for its fields is a bad
record, counted, never an exception. A chunk is decompressed to at most its
declared uncompressed size, and that size to at most MAX_RECORD_BYTES: a
chunk past either (a decompression bomb) is a bad chunk, so a read holds at
most a few of those sizes in memory. Records nothing here reads
(attachments, metadata, indexes) are passed over without being read.

Why not rosbags' or the `mcap` package's readers: rosbags needs the footer and
summary of a whole file and parses every channel's schema before the first
message. The `mcap` package's ``StreamReader`` does read a cut file record by
record, but decodes every record (schemas and indexes included) into Python
objects: on the demo bag (23 522 records) it takes 0.20-0.22 s where this
reader gives the flap topic's 4 000 messages in 0.07 s, for nothing the
replay uses; and its decompression is not bounded.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import BinaryIO

from orni_aero.sources.mcap_writer import (
    CHANNEL,
    CHUNK,
    DATA_END,
    FOOTER,
    HEADER,
    MAGIC,
    MESSAGE,
    SCHEMA,
)

_RECORD = struct.Struct("<BQ")
_UINT16, _UINT32, _UINT64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_MESSAGE = struct.Struct("<HIQQ")  # channel, sequence, log time, publish time
_CHUNK = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc
#: The largest record read into memory, and the largest chunk decompressed
#: [bytes]; rosbag2 writes chunks of a few MiB. A chunk beyond it is a bad
#: chunk (skipped unread), another record beyond it is passed over.
MAX_RECORD_BYTES = 64 << 20
#: The records read (the rest are passed over unread).
_READ = (HEADER, SCHEMA, CHANNEL, MESSAGE, CHUNK, DATA_END, FOOTER)


class McapError(ValueError):
    """The file is not MCAP at all."""


class _BadRecordError(ValueError):
    """A record whose fields do not fit in it."""


@dataclass
class McapChannel:
    id: int
    topic: str
    schema_name: str
    encoding: str


@dataclass
class McapReadReport:
    """What the read found beyond the messages."""

    #: The file ends before its footer (a recording killed): what its chunks
    #: held was read.
    truncated: bool = False
    #: Chunks skipped: a checksum that fails, a compression unknown here,
    #: data that does not decompress or decompresses past its sizes.
    bad_chunks: int = 0
    #: Records (inside a chunk or not) too short for their fields: skipped.
    bad_records: int = 0
    #: Every channel seen, wanted or not: topic -> schema (message type) name
    #: ("" for a channel without a schema), and topic -> message encoding.
    channels: dict[str, str] = field(default_factory=dict)
    encodings: dict[str, str] = field(default_factory=dict)
    #: Messages of every channel, by topic, and the log time they span [ns].
    messages: Counter = field(default_factory=Counter)
    first_ns: int | None = None
    last_ns: int | None = None

    @property
    def span_s(self) -> float:
        """The log time the messages span [s] (0 without two of them)."""
        if self.first_ns is None:
            return 0.0
        return (self.last_ns - self.first_ns) * 1e-9


def _string(data: bytes, offset: int) -> tuple[str, int]:
    if offset + 4 > len(data):
        raise _BadRecordError
    (length,) = _UINT32.unpack_from(data, offset)
    start = offset + 4
    if start + length > len(data):
        raise _BadRecordError
    return data[start:start + length].decode("utf-8", "replace"), start + length


def read_messages(stream: BinaryIO, wanted: Callable[[McapChannel], bool],
                  report: McapReadReport) -> Iterator[tuple[McapChannel, int, bytes]]:
    """(channel, log time [ns], data) of every message on a wanted channel,
    in the order of the file. Raises McapError when the file does not start
    with MCAP's magic."""
    if stream.read(len(MAGIC)) != MAGIC:
        raise McapError("not an MCAP file (its first bytes are not MCAP's magic)")
    schemas: dict[int, str] = {}
    channels: dict[int, McapChannel | None] = {}
    topics: dict[int, str] = {}
    for opcode, content in _records(stream, report):
        if opcode == CHUNK:
            records = _chunk_records(content, report)
            if records is not None:
                yield from _data(_inner_records(records, report), schemas, channels, topics,
                                 wanted, report)
        elif opcode in (DATA_END, FOOTER):
            return
        else:
            yield from _data(((opcode, content),), schemas, channels, topics, wanted, report)


def _data(records, schemas, channels, topics, wanted, report):
    for opcode, content in records:
        try:
            if opcode == MESSAGE:
                if len(content) < _MESSAGE.size:
                    raise _BadRecordError
                channel_id, _, log_time, _ = _MESSAGE.unpack_from(content, 0)
                topic = topics.get(channel_id)
                if topic is None:  # a message before its channel: nothing says what it is
                    raise _BadRecordError
                report.messages[topic] += 1
                if report.first_ns is None:
                    report.first_ns = report.last_ns = log_time
                else:
                    report.first_ns = min(report.first_ns, log_time)
                    report.last_ns = max(report.last_ns, log_time)
                channel = channels.get(channel_id)
                if channel is not None:
                    yield channel, log_time, content[_MESSAGE.size:]
            elif opcode == SCHEMA:
                if len(content) < 2:
                    raise _BadRecordError
                (schema_id,) = _UINT16.unpack_from(content, 0)
                schemas[schema_id], _ = _string(content, 2)
            elif opcode == CHANNEL:
                if len(content) < 4:
                    raise _BadRecordError
                channel_id, schema_id = struct.unpack_from("<HH", content, 0)
                topic, offset = _string(content, 4)
                encoding, _ = _string(content, offset)
                channel = McapChannel(channel_id, topic, schemas.get(schema_id, ""), encoding)
                report.channels[topic] = channel.schema_name
                report.encodings[topic] = encoding
                topics[channel_id] = topic
                channels[channel_id] = channel if wanted(channel) else None
        except _BadRecordError:
            report.bad_records += 1


def _records(stream: BinaryIO, report: McapReadReport) -> Iterator[tuple[int, bytes]]:
    """Top-level records until the end (a record cut short is the end of a
    truncated file); a record nothing reads, or too long to read, is passed
    over by its length."""
    try:
        size = os.fstat(stream.fileno()).st_size
    except (AttributeError, OSError, io.UnsupportedOperation):
        size = None
    while True:
        head = stream.read(_RECORD.size)
        if len(head) < _RECORD.size:
            report.truncated = True  # no footer: the recording was cut
            return
        opcode, length = _RECORD.unpack(head)
        if opcode not in _READ or length > MAX_RECORD_BYTES:
            if opcode == CHUNK:
                report.bad_chunks += 1  # a chunk bigger than any rosbag2 writes
            end = stream.tell() + length
            if size is not None and end > size:
                report.truncated = True
                return
            stream.seek(end)
            continue
        content = stream.read(length)
        if len(content) < length:
            report.truncated = True
            return
        yield opcode, content


def _inner_records(data: bytes, report: McapReadReport) -> Iterator[tuple[int, bytes]]:
    offset = 0
    while offset + _RECORD.size <= len(data):
        opcode, length = _RECORD.unpack_from(data, offset)
        start = offset + _RECORD.size
        if start + length > len(data):
            report.bad_chunks += 1  # checked by its CRC (if it has one), and inconsistent
            return
        yield opcode, data[start:start + length]
        offset = start + length
    if offset != len(data):
        report.bad_records += 1  # a few bytes after the last record


def _decompressed(compression: str, body: bytes, size: int) -> bytes | None:
    """A chunk's records, at most ``size`` bytes of them and one more (so
    that more than declared shows); None for a compression unknown here."""
    if compression == "":
        return body
    if compression == "zstd":
        import zstandard
        # A reader, not decompress(): that one allocates what the frame
        # header claims, however large.
        with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(body)) as reader:
            return reader.read(size + 1)
    if compression == "lz4":
        import lz4.frame
        return lz4.frame.LZ4FrameDecompressor().decompress(body, max_length=size + 1)
    return None


def _chunk_records(content: bytes, report: McapReadReport) -> bytes | None:
    """A chunk's records, decompressed and checked; None for a bad chunk."""
    try:
        if len(content) < _CHUNK.size:
            raise _BadRecordError
        _, _, size, crc = _CHUNK.unpack_from(content, 0)
        compression, offset = _string(content, _CHUNK.size)
        if offset + 8 > len(content) or size > MAX_RECORD_BYTES:
            raise _BadRecordError
        (length,) = _UINT64.unpack_from(content, offset)
        body = content[offset + 8:offset + 8 + length]
        records = _decompressed(compression, body, size)
    except Exception:  # a header cut short, data that does not decompress
        report.bad_chunks += 1
        return None
    if records is None or len(records) != size or (crc and zlib.crc32(records) != crc):
        report.bad_chunks += 1
        return None
    return records
