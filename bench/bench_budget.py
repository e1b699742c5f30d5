# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The pipeline inside a flight computer's budget: bench_pipeline's live UDP
link (SERVO_OUTPUT_RAW 500 Hz, ATTITUDE and SCALED_IMU 50 Hz, VFR_HUD 10 Hz)
into (a) aero_node with mavlink.url, (b) mavlink_bridge + aero_node and (c)
the naive pair, each form's processes together in one cgroup v1 whose CPU
quota is ``--share`` of one core (cpu.cfs_quota_us over cpu.cfs_period_us).
Reported: the estimates (for (c): the relayed samples) per flap sample sent
after lock, the CPU used against the quota, and the latency. Needs root and
a cgroup v1 cpu hierarchy at /sys/fs/cgroup/cpu (it says so and exits
otherwise).

    python bench/bench_budget.py [--share 0.33] [--seconds 15] [--rounds 2]
"""

import argparse
import os
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import bench_pipeline  # noqa: E402

CPU = Path("/sys/fs/cgroup/cpu")
PERIOD_US = 100_000


class Budget:
    """A cgroup v1 cpu group with a quota, that processes are put into."""

    def __init__(self, share: float):
        self.path = CPU / f"orni_budget_{os.getpid()}"
        self.path.mkdir()
        (self.path / "cpu.cfs_period_us").write_text(str(PERIOD_US))
        (self.path / "cpu.cfs_quota_us").write_text(str(int(share * PERIOD_US)))

    def add(self, pid: int) -> None:
        (self.path / "cgroup.procs").write_text(str(pid))

    def throttled_s(self) -> float:
        stat = dict(line.split() for line in (self.path / "cpu.stat").read_text().splitlines())
        return int(stat.get("throttled_time", 0)) * 1e-9

    def close(self) -> None:
        for pid in (self.path / "cgroup.procs").read_text().split():
            try:
                (CPU / "cgroup.procs").write_text(pid)
            except OSError:  # it ended meanwhile
                pass
        self.path.rmdir()


def in_budget(budget: Budget):
    """bench_pipeline's process starters, putting each process in ``budget``."""
    node_process, naive = bench_pipeline.NodeProcess, bench_pipeline.naive

    class BudgetNode(node_process):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            budget.add(self.process.pid)

    def budget_naive(*args):
        process = naive(*args)
        budget.add(process.pid)
        return process
    return BudgetNode, budget_naive


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--share", type=float, default=1 / 3, help="of one core")
    parser.add_argument("--seconds", type=float, default=15.0)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    if not (CPU / "cgroup.procs").exists() or os.geteuid() != 0:
        print(f"bench_budget: needs root and a cgroup v1 cpu hierarchy at {CPU}; skipped")
        return
    results = {form: [] for form in "abc"}
    for _ in range(args.rounds):
        for form in "abc":
            budget = Budget(args.share)
            bench_pipeline.NodeProcess, bench_pipeline.naive = in_budget(budget)
            try:
                result = bench_pipeline.run_link(form, args.seconds)
                result["throttled"] = budget.throttled_s()
            finally:
                budget.close()
            results[form].append(result)
    names = {"a": "(a) aero_node, mavlink.url set", "b": "(b) mavlink_bridge + aero_node",
             "c": "(c) naive pair (no model)"}
    print(f"live UDP link in {args.share:.2f} of a core (cgroup cpu quota), "
          f"{args.seconds:g} s a run, medians of {args.rounds} interleaved rounds")
    print(f"{'':<34s} {'CPU/quota':>9s} {'est./sample':>12s} {'lat. ms':>8s} {'p99 ms':>8s} "
          f"{'throttled s':>11s}")
    for form in "abc":
        med = {k: statistics.median(r[k] for r in results[form]) for k in results[form][0]}
        print(f"{names[form]:<34s} {med['cpu'] / args.share:9.2f} {med['per_sample']:12.3f} "
              f"{med['latency_median']:8.2f} {med['latency_p99']:8.2f} {med['throttled']:11.2f}")


if __name__ == "__main__":
    main()
