# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The flap tracker and the estimator on synthetic signals with known
kinematics: 200 Hz, 0.5 deg noise, 5 % sample-time jitter."""

import math

import numpy as np
import pytest
from common import feed_flight
from tracking import assert_tracks, wrap

from orni_aero.aero.model import CycleKinematics
from orni_aero.aircraft import model_from_config
from orni_aero.config import load_config
from orni_aero.onboard.diagnostics import estimator_statuses
from orni_aero.onboard.estimator import AeroEstimator, Estimate, Refusal, density_from_air_data
from orni_aero.onboard.tracker import FlapTracker, TrackerState
from orni_aero.synthetic.flight import Segment, synthesize
from orni_aero.variants import VARIANTS


def track(flight, tracker=None):
    tracker = tracker or FlapTracker()
    return [tracker.update(t, b) for t, b in zip(flight.time, flight.flap_angle, strict=True)]


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("frequency", [2.0, 4.0, 7.0])
def test_locks_within_two_cycles_and_tracks_accurately(seed, frequency):
    flight = synthesize([Segment(8.0, (frequency, frequency), flap_amplitude_deg=30,
                                 flap_mean_deg=2.0)], seed=seed, phase0=seed)
    estimates = track(flight)
    assert_tracks(flight, estimates, frequency)
    assert np.degrees(estimates[-1].mean_angle) == pytest.approx(2.0, abs=0.3)


@pytest.mark.parametrize("seed", range(3))
def test_follows_a_frequency_ramp(seed):
    """2 Hz, then a ramp to 6 Hz over 10 s, then 6 Hz. The ramp starts with an
    abrupt change of the frequency rate: the filter needs about a second to
    take it up (within 5 %), and then follows within 1 %, locked throughout."""
    flight = synthesize([Segment(2.0, (2.0, 2.0)), Segment(10.0, (2.0, 6.0)),
                         Segment(2.0, (6.0, 6.0))], seed=seed)
    estimates = track(flight)
    t = flight.time
    f = np.array([e.frequency_hz for e in estimates])
    error = np.abs(f / flight.frequency_hz - 1)
    assert all(e.state is TrackerState.LOCKED for e in estimates[np.searchsorted(t, 1.0):])
    np.testing.assert_array_less(error[(t >= 2.0) & (t < 3.0)], 0.05)
    np.testing.assert_array_less(error[(t >= 3.0) & (t < 12.0)], 0.01)
    np.testing.assert_array_less(error[t >= 13.0], 0.01)


def test_stop_into_a_glide_and_back():
    flight = synthesize([Segment(3.0, (4.0, 4.0)), Segment(3.0, (0.0, 0.0),
                                                           glide_dihedral_deg=5.0),
                         Segment(3.0, (4.0, 4.0))], seed=4)
    estimates = track(flight)
    t = flight.time
    glide = [e for e, ti in zip(estimates, t, strict=True) if 3.5 < ti < 6.0]
    assert all(e.state is TrackerState.GLIDING for e in glide)
    assert np.degrees(np.mean([e.flap_angle for e in glide])) == pytest.approx(5.0, abs=0.2)
    assert all(e.flap_rate == 0.0 for e in glide)
    relocked = next(ti for e, ti in zip(estimates, t, strict=True)
                    if ti > 6.0 and e.state is TrackerState.LOCKED)
    assert (relocked - 6.0) * 4.0 <= 2.0


def test_rejects_bad_samples_and_restarts_after_a_gap():
    tracker = FlapTracker()
    assert tracker.update(0.0, 0.1) is not None
    assert tracker.update(0.01, math.nan) is None
    assert tracker.update(0.01, math.inf) is None
    assert tracker.update(0.02, 0.1) is not None
    assert tracker.update(0.015, 0.1) is None   # backwards
    assert tracker.update(0.02, 0.1) is None    # duplicate
    assert tracker.rejected_samples == 4
    flight = synthesize([Segment(3.0, (4.0, 4.0))], seed=5)
    tracker = FlapTracker()
    track(flight, tracker)
    assert tracker.state is TrackerState.LOCKED
    estimate = tracker.update(flight.time[-1] + 1.0, 0.0)  # a one-second jump
    assert tracker.restarts == 1
    assert estimate.state is TrackerState.ACQUIRING
    # ... and back: a time base that jumps backwards restarts too, rather than
    # every later sample being rejected as "backwards".
    estimate = tracker.update(flight.time[-1] + 0.005, 0.0)
    assert tracker.restarts == 2 and estimate is not None


@pytest.mark.parametrize("gap_start", np.arange(0.0, 0.25, 0.01))
def test_a_gap_under_max_gap_keeps_the_lock_at_every_phase(gap_start):
    """A 0.24 s gap (just under max_gap_s, about a period at 4 Hz) is a sender
    that stalled, not a wing that stopped: the filter predicts across it, and
    the turning points it hid are no sign of a glide (they once were, for gaps
    that swallowed a turn: the node published the wing at rest)."""
    flight = synthesize([Segment(5.0, (4.0, 4.0))], seed=7)
    keep = ~((flight.time > 3.0 + gap_start) & (flight.time < 3.24 + gap_start))
    tracker = FlapTracker()
    estimates = [tracker.update(t, b) for t, b in zip(flight.time[keep],
                                                      flight.flap_angle[keep], strict=True)]
    after = flight.time[keep] > 3.0
    assert all(e.state is TrackerState.LOCKED for e in np.array(estimates)[after])
    assert tracker.restarts == 0
    # The tolerance of the tracking tests: the phase within 5 deg.
    phase_error = np.array([e.phase for e in estimates]) - flight.phase[keep]
    assert np.max(np.abs(np.degrees(wrap(phase_error[after])))) < 5.0


# --- the estimator -------------------------------------------------------------------


def run_estimator(flight, cfg, imu=True):
    estimator = AeroEstimator(cfg)
    return estimator, feed_flight(estimator, flight,
                                  pitch=flight.axis_incidence if imu else None)


@pytest.mark.parametrize("variant", VARIANTS)
def test_cycle_means_match_the_offline_model(variant):
    cfg = load_config(overrides=[f"model.variant={variant}"])
    flight = synthesize([Segment(6.0, (4.0, 4.0), (7.0, 7.0), body_pitch_deg=4.0)], seed=6)
    estimator, out = run_estimator(flight, cfg)
    offline = model_from_config(cfg).cycle(
        CycleKinematics(4.0, 7.0, math.radians(30), math.radians(33), math.radians(4),
                        math.radians(90)), 100)
    late = [e for e, t in zip(out, flight.time, strict=True) if t > 1.0]
    assert all(isinstance(e, Estimate) for e in late)
    for e in late:
        assert e.cycle.lift == pytest.approx(offline.lift, rel=0.02)
        assert e.cycle.thrust == pytest.approx(offline.thrust, rel=0.02)
    # The instantaneous values follow the model at the true instant, and
    # average to the cycle mean over whole cycles.
    whole = [e for e, t in zip(out, flight.time, strict=True) if 1.0 <= t < 5.75]
    times = np.array([e.time for e in whole])
    weights = np.gradient(times)
    mean_lift = np.sum([e.instant.lift for e in whole] * weights) / np.sum(weights)
    assert mean_lift == pytest.approx(offline.lift, rel=0.03)
    # The cycle is evaluated again only when the kinematics move: a few times.
    assert estimator.counters.cycle_evaluations < 20


def test_cycle_follows_a_frequency_ramp_without_the_average_lag():
    """The cycle's frequency is an average over about one period, which on a
    ramp lags by the rate times a period (4 % at 3 Hz on a 0.4 Hz/s ramp);
    the estimator takes that lag out, leaving the cycle tolerance (0.5 %)."""
    cfg = load_config()
    flight = synthesize([Segment(2.0, (2.0, 2.0)), Segment(10.0, (2.0, 6.0))], seed=12)
    _, out = run_estimator(flight, cfg)
    c0 = cfg.wing.root_chord_m
    errors = [e.reduced_frequency * e.airspeed / (math.pi * c0) / flight.frequency_hz[i] - 1
              for i, e in enumerate(out) if isinstance(e, Estimate) and 4.0 < e.time < 11.5]
    assert len(errors) > 1000
    np.testing.assert_array_less(np.abs(errors), 0.01)


def test_gliding_wing_is_the_steady_wing_at_the_measured_dihedral():
    cfg = load_config()
    flight = synthesize([Segment(2.0, (4.0, 4.0)), Segment(3.0, (0.0, 0.0),
                                                           glide_dihedral_deg=6.0)], seed=7)
    _, out = run_estimator(flight, cfg)
    last = out[-1]
    assert isinstance(last, Estimate) and last.flap.state is TrackerState.GLIDING
    steady = model_from_config(cfg).cycle(
        CycleKinematics(0.0, 7.0, 0.0, 0.0, math.radians(4), 0.0,
                        flap_mean=last.flap.mean_angle), 100)
    # Within what the cycle cache allows (the dihedral may move 0.57 deg).
    assert last.cycle.lift == pytest.approx(steady.lift, rel=1e-3)
    assert last.instant.lift == pytest.approx(steady.lift, rel=0.01)
    assert abs(math.degrees(last.flap.mean_angle) - 6.0) < 0.5


@pytest.mark.parametrize("airspeed, reason", [(0.0, "airspeed invalid (0.0 m/s)"),
                                               (-3.0, "airspeed invalid (-3.0 m/s)"),
                                               (math.nan, "airspeed invalid (nan m/s)"),
                                               (math.inf, "airspeed invalid (inf m/s)")])
def test_bad_airspeed_gives_no_estimate(airspeed, reason):
    cfg = load_config()
    flight = synthesize([Segment(3.0, (4.0, 4.0))], seed=8)
    good = synthesize([Segment(3.0, (4.0, 4.0))], seed=8)
    for name in ("time", "flap_angle", "airspeed", "axis_incidence"):  # all but the last sample
        setattr(good, name, getattr(flight, name)[:-1])
    estimator, out = run_estimator(good, cfg)
    assert isinstance(out[-1], Estimate)
    estimator.airspeed_sample(flight.time[-2], airspeed)
    refusal = estimator.flap_sample(flight.time[-1], flight.flap_angle[-1])
    assert isinstance(refusal, Refusal)
    assert any(reason in r for r in refusal.reasons)
    assert sum(reason in r for r in refusal.reasons) == 1
    name, level, message, _ = estimator_statuses(estimator.snapshot(flight.time[-1]))[0]
    assert level == 2 and reason in message


def test_stale_airspeed_and_imu_fallback():
    cfg = load_config()
    flight = synthesize([Segment(3.0, (4.0, 4.0))], seed=9)
    estimator, _ = run_estimator(flight, cfg)
    t = flight.time[-1]
    # Flap samples go on, airspeed and imu fall silent.
    for k in range(1, 500):
        result = estimator.flap_sample(t + k * 0.005, 0.5 * math.sin(k * 0.126))
    assert isinstance(result, Refusal)
    assert any("airspeed stale" in r for r in result.reasons)
    pitch, fresh = estimator.attitude_pitch_at(t + 2.5)
    assert not fresh and pitch == pytest.approx(math.radians(4.0))


def test_a_configured_value_standing_in_for_a_stale_input_is_a_warn_naming_it():
    """Issue 37, item 7: the imu heard, then older than its timeout, while
    flap and airspeed go on: the estimates use kinematics.body_pitch_deg,
    and the inputs status is WARN saying so (it was OK); an imu never heard
    is the configuration's assumption, said at OK. Air data the same."""
    from common import feed_flight

    from orni_aero.onboard.diagnostics import INPUTS, inputs_status

    cfg = load_config()
    flight = synthesize([Segment(4.0, (4.0, 4.0))], seed=9)
    estimator = AeroEstimator(cfg)
    for t, angle, speed in zip(flight.time, flight.flap_angle, flight.airspeed, strict=True):
        estimator.airspeed_sample(t, speed)
        if t <= 2.0:  # the imu falls silent half way
            estimator.pitch_sample(t, math.radians(4.0))
        estimator.flap_sample(t, angle)
    estimator.air_data_sample(float(flight.time[0]), pressure_pa=90000.0, temperature_c=20.0)
    now = float(flight.time[-1])
    assert estimator.estimating(now)
    name, level, message, values = inputs_status(estimator.snapshot(now))
    assert name == INPUTS and level == 1, message
    assert "imu stale: angle of attack from kinematics.body_pitch_deg" in message
    assert values["body pitch source"] == "parameter"
    never = AeroEstimator(cfg)
    feed_flight(never, flight)
    level, message = inputs_status(never.snapshot(now))[1:3]
    assert level == 0 and "no imu: angle of attack from kinematics.body_pitch_deg" in message
    # Air data heard once, stale later (its timeout 5 s): WARN naming it.
    later = now + cfg.inputs.air_data_timeout_s
    estimator.airspeed_sample(later, float(flight.airspeed[-1]))
    estimator.flap_sample(later, 0.1)
    message = inputs_status(estimator.snapshot(later))[2]
    assert "air data stale: density from air.density_kg_m3" in message


