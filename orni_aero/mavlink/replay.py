"""``orni-aero replay``: a MAVLink log through the estimator, without ROS.

The same :class:`~orni_aero.onboard.estimator.AeroEstimator` as aero_node, fed from
:class:`~orni_aero.mavlink.source.MavlinkSource`: one row per flap sample
(the tracked kinematics, the instantaneous and cycle-mean lift, thrust and
power, the stalled share and the status), and a summary with every count.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field

import numpy as np

from orni_aero.aero.model import STANDARD_GRAVITY
from orni_aero.config import Config
from orni_aero.errors import InputError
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
from orni_aero.mavlink.ulog import UlogSource, is_ulog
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
    """The summary, and the rows kept (all, a decimated share, or none)."""

    rows: dict[str, list] = field(default_factory=lambda: {c: [] for c in COLUMNS})
    summary: dict = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return np.array(self.rows[name], dtype=float)


class RowStore:
    """The rows a replay keeps in memory: every row (``limit`` None), none
    (0), or at most ``limit`` evenly spaced ones: when full, every other row
    is dropped and the stride doubles, so that memory is bounded by the
    limit, not by the log."""

    def __init__(self, rows: dict[str, list], limit: int | None):
        self.rows, self.limit = rows, limit
        self.stride, self._seen = 1, 0

    def add(self, values: tuple) -> None:
        seen, self._seen = self._seen, self._seen + 1
        if self.limit == 0 or seen % self.stride:
            return
        for name, value in zip(COLUMNS, values, strict=True):
            self.rows[name].append(value)
        if self.limit is not None and len(self.rows["time_s"]) >= self.limit:
            for name in COLUMNS:
                del self.rows[name][1::2]
            self.stride *= 2


class CsvStream:
    """The replay's CSV, written row by row as the log is read."""

    def __init__(self, path: str):
        self.path = path
        try:
            self._file = open(path, "w", newline="")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise InputError(f"{path}: cannot write: {exc.strerror or exc}") from None
        self._writer = csv.writer(self._file)
        self._writer.writerow(COLUMNS)

    def add(self, values: tuple) -> None:
        self._writer.writerow([cell(v, 7) for v in values])

    def close(self) -> None:
        self._file.close()


class Extremes:
    """Smallest and largest of the estimates' cycle-mean lift and L/W."""

    def __init__(self):
        self.lift_mean = [math.inf, -math.inf]
        self.lift_to_weight = [math.inf, -math.inf]

    def add(self, values: tuple) -> None:
        if values[1] != "ok":
            return
        for span, value in ((self.lift_mean, values[LIFT_MEAN]),
                            (self.lift_to_weight, values[LIFT_TO_WEIGHT])):
            span[0], span[1] = min(span[0], value), max(span[1], value)

    def summary(self) -> dict:
        def pair(span):
            return span if math.isfinite(span[0]) else None
        return {"lift_mean_n": pair(self.lift_mean),
                "lift_to_weight": pair(self.lift_to_weight)}


LIFT_MEAN, LIFT_TO_WEIGHT = COLUMNS.index("lift_mean_n"), COLUMNS.index("lift_to_weight")


def _row(t: float, result, estimator: AeroEstimator) -> tuple:
    """One row of COLUMNS for a flap sample."""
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
    return (t, *values)


def replay(path: str, cfg: Config, flap_source: str | None = None,
           progress: bool = False, bag: str | None = None,
           topics: dict[str, str] | None = None, csv_path: str | None = None,
           keep_rows: int | None = None) -> ReplayResult:
    """Replay a MAVLink log (.tlog, .bin) or a rosbag2 bag of aero_node's
    input topics (``topics`` renames them) through the estimator.

    Rows stream as the log is read: into ``csv_path`` (every row), and into
    the result's ``rows`` (every row when ``keep_rows`` is None, else at most
    that many, evenly spaced; 0 keeps none), so that memory is bounded by
    what is kept, not by the log. With ``bag``, the inputs and outputs are
    also written as aero_node would have seen and published them into that
    MCAP file. Where the log's time goes back (logs concatenated), the
    estimator starts afresh. Raises SourceError when the log cannot be read
    or has no flap samples."""
    if is_bag(path):
        source = BagSource(path, cfg, topics)
    elif topics:
        raise SourceError("--topic: only for a rosbag2 bag")
    elif is_ulog(path):
        source = UlogSource(path, cfg, flap_source)
    else:
        source = MavlinkSource(path, cfg, flap_source)
    out = ReplayResult()
    extremes = Extremes()
    sinks = [RowStore(out.rows, keep_rows), extremes]
    stream = CsvStream(csv_path) if csv_path else None
    if stream is not None:
        sinks.append(stream)
    recorder = BagRecorder(bag, cfg) if bag else None
    try:
        estimator, start = _replay(source, cfg, progress, recorder, sinks)
    finally:
        if recorder is not None:
            recorder.close()
        if stream is not None:
            stream.close()
    _summarize(out, source, estimator, path, cfg, start)
    out.summary.update(extremes.summary())
    if recorder is not None:
        out.summary["bag"] = {"path": bag, "messages": dict(recorder.counts)}
    return out


def _replay(source, cfg: Config, progress: bool, recorder, sinks):
    estimator = AeroEstimator(cfg)
    bar = None
    if progress and source.size > 2_000_000:
        from tqdm import tqdm
        bar = tqdm(total=source.size, unit="B", unit_scale=True, desc="replay",
                   leave=False)
    start = None
    last_position = 0
    pieces = 0  # the source's count of times its clock went back
    for n, event in enumerate(source.events()):
        t, kind, value = event.time, event.kind, event.value
        if start is None:
            start = t
        if source.counts.time_reversals != pieces:  # another log's time: start afresh
            pieces = source.counts.time_reversals
            estimator.start_afresh()
        if recorder is not None:
            recorder.input(event)
        if kind == FLAP:
            result = estimator.flap_sample(t, value)
            row = _row(t - start, result, estimator)
            for sink in sinks:
                sink.add(row)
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
    return estimator, start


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
        "time_reversals": c.time_reversals,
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
    """The rows kept, one per flap sample, numbers to 7 significant digits."""
    rows = result.rows
    write_csv(path, COLUMNS, ([cell(rows[c][i], 7) for c in COLUMNS]
                              for i in range(len(rows["time_s"]))))
