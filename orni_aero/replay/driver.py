# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""``orni-aero replay``: a MAVLink log through the estimator, without ROS.

The same :class:`~orni_aero.onboard.estimator.AeroEstimator` as aero_node, fed from
:class:`~orni_aero.sources.mavlink.MavlinkSource`: one row per flap sample
(the tracked kinematics, the instantaneous and cycle-mean lift, thrust and
power, the stalled share and the status), and a summary with every count.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from orni_aero.config import Config
from orni_aero.errors import InputError
from orni_aero.onboard.estimator import (
    INVALID_AIRSPEED,
    NO_AIRSPEED,
    NOT_LOCKED,
    AeroEstimator,
    Estimate,
    complete_instants,
)
from orni_aero.onboard.events import ACCEL, AIRSPEED, ATTITUDE, CLIMB, FLAP
from orni_aero.onboard.inputs import carriers_of
from orni_aero.onboard.tracker import samples_a_cycle
from orni_aero.replay.bag_recorder import BagRecorder
from orni_aero.replay.onboard import ONBOARD_COLUMNS, OnboardComparison
from orni_aero.report import OutputFile, cannot_write, cell, write_csv
from orni_aero.sources.opening import open_source


class ReplayRow(NamedTuple):
    """One row of a replay, per flap sample: the CSV's columns. lift and
    thrust in wind axes (as published, calibrated when calibration.apply),
    body_x/body_z in body axes; measured_* the accelerometer's cycle mean
    (body axes). Without an estimate, the status is its reasons and the
    numbers are NaN (but the tracker's, where it tracks)."""

    time_s: float
    status: str
    tracker: str
    frequency_hz: float = math.nan
    amplitude_deg: float = math.nan
    mean_deg: float = math.nan
    airspeed_m_s: float = math.nan
    angle_of_attack_deg: float = math.nan
    flight_path_deg: float = math.nan
    lift_n: float = math.nan
    thrust_n: float = math.nan
    power_w: float = math.nan
    stall_fraction: float = math.nan
    lift_mean_n: float = math.nan
    thrust_mean_n: float = math.nan
    power_mean_w: float = math.nan
    lift_to_weight: float = math.nan
    efficiency: float = math.nan
    body_x_n: float = math.nan
    body_z_n: float = math.nan
    body_x_mean_n: float = math.nan
    body_z_mean_n: float = math.nan
    measured_x_mean_n: float = math.nan
    measured_z_mean_n: float = math.nan
    lift_factor: float = math.nan
    drag_area_m2: float = math.nan


COLUMNS = ReplayRow._fields


@dataclass
class ReplayResult:
    """The summary, and the rows kept (all, a decimated share, or none)."""

    rows: dict[str, list] = field(default_factory=lambda: {c: [] for c in COLUMNS})
    summary: dict = field(default_factory=dict)
    #: Every whole cycle of accelerometer data (estimator.CycleRecord), where
    #: the replay was asked to keep them (``identify``).
    cycles: list = field(default_factory=list)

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

    def add(self, values: ReplayRow) -> None:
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
    """The replay's CSV, written row by row as the log is read, into a
    temporary file that :meth:`close` renames into place on success only."""

    def __init__(self, path: str):
        self.path = path
        self._output = OutputFile(path)
        self._file = self._output.open("w", newline="")
        self._writer = csv.writer(self._file)
        self._writer.writerow(COLUMNS)

    def add(self, values: ReplayRow) -> None:
        try:
            self._writer.writerow([cell(v, 7) for v in values])
        except OSError as exc:  # a full disk, /dev/full: the output's fault, not ours
            raise cannot_write(self.path, exc) from None

    def close(self, keep: bool) -> None:
        self._output.close(self._file.close, keep)


class Extremes:
    """Smallest and largest of the estimates' cycle-mean lift and L/W."""

    def __init__(self):
        self.lift_mean = [math.inf, -math.inf]
        self.lift_to_weight = [math.inf, -math.inf]

    def add(self, row: ReplayRow) -> None:
        if row.status != "ok":
            return
        for span, value in ((self.lift_mean, row.lift_mean_n),
                            (self.lift_to_weight, row.lift_to_weight)):
            span[0], span[1] = min(span[0], value), max(span[1], value)

    def summary(self) -> dict:
        def pair(span):
            return span if math.isfinite(span[0]) else None
        return {"lift_mean_n": pair(self.lift_mean),
                "lift_to_weight": pair(self.lift_to_weight)}


