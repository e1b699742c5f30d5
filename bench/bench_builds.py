# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""This build against another (a git revision, by default the last one that
landed before the work: BASE below), side by side on this machine: the same
measurements run alternately in processes of each build's code, so that the
machine's noise falls on both. Prints the medians and their ratio.

    python bench/bench_builds.py [--base REV] [--rounds N]

Measured, each in a fresh process (imports excluded): the offline replay of
the demo flight log (20 s, 200 flap samples a second: every per-sample path
of the estimator, the log reader and the row sinks), per flap sample; the
estimator alone on the same samples (no log reading), per sample; one model
cycle (20 x 100) and one instant.
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The last build that landed before this stop's work.
BASE = "1d02931"

PROBE = r"""
import json, math, statistics, sys, time
sys.path.insert(0, sys.argv[1])
from orni_aero.config import load_config
try:  # this build's home of the replay driver; the base's in mavlink/
    from orni_aero.replay.driver import replay
except ImportError:
    from orni_aero.mavlink.replay import replay
from orni_aero.aircraft import kinematics_from_config, model_from_config
from orni_aero.aero.model import KinematicState
from orni_aero.onboard.estimator import AeroEstimator
try:  # this build's home of the MAVLink source; the base's in mavlink/
    from orni_aero.sources.mavlink import MavlinkSource
except ImportError:
    from orni_aero.mavlink.source import MavlinkSource
from orni_aero.onboard.events import FLAP, AIRSPEED

cfg, log = load_config(), sys.argv[2]
out = {}
times = []
for _ in range(3):
    t0 = time.perf_counter(); result = replay(log, cfg); times.append(time.perf_counter() - t0)
samples = result.summary["flap_samples"]
out["replay per flap sample [us]"] = 1e6 * statistics.median(times) / samples
events = [(e.kind, e.time, e.value) for e in MavlinkSource(log, cfg).events()
          if e.kind in (FLAP, AIRSPEED)]
times = []
for _ in range(3):
    estimator = AeroEstimator(cfg)
    t0 = time.perf_counter()
    for kind, t, value in events:
        if kind == FLAP:
            estimator.flap_sample(t, value)
        else:
            estimator.airspeed_sample(t, value)
    times.append(time.perf_counter() - t0)
out["estimator per flap sample [us]"] = 1e6 * statistics.median(times) / samples
model, kinematics = model_from_config(cfg), kinematics_from_config(cfg)
state = KinematicState(0.3, 1.0, -10.0, 0.1, 1.0, -10.0, 7.0, 0.07, 4.0)
def best(fn, n):
    runs = []
    for _ in range(7):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        runs.append((time.perf_counter() - t0) / n)
    return statistics.median(runs)
out["model cycle 20 x 100 [us]"] = 1e6 * best(lambda: model.cycle(kinematics, 100), 50)
out["model instant [us]"] = 1e6 * best(lambda: model.instant(state), 500)
print(json.dumps(out))
"""


def measure(tree: Path, log: Path) -> dict:
    proc = subprocess.run([sys.executable, "-c", PROBE, str(tree), str(log)],
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default=BASE)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from orni_aero.config import load_config
    from orni_aero.synthetic.tlog import write_tlog

    work = Path(tempfile.mkdtemp(prefix="bench-builds-"))
    base = work / "base"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base),
                    args.base], check=True, capture_output=True)
    try:
        log = work / "demo_flight.tlog"
        write_tlog(str(log), load_config(), flap_rate_hz=200.0)
        results = {"base": [], "this": []}
        for _ in range(args.rounds):  # interleaved: base, this, base, this, ...
            results["base"].append(measure(base, log))
            results["this"].append(measure(ROOT, log))
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                       capture_output=True)
    print(f"this build against {args.base}, medians of {args.rounds} interleaved rounds")
    print(f"{'':<34s} {args.base:>10s} {'this':>10s} {'ratio':>7s}")
    for key in results["this"][0]:
        old = statistics.median(r[key] for r in results["base"])
        new = statistics.median(r[key] for r in results["this"])
        print(f"{key:<34s} {old:10.1f} {new:10.1f} {new / old:7.2f}")


if __name__ == "__main__":
    main()
