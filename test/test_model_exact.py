# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The exact checks of docs/model.md ("Checks")
and its sign conventions, each against an independent closed form."""

import math

import numpy as np
import pytest
from scipy.special import hankel2

from orni_aero.aero.model import (
    AeroParameters,
    CycleKinematics,
    KinematicState,
    StripModel,
)
from orni_aero.aero.wing import make_wing
from orni_aero.aircraft import (
    evaluate_config,
    kinematics_from_config,
    model_from_config,
    parameters_from_config,
    weight_n,
)
from orni_aero.config import load_config
from orni_aero.variants import VARIANTS

# --- 1. No flapping: the steady wing in closed form ---------------------------


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("body_pitch_deg", [0.0, 4.0, 8.0])
def test_steady_wing_closed_form(variant, body_pitch_deg):
    cfg = load_config(overrides=[
        "kinematics.flap_amplitude_deg=0", "kinematics.twist_rate_deg_per_m=0",
        f"kinematics.body_pitch_deg={body_pitch_deg}", f"model.variant={variant}",
        "kinematics.wing_pitch_deg=1.5"])
    result = model_from_config(cfg).cycle(kinematics_from_config(cfg), 100, with_strips=True)
    wing = make_wing(0.4, 0.08, "semi_elliptical", 20)

    rho, mu, U = 1.225, 1.81e-5, 7.0
    alpha0 = math.radians(0.5)
    theta = math.radians(body_pitch_deg + 1.5)
    AR = wing.aspect_ratio
    cn = 2 * math.pi * AR / (2 + AR) * (alpha0 + theta)
    np.testing.assert_allclose(result.strips.normal_coefficient, cn, rtol=1e-12)

    # Lift and thrust by hand, strip by strip, with plain floats.
    w0 = U * 2 * (alpha0 + theta) / (2 + AR)
    alpha_eff = -w0 / U
    tau = math.atan2(U * math.sin(theta) - w0, U * math.cos(theta))
    lift = thrust = 0.0
    for c in wing.chord:
        vx = U * math.cos(theta)
        v = math.hypot(vx, U * (alpha_eff + theta))
        q = 0.5 * rho * U * v * c * wing.width
        cos_tau = math.cos(tau) if variant == "seed" else 1.0
        normal = q * cn * cos_tau
        if variant == "seed":
            suction = 0.98 * 2 * math.pi * (alpha_eff + theta) * math.sin(tau) * q
        else:
            suction = 0.98 * 2 * math.pi * (alpha_eff + theta) ** 2 * q
        camber = -2 * math.pi * alpha0 * (alpha_eff + theta) * cos_tau * q
        cdf = 0.89 / math.log10(rho * U * c / mu) ** 2.58
        friction = 0.5 * rho * vx**2 * cdf * c * wing.width
        chordwise = suction - camber - friction
        lift += 2 * (normal * math.cos(theta) + chordwise * math.sin(theta))
        thrust += 2 * (chordwise * math.cos(theta) - normal * math.sin(theta))
    assert result.stall_fraction == 0.0
    assert result.lift == pytest.approx(lift, rel=1e-12)
    assert result.thrust == pytest.approx(thrust, rel=1e-12, abs=1e-15)


def test_steady_flat_plate_drag_is_friction_alone():
    """alpha0 = 0 at zero pitch: no circulation, suction or camber force, so
    the drag is Hoerner's friction (Eqs. 35-36) and nothing else."""
    cfg = load_config(overrides=[
        "kinematics.flap_amplitude_deg=0", "kinematics.twist_rate_deg_per_m=0",
        "kinematics.body_pitch_deg=0", "airfoil.alpha0_deg=0", "wing.planform=rectangular"])
    result = evaluate_config(cfg)
    rho, U, c, b = 1.225, 7.0, 0.08, 0.4
    cdf = 0.89 / math.log10(rho * U * c / 1.81e-5) ** 2.58
    assert result.lift == pytest.approx(0.0, abs=1e-15)
    assert result.thrust == pytest.approx(-0.5 * rho * U**2 * cdf * b * c, rel=1e-12)


# --- 2. The 2-D limit: Garrick and Theodorsen -----------------------------------


