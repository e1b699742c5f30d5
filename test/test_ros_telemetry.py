# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The estimates down to the pilot (issue 31): aero_node on a live link to a
fake autopilot (real pymavlink bytes over UDP) sends as a component of the
vehicle, its cycle means as NAMED_VALUE_FLOAT at telemetry.rate_hz and
STATUSTEXT when the flap input is lost; a budget it cannot keep is refused at
start."""

import math
import socket

import pytest

from orni_aero.aero.model import STANDARD_GRAVITY
from orni_aero.config import load_config
from orni_aero.onboard.outputs import TELEMETRY_NAMES

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros
from fake_autopilot import F  # noqa: E402
from helpers import NodeProcess, fly_on_fake_autopilot  # noqa: E402

VEHICLE = 7  # not the fake's default 1, nor the node's 254 before it hears one


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_aero_node_sends_its_estimates_to_the_autopilot_as_a_component_of_the_vehicle(
        domain):
    from diagnostic_msgs.msg import DiagnosticArray

    fake, got, lost_at, _ = fly_on_fake_autopilot(
        domain, ["-p", "inputs.flap_error_timeout_s:=0.5"], 10.0, quiet_after=7.0,
        collect=[(DiagnosticArray, "/diagnostics")], seed=5, system_id=VEHICLE)
    diagnostics = got["/diagnostics"]
    messages = fake.messages
    # Before the vehicle is heard, only a HEARTBEAT, as 254; then everything as
    # the vehicle's own component 191.
    senders = {(m.get_srcSystem(), m.get_srcComponent()) for _, m in messages}
    assert senders <= {(254, 191), (VEHICLE, 191)}, senders
    assert {m.get_type() for _, m in messages if m.get_srcSystem() == 254} <= {"HEARTBEAT"}
    assert {"HEARTBEAT", "COMMAND_LONG", "TIMESYNC", "NAMED_VALUE_FLOAT"} <= {
        m.get_type() for _, m in messages if m.get_srcSystem() == VEHICLE}
    heartbeat = next(m for _, m in messages if m.get_type() == "HEARTBEAT"
                     and m.get_srcSystem() == VEHICLE)
    assert heartbeat.type == 18  # MAV_TYPE_ONBOARD_CONTROLLER

    values = [(t, m) for t, m in messages if m.get_type() == "NAMED_VALUE_FLOAT"
              and t < lost_at]
    names = {m.name for _, m in values}
    # Every name of the outputs table but the lift factor (not applied here).
    assert names == set(TELEMETRY_NAMES) - {"AeroKL"}, names
    for name in names:
        times = [t for t, m in values if m.name == name]
        rate = (len(times) - 1) / (times[-1] - times[0])
        assert rate == pytest.approx(2.0, rel=0.2), (name, rate)
    last = {m.name: m for _, m in values}
    # The tracked frequency is the fake's flapping; L/W is the lift over the weight.
    assert last["AeroFreq"].value == pytest.approx(F, rel=0.02)
    weight = load_config().mass.weight_kg * STANDARD_GRAVITY
    assert last["AeroLW"].value == pytest.approx(last["AeroLift"].value / weight, rel=1e-5)
    assert 0.0 <= last["AeroStall"].value <= 1.0 and last["AeroPower"].value > 0.0
    # time_boot_ms is the autopilot's time (its boot at the fake's start).
    arrived, msg = values[-1]
    assert msg.time_boot_ms / 1000 == pytest.approx(arrived - fake.boot, abs=0.2)

    texts = [(t, m) for t, m in messages if m.get_type() == "STATUSTEXT"]
    lost = [m for t, m in texts if t > lost_at]
    assert any(m.text == "Aero: flap input lost" for m in lost), [m.text for _, m in texts]
    assert all(m.text.startswith("Aero: ") and len(m.text) <= 50 for _, m in texts)
    assert next(m for m in lost if m.text == "Aero: flap input lost").severity == 3  # ERROR
    # The link's status says who the node is and what the downlink costs.
    link = [s for _, array in diagnostics for s in array.status if s.name == "aero_node: mavlink"]
    status = {kv.key: kv.value for kv in link[-1].values}
    assert status["sending as system / component"] == f"{VEHICLE} / 191"
    sent_per_s = float(status["telemetry bytes a second"])
    assert 0 < sent_per_s <= float(status["telemetry budget [B/s]"])


def test_a_telemetry_rate_beyond_the_budget_is_refused_at_start_with_the_numbers(domain):
    port = free_port()
    node = NodeProcess("aero_node", domain, ["-p", f"mavlink.url:=udpin:127.0.0.1:{port}",
                                             "-p", "telemetry.rate_hz:=10.0"])
    assert node.process.wait(30) == 2, node.output()
    out = node.output()
    n = len(TELEMETRY_NAMES)
    assert f"10 Hz x {n} values x 30 bytes = {10 * n * 30} B/s exceeds " \
           "telemetry.max_bytes_per_s = 640" in out, out
    assert not math.isnan(float(out.split("a rate of at most ")[1].split(" Hz")[0]))


def test_a_signed_aero_node_is_heard_by_an_autopilot_that_enforces_signing(domain, tmp_path):
    """mavlink.signing.key_file with a passphrase (MAVProxy's hashing): the
    fake autopilot, refusing unsigned frames, grants the streams and hears
    the telemetry; the key file readable by others is a warning; neither the
    passphrase nor the key appears in anything the node prints or publishes."""
    import hashlib
    import os

    from diagnostic_msgs.msg import DiagnosticArray

    passphrase = "ridge soaring at dusk"
    key = hashlib.sha256(passphrase.encode("ascii")).digest()
    path = tmp_path / "signing.key"
    path.write_text(passphrase + "\n")
    os.chmod(path, 0o644)
    fake, got, _, out = fly_on_fake_autopilot(
        domain, ["-p", f"mavlink.signing.key_file:={path}"], 5.0,
        collect=[(DiagnosticArray, "/diagnostics")], seed=6, signing_key=key)
    diagnostics = got["/diagnostics"]
    assert fake.interval_requests and fake.timesync_answered > 0
    assert fake.parser.signing.reject_count == 0 and fake.parser.signing.goodsig_count > 50
    assert {m.name for _, m in fake.messages if m.get_type() == "NAMED_VALUE_FLOAT"} >= \
        {"AeroLift", "AeroFreq"}
    assert "readable by others (mode 644)" in out
    published = repr([(s.message, [(kv.key, kv.value) for kv in s.values])
                      for _, array in diagnostics for s in array.status])
    assert "on (link id 0; unsigned frames accepted)" in published
    for text in (out, published):
        assert passphrase not in text and key.hex() not in text.lower()


RECORDER = """
import socket, struct, sys, time
port, seconds, path = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", port))
s.settimeout(0.1)
print("ready", flush=True)
end = time.monotonic() + seconds
with open(path, "wb") as f:  # a ground station's .tlog: a time stamp [us] and a frame
    while time.monotonic() < end:
        try:
            data = s.recv(65536)
        except TimeoutError:
            continue
        f.write(struct.pack(">Q", int(time.time() * 1e6)) + data)
"""


def test_a_ground_stations_tlog_replayed_agrees_with_what_was_computed_onboard(domain, tmp_path):
    """The loop (issue 31, item 5): a ground station on forward_url records
    the link and the node's NAMED_VALUE_FLOATs in a .tlog; `orni-aero
    replay` finds them, compares each with its own estimate at the same flap
    sample (time_boot_ms), and `inspect` lists them."""
    import json
    import subprocess
    import sys

    from helpers import installed

    station = free_port()
    tlog = tmp_path / "gcs.tlog"
    recorder = subprocess.Popen([sys.executable, "-c", RECORDER, str(station), "9",
                                 str(tlog)], stdout=subprocess.PIPE, text=True)
    assert recorder.stdout.readline().strip() == "ready"
    fly_on_fake_autopilot(domain, ["-p", f"mavlink.forward_url:=udpout:127.0.0.1:{station}"],
                          7.0, seed=7, latency_jitter_s=0.0)
    recorder.wait(30)
    beside = tmp_path / "onboard.csv"
    proc = subprocess.run([str(installed("orni-aero")), "replay", str(tlog), "--json",
                           "--set", "mavlink.log_time_stamps=autopilot",
                           "--onboard-csv", str(beside)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    onboard = json.loads(proc.stdout)["onboard"]
    assert set(onboard) == set(TELEMETRY_NAMES) - {"AeroKL"}, onboard
    # Both saw the same messages (the ground station on the loopback), and
    # stamped them with the autopilot's time, each on a clock whose offset
    # holds once found (the node's by TIMESYNC, the replay's by the logged
    # times' least delay) from the same first message on: the same inputs
    # at the same intervals, so the same estimates, to the float32 of a
    # NAMED_VALUE_FLOAT (6e-8; measured 1e-8 to 6e-8), whatever
    # tracker.cycle_tolerance (its default here).
    # Each name compared (at 2 Hz over 7 s: 14 values, but a busy machine
    # may let the node estimate less of the flight), six values in all.
    assert sum(c["compared"] for c in onboard.values()) >= 6, onboard
    for name, c in onboard.items():  # every name's comparison said on a failure
        assert c["compared"] >= 1, (name, onboard)
        assert c["unmatched"] <= 2, (name, onboard)  # the first, before the replay's lock
        assert c["largest_relative"] < 1e-6, (name, onboard)
    # The CSV carries each onboard value beside the replay's: a row each.
    import csv
    with open(beside) as f:
        rows = list(csv.DictReader(f))
    for name, c in onboard.items():
        mine = [r for r in rows if r["name"] == name]
        assert len(mine) == c["compared"] + c["unmatched"]
        matched = [r for r in mine if r["replay"]]
        assert len(matched) == c["compared"]
        assert all(abs(float(r["difference"])) <= 1e-6 * abs(float(r["replay"]))
                   for r in matched)
    inspected = subprocess.run([str(installed("orni-aero")), "inspect", str(tlog)],
                               capture_output=True, text=True, timeout=120)
    assert "aero_node's own estimates in it" in inspected.stdout and "AeroLift" in \
        inspected.stdout, inspected.stdout


def test_a_ground_stations_param_set_takes_effect_and_ros_sees_it(domain):
    """Issue 36, item 6, with the installed aero_node: PARAM_SET of
    AERO_TLM_RATE over the autopilot's link (as a ground station's, routed
    by the autopilot) answers PARAM_VALUE with the new value, the values
    then come at that rate, and the node's ROS parameter (what `ros2 param
    get` reads) is the same; one out of range leaves it, said in a text."""
    import time

    from fake_autopilot import FakeAutopilot, UdpTransport
    from helpers import RosPeer
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2
    from rcl_interfaces.srv import GetParameters

    port = free_port()
    node = NodeProcess("aero_node", domain, ["-p", f"mavlink.url:=udpin:127.0.0.1:{port}"])
    peer = RosPeer(domain)
    fake = None
    try:
        peer.wait_for(lambda: peer.node.count_publishers("aero/wind_wrench") > 0, 20,
                      "aero_node")
        fake = FakeAutopilot(UdpTransport(port), seed=3).start()
        peer.spin(3.0)  # heard, estimating
        gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        since = time.time()
        fake.transport.send(gcs.param_set_encode(1, 191, b"AERO_TLM_RATE", 2.5, 9).pack(gcs))
        fake.transport.send(gcs.param_set_encode(1, 191, b"AERO_TXT_INTVL", 9.0, 9).pack(gcs))
        peer.spin(0.5)
        # Beyond the budget (7 values x 30 bytes x 5 Hz > 640 B/s): the node refuses.
        fake.transport.send(gcs.param_set_encode(1, 191, b"AERO_TLM_RATE", 5.0, 9).pack(gcs))
        fake.transport.send(gcs.param_set_encode(1, 191, b"AERO_STALL_WARN", 7.0,
                                                 9).pack(gcs))
        peer.spin(4.0)
        client = peer.node.create_client(GetParameters, "/aero_node/get_parameters")
        peer.wait_for(client.service_is_ready, 20, "aero_node's parameter service")
        future = client.call_async(GetParameters.Request(
            names=["telemetry.rate_hz", "telemetry.stall_warning",
                   "telemetry.statustext_min_interval_s"]))
        peer.wait_for(future.done, 20, "the parameters")
        ros_values = [v.double_value for v in future.result().values]
    finally:
        if fake is not None:
            fake.stop()
        peer.close()
        node.stop()
    answers = [(m.param_id, round(m.param_value, 6)) for t, m in fake.messages
               if t >= since and m.get_type() == "PARAM_VALUE"]
    assert sorted(answers) == [("AERO_STALL_WARN", 0.3), ("AERO_TLM_RATE", 2.5),
                               ("AERO_TLM_RATE", 2.5), ("AERO_TXT_INTVL", 9.0)], answers
    assert ros_values == [2.5, pytest.approx(0.3), 9.0]
    times = [t for t, m in fake.messages if t >= since + 1.5
             and m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "AeroLift"]
    assert (len(times) - 1) / (times[-1] - times[0]) == pytest.approx(2.5, rel=0.2)
    texts = [m.text for t, m in fake.messages if t >= since and m.get_type() == "STATUSTEXT"]
    assert "Aero: AERO_STALL_WARN not set: range [0, 1]" in texts, texts
    assert "Aero: AERO_TLM_RATE not set: over the budget" in texts, texts
