# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Real rclpy between real processes: start the colcon-installed executables
exactly as ``ros2 run`` does, each test on its own ROS_DOMAIN_ID with
discovery limited to localhost, and talk to them from this process. Shared
by the ROS tests (their fixtures are in conftest.py) and the latency
benchmark."""

from __future__ import annotations

import gc
import itertools
import math
import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped
from sensor_msgs.msg import Imu, JointState

from orni_aero.aero.model import KinematicState
from orni_aero.timing import seconds_stamp, stamp_seconds

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ROOT / "config" / "ornithopter.yaml"
_domains = itertools.count()
#: The started executables' output, for failures; gone when the suite ends.
_LOGS = tempfile.TemporaryDirectory(prefix="orni_aero-test-logs-")
#: The one timeout every spin_once of the harness passes. rclpy's executor
#: keeps its iterator over the ready callbacks only while spin_once is called
#: with the same arguments; a new timeout starts a new wait from the first
#: subscription, so varying timeouts serve the first ready one and starve the
#: rest (issue 37, item 8).
SPIN_TIMEOUT_S = 0.002


def installed(name: str) -> Path:
    from ament_index_python.packages import get_package_prefix
    return Path(get_package_prefix("orni_aero")) / "lib" / "orni_aero" / name


def next_domain() -> int:
    """A domain no other test of this run is on, within ROS's portable range
    (0-101: above it Fast DDS's ports may meet the ephemeral ones, and the
    demo refuses them). Under pytest-xdist each of the first three workers
    (gw0, gw1, gw2) has its own band of 33 domains, so parallel tests never
    meet; within a band, the process id spreads concurrent runs."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    band = int(worker[2:]) % 3 if worker[2:].isdigit() else 0
    return 1 + band * 33 + (os.getpid() * 7 + next(_domains)) % 33


class NodeProcess:
    """One installed executable, its output kept in a file for failures."""

    def __init__(self, name: str, domain: int, args: list[str] = (), *,
                 build: Path | None = None):
        """``build``: another checkout's root, built with colcon (a benchmark's
        base): its executable, its package and its parameters file."""
        self.log = tempfile.NamedTemporaryFile("w+", prefix=f"{name}-", suffix=".log",
                                               dir=_LOGS.name, delete=False)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
        executable, params = installed(name), PARAMS
        if build is not None:
            prefix = build / "install" / "orni_aero"
            executable = prefix / "lib" / "orni_aero" / name
            params = build / PARAMS.relative_to(ROOT)
            site = next((prefix / "lib").glob("python3*/site-packages"))
            env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")])
        self.process = subprocess.Popen(
            [str(executable), "--ros-args", "--params-file", str(params), *args],
            stdout=self.log, stderr=subprocess.STDOUT, env=env)

    def alive(self) -> bool:
        return self.process.poll() is None

    def output(self) -> str:
        self.log.flush()
        return Path(self.log.name).read_text()

    def stop(self) -> int:
        if self.alive():
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(5)
        return self.process.returncode


