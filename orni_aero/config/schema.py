# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The schema: every key once, with its type, default, range and meaning
(:data:`SCHEMA`), the limits the checks use, and the schema as the Markdown
table of docs/configuration.md."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from orni_aero.errors import InputError
from orni_aero.flap_sources import FLAP_SOURCE_FORMS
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
    mavlink: str | None = None  # its MAVLink parameter id (link.parameters), if any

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
#: source's message), and the rates it may ask for [Hz]: every MAVLink
#: carrier of the inputs table (onboard/inputs.py, a layer above this one;
#: test_inputs_table keeps the two equal).
STREAM_MESSAGES = ("flap", "ATTITUDE", "VFR_HUD", "SCALED_IMU", "SCALED_IMU2", "HIGHRES_IMU",
                   "SCALED_PRESSURE", "AIRSPEED", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                   "SYS_STATUS", "BATTERY_STATUS", "AOA_SSA")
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
        "lift_factor": _num(1.0, "the flown aircraft's lift over the strip theory's "
                            "(orni-aero identify fits it; 1: the model alone)", low=0.1,
                            high=10),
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
    "drive": {
        "efficiency": _num(0.0, "the drive's (motor, gearbox, crank) shaft power over its "
                           "electrical power (orni-aero identify fits it; 0: no drive "
                           "configured)", low=0.01, high=1, zero=True),
        "idle_power_w": _num(0.0, "the drive's electrical draw beyond shaft/efficiency "
                             "[W]: electrical = shaft / efficiency + idle", low=0, high=1e5),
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
        "wakeup_interval_s": _num(0.004, "the input thread's shortest time between two "
                                  "wake-ups: the messages that came meanwhile are all taken "
                                  "at the next (less CPU per sample at hundreds a second; "
                                  "at most this much latency added; 0: a wake-up per "
                                  "message); read at start", low=1e-4, high=0.1, zero=True,
                                  read_only=True),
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
                   ".tlog/.bin/.ulg file or a rosbag2 bag of the input topics",
                   max_chars=4096, read_only=True),
        "flap_source": Key("servo:1", "where the flap angle comes from: "
                           + FLAP_SOURCE_FORMS),
        "actuator_instance": Key(-1, "PX4 logs: the actuator_outputs instance of a servo:N "
                                 "flap source (-1: the first whose channel N carries a "
                                 "value)", low=-1, high=15),
        "system_id": Key(0, "vehicle system id to use (0: the first vehicle seen)", low=0,
                         high=255),
        "component_id": Key(0, "component id to use (0: any)", low=0, high=255),
        "source_system": Key(0, "the system id the node sends with (0: the vehicle's, from "
                             "its HEARTBEAT; before it is heard, 254)", low=0, high=255,
                             read_only=True),
        "source_component": Key(191, "the component id the node sends with (191: "
                                "MAV_COMP_ID_ONBOARD_COMPUTER)", low=1, high=255,
                                read_only=True),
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
        "udp_peers": Key("-", "a udpin mavlink.url: once the autopilot is heard the node "
                         "sends to its address alone and drops datagrams from any other; "
                         "these HOST:PORT addresses (comma-separated) are heard and sent to "
                         "as well ('-': none)", max_chars=4096, read_only=True),
        "signing.key_file": Key("-", "MAVLink 2 signing: a file holding the key, as a "
                                "passphrase (hashed with SHA-256, as MAVProxy's 'signing "
                                "setup' and Mission Planner do) or 64 hex digits; every frame "
                                "the node sends is signed ('-': unsigned). The key itself is "
                                "never a parameter", max_chars=4096, read_only=True),
        "signing.link_id": Key(0, "the link id of the node's signed frames", low=0,
                               high=255, read_only=True),
        "signing.require_signed": Key(False, "drop (and count) unsigned frames from the "
                                      "autopilot and from forward_url's endpoint (needs "
                                      "signing.key_file)", read_only=True),
        "forward_to_autopilot": Key(True, "what forward_url's endpoint sends goes to the "
                                    "autopilot, as a router does (false: the endpoint only "
                                    "listens)", read_only=True),
        "log_time_stamps": Key("logged", "a .tlog replayed: its messages stamped with their "
                               "logging time, or (autopilot) with their autopilot time mapped "
                               "to the logging clock as aero_node stamps them live (a ground "
                               "station's logging times carry the radio's jitter)",
                               choices=("logged", "autopilot")),
        "time_stamps": Key("autopilot", "live samples stamped with the message's autopilot "
                           "time, mapped to this clock, or with the receive time",
                           choices=("autopilot", "receive"), read_only=True),
    },
    "telemetry": {
        "rate_hz": _num(2.0, "aero_node on a live mavlink.url: the cycle means sent to the "
                        "autopilot (and forward_url) as NAMED_VALUE_FLOAT this often "
                        "(0: none)", low=0.01, high=50, zero=True, mavlink="AERO_TLM_RATE"),
        "max_bytes_per_s": _num(640.0, "the downlink's budget: a rate whose values need "
                                "more is refused at start (a ninth of a 57600-baud radio)",
                                low=1, high=1e6, read_only=True, mavlink="AERO_TLM_BUDGET"),
        "stall_warning": _num(0.3, "a STATUSTEXT warning when the cycle's stalled share of "
                              "the span exceeds this", low=0, high=1,
                              mavlink="AERO_STALL_WARN"),
        "statustext_min_interval_s": _num(5.0, "at most one STATUSTEXT of a kind this often",
                                          low=0, high=3600, mavlink="AERO_TXT_INTVL"),
    },
    "calibration": {
        "time_constant_s": _num(30.0, "forgetting time of the calibration from flight "
                                "(recursive least squares over cycle means)", low=0.1,
                                high=86400, mavlink="AERO_CAL_TAU"),
        "apply": Key(False, "scale the published lift with the calibration's lift factor "
                     "while the fit is trusted (within its bounds and consistent; else the "
                     "model's lift is published and diagnostics say why)",
                     mavlink="AERO_CAL_APPLY"),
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
        "drive_efficiency": _num(0.0, "make-log: the truth drive's efficiency (0: no "
                                 "battery in the log)", low=0.01, high=1, zero=True),
        "idle_power_w": _num(0.0, "make-log: the truth drive's idle draw [W]", low=0,
                             high=1e5),
        "battery_voltage_v": _num(7.4, "make-log: the battery's voltage [V]", low=0.1,
                                  high=1000),
    },
    "diagnostics": {
        "min_airspeed_m_s": _num(2.0, "airspeed below which the envelope is an error",
                                 low=0, high=MAX_AIRSPEED),
        "max_reduced_frequency": _num(1.5, "largest root-chord k = w*c0/(2U) the model is "
                                      "trusted at", low=0.01, high=100),
        "max_flap_amplitude_deg": _num(60.0, "largest flap amplitude the model is trusted at",
                                       low=0.1, high=90),
        "max_sideslip_deg": _num(10.0, "largest sideslip (a vane's, on the sideslip input) "
                                 "the model, which assumes symmetric flight, is trusted at",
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


def schema_markdown() -> str:
    """The schema as the Markdown table of docs/configuration.md (a test
    keeps the two the same): key, default, what is allowed, meaning, and
    its MAVLink parameter id (the node's parameter protocol)."""
    def cell(text: Any) -> str:
        return str(text).replace("|", "\\|")

    rows = ["| key | default | allowed | meaning | MAVLink |", "|---|---|---|---|---|"]
    for section, keys in SCHEMA.items():
        for leaf, key in keys.items():
            default = key.default
            if isinstance(default, bool):
                default = str(default).lower()
            elif isinstance(default, float):
                default = f"{default:g}"
            mavlink = f"`{key.mavlink}`" + (" (read-only)" if key.read_only else "") \
                if key.mavlink else ""
            rows.append(f"| `{section}.{leaf}` | {cell(default)} | {cell(key.allowed())} | "
                        f"{cell(key.help)} | {mavlink} |")
    return "\n".join(rows) + "\n"
