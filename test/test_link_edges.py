# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A live link's edges (issue 28), on real sockets with real pymavlink
bytes from other processes: garbage beside valid traffic costs no valid
frame, the forwarder never echoes, a loop is refused however it is written,
a udpin port has one reader, an autopilot that answers nothing is said to."""

from __future__ import annotations

import socket
import subprocess
import sys
import textwrap
import time

import pytest
from fake_autopilot import FakeAutopilot, UdpTransport
from test_autopilot_link import Reader, free_udp_port

from orni_aero.config import load_config
from orni_aero.link.forwarding import SEQUENCE_WRAP, SentMessages, same_endpoint
from orni_aero.link.live import open_live
from orni_aero.onboard.diagnostics import INPUTS, with_input_problems
from orni_aero.sources.common import SourceError, source_status

SENDER = textwrap.dedent("""
    import os, random, socket, sys, time
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2
    port, seconds, garbage_per_valid = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    rng = random.Random(5)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    valid, start = 0, time.monotonic()
    while time.monotonic() - start < seconds:
        if valid % 200 == 0:
            s.sendto(mav.heartbeat_encode(10, 3, 0, 0, 4).pack(mav), ("127.0.0.1", port))
        s.sendto(mav.servo_output_raw_encode(valid, 0, 1500 + valid % 400, *[1500] * 7)
                 .pack(mav), ("127.0.0.1", port))
        valid += 1
        for _ in range(garbage_per_valid):
            s.sendto(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))),
                     ("127.0.0.1", port))
        time.sleep(max(0.0, start + valid / 200.0 - time.monotonic()))
    print(valid)
""")

pytestmark = pytest.mark.edges


def test_garbage_beside_valid_traffic_costs_no_valid_frame():
    """600 random datagrams a second beside 200 Hz of SERVO_OUTPUT_RAW from
    another process: at least 99 % of the valid frames are decoded, and the
    link's status says it carries garbage."""
    port = free_udp_port()
    source = open_live(f"udpin:127.0.0.1:{port}", load_config(
        overrides=["mavlink.request_streams=false"]))
    reader = Reader(source)
    sender = subprocess.run([sys.executable, "-c", SENDER, str(port), "4", "3"],
                            capture_output=True, text=True, timeout=60)
    time.sleep(0.3)
    now = time.time()
    level, message, values = source_status(source, now)
    problems = source.link.problems(now)
    reader.stop()
    sent = int(sender.stdout)
    got = source.counts.by_type["SERVO_OUTPUT_RAW"]
    assert sent > 600 and got >= 0.99 * sent, (got, sent)
    assert source.counts.bad_records > 1000
    assert level == 1 and "the link carries garbage" in message
    inputs = with_input_problems([(INPUTS, 0, "all inputs fresh", {})], problems)
    assert inputs[0][1] == 1 and inputs[0][2].startswith("the link carries garbage")


ECHO = textwrap.dedent("""
    import socket, sys, time
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    print(s.getsockname()[1], flush=True)
    s.settimeout(0.5)
    end = time.monotonic() + float(sys.argv[1])
    while time.monotonic() < end:
        try:
            data, sender = s.recvfrom(65536)
        except TimeoutError:
            continue
        s.sendto(data, sender)  # everything back to whoever sent it
""")


def test_the_forwarder_never_echoes_what_comes_back():
    """A UDP endpoint on mavlink.forward_url (another process) that sends
    back everything it gets: none of the autopilot's own messages reach the
    autopilot again, every one is counted as come back, and the link's
    status is an ERROR that names the loop."""
    echo = subprocess.Popen([sys.executable, "-c", ECHO, "8"], stdout=subprocess.PIPE,
                            text=True)
    echo_port = int(echo.stdout.readline())
    port = free_udp_port()
    source = open_live(f"udpin:127.0.0.1:{port}", load_config(
        overrides=[f"mavlink.forward_url=udpout:127.0.0.1:{echo_port}"]))
    fake = FakeAutopilot(UdpTransport(port)).start()
    reader = Reader(source)
    time.sleep(4.0)
    now = time.time()
    level, message, _ = source_status(source, now)
    fake.stop()
    time.sleep(0.3)  # the last messages read
    reader.stop()
    echo.kill()
    echo.wait()
    assert source.link.forwarded[0] > 500
    # Its own messages (component 1; the node sends as the vehicle's 191)
    # never came back.
    came_back = {m.get_type() for _, m in fake.messages
                 if (m.get_srcSystem(), m.get_srcComponent()) == (1, 1)}
    assert not came_back, came_back
    assert source.link.forward_echoes >= 0.95 * source.link.forwarded[0]
    assert source.link.forwarded[1] == 0  # nothing the endpoint sent was its own
    assert level == 2 and "that the node sent come back" in message
    # The flap stream kept its rate: the loop cost the link nothing.
    assert source.counts.by_type["SERVO_OUTPUT_RAW"] >= 0.97 * len(fake.flap_samples)
    assert len(fake.flap_samples) > 400


