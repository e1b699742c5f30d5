# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Whether a valid configuration can run on board: the model finite at the
configured kinematics, a cycle evaluation small enough, and what the
estimator costs per flap sample, measured on this machine
(:func:`onboard_cost`) against MAX_ONBOARD_LOAD cores at the flap rate.
aero_node refuses a configuration here at start and at a parameter change;
``orni-aero check`` reports the cost."""

from __future__ import annotations

import math
import random
import time
from dataclasses import dataclass

from orni_aero.aero.model import KinematicState
from orni_aero.aircraft import evaluate_config, kinematics_from_config, model_from_config
from orni_aero.config import Config, ConfigError, stream_rates
from orni_aero.onboard.estimator import AeroEstimator, Estimate

#: On board, the most strip-instants (wing.n_strips x model.n_time_steps) of
#: one cycle evaluation: about 25 ms on a Raspberry Pi 4 class core, where a
#: cycle is evaluated whenever the tracked flapping changes.
MAX_ONBOARD_STRIP_STEPS = 200_000


#: The most a configuration may cost on board, in cores at the flap source's
#: rate (measured here: instant, tracker and the cycle evaluations it causes):
#: beyond one, the estimator cannot keep up with its samples.
MAX_ONBOARD_LOAD = 1.0


@dataclass(frozen=True)
class OnboardCost:
    """What a configuration costs the machine that measures it."""

    flap_rate_hz: float
    #: One instant of the model [s], and one cycle evaluation [s].
    instant_s: float
    cycle_s: float
    #: The tracker's and the estimator's own time per sample [s].
    overhead_s: float
    #: Cycle evaluations per flap sample at cycle_tolerance in steady flapping.
    evaluations_per_sample: float

    @property
    def load(self) -> float:
        """Cores the estimator needs at the flap rate."""
        return self.flap_rate_hz * (self.instant_s + self.overhead_s
                                    + self.evaluations_per_sample * self.cycle_s)

    def describe(self) -> str:
        every = (f"every {1 / self.evaluations_per_sample:.1f} samples"
                 if self.evaluations_per_sample else "none in steady flapping")
        return (f"{100 * self.load:.0f} % of a core at {self.flap_rate_hz:g} flap samples a "
                f"second (an instant {1e6 * self.instant_s:.0f} us and "
                f"{1e6 * self.overhead_s:.0f} us of tracking, a cycle evaluation "
                f"{1e3 * self.cycle_s:.2f} ms, {every})")


def flap_rate_expected(cfg: Config) -> float:
    """The flap samples a second the estimator is to keep up with: the rate
    asked of the autopilot for the flap source (mavlink.stream_rates)."""
    return stream_rates(cfg.mavlink.stream_rates).get("flap", 200.0)


def onboard_cost(cfg: Config, flap_rate_hz: float, seconds: float = 2.0) -> OnboardCost:
    """Measure what ``cfg`` costs per flap sample: the model's instant and
    cycle at the configured kinematics, timed here (the best of a few), and
    how often the tracked flapping moves the cycle past tracker.cycle_tolerance,
    counted by running the estimator on a sinusoidal stroke with the
    tracker's noise for ``seconds`` (with a two-strip stand-in for the model:
    how often is the tracker's matter, not the wing's)."""
    model, kinematics = model_from_config(cfg), kinematics_from_config(cfg)
    state = KinematicState(0.3, 1.0, -10.0, 0.1, 1.0, -10.0, kinematics.airspeed,
                           kinematics.axis_incidence, kinematics.frequency_hz)
    cycle_s = min(_timed(lambda: model.cycle(kinematics, cfg.model.n_time_steps))
                  for _ in range(2))
    instant_s = min(_timed(lambda: model.instant(state)) for _ in range(20))
    proxy = cfg.with_values({"wing.n_strips": 2, "model.n_time_steps": 8})
    estimator = AeroEstimator(proxy)
    frequency = cfg.kinematics.frequency_hz or 4.0
    amplitude = math.radians(max(cfg.kinematics.flap_amplitude_deg, 10.0))
    noise = math.radians(cfg.tracker.angle_noise_deg)
    n = max(16, int(seconds * flap_rate_hz))
    rng = random.Random(0)
    start = time.perf_counter()
    locked_at = None
    for i in range(n):
        t = i / flap_rate_hz
        estimator.airspeed_sample(t, kinematics.airspeed)
        angle = amplitude * math.sin(2 * math.pi * frequency * t) + rng.gauss(0.0, noise)
        if isinstance(estimator.flap_sample(t, angle), Estimate) and locked_at is None:
            locked_at = (i, estimator.counters.cycle_evaluations)
    overhead_s = (time.perf_counter() - start) / n
    if locked_at is None or locked_at[0] >= n - 1:
        evaluations = 1.0  # never locked here: assume the worst
    else:
        evaluations = ((estimator.counters.cycle_evaluations - locked_at[1])
                       / (n - 1 - locked_at[0]))
    return OnboardCost(flap_rate_hz, instant_s, cycle_s, overhead_s, evaluations)


def _timed(call) -> float:
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


def check_onboard(cfg: Config, flap_rate_hz: float | None = None) -> OnboardCost:
    """Refuse (ConfigError) a valid configuration that the estimator cannot
    run on: a cycle evaluation too large to keep up, a model that fails or
    gives a non-finite result at the configured kinematics, or a cost beyond
    MAX_ONBOARD_LOAD cores at the flap rate (measured: :func:`onboard_cost`).
    Returns the cost."""
    size = cfg.wing.n_strips * cfg.model.n_time_steps
    if size > MAX_ONBOARD_STRIP_STEPS:
        raise ConfigError(
            f"wing.n_strips x model.n_time_steps: got {cfg.wing.n_strips} x "
            f"{cfg.model.n_time_steps} = {size}, expected at most "
            f"{MAX_ONBOARD_STRIP_STEPS} on board (a cycle is evaluated whenever the "
            "flapping changes)")
    try:
        result = evaluate_config(cfg)
        finite = math.isfinite(result.lift + result.thrust + result.power_mech)
    except (ArithmeticError, ValueError) as exc:
        finite, reason = False, f"the model failed ({type(exc).__name__})"
    else:
        reason = "the model gives a non-finite result"
    if not finite:
        raise ConfigError(f"kinematics: {reason} at the configured kinematics; the "
                          "configuration is refused")
    cost = onboard_cost(cfg, flap_rate_hz or flap_rate_expected(cfg))
    if cost.load > MAX_ONBOARD_LOAD:
        raise ConfigError(
            f"wing.n_strips, model.n_time_steps, tracker.cycle_tolerance: this configuration "
            f"needs {cost.describe()} on this machine, more than it has for the estimator "
            f"({MAX_ONBOARD_LOAD:g} core): fewer strips or time steps, or a larger cycle "
            "tolerance")
    return cost
