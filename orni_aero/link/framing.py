# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""MAVLink frames out of a live link's bytes, resynchronized after a bad
one from the byte after its start.

pymavlink's parser, given a bad frame, drops the whole length the frame's
header claims: a garbage datagram whose stray 0xFD claims 200 bytes eats
the valid frames of the datagrams after it (600 garbage datagrams a second
beside 200 valid ones cost more than half of those). Here a frame is taken
only where its checksum holds (``mav.decode``); where it does not, the scan
goes on from the next byte, so a valid frame is found wherever it starts.
A UDP datagram holds whole frames: the unfinished tail of one is joined to
the next only where that next datagram does not start a valid frame of its
own (a frame split across datagrams, as a serial-to-UDP bridge may send,
stays supported). A stream (TCP, serial) is joined always.
"""

from __future__ import annotations

import re

MAGIC_V1, MAGIC_V2 = 0xFE, 0xFD
#: A frame's bytes beyond its payload: MAVLink 1 (6 of header, 2 of CRC),
#: MAVLink 2 (10 and 2), and a MAVLink 2 signature.
OVERHEAD_V1, OVERHEAD_V2, SIGNATURE = 8, 12, 13
IFLAG_SIGNED = 0x01
_MAGIC = re.compile(b"[\xfd\xfe]")
#: What pymavlink's decode raises for a frame that signing refuses.
INVALID_SIGNATURE = "Invalid signature"


class Framer:
    """Messages of a live link's reads, in order. ``bad`` counts what was
    not a frame: a run of bytes before a start byte, a start byte whose
    frame fails its checksum, an unfinished tail dropped."""

    def __init__(self):
        self.bad = 0
        self._tail = b""

    def feed(self, mav, data: bytes, datagram: bool) -> list:
        """The messages that ``data`` completes, decoded by ``mav`` (a
        pymavlink MAVLink). ``datagram``: data is one UDP datagram."""
        if self._tail:
            tail, self._tail = self._tail, b""
            if datagram:
                messages, starts_frame, rest, bad = self._frames(mav, data)
                if starts_frame:  # the tail before was no frame's start
                    self.bad += 1 + bad
                    self._tail = rest
                    return messages
            data = tail + data
        messages, _, self._tail, bad = self._frames(mav, data)
        self.bad += bad
        return messages

    @staticmethod
    def _frames(mav, data: bytes) -> tuple[list, bool, bytes, int]:
        """(messages, whether data starts with one, the unfinished tail, the
        bad records) of ``data``."""
        out, decode, i, n = [], mav.decode, 0, len(data)
        starts_frame, bad = False, 0
        while i < n:
            start = data[i]
            if start != MAGIC_V2 and start != MAGIC_V1:
                found = _MAGIC.search(data, i + 1)
                i = found.start() if found else n
                bad += 1
                continue
            if n - i < 3:
                return out, starts_frame, data[i:], bad
            if start == MAGIC_V2:
                flags = data[i + 2]
                if flags & ~IFLAG_SIGNED:  # an incompatibility flag nobody defines
                    bad += 1
                    i += 1
                    continue
                size = data[i + 1] + OVERHEAD_V2 + (SIGNATURE if flags & IFLAG_SIGNED else 0)
            else:
                size = data[i + 1] + OVERHEAD_V1
            if n - i < size:
                return out, starts_frame, data[i:], bad
            try:
                msg = decode(bytearray(data[i:i + size]))
            except Exception as exc:  # pymavlink's MAVError, and what a bad payload raises
                if str(exc) == INVALID_SIGNATURE:
                    # A whole frame (its checksum held) whose signature the
                    # link refuses: dropped, counted by the signing.
                    i += size
                    continue
                msg = None
            # An unknown message id has no checksum that can be checked:
            # garbage passes as one. It is a frame (forwarded raw, as a router
            # does) only where it ends the data or the next frame starts right
            # after it; else it is no frame to skip over.
            if msg is not None and msg.get_type().startswith("UNKNOWN_") and not (
                    i + size == n or data[i + size] in (MAGIC_V1, MAGIC_V2)):
                msg = None
            if msg is None:
                bad += 1
                i += 1
                continue
            if i == 0:
                starts_frame = True
            out.append(msg)
            i += size
        return out, starts_frame, b"", bad
