# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A real ground station (issue 31): MAVProxy on aero_node's forward_url
records a .tlog of the link. In it: every telemetry name at the configured
rate, and the STATUSTEXTs of a flight that stalls (a low telemetry
.stall_warning) and loses its flap input; the same with MAVLink 2 signing
set up on both sides (MAVProxy's `signing key`, the node's key file); and a
MAVProxy keyed with another passphrase logs none of the node's frames.

MAVProxy accepts a frame whose signature fails when its `allow_unsigned`
setting is on (its default: pymavlink asks the same callback for an
unsigned frame and a wrongly signed one), so the keyed stations here turn
it off: the station that logs the node's frames then proves them signed
with the key, and the one with the wrong key rejects them all. Its --cmd
runs before the link's first frame is read (and its log opened); its log is
flushed at each write (`flushlogs`: a log of the node's frames alone fills
its buffer in about ten seconds, and a terminated MAVProxy loses what is
in it)."""

import shutil
import socket
import subprocess
from collections import Counter

import pytest

from orni_aero.onboard.outputs import TELEMETRY_NAMES

pytest.importorskip("rclpy")
pytest.importorskip("MAVProxy")
pytestmark = pytest.mark.ros
from helpers import fly_on_fake_autopilot  # noqa: E402

PASSPHRASE = "gliding-over-the-ridge"  # one word: MAVProxy keys with its first
RATE_HZ = 4.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def fly(domain, tmp_path, node_signed: bool, station_key: str | None,
        seconds: float = 11.0) -> list:
    """aero_node on a fake autopilot for ``seconds``, its flap servo silent
    after 6 s (a text goes out once its change has lasted a second: the
    flight goes on for 5 s more), MAVProxy on forward_url (keyed with ``station_key``, if any,
    and then accepting signed frames only): the messages of MAVProxy's .tlog
    from component 191, with their logging times."""
    from pymavlink import mavutil

    mavproxy = shutil.which("mavproxy.py")
    assert mavproxy, "MAVProxy (a test dependency) is not installed"
    station = free_port()
    tlog = tmp_path / f"gcs-{node_signed}-{station_key is not None}.tlog"
    key_file = tmp_path / "signing.key"
    key_file.write_text(PASSPHRASE)
    key_file.chmod(0o600)
    ground = subprocess.Popen(
        [mavproxy, f"--master=udpin:127.0.0.1:{station}", f"--logfile={tlog}", "--daemon",
         "--non-interactive", f"--state-basedir={tmp_path}"]
        + ["--cmd", "set flushlogs 1" + (f";set allow_unsigned 0;signing key {station_key}"
                                         if station_key else "")],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        fly_on_fake_autopilot(domain, [
            "-p", f"mavlink.forward_url:=udpout:127.0.0.1:{station}",
            "-p", f"telemetry.rate_hz:={RATE_HZ}", "-p", "telemetry.max_bytes_per_s:=2000.0",
            "-p", "telemetry.stall_warning:=0.03", "-p", "inputs.flap_error_timeout_s:=0.5"]
            + (["-p", f"mavlink.signing.key_file:={key_file}"] if node_signed else []),
            seconds, quiet_after=6.0 if seconds > 6.0 else None, seed=8)
    finally:
        ground.terminate()
        ground.wait(20)
    log = mavutil.mavlink_connection(str(tlog))
    out = []
    while (msg := log.recv_msg()) is not None:
        if msg.get_srcComponent() == 191:
            out.append(msg)
    return out


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed both sides"])
def test_mavproxy_records_the_telemetry_and_the_texts(domain, tmp_path, signed):
    messages = fly(domain, tmp_path, node_signed=signed,
                   station_key=PASSPHRASE if signed else None)
    values = [m for m in messages if m.get_type() == "NAMED_VALUE_FLOAT"]
    assert {m.name for m in values} == set(TELEMETRY_NAMES) - {"AeroKL"}
    lift = [m._timestamp for m in values if m.name == "AeroLift"]
    rate = (len(lift) - 1) / (lift[-1] - lift[0])
    assert rate == pytest.approx(RATE_HZ, rel=0.2)
    texts = Counter(m.text for m in messages if m.get_type() == "STATUSTEXT")
    assert "Aero: flap input lost" in texts, texts
    assert any(text.startswith("Aero: stall ") and text.endswith("% of the span")
               for text in texts), texts



def test_mavproxy_with_another_key_rejects_every_frame_of_the_node(domain, tmp_path):
    messages = fly(domain, tmp_path, node_signed=True, station_key="another-passphrase",
                   seconds=4.0)
    assert messages == []
