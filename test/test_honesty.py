# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Never a wrong number with an OK status, never a lost file: the estimator
under bad data, through `orni-aero replay` as a user runs it, on real bytes
(pymavlink's encoder, rosbag2 MCAP, ULog)."""

import json
import math
import os
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from common import run_cli

from orni_aero.config import ConfigError, load_config
from orni_aero.link.live import open_live
from orni_aero.onboard.admission import check_onboard
from orni_aero.replay.driver import COLUMNS
from orni_aero.sources.common import SourceCounts, SourceError
from orni_aero.synthetic.flight import Segment
from orni_aero.synthetic.tlog import write_tlog

pytestmark = pytest.mark.edges

STEADY = [Segment(10.0, (4.0, 4.0), (7.0, 7.0), body_pitch_deg=4.0)]
TRUTH = ["synthetic.lift_factor=1.3", "synthetic.drag_area_m2=8e-4"]


def one_line(proc) -> str:
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


@pytest.fixture(scope="module")
def truth_log(tmp_path_factory) -> Path:
    """10 s of steady flight of an aircraft with 1.3 x the model's lift."""
    path = tmp_path_factory.mktemp("logs") / "truth.tlog"
    write_tlog(str(path), load_config(overrides=TRUTH), STEADY, flap_rate_hz=200.0, seed=4)
    return path


@pytest.fixture(scope="module")
def demo_log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "demo.tlog"
    write_tlog(str(path), load_config(), flap_rate_hz=200.0)
    return path


def tlog_records(path: Path) -> list[tuple[bytes, bytes]]:
    """(8-byte stamp, MAVLink 2 packet) of each record of a .tlog."""
    data, out, i = path.read_bytes(), [], 0
    while i < len(data):
        length = data[i + 9]
        out.append((data[i:i + 8], data[i + 8:i + 8 + 12 + length]))
        i += 8 + 12 + length
    return out


def rewritten(path: Path, out: Path, change) -> Path:
    """A .tlog with each message passed through ``change(msg, mav)``, which
    returns a message to encode in its place, the same message, or None to
    drop it (real bytes: pymavlink decodes and encodes)."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2
    parser, mav = mavlink2.MAVLink(None), mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    records = []
    for stamp, packet in tlog_records(path):
        msg = parser.parse_char(packet)
        new = change(msg, mav)
        if new is None:
            continue
        records.append(stamp + (packet if new is msg else new.pack(mav)))
    out.write_bytes(b"".join(records))
    return out


def scaled_imu(transform):
    """A change of every SCALED_IMU's specific force (x, y, z in mG, FRD)."""
    def change(msg, mav):
        if msg.get_type() != "SCALED_IMU":
            return msg
        x, y, z = transform(msg.xacc, msg.yacc, msg.zacc)
        return mav.scaled_imu_encode(msg.time_boot_ms, int(x), int(y), int(z), 0, 0, 0, 0, 0, 0)
    return change


def replay_json(*args, expect=0):
    proc = run_cli("replay", *args, "--json")
    assert proc.returncode == expect, proc.stderr
    return json.loads(proc.stdout), proc


# --- wrong numbers with an OK status -------------------------------------------------

RNG = np.random.default_rng(5)
BAD_ACCELEROMETERS = {
    "upside down": lambda x, y, z: (-x, -y, -z),
    "gravity taken out": lambda x, y, z: (x, y, z + 1000),  # FRD z reads -1 g at rest
    "dead (zero)": lambda x, y, z: (0, 0, 0),
    "noise": lambda x, y, z: tuple(RNG.normal(0, 3000, 3)),
}


@pytest.mark.parametrize("name", list(BAD_ACCELEROMETERS))
def test_a_bad_accelerometer_never_becomes_the_published_lift(tmp_path, truth_log, name):
    """With calibration.apply, an accelerometer upside down, with gravity
    taken out, dead or pure noise gives a fit that is refused: the published
    lift and L/W are the model's (as without the calibration), the JSON says
    it is not applied and why."""
    log = rewritten(truth_log, tmp_path / "bad_imu.tlog", scaled_imu(BAD_ACCELEROMETERS[name]))
    applied, _ = replay_json(log, "--set", "calibration.apply=true")
    plain, _ = replay_json(log)
    calibration = applied["calibration"]
    assert calibration["requested"] and not calibration["applied"]
    assert calibration["refused"], calibration
    assert applied["lift_mean_n"] == pytest.approx(plain["lift_mean_n"], rel=1e-9)
    assert applied["lift_to_weight"] == pytest.approx(plain["lift_to_weight"], rel=1e-9)
    assert applied["lift_mean_n"][0] > 0 and applied["lift_to_weight"][0] > 0.5


def bag_messages(path: Path, topic: str) -> list:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(data, c.msgtype)
                for c, _, data in reader.messages(connections)]


