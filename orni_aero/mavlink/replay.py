"""``orni-aero replay``: a MAVLink log through the estimator, without ROS.

The same :class:`~orni_aero.onboard.estimator.AeroEstimator` as aero_node, fed from
:class:`~orni_aero.mavlink.source.MavlinkSource`: one row per flap sample
(the tracked kinematics, the instantaneous and cycle-mean lift, thrust and
power, the stalled share and the status), and a summary with every count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from orni_aero.aero.model import STANDARD_GRAVITY
from orni_aero.config import Config
from orni_aero.mavlink.bag import BagRecorder, BagSource, is_bag
from orni_aero.mavlink.source import (
    ACCEL,
    AIRSPEED,
    ATTITUDE,
    CLIMB,
    FLAP,
    PRESSURE,
    TEMPERATURE,
    MavlinkSource,
    SourceError,
)
from orni_aero.onboard.estimator import AeroEstimator, Estimate
from orni_aero.report import cell, write_csv

#: lift and thrust in wind axes (as published, calibrated when
#: calibration.apply), body_x/body_z in body axes; measured_* the
#: accelerometer's cycle mean (body axes).
COLUMNS = ("time_s", "status", "tracker", "frequency_hz", "amplitude_deg", "mean_deg",
           "airspeed_m_s", "angle_of_attack_deg", "flight_path_deg", "lift_n", "thrust_n",
           "power_w", "stall_fraction", "lift_mean_n", "thrust_mean_n", "power_mean_w",
           "lift_to_weight", "efficiency", "body_x_n", "body_z_n", "body_x_mean_n",
           "body_z_mean_n", "measured_x_mean_n", "measured_z_mean_n", "lift_factor",
           "drag_area_m2")


@dataclass
class ReplayResult:
    rows: dict[str, list] = field(default_factory=lambda: {c: [] for c in COLUMNS})
    summary: dict = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return np.array(self.rows[name], dtype=float)


def _row(rows: dict, t: float, result, estimator: AeroEstimator) -> None:
    flap = estimator.last_flap_estimate
    if isinstance(result, Estimate):
        i, c, now, mean = result.instant, result.cycle, result.now, result.mean
        measured = result.measured_mean or (math.nan, math.nan)
        calibration = result.calibration
        values = ("ok", flap.state.value, flap.frequency_hz, math.degrees(flap.amplitude),
                  math.degrees(flap.mean_angle), result.airspeed,
                  math.degrees(result.angle_of_attack), math.degrees(result.flight_path),
                  now.lift, now.thrust, i.power_mech, i.stall_fraction, mean.lift,
                  mean.thrust, c.power_mech,
                  mean.lift / (estimator.cfg.mass.weight_kg * STANDARD_GRAVITY),
                  c.efficiency, now.body_x, now.body_z,
                  mean.body_x, mean.body_z, *measured,
                  calibration.lift_factor if calibration.cycles else math.nan,
                  calibration.drag_area_m2 if calibration.cycles else math.nan)
    else:
        state = flap.state.value if flap is not None else "rejected"
        values = ("; ".join(result.reasons), state) + (math.nan,) * (len(COLUMNS) - 3)
        if flap is not None:
            values = values[:2] + (flap.frequency_hz, math.degrees(flap.amplitude),
                                   math.degrees(flap.mean_angle)) + values[5:]
    rows["time_s"].append(t)
    for name, value in zip(COLUMNS[1:], values, strict=True):
        rows[name].append(value)


def replay(path: str, cfg: Config, flap_source: str | None = None,
           progress: bool = False, bag: str | None = None,
           topics: dict[str, str] | None = None) -> ReplayResult:
    """Replay a MAVLink log (.tlog, .bin) or a rosbag2 bag of aero_node's
    input topics (``topics`` renames them) through the estimator; with
    ``bag``, also write inputs and outputs as aero_node would have seen and
    published them into that MCAP file. Raises SourceError when the log
    cannot be read or has no flap samples."""
    if is_bag(path):
        source = BagSource(path, cfg, topics)
    elif topics:
        raise SourceError("--topic: only for a rosbag2 bag")
    else:
        source = MavlinkSource(path, cfg, flap_source)
    recorder = BagRecorder(bag, cfg) if bag else None
    try:
        out, estimator, start = _replay(source, cfg, progress, recorder)
    finally:
        if recorder is not None:
            recorder.close()
    _summarize(out, source, estimator, path, cfg, start)
    if recorder is not None:
        out.summary["bag"] = {"path": bag, "messages": dict(recorder.counts)}
    return out


def _replay(source, cfg: Config, progress: bool, recorder):
    estimator = AeroEstimator(cfg)
    out = ReplayResult()
    bar = None
    if progress and source.size > 2_000_000:
        from tqdm import tqdm
        bar = tqdm(total=source.size, unit="B", unit_scale=True, desc="replay",
                   leave=False)
    start = None
    last_position = 0
    for n, event in enumerate(source.events()):
        t, kind, value = event.time, event.kind, event.value
        if start is None:
            start = t
        if recorder is not None:
            recorder.input(event)
        if kind == FLAP:
            result = estimator.flap_sample(t, value)
            _row(out.rows, t - start, result, estimator)
            if recorder is not None:
                recorder.outputs(t, result if isinstance(result, Estimate) else None,
                                 estimator)
        elif kind == AIRSPEED:
            estimator.airspeed_sample(t, value)
        elif kind == ATTITUDE:
            estimator.pitch_sample(t, value[1])
        elif kind == CLIMB:
            estimator.velocity_sample(t, value)
        elif kind == ACCEL:
            estimator.accel_sample(t, *value)
        elif kind == PRESSURE:
            estimator.air_data_sample(t, pressure_pa=value)
        elif kind == TEMPERATURE:
            estimator.air_data_sample(t, temperature_c=value)
        if bar is not None and n % 2000 == 0:
            position = source.position()
            bar.update(position - last_position)
            last_position = position
    if bar is not None:
        bar.close()
    return out, estimator, start


def _summarize(out: ReplayResult, source, estimator: AeroEstimator, path: str,
               cfg: Config, start: float | None) -> None:
    source.check_flap_source()
    c, e = source.counts, estimator.counters
    calibration = estimator.calibration.state
    # What stood in for inputs the log does not have.
    assumptions = []
    if not c.events[CLIMB]:
        assumptions.append("no climb rate in the log: level flight assumed (angle of "
                           "attack = attitude pitch)")
    if not c.events[ATTITUDE]:
        assumptions.append("no attitude in the log: angle of attack from "
                           "kinematics.body_pitch_deg")
    if not c.events[ACCEL]:
        assumptions.append("no accelerometer in the log: no model check, no calibration")
    out.summary = {
        "log": path,
        "flap_source": f"{source.flap_kind}:{source.flap_arg}",
        "messages": c.messages,
        "bad_records": c.bad_records,
        "undecodable_records": c.undecodable,
        "other_system_messages": c.other_system,
        "system_id": c.system_id,
        "duration_s": c.duration_s,
        "start_time": start,  # log time of time_s = 0
        "flap_samples": e.flap_samples,
        "rejected_flap_samples": e.rejected_flap,
        "tracker_restarts": estimator.tracker.restarts,
        "invalid_airspeed_samples": e.invalid_airspeed,
        "calibration": {"lift_factor": calibration.lift_factor if calibration.cycles else None,
                        "drag_area_m2": calibration.drag_area_m2 if calibration.cycles
                        else None, "cycles": calibration.cycles,
                        "applied": cfg.calibration.apply},
        "assumptions": assumptions,
        "estimates": e.estimates,
        "no_estimate_samples": e.refused,
        "cycle_evaluations": e.cycle_evaluations,
        "input_events": dict(c.events),
        "message_types": dict(c.by_type.most_common()),
    }


def write_replay_csv(path: str, result: ReplayResult) -> None:
    """One row per flap sample, numbers to 7 significant digits."""
    rows = result.rows
    write_csv(path, COLUMNS, ([cell(rows[c][i], 7) for c in COLUMNS]
                              for i in range(len(rows["time_s"]))))
