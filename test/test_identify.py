# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""`orni-aero identify` (issue 38): the fit against truths that are not the
fitted model's own output, its intervals' coverage, its judgement of what
the flights cannot separate, and the fitted file as the next design's
aircraft."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml
from common import run_cli

from orni_aero.aircraft import kinematics_from_config, model_from_config
from orni_aero.config import load_config
from orni_aero.design.identification import fit_campaign
from orni_aero.onboard.estimator import CycleRecord
from orni_aero.synthetic.flight import Segment
from orni_aero.synthetic.tlog import write_tlog

TRUTH = {"lift_factor": 1.15, "drag_area_m2": 8e-4, "drive_efficiency": 0.55,
         "idle_power_w": 1.2}
TRUTH_KEYS = [f"synthetic.{key}={value}" for key, value in TRUTH.items()]
#: Steady flight at three operating points whose thrust over dynamic pressure
#: differ (another frequency at one airspeed, another airspeed at one
#: frequency): what tells the drag from the thrust.
POINTS = ((4.0, 7.0, 4.0), (6.0, 7.0, 3.0), (4.0, 10.0, 2.0))  # Hz, m/s, theta_a deg
CAMPAIGN = tuple(Segment(4.0, (f, f), (u, u), body_pitch_deg=pitch) for f, u, pitch in POINTS)


def synthetic_cycles(rng, n_per_point: int = 40) -> dict[str, list]:
    """Cycles whose truth is the model times known factors, exactly: the
    model's cycle at several operating points, the measured force and the
    battery's power made from it with TRUTH and noise (2 mN, 50 mW)."""
    cfg = load_config()
    model, base = model_from_config(cfg), kinematics_from_config(cfg)
    cycles = []
    for frequency, airspeed, incidence in POINTS:
        point = dataclasses.replace(base, frequency_hz=frequency, airspeed=airspeed,
                                    axis_incidence=math.radians(incidence))
        result = model.cycle(point, 64)
        a, q = point.axis_incidence, 0.5 * 1.225 * airspeed**2
        for _ in range(n_per_point):
            mx = (result.thrust * math.cos(a) + TRUTH["lift_factor"] * result.lift * math.sin(a)
                  - TRUTH["drag_area_m2"] * q * math.cos(a) + 0.002 * rng.standard_normal())
            mz = (-result.thrust * math.sin(a) + TRUTH["lift_factor"] * result.lift
                  * math.cos(a) + TRUTH["drag_area_m2"] * q * math.sin(a)
                  + 0.002 * rng.standard_normal())
            electrical = (result.power_mech / TRUTH["drive_efficiency"] + TRUTH["idle_power_w"]
                          + 0.05 * rng.standard_normal())
            cycles.append(CycleRecord(len(cycles) * 0.25, mx, mz, result.thrust, result.lift,
                                      q, a, result.power_mech, airspeed, frequency,
                                      electrical))
    return {"campaign": cycles}


def test_the_intervals_hold_the_truth_in_at_least_90_percent_of_seeded_campaigns():
    """Where the truth is the model times known factors, each factor comes
    back inside its 95 % interval in at least 90 % of seeded campaigns: of
    400 (of 20, as the issue asks, a method of exact 95 % coverage would pass
    for all four parameters only 3 times in 4; 400 put a method of 95 %
    coverage 4 standard deviations above the bound). The counts of the first
    20 are printed too."""
    held = dict.fromkeys(TRUTH, 0)
    first_20 = None
    for seed in range(400):
        fit = fit_campaign(synthetic_cycles(np.random.default_rng(seed)))
        assert fit.identifiable and not fit.refused, fit.refused
        for name, truth in TRUTH.items():
            held[name] += getattr(fit, name).holds(truth)
        if seed == 19:
            first_20 = dict(held)
    print("of 20 campaigns, intervals holding the truth:", first_20)
    print("of 400 campaigns:", held)
    assert all(count >= 360 for count in held.values()), held


