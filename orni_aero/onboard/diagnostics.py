# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The estimator's diagnostic statuses, as diagnostic_msgs/DiagnosticStatus
carries them: (task, level, message, values). No ROS here; aero_node turns
them into messages named ``"<node name>: <task>"`` as diagnostic_updater
names them (:func:`named`), and a replay's bag records them so.

The policy of what a missing estimate means is here too
(:func:`with_estimate_policy`): a status that says OK while nothing is
published would be a lie.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from orni_aero.onboard.inputs import INPUTS as INPUT_TABLE
from orni_aero.onboard.tracker import TrackerState, samples_a_cycle

if TYPE_CHECKING:
    from orni_aero.onboard.estimator import EstimatorSnapshot
    from orni_aero.timing import StampGate

# Diagnostic levels, as diagnostic_msgs/DiagnosticStatus has them.
OK, WARN, ERROR, STALE = 0, 1, 2, 3
INPUTS = "inputs"
#: The inputs status's message when nothing is wrong.
FRESH = "all inputs fresh"

#: (name, level, message, values)
Status = tuple[str, int, str, dict[str, str]]


def named(statuses: list[Status], node_name: str) -> list[Status]:
    """The statuses named as diagnostic_updater names a node's tasks,
    ``"<node name>: <task>"``, so that two nodes in two namespaces publish
    statuses that are told apart."""
    return [(f"{node_name}: {task}", level, message, values)
            for task, level, message, values in statuses]


def estimator_statuses(snapshot: EstimatorSnapshot) -> list[Status]:
    """Every status of the estimator, from its snapshot
    (``AeroEstimator.snapshot(now)``)."""
    return [inputs_status(snapshot), tracker_status(snapshot),
            envelope_status(snapshot), performance_status(snapshot),
            accelerometer_status(snapshot), calibration_status(snapshot)]


def inputs_status(snapshot: EstimatorSnapshot) -> Status:
    """Freshness and validity of each input, and what stands in for the
    optional ones."""
    now = snapshot.now
    values, level, problems = {}, OK, []
    for i in INPUT_TABLE:  # every input's age and latest value, as the estimator holds it
        sample = snapshot.latest[i.kind]
        age = sample.age(now)
        values[f"{i.kind} age [s]"] = "never" if math.isinf(age) else f"{age:.3f}"
        if not math.isinf(age):
            values[f"latest {i.kept}"] = described(sample.value)
    for name in ("flap", "airspeed"):
        input_level, problem = input_judgement(snapshot, name)
        if problem:
            level, problems = max(level, input_level), problems + [problem]
    for name, rate in snapshot.rates.items():
        values[f"{name} rate [Hz]"] = f"{rate:.1f}"
    rate_level, rate_problem, needed = flap_rate_check(snapshot)
    values["flap rate needed [Hz]"] = f"{needed:.1f}"
    if rate_problem:
        level, problems = max(level, rate_level), problems + [rate_problem]
    imu_fresh, air_fresh = snapshot.imu_fresh, snapshot.air_data_fresh
    climb_fresh = snapshot.climb_fresh
    values["body pitch source"] = "imu" if imu_fresh else "parameter"
    values["flight path source"] = "climb rate" if climb_fresh else "level flight assumed"
    values["density source"] = "air data" if air_fresh else "parameter"
    c = snapshot.counters
    values.update({"rejected flap samples": str(c.rejected_flap),
                   "flap samples missing (gaps in their stamps)": str(c.missing_flap),
                   **{f"invalid {kind} samples": str(n)
                      for kind, n in c.invalid_by_input().items()},
                   "model failures": str(c.model_failures),
                   "tracker restarts": str(snapshot.tracker_restarts)})
    # A configured value standing in for an input that came and went stale
    # is a WARN naming the input: the estimates are made, but of a value the
    # flight may no longer have (its pitch, its air). One never heard is the
    # configuration's assumption, said at OK.
    for fresh, heard, stale, assumed in (
            (imu_fresh, snapshot.imu_heard, "imu stale: angle of attack from "
             "kinematics.body_pitch_deg", "no imu: angle of attack from "
             "kinematics.body_pitch_deg"),
            (air_fresh, snapshot.air_data_heard, "air data stale: density from "
             "air.density_kg_m3", None),
            (climb_fresh or not imu_fresh, snapshot.climb_heard, "climb rate stale: level "
             "flight assumed (angle of attack = attitude pitch)", "no climb rate: level "
             "flight assumed (angle of attack = attitude pitch)")):
        if fresh:
            continue
        if heard:
            level, problems = max(level, WARN), problems + [stale]
        elif assumed and level == OK:
            problems.append(assumed)
    message = "; ".join(problems) if problems else FRESH
    return (INPUTS, level, message, values)


