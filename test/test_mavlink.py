# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""MAVLink sources and log replay: real pymavlink on real bytes."""

import csv
import json
import math
import struct
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from orni_aero.aero.model import CycleKinematics
from orni_aero.aircraft import model_from_config
from orni_aero.config import load_config
from orni_aero.link.live import open_live
from orni_aero.replay.driver import COLUMNS, replay
from orni_aero.sources.common import SourceError
from orni_aero.synthetic.flight import Segment
from orni_aero.synthetic.tlog import START_TIME, write_tlog

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "mavlink"
STEADY = [Segment(8.0, (4.0, 4.0), (7.0, 7.0), body_pitch_deg=4.0)]


def offline_cycle(cfg):
    return model_from_config(cfg).cycle(CycleKinematics(
        4.0, 7.0, math.radians(30), math.radians(33), math.radians(4), math.radians(90)), 100)


def late_means(result, after_s=2.0):
    rows = result.rows
    return [(rows["lift_mean_n"][i], rows["thrust_mean_n"][i])
            for i, t in enumerate(rows["time_s"]) if t > after_s and rows["status"][i] == "ok"]


@pytest.mark.parametrize("flap_source", ["servo:1", "servo:5", "servo:16", "named:FLAP",
                                         "rpm:1", "rpm:2", "rpm:3", "rpm:8"])
def test_generated_log_replays_to_the_offline_model(tmp_path, flap_source):
    cfg = load_config()
    path = tmp_path / "steady.tlog"
    write_tlog(str(path), cfg, STEADY, flap_source=flap_source, flap_rate_hz=200.0, seed=3)
    result = replay(str(path), cfg, flap_source)
    offline = offline_cycle(cfg)
    means = late_means(result)
    assert len(means) > 400
    for lift, thrust in means:
        assert lift == pytest.approx(offline.lift, rel=0.02)
        assert thrust == pytest.approx(offline.thrust, rel=0.02)
    summary = result.summary
    assert summary["bad_records"] == 0 and summary["rejected_flap_samples"] == 0
    assert summary["flap_samples"] == summary["input_events"]["flap"] == 1600
    assert summary["duration_s"] == pytest.approx(8.0, abs=0.1)


# --- logs damaged in known ways ------------------------------------------------------


def split_records(data: bytes) -> list[tuple[bytes, bytes]]:
    """(8-byte stamp, packet) of each record of a clean .tlog."""
    out, i = [], 0
    while i < len(data):
        stamp, magic, length = data[i:i + 8], data[i + 8], data[i + 9]
        size = (12 + length) if magic == 0xFD else (8 + length)
        if magic == 0xFD and data[i + 10] & 0x01:  # signed
            size += 13
        out.append((stamp, data[i + 8:i + 8 + size]))
        i += 8 + size
    return out


def message_id(packet: bytes) -> int:
    if packet[0] == 0xFD:
        return packet[7] | packet[8] << 8 | packet[9] << 16
    return packet[5]


def write_records(path, records):
    path.write_bytes(b"".join(stamp + packet for stamp, packet in records))


@pytest.fixture
def clean_log(tmp_path):
    cfg = load_config()
    path = tmp_path / "clean.tlog"
    write_tlog(str(path), cfg, STEADY, flap_source="servo:1", flap_rate_hz=200.0, seed=4)
    return cfg, path, split_records(path.read_bytes())


def test_corrupt_packets_and_junk_are_counted(clean_log, tmp_path):
    cfg, _, records = clean_log
    damaged = []
    for k, (stamp, packet) in enumerate(records):
        if k % 50 == 25:  # flip a payload byte: the CRC fails
            packet = packet[:12] + bytes([packet[12] ^ 0x5A]) + packet[13:]
        damaged.append((stamp, packet))
        if k % 400 == 7:
            damaged.append((stamp, b"\x00\x13junk\xfd\x02"))
    path = tmp_path / "corrupt.tlog"
    write_records(path, damaged)
    result = replay(str(path), cfg)
    n_flipped = len(range(25, len(records), 50))
    n_junk = len(range(7, len(records), 400))
    assert result.summary["bad_records"] >= n_flipped
    # Junk may swallow the packet after it, too, and what it swallowed parse
    # as a message of an unknown id (counted bad: its checksum is unknown).
    assert result.summary["messages"] >= len(records) - n_flipped - 3 * n_junk
    assert result.summary["estimates"] > 500
    offline = offline_cycle(cfg)
    assert late_means(result)[-1][0] == pytest.approx(offline.lift, rel=0.02)