def command_ack():
    """A COMMAND_ACK from a new sender (sequence number 0): the same bytes
    every time, and the message parsed from them."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    buffer = mav.command_ack_encode(511, 0).pack(mav)
    return buffer, mav.parse_buffer(buffer)[0]


def test_the_same_bytes_sent_twice_come_back_as_two_echoes():
    """Two COMMAND_ACKs with the same bytes (the sequence number wrapped, or
    a sender that restarts it) both out at once: both copies that come back
    from the endpoint are echoes (the same bytes seen on the link meanwhile
    take none of them), and a third is the endpoint's own."""
    sent = SentMessages()
    (buffer, msg), (again, _) = command_ack(), command_ack()
    assert buffer == again
    sent.add(buffer, time.monotonic())
    sent.add(again, time.monotonic())
    assert sent.on_link(msg)  # a loop brought it back onto the link
    assert [sent.from_endpoint(msg) for _ in range(3)] == [True, True, False]
    assert sent.echoes == 3


def test_the_same_bytes_on_the_link_after_a_sequence_wrap_are_a_new_message():
    """An autopilot's message whose bytes repeat once its sequence number has
    wrapped (a HEARTBEAT's content never changes) is relayed again: with
    SEQUENCE_WRAP messages read since it was sent it is no echo; within a
    few it is."""
    buffer, msg = command_ack()
    _, unrelated = heartbeat()
    for between, echo in ((3, True), (SEQUENCE_WRAP, False)):
        sent = SentMessages()
        sent.add(buffer, time.monotonic())
        assert not any(sent.on_link(unrelated) for _ in range(between))
        assert sent.on_link(msg) is echo


def heartbeat():
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    buffer = mav.heartbeat_encode(10, 3, 0, 0, 4).pack(mav)
    return buffer, mav.parse_buffer(buffer)[0]


def this_hosts_address() -> str | None:
    """A non-loopback IPv4 address of this machine (no packet is sent)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("10.255.255.255", 1))
            address = s.getsockname()[0]
        except OSError:
            return None
    return None if address.startswith("127.") else address


def test_a_loop_is_refused_however_it_is_written():
    link = "udpin:0.0.0.0:14561"
    for forward in ("udpout:127.0.0.1:14561", "udpout:LOCALHOST:14561",
                    "udpout:localhost:014561", "udpout:127.0.0.1:014561", "udp:127.0.0.1:14561"):
        assert same_endpoint(link, forward), forward
    address = this_hosts_address()
    if address is not None:
        assert same_endpoint(link, f"udpout:{address}:14561")
        assert not same_endpoint("udpin:127.0.0.1:14561", f"udpout:{address}:14561")
    assert not same_endpoint(link, "udpout:127.0.0.1:14562")
    assert not same_endpoint(link, "udpout:192.0.2.7:14561")  # another machine (TEST-NET-1)
    assert not same_endpoint(link, "tcp:127.0.0.1:14561")
    with pytest.raises(SourceError, match="is the link udpin:0.0.0.0:14561 itself"):
        open_live(link, load_config(overrides=["mavlink.forward_url=udpout:LOCALHOST:"
                                                   "014561"]))


HOLDER = textwrap.dedent("""
    import sys, time
    from orni_aero.config import load_config
    from orni_aero.link.live import open_live
    source = open_live(sys.argv[1], load_config(overrides=["mavlink.request_streams=false"]))
    print("open", flush=True)
    time.sleep(30)
