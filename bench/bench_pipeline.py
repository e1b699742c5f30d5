# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The pipeline a flying user runs, against a naive one, on a live UDP link.

A fake autopilot on 127.0.0.1 (test/fake_autopilot.py: real pymavlink bytes,
3 ms + U(0, 2) ms of latency, 5 % sampling jitter) streams SERVO_OUTPUT_RAW at
500 Hz, ATTITUDE and SCALED_IMU at 50 Hz and VFR_HUD at 10 Hz, into

  (a) aero_node with mavlink.url set (one process), and (a') the same with
      aero/wrench best-effort (ROS's qos_overrides parameter; the subscriber
      here best-effort too),
  (b) mavlink_bridge + aero_node on the topics (two processes),
  (t0) aero_node as (a) with its telemetry off (telemetry.rate_hz 0), and
      (ts) as (a) with every frame it sends signed (mavlink.signing.key_file):
      what the downlink at its default and MAVLink 2 signing cost, against
      (t0),
  (c) the naive pair (bench/naive_pair.py): pymavlink publishing a message
      per MAVLink message, and a relay taking each JointState and publishing a
      WrenchStamped (no model at all),

for ``--seconds`` of flight each, interleaved over ``--rounds`` (every other
round in the reverse order), with (a)/(c) also round by round. Reported:
CPU-seconds of the consumer processes per second of flight (from
/proc/PID/stat, after 2 s of warm-up), the estimates per flap sample sent
after lock, and the latency from a MAVLink message's arrival to its
aero/wrench received here (the fake autopilot keeps when each sample left;
the wrench's stamp, the sample's autopilot time mapped, tells which sample it
is; the naive bridge stamps on receipt). Then
aero_node fed by topics (flap 500 Hz, imu 100 Hz, velocity 50 Hz, airspeed
20 Hz from this process) against the naive relay fed the same: CPU of the
one consumer.

    python bench/bench_pipeline.py [--seconds 20] [--rounds 2]
"""

import argparse
import math
import os
import signal
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))

from fake_autopilot import FakeAutopilot, UdpTransport  # noqa: E402
from helpers import NodeProcess, RosPeer, next_domain, proc_stat, stamp  # noqa: E402

WARM_UP_S = 2.0
RATES = {"SERVO_OUTPUT_RAW": 500.0, "ATTITUDE": 50.0, "SCALED_IMU": 50.0, "VFR_HUD": 10.0}
STREAMS = '["flap:500", "ATTITUDE:50", "VFR_HUD:10", "SCALED_IMU:50"]'


def cpu_seconds(pid: int) -> float:
    fields = proc_stat(f"/proc/{pid}")  # utime and stime: fields 14 and 15
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def naive(domain: int, *args: str) -> subprocess.Popen:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.Popen([sys.executable, str(ROOT / "bench" / "naive_pair.py"), *args],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


class TimedAutopilot(FakeAutopilot):
    """The fake autopilot, keeping the wall time each flap sample left at."""

    def _flush(self, now: float) -> None:
        before = len(self.flap_samples)
        super()._flush(now)
        sent = time.time()
        self.sent_at.extend([sent] * (len(self.flap_samples) - before))


def stop(process) -> None:
    if isinstance(process, NodeProcess):
        process.stop()
    else:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(5)


def run_link(form: str, seconds: float, base: Path | None = None) -> dict:
    """One form on a live link: CPU per second of flight, estimates per flap
    sample after lock, latencies [ms]. The forms "A" and "TS" are "a" and
    "ts" run by the ``base`` build."""
    build = base if form in ("A", "TS") else None
    form = form.lower()
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    domain, port = next_domain(), free_port()
    url = f"udpin:127.0.0.1:{port}"
    live = ["-p", f"mavlink.url:={url}", "-p", f"mavlink.stream_rates:={STREAMS}"]
    best_effort = form == "e"
    if form == "a":
        processes = [NodeProcess("aero_node", domain, live, build=build)]
    elif form == "e":  # the per-sample outputs best-effort, by ROS's own qos_overrides
        processes = [NodeProcess("aero_node", domain, live + [
            "-p", "qos_overrides./aero/wrench.publisher.reliability:=best_effort"])]
    elif form == "t0":
        processes = [NodeProcess("aero_node", domain, live + ["-p", "telemetry.rate_hz:=0.0"])]
    elif form == "ts":
        processes = [NodeProcess("aero_node", domain, live + [
            "-p", f"mavlink.signing.key_file:={signing_key_file()}"], build=build)]
    elif form == "b":
        processes = [NodeProcess("aero_node", domain),
                     NodeProcess("mavlink_bridge", domain, live)]
    else:
        processes = [naive(domain, "relay"), naive(domain, "bridge", url)]
    peer = RosPeer(domain)
    fake = None
    received = []
    try:
        peer.node.create_subscription(
            WrenchStamped, "aero/wrench", lambda m: received.append((time.time(), m)),
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
                       else ReliabilityPolicy.RELIABLE))
        peer.wait_for(lambda: peer.node.count_publishers("aero/wrench") > 0, 30, "the consumer")
        fake = TimedAutopilot(UdpTransport(port), seed=1)
        fake.sent_at = []
        fake.rates = dict(RATES)
        fake.start()
        peer.spin(WARM_UP_S)
        pids = [p.process.pid if isinstance(p, NodeProcess) else p.pid for p in processes]
        cpu0, t0 = sum(cpu_seconds(pid) for pid in pids), time.time()
        peer.spin(seconds)
        cpu1, t1 = sum(cpu_seconds(pid) for pid in pids), time.time()
        fake.stop()
        fake_stopped = time.time()
        peer.spin(0.5)
    finally:
        if fake is not None and fake._running:
            fake.stop()
        peer.close()
        for process in processes:
            stop(process)
    window = [m for r, m in received if t0 <= stamp_time(m) <= fake_stopped - 0.1]
    sent = [t for t, _ in fake.flap_samples if t0 <= t <= fake_stopped - 0.1]
    if form == "c":  # stamped on receipt
        latencies = sorted(1e3 * (r - stamp_time(m)) for r, m in received
                           if t0 <= stamp_time(m) <= t1)
    else:  # stamped with the sample's time: the sample sent nearest after it
        times = np.array([t for t, _ in fake.flap_samples])
        sent_at = np.array(fake.sent_at)
        latencies = []
        for r, m in received:
            if t0 <= stamp_time(m) <= t1:
                i = int(np.argmin(np.abs(times - stamp_time(m))))
                latencies.append(1e3 * (r - sent_at[i]))
        latencies.sort()
    return {"cpu": (cpu1 - cpu0) / (t1 - t0), "per_sample": len(window) / max(1, len(sent)),
            "latency_median": percentile(latencies, 0.5),
            "latency_p99": percentile(latencies, 0.99)}


def signing_key_file() -> str:
    """A key file for the signed form (a passphrase, as MAVProxy's)."""
    import tempfile
    path = Path(tempfile.gettempdir()) / "orni_aero_bench_signing.key"
    path.write_text("bench passphrase\n")
    path.chmod(0o600)
    return str(path)


def stamp_time(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def percentile(values, q: float) -> float:
    if not values:
        return math.nan
    return values[min(len(values) - 1, int(q * len(values)))]


def run_topics(form: str, seconds: float) -> float:
    """aero_node (form "node") or the naive relay ("relay") fed topics from
    here: the consumer's CPU per second."""
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import Imu, JointState
    domain = next_domain()
    process = NodeProcess("aero_node", domain) if form == "node" else naive(domain, "relay")
    peer = RosPeer(domain)
    try:
        flap = peer.publisher(JointState, "flap_state")
        imu, velocity = peer.publisher(Imu, "imu"), peer.publisher(TwistStamped, "velocity")
        airspeed = peer.publisher(TwistStamped, "airspeed")
        peer.wait_for(lambda: flap.get_subscription_count() > 0, 30, "the consumer")
        pid = process.process.pid if isinstance(process, NodeProcess) else process.pid
        start, n = time.monotonic(), 0
        cpu0 = t0 = None
        while time.monotonic() - start < WARM_UP_S + seconds:
            t = time.time()
            s = stamp(t)
            msg = JointState(name=["flap"], position=[0.5 * math.sin(2 * math.pi * 4 * t)])
            msg.header.stamp = s
            flap.publish(msg)
            if n % 5 == 0:
                m = Imu()
                m.header.stamp = s
                m.orientation.w = 1.0
                m.linear_acceleration_covariance[0] = -1.0
                imu.publish(m)
            if n % 10 == 0:
                m = TwistStamped()
                m.header.stamp = s
                velocity.publish(m)
            if n % 25 == 0:
                m = TwistStamped()
                m.header.stamp = s
                m.twist.linear.x = 7.0
                airspeed.publish(m)
            n += 1
            if cpu0 is None and time.monotonic() - start >= WARM_UP_S:
                cpu0, t0 = cpu_seconds(pid), time.time()
            time.sleep(max(0.0, start + n / 500.0 - time.monotonic()))
        return (cpu_seconds(pid) - cpu0) / (time.time() - t0)
    finally:
        peer.close()
        stop(process)


def interleaved(forms, rounds: int):
    """The forms, round after round, each round in the other order than the
    last: a drift of the machine's speed within a round favours no form."""
    for round_number in range(rounds):
        yield from (forms if round_number % 2 == 0 else reversed(list(forms)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--base", type=Path, metavar="CHECKOUT",
                        help="another checkout, built with colcon (e.g. the last landing's, "
                             "by `git worktree add`): its aero_node runs (a) and (ts) too, "
                             "interleaved with this build's, as (A) and (TS)")
    args = parser.parse_args()
    forms = ("a", "t0", "ts", "e", "b", "c") + (("A", "TS") if args.base else ())
    results = {form: [] for form in forms}
    for form in interleaved(results, args.rounds):
        results[form].append(run_link(form, args.seconds, args.base))
    names = {"a": "(a) aero_node, mavlink.url set", "t0": "(t0) the same, telemetry off",
             "ts": "(ts) the same, signed", "e": "(a') the same, aero/wrench best-effort",
             "b": "(b) mavlink_bridge + aero_node", "c": "(c) naive pair (no model)",
             "A": "(A) (a) by the base build", "TS": "(TS) (ts) by the base build"}
    print(f"live UDP link, {args.seconds:g} s of flight a run, medians of {args.rounds} "
          "interleaved rounds")
    print(f"{'':<34s} {'CPU s/s':>8s} {'/ (c)':>6s} {'est./sample':>12s} {'lat. ms':>8s} "
          f"{'p99 ms':>7s}")
    naive_cpu = statistics.median(r["cpu"] for r in results["c"])
    for form in results:
        med = {k: statistics.median(r[k] for r in results[form]) for k in results[form][0]}
        print(f"{names[form]:<34s} {med['cpu']:8.3f} {med['cpu'] / naive_cpu:6.2f} "
              f"{med['per_sample']:12.3f} {med['latency_median']:8.2f} {med['latency_p99']:7.2f}")
    # Each round's own ratio, of two runs of the same round: their spread is
    # the machine's noise on the ratio.
    paired = [a["cpu"] / c["cpu"] for a, c in zip(results["a"], results["c"], strict=True)]
    print("(a)/(c) round by round: " + " ".join(f"{r:.2f}" for r in paired)
          + f"   median {statistics.median(paired):.2f}   target <= 0.6")
    for form, what in (("a", "telemetry at its default"), ("ts", "telemetry, signed")):
        costs = [x["cpu"] / t0["cpu"] - 1 for x, t0 in zip(results[form], results["t0"],
                                                             strict=True)]
        print(f"{what}: {statistics.median(costs):+.1%} of the CPU of (t0), round by round "
              + " ".join(f"{c:+.1%}" for c in costs) + "   target <= +3 %")
    if args.base:
        for form, then in (("a", "A"), ("ts", "TS")):
            ratios = [x["cpu"] / y["cpu"] for x, y in zip(results[form], results[then],
                                                           strict=True)]
            print(f"({form}) against the base build's ({then}): median "
                  f"{statistics.median(ratios):.3f} of its CPU, round by round "
                  + " ".join(f"{r:.3f}" for r in ratios))
    topics = {"node": [], "relay": []}
    for form in interleaved(topics, args.rounds):
        topics[form].append(run_topics(form, args.seconds / 2))
    node, relay = (statistics.median(topics[f]) for f in ("node", "relay"))
    print(f"fed by topics (flap 500 Hz, imu 100, velocity 50, airspeed 20): aero_node "
          f"{node:.3f} CPU s/s, naive relay {relay:.3f}: ratio {node / relay:.2f}   "
          "target <= 0.85")


if __name__ == "__main__":
    main()
