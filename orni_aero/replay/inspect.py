# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""``orni-aero inspect LOG``: what a log holds for estimation, before a
replay: each candidate flap source (servo channels that change, named
values, rpm) with its sample rate, its dominant frequency and amplitude and
whether the tracker can follow it; the other inputs found, with their rates;
the autopilot parameters that matter; the time span, jumps and bad records;
and the ``replay`` command line it suggests, or why this log cannot be
estimated and what to log next time.
"""

from __future__ import annotations

import math
import os
import re
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from orni_aero.aircraft import flap_decoder, servo_calibration
from orni_aero.config import Config
from orni_aero.flap_sources import FLAP_SOURCES, SERVO, FlapSourceKind
from orni_aero.mavlink.bag import BagSource, is_bag
from orni_aero.mavlink.source import SourceCounts, SourceError, is_log, open_log
from orni_aero.mavlink.ulog import is_ulog

#: Inputs by MAVLink message / DataFlash record / ULog topic (what
#: MavlinkSource, UlogSource read).
INPUT_MESSAGES = {
    "airspeed": ("VFR_HUD", "AIRSPEED", "ARSP", "CTUN", "airspeed_validated", "/airspeed"),
    "attitude": ("ATTITUDE", "ATT", "vehicle_attitude", "/imu"),
    "climb rate": ("VFR_HUD", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "XKF1", "BARO",
                   "vehicle_local_position", "/velocity"),
    "accelerometer": ("SCALED_IMU", "SCALED_IMU2", "HIGHRES_IMU", "IMU", "sensor_combined",
                      "/imu"),
    "air data": ("SCALED_PRESSURE", "BARO", "vehicle_air_data", "/air_pressure"),
}
#: Autopilot parameters that matter here: ArduPilot's output functions, the
#: stream rates of the servo outputs, attitude, VFR_HUD and IMU groups, what
#: is logged and how fast the loop runs; PX4's output functions and logging
#: profile.
PARAMETERS = re.compile(r"SERVO\d+_FUNCTION|SR\d_(RC_CHAN|EXTRA1|EXTRA2|RAW_SENS)|"
                        r"LOG_BITMASK|SCHED_LOOP_RATE|PWM_(MAIN|AUX)_FUNC\d+|SDLOG_PROFILE")
#: At most this many samples of each candidate are kept (evenly thinned).
MAX_SAMPLES = 200_000


@dataclass
class Series:
    """One candidate flap source's samples: times [s] and angles [rad]."""

    spec: str
    times: list = field(default_factory=list)
    values: list = field(default_factory=list)

    def add(self, t: float, value: float) -> None:
        if len(self.times) < MAX_SAMPLES:
            self.times.append(t)
            self.values.append(value)


def spectrum(times: np.ndarray, angles: np.ndarray) -> tuple[float, float]:
    """Dominant frequency [Hz] and its amplitude [rad] of irregular samples,
    resampled uniformly at their median interval (Hann window, zero mean)."""
    if times.size < 16:
        return math.nan, 0.0
    dt = float(np.median(np.diff(times)))
    if not dt > 0:
        return math.nan, 0.0
    grid = np.arange(times[0], times[-1], dt)
    if grid.size < 16:
        return math.nan, 0.0
    uniform = np.interp(grid, times, angles)
    uniform = uniform - uniform.mean()
    window = np.hanning(grid.size)
    power = np.abs(np.fft.rfft(uniform * window))
    frequencies = np.fft.rfftfreq(grid.size, dt)
    power[0] = 0.0
    k = int(np.argmax(power))
    return float(frequencies[k]), float(2.0 * power[k] / window.sum())


def inspect(path: str, cfg: Config) -> dict:
    """The report of a log or bag (raises SourceError for one it cannot read)."""
    if is_bag(path):
        return _inspect_bag(path, cfg)
    if is_ulog(path):
        return _inspect_ulog(path, cfg)
    if not is_log(path):
        what = "not a log type known here" if os.path.exists(path) else "no such log file"
        raise SourceError(f"{path}: {what} (inspect reads .tlog, .bin, .log, .ulg and rosbag2 "
                          "bags)")
    return _inspect_mavlink(path, cfg)


