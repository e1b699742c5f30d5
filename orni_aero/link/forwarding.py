# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""mavlink.forward_url: a ground station or MAVROS sharing the autopilot
link. Every message of the link goes to the endpoint and what the endpoint
sends goes to the autopilot, but never a message the node itself sent: an
echo is known by its bytes (SentMessages), however it came back, and a
forward URL that is the link itself is refused (same_endpoint)."""

from __future__ import annotations

import socket
import time

from orni_aero.link.transport import listening_udp_port, network_endpoint, open_link
from orni_aero.sources.common import SourceError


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
    a, b = network_endpoint(link), network_endpoint(forward)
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


#: Never forwarded to the endpoint: it carries a signing key in clear.
NEVER_TO_ENDPOINT = frozenset({"SETUP_SIGNING"})


class Routes:
    """Where a targeted message goes, as a MAVLink router sends it
    (mavlink-router, ArduPilot's routing): to the side where its target
    system was seen (the link: the autopilot's side; the endpoint: the
    ground station's), never to the other, and nowhere while that system is
    unseen (``no_route`` counts them). A message that names no target, or
    system 0, goes everywhere."""

    def __init__(self):
        self.seen = {"link": set(), "endpoint": set()}
        self.no_route = 0

    def heard(self, side: str, msg) -> None:
        self.seen[side].add(msg.get_srcSystem())

    def goes(self, msg, side: str) -> bool:
        system = getattr(msg, "target_system", 0)
        if not system or system in self.seen[side]:
            return True
        self.no_route += 1
        return False


def check_forward(link_url: str, url: str) -> None:
    """Refuse (SourceError) a forward endpoint that is the link itself."""
    if same_endpoint(link_url, url):
        raise SourceError(f"mavlink.forward_url: {url} is the link {link_url} itself: "
                          "every message would come back and be forwarded again, for "
                          "ever (choose the ground station's port)")


class Forwarder:
    """The forward endpoint of a live link: what the link receives goes to it
    (``to_endpoint``), what it sends goes to the link (``to_link``), both as
    the messages' own bytes and counted (``forwarded``: to it, from it).
    ``sent`` is the link's memory of what the node sent, its own messages
    included, so that an echo is dropped whichever way it comes back;
    ``echo_rate`` (a RateMeter) is told of each."""

    def __init__(self, link_url: str, url: str, sent: SentMessages, echo_rate,
                 to_autopilot: bool = True, signing=None):
        check_forward(link_url, url)
        try:
            self.endpoint = open_link(url)
        except Exception as exc:  # pymavlink raises many kinds for a bad URL
            raise SourceError(f"mavlink.forward_url: {url}: cannot open: {exc}") from None
        if signing is not None:  # the endpoint's frames checked with the link's key
            signing.set_up(self.endpoint, "forward")
        self.signed = signing is not None
        self.url, self.sent, self.echo_rate = url, sent, echo_rate
        self.to_autopilot = to_autopilot
        self.forwarded = [0, 0]  # messages to the endpoint, and from it
        self.routes = Routes()
        #: The node's own component (link.component), given by the
        #: source: what the endpoint addresses to the node is answered there.
        self.component = None
        #: What the endpoint sent that mavlink.forward_to_autopilot kept back.
        self.held_back = 0
        #: Whether anyone beyond this machine can reach it, unsigned (said at
        #: start and in diagnostics).
        self.exposed = not self.signed and self.listens_beyond_loopback()

    def to_endpoint(self, msg) -> None:
        """A message of the link, as its bytes, to the endpoint: a targeted
        one only where its target was seen there (Routes), never
        SETUP_SIGNING."""
        if msg.get_type() in NEVER_TO_ENDPOINT or not self.routes.goes(msg, "endpoint"):
            return
        buffer = bytes(msg.get_msgbuf())
        try:
            self.endpoint.write(buffer)
            self.forwarded[0] += 1
        except OSError:  # the endpoint's trouble is not the link's
            return
        self.sent.add(buffer, time.monotonic())

    def to_link(self, connection) -> None:
        """What the endpoint sent, as its bytes, to the autopilot on
        ``connection``; never a message the node itself sent (an echo is
        dropped, counted)."""
        for _ in range(100):  # a bounded share of each turn
            try:
                msg = self.endpoint.recv_msg()
            except Exception:  # an endpoint's garbage: not ours to count
                return
            if msg is None:
                return
            if msg.get_type() == "BAD_DATA":
                continue
            if self.sent.from_endpoint(msg):
                self.echo_rate.note(time.time())
                continue
            self.routes.heard("endpoint", msg)
            if self.component is not None and self.component.take(
                    msg, connection.mav, not self.signed or msg.get_signed(),
                    lambda answer: self._answer(answer, connection.mav)):
                continue  # the node's alone: answered on the endpoint, not forwarded
            if not self.to_autopilot:  # a listener: read (a udpin peer is learnt so), kept
                self.held_back += 1
                continue
            if not self.routes.goes(msg, "link"):
                continue  # for a system not on the autopilot's side (counted)
            buffer = bytes(msg.get_msgbuf())
            try:
                connection.write(buffer)
                self.forwarded[1] += 1
            except OSError:
                return
            self.sent.add(buffer, time.monotonic())

    def _answer(self, answer, mav) -> None:
        """The node's answer to the endpoint: packed by the link's MAVLink
        (its ids, sequence and signing: one stream of timestamps for every
        frame of the node's, wherever it goes), written to the endpoint, and
        counted by the link's send callback (the budget, the echoes)."""
        buffer = answer.pack(mav)  # as MAVLink.send does, but to the endpoint
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(buffer)
        if mav.send_callback is not None:
            mav.send_callback(answer, *(mav.send_callback_args or ()),
                              **(mav.send_callback_kwargs or {}))
        try:
            self.endpoint.write(buffer)
        except OSError:
            pass

    def close(self) -> None:
        self.endpoint.close()

    def listens_beyond_loopback(self) -> bool:
        """Whether the endpoint takes datagrams from beyond this machine (a
        udpin on a non-loopback address): then anyone on that network can
        command the vehicle through it, unless the link is signed."""
        listening = listening_udp_port(self.url)
        if listening is None:
            return False
        addresses = _addresses(listening[0])
        return addresses is None or any(not a.startswith("127.") for a in addresses)
