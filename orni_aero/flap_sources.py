# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Where a flap angle comes from: one table entry per kind of flap source.

``mavlink.flap_source`` names one, ``KIND:ARGUMENT``:

* ``servo:N``: the PWM of servo output N (SERVO_OUTPUT_RAW.servoN_raw,
  DataFlash RCOU.CN, PX4 actuator_outputs.output[N-1]), through the linear
  PWM calibration ``mavlink.servo_*`` (:class:`PwmCalibration`);
* ``named:NAME``: NAMED_VALUE_FLOAT of that name, the angle in rad;
* ``rpm:N``: the rpm of motor N (RPM.rpmN for the two sensors, else
  ESC_TELEMETRY; DataFlash RPM.rpmN or ESC.RPM of instance N-1): a crank
  whose phase is integrated from rpm / gear ratio gives
  ``crank_mean + crank_amplitude*sin(phase)`` (:class:`Crank`).

Each :class:`FlapSourceKind` holds what every part of the package needs of
its kind: the spec's form and channel range (``config``), its MAVLink
messages with their fields, stream group and autopilot-time field (the
sources and the link), its DataFlash records and ULog topic (the log
readers), its raw unit (the decoder ``flap_angles`` builds), its encoder (the
synthetic logs) and every source a message holds (``inspect``). A fourth
kind is a fourth entry here, its test in test/test_flap_sources.py and a
row in docs/mavlink.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

#: A raw value of a message, or None: the message does not carry this source
#: (another motor's ESC telemetry, another name) or the channel is not set.
RawValue = Callable[[Any], "float | None"]
#: MAVLink data-stream groups (REQUEST_DATA_STREAM), as ArduPilot files the
#: flap messages under them.
MAV_DATA_STREAM_RC_CHANNELS, MAV_DATA_STREAM_EXTRA3 = 3, 12
#: PWM values that say "channel not set".
UNSET_PWM = (0, 65535)


@dataclass(frozen=True)
class FlapMessage:
    """A MAVLink message a flap source comes in: its data-stream group and
    the field of the autopilot's time it carries ((field, seconds per unit,
    wrap-around in its units or 0), or None)."""

    data_stream: int
    autopilot_time: tuple[str, float, int] | None


@dataclass(frozen=True)
class FlapSourceKind:
    """One kind of flap source.

    Attributes:
        name: the spec's kind, before the colon.
        form: how the spec is written, for errors and help.
        channels: N's range 1..channels, or None: the argument is a NAME of
            1 to ``max_name`` printable characters.
        unit: what its raw values are: "pwm_us" (through the servo
            calibration), "rad" (the angle itself) or "rpm" (a crank).
        messages: MAVLink messages of this kind, by type.
        mavlink: for an argument, {message type: raw value of the message}.
        dataflash: for an argument, {record type: raw value}; None: a
            DataFlash log cannot carry it (``dataflash_missing`` says so).
        ulog_topic, ulog_field: the PX4 topic and, for an argument, its
            field; None: a PX4 log cannot carry it.
        stream_message: for an argument, the MAVLink message to ask the
            autopilot for (``mavlink.stream_rates``'s "flap").
        encode: (pymavlink MAVLink, time [s], raw value, argument) -> the
            message a synthetic log holds.
        all_in: (message, type) -> [(argument, raw value)] of every source
            of this kind the message holds, set or not (``inspect``).
    """

    name: str
    form: str
    channels: int | None
    unit: str
    messages: MappingProxyType
    mavlink: Callable[[Any], dict[str, RawValue]]
    dataflash: Callable[[Any], dict[str, RawValue]] | None
    dataflash_missing: str
    ulog_topic: str | None
    ulog_field: Callable[[Any], str] | None
    stream_message: Callable[[Any], str]
    encode: Callable[[Any, float, float, Any], Any]
    all_in: Callable[[Any, str], list]
    max_name: int = 10

    def check(self, argument: str) -> int | str | None:
        """The spec's argument as this kind takes it, or None if invalid."""
        if self.channels is not None:
            if argument.isascii() and argument.isdigit() \
                    and 1 <= int(argument) <= self.channels:
                return int(argument)
            return None
        if 1 <= len(argument) <= self.max_name and argument.isprintable():
            return argument
        return None


# --- servo:N ------------------------------------------------------------------------


def _pwm(value) -> float | None:
    return None if not value or value in UNSET_PWM else float(value)


