# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The aircraft that flies (issue: real flight): the angle of attack from
attitude and flight path, forces in the frames they name, the accelerometer
as a check, and the calibration from it; through the estimator, MAVLink
bytes and `orni-aero replay`."""

import json
import math

import numpy as np
import pytest
from common import feed_flight, run_cli

from orni_aero.aero.frames import body_drag_force, body_force, flight_path_angle, wind_force
from orni_aero.aero.model import STANDARD_GRAVITY, CycleKinematics
from orni_aero.aircraft import kinematics_from_config, model_from_config
from orni_aero.config import load_config
from orni_aero.onboard.calibration import CycleAverage
from orni_aero.onboard.diagnostics import estimator_statuses
from orni_aero.onboard.estimator import AeroEstimator, Estimate
from orni_aero.onboard.events import ACCEL, CLIMB
from orni_aero.replay.driver import replay
from orni_aero.sources.mavlink import MavlinkSource
from orni_aero.synthetic.flight import Segment, synthesize
from orni_aero.synthetic.tlog import write_tlog


def model_at(cfg, angle_of_attack_deg, frequency=4.0, airspeed=7.0):
    """The model's cycle at Table 3's kinematics and this angle of attack."""
    return model_from_config(cfg).cycle(CycleKinematics(
        frequency, airspeed, math.radians(30), math.radians(33),
        math.radians(angle_of_attack_deg), math.radians(90)), 100)


# --- frames, closed forms ----------------------------------------------------------


def test_body_axes_are_the_wind_axes_rotated_by_the_angle_of_attack():
    """The issue's figure: at 4 deg, T = 0.015 N and L = 0.25 N give a body-x
    force of T cos a + L sin a = 0.032 N, twice the thrust."""
    a = math.radians(4.0)
    x, z = body_force(0.015, 0.25, a)
    assert x == pytest.approx(0.015 * math.cos(a) + 0.25 * math.sin(a), rel=1e-15)
    assert x == pytest.approx(0.0324, abs=5e-5)
    assert z == pytest.approx(0.25 * math.cos(a) - 0.015 * math.sin(a), rel=1e-15)
    assert wind_force(x, z, a) == pytest.approx((0.015, 0.25), rel=1e-14)
    # The magnitude is the frame's business alone.
    assert math.hypot(x, z) == pytest.approx(math.hypot(0.015, 0.25), rel=1e-15)
    # Body drag acts against the flight path: in wind axes it is -D along x.
    assert wind_force(*body_drag_force(30.0, 5e-4, a), a) == pytest.approx((-0.015, 0.0),
                                                                            abs=1e-15)


def test_flight_path_angle_from_climb_rate():
    assert flight_path_angle(7.0 * math.sin(math.radians(8)), 7.0) == pytest.approx(
        math.radians(8), rel=1e-12)
    assert flight_path_angle(-1.0, 7.0) == pytest.approx(-math.asin(1 / 7), rel=1e-12)
    assert flight_path_angle(20.0, 7.0) == pytest.approx(math.pi / 2)  # no more than vertical


def test_cycle_average_of_irregular_samples_is_the_mean_over_one_period():
    """A constant plus harmonics of the period, sampled irregularly at about
    12 samples a period: the trapezoidal mean over exactly one period gives
    the constant (to the trapezoids' error)."""
    rng = np.random.default_rng(1)
    period, average = 0.25, CycleAverage()
    t = np.cumsum(0.02 * (1 + 0.05 * rng.uniform(-1, 1, 200)))
    for ti in t:
        w = 2 * math.pi * ti / period
        average.add(ti, (0.3 + 0.4 * math.sin(w) + 0.1 * math.cos(2 * w), -2.0))
    mean = average.mean(period)
    assert mean[0] == pytest.approx(0.3, abs=0.01) and mean[1] == pytest.approx(-2.0)
    assert average.mean(100.0) is None  # not that much history


# --- the estimator ---------------------------------------------------------------------


def fly(cfg, segments, accelerometer=True, climb=True, lift_factor=1.0, drag_area=5e-4,
        seed=3):
    """An estimator fed a synthetic flight as an autopilot reports it:
    attitude pitch (theta_a + gamma), climb rate, and the accelerometer of a
    truth aircraft at every 4th flap sample."""
    from orni_aero.synthetic.flight import specific_force
    flight = synthesize(segments, seed=seed)
    estimator = AeroEstimator(cfg)
    imu = {}
    if accelerometer:
        k = kinematics_from_config(cfg)
        times, xs, zs = specific_force(flight, model_from_config(cfg),
                                       k.twist_gradient_amplitude, k.twist_phase,
                                       cfg.mass.weight_kg, lift_factor, drag_area, every=4)
        imu = {float(t): (x, z) for t, x, z in zip(times, xs, zs, strict=True)}
    out = feed_flight(estimator, flight, pitch=flight.attitude_pitch,
                      climb=flight.climb_rate if climb else None, accel=imu)
    return estimator, flight, out


def late(out, after_s):
    return [e for e in out if isinstance(e, Estimate) and e.time > after_s]


@pytest.mark.parametrize("gamma_deg", [8.0, -6.0, 0.0])
def test_climbs_and_descents_give_the_lift_of_the_true_angle_of_attack(gamma_deg):
    """Attitude pitch 12 deg in an 8 deg climb is 4 deg of angle of attack;
    the same in a 6 deg descent at a pitch of -2 deg."""
    cfg = load_config()
    _, _, out = fly(cfg, [Segment(6.0, (4.0, 4.0), (7.0, 7.0), body_pitch_deg=4.0,
                                  flight_path_deg=gamma_deg)])
    truth = model_at(cfg, 4.0)
    scale = max(abs(truth.thrust), 0.02 * truth.lift)
    estimates = late(out, 2.0)
    assert len(estimates) > 700
    for e in estimates:
        assert math.degrees(e.angle_of_attack) == pytest.approx(4.0, abs=1e-4)
        assert math.degrees(e.flight_path) == pytest.approx(gamma_deg, abs=1e-4)
        assert e.mean_forces.lift == pytest.approx(truth.lift, rel=0.03)
        assert abs(e.mean_forces.thrust - truth.thrust) < 0.1 * scale
        assert (e.mean_forces.body_x, e.mean_forces.body_z) == pytest.approx(
            body_force(e.mean_forces.thrust, e.mean_forces.lift, e.angle_of_attack), abs=1e-15)


def test_without_a_climb_rate_level_flight_is_assumed_and_said():
    cfg = load_config()
    estimator, flight, out = fly(cfg, [Segment(4.0, (4.0, 4.0), (7.0, 7.0),
                                               body_pitch_deg=4.0, flight_path_deg=8.0)],
                                 climb=False)
    e = late(out, 2.0)[-1]
    assert math.degrees(e.angle_of_attack) == pytest.approx(12.0, abs=1e-4)  # the pitch
    name, level, message, values = estimator_statuses(estimator.snapshot(flight.time[-1]))[0]
    assert "level flight assumed" in message and level == 0
    assert values["flight path source"] == "level flight assumed"


def test_the_accelerometer_checks_the_model_and_calibrates_it():
    """A truth aircraft with 1.3 x the model's lift and 8 cm^2 of body drag:
    after 10 s of steady flight the calibration finds both; the status
    `model vs accelerometer` warns about the 30 % of lift the model misses."""
    cfg = load_config()
    estimator, flight, out = fly(cfg, [Segment(10.0, (4.0, 4.0), (7.0, 7.0),
                                               body_pitch_deg=4.0, flight_path_deg=3.0)],
                                 lift_factor=1.3, drag_area=8e-4)
    state = estimator.calibration.state
    assert state.lift_factor == pytest.approx(1.30, abs=0.03)
    assert state.drag_area_m2 == pytest.approx(8e-4, abs=1.5e-4)
    assert state.cycles > 30
    statuses = {name: (level, message, values) for name, level, message, values
                in estimator_statuses(estimator.snapshot(flight.time[-1]))}
    level, message, values = statuses["model vs accelerometer"]
    assert level == 1 and "differ by" in message
    # The residual is the lift the model misses, 0.3 L cos a, in body z.
    e = late(out, 8.0)[-1]
    missing = 0.3 * e.mean_forces.lift * math.cos(e.angle_of_attack)
    assert float(values["residual [N]"]) == pytest.approx(missing, rel=0.1)
    calibration = statuses["calibration"]
    assert calibration[0] == 0 and calibration[2]["cycles"] == str(state.cycles)
    assert float(calibration[2]["lift factor"]) == pytest.approx(state.lift_factor, abs=1e-3)


def test_model_and_accelerometer_agree_on_the_models_own_aircraft():
    cfg = load_config()
    estimator, flight, _ = fly(cfg, [Segment(6.0, (4.0, 4.0), (7.0, 7.0),
                                              body_pitch_deg=4.0)])
    statuses = {name: (level, message, values) for name, level, message, values
                in estimator_statuses(estimator.snapshot(flight.time[-1]))}
    level, _, values = statuses["model vs accelerometer"]
    assert level == 0 and float(values["residual [% of weight]"]) < 3.0
    assert estimator.calibration.state.lift_factor == pytest.approx(1.0, abs=0.03)


def test_applied_calibration_makes_the_published_lift_the_measured_one():
    cfg = load_config(overrides=["calibration.apply=true"])
    _, _, out = fly(cfg, [Segment(10.0, (4.0, 4.0), (7.0, 7.0), body_pitch_deg=4.0)],
                    lift_factor=1.3, drag_area=8e-4)
    for e in late(out, 8.0):
        measured_lift = wind_force(*e.measured_mean, e.angle_of_attack)[1]
        assert e.mean_forces.lift == pytest.approx(measured_lift, rel=0.03)
        assert e.lift_scale == e.calibration.lift_factor
        assert e.mean_forces.lift == pytest.approx(e.lift_scale * e.cycle.lift, rel=1e-12)


def test_accelerometer_cycles_count_only_while_locked_and_fresh():
    """A glide (no lock on flapping) gives no measured mean and no
    calibration cycle."""
    cfg = load_config()
    estimator, _, out = fly(cfg, [Segment(4.0, (0.0, 0.0), (7.0, 7.0), body_pitch_deg=4.0)])
    assert estimator.calibration.state.cycles == 0
    assert all(e.measured_mean is None for e in out if isinstance(e, Estimate))


# --- MAVLink and replay -----------------------------------------------------------------


def test_climb_rate_and_specific_force_from_mavlink_messages(tmp_path):
    """Real pymavlink bytes: VFR_HUD.climb is used over LOCAL_POSITION_NED
    and GLOBAL_POSITION_INT (down positive, cm/s); SCALED_IMU (mG, FRD) over
    HIGHRES_IMU (m/s^2, FRD); both turned to climb up and REP 103's FLU."""
    import struct

    from pymavlink.dialects.v20 import ardupilotmega as mavlink2
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    messages = [
        mav.heartbeat_encode(mavlink2.MAV_TYPE_FLAPPING_WING, 3, 0, 0, 4),
        mav.global_position_int_encode(0, 0, 0, 0, 0, 0, 0, -150, 0),   # 1.5 m/s up
        mav.local_position_ned_encode(0, 0, 0, 0, 0, 0, -1.2),          # 1.2 m/s up
        mav.highres_imu_encode(0, 0.5, -0.25, -9.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0),
        mav.scaled_imu_encode(0, 100, -50, -1000, 0, 0, 0, 0, 0, 0),
        mav.vfr_hud_encode(7.0, 7.0, 0, 50, 100.0, 0.9),
        mav.global_position_int_encode(0, 0, 0, 0, 0, 0, 0, -150, 0),   # now ignored
        mav.highres_imu_encode(0, 0.5, -0.25, -9.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    ]
    path = tmp_path / "inputs.tlog"
    path.write_bytes(b"".join(struct.pack(">Q", 1_800_000_000_000_000 + 1000 * i)
                              + m.pack(mav) for i, m in enumerate(messages)))
    source = MavlinkSource(str(path), load_config())
    events = [(e.kind, e.value) for e in source.events() if e.kind in (CLIMB, ACCEL)]
    g = STANDARD_GRAVITY
    assert events[0] == (CLIMB, pytest.approx(1.5))
    assert events[1] == (CLIMB, pytest.approx(1.2))
    assert events[2] == (ACCEL, pytest.approx((0.5, 0.25, 9.0)))
    assert events[3] == (ACCEL, pytest.approx((0.1 * g, 0.05 * g, g)))
    assert events[4] == (CLIMB, pytest.approx(0.9))
    assert len(events) == 5  # the worse sources, once a better one is seen, say nothing


CLIMBING_FLIGHT = [Segment(6.0, (4.0, 4.0), (7.0, 7.0), body_pitch_deg=4.0, flight_path_deg=8.0),
                   Segment(6.0, (4.0, 4.0), (7.0, 7.0), body_pitch_deg=4.0,
                           flight_path_deg=-6.0)]


def test_replayed_climbs_and_descents_give_the_model_at_the_true_angle(tmp_path):
    cfg = load_config()
    path = tmp_path / "climb.tlog"
    write_tlog(str(path), cfg, CLIMBING_FLIGHT, flap_rate_hz=200.0, seed=2)
    rows = replay(str(path), cfg).rows
    truth = model_at(cfg, 4.0)
    scale = max(abs(truth.thrust), 0.02 * truth.lift)
    for start, stop, gamma in ((2.0, 5.9, 8.0), (8.0, 11.9, -6.0)):
        inside = [i for i, t in enumerate(rows["time_s"])
                  if start < t < stop and rows["status"][i] == "ok"]
        assert len(inside) > 600
        for i in inside:
            assert rows["angle_of_attack_deg"][i] == pytest.approx(4.0, abs=0.01)
            assert rows["flight_path_deg"][i] == pytest.approx(gamma, abs=0.05)
            assert rows["lift_mean_n"][i] == pytest.approx(truth.lift, rel=0.03)
            assert abs(rows["thrust_mean_n"][i] - truth.thrust) < 0.1 * scale


def test_calibration_acceptance_through_orni_aero_replay(tmp_path):
    """The issue's acceptance: 1.3 x the model's lift and 8 cm^2 of body drag
    area, 10 s of steady flight; lift factor 1.30 +- 0.03, drag area within
    1.5 cm^2, in the JSON and the CSV; and with calibration.apply the
    published lift is the measured one within 3 %."""
    log, table = tmp_path / "truth.tlog", tmp_path / "replay.csv"
    truth = ["--set", "synthetic.lift_factor=1.3", "--set", "synthetic.drag_area_m2=8e-4"]
    steady = [Segment(10.0, (4.0, 4.0), (7.0, 7.0), body_pitch_deg=4.0)]
    write_tlog(str(log), load_config(overrides=[a for a in truth if a != "--set"]), steady,
               flap_rate_hz=200.0, seed=4)
    proc = run_cli("replay", str(log), "--json", "--csv", str(table))
    assert proc.returncode == 0, proc.stderr
    calibration = json.loads(proc.stdout)["calibration"]
    assert calibration["lift_factor"] == pytest.approx(1.30, abs=0.03)
    assert calibration["drag_area_m2"] == pytest.approx(8e-4, abs=1.5e-4)
    assert calibration["cycles"] > 30
    header = table.read_text().splitlines()[0].split(",")
    assert {"lift_factor", "drag_area_m2", "angle_of_attack_deg", "flight_path_deg",
            "body_x_mean_n", "body_z_mean_n", "measured_x_mean_n",
            "measured_z_mean_n"} <= set(header)
    applied = replay(str(log), load_config(overrides=["calibration.apply=true"])).rows
    late_rows = [i for i, t in enumerate(applied["time_s"])
                 if t > 8.0 and applied["status"][i] == "ok"]
    for i in late_rows:
        a = math.radians(applied["angle_of_attack_deg"][i])
        measured = wind_force(applied["measured_x_mean_n"][i], applied["measured_z_mean_n"][i], a)
        assert applied["lift_mean_n"][i] == pytest.approx(measured[1], rel=0.03)


def without_climb_rate_or_accelerometer(path) -> None:
    """Rewrite a .tlog (real bytes, re-encoded with pymavlink): every VFR_HUD
    becomes an AIRSPEED message (the airspeed stays, the climb rate goes),
    every SCALED_IMU is dropped."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2
    parser, mav = mavlink2.MAVLink(None), mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    data, out, i = path.read_bytes(), [], 0
    while i < len(data):
        stamp, length = data[i:i + 8], data[i + 9]
        packet = data[i + 8:i + 8 + 12 + length]
        i += 8 + 12 + length
        msg = parser.parse_char(packet)
        if msg.get_type() == "SCALED_IMU":
            continue
        if msg.get_type() == "VFR_HUD":
            packet = mav.airspeed_encode(0, msg.airspeed, 15, 0.0, 0).pack(mav)
        out.append(stamp + packet)
    path.write_bytes(b"".join(out))


def test_a_log_without_climb_rate_or_accelerometer_replays_with_its_assumptions(tmp_path):
    """The replay goes on, in level flight, and the JSON says what stood in."""
    cfg = load_config()
    path = tmp_path / "plain.tlog"
    write_tlog(str(path), cfg, [Segment(4.0, (4.0, 4.0), (7.0, 7.0))], flap_rate_hz=200.0)
    without_climb_rate_or_accelerometer(path)
    proc = run_cli("replay", str(path), "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["estimates"] > 400
    assert "climb" not in summary["input_events"] and "accel" not in summary["input_events"]
    assert summary["calibration"]["cycles"] == 0 and summary["calibration"]["lift_factor"] is None
    assumptions = " ".join(summary["assumptions"])
    assert "level flight assumed" in assumptions and "no accelerometer" in assumptions
    rows = replay(str(path), cfg).rows
    ok = [i for i, s in enumerate(rows["status"]) if s == "ok"]
    assert all(rows["flight_path_deg"][i] == 0.0 for i in ok)
    assert all(math.isnan(rows["measured_z_mean_n"][i]) for i in ok)


def test_evaluate_json_keeps_lift_and_thrust_in_wind_axes_and_adds_body_axes():
    proc = run_cli("evaluate", "--json", "--set", "kinematics.body_pitch_deg=6")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    x, z = body_force(out["thrust_n"], out["lift_n"], math.radians(6))
    assert (out["body_force_x_n"], out["body_force_z_n"]) == pytest.approx((x, z), rel=1e-12)
    assert out["lift_n"] == pytest.approx(model_at(load_config(), 6.0).lift, rel=1e-12)