""")


def test_a_udpin_port_has_one_reader():
    """A second reader of a udpin port that another process holds is refused,
    naming the port, and a plain socket cannot take the port over either."""
    port = free_udp_port()
    url = f"udpin:127.0.0.1:{port}"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, url], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "open"
        with pytest.raises(SourceError, match=f"UDP port {port} is in use by another process"):
            open_live(url, load_config(overrides=["mavlink.request_streams=false"]))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as thief:
            thief.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            with pytest.raises(OSError):
                thief.bind(("127.0.0.1", port))
    finally:
        holder.kill()
        holder.wait()
    open_live(url, load_config(overrides=["mavlink.request_streams=false"])).stop()


def test_an_autopilot_that_answers_no_command_is_a_warning():
    """No COMMAND_ACK, no TIMESYNC answer (as an autopilot enforcing signing
    gives an unsigned companion): the mavlink status is WARN with the
    reason, not "receiving" at OK."""
    port = free_udp_port()
    source = open_live(f"udpin:127.0.0.1:{port}", load_config())
    fake = FakeAutopilot(UdpTransport(port), answer_commands=False,
                         answer_timesync=False).start()
    reader = Reader(source)
    time.sleep(1.0)
    early = source_status(source, time.time())
    time.sleep(5.5)
    level, message, _ = source_status(source, time.time())
    reader.stop()
    fake.stop()
    assert early[0] == 0 and early[1] == "receiving"  # not yet: answers take a moment
    assert fake.heard[(1, "COMMAND_LONG")] >= 1  # it was asked (as a component of the vehicle)
    assert level == 1 and "answered none of the node's commands" in message
    assert "signing" in message


@pytest.mark.parametrize("to_autopilot", [True, False])
def test_a_forward_endpoint_that_only_listens_never_reaches_the_autopilot(to_autopilot):
    """mavlink.forward_to_autopilot (issue 31): the ground station on
    forward_url hears the link either way; what it sends reaches the
    autopilot only when forwarding to it is on (else it is counted, kept)."""
    port = free_udp_port()
    station = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    station.bind(("127.0.0.1", 0))
    station.settimeout(0.05)
    source = open_live(f"udpin:127.0.0.1:{port}", load_config(overrides=[
        f"mavlink.forward_url=udpout:127.0.0.1:{station.getsockname()[1]}",
        f"mavlink.forward_to_autopilot={str(to_autopilot).lower()}"]))
    fake = FakeAutopilot(UdpTransport(port)).start()
    reader = Reader(source)
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    heard, end = 0, time.monotonic() + 3.0
    while time.monotonic() < end:
        try:
            _, node_address = station.recvfrom(65536)
        except TimeoutError:
            continue
        heard += 1
        station.sendto(gcs.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(gcs),
                       node_address)  # MAV_CMD_COMPONENT_ARM_DISARM
    time.sleep(0.2)
    fake.stop()
    reader.stop()
    station.close()
    assert heard > 50 and source.link.forwarded[0] >= heard
    arms = fake.heard[(255, "COMMAND_LONG")]
    if to_autopilot:
        assert arms > 20 and source.link.forward.held_back == 0
    else:
        assert arms == 0 and source.link.forwarded[1] == 0
        assert source.link.forward.held_back > 20


def test_a_forward_endpoint_that_listens_beyond_this_machine_is_a_warning():
    """A udpin forward_url on every address (not loopback) lets anyone on
    that network command the vehicle through the unsigned link: the link's
    status says so; on loopback, or listening only, it does not."""
    def problems(forward: str, *more: str) -> list:
        source = open_live(f"udpin:127.0.0.1:{free_udp_port()}", load_config(
            overrides=["mavlink.request_streams=false", f"mavlink.forward_url={forward}",
                       *more]))
        try:
            source.link.autopilot.target_since = time.time()
            return [text for _, text in source.link.problems(time.time())]
        finally:
            source.stop()
            source.link.connection.close()

    exposed = problems(f"udpin:0.0.0.0:{free_udp_port()}")
    assert any("listens beyond this machine, unsigned" in p for p in exposed), exposed
    assert not any("listens beyond" in p for p in problems(
        f"udpin:127.0.0.1:{free_udp_port()}"))
    assert not any("listens beyond" in p for p in problems(
        f"udpin:0.0.0.0:{free_udp_port()}", "mavlink.forward_to_autopilot=false"))
