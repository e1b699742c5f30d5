# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The air data topics (issue 37, item 5's broken row): FluidPressure on
`air_pressure` and Temperature on `air_temperature`, published by a real
rclpy peer to the installed aero_node, in both input modes, change the
density and so the cycle-mean lift by rho/rho0 (before: a KeyError in the
CDR reader, the samples dropped, the lift unchanged)."""

import time

import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from helpers import F, Flight, NodeProcess, RosPeer, connect, peer_now, stamp  # noqa: E402
from sensor_msgs.msg import FluidPressure, Temperature  # noqa: E402

from orni_aero.config import load_config  # noqa: E402
from orni_aero.timing import stamp_seconds  # noqa: E402

PRESSURE_PA, TEMPERATURE_C = 80_000.0, 35.0
#: The gas constant of dry air [J/(kg K)], as the estimator's density law.
R_AIR = 287.05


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
        flight.fly(4.0)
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
            flight.fly(0.1)
        before = [m.wrench.force.z for t, m in means
                  if stamp_seconds(m.header.stamp.sec, m.header.stamp.nanosec) < first_air]
        after = means_after()
    finally:
        peer.close()
        node.stop()
    assert "KeyError" not in node.output(), node.output()
    rho = PRESSURE_PA / (R_AIR * (TEMPERATURE_C + 273.15))
    expected = rho / load_config().air.density_kg_m3
    assert len(before) >= 20 and len(after) >= 30, (len(before), len(after))
    before = before[-20:]
    ratio = (sum(after) / len(after)) / (sum(before) / len(before))
    assert expected == pytest.approx(0.738, abs=0.002)
    assert ratio == pytest.approx(expected, rel=0.03), (ratio, expected)
