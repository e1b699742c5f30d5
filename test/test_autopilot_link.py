# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The live link against a fake autopilot on real MAVLink bytes (UDP, TCP and
a pseudo-terminal on loopback): streams asked for and answered, autopilot
time stamps against an ideal clock, a reboot, a server that goes away, and
garbage; and the clock and health rules in closed form."""

import math
import os
import random
import socket
import threading
import time
from collections import Counter

import numpy as np
import pytest
from fake_autopilot import (
    F,
    FakeAutopilot,
    FdTransport,
    TcpServerTransport,
    UdpTransport,
    true_phase,
)

from orni_aero.config import load_config
from orni_aero.link.autopilot import SILENCE_ERROR_S, SILENCE_WARN_S, LinkHealth
from orni_aero.link.live import open_live
from orni_aero.onboard.events import FLAP
from orni_aero.onboard.tracker import FlapTracker, TrackerState
from orni_aero.sources.autopilot_clock import HOLD_S, USE_AFTER_S, AutopilotClock, autopilot_time
from orni_aero.sources.mavlink import MavlinkSource

pytestmark = pytest.mark.edges


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Reader:
    """A source's events on a thread, as mavlink_bridge reads them."""

    def __init__(self, source: MavlinkSource):
        self.source, self.flaps = source, []
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        for event in self.source.events(blocking=True):
            if event.kind == FLAP:
                self.flaps.append((event.time, event.value))

    def stop(self):
        self.source.stop()
        self.thread.join(3.0)


def tracking_errors(samples, windows):
    """Phase error [deg] (per window, its spread and its mean) and frequency
    error [Hz] of the tracker fed ``samples``, at its locked estimates
    whose times fall in ``windows``."""
    tracker, phases, frequencies = FlapTracker(), [[] for _ in windows], []
    for t, angle in samples:
        estimate = tracker.update(t, angle)
        if estimate is None or estimate.state is not TrackerState.LOCKED:
            continue
        for i, (lo, hi) in enumerate(windows):
            if lo <= t < hi:
                error = (estimate.phase - true_phase(t) + math.pi) % (2 * math.pi) - math.pi
                phases[i].append(math.degrees(error))
                frequencies.append(estimate.frequency_hz - F)
    spread = math.sqrt(np.mean([np.var(p) for p in phases]))
    bias = max(abs(np.mean(p)) for p in phases)
    return spread, bias, math.sqrt(np.mean(np.square(frequencies))), len(frequencies)


def test_streams_requested_and_autopilot_stamps_as_good_as_an_ideal_clock():
    port = free_udp_port()
    source = open_live(f"udpin:127.0.0.1:{port}", load_config())
    fake = FakeAutopilot(UdpTransport(port), reboot_at_s=5.0, seed=1).start()
    reader = Reader(source)
    time.sleep(10.0)
    reader.stop()
    fake.stop()
    link = source.link.autopilot
    # Each stream of mavlink.stream_rates asked for, accepted, and asked for
    # again after the reboot (the autopilot forgot them).
    asked = [(name, rate) for _, name, rate in fake.interval_requests]
    wanted = [("SERVO_OUTPUT_RAW", 200.0), ("ATTITUDE", 50.0), ("VFR_HUD", 10.0),
              ("SCALED_IMU", 50.0), ("SCALED_PRESSURE", 10.0)]
    assert sorted(asked) == sorted(wanted * 2)
    assert min(t for t, _, _ in fake.interval_requests[5:]) > fake.t0 + 5.0
    assert link.acks == {"accepted": 10}
    assert link.clock.reboots == 1 and fake.heartbeats_heard >= 8
    assert fake.timesync_answered > 10 and link.timesync_answers > 10
    assert source.link.rates["SERVO_OUTPUT_RAW"].rate() == pytest.approx(200.0, rel=0.1)
    assert source.link.rates["ATTITUDE"].rate() == pytest.approx(50.0, rel=0.15)
    # The tracker on the bridge's stamps against the tracker on the true
    # sample times (an ideal clock), before and after the reboot.
    t0 = fake.t0
    windows = [(t0 + 1.5, t0 + 5.0), (t0 + 8.0, t0 + 10.0)]
    first = reader.flaps[0][0] - 0.01
    ideal = tracking_errors([s for s in fake.flap_samples if s[0] >= first], windows)
    stamped = tracking_errors(reader.flaps, windows)
    # Locked estimates in the windows (5.5 s at 200 Hz, less the lock after
    # the reboot): the fake autopilot's thread samples late on a loaded
    # machine (a clean-clone CI run had 928), so the floor is 700.
    assert stamped[3] > 0.9 * ideal[3] > 700
    # Spread and frequency within the ideal clock's plus 10 % (and a floor
    # for the run-to-run noise of the two trackers' own estimates).
    assert stamped[0] <= 1.1 * ideal[0] + 0.05, (stamped, ideal)
    assert stamped[2] <= 1.1 * ideal[2] + 5e-4, (stamped, ideal)
    # What remains is the link's offset: well under a millisecond of phase.
    assert stamped[1] <= ideal[1] + math.degrees(2 * math.pi * F * 1e-3), (stamped, ideal)


