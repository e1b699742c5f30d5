# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""MAVLink 2 signing of the live link (issue 31, item 6), on real sockets
with real pymavlink bytes: the key from its file (a passphrase as MAVProxy
hashes it, or hex), a fake autopilot that enforces signing grants the
signed node's requests and refuses the unsigned one's, and with
require_signed a spoofer's unsigned frames never reach the estimator, nor a
ground station's the autopilot."""

from __future__ import annotations

import hashlib
import math
import os
import socket
import subprocess
import sys
import textwrap
import time

import pytest
from fake_autopilot import FakeAutopilot, UdpTransport
from test_autopilot_link import Reader, free_udp_port

from orni_aero.config import ConfigError, load_config
from orni_aero.link.live import open_live
from orni_aero.link.signing import read_key_file
from orni_aero.sources.common import SourceError, source_status
from orni_aero.sources.mavlink import MavlinkSource

pytestmark = pytest.mark.edges

PASSPHRASE = "flapping wings over the hill"
# MAVProxy's passphrase_to_key: SHA-256 of the passphrase's ASCII bytes.
KEY = hashlib.sha256(PASSPHRASE.encode("ascii")).digest()


def key_file(tmp_path, text: str, mode: int = 0o600):
    path = tmp_path / "signing.key"
    path.write_text(text)
    os.chmod(path, mode)
    return path


def test_a_key_file_holds_a_passphrase_or_the_key_in_hex(tmp_path):
    assert read_key_file(str(key_file(tmp_path, PASSPHRASE + "\n"))) == (KEY, None)
    assert read_key_file(str(key_file(tmp_path, KEY.hex().upper()))) == (KEY, None)
    key, warning = read_key_file(str(key_file(tmp_path, PASSPHRASE, 0o644)))
    assert key == KEY and "readable by others (mode 644)" in warning
    assert PASSPHRASE not in warning and KEY.hex() not in warning
    for bad, why in (("", "expected one line"), ("a\nb", "expected one line"),
                     ("caf\u00e9", "not ASCII")):
        with pytest.raises(SourceError, match=why):
            read_key_file(str(key_file(tmp_path, bad)))
    with pytest.raises(SourceError, match="cannot read the file it names"):
        read_key_file(str(tmp_path / "missing.key"))
    with pytest.raises(ConfigError, match="require_signed: true needs"):
        load_config(overrides=["mavlink.signing.require_signed=true"])


def test_a_key_file_is_read_without_its_whitespace_and_a_near_key_is_warned_of(tmp_path):
    """Issue 35, item 16: 64 hex digits and a trailing space are the key, not a
    passphrase; 63 hex digits are a passphrase said to be one; a passphrase
    put in the parameter itself (for the file's path) is never echoed."""
    assert read_key_file(str(key_file(tmp_path, KEY.hex() + " \n"))) == (KEY, None)
    assert read_key_file(str(key_file(tmp_path, "\t" + KEY.hex() + "\r\n"))) == (KEY, None)
    key, warning = read_key_file(str(key_file(tmp_path, KEY.hex()[:63])))
    assert key == hashlib.sha256(KEY.hex()[:63].encode()).digest()
    assert "holds 63 hex digits, not a key's 64: taken as a passphrase" in warning
    assert read_key_file(str(key_file(tmp_path, PASSPHRASE)))[1] is None  # words: no warning
    with pytest.raises(SourceError) as refused:
        read_key_file(PASSPHRASE)
    assert PASSPHRASE not in str(refused.value)
    assert "takes the path of a key file, never the key itself" in str(refused.value)


def signed_source(port: int, path, *more: str) -> MavlinkSource:
    return open_live(f"udpin:127.0.0.1:{port}", load_config(overrides=[
        f"mavlink.signing.key_file={path}", *more]))