class RosPeer:
    """A node in this process, on its own rclpy context."""

    def __init__(self, domain: int, use_sim_time: bool = False):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        # What this process holds by now (every module a suite imported:
        # rclpy, pymavlink's dialects, scipy, Dask) out of the collector's
        # full passes, which would otherwise grow with the suite and stall
        # this peer's spinning past the sensor-data queues' depth.
        gc.freeze()
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("orni_aero_test", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list] = {}

    def publisher(self, msg_type, topic: str, sensor: bool = True):
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        qos = qos_profile_sensor_data if sensor else QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE)
        return self.node.create_publisher(msg_type, topic, qos)

    @staticmethod
    def sensor_data_kept():
        """The QoS of a subscriber to a sensor-data topic (best effort, as its
        publisher) that keeps every message it gets: sensor data's depth of
        5 drops samples while a busy machine's executor lags."""
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        return QoSProfile(history=HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.BEST_EFFORT)

    def collect(self, msg_type, topic: str) -> list:
        """Keep (receive time, message) of every message of a reliable output
        topic."""
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        store = self.received.setdefault(topic, [])
        # Keep all: on a busy machine this process's executor lags the node's
        # 200 Hz outputs by a burst at times, and a test needs every message.
        self.node.create_subscription(
            msg_type, topic, lambda msg: store.append((time.monotonic(), msg)),
            QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE))
        return store

    def spin_once(self) -> None:
        """Serve one ready callback (or wait SPIN_TIMEOUT_S for one), fairly."""
        self.executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin_once()

    def wait_for(self, predicate, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return
            self.spin_once()
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def close(self) -> None:
        import rclpy
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def proc_stat(path) -> list[str]:
    """The fields of a /proc/PID[/task/TID]/stat file after the command name
    (proc(5): the first is field 3, state), so field N is at index N - 3."""
    return Path(path, "stat").read_text().rsplit(")", 1)[1].split()


def stamp(t: float) -> Time:
    sec, nanosec = seconds_stamp(t)
    return Time(sec=sec, nanosec=nanosec)


def seconds_of(header) -> float:
    return stamp_seconds(header.stamp.sec, header.stamp.nanosec)


def peer_now(peer: RosPeer) -> float:
    return stamp_seconds(*peer.node.get_clock().now().seconds_nanoseconds())


F, A, U, PITCH = 4.0, math.radians(30.0), 7.0, math.radians(4.0)
OMEGA = 2 * math.pi * F


class Flight:
    """Publishes flap angle, airspeed and imu at 200 Hz with known kinematics."""

    def __init__(self, peer: RosPeer, flight_path: float = 0.0, accelerometer=None):
        """``flight_path`` gamma [rad]: the imu's pitch is PITCH + gamma and a
        ``velocity`` topic gives the climb rate; ``accelerometer(state)``
        gives the specific force (x, z) [m/s^2] at a true kinematic state,
        sent in the imu's linear_acceleration (else marked not given)."""
        self.peer = peer
        self.flap = peer.publisher(JointState, "flap_state")
        self.airspeed = peer.publisher(TwistStamped, "airspeed")
        self.imu = peer.publisher(Imu, "imu")
        self.velocity = peer.publisher(TwistStamped, "velocity") if flight_path else None
        self.flight_path = flight_path
        self.accelerometer = accelerometer
        self.t0 = None
        self.last_sent = None  # the time of the latest sample sent
        self.sent = 0  # flap samples sent
        self.sent_stamps: list[tuple[int, int]] = []  # their stamps, in order

    def true_angle(self, t: float) -> float:
        return A * math.sin(OMEGA * (t - self.t0) + 0.4)

    def true_state(self, t: float) -> KinematicState:
        phase = OMEGA * (t - self.t0) + 0.4
        twist, th0 = phase + math.pi / 2, math.radians(33.0)
        return KinematicState(A * math.sin(phase), A * OMEGA * math.cos(phase),
                              -A * OMEGA**2 * math.sin(phase), th0 * math.sin(twist),
                              th0 * OMEGA * math.cos(twist),
                              -th0 * OMEGA**2 * math.sin(twist), U, PITCH, F)

    def send(self, t: float, angle: float | None = None, airspeed: float = U,
             stamp_time: float | None = None, air_data: bool = True) -> None:
        """One flap sample, and (when ``air_data``) airspeed and imu samples."""
        s = stamp(t if stamp_time is None else stamp_time)
        self.sent_stamps.append((s.sec, s.nanosec))
        msg = JointState(name=["flap"],
                         position=[self.true_angle(t) if angle is None else angle])
        msg.header.stamp = s
        self.flap.publish(msg)
        if not air_data:
            return
        speed = TwistStamped()
        speed.header.stamp = s
        speed.twist.linear.x = airspeed
        self.airspeed.publish(speed)
        imu = Imu()
        imu.header.stamp = s
        # Nose up by the pitch: a rotation of minus it about +y (REP 103).
        pitch = PITCH + self.flight_path
        imu.orientation.y, imu.orientation.w = math.sin(-pitch / 2), math.cos(-pitch / 2)
        if self.accelerometer is None:
            imu.linear_acceleration_covariance[0] = -1.0  # not given
        else:
            x, z = self.accelerometer(self.true_state(t))
            imu.linear_acceleration.x, imu.linear_acceleration.z = x, z
        self.imu.publish(imu)
        if self.velocity is not None:
            climb = TwistStamped()
            climb.header.stamp = s
            climb.twist.linear.z = airspeed * math.sin(self.flight_path)
            self.velocity.publish(climb)

    def fly(self, seconds: float, rate: float = 200.0, clock=None, air_every: int = 1,
            until=None, **kwargs) -> None:
        """Publish in real time, stamped with the peer's clock (or ``clock``);
        airspeed and imu with every ``air_every``-th flap sample; at most
        ``seconds``, and where ``until()`` (asked every 50 samples) holds
        sooner, no longer: one flight, without the collector's pass that a
        second call would let in between."""
        now = clock or (lambda: peer_now(self.peer))
        if self.t0 is None:
            self.t0 = now()
        end = time.monotonic() + seconds
        next_send = time.monotonic()
        count = 0
        # No collector pass while flying: late in a whole suite this process
        # holds hundreds of thousands of objects, and one full pass stalls the
        # flap publisher past tracker.max_gap_s: a gap of the test's, which the
        # node rightly reads as a lost lock (seen in a fresh clone's CI).
        collecting = gc.isenabled()
        gc.disable()
        try:
            while time.monotonic() < end:
                if until is not None and count % 50 == 0 and until():
                    break
                self.last_sent = now()
                self.send(self.last_sent, air_data=count % air_every == 0, **kwargs)
                count += 1
                self.sent += 1
                next_send += 1.0 / rate
                while time.monotonic() < next_send:
                    self.peer.spin_once()
        finally:
            if collecting:
                gc.enable()


def connect(peer: RosPeer, flight: Flight, outputs: list[str]) -> None:
    def connected():
        return (flight.flap.get_subscription_count() > 0
                and all(peer.node.count_publishers(topic) > 0 for topic in outputs))
    peer.wait_for(connected, 20.0, "aero_node to connect")


class LiveAeroNode:
    """An installed aero_node on its own domain and a peer that flies it and
    collects what it publishes."""

    def __init__(self, domain: int):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from std_msgs.msg import Float64

        self.node = NodeProcess("aero_node", domain)
        self.peer = RosPeer(domain)
        self.flight = Flight(self.peer)
        self.wrench = self.peer.collect(WrenchStamped, "aero/wrench")
        self.mean = self.peer.collect(WrenchStamped, "aero/wrench_mean")
        self.power = self.peer.collect(Float64, "aero/power")
        self.diagnostics = self.peer.collect(DiagnosticArray, "/diagnostics")
        connect(self.peer, self.flight, ["aero/wrench", "/diagnostics"])

    def fly_until_estimating(self, timeout: float = 8.0) -> None:
        """Good samples until most of the last half second's gave estimates
        (after a restart the tracker needs a cycle or two to lock again). Of
        the samples sent, not of a rate: under the harshest load this
        process sends fewer than 200 a second."""
        end = time.monotonic() + timeout
        windows = []
        while time.monotonic() < end:
            sent = self.flight.sent
            got = self.outputs_during(self.flight.fly, 0.5)
            windows.append((self.flight.sent - sent, len(got)))
            if len(got) > 0.6 * windows[-1][0] > 0:
                return
        raise AssertionError(f"aero_node gave no estimates again (sent, estimated each "
                             f"half second: {windows}):\n" + self.node.output())

    def outputs_during(self, action, seconds: float, **kwargs) -> list:
        """The instantaneous wrenches that came of ``action(seconds, ...)``."""
        self.peer.spin(0.05)  # the estimates of earlier samples still in flight
        before = len(self.wrench)
        action(seconds, **kwargs)
        self.peer.spin(0.05)
        return self.wrench[before:]

    def estimates_of(self, action, seconds: float, **kwargs) -> list:
        """The instantaneous wrenches of the samples ``action(seconds, ...)``
        sent, paired by stamp: on a busy machine estimates of earlier samples
        still arrive meanwhile, and are none of them."""
        earlier = set(self.flight.sent_stamps)
        first = len(self.flight.sent_stamps)
        got = self.outputs_during(action, seconds, **kwargs)
        sent = set(self.flight.sent_stamps[first:]) - earlier
        return [(t, m) for t, m in got if (m.header.stamp.sec, m.header.stamp.nanosec) in sent]

    def status(self, name: str):
        """The named status of the next diagnostics array."""
        self.peer.wait_for(lambda: len(self.diagnostics) > 0, 3, "diagnostics")
        n = len(self.diagnostics)
        self.peer.wait_for(lambda: len(self.diagnostics) > n, 3, "fresh diagnostics")
        return {s.name: s for s in self.diagnostics[-1][1].status}[name]

    def values(self, name: str) -> dict[str, str]:
        return {kv.key: kv.value for kv in self.status(name).values}

    def close(self) -> None:
        self.peer.close()
        self.node.stop()


def fly_on_fake_autopilot(domain: int, node_args: list[str], seconds: float,
                          quiet_after: float | None = None, collect=(), **fake) -> tuple:
    """aero_node on a live udpin link to a fake autopilot (test/
    fake_autopilot.py, ``fake`` its arguments) for ``seconds``, its flap
    servo quiet after ``quiet_after`` s; ``collect``: (type, topic) kept.
    Returns (the fake autopilot, {topic: [(time, message)]}, the wall time
    the servo went quiet or None, the node's output)."""
    import socket

    from fake_autopilot import FakeAutopilot, UdpTransport

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    node = NodeProcess("aero_node", domain, ["-p", f"mavlink.url:=udpin:127.0.0.1:{port}",
                                             *node_args])
    peer = RosPeer(domain)
    autopilot, quiet_at = None, None
    try:
        got = {topic: peer.collect(msg_type, topic) for msg_type, topic in collect}
        peer.wait_for(lambda: peer.node.count_publishers("aero/wind_wrench") > 0, 20,
                      "aero_node")
        autopilot = FakeAutopilot(UdpTransport(port), **fake).start()
        if quiet_after is None:
            peer.spin(seconds)
        else:
            peer.spin(quiet_after)
            autopilot.rates["SERVO_OUTPUT_RAW"] = 1e-4  # the flap servo goes quiet
            quiet_at = time.time()
            peer.spin(seconds - quiet_after)
    finally:
        if autopilot is not None:
            autopilot.stop()
        peer.close()
        node.stop()
    return autopilot, got, quiet_at, node.output()
