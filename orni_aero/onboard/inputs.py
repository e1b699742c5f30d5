# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""aero_node's inputs, in one table: a record per kind of input event, with
everything that reads or writes it.

* the ROS side: the topic and type that carry it (the imu carries two
  kinds), the value read from a message (rclpy's or rosbags': the fields
  are the same) or straight from its CDR bytes, and the bytes of a message
  for a value (what mavlink_bridge publishes and a replay's bag records);
* the estimator's side: the :class:`~orni_aero.onboard.estimator.AeroEstimator`
  method a value goes to (``AeroEstimator.feed``);
* the logs' side: the MAVLink messages and DataFlash records that carry it,
  ranked where several carry it (one of them is used), and its PX4 ULog
  topic. The flap angle's are the flap source's (``flap_sources.py``): the
  messages that carry it depend on the kind of flap source.

aero_node's subscriptions, the bridge's input publishers, the bag recorder
and reader, the MAVLink, DataFlash and ULog readers and the README's input
table (a test compares) are loops over :data:`INPUTS`. No ROS here: types
are named as rosbag2 names them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from orni_aero.aero.frames import euler_of_quaternion, pitch_from_quaternion, quaternion_rep103
from orni_aero.cdr import (
    IMU_DOUBLES,
    SCALAR_DOUBLES,
    TWIST_DOUBLES,
    battery_cdr,
    battery_values,
    imu_cdr,
    joint_position,
    joint_state_packer,
    scalar_cdr,
    stamped_doubles,
    twist_cdr,
)
from orni_aero.onboard.events import (
    ACCEL,
    AIRSPEED,
    ATTITUDE,
    BATTERY,
    CLIMB,
    FLAP,
    PRESSURE,
    SIDESLIP,
    TEMPERATURE,
)

JOINT_STATE = "sensor_msgs/msg/JointState"
TWIST = "geometry_msgs/msg/TwistStamped"
IMU = "sensor_msgs/msg/Imu"
FLUID_PRESSURE = "sensor_msgs/msg/FluidPressure"
TEMPERATURE_MSG = "sensor_msgs/msg/Temperature"
BATTERY_STATE = "sensor_msgs/msg/BatteryState"
MILLI_G = 9.80665e-3  # m/s^2 per mG
#: The joint of the sideslip vane's JointState.
SIDESLIP_JOINT = b"sideslip"
#: The frame of the climb rate's TwistStamped: local level ENU, as MAVROS's
#: velocity_local.
LEVEL_FRAME = b"map"


@dataclass(frozen=True)
class Names:
    """What the messages of one configuration name: the flap joint and the
    body frame (inputs.flap_joint, inputs.frame_id), as UTF-8 bytes."""

    joint: bytes
    frame: bytes


#: MAV_DATA_STREAM groups of the older REQUEST_DATA_STREAM (common.xml), as
#: ArduPilot files the messages under them.
MAV_DATA_STREAM_RAW_SENSORS, MAV_DATA_STREAM_EXTENDED_STATUS = 1, 2
MAV_DATA_STREAM_POSITION = 6
MAV_DATA_STREAM_EXTRA1, MAV_DATA_STREAM_EXTRA2, MAV_DATA_STREAM_EXTRA3 = 10, 11, 12
#: A MAVLink message's own time, as (field, seconds per unit, the field's
#: wrap-around in its units, 0: none): the autopilot's time since boot.
BOOT_MS = ("time_boot_ms", 1e-3, 0)
BOOT_US = ("time_usec", 1e-6, 0)


@dataclass(frozen=True)
class Carrier:
    """A MAVLink message or DataFlash record that carries an input: its type,
    its value (None: this one does not carry it), and its rank among the
    carriers of the input (0 best: a worse one gives values only while no
    better one has been seen, so that one carrier of each input is used;
    None: every one is used). A MAVLink message also names how the live
    link asks for it (``stream``: its REQUEST_DATA_STREAM group; the
    message's own id is what SET_MESSAGE_INTERVAL asks for) and where it
    holds the autopilot's time (``autopilot_time``, None: stamped on
    receipt)."""

    message: str
    value: Callable[[Any], Any]
    rank: int | None = None
    stream: int | None = None
    autopilot_time: tuple[str, float, int] | None = None
    #: The message's fields for a value (the inverse of ``value``, in the
    #: message's units): what the synthetic log writes (None: this carrier
    #: is not written there; the first carrier of an input with fields is).
    fields: Callable[[Any], dict] | None = None


@dataclass(frozen=True)
class UlogCarrier:
    """The PX4 ULog topic that carries an input (its first instance), and its
    values from the topic's field arrays (a list, one per record; None where
    a field it may lack is absent). A field it needs that is missing raises
    KeyError: the input missing, said as an assumption, or an error where
    ``required``."""

    topic: str
    values: Callable[[dict], list | None]
    required: bool = False


@dataclass(frozen=True)
class Input:
    """One kind of input event and everything that reads or writes it."""

    kind: str
    #: The ROS topic (relative: the node's namespace applies) and its type.
    topic: str
    type: str
    #: What it is, for the README's table.
    description: str
    #: Its name in ``inspect``'s list of inputs (None: the flap angle, whose
    #: sources inspect lists apart).
    label: str | None
    #: The AeroEstimator method a value goes to, and the value as the
    #: method's arguments after the time.
    estimator_method: str
    arguments: Callable[[Any], tuple]
    #: The value in a message of ``type`` (rclpy's or rosbags'), given the
    #: flap joint's name (str); None where the message does not carry it.
    from_message: Callable[[Any, str], Any]
    #: The same from the message's little-endian CDR bytes and the joint's
    #: UTF-8 name (ValueError: the bytes end before their fields).
    from_cdr: Callable[[bytes, bytes], Any]
    #: A message of ``type`` carrying a value alone: given the Names, a
    #: function (sec, nanosec, value) -> CDR bytes.
    packer: Callable[[Names], Callable[[int, int, Any], bytes]]
    #: What the estimator keeps of its latest sample, with its units (the
    #: inputs status shows it as "latest <kept>").
    kept: str = ""
    mavlink: tuple[Carrier, ...] = ()
    dataflash: tuple[Carrier, ...] = ()
    ulog: UlogCarrier | None = None


# --- values as estimator arguments ------------------------------------------------


def alone(value) -> tuple:
    return (value,)


def spread(value) -> tuple:
    return tuple(value)


def pitch_of(attitude) -> tuple:
    """(roll, pitch, yaw): the estimator takes the pitch."""
    return (attitude[1],)


def temperature_argument(value) -> tuple:
    """air_data_sample(time, pressure_pa=None, temperature_c)."""
    return (None, value)


# --- ROS messages ------------------------------------------------------------------


def _joint_position(msg, joint: str):
    names = list(msg.name)
    if joint not in names:
        return None
    index = names.index(joint)
    return float(msg.position[index]) if index < len(msg.position) else None


def _joint_position_cdr(buffer: bytes, joint: bytes):
    return joint_position(buffer, joint).position


def _twist_cdr_value(component: int):
    def value(buffer: bytes, joint: bytes) -> float:
        return stamped_doubles(buffer, TWIST_DOUBLES)[2][component]
    return value


def _imu_attitude(msg, joint: str):
    """sensor_msgs/Imu: a covariance of -1 marks a field as not given."""
    if msg.orientation_covariance[0] == -1.0:
        return None
    q = msg.orientation
    return (0.0, pitch_from_quaternion(q.x, q.y, q.z, q.w), 0.0)


def _imu_attitude_cdr(buffer: bytes, joint: bytes):
    v = stamped_doubles(buffer, IMU_DOUBLES)[2]  # orientation 0-3, its covariance 4-12
    return None if v[4] == -1.0 else (0.0, pitch_from_quaternion(*v[:4]), 0.0)


def _imu_accel(msg, joint: str):
    if msg.linear_acceleration_covariance[0] == -1.0:
        return None
    a = msg.linear_acceleration
    return (float(a.x), float(a.y), float(a.z))


def _imu_accel_cdr(buffer: bytes, joint: bytes):
    v = stamped_doubles(buffer, IMU_DOUBLES)[2]  # rate 13-15 and its covariance, accel 25-27
    return None if v[28] == -1.0 else (v[25], v[26], v[27])


def _scalar_cdr(buffer: bytes, joint: bytes) -> float:
    """FluidPressure, Temperature: the value after an (empty-framed) header."""
    return stamped_doubles(buffer, SCALAR_DOUBLES)[2][0]


def _battery(voltage: float, current_drawn: float):
    """(voltage [V], current drawn [A]), None where either is unknown (NaN)."""
    if not (math.isfinite(voltage) and math.isfinite(current_drawn)):
        return None
    return (float(voltage), float(current_drawn))


def _battery_message(msg, joint: str):
    # sensor_msgs/BatteryState: the current is negative while discharging.
    return _battery(msg.voltage, -msg.current)


def _battery_from_cdr(buffer: bytes, joint: bytes):
    voltage, current = battery_values(buffer)
    return _battery(voltage, -current)


def _battery_packer(names: Names):
    return lambda sec, nanosec, value: battery_cdr(sec, nanosec, names.frame, value[0],
                                                   -value[1])


def _sys_status_battery(m):
    """SYS_STATUS: voltage_battery [mV] (UINT16_MAX: unknown), current_battery
    [cA] (-1: unknown), positive while discharging."""
    if m.voltage_battery in (0, 65535) or m.current_battery == -1:
        return None
    return (1e-3 * m.voltage_battery, 1e-2 * m.current_battery)


def _battery_status(m):
    """BATTERY_STATUS of battery 0: its cells' voltages [mV] summed (a battery
    without cell monitoring gives its voltage in cell 0, the rest
    UINT16_MAX), current_battery [cA] (-1: unknown)."""
    cells = [v for v in m.voltages if v != 65535]
    if m.id != 0 or not cells or m.current_battery == -1:
        return None
    return (1e-3 * sum(cells), 1e-2 * m.current_battery)


def _dataflash_battery(m):
    """ArduPilot's BAT record of instance 0: Volt [V], Curr [A]."""
    if getattr(m, "Inst", getattr(m, "Instance", 0)) != 0:
        return None
    return _battery(float(m.Volt), float(m.Curr))


def _ulog_battery(d: dict) -> list:
    return [_battery(v, i) for v, i in zip(d["voltage_v"].astype(float).tolist(),
                                           d["current_a"].astype(float).tolist(), strict=True)]


def _flap_packer(names: Names):
    return joint_state_packer(names.joint)


def _airspeed_packer(names: Names):
    return lambda sec, nanosec, value: twist_cdr(sec, nanosec, names.frame, (value, 0.0, 0.0))


def _climb_packer(names: Names):
    return lambda sec, nanosec, value: twist_cdr(sec, nanosec, LEVEL_FRAME, (0.0, 0.0, value))


def _attitude_packer(names: Names):
    return lambda sec, nanosec, value: imu_cdr(sec, nanosec, names.frame,
                                               orientation=quaternion_rep103(*value))


def _accel_packer(names: Names):
    return lambda sec, nanosec, value: imu_cdr(sec, nanosec, names.frame, acceleration=value)


def _scalar_packer(names: Names):
    return scalar_cdr


# --- logs ----------------------------------------------------------------------------


def _frd(scale: float):
    """An IMU's FRD specific force [scale m/s^2 per unit] as REP 103's FLU."""
    return lambda m: (scale * m.xacc, -scale * m.yacc, -scale * m.zacc)


def _frd_fields(scale: float):
    """The IMU fields [units of ``scale`` m/s^2, FRD] of REP 103's FLU."""
    return lambda v: {"xacc": int(round(v[0] / scale)), "yacc": int(round(-v[1] / scale)),
                      "zacc": int(round(-v[2] / scale))}


def _field(name: str, scale: float = 1.0):
    """A record's field where it has it (None where not)."""
    def value(m):
        v = getattr(m, name, None)
        return None if v is None else scale * float(v)
    return value


def _first_instance(value_of):
    """Instance 0 of a sensor with several (DataFlash field I or C)."""
    def value(m):
        return value_of(m) if getattr(m, "I", getattr(m, "C", 0)) == 0 else None
    return value


def _ulog_attitude(d: dict) -> list:
    roll, pitch, yaw = euler_of_quaternion(*(d[f"q[{i}]"].astype(float) for i in range(4)))
    return list(zip(roll.tolist(), pitch.tolist(), yaw.tolist(), strict=True))


def _ulog_accel(d: dict) -> list:
    x, y, z = (d[f"accelerometer_m_s2[{i}]"].astype(float) for i in range(3))
    return list(zip(x.tolist(), (-y).tolist(), (-z).tolist(), strict=True))


def _ulog_field(name: str, scale: float = 1.0, optional: bool = False):
    def values(d: dict):
        if optional and name not in d:
            return None
        return (scale * d[name].astype(float)).tolist()
    return values


INPUTS = (
    Input(FLAP, "flap_state", JOINT_STATE,
          "the flap angle [rad, tip up]: `position` of joint `inputs.flap_joint`", None,
          "flap_sample", alone, _joint_position, _joint_position_cdr, _flap_packer,
          kept="flap angle [rad]"),
    Input(AIRSPEED, "airspeed", TWIST,
          "the true airspeed [m/s]: `twist.linear.x` (body frame)", "airspeed",
          "airspeed_sample", alone,
          lambda msg, joint: float(msg.twist.linear.x), _twist_cdr_value(0), _airspeed_packer,
          kept="airspeed [m/s]",
          mavlink=(Carrier("VFR_HUD", lambda m: m.airspeed, stream=MAV_DATA_STREAM_EXTRA2,
                           fields=lambda v: {"airspeed": v, "groundspeed": v}),
                   Carrier("AIRSPEED", lambda m: m.airspeed, stream=MAV_DATA_STREAM_EXTRA2)),
          dataflash=(Carrier("ARSP", _field("Airspeed")), Carrier("CTUN", _field("As"))),
          ulog=UlogCarrier("airspeed_validated", _ulog_field("true_airspeed_m_s"),
                           required=True)),
    Input(CLIMB, "velocity", TWIST,
          "the climb rate [m/s, up]: `twist.linear.z` in a local level ENU frame", "climb rate",
          "velocity_sample", alone,
          lambda msg, joint: float(msg.twist.linear.z), _twist_cdr_value(2), _climb_packer,
          kept="climb rate [m/s]",
          mavlink=(Carrier("VFR_HUD", lambda m: float(m.climb), 0, MAV_DATA_STREAM_EXTRA2,
                           fields=lambda v: {"climb": v}),
                   Carrier("LOCAL_POSITION_NED", lambda m: -float(m.vz), 1,
                           MAV_DATA_STREAM_POSITION, BOOT_MS),
                   Carrier("GLOBAL_POSITION_INT", lambda m: -0.01 * m.vz, 2,
                           MAV_DATA_STREAM_POSITION, BOOT_MS)),
          # The EKF's down velocity, else the barometer's climb rate.
          dataflash=(Carrier("XKF1", _first_instance(lambda m: -float(m.VD)), 0),
                     Carrier("BARO", _first_instance(_field("CRt")), 1)),
          ulog=UlogCarrier("vehicle_local_position", _ulog_field("vz", -1.0))),
    Input(ATTITUDE, "imu", IMU,
          "the attitude's pitch: `orientation` (REP 103), where its covariance[0] is not -1",
          "attitude",
          "pitch_sample", pitch_of, _imu_attitude, _imu_attitude_cdr, _attitude_packer,
          kept="pitch [rad]",
          mavlink=(Carrier("ATTITUDE", lambda m: (m.roll, m.pitch, m.yaw), None,
                           MAV_DATA_STREAM_EXTRA1, BOOT_MS,
                           lambda v: {"roll": v[0], "pitch": v[1], "yaw": v[2]}),),
          dataflash=(Carrier("ATT", lambda m: (math.radians(m.Roll), math.radians(m.Pitch),
                                               math.radians(m.Yaw))),),
          ulog=UlogCarrier("vehicle_attitude", _ulog_attitude)),
    Input(ACCEL, "imu", IMU,
          "the specific force [m/s^2, FLU]: `linear_acceleration`, where its covariance[0] "
          "is not -1", "accelerometer",
          "accel_sample", spread, _imu_accel, _imu_accel_cdr, _accel_packer,
          kept="specific force x, y, z [m/s^2]",
          mavlink=(Carrier("SCALED_IMU", _frd(MILLI_G), 0, MAV_DATA_STREAM_RAW_SENSORS, BOOT_MS,
                           _frd_fields(MILLI_G)),
                   Carrier("SCALED_IMU2", _frd(MILLI_G), 1, MAV_DATA_STREAM_RAW_SENSORS,
                           BOOT_MS),
                   Carrier("HIGHRES_IMU", _frd(1.0), 2, MAV_DATA_STREAM_RAW_SENSORS, BOOT_US)),
          dataflash=(Carrier("IMU", _first_instance(
              lambda m: (float(m.AccX), -float(m.AccY), -float(m.AccZ))), 0),),
          ulog=UlogCarrier("sensor_combined", _ulog_accel)),
    Input(PRESSURE, "air_pressure", FLUID_PRESSURE,
          "the static pressure [Pa]: `fluid_pressure`", "air data",
          "air_data_sample", alone,
          lambda msg, joint: float(msg.fluid_pressure), _scalar_cdr, _scalar_packer,
          kept="static pressure [Pa]",
          mavlink=(Carrier("SCALED_PRESSURE", lambda m: 100.0 * m.press_abs, None,
                           MAV_DATA_STREAM_RAW_SENSORS, BOOT_MS,
                           lambda v: {"press_abs": 0.01 * v}),),
          dataflash=(Carrier("BARO", _field("Press")),),
          ulog=UlogCarrier("vehicle_air_data", _ulog_field("baro_pressure_pa"))),
    Input(TEMPERATURE, "air_temperature", TEMPERATURE_MSG,
          "the air temperature [degC]: `temperature`", "air data",
          "air_data_sample", temperature_argument,
          lambda msg, joint: float(msg.temperature), _scalar_cdr, _scalar_packer,
          kept="air temperature [degC]",
          mavlink=(Carrier("SCALED_PRESSURE", lambda m: 0.01 * m.temperature, None,
                           MAV_DATA_STREAM_RAW_SENSORS, BOOT_MS,
                           lambda v: {"temperature": int(round(100.0 * v))}),),
          dataflash=(Carrier("BARO", _field("Temp")),),
          # PX4's spelling; a log without it has no temperature, and says nothing.
          ulog=UlogCarrier("vehicle_air_data", _ulog_field("baro_temp_celcius",
                                                           optional=True))),
    Input(BATTERY, "battery", BATTERY_STATE,
          "the battery's voltage [V] and current [A]: `voltage`, `current` (negative "
          "discharging)", "battery",
          "battery_sample", spread, _battery_message, _battery_from_cdr, _battery_packer,
          kept="battery voltage [V], current [A]",
          mavlink=(Carrier("SYS_STATUS", _sys_status_battery, 0,
                           MAV_DATA_STREAM_EXTENDED_STATUS,
                           fields=lambda v: {"voltage_battery": int(round(1000.0 * v[0])),
                                             "current_battery": int(round(100.0 * v[1])),
                                             "battery_remaining": -1}),
                   Carrier("BATTERY_STATUS", _battery_status, 1, MAV_DATA_STREAM_EXTRA3)),
          dataflash=(Carrier("BAT", _dataflash_battery),),
          ulog=UlogCarrier("battery_status", _ulog_battery)),
    # A vane's angle is a joint's position: a JointState of its own topic,
    # joint "sideslip". ArduPlane's AOA_SSA and AOA record give degrees.
    Input(SIDESLIP, "sideslip", JOINT_STATE,
          "the sideslip angle [rad, wind from the right positive]: `position` of joint "
          "`sideslip` (a vane)", "sideslip",
          "sideslip_sample", alone, lambda msg, joint: _joint_position(msg, "sideslip"),
          lambda buffer, joint: joint_position(buffer, SIDESLIP_JOINT).position,
          lambda names: joint_state_packer(SIDESLIP_JOINT), kept="sideslip [rad]",
          mavlink=(Carrier("AOA_SSA", lambda m: math.radians(m.SSA), None,
                           MAV_DATA_STREAM_EXTRA1, BOOT_US),),
          dataflash=(Carrier("AOA", lambda m: math.radians(float(m.SSA))),)),
)
INPUT_OF_KIND = {i.kind: i for i in INPUTS}
#: The input topics and their types, in the table's order.
INPUT_TOPICS = {i.topic: i.type for i in INPUTS}


def inputs_of_topic(topic: str) -> tuple[Input, ...]:
    return tuple(i for i in INPUTS if i.topic == topic)


def carriers(which: str) -> dict[str, list[tuple[str, Carrier]]]:
    """Of ``which`` ("mavlink" or "dataflash"): message type -> the (kind,
    carrier) of each input it carries, in the table's order."""
    out: dict[str, list[tuple[str, Carrier]]] = {}
    for i in INPUTS:
        for carrier in getattr(i, which):
            out.setdefault(carrier.message, []).append((i.kind, carrier))
    return out


def mavlink_messages() -> dict[str, tuple[int | None, tuple[str, float, int] | None]]:
    """MAVLink message -> (its REQUEST_DATA_STREAM group, its autopilot-time
    field) of every message that carries an input: what the live link asks
    the autopilot for and reads the time of. ValueError where two carriers
    of one message (SCALED_PRESSURE: pressure and temperature) disagree."""
    out: dict[str, tuple] = {}
    for i in INPUTS:
        for carrier in i.mavlink:
            said = (carrier.stream, carrier.autopilot_time)
            if out.setdefault(carrier.message, said) != said:
                raise ValueError(f"{carrier.message}: its carriers name two streams or "
                                 f"times: {out[carrier.message]} and {said}")
    return out


def mavlink_message(mavlink, name: str, t: float, values: dict[str, Any]):
    """A pymavlink message of ``name`` (``mavlink``: its dialect module) at
    autopilot time ``t`` [s] carrying ``values`` (kind -> value): the fields
    of each kind's first carrier in ``name`` that writes, the carrier's time
    field, and zero for the rest. What the synthetic log writes."""
    cls = getattr(mavlink, f"MAVLink_{name.lower()}_message")
    types = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))
    fields = {}
    for kind, carrier in carriers("mavlink")[name]:
        if kind in values and carrier.fields is not None:
            fields.update(carrier.fields(values[kind]))
            if carrier.autopilot_time is not None:
                field, scale, _ = carrier.autopilot_time
                ticks = int(t * (1.0 / scale))
                fields[field] = ticks & 0xFFFFFFFF if types[field] == "uint32_t" else ticks

    def zero(field_type: str, length: int):
        return "" if field_type == "char" else [0] * length if length else 0
    return cls(*(fields.get(f, zero(field_type, n)) for f, field_type, n in zip(
        cls.fieldnames, cls.fieldtypes, cls.array_lengths, strict=True)))


