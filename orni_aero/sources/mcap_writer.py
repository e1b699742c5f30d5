# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A small MCAP writer (https://mcap.dev/spec): uncompressed chunks with
their message indexes, and a summary (schemas, channels, statistics, chunk
indexes, summary offsets), as rosbag2's MCAP storage and the `mcap` package
write them.

Why not the `mcap` package's writer: it builds a record object and a
message-index entry per message, in Python, about 6 us a message; a replay
of a flapping flight writes half a dozen messages per flap sample. Here a
message costs an append, and each chunk is packed at once. The tests read
every file back with the `mcap` package's reader and with rosbags.
"""

from __future__ import annotations

import struct
import zlib
from collections import Counter, defaultdict
from typing import BinaryIO

MAGIC = b"\x89MCAP0\r\n"
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
MESSAGE_INDEX, CHUNK_INDEX, STATISTICS, SUMMARY_OFFSET, DATA_END = 0x07, 0x08, 0x0B, 0x0E, 0x0F
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish
_INDEX_ENTRY = struct.Struct("<QQ")  # log time, offset in the chunk


def _string(text: str) -> bytes:
    data = text.encode()
    return struct.pack("<I", len(data)) + data


def _record(opcode: int, content: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(content)) + content


class McapWriter:
    """Writes an MCAP file to ``stream``: ``schema``, ``channel``, then
    ``message`` (log time in ns), then ``finish``."""

    def __init__(self, stream: BinaryIO, profile: str, library: str,
                 chunk_size: int = 1 << 20):
        self._stream = stream
        self._chunk_size = chunk_size
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._pending: list[tuple[int, int, bytes]] = []
        self._pending_bytes = 0
        self._chunk_indexes: list[bytes] = []
        self._counts: Counter = Counter()
        self._start = self._end = None
        #: Bytes written so far: the offsets of the index, counted rather than
        #: asked of the stream (a pipe or a device has no position).
        self._offset = 0
        self._write(MAGIC + _record(HEADER, _string(profile) + _string(library)))

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._offset += len(data)

    def schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        record = _record(SCHEMA, struct.pack("<H", schema_id) + _string(name)
                         + _string(encoding) + struct.pack("<I", len(data)) + data)
        self._schemas.append(record)
        self._write(record)
        return schema_id

    def channel(self, topic: str, encoding: str, schema_id: int,
                metadata: dict[str, str]) -> int:
        channel_id = len(self._channels) + 1
        entries = b"".join(_string(k) + _string(v) for k, v in metadata.items())
        record = _record(CHANNEL, struct.pack("<HH", channel_id, schema_id) + _string(topic)
                         + _string(encoding) + struct.pack("<I", len(entries)) + entries)
        self._channels.append(record)
        self._write(record)
        return channel_id

    def message(self, channel_id: int, log_time: int, data: bytes) -> None:
        """One message, published when logged (log time = publish time)."""
        self._pending.append((channel_id, log_time, data))
        self._pending_bytes += len(data) + 31
        if self._pending_bytes >= self._chunk_size:
            self._write_chunk()

    def _write_chunk(self) -> None:
        if not self._pending:
            return
        records, indexes, offset = [], defaultdict(bytearray), 0
        times = [t for _, t, _ in self._pending]
        head, entry = _MESSAGE_HEAD.pack, _INDEX_ENTRY.pack
        for channel_id, log_time, data in self._pending:
            indexes[channel_id] += entry(log_time, offset)
            records.append(head(MESSAGE, 22 + len(data), channel_id, 0, log_time, log_time))
            records.append(data)
            offset += 31 + len(data)
        self._counts.update(channel_id for channel_id, _, _ in self._pending)
        body = b"".join(records)
        start, end = min(times), max(times)
        self._start = start if self._start is None else min(self._start, start)
        self._end = end if self._end is None else max(self._end, end)
        chunk = _record(CHUNK, struct.pack("<QQQI", start, end, len(body), zlib.crc32(body))
                        + _string("") + struct.pack("<Q", len(body)) + body)
        chunk_offset = self._offset
        self._write(chunk)
        index_offsets, index_start = [], self._offset
        for channel_id, packed in sorted(indexes.items()):
            index_offsets.append((channel_id, self._offset))
            self._write(_record(MESSAGE_INDEX, struct.pack("<HI", channel_id, len(packed))
                                       + bytes(packed)))
        index_length = self._offset - index_start
        offsets = b"".join(struct.pack("<HQ", c, o) for c, o in index_offsets)
        self._chunk_indexes.append(_record(CHUNK_INDEX, struct.pack(
            "<QQQQ", start, end, chunk_offset, len(chunk)) + struct.pack("<I", len(offsets))
            + offsets + struct.pack("<Q", index_length) + _string("")
            + struct.pack("<QQ", len(body), len(body))))
        self._pending, self._pending_bytes = [], 0

    def finish(self) -> None:
        """The last chunk, the data end, the summary and the footer."""
        self._write_chunk()
        write = self._write
        write(_record(DATA_END, struct.pack("<I", 0)))
        summary_start = self._offset
        counts = b"".join(struct.pack("<HQ", c, n) for c, n in sorted(self._counts.items()))
        statistics = _record(STATISTICS, struct.pack(
            "<QHIIIIQQ", sum(self._counts.values()), len(self._schemas), len(self._channels),
            0, 0, len(self._chunk_indexes), self._start or 0, self._end or 0)
            + struct.pack("<I", len(counts)) + counts)
        groups = []
        for opcode, records in ((SCHEMA, self._schemas), (CHANNEL, self._channels),
                                (STATISTICS, [statistics]),
                                (CHUNK_INDEX, self._chunk_indexes)):
            if records:
                group_start = self._offset
                write(b"".join(records))
                groups.append((opcode, group_start, self._offset - group_start))
        summary_offset_start = self._offset
        for opcode, group_start, length in groups:
            write(_record(SUMMARY_OFFSET, struct.pack("<BQQ", opcode, group_start,
                                                             length)))
        write(_record(FOOTER, struct.pack("<QQI", summary_start, summary_offset_start,
                                                 0)))
        write(MAGIC)
