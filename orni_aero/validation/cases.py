"""``orni-aero validate``: how far the model is from measurement, from a
higher-fidelity method and from exact theory, case by case, each against a
tolerance set from what the model does today (the model is the paper's; no
case is fitted), so that a regression fails.

* ``yeo2011``: the measured rigid flapping wing (:mod:`.yeo2011`), both
  variants; lift over the cycle and the normal force per span at two stations.
* ``uvlm``: PteraSoftware's unsteady vortex lattice method on the paper's
  wing, inviscid (stored results, ``data/uvlm_reference.json``, made by
  ``tools/uvlm_reference.py``): mean lift and thrust, the model with skin
  friction off and stall on and off.
* ``exact``: the steady wing's closed form and the 2-D plunging limit against
  Garrick's thrust with the exact Theodorsen function.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from orni_aero.aero.build import kinematics_from_config, model_from_config
from orni_aero.aero.model import VARIANTS, AeroParameters, CycleKinematics, StripModel
from orni_aero.aero.wing import make_wing
from orni_aero.config import load_config
from orni_aero.validation import yeo2011


@dataclass
class Check:
    """One number of a case against its tolerance."""

    case: str
    quantity: str
    value: float
    limit: float
    reference: str = ""  # what the value is compared with, for the table

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.value) and abs(self.value) <= self.limit)


# --- measured ------------------------------------------------------------------------

#: Tolerances of the measured case [N], [N/m]: today's errors (seed variant:
#: MAE 0.019 N, RMS 0.022 N; delaurier1993 the same to 1 mN) with a margin.
YEO_LIFT_MAE = 0.025
YEO_LIFT_RMS = 0.030
YEO_PEAK_PHASE = 0.06  # of a cycle
YEO_STATION_RMS = {"inner": 0.08, "middle": 0.12}


def yeo_case() -> tuple[list[Check], dict]:
    measured = yeo2011.measured()
    checks, curves = [], {"measured": measured, "model": {}}
    for variant in VARIANTS:
        model = yeo2011.modelled(variant)
        curves["model"][variant] = model
        m = yeo2011.lift_metrics(measured.phase, measured.lift, model.phase, model.lift)
        case = f"yeo2011 {variant}"
        checks += [
            Check(case, "lift mean absolute error [N]", m["mean_absolute_error_n"],
                  YEO_LIFT_MAE, f"UVLM {yeo2011.UVLM_MEAN_ABSOLUTE_ERROR:g} N"),
            Check(case, "lift RMS error [N]", m["rms_error_n"], YEO_LIFT_RMS,
                  f"measured RMS {m['measured_rms_n']:.3f} N"),
            Check(case, "lift peak phase error [t/T]",
                  m["model_peak_phase"] - m["measured_peak_phase"], YEO_PEAK_PHASE,
                  f"measured peak at t/T = {m['measured_peak_phase']:.2f}"),
        ]
        for station, limit in YEO_STATION_RMS.items():
            model_station = np.interp(measured.phase, model.phase,
                                      model.normal_per_span[station], period=1.0)
            error = model_station - measured.normal_per_span[station]
            rms = float(np.sqrt(np.mean(error**2)))
            measured_rms = float(np.sqrt(np.mean(measured.normal_per_span[station] ** 2)))
            checks.append(Check(case, f"{station} station normal force RMS error [N/m]", rms,
                                limit, f"measured RMS {measured_rms:.3f} N/m"))
        curves[variant] = m
    return checks, curves


# --- higher fidelity ----------------------------------------------------------------

#: Tolerances of the UVLM comparison, per case: the difference of mean lift
#: and thrust as a share of the dynamic force 0.5*rho*U^2*S (0.754 N), today's
#: largest over both variants and stall on and off (in brackets) with a margin.
UVLM_FORCE_SHARE = {
    "steady_alpha4": 0.03,  # (0.020: the lift slope 2 pi AR/(AR + 2), Eqs. 14-15)
    "flap30_4hz": 0.04,  # (0.026: seed variant, stall off: thrust +49 %)
    "flap10_2hz": 0.002,  # (0.0008)
    "flap30_4hz_twist75": 0.006,  # (0.0038)
    "flap30_4hz_twist165": 0.016,  # (0.0106: delaurier1993)
}


def uvlm_reference() -> dict:
    text = resources.files("orni_aero.validation").joinpath(
        "data", "uvlm_reference.json").read_text()
    return json.loads(text)


def uvlm_model_point(case: dict, stall: bool, variant: str) -> dict:
    """The model at a UVLM case: the paper's wing, flat plate (alpha0 = 0,
    no moment), no skin friction, static stall on or off."""
    overrides = [
        f"model.variant={variant}", "airfoil.skin_friction=false", "airfoil.alpha0_deg=0",
        "airfoil.cmac=0", f"kinematics.airspeed_m_s={case['airspeed_m_s']}",
        f"kinematics.frequency_hz={case['frequency_hz']}",
        f"kinematics.flap_amplitude_deg={case['flap_amplitude_deg']}",
        f"kinematics.twist_rate_deg_per_m={case['twist_rate_deg_per_m']}",
        f"kinematics.twist_phase_deg={case['twist_phase_deg']}",
        f"kinematics.body_pitch_deg={case['alpha_deg']}", "kinematics.wing_pitch_deg=0"]
    if not stall:  # stall angles at the edge of their range: never reached
        overrides += ["airfoil.alpha_stall_max_deg=89.9", "airfoil.alpha_stall_min_deg=-89.9"]
    cfg = load_config(overrides=overrides)
    model = model_from_config(cfg)
    result = model.cycle(kinematics_from_config(cfg), cfg.model.n_time_steps)
    q_s = 0.5 * cfg.air.density_kg_m3 * cfg.kinematics.airspeed_m_s**2 * model.wing.area
    return {"lift_n": result.lift, "thrust_n": result.thrust, "dynamic_force_n": q_s}


def uvlm_case() -> tuple[list[Check], dict]:
    reference = uvlm_reference()
    checks, table = [], {}
    for name, case in reference["cases"].items():
        for stall in (True, False):
            for variant in VARIANTS:
                model = uvlm_model_point(case, stall, variant)
                label = f"uvlm {name} {variant} stall {'on' if stall else 'off'}"
                table[name, variant, stall] = {"model": model, "uvlm": case}
                for force in ("lift_n", "thrust_n"):
                    share = (model[force] - case[force]) / model["dynamic_force_n"]
                    checks.append(Check(label, f"{force[:-2]} difference / (q S)", share,
                                        UVLM_FORCE_SHARE[name],
                                        f"UVLM {case[force]:.4f} N, model {model[force]:.4f} N"))
    return checks, table


# --- exact limits --------------------------------------------------------------------


def theodorsen(k: float) -> complex:
    from scipy.special import hankel2

    h1, h0 = hankel2(1, k), hankel2(0, k)
    return h1 / (h1 + 1j * h0)


#: The single-pole Jones-Scherer fit of C(k) against the exact Theodorsen
#: function (docs/model.md): Re C within 7 %, |C|^2 within 15 %.
GARRICK_TOLERANCE = {"seed": 0.07, "delaurier1993": 0.15}


def exact_case() -> list[Check]:
    checks = []
    cfg = load_config(overrides=["kinematics.flap_amplitude_deg=0",
                                 "kinematics.twist_rate_deg_per_m=0"])
    model = model_from_config(cfg)
    result = model.cycle(kinematics_from_config(cfg), 8, with_strips=True)
    ar = model.wing.aspect_ratio
    angle = math.radians(cfg.airfoil.alpha0_deg + cfg.kinematics.body_pitch_deg
                         + cfg.kinematics.wing_pitch_deg)
    # Attached steady flow: dN = 0.5*rho*U*V*c*dy * 2*pi*AR/(AR+2)*(alpha0+theta).
    cn = 2 * math.pi * ar / (ar + 2) * angle
    checks.append(Check("exact steady wing", "normal coefficient, relative error",
                        float(np.max(np.abs(result.strips.normal_coefficient / cn - 1))), 1e-9,
                        f"2 pi AR/(AR+2) (alpha0 + theta) = {cn:.4f}"))
    checks.append(Check("exact steady wing", "stalled share", result.stall_fraction, 0.0))
    for variant in VARIANTS:
        for k in (0.1, 0.5, 1.0):
            chord, airspeed = 0.1, 10.0
            span = 2e7 * chord
            plunge = make_wing(span, chord, "rectangular", 4)
            params = AeroParameters(alpha0=0.0, eta_s=1.0, skin_friction=False,
                                    variant=variant)
            omega = 2 * k * airspeed / chord
            kin = CycleKinematics(frequency_hz=omega / (2 * math.pi), airspeed=airspeed,
                                  flap_amplitude=1e-4 * chord / (span / 2),
                                  twist_amplitude=0.0, body_pitch=0.0, twist_phase=0.0)
            model = StripModel(plunge, params)
            cycle = model.cycle(kin, 64, with_strips=True)
            h0 = plunge.y * kin.flap_amplitude
            q0 = 0.5 * params.density * airspeed**2 * plunge.chord * plunge.width
            c = theodorsen(k)
            transfer = abs(c) ** 2 if variant == "delaurier1993" else c.real
            expected = math.pi * (omega * h0 / airspeed) ** 2 * transfer * q0
            error = float(np.max(np.abs(cycle.strips.thrust.mean(axis=0) / expected - 1)))
            checks.append(Check(f"exact garrick {variant}", f"2-D thrust at k = {k:g}, "
                                "relative error", error, GARRICK_TOLERANCE[variant],
                                "Garrick with Theodorsen's C(k)"))
    return checks


CASES = ("exact", "yeo2011", "uvlm")


def run_cases() -> tuple[list[Check], dict]:
    checks, details = exact_case(), {}
    yeo_checks, details["yeo2011"] = yeo_case()
    uvlm_checks, details["uvlm"] = uvlm_case()
    details["uvlm_reference"] = uvlm_reference()
    return checks + yeo_checks + uvlm_checks, details
