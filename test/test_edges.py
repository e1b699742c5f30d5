# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Every edge holds (issue 28), through the command line as a user meets
it: outputs never replace a device, a FIFO, a symlink or an input;
campaigns never collide and end cleanly on a signal; MCAP files of every
shape are read, counted or refused, never a crash; a bag folder is read as
rosbag2 wrote it; the messages fit the case."""

from __future__ import annotations

import io
import json
import os
import shlex
import signal
import stat
import struct
import subprocess
import sys
import threading
import time
import zlib
from pathlib import Path

import pytest
from common import run_cli

from orni_aero.config import load_config
from orni_aero.sources.mcap_reader import McapReadReport, read_messages
from orni_aero.sources.mcap_writer import (
    CHANNEL,
    CHUNK,
    DATA_END,
    FOOTER,
    HEADER,
    MAGIC,
    MESSAGE,
    SCHEMA,
    McapWriter,
)
from orni_aero.synthetic.flight import Segment
from orni_aero.synthetic.tlog import write_tlog

pytestmark = pytest.mark.edges

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    """A 6 s flight at 200 Hz: flapping, then a frequency step."""
    log = tmp_path_factory.mktemp("edges") / "short.tlog"
    write_tlog(str(log), load_config(), [Segment(3.0, (4.0, 4.0), (7.0, 7.0)),
                                         Segment(3.0, (4.0, 5.0), (7.0, 7.0))],
               flap_rate_hz=200.0)
    return log


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory, short_log):
    bag = tmp_path_factory.mktemp("edges_bag") / "short.mcap"
    proc = run_cli("replay", short_log, "--bag", bag)
    assert proc.returncode == 0, proc.stderr
    return bag


def character_device(path: Path, major: int, minor: int) -> Path:
    """A character device node at ``path`` (as root; skips where it cannot be
    made: the rule is the same for /dev/null and /dev/full, which a test
    never risks)."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(major, minor))
    except PermissionError:
        pytest.skip("making a device node needs root")
    return path


# --- 1. outputs that are devices, FIFOs, symlinks ------------------------------------

OUTPUT_COMMANDS = {
    "replay --csv": (lambda log, out: ("replay", log, "--csv", out), "csv"),
    "replay --plot": (lambda log, out: ("replay", log, "--plot", out), "png"),
    "replay --bag": (lambda log, out: ("replay", log, "--bag", out), "mcap"),
    "make-log": (lambda log, out: ("make-log", out, "--rate", "50"), "tlog"),
    "evaluate --timeseries": (lambda log, out: ("evaluate", "--timeseries", out), "csv"),
    "sweep --csv": (lambda log, out: ("sweep", "kinematics.frequency_hz", "3", "5", "3",
                                      "--csv", out), "csv"),
    "campaign --summary": (lambda log, out: ("replay", log, log, "--jobs", "1",
                                             "--summary", out), "csv"),
}


@pytest.mark.parametrize("command", sorted(OUTPUT_COMMANDS))
def test_a_symlinked_output_writes_its_target_and_stays_a_link(command, tmp_path, short_log):
    arguments, suffix = OUTPUT_COMMANDS[command]
    target = tmp_path / "targets" / f"real.{suffix}"
    target.parent.mkdir()
    link = tmp_path / f"link.{suffix}"
    link.symlink_to(target)  # dangling: the target is created
    proc = run_cli(*arguments(short_log, link))
    assert proc.returncode == 0, proc.stderr
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.is_file() and target.stat().st_size > 0
    assert not [p for p in target.parent.iterdir() if p.name.startswith(".")]  # no temporary


def test_a_symlinked_output_over_an_existing_target_keeps_the_link_and_its_mode(tmp_path,
                                                                                short_log):
    target = tmp_path / "real.csv"
    target.write_text("old\n")
    target.chmod(0o640)
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    proc = run_cli("replay", short_log, "--csv", link)
    assert proc.returncode == 0, proc.stderr
    assert link.is_symlink() and target.read_text().startswith("time_s,")
    assert stat.S_IMODE(target.stat().st_mode) == 0o640  # the file replaced keeps its mode


@pytest.mark.parametrize("command", sorted(OUTPUT_COMMANDS))
def test_a_character_device_output_is_written_through_never_replaced(command, tmp_path,
                                                                     short_log):
    arguments, suffix = OUTPUT_COMMANDS[command]
    device = character_device(tmp_path / f"null.{suffix}", 1, 3)  # as /dev/null
    proc = run_cli(*arguments(short_log, device))
    assert proc.returncode == 0, proc.stderr
    assert stat.S_ISCHR(device.stat().st_mode)
    assert os.listdir(tmp_path) == [device.name]  # no temporary left beside it


