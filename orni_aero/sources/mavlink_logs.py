# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""MAVLink logs as files: which paths are logs (.tlog, DataFlash .bin and
text .log), their opening by their readers (never through pymavlink's URL
parser), a file of garbage refused before it is read, and the node's own
values in a log (what it sent, logged by a ground station or ArduPilot)."""

from __future__ import annotations

import os
import struct

from orni_aero.onboard.outputs import TELEMETRY_NAMES
from orni_aero.sources.common import SourceError

LOG_SUFFIXES = (".tlog", ".bin", ".log")
#: A log with no record in this many bytes from its start is refused as no
#: log: a file of zeros or of another format would otherwise be read whole.
GARBAGE_SCAN_BYTES = 1 << 20
#: The share of a log's first GARBAGE_SCAN_BYTES that may be bytes skipped.
GARBAGE_SHARE = 0.9
#: What carries the node's own estimates in a log: a ground station's
#: NAMED_VALUE_FLOAT, ArduPilot's DataFlash NVAL (docs/aircraft.md).
ONBOARD_VALUE_TYPES = frozenset({"NAMED_VALUE_FLOAT", "NVAL"})


def is_log(url: str) -> bool:
    return url.lower().endswith(LOG_SUFFIXES) and os.path.isfile(url)


def open_log(path: str):
    """A log file, opened by its reader, never through pymavlink's URL
    parser: mavlink_connection executes any existing file whose path holds
    ``/bin/`` (a log folder named bin would run its logs as programs), and
    indexes a .tlog in memory before the first message (32 bytes a message:
    memory grown by the log). A .tlog streams through mavlogfile; DataFlash
    logs go to DFReader, which indexes them (pymavlink has no streaming
    DataFlash reader)."""
    from pymavlink import DFReader, mavutil

    lower = path.lower()
    refuse_garbage(path, lower.endswith(".tlog"))
    if lower.endswith(".tlog"):
        return mavutil.mavlogfile(path, robust_parsing=True, source_system=254)
    if lower.endswith(".bin"):
        return DFReader.DFReader_binary(path)
    if DFReader.DFReader_is_text_log(path):
        return DFReader.DFReader_text(path)
    raise SourceError(f"{path}: not a DataFlash text log (a .log file starts with FMT "
                      "lines)")


def opened(open_url, url: str):
    """``open_url(url)``, its failure a SourceError."""
    try:
        return open_url(url)
    except SourceError:
        raise
    except Exception as exc:  # pymavlink raises many kinds for a bad URL/file
        raise SourceError(f"{url}: cannot open: {exc}") from None


def refuse_garbage(path: str, tlog: bool) -> None:
    """Refuse, before any reader scans it, a log whose first
    GARBAGE_SCAN_BYTES hold no start of a record (a file of zeros, another
    format): pymavlink's DataFlash reader would step through it a byte at a
    time (90 s for 20 MB). A text .log is DFReader_text's to judge."""
    with open(path, "rb") as f:
        head = f.read(GARBAGE_SCAN_BYTES)
    if tlog:
        found = b"\xfe" in head or b"\xfd" in head
    elif head.lstrip().startswith(b"FMT"):
        return  # a text log: DFReader_text's to judge
    else:
        found = b"\xa3\x95" in head
    if len(head) == GARBAGE_SCAN_BYTES and not found:  # a smaller one is read at once
        kind = "MAVLink frame" if tlog else "DataFlash record"
        raise SourceError(f"{path}: no {kind} starts in its first {len(head) // 1024} KiB: "
                          "not a log (or corrupt from its start)")


def onboard_value(msg, mtype: str, component: int) -> tuple[int, str, float] | None:
    """(time_boot_ms, name, value) of a logged message that is one of the
    node's own estimates: a NAMED_VALUE_FLOAT from its component (a ground
    station's log) or ArduPilot's NVAL record of one, with a telemetry name
    of the outputs table; else None."""
    try:
        if mtype == "NAMED_VALUE_FLOAT":
            source, boot_ms, name, value = (msg.get_srcComponent(), msg.time_boot_ms,
                                            msg.name, msg.value)
        elif mtype == "NVAL":
            source, boot_ms, name, value = (int(msg.SCom), int(msg.TimeBootMS), msg.Name,
                                            msg.Value)
        else:
            return None
    except (AttributeError, TypeError, ValueError):
        return None
    if isinstance(name, bytes):
        name = name.decode("ascii", "replace")
    name = name.rstrip("\0")
    if source != component or name not in TELEMETRY_NAMES:
        return None
    return int(boot_ms), name, float(value)


#: Bytes a .tlog is read by at a time on the fast path.
TLOG_CHUNK = 1 << 20
_TIMESTAMP = struct.Struct(">Q")