def test_a_refused_interval_falls_back_to_request_data_stream():
    port = free_udp_port()
    source = open_live(f"udpin:127.0.0.1:{port}", load_config())
    fake = FakeAutopilot(UdpTransport(port), answer_interval=False).start()
    reader = Reader(source)
    time.sleep(3.0)
    reader.stop()
    fake.stop()
    assert source.link.autopilot.acks == {"unsupported": 5}
    assert (3, 200) in fake.data_stream_requests  # MAV_DATA_STREAM_RC_CHANNELS
    states = source.link.autopilot.streams.summary()
    assert states["request SERVO_OUTPUT_RAW 200 Hz"] == (
        "unsupported; REQUEST_DATA_STREAM 3 at 200 Hz sent")
    assert source.link.rates["SERVO_OUTPUT_RAW"].rate() == pytest.approx(200.0, rel=0.1)


def test_listen_only_sends_nothing():
    port = free_udp_port()
    source = open_live(f"udpin:127.0.0.1:{port}",
                           load_config(overrides=["mavlink.request_streams=false"]))
    fake = FakeAutopilot(UdpTransport(port)).start()
    reader = Reader(source)
    time.sleep(3.5)  # the clock's first 1.5 s are not used (autopilot.USE_AFTER_S)
    reader.stop()
    fake.stop()
    assert fake.heartbeats_heard == 0 and fake.interval_requests == []
    assert fake.timesync_answered == 0
    assert source.link.rates["SERVO_OUTPUT_RAW"].rate() == pytest.approx(4.0, rel=0.25)
    assert len(reader.flaps) > 5


def test_a_tcp_server_that_goes_away_and_comes_back():
    transport = TcpServerTransport()
    source = open_live(f"tcp:127.0.0.1:{transport.port}", load_config())
    fake = FakeAutopilot(transport).start()
    reader = Reader(source)
    try:
        time.sleep(3.0)  # the clock's first 1.5 s are not used (autopilot.USE_AFTER_S)
        before = len(reader.flaps)
        assert before > 100 and source.link.autopilot.health.state == "connected"
        transport.stop()
        cpu = time.process_time()
        time.sleep(3.0)
        # Down: no busy loop (the backoff waits), the state says so, once.
        assert time.process_time() - cpu < 1.5
        assert source.link.autopilot.health.state.startswith("lost")
        assert source.link.autopilot.health.losses == 1
        during = len(reader.flaps)
        transport.start()
        # Back within the backoff (at most 5 s between attempts), and flowing.
        deadline = time.monotonic() + 12.0
        while time.monotonic() < deadline and len(reader.flaps) < during + 400:
            time.sleep(0.2)
    finally:
        reader.stop()
        fake.stop()
    health = source.link.autopilot.health
    assert health.state == "connected" and health.losses == 1
    assert len(reader.flaps) > during + 200
    # Asked again on the new connection.
    assert sum(name == "SERVO_OUTPUT_RAW" for _, name, _ in fake.interval_requests) == 2


def test_a_serial_link_on_a_pseudo_terminal():
    master, slave = os.openpty()
    try:
        source = open_live(f"{os.ttyname(slave)},921600", load_config())
        fake = FakeAutopilot(FdTransport(master)).start()
        reader = Reader(source)
        time.sleep(2.5)
        reader.stop()
        fake.stop()
    finally:
        os.close(slave)
        os.close(master)
    assert ("SERVO_OUTPUT_RAW", 200.0) in [(n, r) for _, n, r in fake.interval_requests]
    assert len(reader.flaps) > 150