def test_one_operating_point_is_judged_unidentifiable_for_the_drag_and_the_drive():
    """One airspeed and frequency cannot tell drag from thrust, one power
    level cannot tell efficiency from idle draw: no number for either,
    reasons that say what flight would separate them; the lift factor
    stands."""
    cycles = synthetic_cycles(np.random.default_rng(1))["campaign"][:40]  # the first point
    fit = fit_campaign({"one point": cycles})
    assert fit.lift_factor is not None and fit.lift_factor.holds(TRUTH["lift_factor"])
    assert fit.drag_area_m2 is None and "fly other airspeeds" in fit.refused["drag_area_m2"]
    assert fit.drive_efficiency is None and fit.idle_power_w is None
    assert "one power level" in fit.refused["drive_efficiency"]
    assert not fit.identifiable


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """Three make-log flights of one truth aircraft (TRUTH), seeds apart."""
    folder = tmp_path_factory.mktemp("campaign")
    cfg = load_config(overrides=TRUTH_KEYS)
    logs = []
    for seed in (1, 2, 3):
        path = folder / f"flight{seed}.tlog"
        write_tlog(str(path), cfg, CAMPAIGN, seed=seed)
        logs.append(str(path))
    return folder, logs


def test_identify_recovers_a_make_log_campaigns_factors(campaign):
    """End to end on real MAVLink bytes. The accelerometer's truth is the
    model's instant at the true kinematics times the factors, the battery's
    the model's cycle there; the fit sees the kinematics the tracker found,
    which reproduce the true ones to a fraction of a percent (its frequency
    0.25 % off at 6 Hz: 0.75 % of the shaft power), an error the intervals
    do not hold (docs/identification.md): the lift factor comes back within
    1 %, the drag area and the drive within 5 %. The fitted file is a
    configuration the other commands take."""
    folder, logs = campaign
    fitted, plot = folder / "fitted.yaml", folder / "fit.png"
    proc = run_cli("identify", *logs, "--json", "--out", fitted, "--plot", plot)
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout)
    assert found["lift_factor"]["value"] == pytest.approx(TRUTH["lift_factor"], rel=0.01)
    assert found["drag_area_m2"]["value"] == pytest.approx(TRUTH["drag_area_m2"], rel=0.05)
    assert found["drive_efficiency"]["value"] == pytest.approx(TRUTH["drive_efficiency"],
                                                               rel=0.05)
    assert found["idle_power_w"]["value"] == pytest.approx(TRUTH["idle_power_w"], rel=0.05)
    assert found["cycles_used"]["aerodynamics"] > 100 and found["cycles_used"]["drive"] > 100
    assert [r["log"] for r in found["residuals"]] == logs
    assert all(r["rms_force_residual_n"] < 0.01 for r in found["residuals"])
    assert set(found["correlations"]) >= {"lift_factor,drag_area_m2",
                                          "drive_efficiency,idle_power_w"}
    assert plot.stat().st_size > 10_000
    # The fitted aircraft: its header, and a configuration for -c and aero_node.
    text = fitted.read_text()
    assert all(log in text for log in logs) and "95 %" in text
    cfg = load_config(fitted, node="aero_node")
    assert cfg.model.lift_factor == pytest.approx(found["lift_factor"]["value"])
    assert cfg.drive.efficiency == pytest.approx(found["drive_efficiency"]["value"])
    assert yaml.safe_load(text)["/**"]["ros__parameters"]["body"]["drag_area_m2"] == \
        pytest.approx(found["drag_area_m2"]["value"])
    model = json.loads(run_cli("evaluate", "--json").stdout)
    flown = json.loads(run_cli("evaluate", "-c", fitted, "--json").stdout)
    assert flown["lift_n"] == pytest.approx(cfg.model.lift_factor * model["lift_n"], rel=1e-9)
    assert flown["power_electrical_w"] == pytest.approx(
        flown["power_mech_w"] / cfg.drive.efficiency + cfg.drive.idle_power_w)
    assert "power_electrical_w" not in model


def test_identify_on_jobs_gives_the_same_answer_to_the_last_bit(campaign):
    _, logs = campaign
    alone = run_cli("identify", *logs, "--json")
    pooled = run_cli("identify", *logs, "--json", "--jobs", "3")
    assert alone.returncode == pooled.returncode == 0, pooled.stderr
    assert alone.stdout == pooled.stdout


@pytest.fixture(scope="module")
def same(campaign):
    """identify of the campaign's first flight alone: the truth of the
    model's own variant and stroke, the reference of the truths below."""
    _, logs = campaign
    return json.loads(run_cli("identify", logs[0], "--json").stdout)


def test_a_truth_of_the_other_variant_is_fitted_with_its_residual_said(tmp_path, same):
    """The truth aircraft flies DeLaurier's 1993 variant; the fit is of the
    seed variant: the factors still come out, and the residual says the
    model differs (larger than against a truth of the model's own variant)."""
    other = tmp_path / "other.tlog"
    write_tlog(str(other), load_config(overrides=[*TRUTH_KEYS, "model.variant=delaurier1993"]),
               CAMPAIGN, seed=1)
    proc = run_cli("identify", str(other), "--json")
    assert proc.returncode in (0, 1), proc.stderr
    differ = json.loads(proc.stdout)
    assert differ["residuals"][0]["rms_force_residual_n"] > \
        same["residuals"][0]["rms_force_residual_n"]


