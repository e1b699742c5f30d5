"""Real rclpy between real processes: start the colcon-installed executables
exactly as ``ros2 run`` does, each test on its own ROS_DOMAIN_ID with
discovery limited to localhost, and talk to them from this process."""

from __future__ import annotations

import itertools
import math
import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ROOT / "config" / "ornithopter.yaml"
_domains = itertools.count()


def installed(name: str) -> Path:
    from ament_index_python.packages import get_package_prefix
    return Path(get_package_prefix("orni_aero")) / "lib" / "orni_aero" / name


def next_domain() -> int:
    # 1..100, spread by process id so that parallel runs rarely meet.
    return 1 + (os.getpid() * 7 + next(_domains)) % 100


class NodeProcess:
    """One installed executable, its output kept in a file for failures."""

    def __init__(self, name: str, domain: int, args: list[str] = ()):
        self.log = tempfile.NamedTemporaryFile("w+", prefix=f"{name}-", suffix=".log",
                                               delete=False)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
        self.process = subprocess.Popen(
            [str(installed(name)), "--ros-args", "--params-file", str(PARAMS), *args],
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

    def collect(self, msg_type, topic: str) -> list:
        """Keep (receive time, message) of a reliable output topic."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        store = self.received.setdefault(topic, [])
        self.node.create_subscription(
            msg_type, topic, lambda msg: store.append((time.monotonic(), msg)),
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        return store

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, end - time.monotonic())))

    def wait_for(self, predicate, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return
            self.executor.spin_once(timeout_sec=0.02)
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def close(self) -> None:
        import rclpy
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def proc_stat(path) -> list[str]:
    """The fields of a /proc/PID[/task/TID]/stat file after the command name
    (proc(5): the first is field 3, state), so field N is at index N - 3."""
    return Path(path, "stat").read_text().rsplit(")", 1)[1].split()


def stamp(t: float):
    from builtin_interfaces.msg import Time
    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=int((t - sec) * 1e9))


@pytest.fixture
def domain():
    return next_domain()
