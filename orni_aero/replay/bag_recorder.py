# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A replay recorded as a ROS system would have recorded it, in one MCAP
file: aero_node's inputs (``/flap_state``, ``/airspeed``, ``/velocity``,
``/imu``, ``/air_pressure``, ``/air_temperature``) as mavlink_bridge
publishes them, and aero_node's outputs (``/aero/...`` and ``/diagnostics``,
the rows of onboard/outputs.py) at the rates it publishes them, stamped and
timed in log time, with the message types and the offered QoS that
``ros2 bag`` records.

The messages are written as plain little-endian CDR by orni_aero.cdr's
packers (the diagnostics, once a second, by rosbags' serializer): at
hundreds of samples a second rosbags' general serializer would cost several
times more (``bench/bench_replay.py``); the tests read every message back
with rclpy's deserializer.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

from orni_aero.config import Config
from orni_aero.onboard.events import Event
from orni_aero.onboard.inputs import INPUTS as INPUT_TABLE
from orni_aero.onboard.inputs import Names
from orni_aero.onboard.outputs import MEANS, PER_SAMPLE, packers
from orni_aero.onboard.outputs import OUTPUTS as OUTPUT_TABLE
from orni_aero.report import OutputFile
from orni_aero.sources.bag import INPUTS, OUTPUTS, RECORDED_NODE, offered_qos, topic_name, typestore
from orni_aero.sources.common import SourceError
from orni_aero.sources.mcap_writer import McapWriter
from orni_aero.timing import NANOSECONDS, seconds_stamp


class BagRecorder:
    """Writes inputs and outputs of a replay into one MCAP file at ``path``,
    as rosbag2's MCAP storage does: profile ``ros2``, a ``ros2msg`` schema per
    type, ``cdr`` channels with their offered QoS and type hash
    (:class:`~orni_aero.sources.mcap_writer.McapWriter`)."""

    def __init__(self, path: str, cfg: Config, chunk_size: int = 1 << 20):
        import yaml
        from rosbags.rosbag2.metadata import dump_qos_v9
        self.path = Path(path)
        self.counts: Counter = Counter()
        self._store = typestore()
        self._output = OutputFile(path)  # renamed into place by close(keep=True)
        self._file = self._output.open("wb")  # closed in close()
        self._writer = McapWriter(self._file, profile="ros2", library="orni_aero",
                                  chunk_size=chunk_size)
        schemas: dict[str, int] = {}
        self._channels = {}
        for names, reliable in ((INPUTS, False), (OUTPUTS, True)):
            qos = yaml.safe_dump(dump_qos_v9([offered_qos(reliable)]), default_flow_style=False)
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
        names = Names(self._joint, self._frame)
        self._inputs = {i.kind: (i.topic, i.packer(names)) for i in INPUT_TABLE}
        self._pack = packers(cfg.inputs.frame_id, cfg.inputs.wind_frame_id)
        recorded = [o for o in OUTPUT_TABLE if o.in_bag and o.value is not None]
        self._per_sample = [o for o in recorded if o.rate == PER_SAMPLE]
        self._means = [o for o in recorded if o.rate == MEANS]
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
        """One input event, as mavlink_bridge publishes it (the inputs'
        table's message for its kind)."""
        sec, nanosec = self._stamp(event.time)
        topic, pack = self._inputs[event.kind]
        self._write(topic, sec * NANOSECONDS + nanosec, pack(sec, nanosec, event.value))

    # -- what aero_node publishes ----------------------------------------------

    def outputs(self, t: float, estimate, estimator) -> None:
        """After a flap sample at ``t``: the per-sample outputs of its estimate
        (if any); the means at diagnostics.mean_rate_hz while estimating; the
        diagnostics at diagnostics.rate_hz. All in log time."""
        sec, nanosec = self._stamp(t)
        time_ns = sec * NANOSECONDS + nanosec
        if estimate is not None:
            self._write_values(self._per_sample, estimate, time_ns, sec, nanosec)
            if t >= self._next_mean:
                self._next_mean = t + self._mean_period
                self._write_values(self._means, estimate, time_ns, sec, nanosec)
        if t >= self._next_diagnostics:
            self._next_diagnostics = t + self._diagnostics_period
            self._diagnostics(t, time_ns, estimator)

    def _write_values(self, outputs, estimate, time_ns: int, sec: int, nanosec: int) -> None:
        """The outputs' values in an estimate (the outputs' table), as
        aero_node publishes them."""
        for o in outputs:
            value = o.value(estimate)
            if value is not None:
                self._write(o.topic, time_ns, self._pack[o.topic](sec, nanosec, value))

    def _diagnostics(self, t: float, time_ns: int, estimator) -> None:
        from orni_aero.onboard.diagnostics import estimator_statuses, named, with_estimate_policy
        types = self._types
        snapshot = estimator.snapshot(t)
        statuses = named(with_estimate_policy(estimator_statuses(snapshot), snapshot),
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
        def closing():
            try:
                if keep:
                    self._writer.finish()
            finally:
                self._file.close()
        self._output.close(closing, keep)


# --- reading -----------------------------------------------------------------------
