"""aero_node and optimizer_node as real processes, fed and read over real
rclpy / Fast DDS, against the offline model at the same kinematics."""

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from ros_harness import NodeProcess, RosPeer, domain, proc_stat, stamp  # noqa: F401

from orni_aero.aero.build import model_from_config
from orni_aero.aero.model import CycleKinematics, KinematicState
from orni_aero.config import load_config

pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import TwistStamped, WrenchStamped  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from orni_aero.nodes.aero_node import ARROW_SCALE  # noqa: E402

F, A, U, PITCH = 4.0, math.radians(30.0), 7.0, math.radians(4.0)
OMEGA = 2 * math.pi * F


class Flight:
    """Publishes flap angle, airspeed and imu at 200 Hz with known kinematics."""

    def __init__(self, peer: RosPeer):
        self.peer = peer
        self.flap = peer.publisher(JointState, "flap_state")
        self.airspeed = peer.publisher(TwistStamped, "airspeed")
        self.imu = peer.publisher(Imu, "imu")
        self.t0 = None

    def true_angle(self, t: float) -> float:
        return A * math.sin(OMEGA * (t - self.t0) + 0.4)

    def true_state(self, t: float) -> KinematicState:
        phase = OMEGA * (t - self.t0) + 0.4
        twist, th0 = phase + math.pi / 2, math.radians(33.0)
        return KinematicState(A * math.sin(phase), A * OMEGA * math.cos(phase),
                              -A * OMEGA**2 * math.sin(phase), th0 * math.sin(twist),
                              th0 * OMEGA * math.cos(twist),
                              -th0 * OMEGA**2 * math.sin(twist), U, PITCH, F)

    def send(self, t: float, angle: float | None = None, airspeed: float = U,
             stamp_time: float | None = None, air_data: bool = True) -> None:
        """One flap sample, and (when ``air_data``) airspeed and imu samples."""
        s = stamp(t if stamp_time is None else stamp_time)
        msg = JointState(name=["flap"],
                         position=[self.true_angle(t) if angle is None else angle])
        msg.header.stamp = s
        self.flap.publish(msg)
        if not air_data:
            return
        speed = TwistStamped()
        speed.header.stamp = s
        speed.twist.linear.x = airspeed
        self.airspeed.publish(speed)
        imu = Imu()
        imu.header.stamp = s
        # Nose up by PITCH: a rotation of -PITCH about +y (REP 103).
        imu.orientation.y, imu.orientation.w = math.sin(-PITCH / 2), math.cos(-PITCH / 2)
        self.imu.publish(imu)

    def fly(self, seconds: float, rate: float = 200.0, clock=None, air_every: int = 1,
            **kwargs) -> None:
        """Publish in real time, stamped with the peer's clock (or ``clock``);
        airspeed and imu with every ``air_every``-th flap sample."""
        now = clock or (lambda: self.peer.node.get_clock().now().nanoseconds * 1e-9)
        if self.t0 is None:
            self.t0 = now()
        end = time.monotonic() + seconds
        next_send = time.monotonic()
        count = 0
        while time.monotonic() < end:
            self.send(now(), air_data=count % air_every == 0, **kwargs)
            count += 1
            next_send += 1.0 / rate
            while time.monotonic() < next_send:
                self.peer.executor.spin_once(timeout_sec=max(0.0, next_send - time.monotonic()))


def connect(peer: RosPeer, flight: Flight, outputs: list[str]) -> None:
    def connected():
        return (flight.flap.get_subscription_count() > 0
                and all(peer.node.count_publishers(topic) > 0 for topic in outputs))
    peer.wait_for(connected, 20.0, "aero_node to connect")


def seconds_of(header) -> float:
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


