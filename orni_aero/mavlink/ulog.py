"""Estimator inputs from a PX4 ULog file (.ulg), read with pyulog.

Mapping (uORB topic.field, instance 0):

* flap angle, ``servo:N``: actuator_outputs.output[N-1] (PWM us), through the
  same calibration keys ``mavlink.servo_*`` as SERVO_OUTPUT_RAW;
* airspeed: airspeed_validated.true_airspeed_m_s;
* attitude: vehicle_attitude.q (w, x, y, z; FRD body to NED), as roll, pitch
  and yaw;
* climb rate: -vehicle_local_position.vz (NED: down positive);
* air data: vehicle_air_data.baro_pressure_pa and .baro_temp_celcius (PX4's
  spelling);
* specific force: sensor_combined.accelerometer_m_s2 (FRD), as REP 103 FLU.

Times are the topics' ``timestamp`` (microseconds since boot). pyulog reads
the whole file before the first sample (it has no streaming reader); the
events are then given in time order.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator

import numpy as np

from orni_aero.config import Config, parse_flap_source
from orni_aero.mavlink.source import (
    ACCEL,
    AIRSPEED,
    ATTITUDE,
    CLIMB,
    FLAP,
    PRESSURE,
    TEMPERATURE,
    Event,
    SourceCounts,
    SourceError,
)

ULOG_SUFFIX = ".ulg"
TOPICS = ("actuator_outputs", "airspeed_validated", "vehicle_attitude",
          "vehicle_local_position", "vehicle_air_data", "sensor_combined")


def is_ulog(path: str) -> bool:
    return path.lower().endswith(ULOG_SUFFIX)


def euler_of_quaternion(w, x, y, z):
    """(roll, pitch, yaw) [rad] of unit quaternions (ZYX, aerospace)."""
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


class UlogSource:
    """Reads a ULog file and yields estimator input events, as MavlinkSource
    does for MAVLink logs."""

    def __init__(self, path: str, cfg: Config, flap_source: str | None = None):
        self.url = path
        self.log = True
        self.link = None
        mav = cfg.mavlink
        self.flap_kind, self.flap_arg = parse_flap_source(flap_source or mav.flap_source)
        if self.flap_kind != "servo":
            raise SourceError(f"{path}: a PX4 log's flap source is actuator_outputs; use "
                              "servo:N")
        self.counts = SourceCounts()
        if not os.path.isfile(path):
            raise SourceError(f"{path}: no such log file")
        self._size = os.path.getsize(path)
        try:
            from pyulog import ULog
        except ImportError:
            raise SourceError(f"{path}: reading PX4 logs needs pyulog (pip install "
                              "pyulog)") from None
        try:
            self._ulog = ULog(path, list(TOPICS))
        except Exception as exc:  # pyulog raises many kinds for a corrupt file
            raise SourceError(f"{path}: not a readable ULog file: {exc}") from None
        pwm = (mav.servo_pwm_min_us, mav.servo_pwm_max_us)
        angle = (math.radians(mav.servo_angle_min_deg), math.radians(mav.servo_angle_max_deg))
        self._angle_per_us = (angle[1] - angle[0]) / (pwm[1] - pwm[0])
        self._angle_at_zero = angle[0] - pwm[0] * self._angle_per_us
        self._stopped = False

    @property
    def size(self) -> int:
        return self._size

    def position(self) -> int:
        return self._size

    def _series(self) -> list[tuple[np.ndarray, str, list]]:
        """(times [s], kind, values) of each input the log holds."""
        out = []
        for data in self._ulog.data_list:
            if data.multi_id != 0:
                continue
            d, name = data.data, data.name
            n = len(d["timestamp"])
            self.counts.messages += n
            self.counts.by_type[name] += n
            t = d["timestamp"] * 1e-6
            if name == "actuator_outputs":
                field = f"output[{self.flap_arg - 1}]"
                if field in d:
                    pwm = d[field].astype(float)
                    ok = (pwm > 0) & np.isfinite(pwm)
                    out.append((t[ok], FLAP, list(self._angle_at_zero
                                                  + pwm[ok] * self._angle_per_us)))
            elif name == "airspeed_validated":
                out.append((t, AIRSPEED, list(d["true_airspeed_m_s"].astype(float))))
            elif name == "vehicle_attitude":
                roll, pitch, yaw = euler_of_quaternion(*(d[f"q[{i}]"].astype(float)
                                                         for i in range(4)))
                out.append((t, ATTITUDE, list(zip(roll, pitch, yaw, strict=True))))
            elif name == "vehicle_local_position":
                out.append((t, CLIMB, list(-d["vz"].astype(float))))
            elif name == "vehicle_air_data":
                out.append((t, PRESSURE, list(d["baro_pressure_pa"].astype(float))))
                if "baro_temp_celcius" in d:
                    out.append((t, TEMPERATURE, list(d["baro_temp_celcius"].astype(float))))
            elif name == "sensor_combined":
                x, y, z = (d[f"accelerometer_m_s2[{i}]"].astype(float) for i in range(3))
                out.append((t, ACCEL, list(zip(x, -y, -z, strict=True))))
        return out

    def events(self, blocking: bool = False) -> Iterator[Event]:
        series = self._series()
        if not series:
            return
        times = np.concatenate([t for t, _, _ in series])
        which = np.concatenate([np.full(len(t), i) for i, (t, _, _) in enumerate(series)])
        index = np.concatenate([np.arange(len(t)) for t, _, _ in series])
        order = np.argsort(times, kind="stable")
        counts = self.counts
        for k in order:
            if self._stopped:
                return
            t = float(times[k])
            _, kind, values = series[which[k]]
            counts.note_time(t)
            counts.events[kind] += 1
            yield Event(t, kind, values[index[k]])

    def stop(self) -> None:
        self._stopped = True

    def check_flap_source(self) -> None:
        if self.counts.events[FLAP] == 0:
            types = ", ".join(f"{t} {n}" for t, n in self.counts.by_type.most_common(12))
            raise SourceError(f"{self.url}: no flap samples for flap source servo:"
                              f"{self.flap_arg} (actuator_outputs); the log has "
                              f"{types or 'none of ' + ', '.join(TOPICS)}")
