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
import threading
import time
from collections import Counter

import pytest

from orni_aero.config import load_config
from orni_aero.link.parameters import MAVLINK_PARAMETERS
from orni_aero.onboard.outputs import TELEMETRY_NAMES

pytest.importorskip("rclpy")
pytest.importorskip("MAVProxy")
pytestmark = pytest.mark.ros
from helpers import PARAMS, fly_on_fake_autopilot  # noqa: E402

PASSPHRASE = "gliding-over-the-ridge"  # one word: MAVProxy keys with its first
RATE_HZ = 4.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def fly(domain, tmp_path, node_signed: bool, station_key: str | None,
        seconds: float = 11.0, commands=()) -> tuple[list, str]:
    """aero_node on a fake autopilot for ``seconds``, its flap servo silent
    after 6 s (a text goes out once its change has lasted a second: the
    flight goes on for 5 s more), MAVProxy on forward_url (keyed with
    ``station_key``, if any, and then accepting signed frames only; typed
    ``commands`` at its prompt, each (a text it printed, seconds after it,
    the line)): the
    messages of MAVProxy's .tlog from component 191, with their logging
    times, and what MAVProxy printed."""
    from pymavlink import mavutil

    mavproxy = shutil.which("mavproxy.py")
    assert mavproxy, "MAVProxy (a test dependency) is not installed"
    station = free_port()
    tlog = tmp_path / f"gcs-{node_signed}-{station_key is not None}.tlog"
    key_file = tmp_path / "signing.key"
    key_file.write_text(PASSPHRASE)
    key_file.chmod(0o600)
    printed = tmp_path / "mavproxy.out"
    # Its prompt reads the commands from a pipe; without any, a daemon.
    prompt = ["--non-interactive", "--daemon"] if not commands else []
    with open(printed, "w") as out:
        ground = subprocess.Popen(
            [mavproxy, f"--master=udpin:127.0.0.1:{station}", f"--logfile={tlog}",
             f"--state-basedir={tmp_path}", *prompt]
            + ["--cmd", "set flushlogs 1;set param_ftp 0"
               + (f";set allow_unsigned 0;signing key {station_key}" if station_key else "")],
            cwd=tmp_path, stdin=subprocess.PIPE, stdout=out, stderr=subprocess.STDOUT,
            text=True)

    def type_commands():
        end = time.monotonic() + seconds + 20.0
        for awaited, delay, line in commands:
            while awaited not in printed.read_text() and time.monotonic() < end:
                time.sleep(0.1)
            time.sleep(delay)
            ground.stdin.write(line + "\n")
            ground.stdin.flush()

    typist = threading.Thread(target=type_commands, daemon=True)
    typist.start()
    try:
        fly_on_fake_autopilot(domain, [
            "-p", f"mavlink.forward_url:=udpout:127.0.0.1:{station}",
            "-p", f"telemetry.rate_hz:={RATE_HZ}", "-p", "telemetry.max_bytes_per_s:=2000.0",
            "-p", "telemetry.stall_warning:=0.03", "-p", "inputs.flap_error_timeout_s:=0.5"]
            + (["-p", f"mavlink.signing.key_file:={key_file}"] if node_signed else []),
            seconds, quiet_after=6.0 if seconds > 6.0 and not commands else None, seed=8)
    finally:
        typist.join(5)
        ground.terminate()
        try:
            ground.wait(10)
        except subprocess.TimeoutExpired:  # its log writer thread may hang
            ground.kill()
            ground.wait(5)
    log = mavutil.mavlink_connection(str(tlog))
    out = []
    while (msg := log.recv_msg()) is not None:
        if msg.get_srcComponent() == 191:
            out.append(msg)
    return out, printed.read_text()


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed both sides"])
def test_mavproxy_records_the_telemetry_and_the_texts(domain, tmp_path, signed):
    messages, _ = fly(domain, tmp_path, node_signed=signed,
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
    messages, _ = fly(domain, tmp_path, node_signed=True, station_key="another-passphrase",
                      seconds=4.0)
    assert messages == []


def test_mavproxy_reads_and_sets_the_node_parameters(domain, tmp_path):
    """MAVProxy's own `param` commands on component 191, typed at its prompt
    during a flight: fetch lists every parameter of the table with its
    configured value; a set of AERO_TLM_RATE is confirmed and halves the
    telemetry rate the station logs; a set of the read-only AERO_TLM_BUDGET
    is refused, its value unchanged, with a text saying why."""
    messages, printed = fly(domain, tmp_path, node_signed=False, station_key=None,
                            seconds=12.0, commands=[
                                ("online system", 0.0, "set target_component 191"),
                                ("change target_component", 0.0, "param fetch"),
                                ("Received", 0.0, "param show AERO*"),
                                ("AERO_TXT_INTVL", 2.0,
                                 f"param set AERO_TLM_RATE {RATE_HZ / 2:g}"),
                                ("AERO_TXT_INTVL", 2.5, "param set AERO_TLM_BUDGET 10"),
                                ("read-only", 2.0, "param show AERO_TLM_*")])
    assert f"Received {len(MAVLINK_PARAMETERS)} parameters" in printed, printed
    cfg = load_config(PARAMS, [f"telemetry.rate_hz={RATE_HZ}",
                               "telemetry.max_bytes_per_s=2000.0",
                               "telemetry.stall_warning=0.03"], node="aero_node")
    shown = {}
    for line in printed.splitlines():  # "AERO_TLM_RATE    4.0", after the prompt
        words = line.split()
        if len(words) >= 2 and words[-2].startswith("AERO_"):
            shown.setdefault(words[-2], []).append(float(words[-1]))
    for parameter in MAVLINK_PARAMETERS:
        section, name = parameter.key.split(".")
        configured = float(getattr(getattr(cfg, section), name))
        assert shown[parameter.mavlink_id][0] == pytest.approx(configured, rel=1e-6), shown
    assert shown["AERO_TLM_RATE"][-1] == RATE_HZ / 2, printed
    # Refused: the node answers with the value unchanged (MAVProxy keeps it
    # and, once its retries run out, says "Failed to set": not within the
    # flight on a busy machine), and says why in a text.
    assert shown["AERO_TLM_BUDGET"][-1] == 2000.0 and len(shown["AERO_TLM_BUDGET"]) >= 2, \
        printed
    texts = [m.text for m in messages if m.get_type() == "STATUSTEXT"]
    assert any("AERO_TLM_BUDGET" in t and "read-only" in t for t in texts), texts
    # The logged rate of a value before the node confirmed the set and after.
    confirmed = next(m._timestamp for m in messages if m.get_type() == "PARAM_VALUE"
                     and m.param_id == "AERO_TLM_RATE" and m.param_value == RATE_HZ / 2)
    lift = [m._timestamp for m in messages
            if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "AeroLift"]
    before = [t for t in lift if t < confirmed - 0.3]
    after = [t for t in lift if t > confirmed + 0.3]
    assert len(before) >= 4 and len(after) >= 4, (before, after)
    assert (len(before) - 1) / (before[-1] - before[0]) == pytest.approx(RATE_HZ, rel=0.25)
    assert (len(after) - 1) / (after[-1] - after[0]) == pytest.approx(RATE_HZ / 2, rel=0.25)
