# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Replay at scale: time and peak memory per MB of log, on a log of about
100 MB generated at run time (never committed) by concatenating a real log
(../shared/data/mavlink, where present) or the demo flight, against the same
at about 1 MB. Each replay runs in a process of its own (``orni-aero replay
LOG --json --csv``), so that its peak resident memory is its own.

    scripts/bench            (or: python bench/bench_replay_scale.py [--mb 100])
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orni_aero.config import load_config  # noqa: E402
from orni_aero.synthetic.tlog import write_tlog  # noqa: E402

SHARED = ROOT.parent / "shared" / "data" / "mavlink"
REAL_LOG = SHARED / "dronekit_flight_replay_copter.tlog"

PEAK_OF_REPLAY = (
    "import resource, sys\n"
    "from orni_aero.cli import main\n"
    "status = main(sys.argv[1:])\n"
    "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n"
    "sys.exit(status)\n")


def concatenated(piece: Path, megabytes: float, out: Path) -> Path:
    data = piece.read_bytes()
    copies = max(1, round(megabytes * 1e6 / len(data)))
    with open(out, "wb") as f:
        for _ in range(copies):
            f.write(data)
    return out


def replay_once(log: Path, csv: Path) -> tuple[float, int, dict]:
    """Wall time [s], peak RSS [kB], and the summary."""
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", PEAK_OF_REPLAY, "replay", str(log), "--json",
                           "--csv", str(csv)], capture_output=True, text=True, cwd=ROOT)
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"replay of {log} failed: {proc.stderr}")
    return elapsed, int(proc.stderr.strip().splitlines()[-1]), json.loads(proc.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mb", type=float, default=100.0, help="size of the large log (100)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if REAL_LOG.is_file():
            piece, name = REAL_LOG, REAL_LOG.name
        else:
            piece, name = tmp / "demo.tlog", "the demo flight"
            write_tlog(str(piece), load_config())
        print(f"replay at scale: {name}, concatenated (in {tmp})")
        rows = []
        for megabytes in (1.0, args.mb):
            log = concatenated(piece, megabytes, tmp / f"log_{megabytes:g}.tlog")
            size = log.stat().st_size / 1e6
            # The small log three times (median); the large one once.
            runs = [replay_once(log, tmp / "rows.csv") for _ in range(3 if size < 10 else 1)]
            runs.sort(key=lambda run: run[0])
            elapsed, peak_kb, summary = runs[len(runs) // 2]
            rows.append((size, elapsed, peak_kb))
            print(f"  {size:7.1f} MB: {elapsed:7.1f} s ({elapsed / size:5.2f} s/MB, "
                  f"{summary['messages'] / elapsed:8.0f} messages/s), peak memory "
                  f"{peak_kb / 1024:6.1f} MB, {summary['flap_samples']} flap samples")
            log.unlink()
        (small_mb, _, small_peak), (large_mb, _, large_peak) = rows
        print(f"  memory: x{large_peak / small_peak:.2f} for x{large_mb / small_mb:.0f} the log "
              f"({(large_peak - small_peak) / 1024 / (large_mb - small_mb) * 1000:.0f} kB "
              "more per MB of log)")


if __name__ == "__main__":
    main()
