"""DeLaurier's Modified Strip Theory, quasi-steady, with Kim et al.'s
high-angle changes, as fixed by ``shared/spec/model.md``.

Each equation lives in one function below, named after the term and citing the
paper's equation number (Eq. N). :class:`StripModel` composes them over arrays
of shape (time, strips): one code path serves one instant (the onboard
estimator, :meth:`StripModel.instant`) and a whole flap cycle
(:meth:`StripModel.cycle`). There is no Python loop over strips or time steps.

Conventions (REP 103 body frame, SI, radians):
    * flap angle beta: positive tip up; prescribed beta = beta0*sin(w t).
    * plunge velocity hdot = -y*betadot: the *downward* velocity of a strip
      normal to the wing plane, so the downstroke raises the angle of attack.
    * strip pitch theta = theta_a + theta_w + dtheta, nose up positive; dynamic
      twist dtheta = theta0*y*sin(w t + phi) with theta0 a twist rate [rad/m].
    * lift +z, thrust +x; power is the power the wing puts into the air.

References:
    DeLaurier, J. D. (1993), An aerodynamic model for flapping-wing flight,
    Aeronautical Journal 97, 125-130.
    Kim, D.-K. et al. (2011), Flexible flapping wings with self-organized
    microwrinkles, Bioinspiration & Biomimetics 6 (high-angle terms).
    The seed paper: shared/seed/ornithopter-mst-paper.txt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orni_aero.wing import Wing

TWO_PI = 2.0 * np.pi
VARIANTS = ("seed", "delaurier1993")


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


@dataclass(frozen=True)
class KinematicState:
    """The wing's motion at one instant, as a sensor sees it.

    Attributes:
        flap_angle, flap_rate, flap_accel: beta [rad], betadot [rad/s],
            betaddot [rad/s^2]; tip up positive.
        twist_rate, twist_rate_dot, twist_rate_ddot: dynamic twist per metre of
            span dtheta/y [rad/m] and its first two time derivatives.
        airspeed: true airspeed U [m/s], > 0.
        body_pitch: theta_a [rad].
        frequency_hz: flap frequency f [Hz], for the reduced frequency k (Eq. 9).
    """

    flap_angle: float
    flap_rate: float
    flap_accel: float
    twist_rate: float
    twist_rate_dot: float
    twist_rate_ddot: float
    airspeed: float
    body_pitch: float
    frequency_hz: float


@dataclass(frozen=True)
class CycleKinematics:
    """Prescribed harmonic kinematics (Eqs. 1-3).

    Attributes:
        frequency_hz: f [Hz]; 0 means no flapping (the steady wing).
        airspeed: U [m/s].
        flap_amplitude: beta0 [rad].
        twist_amplitude: theta0 [rad/m] (a twist rate per metre of span).
        body_pitch: theta_a [rad].
        twist_phase: phi [rad]; +pi/2 is feathering.
    """

    frequency_hz: float
    airspeed: float
    flap_amplitude: float
    twist_amplitude: float
    body_pitch: float
    twist_phase: float

    def states(self, n_time_steps: int):
        """Times and kinematic arrays at uniform steps over one period, the end
        point excluded. Returns (t, beta, betadot, betaddot, tw, twdot, twddot),
        each of shape (n_time_steps,)."""
        omega = TWO_PI * self.frequency_hz
        phase = TWO_PI * np.arange(n_time_steps) / n_time_steps
        if omega == 0.0:
            zeros = np.zeros(n_time_steps)
            return zeros, zeros, zeros, zeros, zeros, zeros, zeros
        t = phase / omega
        sin_f, cos_f = np.sin(phase), np.cos(phase)
        twist_phase = phase + self.twist_phase
        sin_w, cos_w = np.sin(twist_phase), np.cos(twist_phase)
        b0, th0 = self.flap_amplitude, self.twist_amplitude
        return (t, b0 * sin_f, b0 * omega * cos_f, -b0 * omega**2 * sin_f,
                th0 * sin_w, th0 * omega * cos_w, -th0 * omega**2 * sin_w)


# --- The equations, one function each ---------------------------------------


def jones_scherer_coefficients(aspect_ratio: float) -> tuple[float, float]:
    """C1, C2 of Scherer's fit to Jones' finite-wing Theodorsen function
    (Eqs. 10-11)."""
    c1 = 0.5 * aspect_ratio / (2.32 + aspect_ratio)
    c2 = 0.181 + 0.772 / aspect_ratio
    return c1, c2


def theodorsen_jones_scherer(k, aspect_ratio: float):
    """F'(k) and G'(k)/k (Eqs. 7-8). G'/k is regular as k -> 0 (gliding)."""
    c1, c2 = jones_scherer_coefficients(aspect_ratio)
    denominator = k * k + c2 * c2
    f_prime = 1.0 - c1 * k * k / denominator
    g_prime_over_k = -c1 * c2 / denominator
    return f_prime, g_prime_over_k


