# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The aircraft that flew, fitted to its flights: ``orni-aero identify``'s
numerics (docs/identification.md). No I/O here: the cycles come from
replays (:class:`orni_aero.onboard.estimator.CycleRecord`).

Two linear least-squares problems, each cycle one observation:

* **Aerodynamics.** The accelerometer's cycle-mean force in body axes
  against the model's wind-axis thrust T and lift L at the angle of attack
  a, with q = rho*U^2/2 (the calibration's equation, pooled over a
  campaign)::

      measured - T*[cos a, -sin a] = k_L * L*[sin a, cos a] + CdA * q*[-cos a, sin a]

  weighted per axis by its residual spread (two passes). The lift factor k_L
  and the body drag area CdA come with 95 % intervals (Student's t on the
  residual degrees of freedom). The model's thrust is taken as right: a
  thrust error of its own shape is what CdA cannot be told from when every
  cycle has one ratio T/q (one airspeed and frequency), which is judged by
  the correlation a thrust factor would have with CdA.

* **The drive.** The battery's cycle-mean power against the model's shaft
  power P (aero/power_mean)::

      electrical = P / efficiency + idle

  fitted as a*P + b (a = 1/efficiency); the efficiency's interval is the
  reciprocal of a's. One power level cannot tell the efficiency from the
  idle draw: judged by the correlation of a and b.

Cycles whose residual is beyond SET_ASIDE_SIGMAS after a first fit are set
aside (a gust, a bump) and counted. A pair whose correlation exceeds
MAX_CORRELATION is not identifiable: no number is given for it, and the
reason names the flight that would separate them.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

#: A cycle's residual beyond this many sigmas (after a first fit) is set aside.
SET_ASIDE_SIGMAS = 4.0
#: Two parameters whose estimates correlate beyond this cannot be told apart.
MAX_CORRELATION = 0.98
#: A cycle whose frequency or airspeed differs from the one before it by more
#: than this share is of a changing flight: set aside, since the cycle means
#: of the accelerometer and the battery lag the tracked cycle's model there
#: (the fit is quasi-steady, as the model is).
CHANGING_SHARE = 0.01
#: The fewest cycles a fit takes.
MIN_CYCLES = 8
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Estimate:
    """A fitted parameter, its 95 % interval."""

    value: float
    low: float
    high: float

    def as_dict(self) -> dict:
        return {"value": self.value, "low": self.low, "high": self.high}

    def holds(self, truth: float) -> bool:
        return self.low <= truth <= self.high


@dataclass
class Fit:
    """What ``identify`` found: each parameter (None: not fitted, its reason
    in ``refused``), the cycles used and set aside by reason, the residual of
    each log, and the correlations of the parameters fitted together."""

    lift_factor: Estimate | None = None
    drag_area_m2: Estimate | None = None
    drive_efficiency: Estimate | None = None
    idle_power_w: Estimate | None = None
    cycles_used: dict[str, int] = field(default_factory=dict)
    set_aside: Counter = field(default_factory=Counter)
    residuals: list[dict] = field(default_factory=list)
    correlations: dict[str, float] = field(default_factory=dict)
    #: Parameter names -> why they have no number (not identifiable, no data).
    refused: dict[str, str] = field(default_factory=dict)
    #: Logs that gave no cycle, and why (read by the caller).
    logs_set_aside: dict[str, str] = field(default_factory=dict)

    @property
    def identifiable(self) -> bool:
        """No parameter that the data could hold was refused for want of a
        flight that separates it (a missing input is no such refusal)."""
        return not any("cannot tell" in why for why in self.refused.values())

    def as_dict(self) -> dict:
        def of(estimate):
            return None if estimate is None else estimate.as_dict()
        return {"lift_factor": of(self.lift_factor), "drag_area_m2": of(self.drag_area_m2),
                "drive_efficiency": of(self.drive_efficiency),
                "idle_power_w": of(self.idle_power_w), "cycles_used": dict(self.cycles_used),
                "cycles_set_aside": dict(self.set_aside), "residuals": self.residuals,
                "correlations": self.correlations, "refused": self.refused,
                "logs_set_aside": self.logs_set_aside}


