# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""``orni-aero``: the command line.

Exit status: 0 success, 1 a failure (an optimization that found no feasible
point, a replay that read the log but made no estimate), 2 bad input (unknown
key, value out of range, unreadable file, an output that is an input:
:class:`~orni_aero.errors.InputError`), with the reason on stderr; 3 an
internal error (a bug: please report it), one line unless ORNI_AERO_DEBUG=1.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
from pathlib import Path

import numpy as np

from orni_aero.aircraft import weight_n
from orni_aero.config import (
    MAX_AIRSPEED,
    MIN_AIRSPEED,
    MIN_REPLAY_RATE,
    ConfigError,
    harmonic_triples,
    load_config,
    parse_flap_source,
)
from orni_aero.design.sweep import MAX_SWEEP_POINTS
from orni_aero.errors import InputError
from orni_aero.flap_sources import FLAP_SOURCE_FORMS
from orni_aero.onboard.inputs import INPUT_TOPICS
from orni_aero.replay.campaign import FLIGHT_TIMEOUT_S
from orni_aero.replay.fleet import (  # Dask itself only when asked for
    CONNECT_TIMEOUT_S,
    WORKER_TIMEOUT_S,
)
from orni_aero.report import (
    PLOT_FORMATS,
    cell,
    json_text,
    output_file,
    refuse_overwriting_inputs,
    write_csv,
)
from orni_aero.synthetic.tlog import DEMO_AIRSPEED_M_S

#: Exit status of an unexpected exception (a bug): not 0, 1 or 2.
INTERNAL_ERROR = 3
#: The most rows a replay's plot draws (the CSV has every row).
REPLAY_PLOT_ROWS = 20_000
#: The most points of a power curve (each one a trim).
MAX_TRIM_POINTS = 200

RESULT_LABELS = {
    "lift_n": ("mean lift", "N"),
    "thrust_n": ("mean thrust", "N"),
    "power_aero_w": ("aerodynamic power", "W"),
    "power_inertial_w": ("inertial power", "W"),
    "power_mech_w": ("mechanical power", "W"),
    "efficiency": ("propulsive efficiency", ""),
    "lift_to_weight": ("lift / weight", ""),
    "power_coefficient": ("power coefficient C_P", ""),
    "stall_fraction": ("stalled share", ""),
}


def print_json(obj) -> None:
    print(json_text(obj))


def say_written(*paths) -> None:
    for path in paths:
        if path:
            print(f"wrote {path}")


def print_table(results: dict, title: str | None = None) -> None:
    if title:
        print(title)
    for key, value in results.items():
        label, unit = RESULT_LABELS.get(key, (key, ""))
        text = "n/a" if value is None or (isinstance(value, float)
                                          and not math.isfinite(value)) else f"{value:.5g}"
        print(f"  {label:<24s} {text:>12s} {unit}")


def _add_config_arguments(parser: argparse.ArgumentParser, node: str) -> None:
    parser.add_argument("-c", "--config", metavar="FILE",
                        help="YAML configuration (plain or a ROS params file); "
                        "default: the paper's ornithopter")
    parser.add_argument("--node", default=node, metavar="NAME",
                        help="of a ROS params file, the sections of this node (after the "
                        f"/** ones), as rcl reads them (default: {node})")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE",
                        help="override one key, e.g. --set kinematics.frequency_hz=5")


def _add_log_arguments(parser: argparse.ArgumentParser) -> None:
    """The logs (files, folders, globs), aero_node's configuration, the flap source."""
    parser.add_argument("logs", metavar="LOG", nargs="+")
    _add_config_arguments(parser, "aero_node")
    parser.add_argument("--flap-source", metavar="SPEC", type=flap_source_argument,
                        help=f"{FLAP_SOURCE_FORMS} (default: mavlink.flap_source)")


def _add_fleet_timeouts(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--connect-timeout", type=bounded(float, 1, 3600), metavar="S",
                        default=CONNECT_TIMEOUT_S, help="with --scheduler: how long to wait "
                        f"for the scheduler to answer (default {CONNECT_TIMEOUT_S:g} s)")
    parser.add_argument("--worker-timeout", type=bounded(float, 1, 86400), metavar="S",
                        default=WORKER_TIMEOUT_S, help="with --scheduler: how long to wait "
                        f"for a first Dask worker (default {WORKER_TIMEOUT_S:g} s)")


def _config(args):
    return load_config(args.config, args.overrides, args.node)


def bounded(kind: type, low: float, high: float):
    """An argparse type: a finite number of ``kind`` in [low, high]."""
    def convert(text: str):
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and low <= value <= high) or (
                kind is int and not value.is_integer()):
            noun, shown = ("an integer", int) if kind is int else ("a number", float)
            raise argparse.ArgumentTypeError(f"got {text!r}, expected {noun} in "
                                             f"[{shown(low)}, {shown(high)}]")
        return kind(value)
    return convert


def flap_source_argument(text: str) -> str:
    try:
        parse_flap_source(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc).partition(": ")[2]) from None
    return text


