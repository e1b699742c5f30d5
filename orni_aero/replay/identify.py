# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""``orni-aero identify``: a campaign of flights in, the fitted aircraft out.

Each log is replayed through the estimator, which keeps every whole cycle
of accelerometer (and battery) data (:class:`CycleRecord`); the cycles of
all logs are pooled and fitted (:mod:`orni_aero.design.identification`).
The per-log work runs in this process, on ``--jobs`` processes or on a
Dask fleet with the same answer to the last bit: a replay is deterministic,
and the pooling happens here in the order of the logs.

The fitted file is the configuration the campaign was replayed with, the
fitted keys set (``model.lift_factor``, ``body.drag_area_m2``,
``drive.efficiency``, ``drive.idle_power_w``), as a ROS params file: valid
as ``-c`` for every command and as aero_node's params_file."""

from __future__ import annotations

import datetime
import math

import yaml

from orni_aero.config import Config
from orni_aero.design.identification import Fit

#: The keys a fit sets, by the fit's parameter.
FITTED_KEYS = {"lift_factor": "model.lift_factor", "drag_area_m2": "body.drag_area_m2",
               "drive_efficiency": "drive.efficiency", "idle_power_w": "drive.idle_power_w"}


def log_cycles(log: str, cfg: Config, flap_source: str | None = None
               ) -> tuple[list[tuple], str | None]:
    """Every cycle a replay of ``log`` measured (CycleRecord as plain
    tuples, so that a worker's answer pickles small), and why there is none
    where there is none (a log that cannot be read is such a reason, not an
    end of the campaign)."""
    from orni_aero.errors import InputError
    from orni_aero.onboard.events import ACCEL
    from orni_aero.replay.driver import replay

    try:
        # The fit is of the model against the flight: never the online
        # calibration's scaled lift.
        result = replay(log, cfg.with_values({"calibration.apply": False}), flap_source,
                        keep_rows=0, cycles=True)
    except InputError as exc:
        return [], str(exc)
    summary = result.summary
    why = None
    if not result.cycles:
        why = (f"no estimate: {summary.get('main_reason')}" if not summary["estimates"]
               else "no accelerometer in the log" if not summary["input_events"].get(ACCEL)
               else "no whole cycle of accelerometer data with a locked tracker")
    return [tuple(c) for c in result.cycles], why


def campaign_cycles(logs: list[str], cfg: Config, flap_source: str | None = None,
                    jobs: int = 1, fleet=None) -> dict[str, list]:
    """({log: its cycles}, {log: why it has none}), in the order of
    ``logs``: here, on ``jobs`` processes, or on ``fleet``
    (replay.fleet.Fleet)."""
    from orni_aero.onboard.estimator import CycleRecord

    if fleet is not None:
        import os

        from orni_aero.replay.fleet import _gather
        absolute = [os.path.abspath(log) for log in logs]
        futures = fleet.client.map(log_cycles, absolute, [cfg] * len(logs),
                                   [flap_source] * len(logs), pure=False)
        found = _gather(fleet, futures, "logs")
    elif jobs > 1:
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            found = list(pool.map(log_cycles, logs, [cfg] * len(logs),
                                  [flap_source] * len(logs)))
    else:
        found = [log_cycles(log, cfg, flap_source) for log in logs]
    cycles = {log: [CycleRecord(*c) for c in got[0]] for log, got in zip(logs, found,
                                                                        strict=True)}
    return cycles, {log: got[1] for log, got in zip(logs, found, strict=True) if got[1]}


def fitted_config(cfg: Config, fit: Fit) -> Config:
    """``cfg`` with what the fit found; the lift factor is relative to the
    model the logs were replayed with (its own model.lift_factor)."""
    updates = {}
    if fit.lift_factor is not None:
        updates["model.lift_factor"] = cfg.model.lift_factor * fit.lift_factor.value
    if fit.drag_area_m2 is not None:
        updates["body.drag_area_m2"] = max(fit.drag_area_m2.value, 0.0)
    if fit.drive_efficiency is not None:
        updates["drive.efficiency"] = min(max(fit.drive_efficiency.value, 0.01), 1.0)
        updates["drive.idle_power_w"] = max(fit.idle_power_w.value, 0.0)
    return cfg.with_values(updates)


def fitted_yaml(cfg: Config, fit: Fit, logs: list[str]) -> str:
    """The fitted aircraft as a ROS params file, with a header naming the
    logs, the intervals and the date."""
    when = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [f"# The aircraft fitted by orni-aero identify, {when}, to {len(logs)} logs:"]
    lines += [f"#   {log}" for log in logs]
    for name, key in FITTED_KEYS.items():
        estimate = getattr(fit, name)
        lines.append(f"# {key}: " + (f"{estimate.value:.6g} (95 %: {estimate.low:.6g} to "
                                     f"{estimate.high:.6g})" if estimate is not None
                                     else f"not fitted ({fit.refused.get(name, 'no data')})"))
    lines.append("# Use: orni-aero optimize -c THIS_FILE; ros2 run orni_aero aero_node "
                 "--ros-args --params-file THIS_FILE")
    body = yaml.safe_dump({"/**": {"ros__parameters": fitted_config(cfg, fit).to_dict()}},
                          sort_keys=False, default_flow_style=None)
    return "\n".join(lines) + "\n" + body