def _inspect_mavlink(path: str, cfg: Config) -> dict:
    connection = open_log(path)
    dataflash = not path.lower().endswith(".tlog")
    counts = SourceCounts(max_jump_s=cfg.mavlink.max_time_jump_s)
    types: Counter = Counter()
    raw: dict[str, tuple[FlapSourceKind, Series]] = {}  # each candidate's raw values
    parameters: dict[str, float] = {}
    bad = 0

    def messages():
        nonlocal bad
        while True:
            try:
                msg = connection.recv_msg()
            except Exception:  # a record pymavlink cannot decode
                bad += 1
                continue
            if msg is None:
                return
            mtype = msg.get_type()
            if mtype == "BAD_DATA" or mtype.startswith("UNKNOWN_"):
                bad += 1
                continue
            t = getattr(msg, "_timestamp", None)
            if t is None or not math.isfinite(t):
                continue
            yield t, msg, mtype
    for t, msg, mtype in counts.trusted(messages()):
        types[mtype] += 1
        for kind in FLAP_SOURCES.values():
            for argument, value in kind.all_in(msg, mtype):
                if value is not None:
                    spec = f"{kind.name}:{argument}"
                    raw.setdefault(spec, (kind, Series(spec)))[1].add(t, value)
        if mtype in ("PARAM_VALUE", "PARM"):
            name = msg.param_id if mtype == "PARAM_VALUE" else msg.Name
            name = name.decode(errors="replace") if isinstance(name, bytes) else str(name)
            name = name.rstrip("\x00")
            if PARAMETERS.fullmatch(name):
                parameters[name] = float(msg.param_value if mtype == "PARAM_VALUE"
                                         else msg.Value)
    series = {}
    for spec, (kind, values) in raw.items():  # the angles, decoded as MavlinkSource does
        if kind.unit == "rpm" and not max(values.values) > 0:
            continue  # a motor that never turned
        decode, angles = flap_decoder(cfg, kind), Series(spec)
        for t, value in zip(values.times, values.values, strict=True):
            angle = decode(t, value)
            if angle is not None:
                angles.add(t, angle)
        series[spec] = angles
    return _report(path, cfg, counts, types, bad, series, parameters,
                   "DataFlash" if dataflash else "MAVLink telemetry")


def _inspect_ulog(path: str, cfg: Config) -> dict:
    try:
        from pyulog import ULog
        ulog = ULog(path)
    except ImportError:
        raise SourceError(f"{path}: reading PX4 logs needs pyulog (pip install pyulog)") \
            from None
    except Exception as exc:  # pyulog raises many kinds for a corrupt file
        raise SourceError(f"{path}: not a readable ULog file: {exc}") from None
    calibration = servo_calibration(cfg)
    counts = SourceCounts(max_jump_s=cfg.mavlink.max_time_jump_s)
    types: Counter = Counter()
    series: dict[str, Series] = {}
    times = []
    for data in ulog.data_list:
        t = data.data["timestamp"] * 1e-6
        types[data.name] += len(t)
        times.append(t)
        if data.name == SERVO.ulog_topic:
            for channel in range(1, SERVO.channels + 1):
                values = data.data.get(SERVO.ulog_field(channel))
                if values is None:
                    continue
                ok = (values > 0) & np.isfinite(values)
                if ok.any():
                    spec = f"servo:{channel}" + (f" (mavlink.actuator_instance={data.multi_id})"
                                                 if data.multi_id else "")
                    s = series.setdefault(spec, Series(spec))
                    s.times.extend(t[ok].tolist())
                    s.values.extend(calibration.angle(values[ok]).tolist())
    if times:  # the log's time, as a replay trusts it
        for _ in counts.trusted((float(t), None) for t in np.sort(np.concatenate(times))):
            pass
    parameters = {k: float(v) for k, v in ulog.initial_parameters.items()
                  if PARAMETERS.fullmatch(k)}
    return _report(path, cfg, counts, types, 0, series, parameters, "PX4 ULog")


def _inspect_bag(path: str, cfg: Config) -> dict:
    source = BagSource(path, cfg)
    counts = source.counts
    series = Series(f"joint {cfg.inputs.flap_joint}")
    kinds: Counter = Counter()
    for event in source.events():
        kinds[event.kind] += 1
        if event.kind == "flap":
            series.add(event.time, event.value)
    types = Counter({topic: n for topic, n in counts.by_type.items()})
    report = _report(path, cfg, counts, types, counts.bad_records,
                     {series.spec: series} if series.times else {}, {}, "rosbag2")
    report["topics"] = dict(source.report.channels)
    return report


