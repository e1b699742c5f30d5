# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The demo flies a trimmed aircraft (issue 30, item 10): its cruise is the
design module's trim at the demo's airspeed (cycle-mean lift = weight,
thrust = body drag), its climb is the path the faster point's excess thrust
holds, and the estimates of the log it writes say so. The end-to-end run
over ROS is in test_ros_mavlink.py."""

import math

import pytest

from orni_aero.aircraft import (
    body_drag,
    kinematics_from_values,
    model_from_config,
    stroke_from_config,
    weight_n,
)
from orni_aero.config import load_config
from orni_aero.errors import InputError
from orni_aero.nodes.demo import (
    TRIM_TOLERANCE,
    demo_trim,
    distance_from_trim,
    trimmed_demo_flight,
)
from orni_aero.replay.driver import replay
from orni_aero.synthetic.tlog import DEMO_AIRSPEED_M_S, with_stroke, write_tlog

# The demo's own truth aircraft (cli.DEMO_LIFT_FACTOR): the model it trims is
# the configured one; the accelerometer's aircraft lifts more.
CONFIG = ["synthetic.lift_factor=1.3"]


@pytest.fixture(scope="module")
def trimmed(tmp_path_factory):
    cfg = load_config(overrides=CONFIG)
    trim = demo_trim(cfg, DEMO_AIRSPEED_M_S)
    segments = trimmed_demo_flight(cfg, trim)
    log = tmp_path_factory.mktemp("demo") / "demo.tlog"
    flight = write_tlog(str(log), cfg, with_stroke(segments, cfg), flap_rate_hz=200.0)
    return cfg, trim, segments, flight, replay(str(log), cfg)


def test_the_trim_carries_the_weight_against_the_body_drag(trimmed):
    """A fresh cycle of the model at the trim's kinematics (not the
    optimizer's own numbers): L = W and T = D within 2 %."""
    cfg, trim, *_ = trimmed
    assert trim.kinematics["airspeed_m_s"] == DEMO_AIRSPEED_M_S
    result = model_from_config(cfg).cycle(
        kinematics_from_values(trim.kinematics, **stroke_from_config(cfg)),
        cfg.model.n_time_steps)
    assert result.lift / weight_n(cfg) == pytest.approx(1.0, abs=TRIM_TOLERANCE)
    assert result.thrust / body_drag(cfg, DEMO_AIRSPEED_M_S) == pytest.approx(
        1.0, abs=TRIM_TOLERANCE)
    # The twist is the configured aircraft's: the trim chose only what a log carries.
    for key in ("twist_rate_deg_per_m", "twist_phase_deg"):
        assert trim.kinematics[key] == cfg.kinematics[key]


def test_the_estimates_of_the_demo_log_fly_the_cruises_at_trim_and_the_climb_it_holds(
        trimmed):
    cfg, _, segments, flight, result = trimmed
    rows = distance_from_trim(cfg, flight, result.column("time_s"),
                              result.column("lift_mean_n"), result.column("thrust_mean_n"))
    assert [r["segment"] for r in rows] == [s.label for s in segments]
    cruises = [r for r in rows if r["segment"] == "cruise at trim"]
    assert len(cruises) == 2
    for row in cruises:
        assert row["cycle_means"] > 100
        assert row["lift_to_weight"] == pytest.approx(1.0, abs=TRIM_TOLERANCE)
        assert row["thrust_to_drag"] == pytest.approx(1.0, abs=TRIM_TOLERANCE)
    climb = rows[2]
    assert climb["flight_path_deg"] > 1.0  # it climbs
    # The path its thrust holds is the path it flies; its lift carries W*cos(gamma).
    assert climb["supported_path_deg"] == pytest.approx(climb["flight_path_deg"], abs=0.3)
    assert climb["lift_to_weight"] == pytest.approx(
        math.cos(math.radians(climb["flight_path_deg"])), abs=TRIM_TOLERANCE)
    # The frequency step leaves trim (it accelerates the aircraft): the table says so.
    assert rows[1]["lift_to_weight"] > 1.0 + TRIM_TOLERANCE


def test_an_airspeed_without_a_trim_is_refused_with_the_reason():
    # An InputError: `orni-aero demo --airspeed 7` exits 2 with this message
    # (cli.main), before any ROS process starts.
    with pytest.raises(InputError, match=r"does not trim at 7 m/s.*thrust >= body drag.*"
                       r"--airspeed"):
        demo_trim(load_config(overrides=CONFIG), 7.0)


@pytest.mark.parametrize("said", ["unknown", "0.000"])  # this node's; an older one's
def test_an_acquiring_tracker_before_the_first_estimate_is_no_glide_in_the_rows(said):
    """The demo's rows from what came over ROS: a diagnostics array stamped
    before the first estimate, of a tracker still acquiring (as a busy
    machine orders them), gives no frequency, not a glide's 0 (seen once
    under the harshest load); the means' tracked frequency decides."""
    pytest.importorskip("rclpy")
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import WrenchStamped
    from std_msgs.msg import Float64

    from orni_aero.nodes.demo import _as_result

    def stamped(message, t):
        message.header.stamp = Time(sec=100 + int(t), nanosec=int(round(t % 1 * 1e9)))
        return message

    acquiring = DiagnosticStatus(name="aero_node: flap tracker", values=[
        KeyValue(key="state", value="acquiring"), KeyValue(key="frequency [Hz]",
                                                           value=said)])
    data = {topic: [] for topic in ("aero/wind_wrench_mean", "aero/wrench_mean",
                                    "aero/measured_wrench_mean", "aero/power",
                                    "aero/stall_fraction", "aero/power_mean",
                                    "aero/lift_to_weight")}
    data["/diagnostics"] = [stamped(DiagnosticArray(status=[acquiring]), 0.5)]
    data["aero/wind_wrench"] = [stamped(WrenchStamped(), 1.0 + 0.01 * i) for i in range(20)]
    data["aero/wind_wrench_mean"] = [stamped(WrenchStamped(), 1.1)]
    data["aero/flap_frequency"] = [Float64(data=4.0)]
    rows = _as_result(data).rows
    assert all(math.isnan(f) for f in rows["frequency_hz"][:10])  # before the first mean
    assert rows["frequency_hz"][10:] == [4.0] * 10
    assert "gliding" not in rows["tracker"]