def test_an_autopilot_that_enforces_signing_answers_the_signed_node_only(tmp_path):
    path = key_file(tmp_path, PASSPHRASE)
    for signed in (True, False):
        port = free_udp_port()
        source = signed_source(port, path) if signed else open_live(
            f"udpin:127.0.0.1:{port}", load_config())
        fake = FakeAutopilot(UdpTransport(port), signing_key=KEY).start()
        reader = Reader(source)
        time.sleep(4.0)  # the clock's first 1.5 s are not used (autopilot.USE_AFTER_S)
        source.link.autopilot.target_since -= 10.0  # as if heard for longer than an answer takes
        now = time.time()
        problems = [text for _, text in source.link.problems(now)]
        level, _, values = source_status(source, now)
        fake.stop()
        reader.stop()
        if signed:
            assert fake.interval_requests and fake.timesync_answered > 0
            assert fake.parser.signing.goodsig_count > 20 and not fake.parser.signing.reject_count
            assert values["signing"].startswith("on (link id 0")
            assert not any("answered none" in p for p in problems), problems
        else:
            assert not fake.interval_requests and not fake.timesync_answered
            assert fake.parser.signing.reject_count > 5
            assert level >= 1 and any("MAVLink 2 signing" in p for p in problems), problems
            assert values["signing"] == "off"
        # The autopilot's signed frames are read either way (at its default 4 Hz unasked).
        assert len(reader.flaps) > 8
        assert KEY.hex() not in repr(values) and PASSPHRASE not in repr(values)


SPOOFER = textwrap.dedent("""
    import socket, sys, time
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2
    port, seconds = int(sys.argv[1]), float(sys.argv[2])
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)  # posing as the autopilot
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    end, n = time.monotonic() + seconds, 0
    while time.monotonic() < end:
        s.sendto(mav.servo_output_raw_encode(n, 0, 2000, *[1500] * 7).pack(mav),
                 ("127.0.0.1", port))
        n += 1
        time.sleep(0.01)
    print(n)
""")


def test_with_require_signed_unsigned_frames_never_reach_the_estimator_nor_the_autopilot(
        tmp_path):
    """A spoofer posing as the autopilot sends unsigned SERVO_OUTPUT_RAW at
    the flap servo's end stop (45 deg) beside the autopilot's signed ones
    (+-30 deg); a ground station on forward_url sends unsigned commands to
    an autopilot that would take them. Neither gets through; both are
    counted."""
    port, station_port = free_udp_port(), free_udp_port()
    station = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    station.bind(("127.0.0.1", station_port))
    station.settimeout(0.05)
    source = signed_source(port, key_file(tmp_path, KEY.hex()),
                           "mavlink.signing.require_signed=true",
                           f"mavlink.forward_url=udpout:127.0.0.1:{station_port}")
    fake = FakeAutopilot(UdpTransport(port), signing_key=KEY, allow_unsigned=True).start()
    reader = Reader(source)
    spoofer = subprocess.Popen([sys.executable, "-c", SPOOFER, str(port), "3"],
                               stdout=subprocess.PIPE, text=True)
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    end, sent_by_station = time.monotonic() + 3.0, 0
    while time.monotonic() < end:
        try:
            _, node_address = station.recvfrom(65536)
        except TimeoutError:
            continue
        station.sendto(gcs.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(gcs),
                       node_address)
        sent_by_station += 1
    spoofed = int(spoofer.communicate(timeout=10)[0])
    time.sleep(0.2)
    _, _, values = source_status(source, time.time())
    fake.stop()
    reader.stop()
    station.close()
    angles = [abs(angle) for _, angle in reader.flaps]
    assert len(angles) > 100 and max(angles) < math.radians(35.0)  # none at 45 deg
    assert spoofed > 100 and sent_by_station > 20
    assert fake.heard[(255, "COMMAND_LONG")] == 0
    # The spoofer's datagrams come from another address than the autopilot's:
    # dropped as a stranger's (issue 36) once the autopilot is heard, else
    # as unsigned.
    assert source.link.signing.rejected + source.link.strangers >= spoofed + sent_by_station - 5
    assert int(values["frames refused: unsigned"]) == source.link.signing.rejections["unsigned"]