def test_a_replays_rows_are_the_same_with_its_instants_batched(clean_log, tmp_path):
    """Without a bag a replay evaluates its rows' instants in batches
    (StripModel.instants); with one (whose recorder takes each sample's
    outputs as they come) one at a time: the rows, their statuses and the
    counts are the same, the numbers to the rounding of the strips' sums."""
    cfg, path, _ = clean_log
    batched = replay(str(path), cfg)
    alone = replay(str(path), cfg, bag=str(tmp_path / "flight.mcap"))
    assert batched.rows["status"] == alone.rows["status"]
    assert batched.rows["status"].count("ok") == batched.summary["estimates"] > 1000
    for name in COLUMNS:
        if name in ("status", "tracker"):
            assert batched.rows[name] == alone.rows[name], name
        else:
            np.testing.assert_allclose(batched.column(name), alone.column(name), rtol=1e-12,
                                       atol=1e-15, err_msg=name)
    for key in ("estimates", "flap_samples", "no_estimate_reasons", "lift_mean_n", "calibration"):
        assert batched.summary[key] == alone.summary[key], key


def test_truncated_log_replays_what_is_there(clean_log, tmp_path):
    cfg, path, _ = clean_log
    data = path.read_bytes()
    cut = tmp_path / "truncated.tlog"
    cut.write_bytes(data[:len(data) // 2 + 7])  # in the middle of a record
    result = replay(str(cut), cfg)
    assert 0.45 * 1600 < result.summary["flap_samples"] < 0.55 * 1600
    assert result.summary["estimates"] > 250


def test_duplicate_backwards_and_gapped_stamps(clean_log, tmp_path):
    cfg, _, records = clean_log
    servo = 36  # SERVO_OUTPUT_RAW
    out, servo_seen = [], 0
    for stamp, packet in records:
        t = struct.unpack(">Q", stamp)[0] / 1e6
        if message_id(packet) == servo:
            servo_seen += 1
            if 300 <= servo_seen < 310:  # a repeated record
                out.append((stamp, packet))
            if 400 <= servo_seen < 410:  # stamped 50 ms back
                stamp = struct.pack(">Q", int((t - 0.05) * 1e6))
        if 6.0 < t - START_TIME < 6.6:  # a 0.6 s gap
            continue
        out.append((stamp, packet))
    path = tmp_path / "stamps.tlog"
    write_records(path, out)
    summary = replay(str(path), cfg).summary
    assert summary["rejected_flap_samples"] >= 15
    assert summary["tracker_restarts"] >= 1
    assert summary["estimates"] > 500


def test_other_systems_and_mavlink1_packets(clean_log, tmp_path):
    from pymavlink.dialects.v10 import ardupilotmega as mavlink1
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    cfg, _, records = clean_log
    intruder = mavlink2.MAVLink(None, srcSystem=7, srcComponent=1)
    v1 = mavlink1.MAVLink(None, srcSystem=1, srcComponent=1)
    out = []
    for k, (stamp, packet) in enumerate(records):
        out.append((stamp, packet))
        if k % 20 == 0:  # another vehicle's servo outputs: must be ignored
            msg = intruder.servo_output_raw_encode(0, 0, *([1900] * 16))
            out.append((stamp, msg.pack(intruder)))
        if k % 30 == 0:  # a MAVLink 1 packet from our vehicle
            out.append((stamp, v1.heartbeat_encode(8, 3, 0, 0, 4).pack(v1)))
    path = tmp_path / "mixed.tlog"
    write_records(path, out)
    result = replay(str(path), cfg)
    assert result.summary["system_id"] == 1
    assert result.summary["other_system_messages"] == len(range(0, len(records), 20))
    assert result.summary["message_types"]["HEARTBEAT"] >= len(range(0, len(records), 30))
    assert late_means(result)[-1][0] == pytest.approx(offline_cycle(cfg).lift, rel=0.02)


def test_a_missing_flap_source_says_what_the_log_has(clean_log):
    cfg, path, _ = clean_log
    with pytest.raises(SourceError) as info:
        replay(str(path), cfg, "named:FLAP")
    message = str(info.value)
    assert "no flap samples for flap source named:FLAP" in message
    assert "SERVO_OUTPUT_RAW" in message and "ATTITUDE" in message


def test_replay_cli_json_and_exit_codes(clean_log, tmp_path):
    _, path, _ = clean_log
    run = lambda *a: subprocess.run([sys.executable, "-m", "orni_aero", *a],  # noqa: E731
                                    capture_output=True, text=True, timeout=120)
    proc = run("replay", str(path), "--json", "--csv", str(tmp_path / "r.csv"),
               "--plot", str(tmp_path / "r.png"))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert {"messages", "bad_records", "duration_s", "estimates"} <= set(summary)
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert len(lines) == summary["flap_samples"] + 1
    assert lines[0].startswith("time_s,status,tracker")
    assert run("replay", str(tmp_path / "missing.tlog")).returncode == 2
    proc = run("replay", str(path), "--flap-source", "named:NOPE")
    assert proc.returncode == 2 and "the log has" in proc.stderr
    assert run("replay", str(path), "--flap-source", "pwm:1").returncode == 2


# --- strokes that are not sinusoids, and bad flap samples, in logs ----------------------

CRANK = [[2, 0.2, 90.0], [3, 0.1, 200.0]]  # a crank-rocker's stroke at its strongest


def crank_truth(cfg):
    return model_from_config(cfg).cycle(CycleKinematics(
        4.0, 7.0, math.radians(30), math.radians(33), math.radians(4), math.radians(90),
        flap_harmonics=tuple((k, h, math.radians(p)) for k, h, p in CRANK)), 100)


def assert_late_means_match(rows, expected, after_s=5.0):
    """Lift 2 %, thrust 5 % of max(|T|, 0.02 L), power 3 % (the issue's), on
    every row marked ok after ``after_s``."""
    late = [i for i, t in enumerate(rows["time_s"]) if t > after_s and rows["status"][i] == "ok"]
    assert len(late) > 500
    scale = max(abs(expected.thrust), 0.02 * expected.lift)
    for i in late:
        assert abs(rows["lift_mean_n"][i] / expected.lift - 1) < 0.02
        assert abs(rows["thrust_mean_n"][i] - expected.thrust) / scale < 0.05
        assert abs(rows["power_mean_w"][i] / expected.power_mech - 1) < 0.03


@pytest.mark.parametrize("flap_source", ["servo:1", "named:FLAP"])
def test_a_crank_rocker_stroke_replays_to_the_model_at_the_true_stroke(tmp_path, flap_source):
    from orni_aero.synthetic.tlog import with_stroke
    cfg = load_config(overrides=[f"kinematics.flap_harmonics={CRANK}"])
    path = tmp_path / "crank.tlog"
    steady = [Segment(10.0, (4.0, 4.0), (7.0, 7.0), body_pitch_deg=4.0)]
    write_tlog(str(path), cfg, with_stroke(steady, cfg), flap_source=flap_source,
               flap_rate_hz=200.0, noise_deg=0.5, seed=5)
    result = replay(str(path), load_config(), flap_source)  # the stroke is not told
    assert_late_means_match(result.rows, crank_truth(cfg))
    assert result.summary["tracker_restarts"] == 0


def test_make_log_and_replay_commands_fly_the_configured_stroke(tmp_path):
    run = lambda *a: subprocess.run([sys.executable, "-m", "orni_aero", *a],  # noqa: E731
                                    capture_output=True, text=True, timeout=120)
    stroke = f"kinematics.flap_harmonics={CRANK}"
    log, table = tmp_path / "demo.tlog", tmp_path / "demo.csv"
    assert run("make-log", str(log), "--rate", "200", "--set", stroke).returncode == 0
    proc = run("replay", str(log), "--csv", str(table))
    assert proc.returncode == 0, proc.stderr
    with open(table) as f:
        rows = list(csv.DictReader(f))
    # The demo's first segment: 5 s at Table 3's point; from 3 s to its end.
    steady = [r for r in rows if 3.0 < float(r["time_s"]) < 4.9 and r["status"] == "ok"]
    assert len(steady) > 300
    expected = crank_truth(load_config(overrides=[stroke]))
    scale = max(abs(expected.thrust), 0.02 * expected.lift)
    for r in steady:
        assert abs(float(r["lift_mean_n"]) / expected.lift - 1) < 0.02
        assert abs(float(r["thrust_mean_n"]) - expected.thrust) / scale < 0.05


def rewrite_flap_samples(path, change, message_ids=(36, 251)) -> None:
    """Re-encode the flap messages of a .tlog with pymavlink: ``change(n,
    msg)`` may alter the n-th (servo outputs or named value, or the messages
    of ``message_ids``) in place."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    encoder = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    out, n = [], 0
    for stamp, packet in split_records(path.read_bytes()):
        if message_id(packet) in message_ids:  # SERVO_OUTPUT_RAW, NAMED_VALUE_FLOAT
            msg = parser.parse_char(packet)
            change(n, msg)
            n += 1
            packet = msg.pack(encoder, force_mavlink1=False)
        out.append((stamp, packet))
    write_records(path, out)


def test_spikes_in_a_log_never_become_estimates(tmp_path):
    """A 3e38 NAMED_VALUE_FLOAT while acquiring and infinities while locked:
    rejected and counted; every row marked ok is finite and bounded; the
    cycle means stay the model's."""
    cfg = load_config()
    path = tmp_path / "spiky.tlog"
    write_tlog(str(path), cfg, [Segment(8.0, (4.0, 4.0), (7.0, 7.0), body_pitch_deg=4.0)],
               flap_source="named:FLAP", flap_rate_hz=200.0, noise_deg=0.5, seed=6)
    bad = {30: 3e38, 700: math.inf, 900: -3e38, 1100: math.nan}

    def spike(n, msg):
        if n in bad:
            msg.value = bad[n]
    rewrite_flap_samples(path, spike)

    def bad_attitude(n, msg):  # counted as the attitude's, no other input's
        if n in (10, 20, 30):
            msg.pitch = math.nan
    rewrite_flap_samples(path, bad_attitude, message_ids=(30,))  # ATTITUDE
    result = replay(str(path), cfg, "named:FLAP")
    assert result.summary["rejected_flap_samples"] == len(bad)
    invalid = result.summary["invalid_samples"]
    assert invalid["attitude"] == 3 and sum(invalid.values()) == 3, invalid
    assert result.summary["tracker_restarts"] == 0
    rows = result.rows
    ok = [i for i, status in enumerate(rows["status"]) if status == "ok"]
    peak = max(abs(v) for v in offline_cycle(cfg).lift_t)
    for i in ok:
        assert all(math.isfinite(rows[c][i]) for c in ("lift_n", "thrust_n", "power_w",
                                                        "lift_mean_n", "mean_deg"))
        assert abs(rows["lift_n"][i]) < 2 * peak and abs(rows["mean_deg"][i]) < 90
    late = [i for i in ok if rows["time_s"][i] > 3.0]
    for i in late:
        assert rows["lift_mean_n"][i] == pytest.approx(offline_cycle(cfg).lift, rel=0.02)


def test_servo_glitches_in_a_log_are_gated(tmp_path):
    """Random PWM in the calibrated range at 20 samples of a servo log."""
    cfg = load_config()
    path = tmp_path / "glitchy.tlog"
    flight = write_tlog(str(path), cfg, [Segment(8.0, (4.0, 4.0), (7.0, 7.0),
                                                 body_pitch_deg=4.0)],
                        flap_source="servo:1", flap_rate_hz=200.0, noise_deg=0.5, seed=7)
    glitches = np.random.default_rng(7)
    where = set(glitches.choice(flight.time.size, 20, replace=False).tolist())

    def glitch(n, msg):
        if n in where:
            msg.servo1_raw = int(glitches.integers(1000, 2001))
    rewrite_flap_samples(path, glitch)
    result = replay(str(path), cfg, "servo:1")
    rows = result.rows
    ok = [i for i, status in enumerate(rows["status"]) if status == "ok"]
    peak = max(abs(v) for v in offline_cycle(cfg).lift_t)
    assert all(abs(rows["lift_n"][i]) < 2 * peak for i in ok)
    assert result.summary["rejected_flap_samples"] >= 8
    for i in ok:
        if rows["time_s"][i] > 3.0:
            assert rows["lift_mean_n"][i] == pytest.approx(offline_cycle(cfg).lift, rel=0.02)


# --- real logs written by others ------------------------------------------------------


REAL_LOGS = ["alfa_carbonZ_2018-07-18_engine_failure.tlog", "dronekit_flight_replay_copter.tlog",
             "uavlogviewer_vtol_sitl.tlog", "pymavlink_test_arduplane.BIN"]


def pymavlink_counts(path):
    from pymavlink import mavutil
    conn = mavutil.mavlink_connection(str(path), robust_parsing=True)
    counts = Counter()
    while True:
        msg = conn.recv_msg()
        if msg is None:
            return counts
        counts[msg.get_type()] += 1


def tail_bytes(path) -> int:
    """The bytes of a .tlog after the last record pymavlink reads (0 for
    another log)."""
    from pymavlink import mavutil
    if path.suffix.lower() != ".tlog":
        return 0
    conn = mavutil.mavlogfile(str(path), robust_parsing=True)
    end = 0
    while conn.recv_msg() is not None:
        end = conn.f.tell()
    return path.stat().st_size - end


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"{SHARED} (real logs) is absent")
@pytest.mark.parametrize("name", REAL_LOGS)
def test_real_logs_replay_end_to_end(name):
    path = SHARED / name
    cfg = load_config()
    result = replay(str(path), cfg, "servo:1")
    expected = pymavlink_counts(path)
    bad = expected.pop("BAD_DATA", 0)
    summary = result.summary
    # A .tlog's records are framed by their length bytes and decoded by
    # pymavlink's MAVLink.decode (its checksum) until the first fault, where
    # pymavlink's byte parser reads on: every message pymavlink's parser
    # returns is read, and each record it reports as BAD_DATA is either a
    # bad record here too or a whole, checksum-valid message read.
    gained = summary["messages"] - sum(expected.values())
    assert all(summary["message_types"].get(t, 0) >= n for t, n in expected.items())
    assert sum(summary["message_types"].values()) == summary["messages"]
    # A record cut at the log's end (pymavlink drops it without a word) is
    # one bad record more, and said (issue 35): the bytes after the last
    # record pymavlink returns, counted independently here.
    cut = int(tail_bytes(path) > 0)
    assert summary["bad_records"] + gained == bad + cut
    assert any("truncated" in w for w in summary["warnings"]) == bool(cut)
    assert summary["flap_samples"] == summary["message_types"].get(
        "SERVO_OUTPUT_RAW", summary["message_types"].get("RCOU"))
    assert summary["duration_s"] > 1.0
    if name.startswith("dronekit"):
        assert bad == 1314 and gained == 0 and summary["other_system_messages"] > 0
    if name.startswith("alfa"):
        # pymavlink's byte parser (the MAVLink 1 "all" dialect of
        # mavlink_connection) reads two bytes past each of 13 MAVLink 1
        # MISSION_CURRENT frames of 10 bytes and loses the record after it
        # (8 GPS_RAW_INT, 5 NAV_CONTROLLER_OUTPUT): read here, none bad.
        assert bad == 13 and gained == 13 and summary["bad_records"] == 0
        assert {t: summary["message_types"][t] - expected[t] for t in expected
                if summary["message_types"][t] != expected[t]} == {
            "GPS_RAW_INT": 8, "NAV_CONTROLLER_OUTPUT": 5}
    else:
        assert gained == 0 and summary["message_types"] == dict(expected)


def test_every_source_satisfies_the_protocol_and_gives_the_same_flap_events(tmp_path):
    """open_source opens a .tlog, the PX4 log and the rosbag2 bag of the same
    flight, and a live link for the nodes: each is an events.Source, and the
    three logs give the same flap samples (the bag holds what the replay
    read; the ULog the same servo PWM)."""
    pytest.importorskip("pyulog")
    from ulog_writer import ulog_of_tlog

    from orni_aero.onboard.events import FLAP, Source
    from orni_aero.sources.opening import open_source
    cfg = load_config()
    tlog, ulg, bag = tmp_path / "f.tlog", tmp_path / "f.ulg", tmp_path / "f.mcap"
    write_tlog(str(tlog), cfg, [Segment(2.0, (4.0, 4.0), (7.0, 7.0))], flap_rate_hz=100.0)
    ulog_of_tlog(str(tlog), str(ulg))
    replay(str(tlog), cfg, bag=str(bag))
    flaps = {}
    for path in (tlog, ulg, bag):
        source = open_source(str(path), cfg)
        assert isinstance(source, Source) and source.log and source.link is None
        flaps[path.suffix] = [e.value for e in source.events() if e.kind == FLAP]
    assert len(flaps[".tlog"]) > 150
    assert flaps[".mcap"] == pytest.approx(flaps[".tlog"], abs=1e-12)
    assert flaps[".ulg"] == pytest.approx(flaps[".tlog"], abs=1e-12)
    live = open_source("udpin:127.0.0.1:0", cfg, open_live=open_live)
    try:
        assert isinstance(live, Source) and not live.log and live.link is not None
    finally:
        live.stop()
    with pytest.raises(SourceError, match="a live link, not a log"):
        open_source("udpin:127.0.0.1:0", cfg)
