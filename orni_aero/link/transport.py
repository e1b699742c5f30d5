# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Live links over pymavlink's URL forms (udpin, udpout, tcp, serial
devices): opening them, a TCP end that reports the server going away, and a
udpin port that only one process may hold."""

from __future__ import annotations

import errno
import socket

from orni_aero.sources.common import SourceError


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

    check_link_url(url)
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


#: The network links pymavlink opens, by their URL's protocol.
NETWORK_PROTOCOLS = ("udp", "udpin", "udpout", "udpbcast", "tcp", "tcpin")
#: What a link URL may be, for an error to name.
LINK_URL_FORMS = ("udpin:HOST:PORT (listen), udpout:HOST:PORT, tcp:HOST:PORT, "
                  "tcpin:HOST:PORT, a serial device (/dev/ttyACM0 or /dev/ttyUSB0,57600), or a "
                  "log file; HOST an IPv4 address or a name")


def check_link_url(url: str) -> None:
    """Refuse a link URL pymavlink would misread (SourceError, naming the
    forms taken): an unknown protocol (``bogus:1.2.3.4:5``), a network URL
    without a port, an IPv6 address (pymavlink's UDP and TCP links are IPv4
    only), a host name that does not resolve (pymavlink's udpout would say
    nothing and send nowhere)."""
    protocol, colon, rest = url.partition(":")
    if not colon or protocol.startswith(("/", ".")) or "/" in protocol:
        return  # a device or file path (pymavlink opens it as serial)
    if protocol not in NETWORK_PROTOCOLS:
        if protocol.upper().startswith("COM") and protocol[3:].isdigit():
            return  # a Windows serial port
        raise SourceError(f"{url}: not a link URL ({protocol!r} is no protocol here); "
                          f"expected {LINK_URL_FORMS}")
    if rest.startswith("[") or rest.count(":") > 1:
        raise SourceError(f"{url}: an IPv6 address: pymavlink's {protocol} links are IPv4 "
                          f"only; use an IPv4 address or a host name ({LINK_URL_FORMS})")
    host, sep, port = rest.rpartition(":")
    lowest = 0 if protocol in ("udpin", "udp", "tcpin") else 1  # 0: any free port, listening
    if not sep or not host or not port.isdigit() or not lowest <= int(port) < 65536:
        raise SourceError(f"{url}: expected {protocol}:HOST:PORT, PORT from {lowest} to "
                          f"65535 ({LINK_URL_FORMS})")
    try:
        socket.getaddrinfo(host, int(port), socket.AF_INET)
    except (OSError, UnicodeError) as exc:
        raise SourceError(f"{url}: cannot resolve the host {host!r} to an IPv4 address: "
                          f"{getattr(exc, 'strerror', None) or exc}") from None


def udp_peers(text: str) -> set[tuple[str, int]]:
    """mavlink.udp_peers: the addresses ("HOST:PORT,HOST:PORT"; '-': none)
    a udpin link also talks with once the autopilot is heard (a second
    radio, a ground station sending to the node's port), as (IPv4, port)."""
    peers = set()
    for item in text.split(","):
        item = item.strip()
        if not item or item == "-":
            continue
        host, _, port = item.rpartition(":")
        try:
            address = socket.getaddrinfo(host, int(port), socket.AF_INET)[0][4]
        except (OSError, ValueError, UnicodeError):
            raise SourceError(f"mavlink.udp_peers: {item!r}: expected HOST:PORT, HOST an "
                              "IPv4 address or a name that resolves") from None
        peers.add((address[0], address[1]))
    return peers


def listening_udp_port(url: str) -> tuple[str, int] | None:
    """(host, port) that a udpin (or udp) URL listens on; None for another."""
    endpoint = network_endpoint(url)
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


def network_endpoint(url: str) -> tuple[str, str, str] | None:
    """(protocol, host, port) of a network URL, None for another link."""
    protocol, _, rest = url.partition(":")
    if protocol not in NETWORK_PROTOCOLS:
        return None
    host, _, port = rest.rpartition(":")
    return ("udp" if protocol.startswith("udp") else "tcp"), host, port


