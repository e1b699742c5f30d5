# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""MAVLink logs as files: which paths are logs (.tlog, DataFlash .bin and
text .log), their opening by their readers (never through pymavlink's URL
parser), a file of garbage refused before it is read, and the node's own
values in a log (what it sent, logged by a ground station or ArduPilot)."""

from __future__ import annotations

import os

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
