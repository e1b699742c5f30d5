# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The node's link against attack (issue 36), on real sockets with real
pymavlink bytes: a forged frame with another key's signature and a
timestamp near 2^48 changes no stream state (the C library's order), a
key mismatch is said in words, and the signing timestamps never go behind
(a flight computer booted in 1970 is still heard by a signing autopilot)."""

from __future__ import annotations

import hashlib
import time

import pytest
from fake_autopilot import FakeAutopilot, UdpTransport
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from test_autopilot_link import Reader, free_udp_port

from orni_aero.config import load_config
from orni_aero.link import signing as signing_module
from orni_aero.link.live import open_live
from orni_aero.link.signing import SIGNING_TICK_S, STORE_MARGIN_S, SigningClock
from orni_aero.sources.common import source_status
from orni_aero.sources.mavlink import MavlinkSource

pytestmark = pytest.mark.edges

KEY = hashlib.sha256(b"flapping").digest()
OTHER_KEY = hashlib.sha256(b"another").digest()


def key_file(tmp_path, key: bytes = KEY):
    path = tmp_path / "signing.key"
    path.write_text(key.hex())
    path.chmod(0o600)
    return path


def signed_source(tmp_path, port: int, *more: str) -> MavlinkSource:
    return open_live(f"udpin:127.0.0.1:{port}", load_config(overrides=[
        f"mavlink.signing.key_file={key_file(tmp_path)}",
        "mavlink.signing.require_signed=true", *more]))


def forged_heartbeat(system: int = 1, component: int = 1, link_id: int = 3) -> bytes:
    """A HEARTBEAT as the autopilot's (system, component, link id), signed
    with another key, its timestamp near 2^48, its checksum correct."""
    mav = mavlink2.MAVLink(None, srcSystem=system, srcComponent=component)
    mav.signing.secret_key = OTHER_KEY
    mav.signing.sign_outgoing = True
    mav.signing.link_id = link_id
    mav.signing.timestamp = (1 << 48) - 1000
    return mav.heartbeat_encode(mavlink2.MAV_TYPE_FLAPPING_WING,
                                mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4).pack(mav)


def test_a_forged_frame_changes_no_stream_state(tmp_path):
    """Before the fix: after one such frame every genuine frame was "old"
    (0 estimates a second, the link "silent" while frames arrived)."""
    port = free_udp_port()
    source = signed_source(tmp_path, port)
    fake = FakeAutopilot(UdpTransport(port), signing_key=KEY).start()
    reader = Reader(source)
    try:
        time.sleep(2.5)
        before = len(reader.flaps)
        fake.transport.send(forged_heartbeat())  # from the autopilot's own address
        time.sleep(2.0)
        after = len(reader.flaps) - before
        level, message, values = source_status(source, time.time())
    finally:
        fake.stop()
        reader.stop()
    assert before > 50 and after > 0.8 * 50 * 2.0, (before, after)  # its 50 Hz servo goes on
    assert source.link.signing.rejections["bad signature"] == 1
    assert source.link.signing.rejections["replayed timestamp"] == 0
    assert values["frames refused: bad signature"] == "1"
    assert "silent" not in message


def test_an_autopilot_signing_with_another_key_is_said_in_words(tmp_path):
    port = free_udp_port()
    source = signed_source(tmp_path, port)
    fake = FakeAutopilot(UdpTransport(port), signing_key=OTHER_KEY).start()
    reader = Reader(source)
    try:
        time.sleep(2.0)
        level, message, _ = source_status(source, time.time())
    finally:
        fake.stop()
        reader.stop()
    assert not reader.flaps
    assert level == 2 and "signed with another key" in message, message


def test_signing_timestamps_never_go_behind_a_clock_booted_in_1970(tmp_path, monkeypatch):
    """The node's wall clock in 1970 (a Raspberry Pi without a real-time
    clock): its frames are still newer than the autopilot's window, from the
    stored timestamp (written every 30 s, read with 60 s added) and from the
    autopilot's signed frames; the autopilot takes its commands."""
    path = key_file(tmp_path)
    stored = SigningClock(str(path) + ".timestamp")
    now = time.time()
    stored.sent(signing_module.signing_timestamp(now), now)  # a run before this one
    monkeypatch.setattr(signing_module, "WALL_CLOCK", lambda: 0.0)
    reread = SigningClock(str(path) + ".timestamp")
    assert reread.initial() >= signing_module.signing_timestamp(now) + \
        int(STORE_MARGIN_S / SIGNING_TICK_S)
    (tmp_path / "signing.key.timestamp").unlink()  # and without it: the autopilot's time
    port = free_udp_port()
    source = signed_source(tmp_path, port)
    assert source.link.connection.mav.signing.timestamp < 10_000  # in 1970
    fake = FakeAutopilot(UdpTransport(port), signing_key=KEY).start()
    reader = Reader(source)
    try:
        time.sleep(4.0)
    finally:
        fake.stop()
        reader.stop()
    assert fake.parser.signing.goodsig_count > 10, fake.parser.signing.reject_count
    assert fake.interval_requests and fake.timesync_answered > 0
    assert (tmp_path / "signing.key.timestamp").read_text().strip().isdigit()


