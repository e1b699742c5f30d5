"""The optimized model against a naive line-by-line transcription of the spec
(test/spec_transcription.py) over many kinematic points: every rearrangement
made for speed must leave the numbers unchanged."""

import numpy as np
import pytest
from spec_transcription import plain_cycle, plain_instant

from orni_aero.aero.build import kinematics_from_config, model_from_config
from orni_aero.aero.model import KinematicState
from orni_aero.config import load_config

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
            * np.sin(w * t), kin.twist_amplitude * np.sin(twist),
            kin.twist_amplitude * w * np.cos(twist), -kin.twist_amplitude * w**2
            * np.sin(twist), kin.airspeed, kin.body_pitch, kin.frequency_hz)
        now = model.instant(state)
        lift, thrust, power = plain_instant(n_strips=20, t=t, **plain_args(point))
        assert now.lift == pytest.approx(lift, rel=1e-10, abs=1e-13)
        assert now.thrust == pytest.approx(thrust, rel=1e-10, abs=1e-13)
        assert now.power_aero == pytest.approx(power, rel=1e-10, abs=1e-13)


@pytest.mark.parametrize("variant", ["seed", "delaurier1993"])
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
