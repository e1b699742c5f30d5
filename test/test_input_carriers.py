# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Issue 37, item 5: every row of the inputs table through every log carrier
it has. For each MAVLink message, DataFlash record, ULog topic and bag topic
the table names, a log holding a flapping wing and that carrier alone, with
a value known here, is read by the package's own source and fed to the
estimator: the value must arrive in the estimator's store as the truth
written here says (units, frames and signs converted by hand below, not by
the table). The logs are written by independent means: pymavlink's packing,
a DataFlash text log, test/ulog_writer.py, rosbags' writer and serializer.

A carrier the table gains without a truth here fails
``test_every_carrier_of_the_table_has_a_truth_here``. The ROS topics, in
both input modes, are test_ros_air_data.py's."""

from __future__ import annotations

import math
import struct
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from ulog_writer import FORMATS, UlogWriter, quaternion_of_euler

from orni_aero.config import load_config
from orni_aero.onboard.estimator import AeroEstimator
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
from orni_aero.onboard.inputs import INPUTS
from orni_aero.sources.opening import open_source

G = 9.80665
#: The truth of each kind: what the estimator must hold after its carrier.
#: The specific force is FLU (REP 103); the attitude's is the pitch alone.
TRUTH = {
    AIRSPEED: 9.5,
    CLIMB: 1.25,
    ATTITUDE: 0.1,
    ACCEL: (0.1 * G, -0.2 * G, 1.0 * G),  # FRD (0.1 g, 0.2 g, -1 g) as FLU
    PRESSURE: 80000.0,
    TEMPERATURE: 35.0,
    BATTERY: (12.0, 5.0),
    SIDESLIP: math.radians(5.0),
}

# -- MAVLink: message -> f(t_ms) giving a pymavlink message carrying the truth ----


def mav_msg(name: str, **fields):
    """A pymavlink message of ``name``, its fields not given zero (arrays of
    zeros)."""
    cls = getattr(mavlink, f"MAVLink_{name.lower()}_message")
    values = []
    for field, ftype, length in zip(cls.fieldnames, cls.fieldtypes, cls.array_lengths,
                                    strict=True):
        zero = "" if ftype == "char" else 0
        values.append(fields.pop(field, [zero] * length if length and ftype != "char"
                                 else zero))
    assert not fields, fields
    return cls(*values)


MAVLINK = {
    "VFR_HUD": lambda ms: mav_msg("VFR_HUD", airspeed=9.5, groundspeed=9.5, climb=1.25),
    "AIRSPEED": lambda ms: mav_msg("AIRSPEED", airspeed=9.5),
    "LOCAL_POSITION_NED": lambda ms: mav_msg("LOCAL_POSITION_NED", time_boot_ms=ms,
                                             vx=9.5, vz=-1.25),  # NED: down
    "GLOBAL_POSITION_INT": lambda ms: mav_msg("GLOBAL_POSITION_INT", time_boot_ms=ms,
                                              vx=950, vz=-125),  # cm/s, down
    "ATTITUDE": lambda ms: mav_msg("ATTITUDE", time_boot_ms=ms, pitch=0.1),
    # mG, FRD: (0.1 g, 0.2 g, -1 g).
    "SCALED_IMU": lambda ms: mav_msg("SCALED_IMU", time_boot_ms=ms, xacc=100, yacc=200,
                                     zacc=-1000),
    "SCALED_IMU2": lambda ms: mav_msg("SCALED_IMU2", time_boot_ms=ms, xacc=100, yacc=200,
                                      zacc=-1000),
    "HIGHRES_IMU": lambda ms: mav_msg("HIGHRES_IMU", time_usec=ms * 1000, xacc=0.1 * G,
                                      yacc=0.2 * G, zacc=-1.0 * G),  # m/s^2, FRD
    "SCALED_PRESSURE": lambda ms: mav_msg("SCALED_PRESSURE", time_boot_ms=ms, press_abs=800.0,
                                          temperature=3500),  # hPa, cdegC
    "SYS_STATUS": lambda ms: mav_msg("SYS_STATUS", voltage_battery=12000,
                                     current_battery=500, battery_remaining=-1),  # mV, cA
    # Three cells of 4 V, the rest not monitored.
    "BATTERY_STATUS": lambda ms: mav_msg("BATTERY_STATUS", id=0, temperature=32767,
                                         voltages=[4000] * 3 + [65535] * 7,
                                         current_battery=500, current_consumed=-1,
                                         energy_consumed=-1, battery_remaining=-1),
    "AOA_SSA": lambda ms: mav_msg("AOA_SSA", time_usec=ms * 1000, AOA=4.0, SSA=5.0),  # deg
}
#: What each MAVLink message carries of the truth.
MAVLINK_KINDS = {"VFR_HUD": (AIRSPEED, CLIMB), "AIRSPEED": (AIRSPEED,),
                 "LOCAL_POSITION_NED": (CLIMB,), "GLOBAL_POSITION_INT": (CLIMB,),
                 "ATTITUDE": (ATTITUDE,), "SCALED_IMU": (ACCEL,), "SCALED_IMU2": (ACCEL,),
                 "HIGHRES_IMU": (ACCEL,), "SCALED_PRESSURE": (PRESSURE, TEMPERATURE),
                 "SYS_STATUS": (BATTERY,), "BATTERY_STATUS": (BATTERY,),
                 "AOA_SSA": (SIDESLIP,)}