def test_a_full_device_is_exit_2_and_stays_a_device(tmp_path, short_log):
    device = character_device(tmp_path / "full.csv", 1, 7)  # as /dev/full
    proc = run_cli("replay", short_log, "--csv", device)
    assert proc.returncode == 2, proc.stderr
    assert "No space left on device" in proc.stderr
    assert stat.S_ISCHR(device.stat().st_mode)


def test_stdout_as_an_output_writes_the_csv_to_stdout(tmp_path, short_log):
    """``--csv /dev/stdout``: /dev/stdout is a link to /proc/self/fd/1 (here
    a pipe); a link of the same kind in tmp_path stands for it, so that no
    test can ever replace the machine's own."""
    stdout = tmp_path / "stdout"
    stdout.symlink_to("/proc/self/fd/1")
    proc = run_cli("replay", short_log, "--csv", stdout)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("time_s,")
    assert proc.stdout.count("\n") > 1000
    assert stdout.is_symlink() and os.readlink(stdout) == "/proc/self/fd/1"


def test_a_fifo_output_is_written_through(tmp_path, short_log):
    fifo = tmp_path / "rows.csv"
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_text()), daemon=True)
    reader.start()
    proc = run_cli("replay", short_log, "--csv", fifo)
    reader.join(30)
    assert proc.returncode == 0, proc.stderr
    assert received and received[0].startswith("time_s,") and received[0].count("\n") > 1000
    assert stat.S_ISFIFO(fifo.stat().st_mode)


def test_a_folder_or_socket_output_is_refused(tmp_path, short_log):
    import socket
    (tmp_path / "folder.csv").mkdir()
    proc = run_cli("replay", short_log, "--csv", tmp_path / "folder.csv")
    assert proc.returncode == 2 and "is a folder" in proc.stderr
    with socket.socket(socket.AF_UNIX) as s:
        s.bind(str(tmp_path / "sock.csv"))
        proc = run_cli("replay", short_log, "--csv", tmp_path / "sock.csv")
    assert proc.returncode == 2 and "is a socket" in proc.stderr


# --- 2, 3. campaigns: no output over an input or another output ----------------------


def test_a_campaign_never_overwrites_its_input_bag(tmp_path, short_bag):
    folder = tmp_path / "D"
    folder.mkdir()
    bag = folder / "flight.mcap"
    bag.write_bytes(short_bag.read_bytes())
    before = bag.read_bytes()
    for arguments in (("replay", folder, "--out", folder, "--bags"),
                      ("replay", bag, "--jobs", "1", "--out", folder, "--bags")):
        proc = run_cli(*arguments)
        assert proc.returncode == 2, proc.stderr
        assert "is the input" in proc.stderr
        assert bag.read_bytes() == before
        assert sorted(os.listdir(folder)) == ["flight.mcap"]  # nothing started


