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
import shlex
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from orni_aero.config import Config
from orni_aero.flap_angles import flap_decoder, servo_calibration
from orni_aero.flap_sources import FLAP_SOURCES, SERVO, FlapSourceKind
from orni_aero.onboard.inputs import messages_by_label
from orni_aero.onboard.tracker import samples_a_cycle
from orni_aero.sources.bag import BagSource, is_bag
from orni_aero.sources.common import SourceCounts, SourceError
from orni_aero.sources.mavlink_logs import ONBOARD_VALUE_TYPES, is_log, onboard_value, open_log
from orni_aero.sources.ulog import is_ulog

#: Inputs by MAVLink message / DataFlash record / ULog topic / bag topic
#: (what MavlinkSource, UlogSource, BagSource read: the inputs' table).
INPUT_MESSAGES = messages_by_label()
#: Autopilot parameters that matter here: ArduPilot's output functions, the
#: stream rates of the servo outputs, attitude, VFR_HUD and IMU groups, what
#: is logged and how fast the loop runs; PX4's output functions and logging
#: profile.
PARAMETERS = re.compile(r"SERVO\d+_FUNCTION|SR\d_(RC_CHAN|EXTRA1|EXTRA2|RAW_SENS)|"
                        r"LOG_BITMASK|SCHED_LOOP_RATE|PWM_(MAIN|AUX)_FUNC\d+|SDLOG_PROFILE")
#: ArduPilot's SERVOn_FUNCTION values (SRV_Channel::Aux_servo_function_t):
#: what a servo channel drives, for a log whose flap source is not found.
SERVO_FUNCTIONS = {
    0: "disabled", 1: "RC pass-through", 2: "flap", 3: "auto flap", 4: "aileron",
    6: "mount pan", 7: "mount tilt", 8: "mount roll", 10: "camera trigger",
    16: "left spoiler", 17: "right spoiler", 19: "elevator", 21: "rudder",
    24: "left flaperon", 25: "right flaperon", 26: "ground steering", 27: "parachute",
    28: "gripper", 29: "landing gear", 30: "engine run enable", 31: "heli RSC",
    **{33 + i: f"motor {1 + i}" for i in range(8)}, 41: "motor tilt",
    **{51 + i: f"RC input {1 + i}" for i in range(16)}, 67: "ignition", 69: "starter",
    70: "throttle", 73: "left throttle", 74: "right throttle", 75: "left tilt motor",
    76: "right tilt motor", 77: "left elevon", 78: "right elevon", 79: "left V-tail",
    80: "right V-tail", 81: "boost throttle", **{82 + i: f"motor {9 + i}" for i in range(4)},
}


def servo_function(parameters: dict, channel: int) -> str | None:
    """What servo ``channel`` drives by the log's SERVOn_FUNCTION, e.g.
    'SERVO3_FUNCTION=70, throttle' (None where the log does not say)."""
    value = parameters.get(f"SERVO{channel}_FUNCTION")
    if value is None:
        return None
    name = SERVO_FUNCTIONS.get(int(value), "a function not named here")
    return f"SERVO{channel}_FUNCTION={int(value)}, {name}"


def vehicle_type(msg) -> str | None:
    """A HEARTBEAT's MAV_TYPE by its name (MAV_TYPE_FIXED_WING)."""
    from pymavlink.dialects.v20 import common
    entry = common.enums["MAV_TYPE"].get(getattr(msg, "type", -1))
    return entry.name if entry is not None else None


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
    vehicle: list[str] = []  # the first vehicle HEARTBEAT's MAV_TYPE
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
    onboard: Counter = Counter()  # the node's own estimates in the log, by name
    component = cfg.mavlink.source_component
    for t, msg, mtype in counts.trusted(messages()):
        types[mtype] += 1
        if mtype in ONBOARD_VALUE_TYPES and (own := onboard_value(msg, mtype, component)):
            onboard[own[1]] += 1
            continue  # no flap source
        for kind in FLAP_SOURCES.values():
            for argument, value in kind.all_in(msg, mtype):
                if value is not None:
                    spec = f"{kind.name}:{argument}"
                    raw.setdefault(spec, (kind, Series(spec)))[1].add(t, value)
        if mtype == "HEARTBEAT" and not vehicle and getattr(msg, "type", None) != 6 \
                and msg.get_srcSystem() not in (0, 255):  # 6: a ground station
            vehicle.append(vehicle_type(msg) or f"MAV_TYPE {msg.type}")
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
    report = _report(path, cfg, counts, types, bad, series, parameters,
                     "DataFlash" if dataflash else "MAVLink telemetry",
                     vehicle[0] if vehicle else None)
    report["onboard_values"] = dict(onboard)
    return report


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
    read = source.report
    report["topics"] = dict(read.channels)
    report["topic_messages"] = dict(read.messages)
    report["span_s"] = read.span_s  # of every message, wanted or not
    report["truncated"] = source.truncated
    if not counts.messages:
        report["duration_s"] = read.span_s
    report["warnings"] = list(source.warnings)
    if source.truncated:
        report["warnings"].append("truncated: the recording was cut (no footer); what its "
                                  "whole chunks hold was read")
    for name in ("flap_state", "airspeed"):
        problem = source.input_problem(name)
        if problem:
            report.setdefault("why_not", []).insert(0, problem)
            report["estimable"] = False
    return report