def plunging_2d_model(variant, reduced_frequency, chord=0.1, airspeed=10.0):
    """A rectangular wing of aspect ratio 2e7 in pure small-amplitude plunge,
    alpha0 = 0, full suction, no friction: the setting of Garrick's result."""
    span = 2e7 * chord
    wing = make_wing(span, chord, "rectangular", 4)
    params = AeroParameters(alpha0=0.0, eta_s=1.0, skin_friction=False, variant=variant)
    omega = 2 * reduced_frequency * airspeed / chord
    tip_amplitude = 1e-4 * chord  # h0/c at the tip
    kin = CycleKinematics(frequency_hz=omega / (2 * np.pi), airspeed=airspeed,
                          flap_amplitude=tip_amplitude / (span / 2), twist_gradient_amplitude=0.0,
                          axis_incidence=0.0, twist_phase=0.0)
    return StripModel(wing, params), kin, omega


def first_harmonic(samples, omega, t):
    """Complex amplitude X of x(t) = Re(X exp(i w t)) from uniform samples."""
    return 2.0 / t.size * np.sum(samples * np.exp(-1j * omega * t[:, None]), axis=0)


def scherer_2d(k):
    """Eqs. 7-8 in the limit AR -> infinity: C1 = 0.5, C2 = 0.181."""
    f = 1 - 0.5 * k**2 / (k**2 + 0.181**2)
    g = -0.5 * 0.181 * k / (k**2 + 0.181**2)
    return f, g


def theodorsen_exact(k):
    """Theodorsen's C(k) = H1(2)(k) / (H1(2)(k) + i H0(2)(k))."""
    h1, h0 = hankel2(1, k), hankel2(0, k)
    return h1 / (h1 + 1j * h0)


REDUCED_FREQUENCIES = [0.05, 0.1, 0.3, 0.6, 1.0, 1.5]


def garrick_check(variant, k, transfer):
    """Per-strip mean thrust and circulatory/apparent-mass normal forces of the
    model, and the same from potential theory with C(k) = transfer."""
    model, kin, omega = plunging_2d_model(variant, k)
    result = model.cycle(kin, n_time_steps=64, with_strips=True)
    wing, U, rho = model.wing, kin.airspeed, model.params.density
    h0 = wing.y * kin.flap_amplitude  # plunge amplitude of each strip
    q0 = 0.5 * rho * U**2 * wing.chord * wing.width
    reduced = (omega * h0 / U) ** 2
    thrust = result.strips.thrust.mean(axis=0)
    if variant == "delaurier1993":
        expected_thrust = np.pi * reduced * abs(transfer) ** 2 * q0
    else:
        expected_thrust = np.pi * reduced * transfer.real * q0
    # hdot/U = -y*betadot/U = -(w h0/U) cos(wt): complex amplitude -(w h0/U).
    alpha_amplitude = -omega * h0 / U
    normal = first_harmonic(result.strips.normal_circulatory, omega, result.time)
    expected_normal = 2 * np.pi * q0 * transfer * alpha_amplitude
    return thrust, expected_thrust, normal, expected_normal, result, model


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("k", REDUCED_FREQUENCIES)
def test_2d_limit_matches_garrick_with_scherer_function(variant, k):
    f, g = scherer_2d(k)
    thrust, expected_thrust, normal, expected_normal, result, model = garrick_check(
        variant, k, f + 1j * g)
    np.testing.assert_allclose(thrust, expected_thrust, rtol=1e-6)
    np.testing.assert_allclose(normal, expected_normal, rtol=1e-6)
    # Apparent mass: pi*rho*b^2*hddot with b the half chord, hddot = -y*betaddot.
    _, _, betaddot = kin_rates(model, result)
    hddot = -model.wing.y * betaddot[:, None]
    expected_apparent = np.pi * model.params.density * (model.wing.chord / 2) ** 2 \
        * hddot * model.wing.width
    np.testing.assert_allclose(result.strips.normal_apparent_mass, expected_apparent,
                               rtol=1e-9, atol=1e-30)


def kin_rates(model, result):
    omega = 2 * np.pi / (result.time[1] * result.time.size)
    beta = result.flap_angle
    return beta, None, -omega**2 * beta


