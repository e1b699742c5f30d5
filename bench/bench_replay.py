# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Offline replay throughput, in MAVLink messages per second, against
pymavlink's bare parse loop over the same files (the real logs in
../shared/data/mavlink when present, and the demo flight log).

    scripts/bench            (or: python bench/bench_replay.py)
"""

import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from orni_aero.config import load_config  # noqa: E402
from orni_aero.replay.driver import replay  # noqa: E402
from orni_aero.synthetic.tlog import write_tlog  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "mavlink"


def bare_loop(path: Path) -> int:
    from pymavlink import mavutil
    conn = mavutil.mavlink_connection(str(path), robust_parsing=True)
    n = 0
    while conn.recv_msg() is not None:
        n += 1
    return n


def median_time(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def main():
    cfg = load_config()
    logs = sorted(p for p in SHARED.glob("*") if p.suffix.lower() in (".tlog", ".bin")) \
        if SHARED.is_dir() else []
    demo = Path(tempfile.mkdtemp()) / "demo_flight.tlog"
    write_tlog(str(demo), cfg, flap_rate_hz=200.0)
    print("replay throughput (median of 3), messages per second")
    print(f"{'log':<46s} {'messages':>9s} {'pymavlink':>10s} {'replay':>10s} {'ratio':>6s}")
    ratios = []
    for path in [*logs, demo]:
        t_bare, n_bare = median_time(lambda p=path: bare_loop(p))
        t_replay, result = median_time(lambda p=path: replay(str(p), cfg, "servo:1"))
        n = result.summary["messages"] + result.summary["bad_records"]
        ratio = (n / t_replay) / (n_bare / t_bare)
        ratios.append(ratio)
        print(f"{path.name:<46s} {n:9d} {n_bare / t_bare:10.0f} {n / t_replay:10.0f} "
              f"{ratio:6.2f}")
    print(f"lowest ratio {min(ratios):.2f}   target >= 0.70   "
          f"{'ok' if min(ratios) >= 0.7 else 'MISSED'}")
    # Writing the bag: the demo log replayed with and without --bag, side by
    # side (interleaved), in one process (rosbags' type store is imported by
    # the first; the import, about 0.1 s, is once per process).
    bag = demo.with_suffix(".mcap")
    replay(str(demo), cfg, bag=str(bag))
    plain, recorded = [], []
    for _ in range(5):
        plain.append(median_time(lambda: replay(str(demo), cfg), repeat=1)[0])
        recorded.append(median_time(lambda: replay(str(demo), cfg, bag=str(bag)), repeat=1)[0])
    t_plain, t_bag = statistics.median(plain), statistics.median(recorded)
    share = t_bag / t_plain - 1
    print(f"demo log with --bag: {t_bag:.3f} s against {t_plain:.3f} s without (median of 5): "
          f"the bag costs {share:.0%} of the replay   target <= 20 %   "
          f"{'ok' if share <= 0.2 else 'MISSED'}")


if __name__ == "__main__":
    main()