def test_the_tracker_status_says_no_frequency_while_acquiring():
    """Before a stroke is found the frequency is unknown, not 0 (a glide's):
    the demo once took an acquiring tracker's 0.000 for a glide."""
    from orni_aero.onboard.diagnostics import tracker_status

    estimator = AeroEstimator(load_config())
    flight = synthesize([Segment(4.0, (4.0, 4.0))], seed=2)
    now = None
    for t, angle, speed in zip(flight.time, flight.flap_angle, flight.airspeed, strict=True):
        estimator.airspeed_sample(t, speed)
        estimator.flap_sample(t, angle)
        now = float(t)
        if now > 0.1:
            break
    name, level, message, values = tracker_status(estimator.snapshot(now))
    assert values["state"] == "acquiring" and level == 1, message
    assert values["frequency [Hz]"] == "unknown" and values["amplitude [deg]"] == "unknown"
    feed_flight(estimator, flight)
    values = tracker_status(estimator.snapshot(float(flight.time[-1])))[3]
    assert values["state"] == "locked" and float(values["frequency [Hz]"]) == \
        pytest.approx(4.0, rel=0.01)


def test_each_input_counts_its_own_invalid_samples():
    """A refused sample is counted under its input, in the inputs status and
    the replay summary's kinds (an invalid sideslip was once counted as an
    invalid imu sample)."""
    from orni_aero.onboard.diagnostics import inputs_status

    estimator = AeroEstimator(load_config())
    bad = {"sideslip": [(estimator.sideslip_sample, (math.nan,)),
                        (estimator.sideslip_sample, (math.radians(95.0),))],
           "attitude": [(estimator.pitch_sample, (math.inf,))],
           "accel": [(estimator.accel_sample, (0.0, 0.0, 1e4))],
           "climb": [(estimator.velocity_sample, (math.nan,))],
           "airspeed": [(estimator.airspeed_sample, (-3.0,))],
           "battery": [(estimator.battery_sample, (-1.0, 2.0))],
           "pressure": [(estimator.air_data_sample, (500.0, 20.0))],
           "temperature": [(estimator.air_data_sample, (None, 120.0)),
                           (estimator.air_data_sample, (None, math.nan))]}
    for calls in bad.values():
        for method, arguments in calls:
            assert method(1.0, *arguments) is False
    assert estimator.sideslip_sample(1.0, math.radians(3.0))  # a good one is not counted
    values = inputs_status(estimator.snapshot(1.0))[3]
    for kind, calls in bad.items():
        assert values[f"invalid {kind} samples"] == str(len(calls)), kind
    assert "invalid imu samples" not in values
    # The good temperature of the bad pressure's sample was kept.
    assert estimator.latest["temperature"].value == 20.0