def test_garbage_datagrams_are_bad_data_not_other_systems():
    port = free_udp_port()
    source = open_live(f"udpin:127.0.0.1:{port}", load_config())
    reader = Reader(source)
    rng = random.Random(3)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _ in range(440):
            s.sendto(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))),
                     ("127.0.0.1", port))
            time.sleep(0.002)  # a pace the socket's buffer holds under load
    counts = source.counts
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and counts.bad_records < 300:
        time.sleep(0.1)
    time.sleep(0.3)
    reader.stop()
    assert counts.other_system == 0 and counts.messages == 0
    # Most datagrams give a bad record; bytes that look like the start of a
    # frame may join the next datagram's into one.
    assert counts.bad_records >= 300
    last = source.link.autopilot.health.last_message
    assert last != last  # NaN: none heard


def test_every_message_is_forwarded_both_ways():
    """mavlink.forward_url: a ground station on another port sees the
    autopilot's messages, and the autopilot hears the ground station."""
    from pymavlink import mavutil

    port, gcs_port = free_udp_port(), free_udp_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255)
    source = open_live(f"udpin:127.0.0.1:{port}", load_config(
        overrides=[f"mavlink.forward_url=udpout:127.0.0.1:{gcs_port}"]))
    fake = FakeAutopilot(UdpTransport(port)).start()
    reader = Reader(source)
    seen = Counter()
    try:
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            msg = gcs.recv_match(blocking=True, timeout=0.1)
            if msg is not None:
                seen[(msg.get_srcSystem(), msg.get_type())] += 1
                if msg.get_type() == "HEARTBEAT":  # the ground station answers
                    gcs.mav.heartbeat_send(6, 8, 0, 0, 4)  # MAV_TYPE_GCS
                    gcs.mav.param_request_list_send(1, 1)
    finally:
        reader.stop()
        fake.stop()
        gcs.close()
    assert seen[(1, "HEARTBEAT")] >= 2 and seen[(1, "SERVO_OUTPUT_RAW")] > 200
    assert fake.heard[(255, "PARAM_REQUEST_LIST")] >= 2
    assert fake.heard[(255, "HEARTBEAT")] >= 2
    # The bridge's own requests go to the autopilot only, and are answered.
    assert ("SERVO_OUTPUT_RAW", 200.0) in [(n, r) for _, n, r in fake.interval_requests]
    assert source.link.forwarded[0] > 200 and source.link.forwarded[1] >= 4


# --- the rules, in closed form ----------------------------------------------------


def test_the_clock_takes_the_least_delay_and_starts_afresh_on_a_reboot():
    clock = AutopilotClock()
    rng = np.random.default_rng(0)
    offset = 1000.0  # local = autopilot + 1000 s
    stamps = []
    for k in range(2000):  # 10 s at 200 Hz, delays 2..12 ms
        autopilot = 5.0 + 0.005 * k
        stamps.append(clock.local_time(autopilot, autopilot + offset + 0.002
                                       + 0.01 * rng.random()) - (autopilot + offset))
    # From the first message on, never later than it arrived; after a second
    # the least delay of the window (2 ms plus the smallest draw).
    assert max(stamps) <= 0.012
    assert np.max(np.abs(np.array(stamps[200:]) - 0.002)) < 1e-4
    # A reboot: time goes back, the window starts afresh at the new offset.
    clock.local_time(0.001, 5.0 + 0.005 * 2000 + offset + 0.5 + 0.003)
    assert clock.reboots == 1
    assert clock.offset() == pytest.approx(offset + 5.0 + 10.0 + 0.5 + 0.002, abs=1e-9)


def test_the_clock_holds_its_offset_while_the_estimate_wanders_and_skips_its_start():
    """Once found, the stamps' offset holds while the estimate wanders within
    HOLD_S (TIMESYNC answers off by up to 0.2 ms each): every interval
    between stamps is then the autopilot's own. Messages of the clock's
    first USE_AFTER_S of autopilot time are not to be used (settled)."""
    clock = AutopilotClock()
    rng = np.random.default_rng(1)
    offset = 1000.0
    out = []
    for k in range(2000):  # 10 s at 200 Hz, 3 ms one way
        autopilot = 5.0 + 0.005 * k
        received = autopilot + offset + 0.003
        if k % 10 == 5:  # a round trip every 50 ms, its offset off by up to 0.2 ms
            clock.timesync(received - 0.006, autopilot + 2e-4 * rng.uniform(-1, 1), received)
        t = clock.local_time(autopilot, received)
        out.append((clock.settled, t - autopilot - offset))
    settled = [s for s, _ in out]
    first = settled.index(True)
    assert abs(first * 0.005 - USE_AFTER_S) <= 0.005 and all(settled[first:])
    held = [o for _, o in out[first:]]
    assert max(held) == min(held) and abs(held[0]) < 2e-4 < HOLD_S


