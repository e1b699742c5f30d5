# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""One configuration schema for the YAML file, the CLI and the ROS parameters.

Keys are nested ``section.key`` names with the unit in the name (``_m``,
``_deg``, ``_hz``...). Degrees appear only here, at the edge; the model takes
SI radians (see :mod:`orni_aero.aircraft`).

Every key is declared once in :data:`SCHEMA` with its type, default, range and
meaning. Loading a YAML file, applying ``--set section.key=value`` overrides
and setting a ROS parameter all go through :func:`validate_value` and
:func:`check_consistency`, so the same bad value gets the same message
everywhere: the key, what it got and what is allowed.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from orni_aero import flap_sources
from orni_aero.errors import InputError
from orni_aero.variants import VARIANT_NAMES


class ConfigError(InputError):
    """A configuration key is unknown, of the wrong type or out of range."""


@dataclass(frozen=True)
class Key:
    """Declaration of one configuration key.

    ``low``/``high`` bound numeric values; ``low_open``/``high_open`` make the
    bound exclusive. ``choices`` lists the valid strings.
    """

    default: Any
    help: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] | None = None
    length: int | None = None  # lists: exact number of items
    max_items: int = 16  # lists: most items
    max_chars: int = 256  # strings: longest
    zero: bool = False  # numbers: 0 is valid too, below the range (0: off)
    read_only: bool = False  # taken at start only: a ROS node refuses changes
    kind_name: str | None = None  # a structured value with a checker of its own

    @property
    def kind(self) -> type:
        return type(self.default)

    def allowed(self) -> str:
        """Human-readable statement of the valid values."""
        if self.kind_name == "harmonics":
            return (f"a list of [k, h_k, p_k_deg]: k an integer {HARMONIC_ORDERS[0]}.."
                    f"{HARMONIC_ORDERS[1]}, each once; |h_k| <= {MAX_HARMONIC}; p_k in "
                    "[-360, 360]; and the stroke within +-90 deg ([] or [0, 0, 0]: none)")
        if self.kind_name == "stream_rates":
            return (f"a list of MESSAGE:RATE_HZ, MESSAGE one of {', '.join(STREAM_MESSAGES)}"
                    f" (each once), RATE_HZ in [{MIN_STREAM_RATE:g}, {MAX_STREAM_RATE:g}]")
        if self.kind is list:
            count = str(self.length) if self.length else f"2 to {self.max_items}"
            if self.choices is not None:
                return "a list of names from " + ", ".join(self.choices)
            return f"a list of {count} numbers" + (
                f", each {self._range()}" if self._range() else "")
        if self.choices is not None:
            return "one of " + ", ".join(self.choices)
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            return f"a non-empty printable text of at most {self.max_chars} characters"
        noun = "an integer" if self.kind is int else "a finite number"
        return ("0 or " if self.zero else "") + (
            f"{noun} in {self._range()}" if self._range() else noun)

    def _range(self) -> str:
        if self.low is None and self.high is None:
            return ""
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        left = "(" if self.low_open or self.low is None else "["
        right = ")" if self.high_open or self.high is None else "]"
        return f"{left}{lo}, {hi}{right}"

    def in_range(self, value: float) -> bool:
        if self.zero and value == 0:
            return True
        too_low = self.low is not None and (
            value <= self.low if self.low_open else value < self.low)
        too_high = self.high is not None and (
            value >= self.high if self.high_open else value > self.high)
        return not (too_low or too_high)


def _num(default, help, **bounds) -> Key:
    return Key(float(default), help, **bounds)


