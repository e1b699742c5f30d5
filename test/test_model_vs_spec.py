# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The optimized model against a naive line-by-line transcription of the spec
(test/spec_transcription.py) over many kinematic points: every rearrangement
made for speed must leave the numbers unchanged."""

import numpy as np
import pytest
from spec_transcription import plain_cycle, plain_instant

from orni_aero.aero.model import KinematicState
from orni_aero.aircraft import kinematics_from_config, model_from_config
from orni_aero.config import load_config
from orni_aero.variants import VARIANTS

rng = np.random.default_rng(20261213)
POINTS = [dict(f=rng.uniform(0.5, 10), U=rng.uniform(2, 15), beta0=rng.uniform(10, 50),
               theta0=rng.uniform(-50, 50), theta_a=rng.uniform(-5, 15),
               phi=rng.uniform(-180, 180)) for _ in range(12)]


def config(point, strips=20, steps=100, extra=()):
    return load_config(overrides=[*extra,
        f"kinematics.frequency_hz={point['f']}", f"kinematics.airspeed_m_s={point['U']}",
        f"kinematics.flap_amplitude_deg={point['beta0']}",
        f"kinematics.twist_rate_deg_per_m={point['theta0']}",
        f"kinematics.body_pitch_deg={point['theta_a']}",
        f"kinematics.twist_phase_deg={point['phi']}",
        f"wing.n_strips={strips}", f"model.n_time_steps={steps}"])


def plain_args(point):
    return dict(span=0.4, root_chord=0.08, f=point["f"], U=point["U"],
                beta0=np.radians(point["beta0"]), theta0=np.radians(point["theta0"]),
                theta_a=np.radians(point["theta_a"]), phi=np.radians(point["phi"]))


@pytest.mark.parametrize("point", POINTS)
def test_cycle_time_histories_match_the_transcription(point):
    cfg = config(point, strips=17, steps=90)
    result = model_from_config(cfg).cycle(kinematics_from_config(cfg), 90)
    _, _, _, (lift, thrust, power) = plain_cycle(n_strips=17, n_steps=90,
                                                 **plain_args(point))
    scale = np.max(np.abs(lift)) + np.max(np.abs(thrust))
    np.testing.assert_allclose(result.lift_t, lift, rtol=1e-10, atol=1e-12 * scale)
    np.testing.assert_allclose(result.thrust_t, thrust, rtol=1e-10, atol=1e-12 * scale)
    np.testing.assert_allclose(result.power_aero_t, power, rtol=1e-10,
                               atol=1e-12 * np.max(np.abs(power)))


@pytest.mark.parametrize("point", POINTS[:6])
def test_instant_matches_the_transcription(point):
    cfg = config(point)
    model, kin = model_from_config(cfg), kinematics_from_config(cfg)
    w = 2 * np.pi * kin.frequency_hz
    for t in (0.013, 0.071, 0.2):
        beta = kin.flap_amplitude * np.sin(w * t)
        twist = w * t + kin.twist_phase
        state = KinematicState(
            beta, kin.flap_amplitude * w * np.cos(w * t), -kin.flap_amplitude * w**2
            * np.sin(w * t), kin.twist_gradient_amplitude * np.sin(twist),
            kin.twist_gradient_amplitude * w * np.cos(twist), -kin.twist_gradient_amplitude * w**2
            * np.sin(twist), kin.airspeed, kin.axis_incidence, kin.frequency_hz)
        now = model.instant(state)
        lift, thrust, power = plain_instant(n_strips=20, t=t, **plain_args(point))
        assert now.lift == pytest.approx(lift, rel=1e-10, abs=1e-13)
        assert now.thrust == pytest.approx(thrust, rel=1e-10, abs=1e-13)
        assert now.power_aero == pytest.approx(power, rel=1e-10, abs=1e-13)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("xi", [0.0, 1.5])
@pytest.mark.parametrize("point", POINTS[:6])
def test_both_variants_and_the_stall_delay_match_the_transcription(point, variant, xi):
    cfg = config(point, strips=15, steps=80,
                 extra=[f"model.variant={variant}", f"airfoil.xi={xi}"])
    result = model_from_config(cfg).cycle(kinematics_from_config(cfg), 80, with_strips=True)
    _, _, _, (lift, thrust, power) = plain_cycle(n_strips=15, n_steps=80, variant=variant,
                                                 xi=xi, **plain_args(point))
    scale = np.max(np.abs(lift)) + np.max(np.abs(thrust))
    np.testing.assert_allclose(result.lift_t, lift, rtol=1e-10, atol=1e-12 * scale)
    np.testing.assert_allclose(result.thrust_t, thrust, rtol=1e-10, atol=1e-12 * scale)
    np.testing.assert_allclose(result.power_aero_t, power, rtol=1e-10,
                               atol=1e-12 * np.max(np.abs(power)))


def test_the_variants_and_the_delay_change_the_flow_state_at_these_points():
    """The test above would not see a wrong stall test if no strip stalled:
    at these points the variants' criteria and the delay do decide."""
    def separated(point, variant, xi):
        cfg = config(point, strips=15, steps=80,
                     extra=[f"model.variant={variant}", f"airfoil.xi={xi}"])
        strips = model_from_config(cfg).cycle(kinematics_from_config(cfg), 80,
                                              with_strips=True).strips
        return ~strips.attached
    flips_variant = flips_delay = 0
    for point in POINTS[:6]:
        flips_variant += np.count_nonzero(separated(point, "seed", 0.0)
                                          != separated(point, "delaurier1993", 0.0))
        flips_delay += np.count_nonzero(separated(point, "delaurier1993", 0.0)
                                        != separated(point, "delaurier1993", 1.5))
    assert flips_variant > 50 and flips_delay > 50, (flips_variant, flips_delay)