class Parser(argparse.ArgumentParser):
    """argparse, with its errors on one line (exit 2, as every bad input)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# --- evaluate ----------------------------------------------------------------


def write_timeseries(path: str, result, flapping: bool) -> None:
    """One row per time step of the cycle; without flapping the wing has one
    state, and one row."""
    columns = ("time_s", "flap_angle_deg", "lift_n", "thrust_n", "power_aero_w",
               "power_mech_w", "stall_fraction")
    rows = list(zip(result.time, np.degrees(result.flap_angle), result.lift_t,
                    result.thrust_t, result.power_aero_t, result.power_mech_t,
                    result.stall_fraction_t, strict=True))
    write_csv(path, columns, ([cell(v) for v in row] for row in rows[:None if flapping else 1]))


def stroke_text(k) -> str:
    """The stroke beyond its fundamental, for a title ('' for the paper's)."""
    parts = [f"h{order} = {h:g} at {p:g} deg"
             for order, h, p in harmonic_triples(k.flap_harmonics)]
    if k.flap_mean_deg:
        parts.insert(0, f"mean {k.flap_mean_deg:g} deg")
    return "; stroke " + ", ".join(parts) if parts else ""


def cmd_evaluate(args) -> int:
    from orni_aero.aircraft import (
        axis_incidence,
        body_axes,
        evaluate_config,
        with_electrical_power,
    )

    cfg = _config(args)
    output_file("--timeseries", args.timeseries)
    refuse_overwriting_inputs({"--timeseries": args.timeseries}, [args.config])
    result = evaluate_config(cfg)
    if args.timeseries:
        write_timeseries(args.timeseries, result, cfg.kinematics.frequency_hz > 0)
    if args.json:
        # lift_n, thrust_n: wind axes; body_force_*: body axes at theta_a.
        print_json(with_electrical_power(cfg, result.summary())
                   | body_axes(result, axis_incidence(cfg)))
    else:
        k = cfg.kinematics
        print_table(with_electrical_power(cfg, result.summary()),
                    f"Cycle of the {cfg.wing.planform} wing, {cfg.model.variant} variant: "
                    f"f = {k.frequency_hz:g} Hz, U = {k.airspeed_m_s:g} m/s, "
                    f"beta0 = {k.flap_amplitude_deg:g} deg, "
                    f"theta0 = {k.twist_rate_deg_per_m:g} deg/m, "
                    f"theta_a = {k.body_pitch_deg:g} deg, phi = {k.twist_phase_deg:g} deg"
                    + stroke_text(k))
        say_written(args.timeseries)
    return 0


# --- optimize ----------------------------------------------------------------


KINEMATICS_UNITS = {"frequency_hz": "Hz", "airspeed_m_s": "m/s", "flap_amplitude_deg": "deg",
                    "twist_rate_deg_per_m": "deg/m", "body_pitch_deg": "deg",
                    "twist_phase_deg": "deg"}


def print_optimization(result) -> None:
    print(f"{result.objective}: {result.message}")
    print(f"  {result.evaluations} model evaluations, {result.iterations} SLSQP iterations, "
          f"{result.starts} start(s)")
    print("kinematics:")
    for name, value in result.kinematics.items():
        if name not in KINEMATICS_UNITS:
            continue
        note = "" if name in result.free_variables else "  (fixed)"
        if name in result.active_bounds:
            note = f"  (at {result.active_bounds[name]} bound)"
        print(f"  {name:<24s} {value:12.4g} {KINEMATICS_UNITS[name]}{note}")
    print_table({k: result.results[k] for k in RESULT_LABELS if k in result.results},
                "results:")
    print(f"  {'thrust / body drag':<24s} {result.results['thrust_to_drag']:12.5g}")
    if result.active_constraints:
        print("active constraints: " + ", ".join(result.active_constraints))


def cmd_optimize(args) -> int:
    from orni_aero.design.optimizer import optimize

    cfg = _config(args)
    try:
        if args.scheduler:
            from orni_aero.replay.fleet import Fleet, optimize_on
            with Fleet(args.scheduler, args.worker_timeout, args.connect_timeout) as fleet:
                fleet.announce(args.scheduler)
                result = optimize_on(fleet, cfg)
        else:
            result = optimize(cfg)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    if args.json:
        print_json(result.to_json())
    else:
        print_optimization(result)
    return 0 if result.success else 1


# --- sweeps, the paper's figures, the power curve --------------------------------


def cmd_sweep(args) -> int:
    from orni_aero.design.plots import plot_sweep
    from orni_aero.design.sweep import COLUMNS, design_point, sweep, sweep_values

    cfg = _config(args)
    output_file("--csv", args.csv)
    output_file("--plot", args.plot, PLOT_FORMATS)
    refuse_overwriting_inputs({"--csv": args.csv, "--plot": args.plot}, [args.config])
    values = sweep_values(args.key, args.start, args.stop, args.n)
    if args.scheduler:
        from orni_aero.replay.fleet import Fleet, sweep_on
        with Fleet(args.scheduler, args.worker_timeout, args.connect_timeout) as fleet:
            fleet.announce(args.scheduler)
            result = sweep_on(fleet, cfg, args.key, values)
    else:
        result = sweep(cfg, args.key, values)
    header = [args.key, *COLUMNS]
    rows = [[cell(v), *(cell(result.columns[c][i]) for c in COLUMNS)]
            for i, v in enumerate(result.values)]
    if args.csv:
        write_csv(args.csv, header, rows)
    if args.plot:
        current = cfg.get(args.key)
        low, high = min(args.start, args.stop), max(args.start, args.stop)
        inside = isinstance(current, (int, float)) and low <= current <= high
        plot_sweep(result, args.key, args.plot, current if inside else None,
                   design_point(cfg) if inside else None)
    shown = ("lift_to_weight", "thrust_to_drag", "power_coefficient", "efficiency",
             "power_mech_w", "stall_fraction")
    print(f"{args.key:>28s} " + " ".join(f"{c:>17s}" for c in shown))
    for i, v in enumerate(result.values):
        print(f"{v:28.6g} " + " ".join(f"{result.columns[c][i]:17.5g}" for c in shown))
    say_written(args.csv, args.plot)
    return 0


def cmd_figures(args) -> int:
    from orni_aero.design.plots import plot_sweep
    from orni_aero.design.sweep import design_point, paper_figure_sweeps

    cfg = _config(args)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot create: {exc.strerror or exc}") from None
    design = design_point(cfg)
    for name, label, result in paper_figure_sweeps(cfg, args.points):
        path = out / f"{name}.png"
        plot_sweep(result, label, str(path), cfg.get(result.key), design,
                   title=f"{label}: the other kinematics at the design point "
                   f"(red: f = {cfg.kinematics.frequency_hz:g} Hz, "
                   f"U = {cfg.kinematics.airspeed_m_s:g} m/s)")
        say_written(path)
    return 0


def cmd_power_curve(args) -> int:
    from orni_aero.design.optimizer import power_required
    from orni_aero.design.plots import plot_power_curve

    cfg = _config(args)
    if not args.from_speed < args.to_speed:
        raise InputError(f"--from/--to: got {args.from_speed:g}..{args.to_speed:g}, "
                         "expected from < to")
    output_file("--csv", args.csv)
    output_file("--plot", args.plot, PLOT_FORMATS)
    refuse_overwriting_inputs({"--csv": args.csv, "--plot": args.plot}, [args.config])
    speeds = np.linspace(args.from_speed, args.to_speed, args.points)
    trims = power_required(cfg, speeds)
    names = list(KINEMATICS_UNITS)
    rows = []
    for speed, trim in zip(speeds, trims, strict=True):
        row = {"airspeed_m_s": float(speed), "trimmed": trim.success}
        row.update({n: trim.kinematics[n] for n in names if n != "airspeed_m_s"})
        row.update({k: trim.results[k] for k in ("power_mech_w", "power_aero_w",
                                                 "lift_to_weight", "thrust_to_drag")})
        row["message"] = trim.message
        rows.append(row)
    header = ["airspeed_m_s", "trimmed", "power_mech_w", "power_aero_w", "lift_to_weight",
              "thrust_to_drag"] + [n for n in names if n != "airspeed_m_s"] + ["message"]
    if args.csv:
        # Where there is no trim the numeric columns stay empty: no made-up number.
        write_csv(args.csv, header, [[cell(r[h]) if (r["trimmed"] or h in
                                     ("airspeed_m_s", "trimmed", "message")) else ""
                                     for h in header] for r in rows])
    if args.plot:
        plot_power_curve(rows, args.plot, f"Power required, minimum-power trim "
                         f"(W = {cfg.mass.weight_kg * 1000:g} g, "
                         f"CdA = {cfg.body.drag_area_m2 * 1e4:g} cm^2)")
    print(f"{'U [m/s]':>8s} {'P_mech [W]':>11s} {'f [Hz]':>8s} {'beta0 [deg]':>12s}")
    for r in rows:
        if r["trimmed"]:
            print(f"{r['airspeed_m_s']:8.3g} {r['power_mech_w']:11.4g} "
                  f"{r['frequency_hz']:8.3g} {r['flap_amplitude_deg']:12.3g}")
        else:
            print(f"{r['airspeed_m_s']:8.3g}  no trim: {r['message']}")
    say_written(args.csv, args.plot)
    return 0


# --- MAVLink logs ---------------------------------------------------------------


def cmd_identify(args) -> int:
    """The aircraft fitted to a campaign: exit 0 with the fit, 1 where the
    flights cannot separate what was to be fitted (or hold nothing to fit),
    2 on bad input."""
    from orni_aero.replay.campaign import expand
    from orni_aero.replay.identify import campaign_cycles, fitted_yaml, plot_fit, table
    from orni_aero.sources.bag import input_files

    logs = expand(args.logs)
    cfg = _config(args)
    output_file("--out", args.out, ("yaml", "yml"))
    output_file("--plot", args.plot, PLOT_FORMATS)
    refuse_overwriting_inputs({"--out": args.out, "--plot": args.plot},
                              [*(f for log in logs for f in input_files(log)), args.config])
    if args.scheduler:
        from orni_aero.replay.fleet import Fleet
        with Fleet(args.scheduler, args.worker_timeout, args.connect_timeout) as fleet:
            fleet.announce(args.scheduler)
            cycles, without = campaign_cycles(logs, cfg, args.flap_source, fleet=fleet)
    else:
        cycles, without = campaign_cycles(logs, cfg, args.flap_source, jobs=args.jobs or 1)
    from orni_aero.design.identification import fit_campaign
    fit = fit_campaign(cycles, without)
    if args.json:
        print_json(fit.as_dict())
    else:
        print(table(fit))
    fitted_any = any(getattr(fit, name) is not None for name in
                     ("lift_factor", "drag_area_m2", "drive_efficiency"))
    ok = fitted_any and fit.identifiable
    # The files only of a fit that stands: a campaign that cannot separate
    # what it was to fit is told which flight to add, not given an aircraft.
    if args.out and ok:
        from orni_aero.report import atomic_open
        with atomic_open(args.out, "w") as f:
            f.write(fitted_yaml(cfg, fit, logs))
    if args.plot and ok:
        plot_fit(args.plot, cycles, fit)
    if not args.json:
        say_written(*(path for path in (args.out, args.plot) if path and ok))
    for log, why in fit.logs_set_aside.items():
        print(f"orni-aero: {log}: set aside: {why}", file=sys.stderr)
    for name, why in fit.refused.items():
        print(f"orni-aero: {name} not fitted: {why}", file=sys.stderr)
    return 0 if ok else 1


def cmd_replay(args) -> int:
    from orni_aero.onboard.admission import MAX_ONBOARD_LOAD, flap_rate_expected, onboard_cost
    from orni_aero.replay.campaign import expand
    from orni_aero.replay.driver import replay

    logs = expand(args.logs)
    if len(logs) != 1 or args.summary or args.out or args.jobs or args.scheduler \
            or len(args.logs) != 1 or logs[0] != args.logs[0]:
        return cmd_campaign(args, logs)
    args.log = logs[0]
    if args.bags:
        raise InputError("--bags: for a campaign (with --out DIR); one log takes --bag OUT.mcap")
    cfg = _config(args)
    output_file("--csv", args.csv)
    output_file("--plot", args.plot, PLOT_FORMATS)
    output_file("--bag", args.bag, ("mcap",))
    output_file("--onboard-csv", args.onboard_csv)
    if args.bag:
        refuse_bag_in_bag_folder(f"--bag {args.bag}", Path(args.bag).resolve().parent)
    from orni_aero.sources.bag import input_files
    refuse_overwriting_inputs({"--csv": args.csv, "--plot": args.plot, "--bag": args.bag,
                               "--onboard-csv": args.onboard_csv},
                              [*input_files(args.log), args.config])
    topics = {}
    for spec in args.topic:
        name, sep, topic = spec.partition("=")
        if not sep or not topic:
            raise InputError(f"--topic {spec!r}: expected INPUT=TOPIC, e.g. "
                             "flap_state=/my/joint_states")
        topics[name] = topic
    cost = onboard_cost(cfg, flap_rate_expected(cfg))
    if cost.load > MAX_ONBOARD_LOAD:
        print(f"orni-aero: warning: this configuration needs {cost.describe()}: it could not "
              "run on board in real time (the replay will be slow)", file=sys.stderr)
    # Rows stream to the CSV; memory holds only what the plot draws. What
    # pymavlink prints of a corrupt log ("Unsupported format char") goes to
    # stderr, so that stdout holds the summary alone (--json stays JSON).
    with contextlib.redirect_stdout(sys.stderr):
        result = replay(args.log, cfg, args.flap_source, progress=not args.json,
                        bag=args.bag, topics=topics, csv_path=args.csv,
                        keep_rows=REPLAY_PLOT_ROWS if args.plot else 0,
                        onboard_csv=args.onboard_csv)
    summary = dict(result.summary)
    estimated = summary["estimates"] > 0
    if args.plot and estimated:
        from orni_aero.design.plots import plot_replay
        plot_replay(result, args.plot, f"Replay of {Path(args.log).name} "
                    f"(flap source {summary['flap_source']})",
                    weight_n(cfg))
    for warning in summary["warnings"]:
        print(f"orni-aero: warning: {warning}", file=sys.stderr)
    if args.json:
        print_json(summary)
    else:
        print_replay_summary(args.log, summary)
        if estimated:
            say_written(args.csv, args.plot, args.bag,
                        args.onboard_csv if "onboard" in summary else None)
    if not estimated:
        print(f"orni-aero: no estimate: {summary['main_reason']}"
              + ("; no output written" if args.csv or args.plot or args.bag
                 or args.onboard_csv else ""),
              file=sys.stderr)
        return 1
    return 0


def refuse_bag_in_bag_folder(option: str, folder: str | Path) -> None:
    """A bag is written beside a rosbag2 bag folder, never into one: the
    folder would then hold a file its metadata.yaml does not list."""
    from orni_aero.sources.bag import is_bag_folder
    if is_bag_folder(folder):
        raise InputError(f"{option}: the bag is inside the rosbag2 bag folder "
                         f"{os.path.realpath(folder)}; write it elsewhere")


def cmd_campaign(args, logs: list[str]) -> int:
    """Many logs: a process pool, one summary row per flight."""
    from orni_aero.replay.campaign import (
        SUMMARY_COLUMNS,
        check_outputs,
        jobs_default,
        output_names,
        run_campaign,
        stopping_on_signals,
    )

    _config(args)  # a bad configuration is refused once, before any worker starts
    if not logs:
        raise InputError(f"{' '.join(args.logs)}: no log found")
    for option in ("csv", "plot", "bag", "topic", "flap_source", "onboard_csv"):
        if getattr(args, option):
            raise InputError(f"--{option.replace('_', '-')}: one log only; a campaign writes "
                             "each log's CSV and plot (and bag, --bags) into --out DIR")
    if args.bags and not args.out:
        raise InputError("--bags: needs --out DIR")
    if args.scheduler and args.jobs:
        raise InputError("--jobs, --scheduler: one or the other (the pool here, or Dask's "
                         "workers)")
    names = output_names(logs)
    # Every output of every flight, before the first starts: none an input,
    # none another's.
    check_outputs(logs, names, args.out, args.bags, args.summary, args.config)
    if args.bags:
        refuse_bag_in_bag_folder(f"--out {args.out}", args.out)
    if args.out:  # here; on a fleet each worker also makes it (and so checks it)
        if os.path.exists(args.out) and not os.path.isdir(args.out):
            raise InputError(f"--out {args.out}: is a file; expected a folder (made if it "
                             "does not exist)")
        try:
            Path(args.out).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"--out {args.out}: cannot create: {exc.strerror or exc}") \
                from None
    output_file("--summary", args.summary, ("csv",))  # its folder may be --out, made now
    from tqdm import tqdm

    # Finished flights: a bar where stderr is a terminal, a line each on stdout.
    bar = tqdm(total=len(logs), unit="flight", desc="campaign", disable=None, leave=False)

    def say(row):
        bar.update()
        if not args.json:
            state = ("ok" if row["exit_status"] == 0 else f"exit {row['exit_status']}: "
                     f"{row['error']}")
            bar.write(f"{row['log']}: {row['estimates'] or 0} estimates; {state}")
            sys.stdout.flush()

    def finish(rows, interrupted, where):
        bar.close()
        if args.summary:
            write_csv(args.summary, SUMMARY_COLUMNS,
                      ([cell(r[c]) if not isinstance(r[c], str) else r[c]
                        for c in SUMMARY_COLUMNS] for r in rows))
        if args.json:
            print_json({"flights": rows, "interrupted": bool(interrupted)})
        else:
            estimated = sum(r["exit_status"] == 0 for r in rows)
            print(f"{len(rows)} of {len(logs)} flights replayed ({where}): {estimated} "
                  f"estimated, {len(rows) - estimated} not"
                  + (f", interrupted ({signal.Signals(interrupted).name})" if interrupted
                     else ""), flush=True)
            say_written(args.summary)

    with stopping_on_signals():  # SIGTERM, SIGHUP: as Ctrl-C, the summary of the rows done
        if args.scheduler:
            rows, interrupted = _campaign_on_fleet(args, logs, names, say, finish)
        else:
            jobs = args.jobs or jobs_default()
            rows, interrupted = run_campaign(logs, args.config, args.overrides, args.node,
                                             jobs, args.out, args.bags, say, names,
                                             args.flight_timeout)
            finish(rows, interrupted, f"{jobs} jobs")
    if interrupted:
        return 128 + interrupted
    return 0 if all(r["exit_status"] == 0 for r in rows) else 1


