# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""rosbag2 in and out (issue: rosbag2 MCAP): a replay recorded as a bag,
the bag replayed, both storages, a second reader, and the layouts."""

import csv
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from common import run_cli

from orni_aero.config import load_config
from orni_aero.replay.driver import replay, write_replay_csv
from orni_aero.sources.bag import INPUTS, OUTPUTS, topic_name
from orni_aero.sources.common import SourceError
from orni_aero.synthetic.tlog import write_tlog

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def demo_bag(tmp_path_factory):
    """The demo flight (climb, descents, a truth aircraft with 1.3 x the
    lift) replayed from its .tlog with --bag: the log, the CSV, the bag and
    the JSON summary."""
    folder = tmp_path_factory.mktemp("bag")
    log, table, bag = folder / "demo.tlog", folder / "from_tlog.csv", folder / "demo.mcap"
    write_tlog(str(log), load_config(overrides=["synthetic.lift_factor=1.3"]),
               flap_rate_hz=200.0)
    proc = run_cli("replay", str(log), "--csv", str(table), "--bag", str(bag), "--json")
    assert proc.returncode == 0, proc.stderr
    return log, table, bag, json.loads(proc.stdout)


def rows_of(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_the_bag_replays_to_the_same_estimates(demo_bag, tmp_path):
    """The round trip: the bag's input topics through `orni-aero replay BAG`
    give the CSV of the .tlog's replay, to the last digit."""
    _, table, bag, _ = demo_bag
    again = tmp_path / "from_bag.csv"
    proc = run_cli("replay", str(bag), "--csv", str(again), "--json")
    assert proc.returncode == 0, proc.stderr
    assert again.read_text() == table.read_text()
    summary = json.loads(proc.stdout)
    assert summary["calibration"]["lift_factor"] == pytest.approx(1.3, abs=0.03)


