# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Issue 37, item 5, the ROS side: every input topic of the inputs table,
published by a real rclpy peer to the installed aero_node in both input
modes (the input thread and the executor), reaches the estimator with its
value and changes what it should. The air data topics were the broken row:
FluidPressure on `air_pressure` and Temperature on `air_temperature` change
the density and so the cycle-mean lift by rho/rho0 (before: a KeyError in
the CDR reader, the samples dropped, the lift unchanged). The logs' and
bags' carriers are test_input_carriers.py's."""

import math
import statistics
import time

import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from helpers import (  # noqa: E402
    PITCH,
    F,
    Flight,
    NodeProcess,
    RosPeer,
    U,
    connect,
    peer_now,
    stamp,
)
from sensor_msgs.msg import BatteryState, FluidPressure, JointState, Temperature  # noqa: E402

from orni_aero.config import load_config  # noqa: E402
from orni_aero.onboard.inputs import INPUTS  # noqa: E402
from orni_aero.timing import stamp_seconds  # noqa: E402

PRESSURE_PA, TEMPERATURE_C = 80_000.0, 35.0
#: The gas constant of dry air [J/(kg K)], as the estimator's density law.
R_AIR = 287.05
#: The flap rate the density test flies at [Hz].
RATE_HZ = 100.0


@pytest.mark.parametrize("input_thread", ["true", "false"])
def test_air_data_on_its_topics_changes_the_density_and_the_lift(domain, input_thread):
    node = NodeProcess("aero_node", domain, ["-p", f"inputs.input_thread:={input_thread}"])
    peer = RosPeer(domain)
    try:
        flight = Flight(peer)
        means = peer.collect(WrenchStamped, "aero/wrench_mean")
        pressure = peer.publisher(FluidPressure, "air_pressure")
        temperature = peer.publisher(Temperature, "air_temperature")
        connect(peer, flight, ["aero/wrench_mean"])
        peer.wait_for(lambda: pressure.get_subscription_count() > 0
                      and temperature.get_subscription_count() > 0, 20, "air data inputs")
        # Flap samples at 100 Hz (25 a cycle, the tracker's needs twice over):
        # at 200 Hz, under the harshest load, the executor mode's one thread
        # fell behind the flap, airspeed and imu topics (600 messages a
        # second) and its tracker locked only once the air data's pauses
        # came. What is tested is the density, not the node's throughput.
        flight.fly(4.0, rate=RATE_HZ)
        # Ten cycle means of the standard air (steady flight: they are
        # equal), however slowly a busy machine lets the node lock and
        # estimate (its executor mode under the harshest load: 11 in 22 s).
        def standard_means() -> int:  # by stamp: those of the flight so far
            now = peer_now(peer)
            return sum(stamp_seconds(m.header.stamp.sec, m.header.stamp.nanosec) < now
                       for _, m in means)

        flight.fly(30.0, rate=RATE_HZ, until=lambda: standard_means() >= 10 + 2)
        # Paired by stamp, not by arrival: the node may lag the peer on a
        # busy machine, and a cycle mean spans the cycle before its stamp.
        first_air = peer_now(peer)
        settled = first_air + 2.0 / F

        def means_after():
            return [m.wrench.force.z for t, m in means
                    if stamp_seconds(m.header.stamp.sec, m.header.stamp.nanosec) > settled]

        end = time.monotonic() + 20.0
        while time.monotonic() < end and len(means_after()) < 30:
            now = time.time()  # air data at 10 Hz beside the flight
            p, c = FluidPressure(), Temperature()
            p.header.stamp = c.header.stamp = stamp(now)
            p.fluid_pressure, c.temperature = PRESSURE_PA, TEMPERATURE_C
            pressure.publish(p)
            temperature.publish(c)
            flight.fly(0.1, rate=RATE_HZ)
        before = [m.wrench.force.z for t, m in means
                  if stamp_seconds(m.header.stamp.sec, m.header.stamp.nanosec) < first_air]
        after = means_after()
    finally:
        peer.close()
        node.stop()
    assert "KeyError" not in node.output(), node.output()
    rho = PRESSURE_PA / (R_AIR * (TEMPERATURE_C + 273.15))
    expected = rho / load_config().air.density_kg_m3
    assert len(before) >= 10 and len(after) >= 30, (len(before), len(after))
    # Medians: on a busy machine the air data, published at 10 Hz from this
    # process, may go stale for a moment, and a mean of those moments is of
    # the configured density (rightly: a WARN says so).
    ratio = statistics.median(after) / statistics.median(before[-20:])
    assert expected == pytest.approx(0.738, abs=0.002)
    assert ratio == pytest.approx(expected, rel=0.03), (ratio, expected)


#: What each input topic carries here, and the inputs status's "latest"
#: value it must become (the status's words, from the table's ``kept``).
GAMMA, ACCEL_X, ACCEL_Z, SIDESLIP_DEG = 0.05, 0.5, 9.0, 12.0


@pytest.mark.parametrize("input_thread", ["true", "false"])
def test_every_input_topic_reaches_the_estimator(domain, input_thread):
    """flap_state, airspeed, velocity, imu (attitude and accelerometer),
    air_pressure, air_temperature, battery, sideslip: each value as the
    estimator holds it (the inputs status), and what each changes: the pitch
    and the flight path from the imu and the climb rate, the density from the
    air data, the envelope from the sideslip."""
    node = NodeProcess("aero_node", domain, ["-p", f"inputs.input_thread:={input_thread}"])
    peer = RosPeer(domain)
    try:
        flight = Flight(peer, flight_path=GAMMA, accelerometer=lambda state: (ACCEL_X, ACCEL_Z))
        diagnostics = peer.collect(DiagnosticArray, "/diagnostics")
        pressure = peer.publisher(FluidPressure, "air_pressure")
        temperature = peer.publisher(Temperature, "air_temperature")
        battery = peer.publisher(BatteryState, "battery")
        vane = peer.publisher(JointState, "sideslip")
        connect(peer, flight, ["/diagnostics"])
        peer.wait_for(lambda: all(p.get_subscription_count() > 0
                                  for p in (pressure, temperature, battery, vane)), 20,
                      "the inputs")

        def status_of(name: str):
            for _, array in reversed(diagnostics):
                for status in array.status:
                    if status.name == f"aero_node: {name}":
                        return status
            return None

        def latest() -> dict[str, str]:
            status = status_of("inputs")
            return {} if status is None else {kv.key: kv.value for kv in status.values}

        end = time.monotonic() + 30.0
        while time.monotonic() < end:
            p, c, b = FluidPressure(), Temperature(), BatteryState()
            v = JointState(name=["sideslip"], position=[math.radians(SIDESLIP_DEG)])
            p.header.stamp = c.header.stamp = b.header.stamp = v.header.stamp = stamp(
                peer_now(peer))
            p.fluid_pressure, c.temperature = PRESSURE_PA, TEMPERATURE_C
            b.voltage, b.current = 12.0, -5.0  # discharging: negative (sensor_msgs)
            for publisher, msg in ((pressure, p), (temperature, c), (battery, b), (vane, v)):
                publisher.publish(msg)
            flight.fly(0.1)
            values, envelope = latest(), status_of("flight envelope")
            if all(f"latest {i.kept}" in values for i in INPUTS) \
                    and values.get("density source") == "air data" \
                    and envelope is not None and "sideslip" in envelope.message:
                break
        values, envelope = latest(), status_of("flight envelope")
    finally:
        peer.close()
        node.stop()
    assert "Traceback" not in node.output(), node.output()
    numbers = {key[len("latest "):]: [float(v) for v in value.split(", ")]
               for key, value in values.items() if key.startswith("latest ")}
    assert set(numbers) == {i.kept for i in INPUTS}, values
    assert abs(numbers["flap angle [rad]"][0]) <= math.radians(30.0) + 1e-6
    assert numbers["airspeed [m/s]"] == pytest.approx([U])
    assert numbers["pitch [rad]"] == pytest.approx([PITCH + GAMMA], abs=1e-5)
    assert numbers["climb rate [m/s]"] == pytest.approx([U * math.sin(GAMMA)], abs=1e-5)
    assert numbers["specific force x, y, z [m/s^2]"] == pytest.approx(
        [ACCEL_X, 0.0, ACCEL_Z], abs=1e-5)
    assert numbers["static pressure [Pa]"] == pytest.approx([PRESSURE_PA])
    assert numbers["air temperature [degC]"] == pytest.approx([TEMPERATURE_C])
    assert numbers["battery voltage [V], current [A]"] == pytest.approx([12.0, 5.0])
    assert numbers["sideslip [rad]"] == pytest.approx([math.radians(SIDESLIP_DEG)], rel=1e-5)
    # What they change: the estimator's sources of pitch, flight path, density.
    assert values["body pitch source"] == "imu", values
    assert values["flight path source"] == "climb rate", values
    assert values["density source"] == "air data", values
    # The sideslip, 12 deg, beyond diagnostics.max_sideslip_deg (10): a WARN.
    assert "sideslip 12 deg beyond 10 deg" in envelope.message, envelope.message
    assert envelope.level == b"\x01"