# -- DataFlash: record -> (its format, its columns, its row for the truth) ----------

DATAFLASH = {
    "ARSP": ("Qf", "TimeUS,Airspeed", [9.5], (AIRSPEED,)),
    "CTUN": ("Qf", "TimeUS,As", [9.5], (AIRSPEED,)),
    "XKF1": ("QBf", "TimeUS,C,VD", [0, -1.25], (CLIMB,)),  # the EKF's down velocity
    # The barometer: ArduPilot logs Pa and degC; CRt m/s up.
    "BARO": ("QBfff", "TimeUS,I,Press,Temp,CRt", [0, 80000.0, 35.0, 1.25],
             (PRESSURE, TEMPERATURE, CLIMB)),
    "ATT": ("Qfff", "TimeUS,Roll,Pitch,Yaw", [0.0, math.degrees(0.1), 0.0], (ATTITUDE,)),
    # m/s^2, FRD.
    "IMU": ("QBfff", "TimeUS,I,AccX,AccY,AccZ", [0, 0.1 * G, 0.2 * G, -1.0 * G], (ACCEL,)),
    "BAT": ("QBff", "TimeUS,Inst,Volt,Curr", [0, 12.0, 5.0], (BATTERY,)),
    "AOA": ("Qff", "TimeUS,AOA,SSA", [4.0, 5.0], (SIDESLIP,)),  # deg (ArduPlane)
}

# -- ULog: topic -> (its fields beyond the timestamp, the truth's values) --------

ULOG_EXTRA = {"battery_status": [("uint64_t", "timestamp"), ("float", "voltage_v"),
                                 ("float", "current_a")]}
ULOG = {
    "airspeed_validated": ((9.5, 9.5, 9.5), (AIRSPEED,)),
    "vehicle_local_position": ((-1.25,), (CLIMB,)),  # NED's down velocity
    "vehicle_attitude": (quaternion_of_euler(0.0, 0.1, 0.0), (ATTITUDE,)),
    "sensor_combined": ((0.1 * G, 0.2 * G, -1.0 * G), (ACCEL,)),  # FRD
    "vehicle_air_data": ((80000.0, 35.0), (PRESSURE, TEMPERATURE)),
    "battery_status": ((12.0, 5.0), (BATTERY,)),
}

SECONDS, FLAP_HZ, CARRIER_HZ = 2.0, 100, 10


def flap_pwm(t: float) -> int:
    return round(1500 + 300 * math.sin(2 * math.pi * 4.0 * t))


def assert_holds(estimator: AeroEstimator, kinds, where: str) -> None:
    for kind in kinds:
        sample = estimator.latest[kind]
        assert sample.valid, f"{where}: no {kind} arrived in the estimator"
        kept = sample.value
        if kind == ACCEL:
            assert kept == pytest.approx(TRUTH[kind], abs=1e-4), where
        else:
            assert kept == pytest.approx(TRUTH[kind], rel=1e-5, abs=1e-6), where


def estimator_after(path: str, cfg, flap_source: str | None = "servo:1") -> AeroEstimator:
    estimator = AeroEstimator(cfg)
    source = open_source(path, cfg, flap_source)
    flaps = 0
    for event in source.events():
        estimator.feed(event)
        flaps += event.kind == FLAP
    assert flaps >= SECONDS * FLAP_HZ * 0.9, f"{path}: {flaps} flap samples"
    return estimator


