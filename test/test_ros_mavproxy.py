# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A real ground station (issue 31): MAVProxy on aero_node's forward_url
records a .tlog of the link. In it: every telemetry name at the configured
rate, and the STATUSTEXTs of a flight that stalls (a low telemetry
.stall_warning) and loses its flap input; the same with MAVLink 2 signing
set up on both sides (MAVProxy's `signing key`, the node's key file). That
a keyed peer refuses the unsigned or wrongly keyed node is tested against
pymavlink's own check (test_signing.py): MAVProxy 1.8.74 keyed late (its
--cmd runs after the link is up) and, in a trial, logged frames of a wrong
key."""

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

PASSPHRASE = "gliding over the ridge"
RATE_HZ = 4.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def fly(domain, tmp_path, node_signed: bool, station_signed: bool) -> list:
    """aero_node on a fake autopilot for 9 s, its flap servo silent from
    6 s, MAVProxy on forward_url: the messages of MAVProxy's .tlog from
    component 191, with their logging times."""
    from pymavlink import mavutil

    mavproxy = shutil.which("mavproxy.py")
    assert mavproxy, "MAVProxy (a test dependency) is not installed"
    station = free_port()
    tlog = tmp_path / f"gcs-{node_signed}-{station_signed}.tlog"
    key_file = tmp_path / "signing.key"
    key_file.write_text(PASSPHRASE)
    key_file.chmod(0o600)
    ground = subprocess.Popen(
        [mavproxy, f"--master=udpin:127.0.0.1:{station}", f"--logfile={tlog}", "--daemon",
         "--non-interactive", f"--state-basedir={tmp_path}"]
        + (["--cmd", f"signing key {PASSPHRASE}"] if station_signed else []),
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        fly_on_fake_autopilot(domain, [
            "-p", f"mavlink.forward_url:=udpout:127.0.0.1:{station}",
            "-p", f"telemetry.rate_hz:={RATE_HZ}", "-p", "telemetry.max_bytes_per_s:=2000.0",
            "-p", "telemetry.stall_warning:=0.03", "-p", "inputs.flap_error_timeout_s:=0.5"]
            + (["-p", f"mavlink.signing.key_file:={key_file}"] if node_signed else []),
            9.0, quiet_after=6.0, seed=8)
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
    messages = fly(domain, tmp_path, node_signed=signed, station_signed=signed)
    values = [m for m in messages if m.get_type() == "NAMED_VALUE_FLOAT"]
    assert {m.name for m in values} == set(TELEMETRY_NAMES) - {"AeroKL"}
    lift = [m._timestamp for m in values if m.name == "AeroLift"]
    rate = (len(lift) - 1) / (lift[-1] - lift[0])
    assert rate == pytest.approx(RATE_HZ, rel=0.2)
    texts = Counter(m.text for m in messages if m.get_type() == "STATUSTEXT")
    assert "Aero: flap input lost" in texts, texts
    assert any(text.startswith("Aero: stall ") and text.endswith("% of the span")
               for text in texts), texts