def unsigned_source(port: int, *more: str) -> MavlinkSource:
    return open_live(f"udpin:127.0.0.1:{port}", load_config(overrides=list(more)))


def heard_by(sock, seconds: float) -> bytes:
    sock.settimeout(0.05)
    got, end = b"", time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            got += sock.recv(65536)
        except TimeoutError:
            pass
    return got


def test_a_stranger_on_the_udpin_port_hears_nothing_once_the_autopilot_is_heard():
    """Item 2 (was: one garbage byte brought 1,169 bytes of the node's
    traffic in 4 s); a peer named in mavlink.udp_peers is still heard."""
    import socket
    port = free_udp_port()
    friend = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    friend.bind(("127.0.0.1", 0))
    source = unsigned_source(port, f"mavlink.udp_peers=127.0.0.1:{friend.getsockname()[1]}")
    fake = FakeAutopilot(UdpTransport(port)).start()
    reader = Reader(source)
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        time.sleep(2.0)  # the autopilot heard
        stranger.sendto(b"\x00", ("127.0.0.1", port))
        friend.sendto(b"\x00", ("127.0.0.1", port))
        overheard, friend_heard = heard_by(stranger, 4.0), heard_by(friend, 0.5)
        flaps = len(reader.flaps)
    finally:
        fake.stop()
        reader.stop()
        stranger.close()
        friend.close()
    assert overheard == b"", len(overheard)
    assert len(friend_heard) > 100  # the node's HEARTBEAT and requests reach the peer named
    assert source.link.strangers >= 1 and flaps > 100


def test_a_gimbal_heard_first_never_becomes_the_target():
    """Item 3: a HEARTBEAT of 1/154 with MAV_AUTOPILOT_INVALID, before the
    autopilot's, on its link."""
    port = free_udp_port()
    source = unsigned_source(port)
    transport = UdpTransport(port)
    gimbal = mavlink2.MAVLink(None, srcSystem=1, srcComponent=154)
    reader = Reader(source)
    for _ in range(3):
        transport.send(gimbal.heartbeat_encode(mavlink2.MAV_TYPE_GIMBAL,
                                               mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                                               4).pack(gimbal))
        time.sleep(0.1)
    fake = FakeAutopilot(transport).start()
    try:
        time.sleep(1.5)
        for _ in range(3):  # and once the autopilot is heard, from its system
            transport.send(gimbal.heartbeat_encode(mavlink2.MAV_TYPE_GIMBAL,
                                                   mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                                                   4).pack(gimbal))
            time.sleep(0.1)
        time.sleep(1.5)
    finally:
        fake.stop()
        reader.stop()
    assert source.link.autopilot.target == (1, 1)
    assert source.link.autopilot.not_autopilot >= 3
    assert fake.interval_requests  # the requests went to the autopilot, and were answered


def test_an_acknowledgement_for_another_never_answers_the_nodes_request():
    """Item 4: a COMMAND_ACK(FAILED) of SET_MESSAGE_INTERVAL addressed to
    the ground station (255/190) is not the node's."""
    port = free_udp_port()
    source = unsigned_source(port)
    fake = FakeAutopilot(UdpTransport(port)).start()
    autopilot = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    reader = Reader(source)
    try:
        deadline = time.monotonic() + 5
        while source.link.autopilot.target is None and time.monotonic() < deadline:
            time.sleep(0.01)
        for _ in range(5):
            fake.transport.send(autopilot.command_ack_encode(
                mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAV_RESULT_FAILED, 0, 0, 255,
                190).pack(autopilot))
            time.sleep(0.05)
        time.sleep(2.0)
    finally:
        fake.stop()
        reader.stop()
    assert source.link.autopilot.acks_for_others == 5
    assert "failed" not in source.link.autopilot.acks, source.link.autopilot.acks
    assert all(r.state == "accepted" for r in source.link.autopilot.streams.requests), \
        source.link.autopilot.streams.summary()