def _campaign_on_fleet(args, logs, names, say, finish):
    """The campaign on Dask's workers (orni_aero.replay.fleet): the inputs
    the client sees checked on every worker first (a log the client cannot
    see either is a row, as in a local campaign); a lost scheduler is exit 2
    with the rows so far in the summary; a signal while connecting, the
    empty summary."""
    from orni_aero.replay.campaign import Stopped
    from orni_aero.replay.fleet import Fleet, run_campaign_on

    try:
        fleet = Fleet(args.scheduler, args.worker_timeout, args.connect_timeout)
    except Stopped as exc:
        finish([], exc.signum, "not connected")
        return [], exc.signum
    with fleet:
        workers = fleet.announce(args.scheduler)
        seen = [path for path in logs + ([args.config] if args.config else [])
                if os.path.exists(path)]
        fleet.check_storage([os.path.abspath(p) for p in seen],
                            os.path.abspath(args.out) if args.out else None)
        try:
            rows, interrupted = run_campaign_on(fleet, logs, args.config, args.overrides,
                                                args.node, args.out, args.bags, names, say,
                                                args.flight_timeout)
        except InputError as exc:
            finish(getattr(exc, "rows", []), 0, f"{len(workers)} Dask workers, lost")
            raise
        finish(rows, interrupted, f"{len(workers)} Dask workers")
    return rows, interrupted


