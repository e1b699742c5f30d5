# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Campaigns and sweeps on Dask (issue 29), through the command line: a
LocalCluster gives the local pool's rows, a worker killed mid-flight has its
flight rerun elsewhere (every row once), a worker that cannot see the inputs
is refused by name, a sweep on the cluster is the local sweep to the last
bit, and nothing loads Dask unless asked. Clusters are small and logs short
(the suite's time)."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest
from common import run_cli

from orni_aero.config import load_config
from orni_aero.synthetic.flight import Segment
from orni_aero.synthetic.tlog import write_tlog

distributed = pytest.importorskip(
    "distributed", reason="dask and distributed are not in this environment (the Jazzy "
    "stack's: they have no rosdep key; docs/fleet.md)")

pytestmark = pytest.mark.edges


def flights(folder, n: int = 3, seconds: float = 2.0, rate: float = 100.0) -> list[str]:
    """``n`` good flights, one that gives no estimate (its flap source
    logged too slowly for the tracker: exit 1), and a broken file (exit 2)."""
    cfg = load_config()
    logs = []
    for i in range(n):
        path = folder / f"good{i}.tlog"
        write_tlog(str(path), cfg, [Segment(seconds, (4.0, 4.0), (7.0, 7.0))],
                   flap_rate_hz=rate, seed=i)
        logs.append(str(path))
    still = folder / "slow.tlog"
    write_tlog(str(still), cfg, [Segment(seconds, (4.0, 4.0), (7.0, 7.0))], flap_rate_hz=3.8)
    broken = folder / "broken.tlog"
    broken.write_bytes(b"\xfe\x09" + bytes(200))
    return logs + [str(still), str(broken)]


def campaign(*args, timeout: float = 300):
    proc = run_cli("replay", *args, "--json", timeout=timeout)
    return proc, json.loads(proc.stdout) if proc.stdout.strip().startswith("{") else None


def test_a_local_cluster_gives_the_rows_of_the_local_pool(tmp_path):
    logs = flights(tmp_path)
    local, local_rows = campaign(*logs, "--jobs", "1")
    fleet, fleet_rows = campaign(*logs, "--scheduler", "local:2", "--out", tmp_path / "out")
    assert local.returncode == fleet.returncode == 1, fleet.stderr  # not every log estimated
    assert fleet_rows["flights"] == local_rows["flights"]
    assert [r["exit_status"] for r in fleet_rows["flights"]] == [0, 0, 0, 1, 2]
    # Each worker wrote its flight's outputs into --out.
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(
        f"good{i}.{ext}" for i in range(3) for ext in ("csv", "png"))
    assert "dashboard" in fleet.stderr


def test_a_sweep_on_the_cluster_is_the_local_sweep_to_the_last_bit(tmp_path):
    args = ["sweep", "kinematics.frequency_hz", "1", "6", "60"]
    assert run_cli(*args, "--csv", tmp_path / "local.csv").returncode == 0
    proc = run_cli(*args, "--csv", tmp_path / "fleet.csv", "--scheduler", "local:2")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "fleet.csv").read_bytes() == (tmp_path / "local.csv").read_bytes()


