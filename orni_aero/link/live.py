# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The live MAVLink link: one object that owns the connection and all that
is said on it.

:class:`LiveLink` reads the transport (its datagrams from the autopilot's
address alone, once heard), frames and checks what arrives (link.framing,
link.signing), drops the node's own messages coming back, answers what is
addressed to the node (link.component, link.parameters), keeps the
autopilot's clock, streams and commands (link.autopilot), forwards to and
from a ground station (link.forwarding), sends the estimates down to the
pilot (link.telemetry) and says how the link is (:meth:`status`). A reader
(:class:`orni_aero.sources.mavlink.MavlinkSource`) takes its messages and
turns them into input events; nothing outside sets anything on it.

One thread owns it: the reader's. Every frame the node sends goes out
through the connection's MAVLink (one sequence, one stream of signing
timestamps) and is counted against the byte budget.
"""

from __future__ import annotations

import math
import time
from collections import deque

from pymavlink import mavutil

from orni_aero.config import Config, stream_rates
from orni_aero.link import report
from orni_aero.link.autopilot import RESTREAM_SILENCE_S, AutopilotLink
from orni_aero.link.component import Component
from orni_aero.link.forwarding import Forwarder, SentMessages, check_forward
from orni_aero.link.framing import Framer
from orni_aero.link.signing import link_signing
from orni_aero.link.telemetry import Downlink, SentBytes, StatusTexts, telemetry_plan
from orni_aero.link.transport import (
    RECONNECT_MAX_S,
    RECONNECT_MIN_S,
    LinkLostError,
    open_link,
    udp_peers,
)
from orni_aero.onboard.outputs import TELEMETRY_NAMES
from orni_aero.sources.autopilot_clock import autopilot_time, settled
from orni_aero.sources.common import PROBLEM_WINDOW_S, SourceCounts, SourceError
from orni_aero.sources.mavlink import MavlinkSource
from orni_aero.timing import RateMeter

#: The most bytes taken from the transport in one read (a UDP datagram
#: whole; what a serial port or TCP stream holds).
READ_BYTES = 65536
#: The flap samples whose autopilot time is kept for the downlink (a
#: second and more at the flap rate: an estimate is sent within 0.6 s).
FLAP_TIMES_KEPT = 2048


def open_live(url: str, cfg: Config, flap_source: str | None = None) -> MavlinkSource:
    """The reader of a live MAVLink link (pymavlink's URL forms), given its
    LiveLink: what aero_node and mavlink_bridge read with mavlink.url."""
    return MavlinkSource(url, cfg, flap_source, link_opener=LiveLink)


class LiveLink:
    """A live MAVLink link (``url``, as pymavlink takes it) and everything
    said on it. ``counts``: the reader's, where the link counts its bad and
    undecodable records and the messages of the clock's first moments;
    ``flap_stream``: the message the flap source needs streamed."""

    def __init__(self, url: str, cfg: Config, counts: SourceCounts, flap_stream: str):
        mav = cfg.mavlink
        self.url = url
        self.counts = counts
        if mav.forward_url != "-":  # refused before the link's port is taken
            check_forward(url, mav.forward_url)
        try:
            self.connection = open_link(url)
        except SourceError:
            raise
        except Exception as exc:  # pymavlink raises many kinds for a bad URL
            raise SourceError(f"{url}: cannot open: {exc}") from None
        #: A message seen again that the node sent is an echo, however it
        #: came back.
        self.sent = SentMessages()
        #: Every frame the node sends, by kind (telemetry.max_bytes_per_s).
        self.sent_bytes = SentBytes()
        #: The node as a component of the vehicle: its answers to what is
        #: addressed to it (link.component); its parameters, once served.
        self.component = Component()
        #: MAVLink 2 signing (mavlink.signing.*), and a warning about its key
        #: file for the node to say.
        self.signing, self.signing_warning = link_signing(cfg)
        #: The autopilot: its heartbeat, clock, streams asked and commands.
        self.autopilot = AutopilotLink(stream_rates(mav.stream_rates), flap_stream,
                                       mav.request_streams)
        #: Bad records and echoes in time, and each message's receive rate.
        self.bad_rate = RateMeter(window_s=PROBLEM_WINDOW_S)
        self.echo_rate = RateMeter(window_s=PROBLEM_WINDOW_S)
        self.rates: dict[str, RateMeter] = {}
        #: udpin: the autopilot's address once heard (the node sends to it
        #: alone, and drops datagrams from other addresses but
        #: mavlink.udp_peers), and how many were dropped.
        self.strangers = 0
        self._peer: tuple[str, int] | None = None
        self._peer_heard = -math.inf
        self._extra_peers = udp_peers(mav.udp_peers)
        self._udp_server = self._datagrams = False
        self._source_system, self._source_component = mav.source_system, mav.source_component
        #: Whether live samples are stamped with their autopilot time
        #: (mavlink.time_stamps), not their receive time.
        self.autopilot_stamps = mav.time_stamps == "autopilot"
        self._identity: tuple[int, int] | None = None
        self._framer = Framer()
        #: Messages parsed from the last read and not yet returned.
        self._parsed: deque = deque()
        self._reconnect_delay = RECONNECT_MIN_S
        self._reconnect_at = math.inf
        #: The estimates down to the pilot (open_downlink), and the autopilot
        #: time of the latest flap samples by their time (an estimate's name).
        self.downlink: Downlink | None = None
        self._flap_boot_ms_by_time: deque = deque(maxlen=FLAP_TIMES_KEPT)
        self._connected()
        #: mavlink.forward_url: a ground station or MAVROS sharing the link.
        self.forward_url = mav.forward_url
        self.forward = None
        if mav.forward_url != "-":
            try:
                self.forward = Forwarder(url, mav.forward_url, self.sent, self.echo_rate,
                                         mav.forward_to_autopilot, self.signing)
            except BaseException:
                self.connection.close()  # the link's port is free again
                raise
            self.forward.component = self.component

    # -- what the node offers on it ---------------------------------------------

    def open_downlink(self, cfg: Config) -> Downlink | None:
        """The estimates down to the pilot, sent by this link from now on;
        None on a listen-only link (mavlink.request_streams false).
        ConfigError where the budget is exceeded."""
        if not cfg.mavlink.request_streams:
            return None
        self.downlink = Downlink(
            telemetry_plan(cfg, TELEMETRY_NAMES, self.signing is not None),
            StatusTexts(cfg.telemetry.statustext_min_interval_s,
                        due_s={"airspeed": cfg.inputs.airspeed_error_timeout_s,
                               "flap": cfg.inputs.flap_error_timeout_s}),
            self.sent_bytes)
        return self.downlink

    def serve_parameters(self, server) -> None:
        """The node's tunables on the MAVLink parameter protocol
        (link.parameters.ParameterServer), answered as its component."""
        self.component.parameters = server

    def warnings(self) -> list[str]:
        """What the node says once at the start: a signing key file's
        trouble, a forward endpoint open beyond this machine."""
        forward = self.forward
        exposed = (report.exposed_forward(forward.url) if forward is not None and forward.exposed
                   and forward.to_autopilot else None)
        return [w for w in (self.signing_warning, exposed) if w]

    def flap_sample(self, t: float, boot_ms: int | None) -> None:
        """The flap sample at ``t`` had autopilot time ``boot_ms``: the
        downlink names the estimate of it so."""
        if self.downlink is not None:
            self._flap_boot_ms_by_time.append((t, boot_ms))

    def boot_ms_of(self, t: float) -> int | None:
        """The autopilot time [ms] of the flap sample at ``t`` (an estimate's
        time), among the latest read; None where it is not known."""
        for time_, boot_ms in reversed(self._flap_boot_ms_by_time):
            if time_ == t:
                return boot_ms
            if time_ < t:
                break
        return None

    @property
    def identity(self) -> tuple[int, int] | None:
        """(system, component) the node sends as, once the vehicle is heard."""
        return self._identity

    @property
    def forwarded(self) -> list[int]:
        """Messages forwarded to the endpoint, and from it."""
        return self.forward.forwarded if self.forward is not None else [0, 0]

    @property
    def forward_echoes(self) -> int:
        return self.sent.echoes

    def stop(self) -> None:
        if self.forward is not None:
            self.forward.close()

    # -- reading --------------------------------------------------------------------

    def read(self, blocking: bool):
        """The next message of the vehicle's side (None after 0.1 s without
        one, or while the link is down), once the link's own work is done:
        reconnecting with a backoff, the identity taken, the signing clock
        kept, the autopilot's requests, the downlink and the forwarding.
        The node's echoes and what is addressed to it alone are not
        returned."""
        autopilot = self.autopilot
        now = time.time()
        if autopilot.health.state != "connected":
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
        if autopilot.target is not None and self._identity is None:
            self._take_identity()  # before anything but a HEARTBEAT goes out
        if self.signing is not None:
            self.signing.keep_time(now)
        autopilot.tick(now)
        if autopilot.target is not None and self.downlink is not None:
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

    def timed(self, msg, mtype: str, received: float) -> float | None:
        """A message of the vehicle, heard: the autopilot told of it, and its
        time, the autopilot time on this clock where it has one (and
        mavlink.time_stamps is autopilot), else its receive time; None in
        the clock's first moments (autopilot_clock.USE_AFTER_S)."""
        autopilot = self.autopilot
        target = autopilot.target
        autopilot.heard(msg, mtype, received)
        if autopilot.target != target:
            self._lock_peer(getattr(msg, "_peer", None))
        if mtype == "SYSTEM_TIME" and self.signing is not None:
            self.signing.autopilot_time(msg.time_unix_usec)
        meter = self.rates.get(mtype)
        if meter is None:
            meter = self.rates[mtype] = RateMeter()
        meter.note(received)
        if not self.autopilot_stamps:
            return received
        clock = autopilot.clock
        stamp = autopilot_time(msg, mtype, clock.last_autopilot_time)
        if stamp is None:
            return received
        reboots = clock.reboots
        t = settled(clock, clock.local_time(stamp, received), self.counts)
        if clock.reboots != reboots:
            autopilot.rebooted()
        return t

    def _receive(self, timeout: float, blocking: bool):
        """The next message of the transport, or None (after ``timeout`` [s]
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

    # -- the link's life -------------------------------------------------------------

    def _connected(self) -> None:
        """A (re)opened link: its own sends remembered (an echo of them is
        dropped), its framing fresh, the autopilot asked again; until the
        vehicle is heard the node sends only its HEARTBEAT, as system 254
        unless mavlink.source_system says otherwise."""
        connection = self.connection
        # On the connection too: pymavlink makes a new MAVLink from them when
        # the link turns out to speak MAVLink 2.
        connection.source_system = self._source_system or 254
        connection.source_component = self._source_component
        if self.signing is not None:
            self.signing.set_up(connection, "link")
        mav = connection.mav
        mav.srcSystem, mav.srcComponent = connection.source_system, self._source_component
        self._identity = self.component.identity = self.autopilot.identity = None
        mav.set_send_callback(self._sending)
        self._datagrams = isinstance(connection, mavutil.mavudp)
        self._udp_server = self._datagrams and connection.udp_server
        if self._udp_server and self._peer is not None:
            self._lock_peer(self._peer)  # a reopened port: the autopilot as before
        self._framer = Framer()
        self.autopilot.connected(connection)

    def _lost(self, why: str, now: float) -> None:
        """The link failed: close it, and try again after the backoff."""
        if self.autopilot.health.state == "connected":
            self.autopilot.lost(why)
        try:
            self.connection.close()
        except Exception:  # closing a broken link may fail too; it is gone either way
            pass
        self._reconnect_at = now + self._reconnect_delay
        self._reconnect_delay = min(RECONNECT_MAX_S, 2 * self._reconnect_delay)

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
        connection.source_system = self._source_system or self.autopilot.target[0]
        connection.source_component = self._source_component
        mav = connection.mav
        mav.srcSystem, mav.srcComponent = connection.source_system, self._source_component
        self._identity = (mav.srcSystem, mav.srcComponent)
        self.component.identity = self.autopilot.identity = self._identity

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

    def _downlink(self, now: float) -> None:
        offset = self.autopilot.clock.offset()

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

    # -- how it is (link.report) ------------------------------------------------------

    def stamping(self) -> str:
        """What live samples are stamped with, for diagnostics."""
        return report.stamping(self)

    def problems(self, now: float) -> list[tuple[int, str]]:
        """What is wrong beyond silence, as (level, text) (``now``:
        wall-clock seconds)."""
        return report.problems(self, now)

    def status(self, now: float) -> tuple[int, str, dict[str, str]]:
        """(level, message, values) of the link (``now``: wall-clock seconds)."""
        return report.status(self, now)