def print_replay_summary(log: str, summary: dict) -> None:
    print(f"{log}: {summary['duration_s']:.1f} s of log, {summary['messages']} messages, "
          f"{summary['bad_records']} bad records, {summary['undecodable_records']} "
          f"undecodable, {summary['other_system_messages']} from other systems")
    if summary["time_segments"] > 1 or summary["time_outliers"]:
        print(f"  time: {summary['time_segments']} segments ({summary['time_jumps']} jumps "
              f"forward, {summary['time_reversals']} back), {summary['time_outliers']} "
              "records with a stamp out of line dropped")
    print(f"  flap source {summary['flap_source']}: {summary['flap_samples']} samples, "
          f"{summary['rejected_flap_samples']} rejected, {summary['tracker_restarts']} "
          f"tracker restarts")
    print(f"  estimates: {summary['estimates']} ({summary['no_estimate_samples']} samples "
          f"without), {summary['cycle_evaluations']} cycle evaluations")
    if summary["no_estimate_reasons"]:
        print("  samples without an estimate, by reason: " + ", ".join(
            f"{reason} {n}" for reason, n in summary["no_estimate_reasons"].items()))
    for assumption in summary["assumptions"]:
        print(f"  assumed: {assumption}")
    calibration = summary["calibration"]
    if calibration["refused"]:
        print(f"  calibration refused: {calibration['refused']}")
    if summary["lift_mean_n"] is not None:
        (lift_low, lift_high), (lw_low, lw_high) = summary["lift_mean_n"], \
            summary["lift_to_weight"]
        print(f"  mean lift {lift_low:.3f}..{lift_high:.3f} N, L/W {lw_low:.2f}..{lw_high:.2f}")
    for name, c in summary.get("onboard", {}).items():
        line = (f"  onboard {name}: {c['compared']} compared with the replay at their flap "
                "sample")
        if c["compared"]:
            line += (f", difference median {c['median_difference']:.3g} (relative "
                     f"{c['median_relative']:.2g}), largest {c['largest_difference']:.3g}")
        if c["unmatched"]:
            line += f"; {c['unmatched']} without a replay estimate there"
        print(line)