# --- strokes with harmonics ----------------------------------------------------------

HARMONIC_STROKES = [((2, 0.2, 0.7),), ((3, 0.1, -2.0),), ((2, 0.085, 0.0), (3, 0.03, 1.0),
                                                          (4, 0.01, 2.5))]


def harmonic_config(point, harmonics, mean_deg=3.0, strips=15, steps=80):
    flat = [x for k, h, p in harmonics for x in (k, h, float(np.degrees(p)))]
    return config(point, strips=strips, steps=steps,
                  extra=[f"kinematics.flap_harmonics={flat}",
                         f"kinematics.flap_mean_deg={mean_deg}"])


@pytest.mark.parametrize("harmonics", HARMONIC_STROKES)
@pytest.mark.parametrize("point", POINTS[:4])
def test_a_stroke_with_harmonics_matches_the_transcription(point, harmonics):
    point = dict(point, beta0=min(point["beta0"], 40.0))
    cfg = harmonic_config(point, harmonics)
    result = model_from_config(cfg).cycle(kinematics_from_config(cfg), 80)
    _, _, _, (lift, thrust, power) = plain_cycle(
        n_strips=15, n_steps=80, flap_mean=np.radians(3.0), harmonics=harmonics,
        **plain_args(point))
    scale = np.max(np.abs(lift)) + np.max(np.abs(thrust))
    np.testing.assert_allclose(result.lift_t, lift, rtol=1e-10, atol=1e-12 * scale)
    np.testing.assert_allclose(result.thrust_t, thrust, rtol=1e-10, atol=1e-12 * scale)
    np.testing.assert_allclose(result.power_aero_t, power, rtol=1e-10,
                               atol=1e-12 * np.max(np.abs(power)))


@pytest.mark.parametrize("harmonics", HARMONIC_STROKES)
def test_the_cycle_with_harmonics_is_the_average_of_its_instants(harmonics):
    """The cycle's means against instants of the same stroke, each built from
    the closed-form angle and derivatives, averaged over the period."""
    cfg = harmonic_config(POINTS[0], harmonics, strips=20, steps=64)
    model, kin = model_from_config(cfg), kinematics_from_config(cfg)
    cycle = model.cycle(kin, 64)
    w = 2 * np.pi * kin.frequency_hz
    instants = []
    for t in np.arange(64) / (64 * kin.frequency_hz):
        beta = kin.flap_mean + kin.flap_amplitude * (np.sin(w * t) + sum(
            h * np.sin(k * w * t + p) for k, h, p in harmonics))
        betadot = kin.flap_amplitude * w * (np.cos(w * t) + sum(
            h * k * np.cos(k * w * t + p) for k, h, p in harmonics))
        betaddot = -kin.flap_amplitude * w**2 * (np.sin(w * t) + sum(
            h * k**2 * np.sin(k * w * t + p) for k, h, p in harmonics))
        twist = w * t + kin.twist_phase
        th0 = kin.twist_gradient_amplitude
        instants.append(model.instant(KinematicState(
            float(beta), float(betadot), float(betaddot), th0 * np.sin(twist),
            th0 * w * np.cos(twist), -th0 * w**2 * np.sin(twist), kin.airspeed,
            kin.axis_incidence, kin.frequency_hz)))
    for name in ("lift", "thrust", "power_aero", "power_mech", "stall_fraction"):
        mean = np.mean([getattr(i, name) for i in instants])
        assert getattr(cycle, name) == pytest.approx(mean, rel=1e-9, abs=1e-12), name


def test_harmonics_of_amplitude_zero_give_todays_results_exactly():
    cfg = config(POINTS[1])
    plain = model_from_config(cfg).cycle(kinematics_from_config(cfg), 100)
    zero = cfg.with_values({"kinematics.flap_harmonics": [[2, 0.0, 40.0], [5, 0.0, -10.0]]})
    harmonic = model_from_config(zero).cycle(kinematics_from_config(zero), 100)
    assert kinematics_from_config(zero).flap_harmonics  # the harmonics are there
    for name in ("lift_t", "thrust_t", "power_aero_t", "power_mech_t", "stall_fraction_t"):
        np.testing.assert_array_equal(getattr(harmonic, name), getattr(plain, name))


def test_the_stroke_derivatives_are_exact():
    from orni_aero.aero.model import flap_stroke
    harmonics = HARMONIC_STROKES[2]
    omega, step = 2 * np.pi * 3.3, 1e-6
    t = np.linspace(0.0, 0.3, 41)
    beta, betadot, betaddot = flap_stroke(omega * t, 0.4, omega, 0.05, harmonics)
    ahead = flap_stroke(omega * (t + step), 0.4, omega, 0.05, harmonics)
    behind = flap_stroke(omega * (t - step), 0.4, omega, 0.05, harmonics)
    np.testing.assert_allclose(betadot, (ahead[0] - behind[0]) / (2 * step), rtol=1e-6,
                               atol=1e-6)
    np.testing.assert_allclose(betaddot, (ahead[1] - behind[1]) / (2 * step), rtol=1e-6,
                               atol=1e-4)
    # Over whole periods the harmonics average out: the mean is m.
    whole = flap_stroke(np.linspace(0, 2 * np.pi, 600, endpoint=False), 0.4, omega, 0.05,
                        harmonics)
    assert whole[0].mean() == pytest.approx(0.05, abs=1e-12)