def _report(path: str, cfg: Config, counts: SourceCounts, types: Counter, bad: int,
            series: dict[str, Series], parameters: dict, kind: str,
            vehicle: str | None = None) -> dict:
    t = cfg.tracker
    per_cycle = samples_a_cycle(t.harmonics)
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
        channel = s.spec.split(" ")[0].partition("servo:")[2]
        flapping = (t.min_frequency_hz <= frequency <= t.max_frequency_hz
                    and math.degrees(amplitude) >= t.min_amplitude_deg)
        candidates.append({"flap_source": s.spec, "samples": int(times.size),
                           "function": servo_function(parameters, int(channel))
                           if channel.isdigit() else None, "flapping": flapping,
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
              "flap_sources": candidates, "inputs": inputs, "parameters": parameters,
              "vehicle_type": vehicle}
    report.update(_suggestion(path, candidates, inputs, per_cycle, vehicle,
                              t.min_frequency_hz))
    return report


def _suggestion(path: str, candidates: list, inputs: dict, per_cycle: int,
                vehicle: str | None, min_frequency_hz: float) -> dict:
    """The replay command line, or why this log cannot be estimated and what
    to log next time (faster logging only where a source does flap, or
    where the log is too slow to tell)."""
    problems = []
    if "airspeed" not in inputs:
        problems.append("no airspeed: log VFR_HUD or AIRSPEED (ArduPilot: an airspeed sensor, "
                        "ARSP; PX4: airspeed_validated)")
    trackable = [c for c in candidates if c["trackable"]]
    flapping = [c for c in candidates if c["flapping"]]
    fastest = max((c["rate_hz"] for c in candidates), default=0.0)
    aircraft = f" (the vehicle's HEARTBEAT: {vehicle})" if vehicle else ""
    if trackable:
        pass
    elif flapping:
        best = flapping[0]
        problems.append(f"no flap source the tracker can follow (best: {best['flap_source']}: "
                        + "; ".join(best["why_not"]) + f"): log the flap source at "
                        f"{per_cycle} or more samples a flap cycle (docs/aircraft.md)")
    elif candidates:
        moving = ", ".join(f"{c['flap_source']} ({c['function'] + '; ' if c['function'] else ''}"
                           f"{c['dominant_frequency_hz']:.2f} Hz, {c['amplitude_deg']:.1f} deg)"
                           for c in candidates[:6])
        problem = (f"nothing in this log flaps{aircraft}: the outputs that change ({moving}) "
                   "move slowly or by little, as a fixed wing's controls do")
        if fastest < per_cycle * min_frequency_hz:
            problem += (f"; logged at {fastest:.1f} samples a second at most, the log could "
                        f"not show a flap faster than {fastest / 2:.1f} Hz: if this aircraft "
                        f"flaps, log its flap source at {per_cycle} or more samples a flap "
                        "cycle (docs/aircraft.md)")
        problems.append(problem)
    else:
        problems.append(f"no flap source changes in this log{aircraft}: log the flapping "
                        "servo's output (SERVO_OUTPUT_RAW / RCOU, actuator_outputs) or a hinge "
                        "sensor as NAMED_VALUE_FLOAT (docs/aircraft.md)")
    if problems:
        return {"estimable": False, "why_not": problems}
    best = trackable[0]
    spec = best["flap_source"].split(" (")[0]
    options = []
    if spec.startswith(tuple(f"{kind}:" for kind in FLAP_SOURCES)):
        options += ["--flap-source", spec]
    if "mavlink.actuator_instance=" in best["flap_source"]:
        instance = best["flap_source"].split("=")[1].rstrip(")")
        options += ["--set", f"mavlink.actuator_instance={instance}"]
    # Quoted for a POSIX shell; a path that starts with a dash comes after
    # "--", the end of the options.
    command = ["orni-aero", "replay", *options, "--", path] if path.startswith("-") \
        else ["orni-aero", "replay", path, *options]
    return {"estimable": True, "suggested_command": shlex.join(command)}
