# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""mavlink_bridge + aero_node as real processes, against the offline replay of
the same log; and the demo, the README's main job, end to end."""

import csv
import math
import subprocess
import time

import pytest

from orni_aero.config import load_config
from orni_aero.replay.driver import replay
from orni_aero.synthetic.flight import Segment
from orni_aero.synthetic.tlog import write_tlog

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from helpers import NodeProcess, RosPeer, installed, seconds_of  # noqa: E402


def replay_through_bridge(domain, log, *bridge_args):
    """aero_node on sim time, and mavlink_bridge replaying ``log`` (with
    ``bridge_args``) to its end: the wind-axis wrenches and means aero_node
    published, and the bridge's process (``.statuses``: the names of its
    diagnostic statuses)."""
    from diagnostic_msgs.msg import DiagnosticArray

    node = NodeProcess("aero_node", domain, ["-p", "use_sim_time:=true"])
    peer = RosPeer(domain)
    try:
        wrench = peer.collect(WrenchStamped, "aero/wind_wrench")
        mean = peer.collect(WrenchStamped, "aero/wind_wrench_mean")
        diagnostics = peer.collect(DiagnosticArray, "/diagnostics")
        peer.wait_for(lambda: peer.node.count_publishers("aero/wind_wrench") > 0, 20,
                      "aero_node")
        bridge = NodeProcess("mavlink_bridge", domain, ["-p", f"mavlink.url:={log}",
                                                         *bridge_args])
        peer.wait_for(lambda: not bridge.alive(), 30, "the end of the log")
        peer.spin(0.5)
        assert bridge.process.returncode == 0, bridge.output()
    finally:
        peer.close()
        node.stop()
    bridge.statuses = {s.name for _, array in diagnostics for s in array.status
                       if s.name.startswith("mavlink_bridge: ")}
    return wrench, mean, bridge