def test_density_from_pressure_and_temperature():
    assert density_from_air_data(101325.0, 15.0) == pytest.approx(1.225, rel=1e-3)
    cfg = load_config()
    estimator = AeroEstimator(cfg)
    estimator.air_data_sample(0.0, pressure_pa=80000.0, temperature_c=-10.0)
    rho, fresh = estimator.density_at(1.0)
    assert fresh and rho == pytest.approx(80000.0 / (287.05 * 263.15))
    assert not estimator.density_at(10.0)[1]  # stale after 5 s


@pytest.mark.parametrize("per_cycle", [3, 4, 8, 10])
def test_the_tracker_needs_twice_its_highest_harmonic_a_cycle(per_cycle):
    """With 3 harmonics (k up to 4) the tracker needs 8 samples a cycle (the
    rate the inputs status asks for): there it locks and tracks; below it
    does not lock (and never raises: the fit's normal matrix goes singular
    where the harmonics alias)."""
    flight = synthesize([Segment(8.0, (4.0, 4.0))], rate_hz=per_cycle * 4.0, seed=2)
    estimates = track(flight)
    late = [e for e, t in zip(estimates, flight.time, strict=True) if t > 3.0]
    locked = np.mean([e is not None and e.state is TrackerState.LOCKED for e in late])
    if per_cycle >= 8:
        assert locked == 1.0
        phase = np.array([e.phase for e in late]) - flight.phase[flight.time > 3.0]
        assert np.max(np.abs(np.degrees(wrap(phase)))) < 5.0
    else:
        assert locked < 0.1


