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
from orni_aero.sources import signing as signing_module
from orni_aero.sources.common import source_status
from orni_aero.sources.mavlink import MavlinkSource
from orni_aero.sources.signing import SIGNING_TICK_S, STORE_MARGIN_S, SigningClock

pytestmark = pytest.mark.edges

KEY = hashlib.sha256(b"flapping").digest()
OTHER_KEY = hashlib.sha256(b"another").digest()


def key_file(tmp_path, key: bytes = KEY):
    path = tmp_path / "signing.key"
    path.write_text(key.hex())
    path.chmod(0o600)
    return path


def signed_source(tmp_path, port: int, *more: str) -> MavlinkSource:
    return MavlinkSource(f"udpin:127.0.0.1:{port}", load_config(overrides=[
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
    assert source.signing.rejections["bad signature"] == 1
    assert source.signing.rejections["replayed timestamp"] == 0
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
    assert source.connection.mav.signing.timestamp < 10_000  # in 1970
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
