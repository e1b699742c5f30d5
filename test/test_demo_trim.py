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
