# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""aero_node and optimizer_node as real processes, fed and read over real
rclpy / Fast DDS, against the offline model at the same kinematics."""

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from orni_aero.aero.frames import body_force
from orni_aero.aero.model import CycleKinematics
from orni_aero.aircraft import model_from_config
from orni_aero.config import load_config

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from helpers import (  # noqa: E402
    PITCH,
    A,
    F,
    Flight,
    NodeProcess,
    RosPeer,
    U,
    connect,
    peer_now,
    proc_stat,
    seconds_of,
    stamp,
)
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import (  # noqa: E402
    DescribeParameters,
    GetParameters,
    SetParameters,
)
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from orni_aero.nodes.strip_markers import ARROW_SCALE  # noqa: E402


def test_estimates_match_the_offline_model(domain):
    node = NodeProcess("aero_node", domain)
    peer = RosPeer(domain)
    try:
        flight = Flight(peer)
        wrench = peer.collect(WrenchStamped, "aero/wrench")
        wind = peer.collect(WrenchStamped, "aero/wind_wrench")
        mean = peer.collect(WrenchStamped, "aero/wrench_mean")
        wind_mean = peer.collect(WrenchStamped, "aero/wind_wrench_mean")
        power = peer.collect(Float64, "aero/power")
        stall = peer.collect(Float64, "aero/stall_fraction")
        strips = peer.collect(MarkerArray, "aero/strips")
        diagnostics = peer.collect(DiagnosticArray, "/diagnostics")
        connect(peer, flight, ["aero/wrench", "aero/wind_wrench", "/diagnostics"])
        # 5 s, longer (one flight) where a busy machine let the node fall behind.
        start = time.monotonic()
        flight.fly(15.0, until=lambda: time.monotonic() - start >= 5.0
                   and min(len(wrench), len(wind)) >= 700)
        peer.spin(0.3)
    finally:
        peer.close()
        node.stop()
    assert node.alive() is False
    cfg = load_config()
    model = model_from_config(cfg)
    offline = model.cycle(CycleKinematics(F, U, A, math.radians(33), PITCH, math.pi / 2), 100)

    assert len(wrench) > 600 and len(wind) > 600, node.output()
    late = [m for _, m in wind if seconds_of(m.header) - flight.t0 > 1.0]
    # Instantaneous lift and thrust (wind axes) against the model at the true instant.
    truth = [model.instant(flight.true_state(seconds_of(m.header))) for m in late]
    lift_errors = [m.wrench.force.z - true.lift for m, true in zip(late, truth, strict=True)]
    thrust_errors = [m.wrench.force.x - true.thrust
                     for m, true in zip(late, truth, strict=True)]
    assert np.max(np.abs(lift_errors)) < 0.05 * np.ptp(offline.lift_t)
    assert np.max(np.abs(thrust_errors)) < 0.05 * np.ptp(offline.thrust_t)
    assert all(m.header.frame_id == "wind" for m in late)
    # aero/wrench is the same force in body axes: rotated by the angle of
    # attack (the imu's pitch, in level flight: no velocity input).
    body = {(m.header.stamp.sec, m.header.stamp.nanosec): m for _, m in wrench}
    for m in late:
        b = body[(m.header.stamp.sec, m.header.stamp.nanosec)]
        assert b.header.frame_id == "base_link"
        expected = body_force(m.wrench.force.x, m.wrench.force.z, PITCH)
        assert (b.wrench.force.x, b.wrench.force.z) == pytest.approx(expected, abs=1e-12)
    # Cycle means, in both frames.
    last_wind, last_body = wind_mean[-1][1], mean[-1][1]
    assert last_wind.header.frame_id == "wind" and last_body.header.frame_id == "base_link"
    assert last_wind.wrench.force.z == pytest.approx(offline.lift, rel=0.02)
    assert last_wind.wrench.force.x == pytest.approx(offline.thrust, rel=0.02)
    assert (last_body.wrench.force.x, last_body.wrench.force.z) == pytest.approx(
        body_force(last_wind.wrench.force.x, last_wind.wrench.force.z, PITCH), abs=1e-12)
    # Power and stall share follow the model too, averaged over the last three
    # quarters of the flight (about 15 cycles) against the model at the same
    # instants. A Float64 has no stamp: paired by publication order. The
    # per-sample outputs of one estimate go out together, reliably, and every
    # message is kept (KEEP_ALL), so the three lists differ only by the
    # first few estimates, published before one of the subscriptions had
    # matched: the lists align at their ends. (On a loaded machine flap
    # samples are lost in bursts at one phase of a cycle: measured 11 % off
    # the cycle's mean once, however right each value.)
    counts = (len(power), len(stall), len(wind))
    assert max(counts) - min(counts) < 20, counts
    n = min(counts) * 3 // 4
    instants = [model.instant(flight.true_state(seconds_of(m.header))) for _, m in wind[-n:]]
    assert np.mean([m.data for _, m in power[-n:]]) == pytest.approx(
        np.mean([true.power_mech for true in instants]), rel=0.05)
    assert np.mean([m.data for _, m in stall[-n:]]) == pytest.approx(
        np.mean([true.stall_fraction for true in instants]), abs=0.03)
    # The last two seconds of strip markers (about 5 % of the span stalls
    # over a cycle here, so some of them show separated strips).
    # The markers of the last 20 instants whose wrench came (a busy machine
    # may end the flight before the last ones' wrench arrived).
    stamped = {(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in wrench}
    shown = [array for _, array in strips if (array.markers[0].header.stamp.sec,
                                              array.markers[0].header.stamp.nanosec) in stamped]
    assert len(shown) >= 20, (len(shown), len(strips))
    red = [check_strip_markers(array, model, flight, wrench) for array in shown[-20:]]
    assert max(red) > 0
    # Diagnostics: tracker locked at the true frequency, inputs OK.
    # The last diagnostics of the flight (one published after it says the
    # flap input stopped, as it should).
    flown = [array for _, array in diagnostics
             if seconds_of(array.header) <= flight.last_sent]
    last = {s.name: s for s in flown[-1].status}
    tracker = last["aero_node: flap tracker"]
    values = {kv.key: kv.value for kv in tracker.values}
    assert tracker.message == "locked", (values, last["aero_node: inputs"].message)
    assert float(values["frequency [Hz]"]) == pytest.approx(F, rel=0.01)
    assert last["aero_node: inputs"].level == b"\x00", last["aero_node: inputs"].message
    assert "no climb rate: level flight assumed" in last["aero_node: inputs"].message


def check_strip_markers(array, model, flight, wrench):
    """A quad per strip on both wings, rolled up by the flap angle of the
    marker's instant, coloured by flow state, and force lines that add up
    to the wrench published at that instant. Returns the number of strips
    shown separated."""
    wing = model.wing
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
    # The wrench of the markers' instant, paired by stamp. The stall share
    # (a Float64, no stamp: it cannot be paired with that instant on a busy
    # machine) is checked against the model at the flight's true kinematics
    # of the instant: the tracked stroke may put one strip either side of
    # the stall boundary.
    force = next(m for _, m in reversed(wrench)
                 if m.header.stamp == strip_marker.header.stamp).wrench.force
    colors = [(c.r, c.g, c.b) for c in strip_marker.colors]
    assert colors[:half] == colors[half:]
    assert all(len(set(colors[6 * i:6 * i + 6])) == 1 for i in range(n))
    red = sum(color[0] > color[1] for color in colors[:half:6])
    truth = model.instant(flight.true_state(t)).stall_fraction
    assert abs(red / n - truth) <= 1 / n + 1e-9, (red, truth)
    lines = np.array([(p.x, p.z) for p in force_marker.points]).reshape(-1, 2, 2)
    total = (lines[:, 1] - lines[:, 0]).sum(axis=0) / ARROW_SCALE
    assert total == pytest.approx([force.x, force.z], rel=1e-9, abs=1e-12)
    return red


# --- bad inputs, each on the same running node --------------------------------------
INPUTS, TRACKER = "aero_node: inputs", "aero_node: flap tracker"


def test_nan_and_infinite_flap_angles_are_rejected_never_published(live_aero_node):
    live = live_aero_node
    live.fly_until_estimating()
    rejected_before = int(live.values(INPUTS)["rejected flap samples"])
    got = live.estimates_of(live.flight.fly, 0.3, angle=math.nan)
    got += live.estimates_of(live.flight.fly, 0.2, angle=math.inf)
    assert got == []
    assert int(live.values(INPUTS)["rejected flap samples"]) >= rejected_before + 80


def test_joint_states_without_the_flap_joint_are_counted_never_published(live_aero_node):
    live = live_aero_node
    live.fly_until_estimating()

    def other_joint_only(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            msg = JointState(name=["elbow"], position=[0.3])
            msg.header.stamp = stamp(peer_now(live.peer))
            live.flight.flap.publish(msg)
            live.peer.spin(0.005)
    # Paired by stamp: on a busy machine estimates of the good samples before
    # may still arrive in the window; none may be of a later stamp.
    last_good = live.flight.last_sent
    got = live.outputs_during(other_joint_only, 0.2)
    assert [m for _, m in got if m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
            > last_good + 1e-6] == []
    status = live.status(INPUTS)
    assert int({kv.key: kv.value for kv in status.values}["samples without the flap joint"]) \
        >= 20
    # A second publisher on the flap topic is a WARN at least (here an ERROR
    # too: no flap sample came), naming the count (issue 37, item 7).
    assert status.level in (b"\x01", b"\x02") and "flap messages without the flap joint" \
        in status.message, status.message


@pytest.mark.parametrize("airspeed", [0.0, -3.0, math.nan, 1e308, 1e-300])
def test_invalid_airspeed_stops_estimates_with_an_error(live_aero_node, airspeed):
    live = live_aero_node
    live.fly_until_estimating()
    lines_before = len(live.node.output().splitlines())
    first = len(live.flight.sent_stamps)
    got = live.estimates_of(live.flight.fly, 0.4, airspeed=airspeed)
    bad = live.flight.sent_stamps[first:]
    # Paired by stamp. A flap sample the node takes before the airspeed of
    # its stamp meets the last good airspeed (one topic's messages are taken
    # before another's; a busy machine delivers them in bursts), so the
    # first few bad samples may have estimates; once the bad airspeed is
    # taken, none: the estimated ones are the first of them, without a gap.
    estimated = sorted((m.header.stamp.sec, m.header.stamp.nanosec) for _, m in got)
    assert estimated == bad[:len(estimated)] and len(estimated) < len(bad) // 2, \
        (len(estimated), len(bad))
    # Hundreds of bad samples, and not a log line for each.
    assert len(live.node.output().splitlines()) - lines_before <= 2
    inputs = live.status(INPUTS)
    assert inputs.level == b"\x02"
    assert f"airspeed invalid ({airspeed!r} m/s)" in inputs.message
    assert all(math.isfinite(m.wrench.force.z) for _, m in live.wrench)
    assert all(math.isfinite(m.data) for _, m in live.power)


def test_a_silent_flap_topic_stops_the_means_with_an_error(live_aero_node):
    live = live_aero_node
    live.fly_until_estimating()
    n_mean = len(live.mean)
    live.peer.spin(0.6)
    assert live.status(INPUTS).level == b"\x02"
    assert len(live.mean) <= n_mean + 2


def test_stamps_going_backwards_are_rejected(live_aero_node):
    live = live_aero_node
    live.fly_until_estimating()
    rejected_before = int(live.values(INPUTS)["rejected flap samples"])
    got = live.estimates_of(live.flight.fly, 0.2, stamp_time=peer_now(live.peer) - 0.1)
    assert got == []
    assert int(live.values(INPUTS)["rejected flap samples"]) > rejected_before + 20


def test_a_jump_of_the_time_base_restarts_the_tracker(live_aero_node):
    """+0.4 s (within inputs.max_future_s, beyond tracker.max_gap_s): no
    estimates until the tracker has locked again."""
    live = live_aero_node
    live.fly_until_estimating()
    restarts_before = int(live.values(INPUTS)["tracker restarts"])
    got = live.estimates_of(live.flight.fly, 0.2, clock=lambda: time.time() + 0.4)
    assert got == []
    assert live.status(TRACKER).level == b"\x01"
    assert int(live.values(INPUTS)["tracker restarts"]) > restarts_before


def test_stamps_from_the_future_are_rejected_and_counted(live_aero_node):
    """A sender clock an hour ahead: every sample refused (TimeStampStatus),
    counted, and said; none keeps an input fresh."""
    live = live_aero_node
    live.fly_until_estimating()
    got = live.estimates_of(live.flight.fly, 0.5, clock=lambda: time.time() + 3600.0)
    assert got == []
    values = live.values(INPUTS)
    assert int(values["stamps from the future"]) > 50
    status = live.status(INPUTS)
    assert status.level >= b"\x01" and "ahead of the clock rejected" in status.message
    # An hour behind: refused as too old.
    live.outputs_during(live.flight.fly, 0.3, clock=lambda: time.time() - 3600.0)
    assert int(live.values(INPUTS)["stamps too old"]) > 30


def _set_parameter(live, name, parameter_value):
    setter = live.peer.node.create_client(SetParameters, "/aero_node/set_parameters")
    assert setter.wait_for_service(5.0)
    future = setter.call_async(SetParameters.Request(parameters=[Parameter(
        name=name, value=parameter_value)]))
    live.peer.wait_for(future.done, 15.0, "set_parameters")  # a busy machine: seconds
    return future.result().results[0]


def _get_parameter(live, name):
    getter = live.peer.node.create_client(GetParameters, "/aero_node/get_parameters")
    assert getter.wait_for_service(5.0)
    future = getter.call_async(GetParameters.Request(names=[name]))
    live.peer.wait_for(future.done, 5.0, "get_parameters")
    return future.result().values[0]


def _double(value):
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)


def test_a_bad_parameter_at_run_time_is_refused_and_the_old_value_kept(live_aero_node):
    live = live_aero_node
    refused = _set_parameter(live, "wing.span_m", _double(-1.0))
    assert not refused.successful and "wing.span_m" in refused.reason
    assert _get_parameter(live, "wing.span_m").double_value == 0.4
    assert _set_parameter(live, "mass.weight_kg", _double(0.030)).successful
    assert _get_parameter(live, "mass.weight_kg").double_value == 0.030
    # Still running, and estimating once the inputs are good.
    assert live.node.alive()
    live.fly_until_estimating()


def _integer(value):
    return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)


@pytest.mark.parametrize(("name", "value", "reason"), [
    # Each passed the schema once, then killed or crippled the node.
    ("diagnostics.rate_hz", _double(1e-300), ("[0.01, 100]", "Min: 0.01, Max: 100.0")),
    ("diagnostics.mean_rate_hz", _double(1e308), ("[0.01, 100]", "Min: 0.01, Max: 100.0")),
    ("wing.n_strips", _integer(10**9), ("[1, 500]", "Min: 1, Max: 500")),
    # A whole double for an integer key is that integer (then out of range).
    ("model.n_time_steps", _double(1e9), ("expected an integer in [8, 2000]",
                                          "Min: 8, Max: 2000")),
    # Valid alone, too large on board: refused by check_onboard.
    ("model.n_time_steps", _integer(2000), ("expected at most 200000 on board",)),
    ("mavlink.flap_source", ParameterValue(type=ParameterType.PARAMETER_STRING,
                                           string_value="servo:\u00b2"),
     ("expected servo:N (N 1-16",)),
])
def test_what_would_kill_the_node_is_refused_and_it_keeps_estimating(live_aero_node, name,
                                                                      value, reason):
    live = live_aero_node
    if name == "model.n_time_steps" and value.type == ParameterType.PARAMETER_INTEGER:
        assert _set_parameter(live, "wing.n_strips", _integer(101)).successful
    try:
        before = _get_parameter(live, name)
        refused = _set_parameter(live, name, value)
        assert not refused.successful and name in refused.reason
        # The schema's words, or rclpy's own check of the descriptor's range.
        assert any(text in refused.reason for text in reason), refused.reason
        assert _get_parameter(live, name) == before
        assert live.node.alive()
        live.fly_until_estimating()
    finally:
        _set_parameter(live, "wing.n_strips", _integer(20))


def test_a_key_read_at_start_only_is_refused_at_run_time(live_aero_node):
    live = live_aero_node
    refused = _set_parameter(live, "inputs.input_thread", ParameterValue(
        type=ParameterType.PARAMETER_BOOL, bool_value=False))
    assert not refused.successful and "read-only" in refused.reason.lower()
    assert _get_parameter(live, "inputs.input_thread").bool_value is True


def test_parameters_carry_their_range_and_meaning(live_aero_node):
    live = live_aero_node
    client = live.peer.node.create_client(DescribeParameters,
                                          "/aero_node/describe_parameters")
    assert client.wait_for_service(5.0)
    future = client.call_async(DescribeParameters.Request(
        names=["airfoil.eta_s", "wing.n_strips", "mavlink.system_id"]))
    live.peer.wait_for(future.done, 5.0, "describe_parameters")
    eta_s, n_strips, system_id = future.result().descriptors
    assert "suction" in eta_s.description and "[0, 1]" in eta_s.description
    assert (eta_s.floating_point_range[0].from_value,
            eta_s.floating_point_range[0].to_value) == (0.0, 1.0)
    assert n_strips.integer_range[0].from_value == 1
    assert (system_id.integer_range[0].from_value,
            system_id.integer_range[0].to_value) == (0, 255)


def test_use_sim_time(domain):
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


def test_optimizer_service_returns_a_feasible_optimum(domain):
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


def test_bad_parameter_at_start_exits_with_the_reason(domain):
    node = NodeProcess("aero_node", domain, ["-p", "airfoil.eta_s:=1.5"])
    assert node.process.wait(20) == 2
    assert "airfoil.eta_s: got 1.5, expected a finite number in [0, 1]" in node.output()


@pytest.mark.parametrize(("executable", "parameter", "message"), [
    ("aero_node", "diagnostics.rate_hz:=1e-300",
     "diagnostics.rate_hz: got 1e-300, expected a finite number in [0.01, 100]"),
    ("aero_node", "wing.n_strips:=1000000000",
     "wing.n_strips: got 1000000000, expected an integer in [1, 500]"),
    ("optimizer_node", "optimizer.max_iterations:=1e308",
     "optimizer.max_iterations: got 1e+308, expected an integer in [1, 10000]"),
    ("optimizer_node", "optimizer.multistart:=1000000000",
     "optimizer.multistart: got 1000000000, expected an integer in [0, 100]"),
])
def test_what_would_kill_a_node_at_start_exits_with_the_reason(domain, tmp_path, executable,
                                                                parameter, message):
    # In a params file of its own: after the installed one, it wins (a -p
    # does not win over a params file's value of the same key).
    name, _, value = parameter.partition(":=")
    section, _, leaf = name.partition(".")
    params = tmp_path / "bad.yaml"
    params.write_text(f"/**:\n  ros__parameters:\n    {section}:\n      {leaf}: {value}\n")
    node = NodeProcess(executable, domain, ["--params-file", str(params)])
    assert node.process.wait(20) == 2
    assert message in node.output()


def test_every_optimizer_call_is_answered_a_failure_with_its_reason(domain):
    """An optimization that cannot succeed (L/W >= 100) answers success:
    false, with the reason, and the node goes on answering."""
    node = NodeProcess("optimizer_node", domain, ["-p", "optimizer.multistart:=0",
                                                  "-p", "optimizer.min_lift_to_weight:=100.0",
                                                  "-p", "optimizer.max_iterations:=20"])
    peer = RosPeer(domain)
    try:
        client = peer.node.create_client(Trigger, "optimize_kinematics")
        peer.wait_for(client.service_is_ready, 20.0, "the optimize_kinematics service")
        answers = []
        for _ in range(2):
            future = client.call_async(Trigger.Request())
            peer.wait_for(future.done, 60.0, "the optimization")
            answers.append(future.result())
    finally:
        peer.close()
        node.stop()
    for response in answers:
        assert not response.success
        result = json.loads(response.message)
        assert result["success"] is False
        assert "lift >= 100 x weight fails" in result["message"]


@pytest.mark.parametrize("executable", ["aero_node", "optimizer_node"])
def test_an_unknown_key_in_a_params_file_exits_with_the_reason(domain, tmp_path, executable):
    """A typo in a params file is not silently ignored (the default would
    run): the node refuses to start, naming the key, as the CLI does."""
    typo = tmp_path / "typo.yaml"
    typo.write_text("/**:\n  ros__parameters:\n    wing:\n      spanm: 0.5\n")
    node = NodeProcess(executable, domain, ["--params-file", str(typo)])
    assert node.process.wait(20) == 2
    assert "wing.spanm: unknown key; wing has span_m" in node.output()


def test_a_climb_over_ros_gives_the_lift_of_the_angle_of_attack_and_is_measured(domain):
    """An 8 deg climb at 4 deg of angle of attack (imu pitch 12 deg, climb
    rate on `velocity`), with the accelerometer of an aircraft that has 1.3 x
    the model's lift: the wind-axis means are the model's at 4 deg; the
    measured mean is published in body axes; diagnostics say the model and
    accelerometer differ, and by what lift factor."""
    gamma, mass = math.radians(8.0), load_config().mass.weight_kg
    model = model_from_config(load_config())

    def accelerometer(state):
        now = model.instant(state)
        x, z = body_force(now.thrust, 1.3 * now.lift, state.axis_incidence)
        return x / mass, z / mass
    node = NodeProcess("aero_node", domain)
    peer = RosPeer(domain)
    try:
        flight = Flight(peer, flight_path=gamma, accelerometer=accelerometer)
        wind_mean = peer.collect(WrenchStamped, "aero/wind_wrench_mean")
        measured = peer.collect(WrenchStamped, "aero/measured_wrench_mean")
        diagnostics = peer.collect(DiagnosticArray, "/diagnostics")
        connect(peer, flight, ["aero/wind_wrench_mean", "/diagnostics"])
        flight.fly(6.0, air_every=4)
        peer.spin(1.2)
    finally:
        peer.close()
        node.stop()
    offline = model.cycle(CycleKinematics(F, U, A, math.radians(33), PITCH, math.pi / 2), 100)
    last = wind_mean[-1][1].wrench.force
    assert last.z == pytest.approx(offline.lift, rel=0.03), node.output()
    assert measured, node.output()
    force = measured[-1][1]
    assert force.header.frame_id == "base_link"
    expected = body_force(offline.thrust, 1.3 * offline.lift, PITCH)
    assert (force.wrench.force.x, force.wrench.force.z) == pytest.approx(expected, rel=0.05)
    statuses = {s.name: s for s in diagnostics[-1][1].status}
    check = statuses["aero_node: model vs accelerometer"]
    assert check.level == b"\x01" and "differ by" in check.message
    calibration = {kv.key: kv.value for kv in statuses["aero_node: calibration"].values}
    assert float(calibration["lift factor"]) == pytest.approx(1.3, abs=0.05)
    envelope = {kv.key: kv.value for kv in statuses["aero_node: flight envelope"].values}
    assert float(envelope["angle of attack [deg]"]) == pytest.approx(4.0, abs=0.1)
    assert float(envelope["flight path [deg]"]) == pytest.approx(8.0, abs=0.1)


def test_the_inputs_are_aero_nodes_own_remappable_and_qos_overridable(domain):
    """`ros2 node info /aero_node` lists its input subscriptions (no hidden
    second node), a remap by node name moves one, and a qos_overrides
    parameter sets its reliability."""
    from rclpy.qos import ReliabilityPolicy
    node = NodeProcess("aero_node", domain, [
        "-r", "aero_node:flap_state:=/wing/flap",
        "-p", "qos_overrides./air_pressure.subscription.reliability:=reliable"])
    peer = RosPeer(domain)
    try:
        peer.wait_for(lambda: "aero_node" in peer.node.get_node_names(), 20, "aero_node")
        peer.wait_for(lambda: len(peer.node.get_subscriber_names_and_types_by_node(
            "aero_node", "/")) >= 6, 10, "its subscriptions")
        topics = {name for name, _ in peer.node.get_subscriber_names_and_types_by_node(
            "aero_node", "/")}
        assert {"/wing/flap", "/airspeed", "/velocity", "/imu", "/air_pressure",
                "/air_temperature"} <= topics
        assert "/flap_state" not in topics
        assert not [n for n in peer.node.get_node_names() if n.startswith("aero_node_")]
        [pressure] = [info for info in peer.node.get_subscriptions_info_by_topic("/air_pressure")
                      if info.node_name == "aero_node"]
        assert pressure.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        [flap] = [info for info in peer.node.get_subscriptions_info_by_topic("/wing/flap")
                  if info.node_name == "aero_node"]
        assert flap.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        # The remapped topic is the one it estimates from.
        flight = Flight(peer)
        flight.flap = peer.publisher(JointState, "/wing/flap")
        wrenches = peer.collect(WrenchStamped, "aero/wrench")
        peer.wait_for(lambda: flight.flap.get_subscription_count() > 0, 10, "the remap")
        flight.fly(2.0)
        peer.spin(0.3)
        assert len(wrenches) > 150, node.output()
        # Its statuses named as diagnostic_updater names a node's tasks, its
        # fully qualified name the hardware id (as in a replay's bag).
        diagnostics = peer.collect(DiagnosticArray, "/diagnostics")
        peer.wait_for(lambda: len(diagnostics) > 0, 5, "diagnostics")
        statuses = diagnostics[-1][1].status
        assert {s.name for s in statuses} >= {"aero_node: inputs", "aero_node: flap tracker",
                                              "aero_node: calibration"}
        assert {s.hardware_id for s in statuses} == {"/aero_node"}
    finally:
        peer.close()
        node.stop()


def test_parameters_keep_their_declared_types(live_aero_node):
    """An integer for a float key is taken as that float (the parameter stays
    a double); a string is refused with the reason; clearing the harmonics
    (an empty array is PARAMETER_NOT_SET in rclpy, which would undeclare
    them) sets [0, 0, 0], "no harmonics", which can be set and cleared."""
    live = live_aero_node
    try:
        assert _set_parameter(live, "kinematics.frequency_hz", _integer(6)).successful
        value = _get_parameter(live, "kinematics.frequency_hz")
        assert value.type == ParameterType.PARAMETER_DOUBLE and value.double_value == 6.0
        refused = _set_parameter(live, "kinematics.frequency_hz", ParameterValue(
            type=ParameterType.PARAMETER_STRING, string_value="fast"))
        assert not refused.successful and "type" in refused.reason.lower()
        name = "kinematics.flap_harmonics"
        assert _get_parameter(live, name).double_array_value.tolist() == [0.0, 0.0, 0.0]
        harmonic = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                                  double_array_value=[2.0, 0.1, 30.0])
        assert _set_parameter(live, name, harmonic).successful
        assert _get_parameter(live, name).double_array_value.tolist() == [2.0, 0.1, 30.0]
        # Clearing (what `ros2 param set ... "[]"` sends) is "no harmonics".
        cleared = _set_parameter(live, name, ParameterValue(type=ParameterType.PARAMETER_NOT_SET))
        assert cleared.successful
        assert _get_parameter(live, name).double_array_value.tolist() == [0.0, 0.0, 0.0]
        assert _set_parameter(live, name, harmonic).successful
        none = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                              double_array_value=[0.0, 0.0, 0.0])
        assert _set_parameter(live, name, none).successful
        live.fly_until_estimating()
    finally:
        _set_parameter(live, "kinematics.frequency_hz", _double(4.0))


def test_ctrl_c_ends_aero_node_cleanly_at_any_moment(domain):
    """Ctrl-C 8 times at random moments of a run, from the node's first
    line on (its timers and the executor starting, spinning), topic-fed and
    reading a live MAVLink link: every time exit 0, no traceback, no
    RCLError. (Before the node's first line the process is importing: the
    console script's own imports are beyond the package, and Python ends on
    SIGINT there as any program does.)"""
    import random
    import signal
    import socket
    rng = random.Random(12)
    for run in range(8):
        args = []
        if run % 2:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.bind(("127.0.0.1", 0))
                args = ["-p", f"mavlink.url:=udpin:127.0.0.1:{s.getsockname()[1]}"]
        node = NodeProcess("aero_node", domain, args)
        deadline = time.monotonic() + 30
        while "estimating" not in node.output() and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(rng.uniform(0.0, 1.0))
        node.process.send_signal(signal.SIGINT)
        status = node.process.wait(20)
        output = node.output()
        assert status == 0, (run, output)
        for bad in ("Traceback", "RCLError", "terminate called"):
            assert bad not in output, (run, output)


def test_a_configured_drive_publishes_the_electrical_power_it_predicts(domain):
    """Issue 38, item 2: with drive.efficiency and drive.idle_power_w,
    aero_node publishes aero/power_electrical_mean, power_mean over the
    efficiency plus the idle draw; without a drive it publishes none."""
    from std_msgs.msg import Float64
    node = NodeProcess("aero_node", domain, ["-p", "drive.efficiency:=0.6",
                                             "-p", "drive.idle_power_w:=1.5"])
    peer = RosPeer(domain)
    try:
        flight = Flight(peer)
        power = peer.collect(Float64, "aero/power_mean")
        electrical = peer.collect(Float64, "aero/power_electrical_mean")
        connect(peer, flight, ["aero/power_mean", "aero/power_electrical_mean"])
        flight.fly(4.0)
        peer.spin(0.5)
    finally:
        peer.close()
        node.stop()
    assert len(electrical) > 10, node.output()
    # Published together, one after the other: the last of each are a pair.
    n = min(len(power), len(electrical))
    pairs = list(zip([m.data for _, m in power[-n:]], [m.data for _, m in electrical[-n:]],
                     strict=True))[-5:]
    assert any(e == pytest.approx(p / 0.6 + 1.5, rel=1e-9) for p, e in pairs), pairs
