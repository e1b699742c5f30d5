# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Strokes that are not sinusoids (issue: real strokes): the tracker follows
the fundamental and its harmonics, and the estimator's cycle means are the
model's at the true stroke; bad samples never become published numbers.
Synthetic flights: 200 Hz, 0.5 deg noise, 5 % sample-time jitter."""

import math

import numpy as np
import pytest
from common import feed_flight
from tracking import assert_tracks, wrap

from orni_aero.aero.model import CycleKinematics
from orni_aero.aircraft import model_from_config
from orni_aero.config import load_config
from orni_aero.onboard.diagnostics import estimator_statuses
from orni_aero.onboard.estimator import AeroEstimator, Estimate
from orni_aero.onboard.tracker import FlapTracker, TrackerSettings, TrackerState
from orni_aero.synthetic.flight import Segment, synthesize

rng = np.random.default_rng(20261216)
#: Strokes of the issue's range, (f, ((2, h2, p2_deg), (3, h3, p3_deg))): the
#: largest harmonics at spread phases, and random ones.
STROKES = [(2.0, ((2, 0.2, 0.0), (3, 0.1, 0.0))), (4.0, ((2, 0.2, 90.0), (3, 0.1, 200.0))),
           (7.0, ((2, 0.2, -120.0), (3, 0.1, 45.0))), (3.3, ((2, 0.085, 0.0),))] + [
    (float(rng.uniform(2, 7)), ((2, float(rng.uniform(0, 0.2)), float(rng.uniform(-180, 180))),
                                (3, float(rng.uniform(0, 0.1)), float(rng.uniform(-180, 180)))))
    for _ in range(6)]


def flight_of(frequency, harmonics, seconds=10.0, seed=0, **segment):
    return synthesize([Segment(seconds, (frequency, frequency), flap_harmonics=harmonics,
                               **segment)], seed=seed, phase0=seed, noise_deg=0.5)


def truth(cfg, frequency, harmonics, mean_deg=0.0):
    """The model's cycle at the true stroke (Table 3's other kinematics)."""
    return model_from_config(cfg).cycle(CycleKinematics(
        frequency, 7.0, math.radians(30), math.radians(33), math.radians(4),
        math.radians(90), math.radians(mean_deg),
        tuple((k, h, math.radians(p)) for k, h, p in harmonics)), 100)


def run_estimator(cfg, flight, angles=None):
    estimator = AeroEstimator(cfg)
    return estimator, feed_flight(estimator, flight, angles=angles, airspeed=7.0,
                                  pitch=math.radians(4))


def assert_cycle_means_match(estimates, expected, after_s=5.0, missing=3):
    """The issue's tolerances: lift 2 %, thrust 5 % of max(|T|, 0.02 L),
    mechanical power 3 %, for every estimate after ``after_s`` of flapping
    (the harmonics' running average has settled by then), and estimates for
    all but ``missing`` of those samples."""
    samples = [e for e in estimates if e.time > after_s]
    late = [e for e in samples if isinstance(e, Estimate)]
    assert len(late) >= len(samples) - missing
    thrust_scale = max(abs(expected.thrust), 0.02 * expected.lift)
    lift = np.array([e.cycle.lift for e in late])
    thrust = np.array([e.cycle.thrust for e in late])
    power = np.array([e.cycle.power_mech for e in late])
    np.testing.assert_array_less(np.abs(lift / expected.lift - 1), 0.02)
    np.testing.assert_array_less(np.abs(thrust - expected.thrust) / thrust_scale, 0.05)
    np.testing.assert_array_less(np.abs(power / expected.power_mech - 1), 0.03)


# --- the tracker ------------------------------------------------------------------------


@pytest.mark.parametrize("frequency, harmonics", STROKES[:4])
@pytest.mark.parametrize("seed", range(3))
def test_tracks_the_fundamental_of_a_harmonic_stroke(frequency, harmonics, seed):
    """Locked within two cycles; then frequency within 1 %, the fundamental's
    amplitude within 2 % and its phase within 5 deg, as on sinusoids; and
    after 5 s each harmonic within 0.005 of the amplitude and 5 deg."""
    flight = flight_of(frequency, harmonics, 8.0, seed, flap_mean_deg=2.0)
    tracker = FlapTracker()
    estimates = [tracker.update(t, b) for t, b in zip(flight.time, flight.flap_angle,
                                                       strict=True)]
    assert_tracks(flight, estimates, frequency)
    last = estimates[-1]
    assert math.degrees(last.mean_angle) == pytest.approx(2.0, abs=0.3)
    tracked = {k: (h, p) for k, h, p in last.stroke_harmonics()}
    assert set(tracked) == {2, 3, 4}  # tracker.harmonics = 3
    expected = {k: (h, math.radians(p)) for k, h, p in harmonics}
    for k, (h, p) in tracked.items():
        true_h, true_p = expected.get(k, (0.0, p))
        assert h == pytest.approx(true_h, abs=0.005), k
        if true_h > 0.05:
            assert abs(math.degrees(wrap(p - true_p))) < 5.0, k


def test_no_harmonics_tracks_a_sinusoid_as_before():
    """tracker.harmonics = 0: the sinusoid tracker (half-period hand-over, no
    harmonic terms)."""
    flight = flight_of(4.0, (), 6.0, seed=2)
    tracker = FlapTracker(TrackerSettings(harmonics=0))
    estimates = [tracker.update(t, b) for t, b in zip(flight.time, flight.flap_angle,
                                                       strict=True)]
    locked = [t for t, e in zip(flight.time, estimates, strict=True)
              if e.state is TrackerState.LOCKED]
    assert locked[0] * 4.0 <= 2.0
    assert estimates[-1].harmonics == () and estimates[-1].stroke_harmonics() == ()
    assert estimates[-1].frequency_hz == pytest.approx(4.0, rel=0.01)
    # The angle and its derivatives are the sinusoid's.
    e = estimates[-1]
    assert e.flap_angle == pytest.approx(e.mean_angle + e.amplitude * math.sin(e.phase),
                                         abs=1e-12)
    w = 2 * math.pi * e.frequency_hz
    assert e.flap_accel == pytest.approx(-e.amplitude * w * w * math.sin(e.phase), abs=1e-9)


@pytest.mark.parametrize("frequency, rate", [(0.5, 500.0), (0.8, 1000.0), (0.5, 1000.0)])
def test_slow_flapping_locks_at_high_sample_rates(frequency, rate):
    """The buffers are sized by time: flapping at the slowest tracked
    frequency locks at sample rates up to 1 kHz (1500 samples held less than
    1.5 periods)."""
    flight = synthesize([Segment(4.5 / frequency, (frequency, frequency))], rate_hz=rate,
                        seed=3)
    tracker = FlapTracker()
    estimates = [tracker.update(t, b) for t, b in zip(flight.time, flight.flap_angle,
                                                       strict=True)]
    locked = [t for t, e in zip(flight.time, estimates, strict=True)
              if e.state is TrackerState.LOCKED]
    assert locked and locked[0] * frequency <= 2.5
    assert estimates[-1].state is TrackerState.LOCKED
    assert estimates[-1].frequency_hz == pytest.approx(frequency, rel=0.01)


# --- the estimator --------------------------------------------------------------------


@pytest.mark.parametrize("frequency, harmonics", STROKES)
def test_cycle_means_are_the_models_at_the_true_stroke(frequency, harmonics):
    cfg = load_config()
    flight = flight_of(frequency, harmonics, seed=int(frequency * 10))
    _, out = run_estimator(cfg, flight)
    assert_cycle_means_match(out, truth(cfg, frequency, harmonics))


def test_the_instant_follows_the_tracked_waveform():
    """The instantaneous angle, rate and acceleration are the tracked
    stroke's, harmonics included: against the true stroke's derivatives."""
    frequency, harmonics = STROKES[1]
    flight = flight_of(frequency, harmonics, 6.0, seed=4)
    _, out = run_estimator(load_config(), flight)
    w = 2 * math.pi * frequency
    late = [(i, e) for i, e in enumerate(out) if isinstance(e, Estimate) and e.time > 3.0]
    phase = flight.phase[[i for i, _ in late]]
    true_rate = math.radians(30) * w * (np.cos(phase) + sum(
        h * k * np.cos(k * phase + math.radians(p)) for k, h, p in harmonics))
    rate = np.array([e.flap.flap_rate for _, e in late])
    # The rate peaks near 2.4 rad/s; within 2 % of that (a sinusoid's would miss by 40 %).
    assert np.max(np.abs(rate - true_rate)) < 0.02 * np.max(np.abs(true_rate))


def test_a_stroke_given_in_the_configuration_is_flown_and_tracked():
    """kinematics.flap_harmonics as the synthetic flights take it."""
    from orni_aero.synthetic.tlog import DEMO_FLIGHT, with_stroke
    cfg = load_config(overrides=["kinematics.flap_harmonics=[[2, 0.15, 40], [3, 0.05, -60]]",
                                 "kinematics.flap_mean_deg=3"])
    segments = with_stroke(DEMO_FLIGHT, cfg)
    assert all(s.flap_harmonics == ((2, 0.15, 40.0), (3, 0.05, -60.0)) and s.flap_mean_deg == 3
               for s in segments if not s.gliding)
    assert [s.gliding for s in segments] == [s.gliding for s in DEMO_FLIGHT]


# --- bad samples ----------------------------------------------------------------------------


def finite_and_bounded(estimates, expected):
    """Every estimate is finite and within what the tracked kinematics can
    give: |lift| within twice the true stroke's largest instantaneous lift,
    a mean flap angle within +-90 deg."""
    ok = [e for e in estimates if isinstance(e, Estimate)]
    peak = np.max(np.abs(expected.lift_t))
    for e in ok:
        values = (e.instant.lift, e.instant.thrust, e.instant.power_mech, e.cycle.lift,
                  e.cycle.thrust, e.cycle.power_mech, e.flap.frequency_hz)
        assert all(math.isfinite(v) for v in values)
        assert abs(e.instant.lift) < 2 * peak and abs(e.cycle.lift) < 2 * peak
        assert abs(e.flap.mean_angle) < math.pi / 2
    return ok


def test_a_huge_sample_while_locked_is_rejected_and_nothing_goes_non_finite():
    cfg = load_config()
    frequency, harmonics = STROKES[1]
    flight = flight_of(frequency, harmonics, 6.0, seed=5)
    angles = flight.flap_angle.copy()
    angles[600] = 1e300  # 3 s in, locked
    estimator, out = run_estimator(cfg, flight, angles)
    assert out[600].reasons[0].startswith("flap sample rejected")
    assert estimator.counters.rejected_flap == 1 and estimator.tracker.restarts == 0
    ok = finite_and_bounded(out, truth(cfg, frequency, harmonics))
    assert ok[-1].time == flight.time[-1]  # estimating to the end
    assert_cycle_means_match(out, truth(cfg, frequency, harmonics), after_s=4.0)
    statuses = estimator_statuses(estimator.snapshot(flight.time[-1]))
    status = dict(zip(["inputs", "tracker"], statuses[:2], strict=True))
    assert status["tracker"][2] == "locked"
    assert math.isfinite(float(status["tracker"][3]["frequency [Hz]"]))


@pytest.mark.parametrize("spike", [3e38, -3e38, math.radians(120)])
def test_a_spike_while_acquiring_is_rejected(spike):
    cfg = load_config()
    flight = flight_of(4.0, (), 5.0, seed=6)
    angles = flight.flap_angle.copy()
    angles[30] = spike
    estimator, out = run_estimator(cfg, flight, angles)
    assert estimator.counters.rejected_flap == 1
    finite_and_bounded(out, truth(cfg, 4.0, ()))
    assert_cycle_means_match(out, truth(cfg, 4.0, ()), after_s=3.0)


@pytest.mark.parametrize("seed", range(3))
def test_random_spikes_within_the_servo_range_are_gated(seed):
    """Random angles in +-45 deg (a servo PWM glitch) at 20 random samples,
    some while acquiring: estimates stay finite and bounded, the cycle means
    stay the model's, and most spikes are rejected (those that land near the
    stroke are harmless)."""
    cfg = load_config()
    frequency, harmonics = STROKES[3]
    flight = flight_of(frequency, harmonics, 8.0, seed=seed)
    spikes = np.random.default_rng(seed)
    where = spikes.choice(flight.time.size, 20, replace=False)
    angles = flight.flap_angle.copy()
    angles[where] = spikes.uniform(-math.radians(45), math.radians(45), 20)
    estimator, out = run_estimator(cfg, flight, angles)
    expected = truth(cfg, frequency, harmonics)
    finite_and_bounded(out, expected)
    far = np.abs(angles[where] - flight.true_flap_angle[where]) > math.radians(5)
    assert estimator.counters.rejected_flap >= 0.6 * np.count_nonzero(far)
    assert_cycle_means_match(out, expected, after_s=5.0, missing=len(where))
