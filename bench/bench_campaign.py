# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A flight campaign: 16 copies of the demo log replayed with --jobs 2
against one after another (--jobs 1), interleaved, in one run.

    python bench/bench_campaign.py [--rounds 2]
"""

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orni_aero.config import load_config  # noqa: E402
from orni_aero.synthetic.tlog import write_tlog  # noqa: E402


def campaign(folder: Path, jobs: int) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "orni_aero", "replay", str(folder), "--jobs",
                    str(jobs), "--summary", str(folder.parent / f"summary{jobs}.csv")],
                   check=True, capture_output=True, cwd=ROOT)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    folder = work / "logs"
    folder.mkdir()
    write_tlog(str(folder / "demo00.tlog"), load_config(), flap_rate_hz=200.0)
    for i in range(1, 16):
        (folder / f"demo{i:02d}.tlog").write_bytes((folder / "demo00.tlog").read_bytes())
    times = {1: [], 2: []}
    for _ in range(args.rounds):
        for jobs in (1, 2):
            times[jobs].append(campaign(folder, jobs))
    one, two = statistics.median(times[1]), statistics.median(times[2])
    print(f"16 copies of the demo log (20 s of flight each), medians of {args.rounds} "
          f"interleaved rounds: --jobs 1 {one:.1f} s, --jobs 2 {two:.1f} s: ratio "
          f"{two / one:.2f} ({one / two:.2f} x faster on this machine's 2 cores)")


if __name__ == "__main__":
    main()
