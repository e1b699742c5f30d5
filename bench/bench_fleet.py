# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A campaign of synthetic flights through the local process pool and
through Dask, interleaved: ``--jobs 1``, ``--jobs 2``, ``--scheduler
local:1`` and ``--scheduler local:2`` (each a fresh ``orni-aero replay``
process, the cluster's start included, as a user runs it), and a running
scheduler with two workers (``dask scheduler``, ``dask worker --nworkers
2``, started once before the rounds, as a fleet runs). Reported: the
medians of the wall time, the flights a second, Dask's throughput at 2
workers over the pool's at 2 jobs (target >= 0.9), the scheduling overhead
a flight (Dask at 1 worker against the pool at 1 job), the cost of a flap
sample, and from it the docs' fleet figure: 1,000 flight hours at 500 Hz on
N workers.

    python bench/bench_fleet.py [--flights 16] [--seconds 20] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

FORMS = {"--jobs 1": ["--jobs", "1"], "--jobs 2": ["--jobs", "2"],
         "--scheduler local:1": ["--scheduler", "local:1"],
         "--scheduler local:2": ["--scheduler", "local:2"]}
#: The form on a scheduler and workers started before the rounds.
RUNNING = "a running scheduler, 2 workers"


def write_flights(folder: Path, n: int, seconds: float) -> list[str]:
    from orni_aero.config import load_config
    from orni_aero.synthetic.flight import Segment
    from orni_aero.synthetic.tlog import write_tlog
    cfg = load_config()
    logs = []
    for i in range(n):
        path = folder / f"flight{i:02d}.tlog"
        write_tlog(str(path), cfg, [Segment(seconds, (4.0, 4.0), (7.0, 7.0))],
                   flap_rate_hz=200.0, seed=i)
        logs.append(str(path))
    return logs


def start_fleet(folder: str) -> tuple[str, list[subprocess.Popen]]:
    """A scheduler and a two-worker ``dask worker``, each a process; its
    address and the processes."""
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"cwd": folder, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    processes = [subprocess.Popen([dask, "scheduler", "--port", str(port), "--no-dashboard"],
                                  **quiet),
                 subprocess.Popen([dask, "worker", address, "--nworkers", "2", "--nthreads",
                                   "1", "--no-dashboard"], **quiet)]
    from distributed import Client
    with Client(address, timeout=60) as client:
        client.wait_for_workers(2, timeout=60)
    return address, processes


def run(form: list[str], logs: list[str]) -> float:
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "orni_aero", "replay", *logs, *form],
                          cwd=ROOT, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(form)}: exit {proc.returncode}: {proc.stderr[-2000:]}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flights", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=20.0, help="of flight, each")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        logs = write_flights(Path(folder), args.flights, args.seconds)
        address, fleet = start_fleet(folder)
        forms = FORMS | {RUNNING: ["--scheduler", address]}
        times: dict[str, list[float]] = {name: [] for name in forms}
        try:
            for round_number in range(args.rounds):
                order = list(forms) if round_number % 2 == 0 else list(reversed(forms))
                for name in order:
                    times[name].append(run(forms[name], logs))
        finally:
            for process in fleet:
                process.terminate()
                process.wait(30)
    samples = args.flights * args.seconds * 200.0
    med = {name: statistics.median(t) for name, t in times.items()}
    print(f"{args.flights} flights of {args.seconds:g} s at 200 Hz, medians of {args.rounds} "
          "interleaved rounds (a fresh process each, the cluster's start included)")
    for name, t in med.items():
        print(f"  {name:<32s} {t:7.2f} s   {args.flights / t:6.2f} flights/s")
    for name in ("--scheduler local:2", RUNNING):
        ratio = med["--jobs 2"] / med[name]
        print(f"throughput of {name} / the pool at 2 jobs: {ratio:.2f}   target >= 0.9")
    overhead = (med["--scheduler local:1"] - med["--jobs 1"]) / args.flights
    print(f"scheduling overhead a flight (local:1 against --jobs 1, the cluster's start "
          f"spread over the flights): {1e3 * overhead:.0f} ms")
    running = 2 * (med[RUNNING] - med["--jobs 2"]) / args.flights  # a worker's share
    print(f"scheduling overhead a flight on the running scheduler (against --jobs 2, "
          f"a worker's time): {1e3 * running:.0f} ms")
    per_sample = med["--jobs 1"] / samples
    print(f"cost of a flap sample (--jobs 1, startup included): {1e3 * per_sample:.3f} ms")
    hours = 1000 * 3600 * 500 * per_sample / 3600
    print(f"1,000 flight hours at 500 Hz: {hours:.0f} CPU-hours; on 16 workers "
          f"{hours / 16:.1f} h, on 64 {hours / 64:.1f} h, on 256 {hours / 256:.1f} h")


if __name__ == "__main__":
    main()
