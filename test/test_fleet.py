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
    assert "dashboard: http://" in fleet.stderr  # bokeh draws it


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
    process ids known), and its client. No dashboard: its scheduler runs in
    the test process, and bokeh's objects would stay there for the rest of
    the suite (twice the collector's passes, test/helpers.RosPeer)."""
    import dask
    from distributed import Client, LocalCluster
    # As `--scheduler local:N` configures its own, and docs/fleet.md a
    # scheduler of the user's: a task that ends two workers is failed.
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}), \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                         dashboard_address=None) as local, Client(local) as client:
        yield local, client


def kill_the_worker_running(client, key_part: str, times: int, timeout: float = 90) -> list:
    """SIGKILL the worker process running the task whose key holds
    ``key_part``, ``times`` times (each time it runs again, on whichever
    worker, a little into its run); the process ids killed."""
    killed = []
    deadline = time.monotonic() + timeout
    while len(killed) < times and time.monotonic() < deadline:
        running = [w for w, keys in client.processing().items()
                   if any(key_part in str(k) for k in keys)]
        if running:
            try:
                pid = client.run(os.getpid, workers=running[:1])[running[0]]
            except Exception:  # noqa: BLE001 - the worker went meanwhile: look again
                continue
            time.sleep(0.3)  # into the flight
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
            while any(key_part in str(k) for k in client.processing().get(running[0], ())) \
                    and time.monotonic() < deadline:
                time.sleep(0.02)  # until the scheduler has seen that worker gone
        time.sleep(0.02)
    return killed


