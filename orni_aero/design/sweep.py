# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Parametric sweeps: the cycle results as one configuration key varies.

Thrust-to-drag is the wing's mean net thrust over the drag of the body
without wings, T/D = T/(0.5*rho*U^2*CdA) with CdA = ``body.drag_area_m2``:
T already includes the wings' own friction and induced losses, so T/D >= 1
means the aircraft can hold or gain speed in level flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orni_aero.aircraft import (
    axis_incidence,
    check_reynolds_number,
    evaluate_config,
    kinematics_from_config,
    model_from_config,
    performance,
)
from orni_aero.config import SCHEMA, Config, ConfigError

#: The paper's Figures 4-7: the kinematics key each varies, and its label.
PAPER_FIGURES = (
    ("fig4_frequency", "kinematics.frequency_hz", "flap frequency f [Hz]"),
    ("fig5_airspeed", "kinematics.airspeed_m_s", "airspeed U [m/s]"),
    ("fig6_twist", "kinematics.twist_rate_deg_per_m", "dynamic twist rate theta0 [deg/m]"),
    ("fig7_pitch", "kinematics.body_pitch_deg", "mean pitch theta_a [deg]"),
)

#: Columns of a sweep, in order (after the swept key).
COLUMNS = ("lift_n", "thrust_n", "power_aero_w", "power_inertial_w", "power_mech_w",
           "efficiency", "lift_to_weight", "thrust_to_drag", "power_coefficient",
           "stall_fraction", "body_drag_n")


#: The most points of one sweep.
MAX_SWEEP_POINTS = 1000


@dataclass
class SweepResult:
    key: str
    values: np.ndarray
    columns: dict[str, np.ndarray]


def sweep_values(key: str, start: float, stop: float, n: int) -> np.ndarray:
    """``n`` evenly spaced values of a numeric key; integer keys get the
    distinct integers nearest to them."""
    section, _, leaf = key.partition(".")
    declared = SCHEMA.get(section, {}).get(leaf)
    if declared is None:
        raise ConfigError(f"{key}: unknown key")
    if declared.kind not in (int, float):
        raise ConfigError(f"{key}: not a numeric key, cannot sweep it")
    if not 2 <= n <= MAX_SWEEP_POINTS:
        raise ConfigError(f"N: got {n}, expected 2 to {MAX_SWEEP_POINTS} points")
    # START and STOP within the key's range, as the key states it, before
    # any arithmetic on them (an integer key given 1e308 is out of range, not
    # an integer overflow).
    for end in (start, stop):
        if not (math.isfinite(end) and declared.in_range(end)):
            raise ConfigError(f"{key}: got {end:g}, expected {declared.allowed()}")
    values = np.linspace(start, stop, n)
    if declared.kind is int:
        values = np.unique(np.round(values).astype(int))
    return values


def sweep(cfg: Config, key: str, values) -> SweepResult:
    """Evaluate the cycle at each value of ``key`` (every value validated).

    Kinematics keys reuse one model; any other key rebuilds it per point."""
    columns = {name: np.empty(len(values)) for name in COLUMNS}
    model = model_from_config(cfg) if key.startswith("kinematics.") and \
        key != "kinematics.wing_pitch_deg" else None
    for i, value in enumerate(values):
        point = cfg.with_values({key: value.item() if hasattr(value, "item") else value})
        if model is not None:
            check_reynolds_number(point, model.wing)
            result = model.cycle(kinematics_from_config(point), point.model.n_time_steps)
        else:
            result = evaluate_config(point)
        row = performance(point, result, point.kinematics.airspeed_m_s,
                          axis_incidence(point))
        for name in COLUMNS:
            columns[name][i] = row[name]
    return SweepResult(key=key, values=np.asarray(values), columns=columns)


def design_point(cfg: Config) -> dict[str, float]:
    """The cycle results at the configured kinematics (the red dot)."""
    return performance(cfg, evaluate_config(cfg), cfg.kinematics.airspeed_m_s,
                       axis_incidence(cfg))


def paper_figure_sweeps(cfg: Config, n: int = 50) -> list[tuple[str, str, SweepResult]]:
    """The sweeps behind Figures 4-7, each over its variable's optimizer bounds."""
    out = []
    for name, key, label in PAPER_FIGURES:
        leaf = key.partition(".")[2]
        low, high = cfg.optimizer[f"{leaf}_bounds"]
        out.append((name, label, sweep(cfg, key, np.linspace(low, high, n))))
    return out