def described(value) -> str:
    """A sample's value (a number or a tuple of them) in a diagnostic value."""
    if isinstance(value, tuple):
        return ", ".join(f"{v:.6g}" for v in value)
    return f"{value:.6g}"


def input_judgement(snapshot: EstimatorSnapshot, name: str) -> tuple[int, str | None]:
    """(level, problem or None) of the flap ("flap") or the airspeed
    ("airspeed") input: ERROR never heard, invalid or older than its error
    timeout; WARN older than its warn timeout. The inputs status and what
    the pilot is told (:func:`pilot_conditions`) both judge by it."""
    inputs = snapshot.cfg.inputs
    sample = getattr(snapshot, name)
    warn, error = ((inputs.flap_warn_timeout_s, inputs.flap_error_timeout_s) if name == "flap"
                   else (inputs.airspeed_warn_timeout_s, inputs.airspeed_error_timeout_s))
    age = sample.age(snapshot.now)
    if math.isinf(age):
        return ERROR, f"no {name} input"
    if name == "airspeed" and not sample.valid:
        return ERROR, f"airspeed invalid ({sample.value!r} m/s)"
    if age > error:
        return ERROR, f"{name} stale"
    if age > warn:
        return WARN, f"{name} late"
    return OK, None


def pilot_conditions(snapshot: EstimatorSnapshot) -> list[tuple[str, int, str]]:
    """The conditions a pilot must hear of (the downlink's STATUSTEXTs), as
    (kind, level, text), judged as the statuses judge them: the flap input
    lost and the airspeed missing where :func:`input_judgement` says ERROR,
    the tracker's lock lost where :func:`tracker_status` is not OK (a glide
    is no lost lock), a calibration refused where :func:`calibration_status`
    is ERROR; and stall above telemetry.stall_warning (WARN), the pilot's
    own threshold. Each text fits a STATUSTEXT with its prefix."""
    estimate = snapshot.last_estimate
    stall = estimate.cycle.stall_fraction if estimate is not None else 0.0
    flap_level, _ = input_judgement(snapshot, "flap")
    airspeed_level, _ = input_judgement(snapshot, "airspeed")
    return [
        ("stall", WARN, f"stall {stall:.0%} of the span")
        if snapshot.estimating and stall > snapshot.cfg.telemetry.stall_warning
        else ("stall", OK, "stall over"),
        ("calibration", ERROR, "calibration refused")
        if calibration_status(snapshot)[1] == ERROR else ("calibration", OK, "calibration trusted"),
        ("flap", ERROR, "flap input lost") if flap_level == ERROR
        else ("flap", OK, "flap input back"),
        ("tracker", OK, "tracker locked") if tracker_status(snapshot)[1] == OK
        else ("tracker", WARN, "tracker lock lost"),
        ("airspeed", ERROR, "airspeed missing") if airspeed_level == ERROR
        else ("airspeed", OK, "airspeed back"),
    ]


def with_input_problems(statuses: list[Status], problems: list[tuple[int, str]]
                        ) -> list[Status]:
    """The statuses with the inputs status also saying what is wrong with
    the link the inputs come through (``problems``: (level, text), e.g. a
    live link that carries garbage)."""
    if not problems:
        return statuses
    out = []
    for name, level, message, values in statuses:
        if name == INPUTS:
            texts = [text for _, text in problems]
            level = max(level, *(problem_level for problem_level, _ in problems))
            message = "; ".join(texts if message == FRESH else [message, *texts])
        out.append((name, level, message, values))
    return out


#: The tracker fits the fundamental and tracker.harmonics harmonics: the
#: highest, k = 1 + harmonics, needs more than 2k samples a cycle (Nyquist);
#: at 2k a cycle it still locks (test_estimator), below it cannot. Under
#: RATE_WARN_MARGIN times that, the rate warns.
RATE_WARN_MARGIN = 1.5


def flap_rate_check(snapshot: EstimatorSnapshot) -> tuple[int, str | None, float]:
    """(level, problem or None, the rate needed [Hz]) of the flap source: at
    least 2*(1 + tracker.harmonics) samples a cycle of the flapping the
    tracker is locked on (else of kinematics.frequency_hz: a source too slow
    to lock on may hold the tracker on an alias)."""
    flap = snapshot.last_flap_estimate
    locked = flap is not None and flap.state is TrackerState.LOCKED
    frequency = flap.frequency_hz if locked else snapshot.cfg.kinematics.frequency_hz
    per_cycle = samples_a_cycle(snapshot.cfg.tracker.harmonics)
    needed = per_cycle * frequency
    rate = snapshot.rates["flap"]
    if rate == 0.0 or math.isinf(snapshot.flap.age(snapshot.now)):
        return OK, None, needed  # no rate yet: the age rules speak
    text = (f"flap source at {rate:.1f} Hz: the tracker needs {per_cycle} samples a cycle, "
            f"{needed:.0f} Hz at {frequency:.2f} Hz flapping")
    if rate < needed:
        return ERROR, text + " (ask the autopilot for more: mavlink.stream_rates)", needed
    if rate < RATE_WARN_MARGIN * needed:
        return WARN, text + f"; {RATE_WARN_MARGIN * needed:.0f} Hz or more is safe", needed
    return OK, None, needed