def cmd_inspect(args) -> int:
    from orni_aero.replay.inspect import inspect

    cfg = _config(args)
    with contextlib.redirect_stdout(sys.stderr):  # pymavlink's prints of a corrupt log
        report = inspect(args.log, cfg)
    if args.json:
        print_json(report)
        return 0
    print(f"{args.log}: {report['kind']}, {report['duration_s']:.1f} s in "
          f"{report['time_segments']} segment(s), {report['bad_records']} bad records, "
          f"{report['time_outliers']} stamps out of line")
    if report.get("vehicle_type"):
        print(f"vehicle: {report['vehicle_type']} (HEARTBEAT)")
    if report.get("onboard_values"):
        print("aero_node's own estimates in it (replay compares them): " + ", ".join(
            f"{name} {n}" for name, n in report["onboard_values"].items()))
    if report.get("topics"):
        print("topics:")
        for topic, kind in report["topics"].items():
            print(f"  {topic:<24s} {kind or '(no schema)'}, "
                  f"{report['topic_messages'].get(topic, 0)} messages")
    for warning in report.get("warnings", []):
        print(f"warning: {warning}")
    print("flap sources (a channel or value that changes):")
    if not report["flap_sources"]:
        print("  none")
    for c in report["flap_sources"]:
        state = "trackable" if c["trackable"] else "not trackable: " + "; ".join(c["why_not"])
        drives = f" [{c['function']}]" if c.get("function") else ""
        print(f"  {c['flap_source']:<16s} {c['rate_hz']:7.1f} samples/s, "
              f"{c['dominant_frequency_hz']:6.2f} Hz, {c['amplitude_deg']:5.1f} deg{drives}: "
              f"{state}")
    print("inputs:")
    for name, messages in report["inputs"].items():
        print(f"  {name:<14s} " + ", ".join(
            f"{m} {v['rate_hz']:.1f} Hz" if v["rate_hz"] else m for m, v in messages.items()))
    for name in ("airspeed", "attitude", "climb rate", "accelerometer", "air data"):
        if name not in report["inputs"]:
            print(f"  {name:<14s} none")
    if report["parameters"]:
        print("parameters: " + ", ".join(f"{k}={v:g}" for k, v in report["parameters"].items()))
    if report["estimable"]:
        print(f"suggested: {report['suggested_command']}")
    else:
        for problem in report["why_not"]:
            print(f"cannot be estimated: {problem}")
    return 0