def _field_reader(message: str, name: str) -> dict[str, RawValue]:
    """{message: the PWM of its field ``name``} (the name made once, not per
    message)."""
    return {message: lambda m: _pwm(getattr(m, name, 0))}


def _servo_encode(mav, t: float, pwm: float, channel: int):
    channels = [1500] * 16
    channels[channel - 1] = int(round(pwm))
    return mav.servo_output_raw_encode(int(t * 1e6) & 0xFFFFFFFF, 0, *channels)


def _servo_all(msg, mtype: str) -> list:
    if mtype == "SERVO_OUTPUT_RAW":
        return [(n, _pwm(getattr(msg, f"servo{n}_raw", 0))) for n in range(1, 17)]
    if mtype == "RCOU":
        return [(n, _pwm(getattr(msg, f"C{n}", 0))) for n in range(1, 17)]
    return []


SERVO = FlapSourceKind(
    name="servo", form="servo:N (N 1-16, a SERVO_OUTPUT_RAW channel)", channels=16,
    unit="pwm_us",
    messages=MappingProxyType({"SERVO_OUTPUT_RAW": FlapMessage(
        MAV_DATA_STREAM_RC_CHANNELS, ("time_usec", 1e-6, 2**32))}),  # uint32: 71.6 min
    mavlink=lambda n: _field_reader("SERVO_OUTPUT_RAW", f"servo{n}_raw"),
    dataflash=lambda n: _field_reader("RCOU", f"C{n}"),
    dataflash_missing="",
    ulog_topic="actuator_outputs", ulog_field=lambda n: f"output[{n - 1}]",
    stream_message=lambda n: "SERVO_OUTPUT_RAW",
    encode=_servo_encode, all_in=_servo_all)


# --- named:NAME -----------------------------------------------------------------------


def _name_of(msg) -> str:
    name = msg.name.decode(errors="replace") if isinstance(msg.name, bytes) else msg.name
    return name.rstrip("\x00")


NAMED = FlapSourceKind(
    name="named", form="named:NAME (1-10 characters)", channels=None, unit="rad",
    messages=MappingProxyType({"NAMED_VALUE_FLOAT": FlapMessage(
        MAV_DATA_STREAM_EXTRA3, ("time_boot_ms", 1e-3, 0))}),
    mavlink=lambda name: {"NAMED_VALUE_FLOAT":
                          lambda m: float(m.value) if _name_of(m) == name else None},
    dataflash=None, dataflash_missing="a DataFlash log has no NAMED_VALUE_FLOAT; use "
                                      "servo:N or rpm:N",
    ulog_topic=None, ulog_field=None,
    stream_message=lambda name: "NAMED_VALUE_FLOAT",
    encode=lambda mav, t, angle, name: mav.named_value_float_encode(
        int(t * 1000) & 0xFFFFFFFF, name.encode(), float(angle)),
    all_in=lambda m, mtype: ([(_name_of(m), float(m.value))]
                             if mtype == "NAMED_VALUE_FLOAT" else []))


# --- rpm:N ----------------------------------------------------------------------------


def _esc_group(motor: int) -> str:
    return "ESC_TELEMETRY_1_TO_4" if motor <= 4 else "ESC_TELEMETRY_5_TO_8"


def _rpm_mavlink(motor: int) -> dict[str, RawValue]:
    """RPM for its two sensors, and the ESC telemetry of motor N's four."""
    out: dict[str, RawValue] = {}
    if motor <= 2:
        out["RPM"] = lambda m: float(getattr(m, f"rpm{motor}"))
    out[_esc_group(motor)] = lambda m: float(m.rpm[(motor - 1) % 4])
    return out


def _rpm_encode(mav, t: float, rpm: float, motor: int):
    if motor <= 2:  # the RPM message has two sensors
        return mav.rpm_encode(*([rpm, 0.0] if motor == 1 else [0.0, rpm]))
    rpms = [0, 0, 0, 0]  # motors 3..8: ESC telemetry, four motors a message
    rpms[(motor - 1) % 4] = int(round(rpm))
    encode = mav.esc_telemetry_1_to_4_encode if motor <= 4 else mav.esc_telemetry_5_to_8_encode
    return encode([0] * 4, [0] * 4, [0] * 4, [0] * 4, rpms, [0] * 4)


