# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A flight campaign in one command: `orni-aero replay LOG1 LOG2 ... --jobs N
--summary flights.csv --out DIR`, through the CLI as a user runs it."""

import csv
import json
import signal
import subprocess
import sys

import pytest
from common import run_cli

from orni_aero.config import load_config
from orni_aero.replay.campaign import SUMMARY_COLUMNS
from orni_aero.synthetic.flight import Segment
from orni_aero.synthetic.tlog import write_tlog

pytestmark = pytest.mark.edges


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """Three short flights (one at another frequency) and a log that is not one."""
    folder = tmp_path_factory.mktemp("campaign")
    cfg = load_config()
    for name, frequency in (("a", 4.0), ("b", 4.0), ("c", 5.0)):
        write_tlog(str(folder / f"{name}.tlog"), cfg,
                   [Segment(4.0, (frequency, frequency), (7.0, 7.0))], flap_rate_hz=100.0)
    (folder / "broken.tlog").write_bytes(b"not a log at all")
    return folder


def test_a_campaign_is_a_row_per_flight_and_a_failing_log_is_a_row(tmp_path, flights):
    summary, out = tmp_path / "flights.csv", tmp_path / "out"
    proc = run_cli("replay", flights, "--jobs", "2", "--summary", summary, "--out", out)
    assert proc.returncode == 1, proc.stderr  # one log did not replay
    with open(summary) as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(SUMMARY_COLUMNS)
    assert [r["log"].rsplit("/", 1)[1] for r in rows] == ["a.tlog", "b.tlog", "broken.tlog",
                                                         "c.tlog"]
    broken = rows[2]
    assert broken["exit_status"] == "2" and "no flap samples" in broken["error"]
    single = json.loads(run_cli("replay", flights / "a.tlog", "--json").stdout)
    a = rows[0]
    assert int(a["estimates"]) == single["estimates"] and a["exit_status"] == "0"
    assert float(a["duration_s"]) == pytest.approx(single["duration_s"])
    assert float(rows[3]["frequency_max_hz"]) == pytest.approx(5.0, abs=0.1)
    assert 0.5 < float(a["lift_to_weight_mean"]) < 0.8  # the model's 0.63
    for name in ("a", "b", "c"):
        assert (out / f"{name}.csv").is_file()
        assert (out / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    assert not (out / "broken.csv").exists()


def test_a_campaign_of_globs_names_each_output_after_its_log(tmp_path, flights):
    other = tmp_path / "other"
    other.mkdir()
    (other / "a.tlog").write_bytes((flights / "a.tlog").read_bytes())
    out = tmp_path / "out"
    proc = run_cli("replay", str(flights / "[ab].tlog"), str(other / "*.tlog"), "--out", out,
                   "--json", "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    flights_json = json.loads(proc.stdout)["flights"]
    assert len(flights_json) == 3
    assert sorted(p.name for p in out.glob("*.csv")) == sorted([
        f"{flights.name}_a.csv", "b.csv", "other_a.csv"])


def test_a_campaign_longer_than_a_worker_lasted_ends(tmp_path, flights):
    """Twelve logs on one worker (a pool that renewed its workers hung at the
    first renewal on Python 3.11): every row, in order."""
    logs = []
    for i in range(12):
        logs.append(tmp_path / f"f{i:02d}.tlog")
        logs[-1].write_bytes((flights / "b.tlog").read_bytes())
    proc = run_cli("replay", *logs, "--jobs", "1", "--json", timeout=240)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)["flights"]
    assert [r["log"] for r in rows] == [str(p) for p in logs]


def test_ctrl_c_stops_a_campaign_with_the_rows_done_so_far(tmp_path, flights):
    many = []
    for i in range(12):
        copy = tmp_path / f"f{i:02d}.tlog"
        copy.write_bytes((flights / "a.tlog").read_bytes())
        many.append(copy)
    summary = tmp_path / "flights.csv"
    proc = subprocess.Popen([sys.executable, "-m", "orni_aero", "replay", *map(str, many),
                             "--jobs", "1", "--summary", str(summary)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline()  # the first flight's row
    assert "estimates; ok" in first, first + proc.stderr.read()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    with open(summary) as f:
        rows = list(csv.DictReader(f))
    assert 1 <= len(rows) < len(many) and all(r["exit_status"] == "0" for r in rows)


def test_a_spawned_worker_imports_the_command_line_without_running_it():
    """A campaign's workers are spawned: they import `python -m orni_aero`'s
    module as __mp_main__ (with the parent's argv), which must not run the
    campaign again inside each worker."""
    proc = subprocess.run([sys.executable, "-c", "import runpy, sys; sys.argv = ['x', "
                           "'replay', 'a.tlog', 'b.tlog']; runpy.run_module('orni_aero', "
                           "run_name='__mp_main__')"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0 and proc.stdout == "" and proc.stderr == ""