# Largest error of the single-pole Jones-Scherer fit against the exact
# Theodorsen function over these k (computed from scipy's Hankel functions and
# stated in the README): 8 % in |C|, 14.3 % in |C|^2, 6.7 % in Re C.
@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("k", REDUCED_FREQUENCIES)
def test_2d_limit_against_exact_theodorsen(variant, k):
    exact = theodorsen_exact(k)
    thrust, expected_thrust, normal, expected_normal, _, _ = garrick_check(
        variant, k, exact)
    thrust_tolerance = 0.15 if variant == "delaurier1993" else 0.07
    np.testing.assert_allclose(thrust, expected_thrust, rtol=thrust_tolerance)
    np.testing.assert_allclose(np.abs(normal - expected_normal) / np.abs(expected_normal),
                               0.0, atol=0.085)


# --- 3. Convergence in strips and time steps -------------------------------------


@pytest.mark.parametrize("variant", VARIANTS)
def test_converges_in_strips_and_time_steps(variant):
    coarse = evaluate_config(load_config(overrides=[f"model.variant={variant}"]))
    fine = evaluate_config(load_config(overrides=[
        f"model.variant={variant}", "wing.n_strips=100", "model.n_time_steps=400"]))
    for name in ("lift", "thrust", "power_aero", "power_mech"):
        assert getattr(coarse, name) == pytest.approx(getattr(fine, name), rel=5e-3), name


# --- 4. Inertial power -------------------------------------------------------------


def test_inertial_power_has_zero_mean_with_full_elastic_recovery():
    cfg = load_config(overrides=["mass.wing_areal_density_kg_m2=0.5", "power.alpha_e=1.0",
                                 "power.beta_e=0.7"])
    result = evaluate_config(cfg)
    assert abs(result.power_inertial) < 1e-12 * result.power_aero
    assert result.power_mech == pytest.approx(result.power_aero, rel=1e-12)
    # With no elastic recovery the negative part is lost, so it costs more.
    lossy = evaluate_config(cfg.with_values({"power.alpha_e": 0.0, "power.beta_e": 0.0}))
    assert lossy.power_mech > 1.01 * result.power_mech


def test_inertial_power_matches_eqs_44_and_48():
    """P_beta = Ix*betadot*betaddot with Ix = 2 m_a c0 s^3 pi/16 for the
    semi-ellipse, P_theta of Eq. 48 with its integral in closed form."""
    # 4000 strips (beyond the schema's 500) for the closed form's 1e-5.
    cfg = load_config(overrides=["mass.wing_areal_density_kg_m2=0.3"])
    wing = make_wing(cfg.wing.span_m, cfg.wing.root_chord_m, n_strips=4000)
    model = StripModel(wing, parameters_from_config(cfg), weight_n(cfg))
    kin = kinematics_from_config(cfg)
    m_a, c0, s, w = 0.3, 0.08, 0.2, 2 * np.pi * 4.0
    t = np.linspace(0, 0.25, 7)
    b0, th0, phi = kin.flap_amplitude, kin.twist_gradient_amplitude, kin.twist_phase
    betadot, betaddot = b0 * w * np.cos(w * t), -b0 * w**2 * np.sin(w * t)
    twdot = th0 * w * np.cos(w * t + phi)
    twddot = -th0 * w**2 * np.sin(w * t + phi)
    ix = 2 * m_a * c0 * s**3 * np.pi / 16
    # integral of c^3 y^2 over the half-span: c0^3 s^3 * pi/32 for the semi-ellipse
    p_theta = -m_a * th0**2 * w**3 * np.sin(2 * (w * t + phi)) / 12 \
        * c0**3 * s**3 * np.pi / 32
    expected = ix * betadot * betaddot + p_theta
    got = model.inertial_power(betadot, betaddot, twdot, twddot)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-12)


def test_kurdi_negative_power_share():
    from orni_aero.aero.model import kurdi_power
    p = np.array([-2.0, 0.0, 3.0])
    np.testing.assert_allclose(kurdi_power(p, 0.0, 0.0), [0.0, 0.0, 3.0])
    np.testing.assert_allclose(kurdi_power(p, 0.25, 0.5), [2 * (-0.25 + 0.5 * 0.75), 0, 3])


# --- Sign conventions and the instant API -----------------------------------------


@pytest.mark.parametrize("variant", VARIANTS)
def test_feathering_phase_gives_more_thrust(variant):
    base = [f"model.variant={variant}"]
    plus = evaluate_config(load_config(overrides=base + ["kinematics.twist_phase_deg=90"]))
    minus = evaluate_config(load_config(overrides=base + ["kinematics.twist_phase_deg=-90"]))
    assert plus.thrust > minus.thrust + 0.005


