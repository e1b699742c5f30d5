# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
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
* ``okamoto``: the paper's own case (its Fig. 3), a 2-D plate heaving and
  feathering (:mod:`.okamoto`): at a tenth of its amplitude against
  Theodorsen's lift and Garrick's thrust (:mod:`.theodorsen`), at its
  amplitude the paper's claims and PteraSoftware's UVLM on rectangular wings
  of aspect ratio 8 and 16 and their 2-D extrapolation.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from orni_aero.aero.model import AeroParameters, CycleKinematics, StripModel
from orni_aero.aero.wing import make_wing
from orni_aero.aircraft import kinematics_from_config, model_from_config
from orni_aero.config import load_config
from orni_aero.validation import okamoto, yeo2011
from orni_aero.validation import theodorsen as linear
from orni_aero.variants import VARIANTS


@dataclass
class Check:
    """One number of a case against its tolerance."""

    case: str
    quantity: str
    value: float
    limit: float
    reference: str = ""  # what the value is compared with, for the table
    #: None: |value| <= limit; else the value must lie in [low, limit].
    low: float | None = None

    @property
    def passed(self) -> bool:
        if not np.isfinite(self.value):
            return False
        if self.low is None:
            return bool(abs(self.value) <= self.limit)
        return bool(self.low <= self.value <= self.limit)

    @property
    def tolerance(self) -> str:
        """The tolerance as the table shows it."""
        if self.low is None:
            return f"{self.limit:.3g}"
        return f">= {self.low:.3g}" if math.isinf(self.limit) else \
            f"{self.low:.3g} to {self.limit:.3g}"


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
                                  twist_gradient_amplitude=0.0, axis_incidence=0.0, twist_phase=0.0)
            model = StripModel(plunge, params)
            cycle = model.cycle(kin, 64, with_strips=True)
            h0 = plunge.y * kin.flap_amplitude
            q0 = 0.5 * params.density * airspeed**2 * plunge.chord * plunge.width
            c = linear.theodorsen(k)
            transfer = c.real if VARIANTS[variant].linear_suction_law == "seed" else abs(c) ** 2
            expected = math.pi * (omega * h0 / airspeed) ** 2 * transfer * q0
            error = float(np.max(np.abs(cycle.strips.thrust.mean(axis=0) / expected - 1)))
            checks.append(Check(f"exact garrick {variant}", f"2-D thrust at k = {k:g}, "
                                "relative error", error, VARIANTS[variant].garrick_tolerance,
                                "Garrick with Theodorsen's C(k)"))
    return checks


# --- the paper's own case -------------------------------------------------------------

#: The linear-theory comparison: a tenth of the case's amplitudes, at its
#: reduced frequency and two more, friction off and full suction (eta_s = 1:
#: the limit Garrick's theory is).
OKAMOTO_LINEAR_SCALE = 0.1
OKAMOTO_LINEAR_FREQUENCIES = (0.1, 0.32, 1.0)
#: Against the exact Theodorsen function, the tolerances of the plunging
#: case (the variant's garrick_tolerance): the Jones-Scherer C'(k) is all that differs.
#: C_L: the RMS difference over the cycle on the theory's amplitude (today
#: 0.031-0.056); mean C_T: relative to Garrick's thrust with each variant's
#: suction law (today seed 0.046-0.060, delaurier1993 0.060-0.080).
OKAMOTO_LIFT_TOLERANCE = 0.07
#: With the model's own C'(k) in the theory, the two agree but for the
#: amplitude's second-order terms (today under 0.003 and 0.005).
OKAMOTO_EXACT_LIFT, OKAMOTO_EXACT_THRUST = 0.005, 0.01
#: The seed variant's Eq. 33 (sin(tau) of the instantaneous flow) against
#: Garrick's suction: where the model is worse, a regression check (today
#: +7.5 %, +21 %, +62 % at the three frequencies).
OKAMOTO_SEED_GARRICK = {0.1: 0.10, 0.32: 0.26, 1.0: 0.75}
#: The paper's claim of C_L's phase timing: the phase of the fundamental of
#: C_L within 0.06 of a cycle of Theodorsen's (as the measured case's peak:
#: YEO_PEAK_PHASE) [deg]; today -8.1 deg seed, -3.6 deg delaurier1993.
OKAMOTO_PHASE_TOLERANCE_DEG = 360 * YEO_PEAK_PHASE
#: The stalled share of the cycle as the paper ran it, and the tolerances
#: against the UVLM's 2-D extrapolation (aspect ratio 8 and 16, linear in
#: 1/AR), the model inviscid as the UVLM is: per variant, in its record
#: (orni_aero/variants.py).
OKAMOTO_POINTS = 360
#: The UVLM runs compared in the report (the others are its convergence record).
OKAMOTO_UVLM_RUNS = ("ar8", "ar16", "2-D")


