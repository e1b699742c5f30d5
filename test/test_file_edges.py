# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The file and link doors of issue 35, through the command line and the
installed nodes: a standard stream stays a stream (an append stays an
append), a bag folder's metadata.yaml names files inside it only and each
once, a path that exists is never a pattern, a cut .tlog says so, a file of
garbage is refused at once, a link URL pymavlink would misread is refused
naming the forms, and a node whose ROS arguments do not parse exits 2."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from common import run_cli

from orni_aero.config import load_config
from orni_aero.link.transport import check_link_url
from orni_aero.sources.common import SourceError
from orni_aero.synthetic.flight import Segment
from orni_aero.synthetic.tlog import write_tlog

pytestmark = pytest.mark.edges

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    log = tmp_path_factory.mktemp("file_edges") / "short.tlog"
    write_tlog(str(log), load_config(), [Segment(4.0, (4.0, 4.0), (7.0, 7.0))],
               flap_rate_hz=100.0)
    return log


def orni_aero_in_shell(command: str, cwd: Path) -> subprocess.CompletedProcess:
    """A shell line with ``orni-aero`` as the user types it (its redirections
    the shell's own)."""
    program = shlex.join([sys.executable, "-m", "orni_aero"])
    return subprocess.run(["bash", "-c", command.replace("orni-aero", program)], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_csv_to_dev_stdout_appended_to_a_file_keeps_what_the_file_held(tmp_path, short_log):
    """Item 1: `--csv /dev/stdout >> keep.txt` appends: what keep.txt held
    stays at its start, the CSV and the summary follow (the stream written
    through, not the file behind it replaced)."""
    keep = tmp_path / "keep.txt"
    keep.write_text("kept line\n")
    proc = orni_aero_in_shell(f"orni-aero replay {short_log} --csv /dev/stdout >> keep.txt",
                              tmp_path)
    assert proc.returncode == 0, proc.stderr
    text = keep.read_text()
    assert text.startswith("kept line\ntime_s,status,"), text[:200]
    assert text.rstrip().endswith("wrote /dev/stdout")  # the summary after the CSV
    assert text.count("\ntime_s,") == 1 and text.count("\n") > 300
    # And with `>`, the stream's file holds the CSV then the summary, whole.
    proc = orni_aero_in_shell(f"orni-aero replay {short_log} --csv /dev/stdout > new.txt",
                              tmp_path)
    assert proc.returncode == 0, proc.stderr
    new = (tmp_path / "new.txt").read_text()
    assert new.startswith("time_s,status,") and new.rstrip().endswith("wrote /dev/stdout")


def bag_folder(tmp_path: Path, short_log: Path, entries: list[str]) -> Path:
    """A bag folder ``up`` whose metadata.yaml lists ``entries``; the short
    log's bag written as ``up/f0.mcap`` and as ``f1.mcap`` beside it."""
    folder = tmp_path / "up"
    folder.mkdir()
    for path in (folder / "f0.mcap", tmp_path / "f1.mcap"):
        assert run_cli("replay", short_log, "--bag", path).returncode == 0
    (folder / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "version": 9, "storage_identifier": "mcap", "relative_file_paths": entries}}))
    return folder


@pytest.mark.parametrize("entry", ["../f1.mcap", "ABSOLUTE"])
def test_a_metadata_yaml_naming_a_file_outside_its_folder_is_refused(tmp_path, short_log,
                                                                     entry):
    """Item 2: an entry outside the folder is refused with the reason, and
    the file it names is never overwritten (a single replay, a campaign)."""
    entry = str(tmp_path / "f1.mcap") if entry == "ABSOLUTE" else entry
    folder = bag_folder(tmp_path, short_log, [entry])
    outside = tmp_path / "f1.mcap"
    before = outside.read_bytes()
    proc = run_cli("replay", folder, "--bag", outside)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "not a file inside the bag folder" in proc.stderr or "is the input" in proc.stderr
    proc = run_cli("replay", folder, short_log, "--out", tmp_path, "--bags", "--jobs", "1")
    assert proc.returncode in (1, 2), proc.stderr
    assert outside.read_bytes() == before
    proc = run_cli("replay", folder, "--json")
    assert proc.returncode == 2 and f"names {entry!r}, not a file inside the bag folder" \
        in proc.stderr, proc.stderr


def test_a_metadata_yaml_listing_a_file_twice_reads_it_once_and_says_so(tmp_path, short_log):
    once = bag_folder(tmp_path, short_log, ["f0.mcap"])
    single = json.loads(run_cli("replay", once, "--json").stdout)
    (once / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "version": 9, "storage_identifier": "mcap",
        "relative_file_paths": ["f0.mcap", "f0.mcap"]}}))
    proc = run_cli("replay", once, "--json")
    assert proc.returncode == 0, proc.stderr
    twice = json.loads(proc.stdout)
    assert twice["flap_samples"] == single["flap_samples"]
    assert twice["duration_s"] == pytest.approx(single["duration_s"])
    assert any("lists f0.mcap more than once: each file read once" in w
               for w in twice["warnings"]), twice["warnings"]


