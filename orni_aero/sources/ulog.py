# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Estimator inputs from a PX4 ULog file (.ulg), read with pyulog.

Mapping (uORB topic.field, the first instance of each topic):

* flap angle, ``servo:N``: actuator_outputs.output[N-1] (PWM us), through the
  same calibration keys ``mavlink.servo_*`` as SERVO_OUTPUT_RAW, of the
  instance ``mavlink.actuator_instance`` (-1: the first whose channel N
  carries a value; a fixed-wing log may have it as instance 1 only);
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

import os
from collections.abc import Iterator

import numpy as np

from orni_aero.config import Config, parse_flap_source
from orni_aero.flap_angles import flap_decoder
from orni_aero.flap_sources import FLAP_SOURCES
from orni_aero.onboard.events import FLAP, Event
from orni_aero.onboard.inputs import ulog_carriers
from orni_aero.sources.common import SourceBase, SourceCounts, SourceError

ULOG_SUFFIX = ".ulg"
#: The topics read: the flap source's, then those of the inputs' table.
TOPICS = (*dict.fromkeys(kind.ulog_topic for kind in FLAP_SOURCES.values() if kind.ulog_topic),
          *ulog_carriers())


def is_ulog(path: str) -> bool:
    return path.lower().endswith(ULOG_SUFFIX)


class UlogSource(SourceBase):
    """Reads a ULog file and yields estimator input events, as MavlinkSource
    does for MAVLink logs."""

    #: What the source is: its diagnostic status is named so.
    kind = "ulog"

    def __init__(self, path: str, cfg: Config, flap_source: str | None = None):
        self.url = path
        self.log = True
        mav = cfg.mavlink
        self.flap_kind, self.flap_arg = parse_flap_source(flap_source or mav.flap_source)
        self._flap = FLAP_SOURCES[self.flap_kind]
        if self._flap.ulog_topic is None:
            usable = " or ".join(f"{k.name}:{'N' if k.channels else 'NAME'} ({k.ulog_topic})"
                                 for k in FLAP_SOURCES.values() if k.ulog_topic)
            raise SourceError(f"{path}: a PX4 log carries no {self.flap_kind} flap source; "
                              f"use {usable}")
        self.counts = SourceCounts(max_jump_s=mav.max_time_jump_s)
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
        self._decode = flap_decoder(cfg, self._flap)  # the flap source's raw unit to angles
        self._stopped = False
        self._instance = mav.actuator_instance
        #: actuator_outputs instance -> the channels that carry a value.
        self.instances: dict[int, list[int]] = {}
        #: What the summary says stood in for fields the log lacks.
        self.assumptions: list[str] = []

    @property
    def size(self) -> int:
        return self._size

    def position(self) -> int:
        return self._size

    def _series(self) -> list[tuple[np.ndarray, str, list]]:
        """(times [s], kind, values) of each input the log holds: of each
        topic its first instance, of actuator_outputs the one chosen
        (:meth:`_actuator_instance`). A topic without a field an input needs
        is that input missing (an assumption of the summary); an airspeed
        topic without its airspeed is an error."""
        out = []
        first: dict[str, object] = {}
        actuators = []
        for data in sorted(self._ulog.data_list, key=lambda d: (d.name, d.multi_id)):
            n = len(data.data["timestamp"])
            self.counts.messages += n
            self.counts.by_type[data.name if not data.multi_id
                                else f"{data.name}[{data.multi_id}]"] += n
            if data.name == self._flap.ulog_topic:
                actuators.append(data)
            else:
                first.setdefault(data.name, data)
        chosen = self._actuator_instance(actuators)
        if chosen is not None:
            d = chosen.data
            raw = d[self._flap.ulog_field(self.flap_arg)].astype(float)
            # A PWM of 0 is an output not set (PX4 and ArduPilot alike).
            ok = np.isfinite(raw) & ((raw > 0) if self._flap.unit == "pwm_us" else True)
            times = d["timestamp"][ok] * 1e-6
            decoded = [(t, self._decode(t, r)) for t, r in zip(times.tolist(), raw[ok].tolist(),
                                                              strict=True)]
            decoded = [(t, angle) for t, angle in decoded if angle is not None]
            out.append((np.array([t for t, _ in decoded]), FLAP, [a for _, a in decoded]))
        carried = ulog_carriers()
        for name, data in first.items():
            d, t = data.data, data.data["timestamp"] * 1e-6
            try:  # a topic's inputs, all or none of them
                out += [(t, kind, values) for kind, values in
                        ((kind, carrier.values(d)) for kind, carrier in carried.get(name, ()))
                        if values is not None]
            except KeyError as exc:
                field = exc.args[0]
                if any(carrier.required for _, carrier in carried[name]):
                    raise SourceError(f"{self.url}: ULog topic {name} has no field {field} "
                                      "(the true airspeed the model needs)") from None
                self.assumptions.append(f"ULog topic {name} has no field {field}: read "
                                        "without it")
        return out

    def _actuator_instance(self, actuators: list):
        """The actuator_outputs instance of the flap channel:
        mavlink.actuator_instance, or (-1) the first whose channel carries a
        value; each instance's channels with values are kept for the error."""
        field = f"output[{self.flap_arg - 1}]"
        for data in actuators:
            d = data.data
            carrying = [i + 1 for i in range(16) if f"output[{i}]" in d
                        and np.any((d[f"output[{i}]"] > 0) & np.isfinite(d[f"output[{i}]"]))]
            self.instances[data.multi_id] = carrying
        wanted = self._instance
        for data in actuators:
            if wanted >= 0 and data.multi_id != wanted:
                continue
            if field in data.data and self.flap_arg in self.instances[data.multi_id]:
                return data
        return None

    def events(self, blocking: bool = False) -> Iterator[Event]:
        series = self._series()
        if not series:
            return
        times = np.concatenate([t for t, _, _ in series])
        which = np.concatenate([np.full(len(t), i) for i, (t, _, _) in enumerate(series)])
        index = np.concatenate([np.arange(len(t)) for t, _, _ in series])
        order = np.argsort(times, kind="stable")
        counts = self.counts

        def in_time_order():
            for k in order:
                yield float(times[k]), k
        for t, k in counts.trusted(in_time_order()):
            if self._stopped:
                return
            _, kind, values = series[which[k]]
            counts.events[kind] += 1
            yield Event(t, kind, values[index[k]])

    def stop(self) -> None:
        self._stopped = True

    def check_flap_source(self) -> None:
        if self.counts.events[FLAP]:
            return
        which = ("" if self._instance < 0 else
                 f", instance {self._instance} (mavlink.actuator_instance)")
        if self.instances:
            listing = "; ".join(
                f"instance {i}: " + (f"channels {', '.join(map(str, channels))} carry values"
                                     if channels else "no channel carries a value")
                for i, channels in sorted(self.instances.items()))
            raise SourceError(f"{self.url}: no flap samples for flap source servo:"
                              f"{self.flap_arg} (actuator_outputs{which}); {listing}")
        types = ", ".join(f"{t} {n}" for t, n in self.counts.by_type.most_common(12))
        raise SourceError(f"{self.url}: no flap samples for flap source servo:"
                          f"{self.flap_arg}: the log has no actuator_outputs; it has "
                          f"{types or 'none of ' + ', '.join(TOPICS)}")