def fundamental(values: np.ndarray, phase: np.ndarray) -> tuple[float, float]:
    """Amplitude and phase [deg] of the first harmonic of a periodic history
    at uniform phases: its sin(wt + phase) form's phase, as the peak's timing
    (a stalled, clipped peak has no single argmax)."""
    coefficient = 2 * np.mean(values * np.exp(-1j * phase))
    return float(abs(coefficient)), float(np.degrees(np.angle(coefficient * 1j)))


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a * a)))


def okamoto_linear_checks() -> list[Check]:
    """A tenth of the amplitude: Theodorsen and Garrick, exact and with C'."""
    checks = []
    for variant in VARIANTS:
        model = okamoto.section_model(variant, friction=False, eta_s=1.0)
        law = VARIANTS[variant].linear_suction_law
        case = f"okamoto linear {variant}"
        for k in OKAMOTO_LINEAR_FREQUENCIES:
            motion = okamoto.motion(OKAMOTO_LINEAR_SCALE, k)
            cycle = okamoto.section_cycle(model, motion, OKAMOTO_POINTS)
            for c_of_k, label in ((linear.theodorsen(k), "Theodorsen's C(k)"),
                                  (linear.jones_scherer_2d(k), "the model's C'(k)")):
                exact = label.startswith("Theodorsen")
                _, lift, _, thrust = linear.cycle_coefficients(motion, c_of_k, OKAMOTO_POINTS,
                                                               law)
                lift_error = _rms(cycle.lift_coefficient - lift) / float(np.max(np.abs(lift)))
                thrust_error = cycle.mean_thrust_coefficient / thrust - 1
                checks += [
                    Check(case, f"C_L at k = {k:g}, RMS difference / amplitude, {label}",
                          lift_error, OKAMOTO_LIFT_TOLERANCE if exact else OKAMOTO_EXACT_LIFT,
                          "Theodorsen's lift"),
                    Check(case, f"mean C_T at k = {k:g}, relative difference, {label}",
                          thrust_error, VARIANTS[variant].garrick_tolerance if exact
                          else OKAMOTO_EXACT_THRUST,
                          f"Garrick, {law} suction law: C_T = {thrust:.3g}")]
            if law != "garrick":
                _, _, _, garrick = linear.cycle_coefficients(motion, linear.theodorsen(k),
                                                             OKAMOTO_POINTS, "garrick")
                checks.append(Check(case, f"mean C_T at k = {k:g} against Garrick's suction "
                                    "(where the model is worse)",
                                    cycle.mean_thrust_coefficient / garrick - 1,
                                    OKAMOTO_SEED_GARRICK[k], f"Garrick C_T = {garrick:.3g}"))
    return checks


def okamoto_uvlm() -> dict:
    """The stored UVLM runs on uniform phases, and their 2-D extrapolation
    linear in 1/AR from aspect ratios 8 and 16."""
    phase = 2 * math.pi * np.arange(OKAMOTO_POINTS) / OKAMOTO_POINTS
    runs = {}
    for name, run in uvlm_reference()["okamoto"]["runs"].items():
        order = np.argsort(run["phase_rad"])
        at = np.asarray(run["phase_rad"])[order]
        runs[name] = {quantity: np.interp(phase, at, np.asarray(run[quantity])[order],
                                          period=2 * math.pi)
                      for quantity in ("lift_coefficient", "thrust_coefficient")}
    runs["2-D"] = {quantity: 2 * runs["ar16"][quantity] - runs["ar8"][quantity]
                   for quantity in runs["ar8"]}
    return {"phase": phase, "runs": runs}