@pytest.mark.parametrize(("rate", "level"), [(20.0, 2), (40.0, 1), (200.0, 0)])
def test_the_inputs_status_judges_the_flap_rate(rate, level):
    from orni_aero.onboard.diagnostics import INPUTS, flap_rate_check

    cfg = load_config()
    flight = synthesize([Segment(4.0, (4.0, 4.0), (7.0, 7.0))], rate_hz=rate, seed=3)
    estimator, _ = run_estimator(flight, cfg)
    now = float(flight.time[-1])
    got, problem, needed = flap_rate_check(estimator.snapshot(now))
    # 2*(1 + 3 harmonics) a cycle at 4 Hz: the tracked frequency where locked,
    # the configured one where not.
    assert needed == pytest.approx(8 * 4.0, rel=0.01)
    assert got == level
    status = {s[0]: s for s in estimator_statuses(estimator.snapshot(now))}[INPUTS]
    assert float(status[3]["flap rate [Hz]"]) == pytest.approx(rate, rel=0.05)
    if level:
        assert status[1] >= level and "the tracker needs 8 samples a cycle" in status[2]
        assert problem in status[2]


def test_samples_that_never_came_are_counted_from_the_gaps_in_their_stamps():
    """200 Hz with five samples missing in a row, twice: ten counted; the 5 %
    jitter of a real source, and a sample that came but was rejected (an
    outlier), count none."""
    import random

    from orni_aero.config import load_config
    from orni_aero.onboard.estimator import AeroEstimator
    rng = random.Random(2)
    estimator = AeroEstimator(load_config())
    t = 0.0
    for i in range(2000):
        t += 0.005 * (1 + rng.uniform(-0.05, 0.05))
        if 700 <= i < 705 or 1500 <= i < 1505:
            continue  # lost on the way
        estimator.airspeed_sample(t, 7.0)
        outlier = 1.2 if i == 1000 else 0.0  # rad, far from the stroke: rejected
        estimator.flap_sample(t, 0.5 * math.sin(2 * math.pi * 4.0 * t) + outlier)
    assert estimator.counters.rejected_flap >= 1
    assert estimator.counters.missing_flap == 10


