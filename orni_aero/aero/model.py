# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""DeLaurier's Modified Strip Theory, quasi-steady, with Kim et al.'s
high-angle changes, with the conventions of docs/model.md.

Each equation lives in one function below, named after the term and citing the
paper's equation number (Eq. N). :class:`StripModel` composes them over arrays
of shape (time, strips): one code path serves one instant (the onboard
estimator, :meth:`StripModel.instant`) and a whole flap cycle
(:meth:`StripModel.cycle`). There is no Python loop over strips or time steps.

Conventions (REP 103 body frame, SI, radians):
    * flap angle beta: positive tip up; prescribed beta = beta0*sin(w t) (Eq. 1),
      or a stroke with harmonics (:func:`flap_stroke`).
    * plunge velocity hdot = -y*betadot: the *downward* velocity of a strip
      normal to the wing plane, so the downstroke raises the angle of attack.
    * strip pitch theta = theta_a + theta_w + dtheta, nose up positive; dynamic
      twist dtheta = theta0*y*sin(w t + phi) with theta0 a twist gradient [rad/m].
    * lift +z, thrust +x; power is the power the wing puts into the air.

References:
    DeLaurier, J. D. (1993), An aerodynamic model for flapping-wing flight,
    Aeronautical Journal 97, 125-130.
    Kim, D.-K. et al. (2011), Flexible flapping wings with self-organized
    microwrinkles, Bioinspiration & Biomimetics 6 (high-angle terms).
    The seed paper: Quasi-Steady Aerodynamic Modeling and Performance
    Analysis of an Ornithopter (restating both, with Tables 1-3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orni_aero.aero.wing import Wing
from orni_aero.variants import variant_of

TWO_PI = 2.0 * np.pi
#: Standard gravity [m/s^2], for weights.
STANDARD_GRAVITY = 9.80665


@dataclass(frozen=True)
class AeroParameters:
    """Airfoil, air, mass and power parameters, SI and radians.

    Attributes:
        alpha0: angle of the zero-lift line [rad] (Table 2: 0.5 deg).
        eta_s: leading-edge suction efficiency [-] (Table 2: 0.98).
        cmac: moment coefficient about the aerodynamic centre [-] (0.025).
        alpha_stall_max, alpha_stall_min: static stall angles [rad].
        xi: Prouty's dynamic-stall delay factor [-] (Eq. 23; 0 = static).
        cd_cf: cross-flow drag coefficient of separated flow [-] (1.98).
        skin_friction: include the friction drag of Eqs. 35-36.
        density: air density rho [kg/m^3]; viscosity: mu [Pa s].
        wing_pitch: fixed wing incidence theta_w [rad].
        wing_areal_density: rho_w*t_w [kg/m^2] (Eqs. 46-47).
        alpha_e, beta_e: Kurdi's elastic-storage and dissipation shares [-].
        variant: "seed" (the paper) or "delaurier1993".
        lift_factor: the flown aircraft's lift over the strip theory's, as
            ``orni-aero identify`` fits it (model.lift_factor; 1: the model
            alone). It scales the wing's total lift, instant and cycle; the
            strips' own loads and the power are the theory's.
    """

    alpha0: float = np.radians(0.5)
    eta_s: float = 0.98
    cmac: float = 0.025
    alpha_stall_max: float = np.radians(13.0)
    alpha_stall_min: float = -np.radians(13.0)
    xi: float = 0.0
    cd_cf: float = 1.98
    skin_friction: bool = True
    density: float = 1.225
    viscosity: float = 1.81e-5
    wing_pitch: float = 0.0
    wing_areal_density: float = 0.0
    alpha_e: float = 0.0
    beta_e: float = 0.0
    variant: str = "seed"
    lift_factor: float = 1.0


@dataclass(slots=True)
class KinematicState:
    """The wing's motion at one instant, as a sensor sees it.

    Attributes:
        flap_angle, flap_rate, flap_accel: beta [rad], betadot [rad/s],
            betaddot [rad/s^2]; tip up positive.
        twist_gradient, twist_gradient_dot, twist_gradient_ddot: dynamic twist per metre of
            span dtheta/y [rad/m] and its first two time derivatives.
        airspeed: true airspeed U [m/s], > 0.
        axis_incidence: theta_a, the flapping axis's angle to the flight path [rad]
            (the attitude's pitch less the flight-path angle; the key
            kinematics.body_pitch_deg).
        frequency_hz: flap frequency f [Hz], for the reduced frequency k (Eq. 9).
    """

    flap_angle: float
    flap_rate: float
    flap_accel: float
    twist_gradient: float
    twist_gradient_dot: float
    twist_gradient_ddot: float
    airspeed: float
    axis_incidence: float
    frequency_hz: float


def flap_stroke(phase, flap_amplitude: float, omega: float, flap_mean: float = 0.0,
                flap_harmonics=()):
    """The flap angle and its first two time derivatives at fundamental
    phases ``phase`` = w*t [rad] of a stroke with harmonics,
    ``beta = m + beta0*(sin(wt) + sum_k h_k*sin(k*w*t + p_k))`` (Eq. 1 with
    harmonics; ``flap_harmonics`` holds (k, h_k, p_k [rad])), exactly
    differentiated. Returns (beta, betadot, betaddot) [rad, rad/s, rad/s^2]."""
    shape, slope, curvature = np.sin(phase), np.cos(phase), np.sin(phase)
    for k, h, p in flap_harmonics:
        harmonic = k * phase + p
        shape = shape + h * np.sin(harmonic)
        slope = slope + (h * k) * np.cos(harmonic)
        curvature = curvature + (h * k * k) * np.sin(harmonic)
    b0 = flap_amplitude
    return flap_mean + b0 * shape, b0 * omega * slope, -b0 * omega**2 * curvature


@dataclass(frozen=True)
class CycleKinematics:
    """Prescribed periodic kinematics (Eqs. 1-3), the stroke with harmonics.

    Attributes:
        frequency_hz: f [Hz]; 0 means no flapping (the steady wing).
        airspeed: U [m/s].
        flap_amplitude: beta0 [rad], the fundamental's amplitude.
        twist_gradient_amplitude: theta0 [rad/m], the amplitude of the twist gradient
            (twist per metre of span; the key kinematics.twist_rate_deg_per_m).
        axis_incidence: theta_a, the flapping axis's angle to the flight path [rad]
            (the attitude's pitch less the flight-path angle; the key
            kinematics.body_pitch_deg).
        twist_phase: phi [rad] relative to the fundamental; +pi/2 is feathering.
        flap_mean: a mean flap angle [rad] added to beta (0 in the paper; a
            tracked wing may flap about a dihedral).
        flap_harmonics: (k, h_k, p_k) for k >= 2: relative amplitude h_k [-]
            and phase p_k [rad] of each harmonic (see :func:`flap_stroke`);
            empty is the paper's sinusoid.
    """

    frequency_hz: float
    airspeed: float
    flap_amplitude: float
    twist_gradient_amplitude: float
    axis_incidence: float
    twist_phase: float
    flap_mean: float = 0.0
    flap_harmonics: tuple[tuple[int, float, float], ...] = ()

    def states(self, n_time_steps: int):
        """Times and kinematic arrays at uniform steps over one period, the end
        point excluded. Returns (t, beta, betadot, betaddot, tw, twdot, twddot),
        each of shape (n_time_steps,)."""
        omega = TWO_PI * self.frequency_hz
        phase = TWO_PI * np.arange(n_time_steps) / n_time_steps
        if omega == 0.0:
            zeros = np.zeros(n_time_steps)
            return zeros, zeros + self.flap_mean, zeros, zeros, zeros, zeros, zeros
        t = phase / omega
        beta, betadot, betaddot = flap_stroke(phase, self.flap_amplitude, omega,
                                              self.flap_mean, self.flap_harmonics)
        twist_phase = phase + self.twist_phase
        sin_w, cos_w = np.sin(twist_phase), np.cos(twist_phase)
        th0 = self.twist_gradient_amplitude
        return (t, beta, betadot, betaddot,
                th0 * sin_w, th0 * omega * cos_w, -th0 * omega**2 * sin_w)


# --- The equations, one function each ---------------------------------------


def jones_scherer_coefficients(aspect_ratio: float) -> tuple[float, float]:
    """C1, C2 of Scherer's fit to Jones' finite-wing Theodorsen function
    (Eqs. 10-11)."""
    c1 = 0.5 * aspect_ratio / (2.32 + aspect_ratio)
    c2 = 0.181 + 0.772 / aspect_ratio
    return c1, c2


def theodorsen_jones_scherer(k_squared, c1: float, c2: float):
    """F'(k) and G'(k)/k (Eqs. 7-8) from k^2, with the coefficients of
    :func:`jones_scherer_coefficients`. G'/k is regular as k -> 0 (gliding)."""
    inverse_denominator = 1.0 / (k_squared + c2 * c2)
    # 1 - C1*k^2/(k^2 + C2^2), with k^2/(k^2 + C2^2) = 1 - C2^2/(k^2 + C2^2):
    # an operation on the strips fewer.
    f_prime = (1.0 - c1) + (c1 * c2 * c2) * inverse_denominator
    g_prime_over_k = (-c1 * c2) * inverse_denominator
    return f_prime, g_prime_over_k


def downwash_ratio(alpha0: float, mean_pitch: float, aspect_ratio: float) -> float:
    """w0/U, the mean downwash of Kuethe and Chow (Eq. 15)."""
    return 2.0 * (alpha0 + mean_pitch) / (2.0 + aspect_ratio)


def skin_friction_coefficient(log10_reynolds):
    """Hoerner's Cdf = 0.89/(log10 Re)^2.58 (Eq. 36), from log10 Re."""
    return 0.89 * log10_reynolds ** -2.58


def kurdi_negative_factor(alpha_e: float, beta_e: float) -> float:
    """Kurdi et al.'s treatment of negative mechanical power: a share alpha_e
    is stored elastically and returned, a share beta_e of the rest costs
    dissipation, so that a negative power P counts as this factor times |P|."""
    return -alpha_e + beta_e * (1.0 - alpha_e)


def kurdi_power(power, alpha_e: float, beta_e: float):
    """Mechanical power after Kurdi's treatment of its negative part."""
    return np.where(power >= 0.0, power,
                    kurdi_negative_factor(alpha_e, beta_e) * np.abs(power))


@dataclass(slots=True)
class StripLoads:
    """Per-strip flow state and loads of one half-wing, arrays of shape
    (..., n_strips). Forces in N, powers in W, angles in rad.

    ``normal_circulatory`` is dNc (Eq. 26), ``normal_apparent_mass`` dNa
    (Eq. 28), both of attached flow; ``normal`` and ``chordwise`` are the dN
    and dFx actually applied (Eqs. 25, 32).
    """

    alpha: np.ndarray
    alpha_eff: np.ndarray
    flow_angle: np.ndarray
    attached: np.ndarray
    normal_coefficient: np.ndarray
    normal_circulatory: np.ndarray
    normal_apparent_mass: np.ndarray
    normal: np.ndarray
    chordwise: np.ndarray
    lift: np.ndarray
    thrust: np.ndarray
    power: np.ndarray


@dataclass(slots=True)
class InstantResult:
    """Both wings at one instant. Forces in N (lift +z, thrust +x), powers in W.

    ``power_mech`` is P_aero + P_inertial after Kurdi's treatment;
    ``stall_fraction`` is the share of the span in separated flow."""

    lift: float
    thrust: float
    power_aero: float
    power_inertial: float
    power_mech: float
    stall_fraction: float
    #: The per-strip loads of one half-wing (None from :meth:`StripModel.instants`).
    strips: StripLoads | None


@dataclass(frozen=True)
class CycleResult:
    """Means over one flap period and the time histories behind them.

    Time histories (shape (n_time_steps,)): ``time``, ``flap_angle``,
    ``lift_t``, ``thrust_t``, ``power_aero_t``, ``power_mech_t``,
    ``stall_fraction_t``. ``strips`` holds (n_time_steps, n_strips) arrays of
    one half-wing when asked for (``StripModel.cycle(..., with_strips=True)``).
    """

    lift: float
    thrust: float
    power_aero: float
    power_inertial: float
    power_mech: float
    efficiency: float
    lift_to_weight: float
    power_coefficient: float
    stall_fraction: float
    time: np.ndarray
    flap_angle: np.ndarray
    lift_t: np.ndarray
    thrust_t: np.ndarray
    power_aero_t: np.ndarray
    power_mech_t: np.ndarray
    stall_fraction_t: np.ndarray
    strips: StripLoads | None

    def summary(self) -> dict[str, float]:
        """The cycle results under their outward names (``--json`` keys)."""
        return {
            "lift_n": self.lift,
            "thrust_n": self.thrust,
            "power_aero_w": self.power_aero,
            "power_inertial_w": self.power_inertial,
            "power_mech_w": self.power_mech,
            "efficiency": self.efficiency,
            "lift_to_weight": self.lift_to_weight,
            "power_coefficient": self.power_coefficient,
            "stall_fraction": self.stall_fraction,
        }


class _ArrayConstants:
    """The constants of :meth:`StripModel.strip_loads` that meet strip arrays,
    as 0-d arrays. numpy takes a Python float beside an array by a slower
    path than a 0-d array (on 20 strips about 1.0 against 0.6 us an
    operation on numpy 2.4, 1.6 against 1.2 on 1.26), and one instant is
    some hundred operations on 20 strips; the scalars of each call that are
    used more than once are made 0-d there too (making one costs about what
    it saves on one operation)."""

    def __init__(self, p: AeroParameters):
        self.wing_pitch = np.asarray(p.wing_pitch)
        self.three_quarters = np.asarray(0.75)
        self.half = np.asarray(0.5)
        self.quarter = np.asarray(0.25)
        self.two_pi = np.asarray(TWO_PI)
        self.alpha0 = np.asarray(p.alpha0)
        self.suction = np.asarray(p.eta_s * TWO_PI)
        self.camber = np.asarray(-TWO_PI * p.alpha0)
        self.stall_min = np.asarray(p.alpha_stall_min)
        self.stall_max = np.asarray(p.alpha_stall_max)


class StripModel:
    """The MST model of one aircraft: its wing, airfoil, air and mass.

    Everything that depends on the geometry alone is computed once here, so
    that an evaluation does only the work that depends on the motion: the
    onboard estimator calls :meth:`instant` at every sensor sample.
    """

    def __init__(self, wing: Wing, params: AeroParameters,
                 weight_n: float = 0.040 * STANDARD_GRAVITY):
        variant = variant_of(params.variant)
        self.wing = wing
        self.params = params
        self.weight_n = weight_n  # [N], for L/W
        y, c, dy = wing.y, wing.chord, wing.width
        rho = params.density
        self.variant = variant
        self._stall_on_flow_angle = variant.stall_on_flow_angle
        self._forces_on_flow_angle = variant.forces_on_flow_angle
        self._y = y
        self._neg_y = -y
        self._c = c
        # The twist is linear in y, so c*thetadot = twist_gradient_dot*(c*y).
        self._c_y = c * y
        self._jones_factor = wing.aspect_ratio / (2.0 + wing.aspect_ratio)  # Eqs. 6, 14
        self._jones_c1, self._jones_c2 = jones_scherer_coefficients(wing.aspect_ratio)
        self._jones_c = self._jones_factor * c
        self._c_squared = c * c
        # log10(Re) = log10(rho*U/mu) + log10(c): one scalar log per call (Eq. 36).
        self._log10_chord = np.log10(c)
        self._half_rho_c_dy = 0.5 * rho * c * dy
        self._separated_factor = params.cd_cf * 0.5 * rho * c * dy  # Eq. 30
        # Apparent mass rho*pi*c^2/4*dy (Eq. 28).
        self._apparent_mass = rho * np.pi * c**2 / 4.0 * dy
        # The power of the moments (Eqs. 39-40), strip parts: see strip_loads.
        self._cmac_c_y = params.cmac * c * y
        self._moment_rate_y2 = rho * np.pi * c**3 / 16.0 * dy * y**2
        self._moment_accel_y2 = rho * np.pi * c**4 / 128.0 * dy * y**2
        # Inertia of both wings (Eqs. 46-47): Ix, and 2*sum(m_a*c^3/12*y^2*dy)
        # for P_theta (y^2 because thetadot = twist_gradient_dot*y).
        m_a = params.wing_areal_density
        self._inertia_flap = 2.0 * m_a * float(np.sum(c * y**2)) * dy
        self._inertia_twist = 2.0 * m_a * float(np.sum(c**3 / 12.0 * y**2)) * dy

        self._kurdi_factor = kurdi_negative_factor(params.alpha_e, params.beta_e)

        self._constants = _ArrayConstants(params)
        self._airspeed_terms: tuple | None = None
        self._unsteady_terms: tuple | None = None

    def _terms_of_airspeed(self, airspeed: float) -> tuple[np.ndarray, np.ndarray]:
        """Per-strip factors that depend on the airspeed alone, kept for the
        last airspeed (onboard it changes at the airspeed sensor's rate, the
        instants come at the flap rate):
        U*rho*c*dy/2 (q = V times it), and 0.5*rho*Cdf*c*dy (dDf = it times
        Vx^2, Eqs. 35-36, Re on the local chord and U)."""
        batch = isinstance(airspeed, np.ndarray)  # a batch of instants (n, 1): not kept
        cached = self._airspeed_terms
        if not batch and cached is not None and cached[0] == airspeed:
            return cached[1], cached[2]
        p = self.params
        log10 = np.log10 if batch else math.log10
        log10_re = log10(p.density * airspeed / p.viscosity) + self._log10_chord
        friction = self._half_rho_c_dy * skin_friction_coefficient(log10_re)
        dynamic = airspeed * self._half_rho_c_dy
        if not batch:
            self._airspeed_terms = (airspeed, dynamic, friction)
        return dynamic, friction

    def _terms_of_frequency(self, airspeed: float, frequency_hz: float):
        """The finite-wing unsteady gains of Eq. 14, AR/(2+AR)*F' and
        AR/(2+AR)*c/(2U)*G'/k per strip, kept for the last (U, f): they depend
        on the reduced frequency k = w*c/(2U) alone (Eq. 9)."""
        batch = isinstance(airspeed, np.ndarray)  # a batch of instants (n, 1): not kept
        cached = self._unsteady_terms
        if not batch and cached is not None and cached[0] == airspeed \
                and cached[1] == frequency_hz:
            return cached[2], cached[3]
        k_squared = (np.pi * frequency_hz / airspeed) ** 2 * self._c_squared
        f_prime, g_over_k = theodorsen_jones_scherer(k_squared, self._jones_c1,
                                                     self._jones_c2)
        in_phase = self._jones_factor * f_prime
        out_of_phase = (0.5 / airspeed) * self._jones_c * g_over_k
        if not batch:
            self._unsteady_terms = (airspeed, frequency_hz, in_phase, out_of_phase)
        return in_phase, out_of_phase

    # -- the strips at any set of instants ----------------------------------

    def strip_loads(self, flap_angle, flap_rate, flap_accel, twist_gradient,
                    twist_gradient_dot, twist_gradient_ddot, airspeed: float,
                    axis_incidence: float, frequency_hz: float) -> StripLoads:
        """Loads on the strips of one half-wing.

        Kinematic inputs are scalars or arrays of shape (n, 1) (n instants);
        the results have shape (n_strips,) or (n, n_strips). Airspeed, body
        pitch and frequency are scalars, or arrays of shape (n, 1) with the
        kinematics (a batch of instants of their own, :meth:`instants`).
        """
        p = self.params
        y, c = self._y, self._c
        theta_bar = axis_incidence + p.wing_pitch  # mean pitch (Eq. 2)
        w0_over_u = downwash_ratio(p.alpha0, theta_bar, self.wing.aspect_ratio)
        # U, 1/U and one instant's twist rate meet the strips several times
        # each: 0-d arrays (see _ArrayConstants), like the constants K.
        U, inv_u = np.asarray(airspeed), np.asarray(1.0 / airspeed)
        one_instant = isinstance(twist_gradient, (float, int))  # np.float64 is a float
        # The twist rates' products in the moment powers (Eq. 40), while they
        # are still floats at one instant (a 0-d product costs 25 times more).
        twist_rate_squared_u = twist_gradient_dot * twist_gradient_dot * airspeed
        twist_rate_accel = twist_gradient_dot * twist_gradient_ddot
        if one_instant:
            twist_gradient_dot = np.asarray(twist_gradient_dot)
        K = self._constants

        # Kinematics of each strip (Eqs. 1-3), exact for a rigid wing rotating
        # about its root: hdot is the downward velocity normal to the wing.
        hdot = flap_rate * self._neg_y
        dtheta = twist_gradient * y
        thetadot = twist_gradient_dot * y
        c_thetadot = twist_gradient_dot * self._c_y
        c_thetaddot = twist_gradient_ddot * self._c_y
        pitch_rel = dtheta + K.wing_pitch  # theta - theta_a
        cos_rel, sin_rel = np.cos(pitch_rel), np.sin(pitch_rel)
        if one_instant:  # two calls beat four products on a single row
            theta = pitch_rel + axis_incidence
            cos_theta, sin_theta = np.cos(theta), np.sin(theta)
        else:  # a grid: the sum formula beats two more transcendental passes
            cos_a, sin_a = np.cos(axis_incidence), np.sin(axis_incidence)
            cos_theta = cos_a * cos_rel - sin_a * sin_rel
            sin_theta = sin_a * cos_rel + cos_a * sin_rel
        plunge_normal = hdot * cos_rel      # hdot*cos(theta - theta_a)
        plunge_chordwise = hdot * sin_rel   # hdot*sin(theta - theta_a)

        # Relative angle of attack at 3/4 chord and its rate (Eq. 4).
        three_quarter_c_thetadot = K.three_quarters * c_thetadot  # also in the stall test
        alpha = (plunge_normal + three_quarter_c_thetadot) * inv_u + dtheta
        alphadot = ((flap_accel * self._neg_y) * cos_rel - plunge_chordwise * thetadot
                    + K.three_quarters * c_thetaddot) * inv_u + thetadot

        # Finite-wing unsteady correction (Eqs. 6-15); k = w*c/(2U) on the
        # local chord (Eq. 9).
        in_phase, out_of_phase = self._terms_of_frequency(airspeed, frequency_hz)
        alpha_eff = in_phase * alpha + out_of_phase * alphadot - w0_over_u  # Eq. 14
        alpha_total = alpha_eff + theta_bar

        # Velocities at mid and quarter chord (Eqs. 17-22) and the flow angle
        # tau at the quarter chord (Eq. 16, with w0 a velocity: U*w0/U).
        half_c_thetadot = K.half * c_thetadot
        quarter_c_thetadot = K.quarter * c_thetadot
        vel_x = U * cos_theta - plunge_chordwise
        vel_n = U * sin_theta + plunge_normal + half_c_thetadot
        vel_n_quarter = vel_n - (quarter_c_thetadot + airspeed * w0_over_u)
        vel_n_circulation = U * alpha_total - half_c_thetadot               # Eq. 21
        vel_x2 = vel_x * vel_x
        # sqrt of the sum, not np.hypot: a quarter of the cost on a cycle grid
        # and no over- or underflow risk at these magnitudes.
        v_quarter = np.sqrt(vel_x2 + vel_n_circulation * vel_n_circulation)  # V
        flow_angle = np.arctan2(vel_n_quarter, vel_x)                       # tau

        # Attached or separated (Eqs. 23-24); the DeLaurier 1993 variant tests
        # alpha' + theta_bar instead of tau.
        stall_test = ((flow_angle if self._stall_on_flow_angle else alpha_total)
                      - three_quarter_c_thetadot * inv_u)
        if p.xi > 0.0:
            delay = p.xi * np.sqrt(np.abs((0.5 * inv_u) * c * alphadot))
            attached = ((stall_test >= K.stall_min - delay)
                        & (stall_test <= K.stall_max + delay))
        else:
            attached = ((stall_test >= K.stall_min)
                        & (stall_test <= K.stall_max))

        # Attached-flow forces (Eqs. 26-29, 33-36), q = rho*U*V/2*c*dy.
        dynamic, friction = self._terms_of_airspeed(airspeed)
        q = v_quarter * dynamic
        normal_coefficient = K.two_pi * (alpha_total + K.alpha0)     # Cn, Eq. 27
        normal_apparent_mass = self._apparent_mass * (
            U * alphadot - K.quarter * c_thetaddot)                  # Eqs. 28-29
        suction_angle = alpha_total - inv_u * quarter_c_thetadot
        if self._forces_on_flow_angle:
            # q*cos(tau) and q*sin(tau) without more trigonometry.
            q_over_r = q / np.sqrt(vel_x2 + vel_n_quarter * vel_n_quarter)
            q_cos_tau, q_sin_tau = vel_x * q_over_r, vel_n_quarter * q_over_r
            normal_circulatory = normal_coefficient * q_cos_tau                # Eq. 26
            leading_edge_suction = K.suction * suction_angle * q_sin_tau      # Eq. 33
            camber_drag = K.camber * alpha_total * q_cos_tau                  # Eq. 34
        else:
            normal_circulatory = normal_coefficient * q
            leading_edge_suction = K.suction * suction_angle**2 * q
            camber_drag = K.camber * alpha_total * q
        chordwise = leading_edge_suction - camber_drag                        # Eq. 32
        if p.skin_friction:
            chordwise -= friction * vel_x2                                     # Eq. 35

        # Separated flow: a bluff plate (Eqs. 30-31; the paper's rho*Vndot/2 is
        # a misprint of rho*Vhat*Vn/2), no chordwise force. Most instants have
        # no separated strip, and then this branch is skipped.
        all_attached = np.count_nonzero(attached) == attached.size  # cheaper than .all()
        normal = normal_circulatory + normal_apparent_mass                   # Eq. 25
        if not all_attached:
            v_mid = np.sqrt(vel_x2 + vel_n * vel_n)                          # V-hat
            normal_separated = (v_mid * vel_n * self._separated_factor
                                + 0.5 * normal_apparent_mass)
            normal = np.where(attached, normal, normal_separated)
            chordwise = chordwise * attached  # zero where separated

        # Lift and thrust (Eqs. 37-38); the dihedral gamma is the flap angle.
        cos_dihedral = math.cos(flap_angle) if one_instant else np.cos(flap_angle)
        lift = (normal * cos_theta + chordwise * sin_theta) * cos_dihedral
        thrust = chordwise * cos_theta - normal * sin_theta

        # Aerodynamic input power (Eqs. 39-41). Both flow states share
        # dN*(hdot*cos + c*thetadot/4) and dFx*hdot*sin (zero when separated);
        # separated flow adds dN*c*thetadot/4 to reach the mid chord of Eq. 41,
        # attached flow the apparent-mass and moment terms of Eq. 39. With
        # thetadot = twist_gradient_dot*y, the moment powers are
        #   dMac*thetadot = q * cmac*c*y * twist_gradient_dot
        #   dMa*thetadot = -(rho*pi*c^3*U/16*thetadot^2 + rho*pi*c^4/128*thetaddot*thetadot)*dy
        moment_power = (q * (twist_gradient_dot * self._cmac_c_y)
                        - twist_rate_squared_u * self._moment_rate_y2
                        - twist_rate_accel * self._moment_accel_y2)
        power = (normal * (plunge_normal + quarter_c_thetadot)
                 + chordwise * plunge_chordwise)
        attached_extra = normal_apparent_mass * quarter_c_thetadot - moment_power
        if all_attached:
            power += attached_extra
        else:
            power += np.where(attached, attached_extra, normal * quarter_c_thetadot)

        return StripLoads(alpha=alpha, alpha_eff=alpha_eff, flow_angle=flow_angle,
                          attached=attached, normal_coefficient=normal_coefficient,
                          normal_circulatory=normal_circulatory,
                          normal_apparent_mass=normal_apparent_mass, normal=normal,
                          chordwise=chordwise, lift=lift, thrust=thrust, power=power)

    def inertial_power(self, flap_rate, flap_accel, twist_gradient_dot, twist_gradient_ddot):
        """P_beta + P_theta of both wings (Eqs. 43-45)."""
        return (self._inertia_flap * flap_rate * flap_accel
                + self._inertia_twist * twist_gradient_dot * twist_gradient_ddot)

    # -- public entry points ------------------------------------------------

    def instant(self, state: KinematicState) -> InstantResult:
        """Forces, power and flow state of both wings at one instant.

        Args:
            state: the wing's motion now: flap angle [rad] and its rates
                [rad/s, rad/s^2], twist gradient [rad/m] and its rates,
                airspeed U [m/s] (> 0), body pitch theta_a [rad] and the flap
                frequency [Hz] (for the reduced frequency).

        Returns:
            Lift and thrust of both wings [N] (wind axes: lift normal to the
            free stream, thrust along it), aerodynamic, inertial and
            mechanical power [W], the stalled share of the span [0..1], and
            the per-strip loads of one half-wing.

        Raises:
            ValueError: the airspeed is not > 0.
        """
        if not state.airspeed > 0.0:
            raise ValueError(f"airspeed must be > 0 m/s, got {state.airspeed!r}")
        strips = self.strip_loads(state.flap_angle, state.flap_rate, state.flap_accel,
                                  state.twist_gradient, state.twist_gradient_dot,
                                  state.twist_gradient_ddot, state.airspeed, state.axis_incidence,
                                  state.frequency_hz)
        # Python's sum of a list beats numpy's reduction machinery on 20 strips.
        power_aero = 2.0 * sum(strips.power.tolist())
        power_inertial = float(self.inertial_power(state.flap_rate, state.flap_accel,
                                                   state.twist_gradient_dot,
                                                   state.twist_gradient_ddot))
        power_mech = power_aero + power_inertial
        if power_mech < 0.0:  # Kurdi, on a scalar
            power_mech = self._kurdi_factor * -power_mech
        n_strips = strips.attached.size
        return InstantResult(
            lift=2.0 * self.params.lift_factor * sum(strips.lift.tolist()),
            thrust=2.0 * sum(strips.thrust.tolist()),
            power_aero=power_aero,
            power_inertial=power_inertial,
            power_mech=power_mech,
            stall_fraction=(n_strips - int(np.count_nonzero(strips.attached))) / n_strips,
            strips=strips,
        )

    def instants(self, states: list[KinematicState]) -> list[InstantResult]:
        """:meth:`instant` of each state, evaluated at once (the strips x
        instants grid of Eqs. 1-45, each instant with its own airspeed, body
        pitch and frequency): what a replay gives its rows, at a fraction of
        the cost of one call an instant. Equal to :meth:`instant` to the
        rounding of the sums; the results carry no per-strip loads
        (``strips`` None).

        Raises:
            ValueError: an airspeed is not > 0.
        """
        if not states:
            return []
        columns = np.array([(s.flap_angle, s.flap_rate, s.flap_accel, s.twist_gradient,
                             s.twist_gradient_dot, s.twist_gradient_ddot, s.airspeed,
                             s.axis_incidence, s.frequency_hz) for s in states],
                           dtype=float).T[:, :, None]  # (field, n, 1)
        (flap_angle, flap_rate, flap_accel, twist_gradient, twist_gradient_dot,
         twist_gradient_ddot, airspeed, axis_incidence, frequency_hz) = columns
        if not (airspeed > 0.0).all():
            raise ValueError(f"airspeed must be > 0 m/s, got {airspeed.min()!r}")
        strips = self.strip_loads(flap_angle, flap_rate, flap_accel, twist_gradient,
                                  twist_gradient_dot, twist_gradient_ddot, airspeed,
                                  axis_incidence, frequency_hz)
        power_aero = 2.0 * strips.power.sum(axis=1)
        power_inertial = self.inertial_power(flap_rate, flap_accel, twist_gradient_dot,
                                             twist_gradient_ddot)[:, 0]
        power_mech = power_aero + power_inertial
        power_mech = np.where(power_mech < 0.0, self._kurdi_factor * -power_mech, power_mech)
        lift = 2.0 * self.params.lift_factor * strips.lift.sum(axis=1)
        thrust = 2.0 * strips.thrust.sum(axis=1)
        n_strips = strips.attached.shape[1]
        stall = (n_strips - np.count_nonzero(strips.attached, axis=1)) / n_strips
        return [InstantResult(lift=li, thrust=th, power_aero=pa, power_inertial=pi,
                              power_mech=pm, stall_fraction=sf, strips=None)
                for li, th, pa, pi, pm, sf in zip(
                    lift.tolist(), thrust.tolist(), power_aero.tolist(),
                    power_inertial.tolist(), power_mech.tolist(), stall.tolist(),
                    strict=True)]

    #: Cells (time steps x strips) per block of a cycle evaluation: large
    #: enough that numpy's per-call overhead stays small, small enough that the
    #: few dozen temporaries of one block stay in a core's L2 cache.
    BLOCK_CELLS = 2048

    def cycle(self, kinematics: CycleKinematics, n_time_steps: int = 100,
              with_strips: bool = False) -> CycleResult:
        """Means over one flap period of the prescribed kinematics.

        Args:
            kinematics: frequency [Hz] (0: the steady wing), airspeed [m/s],
                the stroke (amplitude, mean [rad] and harmonics), twist
                gradient amplitude [rad/m] and phase [rad], body pitch [rad].
            n_time_steps: uniform steps over the period, end point excluded.
            with_strips: also keep the per-strip arrays of every step
                (``result.strips``, shape (n_time_steps, n_strips)).

        Returns:
            Mean lift and thrust [N], aerodynamic, inertial and mechanical
            power [W], efficiency, L/W, C_P and the stalled share, with their
            time histories (``lift_t`` ...) at ``result.time`` [s].

        Raises:
            ValueError: the airspeed is not > 0.
        """
        U = kinematics.airspeed
        if not U > 0.0:
            raise ValueError(f"airspeed must be > 0 m/s, got {U!r}")
        n = n_time_steps
        t, beta, betadot, betaddot, tw, twdot, twddot = kinematics.states(n)
        lift_t, thrust_t = np.empty(n), np.empty(n)
        power_aero_t, attached_t = np.empty(n), np.empty(n)
        steps = n if with_strips else max(1, self.BLOCK_CELLS // self.wing.n_strips)
        for start in range(0, n, steps):  # blocks of time steps, each vectorized
            block = slice(start, start + steps)
            strips = self.strip_loads(
                beta[block, None], betadot[block, None], betaddot[block, None],
                tw[block, None], twdot[block, None], twddot[block, None], U,
                kinematics.axis_incidence, kinematics.frequency_hz)
            lift_t[block] = strips.lift.sum(axis=1)
            thrust_t[block] = strips.thrust.sum(axis=1)
            power_aero_t[block] = strips.power.sum(axis=1)
            attached_t[block] = np.count_nonzero(strips.attached, axis=1)
        lift_t *= 2.0 * self.params.lift_factor  # both half-wings; the identified factor
        thrust_t *= 2.0
        power_aero_t *= 2.0
        stall_t = 1.0 - attached_t / self.wing.n_strips
        power_inertial_t = self.inertial_power(betadot, betaddot, twdot, twddot)
        p = self.params
        power_mech_t = kurdi_power(power_aero_t + power_inertial_t, p.alpha_e, p.beta_e)

        lift, thrust = float(lift_t.mean()), float(thrust_t.mean())
        power_aero = float(power_aero_t.mean())
        # Propulsive efficiency on aerodynamic input power (Eqs. 49-50).
        efficiency = thrust * U / power_aero if power_aero != 0.0 else float("nan")
        dynamic_power = 0.5 * p.density * U**3 * self.wing.area
        return CycleResult(
            lift=lift,
            thrust=thrust,
            power_aero=power_aero,
            power_inertial=float(power_inertial_t.mean()),
            power_mech=float(power_mech_t.mean()),
            efficiency=efficiency,
            lift_to_weight=lift / self.weight_n,
            power_coefficient=power_aero / dynamic_power,
            stall_fraction=float(stall_t.mean()),
            time=t,
            flap_angle=beta,
            lift_t=lift_t,
            thrust_t=thrust_t,
            power_aero_t=power_aero_t,
            power_mech_t=power_mech_t,
            stall_fraction_t=stall_t,
            strips=strips if with_strips else None,
        )
