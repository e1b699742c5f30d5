# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The aircraft a configuration describes: from its edge units (degrees,
kilograms) to the model's SI objects (radians, newtons): the wing, the
airfoil and air parameters, the weight, the cycle kinematics, the stroke,
the flap source's calibration.

The one place a configuration meets the model: ``config`` knows nothing of
``aero/`` and ``aero/`` nothing of ``config``. The rule that needs the
built wing (a strip's Reynolds number) is checked here, whenever a model
is built, with the configuration's own error.
"""

from __future__ import annotations

import math

import numpy as np

from orni_aero.aero.frames import body_force
from orni_aero.aero.model import (
    STANDARD_GRAVITY,
    AeroParameters,
    CycleKinematics,
    CycleResult,
    StripModel,
)
from orni_aero.aero.wing import Wing, make_wing
from orni_aero.config import Config, ConfigError, harmonic_triples

#: The smallest Reynolds number of a strip, rho*U*c/mu: Hoerner's friction
#: law (Eq. 36), 0.89/(log10 Re)^2.58, grows without bound as Re falls to 1.
MIN_REYNOLDS = 100.0


def wing_from_config(cfg: Config) -> Wing:
    w = cfg.wing
    return make_wing(w.span_m, w.root_chord_m, w.planform, w.n_strips,
                     w.taper_ratio, w.chord_table_m)


def weight_n(cfg: Config) -> float:
    """The weight lift must carry, m*g [N]."""
    return cfg.mass.weight_kg * STANDARD_GRAVITY


def axis_incidence(cfg: Config) -> float:
    """theta_a, the flapping axis's angle to the flight path [rad]
    (kinematics.body_pitch_deg)."""
    return math.radians(cfg.kinematics.body_pitch_deg)


def check_reynolds_number(cfg: Config, wing: Wing, density: float | None = None) -> None:
    """The smallest strip's Reynolds number at the configured airspeed, air
    (or ``density``) and wing (Eq. 36 needs it well above 1)."""
    airspeed = cfg.kinematics.airspeed_m_s
    density = cfg.air.density_kg_m3 if density is None else density
    reynolds = density * airspeed * float(np.min(wing.chord)) / cfg.air.viscosity_pa_s
    if not reynolds >= MIN_REYNOLDS:
        raise ConfigError(
            f"kinematics.airspeed_m_s: got {airspeed!r}, with this wing and air the "
            f"smallest strip's Reynolds number rho*U*c/mu is {reynolds:.3g}; expected at "
            f"least {MIN_REYNOLDS:g} (Eq. 36): a faster airspeed, a larger chord or fewer "
            "strips")


def parameters_from_config(cfg: Config, density: float | None = None) -> AeroParameters:
    """The airfoil, air and power parameters; ``density`` [kg/m^3] instead of
    air.density_kg_m3 (the estimator's density from air data)."""
    a = cfg.airfoil
    return AeroParameters(
        alpha0=np.radians(a.alpha0_deg),
        eta_s=a.eta_s,
        cmac=a.cmac,
        alpha_stall_max=np.radians(a.alpha_stall_max_deg),
        alpha_stall_min=np.radians(a.alpha_stall_min_deg),
        xi=a.xi,
        cd_cf=a.cd_cf,
        skin_friction=a.skin_friction,
        density=cfg.air.density_kg_m3 if density is None else density,
        viscosity=cfg.air.viscosity_pa_s,
        wing_pitch=np.radians(cfg.kinematics.wing_pitch_deg),
        wing_areal_density=cfg.mass.wing_areal_density_kg_m2,
        alpha_e=cfg.power.alpha_e,
        beta_e=cfg.power.beta_e,
        variant=cfg.model.variant,
        lift_factor=cfg.model.lift_factor,
    )


def model_from_config(cfg: Config, density: float | None = None) -> StripModel:
    """The model of the configured aircraft (at ``density`` instead of the
    configured air's, if given: no schema check per density step). Raises
    ConfigError when a strip's Reynolds number is too small."""
    wing = wing_from_config(cfg)
    check_reynolds_number(cfg, wing, density)
    return StripModel(wing, parameters_from_config(cfg, density), weight_n=weight_n(cfg))


def stroke_from_config(cfg: Config) -> dict:
    """The stroke beyond its fundamental, in the model's units: the mean flap
    angle and the harmonics (k, h_k, p_k [rad]), as keyword arguments of
    :func:`kinematics_from_values`."""
    k = cfg.kinematics
    harmonics = tuple((order, h, math.radians(p))
                      for order, h, p in harmonic_triples(k.flap_harmonics))
    return {"flap_mean": math.radians(k.flap_mean_deg), "flap_harmonics": harmonics}


def kinematics_from_values(k, flap_mean: float = 0.0, flap_harmonics=()) -> CycleKinematics:
    """The six kinematics keys, in edge units (a ``kinematics`` section or a
    dict with its key names), as the model's SI kinematics, with the stroke's
    mean [rad] and harmonics (see :func:`stroke_from_config`)."""
    return CycleKinematics(
        frequency_hz=k["frequency_hz"],
        airspeed=k["airspeed_m_s"],
        flap_amplitude=math.radians(k["flap_amplitude_deg"]),
        twist_gradient_amplitude=math.radians(k["twist_rate_deg_per_m"]),
        axis_incidence=math.radians(k["body_pitch_deg"]),  # theta_a
        twist_phase=math.radians(k["twist_phase_deg"]),
        flap_mean=flap_mean,
        flap_harmonics=tuple(flap_harmonics),
    )


def kinematics_from_config(cfg: Config) -> CycleKinematics:
    return kinematics_from_values(cfg.kinematics, **stroke_from_config(cfg))


def evaluate_config(cfg: Config) -> CycleResult:
    """The cycle results of a configuration: the Python form of
    ``orni-aero evaluate``."""
    return model_from_config(cfg).cycle(kinematics_from_config(cfg),
                                        cfg.model.n_time_steps)


# --- the aircraft beyond the wings: body drag, and the wings' thrust against it ---


def body_drag(cfg: Config, airspeed: float) -> float:
    """Drag of the body without wings, 0.5*rho*U^2*CdA [N]."""
    return 0.5 * cfg.air.density_kg_m3 * airspeed**2 * cfg.body.drag_area_m2


def body_axes(result: CycleResult, angle_of_attack: float) -> dict[str, float]:
    """The wings' cycle-mean force in body axes at theta_a (the summary's
    lift_n and thrust_n are wind axes): ``body_force_x_n``, ``body_force_z_n``."""
    x, z = body_force(result.thrust, result.lift, angle_of_attack)
    return {"body_force_x_n": x, "body_force_z_n": z}


def electrical_power(cfg: Config, shaft_power_w: float) -> float | None:
    """The battery's power for ``shaft_power_w`` where a drive is configured
    (drive.efficiency > 0): shaft / efficiency + idle [W]; else None."""
    return drive_power(cfg.drive.efficiency, cfg.drive.idle_power_w, shaft_power_w)


def drive_power(efficiency: float, idle_power_w: float, shaft_power_w: float) -> float | None:
    """:func:`electrical_power` of a drive's two numbers (the estimator keeps
    them, not the Config, for its per-sample path)."""
    if efficiency <= 0.0:
        return None
    return shaft_power_w / efficiency + idle_power_w


def with_electrical_power(cfg: Config, summary: dict) -> dict:
    """A cycle summary with ``power_electrical_w`` (of its mechanical power)
    where a drive is configured."""
    electrical = electrical_power(cfg, summary["power_mech_w"])
    return summary if electrical is None else summary | {"power_electrical_w": electrical}


def performance(cfg: Config, result: CycleResult, airspeed: float,
                angle_of_attack: float) -> dict[str, float]:
    """The cycle summary (wind axes), the wings' force in body axes at theta_a
    [rad], the body drag and thrust-to-drag ratio T/D, and the electrical
    power where a drive is configured."""
    out = with_electrical_power(cfg, result.summary()) | body_axes(result, angle_of_attack)
    drag = body_drag(cfg, airspeed)
    out["body_drag_n"] = drag
    out["thrust_to_drag"] = result.thrust / drag if drag > 0 else float("nan")
    return out