def biased_copy(log: str, out: str, bias_mg: int) -> None:
    """``log`` with its accelerometer (SCALED_IMU, FRD, mG) biased by
    ``bias_mg`` on x and z, re-framed by pymavlink with the same sequence
    numbers and times."""
    import struct

    from pymavlink import mavutil
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    reader = mavutil.mavlogfile(log, robust_parsing=True)
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    with open(out, "wb") as f:
        while (msg := reader.recv_msg()) is not None:
            if msg.get_type() == "SCALED_IMU":
                msg.xacc += bias_mg
                msg.zacc += bias_mg
            mav.seq = msg.get_seq()
            f.write(struct.pack(">Q", round(msg._timestamp * 1e6)) + msg.pack(mav))


def test_truths_beyond_the_model_are_said_in_the_residual(tmp_path, campaign, same):
    """Issue 38, item 5's other truths, each against the campaign's first
    flight (the model's own truth, ``same``):

    * the stroke with a third harmonic of 15 % (a crank-rocker's), flown by
      the truth and not in the configuration the fit replays with: the
      tracker follows the stroke, the factors come back (lift within 2 %),
      and the residual is more than twice the model's own;
    * an accelerometer biased by 20 mG on x and z: no parameter of the fit,
      so it shifts the drag area (by more than 10 %) and the residual grows
      by more than a third: said, not hidden;
    * gusts (2 m/s for half a second at each operating point, seen by the
      airspeed sensor): their cycles are set aside as changing flight, and
      the factors of the steady ones come back (lift within 1 %, drag within
      5 %)."""
    from orni_aero.synthetic.tlog import with_stroke

    _, logs = campaign
    harmonic = load_config(overrides=[*TRUTH_KEYS, "kinematics.flap_harmonics=[[3, 0.15, 0.0]]"])
    write_tlog(str(tmp_path / "harmonic.tlog"), harmonic, with_stroke(CAMPAIGN, harmonic), seed=1)
    biased_copy(logs[0], str(tmp_path / "biased.tlog"), 20)
    gusty = []
    for frequency, airspeed, pitch in POINTS:
        steady = (frequency, frequency)
        gusty += [Segment(1.5, steady, (airspeed, airspeed), body_pitch_deg=pitch),
                  Segment(0.25, steady, (airspeed, airspeed + 2), body_pitch_deg=pitch),
                  Segment(0.25, steady, (airspeed + 2, airspeed), body_pitch_deg=pitch),
                  Segment(2.0, steady, (airspeed, airspeed), body_pitch_deg=pitch)]
    write_tlog(str(tmp_path / "gusty.tlog"), load_config(overrides=TRUTH_KEYS), gusty, seed=1)
    found = {}
    for name in ("harmonic", "biased", "gusty"):
        proc = run_cli("identify", tmp_path / f"{name}.tlog", "--json")
        assert proc.returncode == 0, proc.stderr
        found[name] = json.loads(proc.stdout)

    def residual(fit):
        return fit["residuals"][0]["rms_force_residual_n"]

    def value(fit, name):
        return fit[name]["value"]

    assert residual(found["harmonic"]) > 2 * residual(same)
    assert value(found["harmonic"], "lift_factor") == pytest.approx(TRUTH["lift_factor"],
                                                                   rel=0.02)
    assert residual(found["biased"]) > 1.33 * residual(same)
    assert abs(value(found["biased"], "drag_area_m2") / TRUTH["drag_area_m2"] - 1) > 0.1
    changing = "changing flight (frequency or airspeed)"
    assert found["gusty"]["cycles_set_aside"][changing] >= \
        same["cycles_set_aside"].get(changing, 0) + 6
    assert value(found["gusty"], "lift_factor") == pytest.approx(TRUTH["lift_factor"], rel=0.01)
    assert value(found["gusty"], "drag_area_m2") == pytest.approx(TRUTH["drag_area_m2"],
                                                                  rel=0.05)
    # The residual per segment: each gust ends one, so two at each point, in
    # order, each at its operating point, with its force and power residual.
    segments = found["gusty"]["residuals"][0]["segments"]
    assert [s["segment"] for s in segments] == list(range(6))
    for segment, (frequency, airspeed, _) in zip(segments, [p for p in POINTS for _ in "ab"],
                                                 strict=True):
        assert segment["frequency_hz"] == pytest.approx(frequency, rel=0.01)
        assert segment["airspeed_m_s"] == pytest.approx(airspeed, rel=0.01)
        assert segment["rms_force_residual_n"] < 0.02 and segment["rms_power_residual_w"] < 0.2
        assert segment["start_time_s"] <= segment["end_time_s"]
    assert sum(s["cycles"] for s in segments) == found["gusty"]["residuals"][0]["cycles"]