@pytest.mark.ros
def test_every_message_deserializes_with_rclpy_and_counts_match_the_csv(demo_bag):
    """A second reader: the `mcap` package's raw records, each deserialized
    by rclpy into the type its schema declares; the counts are the CSV's."""
    rclpy_serialization = pytest.importorskip("rclpy.serialization")
    import importlib

    from mcap.reader import make_reader

    def get_message(name):  # "pkg/msg/Type" -> the rclpy message class
        package, _, type_name = name.split("/")
        return getattr(importlib.import_module(f"{package}.msg"), type_name)

    _, table, bag, summary = demo_bag
    counts, types = {}, {}
    with open(bag, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        assert header.profile == "ros2"
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
            assert "offered_qos_profiles" in channel.metadata
            msg = rclpy_serialization.deserialize_message(message.data,
                                                          get_message(schema.name))
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            types[channel.topic] = schema.name
            if channel.topic == "/aero/wind_wrench":
                assert msg.header.frame_id == "wind"
    rows = rows_of(table)
    ok = [r for r in rows if r["status"] == "ok"]
    assert counts["/flap_state"] == len(rows) == summary["flap_samples"]
    for topic in ("/aero/wrench", "/aero/wind_wrench", "/aero/power", "/aero/stall_fraction"):
        assert counts[topic] == len(ok)
    assert counts["/aero/measured_wrench_mean"] > 0 and counts["/diagnostics"] >= 19
    # Every input and output, but the lift factor (this flight's calibration
    # is not applied, and an output without a value has no message), the
    # battery and the electrical power (the demo has none: no drive
    # configured) and the sideslip (no vane).
    assert {topic_name(name) for name in INPUTS | OUTPUTS} - set(types) == \
        {"/aero/lift_factor", "/battery", "/aero/power_electrical_mean", "/sideslip"}
    for name, msgtype in (INPUTS | OUTPUTS).items():
        if topic_name(name) in types:
            assert types[topic_name(name)] == msgtype
    assert summary["bag"]["messages"] == {name: counts[topic_name(name)]
                                          for name in summary["bag"]["messages"]}


def test_a_sqlite3_bag_with_renamed_topics_replays_too(demo_bag, tmp_path):
    """The inputs copied into a sqlite3 rosbag2 bag (rosbags' writer) under
    other names: `--topic` maps them, and the estimates are the same."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    _, table, bag, _ = demo_bag
    store = get_typestore(Stores.ROS2_JAZZY)
    renamed = {"/flap_state": "/wing/joint_states", "/airspeed": "/air/speed"}
    folder = tmp_path / "sqlite_bag"
    with AnyReader([bag], default_typestore=store) as reader, \
            Writer(folder, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        inputs = [c for c in reader.connections if c.topic in {topic_name(n) for n in INPUTS}]
        out = {c.id: writer.add_connection(renamed.get(c.topic, c.topic), c.msgtype,
                                           typestore=store) for c in inputs}
        for connection, timestamp, data in reader.messages(inputs):
            writer.write(out[connection.id], timestamp, data)
    result = replay(str(folder), load_config(),
                    topics={"flap_state": "/wing/joint_states", "airspeed": "/air/speed"})
    again = tmp_path / "from_sqlite.csv"
    write_replay_csv(str(again), result)
    assert again.read_text() == table.read_text()


def test_a_bag_without_the_inputs_says_what_it_has(demo_bag):
    _, _, bag, _ = demo_bag
    with pytest.raises(SourceError) as info:
        replay(str(bag), load_config(), topics={"flap_state": "/nope"})
    message = str(info.value)
    assert "needs /nope (sensor_msgs/msg/JointState)" in message
    assert "/aero/wrench (geometry_msgs/msg/WrenchStamped)" in message  # what it has
    proc = run_cli("replay", str(bag), "--topic", "wings=/x")
    assert proc.returncode == 2 and "not an input" in proc.stderr


def layout_paths():
    """Every (topic, fields) the Foxglove and PlotJuggler layouts name."""
    paths = []
    foxglove = json.loads((ROOT / "config" / "foxglove_layout.json").read_text())
    for panel in foxglove["configById"].values():
        for path in panel.get("paths", []):
            topic, *fields = path["value"].split(".")
            paths.append((topic, fields))
        if "topicToRender" in panel:
            paths.append((panel["topicToRender"], []))
    tree = ET.parse(ROOT / "config" / "plotjuggler_layout.xml")
    for curve in tree.iter("curve"):
        parts = curve.get("name").strip("/").split("/")
        # The topic is the longest prefix that is a topic of the bag.
        paths.append(("/" + "/".join(parts), None))
    return paths


def test_the_layouts_name_only_topics_and_fields_the_bag_has(demo_bag):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    _, _, bag, _ = demo_bag
    store = get_typestore(Stores.ROS2_JAZZY)
    first = {}
    with AnyReader([bag], default_typestore=store) as reader:
        for connection, _, data in reader.messages():
            first.setdefault(connection.topic, reader.deserialize(data, connection.msgtype))
    checked = 0
    for topic, fields in layout_paths():
        if fields is None:  # PlotJuggler: /topic/field/... with the topic a prefix
            topic_part = max((t for t in first if topic.startswith(t + "/")), key=len)
            fields = topic[len(topic_part) + 1:].split("/")
            topic = topic_part
        assert topic in first, topic
        value = first[topic]
        for field in fields:
            value = getattr(value, field)
        if fields:
            assert isinstance(value, float), (topic, fields)
        checked += 1
    assert checked >= 20


@pytest.mark.ros
@pytest.mark.parametrize("name", [b"", b"f", b"wind", b"flap", b"abcde", b"base_link",
                                  b"wing_joint_7"])
def test_the_fast_packers_write_what_rclpy_reads(name):
    """The precompiled packers against rclpy's own deserializer, for names
    that shift every alignment."""
    rclpy_serialization = pytest.importorskip("rclpy.serialization")
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    from orni_aero.cdr import joint_state_packer, wrench_packer
    wrench = rclpy_serialization.deserialize_message(
        wrench_packer(name)(12, 345, 0.25, -1.5), WrenchStamped)
    assert (wrench.header.stamp.sec, wrench.header.stamp.nanosec) == (12, 345)
    assert wrench.header.frame_id == name.decode()
    assert (wrench.wrench.force.x, wrench.wrench.force.z) == (0.25, -1.5)
    joints = rclpy_serialization.deserialize_message(
        joint_state_packer(name)(12, 345, 0.375), JointState)
    assert list(joints.name) == [name.decode()] and list(joints.position) == [0.375]
    assert len(joints.velocity) == len(joints.effort) == 0


#: Lichtblick's rules for a layout, as its source states them (lichtblick-suite/
#: lichtblick v1.28.1-9, suite-base): validateLayoutData in util/layout.ts, the
#: Plot panel's PlotConfig and PlotPath (panels/Plot/utils/config.ts), the
#: diagnostics panels' configs (panels/DiagnosticSummary/types.ts,
#: panels/DiagnosticStatus/types.ts). A field here is one the type does not
#: mark optional.
PLOT_CONFIG = {"paths": list, "showLegend": bool, "legendDisplay": str,
               "showPlotValuesInLegend": bool, "showXAxisLabels": bool,
               "showYAxisLabels": bool, "isSynced": bool, "xAxisVal": str,
               "sidebarDimension": (int, float)}
PLOT_PATH = {"value": str, "enabled": bool, "timestampMethod": str}
DIAGNOSTIC_SUMMARY = {"minLevel": (int, float), "pinnedIds": list, "topicToRender": str,
                      "hardwareIdFilter": str}
DIAGNOSTIC_STATUS = {"topicToRender": str}


def mosaic_leaves(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return mosaic_leaves(node["first"]) + mosaic_leaves(node["second"])


def has_fields(config: dict, fields: dict) -> bool:
    """Each field there, of its type (a JSON true is no number)."""
    for name, kind in fields.items():
        value = config.get(name)
        if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
            return False
    return True


def test_the_foxglove_layout_follows_lichtblicks_rules_and_plots_the_bag(demo_bag):
    """It imports (validateLayoutData: configById, globalVariables, a
    playbackConfig with a speed), every panel of the mosaic has its config of
    its type's fields, every Plot series says how it is timed (a Float64 has
    no header: receive time, else the series plots nothing) and finds a
    number in the demo's bag, and the diagnostic panel selects a status the
    bag has (hardware id and name)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    layout = json.loads((ROOT / "config" / "foxglove_layout.json").read_text())
    assert isinstance(layout["configById"], dict) and isinstance(layout["globalVariables"], dict)
    assert isinstance(layout["playbackConfig"]["speed"], (int, float))
    assert isinstance(layout.get("userNodes", {}), dict)
    assert sorted(mosaic_leaves(layout["layout"])) == sorted(layout["configById"])
    _, _, bag, _ = demo_bag
    store = get_typestore(Stores.ROS2_JAZZY)
    first, statuses = {}, set()
    with AnyReader([bag], default_typestore=store) as reader:
        for connection, _, data in reader.messages():
            msg = reader.deserialize(data, connection.msgtype)
            first.setdefault(connection.topic, msg)
            if connection.topic == "/diagnostics":
                statuses |= {(s.hardware_id, s.name) for s in msg.status}
    series = 0
    for panel_id, config in layout["configById"].items():
        kind = panel_id.split("!")[0]
        if kind == "Plot":
            assert has_fields(config, PLOT_CONFIG), panel_id
            assert config["legendDisplay"] in ("floating", "top", "left", "none")
            assert config["xAxisVal"] in ("timestamp", "index", "custom", "currentCustom")
            for path in config["paths"]:
                assert has_fields(path, PLOT_PATH), path
                topic, *fields = path["value"].split(".")
                msg = first[topic]
                stamped = hasattr(msg, "header")
                assert path["timestampMethod"] == ("headerStamp" if stamped else "receiveTime")
                value = msg
                for field in fields:
                    value = getattr(value, field)
                assert isinstance(value, float), path
                series += 1
        elif kind == "DiagnosticSummary":
            assert has_fields(config, DIAGNOSTIC_SUMMARY)
        elif kind == "DiagnosticStatusPanel":
            assert has_fields(config, DIAGNOSTIC_STATUS)
            assert (config["selectedHardwareId"], config["selectedName"]) in statuses, statuses
        else:
            raise AssertionError(f"a panel type not checked here: {panel_id}")
    assert series == 10
