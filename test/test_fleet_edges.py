# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The fleet's edges (issue 35), between real processes: `dask scheduler`
and `dask worker` of their own, kill -9 by pid, signals to the command.
Nothing hangs (a scheduler without workers, an address that is no
scheduler), a malformed address is exit 2 naming the forms, a worker of
another version or without the package is refused before the first flight,
a lost scheduler mid-sweep or mid-optimize is exit 2 without Dask's
tracebacks, a killed local worker costs one row, a flight over its time
limit is a row, and a stopped campaign leaves nothing written after it."""

from __future__ import annotations

import http.server
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from common import run_cli

from orni_aero.config import load_config
from orni_aero.synthetic.flight import Segment
from orni_aero.synthetic.tlog import write_tlog

pytest.importorskip("distributed", reason="dask and distributed are not in this environment "
                    "(the Jazzy stack's: they have no rosdep key; docs/fleet.md)")

pytestmark = pytest.mark.edges

DASK = os.path.join(os.path.dirname(sys.executable), "dask")
ORNI_AERO = [sys.executable, "-m", "orni_aero"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def long_flights(folder: Path, n: int, seconds: float = 20.0) -> list[str]:
    logs = []
    for i in range(n):
        path = folder / f"b{i}.tlog"
        write_tlog(str(path), load_config(), [Segment(seconds, (4.0, 4.0), (7.0, 7.0))],
                   flap_rate_hz=200.0, seed=i)
        logs.append(str(path))
    return logs


class Processes:
    """Processes started by a test, ended (SIGKILL) when it ends."""

    def __init__(self):
        self.started: list[subprocess.Popen] = []

    def start(self, command, **kwargs) -> subprocess.Popen:
        kwargs.setdefault("stdout", subprocess.DEVNULL)
        kwargs.setdefault("stderr", subprocess.DEVNULL)
        proc = subprocess.Popen(command, **kwargs)
        self.started.append(proc)
        return proc

    def scheduler(self, cwd) -> tuple[subprocess.Popen, str]:
        port = free_port()
        proc = self.start([DASK, "scheduler", "--port", str(port), "--no-dashboard"], cwd=cwd)
        address = f"tcp://127.0.0.1:{port}"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    return proc, address
            time.sleep(0.1)
        raise AssertionError("the scheduler did not start")

    def worker(self, address: str, cwd, env=None, python: list[str] | None = None):
        command = (python or [DASK, "worker"]) + [address, "--nthreads", "1",
                                                  "--no-dashboard"]
        return self.start(command, cwd=cwd, env=env)

    def end(self):
        for proc in self.started:
            if proc.poll() is None:
                proc.kill()
            proc.wait(30)


@pytest.fixture
def processes():
    started = Processes()
    yield started
    started.end()


@pytest.mark.parametrize("address", ["foo", "tcp://127.0.0.1", "inproc://x", "local:0",
                                     "tcp://:8786"])
def test_a_malformed_scheduler_address_is_exit_2_naming_the_forms(address, tmp_path):
    """Item 9 (was an internal error, exit 3)."""
    proc = run_cli("sweep", "kinematics.frequency_hz", "1", "6", "4", "--scheduler", address)
    assert proc.returncode == 2, proc.stderr
    assert "expected local:N" in proc.stderr or "expected tcp://HOST:PORT" in proc.stderr
    assert "internal error" not in proc.stderr


def test_an_address_that_is_no_scheduler_is_exit_2_within_the_timeout(tmp_path):
    """Item 8 and item 17's: an HTTP server, a port that accepts and never
    answers, a refused port and a host that does not resolve: exit 2 with
    what is wrong, within the connect timeout (--connect-timeout, 3 s here),
    never a hang."""
    http_server = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                                  http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=http_server.serve_forever, daemon=True).start()
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(8)  # accepts (the kernel does), never speaks
    try:
        cases = [(f"tcp://127.0.0.1:{http_server.server_address[1]}", "not a Dask scheduler"),
                 (f"tcp://127.0.0.1:{silent.getsockname()[1]}", "not a Dask scheduler (no "
                  "answer within 3 s)"),
                 (f"tcp://127.0.0.1:{free_port()}", "connection refused"),
                 ("tcp://nosuchhost.invalid:8786", "cannot resolve the host")]
        for address, said in cases:
            started = time.monotonic()
            proc = run_cli("optimize", "--scheduler", address, "--connect-timeout", "3",
                           timeout=120)
            took = time.monotonic() - started
            assert proc.returncode == 2, (address, proc.stderr)
            assert said in proc.stderr, (address, proc.stderr)
            assert took < 30, (address, took)
    finally:
        http_server.shutdown()
        silent.close()


def test_sigterm_while_connecting_is_143_with_the_summary(tmp_path):
    """Item 8's second half: SIGTERM while the client waits on a silent
    port ends it with 143 (not 130) and the summary of no flight."""
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(8)
    log = long_flights(tmp_path, 1, seconds=2.0)[0]
    summary = tmp_path / "flights.csv"
    try:
        proc = subprocess.Popen([*ORNI_AERO, "replay", log, "--scheduler",
                                 f"tcp://127.0.0.1:{silent.getsockname()[1]}", "--summary",
                                 str(summary)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        time.sleep(4.0)  # connecting
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        silent.close()
    assert proc.returncode == 143, err
    assert "0 of 1 flights replayed" in out and "interrupted (SIGTERM)" in out, out + err
    assert summary.read_text().startswith("log,output_name,")


def test_no_worker_or_a_worker_that_cannot_run_the_package_is_exit_2(tmp_path, processes):
    """Items 5 and 7: a scheduler without workers is waited on for
    --worker-timeout, then exit 2 (replay, sweep, optimize); a worker that
    cannot import orni_aero, or runs another version of it, is refused
    before the first flight, naming both versions."""
    _, address = processes.scheduler(tmp_path)
    log = long_flights(tmp_path, 1, seconds=2.0)[0]
    for command in (["replay", log, log], ["sweep", "kinematics.frequency_hz", "1", "6", "4"],
                    ["optimize"]):
        started = time.monotonic()
        proc = run_cli(*command, "--scheduler", address, "--worker-timeout", "3", timeout=120)
        assert proc.returncode == 2, proc.stderr
        assert "no Dask worker joined within 3 s (--worker-timeout)" in proc.stderr
        assert time.monotonic() - started < 60
    # A worker without the package: its import refused in that process.
    blind = processes.worker(address, tmp_path, python=[
        sys.executable, "-c", "import sys; sys.modules['orni_aero'] = None; "
        "from distributed.cli.dask_worker import main; sys.argv[0] = 'dask-worker'; main()",
        "--no-nanny"])  # the worker in this very process, not a nanny's child
    proc = run_cli("sweep", "kinematics.frequency_hz", "1", "6", "4", "--scheduler", address,
                   "--worker-timeout", "60", timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "cannot run orni_aero" in proc.stderr and "install this package" in proc.stderr
    blind.kill()
    blind.wait(30)
    # A worker of another version: the package copied, its version changed.
    other = tmp_path / "other"
    package = Path(__import__("orni_aero").__file__).parent
    shutil.copytree(package, other / "orni_aero")
    init = other / "orni_aero" / "__init__.py"
    init.write_text(init.read_text().replace('__version__ = "', '__version__ = "9.9.'))
    processes.worker(address, tmp_path, env=os.environ | {"PYTHONPATH": str(other)})
    proc = run_cli("replay", log, log, "--scheduler", address, "--worker-timeout", "60",
                   "--out", tmp_path / "out", timeout=120)
    assert proc.returncode == 2, proc.stderr
    version = __import__("orni_aero").__version__
    assert f"runs orni_aero 9.9.{version}" in proc.stderr and \
        f"this command {version}" in proc.stderr, proc.stderr
    assert not list((tmp_path / "out").glob("*.csv"))  # refused before the first flight


# A sweep of 1,000 points at 1,000 time steps a cycle: 10 s or more of a
# worker's time, so that the scheduler is lost mid-sweep on a fast machine.
@pytest.mark.parametrize("command", [["sweep", "kinematics.frequency_hz", "1", "6", "1000",
                                      "--set", "model.n_time_steps=1000"],
                                     ["optimize", "--set", "optimizer.multistart=60"]])
def test_a_lost_scheduler_mid_sweep_or_optimize_is_exit_2_without_tracebacks(
        command, tmp_path, processes):
    """Item 10 (was "internal error: FutureCancelledError", exit 3, and
    Dask's tracebacks)."""
    scheduler, address = processes.scheduler(tmp_path)
    processes.worker(address, tmp_path)
    proc = subprocess.Popen([*ORNI_AERO, *command, "--scheduler", address],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()  # "N Dask workers at ...": the work is under way
    assert "Dask workers at" in line, line
    time.sleep(2.0)
    scheduler.kill()
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, out + err
    assert "the scheduler was lost" in err and "finished, none kept" in err, err
    assert "Traceback" not in err and "internal error" not in err, err


def children_of(pid: int) -> list[int]:
    import psutil
    return [c.pid for c in psutil.Process(pid).children(recursive=True)]


def test_a_killed_pool_worker_is_one_row_and_leaves_no_part_file(tmp_path):
    """Item 11: the out-of-memory killer's SIGKILL to a --jobs worker: that
    flight a row (exit 3), the others replayed, exit 1, no `.part` file."""
    logs = long_flights(tmp_path, 3)
    out = tmp_path / "out"
    proc = subprocess.Popen([*ORNI_AERO, "replay", *logs, "--jobs", "2", "--out", str(out),
                             "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(children_of(proc.pid)) < 2:
        time.sleep(0.05)
    time.sleep(1.0)  # into the flights
    victim = children_of(proc.pid)[0]
    os.kill(victim, signal.SIGKILL)
    stdout, err = proc.communicate(timeout=240)
    rows = json.loads(stdout)["flights"]
    assert [r["log"] for r in rows] == logs, err
    killed = [r for r in rows if r["exit_status"] == 3]
    assert len(killed) == 1, rows
    assert "its worker was killed (signal 9 (SIGKILL))" in killed[0]["error"]
    assert sum(r["exit_status"] == 0 for r in rows) == 2
    assert proc.returncode == 1, err
    assert not [p.name for p in out.iterdir() if ".part" in p.name]
    assert "internal error" not in err


def test_a_flight_over_its_time_limit_is_a_row(tmp_path):
    """Item 13: --flight-timeout stops a flight that runs too long, a row
    (exit 2) beside the flights that finish."""
    short = long_flights(tmp_path, 1, seconds=2.0)[0]
    long = tmp_path / "long.tlog"
    write_tlog(str(long), load_config(), [Segment(40.0, (4.0, 4.0), (7.0, 7.0))],
               flap_rate_hz=200.0)
    proc = run_cli("replay", short, long, "--jobs", "2", "--flight-timeout", "1", "--json",
                   "--out", tmp_path / "out")
    rows = json.loads(proc.stdout)["flights"]
    assert rows[0]["exit_status"] == 0, rows[0]
    assert rows[1]["exit_status"] == 2 and "stopped at its time limit (--flight-timeout" \
        in rows[1]["error"], rows[1]
    assert proc.returncode == 1
    assert not (tmp_path / "out" / "long.csv").exists()
    assert not [p.name for p in (tmp_path / "out").iterdir() if ".part" in p.name]


def test_a_stopped_fleet_campaign_writes_nothing_after_it_ends(tmp_path, processes):
    """Item 12 (and 15: a fresh --out made, a missing log a row): Ctrl-C
    cancels the flights; the files in --out are those of the rows finished,
    and stay so after the workers' flights would have ended."""
    _, address = processes.scheduler(tmp_path)
    processes.worker(address, tmp_path)
    processes.worker(address, tmp_path)
    logs = long_flights(tmp_path, 4)
    out = tmp_path / "fresh" / "out"  # made by the command, as with --jobs
    proc = subprocess.Popen([*ORNI_AERO, "replay", str(tmp_path / "missing.tlog"), *logs,
                             "--scheduler", address, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = [proc.stdout.readline()]  # the missing log: a row at once
    assert "missing.tlog" in lines[0] and "exit 2" in lines[0], lines[0] + proc.stderr.read()
    lines.append(proc.stdout.readline())  # a flight done; others in the air
    proc.send_signal(signal.SIGINT)
    rest, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    finished = [line.split(":")[0] for line in map(str.strip, lines + rest.splitlines())
                if line.startswith(str(tmp_path / "b")) and line.endswith("ok")]
    assert finished, lines
    expected = sorted(f"{Path(log).stem}.{ext}" for log in finished for ext in ("csv", "png"))
    assert sorted(p.name for p in out.iterdir()) == expected, err
    time.sleep(8.0)  # the flights in the air would have ended by now (a 20 s log: ~4 s)
    assert sorted(p.name for p in out.iterdir()) == expected, err


def test_an_existing_file_as_out_is_said_to_be_a_file(tmp_path):
    """Item 15: not the shared-storage wording."""
    log = long_flights(tmp_path, 1, seconds=2.0)[0]
    taken = tmp_path / "taken"
    taken.write_text("a file\n")
    for where in (["--scheduler", "local:1"], ["--jobs", "1"]):
        proc = run_cli("replay", log, log, *where, "--out", taken)
        assert proc.returncode == 2, proc.stderr
        assert f"--out {taken}: is a file; expected a folder" in proc.stderr
        assert "shared storage" not in proc.stderr
    assert taken.read_text() == "a file\n"


@pytest.mark.parametrize(("moment", "delay", "stop"), [
    ("importing", 0.3, signal.SIGINT), ("cluster", 0.0, signal.SIGINT),
    ("cluster", 0.3, signal.SIGINT), ("cluster", 1.0, signal.SIGINT),
    ("cluster", 0.0, signal.SIGTERM)])
def test_ctrl_c_while_a_local_cluster_starts_is_130_without_a_traceback(moment, delay, stop,
                                                                        tmp_path):
    """Item 17's first: Ctrl-C in `local:N`'s startup, while the command
    imports, and ``delay`` after the cluster's first process starts (its
    workers still starting: Dask's atexit hook printed an AssertionError
    there, a spawned worker whose semaphore was gone a FileNotFoundError;
    timed from the process, not the clock, the test finds that window on a
    fast machine as on a slow one). SIGTERM the same, to a campaign: 143
    and its summary."""
    import psutil

    summary = tmp_path / "flights.csv"
    command = (["optimize"] if stop == signal.SIGINT else
               ["replay", *long_flights(tmp_path, 1, seconds=2.0), "--summary", str(summary)])
    proc = subprocess.Popen([*ORNI_AERO, *command, "--scheduler", "local:2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    started = []
    if moment == "cluster":
        end = time.monotonic() + 60
        while not started and proc.poll() is None and time.monotonic() < end:
            started = children_of(proc.pid)
            time.sleep(0.01)
        assert started, "no cluster process started"
    time.sleep(delay)
    proc.send_signal(stop)
    out, err = proc.communicate(timeout=60)
    # 130, or the signal's own death where Dask's startup had the default
    # handler in place: a shell says 130 of both.
    assert proc.returncode in (128 + stop, -stop), (proc.returncode, err)
    assert "Traceback" not in err, err
    if stop == signal.SIGTERM:
        assert "interrupted (SIGTERM)" in out and summary.exists(), out + err
    time.sleep(1.0)
    assert not [pid for pid in started if psutil.pid_exists(pid)
                and psutil.Process(pid).status() != psutil.STATUS_ZOMBIE]  # none outlives it


def test_a_flight_queued_on_a_dying_worker_is_no_culprit(tmp_path):
    """Item 17's last: a scheduler that sends every task to its worker at
    once (worker-saturation inf) and gives up on a task at its worker's first
    death (allowed-failures 0) fails the flight queued behind the doomed one
    too; rerun alone, the innocent one replays (exit 0), and the doomed one,
    killing its worker again, is the row that says so."""
    import dask
    from distributed import Client, LocalCluster
    from test_fleet import kill_the_worker_running

    doomed = tmp_path / "doomed.tlog"
    write_tlog(str(doomed), load_config(), [Segment(60.0, (4.0, 4.0), (7.0, 7.0))],
               flap_rate_hz=200.0)
    innocent = long_flights(tmp_path, 1, seconds=4.0)[0]
    with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                          "distributed.scheduler.worker-saturation": float("inf")}), \
            LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                         dashboard_address=None) as local, Client(local) as client:
        proc = subprocess.Popen([*ORNI_AERO, "replay", str(doomed), innocent, "--json",
                                 "--scheduler", local.scheduler_address],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and sum(
                len(keys) for keys in client.processing().values()) < 2:
            time.sleep(0.02)
        assert sum(len(keys) for keys in client.processing().values()) == 2  # both on it
        killed = kill_the_worker_running(client, "doomed", times=2)
        out, err = proc.communicate(timeout=240)
    assert len(killed) == 2, err
    rows = json.loads(out)["flights"]
    assert [r["log"] for r in rows] == [str(doomed), innocent]
    assert rows[0]["exit_status"] == 3 and "alone on it too" in rows[0]["error"], rows[0]
    assert rows[1]["exit_status"] == 0, rows[1]
