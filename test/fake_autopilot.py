# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A fake autopilot over real MAVLink bytes (pymavlink's encoder and parser):
it sends HEARTBEAT, streams SERVO_OUTPUT_RAW (the flap servo), ATTITUDE,
VFR_HUD, SCALED_IMU and SCALED_PRESSURE at their default rates until asked for
others with MAV_CMD_SET_MESSAGE_INTERVAL (answered with COMMAND_ACK), answers
TIMESYNC, stamps each message with its time since boot, and delays each one
in transport by a fixed latency plus a random one (both ways). It can reboot
once: silent for a while, then its clock and its stream rates start afresh.

The flap angle is A*sin(2*pi*f*t + phase) of the wall clock (time.time())
with noise, sent as servo 1's PWM through mavlink_bridge's default
calibration (1000..2000 us for -45..45 deg); each sample's wall time and angle
is kept as the truth.
"""

from __future__ import annotations

import heapq
import math
import os
import random
import socket
import threading
import time
from collections import Counter

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

F, A, U, PITCH = 4.0, math.radians(30.0), 7.0, math.radians(4.0)
PHASE = 0.3
DEFAULT_RATES = {"SERVO_OUTPUT_RAW": 4.0, "ATTITUDE": 4.0, "VFR_HUD": 4.0,
                 "SCALED_IMU": 4.0, "SCALED_PRESSURE": 1.0}
IDS = {getattr(mavlink2, f"MAVLINK_MSG_ID_{name}"): name for name in DEFAULT_RATES}


def true_angle(t: float) -> float:
    return A * math.sin(2 * math.pi * F * t + PHASE)


def true_phase(t: float) -> float:
    return (2 * math.pi * F * t + PHASE) % (2 * math.pi)


class UdpTransport:
    """Sends to a udpin listener; hears its answers on the same socket."""

    def __init__(self, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.address = ("127.0.0.1", port)

    def send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.address)
        except OSError:  # nobody listening yet
            pass

    def receive(self) -> bytes:
        try:
            return self.sock.recv(65536)
        except (BlockingIOError, ConnectionRefusedError):
            return b""

    def close(self) -> None:
        self.sock.close()


class FdTransport:
    """A file descriptor: the master side of a pseudo-terminal."""

    def __init__(self, fd: int):
        self.fd = fd
        os.set_blocking(fd, False)

    def send(self, data: bytes) -> None:
        try:
            os.write(self.fd, data)
        except (BlockingIOError, OSError):
            pass

    def receive(self) -> bytes:
        try:
            return os.read(self.fd, 65536)
        except (BlockingIOError, OSError):
            return b""

    def close(self) -> None:
        pass


class TcpServerTransport:
    """A TCP server (as a SITL or a telemetry radio's bridge is): one client
    at a time; ``stop()`` goes away, ``start()`` comes back on the same port.
    The test's thread stops and starts it while the autopilot's sends: one
    lock for both."""

    def __init__(self, port: int = 0):
        self.port = port
        self.client = None
        self.server = None
        self.lock = threading.Lock()
        self.start()

    def start(self) -> None:
        with self.lock:
            self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.server.bind(("127.0.0.1", self.port))
            self.port = self.server.getsockname()[1]
            self.server.listen(1)
            self.server.setblocking(False)

    def stop(self) -> None:
        with self.lock:
            for s in (self.client, self.server):
                if s is not None:
                    s.close()
            self.client = self.server = None

    def _accept(self) -> None:
        if self.client is None and self.server is not None:
            try:
                self.client, _ = self.server.accept()
                self.client.setblocking(False)
            except BlockingIOError:
                pass

    def send(self, data: bytes) -> None:
        with self.lock:
            self._accept()
            if self.client is not None:
                try:
                    self.client.sendall(data)
                except BlockingIOError:
                    pass  # the reader is behind: this message is lost, as on a radio
                except OSError:
                    self.client.close()
                    self.client = None

    def receive(self) -> bytes:
        with self.lock:
            self._accept()
            if self.client is None:
                return b""
            try:
                data = self.client.recv(65536)
            except BlockingIOError:
                return b""
            except OSError:
                data = b""
            if not data:
                self.client.close()
                self.client = None
            return data

    def close(self) -> None:
        self.stop()


class FakeAutopilot:
    def __init__(self, transport, latency_s: float = 0.003, latency_jitter_s: float = 0.002,
                 sample_jitter: float = 0.05, noise_deg: float = 0.5,
                 reboot_at_s: float | None = None, reboot_silence_s: float = 1.0,
                 answer_interval: bool = True, answer_timesync: bool = True,
                 answer_commands: bool = True, seed: int = 0, system_id: int = 1,
                 signing_key: bytes | None = None, allow_unsigned: bool = False):
        self.transport = transport
        self.latency_s, self.latency_jitter_s = latency_s, latency_jitter_s
        self.sample_jitter, self.noise = sample_jitter, math.radians(noise_deg)
        self.reboot_at_s, self.reboot_silence_s = reboot_at_s, reboot_silence_s
        self.answer_interval, self.answer_timesync = answer_interval, answer_timesync
        #: False: commands are dropped unanswered (as an autopilot that
        #: enforces MAVLink 2 signing drops unsigned ones).
        self.answer_commands = answer_commands
        self.rng = random.Random(seed)
        self.mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=1)
        self.parser = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        self.parser.robust_parsing = True
        if signing_key is not None:
            # MAVLink 2 signing, enforced as an autopilot does (ArduPilot
            # with a key set): its frames signed, unsigned ones refused
            # (unless allow_unsigned), counted in parser.signing.reject_count.
            self.mav.signing.secret_key = self.parser.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 3
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
            self.parser.signing.timestamp = self.mav.signing.timestamp
            self.parser.signing.allow_unsigned_callback = lambda mav, msg_id: allow_unsigned
        self.rates = dict(DEFAULT_RATES)
        self.interval_requests: list[tuple[float, str, float]] = []  # (wall, name, Hz)
        self.data_stream_requests: list[tuple[int, int]] = []
        self.heartbeats_heard = 0
        self.heard: Counter = Counter()  # (system id, message type) heard
        #: Every message heard, with its wall time of arrival.
        self.messages: list[tuple[float, object]] = []
        self.timesync_answered = 0
        self.flap_samples: list[tuple[float, float]] = []  # (wall time, angle sent)
        self.reboots = 0
        self._outbox: list[tuple[float, int, bytes]] = []  # (send at, order, bytes)
        self._inbox: list[tuple[float, int, object]] = []
        self._order = 0
        self._last_send = 0.0
        self._running = False
        self._thread = None

    # -- life --------------------------------------------------------------------

    def start(self) -> FakeAutopilot:
        self.t0 = self.boot = time.time()
        self._silent_until = 0.0
        self._due = {name: self.t0 for name in self.rates}
        self._due["HEARTBEAT"] = self.t0
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(2.0)
        self.transport.close()

    def _run(self) -> None:
        while self._running:
            now = time.time()
            if (self.reboot_at_s is not None and not self.reboots
                    and now - self.t0 >= self.reboot_at_s):
                self.reboots = 1
                self._silent_until = now + self.reboot_silence_s
                self._outbox.clear()
            if now >= self._silent_until > 0.0:
                self._silent_until = 0.0
                self.boot = now  # time since boot starts again
                self.rates = dict(DEFAULT_RATES)
                self._due = {name: now for name in [*self.rates, "HEARTBEAT"]}
            if not self._silent_until:
                self._sample(now)
            self._hear(now)
            self._flush(now)
            time.sleep(0.0005)

    # -- sending -----------------------------------------------------------------

    def _queue(self, now: float, msg, truth=None) -> None:
        """Into transport: the latency, and a link keeps its order."""
        send_at = max(now + self.latency_s + self.rng.uniform(0, self.latency_jitter_s),
                      self._last_send)
        self._last_send = send_at
        self._order += 1
        heapq.heappush(self._outbox, (send_at, self._order, msg.pack(self.mav), truth))

    def _flush(self, now: float) -> None:
        while self._outbox and self._outbox[0][0] <= now:
            _, _, data, truth = heapq.heappop(self._outbox)
            self.transport.send(data)
            if truth is not None:  # the truth of what was sent, not of what was dropped
                self.flap_samples.append(truth)

    def _boot_ms(self, t: float) -> int:
        return max(1, int((t - self.boot) * 1e3))

    def _sample(self, now: float) -> None:
        if now >= self._due["HEARTBEAT"]:
            self._due["HEARTBEAT"] += 1.0
            self._queue(now, self.mav.heartbeat_encode(
                mavlink2.MAV_TYPE_FLAPPING_WING, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                mavlink2.MAV_STATE_ACTIVE))
        for name, rate in self.rates.items():
            if now < self._due[name]:
                continue
            t = now  # sampled now
            step = 1.0 / rate
            self._due[name] = max(self._due[name] + step * (
                1 + self.rng.uniform(-self.sample_jitter, self.sample_jitter)), now)
            if name == "SERVO_OUTPUT_RAW":
                angle = true_angle(t) + self.rng.gauss(0.0, self.noise)
                pwm = int(round(1500 + math.degrees(angle) / 45.0 * 500))
                channels = [pwm] + [1500] * 15
                self._queue(now, self.mav.servo_output_raw_encode(
                    int((t - self.boot) * 1e6) & 0xFFFFFFFF, 0, *channels),
                    (t, math.radians((pwm - 1500) / 500 * 45.0)))
                continue
            elif name == "ATTITUDE":
                msg = self.mav.attitude_encode(self._boot_ms(t), 0.0, PITCH, 0.0, 0, 0, 0)
            elif name == "VFR_HUD":
                msg = self.mav.vfr_hud_encode(U, U, 0, 50, 100.0, 0.0)
            elif name == "SCALED_IMU":
                msg = self.mav.scaled_imu_encode(self._boot_ms(t), 0, 0, -1000, 0, 0, 0,
                                                 0, 0, 0)
            else:
                msg = self.mav.scaled_pressure_encode(self._boot_ms(t), 1013.25, 0.0, 1500)
            self._queue(now, msg)

    # -- hearing -----------------------------------------------------------------

    def _hear(self, now: float) -> None:
        data = self.transport.receive()
        if data:
            for msg in self.parser.parse_buffer(data) or []:
                if msg.get_type() == "BAD_DATA":  # refused by the signing, or garbage
                    continue
                arrive = now + self.latency_s + self.rng.uniform(0, self.latency_jitter_s)
                self._order += 1
                heapq.heappush(self._inbox, (arrive, self._order, msg))
        while self._inbox and self._inbox[0][0] <= now:
            _, _, msg = heapq.heappop(self._inbox)
            if not self._silent_until:
                self._answer(msg, now)

    def _answer(self, msg, now: float) -> None:
        mtype = msg.get_type()
        self.heard[(msg.get_srcSystem(), mtype)] += 1
        self.messages.append((now, msg))
        if mtype == "HEARTBEAT":
            self.heartbeats_heard += 1
        elif mtype in ("COMMAND_LONG", "REQUEST_DATA_STREAM") and not self.answer_commands:
            pass
        elif mtype == "COMMAND_LONG" and msg.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = IDS.get(int(msg.param1))
            if not self.answer_interval:
                result = mavlink2.MAV_RESULT_UNSUPPORTED
            elif name is None or msg.param2 <= 0:
                result = mavlink2.MAV_RESULT_DENIED
            else:
                result = mavlink2.MAV_RESULT_ACCEPTED
                self.rates[name] = 1e6 / msg.param2
                self.interval_requests.append((now, name, 1e6 / msg.param2))
            # Addressed to the requester, as ArduPilot's are.
            self._queue(now, self.mav.command_ack_encode(msg.command, result, 0, 0,
                                                         msg.get_srcSystem(),
                                                         msg.get_srcComponent()))
        elif mtype == "REQUEST_DATA_STREAM":
            self.data_stream_requests.append((msg.req_stream_id, msg.req_message_rate))
            if msg.req_stream_id == mavlink2.MAV_DATA_STREAM_RC_CHANNELS:
                self.rates["SERVO_OUTPUT_RAW"] = float(msg.req_message_rate)
        elif mtype == "TIMESYNC" and msg.tc1 == 0 and self.answer_timesync:
            self.timesync_answered += 1
            self._queue(now, self.mav.timesync_encode(int((now - self.boot) * 1e9), msg.ts1))