def assert_close_to_the_offline_replay(wrench, mean, offline, steady_until: float = 1e9
                                       ) -> None:
    """aero_node's lift over ROS (fed by the bridge) against the offline
    replay of the same log, matched by stamp: nearly every estimate (best-
    effort DDS may drop a sample), each lift and cycle mean as the offline
    one's. In steady flapping (log time before ``steady_until``) the inputs
    hold still, so the estimates are the offline ones to a few per cent of
    the lift's swing (about 0.9 N) and the means to 1 %. Where they change
    (the frequency and airspeed ramp after it), the node's order of one
    input topic against another decides which airspeed sample a flap sample
    meets, where the log's order decides offline: measured up to 0.056 N at
    the 95th percentile, a median of 2.2 % and at most 7.7 % on a mean."""
    rows = offline.rows
    by_time = {round(rows["time_s"][i], 4): i for i in range(len(rows["time_s"]))
               if rows["status"][i] == "ok"}
    start = offline.summary["start_time"]

    def paired(messages, column, relative):
        steady, changing = [], []
        for _, msg in messages:
            t = msg.header.stamp.sec - start + 1e-9 * msg.header.stamp.nanosec
            i = by_time.get(round(t, 4))
            if i is not None and math.isfinite(rows[column][i]):
                d = msg.wrench.force.z - rows[column][i]
                (steady if t < steady_until else changing).append(
                    abs(d / rows[column][i] if relative else d))
        return sorted(steady), sorted(changing)

    steady, changing = paired(wrench, "lift_n", relative=False)
    # aero/wrench is best-effort (sensor data): under the harshest load the
    # suite is run with (tools/ros_load.py: two busy loops, two flooders,
    # three test processes on two cores) 72 % of them arrived; the values
    # of those that do are the test.
    assert len(by_time) > 600 and len(steady) + len(changing) > 0.5 * len(by_time), \
        (len(steady), len(changing), len(by_time))
    assert len(steady) > 300
    assert steady[int(0.95 * len(steady))] < 0.02 and steady[-1] < 0.08, steady[-20:]
    assert not changing or (changing[int(0.95 * len(changing))] < 0.1
                            and changing[-1] < 0.2), changing[-20:]
    steady, changing = paired(mean, "lift_mean_n", relative=True)
    assert len(steady) + len(changing) > 0.8 * len(mean) > 20, \
        (len(steady), len(changing), len(mean))
    assert len(steady) > 10 and steady[-1] < 0.01, steady
    # The changing phase's worst mean: 15 % seen under the harshest load
    # (its median stays within 4 %).
    assert not changing or (changing[len(changing) // 2] < 0.04 and changing[-1] < 0.25), \
        changing


def test_bridge_and_node_agree_with_the_offline_replay(tmp_path, domain):
    cfg = load_config()
    log = tmp_path / "flight.tlog"
    write_tlog(str(log), cfg, [Segment(5.0, (4.0, 4.0), (7.0, 7.0)),
                               Segment(3.0, (4.0, 5.0), (7.0, 8.0))],
               flap_source="named:FLAP", flap_rate_hz=200.0, seed=5)
    # At real time, as a flight comes: at twice it, under the harshest load
    # (tools/ros_load.py), aero_node's input thread took the time its
    # sim-time timer needed, and 10 cycle means came of 80.
    wrench, mean, _ = replay_through_bridge(domain, log, "-p", "mavlink.flap_source:=named:FLAP")
    assert_close_to_the_offline_replay(wrench, mean, replay(str(log), cfg, "named:FLAP"),
                                       steady_until=5.0)


@pytest.mark.parametrize("kind", ["tlog", "bag"])
def test_aero_node_reading_a_log_itself_gives_every_estimate_of_the_offline_replay(
        tmp_path, domain, kind):
    """mavlink.url set: one process, no ROS message per sample. At 2 x real
    time every estimate of the offline replay is published, equal to it (the
    same estimator on the same events), stamped with log time; /clock
    follows the log; the node ends with the log. A rosbag2 bag of the inputs
    (one a replay recorded) is read the same way: one open_source for the
    replay and the nodes."""
    from rosgraph_msgs.msg import Clock
    cfg = load_config()
    log = tmp_path / "flight.tlog"
    write_tlog(str(log), cfg, [Segment(5.0, (4.0, 4.0), (7.0, 7.0)),
                               Segment(3.0, (4.0, 5.0), (7.0, 8.0))],
               flap_source="named:FLAP", flap_rate_hz=200.0, seed=5)
    if kind == "bag":
        replay(str(log), cfg, "named:FLAP", bag=str(tmp_path / "flight.mcap"))
        log = tmp_path / "flight.mcap"
    peer = RosPeer(domain)
    try:
        wrench = peer.collect(WrenchStamped, "aero/wind_wrench")
        mean = peer.collect(WrenchStamped, "aero/wind_wrench_mean")
        clock = peer.collect(Clock, "/clock")
        node = NodeProcess("aero_node", domain, [
            "-p", f"mavlink.url:={log}", "-p", "mavlink.flap_source:=named:FLAP",
            "-p", "mavlink.replay_rate:=2.0"])
        peer.wait_for(lambda: not node.alive(), 40, "the end of the log")
        peer.spin(0.5)
        assert node.process.returncode == 0, node.output()
    finally:
        peer.close()
        node.stop()
    offline = replay(str(log), cfg, "named:FLAP")
    rows, start = offline.rows, offline.summary["start_time"]
    assert offline.summary["estimates"] > 1000
    ok = [i for i in range(len(rows["time_s"])) if rows["status"][i] == "ok"]
    assert len(wrench) == len(ok) == offline.summary["estimates"], node.output()
    # Each message against the offline row of its stamp (paired by stamp, not
    # by order: a lost or reordered message fails the count alone).
    import numpy as np
    times = np.array([rows["time_s"][i] for i in ok])
    for _, msg in wrench:
        t = msg.header.stamp.sec - start + 1e-9 * msg.header.stamp.nanosec
        j = int(np.argmin(np.abs(times - t)))
        assert times[j] == pytest.approx(t, abs=1e-6)
        assert msg.wrench.force.z == pytest.approx(rows["lift_n"][ok[j]], rel=1e-9)
    last_offline = [v for v in rows["lift_mean_n"] if math.isfinite(v)][-1]
    assert mean[-1][1].wrench.force.z == pytest.approx(last_offline, rel=0.01)
    clock_times = [m.clock.sec + 1e-9 * m.clock.nanosec - start for _, m in clock]
    assert len(clock_times) > 100 and clock_times[-1] == pytest.approx(8.0, abs=0.1)


def test_demo_runs_end_to_end(tmp_path, domain):
    proc = subprocess.run([str(installed("orni-aero")), "demo", "--rate", "2", "--out",
                           str(tmp_path), "--domain", str(domain)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "locked" in proc.stdout and "gliding" in proc.stdout, proc.stdout + proc.stderr
    assert "final cycle-mean lift" in proc.stdout
    assert (tmp_path / "demo_estimates.png").read_bytes()[:4] == b"\x89PNG"
    assert len((tmp_path / "demo_estimates.csv").read_text().splitlines()) > 1000
    # Every estimate of the log came over ROS (aero_node reads the log itself).
    assert "fewer estimates over ROS" not in proc.stdout, proc.stdout
    # The node's output went to a file beside the results, not into a pipe.
    assert "estimating for a 0.4 m" in (tmp_path / "aero_node.log").read_text()
    # It cruises at trim, by the estimates that came over ROS (issue 30, item 10).
    cruises = [line.split() for line in proc.stdout.splitlines()
               if line.strip().startswith("cruise at trim")]
    assert len(cruises) == 2, proc.stdout
    for words in cruises:  # cruise at trim (5 s) L/W T/D held flown
        lift_to_weight, thrust_to_drag = float(words[5]), float(words[6])
        assert abs(lift_to_weight - 1.0) <= 0.02 and abs(thrust_to_drag - 1.0) <= 0.02, \
            proc.stdout
    # The plot's gliding band (the CSV's tracker column) starts with the first
    # estimate of zero flap frequency, not with the next 1 Hz diagnostics.
    with open(tmp_path / "demo_estimates.csv") as f:
        rows = list(csv.DictReader(f))
    first_glide = next(i for i, r in enumerate(rows) if r["tracker"] == "gliding")
    first_zero = next(i for i, r in enumerate(rows) if r["frequency_hz"]
                      and float(r["frequency_hz"]) == 0.0)
    assert first_glide == first_zero


def test_bridge_on_a_live_udp_link(domain):
    """pymavlink sends over UDP on loopback; the bridge publishes the inputs,
    stamped with its own clock: servo PWM through the calibration, airspeed,
    and the attitude as an REP 103 orientation."""
    import socket

    from pymavlink import mavutil
    from sensor_msgs.msg import Imu, JointState

    from orni_aero.aero.frames import pitch_from_quaternion

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    bridge = NodeProcess("mavlink_bridge", domain, [
        "-p", f"mavlink.url:=udpin:127.0.0.1:{port}", "-p", "mavlink.flap_source:=servo:3"])
    peer = RosPeer(domain)
    try:
        from geometry_msgs.msg import TwistStamped
        got = {"flap": [], "airspeed": [], "imu": []}
        peer.node.create_subscription(JointState, "flap_state", got["flap"].append,
                                      peer.sensor_data_kept())
        peer.node.create_subscription(TwistStamped, "airspeed", got["airspeed"].append,
                                      peer.sensor_data_kept())
        peer.node.create_subscription(Imu, "imu", got["imu"].append, peer.sensor_data_kept())
        peer.wait_for(lambda: peer.node.count_publishers("flap_state") > 0, 20, "the bridge")
        sender = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                            source_component=1)
        end = time.monotonic() + 3.0
        while time.monotonic() < end and not (got["flap"] and got["imu"] and got["airspeed"]):
            sender.mav.heartbeat_send(8, 3, 0, 0, 4)  # a flapping wing
            sender.mav.servo_output_raw_send(0, 0, 1500, 1500, 1750, 1500, 1500, 1500, 1500,
                                             1500)
            sender.mav.attitude_send(0, 0.0, math.radians(5.0), 0.0, 0.0, 0.0, 0.0)
            sender.mav.vfr_hud_send(7.5, 7.5, 0, 50, 10.0, 0.0)
            peer.spin(0.05)
        sender.close()
    finally:
        peer.close()
        bridge.stop()
    assert got["flap"], bridge.output()
    flap = got["flap"][-1]
    assert flap.name == ["flap"]
    # 1750 us on the default calibration (1000..2000 us -> -45..45 deg): 22.5 deg.
    assert math.degrees(flap.position[0]) == pytest.approx(22.5, abs=1e-6)
    assert got["airspeed"][-1].twist.linear.x == pytest.approx(7.5)
    q = got["imu"][-1].orientation
    assert math.degrees(pitch_from_quaternion(q.x, q.y, q.z, q.w)) == pytest.approx(5.0,
                                                                                  abs=1e-4)
    assert abs(flap.header.stamp.sec - time.time()) < 10  # stamped on arrival


def test_a_fake_autopilot_drives_bridge_and_node_through_a_reboot(domain):
    """The bridge asks a fake autopilot on 127.0.0.1 for its streams; the
    rates and the answers show in /diagnostics; aero_node estimates from the
    bridge's autopilot-stamped samples, and again after the autopilot's reboot."""
    import socket

    from diagnostic_msgs.msg import DiagnosticArray
    from fake_autopilot import FakeAutopilot, UdpTransport

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    node = NodeProcess("aero_node", domain)
    bridge = NodeProcess("mavlink_bridge", domain, [
        "-p", f"mavlink.url:=udpin:127.0.0.1:{port}"])
    peer = RosPeer(domain)
    fake = None
    try:
        wrench = peer.collect(WrenchStamped, "aero/wind_wrench")
        diagnostics = peer.collect(DiagnosticArray, "/diagnostics")
        peer.wait_for(lambda: peer.node.count_publishers("flap_state") > 0, 20, "the bridge")
        fake = FakeAutopilot(UdpTransport(port), reboot_at_s=5.0, seed=4).start()
        peer.spin(11.0)
    finally:
        if fake is not None:
            fake.stop()
        peer.close()
        bridge.stop()
        node.stop()
    assert ("SERVO_OUTPUT_RAW", 200.0) in [(n, r) for _, n, r in fake.interval_requests]
    bridge_status = [s for _, array in diagnostics for s in array.status
                     if s.name == "mavlink_bridge: mavlink"]
    values = {kv.key: kv.value for kv in bridge_status[-1].values}
    # The rate the node measured is the rate the fake sent at (200 Hz asked;
    # on a busy machine the fake's own thread sends fewer), over the last 2 s.
    sent = [t for t, _ in fake.flap_samples]
    sent_rate = sum(t > sent[-1] - 2.0 for t in sent) / 2.0
    assert sent_rate > 100.0
    assert float(values["rate SERVO_OUTPUT_RAW [Hz]"]) == pytest.approx(sent_rate, rel=0.15)
    assert values["request SERVO_OUTPUT_RAW 200 Hz"] == "accepted"
    # The reboot seen (its time went back): the streams asked for again,
    # after it (a 1 s silence alone asks nothing again).
    reboot = fake.t0 + 5.0
    again = [n for t, n, _ in fake.interval_requests if t > reboot]
    assert "SERVO_OUTPUT_RAW" in again, fake.interval_requests
    assert max(int({kv.key: kv.value for kv in s.values}["autopilot reboots"])
               for s in bridge_status) <= 1
    assert values["time stamps"].startswith("autopilot time"), values
    before = [m for _, m in wrench if m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
              < reboot]
    after = [m for _, m in wrench if m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
             > reboot + fake.reboot_silence_s + 1.0]
    assert len(before) > 300 and len(after) > 300, (len(before), len(after), node.output())


def test_a_fake_autopilot_drives_aero_node_alone_through_a_reboot(domain):
    """One process on a live link: aero_node asks the fake autopilot for its
    streams itself, estimates from its autopilot-stamped samples before and
    after the reboot, and its /diagnostics have the link's status."""
    import socket

    from diagnostic_msgs.msg import DiagnosticArray
    from fake_autopilot import FakeAutopilot, UdpTransport

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    node = NodeProcess("aero_node", domain, ["-p", f"mavlink.url:=udpin:127.0.0.1:{port}"])
    peer = RosPeer(domain)
    fake = None
    try:
        wrench = peer.collect(WrenchStamped, "aero/wind_wrench")
        diagnostics = peer.collect(DiagnosticArray, "/diagnostics")
        peer.wait_for(lambda: peer.node.count_publishers("aero/wind_wrench") > 0, 20,
                      "aero_node")
        fake = FakeAutopilot(UdpTransport(port), reboot_at_s=5.0, seed=4).start()
        peer.spin(11.0)
    finally:
        if fake is not None:
            fake.stop()
        peer.close()
        node.stop()
    assert ("SERVO_OUTPUT_RAW", 200.0) in [(n, r) for _, n, r in fake.interval_requests]
    link = [(array.header, s) for _, array in diagnostics for s in array.status
            if s.name == "aero_node: mavlink"]
    header, status = link[-1]
    values = {kv.key: kv.value for kv in status.values}
    # The rate the node measured is the rate the fake sent at (200 Hz asked;
    # on a busy machine the fake's own thread sends fewer, and in bursts),
    # over the 2 s before that status (the node's RateMeter window; both on
    # the wall clock).
    said_at = seconds_of(header)
    sent_rate = sum(said_at - 2.0 < t <= said_at for t, _ in fake.flap_samples) / 2.0
    assert sent_rate > 100.0
    assert float(values["rate SERVO_OUTPUT_RAW [Hz]"]) == pytest.approx(sent_rate, rel=0.15)
    assert values["time stamps"].startswith("autopilot time"), values
    reboot = fake.t0 + 5.0
    assert "SERVO_OUTPUT_RAW" in [n for t, n, _ in fake.interval_requests if t > reboot]
    before = [m for _, m in wrench if m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
              < reboot]
    after = [m for _, m in wrench if m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
             > reboot + fake.reboot_silence_s + 1.0]
    assert len(before) > 300 and len(after) > 300, (len(before), len(after), node.output())


def test_the_bridge_says_silence_warn_then_error(domain):
    """The autopilot stops: the bridge's status goes from OK to WARN (after
    1 s) to ERROR (after 5 s), and it logs each change once."""
    import socket

    from diagnostic_msgs.msg import DiagnosticArray
    from fake_autopilot import FakeAutopilot, UdpTransport

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    bridge = NodeProcess("mavlink_bridge", domain, [
        "-p", f"mavlink.url:=udpin:127.0.0.1:{port}"])
    peer = RosPeer(domain)
    try:
        diagnostics = peer.collect(DiagnosticArray, "/diagnostics")
        peer.wait_for(lambda: peer.node.count_publishers("flap_state") > 0, 20, "the bridge")
        fake = FakeAutopilot(UdpTransport(port)).start()
        peer.spin(2.5)
        fake.stop()
        peer.spin(7.0)
    finally:
        peer.close()
        bridge.stop()
    levels = [s.level[0] for _, array in diagnostics for s in array.status
              if s.name == "mavlink_bridge: mavlink"]
    # OK while it streams, then WARN, then ERROR, in that order (before the
    # first message a busy machine may already say the link is silent: WARN).
    messages = [s.message for _, array in diagnostics for s in array.status
                if s.name == "mavlink_bridge: mavlink"]
    assert 0 in levels, "; ".join(messages)
    streaming = levels.index(0)
    after = levels[streaming:]
    assert 1 in after and 2 in after and after.index(1) < after.index(2), "; ".join(messages)
    assert levels[-1] == 2
    log = bridge.output()
    assert log.count("silent for") == 2, log  # one line at WARN, one at ERROR


def test_the_bridge_replays_a_px4_log(tmp_path, domain):
    """A .ulg through mavlink_bridge (with /clock) gives aero_node's estimates:
    nearly every one of the offline replay of the same file, with its lift."""
    pytest.importorskip("pyulog")
    from ulog_writer import ulog_of_tlog

    cfg = load_config()
    tlog, ulg = tmp_path / "flight.tlog", tmp_path / "flight.ulg"
    write_tlog(str(tlog), cfg, [Segment(5.0, (4.0, 4.0), (7.0, 7.0))], flap_rate_hz=200.0,
               seed=6)
    ulog_of_tlog(str(tlog), str(ulg))
    wrench, mean, bridge = replay_through_bridge(domain, ulg)
    assert_close_to_the_offline_replay(wrench, mean, replay(str(ulg), cfg))
    # The source's status is named by what it is.
    assert "mavlink_bridge: ulog" in bridge.statuses, bridge.statuses
    assert "mavlink_bridge: mavlink" not in bridge.statuses


def test_the_bridge_replays_a_rosbag2_bag(tmp_path, domain):
    """A bag of the inputs (one a replay recorded) through mavlink_bridge:
    open_source reads it for the nodes as for the replay, and aero_node's
    estimates are the offline replay's."""
    cfg = load_config()
    tlog, bag = tmp_path / "flight.tlog", tmp_path / "flight.mcap"
    write_tlog(str(tlog), cfg, [Segment(5.0, (4.0, 4.0), (7.0, 7.0))], flap_rate_hz=200.0,
               seed=7)
    replay(str(tlog), cfg, bag=str(bag))
    wrench, mean, bridge = replay_through_bridge(domain, bag)
    assert_close_to_the_offline_replay(wrench, mean, replay(str(bag), cfg))
    assert "mavlink_bridge: rosbag2" in bridge.statuses, bridge.statuses
    assert "mavlink_bridge: mavlink" not in bridge.statuses


def test_a_log_whose_clock_jumps_is_replayed_without_waiting_out_the_jump(tmp_path, domain):
    """Two flights of 2 s joined 1000 s apart: the bridge replays them at
    real time in about 4 s (each segment at its own pace, no wait longer than
    mavlink.max_time_jump_s), not in 1000 s, and its flap samples are all
    there."""
    import struct

    from sensor_msgs.msg import JointState
    cfg = load_config()
    parts = []
    for name in ("a", "b"):
        path = tmp_path / f"{name}.tlog"
        write_tlog(str(path), cfg, [Segment(2.0, (4.0, 4.0), (7.0, 7.0))], flap_rate_hz=100.0)
        parts.append(path.read_bytes())
    later, data, i = [], parts[1], 0
    while i < len(data):
        length = data[i + 9]
        stamp = struct.unpack(">Q", data[i:i + 8])[0] + 1000 * 10**6
        later.append(struct.pack(">Q", stamp) + data[i + 8:i + 8 + 12 + length])
        i += 8 + 12 + length
    log = tmp_path / "joined.tlog"
    log.write_bytes(parts[0] + b"".join(later))
    peer = RosPeer(domain)
    try:
        flaps = []
        peer.node.create_subscription(JointState, "flap_state", flaps.append,
                                      peer.sensor_data_kept())
        bridge = NodeProcess("mavlink_bridge", domain, ["-p", f"mavlink.url:={log}",
                                                         "-p", "mavlink.replay_rate:=1.0"])
        peer.wait_for(lambda: not bridge.alive(), 60, "the end of the log, not the jump")
        peer.spin(0.3)
        assert bridge.process.returncode == 0, bridge.output()
        assert len(flaps) >= 0.95 * 400
    finally:
        peer.close()


def test_aero_node_republishes_the_decoded_inputs_at_the_rate_asked(tmp_path, domain):
    """inputs.republish_rate_hz: 10: the flap samples of a 200 Hz log come out
    as flap_state at 10 Hz, for a bag, stamped with log time."""
    from sensor_msgs.msg import JointState
    log = tmp_path / "flight.tlog"
    write_tlog(str(log), load_config(), [Segment(3.0, (4.0, 4.0), (7.0, 7.0))],
               flap_rate_hz=200.0)
    peer = RosPeer(domain)
    try:
        flaps = []
        peer.node.create_subscription(JointState, "flap_state", flaps.append,
                                      peer.sensor_data_kept())
        wrench = peer.collect(WrenchStamped, "aero/wind_wrench")
        node = NodeProcess("aero_node", domain, ["-p", f"mavlink.url:={log}",
                                                 "-p", "inputs.republish_rate_hz:=10.0"])
        peer.wait_for(lambda: not node.alive(), 30, "the end of the log")
        peer.spin(0.3)
    finally:
        peer.close()
        node.stop()
    assert len(wrench) > 400
    assert 25 <= len(flaps) <= 32, len(flaps)  # 3 s at 10 Hz
    times = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in flaps]
    assert min(b - a for a, b in zip(times, times[1:], strict=False)) >= 0.1 - 1e-6


def test_a_forward_url_that_is_the_link_itself_ends_aero_node_with_the_reason(domain):
    node = NodeProcess("aero_node", domain, ["-p", "mavlink.url:=udpin:0.0.0.0:14577",
                                             "-p", "mavlink.forward_url:=udpout:127.0.0.1:14577"])
    assert node.process.wait(30) == 2
    assert "is the link udpin:0.0.0.0:14577 itself" in node.output()


def test_a_second_aero_node_on_a_udpin_port_fails_at_start_naming_it(domain):
    """Two aero_nodes on one udpin port: the second would take every datagram
    and starve the first; it ends at start (exit 2) with the port named."""
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    url = f"mavlink.url:=udpin:127.0.0.1:{port}"
    first = NodeProcess("aero_node", domain, ["-p", url])
    try:
        deadline = time.monotonic() + 30
        while "estimating" not in first.output() and first.alive() \
                and time.monotonic() < deadline:
            time.sleep(0.2)
        assert first.alive(), first.output()
        second = NodeProcess("aero_node", domain, ["-p", url, "-r", "__node:=aero_node_2"])
        assert second.process.wait(30) == 2
        assert f"UDP port {port} is in use by another process" in second.output()
        assert first.alive()
    finally:
        first.stop()
