# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""rosbag2 in and out, with rosbags (pure Python; no ROS needed).

* :class:`BagRecorder` writes a replay into one MCAP file as a ROS system
  would have recorded it: aero_node's inputs (``/flap_state``, ``/airspeed``,
  ``/velocity``, ``/imu``, ``/air_pressure``, ``/air_temperature``) as
  mavlink_bridge publishes them, and aero_node's outputs (``/aero/...`` and
  ``/diagnostics``) at the rates it publishes them, stamped and timed in log
  time, with the message types and the offered QoS that ``ros2 bag`` records.
* :class:`BagSource` reads a rosbag2 bag (MCAP or sqlite3: a bag folder, a
  ``.mcap`` or a ``.db3`` file) of those input topics as estimator input
  events, for :func:`orni_aero.mavlink.replay.replay`.

The messages are written as plain little-endian CDR by the packers below
(the diagnostics, once a second, by rosbags' serializer): at hundreds of
samples a second rosbags' general serializer would cost several times more
(``bench/bench_replay.py``); the tests read every message back with rclpy's
deserializer.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

from orni_aero.aero.frames import pitch_from_quaternion, quaternion_rep103
from orni_aero.cdr import (
    float64_cdr,
    imu_cdr,
    joint_state_packer,
    scalar_cdr,
    twist_cdr,
    wrench_packer,
)
from orni_aero.config import Config
from orni_aero.mavlink.mcap_reader import McapChannel, McapError, McapReadReport, read_messages
from orni_aero.mavlink.mcap_writer import McapWriter
from orni_aero.mavlink.source import SourceCounts, SourceError
from orni_aero.onboard.events import (
    ACCEL,
    AIRSPEED,
    ATTITUDE,
    CLIMB,
    FLAP,
    PRESSURE,
    TEMPERATURE,
    Event,
)
from orni_aero.onboard.outputs import OUTPUTS as OUTPUT_TABLE
from orni_aero.report import NANOSECONDS, OutputFile, seconds_stamp

BAG_SUFFIXES = (".mcap", ".db3")
#: The node a replay's bag records the outputs of (names and hardware id of
#: its diagnostics, as a live aero_node in the root namespace has them).
RECORDED_NODE = "aero_node"
#: aero_node's input topics (names as in a bag: absolute, no namespace) and types.
INPUTS = {"flap_state": "sensor_msgs/msg/JointState",
          "airspeed": "geometry_msgs/msg/TwistStamped",
          "velocity": "geometry_msgs/msg/TwistStamped",
          "imu": "sensor_msgs/msg/Imu",
          "air_pressure": "sensor_msgs/msg/FluidPressure",
          "air_temperature": "sensor_msgs/msg/Temperature"}
#: aero_node's outputs that a bag records (onboard/outputs.py), and their types.
OUTPUTS = {o.topic: o.type for o in OUTPUT_TABLE if o.in_bag}


def is_bag(path: str) -> bool:
    """A rosbag2 bag: a .mcap or .db3 file, or a folder with metadata.yaml."""
    p = Path(path)
    return (p.suffix.lower() in BAG_SUFFIXES and p.is_file()) or (p / "metadata.yaml").is_file()


def topic_name(name: str) -> str:
    return name if name.startswith("/") else "/" + name


# --- writing -----------------------------------------------------------------------


def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _qos(reliable: bool):
    """The offered QoS of a publisher: sensor data (best effort, depth 5) for
    the inputs, reliable and volatile (depth 10) for aero_node's outputs."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )
    never = QosTime(0x7FFFFFFF, 0xFFFFFFFF)
    return Qos(QosHistory.KEEP_LAST, 10 if reliable else 5,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.VOLATILE, never, never, QosLiveliness.AUTOMATIC, never, False)


class BagRecorder:
    """Writes inputs and outputs of a replay into one MCAP file at ``path``,
    as rosbag2's MCAP storage does: profile ``ros2``, a ``ros2msg`` schema per
    type, ``cdr`` channels with their offered QoS and type hash
    (:class:`~orni_aero.mavlink.mcap_writer.McapWriter`)."""

    def __init__(self, path: str, cfg: Config, chunk_size: int = 1 << 20):
        import yaml
        from rosbags.rosbag2.metadata import dump_qos_v9
        self.path = Path(path)
        self.counts: Counter = Counter()
        self._store = _typestore()
        self._output = OutputFile(path)  # renamed into place by close(keep=True)
        self._file = open(self._output.temporary, "wb")  # noqa: SIM115 - closed in close()
        self._writer = McapWriter(self._file, profile="ros2", library="orni_aero",
                                  chunk_size=chunk_size)
        schemas: dict[str, int] = {}
        self._channels = {}
        for names, reliable in ((INPUTS, False), (OUTPUTS, True)):
            qos = yaml.safe_dump(dump_qos_v9([_qos(reliable)]), default_flow_style=False)
            for name, msgtype in names.items():
                if msgtype not in schemas:
                    msgdef, _ = self._store.generate_msgdef(msgtype, ros_version=2)
                    schemas[msgtype] = self._writer.schema(msgtype, "ros2msg",
                                                           msgdef.encode())
                self._channels[name] = self._writer.channel(
                    topic_name(name), "cdr", schemas[msgtype],
                    {"offered_qos_profiles": qos.strip(),
                     "topic_type_hash": self._store.hash_rihs01(msgtype)})
        self._cfg = cfg
        self._joint = cfg.inputs.flap_joint.encode()
        self._frame = cfg.inputs.frame_id.encode()
        self._flap_state = joint_state_packer(self._joint)
        self._body_wrench = wrench_packer(self._frame)
        self._wind_wrench = wrench_packer(cfg.inputs.wind_frame_id.encode())
        self._mean_period = 1.0 / cfg.diagnostics.mean_rate_hz
        self._diagnostics_period = 1.0 / cfg.diagnostics.rate_hz
        self._next_mean = self._next_diagnostics = -math.inf
        t = self._store.types
        self._types = t
        self._time, self._header = t["builtin_interfaces/msg/Time"], t["std_msgs/msg/Header"]

    def _stamp(self, t: float) -> tuple[int, int]:
        """A log time as a ROS stamp, whose seconds are an int32 from 0
        (builtin_interfaces/Time): a time outside cannot be recorded."""
        sec, nanosec = seconds_stamp(t)
        if not 0 <= sec < 2**31:
            raise SourceError(f"{self.path}: the log's time {t:.0f} s is not a ROS time "
                              "stamp (int32 seconds from 1970: up to 2038); the log's clock "
                              "is not Unix time, or its records are corrupt")
        return sec, nanosec

    def _write(self, name: str, time_ns: int, data: bytes) -> None:
        self._writer.message(self._channels[name], time_ns, data)
        self.counts[name] += 1

    def _serialized(self, name: str, msg) -> bytes:
        return bytes(self._store.serialize_cdr(msg, (INPUTS | OUTPUTS)[name]))

    def _stamped(self, t: float, frame_id: str = ""):
        sec, nanosec = seconds_stamp(t)
        return self._header(stamp=self._time(sec=sec, nanosec=nanosec), frame_id=frame_id)

    # -- what aero_node receives ----------------------------------------------

    def input(self, event: Event) -> None:
        """One input event, as mavlink_bridge publishes it."""
        kind, value = event.kind, event.value
        sec, nanosec = self._stamp(event.time)
        t = sec * NANOSECONDS + nanosec  # the log time of the message [ns]
        if kind == FLAP:
            self._write("flap_state", t, self._flap_state(sec, nanosec, value))
        elif kind == AIRSPEED:
            self._write("airspeed", t, twist_cdr(sec, nanosec, self._frame, (value, 0.0, 0.0)))
        elif kind == CLIMB:  # a local level ENU frame
            self._write("velocity", t, twist_cdr(sec, nanosec, b"map", (0.0, 0.0, value)))
        elif kind == ATTITUDE:
            self._write("imu", t, imu_cdr(sec, nanosec, self._frame,
                                          orientation=quaternion_rep103(*value)))
        elif kind == ACCEL:
            self._write("imu", t, imu_cdr(sec, nanosec, self._frame, acceleration=value))
        elif kind == PRESSURE:
            self._write("air_pressure", t, scalar_cdr(sec, nanosec, value))
        elif kind == TEMPERATURE:
            self._write("air_temperature", t, scalar_cdr(sec, nanosec, value))

    # -- what aero_node publishes ----------------------------------------------

    def outputs(self, t: float, estimate, estimator) -> None:
        """After a flap sample at ``t``: the per-sample outputs of its estimate
        (if any); the means at diagnostics.mean_rate_hz while estimating; the
        diagnostics at diagnostics.rate_hz. All in log time."""
        sec, nanosec = self._stamp(t)
        time_ns = sec * NANOSECONDS + nanosec
        if estimate is not None:
            now = estimate.instant_forces
            self._write("aero/wrench", time_ns, self._body_wrench(sec, nanosec, now.body_x,
                                                                 now.body_z))
            self._write("aero/wind_wrench", time_ns, self._wind_wrench(sec, nanosec, now.thrust,
                                                                      now.lift))
            self._write("aero/power", time_ns, float64_cdr(estimate.instant.power_mech))
            self._write("aero/stall_fraction", time_ns,
                        float64_cdr(estimate.instant.stall_fraction))
            if t >= self._next_mean:
                self._next_mean = t + self._mean_period
                self._means(time_ns, sec, nanosec, estimate)
        if t >= self._next_diagnostics:
            self._next_diagnostics = t + self._diagnostics_period
            self._diagnostics(t, time_ns, estimator)

    def _means(self, t: int, sec: int, nanosec: int, estimate) -> None:
        """The cycle means, at log time ``t`` [ns], as aero_node's timer sends them."""
        mean, cycle = estimate.mean_forces, estimate.cycle
        self._write("aero/wrench_mean", t, self._body_wrench(sec, nanosec, mean.body_x,
                                                             mean.body_z))
        self._write("aero/wind_wrench_mean", t, self._wind_wrench(sec, nanosec, mean.thrust,
                                                                  mean.lift))
        if estimate.measured_mean is not None:
            self._write("aero/measured_wrench_mean", t, self._body_wrench(
                sec, nanosec, *estimate.measured_mean))
        self._write("aero/power_mean", t, float64_cdr(cycle.power_mech))
        if math.isfinite(cycle.efficiency):
            self._write("aero/efficiency", t, float64_cdr(cycle.efficiency))
        self._write("aero/lift_to_weight", t, float64_cdr(estimate.lift_to_weight))
        self._write("aero/flap_frequency", t, float64_cdr(estimate.flap.frequency_hz))

    def _diagnostics(self, t: float, time_ns: int, estimator) -> None:
        from orni_aero.onboard.diagnostics import estimator_statuses, named, with_estimate_policy
        types = self._types
        statuses = named(with_estimate_policy(estimator_statuses(estimator, t), estimator, t),
                         RECORDED_NODE)
        array = types["diagnostic_msgs/msg/DiagnosticArray"](
            header=self._stamped(t), status=[types["diagnostic_msgs/msg/DiagnosticStatus"](
                level=level, name=name, message=message, hardware_id=f"/{RECORDED_NODE}",
                values=[types["diagnostic_msgs/msg/KeyValue"](key=k, value=v)
                        for k, v in values.items()])
                for name, level, message, values in statuses])
        self._write("/diagnostics", time_ns, self._serialized("/diagnostics", array))

    def close(self, keep: bool = True) -> None:
        """Finish the MCAP file (its summary and index) and rename it into
        place; or, with ``keep`` false (the replay failed), remove it."""
        try:
            if keep:
                self._writer.finish()
        finally:
            self._file.close()
            if keep:
                self._output.commit()
            else:
                self._output.discard()


# --- reading -----------------------------------------------------------------------


class BagSource:
    """Estimator input events from a rosbag2 bag of aero_node's input topics,
    with the counts MavlinkSource keeps. ``topics`` renames inputs
    (``{"flap_state": "/my/joint_states"}``).

    MCAP files (a .mcap, or a bag folder of them) are read from the start by
    :mod:`~orni_aero.mavlink.mcap_reader`: channels of other topics or types
    are passed over unread (a ``--all`` recording's service events), a
    truncated recording gives what its chunks hold and says so, a chunk that
    fails its checksum is a bad record. sqlite3 bags go through rosbags."""

    def __init__(self, path: str, cfg: Config, topics: dict[str, str] | None = None):
        self.url = path
        self.log = True
        self.flap_kind, self.flap_arg = "joint", cfg.inputs.flap_joint
        self.counts = SourceCounts(max_jump_s=cfg.mavlink.max_time_jump_s)
        self._joint = cfg.inputs.flap_joint
        self._names = {name: topic_name((topics or {}).get(name, name)) for name in INPUTS}
        unknown = set(topics or {}) - set(INPUTS)
        if unknown:
            raise SourceError(f"--topic {', '.join(sorted(unknown))}: not an input; inputs are "
                              + ", ".join(INPUTS))
        self._by_topic = {self._names[name]: name for name in INPUTS}
        self._store = _typestore()
        self.report = McapReadReport()
        #: Whether the read ended before the file did (no footer).
        self.truncated = False
        where = Path(path)
        self._mcap_files = ([where] if where.is_file() and where.suffix.lower() == ".mcap"
                            else sorted(where.glob("*.mcap")) if where.is_dir() else [])
        self._reader = None
        if not self._mcap_files:
            self._open_with_rosbags(path)

    def _open_with_rosbags(self, path: str) -> None:
        from rosbags.highlevel import AnyReader
        try:
            self._reader = AnyReader([Path(path)], default_typestore=self._store)
            self._reader.open()
        except Exception as exc:  # rosbags raises its own kinds for a bad bag
            raise SourceError(f"{path}: cannot read as a rosbag2 bag: {_one_line(exc)}") \
                from None
        self.report.channels = {c.topic: c.msgtype for c in self._reader.connections}
        self._connections = [c for c in self._reader.connections
                             if c.topic in self._by_topic
                             and c.msgtype == INPUTS[self._by_topic[c.topic]]]

    def _wanted(self, channel: McapChannel) -> bool:
        name = self._by_topic.get(channel.topic)
        return name is not None and channel.schema_name == INPUTS[name] and \
            channel.encoding == "cdr"

    @property
    def size(self) -> int:
        return 0

    def position(self) -> int:
        return 0

    def _raw(self) -> Iterator[tuple[float, str, str, bytes]]:
        """(log time [s], topic, type, CDR data) of the input messages."""
        if self._reader is not None:
            try:
                for connection, timestamp, data in self._reader.messages(self._connections):
                    yield timestamp / NANOSECONDS, connection.topic, connection.msgtype, data
            except Exception as exc:  # a corrupt sqlite3 bag
                raise SourceError(f"{self.url}: unreadable after {self.counts.messages} "
                                  f"messages: {_one_line(exc)}") from None
            finally:
                self._reader.close()
            return
        for path in self._mcap_files:
            try:
                with open(path, "rb") as stream:
                    for channel, log_time, data in read_messages(stream, self._wanted,
                                                                 self.report):
                        yield log_time / NANOSECONDS, channel.topic, channel.schema_name, data
            except (OSError, McapError) as exc:
                raise SourceError(f"{path}: cannot read as a rosbag2 bag: {exc}") from None
            self.truncated |= self.report.truncated
            self.report.truncated = False
        self.counts.bad_records += self.report.bad_chunks

    def events(self) -> Iterator[Event]:
        counts = self.counts

        def timed():
            for t, topic, msgtype, data in self._raw():
                counts.messages += 1
                counts.by_type[topic] += 1
                yield t, topic, msgtype, data
        for _, topic, msgtype, data in counts.trusted(timed()):
            try:
                msg = self._store.deserialize_cdr(data, msgtype)
                produced = list(self._events(self._by_topic[topic], msg))
            except Exception:  # a message that does not decode: count it, go on
                counts.undecodable += 1
                continue
            for event in produced:
                counts.events[event.kind] += 1
                yield event

    def _events(self, name: str, msg) -> Iterator[Event]:
        """A message as input events, stamped with its header (as aero_node
        takes them)."""
        stamp = msg.header.stamp
        t = stamp.sec + 1e-9 * stamp.nanosec
        if name == "flap_state":
            if self._joint in msg.name:
                yield Event(t, FLAP, float(msg.position[list(msg.name).index(self._joint)]))
        elif name == "airspeed":
            yield Event(t, AIRSPEED, float(msg.twist.linear.x))
        elif name == "velocity":
            yield Event(t, CLIMB, float(msg.twist.linear.z))
        elif name == "imu":
            if msg.orientation_covariance[0] != -1.0:
                q = msg.orientation
                yield Event(t, ATTITUDE, (0.0, pitch_from_quaternion(q.x, q.y, q.z, q.w), 0.0))
            if msg.linear_acceleration_covariance[0] != -1.0:
                a = msg.linear_acceleration
                yield Event(t, ACCEL, (float(a.x), float(a.y), float(a.z)))
        elif name == "air_pressure":
            yield Event(t, PRESSURE, float(msg.fluid_pressure))
        elif name == "air_temperature":
            yield Event(t, TEMPERATURE, float(msg.temperature))

    def check_flap_source(self) -> None:
        if self.counts.events[FLAP]:
            return
        flap = self._names["flap_state"]
        if self.truncated and not self.counts.messages:
            raise SourceError(f"{self.url}: truncated before its first complete chunk: no "
                              "message can be read")
        if self.report.channels.get(flap) == INPUTS["flap_state"]:
            raise SourceError(f"{self.url}: no flap samples: no joint '{self._joint}' in "
                              f"{flap} (inputs.flap_joint)")
        have = ", ".join(f"{t} ({m})" for t, m in sorted(self.report.channels.items()))
        raise SourceError(f"{self.url}: needs {flap} ({INPUTS['flap_state']}) and "
                          f"{self._names['airspeed']} ({INPUTS['airspeed']}) (rename with "
                          f"--topic flap_state=... airspeed=...); the bag has {have or 'nothing'}"
                          + (" (truncated: read up to where the recording was cut)"
                             if self.truncated else ""))


def _one_line(exc: Exception) -> str:
    """An exception as one short line (a parser's dump has several)."""
    text = " ".join(str(exc).split())
    return text if len(text) <= 200 else text[:197] + "..."