def okamoto_compare(cycle, run: dict) -> dict[str, float]:
    """The model's section against one UVLM history (same phases)."""
    amplitude, phase = fundamental(cycle.lift_coefficient, cycle.phase)
    uvlm_amplitude, uvlm_phase = fundamental(run["lift_coefficient"], cycle.phase)
    return {"mean C_T difference": cycle.mean_thrust_coefficient
            - float(np.mean(run["thrust_coefficient"])),
            "C_L amplitude ratio - 1": amplitude / uvlm_amplitude - 1,
            "C_L phase difference [deg]": (phase - uvlm_phase + 180) % 360 - 180,
            "C_L RMS difference": _rms(cycle.lift_coefficient - run["lift_coefficient"]),
            "C_T RMS difference": _rms(cycle.thrust_coefficient - run["thrust_coefficient"])}


def okamoto_case() -> tuple[list[Check], dict]:
    """The paper's case: the linear limit, the paper's claims, the UVLM."""
    checks = okamoto_linear_checks()
    motion = okamoto.motion()
    k = okamoto.REDUCED_FREQUENCY
    phase, theory_lift, theory_thrust, theory_mean = linear.cycle_coefficients(
        motion, linear.theodorsen(k), OKAMOTO_POINTS)
    _, theory_phase = fundamental(theory_lift, phase)
    uvlm = okamoto_uvlm()
    details = {"theory": {"lift_coefficient": theory_lift, "thrust_coefficient": theory_thrust,
                          "mean_thrust_coefficient": theory_mean},
               "phase": phase, "uvlm": uvlm, "model": {}, "inviscid": {}, "uvlm_table": {}}
    for variant in VARIANTS:
        paper = okamoto.section_cycle(okamoto.section_model(variant), motion, OKAMOTO_POINTS)
        inviscid = okamoto.section_cycle(okamoto.section_model(variant, friction=False),
                                         motion, OKAMOTO_POINTS)
        details["model"][variant], details["inviscid"][variant] = paper, inviscid
        case = f"okamoto paper {variant}"
        _, model_phase = fundamental(paper.lift_coefficient, paper.phase)
        low, high = VARIANTS[variant].okamoto_stalled_share
        checks += [
            Check(case, "mean C_T (the paper: positive)", paper.mean_thrust_coefficient,
                  math.inf, f"Garrick {theory_mean:.3f} (inviscid, linear)", low=0.0),
            Check(case, "C_L fundamental's phase - Theodorsen's [deg]",
                  (model_phase - theory_phase + 180) % 360 - 180,
                  OKAMOTO_PHASE_TOLERANCE_DEG, f"Theodorsen {theory_phase:.1f} deg"),
            Check(case, "stalled share of the cycle", float(np.mean(~paper.attached)), high,
                  "dynamic stall, the paper's 'fluctuations'", low=low)]
        for name in OKAMOTO_UVLM_RUNS:
            details["uvlm_table"][variant, name] = okamoto_compare(inviscid,
                                                                   uvlm["runs"][name])
        for quantity, value in details["uvlm_table"][variant, "2-D"].items():
            checks.append(Check(f"okamoto uvlm {variant}", f"{quantity}, against the UVLM's "
                                "2-D extrapolation", value,
                                VARIANTS[variant].okamoto_uvlm_tolerance[quantity],
                                "UVLM mean C_T "
                                f"{float(np.mean(uvlm['runs']['2-D']['thrust_coefficient'])):.3f}"))
    return checks, details


CASES = ("exact", "yeo2011", "uvlm", "okamoto")


def run_cases() -> tuple[list[Check], dict]:
    checks, details = exact_case(), {}
    yeo_checks, details["yeo2011"] = yeo_case()
    uvlm_checks, details["uvlm"] = uvlm_case()
    okamoto_checks, details["okamoto"] = okamoto_case()
    details["uvlm_reference"] = uvlm_reference()
    return checks + yeo_checks + uvlm_checks + okamoto_checks, details