class TlogRecords:
    """A .tlog's records (an 8-byte big-endian microsecond stamp, then one
    MAVLink 1 or 2 frame) framed here and decoded by pymavlink's own
    ``MAVLink.decode`` (its checksum and unpacking), without its byte-wise
    parser: the parser's per-byte state machine and its mavfile bookkeeping
    (loss counts, flight modes, per-system tables) cost a replay more than
    the decoding, and nothing here reads them. The first record that is not
    a whole, valid frame (garbage, a cut, an unknown id, a checksum that
    fails) hands the rest of the file back to pymavlink's mavlogfile
    (``connection``) at that record, so that every fault is counted as
    pymavlink counts it."""

    def __init__(self, connection):
        self.connection = connection
        self.file = connection.f
        self._buffer = b""
        self._at = 0          # the next record's index in the buffer
        self._buffer_offset = 0  # the file offset of the buffer's first byte
        self._eof = False
        self.mav = None
        self._last = None  # the latest message read here

    def position(self) -> int:
        return self._buffer_offset + self._at

    def _fill(self) -> bool:
        """More of the file into the buffer; False at its end."""
        if self._eof:
            return False
        data = self.file.read(TLOG_CHUNK)
        if not data:
            self._eof = True
            return False
        self._buffer_offset += self._at
        self._buffer = self._buffer[self._at:] + data
        self._at = 0
        return True

    def next(self):
        """The next message (its ``_timestamp`` the record's stamp), or None
        where the fast path ends: the connection then reads on from
        :meth:`position`."""
        while True:
            buffer, at = self._buffer, self._at
            if len(buffer) - at >= 18:
                magic = buffer[at + 8]
                length = buffer[at + 9]
                if magic == 0xFD:
                    end = at + 8 + 12 + length + (13 if buffer[at + 10] & 1 else 0)
                elif magic == 0xFE:
                    end = at + 8 + 8 + length
                else:
                    return None
                if end <= len(buffer):
                    break
            if not self._fill():
                return None
        if self.mav is None:
            # As mavlogfile does with the first bytes: MAVLink 2 where the
            # first frame is one (it may replace connection.mav).
            if self.connection.first_byte:
                self.connection.auto_mavlink_version(buffer[at + 8:at + 9])
            self.mav = self.connection.mav
        try:
            msg = self.mav.decode(bytearray(buffer[at + 8:end]))
        except Exception:  # a checksum or an id it rejects: pymavlink's to count
            return None
        mtype = msg.get_type()
        if mtype == "BAD_DATA" or mtype.startswith("UNKNOWN_"):
            return None
        msg._timestamp = _TIMESTAMP.unpack_from(buffer, at)[0] * 1.0e-6
        self._at = end
        self._last = msg
        return msg

    def hand_back(self) -> None:
        """The connection reads on from the record the fast path stopped at,
        knowing the latest message (mavlogfile resynchronizes after a bad
        record by the timestamps near the latest good one's)."""
        self.file.seek(self.position())
        if self._last is not None:
            self.connection._last_message = self._last
            self.connection._last_timestamp = self._last._timestamp


class LogReader:
    """A MAVLink log's messages one by one, its faults counted in
    ``counts`` (a SourceCounts): records that fail to decode, bytes skipped,
    a record cut at the end (``truncated``), and a log that is mostly
    garbage refused after its first GARBAGE_SCAN_BYTES."""

    def __init__(self, url: str, counts):
        self.url, self.counts = url, counts
        self.dataflash = not url.lower().endswith(".tlog")
        self.size = os.path.getsize(url)
        self.connection = opened(open_log, url)
        #: A .tlog's fast path, until its first fault (None: pymavlink's
        #: reader alone).
        self._records = None if self.dataflash else TlogRecords(self.connection)
        #: Whether the last record was cut (a .tlog's end mid-record), and
        #: where its last whole record ended.
        self.truncated = False
        self._record_end = 0
        self._garbage_checked = False

    def position(self) -> int:
        if self._records is not None:
            return self._records.position()
        handle = getattr(self.connection, "filehandle", None) or getattr(
            self.connection, "f", None)
        try:
            return int(handle.tell())
        except (AttributeError, OSError, ValueError):
            return int(getattr(self.connection, "offset", 0) or 0)

    def read(self):
        """The next message, or None at the end of the log."""
        records = self._records
        if records is not None:
            msg = records.next()
            if msg is not None:
                self._record_end = records.position()
                if not self._garbage_checked:
                    self._check_garbage()
                return msg
            records.hand_back()
            self._records = None
        connection, counts = self.connection, self.counts
        while True:
            before = getattr(connection, "offset", None)
            try:
                msg = connection.recv_msg()
            except Exception:  # a record pymavlink cannot decode: count it, go on
                counts.undecodable += 1
                if self.position() >= self.size:
                    return None
                continue
            if not self._garbage_checked:  # the first MiB only: off the hot path after
                self._check_garbage()
            if msg is None and not self.dataflash:
                self._note_cut_record()
            elif not self.dataflash:
                self._record_end = connection.f.tell()
            if msg is not None and before is not None and hasattr(msg, "fmt"):
                # DFReader skips what it cannot read without a word (but a
                # print): the bytes read beyond the message's own are skipped.
                skipped = connection.offset - before - msg.fmt.len
                if skipped > 0:
                    counts.bad_records += 1
                    counts.skipped_bytes += skipped
            return msg

    def _note_cut_record(self) -> None:
        """At the end of a .tlog: bytes after its last whole record are a
        record the recording cut (a partial stamp or frame), which pymavlink
        drops without a word: one bad record, and the log is truncated."""
        tail = self.size - self._record_end
        if tail > 0 and not self.truncated:
            self.truncated = True
            self.counts.bad_records += 1
            self.counts.skipped_bytes += tail

    def _check_garbage(self) -> None:
        """A log that is mostly garbage is said early, not after reading it
        all: past GARBAGE_SCAN_BYTES, SourceError where more than
        GARBAGE_SHARE of what was read is bytes skipped or records unread."""
        position = self.position()
        if self._garbage_checked or position < GARBAGE_SCAN_BYTES:
            return
        self._garbage_checked = True
        counts = self.counts
        if not counts.messages:
            raise SourceError(f"{self.url}: no message in its first {position // 1024} KiB "
                              f"({counts.bad_records} bad records): not a log, or "
                              "mostly garbage; not read further")
        if counts.skipped_bytes > GARBAGE_SHARE * position:
            raise SourceError(f"{self.url}: mostly garbage: of its first {position // 1024} KiB, "
                              f"{counts.skipped_bytes // 1024} KiB are no record "
                              f"({counts.messages} messages): not read further")