def _t_quantile(dof: int) -> float:
    from scipy.stats import t
    return float(t.ppf(0.5 + CONFIDENCE / 2, max(dof, 1)))


def _weighted_fit(X: np.ndarray, y: np.ndarray, groups: np.ndarray):
    """Least squares with one variance per group (the axes), found from the
    residuals of an unweighted pass: (theta, covariance, residuals, sigma of
    each row)."""
    theta, *_ = np.linalg.lstsq(X, y, rcond=None)
    sigma = np.ones_like(y)
    for _ in range(2):
        residual = y - X @ theta
        for g in np.unique(groups):
            rows = groups == g
            spread = math.sqrt(float(np.mean(residual[rows] ** 2))) or 1e-12
            sigma[rows] = spread
        Xw, yw = X / sigma[:, None], y / sigma
        theta, *_ = np.linalg.lstsq(Xw, yw, rcond=None)
    residual = y - X @ theta
    dof = max(len(y) - X.shape[1], 1)
    scale = float(np.sum((residual / sigma) ** 2)) / dof
    covariance = scale * np.linalg.pinv((X / sigma[:, None]).T @ (X / sigma[:, None]))
    return theta, covariance, residual, sigma


def _correlation(covariance: np.ndarray, i: int, j: int) -> float:
    d = math.sqrt(max(covariance[i, i] * covariance[j, j], 1e-300))
    return float(covariance[i, j] / d)


def _interval(value: float, variance: float, dof: int) -> Estimate:
    half = _t_quantile(dof) * math.sqrt(max(variance, 0.0))
    return Estimate(float(value), float(value - half), float(value + half))


def fit_campaign(cycles_by_log: dict[str, list],
                 logs_set_aside: dict[str, str] | None = None) -> Fit:
    """Fit the lift factor, the drag area and the drive to every log's
    cycles (``{log: [CycleRecord, ...]}``); ``logs_set_aside``: the logs
    that gave none, and why."""
    fit = Fit(logs_set_aside=dict(logs_set_aside or {}))
    rows = [(log, c) for log, cycles in cycles_by_log.items() for c in cycles]
    finite = [(log, c) for log, c in rows if all(math.isfinite(v) for v in (
        c.measured_x, c.measured_z, c.thrust, c.lift, c.dynamic_pressure, c.angle_of_attack))]
    if len(finite) < len(rows):
        fit.set_aside["incomplete cycle"] += len(rows) - len(finite)
    steady, segments = _steady(finite)
    if len(steady) < len(finite):
        fit.set_aside["changing flight (frequency or airspeed)"] += len(finite) - len(steady)
    finite = steady
    _fit_aerodynamics(fit, finite, segments)
    _fit_drive(fit, finite, segments)
    return fit


def _steady(rows: list) -> tuple[list, list[int]]:
    """The cycles of steady flight: frequency and airspeed within
    CHANGING_SHARE of the log's cycle before; and the segment of each, its
    number within its log (a run of steady cycles: a change of operating
    point, or a gust, ends one)."""
    out, segments, before, number, steady_before = [], [], {}, {}, {}
    for log, c in rows:
        previous = before.get(log)
        before[log] = c
        if previous is None:
            number[log], steady_before[log] = 0, False
            continue
        if (abs(c.frequency_hz - previous.frequency_hz) <= CHANGING_SHARE * c.frequency_hz
                and abs(c.airspeed - previous.airspeed) <= CHANGING_SHARE * c.airspeed):
            out.append((log, c))
            segments.append(number[log])
            steady_before[log] = True
        elif steady_before[log]:
            number[log] += 1
            steady_before[log] = False
    return out, segments