def downwash_ratio(alpha0: float, mean_pitch: float, aspect_ratio: float) -> float:
    """w0/U, the mean downwash of Kuethe and Chow (Eq. 15)."""
    return 2.0 * (alpha0 + mean_pitch) / (2.0 + aspect_ratio)


def skin_friction_coefficient(reynolds):
    """Hoerner's Cdf = 0.89/(log10 Re)^2.58 (Eq. 36)."""
    return 0.89 / np.log10(reynolds) ** 2.58


def kurdi_power(power, alpha_e: float, beta_e: float):
    """Kurdi et al.'s treatment of negative mechanical power: a share alpha_e
    is stored elastically and returned, a share beta_e of the rest costs
    dissipation."""
    negative_factor = -alpha_e + beta_e * (1.0 - alpha_e)
    return np.where(power >= 0.0, power, negative_factor * np.abs(power))


@dataclass(frozen=True)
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


@dataclass(frozen=True)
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
    strips: StripLoads


@dataclass(frozen=True)
class CycleResult:
    """Means over one flap period and the time histories behind them.

    Time histories (shape (n_time_steps,)): ``time``, ``flap_angle``,
    ``lift_t``, ``thrust_t``, ``power_aero_t``, ``power_mech_t``,
    ``stall_fraction_t``. ``strips`` holds (n_time_steps, n_strips) arrays of
    one half-wing.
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
    strips: StripLoads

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


class StripModel:
    """The MST model of one aircraft: its wing, airfoil, air and mass.

    Everything that depends on the geometry alone is computed once here, so
    that an evaluation does only the work that depends on the motion.
    """

    def __init__(self, wing: Wing, params: AeroParameters, weight_kg: float = 0.040):
        if params.variant not in VARIANTS:
            raise ValueError(f"variant: got {params.variant!r}, expected one of "
                             + ", ".join(VARIANTS))
        self.wing = wing
        self.params = params
        self.weight_n = weight_kg * 9.80665
        y, c, dy = wing.y, wing.chord, wing.width
        ar = wing.aspect_ratio
        self._y = y
        self._neg_y = -y
        self._c = c
        self._c_dy = c * dy
        self._jones_factor = ar / (2.0 + ar)  # AR/(2+AR) of Eqs. 6 and 14
        # Apparent mass rho*pi*c^2/4*dy (Eq. 28) and the apparent-mass moment
        # coefficients of Eq. 40, per unit of thetadot*U and of thetaddot.
        rho = params.density
        self._apparent_mass = rho * np.pi * c**2 / 4.0 * dy
        self._moment_rate = rho * np.pi * c**3 / 16.0 * dy
        self._moment_accel = rho * np.pi * c**4 / 128.0 * dy
        # Inertia (Eqs. 46-47) of both wings: Ix, and the P_theta integral
        # 2*sum(m_a*c^3/12*y^2*dy), y^2 because thetadot = twdot*y.
        m_a = params.wing_areal_density
        self._inertia_flap = 2.0 * m_a * np.sum(c * y**2) * dy
        self._inertia_twist = 2.0 * m_a * np.sum(c**3 / 12.0 * y**2) * dy
        self._seed = params.variant == "seed"

    # -- the strips at any set of instants ----------------------------------

    def strip_loads(self, flap_angle, flap_rate, flap_accel, twist_rate,
                    twist_rate_dot, twist_rate_ddot, airspeed: float,
                    body_pitch: float, frequency_hz: float) -> StripLoads:
        """Loads on the strips of one half-wing.

        Kinematic inputs are scalars or arrays of shape (n, 1) (n instants);
        the results have shape (n_strips,) or (n, n_strips). Airspeed, body
        pitch and frequency are scalars.
        """
        p = self.params
        U = airspeed
        y, c = self._y, self._c
        theta_bar = body_pitch + p.wing_pitch  # mean pitch (Eq. 2)

        # Kinematics of each strip (Eqs. 1-3), exact for a rigid wing rotating
        # about its root: hdot is the downward velocity normal to the wing.
        hdot = self._neg_y * flap_rate
        hddot = self._neg_y * flap_accel
        dtheta = twist_rate * y
        thetadot = twist_rate_dot * y
        thetaddot = twist_rate_ddot * y
        # theta - theta_a = theta_w + dtheta; theta itself by the sum formula,
        # so only one sin/cos pair is taken over the (time, strip) grid.
        pitch_rel = p.wing_pitch + dtheta
        cos_rel, sin_rel = np.cos(pitch_rel), np.sin(pitch_rel)
        cos_a, sin_a = np.cos(body_pitch), np.sin(body_pitch)
        cos_theta = cos_a * cos_rel - sin_a * sin_rel
        sin_theta = sin_a * cos_rel + cos_a * sin_rel
        plunge_normal = hdot * cos_rel      # hdot*cos(theta - theta_a)
        plunge_chordwise = hdot * sin_rel   # hdot*sin(theta - theta_a)

        # Relative angle of attack at 3/4 chord and its rate (Eq. 4).
        alpha = (plunge_normal + 0.75 * c * thetadot) / U + dtheta
        alphadot = ((hddot * cos_rel - plunge_chordwise * thetadot
                     + 0.75 * c * thetaddot) / U + thetadot)

        # Finite-wing unsteady correction (Eqs. 6-15).
        k = TWO_PI * frequency_hz * c / (2.0 * U)  # Eq. 9, local chord
        f_prime, g_over_k = theodorsen_jones_scherer(k, self.wing.aspect_ratio)
        w0_over_u = downwash_ratio(p.alpha0, theta_bar, self.wing.aspect_ratio)
        alpha_eff = (self._jones_factor
                     * (f_prime * alpha + (c / (2.0 * U)) * g_over_k * alphadot)
                     - w0_over_u)  # alpha' (Eq. 14)

        # Velocities at mid and quarter chord (Eqs. 17-22) and the flow angle
        # tau at the quarter chord (Eq. 16, with w0 a velocity: U*w0/U).
        half_c_thetadot = 0.5 * c * thetadot
        vel_x = U * cos_theta - plunge_chordwise
        vel_n = U * sin_theta + plunge_normal + half_c_thetadot
        vel_n_quarter = vel_n - 0.5 * half_c_thetadot - U * w0_over_u
        v_mid = np.hypot(vel_x, vel_n)                                # V-hat
        v_quarter = np.hypot(vel_x, U * (alpha_eff + theta_bar) - half_c_thetadot)
        flow_angle = np.arctan2(vel_n_quarter, vel_x)                 # tau
        r = np.hypot(vel_n_quarter, vel_x)
        cos_tau, sin_tau = vel_x / r, vel_n_quarter / r

        # Attached or separated (Eqs. 23-24); the DeLaurier 1993 variant tests
        # alpha' + theta_bar instead of tau.
        pitch_rate_term = 0.75 * c * thetadot / U
        if self._seed:
            stall_test = flow_angle - pitch_rate_term
        else:
            stall_test = alpha_eff + theta_bar - pitch_rate_term
        if p.xi > 0.0:
            delay = p.xi * np.sqrt(np.abs(c * alphadot / (2.0 * U)))
            attached = ((stall_test >= p.alpha_stall_min - delay)
                        & (stall_test <= p.alpha_stall_max + delay))
        else:
            attached = ((stall_test >= p.alpha_stall_min)
                        & (stall_test <= p.alpha_stall_max))

        # Attached-flow forces (Eqs. 26-29, 33-36).
        q = 0.5 * p.density * U * v_quarter * self._c_dy  # rho*U*V/2*c*dy
        alpha_total = alpha_eff + theta_bar
        normal_coefficient = TWO_PI * (alpha_total + p.alpha0)  # Cn (Eq. 27)
        normal_acceleration = U * alphadot - 0.25 * c * thetaddot  # Vn-dot (Eq. 29)
        normal_apparent_mass = self._apparent_mass * normal_acceleration  # Eq. 28
        suction_angle = alpha_total - 0.25 * c * thetadot / U
        if self._seed:
            normal_circulatory = q * normal_coefficient * cos_tau  # Eq. 26
            leading_edge_suction = p.eta_s * TWO_PI * suction_angle * sin_tau * q  # Eq. 33
            camber_drag = -TWO_PI * p.alpha0 * alpha_total * cos_tau * q  # Eq. 34
        else:
            normal_circulatory = q * normal_coefficient
            leading_edge_suction = p.eta_s * TWO_PI * suction_angle**2 * q
            camber_drag = -TWO_PI * p.alpha0 * alpha_total * q
        chordwise = leading_edge_suction - camber_drag  # Eq. 32, before friction
        if p.skin_friction:
            cdf = skin_friction_coefficient(p.density * U * c / p.viscosity)
            chordwise = chordwise - 0.5 * p.density * vel_x**2 * cdf * self._c_dy  # Eq. 35

        # Separated flow: a bluff plate (Eqs. 30-31; the paper's rho*Vndot/2 is
        # a misprint of rho*Vhat*Vn/2), no chordwise force.
        normal_separated = (p.cd_cf * 0.5 * p.density * v_mid * vel_n * self._c_dy
                            + 0.5 * normal_apparent_mass)
        normal_attached = normal_circulatory + normal_apparent_mass
        normal = np.where(attached, normal_attached, normal_separated)  # Eq. 25
        chordwise = np.where(attached, chordwise, 0.0)

        # Lift and thrust (Eqs. 37-38); the dihedral gamma is the flap angle.
        lift = (normal * cos_theta + chordwise * sin_theta) * np.cos(flap_angle)
        thrust = chordwise * cos_theta - normal * sin_theta

        # Aerodynamic input power (Eqs. 39-41).
        quarter_c_thetadot = 0.25 * c * thetadot
        moment_ac = p.cmac * q * c
        moment_apparent = -(self._moment_rate * thetadot * U
                            + self._moment_accel * thetaddot)  # Eq. 40
        power_attached = (chordwise * plunge_chordwise
                          + normal * (plunge_normal + quarter_c_thetadot)
                          + normal_apparent_mass * quarter_c_thetadot
                          - (moment_ac + moment_apparent) * thetadot)
        power_separated = normal * (plunge_normal + half_c_thetadot)
        power = np.where(attached, power_attached, power_separated)

        return StripLoads(alpha=alpha, alpha_eff=alpha_eff, flow_angle=flow_angle,
                          attached=attached, normal_coefficient=normal_coefficient,
                          normal_circulatory=normal_circulatory,
                          normal_apparent_mass=normal_apparent_mass, normal=normal,
                          chordwise=chordwise, lift=lift, thrust=thrust, power=power)

    def inertial_power(self, flap_rate, flap_accel, twist_rate_dot, twist_rate_ddot):
        """P_beta + P_theta of both wings (Eqs. 43-45)."""
        return (self._inertia_flap * flap_rate * flap_accel
                + self._inertia_twist * twist_rate_dot * twist_rate_ddot)

    # -- public entry points ------------------------------------------------

    def instant(self, state: KinematicState) -> InstantResult:
        """Forces, power and flow state of both wings at one instant."""
        if not state.airspeed > 0.0:
            raise ValueError(f"airspeed must be > 0 m/s, got {state.airspeed!r}")
        strips = self.strip_loads(state.flap_angle, state.flap_rate, state.flap_accel,
                                  state.twist_rate, state.twist_rate_dot,
                                  state.twist_rate_ddot, state.airspeed,
                                  state.body_pitch, state.frequency_hz)
        power_aero = 2.0 * float(np.sum(strips.power))
        power_inertial = float(self.inertial_power(state.flap_rate, state.flap_accel,
                                                   state.twist_rate_dot,
                                                   state.twist_rate_ddot))
        p = self.params
        power_mech = float(kurdi_power(power_aero + power_inertial, p.alpha_e, p.beta_e))
        return InstantResult(
            lift=2.0 * float(np.sum(strips.lift)),
            thrust=2.0 * float(np.sum(strips.thrust)),
            power_aero=power_aero,
            power_inertial=power_inertial,
            power_mech=power_mech,
            stall_fraction=1.0 - float(np.count_nonzero(strips.attached)) / strips.attached.size,
            strips=strips,
        )

    def cycle(self, kinematics: CycleKinematics, n_time_steps: int = 100) -> CycleResult:
        """Means over one flap period of the prescribed kinematics, from
        ``n_time_steps`` uniform steps (end point excluded)."""
        U = kinematics.airspeed
        if not U > 0.0:
            raise ValueError(f"airspeed must be > 0 m/s, got {U!r}")
        t, beta, betadot, betaddot, tw, twdot, twddot = kinematics.states(n_time_steps)
        col = (slice(None), None)
        strips = self.strip_loads(beta[col], betadot[col], betaddot[col], tw[col],
                                  twdot[col], twddot[col], U, kinematics.body_pitch,
                                  kinematics.frequency_hz)
        lift_t = 2.0 * strips.lift.sum(axis=1)
        thrust_t = 2.0 * strips.thrust.sum(axis=1)
        power_aero_t = 2.0 * strips.power.sum(axis=1)
        power_inertial_t = self.inertial_power(betadot, betaddot, twdot, twddot)
        p = self.params
        power_mech_t = kurdi_power(power_aero_t + power_inertial_t, p.alpha_e, p.beta_e)
        stall_t = 1.0 - strips.attached.mean(axis=1)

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
            strips=strips,
        )