def table(fit: Fit) -> str:
    """The fit as a table a person reads."""
    units = {"lift_factor": ("lift factor", 1.0, ""), "drag_area_m2": ("drag area", 1e4,
                                                                       "cm^2"),
             "drive_efficiency": ("drive efficiency", 1.0, ""),
             "idle_power_w": ("idle draw", 1.0, "W")}
    rows = [f"{'parameter':<18}{'value':>10}{'95 % interval':>24}"]
    for name, (label, scale, unit) in units.items():
        estimate = getattr(fit, name)
        if estimate is None:
            rows.append(f"{label:<18}{'-':>10}   {fit.refused.get(name, 'not fitted')}")
        else:
            rows.append(f"{label:<18}{scale * estimate.value:>10.4g}"
                        f"{f'{scale * estimate.low:.4g} .. {scale * estimate.high:.4g}':>24}"
                        f" {unit}")
    rows.append("cycles used: " + ", ".join(f"{k} {v}" for k, v in fit.cycles_used.items()))
    if fit.set_aside:
        rows.append("cycles set aside: " + ", ".join(f"{why} {n}"
                                                     for why, n in fit.set_aside.items()))
    for entry in fit.residuals:
        power = entry.get("rms_power_residual_w")
        rows.append(f"  {entry['log']}: {entry['cycles']} cycles, force residual "
                    f"{entry['rms_force_residual_n']:.4f} N rms"
                    + (f", power residual {power:.3f} W rms" if power is not None else ""))
        for segment in entry.get("segments", []):
            power = segment.get("rms_power_residual_w")
            rows.append(f"    segment {segment['segment']}: {segment['cycles']} cycles at "
                        f"{segment['airspeed_m_s']:.1f} m/s, {segment['frequency_hz']:.2f} Hz, "
                        f"force {segment['rms_force_residual_n']:.4f} N rms"
                        + (f", power {power:.3f} W rms" if power is not None else ""))
    if fit.correlations:
        rows.append("correlations: " + ", ".join(f"{k} {v:+.3f}"
                                                for k, v in fit.correlations.items()))
    for log, why in fit.logs_set_aside.items():
        rows.append(f"  {log}: set aside: {why}")
    return "\n".join(rows)


def plot_fit(path: str, cycles_by_log: dict[str, list], fit: Fit) -> None:
    """Measured against model per cycle, before the fit (the configured
    model) and after it: the body-axis force and, where fitted, the battery
    power."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from orni_aero.report import atomic_open

    cycles = [c for log in cycles_by_log.values() for c in log]
    k = fit.lift_factor.value if fit.lift_factor else 1.0
    cda = fit.drag_area_m2.value if fit.drag_area_m2 else 0.0
    a = np.array([c.angle_of_attack for c in cycles])
    T, L = np.array([c.thrust for c in cycles]), np.array([c.lift for c in cycles])
    q = np.array([c.dynamic_pressure for c in cycles])
    measured = np.array([c.measured_z for c in cycles])
    before = T * -np.sin(a) + L * np.cos(a)
    after = T * -np.sin(a) + k * L * np.cos(a) + cda * q * np.sin(a)
    panels = 2 if fit.drive_efficiency else 1
    figure, axes = plt.subplots(1, panels, figsize=(5.5 * panels, 4.5), squeeze=False)
    ax = axes[0][0]
    ax.plot(before, measured, ".", alpha=0.5, label="model as configured")
    ax.plot(after, measured, ".", alpha=0.5, label="fitted")
    low, high = float(min(before.min(), after.min(), measured.min())), float(
        max(before.max(), after.max(), measured.max()))
    ax.plot([low, high], [low, high], "k-", lw=0.8)
    ax.set_xlabel("model: cycle-mean body z force [N]")
    ax.set_ylabel("measured: mass x accelerometer [N]")
    ax.legend()
    if panels == 2:
        powered = [c for c in cycles if math.isfinite(c.electrical_power)]
        shaft = np.array([c.shaft_power for c in powered])
        electrical = np.array([c.electrical_power for c in powered])
        ax = axes[0][1]
        ax.plot(shaft, electrical, ".", alpha=0.5, label="cycles")
        line = np.linspace(shaft.min(), shaft.max(), 20)
        ax.plot(line, line / fit.drive_efficiency.value + fit.idle_power_w.value, "r-",
                label=f"efficiency {fit.drive_efficiency.value:.3f}, idle "
                      f"{fit.idle_power_w.value:.2f} W")
        ax.set_xlabel("model: shaft power [W]")
        ax.set_ylabel("battery: electrical power [W]")
        ax.legend()
    figure.tight_layout()
    with atomic_open(path, "wb") as f:
        figure.savefig(f, format="png", dpi=100)
    plt.close(figure)