def test_a_worker_killed_mid_flight_has_its_flight_rerun_and_every_row_once(tmp_path,
                                                                            cluster):
    local, client = cluster
    logs = flights(tmp_path, n=4, seconds=20.0, rate=200.0)[:4]
    proc = subprocess.Popen([sys.executable, "-m", "orni_aero", "replay", *logs, "--json",
                             "--scheduler", local.scheduler_address],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = kill_the_worker_running(client, "replay-", times=1)
    out, err = proc.communicate(timeout=240)
    assert len(killed) == 1, err
    rows = json.loads(out)["flights"]
    assert [r["log"] for r in rows] == logs, err  # every flight, once, in order
    assert all(r["exit_status"] == 0 for r in rows), rows
    assert proc.returncode == 0


def test_a_log_that_kills_its_worker_twice_is_a_failed_row_not_a_lost_campaign(tmp_path,
                                                                               cluster):
    local, client = cluster
    good = flights(tmp_path, n=1)[0]
    doomed = tmp_path / "doomed.tlog"
    write_tlog(str(doomed), load_config(), [Segment(60.0, (4.0, 4.0), (7.0, 7.0))],
               flap_rate_hz=200.0)
    proc = subprocess.Popen([sys.executable, "-m", "orni_aero", "replay", good, str(doomed),
                             "--json", "--scheduler", local.scheduler_address],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Twice among the others (KilledWorker at allowed-failures 1), then twice
    # again when it is rerun alone (issue 35: a flight queued on a dying
    # worker is rerun so, and only one that ends its worker alone is a row).
    killed = kill_the_worker_running(client, "doomed", times=4)
    out, err = proc.communicate(timeout=240)
    assert len(killed) == 4, err
    rows = json.loads(out)["flights"]
    assert [r["log"] for r in rows] == [good, str(doomed)]
    assert rows[0]["exit_status"] == 0
    assert rows[1]["exit_status"] == 3, rows[1]
    assert "the flight ended its worker, alone on it too: KilledWorker" in rows[1]["error"]
    assert proc.returncode == 1, err  # not every flight estimated; the campaign ran


def extra_worker(address: str, name: str, cwd, view: tuple | None = None):
    """A worker process of its own (``dask worker``) joined to ``address``,
    in working folder ``cwd``; with ``view`` (folder, other), in a mount
    namespace of its own where ``folder`` shows ``other``'s files (a machine
    whose storage holds other files under the same paths)."""
    command = [os.path.join(os.path.dirname(sys.executable), "dask"), "worker", address,
               "--nthreads", "1", "--no-dashboard", "--name", name]
    if view is not None:
        command = ["unshare", "-m", "sh", "-c", 'mount --bind "$0" "$1" && shift && exec "$@"',
                   str(view[1]), str(view[0]), *command]
    return subprocess.Popen(command, cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def test_workers_get_absolute_paths_and_one_that_sees_other_files_is_refused(tmp_path,
                                                                            cluster):
    """Issue 35, item 4: a relative path means the client's file on a worker
    whose working folder is another (it was that folder's file); a worker
    that sees another file under the path (its own storage), or none, is
    refused by name before the first flight."""
    local, client = cluster
    logs_folder = tmp_path / "logs"
    logs_folder.mkdir()
    logs = flights(logs_folder, n=1)[:1]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    # The worker's own folder holds a different flight under the same relative name.
    (elsewhere / "logs").mkdir()
    write_tlog(str(elsewhere / "logs" / "good0.tlog"), load_config(),
               [Segment(6.0, (5.0, 5.0), (8.0, 8.0))], flap_rate_hz=100.0)
    relative = os.path.relpath(logs[0], tmp_path)
    local_rows = json.loads(subprocess.run(
        [sys.executable, "-m", "orni_aero", "replay", relative, relative, "--jobs", "1",
         "--json"], cwd=tmp_path, capture_output=True, text=True, timeout=120).stdout)
    other = tmp_path / "other"
    other.mkdir()
    write_tlog(str(other / "good0.tlog"), load_config(),
               [Segment(3.0, (5.0, 5.0), (8.0, 8.0))], flap_rate_hz=100.0)
    empty = tmp_path / "empty"
    empty.mkdir()
    for name, view, said in (("elsewhere", None, None),
                             ("another-storage", (logs_folder, other), "sees another"),
                             ("no-storage", (logs_folder, empty), "cannot see")):
        worker = extra_worker(local.scheduler_address, name, elsewhere, view)
        try:
            client.wait_for_workers(3, timeout=60)
            joined = [w for w, info in client.scheduler_info(n_workers=-1)["workers"].items()
                      if info.get("name") == name]
            proc = subprocess.run([sys.executable, "-m", "orni_aero", "replay", relative,
                                   relative, "--json", "--scheduler", local.scheduler_address,
                                   "--out", "out"], cwd=tmp_path, capture_output=True,
                                  text=True, timeout=120)
        finally:
            worker.terminate()
            worker.wait(30)
            deadline = time.monotonic() + 30
            while len(client.scheduler_info(n_workers=-1)["workers"]) > 2 \
                    and time.monotonic() < deadline:
                time.sleep(0.1)
        if said is None:
            assert proc.returncode == 0, proc.stderr
            assert json.loads(proc.stdout)["flights"] == local_rows["flights"]
            assert "3 Dask workers" in proc.stderr
        else:
            assert proc.returncode == 2, proc.stdout + proc.stderr
            assert f"worker {joined[0]} {said} {logs[0]}" in proc.stderr, proc.stderr
            assert proc.stderr.count(said) == 1  # the two that see it are not named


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


def test_a_scheduler_and_workers_of_their_own_run_the_campaign_sweep_and_optimizer(tmp_path):
    """As on two machines: `dask scheduler` and two `dask worker` processes;
    a campaign gives the `--jobs 1` rows, a sweep the local sweep's CSV, the
    optimizer's starts the local answer and identify the local fit, to the
    last bit."""
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    port = _free_tcp_port()
    address = f"tcp://127.0.0.1:{port}"
    processes = [subprocess.Popen([dask, "scheduler", "--port", str(port), "--no-dashboard"],
                                  cwd=tmp_path, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)]
    processes += [subprocess.Popen([dask, "worker", address, "--nthreads", "1",
                                    "--no-dashboard"], cwd=tmp_path,
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                  for _ in range(2)]
    try:
        logs = flights(tmp_path, n=2)
        local, local_rows = campaign(*logs, "--jobs", "1")
        # Both workers joined before the campaign counts them (a busy machine
        # starts the second one late).
        with distributed.Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        fleet, fleet_rows = campaign(*logs, "--scheduler", address)
        sweep = ["sweep", "kinematics.frequency_hz", "1", "6", "60"]
        local_sweep = run_cli(*sweep, "--csv", tmp_path / "local.csv")
        fleet_sweep = run_cli(*sweep, "--csv", tmp_path / "fleet.csv", "--scheduler", address)
        optimize = ["optimize", "--json", "--set", "optimizer.multistart=4"]
        local_optimum = run_cli(*optimize)
        fleet_optimum = run_cli(*optimize, "--scheduler", address)
        flown = identify_flights(tmp_path)
        local_fit = run_cli("identify", *flown, "--json")
        fleet_fit = run_cli("identify", *flown, "--json", "--scheduler", address)
    finally:
        for p in processes:
            p.kill()
            p.wait(30)
    assert fleet.returncode == local.returncode == 1, fleet.stderr
    assert fleet_rows["flights"] == local_rows["flights"]
    assert "2 Dask workers" in fleet.stderr
    assert local_sweep.returncode == fleet_sweep.returncode == 0, fleet_sweep.stderr
    assert (tmp_path / "fleet.csv").read_bytes() == (tmp_path / "local.csv").read_bytes()
    assert local_optimum.returncode == fleet_optimum.returncode == 0, fleet_optimum.stderr
    assert fleet_optimum.stdout == local_optimum.stdout
    assert json.loads(fleet_optimum.stdout)["starts"] == 6  # initial, 4 sampled, the scan
    # identify's replays on the workers, pooled here: the same fit to the bit.
    assert local_fit.returncode == fleet_fit.returncode == 0, fleet_fit.stderr
    assert fleet_fit.stdout == local_fit.stdout
    assert json.loads(fleet_fit.stdout)["cycles_used"]["aerodynamics"] > 24


def identify_flights(folder) -> list[str]:
    """Two short flights of a truth aircraft at three operating points (what
    identify can separate), seeds apart."""
    cfg = load_config(overrides=["synthetic.lift_factor=1.1", "synthetic.drag_area_m2=8e-4",
                                 "synthetic.drive_efficiency=0.6",
                                 "synthetic.idle_power_w=1.0"])
    points = ((4.0, 7.0, 4.0), (6.0, 7.0, 3.0), (4.0, 10.0, 2.0))
    segments = [Segment(2.0, (f, f), (u, u), body_pitch_deg=pitch) for f, u, pitch in points]
    logs = []
    for seed in (1, 2):
        path = folder / f"fit{seed}.tlog"
        write_tlog(str(path), cfg, segments, seed=seed)
        logs.append(str(path))
    return logs


def _free_tcp_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