@pytest.mark.parametrize("harmonics", [0, 2])
def test_the_filter_step_is_the_matrix_ekf_step(harmonics):
    """The tracker's unrolled predict-update on plain floats is the extended
    Kalman filter written with matrices: x' = F x, P' = F P F^T + Q, and the
    update with H = d(beta)/d(m, A, theta, w, wdot), K = P'H^T/(H P'H^T + r)."""
    from orni_aero.onboard import tracker as tracker_module
    from orni_aero.onboard.tracker import TrackerSettings, harmonic_terms

    rng = np.random.default_rng(7 + harmonics)
    tracker = FlapTracker(TrackerSettings(harmonics=harmonics))
    tracker.state = TrackerState.TRACKING  # not gated: the update is always made
    x = np.array([0.05, 0.5, 1.3, 2 * math.pi * 4.0, 0.4])
    # A covariance small beside the process noise of a 10 ms step, so that
    # each of Q's terms shows in the result.
    root = rng.normal(size=(5, 5)) * [1e-4, 1e-4, 1e-5, 1e-4, 1e-3]
    P = root @ root.T + np.diag([1e-9, 1e-9, 1e-11, 1e-9, 1e-7])
    coefficients = list(rng.normal(0.0, 0.05, 2 * harmonics))
    tracker._x, tracker._P, tracker._h = list(x), P.tolist(), list(coefficients)
    dt, angle = 0.01, 0.43
    assert tracker._filter(1.0, dt, angle)

    F = np.eye(5)
    F[2, 3], F[2, 4], F[3, 4] = dt, dt * dt / 2, dt
    predicted = F @ x
    q_j = (2 * math.pi * tracker._jerk_rate(predicted[3])) ** 2
    q_ma = (tracker_module.AMPLITUDE_WANDER_FRACTION * tracker.settings.min_amplitude) ** 2 * dt
    Q = np.zeros((5, 5))
    Q[0, 0] = Q[1, 1] = q_ma
    Q[2:, 2:] = q_j * np.array([[dt**5 / 20, dt**4 / 8, dt**3 / 6],
                                [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                                [dt**3 / 6, dt**2 / 2, dt]])
    P_predicted = F @ P @ F.T + Q
    m, a, theta = predicted[:3]
    stroke, slope, _ = harmonic_terms(coefficients, math.sin(theta), math.cos(theta))
    H = np.array([1.0, math.sin(theta) + stroke, a * (math.cos(theta) + slope), 0.0, 0.0])
    innovation = H @ P_predicted @ H + tracker.settings.angle_noise**2
    K = P_predicted @ H / innovation
    updated = predicted + K * (angle - (m + a * (math.sin(theta) + stroke)))
    P_updated = P_predicted - np.outer(K, H @ P_predicted)

    assert tracker._x[0] == pytest.approx(updated[0], abs=1e-12)
    assert tracker._x[1] == pytest.approx(updated[1], abs=1e-12)
    assert wrap(tracker._x[2] - updated[2]) == pytest.approx(0.0, abs=1e-12)
    assert tracker._x[3:] == pytest.approx(updated[3:], rel=1e-12)
    P_tracker = np.array(tracker._P)
    assert np.array_equal(P_tracker, P_tracker.T)  # kept exactly symmetric
    assert np.allclose(P_tracker, P_updated, rtol=1e-9, atol=0.0)
