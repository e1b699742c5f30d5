# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Estimator inputs from MAVLink, over pymavlink: live links (udp, tcp,
serial URLs as pymavlink takes them) and logs (.tlog, DataFlash .bin).

Mapping (MAVLink message / DataFlash record):

* airspeed: VFR_HUD.airspeed or AIRSPEED.airspeed / ARSP.Airspeed, CTUN.As;
* attitude (body pitch, and roll and yaw for the imu topic): ATTITUDE / ATT
  (degrees in DataFlash);
* air data: SCALED_PRESSURE.press_abs (hPa) and .temperature (cdegC) /
  BARO.Press (Pa) and .Temp (degC);
* climb rate: VFR_HUD.climb, else LOCAL_POSITION_NED.vz or
  GLOBAL_POSITION_INT.vz (down positive) / XKF1.VD (down), else BARO.CRt;
* specific force: SCALED_IMU, SCALED_IMU2 (mG), HIGHRES_IMU (m/s^2) / IMU
  AccX, AccY, AccZ (m/s^2), all FRD, as REP 103 FLU;
* flap angle, from ``mavlink.flap_source``: the messages and records of its
  kind in :mod:`orni_aero.flap_sources` (servo:N, named:NAME, rpm:N),
  through the decoder :func:`orni_aero.aircraft.flap_decoder` builds.

