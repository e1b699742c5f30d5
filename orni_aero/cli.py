"""``orni-aero``: the command line.

Exit status: 0 success, 1 a failure (say, an optimization that found no
feasible point), 2 bad input (unknown key, value out of range, unreadable
file), with the reason on stderr.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys

import numpy as np

from orni_aero.config import ConfigError, load_config


class InputError(Exception):
    """Bad input from the user: exit status 2."""


class JobFailedError(Exception):
    """The job ran but failed: exit status 1."""


def _json_value(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no NaN; null says "undefined here"
    if isinstance(value, np.generic):
        return _json_value(value.item())
    return value


def print_json(obj) -> None:
    def clean(o):
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return _json_value(o)
    json.dump(clean(obj), sys.stdout, indent=2)
    sys.stdout.write("\n")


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


def print_table(results: dict, title: str | None = None) -> None:
    if title:
        print(title)
    for key, value in results.items():
        label, unit = RESULT_LABELS.get(key, (key, ""))
        text = "n/a" if value is None or (isinstance(value, float)
                                          and not math.isfinite(value)) else f"{value:.5g}"
        print(f"  {label:<24s} {text:>12s} {unit}")


def _add_config_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-c", "--config", metavar="FILE",
                        help="YAML configuration (plain or a ROS params file); "
                        "default: the paper's ornithopter")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE",
                        help="override one key, e.g. --set kinematics.frequency_hz=5")


def _config(args):
    return load_config(args.config, args.overrides)


# --- evaluate ----------------------------------------------------------------


def write_timeseries(path: str, result) -> None:
    """One row per time step of the cycle."""
    columns = ("time_s", "flap_angle_deg", "lift_n", "thrust_n", "power_aero_w",
               "power_mech_w", "stall_fraction")
    rows = zip(result.time, np.degrees(result.flap_angle), result.lift_t,
               result.thrust_t, result.power_aero_t, result.power_mech_t,
               result.stall_fraction_t, strict=True)
    try:
        with open(path, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(columns)
            writer.writerows([f"{v:.9g}" for v in row] for row in rows)
    except OSError as exc:
        raise InputError(f"{path}: cannot write: {exc.strerror}") from None


def cmd_evaluate(args) -> int:
    from orni_aero.aircraft import evaluate_config

    cfg = _config(args)
    result = evaluate_config(cfg)
    if args.timeseries:
        write_timeseries(args.timeseries, result)
    if args.json:
        print_json(result.summary())
    else:
        k = cfg.kinematics
        print_table(result.summary(),
                    f"Cycle of the {cfg.wing.planform} wing, {cfg.model.variant} variant: "
                    f"f = {k.frequency_hz:g} Hz, U = {k.airspeed_m_s:g} m/s, "
                    f"beta0 = {k.flap_amplitude_deg:g} deg, "
                    f"theta0 = {k.twist_rate_deg_per_m:g} deg/m, "
                    f"theta_a = {k.body_pitch_deg:g} deg, phi = {k.twist_phase_deg:g} deg")
        if args.timeseries:
            print(f"time series: {args.timeseries}")
    return 0


# --- entry point ---------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="orni-aero",
        description="Flapping-wing aerodynamics by DeLaurier's Modified Strip Theory.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("evaluate", help="cycle results at the configured kinematics")
    _add_config_arguments(p)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--timeseries", metavar="FILE.csv",
                   help="write one row per time step of the cycle")
    p.set_defaults(func=cmd_evaluate)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, InputError) as exc:
        print(f"orni-aero: error: {exc}", file=sys.stderr)
        return 2
    except JobFailedError as exc:
        print(f"orni-aero: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
