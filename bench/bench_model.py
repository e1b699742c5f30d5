# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Model benchmark: medians of repeated runs of one cycle (20 x 100 and
40 x 200) and of one instant (20 strips), against a plain transcription of the
spec (test/spec_transcription.py) at the same points.

    scripts/bench            (or: python bench/bench_model.py)
"""

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))

from spec_transcription import plain_cycle, plain_instant  # noqa: E402

from orni_aero.aero.model import KinematicState  # noqa: E402
from orni_aero.aircraft import kinematics_from_config, model_from_config  # noqa: E402
from orni_aero.config import load_config  # noqa: E402


def median_seconds(fn, repeat=7, min_time=0.2):
    """Median over `repeat` batches of the time of one call."""
    fn()
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        if time.perf_counter() - t0 > min_time / repeat:
            break
        n *= 2
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        samples.append((time.perf_counter() - t0) / n)
    return statistics.median(samples)


def report(name, ours, baseline, target):
    ratio = baseline / ours
    print(f"{name:<28s} {ours * 1e6:9.1f} us   plain {baseline * 1e6:9.1f} us   "
          f"speed-up x{ratio:4.1f}   target <= {target * 1e6:.0f} us   "
          f"{'ok' if ours <= target else 'MISSED'}")


def main():
    table3 = dict(span=0.4, root_chord=0.08, f=4.0, U=7.0, beta0=np.radians(30),
                  theta0=np.radians(33), theta_a=np.radians(4), phi=np.radians(90))
    print("orni_aero model benchmark (median of 7 batches)")
    for strips, steps, target in ((20, 100, 0.3e-3), (40, 200, 1e-3)):
        cfg = load_config(overrides=[f"wing.n_strips={strips}",
                                     f"model.n_time_steps={steps}"])
        model, kin = model_from_config(cfg), kinematics_from_config(cfg)
        ours = median_seconds(lambda m=model, k=kin, n=steps: m.cycle(k, n))
        plain = median_seconds(lambda s=strips, n=steps: plain_cycle(
            n_strips=s, n_steps=n, **table3))
        # The two must agree, or the comparison means nothing.
        a = model.cycle(kin, steps)
        b = plain_cycle(n_strips=strips, n_steps=steps, **table3)
        assert np.allclose([a.lift, a.thrust, a.power_aero], b[:3], rtol=1e-9), (a.summary(), b)
        report(f"cycle {strips} x {steps}", ours, plain, target)

    cfg = load_config()
    model, kin = model_from_config(cfg), kinematics_from_config(cfg)
    _, beta, betadot, betaddot, tw, twdot, twddot = kin.states(100)
    i = 37
    state = KinematicState(beta[i], betadot[i], betaddot[i], tw[i], twdot[i], twddot[i],
                           kin.airspeed, kin.axis_incidence, kin.frequency_hz)
    ours = median_seconds(lambda: model.instant(state))
    plain = median_seconds(lambda: plain_instant(n_strips=20, t=i / 400.0, **table3))
    report("instant, 20 strips", ours, plain, 50e-6)
    # The per-strip terms of U and f are kept for the last (U, f): onboard U
    # changes at the airspeed rate and f with each cycle evaluation. With
    # both new at every call:
    states = [KinematicState(beta[i], betadot[i], betaddot[i], tw[i], twdot[i], twddot[i],
                             kin.airspeed + 1e-3 * j, kin.axis_incidence,
                             kin.frequency_hz + 1e-3 * j) for j in range(64)]
    cycle_of = iter(range(10**9))
    ours = median_seconds(lambda: model.instant(states[next(cycle_of) % 64]))
    report("instant, new U and f each call", ours, plain, 50e-6)


if __name__ == "__main__":
    main()