Messages from other systems (and components, if one is chosen), corrupt
records (pymavlink's BAD_DATA) and records that fail to decode are counted,
never raised. Times are pymavlink's ``_timestamp``: the logging time in a
.tlog, the log's clock in a .bin, the receive time on a live link.
"""

from __future__ import annotations

import errno
import math
import os
import socket
import time
from collections import Counter, deque
from collections.abc import Iterator
from dataclasses import dataclass, field

from orni_aero.config import Config, parse_flap_source, stream_rates
from orni_aero.errors import InputError
from orni_aero.flap_angles import flap_decoder
from orni_aero.flap_sources import FLAP_SOURCES, SERVO
from orni_aero.mavlink.framing import Framer
from orni_aero.mavlink.link import AutopilotLink, autopilot_time
from orni_aero.onboard.events import AIRSPEED, FLAP, Event
from orni_aero.onboard.inputs import carriers
from orni_aero.timing import RateMeter

LOG_SUFFIXES = (".tlog", ".bin", ".log")
#: Message types that carry vehicle telemetry (for choosing the vehicle): a
#: HEARTBEAT, and every message of an input or of a kind of flap source.
VEHICLE_TYPES = {"HEARTBEAT", *carriers("mavlink"),
                 *(message for kind in FLAP_SOURCES.values() for message in kind.messages)}
MAV_TYPE_GCS = 6


#: A step back in a log's time stamps larger than this [s] is a jump (smaller
#: ones are the jitter of interleaved messages).
TIME_REVERSAL_S = 1.0
#: A jump forward larger than this [s] is a jump too, unless
#: mavlink.max_time_jump_s says otherwise.
MAX_TIME_JUMP_S = 5.0
#: A jump is believed (a new segment of the log: logs concatenated, a
#: reboot, a pause) once this many messages in a row agree with the new time;
#: fewer are records with a corrupt stamp, dropped and counted.
JUMP_CONFIRMATIONS = 3


class SourceError(InputError):
    """The log or link cannot give what was asked (with what it does have)."""


@dataclass
class SourceCounts:
    """What the source read: every message, by type, and what went wrong;
    and the log's time, trusted where it agrees with its neighbours
    (:meth:`trusted`)."""

    messages: int = 0
    bad_records: int = 0
    undecodable: int = 0
    other_system: int = 0
    by_type: Counter = field(default_factory=Counter)
    events: Counter = field(default_factory=Counter)
    first_time: float = math.nan
    last_time: float = math.nan
    system_id: int | None = None
    #: Jumps of the log's clock, back by more than TIME_REVERSAL_S and forward
    #: by more than the largest jump, each confirmed by JUMP_CONFIRMATIONS
    #: messages: each starts a new segment of the log.
    time_reversals: int = 0
    time_jumps: int = 0
    #: Messages whose stamp agreed with neither the log's time nor a new one
    #: (a corrupt stamp): dropped.
    time_outliers: int = 0
    #: Bytes a log reader skipped as unreadable (DataFlash), in bad_records too.
    skipped_bytes: int = 0
    max_jump_s: float = MAX_TIME_JUMP_S
    _earlier_segments_s: float = 0.0
    _segment_start: float = math.nan

    @property
    def segments(self) -> int:
        """Segments of the log so far (0 before its first message)."""
        if math.isnan(self.first_time):
            return 0
        return 1 + self.time_reversals + self.time_jumps

    def _agrees(self, t: float, after: float) -> bool:
        return -TIME_REVERSAL_S <= t - after <= self.max_jump_s

    def _accept(self, t: float) -> None:
        if math.isnan(self.first_time):
            self.first_time = self._segment_start = self.last_time = t
        else:
            self.last_time = max(self.last_time, t)

    def _start_segment(self, t: float) -> None:
        if t < self.last_time:
            self.time_reversals += 1
        else:
            self.time_jumps += 1
        self._earlier_segments_s += self.last_time - self._segment_start
        self._segment_start = self.last_time = t

    def trusted(self, items):
        """The (time, payload) items whose time agrees with the log's: a
        jump, forward or back, is held until JUMP_CONFIRMATIONS items in a
        row agree with it (a new segment: :attr:`segments` counts it before
        its first item comes out), and items that agree with neither are
        dropped (``time_outliers``). Never waits longer than those few items."""
        held: list = []
        for item in items:
            t = item[0]
            if math.isnan(self.first_time) or (not held and self._agrees(t, self.last_time)):
                self._accept(t)
                yield item
            elif held and self._agrees(t, self.last_time):
                self.time_outliers += len(held)  # the jump was a few bad stamps
                held = []
                self._accept(t)
                yield item
            elif held and self._agrees(t, held[-1][0]):
                held.append(item)
                if len(held) >= JUMP_CONFIRMATIONS:
                    self._start_segment(held[0][0])
                    for earlier in held:
                        self._accept(earlier[0])
                        yield earlier
                    held = []
            else:
                self.time_outliers += len(held)
                held = [item]
        self.time_outliers += len(held)

    def note_time(self, t: float) -> None:
        """A time trusted as it is (a live link's clock)."""
        self._accept(t)

    @property
    def duration_s(self) -> float:
        """The time the log covers: the sum over its segments."""
        if math.isnan(self.first_time):
            return 0.0
        return self._earlier_segments_s + self.last_time - self._segment_start


class LinkLostError(OSError):
    """The other end closed the link."""


#: The backoff between attempts to reopen a failed link [s].
RECONNECT_MIN_S, RECONNECT_MAX_S = 0.5, 5.0


def open_link(url: str):
    """A live link by pymavlink's URL forms. TCP goes through a connection
    that reports the server going away (pymavlink's own prints a line and
    returns nothing, for ever, as fast as it is called)."""
    from pymavlink import mavutil

    class QuietTcp(mavutil.mavtcp):
        def handle_eof(self):
            raise LinkLostError("the TCP server closed the connection")

        def handle_disconnect(self):
            raise LinkLostError("the TCP connection was reset")

    if url.startswith("tcp:"):
        return QuietTcp(url[4:], source_system=254, retries=0)
    listening = listening_udp_port(url)
    if listening is not None:
        claim_udp_port(url, *listening)
    connection = mavutil.mavlink_connection(url, robust_parsing=True, source_system=254)
    if listening is not None:
        # pymavlink binds with SO_REUSEADDR, which lets a second process bind
        # the port and take every datagram from the first. Cleared, a later
        # bind of the port fails (Linux checks the flag of the bound socket).
        connection.port.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 0)
    return connection


def listening_udp_port(url: str) -> tuple[str, int] | None:
    """(host, port) that a udpin (or udp) URL listens on; None for another."""
    endpoint = _endpoint(url)
    if endpoint is None or not url.startswith(("udpin:", "udp:")):
        return None
    try:
        return endpoint[1], int(endpoint[2])
    except ValueError:
        return None


def claim_udp_port(url: str, host: str, port: int) -> None:
    """Refuse a udpin port that a socket of another process holds: a test
    bind without SO_REUSEADDR fails where one is bound (a second aero_node or
    mavlink_bridge, MAVProxy, a ground station)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise SourceError(f"{url}: UDP port {port} is in use by another process "
                                  "(another aero_node or mavlink_bridge, a ground station): "
                                  "two readers of one port starve each other; choose "
                                  "another port or stop the other") from None
            raise


#: Servo messages are looked at for which channels carry values and change
#: once in this many (a flapping channel changes in every one): what only an
#: error message and a warning need costs a tenth.
SERVO_SCAN_EVERY = 10
#: The most bytes taken from a live link's transport in one read (a UDP
#: datagram whole; what a serial port or TCP stream holds).
READ_BYTES = 65536


def _endpoint(url: str) -> tuple[str, str, str] | None:
    """(protocol, host, port) of a network URL, None for another link."""
    protocol, _, rest = url.partition(":")
    if protocol not in ("udp", "udpin", "udpout", "udpbcast", "tcp", "tcpin"):
        return None
    host, _, port = rest.rpartition(":")
    return ("udp" if protocol.startswith("udp") else "tcp"), host, port


def _addresses(host: str) -> set[str] | None:
    """The IPv4 addresses a host name stands for (None: the wildcard, every
    address of this machine; an empty set: a name that does not resolve)."""
    host = host.strip("[]").lower()
    if host in ("", "0.0.0.0", "*"):
        return None
    try:
        return {info[4][0] for info in socket.getaddrinfo(host, None, socket.AF_INET)}
    except (OSError, UnicodeError):
        return set()


def is_local_address(address: str) -> bool:
    """Whether an IPv4 address is this machine's: a socket binds to it."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.bind((address, 0))
        except OSError:
            return False
    return True


def same_endpoint(link: str, forward: str) -> bool:
    """Whether ``forward`` reaches ``link`` itself: the same URL, or a UDP
    port of this machine that the link listens on, however written
    (``udpin:0.0.0.0:14550`` and ``udpout:127.0.0.1:14550``, the docs' two
    examples, are one socket; so are ``LOCALHOST``, ``014550``, and this
    machine's own non-loopback address)."""
    if link == forward:
        return True
    a, b = _endpoint(link), _endpoint(forward)
    if a is None or b is None or a[0] != b[0]:
        return False
    try:
        if int(a[2]) != int(b[2]):
            return False
    except ValueError:
        return a[2] == b[2] and a[1] == b[1]
    here, there = _addresses(a[1]), _addresses(b[1])
    if here is None and there is None:
        return True
    if here is None or there is None:  # one side is every address of this machine
        return any(is_local_address(address) for address in (there if here is None else here))
    return bool(here & there)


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
    if lower.endswith(".tlog"):
        return mavutil.mavlogfile(path, robust_parsing=True, source_system=254)
    if lower.endswith(".bin"):
        return DFReader.DFReader_binary(path)
    if DFReader.DFReader_is_text_log(path):
        return DFReader.DFReader_text(path)
    raise SourceError(f"{path}: not a DataFlash text log (a .log file starts with FMT "
                      "lines)")


#: How long a message the node sent is remembered as its own [s], and how
#: many at most.
ECHO_WINDOW_S, ECHO_MEMORY = 2.0, 4096


#: A sender's MAVLink sequence number wraps after this many messages: the
#: same bytes from it again need at least this many of its messages between.
SEQUENCE_WRAP = 256


class SentMessages:
    """The bytes of the messages the node sent lately: relayed from the
    autopilot to the forward endpoint or back, and its own (HEARTBEAT,
    requests). A message carries its sender's sequence number (and most an
    autopilot time), so the same bytes again within ECHO_WINDOW_S are that
    message come back, however it was addressed: an echo, dropped and
    counted, never relayed again.

    From the endpoint, each copy sent is one echo expected: the same bytes
    sent twice while the first is still out (two COMMAND_ACKs whose
    sequence numbers wrapped to the same value) come back as two echoes,
    and a third copy is the endpoint's own message. On the link, a message
    with the bytes of one sent is an echo only while fewer than
    SEQUENCE_WRAP messages have come in since: an autopilot's HEARTBEAT
    (whose content never changes) has the same bytes again once its
    sequence number has wrapped, and that is a new message; a loop brings
    the copy back within a few messages."""

    def __init__(self):
        self._sent: dict[bytes, list] = {}  # bytes -> [copies out, last sent, on_link count]
        self.echoes = 0
        self._from_link = 0  # messages that came in on the link

    def add(self, buffer: bytes, now: float) -> None:
        sent = self._sent
        out = sent.pop(buffer, None)  # re-inserted: the dict's order is the age
        sent[buffer] = [(out[0] + 1) if out else 1, now, self._from_link]
        if len(sent) > ECHO_MEMORY:
            del sent[next(iter(sent))]  # the oldest (a dict keeps its order)

    def own(self, mavmsg, *_) -> None:
        """pymavlink's send callback: a message the node itself sent."""
        self.add(bytes(mavmsg.get_msgbuf()), time.monotonic())

    def _out(self, msg) -> tuple[bytes, list | None]:
        if not self._sent:
            return b"", None
        buffer = bytes(msg.get_msgbuf())
        out = self._sent.get(buffer)
        if out is not None and time.monotonic() - out[1] > ECHO_WINDOW_S:
            return buffer, None
        return buffer, out

    def on_link(self, msg) -> bool:
        """Whether a message read from the link is one the node sent, come
        back (the sent copy stays expected from the endpoint)."""
        self._from_link += 1
        _, out = self._out(msg)
        if out is None or self._from_link - out[2] > SEQUENCE_WRAP:
            return False
        self.echoes += 1
        return True

    def from_endpoint(self, msg) -> bool:
        """Whether a message from the forward endpoint is one the node sent,
        come back; one copy of it is then no longer expected."""
        buffer, out = self._out(msg)
        if out is None:
            return False
        if out[0] > 1:
            out[0] -= 1
        else:
            del self._sent[buffer]
        self.echoes += 1
        return True


class MavlinkSource:
    """Reads MAVLink messages and yields estimator input events."""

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
        try:
            self.connection = open_log(url) if self.log else open_link(url)
        except Exception as exc:  # pymavlink raises many kinds for a bad URL/file
            raise SourceError(f"{url}: cannot open: {exc}") from None
        self._dataflash = self.log and not url.lower().endswith(".tlog")
        self._handlers = self._input_handlers("dataflash" if self._dataflash else "mavlink")
        #: What the node sent lately (relayed either way, or its own): a
        #: message seen again is an echo, however it came back.
        self.sent = SentMessages()
        #: Messages parsed from the link's last read and not yet returned.
        self._parsed: deque = deque()
        self._framer = Framer()
        self._datagrams = False
        #: Bad records of the live link, and echoes, in time: their rates.
        self.bad_rate = RateMeter(window_s=PROBLEM_WINDOW_S)
        self.echo_rate = RateMeter(window_s=PROBLEM_WINDOW_S)
        # A live link: the autopilot's clock, the streams asked of it, the
        # link's health, and the receive rate of each message of the vehicle.
        self.link: AutopilotLink | None = None
        self.rates: dict[str, RateMeter] = {}
        self._autopilot_stamps = mav.time_stamps == "autopilot"
        self._reconnect_delay = RECONNECT_MIN_S
        self._reconnect_at = math.inf
        if not self.log:
            self.link = AutopilotLink(stream_rates(mav.stream_rates),
                                      self._flap.stream_message(self.flap_arg),
                                      mav.request_streams)
            self._connected()
        #: mavlink.forward_url: a ground station or MAVROS sharing the link.
        self.forward = None
        self.forward_url = mav.forward_url
        self.forwarded = [0, 0]  # messages to the endpoint, and from it
        if not self.log and mav.forward_url != "-":
            if same_endpoint(url, mav.forward_url):
                raise SourceError(f"mavlink.forward_url: {mav.forward_url} is the link "
                                  f"{url} itself: every message would come back and be "
                                  "forwarded again, for ever (choose the ground station's "
                                  "port)")
            try:
                self.forward = open_link(mav.forward_url)
            except Exception as exc:  # as for the link itself
                raise SourceError(f"mavlink.forward_url: {mav.forward_url}: cannot open: "
                                  f"{exc}") from None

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
                    mtype == "HEARTBEAT" and getattr(msg, "type", None) == MAV_TYPE_GCS):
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
            if msg is not None and before is not None and hasattr(msg, "fmt"):
                # DFReader skips what it cannot read without a word (but a
                # print): the bytes read beyond the message's own are skipped.
                skipped = connection.offset - before - msg.fmt.len
                if skipped > 0:
                    self.counts.bad_records += 1
                    self.counts.skipped_bytes += skipped
            return msg

    def _read_link(self, blocking: bool):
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
        link.tick(now)
        if self.forward is not None:
            self._from_forward()
        try:
            msg = self._receive(0.1 if self.forward is None else 0.01, blocking)
            if msg is not None and self.sent.on_link(msg):
                self.echo_rate.note(now)
                return None  # what the node sent, looped back by the network
            if msg is not None and self.forward is not None:
                self._to_forward(msg)
            return msg
        except LinkLostError as exc:
            self._lost(str(exc), now)
        except OSError as exc:  # a serial device unplugged, a socket closed
            self._lost(f"{type(exc).__name__}: {exc}", now)
        except Exception:  # bytes pymavlink cannot decode: count them, go on
            self.counts.undecodable += 1
        return None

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
        data = connection.recv(READ_BYTES)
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
        self._parsed.extend(messages[1:])
        return messages[0]

    def _connected(self) -> None:
        """A (re)opened live link: its own sends remembered (an echo of them
        is dropped), its framing fresh, the autopilot asked again."""
        from pymavlink import mavutil
        self.connection.mav.set_send_callback(self.sent.own)
        self._datagrams = isinstance(self.connection, mavutil.mavudp)
        self._framer = Framer()
        self.link.connected(self.connection)

    def _to_forward(self, msg) -> None:
        """Every message of the link, as its bytes, to the endpoint."""
        buffer = bytes(msg.get_msgbuf())
        try:
            self.forward.write(buffer)
            self.forwarded[0] += 1
        except OSError:  # the endpoint's trouble is not the link's
            return
        self.sent.add(buffer, time.monotonic())

    def _from_forward(self) -> None:
        """What the endpoint sent, as its bytes, to the autopilot; never a
        message the node itself sent (an echo is dropped, counted)."""
        for _ in range(100):  # a bounded share of each turn
            try:
                msg = self.forward.recv_msg()
            except Exception:  # an endpoint's garbage: not ours to count
                return
            if msg is None:
                return
            if msg.get_type() == "BAD_DATA":
                continue
            if self.sent.from_endpoint(msg):
                self.echo_rate.note(time.time())
                continue
            buffer = bytes(msg.get_msgbuf())
            try:
                self.connection.write(buffer)
                self.forwarded[1] += 1
            except OSError:
                return
            self.sent.add(buffer, time.monotonic())

    @property
    def forward_echoes(self) -> int:
        return self.sent.echoes

    def _lost(self, why: str, now: float) -> None:
        """The link failed: close it, and try again after the backoff."""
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
        if self.log:
            messages = counts.trusted(messages)
        for t, msg, mtype in messages:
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
                yield event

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
            if mtype == "BAD_DATA" or mtype.startswith("UNKNOWN_"):
                # Corrupt bytes; or a message id no dialect here knows, whose
                # checksum cannot be checked (garbage passes as one).
                counts.bad_records += 1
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
                counts.note_time(t)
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
        has one (and mavlink.time_stamps is autopilot), else its receive time."""
        link = self.link
        link.heard(msg, mtype, received)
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
        t = link.clock.local_time(autopilot, received)
        if link.clock.reboots != reboots:
            link.rebooted()
        return t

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


def paced(source, events: Iterator[Event], rate: float, longest_wait_s: float
          ) -> Iterator[Event]:
    """A log's events at ``rate`` times real time (0: as fast as they come),
    each segment of its time at its own pace (SourceCounts.segments), and
    never a wait longer than ``longest_wait_s``: what mavlink_bridge and
    aero_node replaying a log in one process both do."""
    log_start = wall_start = None
    segment = 0
    for event in events:
        if rate > 0:
            if log_start is None or source.counts.segments != segment:
                segment = source.counts.segments
                log_start, wall_start = event.time, time.monotonic()
            delay = wall_start + (event.time - log_start) / rate - time.monotonic()
            if delay > longest_wait_s:
                wall_start -= delay - longest_wait_s
                delay = longest_wait_s
            if delay > 0:
                time.sleep(delay)
        yield event


#: The name of a MAVLink source's diagnostic status (the task's; a node puts
#: its own name before it).
SOURCE_STATUS = "mavlink"


#: The window over which a live link's bad records and echoes are rated [s],
#: and the rate of either that is a problem [Hz].
PROBLEM_WINDOW_S, PROBLEM_RATE_HZ = 5.0, 1.0
#: Seconds after the vehicle is first heard by which a command should have
#: been answered (a stream request acknowledged, a TIMESYNC answered).
ANSWER_WITHIN_S = 5.0
#: A stream that comes at less than this share of the rate asked, while
#: echoes come back, has collapsed under the loop.
COLLAPSED_SHARE = 0.5


def link_problems(source, now: float) -> list[tuple[int, str]]:
    """What is wrong with a live link beyond silence, as (level, text):
    garbage on it, messages the node sent coming back (a forwarding loop),
    a stream at a fraction of its rate, an autopilot that answers none of
    the node's commands (one that enforces MAVLink 2 signing rejects them
    all). ``now``: wall-clock seconds."""
    link = source.link
    problems = []
    bad = source.bad_rate.rate(now)
    if bad > PROBLEM_RATE_HZ:
        problems.append((1, f"the link carries garbage: {bad:.0f} bad records a second "
                            "(another sender on the port, a wrong baud rate, radio noise)"))
    echoes = source.echo_rate.rate(now)
    if echoes > PROBLEM_RATE_HZ:
        # A loop: said as an ERROR with what it costs the streams asked for.
        slow = [f"{r.message} at {source.rates[r.message].rate(now):.0f} of {r.rate_hz:g} Hz"
                for r in link.streams.requests if r.message in source.rates
                and source.rates[r.message].rate(now) < COLLAPSED_SHARE * r.rate_hz]
        problems.append((2, f"{echoes:.0f} messages a second that the node sent come back "
                            f"(mavlink.forward_url {source.forward_url} loops to the link?): "
                            "dropped" + (f"; {', '.join(slow)}" if slow else "")))
    heard_for = now - link.target_since
    if link.request_streams and heard_for > ANSWER_WITHIN_S and not link.acks \
            and not link.timesync_answers:
        problems.append((1, f"the autopilot answered none of the node's commands in "
                            f"{heard_for:.0f} s (no stream request acknowledged, no TIMESYNC "
                            "answered): does it reject them, e.g. enforcing MAVLink 2 "
                            "signing?"))
    return problems


def source_status(source, now: float) -> tuple[int, str, dict[str, str]]:
    """(level, message, values) of a source: for a log, what was read; for a
    live link, its state, the rate of each message of the vehicle, the
    stream requests and their answers, the autopilot clock and the
    forwarding (``now``: wall-clock seconds)."""
    c = source.counts
    link = getattr(source, "link", None)
    if link is None:
        level, message = (0, f"{c.messages} messages read") if c.messages else \
            (1, "no messages yet")
    else:
        level, message = link.health.level(now)
        problems = link_problems(source, now)
        if problems:
            level = max(level, *(problem_level for problem_level, _ in problems))
            message = "; ".join([message, *(text for _, text in problems)])
    values = {"messages": str(c.messages), "bad records": str(c.bad_records),
              "undecodable records": str(c.undecodable),
              "messages from other systems": str(c.other_system),
              "vehicle system id": str(c.system_id), "flap samples": str(c.events[FLAP]),
              "airspeed samples": str(c.events[AIRSPEED])}
    if link is None:
        values.update({"time segments": str(c.segments),
                       "records with a stamp out of line": str(c.time_outliers)})
        return level, message, values
    clock = link.clock
    offset = clock.offset()
    values.update({"link": link.health.state, "link losses": str(link.health.losses),
                   "time stamps": source.stamping(),
                   "autopilot clock offset [s]": "none yet" if offset is None
                   else f"{offset:.4f}",
                   "autopilot reboots": str(clock.reboots),
                   "TIMESYNC answers": str(link.timesync_answers),
                   "stream request rounds": str(link.streams.rounds)})
    values.update({f"rate {name} [Hz]": f"{meter.rate(now):.1f}"
                   for name, meter in sorted(source.rates.items())})
    values.update(link.streams.summary())
    values.update({f"COMMAND_ACK {result}": str(n) for result, n in link.acks.items()})
    values["bad records a second"] = f"{source.bad_rate.rate(now):.1f}"
    values["messages sent that came back (dropped)"] = str(source.forward_echoes)
    if source.forward is not None:
        values[f"forwarded to / from {source.forward_url}"] = \
            f"{source.forwarded[0]} / {source.forwarded[1]}"
    return level, message, values


def end_of_log(source, estimates: int | None = None) -> str:
    """The line a node logs at the end of a log it read."""
    c = source.counts
    line = (f"end of log: {c.messages} messages, {c.bad_records} bad records, "
            f"{c.other_system} from other systems, {c.events[FLAP]} flap samples")
    return line if estimates is None else f"{line}, {estimates} estimates"