#: The airspeeds the model is evaluated at [m/s]: below 0.1 m/s there is no
#: flight to estimate (and the reduced frequency runs away), above 100 m/s no
#: ornithopter. A live airspeed outside is invalid.
MIN_AIRSPEED, MAX_AIRSPEED = 0.1, 100.0
#: Messages mavlink_bridge may request of an autopilot ("flap": the flap
#: source's message), and the rates it may ask for [Hz].
STREAM_MESSAGES = ("flap", "ATTITUDE", "VFR_HUD", "SCALED_IMU", "SCALED_IMU2", "HIGHRES_IMU",
                   "SCALED_PRESSURE", "AIRSPEED", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT")
MIN_STREAM_RATE, MAX_STREAM_RATE = 0.1, 1000.0
#: The most stations of a chord table.
MAX_TABLE_ITEMS = 64
#: The largest root-chord reduced frequency pi*f*c0/U of a configuration: the
#: wake of a quasi-steady model (Eq. 9's C(k)) is far from reality beyond.
MAX_REDUCED_FREQUENCY = 10.0
#: The slowest log replay, times real time (a slower one never ends), and
#: the slowest flapping [Hz] (a slower one is a glide: 0).
MIN_REPLAY_RATE = 0.01
MIN_FREQUENCY = 0.01
#: Harmonic orders a stroke may have, and the largest relative amplitude.
HARMONIC_ORDERS = (2, 8)
MAX_HARMONIC_TERMS = HARMONIC_ORDERS[1] - HARMONIC_ORDERS[0] + 1
MAX_HARMONIC = 1.0
PLANFORMS = ("semi_elliptical", "rectangular", "tapered", "table")
OBJECTIVES = ("max_thrust", "min_power", "max_efficiency")
#: The six design variables of the paper's Table 3, named as in `kinematics`.
DESIGN_VARIABLES = ("frequency_hz", "airspeed_m_s", "flap_amplitude_deg",
                    "twist_rate_deg_per_m", "body_pitch_deg", "twist_phase_deg")
#: Table 3: lower bound, upper bound, initial guess.
TABLE3 = {"frequency_hz": (0.5, 10.0, 2.5), "airspeed_m_s": (2.0, 15.0, 5.0),
          "flap_amplitude_deg": (10.0, 50.0, 20.0), "twist_rate_deg_per_m": (10.0, 50.0, 20.0),
          "body_pitch_deg": (2.0, 15.0, 2.0), "twist_phase_deg": (-90.0, 90.0, 0.0)}


def _optimizer_section() -> dict[str, Key]:
    keys = {
        "objective": Key("max_thrust", "max_thrust (the paper's), min_power (trim for "
                         "level flight) or max_efficiency", choices=OBJECTIVES),
        "free_variables": Key(list(DESIGN_VARIABLES), "kinematics the optimizer may "
                              "change; the others stay at their kinematics.* values",
                              choices=DESIGN_VARIABLES),
    }
    for name, (low, high, initial) in TABLE3.items():
        # Within the kinematics key's own range (check_consistency says so).
        keys[f"{name}_bounds"] = Key([low, high], f"lower and upper bound of "
                                     f"kinematics.{name} (Table 3)", length=2,
                                     low=-1000, high=1000)
        keys[f"{name}_initial"] = _num(initial, f"initial guess of kinematics.{name} "
                                       "(Table 3)", low=-1000, high=1000)
    keys.update({
        "min_lift_to_weight": _num(1.0, "constraint L/W >= this (the paper's L >= W)",
                                   low=0, high=100),
        "efficiency_constraint": Key(True, "constrain 0 < eta < 1 (the paper's)"),
        "efficiency_margin": _num(1e-3, "eta is kept in [margin, 1 - margin]", low=0,
                                  high=0.5, high_open=True),
        "tolerance": _num(1e-6, "SLSQP convergence tolerance on the scaled problem",
                          low=1e-12, high=1),
        "max_iterations": Key(100, "SLSQP iterations per start", low=1, high=10000),
        "multistart": Key(4, "extra starts from a Latin hypercube over the bounds, "
                          "against local optima (0: the initial guess only)", low=0, high=100),
        "seed": Key(0, "seed of the Latin hypercube (results are deterministic)", low=0,
                    high=2**32 - 2),
        "niceness": Key(10, "CPU niceness optimizer_node optimizes at (0 normal, 19 "
                        "lowest), so that an optimization yields the CPU to aero_node",
                        low=0, high=19),
    })
    return keys

#: The schema: section -> key -> declaration. Defaults are the paper's
#: Tables 1-3 (docs/configuration.md).
SCHEMA: dict[str, dict[str, Key]] = {
    "wing": {
        "span_m": _num(0.4, "tip-to-tip span b", low=0.01, high=10),
        "root_chord_m": _num(0.08, "root chord c0", low=1e-3, high=2),
        "planform": Key("semi_elliptical", "chord distribution", choices=PLANFORMS),
        "taper_ratio": _num(0.5, "tip/root chord ratio (planform: tapered)", low=0, high=1),
        "chord_table_m": Key(
            [0.08, 0.08],
            "chords at equally spaced stations from root to tip, linearly "
            "interpolated (planform: table)", low=0, high=2, max_items=MAX_TABLE_ITEMS,
        ),
        "n_strips": Key(20, "strips per half-wing", low=1, high=500),
    },
    "airfoil": {
        "alpha0_deg": _num(0.5, "angle of the zero-lift line", low=-90, high=90,
                           low_open=True, high_open=True),
        "eta_s": _num(0.98, "leading-edge suction efficiency (Eq. 33)", low=0, high=1),
        "cmac": _num(0.025, "moment coefficient about the aerodynamic centre", low=-1, high=1),
        "alpha_stall_max_deg": _num(13.0, "static stall angle, positive side (Eq. 24)",
                                    low=-90, high=90, low_open=True, high_open=True),
        "alpha_stall_min_deg": _num(-13.0, "static stall angle, negative side (Eq. 24)",
                                    low=-90, high=90, low_open=True, high_open=True),
        "xi": _num(0.0, "Prouty's dynamic-stall delay factor (Eq. 23); 0 = static stall",
                   low=0, high=10),
        "cd_cf": _num(1.98, "cross-flow drag coefficient of separated flow (Eq. 30)", low=0,
                      high=5),
        "skin_friction": Key(True, "include skin-friction drag (Eqs. 35-36)"),
    },
    "mass": {
        "weight_kg": _num(0.040, "all-up mass whose weight lift must carry", low=1e-3,
                          high=100),
        "wing_areal_density_kg_m2": _num(0.0, "wing mass per area rho_w*t_w (Eqs. 46-47)",
                                         low=0, high=100),
    },
    "kinematics": {
        "frequency_hz": _num(4.0, "flap frequency f (0: gliding)", low=MIN_FREQUENCY,
                             high=50, zero=True),
        "airspeed_m_s": _num(7.0, "true airspeed U", low=MIN_AIRSPEED, high=MAX_AIRSPEED),
        "flap_amplitude_deg": _num(30.0, "flap amplitude beta0, tip up positive", low=0,
                                   high=90, high_open=True),
        "twist_rate_deg_per_m": _num(33.0, "dynamic twist amplitude per metre of span "
                                     "theta0 (Eq. 3)", low=-1000, high=1000),
        "body_pitch_deg": _num(4.0, "body pitch of the flapping axis theta_a", low=-90,
                               high=90, low_open=True, high_open=True),
        "wing_pitch_deg": _num(0.0, "fixed wing incidence theta_w", low=-90, high=90,
                               low_open=True, high_open=True),
        "twist_phase_deg": _num(90.0, "twist phase phi; +90 = feathering (Eq. 3)",
                                low=-360, high=360),
        "flap_mean_deg": _num(0.0, "mean flap angle m of the stroke (a dihedral the wing "
                              "flaps about)", low=-90, high=90, low_open=True,
                              high_open=True),
        "flap_harmonics": Key([], "harmonics of the stroke beta = m + beta0*(sin(wt) + "
                              "sum h_k*sin(k*w*t + p_k)): [k, h_k, p_k_deg] triples, "
                              "nested or flat (ROS: a flat double array)",
                              kind_name="harmonics"),
    },
    "air": {
        "density_kg_m3": _num(1.225, "air density rho", low=1e-3, high=10),
        "viscosity_pa_s": _num(1.81e-5, "dynamic viscosity mu", low=1e-6, high=1e-3),
    },
    "model": {
        "variant": Key("seed", "seed: the paper as written; delaurier1993: DeLaurier's "
                       "original suction and stall criterion", choices=VARIANT_NAMES),
        "n_time_steps": Key(100, "uniform time steps per flap cycle", low=8, high=2000),
    },
    "power": {
        "alpha_e": _num(0.0, "Kurdi: share of negative power stored elastically", low=0,
                        high=1),
        "beta_e": _num(0.0, "Kurdi: share of the rest that costs dissipation", low=0,
                       high=1),
    },
    "body": {
        "drag_area_m2": _num(5e-4, "drag area Cd*A of the body without wings: body "
                             "drag D = 0.5*rho*U^2*CdA, for trim and thrust-to-drag",
                             low=0, high=10),
    },
    "optimizer": _optimizer_section(),
    "tracker": {
        "angle_noise_deg": _num(0.5, "flap-angle sensor noise (1 sigma)", low=1e-3,
                                high=45),
        "min_amplitude_deg": _num(3.0, "flap amplitude below which the wing glides",
                                  low=0.01, high=90, high_open=True),
        "min_frequency_hz": _num(0.5, "slowest flapping tracked; no turn for 1.5 of "
                                 "its periods means gliding", low=0.01, high=50),
        "max_frequency_hz": _num(20.0, "fastest flapping tracked", low=0.1, high=100),
        "frequency_rate_hz_per_s": _num(0.07, "filter tuning: how fast the rate of "
                                        "frequency change may itself change, Hz/s per "
                                        "sqrt(s) (steady ramps are followed at any rate)",
                                        low=1e-4, high=100),
        "max_gap_s": _num(0.25, "a longer gap between flap samples restarts the "
                          "tracker", low=1e-3, high=60),
        "cycle_tolerance": _num(0.005, "relative change of the tracked kinematics that "
                                "triggers a new cycle evaluation", low=1e-6, high=1),
        "harmonics": Key(3, "harmonics of the stroke tracked besides the fundamental "
                         "(k = 2 .. 1 + harmonics; 0: a sinusoid)", low=0, high=7),
        "gate_sigmas": _num(6.0, "a flap sample further than this many sigmas from what "
                            "the tracker predicts is rejected (and counted)", low=3,
                            high=100),
    },
    "inputs": {
        "flap_joint": Key("flap", "JointState joint whose position is the flap angle"),
        "frame_id": Key("base_link", "body frame (REP 103) of the published body-axis "
                        "wrenches"),
        "wind_frame_id": Key("wind", "frame of the wind-axis wrenches (x along the flight "
                             "path: thrust; z normal to it: lift)"),
        "input_thread": Key(True, "aero_node serves its sensor inputs on a thread of their "
                            "own, off the executor (saves a quarter of a core at 500 Hz); "
                            "read at start", read_only=True),
        "flap_warn_timeout_s": _num(0.05, "flap input age that warns", low=1e-3, high=3600),
        "flap_error_timeout_s": _num(0.2, "flap input age that stops estimates", low=1e-3,
                                     high=3600),
        "airspeed_warn_timeout_s": _num(0.5, "airspeed age that warns", low=1e-3,
                                        high=3600),
        "airspeed_error_timeout_s": _num(2.0, "airspeed age that stops estimates", low=1e-3,
                                         high=3600),
        "imu_timeout_s": _num(1.0, "imu age after which the angle of attack falls back to "
                              "kinematics.body_pitch_deg (and the accelerometer is not "
                              "used)", low=1e-3, high=3600),
        "velocity_timeout_s": _num(1.0, "climb-rate age after which level flight is "
                                   "assumed", low=1e-3, high=3600),
        "air_data_timeout_s": _num(5.0, "pressure/temperature age after which density "
                                   "falls back to air.density_kg_m3", low=1e-3, high=3600),
        "republish_rate_hz": _num(0.0, "aero_node reading MAVLink itself (mavlink.url): "
                                  "also publish the decoded inputs (flap_state, airspeed, "
                                  "...) at most this often each, for a bag (0: not)", low=0.01,
                                  high=1000, zero=True, read_only=True),
        "max_future_s": _num(0.5, "aero_node rejects (and counts) a sample stamped more "
                             "than this ahead of its clock", low=0, high=3600),
        "max_past_s": _num(5.0, "aero_node rejects (and counts) a sample stamped more "
                           "than this behind its clock", low=1e-3, high=86400),
    },
    "mavlink": {
        "url": Key("-", "MAVLink link or log that aero_node reads itself (in one process; "
                   "'-': it subscribes to the input topics) or mavlink_bridge publishes: "
                   "udpin:0.0.0.0:14550, tcp:host:port, /dev/ttyACM0,921600, or a "
                   ".tlog/.bin/.ulg file", max_chars=4096, read_only=True),
        "flap_source": Key("servo:1", "where the flap angle comes from: servo:N "
                           "(SERVO_OUTPUT_RAW/RCOU channel N), named:NAME "
                           "(NAMED_VALUE_FLOAT, rad) or rpm:N (RPM/ESC_TELEMETRY, integrated)"),
        "actuator_instance": Key(-1, "PX4 logs: the actuator_outputs instance of a servo:N "
                                 "flap source (-1: the first whose channel N carries a "
                                 "value)", low=-1, high=15),
        "system_id": Key(0, "vehicle system id to use (0: the first vehicle seen)", low=0,
                         high=255),
        "component_id": Key(0, "component id to use (0: any)", low=0, high=255),
        "servo_pwm_min_us": _num(1000.0, "servo calibration: PWM at servo_angle_min_deg",
                                 low=0, high=3000),
        "servo_pwm_max_us": _num(2000.0, "servo calibration: PWM at servo_angle_max_deg",
                                 low=0, high=3000),
        "servo_angle_min_deg": _num(-45.0, "servo calibration: flap angle at the min PWM",
                                    low=-90, high=90),
        "servo_angle_max_deg": _num(45.0, "servo calibration: flap angle at the max PWM",
                                    low=-90, high=90),
        "gear_ratio": _num(1.0, "rpm source: motor revolutions per flap cycle", low=1e-3,
                           high=1000),
        "crank_amplitude_deg": _num(30.0, "rpm source: flap amplitude of the crank", low=0,
                                    high=90),
        "crank_mean_deg": _num(0.0, "rpm source: mean flap angle of the crank", low=-90,
                               high=90),
        "max_time_jump_s": _num(5.0, "a log's clock jumping forward by more than this (or "
                                "back by more than 1 s) starts a new segment, once three "
                                "messages agree with the new time (fewer are corrupt stamps, "
                                "dropped); a log replay never waits longer", low=0.01,
                                high=86400),
        "replay_rate": _num(1.0, "mavlink_bridge log replay speed, times real time "
                            "(0: as fast as possible)", low=MIN_REPLAY_RATE, high=1000,
                            zero=True),
        "request_streams": Key(True, "mavlink_bridge announces itself (HEARTBEAT) and asks "
                               "the autopilot for mavlink.stream_rates (false: listen "
                               "only, e.g. beside a ground station)", read_only=True),
        "stream_rates": Key(["flap:200", "ATTITUDE:50", "VFR_HUD:10", "SCALED_IMU:50",
                             "SCALED_PRESSURE:10"],
                            "messages requested of the autopilot, as MESSAGE:RATE_HZ "
                            "(flap: the flap source's message)", kind_name="stream_rates",
                            read_only=True),
        "forward_url": Key("-", "a second MAVLink endpoint (udpout:127.0.0.1:14550 for a "
                           "ground station or MAVROS) that every message of the live link "
                           "is forwarded to, and whose messages go to the autopilot ('-': "
                           "none)", max_chars=4096, read_only=True),
        "time_stamps": Key("autopilot", "live samples stamped with the message's autopilot "
                           "time, mapped to this clock, or with the receive time",
                           choices=("autopilot", "receive"), read_only=True),
    },
    "calibration": {
        "time_constant_s": _num(30.0, "forgetting time of the calibration from flight "
                                "(recursive least squares over cycle means)", low=0.1,
                                high=86400),
        "apply": Key(False, "scale the published lift with the calibration's lift factor "
                     "while the fit is trusted (within its bounds and consistent; else the "
                     "model's lift is published and diagnostics say why)"),
        "lift_factor_range": Key([0.5, 2.0], "the lift factors a fit may have: one outside "
                                 "is refused, never applied (an accelerometer upside down "
                                 "gives about -1)", length=2, low=0.01, high=100),
        "gate_sigmas": _num(4.0, "a cycle whose measured force is further than this many "
                            "sigmas from the fit's prediction is set aside, not fitted",
                            low=1, high=100),
    },
    "synthetic": {
        "lift_factor": _num(1.0, "make-log/demo: the truth aircraft's lift over the "
                            "model's (its accelerometer shows it)", low=0.01, high=10),
        "drag_area_m2": _num(5e-4, "make-log/demo: the truth aircraft's body drag area",
                             low=0, high=10),
    },
    "diagnostics": {
        "min_airspeed_m_s": _num(2.0, "airspeed below which the envelope is an error",
                                 low=0, high=MAX_AIRSPEED),
        "max_reduced_frequency": _num(1.5, "largest root-chord k = w*c0/(2U) the model is "
                                      "trusted at", low=0.01, high=100),
        "max_flap_amplitude_deg": _num(60.0, "largest flap amplitude the model is trusted at",
                                       low=0.1, high=90),
        "stall_warn_fraction": _num(0.3, "stalled share of the span that warns", low=0,
                                    high=1),
        "lift_margin_warn": _num(0.0, "warn when L/W - 1 is below this", low=-1, high=10),
        "accelerometer_warn_share": _num(0.1, "model vs accelerometer: residual of the "
                                         "cycle-mean force, as a share of the weight, "
                                         "that warns", low=1e-3, high=10),
        "rate_hz": _num(1.0, "diagnostics publishing rate", low=0.01, high=100),
        "mean_rate_hz": _num(10.0, "publishing rate of the cycle means and strip markers",
                                low=0.01, high=100),
    },
}


def _yaml11_number(value: Any) -> Any:
    """PyYAML follows YAML 1.1, which reads ``1e-6`` (no dot) as a string; ROS's
    parser and people read it as a number, and so do we."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _wrong(name: str, key: Key, value: Any) -> ConfigError:
    return ConfigError(f"{name}: got {_excerpt(value)}, expected {key.allowed()}")


def _check_number(name: str, key: Key, value: Any) -> Any:
    given = value
    value = _yaml11_number(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _wrong(name, key, given)
    # Range first, on the float: an integer key given 1e308 is out of range,
    # not a 309-digit integer.
    if not math.isfinite(value) or not key.in_range(float(value)):
        raise _wrong(name, key, given)
    if key.kind is int:
        if isinstance(value, float):
            if not value.is_integer():
                raise _wrong(name, key, given)
            value = int(value)
        return value
    return float(value)


def _check_list(name: str, key: Key, value: Any) -> list:
    wrong = _wrong(name, key, value)
    if not isinstance(value, (list, tuple)):
        raise wrong
    if key.length is not None and len(value) != key.length:
        raise wrong
    if len(value) > max(key.max_items, len(key.choices or ())):
        raise wrong
    if key.choices is not None:
        if any(item not in key.choices for item in value) or len(set(value)) != len(value):
            raise wrong
        return list(value)
    if key.length is None and len(value) < 2:
        raise wrong
    value = [_yaml11_number(item) for item in value]
    for item in value:
        if isinstance(item, bool) or not isinstance(item, (int, float)) \
                or not math.isfinite(item) or not key.in_range(item):
            raise wrong
    return [float(item) for item in value]


def _check_stream_rates(name: str, key: Key, value: Any) -> list[str]:
    """MESSAGE:RATE_HZ strings, as given (a ROS string array)."""
    wrong = ConfigError(f"{name}: got {_excerpt(value)}, expected {key.allowed()}")
    if not isinstance(value, (list, tuple)) or len(value) > len(STREAM_MESSAGES):
        raise wrong
    seen = set()
    for item in value:
        message, _, rate = item.partition(":") if isinstance(item, str) else ("", "", "")
        try:
            hz = float(rate)
        except ValueError:
            raise wrong from None
        if (message not in STREAM_MESSAGES or message in seen or not math.isfinite(hz)
                or not MIN_STREAM_RATE <= hz <= MAX_STREAM_RATE):
            raise wrong
        seen.add(message)
    return list(value)


def stream_rates(value: list[str]) -> dict[str, float]:
    """mavlink.stream_rates, as validated, as {message: rate_hz}."""
    return {item.partition(":")[0]: float(item.partition(":")[2]) for item in value}


def _check_harmonics(name: str, key: Key, value: Any) -> list[float]:
    """[k, h, p_deg] triples, nested or flat; returned flat, as floats (the
    form a ROS double-array parameter has), in order of k."""
    wrong = ConfigError(f"{name}: got {_excerpt(value)}, expected {key.allowed()}")
    if value is None:  # null; and rcl reads an empty sequence in a params file as unset
        return []
    if not isinstance(value, (list, tuple)) or len(value) > 3 * MAX_HARMONIC_TERMS:
        raise wrong
    if all(isinstance(item, (list, tuple)) for item in value):
        if any(len(item) != 3 for item in value):
            raise wrong
        flat = [x for item in value for x in item]
    else:
        flat = list(value)
    if len(flat) % 3:
        raise wrong
    flat = [_yaml11_number(x) for x in flat]
    if any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
           for x in flat):
        raise wrong
    if flat == [0, 0, 0]:  # "none" as a ROS parameter can say it (no typed empty array)
        return []
    triples = [tuple(float(x) for x in flat[i:i + 3]) for i in range(0, len(flat), 3)]
    orders = [k for k, _, _ in triples]
    if (any(not k.is_integer() or not HARMONIC_ORDERS[0] <= k <= HARMONIC_ORDERS[1]
            for k in orders) or len(set(orders)) != len(orders)
            or any(abs(h) > MAX_HARMONIC or abs(p) > 360 for _, h, p in triples)):
        raise wrong
    return [x for triple in sorted(triples) for x in triple]


def harmonic_triples(flat: list[float]) -> tuple[tuple[int, float, float], ...]:
    """kinematics.flap_harmonics, as validated (flat), as (k, h_k, p_k_deg)."""
    return tuple((int(flat[i]), flat[i + 1], flat[i + 2]) for i in range(0, len(flat), 3))


def _excerpt(value: Any, limit: int = 80) -> str:
    """A value as an error quotes it: its repr, cut short."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def validate_value(name: str, value: Any) -> Any:
    """Check one dotted key and its value; return the value in its schema type."""
    section, _, leaf = name.partition(".")
    if section not in SCHEMA:
        raise ConfigError(f"{name}: unknown section {section!r}; sections are "
                          + ", ".join(SCHEMA))
    keys = SCHEMA[section]
    if leaf not in keys:
        raise ConfigError(f"{name}: unknown key; {section} has " + ", ".join(keys))
    key = keys[leaf]
    if key.kind_name == "harmonics":
        return _check_harmonics(name, key, value)
    if key.kind_name == "stream_rates":
        return _check_stream_rates(name, key, value)
    if key.kind is list:
        return _check_list(name, key, value)
    if key.choices is not None:
        if not isinstance(value, str) or value not in key.choices:
            raise _wrong(name, key, value)
        return value
    if key.kind is bool:
        if not isinstance(value, bool):
            raise _wrong(name, key, value)
        return value
    if key.kind is str:
        if (not isinstance(value, str) or not value or len(value) > key.max_chars
                or not value.isprintable()):
            raise _wrong(name, key, value)
        return value
    return _check_number(name, key, value)


def stroke_reach_deg(kinematics: Mapping[str, Any], flap_amplitude_deg: float) -> float:
    """The largest |flap angle| the stroke can reach [deg]: |m| + beta0*(1 +
    sum |h_k|), a bound that the harmonics' phases may not attain."""
    harmonics_sum = sum(abs(h) for h in kinematics["flap_harmonics"][1::3])
    return abs(kinematics["flap_mean_deg"]) + flap_amplitude_deg * (1.0 + harmonics_sum)


def check_consistency(values: Mapping[str, Mapping[str, Any]]) -> None:
    """Rules that involve more than one key."""
    opt = values["optimizer"]
    for name in DESIGN_VARIABLES:
        low, high = opt[f"{name}_bounds"]
        kinematics_key = SCHEMA["kinematics"][name]
        for bound in (low, high):
            if not kinematics_key.in_range(bound):
                raise ConfigError(f"optimizer.{name}_bounds: got {[low, high]!r}, expected "
                                  f"bounds within kinematics.{name}'s "
                                  f"{kinematics_key.allowed()}")
        if not low < high:
            raise ConfigError(f"optimizer.{name}_bounds: got {[low, high]!r}, expected "
                              "lower < upper")
        initial = opt[f"{name}_initial"]
        if not low <= initial <= high:
            raise ConfigError(f"optimizer.{name}_initial: got {initial!r}, expected a value "
                              f"within optimizer.{name}_bounds [{low:g}, {high:g}]")

    kinematics = values["kinematics"]
    tip_twist = abs(kinematics["twist_rate_deg_per_m"]) * values["wing"]["span_m"] / 2
    if tip_twist >= 90.0:
        raise ConfigError(
            f"kinematics.twist_rate_deg_per_m: got {kinematics['twist_rate_deg_per_m']!r}, "
            f"expected a dynamic twist at the tip |theta0|*b/2 below 90 deg (it is "
            f"{tip_twist:.0f} deg on this {values['wing']['span_m']:g} m wing)")
    # The tip's largest flapping speed, beta' * b/2 with |beta'| <= beta0*w*(1 +
    # sum k |h_k|): an ornithopter's wing tip stays far below the speed of sound.
    harmonics = kinematics["flap_harmonics"]
    rate_bound = 1.0 + sum(abs(k * h) for k, h in zip(harmonics[0::3], harmonics[1::3],
                                                      strict=True))
    tip_speed = (2 * math.pi * kinematics["frequency_hz"] * math.radians(
        kinematics["flap_amplitude_deg"]) * rate_bound * values["wing"]["span_m"] / 2)
    if tip_speed > MAX_AIRSPEED:
        raise ConfigError(
            f"kinematics.frequency_hz: got {kinematics['frequency_hz']!r}, expected the "
            f"wing tip's flapping speed at most {MAX_AIRSPEED:g} m/s (it reaches "
            f"{tip_speed:.0f} m/s with this amplitude and span)")
    reduced = (math.pi * kinematics["frequency_hz"] * values["wing"]["root_chord_m"]
               / kinematics["airspeed_m_s"])
    if reduced > MAX_REDUCED_FREQUENCY:
        raise ConfigError(
            f"kinematics.frequency_hz: got {kinematics['frequency_hz']!r}, expected a reduced "
            f"frequency k = pi*f*c0/U of at most {MAX_REDUCED_FREQUENCY:g} (it is "
            f"{reduced:.3g} at U = {kinematics['airspeed_m_s']:g} m/s, c0 = "
            f"{values['wing']['root_chord_m']:g} m): quasi-steady strip theory does not "
            "reach that far")
    reach = stroke_reach_deg(kinematics, kinematics["flap_amplitude_deg"])
    if kinematics["flap_harmonics"] and reach >= 90.0:
        raise ConfigError(
            f"kinematics.flap_harmonics: got {_excerpt(kinematics['flap_harmonics'])}, "
            f"expected a stroke within +-90 deg: |flap_mean_deg| + flap_amplitude_deg*(1 + "
            f"sum |h_k|) is {reach:.1f} deg")

    parse_flap_source(values["mavlink"]["flap_source"])
    mav = values["mavlink"]
    if mav["servo_pwm_min_us"] == mav["servo_pwm_max_us"]:
        raise ConfigError("mavlink.servo_pwm_max_us: must differ from mavlink.servo_pwm_min_us "
                          f"({mav['servo_pwm_min_us']!r})")
    tracker, inputs = values["tracker"], values["inputs"]
    if tracker["min_frequency_hz"] >= tracker["max_frequency_hz"]:
        raise ConfigError(f"tracker.min_frequency_hz: got {tracker['min_frequency_hz']!r}, "
                          "expected less than tracker.max_frequency_hz "
                          f"({tracker['max_frequency_hz']!r})")
    for name in ("flap", "airspeed"):
        warn, error = inputs[f"{name}_warn_timeout_s"], inputs[f"{name}_error_timeout_s"]
        if warn >= error:
            raise ConfigError(f"inputs.{name}_warn_timeout_s: got {warn!r}, expected less "
                              f"than inputs.{name}_error_timeout_s ({error!r})")
    low, high = values["calibration"]["lift_factor_range"]
    if not low < 1.0 < high:
        raise ConfigError(f"calibration.lift_factor_range: got {[low, high]!r}, expected "
                          "lower < 1 < upper (the model itself, a lift factor of 1, is the "
                          "prior)")
    airfoil = values["airfoil"]
    if airfoil["alpha_stall_min_deg"] >= airfoil["alpha_stall_max_deg"]:
        raise ConfigError(
            "airfoil.alpha_stall_min_deg: got "
            f"{airfoil['alpha_stall_min_deg']!r}, expected less than "
            f"airfoil.alpha_stall_max_deg ({airfoil['alpha_stall_max_deg']!r})"
        )


def parse_flap_source(spec: str) -> tuple[str, int | str]:
    """``servo:3`` -> ("servo", 3); ``named:FLAP`` -> ("named", "FLAP"): a kind
    of orni_aero.flap_sources and its argument."""
    parsed = flap_sources.parse(spec)
    if parsed is None:
        raise ConfigError(f"mavlink.flap_source: got {_excerpt(spec)}, expected "
                          f"{flap_sources.FLAP_SOURCE_FORMS}")
    return parsed


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``section.key=value``; the value is read as YAML (``5``, ``0.4``,
    ``seed``, ``[0.08, 0.05]``)."""
    name, sep, raw = text.partition("=")
    if not sep or "." not in name:
        raise ConfigError(f"{_excerpt(text)}: expected section.key=value")
    return name.strip(), read_yaml(raw, name.strip())


#: Bounds on what a configuration file may hold: its size, and the nodes of
#: its document with every alias expanded (a 300-byte "billion laughs" file
#: of nested aliases otherwise expands to gigabytes when validated or quoted).
MAX_CONFIG_BYTES = 1 << 20
MAX_YAML_NODES = 100_000
MAX_YAML_DEPTH = 32


def read_yaml_file(path: str | Path) -> Any:
    """A YAML file's document, or a ConfigError that says why not (unreadable,
    too large, not UTF-8, not YAML, too deep or too many nodes)."""
    try:
        with open(path, "rb") as stream:
            data = stream.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    if len(data) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{path}: larger than {MAX_CONFIG_BYTES // 1024} KiB: not a "
                          "configuration file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start}): not a "
                          "configuration file") from None
    return read_yaml(text, str(path))


def read_yaml(text: str, where: str) -> Any:
    """One YAML document, as yaml.safe_load reads it, after checking that it
    expands to at most MAX_YAML_NODES nodes, MAX_YAML_DEPTH deep."""
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_expansion(node, where)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        reason = " ".join(str(exc).split())
        reason = reason if len(reason) <= 200 else reason[:197] + "..."
        raise ConfigError(f"{where}: not valid YAML: {reason}") from None
    except RecursionError:  # PyYAML's composer recurses per level, before our check
        raise ConfigError(f"{where}: nested deeper than {MAX_YAML_DEPTH} levels: not a "
                          "configuration") from None
    finally:
        loader.dispose()


def _check_expansion(root: yaml.Node, where: str) -> None:
    sizes: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded nodes, depth)
    open_nodes: set[int] = set()

    def visit(node: yaml.Node, depth: int) -> tuple[int, int]:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in open_nodes:
            raise ConfigError(f"{where}: a recursive alias: not a configuration")
        if depth > MAX_YAML_DEPTH:
            raise ConfigError(f"{where}: nested deeper than {MAX_YAML_DEPTH} levels: not "
                              "a configuration")
        open_nodes.add(key)
        if isinstance(node, yaml.MappingNode):
            children = [child for pair in node.value for child in pair]
        elif isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        else:
            children = []
        total, height = 1, 1
        for child in children:
            size, child_height = visit(child, depth + 1)
            total += size
            height = max(height, child_height + 1)
            if total > MAX_YAML_NODES:
                raise ConfigError(f"{where}: more than {MAX_YAML_NODES} values once its "
                                  "aliases are expanded: not a configuration")
        open_nodes.discard(key)
        sizes[key] = (total, height)
        return sizes[key]

    visit(root, 0)


class Section(Mapping[str, Any]):
    """Read-only view of one section: ``cfg.wing.span_m`` or ``cfg['wing']['span_m']``."""

    def __init__(self, name: str, values: dict[str, Any]):
        self._name = name
        self._values = values

    def __getattr__(self, leaf: str) -> Any:
        try:
            return self._values[leaf]
        except KeyError:
            raise AttributeError(f"{self._name}.{leaf}") from None

    def __getitem__(self, leaf: str) -> Any:
        return self._values[leaf]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"Section({self._name}, {self._values!r})"


class Config(Mapping[str, Section]):
    """A complete, validated configuration. Immutable: :meth:`with_values`
    returns a new one."""

    def __init__(self, values: Mapping[str, Mapping[str, Any]] | None = None):
        merged = {sec: {leaf: copy.copy(k.default) for leaf, k in keys.items()}
                  for sec, keys in SCHEMA.items()}
        for section, leaves in (values or {}).items():
            if not isinstance(leaves, Mapping):
                raise ConfigError(f"{_excerpt(section)}: expected a mapping of keys, got "
                                  f"{_excerpt(leaves)}")
            for leaf, value in leaves.items():
                name = f"{section}.{leaf}"
                merged[section][leaf] = validate_value(name, value)
        check_consistency(merged)
        self._values = merged

    # Mapping protocol over sections
    def __getitem__(self, section: str) -> Section:
        return Section(section, self._values[section])

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __getattr__(self, section: str) -> Section:
        if section.startswith("_"):
            raise AttributeError(section)
        try:
            return Section(section, self._values[section])
        except KeyError:
            raise AttributeError(section) from None

    def get(self, name: str, default: Any = None) -> Any:  # type: ignore[override]
        section, _, leaf = name.partition(".")
        return self._values.get(section, {}).get(leaf, default)

    def with_values(self, updates: Mapping[str, Any]) -> Config:
        """A new Config with dotted keys replaced, validated as a whole."""
        nested = self.to_dict()
        for name, value in updates.items():
            validate_value(name, value)
            section, _, leaf = name.partition(".")
            nested[section][leaf] = value
        return Config(nested)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return copy.deepcopy(self._values)

    def flat(self) -> dict[str, Any]:
        """Dotted names to values, as ROS parameters see them."""
        return {f"{s}.{k}": copy.copy(v) for s, leaves in self._values.items()
                for k, v in leaves.items()}

    def __repr__(self) -> str:
        return f"Config({self._values!r})"


def schema_markdown() -> str:
    """The schema as the Markdown table of docs/configuration.md (a test
    keeps the two the same): key, default, what is allowed, meaning."""
    def cell(text: Any) -> str:
        return str(text).replace("|", "\\|")

    rows = ["| key | default | allowed | meaning |", "|---|---|---|---|"]
    for section, keys in SCHEMA.items():
        for leaf, key in keys.items():
            default = key.default
            if isinstance(default, bool):
                default = str(default).lower()
            elif isinstance(default, float):
                default = f"{default:g}"
            rows.append(f"| `{section}.{leaf}` | {cell(default)} | {cell(key.allowed())} | "
                        f"{cell(key.help)} |")
    return "\n".join(rows) + "\n"


#: Node names in a ROS params file that apply to every node (rcl's wildcards).
WILDCARD_NODES = ("/**", "/*", "**", "*")


def load_config(path: str | Path | None = None,
                overrides: list[str] | tuple[str, ...] = (),
                node: str | None = None) -> Config:
    """Read a YAML file (or the defaults when ``path`` is None), then apply
    ``section.key=value`` overrides in order. A ROS params file is read as
    rcl reads it for the node named ``node``: the wildcard sections
    (``/**``), then the node's own (``node``, ``/node``, ``/**/node``)."""
    values: dict[str, Any] = {}
    if path is not None:
        loaded = read_yaml_file(path)
        if loaded is None:
            loaded = {}
        if not isinstance(loaded, dict):
            raise ConfigError(f"{path}: expected a mapping of sections at the top level")
        values = _node_parameters(loaded, node, path) if _is_params_file(loaded) else loaded
    cfg = Config(values)
    if overrides:
        cfg = cfg.with_values(dict(parse_override(o) for o in overrides))
    return cfg


def _is_params_file(loaded: dict) -> bool:
    return any(isinstance(v, dict) and "ros__parameters" in v for v in loaded.values())


def _node_parameters(loaded: dict, node: str | None, path) -> dict:
    """The sections a ROS params file gives one node, merged key by key as
    rcl merges them: wildcard nodes first, then the node's own section."""
    own = () if node is None else (node, f"/{node}", f"/**/{node}")
    nested: dict = {}
    for names in (WILDCARD_NODES, own):
        for name in names:
            section = loaded.get(name)
            if not isinstance(section, dict) or "ros__parameters" not in section:
                continue
            params = section["ros__parameters"]
            if params is None:  # "ros__parameters:" with nothing under it
                continue
            if not isinstance(params, dict):
                raise ConfigError(f"{path}: {name}: ros__parameters must be a mapping of "
                                  f"parameters, got {type(params).__name__}")
            for key, value in params.items():
                if not isinstance(key, str):
                    raise ConfigError(f"{path}: {name}: parameter names are text, got "
                                      f"{key!r}")
                if isinstance(value, dict):  # nested YAML form
                    for leaf, leaf_value in value.items():
                        nested.setdefault(key, {})[str(leaf)] = leaf_value
                elif "." in key:  # flat dotted form
                    section_name, _, leaf = key.partition(".")
                    nested.setdefault(section_name, {})[leaf] = value
                elif key not in ("use_sim_time",):
                    raise ConfigError(f"{key}: unknown parameter")
    return nested