def _row(t: float, result, flap) -> ReplayRow:
    """The row of a flap sample (``flap``: the tracker's estimate then)."""
    if flap is None:
        return ReplayRow(t, "; ".join(result.reasons), "rejected")
    tracked = {"tracker": flap.state.value, "frequency_hz": flap.frequency_hz,
               "amplitude_deg": math.degrees(flap.amplitude),
               "mean_deg": math.degrees(flap.mean_angle)}
    if not isinstance(result, Estimate):
        return ReplayRow(t, "; ".join(result.reasons), **tracked)
    instant, cycle = result.instant, result.cycle
    now, mean = result.instant_forces, result.mean_forces
    measured_x, measured_z = result.measured_mean or (math.nan, math.nan)
    calibration = result.calibration
    return ReplayRow(
        t, "ok", **tracked, airspeed_m_s=result.airspeed,
        angle_of_attack_deg=math.degrees(result.angle_of_attack),
        flight_path_deg=math.degrees(result.flight_path),
        lift_n=now.lift, thrust_n=now.thrust, power_w=instant.power_mech,
        stall_fraction=instant.stall_fraction, lift_mean_n=mean.lift,
        thrust_mean_n=mean.thrust, power_mean_w=cycle.power_mech,
        lift_to_weight=mean.lift / result.weight_n,
        efficiency=cycle.efficiency, body_x_n=now.body_x, body_z_n=now.body_z,
        body_x_mean_n=mean.body_x, body_z_mean_n=mean.body_z,
        measured_x_mean_n=measured_x, measured_z_mean_n=measured_z,
        lift_factor=calibration.lift_factor if calibration.cycles else math.nan,
        drag_area_m2=calibration.drag_area_m2 if calibration.cycles else math.nan)


def replay(path: str, cfg: Config, flap_source: str | None = None,
           progress: bool = False, bag: str | None = None,
           topics: dict[str, str] | None = None, csv_path: str | None = None,
           keep_rows: int | None = None, onboard_csv: str | None = None,
           deadline: float | None = None, cycles: bool = False) -> ReplayResult:
    """Replay a MAVLink log (.tlog, .bin), a PX4 log (.ulg) or a rosbag2 bag
    of aero_node's input topics (``topics`` renames them) through the
    estimator.

    Rows stream as the log is read: into ``csv_path`` (every row), and into
    the result's ``rows`` (every row when ``keep_rows`` is None, else at most
    that many, evenly spaced; 0 keeps none), so that memory is bounded by
    what is kept, not by the log. With ``bag``, the inputs and outputs are
    also written as aero_node would have seen and published them into that
    MCAP file; with ``onboard_csv``, the node's own values found in the log
    beside the replay's (OnboardComparison.rows). The files are written
    whole or not at all, and only by a
    replay that estimated: a failure leaves what stood there before. Where
    the log's time jumps (logs concatenated, a reboot), the estimator starts
    afresh. Raises SourceError when the log cannot be read or has no flap
    samples, and FlightTimeoutError past ``deadline`` (``time.monotonic()``).
    With ``cycles``, the result keeps every cycle the accelerometer measured
    (``ReplayResult.cycles``)."""
    source = open_source(path, cfg, flap_source, topics)
    out = ReplayResult()
    extremes = Extremes()
    sinks = [RowStore(out.rows, keep_rows), extremes]
    stream = recorder = None
    estimator, done = None, False
    started = time.process_time()
    try:
        if csv_path:
            stream = CsvStream(csv_path)
            sinks.append(stream)
        recorder = BagRecorder(bag, cfg) if bag else None
        onboard = OnboardComparison(source) if OnboardComparison.applies(source) else None
        try:
            estimator, start, flap_range = _replay(source, cfg, progress, recorder, sinks,
                                                   onboard, deadline, out.cycles if cycles
                                                   else None)
        except OSError as exc:  # an output on a full disk, a log on a failing one
            raise InputError(f"{exc.filename or path}: {exc.strerror or exc}") from None
        _summarize(out, source, estimator, path, cfg, start, flap_range,
                   time.process_time() - started)
        done = out.summary["estimates"] > 0
    finally:
        if recorder is not None:
            recorder.close(keep=done)
        if stream is not None:
            stream.close(keep=done)
    out.summary.update(extremes.summary())
    if onboard is not None and (compared := onboard.summary()):
        # The node's own estimates in the log, against the replay's.
        out.summary["onboard"] = compared
    if onboard_csv and done:
        if onboard is None or not onboard.pairs:
            out.summary["warnings"].append(f"--onboard-csv {onboard_csv}: the log holds none "
                                           "of the node's own values; not written")
        else:
            write_csv(onboard_csv, ONBOARD_COLUMNS, onboard.rows())
    if recorder is not None and done:
        out.summary["bag"] = {"path": bag, "messages": dict(recorder.counts)}
    return out