def test_timesync_takes_half_the_round_trip_off():
    clock = AutopilotClock()
    offset = 50.0
    for k in range(100):  # one-way delay 4 ms both ways
        autopilot = 1.0 + 0.01 * k
        clock.local_time(autopilot, autopilot + offset + 0.004)
    assert clock.offset() == pytest.approx(offset + 0.004)
    sent = 2.0 + offset
    clock.timesync(sent, (sent + 0.004) - offset, sent + 0.008)
    assert clock.offset() == pytest.approx(offset, abs=1e-9)


def test_wrapping_microseconds_unwrap_next_to_the_latest_time():
    class Servo:
        time_usec = 5_000_000  # 5 s after a wrap at 4294.967296 s
    t = autopilot_time(Servo(), "SERVO_OUTPUT_RAW", previous=4294.0)
    assert t == pytest.approx(4294.967296 + 5.0)
    assert autopilot_time(Servo(), "VFR_HUD", previous=None) is None


def test_silence_is_warn_then_error():
    health = LinkHealth(state="connected")
    assert health.level(0.0)[0] == 1  # connected, nothing heard yet
    health.heard(10.0)
    assert health.level(10.0 + 0.5 * SILENCE_WARN_S)[0] == 0
    assert health.level(10.0 + 1.5 * SILENCE_WARN_S) == (1, "silent for 1.5 s")
    assert health.level(10.0 + SILENCE_ERROR_S + 1)[0] == 2
    health.state = "lost (the TCP server closed the connection), reconnecting"
    assert health.level(10.0)[0] == 2


def test_a_datagram_of_many_messages_a_split_frame_and_mavlink1_all_come_out():
    """What the transport holds is parsed at once (not pymavlink's message
    at a time): every message of a datagram comes out, in order, each
    stamped with its receive time; a frame cut across two reads comes out
    whole once its rest arrives; MAVLink 1 frames beside MAVLink 2 ones."""
    from pymavlink.dialects.v10 import ardupilotmega as mavlink1
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    port = free_udp_port()
    cfg = load_config(overrides=["mavlink.request_streams=false",
                                 "mavlink.time_stamps=receive"])
    source = open_live(f"udpin:127.0.0.1:{port}", cfg)
    v2 = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    v1 = mavlink1.MAVLink(None, srcSystem=1, srcComponent=1)

    def servo(pwm: int, mav=v2) -> bytes:
        return mav.servo_output_raw_encode(0, 0, pwm, *([1500] * 7)).pack(mav)

    heartbeat = v2.heartbeat_encode(1, 3, 0, 0, 4).pack(v2)
    pwms = [1100 + 10 * k for k in range(12)]
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    reader = Reader(source)
    try:
        time.sleep(0.2)  # the reader waiting on the socket
        sender.sendto(heartbeat + b"".join(servo(p) for p in pwms[:8]), ("127.0.0.1", port))
        split = servo(pwms[8])
        sender.sendto(split[:9], ("127.0.0.1", port))
        time.sleep(0.05)
        sender.sendto(split[9:] + servo(pwms[9], v1) + servo(pwms[10]) + servo(pwms[11], v1),
                      ("127.0.0.1", port))
        deadline = time.monotonic() + 5.0
        while len(reader.flaps) < len(pwms) and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        reader.stop()
        sender.close()
    flaps = reader.flaps
    assert len(flaps) == len(pwms), flaps
    # The angle is linear in the PWM: equal steps of PWM, equal steps of angle.
    angles = np.array([angle for _, angle in flaps])
    assert np.allclose(np.diff(angles), angles[1] - angles[0], rtol=1e-9), angles
    assert angles[1] != angles[0]
    times = [t for t, _ in flaps]
    assert times[:8] == [times[0]] * 8  # one datagram, one receive time
    assert times[8] >= times[7] + 0.04  # the split frame: when its rest came
    assert source.counts.by_type["SERVO_OUTPUT_RAW"] == len(pwms)
    assert source.counts.bad_records == 0