def _report(path: str, cfg: Config, counts: SourceCounts, types: Counter, bad: int,
            series: dict[str, Series], parameters: dict, kind: str) -> dict:
    t = cfg.tracker
    per_cycle = 2 * (1 + t.harmonics)
    candidates = []
    for s in series.values():
        times, values = np.asarray(s.times), np.asarray(s.values)
        if times.size < 2 or float(np.ptp(values)) == 0.0:
            continue  # never changes: no flapping to follow
        span = float(times[-1] - times[0])
        rate = (times.size - 1) / span if span > 0 else 0.0
        frequency, amplitude = spectrum(times, values)
        needed = per_cycle * frequency if math.isfinite(frequency) else math.inf
        reasons = []
        if not (t.min_frequency_hz <= frequency <= t.max_frequency_hz):
            reasons.append(f"dominant frequency {frequency:.2f} Hz outside tracker's "
                           f"{t.min_frequency_hz:g}-{t.max_frequency_hz:g} Hz")
        if math.degrees(amplitude) < t.min_amplitude_deg:
            reasons.append(f"amplitude {math.degrees(amplitude):.1f} deg below "
                           f"tracker.min_amplitude_deg ({t.min_amplitude_deg:g})")
        if rate < needed:
            reasons.append(f"{rate:.1f} samples a second where {per_cycle} a cycle, "
                           f"{needed:.0f} Hz, are needed")
        candidates.append({"flap_source": s.spec, "samples": int(times.size),
                           "rate_hz": rate, "dominant_frequency_hz": frequency,
                           "amplitude_deg": math.degrees(amplitude),
                           "samples_per_cycle": rate / frequency if frequency > 0 else None,
                           "trackable": not reasons, "why_not": reasons})
    candidates.sort(key=lambda c: (not c["trackable"], -c["amplitude_deg"]))
    duration = counts.duration_s
    inputs = {}
    for name, messages in INPUT_MESSAGES.items():
        found = {m: types[m] for m in messages if types[m]}
        if found:
            inputs[name] = {m: {"messages": n, "rate_hz": n / duration if duration else None}
                            for m, n in found.items()}
    report = {"log": path, "kind": kind, "duration_s": duration,
              "time_segments": counts.segments, "time_jumps": counts.time_jumps,
              "time_reversals": counts.time_reversals, "time_outliers": counts.time_outliers,
              "bad_records": bad, "messages": dict(types.most_common()),
              "flap_sources": candidates, "inputs": inputs, "parameters": parameters}
    report.update(_suggestion(path, candidates, inputs, per_cycle))
    return report


def _suggestion(path: str, candidates: list, inputs: dict, per_cycle: int) -> dict:
    """The replay command line, or why this log cannot be estimated and what
    to log next time."""
    problems = []
    if "airspeed" not in inputs:
        problems.append("no airspeed: log VFR_HUD or AIRSPEED (ArduPilot: an airspeed sensor, "
                        "ARSP; PX4: airspeed_validated)")
    trackable = [c for c in candidates if c["trackable"]]
    if not trackable:
        if candidates:
            best = candidates[0]
            problems.append(f"no flap source the tracker can follow (best: {best['flap_source']}: "
                            + "; ".join(best["why_not"]) + f"): log the flap source at "
                            f"{per_cycle} or more samples a flap cycle (docs/aircraft.md)")
        else:
            problems.append("no flap source changes in this log: log the flapping servo's "
                            "output (SERVO_OUTPUT_RAW / RCOU, actuator_outputs) or a hinge "
                            "sensor as NAMED_VALUE_FLOAT (docs/aircraft.md)")
    if problems:
        return {"estimable": False, "why_not": problems}
    best = trackable[0]
    spec = best["flap_source"].split(" (")[0]
    command = ["orni-aero", "replay", path]
    if spec.startswith(tuple(f"{kind}:" for kind in FLAP_SOURCES)):
        command += ["--flap-source", spec]
    if "mavlink.actuator_instance=" in best["flap_source"]:
        instance = best["flap_source"].split("=")[1].rstrip(")")
        command += ["--set", f"mavlink.actuator_instance={instance}"]
    return {"estimable": True, "suggested_command": " ".join(command)}