def test_downstroke_raises_angle_of_attack():
    cfg = load_config()
    model = model_from_config(cfg)
    still = KinematicState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 7.0, np.radians(4), 4.0)
    down = KinematicState(0.0, -3.0, 0.0, 0.0, 0.0, 0.0, 7.0, np.radians(4), 4.0)
    a, b = model.instant(still), model.instant(down)
    assert np.all(b.strips.alpha > a.strips.alpha)
    assert b.lift > a.lift


@pytest.mark.parametrize("variant", VARIANTS)
def test_instant_equals_cycle_at_each_step(variant):
    cfg = load_config(overrides=[f"model.variant={variant}",
                                 "mass.wing_areal_density_kg_m2=0.2"])
    model, kin = model_from_config(cfg), kinematics_from_config(cfg)
    cycle = model.cycle(kin, 40, with_strips=True)
    t, beta, betadot, betaddot, tw, twdot, twddot = kin.states(40)
    for i in (0, 7, 23, 39):
        state = KinematicState(beta[i], betadot[i], betaddot[i], tw[i], twdot[i],
                               twddot[i], kin.airspeed, kin.axis_incidence, kin.frequency_hz)
        now = model.instant(state)
        assert now.lift == pytest.approx(cycle.lift_t[i], rel=1e-12)
        assert now.thrust == pytest.approx(cycle.thrust_t[i], rel=1e-12, abs=1e-15)
        assert now.power_aero == pytest.approx(cycle.power_aero_t[i], rel=1e-12)
        assert now.power_mech == pytest.approx(cycle.power_mech_t[i], rel=1e-12, abs=1e-15)
        assert now.stall_fraction == pytest.approx(cycle.stall_fraction_t[i])
        np.testing.assert_array_equal(now.strips.attached, cycle.strips.attached[i])


@pytest.mark.parametrize("strips, steps", [(20, 100), (40, 200), (7, 333)])
def test_blocked_cycle_equals_one_block(strips, steps):
    cfg = load_config(overrides=[f"wing.n_strips={strips}", "mass.wing_areal_density_kg_m2=0.1"])
    model, kin = model_from_config(cfg), kinematics_from_config(cfg)
    blocked, whole = model.cycle(kin, steps), model.cycle(kin, steps, with_strips=True)
    assert blocked.strips is None
    for name, value in blocked.summary().items():
        assert value == pytest.approx(whole.summary()[name], rel=1e-13, abs=1e-16), name
    np.testing.assert_allclose(blocked.lift_t, whole.lift_t, rtol=1e-13)
    np.testing.assert_array_equal(blocked.stall_fraction_t, whole.stall_fraction_t)


@pytest.mark.parametrize("variant", VARIANTS)
def test_instants_at_once_equal_each_instant(variant):
    """StripModel.instants (a replay's batches): each state's own airspeed,
    body pitch and frequency, attached and stalled strips, gliding (f = 0),
    equal to one call an instant to the rounding of the sums."""
    cfg = load_config(overrides=[f"model.variant={variant}",
                                 "mass.wing_areal_density_kg_m2=0.2"])
    model = model_from_config(cfg)
    rng = np.random.default_rng(7)
    states = [KinematicState(*(rng.uniform(-1, 1, 6) * [0.6, 20, 600, 0.5, 10, 300]),
                             rng.uniform(2, 15), rng.uniform(-0.3, 0.5),
                             0.0 if i % 10 == 0 else rng.uniform(0.5, 8))
              for i in range(300)]
    alone = [model.instant(s) for s in states]
    together = model.instants(states)
    assert 0 < sum(a.stall_fraction > 0 for a in alone) < len(states)  # both flow states
    for a, b in zip(alone, together, strict=True):
        for name in ("lift", "thrust", "power_aero", "power_inertial", "power_mech"):
            assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-12, abs=1e-14)
        assert b.stall_fraction == a.stall_fraction and b.strips is None
    assert model.instants([]) == []
    with pytest.raises(ValueError, match="airspeed"):
        model.instants([states[0], KinematicState(0, 0, 0, 0, 0, 0, 0.0, 0, 4.0)])
    # The cache of the scalar path is not disturbed by a batch.
    again = model.instant(states[5])
    assert (again.lift, again.thrust, again.power_mech) == (alone[5].lift, alone[5].thrust,
                                                             alone[5].power_mech)