def test_a_good_calibration_is_applied_to_lift_to_weight_and_checked_uncalibrated(
        tmp_path, truth_log):
    """The truth aircraft (1.3 x the lift): applied, aero/lift_to_weight is
    the calibrated mean lift over the weight (not the model's L/W), the
    aerodynamics status says the same, and the model-vs-accelerometer check
    still compares the uncalibrated model (30 % off: WARN), not the model
    with its own fit."""
    bag = tmp_path / "applied.mcap"
    summary, _ = replay_json(truth_log, "--set", "calibration.apply=true", "--bag", bag)
    assert summary["calibration"]["applied"] and summary["calibration"]["refused"] is None
    weight = 0.040 * 9.80665
    ratios = [m.data for m in bag_messages(bag, "/aero/lift_to_weight")]
    lifts = [m.wrench.force.z for m in bag_messages(bag, "/aero/wind_wrench_mean")]
    assert len(ratios) == len(lifts) > 50
    np.testing.assert_allclose(ratios, np.array(lifts) / weight, rtol=1e-12)
    assert ratios[-1] == pytest.approx(1.3 * 0.63, rel=0.05)  # the model's L/W is 0.63
    last = {s.name: s for s in bag_messages(bag, "/diagnostics")[-1].status}
    values = {kv.key: kv.value for kv in last["aero_node: aerodynamics"].values}
    assert float(values["lift/weight"]) == pytest.approx(ratios[-1], rel=0.01)
    assert float(values["lift/weight of the model"]) == pytest.approx(0.63, abs=0.02)
    check = last["aero_node: model vs accelerometer"]
    assert check.level == 1 and "differ by" in check.message
    assert last["aero_node: calibration"].level == 0


def test_a_refused_calibration_is_an_error_in_the_diagnostics(tmp_path, truth_log):
    log = rewritten(truth_log, tmp_path / "flipped.tlog",
                    scaled_imu(BAD_ACCELEROMETERS["upside down"]))
    bag = tmp_path / "flipped.mcap"
    replay_json(log, "--set", "calibration.apply=true", "--bag", bag)
    status = {s.name: s for s in bag_messages(bag, "/diagnostics")[-1].status}[
        "aero_node: calibration"]
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == 2 and "refused" in status.message
    assert "the published lift is the model's" in status.message
    assert values["applied"] == "no" and "upside down" in values["refused"]


# --- a replay that estimates nothing ---------------------------------------------------


def test_every_summary_counts_the_samples_without_an_estimate_by_reason(demo_log):
    summary, _ = replay_json(demo_log)
    reasons = summary["no_estimate_reasons"]
    assert reasons["tracker not locked"] > 0  # the first cycles, and after the glide
    assert sum(reasons.values()) >= summary["no_estimate_samples"] > 0
    proc = run_cli("replay", demo_log)
    assert proc.returncode == 0
    assert "samples without an estimate, by reason: tracker not locked" in proc.stdout


def test_a_log_without_airspeed_exits_1_with_the_reason(tmp_path, truth_log):
    log = rewritten(truth_log, tmp_path / "no_airspeed.tlog",
                    lambda msg, mav: None if msg.get_type() == "VFR_HUD" else msg)
    csv_path = tmp_path / "rows.csv"
    summary, proc = replay_json(log, "--csv", csv_path, expect=1)
    assert summary["estimates"] == 0
    assert summary["no_estimate_reasons"]["no airspeed"] == summary["flap_samples"]
    assert any("no airspeed" in a for a in summary["assumptions"])
    line = one_line(proc)
    assert "no estimate: the log has no airspeed" in line and "no output written" in line
    assert not csv_path.exists()


def test_a_flap_source_too_slow_to_track_exits_1_saying_how_fast_it_must_be(tmp_path):
    log = tmp_path / "slow.tlog"
    write_tlog(str(log), load_config(), STEADY, flap_rate_hz=3.8)
    summary, proc = replay_json(log, expect=1)
    line = one_line(proc)
    assert "samples a second" in line and "8 samples a cycle, 32 Hz at 4 Hz" in line
    assert summary["main_reason"] in line


