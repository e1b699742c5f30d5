# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Estimator inputs from MAVLink, over pymavlink: live links (udp, tcp,
serial URLs as pymavlink takes them) and logs (.tlog, DataFlash .bin).

Which message and record carries which input, in which unit, is the inputs
table's (:data:`orni_aero.onboard.inputs.INPUTS`: each input's MAVLink and
DataFlash carriers; docs/mavlink.md shows it); the flap angle's, from
``mavlink.flap_source``, the messages and records of its kind in
:mod:`orni_aero.flap_sources`, through the decoder
:func:`orni_aero.flap_angles.flap_decoder` builds.

A log's reading imports nothing of :mod:`orni_aero.link` (the live link's
transport, framing, signing, forwarding, autopilot and downlink): those are
imported where a live link is opened, in :meth:`MavlinkSource._open_live`
and the methods only a live link calls.

Messages from other systems (and components, if one is chosen), corrupt
records (pymavlink's BAD_DATA) and records that fail to decode are counted,
never raised. Times are pymavlink's ``_timestamp``: the logging time in a
.tlog, the log's clock in a .bin, the receive time on a live link.
"""

from __future__ import annotations

import math
import os
import time
from collections import Counter, deque
from collections.abc import Iterator

from orni_aero.config import Config, parse_flap_source, stream_rates
from orni_aero.flap_angles import flap_decoder
from orni_aero.flap_sources import FLAP_SOURCES, SERVO
from orni_aero.onboard.events import FLAP, Event
from orni_aero.onboard.inputs import carriers
from orni_aero.onboard.outputs import TELEMETRY_NAMES
from orni_aero.sources.autopilot_clock import AutopilotClock, autopilot_time
from orni_aero.sources.common import (
    PROBLEM_WINDOW_S,
    SourceCounts,
    SourceError,
)
from orni_aero.timing import RateMeter

LOG_SUFFIXES = (".tlog", ".bin", ".log")
#: A log with no record in this many bytes from its start is refused as no
#: log: a file of zeros or of another format would otherwise be read whole.
GARBAGE_SCAN_BYTES = 1 << 20
#: The share of a log's first GARBAGE_SCAN_BYTES that may be bytes skipped.
GARBAGE_SHARE = 0.9
#: What carries the node's own estimates in a log: a ground station's
#: NAMED_VALUE_FLOAT, ArduPilot's DataFlash NVAL (docs/aircraft.md).
ONBOARD_VALUE_TYPES = frozenset({"NAMED_VALUE_FLOAT", "NVAL"})
#: The flap samples whose autopilot time is kept for the downlink (a
#: second and more at the flap rate: an estimate is sent within 0.6 s).
FLAP_TIMES_KEPT = 2048
#: The node's own values a log read holds at most before they are taken
#: (an hour's at the default rate).
ONBOARD_VALUES_KEPT = 65536
#: Message types that carry vehicle telemetry (for choosing the vehicle): a
#: HEARTBEAT, and every message of an input or of a kind of flap source.
VEHICLE_TYPES = {"HEARTBEAT", *carriers("mavlink"),
                 *(message for kind in FLAP_SOURCES.values() for message in kind.messages)}
MAV_TYPE_GCS = 6
#: A HEARTBEAT's autopilot field of a component that is no autopilot (a
#: gimbal, a camera, a companion computer, a ground station).
MAV_AUTOPILOT_INVALID = 8


#: Servo messages are looked at for which channels carry values and change
#: once in this many (a flapping channel changes in every one): what only an
#: error message and a warning need costs a tenth.
SERVO_SCAN_EVERY = 10
#: The most bytes taken from a live link's transport in one read (a UDP
#: datagram whole; what a serial port or TCP stream holds).
READ_BYTES = 65536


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
    _refuse_garbage(path, lower.endswith(".tlog"))
    if lower.endswith(".tlog"):
        return mavutil.mavlogfile(path, robust_parsing=True, source_system=254)
    if lower.endswith(".bin"):
        return DFReader.DFReader_binary(path)
    if DFReader.DFReader_is_text_log(path):
        return DFReader.DFReader_text(path)
    raise SourceError(f"{path}: not a DataFlash text log (a .log file starts with FMT "
                      "lines)")


def _opened(open_url, url: str):
    """``open_url(url)``, its failure a SourceError."""
    try:
        return open_url(url)
    except SourceError:
        raise
    except Exception as exc:  # pymavlink raises many kinds for a bad URL/file
        raise SourceError(f"{url}: cannot open: {exc}") from None


def _refuse_garbage(path: str, tlog: bool) -> None:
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


class MavlinkSource:
    """Reads MAVLink messages and yields estimator input events."""

    #: What the source is: its diagnostic status is named so.
    kind = "mavlink"

    def __init__(self, url: str, cfg: Config, flap_source: str | None = None):
        self.url = url
        self.log = is_log(url)
        if url.lower().endswith(LOG_SUFFIXES) and not self.log:
            raise SourceError(f"{url}: no such log file")
        mav = cfg.mavlink
        self.flap_kind, self.flap_arg = parse_flap_source(flap_source or mav.flap_source)
        self._flap = FLAP_SOURCES[self.flap_kind]
        self._flap_angle = flap_decoder(cfg, self._flap)
        self.counts = SourceCounts()
        self._want_system = mav.system_id or None
        self._want_component = mav.component_id or None
        self._size = os.path.getsize(url) if self.log else 0
        self._best_rank: dict[str, int] = {}
        self._stopped = False
        #: Servo channels whose value changes, in order; the first value of each.
        self.servo_channels_changing: list[int] = []
        self._servo_first_values: dict[int, int] = {}
        self._servo_channels_watched = list(range(1, SERVO.channels + 1))
        self._servo_changing_known = 0
        self._servo_messages = 0
        self.counts.max_jump_s = mav.max_time_jump_s
        if not self.log and os.path.isfile(url):
            raise SourceError(f"{url}: not a log type known here; expected a MAVLink "
                              "telemetry log (.tlog), an ArduPilot DataFlash log (.bin, "
                              ".log), a PX4 log (.ulg) or a rosbag2 bag (.mcap, .db3, a "
                              "bag folder)")
        self._dataflash = self.log and not url.lower().endswith(".tlog")
        self._handlers = self._input_handlers("dataflash" if self._dataflash else "mavlink")
        #: Messages parsed from the link's last read and not yet returned.
        self._parsed: deque = deque()
        #: Bad records of the live link, and echoes, in time: their rates.
        self.bad_rate = RateMeter(window_s=PROBLEM_WINDOW_S)
        self.echo_rate = RateMeter(window_s=PROBLEM_WINDOW_S)
        # A live link: the autopilot's clock, the streams asked of it, the
        # link's health, and the receive rate of each message of the vehicle.
        self.link = None
        self.rates: dict[str, RateMeter] = {}
        #: What the node sent lately (relayed either way, or its own), every
        #: frame it sends by kind, its answers as a component of the vehicle,
        #: MAVLink 2 signing (and a warning about its key file for the node
        #: to say), the forward endpoint: a live link's alone (_open_live).
        self.sent = self.sent_bytes = self.component = None
        self.signing = self.signing_warning = None
        self.forward = None
        self.forward_url = mav.forward_url
        self.strangers = 0
        #: The node's own system and component: what it sends as on a link,
        #: and how a log tells its values from others'.
        self._source_system, self._source_component = mav.source_system, mav.source_component
        self._identity: tuple[int, int] | None = None
        #: The estimates down the link (link.telemetry.Downlink), given
        #: by aero_node; sent by the reader (one thread owns the connection).
        self.downlink = None
        #: A .tlog stamped as live (mavlink.log_time_stamps autopilot): its clock.
        self._log_clock = (AutopilotClock() if self.log and url.lower().endswith(".tlog")
                           and mav.log_time_stamps == "autopilot" else None)
        #: The autopilot time [ms] of the latest flap sample (None: unknown),
        #: and of the latest ones by their time, for the downlink.
        self.flap_boot_ms: int | None = None
        self._flap_autopilot_s: float | None = None
        self._flap_boot_ms_by_time: deque = deque(maxlen=FLAP_TIMES_KEPT)
        #: A log's values that the node itself sent, (time_boot_ms, name,
        #: value) in order, for the replay to take; and their counts by name.
        self.onboard_values: deque = deque(maxlen=ONBOARD_VALUES_KEPT)
        self.onboard_counts: Counter = Counter()
        #: Whether a log's last record was cut (a .tlog's end mid-record),
        #: and where its last whole record ended.
        self.truncated = False
        self._record_end = 0
        self._garbage_checked = False
        if self.log:
            self.connection = _opened(open_log, url)
        else:
            self._open_live(cfg)

    def _open_live(self, cfg: Config) -> None:
        """Open the live link and set up all that is said on it."""
        from orni_aero.link.autopilot import AutopilotLink
        from orni_aero.link.component import Component
        from orni_aero.link.forwarding import Forwarder, SentMessages
        from orni_aero.link.framing import Framer
        from orni_aero.link.signing import link_signing
        from orni_aero.link.telemetry import SentBytes
        from orni_aero.link.transport import RECONNECT_MIN_S, open_link, udp_peers

        mav = cfg.mavlink
        self.connection = _opened(open_link, self.url)
        #: A message seen again that the node sent is an echo, however it
        #: came back.
        self.sent = SentMessages()
        self._framer = Framer()
        self._datagrams = False
        self._autopilot_stamps = mav.time_stamps == "autopilot"
        self.sent_bytes = SentBytes()
        #: The node as a component of the vehicle: its answers to what is
        #: addressed to it (link.component).
        self.component = Component()
        #: udpin: the autopilot's address once heard (the node sends to it
        #: alone, and drops datagrams from other addresses but
        #: mavlink.udp_peers), and what was dropped.
        self._udp_server = False
        self._peer: tuple[str, int] | None = None
        self._peer_heard = -math.inf
        self._extra_peers = udp_peers(mav.udp_peers)
        self._reconnect_delay = RECONNECT_MIN_S
        self._reconnect_at = math.inf
        #: MAVLink 2 signing of a live link (mavlink.signing.*).
        self.signing, self.signing_warning = link_signing(cfg)
        self.link = AutopilotLink(stream_rates(mav.stream_rates),
                                  self._flap.stream_message(self.flap_arg),
                                  mav.request_streams)
        self._connected()
        #: mavlink.forward_url: a ground station or MAVROS sharing the link.
        if mav.forward_url != "-":
            self.forward = Forwarder(self.url, mav.forward_url, self.sent, self.echo_rate,
                                     mav.forward_to_autopilot, self.signing)
            self.forward.component = self.component

    @property
    def forwarded(self) -> list[int]:
        """Messages forwarded to the endpoint, and from it."""
        return self.forward.forwarded if self.forward is not None else [0, 0]

    # -- progress (logs) ------------------------------------------------------------

    @property
    def size(self) -> int:
        return self._size

    def position(self) -> int:
        handle = getattr(self.connection, "filehandle", None) or getattr(
            self.connection, "f", None)
        try:
            return int(handle.tell())
        except (AttributeError, OSError, ValueError):
            return int(getattr(self.connection, "offset", 0) or 0)

    # -- message handlers ---------------------------------------------------------

    def _flap_handlers(self, raw_values: dict) -> dict:
        """A handler per message of the flap source: an Event(t, FLAP, angle)
        where the message carries the source's value (the table's raw value,
        through its decoder), none where it does not."""
        def handler_of(raw_value):
            def handler(m, t):
                raw = raw_value(m)
                angle = None if raw is None else self._flap_angle(t, raw)
                return [] if angle is None else [Event(t, FLAP, angle)]
            return handler
        return {mtype: handler_of(raw_value) for mtype, raw_value in raw_values.items()}

    def _carried(self, carried: list) -> callable:
        """A handler for one message type of the inputs' table
        (``onboard/inputs.py``): an event for each input it carries. Of an
        input that several messages carry (ranked), only the best one seen
        so far gives events, so that one source of each input is used."""
        best = self._best_rank
        if len(carried) == 1 and carried[0][1].rank is None:  # the usual: one input, as is
            kind, value_of = carried[0][0], carried[0][1].value

            def alone(m, t):
                value = value_of(m)
                return [] if value is None else [Event(t, kind, value)]
            return alone

        def handler(m, t):
            events = []
            for kind, carrier in carried:
                rank = carrier.rank
                if rank is not None:
                    if rank > best.get(kind, rank):
                        continue
                    best[kind] = rank
                value = carrier.value(m)
                if value is not None:
                    events.append(Event(t, kind, value))
            return events
        return handler

    def _input_handlers(self, which: str) -> dict:
        """MAVLink message (``mavlink``) or DataFlash record (``dataflash``)
        type -> function(msg, t) returning events: the inputs' table's
        carriers, and the flap source's messages."""
        flap = getattr(self._flap, which)
        if flap is None:
            raise SourceError(f"{self.url}: {self._flap.dataflash_missing}")
        handlers = {message: self._carried(carried)
                    for message, carried in carriers(which).items()}
        return handlers | self._flap_handlers(flap(self.flap_arg))

    # -- reading -------------------------------------------------------------------

    def _accept(self, msg, mtype: str) -> bool:
        """Selection by system and component id (DataFlash records have none)."""
        if self._dataflash:
            return True
        try:
            system, component = msg.get_srcSystem(), msg.get_srcComponent()
        except AttributeError:
            return True
        if self.counts.system_id is None:
            if self._want_system is not None:
                self.counts.system_id = self._want_system
            elif mtype in VEHICLE_TYPES and system not in (0, 255) and not (
                    mtype == "HEARTBEAT" and (getattr(msg, "type", None) == MAV_TYPE_GCS
                                              or msg.autopilot == MAV_AUTOPILOT_INVALID)):
                self.counts.system_id = system
            else:
                return False
        if system != self.counts.system_id or (
                self._want_component is not None and component != self._want_component):
            self.counts.other_system += 1
            return False
        return True

    def read(self, blocking: bool = False):
        """The next message (None at the end of a log, or after 0.1 s without
        one on a live link), counted. A live link that fails is reopened with
        a backoff."""
        if not self.log:
            return self._read_link(blocking)
        connection = self.connection
        while True:
            before = getattr(connection, "offset", None)
            try:
                msg = connection.recv_msg()
            except Exception:  # a record pymavlink cannot decode: count it, go on
                self.counts.undecodable += 1
                if self.position() >= self._size:
                    return None
                continue
            if not self._garbage_checked:  # the first MiB only: off the hot path after
                self._check_garbage()
            if msg is None and not self._dataflash:
                self._note_cut_record()
            elif not self._dataflash:
                self._record_end = connection.f.tell()
            if msg is not None and before is not None and hasattr(msg, "fmt"):
                # DFReader skips what it cannot read without a word (but a
                # print): the bytes read beyond the message's own are skipped.
                skipped = connection.offset - before - msg.fmt.len
                if skipped > 0:
                    self.counts.bad_records += 1
                    self.counts.skipped_bytes += skipped
            return msg

    def _note_cut_record(self) -> None:
        """At the end of a .tlog: bytes after its last whole record are a
        record the recording cut (a partial stamp or frame), which pymavlink
        drops without a word: one bad record, and the log is truncated."""
        tail = self._size - self._record_end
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
        skipped = self.counts.skipped_bytes
        if not self.counts.messages:
            raise SourceError(f"{self.url}: no message in its first {position // 1024} KiB "
                              f"({self.counts.bad_records} bad records): not a log, or "
                              "mostly garbage; not read further")
        if skipped > GARBAGE_SHARE * position:
            raise SourceError(f"{self.url}: mostly garbage: of its first {position // 1024} KiB, "
                              f"{skipped // 1024} KiB are no record ({self.counts.messages} "
                              "messages): not read further")

    def _read_link(self, blocking: bool):
        from orni_aero.link.transport import RECONNECT_MIN_S, LinkLostError, open_link
        link = self.link
        now = time.time()
        if link.health.state != "connected":
            if now < self._reconnect_at:
                time.sleep(min(0.1, self._reconnect_at - now))
                return None
            try:
                self.connection = open_link(self.url)
            except Exception as exc:  # the same kinds as at the start
                self._lost(f"cannot reopen: {exc}", now)
                return None
            self._reconnect_delay = RECONNECT_MIN_S
            self._connected()
        if link.target is not None and self._identity is None:
            self._take_identity()  # before anything but a HEARTBEAT goes out
        if self.signing is not None:
            self.signing.keep_time(now)
        link.tick(now)
        if link.target is not None and self.downlink is not None:
            self._downlink(now)
        if self.forward is not None:
            self.forward.to_link(self.connection)
        try:
            msg = self._receive(0.1 if self.forward is None else 0.01, blocking)
            if msg is not None and self.sent.on_link(msg):
                self.echo_rate.note(now)
                return None  # what the node sent, looped back by the network
            if msg is not None and self.component.take(msg, self.connection.mav,
                                                       self._signed(msg)):
                return None  # the node's alone: answered, not forwarded
            if msg is not None and self.forward is not None:
                self.forward.routes.heard("link", msg)
                self.forward.to_endpoint(msg)
            return msg
        except LinkLostError as exc:
            self._lost(str(exc), now)
        except OSError as exc:  # a serial device unplugged, a socket closed
            self._lost(f"{type(exc).__name__}: {exc}", now)
        except Exception:  # bytes pymavlink cannot decode: count them, go on
            self.counts.undecodable += 1
        return None

    def serve_parameters(self, server) -> None:
        """The node's tunables on the MAVLink parameter protocol
        (link.parameters.ParameterServer), answered as its component."""
        if self.component is not None:
            self.component.parameters = server

    def _sending(self, mavmsg, *_) -> None:
        """pymavlink's send callback: each frame the node itself sends is
        remembered (an echo of it is dropped) and counted against the
        budget (telemetry.max_bytes_per_s)."""
        self.sent.own(mavmsg)
        self.sent_bytes.note(mavmsg)

    def _signed(self, msg) -> bool:
        """Whether a frame may change the node's settings: signed and passed,
        where the link is signed; any, where it is not."""
        return self.signing is None or msg.get_signed()

    def _receive(self, timeout: float, blocking: bool):
        """The next message of the live link, or None (after ``timeout`` [s]
        without one where ``blocking``).

        Not pymavlink's recv_match: at 500 flap samples a second its
        per-message path (a read of the transport for every message, even
        while parsed ones wait, and a copy of each message with an instance
        field, SERVO_OUTPUT_RAW, into per-system tables that nothing here
        reads) costs about as much as the parsing. Here what the transport
        holds is read at once and parsed at once (``parse_buffer``), and each
        message is stamped with its receive time (``_timestamp``, as
        recv_match does; here the time its bytes were read)."""
        if self._parsed:
            return self._parsed.popleft()
        connection = self.connection
        # Blocking, wait before reading: at the flap rate each datagram comes
        # alone, and a read of an empty port costs a system call and, in
        # pymavlink, an exception (a wait on a port with data returns at once).
        if blocking and not connection.select(timeout):
            return None
        if self._udp_server:
            data, address = self._receive_datagram(connection)
        else:
            data, address = connection.recv(READ_BYTES), None
        if not data:
            return None
        received = time.time()  # when the bytes were read, before the parsing
        if connection.first_byte:  # MAVLink 1 or 2, from the first frame (it may
            connection.auto_mavlink_version(data)  # replace connection.mav)
        framer = self._framer
        bad = framer.bad
        messages = framer.feed(connection.mav, data, self._datagrams)
        if framer.bad != bad:
            self.counts.bad_records += framer.bad - bad
            self.bad_rate.note(received)
        if not messages:
            return None
        for msg in messages:
            msg._timestamp = received
            msg._peer = address
        if address is not None and address == self._peer:
            self._peer_heard = received
        self._parsed.extend(messages[1:])
        return messages[0]

    def _receive_datagram(self, connection) -> tuple[bytes, tuple | None]:
        """A datagram of a udpin link, and its sender. Once the autopilot is
        heard, one from any other address (but mavlink.udp_peers) is dropped
        and counted (``strangers``): pymavlink's udpin would answer every
        address it ever heard from, so one stray byte made a stranger hear
        all the node sends. After RESTREAM_SILENCE_S without the autopilot
        the address is free again (it may come back on another port)."""
        from orni_aero.link.autopilot import RESTREAM_SILENCE_S
        try:
            data, address = connection.port.recvfrom(READ_BYTES)
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            return b"", None
        peer = self._peer
        if peer is not None and address != peer and address not in self._extra_peers:
            if time.time() - self._peer_heard < RESTREAM_SILENCE_S:
                self.strangers += 1
                return b"", None
            self._peer = None  # the autopilot silent: it may be heard anew
            connection.clients.clear()
        if peer is None:
            connection.clients.add(address)  # as pymavlink: heard, so answered
            connection.clients_last_alive[address] = time.time()
        return data, address

    def _lock_peer(self, address: tuple[str, int] | None) -> None:
        """The autopilot is heard at ``address``: the node sends to it (and
        to mavlink.udp_peers) alone."""
        if not self._udp_server or address is None:
            return
        self._peer, self._peer_heard = address, time.time()
        clients = self.connection.clients
        clients.clear()
        clients.update({address, *self._extra_peers})
        for peer in clients:
            self.connection.clients_last_alive[peer] = time.time()

    def _take_identity(self) -> None:
        """The vehicle is heard: the node sends as a component of it
        (mavlink.source_system 0: the vehicle's system id), as MAVLink's
        routing wants of a companion."""
        connection = self.connection
        connection.source_system = self._source_system or self.link.target[0]
        connection.source_component = self._source_component
        mav = connection.mav
        mav.srcSystem, mav.srcComponent = connection.source_system, self._source_component
        self._identity = (mav.srcSystem, mav.srcComponent)
        self.component.identity = self.link.identity = self._identity

    @property
    def identity(self) -> tuple[int, int] | None:
        """(system, component) the node sends as, once the vehicle is heard."""
        return self._identity

    def _downlink(self, now: float) -> None:
        offset = self.link.clock.offset()

        def boot_ms(estimate) -> int:
            # time_boot_ms: the autopilot time of the flap sample the estimate
            # is of (a replay of the log finds it so); else the autopilot's
            # time now, where the link knows it.
            known = self.boot_ms_of(estimate.time)
            if known is not None:
                return known
            return int((now - offset) * 1000) & 0xFFFFFFFF if offset is not None else 0
        extra = (self.forward.endpoint.write,) if self.forward is not None else ()
        try:
            self.downlink.tick(now, self.connection.mav, boot_ms, extra)
        except OSError:  # a send that fails is the link's trouble: the read finds it
            pass

    def _connected(self) -> None:
        """A (re)opened live link: its own sends remembered (an echo of them
        is dropped), its framing fresh, the autopilot asked again; until the
        vehicle is heard the node sends only its HEARTBEAT, as system 254
        unless mavlink.source_system says otherwise."""
        from pymavlink import mavutil

        from orni_aero.link.framing import Framer
        connection = self.connection
        # On the connection too: pymavlink makes a new MAVLink from them when
        # the link turns out to speak MAVLink 2.
        connection.source_system = self._source_system or 254
        connection.source_component = self._source_component
        if self.signing is not None:
            self.signing.set_up(connection, "link")
        mav = connection.mav
        mav.srcSystem, mav.srcComponent = connection.source_system, self._source_component
        self._identity = self.component.identity = self.link.identity = None
        mav.set_send_callback(self._sending)
        self._datagrams = isinstance(self.connection, mavutil.mavudp)
        self._udp_server = self._datagrams and self.connection.udp_server
        if self._udp_server and self._peer is not None:
            self._lock_peer(self._peer)  # a reopened port: the autopilot as before
        self._framer = Framer()
        self.link.connected(self.connection)

    @property
    def forward_echoes(self) -> int:
        return self.sent.echoes if self.sent is not None else 0

    def _lost(self, why: str, now: float) -> None:
        """The link failed: close it, and try again after the backoff."""
        from orni_aero.link.transport import RECONNECT_MAX_S
        if self.link.health.state == "connected":
            self.link.lost(why)
        try:
            self.connection.close()
        except Exception:  # closing a broken link may fail too; it is gone either way
            pass
        self._reconnect_at = now + self._reconnect_delay
        self._reconnect_delay = min(RECONNECT_MAX_S, 2 * self._reconnect_delay)

    def events(self, blocking: bool = False) -> Iterator[Event]:
        """Input events in the order of the messages. A log ends at its end; a
        live link ends when ``stop()`` is called. A log's time is trusted where
        it agrees with its neighbours (SourceCounts.trusted)."""
        counts, handlers = self.counts, self._handlers
        messages = self._messages(blocking)
        log = self.log
        if log:
            messages = counts.trusted(messages)
        for t, msg, mtype in messages:
            if log and mtype in ONBOARD_VALUE_TYPES:
                self._note_onboard_value(msg, mtype)
            handler = handlers.get(mtype)
            if handler is None:
                continue
            try:
                produced = handler(msg, t)
            except (AttributeError, TypeError, ValueError, IndexError):
                counts.undecodable += 1
                continue
            for event in produced:
                counts.events[event.kind] += 1
                if event.kind == FLAP and (log or self.downlink is not None):
                    self._note_flap_boot_ms(msg, mtype, event.time)  # the loop's key
                yield event

    # -- the node's own estimates, and the flap samples they are of ------------

    def _note_flap_boot_ms(self, msg, mtype: str, t: float) -> None:
        """The autopilot time [ms] of the flap sample just read (None where
        its message has none): what the node's telemetry names an estimate
        by (time_boot_ms), so that a replay finds the estimate it is of."""
        if self._dataflash:
            raw = getattr(msg, "TimeUS", None)
            seconds = raw * 1e-6 if isinstance(raw, (int, float)) else None
        else:
            seconds = autopilot_time(msg, mtype, self._flap_autopilot_s)
        self._flap_autopilot_s = seconds if seconds is not None else self._flap_autopilot_s
        self.flap_boot_ms = round(seconds * 1000) & 0xFFFFFFFF if seconds is not None else None
        if self.downlink is not None:
            self._flap_boot_ms_by_time.append((t, self.flap_boot_ms))

    def boot_ms_of(self, t: float) -> int | None:
        """The autopilot time [ms] of the flap sample at ``t`` (an estimate's
        time), among the latest read; None where it is not known."""
        for time_, boot_ms in reversed(self._flap_boot_ms_by_time):
            if time_ == t:
                return boot_ms
            if time_ < t:
                break
        return None

    def _note_onboard_value(self, msg, mtype: str) -> None:
        """A value the node itself sent, logged: kept for the replay to
        compare, counted by name."""
        value = onboard_value(msg, mtype, self._source_component)
        if value is not None:
            self.onboard_counts[value[1]] += 1
            self.onboard_values.append(value)

    def _messages(self, blocking: bool):
        """(time, message, type) of each message of the vehicle, counted; a
        live message's time is its autopilot time on this clock."""
        counts = self.counts
        while not self._stopped:
            msg = self.read(blocking)
            if msg is None:
                if self.log:
                    return
                continue
            mtype = msg.get_type()
            if mtype.startswith("UNKNOWN_") and not self.log:
                counts.unknown_ids += 1  # a live link's raw frame: forwarded, not read
                continue
            if mtype == "BAD_DATA" or mtype.startswith("UNKNOWN_"):
                # Corrupt bytes; or a message id no dialect here knows, whose
                # checksum cannot be checked (garbage passes as one).
                counts.bad_records += 1
                if self.log:
                    counts.skipped_bytes += len(getattr(msg, "data", b"") or b"")
                continue
            counts.messages += 1
            counts.by_type[mtype] += 1
            if mtype == "SERVO_OUTPUT_RAW" or mtype == "RCOU":
                self._servo_messages += 1
                if self._servo_messages % SERVO_SCAN_EVERY == 1:
                    self._note_servo_channels(msg, mtype)
            t = getattr(msg, "_timestamp", None)
            if t is None or not math.isfinite(t):
                continue
            if not self._accept(msg, mtype):  # every message: selection, counts
                continue
            if self.link is not None:
                t = self._live_time(msg, mtype, t)
                if t is None:
                    continue
                counts.note_time(t)
            elif self._log_clock is not None:
                t = self._log_time(msg, mtype, t)
                if t is None:
                    continue
            yield t, msg, mtype

    def _note_servo_channels(self, msg, mtype: str) -> None:
        """Which servo channels carry a value (not 0, not UINT16_MAX), and
        which change: for the messages that say which channel to choose when
        the configured one never does. Each channel is looked at until it has
        changed, in one servo message of SERVO_SCAN_EVERY."""
        first = self._servo_first_values
        for channel in self._servo_channels_watched:
            value = getattr(msg, f"servo{channel}_raw" if mtype == "SERVO_OUTPUT_RAW"
                            else f"C{channel}", 0)
            if not value or value == 65535:
                continue
            seen = first.setdefault(channel, value)
            if seen is value or seen == value:
                continue
            self.servo_channels_changing.append(channel)
        if len(self.servo_channels_changing) != self._servo_changing_known:
            self._servo_changing_known = len(self.servo_channels_changing)
            self._servo_channels_watched = [c for c in self._servo_channels_watched
                                            if c not in self.servo_channels_changing]

    @property
    def servo_channels_set(self) -> list[int]:
        return sorted(self._servo_first_values)

    def _live_time(self, msg, mtype: str, received: float) -> float:
        """A live message's time: its autopilot time on this clock where it
        has one (and mavlink.time_stamps is autopilot), else its receive time;
        None in the clock's first moments (autopilot.USE_AFTER_S)."""
        link = self.link
        target = link.target
        link.heard(msg, mtype, received)
        if link.target != target:
            self._lock_peer(getattr(msg, "_peer", None))
        if mtype == "SYSTEM_TIME" and self.signing is not None:
            self.signing.autopilot_time(msg.time_unix_usec)
        meter = self.rates.get(mtype)
        if meter is None:
            meter = self.rates[mtype] = RateMeter()
        meter.note(received)
        if not self._autopilot_stamps:
            return received
        autopilot = autopilot_time(msg, mtype, link.clock.last_autopilot_time)
        if autopilot is None:
            return received
        reboots = link.clock.reboots
        t = self._settled(link.clock, link.clock.local_time(autopilot, received))
        if link.clock.reboots != reboots:
            link.rebooted()
        return t

    def _log_time(self, msg, mtype: str, logged: float) -> float:
        """A .tlog message's time as aero_node stamped it live: its autopilot
        time on the logging clock (the same least-delay mapping), where it
        has one; else the logging time (None in the clock's first moments, as
        live). A ground station's logging times carry the radio's jitter;
        the autopilot's do not."""
        clock = self._log_clock
        autopilot = autopilot_time(msg, mtype, clock.last_autopilot_time)
        if autopilot is None:
            return logged
        return self._settled(clock, clock.local_time(autopilot, logged))

    def _settled(self, clock: AutopilotClock, t: float) -> float | None:
        """``t``, or None (counted) in the clock's first moments after a
        (re)start (autopilot.USE_AFTER_S), live and in a log alike."""
        if clock.settled:
            return t
        self.counts.clock_settling += 1
        return None

    def stamping(self) -> str:
        """What live samples are stamped with, for diagnostics."""
        if not self._autopilot_stamps:
            return "receive time (mavlink.time_stamps)"
        if self.link.clock.samples == 0:
            return "receive time (no autopilot time seen yet)"
        source = "TIMESYNC" if self.link.timesync_answers else "least-delay offset"
        return f"autopilot time ({source}); receive time for messages without one"

    def stop(self) -> None:
        self._stopped = True
        if self.forward is not None:
            self.forward.close()

    def describe_contents(self) -> str:
        """What was read, for an error about a missing source."""
        types = ", ".join(f"{t} {n}" for t, n in self.counts.by_type.most_common(12))
        return (f"{self.counts.messages} messages ({types or 'none'}); "
                f"{self.counts.bad_records} bad records")

    def check_flap_source(self) -> None:
        """After reading: a log that gave no flap sample says what it has;
        of servo channels, which ones carry values."""
        if self.counts.events[FLAP]:
            return
        servo = "SERVO_OUTPUT_RAW" if not self._dataflash else "RCOU"
        # The messages of the flap source's kind (flap_sources.py).
        wanted = " or ".join(self._flap.dataflash(self.flap_arg) if self._dataflash
                             else self._flap.messages)
        spec = f"{self.flap_kind}:{self.flap_arg}"
        servo_messages = self.counts.by_type[servo]
        if self.flap_kind == "servo" and servo_messages:
            carrying = sorted(self.servo_channels_set)
            raise SourceError(
                f"{self.url}: no flap samples for flap source {spec}: servo channel "
                f"{self.flap_arg} is never set in the {servo_messages} {servo} messages; "
                + (f"channels that carry values: {', '.join(map(str, carrying))} "
                   "(--flap-source servo:N)"
                   if carrying else "no channel carries a value"))
        raise SourceError(
            f"{self.url}: no flap samples for flap source {spec} ({wanted}); "
            f"the log has {self.describe_contents()}")


