# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""``orni-aero demo``: the built-in demo flight through the real ROS nodes.

Writes a synthetic ornithopter flight log (orni_aero.synthetic.tlog.DEMO_FLIGHT:
steady flapping, a frequency step with an airspeed change, a glide, flapping
again), starts the installed ``aero_node`` reading it itself (``mavlink.url``,
one process, as on the aircraft) on a ROS domain of its own with discovery
limited to this machine, prints live estimates as they arrive over ROS, and
leaves a CSV and a plot of what came over ROS, next to the offline replay of
the same log for comparison.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np

from orni_aero.aircraft import (
    body_drag,
    kinematics_from_values,
    model_from_config,
    stroke_from_config,
    weight_n,
)
from orni_aero.config import Config, parse_override
from orni_aero.errors import InputError
from orni_aero.replay.driver import COLUMNS, ReplayResult, replay, write_replay_csv
from orni_aero.synthetic.tlog import (
    DEMO_AIRSPEED_M_S,
    START_TIME,
    demo_climb_point,
    describe_flight,
    trimmed_flight,
    with_stroke,
    write_tlog,
)
from orni_aero.timing import stamp_seconds


def ros_argument(cfg: Config, override: str) -> str:
    """``--set KEY=VALUE`` as a ROS ``-p KEY:=VALUE``, the value as the
    validated configuration holds it (a stroke's harmonics as the flat double
    array a ROS parameter can be, numbers in full)."""
    name, _ = parse_override(override)
    value = cfg.get(name)
    if isinstance(value, list):
        text = "[" + ", ".join(repr(float(v)) if not isinstance(v, str) else v
                               for v in value) + "]"
    elif isinstance(value, bool):
        text = "true" if value else "false"
    else:
        text = repr(value) if isinstance(value, float) else str(value)
    return f"{name}:={text}"


#: What the demo's trim may choose: the kinematics a flight log carries (the
#: twist is the aircraft's, as configured).
TRIM_VARIABLES = ["frequency_hz", "flap_amplitude_deg", "body_pitch_deg"]
#: A trim meets lift = weight and thrust = body drag this closely (relative).
TRIM_TOLERANCE = 0.02


def demo_trim(cfg: Config, airspeed_m_s: float):
    """The design module's minimum-power trim of the configured aircraft at
    ``airspeed_m_s`` over TRIM_VARIABLES (an OptimizationResult); InputError
    where there is none within TRIM_TOLERANCE."""
    from orni_aero.design.optimizer import power_required

    trim = power_required(cfg.with_values({"optimizer.free_variables": TRIM_VARIABLES}),
                          [airspeed_m_s])[0]
    lift_to_weight, thrust_to_drag = (trim.results["lift_to_weight"],
                                      trim.results["thrust_to_drag"])
    if not (trim.success and abs(lift_to_weight - 1.0) <= TRIM_TOLERANCE
            and abs(thrust_to_drag - 1.0) <= TRIM_TOLERANCE):
        raise InputError(
            f"demo: the aircraft does not trim at {airspeed_m_s:g} m/s (lift = weight and "
            f"thrust = body drag within {TRIM_TOLERANCE:.0%} by {', '.join(TRIM_VARIABLES)}; "
            f"{trim.message}); try another --airspeed, e.g. {DEMO_AIRSPEED_M_S:g}")
    return trim


def trimmed_demo_flight(cfg: Config, trim) -> tuple:
    """The demo's segments about ``trim`` (:func:`demo_trim`), climbing at the
    flight path that the faster point's excess thrust holds: sin(gamma) =
    (T - D)/W, steady and along the path (the lift then carries W*cos(gamma),
    within a fraction of a per cent of W at a few degrees)."""
    k = trim.kinematics
    frequency, airspeed, pitch = demo_climb_point(k["frequency_hz"], k["airspeed_m_s"],
                                                  k["body_pitch_deg"])
    climb = dict(k, frequency_hz=frequency, airspeed_m_s=airspeed, body_pitch_deg=pitch)
    result = model_from_config(cfg).cycle(
        kinematics_from_values(climb, **stroke_from_config(cfg)), cfg.model.n_time_steps)
    climb_deg = supported_path_deg(cfg, result.thrust, airspeed)
    return trimmed_flight(k["frequency_hz"], k["airspeed_m_s"], k["flap_amplitude_deg"],
                          k["body_pitch_deg"], climb_deg)