class FlightTimeoutError(InputError):
    """A replay stopped at its deadline (a campaign's --flight-timeout)."""


#: Flap samples whose instants a replay evaluates at once: a grid of about
#: StripModel.BLOCK_CELLS cells at 20 strips, where numpy's per-call cost is
#: small and the temporaries stay in a core's cache.
INSTANT_BATCH = 128


def _replay(source, cfg: Config, progress: bool, recorder, sinks, onboard=None,
            deadline: float | None = None, cycles: list | None = None):
    # Without a bag (whose recorder takes each sample's outputs and the
    # diagnostics as they come), the rows' instants are evaluated in batches
    # of INSTANT_BATCH (StripModel.instants): the rows are the same, a
    # fraction of the cost (issue 38, item 7).
    batched = recorder is None
    estimator = AeroEstimator(cfg, defer_instants=batched)
    estimator.cycles = cycles
    pending: list[tuple[float, object, object]] = []  # (t, result, flap estimate)

    def flush() -> None:
        deferred = [i for i, (_, result, _) in enumerate(pending)
                    if isinstance(result, Estimate) and result.deferred is not None]
        completed = complete_instants([pending[i][1] for i in deferred], estimator.counters)
        results = [result for _, result, _ in pending]
        for i, result in zip(deferred, completed, strict=True):
            results[i] = result
        for (t, _, flap), result in zip(pending, results, strict=True):
            row = _row(t, result, flap)
            for sink in sinks:
                sink.add(row)
        pending.clear()

    bar = None
    if progress and source.size > 2_000_000:
        from tqdm import tqdm
        bar = tqdm(total=source.size, unit="B", unit_scale=True, desc="replay",
                   leave=False)
    start = None
    last_position = 0
    segment = 1  # the source's count of segments of the log's time
    flap_range = [math.inf, -math.inf]  # of the flap angle, for a source that never moves
    for n, event in enumerate(source.events()):
        t, kind, value = event.time, event.kind, event.value
        if start is None:
            start = t
        if source.counts.segments != segment:  # another piece of the log: start afresh
            segment = source.counts.segments
            estimator.start_afresh()
        if recorder is not None:
            recorder.input(event)
        result = estimator.feed(event)
        if kind == FLAP:
            if value < flap_range[0]:
                flap_range[0] = value
            if value > flap_range[1]:
                flap_range[1] = value
            if batched:
                pending.append((t - start, result, estimator.last_flap_estimate))
                if len(pending) >= INSTANT_BATCH:
                    flush()
            else:
                row = _row(t - start, result, estimator.last_flap_estimate)
                for sink in sinks:
                    sink.add(row)
            if recorder is not None:
                recorder.outputs(t, result if isinstance(result, Estimate) else None,
                                 estimator)
            if onboard is not None:
                onboard.after_flap(result)
        if n % 2000 == 0:
            if deadline is not None and time.monotonic() > deadline:
                raise FlightTimeoutError(f"stopped at its time limit (--flight-timeout), "
                                    f"{source.position() * 100 // max(source.size, 1)} % read")
            if bar is not None:
                position = source.position()
                bar.update(position - last_position)
                last_position = position
    flush()
    if bar is not None:
        bar.close()
    return estimator, start, tuple(flap_range)


def main_reason(source, estimator: AeroEstimator, cfg: Config) -> str:
    """Why a replay made no estimate, in one line: the commonest reason,
    with what the log says about it."""
    counts, refusals = source.counts, estimator.counters.refusals
    if not refusals:
        return "no flap sample gave an estimate"
    kind, n = refusals.most_common(1)[0]
    samples = estimator.counters.flap_samples
    if kind in (NO_AIRSPEED, INVALID_AIRSPEED) and not counts.events[AIRSPEED]:
        problem = source.input_problem("airspeed")
        if problem:
            return f"no airspeed: {problem}"
        return (f"the log has no airspeed ({carriers_of(AIRSPEED)}): the model needs the "
                "true airspeed")
    if kind == NOT_LOCKED:
        rate = counts.events[FLAP] / counts.duration_s if counts.duration_s > 0 else 0.0
        per_cycle = samples_a_cycle(cfg.tracker.harmonics)
        frequency = cfg.kinematics.frequency_hz or cfg.tracker.max_frequency_hz
        needed = per_cycle * frequency
        if rate < needed:
            return (f"the flap source gives {rate:.1f} samples a second: the tracker needs "
                    f"2 x (1 + tracker.harmonics) = {per_cycle} samples a cycle, {needed:.0f} "
                    f"Hz at {frequency:g} Hz flapping: log the flap source faster "
                    "(docs/aircraft.md)")
        return (f"the tracker locked on no flapping in {n} of {samples} samples (the flap "
                "angle does not follow a stroke: check the flap source and its calibration)")
    return f"{kind}, in {n} of {samples} flap samples"