def test_a_flight_at_one_operating_point_is_exit_1_naming_what_would_separate(tmp_path):
    log = tmp_path / "steady.tlog"
    write_tlog(str(log), load_config(overrides=TRUTH_KEYS), [Segment(12.0, (4.0, 4.0),
                                                                    (7.0, 7.0))], seed=4)
    proc = run_cli("identify", str(log), "--json", "--out", tmp_path / "fitted.yaml")
    assert proc.returncode == 1, proc.stderr
    found = json.loads(proc.stdout)
    assert found["drag_area_m2"] is None and found["drive_efficiency"] is None
    assert "fly other airspeeds" in proc.stderr and "one power level" in proc.stderr
    assert not (tmp_path / "fitted.yaml").exists()  # no aircraft from what cannot be told
    assert found["lift_factor"]["low"] <= TRUTH["lift_factor"] <= found["lift_factor"]["high"]


def test_the_battery_is_one_input_through_mavlink_a_bag_and_its_cdr(campaign, tmp_path):
    """Issue 38, item 2: SYS_STATUS's voltage and current become battery
    events; the replay's bag records them on /battery as
    sensor_msgs/BatteryState (negative current: discharging), and the bag
    reader gives the same values back."""
    from orni_aero.cdr import battery_values
    from orni_aero.onboard.events import BATTERY
    from orni_aero.sources.bag import BagSource
    from orni_aero.sources.mavlink import MavlinkSource

    _, logs = campaign
    cfg = load_config()
    from_log = [e.value for e in MavlinkSource(logs[0], cfg).events() if e.kind == BATTERY]
    assert len(from_log) > 100
    voltage, current = from_log[50]
    assert voltage == pytest.approx(7.4) and 0.1 < current < 2.0
    bag = tmp_path / "flight.mcap"
    assert run_cli("replay", logs[0], "--bag", bag).returncode == 0
    from_bag = [e.value for e in BagSource(str(bag), cfg).events() if e.kind == BATTERY]
    assert len(from_bag) == len(from_log)
    assert np.allclose(from_bag, from_log, rtol=1e-6)  # float32 in the message
    from orni_aero.sources.mcap_reader import McapReadReport, read_messages
    with open(bag, "rb") as stream:
        raw = [data for channel, _, data in read_messages(stream, lambda c: True,
                                                           McapReadReport())
               if channel.topic == "/battery"]
    v, i = battery_values(bytes(raw[50]))
    assert v == pytest.approx(voltage, rel=1e-6) and i == pytest.approx(-current, rel=1e-6)


def test_a_real_foreign_log_with_battery_data_is_refused_with_its_reason():
    """Issue 38, item 5: dronekit's real quadcopter flight holds SYS_STATUS's
    battery (12.2 V, about 0.5 A), read as battery events, but nothing
    flaps: refused (exit 1), the log set aside with the replay's reason, no
    number printed. (The ALFA and SITL logs' SYS_STATUS say their battery
    is unknown: 0 mV, -1 cA.)"""
    from pathlib import Path

    log = Path(__file__).resolve().parents[2] / "shared" / "data" / "mavlink" / \
        "dronekit_flight_replay_copter.tlog"
    if not log.is_file():
        pytest.skip(f"{log} is absent (the shared real logs are not part of the project)")
    from orni_aero.onboard.events import BATTERY
    from orni_aero.sources.mavlink import MavlinkSource
    batteries = []
    for event in MavlinkSource(str(log), load_config()).events():
        if event.kind == BATTERY:
            batteries.append(event.value)
            if len(batteries) == 500:
                break
    assert len(batteries) == 500
    assert all(11.0 < v < 13.0 and 0.0 <= i < 5.0 for v, i in batteries), batteries[:5]
    proc = run_cli("identify", str(log), "--json", timeout=300)
    assert proc.returncode == 1, proc.stderr
    found = json.loads(proc.stdout)
    assert all(found[name] is None for name in ("lift_factor", "drag_area_m2",
                                                 "drive_efficiency", "idle_power_w"))
    assert found["logs_set_aside"][str(log)].startswith("no estimate: ")
