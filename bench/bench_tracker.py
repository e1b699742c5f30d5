# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Flap tracker and estimator per sample, in a tight loop: the tracker on a
sinusoid and on a crank-rocker's stroke, with no harmonics (the sinusoid
tracker) and with the default three; and the estimator's whole per-sample
path (tracker, instant, and the cycle when the kinematics move). 200 Hz,
0.5 deg noise, 5 % jitter, after lock.

    scripts/bench            (or: python bench/bench_tracker.py)

Runs against the package in this checkout, or in another one given as the
first argument (a checkout of an earlier commit, for a side-by-side figure).
"""

import inspect
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(sys.argv[1] if len(sys.argv) > 1 else
                            Path(__file__).resolve().parents[1]).resolve()))

from orni_aero.config import load_config  # noqa: E402
from orni_aero.onboard.estimator import AeroEstimator  # noqa: E402
from orni_aero.onboard.tracker import FlapTracker, TrackerSettings  # noqa: E402

try:
    from orni_aero.synthetic.flight import Segment, synthesize  # noqa: E402
except ImportError:  # earlier layouts
    try:
        from orni_aero.mavlink.synthetic import Segment, synthesize  # noqa: E402
    except ImportError:
        from orni_aero.synthetic import Segment, synthesize  # noqa: E402

HAS_HARMONICS = "harmonics" in inspect.signature(TrackerSettings).parameters
CRANK = ((2, 0.2, 90.0), (3, 0.1, 200.0))


def flight(harmonics):
    segment = (Segment(20.0, (4.0, 4.0), flap_harmonics=harmonics) if harmonics
               else Segment(20.0, (4.0, 4.0)))
    return synthesize([segment], seed=1, noise_deg=0.5)


REPEAT = 9
LOCK_SAMPLES = 400  # 2 s at 200 Hz: lock first, unmeasured


def median_per_sample(make, samples):
    """Median over REPEAT runs of the time per sample after lock: ``make()``
    gives a fresh ``feed(t, angle)``."""
    times = []
    for _ in range(REPEAT):
        feed = make()
        for t, angle in samples[:LOCK_SAMPLES]:
            feed(t, angle)
        t0 = time.perf_counter()
        for t, angle in samples[LOCK_SAMPLES:]:
            feed(t, angle)
        times.append((time.perf_counter() - t0) / (len(samples) - LOCK_SAMPLES))
    return statistics.median(times)


def tracker(harmonics):
    settings = (TrackerSettings(harmonics=harmonics) if harmonics is not None
                else TrackerSettings())
    return FlapTracker(settings).update


def estimator(cfg):
    estimator = AeroEstimator(cfg)

    def feed(t, angle):
        estimator.airspeed_sample(t, 7.0)
        estimator.flap_sample(t, angle)
    return feed


def main():
    print(f"orni_aero tracker benchmark (median of {REPEAT} runs of 3600 samples, after lock)")
    cfg = load_config()
    for name, harmonics in (("sinusoid", ()), ("crank-rocker stroke", CRANK)):
        if harmonics and not HAS_HARMONICS:
            continue
        f = flight(harmonics)
        samples = list(zip(f.time.tolist(), f.flap_angle.tolist(), strict=True))
        for k in ((0, 3) if HAS_HARMONICS else (None,)):
            label = "tracker" if k is None else f"tracker, {k} harmonics"
            seconds = median_per_sample(lambda k=k: tracker(k), samples)
            print(f"  {name:<20s} {label:<22s} {seconds * 1e6:7.1f} us/sample")
        seconds = median_per_sample(lambda: estimator(cfg), samples)
        print(f"  {name:<20s} {'estimator (default)':<22s} {seconds * 1e6:7.1f} us/sample "
              "(tracker, instant, airspeed input, cycles when the stroke moves)")


if __name__ == "__main__":
    main()