def _summarize(out: ReplayResult, source, estimator: AeroEstimator, path: str,
               cfg: Config, start: float | None, flap_range: tuple[float, float],
               compute_s: float) -> None:
    source.check_flap_source()
    c, e = source.counts, estimator.counters
    calibration = estimator.calibration.state
    # What stood in for inputs the log does not have.
    assumptions = []
    if not c.events[AIRSPEED]:
        assumptions.append("no airspeed in the log: no estimate can be made")
    if not c.events[CLIMB]:
        assumptions.append("no climb rate in the log: level flight assumed (angle of "
                           "attack = attitude pitch)")
    if not c.events[ATTITUDE]:
        assumptions.append("no attitude in the log: angle of attack from "
                           "kinematics.body_pitch_deg")
    if not c.events[ACCEL]:
        assumptions.append("no accelerometer in the log: no model check, no calibration")
    assumptions += source.assumptions
    warnings = []
    warnings += source.warnings
    if source.truncated:
        warnings.append(f"{path}: truncated (the recording was cut): read what it holds")
    low, high = flap_range
    if c.events[FLAP] > 1 and low == high:
        changing = source.servo_channels_changing
        warnings.append(f"the flap source never changes ({math.degrees(low):.1f} deg in all "
                        f"{c.events[FLAP]} samples): every estimate is of a gliding wing; is it "
                        "the flap? " + (f"servo channels that change: "
                                        f"{', '.join(map(str, sorted(changing)))}" if changing
                                        else "no servo channel changes"))
    if c.duration_s > 0 and compute_s > c.duration_s:
        warnings.append(f"this configuration took {compute_s:.1f} s of computing for "
                        f"{c.duration_s:.1f} s of log: it cannot run in real time here "
                        "(wing.n_strips, model.n_time_steps, tracker.cycle_tolerance)")
    out.summary = {
        "log": path,
        "flap_source": f"{source.flap_kind}:{source.flap_arg}",
        "messages": c.messages,
        "bad_records": c.bad_records,
        "skipped_bytes": c.skipped_bytes,
        "undecodable_records": c.undecodable,
        "other_system_messages": c.other_system,
        "system_id": c.system_id,
        "duration_s": c.duration_s,
        "time_segments": c.segments,
        "time_reversals": c.time_reversals,
        "time_jumps": c.time_jumps,
        "time_outliers": c.time_outliers,
        "start_time": start,  # log time of time_s = 0
        "flap_samples": e.flap_samples,
        "rejected_flap_samples": e.rejected_flap,
        "missing_flap_samples": e.missing_flap,
        "tracker_restarts": estimator.tracker.restarts,
        "invalid_airspeed_samples": e.invalid[AIRSPEED],
        # Every input's refused samples, by kind (the diagnostics' counts).
        "invalid_samples": e.invalid_by_input(),
        "calibration": {"lift_factor": calibration.lift_factor if calibration.cycles else None,
                        "drag_area_m2": calibration.drag_area_m2 if calibration.cycles
                        else None, "cycles": calibration.cycles,
                        "cycles_set_aside": calibration.gated,
                        "refused": calibration.refused,
                        "requested": cfg.calibration.apply,
                        "applied": cfg.calibration.apply and calibration.trusted},
        "assumptions": assumptions,
        "warnings": warnings,
        "estimates": e.estimates,
        "no_estimate_samples": e.refused,
        "no_estimate_reasons": dict(e.refusals.most_common()),
        "cycle_evaluations": e.cycle_evaluations,
        "compute_s": compute_s,
        "input_events": dict(c.events),
        "message_types": dict(c.by_type.most_common()),
    }
    if not e.estimates:
        out.summary["main_reason"] = main_reason(source, estimator, cfg)


def write_replay_csv(path: str, result: ReplayResult) -> None:
    """The rows kept, one per flap sample, numbers to 7 significant digits."""
    rows = result.rows
    write_csv(path, COLUMNS, ([cell(rows[c][i], 7) for c in COLUMNS]
                              for i in range(len(rows["time_s"]))))
