# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The validation report: a table on stdout, ``validation.md`` and figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from orni_aero.design.plots import save_figure
from orni_aero.report import atomic_open
from orni_aero.validation import yeo2011
from orni_aero.validation.cases import Check
from orni_aero.variants import VARIANTS

FIGURES = ("yeo2011_lift.png", "yeo2011_stations.png", "uvlm_means.png", "okamoto_cycle.png")


def table_lines(checks: list[Check]) -> list[str]:
    rows = ["| case | quantity | value | tolerance | reference | |", "|---|---|---|---|---|---|"]
    for c in checks:
        rows.append(f"| {c.case} | {c.quantity} | {c.value:.4g} | {c.tolerance} | "
                    f"{c.reference} | {'ok' if c.passed else '**FAILED**'} |")
    return rows


def write_figures(details: dict, out: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    yeo = details["yeo2011"]
    measured = yeo["measured"]
    paths = []

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(measured.phase, measured.lift, "k.", label="measured (Yeo et al. 2011, case C)")
    for variant in VARIANTS.values():
        model, metrics = yeo["model"][variant.name], yeo[variant.name]
        ax.plot(model.phase, model.lift, color=variant.plot_color, ls=variant.plot_line,
                label=f"MST {variant.name}: mean |error| {metrics['mean_absolute_error_n']:.3f} N")
    ax.plot([], [], " ", label=f"UVLM (PteraSoftware's study): mean |error| "
            f"{yeo2011.UVLM_MEAN_ABSOLUTE_ERROR:g} N")
    ax.axvspan(0.25, 0.75, color="0.93", zorder=0)
    ax.set(xlabel="t/T (shaded: downstroke)", ylabel="lift of both wings [N]",
           title="Rigid flapping wing, 3.3 Hz, 2.9 m/s, alpha = 0")
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    paths.append(out / FIGURES[0])
    save_figure(fig, paths[-1])

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    for ax, station in zip(axes, yeo2011.STATIONS, strict=True):
        y = yeo2011.PORTS[yeo2011.STATIONS[station]][0][1]
        ax.plot(measured.phase, measured.normal_per_span[station], "k.", label="measured")
        for variant in VARIANTS.values():
            model = yeo["model"][variant.name]
            ax.plot(model.phase, model.normal_per_span[station], color=variant.plot_color,
                    ls=variant.plot_line, label=f"MST {variant.name}")
        ax.set(title=f"{station} station, y = {y * 1000:.0f} mm", xlabel="t/T",
               ylabel="normal force per span [N/m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / FIGURES[1])
    save_figure(fig, paths[-1])

    uvlm = details["uvlm"]  # (case, variant, stall) -> model and UVLM results
    names = sorted({name for name, _, _ in uvlm})
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.18
    x = np.arange(len(names))
    series = [("UVLM", None)] + [(f"MST {v}, stall {'on' if s else 'off'}", (v, s))
                                 for v in VARIANTS for s in (True, False)]
    for ax, force in zip(axes, ("lift_n", "thrust_n"), strict=True):
        for i, (label, key) in enumerate(series):
            values = []
            for name in names:
                if key is None:
                    values.append(uvlm[name, next(iter(VARIANTS)), True]["uvlm"][force])
                else:
                    values.append(uvlm[name, *key]["model"][force])
            ax.bar(x + (i - 2) * width, values, width, label=label)
        ax.set_xticks(x, names, rotation=20, fontsize=8)
        ax.set(ylabel=f"mean {force[:-2]} [N]", title=f"mean {force[:-2]}, paper's wing, 7 m/s")
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    paths.append(out / FIGURES[2])
    save_figure(fig, paths[-1])

    paths.append(out / FIGURES[3])
    okamoto_figure(details["okamoto"], paths[-1])
    return paths


def stall_bands(attached: np.ndarray, phase: np.ndarray) -> list[tuple[float, float]]:
    """The stretches of the cycle (t/T) where the strip is separated."""
    separated = np.r_[0, (~attached).astype(int), 0]
    edges = np.flatnonzero(np.diff(separated))
    step = phase[1] - phase[0]
    scale = 1 / (2 * np.pi)
    return [(phase[start] * scale, (phase[end - 1] + step) * scale)
            for start, end in zip(edges[0::2], edges[1::2], strict=True)]


def okamoto_figure(okamoto: dict, path: Path) -> None:
    """C_L(t) and C_T(t) of the paper's case over a cycle: the model as the
    paper ran it (both variants, the seed variant's stalled stretches shaded),
    Theodorsen and Garrick, and the UVLM (aspect ratio 8 and the 2-D limit)."""
    import matplotlib.pyplot as plt

    phase = okamoto["phase"]
    t = phase / (2 * np.pi)
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    for ax, quantity, label in zip(axes, ("lift_coefficient", "thrust_coefficient"),
                                   ("C_L (normal to the stream)", "C_T"), strict=True):
        ax.plot(t, okamoto["theory"][quantity], "k-", lw=1.2,
                label="Theodorsen / Garrick (linear, inviscid)")
        runs = okamoto["uvlm"]["runs"]
        ax.plot(t, runs["2-D"][quantity], color="tab:green", lw=1.2,
                label="UVLM, 2-D (from AR 8 and 16)")
        ax.plot(t, runs["ar8"][quantity], color="tab:green", ls=":", lw=1.0, label="UVLM, AR 8")
        for variant in VARIANTS.values():
            cycle = okamoto["model"][variant.name]
            color = variant.plot_color
            ax.plot(t, getattr(cycle, quantity), color=color, ls=variant.plot_line,
                    label=f"MST {variant.name} (as the paper ran it)")
            for start, end in stall_bands(cycle.attached, phase):
                ax.axvspan(start, end, color=color, alpha=0.08, lw=0)
        ax.set(ylabel=label)
        ax.grid(alpha=0.3)
    axes[0].set_title("Okamoto & Azuma's plate: h1/c = 0.68, k = 0.32, theta1 = 6.7 deg, "
                      "psi = -93 deg\n(shaded: the model's strip stalled)", fontsize=9)
    axes[1].set_xlabel("t/T (h = h1 sin(wt), down positive)")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    save_figure(fig, path)


def write_markdown(checks: list[Check], details: dict, out: Path) -> Path:
    reference = details.get("uvlm_reference", {})
    failed = [c for c in checks if not c.passed]
    lines = ["# orni_aero validation", "",
             f"{len(checks) - len(failed)} of {len(checks)} checks within tolerance"
             + (f"; **{len(failed)} failed**." if failed else "."), "",
             f"![lift over the cycle]({FIGURES[0]})", "",
             f"![normal force per span]({FIGURES[1]})", "",
             f"![mean forces against UVLM]({FIGURES[2]})", "",
             f"![the paper's case over a cycle]({FIGURES[3]})", "",
             f"UVLM: PteraSoftware {reference.get('pterasoftware_version', '?')}, stored in "
             "`orni_aero/validation/data/uvlm_reference.json` (tools/uvlm_reference.py).", "",
             *table_lines(checks), ""]
    path = out / "validation.md"
    with atomic_open(path, "w") as f:
        f.write("\n".join(lines))
    return path