def test_a_servo_channel_never_set_says_which_channels_carry_data(tmp_path, truth_log):
    def without_channel_5(msg, mav):
        if msg.get_type() != "SERVO_OUTPUT_RAW":
            return msg
        channels = [getattr(msg, f"servo{i}_raw") for i in range(1, 17)]
        channels[4] = 0  # 0: not set
        return mav.servo_output_raw_encode(msg.time_usec, msg.port, *channels)
    log = rewritten(truth_log, tmp_path / "no_servo5.tlog", without_channel_5)
    proc = run_cli("replay", log, "--flap-source", "servo:5")
    assert proc.returncode == 2
    line = one_line(proc)
    assert "servo channel 5 is never set" in line
    assert "channels that carry values: 1, 2, 3, 4, 6, 7" in line


def test_a_flap_source_that_never_changes_is_said_to_be_a_glide(truth_log):
    """servo 7 stands at 1500 us in the whole log: its estimates are of a
    gliding wing, and the summary says which channels do change."""
    summary, _ = replay_json(truth_log, "--flap-source", "servo:7")
    warning = " ".join(summary["warnings"])
    assert "the flap source never changes" in warning and "channels that change: 1" in warning


# --- time that jumps -------------------------------------------------------------------


def test_one_record_stamped_far_in_the_future_is_dropped_not_a_new_flight(tmp_path,
                                                                         truth_log):
    records = tlog_records(truth_log)
    k = len(records) // 2
    stamp = struct.unpack(">Q", records[k][0])[0] + 10**12  # 1e6 s ahead
    records[k] = (struct.pack(">Q", stamp), records[k][1])
    log = tmp_path / "jump.tlog"
    log.write_bytes(b"".join(a + b for a, b in records))
    good, _ = replay_json(truth_log)
    bad, _ = replay_json(log)
    assert bad["duration_s"] == pytest.approx(good["duration_s"], abs=0.05)
    assert bad["time_outliers"] == 1 and bad["time_segments"] == 1
    assert bad["estimates"] >= good["estimates"] - 1


def test_a_real_jump_is_a_new_segment_and_the_duration_sums_them(tmp_path):
    first, second = tmp_path / "a.tlog", tmp_path / "b.tlog"
    cfg = load_config()
    write_tlog(str(first), cfg, [Segment(3.0, (4.0, 4.0), (7.0, 7.0))], flap_rate_hz=100.0)
    write_tlog(str(second), cfg, [Segment(2.0, (4.0, 4.0), (7.0, 7.0))], flap_rate_hz=100.0)
    later = [(struct.pack(">Q", struct.unpack(">Q", s)[0] + 3600 * 10**6), p)
             for s, p in tlog_records(second)]
    joined = tmp_path / "joined.tlog"
    joined.write_bytes(first.read_bytes() + b"".join(a + b for a, b in later))
    summary, _ = replay_json(joined)
    assert summary["time_segments"] == 2 and summary["time_jumps"] == 1
    assert summary["duration_s"] == pytest.approx(5.0, abs=0.1)
    assert summary["tracker_restarts"] >= 1


def test_the_timeline_holds_a_jump_until_three_records_agree():
    counts = SourceCounts(max_jump_s=5.0)
    times = [0.0, 0.1, 0.2, 1e6, 0.3, 0.4, 100.0, 100.1, 100.2, 100.3, 99.0]
    kept = [t for t, _ in counts.trusted((t, None) for t in times)]
    # 1e6 agrees with nothing after it; 99.0, 1.3 s back at the end, with nothing.
    assert kept == [0.0, 0.1, 0.2, 0.3, 0.4, 100.0, 100.1, 100.2, 100.3]
    assert counts.time_outliers == 2 and counts.time_jumps == 1 and counts.segments == 2
    assert counts.duration_s == pytest.approx(0.4 + 0.3)


def test_a_log_with_every_thousandth_byte_flipped_keeps_its_duration(tmp_path, demo_log):
    data = bytearray(demo_log.read_bytes())
    for i in range(500, len(data), 1000):
        data[i] ^= 0xFF
    log = tmp_path / "flipped.tlog"
    log.write_bytes(bytes(data))
    good, _ = replay_json(demo_log)
    proc = run_cli("replay", log, "--json")
    assert proc.returncode in (0, 1), proc.stderr
    bad = json.loads(proc.stdout)
    assert bad["duration_s"] <= good["duration_s"] + 1.0
    assert bad["bad_records"] > 0 and bad["estimates"] > good["estimates"] / 2


SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "mavlink"
BIN_LOG = SHARED / "pymavlink_test_arduplane.BIN"


@pytest.mark.skipif(not BIN_LOG.exists(), reason="../shared/data/mavlink is not here")
def test_a_corrupt_dataflash_log_counts_what_pymavlink_skips_and_keeps_stdout_json(tmp_path):
    data = bytearray(BIN_LOG.read_bytes())
    for i in range(3000, len(data), len(data) // 45):
        data[i] ^= 0x5A
    log = tmp_path / "corrupt.bin"
    log.write_bytes(bytes(data))
    clean = run_cli("replay", BIN_LOG, "--json", "--flap-source", "servo:1")
    proc = run_cli("replay", log, "--json", "--flap-source", "servo:1")
    assert proc.returncode in (0, 1, 2) and "Traceback" not in proc.stderr
    if proc.returncode != 2:
        summary = json.loads(proc.stdout)  # nothing of pymavlink's on stdout
        assert summary["bad_records"] > 0 and summary["skipped_bytes"] > 0
        assert summary["duration_s"] <= json.loads(clean.stdout)["duration_s"] + 1.0


# --- files that are lost ----------------------------------------------------------------


def test_an_output_that_is_an_input_is_refused_before_anything_is_written(tmp_path,
                                                                         demo_log):
    log = tmp_path / "in.tlog"
    log.write_bytes(demo_log.read_bytes())
    before = log.read_bytes()
    proc = run_cli("replay", log, "--csv", log)
    assert proc.returncode == 2 and "is the input" in one_line(proc)
    bag = tmp_path / "in.mcap"
    assert run_cli("replay", log, "--bag", bag).returncode == 0
    bag_before = bag.read_bytes()
    proc = run_cli("replay", bag, "--bag", bag)
    assert proc.returncode == 2 and "is the input" in one_line(proc)
    os.symlink(log, tmp_path / "link.csv")
    assert run_cli("replay", log, "--csv", tmp_path / "link.csv").returncode == 2
    assert log.read_bytes() == before and bag.read_bytes() == bag_before


def test_a_failed_replay_leaves_the_outputs_that_were_there(tmp_path, demo_log):
    csv_path, bag = tmp_path / "good.csv", tmp_path / "good.mcap"
    assert run_cli("replay", demo_log, "--csv", csv_path, "--bag", bag).returncode == 0
    before = csv_path.read_bytes(), bag.read_bytes()
    proc = run_cli("replay", demo_log, "--csv", csv_path, "--bag", bag,
                   "--flap-source", "rpm:1")  # the log has no RPM
    assert proc.returncode == 2
    assert (csv_path.read_bytes(), bag.read_bytes()) == before
    assert not list(tmp_path.glob(".*part*")), "a temporary file was left behind"


def test_two_replays_writing_one_csv_leave_one_whole_file(tmp_path, demo_log):
    csv_path = tmp_path / "rows.csv"
    procs = [subprocess.Popen([sys.executable, "-m", "orni_aero", "replay", str(demo_log),
                               "--csv", str(csv_path)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE) for _ in range(2)]
    assert [p.wait(180) for p in procs] == [0, 0]
    lines = csv_path.read_text().splitlines()
    assert lines[0] == ",".join(COLUMNS)
    assert all(line.count(",") >= len(COLUMNS) - 1 for line in lines)
    single = tmp_path / "single.csv"
    assert run_cli("replay", demo_log, "--csv", single).returncode == 0
    assert len(lines) == len(single.read_text().splitlines())


def test_validate_refuses_an_output_that_is_a_folder_before_the_work(tmp_path):
    (tmp_path / "validation.md").mkdir()
    proc = run_cli("validate", "--out", tmp_path)
    assert proc.returncode == 2 and "validation.md: is a folder" in one_line(proc)


# --- exit 2, not 3, for what a file or an argument can cause -------------------------------


def test_a_bag_stamp_past_2038_is_a_clear_error_and_without_bag_a_replay(tmp_path, demo_log):
    later = [(struct.pack(">Q", struct.unpack(">Q", s)[0] + 10**15), p)
             for s, p in tlog_records(demo_log)]  # + 31.7 years
    log = tmp_path / "future.tlog"
    log.write_bytes(b"".join(a + b for a, b in later))
    proc = run_cli("replay", log, "--bag", tmp_path / "future.mcap")
    assert proc.returncode == 2 and "not a ROS time stamp" in one_line(proc)
    assert not (tmp_path / "future.mcap").exists()
    assert run_cli("replay", log).returncode == 0


@pytest.mark.parametrize("deep", ["file", "set"])
def test_absurd_nesting_is_refused(tmp_path, deep):
    if deep == "file":
        path = tmp_path / "deep.yaml"
        path.write_text("a: " + "[" * 500 + "]" * 500 + "\n")
        proc = run_cli("evaluate", "-c", path)
    else:
        proc = run_cli("evaluate", "--set", "wing.span_m=" + "[" * 1000 + "]" * 1000)
    assert proc.returncode == 2 and "nested deeper than" in one_line(proc)


def test_a_ulog_topic_without_a_field_is_named_or_read_without_it(tmp_path, demo_log):
    from ulog_writer import ulog_of_tlog
    no_airspeed = tmp_path / "no_tas.ulg"
    ulog_of_tlog(str(demo_log), str(no_airspeed), formats={"airspeed_validated": [
        ("uint64_t", "timestamp"), ("float", "indicated_airspeed_m_s")]})
    proc = run_cli("replay", no_airspeed)
    assert proc.returncode == 2
    assert "airspeed_validated has no field true_airspeed_m_s" in one_line(proc)
    no_accel = tmp_path / "no_accel.ulg"
    ulog_of_tlog(str(demo_log), str(no_accel), formats={"sensor_combined": [
        ("uint64_t", "timestamp"), ("float[3]", "gyro_rad")]})
    summary, _ = replay_json(no_accel)
    assert summary["estimates"] > 1000
    assert any("sensor_combined has no field accelerometer_m_s2[0]" in a
               for a in summary["assumptions"])


# --- inputs users really have ------------------------------------------------------------


def demo_bag(tmp_path, demo_log, extra_channel: bool = False) -> Path:
    """The demo flight's replay bag; with a service-event channel whose schema
    no parser here reads, as `ros2 bag record --all` leaves one."""
    from orni_aero.replay.bag_recorder import BagRecorder
    from orni_aero.sources.opening import open_source
    cfg = load_config()
    path = tmp_path / ("services.mcap" if extra_channel else "plain.mcap")
    recorder = BagRecorder(str(path), cfg, chunk_size=64 * 1024)  # rosbag2's are 768 KiB
    if extra_channel:
        writer = recorder._writer
        schema = writer.schema("rcl_interfaces/srv/ListParameters_Event", "ros2msg",
                               b"service_msgs/ServiceEventInfo info\n===\nnot a message def")
        channel = writer.channel("/aero_node/list_parameters/_service_event", "cdr", schema,
                                 {"offered_qos_profiles": ""})
        writer.message(channel, 1, b"\x00\x01\x00\x00garbage")
    for event in open_source(str(demo_log), cfg).events():
        recorder.input(event)
    recorder.close()
    return path


def test_a_bag_with_a_service_event_channel_replays_its_topics(tmp_path, demo_log):
    bag = demo_bag(tmp_path, demo_log, extra_channel=True)
    plain = demo_bag(tmp_path, demo_log)
    with_services, _ = replay_json(bag)
    without, _ = replay_json(plain)
    assert with_services["estimates"] == without["estimates"] > 1000


def test_a_truncated_bag_gives_what_its_chunks_hold_and_says_so(tmp_path, demo_log):
    plain = demo_bag(tmp_path, demo_log)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(plain.read_bytes()[:int(plain.stat().st_size * 0.7)])
    summary, _ = replay_json(cut)
    assert summary["estimates"] > 500
    assert any("truncated" in w for w in summary["warnings"])


def test_a_flipped_byte_in_a_bag_is_a_bad_record_not_an_internal_error(tmp_path, demo_log):
    plain = demo_bag(tmp_path, demo_log)
    data = bytearray(plain.read_bytes())
    data[len(data) // 3] ^= 0xFF  # inside a chunk: its checksum fails
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(bytes(data))
    proc = run_cli("replay", broken, "--json")
    assert proc.returncode in (0, 1), proc.stderr
    assert json.loads(proc.stdout)["bad_records"] >= 1


def test_px4_actuator_outputs_of_another_instance_are_found_and_listed(tmp_path, demo_log):
    from ulog_writer import ulog_of_tlog
    log = tmp_path / "instance1.ulg"
    ulog_of_tlog(str(demo_log), str(log), multi_ids={"actuator_outputs": 1})
    summary, _ = replay_json(log)
    assert summary["estimates"] > 1000
    proc = run_cli("replay", log, "--set", "mavlink.actuator_instance=0")
    assert proc.returncode == 2
    assert "instance 1: channels 1, 2, 3" in one_line(proc)


def test_ulog_values_are_plain_numbers_in_statuses(tmp_path, demo_log):
    from ulog_writer import ulog_of_tlog
    log = tmp_path / "negative.ulg"
    ulog_of_tlog(str(demo_log), str(log), airspeed=lambda v: -2.25)
    csv_path = tmp_path / "rows.csv"
    proc = run_cli("replay", log, "--csv", csv_path, "--json")
    assert proc.returncode == 1
    assert "np.float64" not in proc.stdout + proc.stderr
    assert json.loads(proc.stdout)["no_estimate_reasons"]["airspeed invalid"] > 0


def test_a_live_url_is_not_a_log(tmp_path):
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(0.5)
    port = listener.getsockname()[1]
    for url in (f"udpout:127.0.0.1:{port}", f"udpin:127.0.0.1:{port + 1}", f"tcp:127.0.0.1:{port}"):
        proc = run_cli("replay", url, timeout=30)
        assert proc.returncode == 2 and "mavlink_bridge" in one_line(proc)
    with pytest.raises(socket.timeout):  # nothing was sent to the "vehicle"
        listener.recv(100)
    listener.close()


def test_a_forward_url_that_is_the_link_itself_is_refused():
    cfg = load_config(overrides=["mavlink.forward_url=udpout:127.0.0.1:14561"])
    with pytest.raises(SourceError, match="is the link udpin:0.0.0.0:14561 itself"):
        open_live("udpin:0.0.0.0:14561", cfg)


def test_messages_that_come_back_from_the_forward_endpoint_are_not_forwarded_again():
    """A ground station behind the forward endpoint that sends every message
    back to the link: 40 messages from the vehicle are forwarded 40 times,
    not for ever."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    def free_port():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]
    link_port = free_port()
    relay = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    relay.bind(("127.0.0.1", 0))
    relay.settimeout(0.1)
    cfg = load_config(overrides=[f"mavlink.forward_url=udpout:127.0.0.1:"
                                 f"{relay.getsockname()[1]}", "mavlink.request_streams=false"])
    source = open_live(f"udpin:127.0.0.1:{link_port}", cfg)
    stop = threading.Event()

    def echo():  # everything the forward endpoint gets goes back to the link
        while not stop.is_set():
            try:
                data = relay.recv(1000)
            except TimeoutError:
                continue
            relay.sendto(data, ("127.0.0.1", link_port))
    threading.Thread(target=echo, daemon=True).start()
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    for i in range(40):
        vehicle.sendto(mav.attitude_encode(i + 1, 0.0, 0.1, 0.0, 0, 0, 0).pack(mav),
                       ("127.0.0.1", link_port))
    end = time.monotonic() + 3.0
    while time.monotonic() < end:
        source.read()
    stop.set()
    source.stop()
    assert source.link.forwarded[0] == 40 and source.link.forward_echoes >= 30


def test_a_configuration_that_cannot_run_in_real_time_is_refused_on_board_and_warned_of(
        tmp_path):
    heavy = ["wing.n_strips=100", "model.n_time_steps=2000", "tracker.cycle_tolerance=1e-6"]
    with pytest.raises(ConfigError, match="wing.n_strips, model.n_time_steps, "
                                          "tracker.cycle_tolerance: this configuration needs"):
        check_onboard(load_config(overrides=heavy))
    assert check_onboard(load_config()).load < 0.5
    log = tmp_path / "short.tlog"
    write_tlog(str(log), load_config(), [Segment(0.5, (4.0, 4.0), (7.0, 7.0))],
               flap_rate_hz=100.0)
    proc = run_cli("replay", log, *(a for o in heavy for a in ("--set", o)))
    assert "could not run on board in real time" in proc.stderr
    assert math.isfinite(proc.returncode)