def test_estimates_match_the_offline_model(domain):  # noqa: F811
    node = NodeProcess("aero_node", domain)
    peer = RosPeer(domain)
    try:
        flight = Flight(peer)
        wrench = peer.collect(WrenchStamped, "aero/wrench")
        mean = peer.collect(WrenchStamped, "aero/wrench_mean")
        power = peer.collect(Float64, "aero/power")
        stall = peer.collect(Float64, "aero/stall_fraction")
        strips = peer.collect(MarkerArray, "aero/strips")
        diagnostics = peer.collect(DiagnosticArray, "/diagnostics")
        connect(peer, flight, ["aero/wrench", "/diagnostics"])
        flight.fly(5.0)
        peer.spin(0.3)
    finally:
        peer.close()
        node.stop()
    assert node.alive() is False
    cfg = load_config()
    model = model_from_config(cfg)
    offline = model.cycle(CycleKinematics(F, U, A, math.radians(33), PITCH, math.pi / 2), 100)

    assert len(wrench) > 600, node.output()
    late = [m for _, m in wrench if seconds_of(m.header) - flight.t0 > 1.0]
    # Instantaneous wrench against the model at the true instant.
    errors = [(m.wrench.force.z - model.instant(flight.true_state(seconds_of(m.header))).lift,
               m.wrench.force.x - model.instant(flight.true_state(seconds_of(m.header))).thrust)
              for m in late]
    lift_span = np.ptp(offline.lift_t)
    assert np.max(np.abs([e[0] for e in errors])) < 0.05 * lift_span
    assert all(m.header.frame_id == "base_link" for m in late)
    # Cycle means.
    last_mean = mean[-1][1].wrench.force
    assert last_mean.z == pytest.approx(offline.lift, rel=0.02)
    assert last_mean.x == pytest.approx(offline.thrust, rel=0.02)
    # Power and stall share follow the model too (averaged over whole cycles).
    late_power = [m.data for _, m in power[-400:]]
    assert np.mean(late_power) == pytest.approx(offline.power_mech, rel=0.05)
    assert np.mean([m.data for _, m in stall[-400:]]) == pytest.approx(
        offline.stall_fraction, abs=0.03)
    # The last two seconds of strip markers (about 5 % of the span stalls
    # over a cycle here, so some of them show separated strips).
    red = [check_strip_markers(array, model.wing, flight, wrench, stall)
           for _, array in strips[-20:]]
    assert max(red) > 0
    # Diagnostics: tracker locked at the true frequency, inputs OK.
    last = {s.name: s for s in diagnostics[-1][1].status}
    tracker = last["orni_aero: flap tracker"]
    assert tracker.message == "locked"
    values = {kv.key: kv.value for kv in tracker.values}
    assert float(values["frequency [Hz]"]) == pytest.approx(F, rel=0.01)
    assert last["orni_aero: inputs"].level == b"\x00"


def check_strip_markers(array, wing, flight, wrench, stall):
    """A quad per strip on both wings, rolled up by the flap angle of the
    marker's instant, coloured by flow state, and force lines that add up
    to the wrench published at that instant. Returns the number of strips
    shown separated."""
    strip_marker, force_marker = array.markers
    assert (strip_marker.type, force_marker.type) == (Marker.TRIANGLE_LIST, Marker.LINE_LIST)
    n, half = wing.n_strips, 6 * wing.n_strips
    vertices = np.array([(p.x, p.y, p.z) for p in strip_marker.points])
    assert vertices.shape == (12 * n, 3) and len(strip_marker.colors) == 12 * n
    triangles = vertices.reshape(-1, 3, 3)
    areas = 0.5 * np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0],
                                          triangles[:, 2] - triangles[:, 0]), axis=1)
    assert areas.sum() == pytest.approx(2 * wing.width * np.sum(wing.chord), rel=1e-9)
    np.testing.assert_allclose(vertices[half:], vertices[:half] * [1, -1, 1], atol=1e-12)
    off_root = np.abs(vertices[:, 1]) > 1e-6
    roll = np.arctan2(vertices[off_root, 2], np.abs(vertices[off_root, 1]))
    assert np.ptp(roll) < 1e-9
    t = seconds_of(strip_marker.header)
    assert roll[0] == pytest.approx(flight.true_angle(t), abs=math.radians(2.0))
    # The instant of the markers, and the stall share published with it.
    back = next(k for k in range(1, len(wrench) + 1)
                if wrench[-k][1].header.stamp == strip_marker.header.stamp)
    force = wrench[-back][1].wrench.force
    colors = [(c.r, c.g, c.b) for c in strip_marker.colors]
    assert colors[:half] == colors[half:]
    assert all(len(set(colors[6 * i:6 * i + 6])) == 1 for i in range(n))
    red = sum(color[0] > color[1] for color in colors[:half:6])
    assert red / n == pytest.approx(stall[-back][1].data, abs=1e-12)
    lines = np.array([(p.x, p.z) for p in force_marker.points]).reshape(-1, 2, 2)
    total = (lines[:, 1] - lines[:, 0]).sum(axis=0) / ARROW_SCALE
    assert total == pytest.approx([force.x, force.z], rel=1e-9, abs=1e-12)
    return red