def cmd_make_log(args) -> int:
    from orni_aero.synthetic.tlog import write_tlog

    cfg = _config(args)
    output_file("OUT", args.out)
    refuse_overwriting_inputs({"OUT": args.out}, [args.config])
    flight = write_tlog(args.out, cfg, flap_source=args.flap_source or
                        cfg.mavlink.flap_source, flap_rate_hz=args.rate, seed=args.seed)
    print(f"wrote {args.out}: {flight.time[-1]:.1f} s demo flight, flap source "
          f"{args.flap_source or cfg.mavlink.flap_source} at {args.rate:g} Hz")
    return 0


#: The demo's truth aircraft: this many times the model's lift.
DEMO_LIFT_FACTOR = 1.3


def cmd_demo(args) -> int:
    from orni_aero.nodes.demo import run_demo

    if args.config:
        raise InputError("demo: -c is not taken (the nodes read the installed params file); "
                         "use --set KEY=VALUE")
    cfg = _config(args)
    # The demo's truth aircraft differs from the model, so that the
    # accelerometer has something to find (unless told otherwise).
    if not any(o.startswith("synthetic.lift_factor") for o in args.overrides):
        cfg = cfg.with_values({"synthetic.lift_factor": DEMO_LIFT_FACTOR})
    return run_demo(cfg, args.overrides, args.out, args.rate, args.domain, args.airspeed)