def supported_path_deg(cfg: Config, thrust_n, airspeed_m_s) -> float:
    """The steady flight path [deg] that a thrust holds at an airspeed:
    sin(gamma) = (T - D)/W, D the body drag (climb positive)."""
    excess = (thrust_n - body_drag(cfg, airspeed_m_s)) / weight_n(cfg)
    return math.degrees(math.asin(min(max(excess, -1.0), 1.0)))


def distance_from_trim(cfg: Config, flight, times, lift, thrust) -> list[dict]:
    """How far from trim each segment of ``flight`` (a SyntheticFlight) flew,
    by the cycle means at ``times`` (the flight's time) [N]: the medians of
    L/W and of T/D (D the body drag at the flight's airspeed then) over the
    second half of each segment, where the means are of that segment's
    flapping."""
    times, lift, thrust = (np.asarray(v, dtype=float) for v in (times, lift, thrust))
    weight = weight_n(cfg)
    airspeed = np.interp(times, flight.time, flight.airspeed)
    drag = np.array([body_drag(cfg, u) for u in airspeed])
    path = np.array([supported_path_deg(cfg, t, u) if math.isfinite(t) else math.nan
                     for t, u in zip(thrust, airspeed, strict=True)])
    rows, start = [], 0.0
    for segment in flight.segments:
        end = start + segment.duration_s
        inside = (times >= 0.5 * (start + end)) & (times < end) & np.isfinite(lift + thrust)
        rows.append({"segment": segment.label or ("glide" if segment.gliding else "flapping"),
                     "duration_s": segment.duration_s,
                     "flight_path_deg": segment.flight_path_deg,
                     "cycle_means": int(np.count_nonzero(inside)),
                     "lift_to_weight": float(np.median(lift[inside]) / weight)
                     if inside.any() else math.nan,
                     "thrust_to_drag": float(np.median(thrust[inside] / drag[inside]))
                     if inside.any() else math.nan,
                     "supported_path_deg": float(np.median(path[inside]))
                     if inside.any() else math.nan})
        start = end
    return rows


def _installed():
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    prefix = Path(get_package_prefix("orni_aero")) / "lib" / "orni_aero"
    params = Path(get_package_share_directory("orni_aero")) / "config" / "ornithopter.yaml"
    return prefix, params