def test_instant_rejects_nonpositive_airspeed():
    model = model_from_config(load_config())
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="airspeed"):
            model.instant(KinematicState(0, 0, 0, 0, 0, 0, bad, 0, 4.0))


def test_dynamic_stall_delay_keeps_flow_attached_longer():
    base = load_config(overrides=["kinematics.twist_phase_deg=-90"])
    static = evaluate_config(base)
    delayed = evaluate_config(base.with_values({"airfoil.xi": 2.0}))
    assert static.stall_fraction > 0.1
    assert delayed.stall_fraction < static.stall_fraction


# --- Pure pitch about the leading edge, and the stalled plate ---------------------


@pytest.mark.parametrize("k", [0.1, 0.5, 1.0])
def test_2d_pitch_about_leading_edge_matches_theodorsen(k):
    """Small pure pitch theta = Re(Theta e^{iwt}) about the leading edge
    (Theodorsen's a = -1): circulatory normal force
    2*pi*q0*C(k)*(1 + i*w*0.75c/U)*Theta, apparent mass
    pi*rho*(c/2)^2*(U*thetadot + c/2*thetaddot), with C(k) = F' + iG'."""
    chord, U = 0.1, 10.0
    span = 2e7 * chord
    wing = make_wing(span, chord, "rectangular", 3)
    params = AeroParameters(alpha0=0.0, eta_s=1.0, skin_friction=False,
                            variant="delaurier1993")
    model = StripModel(wing, params)
    omega = 2 * k * U / chord
    tip_pitch = 1e-5
    kin = CycleKinematics(frequency_hz=omega / (2 * np.pi), airspeed=U, flap_amplitude=0.0,
                          twist_gradient_amplitude=tip_pitch / (span / 2), axis_incidence=0.0,
                          twist_phase=0.0)
    result = model.cycle(kin, n_time_steps=64, with_strips=True)
    # dtheta = y*theta0*sin(wt) = Re(-i*y*theta0*e^{iwt}) on each strip
    theta_amplitude = -1j * wing.y * kin.twist_gradient_amplitude
    q0 = 0.5 * params.density * U**2 * chord * wing.width
    f, g = scherer_2d(k)
    expected = 2 * np.pi * q0 * (f + 1j * g) * (1 + 1j * omega * 0.75 * chord / U) \
        * theta_amplitude
    got = first_harmonic(result.strips.normal_circulatory, omega, result.time)
    np.testing.assert_allclose(got, expected, rtol=1e-6)
    apparent = np.pi * params.density * (chord / 2) ** 2 * wing.width * theta_amplitude \
        * (1j * omega * U - chord / 2 * omega**2)
    got = first_harmonic(result.strips.normal_apparent_mass, omega, result.time)
    np.testing.assert_allclose(got, apparent, rtol=1e-6)


def test_stalled_flat_plate_is_a_bluff_body():
    """Beyond stall a strip is a plate in cross flow (Eqs. 30-32):
    N = Cd_cf*rho*U^2*sin(theta)/2*c*dy, no chordwise force; an acceleration
    adds half the attached apparent-mass force (Eq. 31)."""
    cfg = load_config(overrides=["kinematics.body_pitch_deg=30"])
    model = model_from_config(cfg)
    theta, U, rho = np.radians(30.0), 7.0, 1.225
    wing = model.wing
    still = model.instant(KinematicState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, U, theta, 0.0))
    assert still.stall_fraction == 1.0
    normal = 1.98 * 0.5 * rho * U**2 * np.sin(theta) * wing.chord * wing.width
    np.testing.assert_allclose(still.strips.normal, normal, rtol=1e-12)
    np.testing.assert_array_equal(still.strips.chordwise, 0.0)
    assert still.lift == pytest.approx(2 * np.sum(normal) * np.cos(theta), rel=1e-12)
    assert still.thrust == pytest.approx(-2 * np.sum(normal) * np.sin(theta), rel=1e-12)

    betaddot = 40.0
    pushed = model.instant(KinematicState(0.0, 0.0, betaddot, 0.0, 0.0, 0.0, U, theta, 0.0))
    hddot = -wing.y * betaddot
    half_apparent = 0.5 * rho * np.pi * wing.chord**2 / 4 * hddot * wing.width
    np.testing.assert_allclose(pushed.strips.normal - still.strips.normal, half_apparent,
                               rtol=1e-9)