def test_campaign_outputs_have_distinct_names_and_one_flight_is_one_row(tmp_path, short_log):
    for folder in ("a/x", "b/x", "c"):
        (tmp_path / folder).mkdir(parents=True)
        (tmp_path / folder / "demo.tlog").write_bytes(short_log.read_bytes())
    os.link(tmp_path / "c/demo.tlog", tmp_path / "c/hard.tlog")
    (tmp_path / "c/soft.tlog").symlink_to("demo.tlog")
    summary = tmp_path / "O" / "flights.csv"
    proc = subprocess.run([sys.executable, "-m", "orni_aero", "replay", "a/x/demo.tlog",
                           "b/x/demo.tlog", "c/", "./c/demo.tlog", "c/hard.tlog",
                           "--out", "O", "--jobs", "2", "--summary", str(summary)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300,
                          env=os.environ | {"PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr
    import csv
    with open(summary) as f:
        rows = list(csv.DictReader(f))
    assert [r["log"] for r in rows] == ["a/x/demo.tlog", "b/x/demo.tlog", "c/demo.tlog"]
    names = [r["output_name"] for r in rows]
    assert names == ["a_x_demo", "b_x_demo", "c_demo"]
    for name in names:
        assert (tmp_path / "O" / f"{name}.csv").stat().st_size > 10_000
        assert (tmp_path / "O" / f"{name}.png").is_file()
    assert "3 of 3 flights" in proc.stdout


def test_output_names_differ_by_suffix_then_by_folders(tmp_path):
    from orni_aero.replay.campaign import output_names
    a, b = str(tmp_path / "a_b/c.tlog"), str(tmp_path / "a/b_c.tlog")
    assert output_names([a, b]) == {a: "c", b: "b_c"}
    deep, shallow = str(tmp_path / "p/q/c.tlog"), str(tmp_path / "q/c.tlog")
    assert output_names([deep, shallow]) == {deep: "p_q_c", shallow: f"{tmp_path.name}_q_c"}
    tlog, dataflash = str(tmp_path / "a/b_c.tlog"), str(tmp_path / "a/b_c.bin")
    assert output_names([tlog, dataflash]) == {tlog: "b_c_tlog", dataflash: "b_c_bin"}
    assert output_names([tlog]) == {tlog: "b_c"}


# --- 7. a device is a live link ---------------------------------------------------------


def test_replay_of_a_serial_device_is_refused_at_once(tmp_path):
    tty = character_device(tmp_path / "ttyS0", 4, 64)  # a serial port's numbers
    proc = run_cli("replay", tty, timeout=30)
    assert proc.returncode == 2
    assert "a device (a serial port: a live link)" in proc.stderr


# --- 11. signals end a campaign as Ctrl-C does ---------------------------------------


def processes_naming(marker: str) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if marker.encode() in (entry / "cmdline").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_ends_the_workers_and_writes_the_summary_of_the_rows_done(
        signum, tmp_path, short_log):
    logs = tmp_path / f"campaign_{signum.name}"
    logs.mkdir()
    for i in range(10):
        (logs / f"f{i:02d}.tlog").write_bytes(short_log.read_bytes())
    summary = tmp_path / "summary.csv"
    proc = subprocess.Popen([sys.executable, "-m", "orni_aero", "replay", str(logs),
                             "--jobs", "2", "--summary", str(summary)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline()  # a flight done: the workers are busy with the next
    assert "estimates; ok" in first, proc.stderr.read()
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum, err
    assert f"interrupted ({signum.name})" in out
    rows = summary.read_text().splitlines()[1:]
    assert 1 <= len(rows) < 10
    deadline = time.monotonic() + 5
    while processes_naming(str(logs)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert processes_naming(str(logs)) == []  # no worker left behind


# --- 13, 14. inspect: commands that run, messages that fit ---------------------------


@pytest.mark.parametrize("name", ["my flight's $HOME;x.tlog", "-dash.tlog"])
def test_the_suggested_command_runs_in_a_shell(name, tmp_path, short_log):
    (tmp_path / name).write_bytes(short_log.read_bytes())
    inspect = subprocess.run([sys.executable, "-m", "orni_aero", "inspect", "--json", "--", name],
                             cwd=tmp_path, capture_output=True, text=True, timeout=120,
                             env=os.environ | {"PYTHONPATH": str(ROOT)})
    assert inspect.returncode == 0, inspect.stderr
    command = json.loads(inspect.stdout)["suggested_command"]
    assert command.startswith("orni-aero replay ")
    shell = command.replace("orni-aero replay", f"{shlex.quote(sys.executable)} -m orni_aero "
                            "replay --json", 1)
    proc = subprocess.run(["bash", "-c", shell], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120, env=os.environ | {"PYTHONPATH": str(ROOT),
                                                         "HOME": "/nonexistent"})
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["estimates"] > 500


def fixed_wing_log(path: Path, seconds: float = 20.0, rate: float = 50.0) -> None:
    """A fixed wing's telemetry: HEARTBEAT as MAV_TYPE_FIXED_WING, its
    SERVOn_FUNCTION parameters, and SERVO_OUTPUT_RAW at ``rate`` whose
    channels move as control surfaces and a throttle do (slowly)."""
    import math

    from pymavlink.dialects.v20 import ardupilotmega as mavlink2
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    records = []
    for i, (name, value) in enumerate((("SERVO1_FUNCTION", 4), ("SERVO2_FUNCTION", 19),
                                       ("SERVO3_FUNCTION", 70), ("SERVO4_FUNCTION", 21))):
        records.append((0.01 * i, mav.param_value_encode(name.encode(), value, 2, 4, i)))
    for k in range(int(seconds * rate)):
        t = k / rate
        if k % int(rate) == 0:
            records.append((t, mav.heartbeat_encode(mavlink2.MAV_TYPE_FIXED_WING, 3, 0, 0, 4)))
        if k % 5 == 0:
            records.append((t, mav.vfr_hud_encode(14.0, 14.0, 0, 60, 0.0, 0.0)))
        aileron = int(1500 + 80 * math.sin(2 * math.pi * 0.15 * t))
        elevator = int(1500 + 40 * math.sin(2 * math.pi * 0.07 * t))
        throttle = int(1300 + 10 * t)
        records.append((t, mav.servo_output_raw_encode(int(t * 1e6), 0, aileron, elevator,
                                                       throttle, 1500, 0, 0, 0, 0)))
    with open(path, "wb") as f:
        for t, msg in records:
            f.write(struct.pack(">Q", int((1.7e9 + t) * 1e6)) + msg.pack(mav))


def test_inspect_says_a_fixed_wing_log_does_not_flap(tmp_path):
    log = tmp_path / "plane.tlog"
    fixed_wing_log(log)
    proc = run_cli("inspect", log)
    assert proc.returncode == 0, proc.stderr
    assert "vehicle: MAV_TYPE_FIXED_WING" in proc.stdout
    assert "nothing in this log flaps (the vehicle's HEARTBEAT: MAV_TYPE_FIXED_WING)" \
        in proc.stdout
    assert "SERVO3_FUNCTION=70, throttle" in proc.stdout
    assert "SERVO1_FUNCTION=4, aileron" in proc.stdout
    assert "log the flap source" not in proc.stdout  # 50 samples/s would show a flap


REAL = ROOT.parent / "shared" / "data" / "mavlink"


@pytest.mark.skipif(not REAL.is_dir(), reason="../shared/data/mavlink is absent next to a clone")
def test_inspect_of_real_fixed_wing_logs_says_they_do_not_flap():
    proc = run_cli("inspect", REAL / "uavlogviewer_vtol_sitl.tlog")
    assert proc.returncode == 0, proc.stderr
    assert "nothing in this log flaps (the vehicle's HEARTBEAT: MAV_TYPE_FIXED_WING)" \
        in proc.stdout
    assert "SERVO2_FUNCTION=19, elevator" in proc.stdout
    # Logged at about 4 samples a second, the log could not show a flap: said as such.
    assert "could not show a flap faster than" in proc.stdout


def test_inspect_of_a_truncated_bag_lists_its_topics_span_and_truncation(tmp_path, short_bag):
    chunked = tmp_path / "chunked.mcap"  # chunks of 64 KiB: half a file holds several
    bag_with_channels(chunked, short_bag, lambda topic, schema, encoding: (schema, encoding),
                      chunk_size=1 << 16)
    half = tmp_path / "half.mcap"
    half.write_bytes(chunked.read_bytes()[: chunked.stat().st_size // 2])
    proc = run_cli("inspect", half, "--json")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["truncated"] is True
    assert report["topics"]["/flap_state"] == "sensor_msgs/msg/JointState"
    assert report["topic_messages"]["/flap_state"] > 100
    assert 1.0 < report["span_s"] < 5.0
    text = run_cli("inspect", half).stdout
    assert "warning: truncated" in text and "/flap_state" in text


# --- 8, 9, 15. MCAP files of every shape ------------------------------------------------


def record(opcode: int, content: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(content)) + content


def string(text: str) -> bytes:
    return struct.pack("<I", len(text.encode())) + text.encode()


def chunk(body: bytes, size: int | None = None, crc: int | None = None,
          compression: str = "", compressed: bytes | None = None) -> bytes:
    data = body if compressed is None else compressed
    return record(CHUNK, struct.pack("<QQQI", 0, 0, len(body) if size is None else size,
                                     zlib.crc32(body) if crc is None else crc)
                  + string(compression) + struct.pack("<Q", len(data)) + data)


def mcap_of(short_bag: Path, extra: list[bytes], where: str = "after_header") -> bytes:
    """The short bag with ``extra`` records put after its header record."""
    data = short_bag.read_bytes()
    header_length = struct.unpack_from("<Q", data, len(MAGIC) + 1)[0]
    cut = len(MAGIC) + 9 + header_length
    return data[:cut] + b"".join(extra) + data[cut:]


@pytest.mark.parametrize("bad", [
    "empty message", "empty schema", "one-byte channel", "three-byte message in a chunk",
    "short chunk header", "channel with a cut string"])
def test_a_malformed_record_is_counted_never_an_internal_error(bad, tmp_path, short_bag):
    records = {
        "empty message": [record(MESSAGE, b"")],
        "empty schema": [record(SCHEMA, b"")],
        "one-byte channel": [record(CHANNEL, b"\x01")],
        "three-byte message in a chunk": [chunk(record(MESSAGE, b"\x01\x00\x00"), crc=0)],
        "short chunk header": [record(CHUNK, b"\x00" * 10)],
        "channel with a cut string": [record(CHANNEL, struct.pack("<HH", 9, 1)
                                             + struct.pack("<I", 500) + b"abc")],
    }[bad]
    path = tmp_path / "bad.mcap"
    path.write_bytes(mcap_of(short_bag, records))
    proc = run_cli("replay", path, "--json")
    assert proc.returncode in (0, 1), proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["bad_records"] >= 1
    assert summary["estimates"] > 500  # the good records are all read


def test_an_lz4_bomb_is_a_bad_chunk_read_in_bounded_memory(tmp_path, short_bag):
    """One chunk of 512 MiB of zeros (about 2 MB of lz4) declared as what it
    is, and one declared as 1 MiB: both bad chunks, and the read's memory
    stays far below either."""
    import lz4.frame
    compressor = lz4.frame.LZ4FrameCompressor()
    zeros = bytes(1 << 20)
    packed = io.BytesIO()
    packed.write(compressor.begin())
    for _ in range(512):
        packed.write(compressor.compress(zeros))
    packed.write(compressor.flush())
    bomb = packed.getvalue()
    assert len(bomb) < 4_000_000
    records = [chunk(b"", size=512 << 20, crc=0, compression="lz4", compressed=bomb),
               chunk(b"", size=1 << 20, crc=0, compression="lz4", compressed=bomb)]
    path = tmp_path / "bomb.mcap"
    path.write_bytes(mcap_of(short_bag, records))
    # VmHWM: this process's own peak (ru_maxrss would keep the peak of the
    # forked test runner across exec).
    script = ("import re, sys; from orni_aero.cli import main; "
              f"rc = main(['replay', {str(path)!r}, '--json']); "
              "status = open('/proc/self/status').read(); "
              "print('maxrss_kb', re.search(r'VmHWM:\\s+(\\d+)', status).group(1), "
              "file=sys.stderr); sys.exit(rc)")
    started = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120, env=os.environ | {"PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr
    assert time.monotonic() - started < 60
    assert json.loads(proc.stdout)["bad_records"] == 2
    maxrss_mb = int(proc.stderr.split("maxrss_kb")[1].split()[0]) / 1024
    assert maxrss_mb < 300, maxrss_mb


def test_a_zstd_chunk_is_decompressed_to_its_declared_size_only(tmp_path):
    import zstandard
    body = record(MESSAGE, bytes(30))
    honest = zstandard.ZstdCompressor().compress(body)
    lying = zstandard.ZstdCompressor().compress(body * 1000)
    data = (MAGIC + record(HEADER, string("ros2") + string("test"))
            + chunk(body, compression="zstd", compressed=honest)
            + chunk(body, compression="zstd", compressed=lying)
            + record(DATA_END, b"\0\0\0\0") + record(FOOTER, bytes(20)) + MAGIC)
    report = McapReadReport()
    assert list(read_messages(io.BytesIO(data), lambda c: True, report)) == []
    assert report.bad_chunks == 1  # the one that holds more than it declares
    assert report.bad_records == 1  # the honest one's message has no channel


def bag_with_channels(path: Path, short_bag: Path, change, chunk_size: int = 1 << 20) -> None:
    """The short bag's messages rewritten with ``change(topic, schema,
    encoding) -> (schema, encoding)`` for each channel."""
    report = McapReadReport()
    with open(short_bag, "rb") as f:
        messages = list(read_messages(f, lambda c: True, report))
    with open(path, "wb") as f:
        writer = McapWriter(f, profile="ros2", library="test", chunk_size=chunk_size)
        ids = {}
        for channel, _, _ in messages:
            if channel.topic not in ids:
                schema, encoding = change(channel.topic, channel.schema_name, channel.encoding)
                schema_id = writer.schema(schema, "ros2msg", b"") if schema else 0
                ids[channel.topic] = writer.channel(channel.topic, encoding, schema_id, {})
        for channel, log_time, data in messages:
            writer.message(ids[channel.topic], log_time, data)
        writer.finish()


def test_a_flap_channel_not_in_cdr_says_so(tmp_path, short_bag):
    path = tmp_path / "json.mcap"
    bag_with_channels(path, short_bag, lambda topic, schema, encoding: (
        schema, "json" if topic == "/flap_state" else encoding))
    proc = run_cli("replay", path)
    assert proc.returncode == 2
    assert "/flap_state is encoded as 'json', not 'cdr'" in proc.stderr


def test_an_airspeed_channel_without_a_schema_says_so(tmp_path, short_bag):
    path = tmp_path / "noschema.mcap"
    bag_with_channels(path, short_bag, lambda topic, schema, encoding: (
        "" if topic == "/airspeed" else schema, encoding))
    proc = run_cli("replay", path)
    assert proc.returncode == 1
    assert "no airspeed: /airspeed has no schema" in proc.stderr


# --- 10. a bag folder as rosbag2 wrote it ----------------------------------------------


def split_bag(folder: Path, short_bag: Path, names: tuple[str, str]) -> None:
    """The short bag as a split bag folder: its first half of messages in
    ``names[0]``, the rest in ``names[1]``, and the metadata.yaml that lists
    them in that order."""
    import yaml
    report = McapReadReport()
    with open(short_bag, "rb") as f:
        messages = list(read_messages(f, lambda c: True, report))
    folder.mkdir()
    half = len(messages) // 2
    for name, part in zip(names, (messages[:half], messages[half:]), strict=True):
        with open(folder / name, "wb") as f:
            writer = McapWriter(f, profile="ros2", library="test")
            ids = {}
            for channel, _, _ in messages:
                if channel.topic not in ids:
                    ids[channel.topic] = writer.channel(
                        channel.topic, channel.encoding,
                        writer.schema(channel.schema_name, "ros2msg", b""), {})
            for channel, log_time, data in part:
                writer.message(ids[channel.topic], log_time, data)
            writer.finish()
    (folder / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "version": 9, "storage_identifier": "mcap", "relative_file_paths": list(names)}}))


def test_a_split_bag_folder_is_read_in_its_metadata_order_and_nothing_else(tmp_path,
                                                                           short_bag):
    whole = tmp_path / "whole.csv"
    assert run_cli("replay", short_bag, "--csv", whole).returncode == 0
    folder = tmp_path / "bag"
    split_bag(folder, short_bag, ("bag_2.mcap", "bag_10.mcap"))  # sorted: 10 before 2
    (folder / "stray.mcap").write_bytes(short_bag.read_bytes())  # not in metadata.yaml
    rows = tmp_path / "split.csv"
    proc = run_cli("replay", folder, "--csv", rows, "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["time_reversals"] == 0
    assert rows.read_text() == whole.read_text()
    # A bag is never written into a bag folder (its metadata.yaml would not list it).
    proc = run_cli("replay", folder / "bag_2.mcap", "--bag", folder / "new.mcap")
    assert proc.returncode == 2 and "is inside the rosbag2 bag folder" in proc.stderr
    assert not (folder / "new.mcap").exists()


def test_a_split_file_missing_is_a_warning_and_the_rest_is_read(tmp_path, short_bag):
    folder = tmp_path / "bag"
    split_bag(folder, short_bag, ("bag_0.mcap", "bag_1.mcap"))
    (folder / "bag_1.mcap").unlink()
    proc = run_cli("replay", folder, "--json")
    assert proc.returncode == 0, proc.stderr
    assert "lists bag_1.mcap, which the folder does not hold" in proc.stderr
    assert json.loads(proc.stdout)["estimates"] > 200


def test_a_bag_folder_without_rosbag2_metadata_is_refused(tmp_path, short_bag):
    folder = tmp_path / "bag"
    folder.mkdir()
    (folder / "metadata.yaml").write_text("something: else\n")
    (folder / "a.mcap").write_bytes(short_bag.read_bytes())
    proc = run_cli("replay", folder)
    assert proc.returncode == 2 and "is not rosbag2's" in proc.stderr


# --- the rules, as functions ----------------------------------------------------------


def test_output_target_rules(tmp_path):
    from orni_aero.errors import InputError
    from orni_aero.report import output_target
    regular = tmp_path / "a.csv"
    regular.write_text("x")
    assert output_target(regular) == (regular, False)
    assert output_target(tmp_path / "new.csv") == (tmp_path / "new.csv", False)
    link = tmp_path / "l.csv"
    link.symlink_to(regular)
    assert output_target(link) == (regular, False)
    chain = tmp_path / "chain.csv"
    chain.symlink_to(link)
    assert output_target(chain) == (regular, False)
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    assert output_target(fifo) == (fifo, True)
    with pytest.raises(InputError, match="is a folder"):
        output_target(tmp_path)