class _Listener:
    """The demo's own node: what aero_node publishes, in arrival order."""

    def __init__(self, domain: int):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Float64

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("orni_aero_demo", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        from orni_aero.nodes.input_thread import InputThread

        qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
        self.data: dict[str, list] = {}
        # The per-sample outputs (hundreds a second at a fast replay) on a
        # thread of their own, so that the executor keeps up with the rest.
        fast = [(WrenchStamped, "aero/wind_wrench"), (Float64, "aero/power"),
                (Float64, "aero/stall_fraction")]
        self.fast = InputThread(self.node, [(t, topic, self.data.setdefault(topic, []).append)
                                            for t, topic in fast], qos, name="outputs")
        for msg_type, topic in ((WrenchStamped, "aero/wind_wrench_mean"),
                                (WrenchStamped, "aero/wrench_mean"),
                                (WrenchStamped, "aero/measured_wrench_mean"),
                                (Float64, "aero/power_mean"), (Float64, "aero/lift_to_weight"),
                                (Float64, "aero/flap_frequency"),
                                (DiagnosticArray, "/diagnostics")):
            store = self.data.setdefault(topic, [])
            self.node.create_subscription(msg_type, topic, store.append, qos)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        import rclpy
        self.fast.stop()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def _status_values(diagnostics, name: str) -> dict[str, str] | None:
    """The values of aero_node's status ``name``, if the array has it (the
    other nodes may publish on /diagnostics too)."""
    for status in diagnostics.status:
        if status.name == name:
            return {kv.key: kv.value for kv in status.values}
    return None


def _tracker(diagnostics) -> tuple[str, float] | None:
    """aero_node's tracker state and frequency, if the array has them."""
    values = _status_values(diagnostics, "aero_node: flap tracker")
    if values is None:
        return None
    state = values.get("state", "?")
    try:
        frequency = float(values.get("frequency [Hz]", "nan"))
    except ValueError:  # "unknown"
        frequency = math.nan
    # Acquiring, no stroke is found yet: its frequency is none, not a glide's 0.
    return state, math.nan if state == "acquiring" else frequency


def _lift_factor(diagnostics) -> float | None:
    values = _status_values(diagnostics, "aero_node: calibration")
    if values is None or values.get("cycles", "0") == "0":
        return None
    return float(values["lift factor"])


class _Latest:
    """The latest of a stamped message list at or before a time, for times
    that only grow."""

    def __init__(self, messages):
        self._messages, self.count, self.value = messages, 0, None

    def at(self, t: float):
        """The latest message at or before ``t``; ``count`` of them so far."""
        while (self.count < len(self._messages)
               and _seconds(self._messages[self.count].header.stamp) <= t):
            self.value = self._messages[self.count]
            self.count += 1
        return self.value


def _seconds(stamp) -> float:
    return stamp_seconds(stamp.sec, stamp.nanosec)


def _as_result(data: dict) -> ReplayResult:
    """The ROS outputs as replay rows: one per instantaneous wind-axis wrench,
    with the latest cycle means, measured force, tracker state and lift
    factor received before it. Float64 outputs carry no stamp: they are
    taken in arrival order."""
    out = ReplayResult()
    wrenches = data["aero/wind_wrench"]
    if not wrenches:
        return out
    t0 = _seconds(wrenches[0].header.stamp)
    wind, body, measured = (_Latest(data[topic]) for topic in (
        "aero/wind_wrench_mean", "aero/wrench_mean", "aero/measured_wrench_mean"))
    diagnostics = _Latest(data["/diagnostics"])
    state, frequency, factor = "?", math.nan, math.nan
    for i, w in enumerate(wrenches):
        t = _seconds(w.header.stamp)
        mean, body_mean, measured_mean = wind.at(t), body.at(t), measured.at(t)
        array = diagnostics.at(t)
        if array is not None:
            state, frequency = _tracker(array) or (state, frequency)
            factor = _lift_factor(array) or factor

        def nth(topic, n=wind.count):  # sent with the n-th wind-axis mean
            values = data[topic]
            return values[min(n, len(values)) - 1].data if n and values else math.nan

        def per_sample(topic, i=i):  # sent with the i-th instantaneous wrench
            return data[topic][i].data if i < len(data[topic]) else math.nan
        force = mean.wrench.force if mean else None
        tracked = nth("aero/flap_frequency")  # sent with the means, at 10 Hz
        # The estimates say gliding at once (a tracked frequency of zero), the
        # 1 Hz diagnostics up to a second or two later: the means decide.
        if math.isfinite(tracked):
            state = ("gliding" if tracked == 0.0 else
                     "locked" if state == "gliding" else state)
        row = {"time_s": t - t0, "status": "ok", "tracker": state,
               "frequency_hz": tracked if math.isfinite(tracked) else frequency,
               "lift_n": w.wrench.force.z, "thrust_n": w.wrench.force.x,
               "power_w": per_sample("aero/power"),
               "stall_fraction": per_sample("aero/stall_fraction"),
               "lift_mean_n": force.z if force else math.nan,
               "thrust_mean_n": force.x if force else math.nan,
               "power_mean_w": nth("aero/power_mean"),
               "lift_to_weight": nth("aero/lift_to_weight"),
               "body_z_mean_n": body_mean.wrench.force.z if body_mean else math.nan,
               "measured_z_mean_n": measured_mean.wrench.force.z if measured_mean else math.nan,
               "lift_factor": factor}
        for name in COLUMNS:
            out.rows[name].append(row.get(name, math.nan))
    return out


def run_demo(cfg: Config, overrides: list[str], out_dir: str = "out",
             rate: float = 2.0, domain: int | None = None,
             airspeed_m_s: float = DEMO_AIRSPEED_M_S) -> int:
    from orni_aero.design.plots import plot_replay

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / ".write-test").touch()
        (out / ".write-test").unlink()
    except OSError as exc:
        raise InputError(f"--out {out_dir}: cannot write there: {exc.strerror or exc}") \
            from None
    log, csv_path, png_path = (out / "demo_flight.tlog", out / "demo_estimates.csv",
                               out / "demo_estimates.png")
    trim = demo_trim(cfg, airspeed_m_s)
    k = trim.kinematics
    print(f"trim at {airspeed_m_s:g} m/s (the design module's minimum-power trim): "
          f"{k['frequency_hz']:.3f} Hz, {k['flap_amplitude_deg']:.2f} deg amplitude, body "
          f"pitch {k['body_pitch_deg']:.2f} deg; L/W {trim.results['lift_to_weight']:.4f}, "
          f"T/D {trim.results['thrust_to_drag']:.4f}, {trim.results['power_mech_w']:.3f} W")
    segments = trimmed_demo_flight(cfg, trim)
    flight = write_tlog(str(log), cfg, with_stroke(segments, cfg), flap_rate_hz=200.0)
    print(f"demo flight: {flight.time[-1]:.0f} s ({describe_flight(segments)}) written to "
          f"{log}; its accelerometer flies an aircraft with {cfg.synthetic.lift_factor:g} x "
          f"the model's lift and {1e4 * cfg.synthetic.drag_area_m2:g} cm^2 of body drag area")
    exe, params = _installed()
    if domain is None:
        domain = int(os.environ.get("ROS_DOMAIN_ID") or 1 + os.getpid() % 100)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    extra = [a for o in overrides for a in ("-p", ros_argument(cfg, o))]
    # The nodes' output goes to files, not to pipes: a pipe nobody reads while
    # they run fills up and blocks the node that writes to it.
    listener = _Listener(domain)
    aero_log = open(out / "aero_node.log", "w")  # noqa: SIM115 - closed below
    # One process, as on the aircraft: aero_node reads the log itself.
    aero = subprocess.Popen([str(exe / "aero_node"), "--ros-args", "--params-file", str(params),
                             "-p", f"mavlink.url:={log}", "-p", f"mavlink.replay_rate:={rate}",
                             *extra], env=env, stdout=aero_log, stderr=subprocess.STDOUT)
    try:
        print(f"aero_node on ROS domain {domain}, reading the log at {rate:g} x real time:")
        shown = 0
        print(f"{'t [s]':>6s} {'tracker':>9s} {'f [Hz]':>7s} {'lift [N]':>9s} {'L/W':>5s} "
              f"{'thrust [N]':>10s} {'power [W]':>9s} {'stall':>6s} {'Fz model':>9s} "
              f"{'Fz meas.':>9s} {'k_L':>5s}")
        while aero.poll() is None:
            listener.spin(0.05)
            means = listener.data["aero/wind_wrench_mean"]
            if not means:
                continue
            t = _seconds(means[-1].header.stamp) - START_TIME
            if t >= shown + 1:
                shown = int(t)
                known = [_tracker(d) for d in listener.data["/diagnostics"][-3:]]
                known = [tr for tr in known if tr is not None]
                state, frequency = known[-1] if known else ("?", math.nan)
                force = means[-1].wrench.force
                lw = listener.data["aero/lift_to_weight"]
                power = listener.data["aero/power_mean"]
                stall = listener.data["aero/stall_fraction"]
                body = listener.data["aero/wrench_mean"]
                measured = listener.data["aero/measured_wrench_mean"]
                factors = [_lift_factor(d) for d in listener.data["/diagnostics"][-3:]]
                factors = [f for f in factors if f is not None]
                print(f"{shown:6d} {state:>9s} {frequency:7.2f} {force.z:9.3f} "
                      f"{lw[-1].data if lw else math.nan:5.2f} {force.x:10.4f} "
                      f"{power[-1].data if power else math.nan:9.3f} "
                      f"{stall[-1].data if stall else math.nan:6.0%} "
                      f"{body[-1].wrench.force.z if body else math.nan:9.3f} "
                      f"{measured[-1].wrench.force.z if measured else math.nan:9.3f} "
                      f"{factors[-1] if factors else math.nan:5.2f}", flush=True)
        listener.spin(0.5)
    finally:
        if aero.poll() is None:
            aero.send_signal(signal.SIGINT)
            aero.wait(10)
        listener.close()
        aero_log.close()
    if aero.returncode != 0:
        print(f"aero_node ended with status {aero.returncode} (see {out / 'aero_node.log'}):",
              (out / "aero_node.log").read_text()[-2000:])
        return 1

    ros = _as_result(listener.data)
    write_replay_csv(str(csv_path), ros)
    plot_replay(ros, str(png_path), "Demo flight over ROS: aero_node reading the log",
                weight_n(cfg))
    bag_path = out / "demo.mcap"
    offline = replay(str(log), cfg, bag=str(bag_path))  # the bag: the same flight, recorded
    received = len(ros.rows["time_s"])
    print(f"\nsummary: {received} estimates received over ROS for {flight.time.size} flap "
          f"samples in the log")
    last_ros = [v for v in ros.rows["lift_mean_n"] if math.isfinite(v)]
    last_offline = [v for v in offline.rows["lift_mean_n"] if math.isfinite(v)]
    if last_ros and last_offline:
        print(f"  final cycle-mean lift: {last_ros[-1]:.4f} N over ROS, {last_offline[-1]:.4f} N "
              f"from the offline replay (orni-aero replay {log})")
    means = listener.data["aero/wind_wrench_mean"]
    rows = distance_from_trim(cfg, flight, [_seconds(m.header.stamp) - START_TIME for m in means],
                              [m.wrench.force.z for m in means],
                              [m.wrench.force.x for m in means])
    print("  how far from trim each segment flew (the medians of the cycle means over its "
          "second half, over ROS; D: the body drag; the path its thrust holds, "
          "asin((T - D)/W), against the path flown):")
    print(f"    {'segment':32s} {'L/W':>6s} {'T/D':>6s} {'held [deg]':>10s} "
          f"{'flown [deg]':>11s}")
    for row in rows:
        print(f"    {row['segment'] + ' (' + format(row['duration_s'], 'g') + ' s)':32s} "
              f"{row['lift_to_weight']:6.3f} {row['thrust_to_drag']:6.3f} "
              f"{row['supported_path_deg']:10.2f} {row['flight_path_deg']:11.2f}")
    expected = offline.summary["estimates"]
    inputs = [v for v in (_status_values(d, "aero_node: inputs")
                          for d in listener.data["/diagnostics"]) if v is not None]
    if inputs:
        missing = inputs[-1].get("flap samples missing (gaps in their stamps)", "?")
        print(f"  flap samples missing in aero_node's input: {missing}")
    if received < expected:
        print(f"  warning: {expected - received} fewer estimates over ROS than the offline "
              f"replay's {expected} (samples lost on the way, or a later lock)")
    calibration = offline.summary["calibration"]
    measured = [v for v in ros.rows["measured_z_mean_n"] if math.isfinite(v)]
    modelled = [v for v in ros.rows["body_z_mean_n"] if math.isfinite(v)]
    if measured and modelled and calibration["cycles"]:
        print(f"  body z force, last cycle: {modelled[-1]:.4f} N modelled (wings), "
              f"{measured[-1]:.4f} N measured (accelerometer); calibration: lift factor "
              f"{calibration['lift_factor']:.3f} (the truth aircraft's: "
              f"{cfg.synthetic.lift_factor:g}), drag area "
              f"{1e4 * calibration['drag_area_m2']:.2f} cm^2 "
              f"({1e4 * cfg.synthetic.drag_area_m2:g}), from {calibration['cycles']} cycles")
    print(f"  wrote {csv_path}, {png_path} and {bag_path} (open it in Foxglove or "
          "PlotJuggler with the layouts in config/)")
    return 0 if received else 1