def test_every_carrier_of_the_table_has_a_truth_here():
    for i in INPUTS:
        if i.kind == FLAP:  # the flap source's messages: test_flap_sources.py
            continue
        for carrier in i.mavlink:
            assert i.kind in MAVLINK_KINDS.get(carrier.message, ()), carrier.message
        for carrier in i.dataflash:
            assert i.kind in DATAFLASH.get(carrier.message, (0, 0, 0, ()))[3], carrier.message
        if i.ulog is not None:
            assert i.kind in ULOG.get(i.ulog.topic, (0, ()))[1], i.ulog.topic
    assert set(TRUTH) == {i.kind for i in INPUTS} - {FLAP}


@pytest.mark.parametrize("message", sorted(MAVLINK))
def test_each_mavlink_carrier_reaches_the_estimator(message, tmp_path):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    path = tmp_path / f"{message}.tlog"
    start_us = 1_700_000_000_000_000
    with open(path, "wb") as f:
        def write(t: float, msg) -> None:
            f.write(struct.pack(">Q", start_us + round(t * 1e6)) + msg.pack(mav))
        for n in range(round(SECONDS * FLAP_HZ)):
            t = n / FLAP_HZ
            ms = round(t * 1000)
            if n % FLAP_HZ == 0:  # a fixed wing's ArduPilot, flying
                write(t, mav_msg("HEARTBEAT", type=1, autopilot=3, system_status=4,
                                 mavlink_version=3))
            write(t, mav_msg("SERVO_OUTPUT_RAW", time_usec=ms * 1000, servo1_raw=flap_pwm(t),
                             **{f"servo{i}_raw": 1500 for i in range(2, 9)}))
            if n % (FLAP_HZ // CARRIER_HZ) == 0:
                write(t, MAVLINK[message](ms))
    estimator = estimator_after(str(path), load_config())
    assert_holds(estimator, MAVLINK_KINDS[message], message)


@pytest.mark.parametrize("record", sorted(DATAFLASH))
def test_each_dataflash_carrier_reaches_the_estimator(record, tmp_path):
    """A DataFlash text log (pymavlink's DFReader_text): FMT lines, then
    records, as ArduPilot's mavlogdump and Mission Planner write them."""
    fmt, columns, row, kinds = DATAFLASH[record]
    lines = ["FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
             "FMT, 129, 23, RCOU, QHH, TimeUS,C1,C2",
             f"FMT, 130, 40, {record}, {fmt}, {columns}"]
    for n in range(round(SECONDS * FLAP_HZ)):
        t = n / FLAP_HZ
        us = 1_000_000 + round(t * 1e6)
        lines.append(f"RCOU, {us}, {flap_pwm(t)}, 1500")
        if n % (FLAP_HZ // CARRIER_HZ) == 0:
            lines.append(f"{record}, {us}, " + ", ".join(f"{v:g}" for v in row))
    path = tmp_path / f"{record}.log"
    path.write_text("\n".join(lines) + "\n")
    estimator = estimator_after(str(path), load_config())
    assert_holds(estimator, kinds, record)


@pytest.mark.parametrize("topic", sorted(ULOG))
def test_each_ulog_carrier_reaches_the_estimator(topic, tmp_path):
    path = tmp_path / f"{topic}.ulg"
    writer = UlogWriter(str(path), formats=ULOG_EXTRA)
    values, kinds = ULOG[topic]
    for n in range(round(SECONDS * FLAP_HZ)):
        t = n / FLAP_HZ
        us = 1_000_000 + round(t * 1e6)
        writer.write("actuator_outputs", us, 16, float(flap_pwm(t)), *([1500.0] * 15))
        if n % (FLAP_HZ // CARRIER_HZ) == 0:
            if topic != "airspeed_validated":  # PX4 logs it always; a ULog needs it
                writer.write("airspeed_validated", us, 7.0, 7.0, 7.0)
            writer.write(topic, us, *values)
    writer.close()
    assert set(ULOG) - set(ULOG_EXTRA) <= set(FORMATS)
    estimator = estimator_after(str(path), load_config())
    assert_holds(estimator, kinds, topic)


def bag_messages(store, kind: str):
    """(topic, msgtype, a message of the truth) of a kind, by rosbags' types."""
    import numpy as np
    from rosbags.typesys.stores import ros2_jazzy as t

    Time, Quaternion, Twist = (t.builtin_interfaces__msg__Time, t.geometry_msgs__msg__Quaternion,
                               t.geometry_msgs__msg__Twist)
    TwistStamped, Vector3 = t.geometry_msgs__msg__TwistStamped, t.geometry_msgs__msg__Vector3
    BatteryState = t.sensor_msgs__msg__BatteryState
    FluidPressure = t.sensor_msgs__msg__FluidPressure
    Imu, Temperature, Header = (t.sensor_msgs__msg__Imu, t.sensor_msgs__msg__Temperature,
                                t.std_msgs__msg__Header)

    def header(frame="base_link"):
        return Header(stamp=Time(sec=0, nanosec=0), frame_id=frame)

    def vector(x=0.0, y=0.0, z=0.0):
        return Vector3(x=x, y=y, z=z)

    def imu(orientation=(0.0, 0.0, 0.0, 1.0), accel=(0.0, 0.0, 0.0), attitude=True,
            accelerometer=True):
        x, y, z, w = orientation
        return Imu(header=header(), orientation=Quaternion(x=x, y=y, z=z, w=w),
                   orientation_covariance=np.array([0.0 if attitude else -1.0] + [0.0] * 8),
                   angular_velocity=vector(), angular_velocity_covariance=np.zeros(9),
                   linear_acceleration=vector(*accel),
                   linear_acceleration_covariance=np.array(
                       [0.0 if accelerometer else -1.0] + [0.0] * 8))
    w, x, y, z = quaternion_of_euler(0.0, -0.1, 0.0)  # REP 103: nose up is negative about y
    if kind == AIRSPEED:
        msg = TwistStamped(header=header(), twist=Twist(linear=vector(9.5), angular=vector()))
        return "/airspeed", "geometry_msgs/msg/TwistStamped", msg
    if kind == CLIMB:
        msg = TwistStamped(header=header("map"),
                           twist=Twist(linear=vector(z=1.25), angular=vector()))
        return "/velocity", "geometry_msgs/msg/TwistStamped", msg
    if kind == ATTITUDE:
        return "/imu", "sensor_msgs/msg/Imu", imu((x, y, z, w), accelerometer=False)
    if kind == ACCEL:
        return "/imu", "sensor_msgs/msg/Imu", imu(accel=TRUTH[ACCEL], attitude=False)
    if kind == PRESSURE:
        return ("/air_pressure", "sensor_msgs/msg/FluidPressure",
                FluidPressure(header=header(), fluid_pressure=80000.0, variance=0.0))
    if kind == TEMPERATURE:
        return ("/air_temperature", "sensor_msgs/msg/Temperature",
                Temperature(header=header(), temperature=35.0, variance=0.0))
    if kind == SIDESLIP:  # a vane: the joint "sideslip" of its own JointState
        return "/sideslip", "sensor_msgs/msg/JointState", t.sensor_msgs__msg__JointState(
            header=header(""), name=["sideslip"], position=np.array([math.radians(5.0)]),
            velocity=np.array([], dtype=float), effort=np.array([], dtype=float))
    assert kind == BATTERY
    nan = math.nan
    # sensor_msgs/BatteryState: the current negative while discharging.
    return "/battery", "sensor_msgs/msg/BatteryState", BatteryState(
        header=header(), voltage=12.0, temperature=nan, current=-5.0, charge=nan,
        capacity=nan, design_capacity=nan, percentage=nan, power_supply_status=2,
        power_supply_health=0, power_supply_technology=0, present=True,
        cell_voltage=np.array([], dtype=np.float32),
        cell_temperature=np.array([], dtype=np.float32), location="", serial_number="")


@pytest.mark.parametrize("kind", sorted(TRUTH))
def test_each_bag_topic_reaches_the_estimator(kind, tmp_path):
    import numpy as np
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from rosbags.typesys.stores import ros2_jazzy as t

    Time, JointState, Header = (t.builtin_interfaces__msg__Time, t.sensor_msgs__msg__JointState,
                                t.std_msgs__msg__Header)

    store = get_typestore(Stores.ROS2_JAZZY)
    topic, msgtype, carrier = bag_messages(store, kind)
    folder = tmp_path / "bag"
    with Writer(folder, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        flap = writer.add_connection("/flap_state", "sensor_msgs/msg/JointState",
                                     typestore=store)
        carried = writer.add_connection(topic, msgtype, typestore=store)
        for n in range(round(SECONDS * FLAP_HZ)):
            t = 1.0 + n / FLAP_HZ
            sec, nanosec = int(t), round((t % 1) * 1e9)
            stamp = Time(sec=sec, nanosec=nanosec)
            angle = 0.5 * math.sin(2 * math.pi * 4.0 * t)
            msg = JointState(header=Header(stamp=stamp, frame_id=""), name=["flap"],
                             position=np.array([angle]), velocity=np.array([], dtype=float),
                             effort=np.array([], dtype=float))
            ns = sec * 1_000_000_000 + nanosec
            writer.write(flap, ns, store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
            if n % (FLAP_HZ // CARRIER_HZ) == 0:
                carrier.header.stamp = stamp
                writer.write(carried, ns, store.serialize_cdr(carrier, msgtype))
    estimator = estimator_after(str(folder), load_config(), flap_source=None)
    assert_holds(estimator, (kind,), topic)


def test_sideslip_added_by_one_record_comes_over_a_live_link():
    """The input added by one record of the table (and its estimator method):
    ArduPlane's AOA_SSA, asked for by mavlink.stream_rates with the id the
    table's carrier names, answered by a fake autopilot on real UDP bytes,
    stamped by its time_usec (the carrier's autopilot time), reaches the
    estimator. Its log and bag carriers are the tests above; its topic is
    test_ros_air_data.py's."""
    import socket
    import threading

    import fake_autopilot
    from fake_autopilot import FakeAutopilot, UdpTransport

    from orni_aero.link.live import open_live

    class VaneAutopilot(FakeAutopilot):
        """ArduPlane with an angle-of-attack and sideslip vane: AOA_SSA sent
        at the rate asked (SET_MESSAGE_INTERVAL), SSA 5 deg and k/10,000 deg
        for the k-th message (which message an event is of), each message's
        time_usec kept."""

        def _sample(self, now: float) -> None:
            rate = self.rates.pop("AOA_SSA", None)
            super()._sample(now)
            if rate is None:
                return
            self.rates["AOA_SSA"] = rate
            if now >= self._due.get("AOA_SSA", 0.0):
                self._due["AOA_SSA"] = now + 1.0 / rate
                usec = int((now - self.boot) * 1e6)
                self._queue(now, self.mav.aoa_ssa_encode(usec, 4.0,
                                                         5.0 + 1e-4 * len(self.sent_usec)))
                self.sent_usec.append(usec)

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cfg = load_config(overrides=['mavlink.stream_rates=["flap:200", "AOA_SSA:10"]'])
    ids = dict(fake_autopilot.IDS)
    fake_autopilot.IDS[mavlink.MAVLINK_MSG_ID_AOA_SSA] = "AOA_SSA"
    source = open_live(f"udpin:127.0.0.1:{port}", cfg)
    # 20 ms of latency jitter: stamps of arrival would scatter by that much.
    fake = VaneAutopilot(UdpTransport(port), latency_jitter_s=0.02, seed=3)
    fake.sent_usec = []
    estimator = AeroEstimator(cfg)
    sideslips = []  # (time, the index of its message)

    def read():
        for event in source.events(blocking=True):
            estimator.feed(event)
            if event.kind == SIDESLIP:
                index = round((math.degrees(event.value) - 5.0) / 1e-4)
                sideslips.append((event.time, index))
    reader = threading.Thread(target=read, daemon=True)
    try:
        fake.start()
        reader.start()
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and len(sideslips) < 20:
            time.sleep(0.1)
    finally:
        source.stop()
        reader.join(3.0)
        fake.stop()
        fake_autopilot.IDS.clear()
        fake_autopilot.IDS.update(ids)
    asked = {name: rate for _, name, rate in fake.interval_requests}
    assert asked.get("AOA_SSA") == pytest.approx(10.0), fake.interval_requests
    assert len(sideslips) >= 20, (len(sideslips), source.counts.by_type)
    assert estimator.latest[SIDESLIP].value == pytest.approx(TRUTH[SIDESLIP], rel=1e-3)
    # Stamped by the autopilot's time: each event's time is its message's
    # time_usec on this clock (one offset, to a millisecond), not its
    # arrival, which the 20 ms of latency jitter would scatter.
    offsets = [t - 1e-6 * fake.sent_usec[k] for t, k in sideslips[-10:]]
    assert max(offsets) - min(offsets) < 0.002, offsets
