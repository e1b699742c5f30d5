# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Report-quality PNG plots (matplotlib, no display needed)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from orni_aero.report import atomic_open  # noqa: E402

#: The four metrics of the paper's Figures 4-7: column, axis label.
METRICS = (
    ("lift_to_weight", "lift / weight  L/W [-]"),
    ("thrust_to_drag", "thrust / body drag  T/D [-]"),
    ("power_coefficient", "power coefficient  C_P [-]"),
    ("efficiency", "propulsive efficiency  eta [-]"),
)

plt.rcParams.update({"font.size": 10, "axes.grid": True, "grid.alpha": 0.3,
                     "figure.dpi": 100, "savefig.dpi": 120})


def save_figure(fig, path) -> None:
    """The figure written whole or not at all (report.atomic_open), then closed;
    its format from the name's suffix."""
    try:
        with atomic_open(path, "wb") as f:
            fig.savefig(f, format=Path(path).suffix.lstrip(".").lower() or "png")
    finally:
        plt.close(fig)

def plot_sweep(result, label: str, path: str, design_value: float | None = None,
               design_row: dict | None = None, title: str | None = None) -> None:
    """The four metrics against the swept key, with the design point as a
    red dot; reference lines at L/W = 1 and T/D = 1 (level flight)."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    # eta = T*U/P is a propulsive efficiency only where the wing makes thrust
    # on positive power; near P = 0 it diverges, so it is not drawn there.
    propulsive = (result.columns["thrust_n"] > 0) & (result.columns["power_aero_w"] > 0)
    for ax, (column, ylabel) in zip(axes.flat, METRICS, strict=True):
        y = result.columns[column]
        line_label = "model"
        if column == "efficiency":
            y = np.where(propulsive, y, np.nan)
            line_label = "model (where T > 0 and P > 0)"
        ax.plot(result.values, y, color="tab:blue", lw=2, label=line_label)
        if column in ("lift_to_weight", "thrust_to_drag"):
            ax.axhline(1.0, color="0.4", lw=1, ls="--", label="= 1 (level flight)")
        if design_value is not None and design_row is not None:
            ax.plot([design_value], [design_row[column]], "o", color="red", ms=8,
                    label="design point", zorder=5)
        ax.set_ylabel(ylabel)
        ax.legend(loc="best", fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel(label)
    fig.suptitle(title or f"Cycle results against {label}")
    fig.tight_layout()
    save_figure(fig, path)


def plot_power_curve(rows: list[dict], path: str, title: str) -> None:
    """Mechanical power of the minimum-power trim against airspeed; speeds
    with no trim are marked on the axis, not plotted as a number."""
    speeds = np.array([r["airspeed_m_s"] for r in rows])
    trimmed = np.array([r["trimmed"] for r in rows], dtype=bool)
    power = np.array([r["power_mech_w"] if r["trimmed"] else math.nan for r in rows])
    fig, (ax_p, ax_f) = plt.subplots(2, 1, figsize=(8, 7), sharex=True,
                                     gridspec_kw={"height_ratios": [2, 1]})
    ax_p.plot(speeds[trimmed], power[trimmed], "o-", color="tab:blue", lw=2,
              label="minimum-power trim")
    if np.any(~trimmed):
        ax_p.plot(speeds[~trimmed], np.zeros(np.count_nonzero(~trimmed)), "x",
                  color="red", ms=9, mew=2, label="no trim found", clip_on=False)
    ax_p.set_ylabel("mechanical power P [W]")
    ax_p.set_ylim(bottom=0)
    ax_p.legend(loc="best")
    freq = np.array([r["frequency_hz"] if r["trimmed"] else math.nan for r in rows])
    ax_f.plot(speeds, freq, "s-", color="tab:green", label="flap frequency")
    ax_f.set_ylabel("flap frequency f [Hz]")
    ax_f.set_xlabel("airspeed U [m/s]")
    ax_f.legend(loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)


def plot_replay(result, path: str, title: str, weight_n: float) -> None:
    """Time history of a replay: tracked frequency, lift, thrust and power,
    instantaneous (thin) and cycle mean (thick); where the log has an
    accelerometer, the body-axis force modelled against measured and the
    calibration's lift factor; grey where no estimate was made."""
    t = result.column("time_s")
    ok = np.array([s == "ok" for s in result.rows["status"]])
    gliding = np.array([s == "gliding" for s in result.rows["tracker"]])
    measured = ("measured_z_mean_n" in result.rows
                and np.isfinite(result.column("measured_z_mean_n")).any())
    fig, axes = plt.subplots(6 if measured else 4, 1, figsize=(11, 14 if measured else 10),
                             sharex=True)
    panels = (
        ("frequency_hz", None, "tracked flap frequency [Hz]"),
        ("lift_n", "lift_mean_n", "lift [N]"),
        ("thrust_n", "thrust_mean_n", "thrust [N]"),
        ("power_w", "power_mean_w", "mechanical power [W]"),
    )
    for ax, (instant, mean, label) in zip(axes[:4], panels, strict=True):
        y = result.column(instant)
        if mean is None:
            ax.plot(t, np.where(ok, y, np.nan), color="tab:blue", lw=1.5, label="tracked")
        else:
            ax.plot(t, y, color="tab:blue", lw=0.5, alpha=0.5, label="instantaneous")
            ax.plot(t, result.column(mean), color="tab:red", lw=2, label="cycle mean")
        ax.set_ylabel(label)
        _shade(ax, t, ~ok, "0.85", "no estimate")
        _shade(ax, t, gliding & ok, "#d9ecff", "gliding")
        ax.legend(loc="upper right", fontsize=8, ncol=4)
    if measured:
        ax = axes[4]
        for column, style, name in (("body_z_mean_n", "tab:red", "wings, modelled"),
                                    ("measured_z_mean_n", "k", "aircraft, measured")):
            ax.plot(t, result.column(column), color=style, lw=1.5, label=name)
        ax.set_ylabel("body z force,\ncycle mean [N]")
        ax.legend(loc="upper right", fontsize=8, ncol=2)
        axes[5].plot(t, result.column("lift_factor"), color="tab:green", lw=1.5)
        axes[5].axhline(1.0, color="0.3", ls="--", lw=1)
        axes[5].set_ylabel("lift factor\n(measured/model)")
    axes[1].axhline(weight_n, color="0.3", ls="--", lw=1)
    axes[1].annotate("weight", (t[0] if t.size else 0, weight_n), fontsize=8,
                     xytext=(2, 2), textcoords="offset points")
    axes[-1].set_xlabel("log time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)


def _shade(ax, t, mask, color, label) -> None:
    """Shade the spans where mask is true (labelled once)."""
    if not np.any(mask):
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    for k, (start, stop) in enumerate(zip(edges[::2], edges[1::2], strict=True)):
        ax.axvspan(t[start], t[min(stop, t.size - 1)], color=color, zorder=0,
                   label=label if k == 0 else None)