# --- validation ----------------------------------------------------------------


def cmd_validate(args) -> int:
    from orni_aero.validation.cases import run_cases
    from orni_aero.validation.report import FIGURES, write_figures, write_markdown

    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot create: {exc.strerror or exc}") from None
    for name in (*FIGURES, "validation.md"):  # before the work, not after it
        output_file("--out", str(out / name))
    checks, details = run_cases()
    width = max(len(f"{c.case}: {c.quantity}") for c in checks)
    for c in checks:
        print(f"{c.case + ': ' + c.quantity:<{width}s} {c.value:10.4g}  (tolerance "
              f"{c.tolerance})  {'ok' if c.passed else 'FAILED'}  {c.reference}")
    say_written(*write_figures(details, out), write_markdown(checks, details, out))
    failed = [c for c in checks if not c.passed]
    print(f"{len(checks) - len(failed)} of {len(checks)} checks within tolerance")
    return 1 if failed else 0


# --- entry point ---------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="orni-aero",
        description="Flapping-wing aerodynamics by DeLaurier's Modified Strip Theory.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("evaluate", help="cycle results at the configured kinematics")
    _add_config_arguments(p, "optimizer_node")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--timeseries", metavar="FILE.csv",
                   help="write one row per time step of the cycle")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("optimize", help="the kinematic optimization (SLSQP)")
    _add_config_arguments(p, "optimizer_node")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--scheduler", metavar="ADDRESS", help="the starts on Dask, an SLSQP run a "
                   "task: a scheduler (tcp://host:8786) or local:N; docs/fleet.md")
    _add_fleet_timeouts(p)
    p.set_defaults(func=cmd_optimize)

    p = sub.add_parser("sweep", help="cycle results as one numeric key varies")
    p.add_argument("key", metavar="KEY", help="a numeric key, e.g. kinematics.frequency_hz")
    p.add_argument("start", metavar="START", type=float)
    p.add_argument("stop", metavar="STOP", type=float)
    p.add_argument("n", metavar="N", type=bounded(int, 2, MAX_SWEEP_POINTS),
                   help=f"number of points (2 to {MAX_SWEEP_POINTS})")
    _add_config_arguments(p, "optimizer_node")
    p.add_argument("--csv", metavar="FILE", help="write every result column")
    p.add_argument("--plot", metavar="FILE.png", help="L/W, T/D, C_P and eta against KEY")
    p.add_argument("--scheduler", metavar="ADDRESS", help="the points on Dask, in chunks: a "
                   "scheduler (tcp://host:8786) or local:N; docs/fleet.md")
    _add_fleet_timeouts(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("figures", help="the paper's Figures 4-7 as PNG files")
    _add_config_arguments(p, "optimizer_node")
    p.add_argument("--out", metavar="DIR", default="figures", help="default: figures/")
    p.add_argument("--points", type=bounded(int, 2, MAX_SWEEP_POINTS), default=50,
                   help=f"points per sweep (50; at most {MAX_SWEEP_POINTS})")
    p.set_defaults(func=cmd_figures)

    p = sub.add_parser("power-curve", help="minimum-power trim against airspeed")
    _add_config_arguments(p, "optimizer_node")
    airspeed = bounded(float, MIN_AIRSPEED, MAX_AIRSPEED)
    p.add_argument("--from", dest="from_speed", type=airspeed, default=4.0,
                   metavar="U0", help="first airspeed, m/s (4)")
    p.add_argument("--to", dest="to_speed", type=airspeed, default=15.0,
                   metavar="U1", help="last airspeed, m/s (15)")
    p.add_argument("--points", type=bounded(int, 2, MAX_TRIM_POINTS), default=12,
                   help=f"number of airspeeds (12; at most {MAX_TRIM_POINTS})")
    p.add_argument("--csv", metavar="FILE")
    p.add_argument("--plot", metavar="FILE.png")
    p.set_defaults(func=cmd_power_curve)

    p = sub.add_parser("replay", help="a MAVLink log (.tlog, .bin), a PX4 log (.ulg) or a "
                       "rosbag2 bag (.mcap, .db3, a bag folder) through the estimator; "
                       "several (files, folders, globs): a campaign")
    _add_log_arguments(p)
    p.add_argument("--csv", metavar="FILE", help="one row per flap sample")
    p.add_argument("--plot", metavar="FILE.png", help="time history")
    p.add_argument("--json", action="store_true", help="the summary as one JSON object")
    p.add_argument("--onboard-csv", metavar="FILE", help="aero_node's own values found in "
                   "the log (its NAMED_VALUE_FLOATs, NVAL), each beside the replay's at its "
                   "flap sample")
    p.add_argument("--bag", metavar="OUT.mcap", help="also write aero_node's inputs and "
                   "outputs as a rosbag2 MCAP file, in log time")
    p.add_argument("--topic", action="append", default=[], metavar="INPUT=TOPIC",
                   help=f"a bag's topic for an input ({', '.join(INPUT_TOPICS)})")
    p.add_argument("--jobs", type=bounded(int, 1, 256), metavar="N",
                   help="a campaign: logs replayed at once (default: the cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a campaign on Dask: a running "
                   "scheduler (tcp://host:8786) or local:N (a LocalCluster of N worker "
                   "processes); docs/fleet.md")
    _add_fleet_timeouts(p)
    p.add_argument("--flight-timeout", type=bounded(float, 0, 1e6), metavar="S",
                   default=FLIGHT_TIMEOUT_S, help="a campaign: a flight still replaying after "
                   f"S seconds is stopped, a row (default {FLIGHT_TIMEOUT_S:g}; 0: no limit)")
    p.add_argument("--summary", metavar="FILE.csv", help="a campaign: one row per flight")
    p.add_argument("--out", metavar="DIR", help="a campaign: each log's CSV and plot, named "
                   "after the log")
    p.add_argument("--bags", action="store_true", help="a campaign: each log's bag too")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("identify", help="the aircraft fitted to a campaign of flights: lift "
                       "factor, body drag area, drive efficiency and idle draw, with 95 %% "
                       "intervals (docs/identification.md)")
    _add_log_arguments(p)
    p.add_argument("--json", action="store_true", help="the fit as one JSON object")
    p.add_argument("--out", metavar="FITTED.yaml", help="the fitted aircraft as a params "
                   "file (-c for every command, aero_node's params_file)")
    p.add_argument("--plot", metavar="FILE.png", help="measured against model per cycle, "
                   "before and after the fit")
    p.add_argument("--jobs", type=bounded(int, 1, 256), metavar="N",
                   help="logs replayed at once (default 1)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="the logs on Dask: a scheduler "
                   "(tcp://host:8786) or local:N; docs/fleet.md")
    _add_fleet_timeouts(p)
    p.set_defaults(func=cmd_identify)

    p = sub.add_parser("inspect", help="what a log or bag holds for estimation, and the "
                       "replay command line it suggests")
    p.add_argument("log", metavar="LOG")
    _add_config_arguments(p, "aero_node")
    p.add_argument("--json", action="store_true", help="the report as one JSON object")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("make-log", help="write the synthetic demo flight as a .tlog")
    p.add_argument("out", metavar="OUT.tlog")
    _add_config_arguments(p, "aero_node")
    p.add_argument("--flap-source", metavar="SPEC", type=flap_source_argument,
                   help=FLAP_SOURCE_FORMS)
    p.add_argument("--rate", type=bounded(float, 10, 1000), default=100.0,
                   help="flap samples per second (100; 10 to 1000)")
    p.add_argument("--seed", type=bounded(int, 0, 2**32 - 1), default=0)
    p.set_defaults(func=cmd_make_log)

    p = sub.add_parser("validate", help="the model against measurement (Yeo 2011), UVLM "
                       "and exact theory: a table, validation.md and figures")
    p.add_argument("--out", metavar="DIR", default="validation",
                   help="where the report goes (validation/)")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("demo", help="the demo flight through mavlink_bridge and aero_node")
    _add_config_arguments(p, "aero_node")
    p.add_argument("--out", metavar="DIR", default="out", help="where the files go (out/)")
    p.add_argument("--rate", type=bounded(float, MIN_REPLAY_RATE, 100), default=2.0,
                   help=f"replay speed, x real time (2; {MIN_REPLAY_RATE:g} to 100)")
    p.add_argument("--domain", type=int, choices=range(0, 102), metavar="ID",
                   help="ROS domain (default: ROS_DOMAIN_ID, else one from the process id)")
    p.add_argument("--airspeed", type=bounded(float, 2, 15), default=DEMO_AIRSPEED_M_S,
                   help=f"the trim's airspeed, m/s ({DEMO_AIRSPEED_M_S:g}; 2 to 15): the "
                   "demo cruises at the design module's trim there")
    p.set_defaults(func=cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except KeyboardInterrupt:
        return 130
    try:
        return args.func(args)
    except InputError as exc:
        print(f"orni-aero: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C (130), or a campaign's SIGTERM (143)
        return 128 + getattr(exc, "signum", signal.SIGINT)
    except Exception as exc:  # noqa: BLE001 - the last line of defence
        # A bug, not bad input: one line that says so (ORNI_AERO_DEBUG=1 for
        # the traceback), and an exit status of its own.
        if os.environ.get("ORNI_AERO_DEBUG"):
            raise
        print(f"orni-aero: internal error (please report it): {type(exc).__name__}: "
              f"{str(exc)[:200]}", file=sys.stderr)
        return INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