def test_a_path_that_exists_is_taken_literally_glob_characters_and_all(tmp_path, short_log):
    """Item 3: `x[1].tlog` is that file, not `x1.tlog`; a pattern is only a
    path that does not exist; inspect's suggested command runs as given."""
    literal = tmp_path / "x[1].tlog"
    literal.write_bytes(short_log.read_bytes())
    other = tmp_path / "x1.tlog"
    write_tlog(str(other), load_config(), [Segment(8.0, (4.0, 4.0), (7.0, 7.0))],
               flap_rate_hz=100.0)
    proc = run_cli("replay", literal, "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["duration_s"] < 5.0  # the 4 s log, not the 8 s one
    other.unlink()
    assert run_cli("replay", literal, "--json").returncode == 0
    suggested = json.loads(run_cli("inspect", literal, "--json").stdout)["suggested_command"]
    proc = orni_aero_in_shell(suggested + " --json", tmp_path)
    assert proc.returncode == 0 and json.loads(proc.stdout)["duration_s"] < 5.0, proc.stderr
    # A pattern still expands where no file has its name.
    proc = run_cli("replay", tmp_path / "x*.tlog", "--jobs", "1", "--json")
    assert [r["log"] for r in json.loads(proc.stdout)["flights"]] == [str(literal)]


def test_a_cut_tlog_counts_its_cut_record_and_says_truncated(tmp_path, short_log):
    """Item 6: the last record cut mid-frame is a bad record and a warning."""
    whole = json.loads(run_cli("replay", short_log, "--json").stdout)
    assert whole["bad_records"] == 0
    cut = tmp_path / "cut.tlog"
    data = short_log.read_bytes()
    for keep in (len(data) - 7, len(data) - 30):  # within a frame; within a stamp
        cut.write_bytes(data[:keep])
        proc = run_cli("replay", cut, "--json")
        summary = json.loads(proc.stdout)
        assert summary["bad_records"] == 1, keep
        assert any("truncated" in w for w in summary["warnings"]), summary["warnings"]
        assert "truncated" in proc.stderr


def test_a_file_of_garbage_is_refused_at_once(tmp_path):
    """Item 13: 20 MB of zeros as a .bin, or random bytes as a .tlog, are
    refused before they are read through, with what was found."""
    zeros = tmp_path / "zeros.bin"
    with open(zeros, "wb") as f:
        f.truncate(20_000_000)
    started = time.monotonic()
    proc = run_cli("replay", zeros, timeout=60)
    assert proc.returncode == 2, proc.stderr[-500:]
    assert "no DataFlash record starts in its first 1024 KiB: not a log" in proc.stderr
    assert len(proc.stderr) < 2000  # not a line per byte
    garbage = tmp_path / "noise.tlog"
    garbage.write_bytes(bytes((i * 7919) % 251 for i in range(3_000_000)))
    proc = run_cli("replay", garbage, timeout=60)
    assert proc.returncode == 2, proc.stderr[-500:]
    assert "not a log" in proc.stderr or "mostly garbage" in proc.stderr
    assert time.monotonic() - started < 50  # both, where each was 90 s and more before


@pytest.mark.parametrize(("url", "said"), [
    ("bogus:1.2.3.4:5", "not a link URL ('bogus' is no protocol here); expected udpin:"),
    ("udpout:nosuchhost.invalid:14550", "cannot resolve the host 'nosuchhost.invalid'"),
    ("udpin:[::1]:14550", "an IPv6 address: pymavlink's udpin links are IPv4 only"),
    ("udpin:0.0.0.0:", "expected udpin:HOST:PORT, PORT from 0 to 65535"),
    ("udpout:nosuchhost.invalid", "expected udpout:HOST:PORT"),
])
def test_a_link_url_pymavlink_would_misread_is_refused_naming_the_forms(url, said):
    """Item 17: the URL's fault is said, never 'connected' or pymavlink's
    'UDP ports must be specified as host:port'."""
    with pytest.raises(SourceError) as refused:
        check_link_url(url)
    assert said in str(refused.value)
    for good in ("udpin:0.0.0.0:14550", "udpout:localhost:14550", "tcp:127.0.0.1:5760",
                 "/dev/ttyACM0", "/dev/ttyUSB0,57600"):
        check_link_url(good)


@pytest.mark.ros
@pytest.mark.parametrize("name", ["aero_node", "mavlink_bridge"])
@pytest.mark.parametrize("arguments", [["--params-file", "/nonexistent.yaml"],
                                       ["-p", "mavlink.url"],
                                       ["-p", "mavlink.url:=udpin:0.0.0.0:"]])
def test_a_node_whose_ros_arguments_do_not_parse_exits_2_with_the_reason(name, arguments):
    """Item 14: not exit 0 (run_node took the failed init for a shutdown)."""
    executable = ROOT / "install" / "orni_aero" / "lib" / "orni_aero" / name
    if not executable.exists():
        pytest.skip("no colcon install (scripts/setup)")
    proc = subprocess.run([str(executable), "--ros-args", *arguments], capture_output=True,
                          text=True, timeout=60,
                          env=os.environ | {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    assert proc.returncode == 2, proc.stderr
    assert f"{name}: cannot start: its ROS arguments: Couldn't parse" in proc.stderr