def written_carrier(kind: str) -> Carrier:
    """The MAVLink carrier the synthetic log writes an input of ``kind`` in:
    its first with ``fields``."""
    return next(c for c in INPUT_OF_KIND[kind].mavlink if c.fields is not None)


def ulog_carriers() -> dict[str, list[tuple[str, UlogCarrier]]]:
    """ULog topic -> the (kind, carrier) of each input it carries."""
    out: dict[str, list[tuple[str, UlogCarrier]]] = {}
    for i in INPUTS:
        if i.ulog is not None:
            out.setdefault(i.ulog.topic, []).append((i.kind, i.ulog))
    return out


def messages_by_label() -> dict[str, tuple[str, ...]]:
    """``inspect``'s inputs: label -> every MAVLink message, DataFlash record,
    ULog topic and bag topic that carries one of its kinds, in order."""
    out: dict[str, list[str]] = {}
    for i in INPUTS:
        if i.label is None:
            continue
        names = out.setdefault(i.label, [])
        for name in (*(c.message for c in i.mavlink), *(c.message for c in i.dataflash),
                     *((i.ulog.topic,) if i.ulog else ()), "/" + i.topic):
            if name not in names:
                names.append(name)
    return {label: tuple(names) for label, names in out.items()}


def carriers_of(kind: str) -> str:
    """Where an input of ``kind`` is read from, for a message that says it
    is missing: its MAVLink messages; DataFlash records; ULog topic; topic."""
    i = INPUT_OF_KIND[kind]
    return "; ".join(part for part in (
        " or ".join(c.message for c in i.mavlink), " or ".join(c.message for c in i.dataflash),
        i.ulog.topic if i.ulog else "", f"the {i.topic} topic") if part)


def cdr_ok(buffer: bytes) -> bool:
    """Plain little-endian CDR (XCDR1, what rmw_fastrtps sends): read here;
    any other encoding goes through rclpy's deserializer."""
    return buffer[:2] == b"\x00\x01"