def tracker_status(snapshot: EstimatorSnapshot) -> Status:
    """The flap tracker's state and what it tracks."""
    flap = snapshot.last_flap_estimate
    name = "flap tracker"
    if flap is None:
        return (name, STALE, "no flap samples", {})
    values = {"state": flap.state.value, "frequency [Hz]": f"{flap.frequency_hz:.3f}",
              "frequency 1-sigma [Hz]": f"{flap.frequency_sigma_hz:.4f}",
              "amplitude [deg]": f"{math.degrees(flap.amplitude):.2f}",
              "mean [deg]": f"{math.degrees(flap.mean_angle):.2f}",
              "phase [deg]": f"{math.degrees(flap.phase):.1f}"}
    if flap.state is TrackerState.ACQUIRING:
        # No stroke found yet: its frequency is no zero (that is a glide's),
        # nor its amplitude, mean and phase anything measured.
        values.update({key: "unknown" for key in ("frequency [Hz]", "frequency 1-sigma [Hz]",
                                                  "amplitude [deg]", "mean [deg]",
                                                  "phase [deg]")})
    if flap.state is TrackerState.LOCKED:
        return (name, OK, "locked", values)
    if flap.state is TrackerState.GLIDING:
        return (name, OK, "gliding (no flapping)", values)
    return (name, WARN, f"{flap.state.value}: not locked", values)


def envelope_status(snapshot: EstimatorSnapshot) -> Status:
    """Whether the latest estimate lies where the model can be trusted."""
    d = snapshot.cfg.diagnostics
    est = snapshot.last_estimate
    name = "flight envelope"
    if est is None:
        return (name, STALE, "no estimate yet", {})
    values = {"airspeed [m/s]": f"{est.airspeed:.2f}",
              "reduced frequency k": f"{est.reduced_frequency:.3f}",
              "flap amplitude [deg]": f"{math.degrees(est.flap.amplitude):.1f}",
              "angle of attack [deg]": f"{math.degrees(est.angle_of_attack):.1f}",
              "flight path [deg]": f"{math.degrees(est.flight_path):.1f}",
              "density [kg/m^3]": f"{est.density:.4f}"}
    problems, level = [], OK
    if est.airspeed < d.min_airspeed_m_s:
        level, problems = ERROR, [f"airspeed {est.airspeed:.2f} m/s below "
                                  f"{d.min_airspeed_m_s:g} m/s"]
    if est.reduced_frequency > d.max_reduced_frequency:
        level = max(level, WARN)
        problems.append(f"reduced frequency {est.reduced_frequency:.2f} above "
                        f"{d.max_reduced_frequency:g}")
    if math.degrees(est.flap.amplitude) > d.max_flap_amplitude_deg:
        level = max(level, WARN)
        problems.append(f"flap amplitude above {d.max_flap_amplitude_deg:g} deg")
    # The strip theory's wings meet the air symmetrically: a sideslip beyond
    # the limit is flight the model does not describe (said, not corrected).
    if snapshot.sideslip is not None:
        sideslip_deg = math.degrees(snapshot.sideslip)
        values["sideslip [deg]"] = f"{sideslip_deg:.1f}"
        if abs(sideslip_deg) > d.max_sideslip_deg:
            level = max(level, WARN)
            problems.append(f"sideslip {sideslip_deg:.0f} deg beyond "
                            f"{d.max_sideslip_deg:g} deg: the model assumes symmetric flight")
    return (name, level,
            "; ".join(problems) if problems else "within the model's envelope", values)


def performance_status(snapshot: EstimatorSnapshot) -> Status:
    """Stall and lift margin of the latest estimate's cycle."""
    d = snapshot.cfg.diagnostics
    est = snapshot.last_estimate
    name = "aerodynamics"
    if est is None:
        return (name, STALE, "no estimate yet", {})
    # The lift as published: calibrated where the calibration is applied.
    margin = est.lift_to_weight - 1.0
    values = {"stalled share now": f"{est.instant.stall_fraction:.3f}",
              "stalled share over the cycle": f"{est.cycle.stall_fraction:.3f}",
              "lift/weight": f"{est.lift_to_weight:.3f}",
              "lift/weight of the model": f"{est.cycle.lift_to_weight:.3f}",
              "lift margin": f"{margin:+.3f}",
              "mean thrust [N]": f"{est.cycle.thrust:.4f}",
              "mean power [W]": f"{est.cycle.power_mech:.3f}"}
    problems, level = [], OK
    if est.cycle.stall_fraction > d.stall_warn_fraction:
        level = WARN
        problems.append(f"{est.cycle.stall_fraction:.0%} of the span stalled over "
                        "the cycle")
    if margin < d.lift_margin_warn:
        level = WARN
        problems.append(f"lift {est.lift_to_weight:.2f} x weight")
    return (name, level,
            "; ".join(problems) if problems else "lift carries the weight", values)