def answers_to(fake, since: float, mtype: str) -> list:
    return [m for t, m in fake.messages if t >= since and m.get_type() == mtype
            and (m.get_srcSystem(), m.get_srcComponent()) == (1, 191)]


def test_the_node_answers_as_a_component_and_nothing_addressed_to_others():
    """Item 5: COMMAND_LONG and COMMAND_INT to 1/191 or broadcast get a
    COMMAND_ACK (UNSUPPORTED); REQUEST_MESSAGE(PROTOCOL_VERSION) is
    answered; a PING request is answered to the requester; a command for
    the autopilot (1/1) is not the node's to answer."""
    import orni_aero.link.component  # noqa: F401 - PROTOCOL_VERSION known to the parser
    port = free_udp_port()
    source = unsigned_source(port)
    fake = FakeAutopilot(UdpTransport(port)).start()
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)  # through the autopilot
    reader = Reader(source)
    try:
        deadline = time.monotonic() + 5
        while source.link.identity is None and time.monotonic() < deadline:
            time.sleep(0.01)
        since = time.time()
        send = fake.transport.send
        send(gcs.command_long_encode(1, 191, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(gcs))
        send(gcs.command_int_encode(1, 191, 0, 31000, 0, 0, 0, 0, 0, 0, 0, 0, 0).pack(gcs))
        send(gcs.command_long_encode(1, 191, 512, 0, 300, 0, 0, 0, 0, 0, 0).pack(gcs))
        send(gcs.command_long_encode(0, 0, 401, 0, 0, 0, 0, 0, 0, 0, 0).pack(gcs))  # broadcast
        send(gcs.ping_encode(123456, 7, 0, 0).pack(gcs))
        send(gcs.command_long_encode(1, 1, 402, 0, 0, 0, 0, 0, 0, 0, 0).pack(gcs))  # not ours
        send(gcs.command_long_encode(1, 154, 403, 0, 0, 0, 0, 0, 0, 0, 0).pack(gcs))
        time.sleep(1.0)
    finally:
        fake.stop()
        reader.stop()
    acks = {(a.command, a.result): (a.target_system, a.target_component)
            for a in answers_to(fake, since, "COMMAND_ACK")}
    assert acks == {(400, 3): (255, 190), (31000, 3): (255, 190), (512, 0): (255, 190),
                    (401, 3): (255, 190)}, acks
    versions = answers_to(fake, since, "PROTOCOL_VERSION")
    assert len(versions) == 1 and versions[0].max_version == 200
    pings = answers_to(fake, since, "PING")
    assert [(p.time_usec, p.seq, p.target_system, p.target_component) for p in pings] == \
        [(123456, 7, 255, 190)]


def test_everything_the_node_sends_counts_against_the_budget(tmp_path):
    """Item 7: values, TIMESYNC, HEARTBEAT, commands and answers in one
    account, by kind, within telemetry.max_bytes_per_s (the values thinned
    first); measured on the node's own sends, signed, at the defaults."""
    from common import feed_flight

    from orni_aero.onboard.estimator import AeroEstimator, Estimate
    from orni_aero.synthetic.flight import Segment, synthesize

    cfg = load_config()
    estimator = AeroEstimator(cfg)
    estimates = [r for r in feed_flight(estimator, synthesize([Segment(2.0)], rate_hz=200.0))
                 if isinstance(r, Estimate)]
    port = free_udp_port()
    source = signed_source(tmp_path, port)
    downlink = source.link.open_downlink(load_config(overrides=[
        f"mavlink.signing.key_file={key_file(tmp_path)}"]))
    fake = FakeAutopilot(UdpTransport(port), signing_key=KEY).start()
    reader = Reader(source)
    try:
        end = time.monotonic() + 9.0
        i = 0
        while time.monotonic() < end:
            downlink.offer(estimates[i % len(estimates)])  # a new estimate at 20 Hz
            i += 1
            time.sleep(0.05)
        now = time.time()
        total, kinds = source.link.sent_bytes.bytes_per_s(now), source.link.sent_bytes.by_kind(now)
        _, _, values = source_status(source, now)
    finally:
        fake.stop()
        reader.stop()
    print(f"bytes a second by kind: {kinds} (total {total:.0f})")
    assert total <= cfg.telemetry.max_bytes_per_s, kinds
    assert {"values", "TIMESYNC", "HEARTBEAT"} <= set(kinds), kinds
    assert kinds["values"] > 300  # most of the budget is the pilot's values
    assert values["bytes sent a second: values"] == f"{kinds['values']:.0f}"
    assert fake.heard[(1, "NAMED_VALUE_FLOAT")] > 50


def raw_frame(msgid: int, payload: bytes, system: int = 1, component: int = 1) -> bytes:
    """A MAVLink 2 frame of a message id no dialect here knows (its checksum
    as its sender's dialect would make it: not checkable here)."""
    header = bytes([0xFD, len(payload), 0, 0, 7, system, component,
                    msgid & 0xFF, (msgid >> 8) & 0xFF, msgid >> 16])
    return header + payload + b"\x12\x34"


def test_forwarding_routes_as_a_router_does():
    """Item 10: a frame of an unknown id goes on raw; a ground station's
    command for a system not on the autopilot's side (42/1) and one for the
    node itself do not go to the autopilot (the node's is answered on the
    endpoint); SETUP_SIGNING never goes to the endpoint."""
    import socket
    port = free_udp_port()
    station = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    station.bind(("127.0.0.1", 0))
    station.settimeout(0.05)
    source = unsigned_source(port, "mavlink.forward_url=udpout:127.0.0.1:"
                             f"{station.getsockname()[1]}")
    fake = FakeAutopilot(UdpTransport(port)).start()
    reader = Reader(source)
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    autopilot = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    unknown = raw_frame(44000, b"orni-aero raw frame")  # in no dialect, "all" neither
    received = b""
    try:
        deadline = time.monotonic() + 5
        node = None
        while time.monotonic() < deadline and (node is None or source.link.identity is None):
            try:
                data, node = station.recvfrom(65536)
                received += data
            except TimeoutError:
                pass
        fake.transport.send(unknown)
        fake.transport.send(autopilot.setup_signing_encode(255, 190, bytes(range(32)),
                                                           12345).pack(autopilot))
        for _ in range(2):  # the station heard first (as its HEARTBEATs are, at 1 Hz)
            station.sendto(gcs.heartbeat_encode(6, 8, 0, 0, 4).pack(gcs), node)
            time.sleep(0.2)
        since = time.time()
        for _ in range(3):
            station.sendto(gcs.heartbeat_encode(6, 8, 0, 0, 4).pack(gcs), node)
            station.sendto(gcs.command_long_encode(42, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
                           .pack(gcs), node)
            station.sendto(gcs.command_long_encode(1, 191, 401, 0, 0, 0, 0, 0, 0, 0, 0)
                           .pack(gcs), node)
            station.sendto(gcs.command_long_encode(1, 1, 402, 0, 0, 0, 0, 0, 0, 0, 0)
                           .pack(gcs), node)
            time.sleep(0.1)
        station.sendto(gcs.heartbeat_encode(6, 8, 0, 0, 4).pack(gcs), node)
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            try:
                received += station.recv(65536)
            except TimeoutError:
                pass
    finally:
        fake.stop()
        reader.stop()
        station.close()
    commands = [m.command for t, m in fake.messages if t >= since
                and m.get_type() == "COMMAND_LONG" and m.get_srcSystem() == 255]
    # Only the one for the autopilot (one of them at least: pymavlink's udpout
    # endpoint may hand over the first of its datagrams twice, the second
    # then dropped as an echo of the first with its neighbours).
    assert commands and set(commands) == {402}, commands
    assert unknown in received  # the unknown id's frame, byte for byte
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    heard = [m for m in parser.parse_buffer(received) or [] if m.get_type() != "BAD_DATA"]
    assert not [m for m in heard if m.get_type() == "SETUP_SIGNING"]
    acks = [m for m in heard if m.get_type() == "COMMAND_ACK" and m.command == 401]
    assert len(acks) == 3 and all((m.get_srcSystem(), m.get_srcComponent()) == (1, 191)
                                  for m in acks)
    assert source.link.forward.routes.no_route >= 3


class Settings:
    """A configuration that a ParameterServer sets (as the node's ROS
    parameters do, through the schema's checks)."""

    def __init__(self, cfg):
        self.cfg = cfg

    def set(self, key, value):
        try:
            self.cfg = self.cfg.with_values({key: value})
        except Exception as exc:  # noqa: BLE001 - the reason is the answer
            return str(exc)
        return None


def parameter_link(tmp_path, signed: bool = False):
    from orni_aero.link.parameters import ParameterServer
    port = free_udp_port()
    source = signed_source(tmp_path, port) if signed else unsigned_source(port)
    settings = Settings(load_config())
    source.link.serve_parameters(ParameterServer(lambda: settings.cfg, settings.set, signed))
    fake = FakeAutopilot(UdpTransport(port), **({"signing_key": KEY} if signed else {}))
    fake.start()
    reader = Reader(source)
    deadline = time.monotonic() + 5
    while source.link.identity is None and time.monotonic() < deadline:
        time.sleep(0.01)
    return source, settings, fake, reader


def node_messages(fake, since: float, mtype: str) -> list:
    return [m for t, m in fake.messages if t >= since and m.get_type() == mtype
            and m.get_srcComponent() == 191]


def test_the_parameter_protocol_serves_the_nodes_table(tmp_path):
    """Item 6 with raw pymavlink: the list with a consistent count and
    index, a read by name and by index, a set that takes effect, one out of
    range and one of a read-only key answered with the unchanged value and
    a STATUSTEXT naming why."""
    from orni_aero.link.parameters import MAVLINK_PARAMETERS
    source, settings, fake, reader = parameter_link(tmp_path)
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    send = fake.transport.send
    try:
        since = time.time()
        send(gcs.param_request_list_encode(1, 191).pack(gcs))
        time.sleep(0.5)
        listed = node_messages(fake, since, "PARAM_VALUE")
        since = time.time()
        send(gcs.param_request_read_encode(1, 191, b"AERO_STALL_WARN", -1).pack(gcs))
        send(gcs.param_request_read_encode(1, 191, b"", 0).pack(gcs))
        time.sleep(0.5)
        read = node_messages(fake, since, "PARAM_VALUE")
        since = time.time()
        send(gcs.param_set_encode(1, 191, b"AERO_TLM_RATE", 3.0, 9).pack(gcs))
        time.sleep(0.5)
        set_ok = node_messages(fake, since, "PARAM_VALUE")
        since = time.time()
        send(gcs.param_set_encode(1, 191, b"AERO_TLM_RATE", 500.0, 9).pack(gcs))
        send(gcs.param_set_encode(1, 191, b"AERO_TLM_BUDGET", 5000.0, 9).pack(gcs))
        send(gcs.param_set_encode(1, 1, b"AERO_TLM_RATE", 7.0, 9).pack(gcs))  # another's
        time.sleep(0.5)
        refused = node_messages(fake, since, "PARAM_VALUE")
        texts = [m.text for m in node_messages(fake, since, "STATUSTEXT")]
    finally:
        fake.stop()
        reader.stop()
    n = len(MAVLINK_PARAMETERS)
    listed.sort(key=lambda m: m.param_index)  # the fake's link jitters their order
    assert [(m.param_id, m.param_index, m.param_count) for m in listed] == \
        [(p.mavlink_id, i, n) for i, p in enumerate(MAVLINK_PARAMETERS)]
    assert {m.param_id: m.param_type for m in listed}["AERO_CAL_APPLY"] == 6  # INT32
    assert sorted((m.param_id, round(m.param_value, 6)) for m in read) == \
        sorted([("AERO_STALL_WARN", 0.3), (MAVLINK_PARAMETERS[0].mavlink_id, 2.0)])
    assert [(m.param_id, m.param_value) for m in set_ok] == [("AERO_TLM_RATE", 3.0)]
    assert settings.cfg.telemetry.rate_hz == 3.0
    assert sorted((m.param_id, m.param_value) for m in refused) == \
        [("AERO_TLM_BUDGET", 640.0), ("AERO_TLM_RATE", 3.0)]
    assert sorted(texts) == ["Aero: AERO_TLM_BUDGET not set: read-only",
                             "Aero: AERO_TLM_RATE not set: range [0.01, 50]"], texts


def test_on_a_signed_link_only_a_signed_frame_sets_a_parameter(tmp_path):
    source, settings, fake, reader = parameter_link(tmp_path, signed=True)
    unsigned = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    try:
        time.sleep(0.5)
        since = time.time()
        # Through the autopilot's link, unsigned (an autopilot that relays
        # what it takes unsigned, or a spoofer on its address).
        source.link.signing.require_signed = False  # read, so that the answer is the test
        fake.transport.send(unsigned.param_set_encode(1, 191, b"AERO_TLM_RATE", 4.0,
                                                      9).pack(unsigned))
        time.sleep(0.5)
        answers = node_messages(fake, since, "PARAM_VALUE")
        texts = [m.text for m in node_messages(fake, since, "STATUSTEXT")]
    finally:
        fake.stop()
        reader.stop()
    assert settings.cfg.telemetry.rate_hz == 2.0
    assert [(m.param_id, m.param_value) for m in answers] == [("AERO_TLM_RATE", 2.0)]
    assert texts == ["Aero: AERO_TLM_RATE not set: unsigned"]