def test_nothing_loads_dask_unless_a_scheduler_is_asked_for(tmp_path):
    log = flights(tmp_path, n=1)[0]
    code = ("import sys\nfrom orni_aero.cli import main\n"
            f"status = main(['replay', {log!r}, {log!r}, '--jobs', '1', '--json'])\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', "
            "'distributed')), file=sys.stderr)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.stderr.strip().splitlines()[-1] == "[]", proc.stderr


@pytest.fixture
def cluster():
    """A LocalCluster of two worker processes owned by the test (its workers'
    process ids known), and its client."""
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as local, Client(local) as client:
        yield local, client


def test_a_worker_killed_mid_flight_has_its_flight_rerun_and_every_row_once(tmp_path,
                                                                            cluster):
    local, client = cluster
    logs = flights(tmp_path, n=4, seconds=20.0, rate=200.0)[:4]
    proc = subprocess.Popen([sys.executable, "-m", "orni_aero", "replay", *logs, "--json",
                             "--scheduler", local.scheduler_address],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pids = client.run(os.getpid)
    killed = None
    deadline = time.monotonic() + 60
    while killed is None and time.monotonic() < deadline:
        busy = [w for w, keys in client.processing().items() if keys]
        if busy:
            time.sleep(0.3)  # into the flight
            killed = pids[busy[0]]
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    out, err = proc.communicate(timeout=240)
    assert killed is not None, err
    rows = json.loads(out)["flights"]
    assert [r["log"] for r in rows] == logs, err  # every flight, once, in order
    assert all(r["exit_status"] == 0 for r in rows), rows
    assert proc.returncode == 0


def test_a_worker_that_cannot_see_the_inputs_is_refused_by_name(tmp_path, cluster):
    local, client = cluster
    logs = flights(tmp_path, n=1)[:1]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    # A third worker whose working folder is another: the relative path is no
    # file there (as on a machine without the shared storage).
    worker = subprocess.Popen([os.path.join(os.path.dirname(sys.executable), "dask"),
                               "worker", local.scheduler_address, "--nthreads", "1",
                               "--no-dashboard", "--name", "blind"],
                              cwd=elsewhere, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        client.wait_for_workers(3, timeout=60)
        blind = [w for w, info in client.scheduler_info(n_workers=-1)["workers"].items()
                 if info.get("name") == "blind"]
        # The path relative to the working folder of this process, of the
        # cluster's two workers and of the command; not of the third's.
        relative = os.path.relpath(logs[0])
        out = os.path.relpath(tmp_path / "out")
        proc = subprocess.run([sys.executable, "-m", "orni_aero", "replay", relative,
                               "--scheduler", local.scheduler_address, "--out", out],
                              capture_output=True, text=True, timeout=120)
    finally:
        worker.terminate()
        worker.wait(30)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f"worker {blind[0]} cannot see {relative}" in proc.stderr, proc.stderr
    assert proc.stderr.count("cannot see") == 1  # the two that can see it are not named
    assert not (tmp_path / "out" / "good0.csv").exists()  # refused before the first flight


def test_sigterm_ends_a_fleet_campaign_with_the_summary_of_what_finished(tmp_path):
    logs = flights(tmp_path, n=6, seconds=10.0, rate=200.0)[:6]
    summary = tmp_path / "flights.csv"
    proc = subprocess.Popen([sys.executable, "-m", "orni_aero", "replay", *logs,
                             "--scheduler", "local:1", "--summary", str(summary)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline()  # the first flight's line: one has finished
    assert first.startswith(logs[0]), first + proc.stderr.read()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    with open(summary) as f:
        rows = list(csv.DictReader(f))
    assert 1 <= len(rows) < len(logs)
    assert [r["log"] for r in rows] == logs[:len(rows)]


def test_a_lost_scheduler_ends_the_campaign_with_exit_2_and_the_rows_so_far(tmp_path):
    """The scheduler (a process of its own) killed mid-campaign: the command
    ends with exit 2, says so, and its summary holds the flights finished."""
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    port = _free_tcp_port()
    scheduler = subprocess.Popen([dask, "scheduler", "--port", str(port), "--no-dashboard"],
                                 cwd=tmp_path, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
    address = f"tcp://127.0.0.1:{port}"
    worker = subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard"],
                              cwd=tmp_path, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    logs = flights(tmp_path, n=8, seconds=10.0, rate=200.0)[:8]
    summary = tmp_path / "flights.csv"
    try:
        proc = subprocess.Popen([sys.executable, "-m", "orni_aero", "replay", *logs,
                                 "--scheduler", address, "--summary", str(summary)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        first = proc.stdout.readline()  # a flight has finished
        assert first.startswith(logs[0]), first + proc.stderr.read()
        scheduler.kill()
        out, err = proc.communicate(timeout=180)
    finally:
        for p in (scheduler, worker):
            p.kill()
            p.wait(30)
    assert proc.returncode == 2, out + err
    assert "the scheduler was lost" in err
    with open(summary) as f:
        rows = list(csv.DictReader(f))
    assert 1 <= len(rows) < len(logs) and all(r["exit_status"] == "0" for r in rows)


def _free_tcp_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