def accelerometer_status(snapshot: EstimatorSnapshot) -> Status:
    """The measured cycle-mean force (mass times the accelerometer's mean
    specific force) against the model's prediction for the whole aircraft."""
    name = "model vs accelerometer"
    est = snapshot.last_estimate
    if est is None or est.measured_mean is None:
        return (name, STALE, "no whole cycle of accelerometer data with a locked tracker "
                "and fresh inputs", {})
    weight = snapshot.weight_n
    predicted = snapshot.predicted_body_force
    residual = math.hypot(est.measured_mean[0] - predicted[0],
                          est.measured_mean[1] - predicted[1])
    share = residual / weight
    values = {"measured force x [N]": f"{est.measured_mean[0]:.4f}",
              "measured force z [N]": f"{est.measured_mean[1]:.4f}",
              "modelled force x [N]": f"{predicted[0]:.4f}",
              "modelled force z [N]": f"{predicted[1]:.4f}",
              "residual [N]": f"{residual:.4f}", "residual [% of weight]": f"{100 * share:.1f}"}
    limit = snapshot.cfg.diagnostics.accelerometer_warn_share
    if share > limit:
        return (name, WARN, f"model and accelerometer differ by {100 * share:.0f} % of the "
                f"weight (more than {100 * limit:g} %)", values)
    return (name, OK, f"agree within {100 * share:.1f} % of the weight", values)


def calibration_status(snapshot: EstimatorSnapshot) -> Status:
    """The lift factor and drag area the accelerometer gives, and whether
    they are trusted: a refused fit is an ERROR and is not applied; cycles
    set aside by the innovation gate warn."""
    name = "calibration"
    state = snapshot.calibration
    requested = snapshot.cfg.calibration.apply
    applied = requested and state.trusted
    values = {"lift factor": f"{state.lift_factor:.3f}",
              "drag area [cm^2]": f"{1e4 * state.drag_area_m2:.2f}",
              "cycles": str(state.cycles), "cycles set aside": str(state.gated),
              "fits restarted": str(state.restarts),
              "applied": "yes" if applied else "no"}
    if state.refused is not None:
        values["refused"] = state.refused
        return (name, ERROR, f"calibration refused: {state.refused}; "
                + ("the published lift is the model's" if requested else "not applied"),
                values)
    if not state.cycles:
        return (name, STALE, "no cycle of accelerometer data yet", values)
    text = (f"lift factor {state.lift_factor:.3f}, drag area {1e4 * state.drag_area_m2:.2f} "
            f"cm^2 from {state.cycles} cycles" + (" (applied)" if applied else " (not applied)"))
    if state.gated_in_a_row:
        return (name, WARN, f"{text}; the latest {state.gated_in_a_row} cycles disagree with "
                f"the fit by more than calibration.gate_sigmas and were set aside", values)
    return (name, OK, text, values)


def with_estimate_policy(statuses: list[Status], snapshot: EstimatorSnapshot,
                         samples_without_joint: int = 0,
                         stamps: StampGate | None = None,
                         without_joint_lately: bool = False) -> list[Status]:
    """The statuses a node publishes: the inputs status says why no estimate
    is made (WARN at least while samples are refused, ERROR when no recent
    flap sample came at all) and counts flap messages without the flap
    joint (WARN while they come: ``without_joint_lately``)."""
    refusal, now = snapshot.last_refusal, snapshot.now
    out = []
    for name, level, message, values in statuses:
        if name == INPUTS:
            if samples_without_joint:
                values["samples without the flap joint"] = str(samples_without_joint)
            if refusal is not None and level < ERROR:
                level = max(level, WARN)
                message = "no estimates: " + "; ".join(refusal.reasons)
            elif refusal is None and not snapshot.estimating:
                level = ERROR
                message = "no estimates: no recent flap sample"
            if without_joint_lately:
                # Another publisher on the flap topic (its samples lack the
                # flap joint): the flap input is not the one source it should be.
                level = max(level, WARN)
                lately = (f"{samples_without_joint} flap messages without the flap joint "
                          "(another publisher on the flap topic?)")
                message = lately if message == FRESH else f"{message}; {lately}"
            if stamps is not None:  # stamps far from the clock
                values.update(stamps.values())
                problem = stamps.problem(now)
                if problem:
                    level, message = max(level, WARN), f"{message}; {problem}"
        out.append((name, level, message, values))
    return out