def test_bad_inputs_give_diagnostics_and_no_made_up_numbers(domain):  # noqa: F811
    node = NodeProcess("aero_node", domain)
    peer = RosPeer(domain)
    try:
        flight = Flight(peer)
        wrench = peer.collect(WrenchStamped, "aero/wrench")
        mean = peer.collect(WrenchStamped, "aero/wrench_mean")
        power = peer.collect(Float64, "aero/power")
        diagnostics = peer.collect(DiagnosticArray, "/diagnostics")
        connect(peer, flight, ["aero/wrench", "/diagnostics"])
        flight.fly(2.5)
        assert len(wrench) > 200, node.output()

        def outputs_during(action, seconds, **kwargs):
            peer.spin(0.05)  # the estimates of good samples still in flight
            before = len(wrench)
            action(seconds, **kwargs)
            peer.spin(0.05)
            return wrench[before:]

        def status(name):
            peer.wait_for(lambda: len(diagnostics) > 0, 3, "diagnostics")
            n = len(diagnostics)
            peer.wait_for(lambda: len(diagnostics) > n, 3, "fresh diagnostics")
            return {s.name: s for s in diagnostics[-1][1].status}[name]

        # NaN and infinite flap angles: rejected, never published.
        got = outputs_during(flight.fly, 0.3, angle=math.nan)
        got += outputs_during(flight.fly, 0.2, angle=math.inf)
        assert got == []
        inputs = status("orni_aero: inputs")
        values = {kv.key: kv.value for kv in inputs.values}
        assert int(values["rejected flap samples"]) >= 80
        flight.fly(1.0)  # back to normal (the tracker never lost the flapping)

        # Joint states without the flap joint: counted, never published.
        def other_joint_only(seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                msg = JointState(name=["elbow"], position=[0.3])
                msg.header.stamp = stamp(peer.node.get_clock().now().nanoseconds * 1e-9)
                flight.flap.publish(msg)
                peer.spin(0.005)
        assert outputs_during(other_joint_only, 0.2) == []
        values = {kv.key: kv.value for kv in status("orni_aero: inputs").values}
        assert int(values["samples without the flap joint"]) >= 20
        flight.fly(1.0)

        # Zero and negative airspeed: no estimates, an error that says why.
        for bad in (0.0, -3.0, math.nan):
            got = outputs_during(flight.fly, 0.4, airspeed=bad)
            assert len(got) <= 2  # at most what was in flight when it turned bad
            inputs = status("orni_aero: inputs")
            assert inputs.level == b"\x02" and "airspeed invalid" in inputs.message
        flight.fly(1.0)
        assert all(math.isfinite(m.wrench.force.z) for _, m in wrench)
        assert all(math.isfinite(m.data) for _, m in power)

        # The flap topic falls silent: the means stop too, and the inputs are an error.
        n_mean = len(mean)
        peer.spin(0.6)
        inputs = status("orni_aero: inputs")
        assert inputs.level == b"\x02"
        assert len(mean) <= n_mean + 2

        # Time stamps going backwards a little (stray or repeated): rejected.
        flight.fly(1.0)
        rejected_before = int({kv.key: kv.value for kv in status(
            "orni_aero: inputs").values}["rejected flap samples"])
        now = peer.node.get_clock().now().nanoseconds * 1e-9
        got = outputs_during(flight.fly, 0.2, stamp_time=now - 0.1)
        assert got == []
        values = {kv.key: kv.value for kv in status("orni_aero: inputs").values}
        assert int(values["rejected flap samples"]) > rejected_before + 20
        # Jumps of the time base (+10 s, then back) restart the tracker: no
        # estimates until it has locked again.
        flight.fly(0.5)
        got = outputs_during(flight.fly, 0.2, clock=lambda: time.time() + 10.0)
        assert len(got) == 0
        assert status("orni_aero: flap tracker").level == b"\x01"
        values = {kv.key: kv.value for kv in status("orni_aero: inputs").values}
        assert int(values["tracker restarts"]) >= 1

        # A bad parameter at run time is refused with the reason; the old value stays.
        setter = peer.node.create_client(SetParameters, "/aero_node/set_parameters")
        getter = peer.node.create_client(GetParameters, "/aero_node/get_parameters")
        assert setter.wait_for_service(5.0) and getter.wait_for_service(5.0)

        def set_parameter(name, value):
            request = SetParameters.Request(parameters=[Parameter(
                name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                double_value=value))])
            future = setter.call_async(request)
            peer.wait_for(future.done, 5.0, "set_parameters")
            return future.result().results[0]

        refused = set_parameter("wing.span_m", -1.0)
        assert not refused.successful and "wing.span_m" in refused.reason
        future = getter.call_async(GetParameters.Request(names=["wing.span_m"]))
        peer.wait_for(future.done, 5.0, "get_parameters")
        assert future.result().values[0].double_value == 0.4
        assert set_parameter("mass.weight_kg", 0.030).successful

        # Still running, and estimating again once the inputs are good.
        assert node.alive()
        flight.t0 = None
        got = outputs_during(flight.fly, 2.0)
        assert len(got) > 150
    finally:
        peer.close()
        node.stop()