def _rpm_all(msg, mtype: str) -> list:
    if mtype == "RPM":
        return [(n, float(getattr(msg, f"rpm{n}", 0) or 0)) for n in (1, 2)]
    if mtype in ("ESC_TELEMETRY_1_TO_4", "ESC_TELEMETRY_5_TO_8"):
        first = 1 if mtype.endswith("1_TO_4") else 5
        return [(first + i, float(v)) for i, v in enumerate(msg.rpm)]
    if mtype == "ESC":
        return [(int(getattr(msg, "Instance", 0)) + 1, float(msg.RPM))]
    return []


RPM = FlapSourceKind(
    name="rpm", form="rpm:N (N 1-8, RPM sensor 1-2 or ESC 1-8)", channels=8, unit="rpm",
    messages=MappingProxyType({name: FlapMessage(MAV_DATA_STREAM_EXTRA3, None) for name in
                               ("RPM", "ESC_TELEMETRY_1_TO_4", "ESC_TELEMETRY_5_TO_8")}),
    mavlink=_rpm_mavlink,
    dataflash=lambda n: {
        "RPM": lambda m: (None if getattr(m, f"rpm{n}", None) is None
                          else float(getattr(m, f"rpm{n}"))),
        "ESC": lambda m: float(m.RPM) if getattr(m, "Instance", -1) == n - 1 else None},
    dataflash_missing="",
    ulog_topic=None, ulog_field=None,
    stream_message=lambda n: "RPM" if n <= 2 else _esc_group(n),
    encode=_rpm_encode, all_in=_rpm_all)


#: The kinds, by name.
FLAP_SOURCES: MappingProxyType[str, FlapSourceKind] = MappingProxyType(
    {kind.name: kind for kind in (SERVO, NAMED, RPM)})
#: How a spec is written, every kind.
FLAP_SOURCE_FORMS = (", ".join(kind.form for kind in list(FLAP_SOURCES.values())[:-1])
                     + ", or " + list(FLAP_SOURCES.values())[-1].form)


def parse(spec: str) -> tuple[str, int | str] | None:
    """``servo:3`` -> ("servo", 3); ``named:FLAP`` -> ("named", "FLAP"); None
    for a spec of no kind (config turns that into its error)."""
    if not isinstance(spec, str):
        return None
    name, sep, argument = spec.partition(":")
    kind = FLAP_SOURCES.get(name)
    if not sep or kind is None:
        return None
    value = kind.check(argument)
    return None if value is None else (name, value)


def flap_messages() -> dict[str, FlapMessage]:
    """Every MAVLink message a flap source of any kind comes in."""
    return {mtype: message for kind in FLAP_SOURCES.values()
            for mtype, message in kind.messages.items()}


# --- decoders: a raw value to a flap angle [rad] -------------------------------------------


@dataclass(frozen=True)
class PwmCalibration:
    """The servo's linear calibration: angle = at_zero + pwm*per_us [rad]."""

    angle_at_zero: float
    angle_per_us: float

    @classmethod
    def through(cls, pwm: tuple[float, float], angle: tuple[float, float]) -> PwmCalibration:
        """The line through (pwm[0], angle[0]) and (pwm[1], angle[1]) [us, rad]."""
        per_us = (angle[1] - angle[0]) / (pwm[1] - pwm[0])
        return cls(angle[0] - pwm[0] * per_us, per_us)

    def angle(self, pwm: float) -> float:
        return self.angle_at_zero + pwm * self.angle_per_us

    def pwm(self, angle: float) -> float:
        return (angle - self.angle_at_zero) / self.angle_per_us


class Crank:
    """A crank driven by a motor: the flap angle from the crank phase,
    integrated from rpm / gear ratio (trapezoids; a gap of a second or more,
    or time going back, adds nothing)."""

    def __init__(self, gear_ratio: float, amplitude: float, mean: float):
        self.gear_ratio, self.amplitude, self.mean = gear_ratio, amplitude, mean
        self.phase = 0.0
        self._last: tuple[float, float] | None = None

    def angle(self, t: float, rpm: float) -> float | None:
        if not math.isfinite(rpm):
            return None
        if self._last is not None:
            t0, rpm0 = self._last
            dt = t - t0
            if 0.0 < dt < 1.0:
                self.phase += math.pi * (rpm0 + rpm) / 60.0 / self.gear_ratio * dt
            self.phase %= 2 * math.pi
        self._last = (t, rpm)
        return self.mean + self.amplitude * math.sin(self.phase)

    def rpm(self, frequency_hz: float) -> float:
        """The motor's rpm that flaps at this frequency."""
        return frequency_hz * 60.0 * self.gear_ratio
