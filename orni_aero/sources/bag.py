# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""rosbag2 in and out, with rosbags (pure Python; no ROS needed).

* the topics and types of a recording (:data:`INPUTS`, :data:`OUTPUTS`) that
  orni_aero.replay.bag_recorder writes;
* :class:`BagSource` reads a rosbag2 bag (MCAP or sqlite3: a bag folder, a
  ``.mcap`` or a ``.db3`` file) of those input topics as estimator input
  events, for :func:`orni_aero.replay.driver.replay`.

The recorder's messages are written as plain little-endian CDR by the packers below
(the diagnostics, once a second, by rosbags' serializer): at hundreds of
samples a second rosbags' general serializer would cost several times more
(``bench/bench_replay.py``); the tests read every message back with rclpy's
deserializer.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

from orni_aero.config import Config
from orni_aero.onboard.events import FLAP, Event
from orni_aero.onboard.inputs import INPUT_TOPICS, inputs_of_topic
from orni_aero.onboard.outputs import OUTPUTS as OUTPUT_TABLE
from orni_aero.sources.common import SourceBase, SourceCounts, SourceError
from orni_aero.sources.mcap_reader import McapChannel, McapError, McapReadReport, read_messages
from orni_aero.timing import NANOSECONDS

BAG_SUFFIXES = (".mcap", ".db3")
#: The node a replay's bag records the outputs of (names and hardware id of
#: its diagnostics, as a live aero_node in the root namespace has them).
RECORDED_NODE = "aero_node"
#: aero_node's input topics and their types (the inputs' table; in a bag
#: they are absolute, no namespace).
INPUTS = INPUT_TOPICS
#: aero_node's outputs that a bag records (onboard/outputs.py), and their types.
OUTPUTS = {o.topic: o.type for o in OUTPUT_TABLE if o.in_bag}


def is_bag(path: str) -> bool:
    """A rosbag2 bag: a .mcap or .db3 file, or a folder with metadata.yaml."""
    p = Path(path)
    return (p.suffix.lower() in BAG_SUFFIXES and p.is_file()) or is_bag_folder(p)


def bag_files(folder: Path) -> tuple[list[Path], str, list[str]]:
    """The files of a bag folder as rosbag2 wrote them, in its order: those
    its metadata.yaml lists (``relative_file_paths``, a split bag's
    ``bag_2.mcap`` before ``bag_10.mcap``), never another file beside them,
    each once; its storage (``mcap``, ``sqlite3``); and the names it lists
    more than once (read once). Raises SourceError for a metadata.yaml that
    is not rosbag2's (no list of files), or that names a file outside the
    folder (an absolute path, a ``..``): rosbag2 writes plain names, and such
    an entry would make another file an input (and let an output overwrite
    it)."""
    import yaml
    try:
        info = yaml.safe_load((folder / "metadata.yaml").read_text())
        info = info["rosbag2_bagfile_information"]
        relative = info["relative_file_paths"]
        if not isinstance(relative, list) or not all(isinstance(f, str) for f in relative):
            raise TypeError("relative_file_paths is not a list of names")
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise SourceError(f"{folder}: its metadata.yaml is not rosbag2's (no "
                          f"rosbag2_bagfile_information.relative_file_paths): "
                          f"{_one_line(exc)}") from None
    files: list[Path] = []
    repeated: list[str] = []
    for name in relative:
        entry = Path(name)
        if entry.is_absolute() or ".." in entry.parts or not name.strip():
            raise SourceError(f"{folder}: its metadata.yaml names {name!r}, not a file inside "
                              "the bag folder (rosbag2 lists plain names): refused")
        path = folder / entry
        if path in files:
            repeated.append(name)
        else:
            files.append(path)
    storage = str(info.get("storage_identifier", "")) or (
        "mcap" if relative and relative[0].endswith(".mcap") else "sqlite3")
    return files, storage, repeated


def input_files(path: str | os.PathLike) -> list[str]:
    """Every file a log is read from: the log; for a bag folder, the folder
    and each file its metadata.yaml names (an output may be none of them).
    A metadata.yaml that cannot be read adds nothing here (the replay says
    why)."""
    if not is_bag_folder(path):
        return [os.fspath(path)]
    try:
        files, _, _ = bag_files(Path(path))
    except SourceError:
        return [os.fspath(path)]
    return [os.fspath(path), *map(str, files)]


def is_bag_folder(folder: str | Path) -> bool:
    """A rosbag2 bag folder: one with a metadata.yaml."""
    return (Path(folder) / "metadata.yaml").is_file()


def topic_name(name: str) -> str:
    return name if name.startswith("/") else "/" + name


# --- writing -----------------------------------------------------------------------


def typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def offered_qos(reliable: bool):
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


class BagSource(SourceBase):
    """Estimator input events from a rosbag2 bag of aero_node's input topics,
    with the counts MavlinkSource keeps. ``topics`` renames inputs
    (``{"flap_state": "/my/joint_states"}``).

    MCAP files (a .mcap, or a bag folder of them) are read from the start by
    :mod:`~orni_aero.sources.mcap_reader`: channels of other topics or types
    are passed over unread (a ``--all`` recording's service events), a
    truncated recording gives what its chunks hold and says so, a chunk that
    fails its checksum is a bad record. sqlite3 bags go through rosbags."""

    #: What the source is: its diagnostic status is named so.
    kind = "rosbag2"

    def __init__(self, path: str, cfg: Config, topics: dict[str, str] | None = None):
        self.url = path
        self.log = True
        self._stopped = False
        self.flap_kind, self.flap_arg = "joint", cfg.inputs.flap_joint
        self.counts = SourceCounts(max_jump_s=cfg.mavlink.max_time_jump_s)
        self._joint = cfg.inputs.flap_joint
        self._names = {name: topic_name((topics or {}).get(name, name)) for name in INPUTS}
        unknown = set(topics or {}) - set(INPUTS)
        if unknown:
            raise SourceError(f"--topic {', '.join(sorted(unknown))}: not an input; inputs are "
                              + ", ".join(INPUTS))
        self._by_topic = {self._names[name]: name for name in INPUTS}
        self._carried = {name: inputs_of_topic(name) for name in INPUTS}
        self._store = typestore()
        self.report = McapReadReport()
        #: Whether the read ended before the file did (no footer).
        self.truncated = False
        #: What a replay should be told of the bag (split files missing).
        self.warnings: list[str] = []
        where = Path(path)
        if where.is_dir():
            files, storage, repeated = bag_files(where)
            if repeated:
                self.warnings.append(f"{path}: its metadata.yaml lists {', '.join(repeated)} "
                                     "more than once: each file read once")
            missing = [f.name for f in files if not f.is_file()]
            if missing:
                self.warnings.append(f"{path}: its metadata.yaml lists {', '.join(missing)}, "
                                     "which the folder does not hold: read without them")
            files = [f for f in files if f.is_file()]
            if not files:
                raise SourceError(f"{path}: none of the files its metadata.yaml lists is there")
            self._mcap_files = files if storage == "mcap" else []
        else:
            self._mcap_files = [where] if where.suffix.lower() == ".mcap" else []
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
        for c in self._reader.connections:
            self.report.messages[c.topic] += c.msgcount
        if self._reader.message_count:
            self.report.first_ns, self.report.last_ns = (self._reader.start_time,
                                                         self._reader.end_time)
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
        self.counts.bad_records += self.report.bad_chunks + self.report.bad_records

    def stop(self) -> None:
        """Make :meth:`events` end at its next message."""
        self._stopped = True

    def events(self, blocking: bool = False) -> Iterator[Event]:
        """The bag's input events, in its log time (``blocking`` is the
        protocol's: a bag never waits)."""
        counts = self.counts

        def timed():
            for t, topic, msgtype, data in self._raw():
                counts.messages += 1
                counts.by_type[topic] += 1
                yield t, topic, msgtype, data
        for _, topic, msgtype, data in counts.trusted(timed()):
            if self._stopped:
                return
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
        takes them): those of the inputs' table its topic carries."""
        stamp = msg.header.stamp
        t = stamp.sec + 1e-9 * stamp.nanosec
        for carried in self._carried[name]:
            value = carried.from_message(msg, self._joint)
            if value is not None:
                yield Event(t, carried.kind, value)

    def check_flap_source(self) -> None:
        if self.counts.events[FLAP]:
            return
        flap = self._names["flap_state"]
        if self.truncated and not self.counts.messages:
            raise SourceError(f"{self.url}: truncated before its first complete chunk: no "
                              "message can be read")
        problem = self.input_problem("flap_state")
        if problem:
            raise SourceError(f"{self.url}: no flap samples: {problem}")
        if self.report.channels.get(flap) == INPUTS["flap_state"]:
            raise SourceError(f"{self.url}: no flap samples: no joint '{self._joint}' in "
                              f"{flap} (inputs.flap_joint)")
        have = ", ".join(f"{t} ({m})" for t, m in sorted(self.report.channels.items()))
        raise SourceError(f"{self.url}: needs {flap} ({INPUTS['flap_state']}) and "
                          f"{self._names['airspeed']} ({INPUTS['airspeed']}) (rename with "
                          f"--topic flap_state=... airspeed=...); the bag has {have or 'nothing'}"
                          + (" (truncated: read up to where the recording was cut)"
                             if self.truncated else ""))


    def input_problem(self, name: str) -> str | None:
        """Why the bag's channel of input ``name`` gave nothing, where the
        channel is there but cannot be read: no schema, another encoding,
        another type (None where it is absent or fine)."""
        topic = self._names[name]
        if topic not in self.report.channels:
            return None
        schema = self.report.channels[topic]
        encoding = self.report.encodings.get(topic, "cdr")
        if not schema:
            return (f"{topic} has no schema (schema id 0): its type is unknown, and "
                    f"{INPUTS[name]} is needed")
        if schema != INPUTS[name]:
            return f"{topic} is {schema}, not {INPUTS[name]}"
        if encoding != "cdr":
            return (f"{topic} is encoded as {encoding!r}, not 'cdr' (rosbag2's); it cannot "
                    "be read here")
        return None


def _one_line(exc: Exception) -> str:
    """An exception as one short line (a parser's dump has several)."""
    text = " ".join(str(exc).split())
    return text if len(text) <= 200 else text[:197] + "..."