def test_use_sim_time(domain):  # noqa: F811
    """With use_sim_time the node judges freshness by /clock: inputs stamped in
    simulated time far from the wall clock are fresh."""
    node = NodeProcess("aero_node", domain, ["-p", "use_sim_time:=true"])
    peer = RosPeer(domain)
    try:
        flight = Flight(peer)
        clock_pub = peer.publisher(Clock, "/clock", sensor=False)
        wrench = peer.collect(WrenchStamped, "aero/wrench")
        mean = peer.collect(WrenchStamped, "aero/wrench_mean")
        connect(peer, flight, ["aero/wrench"])
        start, wall0 = 1000.0, time.monotonic()

        def sim_now():
            t = start + (time.monotonic() - wall0)
            clock_pub.publish(Clock(clock=stamp(t)))
            return t
        flight.fly(3.0, clock=sim_now)
        peer.spin(0.2)
    finally:
        peer.close()
        node.stop()
    assert len(wrench) > 300, node.output()
    assert abs(seconds_of(wrench[-1][1].header) - 1003.0) < 0.5
    assert len(mean) > 5


def thread_niceness(pid: int) -> list[int]:
    """The niceness of each thread of a process (proc(5): field 19 of stat)."""
    return [int(proc_stat(task)[16]) for task in Path(f"/proc/{pid}/task").iterdir()]


def test_optimizer_service_returns_a_feasible_optimum(domain):  # noqa: F811
    node = NodeProcess("optimizer_node", domain, ["-p", "optimizer.multistart:=1"])
    peer = RosPeer(domain)
    try:
        client = peer.node.create_client(Trigger, "optimize_kinematics")
        peer.wait_for(client.service_is_ready, 20.0, "the optimize_kinematics service")
        future = client.call_async(Trigger.Request())
        peer.wait_for(future.done, 60.0, "the optimization")
        response = future.result()
        niceness = thread_niceness(node.process.pid)
    finally:
        peer.close()
        node.stop()
    # The optimization ran at the shipped optimizer.niceness, and only it.
    assert load_config().optimizer.niceness == 10
    assert niceness.count(10) == 1 and set(niceness) == {0, 10}, niceness
    assert response.success, response.message
    result = json.loads(response.message)
    assert result["success"] is True
    assert result["lift_to_weight"] >= 1.0 - 1e-6
    assert 0 < result["efficiency"] < 1
    assert set(result["kinematics"]) >= {"frequency_hz", "airspeed_m_s", "flap_amplitude_deg",
                                         "twist_rate_deg_per_m", "body_pitch_deg",
                                         "twist_phase_deg"}


def test_bad_parameter_at_start_exits_with_the_reason(domain):  # noqa: F811
    node = NodeProcess("aero_node", domain, ["-p", "airfoil.eta_s:=1.5"])
    assert node.process.wait(20) == 2
    assert "airfoil.eta_s: got 1.5, expected a finite number in [0, 1]" in node.output()