def _segment_residuals(rows: list, segments: list[int], residual: np.ndarray, key: str
                       ) -> dict[tuple[str, int], dict]:
    """Of each (log, segment): its cycles' times, operating point and the rms
    of ``residual`` (one per row) as ``key``."""
    index: dict[tuple[str, int], list[int]] = {}
    for i, ((log, _), segment) in enumerate(zip(rows, segments, strict=True)):
        index.setdefault((log, segment), []).append(i)
    out = {}
    for (log, segment), rows_of in index.items():
        cycles = [rows[i][1] for i in rows_of]
        out[(log, segment)] = {
            "segment": segment, "cycles": len(cycles), "start_time_s": cycles[0].time,
            "end_time_s": cycles[-1].time,
            "airspeed_m_s": float(np.mean([c.airspeed for c in cycles])),
            "frequency_hz": float(np.mean([c.frequency_hz for c in cycles])),
            key: float(np.sqrt(np.mean(residual[rows_of] ** 2)))}
    return out


def _aero_design(cycles) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The stacked x and z rows: (X with columns k_L, CdA, and the thrust
    factor's for the identifiability check; y; the axis of each row)."""
    a = np.array([c.angle_of_attack for c in cycles])
    T = np.array([c.thrust for c in cycles])
    L = np.array([c.lift for c in cycles])
    q = np.array([c.dynamic_pressure for c in cycles])
    mx = np.array([c.measured_x for c in cycles])
    mz = np.array([c.measured_z for c in cycles])
    cos, sin = np.cos(a), np.sin(a)
    X = np.vstack([np.column_stack([L * sin, -q * cos, T * cos]),
                   np.column_stack([L * cos, q * sin, -T * sin])])
    y = np.concatenate([mx - T * cos, mz + T * sin])
    axis = np.concatenate([np.zeros(len(cycles)), np.ones(len(cycles))])
    return X, y, axis, np.concatenate([a, a])


def _fit_aerodynamics(fit: Fit, rows: list, segments: list[int]) -> None:
    if len(rows) < MIN_CYCLES:
        why = (f"{len(rows)} cycles of accelerometer data with a locked tracker (at least "
               f"{MIN_CYCLES} needed): the logs need the accelerometer (SCALED_IMU, IMU, "
               "sensor_combined, the imu topic) and the airspeed")
        fit.refused["lift_factor"] = fit.refused["drag_area_m2"] = why
        return
    cycles = [c for _, c in rows]
    X, y, axis, _ = _aero_design(cycles)
    theta, _, residual, sigma = _weighted_fit(X[:, :2], y, axis)
    n = len(cycles)
    standardized = np.maximum(np.abs(residual[:n] / sigma[:n]), np.abs(residual[n:] / sigma[n:]))
    keep = standardized <= SET_ASIDE_SIGMAS
    if not keep.all():
        fit.set_aside["force residual beyond 4 sigma"] += int((~keep).sum())
        rows = [r for r, k in zip(rows, keep, strict=True) if k]
        segments = [s for s, k in zip(segments, keep, strict=True) if k]
        cycles = [c for _, c in rows]
        X, y, axis, _ = _aero_design(cycles)
    theta, covariance, residual, _ = _weighted_fit(X[:, :2], y, axis)
    dof = len(y) - 2
    fit.cycles_used["aerodynamics"] = len(cycles)
    fit.correlations["lift_factor,drag_area_m2"] = _correlation(covariance, 0, 1)
    # Would a thrust error be told from the drag? Only where T/q varies.
    _, covariance3, _, _ = _weighted_fit(X, y, axis)
    thrust_drag = _correlation(covariance3, 1, 2)
    fit.correlations["drag_area_m2,thrust_factor"] = thrust_drag
    fit.lift_factor = _interval(theta[0], covariance[0, 0], dof)
    if abs(thrust_drag) > MAX_CORRELATION:
        speeds = np.array([c.airspeed for c in cycles])
        ratio = 1e4 * np.array([c.thrust / c.dynamic_pressure for c in cycles])
        fit.refused["drag_area_m2"] = (
            f"the flights cannot tell the body's drag from an error of the modelled thrust "
            f"(correlation {thrust_drag:+.3f}): the thrust over the dynamic pressure hardly "
            f"varies ({ratio.mean():.2f} +- {ratio.std():.2f} cm^2, at "
            f"{speeds.min():.1f} to {speeds.max():.1f} m/s); fly other airspeeds at one "
            "frequency, or other frequencies at one airspeed")
    else:
        fit.drag_area_m2 = _interval(theta[1], covariance[1, 1], dof)
    n = len(cycles)
    by_log: dict[str, list[int]] = {}
    for i, (log, _) in enumerate(rows):
        by_log.setdefault(log, []).append(i)
    force = np.sqrt(residual[:n] ** 2 + residual[n:] ** 2)
    by_segment = _segment_residuals(rows, segments, force, "rms_force_residual_n")
    for log, index in by_log.items():
        index = np.array(index)
        fit.residuals.append({"log": log, "cycles": int(index.size),
                              "rms_force_residual_n": float(np.sqrt(np.mean(force[index]**2))),
                              "segments": [entry for (of, _), entry in by_segment.items()
                                           if of == log]})


def _fit_drive(fit: Fit, rows: list, segments: list[int]) -> None:
    has_power = [math.isfinite(c.electrical_power) and math.isfinite(c.shaft_power)
                 for _, c in rows]
    powered = [r for r, ok in zip(rows, has_power, strict=True) if ok]
    segments = [s for s, ok in zip(segments, has_power, strict=True) if ok]
    if len(powered) < len(rows):
        fit.set_aside["no battery data (drive fit)"] += len(rows) - len(powered)
    if len(powered) < MIN_CYCLES:
        fit.refused["drive_efficiency"] = fit.refused["idle_power_w"] = (
            f"{len(powered)} cycles with battery data (at least {MIN_CYCLES} needed): the "
            "logs need the battery's voltage and current (SYS_STATUS, BATTERY_STATUS, BAT, "
            "battery_status, the battery topic)")
        return
    P = np.array([c.shaft_power for _, c in powered])
    E = np.array([c.electrical_power for _, c in powered])
    X = np.column_stack([P, np.ones_like(P)])
    groups = np.zeros_like(P)
    theta, _, residual, sigma = _weighted_fit(X, E, groups)
    keep = np.abs(residual / sigma) <= SET_ASIDE_SIGMAS
    if not keep.all():
        fit.set_aside["power residual beyond 4 sigma"] += int((~keep).sum())
        powered = [r for r, k in zip(powered, keep, strict=True) if k]
        segments = [s for s, k in zip(segments, keep, strict=True) if k]
        X, E = X[keep], E[keep]
        groups = groups[keep]
    theta, covariance, residual, _ = _weighted_fit(X, E, groups)
    dof = len(E) - 2
    fit.cycles_used["drive"] = len(E)
    correlation = _correlation(covariance, 0, 1)
    fit.correlations["drive_efficiency,idle_power_w"] = correlation
    by_segment = _segment_residuals(powered, segments, residual, "rms_power_residual_w")
    for entry in fit.residuals:
        index = [i for i, (log, _) in enumerate(powered) if log == entry["log"]]
        if index:
            entry["rms_power_residual_w"] = float(np.sqrt(np.mean(residual[index] ** 2)))
        for segment in entry.get("segments", []):
            power = by_segment.get((entry["log"], segment["segment"]))
            if power is not None:
                segment["rms_power_residual_w"] = power["rms_power_residual_w"]
    inverse = _interval(theta[0], covariance[0, 0], dof)
    if abs(correlation) > MAX_CORRELATION or inverse.low <= 0.0:
        shaft = X[:, 0]
        why = (f"the flights cannot tell the drive's efficiency from its idle draw "
               f"(correlation {correlation:+.3f}): they hold one power level (shaft power "
               f"{shaft.mean():.2f} +- {shaft.std():.2f} W); fly other airspeeds or "
               "frequencies")
        fit.refused["drive_efficiency"] = fit.refused["idle_power_w"] = why
        return
    fit.drive_efficiency = Estimate(1.0 / inverse.value, 1.0 / inverse.high,
                                    1.0 / inverse.low)
    fit.idle_power_w = _interval(theta[1], covariance[1, 1], dof)
