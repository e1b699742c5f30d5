# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""aero_node: live lift, thrust, power and stall state from flap angle and
airspeed. A thin adapter over :class:`orni_aero.onboard.estimator.AeroEstimator`.

Inputs (sensor-data QoS): ``flap_state`` (sensor_msgs/JointState, joint
``inputs.flap_joint``), ``airspeed`` (geometry_msgs/TwistStamped,
twist.linear.x), optional ``velocity`` (TwistStamped in a local level ENU
frame: twist.linear.z is the climb rate), ``imu`` (sensor_msgs/Imu:
orientation gives the attitude pitch, linear_acceleration the specific
force), ``air_pressure`` and ``air_temperature``. Outputs (reliable): see the
README's topic table; ``aero/wrench*`` in body axes, ``aero/wind_wrench*`` in
wind axes. Every flap sample that gives an estimate publishes the
instantaneous wrench, power and stall share at the sample's time stamp; the
cycle means and the strip markers follow at ``diagnostics.mean_rate_hz`` while
estimates are being made; ``/diagnostics`` at ``diagnostics.rate_hz``.
"""

from __future__ import annotations

import gc
import sys
import threading
import time
from functools import partial

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from orni_aero.cdr import header_stamp
from orni_aero.config import Config
from orni_aero.mavlink.source import (
    SOURCE_STATUS,
    end_of_log,
    link_problems,
    paced,
    source_status,
)
from orni_aero.mavlink.sources import open_source
from orni_aero.nodes.input_thread import InputThread
from orni_aero.nodes.mavlink_io import (
    ClockPublisher,
    InputPublishers,
    LinkLogger,
    message_class,
    to_stamp,
    wait_for_subscribers,
)
from orni_aero.nodes.parameters import declare_config, watch_config
from orni_aero.nodes.run import run_node
from orni_aero.onboard.diagnostics import (
    estimator_statuses,
    named,
    with_estimate_policy,
    with_input_problems,
)
from orni_aero.onboard.estimator import AeroEstimator, Estimate, check_onboard
from orni_aero.onboard.events import FLAP
from orni_aero.onboard.inputs import INPUT_TOPICS, cdr_ok, inputs_of_topic
from orni_aero.onboard.markers import TRIANGLE_CORNERS, StripGeometry
from orni_aero.onboard.outputs import MEANS, OUTPUTS, PER_SAMPLE, packers
from orni_aero.timing import StampGate, seconds_stamp, stamp_seconds

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
#: The per-sample outputs keep five seconds of samples at 200 Hz for a
#: subscriber that lags on a busy machine (reliable, so none is lost).
RELIABLE_PER_SAMPLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.VOLATILE)
#: Queue of each input subscription: a second's flap samples at 100 Hz.
INPUT_DEPTH = 100
#: The reader of mavlink.url asks whether ROS is still up once in this many
#: input events.
READER_OK_EVERY = 64
#: Length of a force arrow per newton of strip force [m/N].
ARROW_SCALE = 2.0
GREEN = ColorRGBA(r=0.1, g=0.8, b=0.2, a=0.9)
RED = ColorRGBA(r=0.9, g=0.1, b=0.1, a=0.9)
BLUE = ColorRGBA(r=0.2, g=0.4, b=1.0, a=0.9)
#: The colours of one strip's six vertices (two triangles).
GREEN_QUAD, RED_QUAD = (GREEN,) * 6, (RED,) * 6


class AeroNode(Node):
    def __init__(self):
        super().__init__("aero_node")
        self.cfg = declare_config(self)
        cost = check_onboard(self.cfg)  # a configuration it cannot run on: exit 2
        self.estimator = AeroEstimator(self.cfg)
        self.stamps = StampGate(self.cfg.inputs.max_future_s, self.cfg.inputs.max_past_s)
        # The inputs may arrive on a thread of their own; the estimator is shared.
        self._lock = threading.Lock()
        watch_config(self, lambda: self.cfg, self._reconfigure, check_onboard)
        self.missing_joint = 0
        # The latest published instant and its stamp, one tuple so that the
        # timer thread reads a matching pair.
        self._published: tuple[Estimate, int, int] | None = None

        self.input_thread = self.source = self.reader = None
        self.finished = threading.Event()
        self._log_time: float | None = None  # a log's time, read in one process
        if self.cfg.mavlink.url != "-":
            self._read_mavlink()
        else:
            self._subscribe_inputs()

        # The outputs' table (onboard/outputs.py); every publisher honours
        # qos_overrides.<topic>.publisher.* (a best-effort per-sample output
        # costs less to send).
        overriding = QoSOverridingOptions.with_default_policies()
        self.publishers_by_topic = {
            o.topic: self.create_publisher(
                message_class(o.type), o.topic,
                RELIABLE_PER_SAMPLE if o.rate == PER_SAMPLE else RELIABLE,
                qos_overriding_options=overriding)
            for o in OUTPUTS}
        pub = self.publishers_by_topic
        self._per_sample_outputs = [(pub[o.topic], o) for o in OUTPUTS if o.rate == PER_SAMPLE]
        self._mean_outputs = [(pub[o.topic], o) for o in OUTPUTS
                              if o.rate == MEANS and o.value is not None]
        self.pub_strips, self.pub_diagnostics = pub["aero/strips"], pub["/diagnostics"]
        self._look_up_subscribers()
        self._apply_to_outputs(self.cfg)
        self._timers = []
        self._start_timers()
        if self.reader is not None:
            self.reader.start()
        self.get_logger().info(
            f"estimating for a {self.cfg.wing.span_m:g} m {self.cfg.wing.planform} wing, "
            f"{self.cfg.model.variant} variant; flap joint '{self.cfg.inputs.flap_joint}'; "
            f"the estimator needs {cost.describe()}")

    # -- inputs: topics, or MAVLink read here ---------------------------------

    def _subscribe_inputs(self) -> None:
        """The input topics of the inputs' table (``onboard/inputs.py``),
        sensor-data QoS with a deeper queue (a burst of flap samples while the
        machine is busy is kept, not dropped). On the input thread they are
        read serialized: no Python message built per sample."""
        sensor = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=INPUT_DEPTH,
                            reliability=ReliabilityPolicy.BEST_EFFORT,
                            durability=DurabilityPolicy.VOLATILE)
        topics = [(message_class(msg_type), topic, inputs_of_topic(topic))
                  for topic, msg_type in INPUT_TOPICS.items()]
        if self.cfg.inputs.input_thread:
            self.input_thread = InputThread(
                self, [(msg_type, topic, partial(self._on_serialized, msg_type, carried), True)
                       for msg_type, topic, carried in topics],
                sensor, min_interval_s=self.cfg.inputs.wakeup_interval_s)
        else:
            overriding = QoSOverridingOptions.with_default_policies()
            for msg_type, topic, carried in topics:
                self.create_subscription(msg_type, topic, partial(self._on_message, carried),
                                         sensor, qos_overriding_options=overriding)

    def _read_mavlink(self) -> None:
        """mavlink.url set: the MAVLink source (a live link with its autopilot
        link, or a log) read on a thread of its own, straight into the
        estimator: no ROS message per sample. A log is replayed at
        mavlink.replay_rate in its own time: outputs are stamped with it, the
        node's freshness is judged by it, and /clock is published from it
        for the tools and nodes on sim time; the node ends with the log."""
        mav = self.cfg.mavlink
        self.source = open_source(mav.url, self.cfg, live=True)
        self.pub_clock = self.create_publisher(Clock, "/clock", RELIABLE) \
            if self.source.log else None
        rate = self.cfg.inputs.republish_rate_hz
        self.republish = InputPublishers(
            self, self.cfg.inputs.frame_id, self.cfg.inputs.flap_joint,
            qos_profile_sensor_data, 1.0 / rate) if rate > 0 else None
        self._log_link = LinkLogger(self)
        # Started once the publishers exist (the end of __init__).
        self.reader = threading.Thread(target=self._read, name="mavlink", daemon=True)

    def _read(self) -> None:
        source, mav = self.source, self.cfg.mavlink
        if source.log:
            wait_for_subscribers([p for p, _ in self._per_sample_outputs])
            self._look_up_subscribers()
        events = source.events(blocking=True)
        if source.log:
            events = paced(source, events, mav.replay_rate, mav.max_time_jump_s)
        clock = ClockPublisher(self.pub_clock) if source.log else None
        segment = 1
        try:
            for count, event in enumerate(events):
                # rclpy.ok() takes a lock and a call into rcl: asked every
                # READER_OK_EVERY events (a tenth of a second at the flap rate).
                if count % READER_OK_EVERY == 0 and not rclpy.ok():
                    return
                if clock is not None:
                    self._log_time = event.time
                    clock.at(event.time)
                if self.republish is not None:
                    self.republish.publish(event.kind, event.value, event.time)
                with self._lock:
                    if source.counts.segments != segment:  # another piece of the log
                        segment = source.counts.segments
                        self.estimator.start_afresh()
                    result = self.estimator.feed(event)
                if isinstance(result, Estimate):
                    self._publish_instant(result, *seconds_stamp(event.time))
        except Exception as exc:  # never let a bad record end the node silently
            if rclpy.ok():  # not a publish in the moment of shutting down
                self.get_logger().error(f"mavlink reader stopped: {exc!r}")
        finally:
            if source.log:
                self.get_logger().info(end_of_log(source, self.estimator.counters.estimates))
                self.finished.set()

    # -- configuration -------------------------------------------------------

    def _start_timers(self) -> None:
        for timer in self._timers:
            self.destroy_timer(timer)
        d = self.cfg.diagnostics
        self._timers = [self.create_timer(1.0 / d.rate_hz, self.publish_diagnostics),
                        self.create_timer(1.0 / d.mean_rate_hz, self.publish_means)]

    def _reconfigure(self, cfg: Config) -> None:
        rates_changed = (cfg.diagnostics.rate_hz != self.cfg.diagnostics.rate_hz
                         or cfg.diagnostics.mean_rate_hz != self.cfg.diagnostics.mean_rate_hz)
        self.cfg = cfg
        self.stamps.max_future_s = cfg.inputs.max_future_s
        self.stamps.max_past_s = cfg.inputs.max_past_s
        with self._lock:
            self.estimator.configure(cfg)
            self._apply_to_outputs(cfg)
        if rates_changed:
            self._start_timers()
        self.get_logger().info("parameters changed: configuration applied")

    def _apply_to_outputs(self, cfg: Config) -> None:
        """What the per-sample path keeps of the configuration: the flap joint
        as the bytes it is matched against, the frame, the strip markers."""
        self._flap_joint = cfg.inputs.flap_joint.encode()
        pack = packers(cfg.inputs.frame_id, cfg.inputs.wind_frame_id)
        self._per_sample = [(publisher.publish, o.value, pack[o.topic])
                            for publisher, o in self._per_sample_outputs]
        self._means = [(publisher.publish, o.value, pack[o.topic])
                       for publisher, o in self._mean_outputs]
        self._build_markers()

    # -- inputs ----------------------------------------------------------------

    def _now(self) -> float:
        """The node's time: a log's own while one is read here, else the clock's."""
        if self._log_time is not None:
            return self._log_time
        return stamp_seconds(*self.get_clock().now().seconds_nanoseconds())

    def _stamp_or_now(self, sec: int, nanosec: int) -> tuple[int, int]:
        """A message's stamp; the receive time where the stamp is unset."""
        if stamp_seconds(sec, nanosec) > 0.0:
            return sec, nanosec
        return self.get_clock().now().seconds_nanoseconds()

    def _accepted(self, t: float) -> bool:
        """The stamp within the wall clock's tolerances (inputs.max_future_s
        and max_past_s). With sim time every stamp is accepted: /clock comes
        from the same log as the stamps, and arrives on a topic of its own,
        often a little after them; it is no independent clock to judge by."""
        clock = self.get_clock()
        if clock.ros_time_is_active:
            return True
        return self.stamps.accepts(t, stamp_seconds(*clock.now().seconds_nanoseconds()))

    def _on_serialized(self, msg_type, carried, buffer: bytes) -> None:
        """A serialized input message: its values read from the CDR bytes
        (``orni_aero.cdr``), or by rclpy where they are not plain
        little-endian CDR."""
        if not cdr_ok(buffer):
            self._on_message(carried, deserialize_message(buffer, msg_type))
            return
        joint = self._flap_joint
        try:
            values = [(i.kind, i.from_cdr(buffer, joint)) for i in carried]
        except ValueError:  # cut short
            if carried[0].kind != FLAP:
                raise
            values = [(FLAP, None)]  # no flap joint to be read
        self._deliver(*header_stamp(buffer), values)

    def _on_message(self, carried, msg) -> None:
        joint = self.cfg.inputs.flap_joint
        self._deliver(msg.header.stamp.sec, msg.header.stamp.nanosec,
                      [(i.kind, i.from_message(msg, joint)) for i in carried])

    def _deliver(self, sec: int, nanosec: int, values: list) -> None:
        """The values one message carries (None: not given), to the
        estimator at the message's stamp (its receive time where unset),
        where the stamp is accepted; a flap sample's estimate published at
        that stamp."""
        present = [(kind, value) for kind, value in values if value is not None]
        if not present:
            if values[0][0] == FLAP:
                self.missing_joint += 1
            return
        sec, nanosec = self._stamp_or_now(sec, nanosec)
        t = stamp_seconds(sec, nanosec)
        if not self._accepted(t):
            return
        with self._lock:
            for kind, value in present:
                result = self.estimator.sample(kind, t, value)
        if isinstance(result, Estimate):
            self._publish_instant(result, sec, nanosec)

    # -- outputs --------------------------------------------------------------------

    def _publish_instant(self, est: Estimate, sec: int, nanosec: int) -> None:
        # The per-sample messages are packed straight into CDR bytes
        # (onboard/outputs.packers), which rclpy publishes as they are: no
        # Python message filled in and converted to C at 500 Hz. A topic
        # nobody subscribes to is skipped (its publish would still serialize
        # and write, and with volatile durability no subscriber could ever
        # get that sample); who subscribes is looked up at the means' rate,
        # not at every sample.
        for (publish, value_of, pack), subscribed in zip(self._per_sample, self._subscribed,
                                                         strict=True):
            if subscribed:
                value = value_of(est)
                if value is not None:
                    publish(pack(sec, nanosec, value))
        self._published = (est, sec, nanosec)

    def _look_up_subscribers(self) -> None:
        """Which per-sample outputs have a subscriber (at the means' rate)."""
        self._subscribed = tuple(publisher.get_subscription_count() > 0
                                 for publisher, _ in self._per_sample_outputs)

    def publish_means(self) -> None:
        """The cycle means of the latest estimate, at its stamp (the
        outputs' table), and the strip markers where someone subscribes."""
        self._look_up_subscribers()
        published = self._published
        if published is None or not self.estimator.estimating(self._now()):
            return
        est, sec, nanosec = published
        for publish, value_of, pack in self._means:
            value = value_of(est)
            if value is not None:
                publish(pack(sec, nanosec, value))
        if self.pub_strips.get_subscription_count():  # the costliest message here
            self.pub_strips.publish(self._markers(est, Time(sec=sec, nanosec=nanosec)))

    def _build_markers(self) -> None:
        """The strip markers for this wing, built once per configuration and
        filled in at each publish: a TRIANGLE_LIST with a flat quad per strip
        of both wings, coloured per vertex (green attached, red separated),
        and a LINE_LIST with a line per strip along its force (thrust x, lift
        z), ARROW_SCALE m per N. The geometry is
        :class:`~orni_aero.onboard.markers.StripGeometry`'s.

        Two list markers rather than a marker per strip: rclpy converts a
        Marker to C field by field, nested fields included, and 4 x n_strips
        of them cost about twice what these do."""
        self._geometry = geometry = StripGeometry(self.estimator.wing)
        self._corners = [Point(x=x) for x in geometry.corner_x.tolist()]
        strips = Marker(type=Marker.TRIANGLE_LIST, action=Marker.ADD, ns="strips", id=0,
                        color=GREEN, points=[self._corners[4 * quad + corner]
                                             for quad in range(2 * geometry.n_strips)
                                             for corner in TRIANGLE_CORNERS])
        strips.scale.x = strips.scale.y = strips.scale.z = 1.0
        forces = Marker(type=Marker.LINE_LIST, action=Marker.ADD, ns="forces", id=0,
                        color=BLUE, points=[Point() for _ in range(4 * geometry.n_strips)])
        forces.scale.x = 0.002  # line width [m]
        for marker in (strips, forces):
            marker.header.frame_id = self.cfg.inputs.frame_id
        self._strip_marker, self._force_marker = strips, forces
        self._marker_array = MarkerArray(markers=[strips, forces])

    def _markers(self, est: Estimate, stamp) -> MarkerArray:
        """The strips at the estimate's flap angle and flow state."""
        strips = est.instant.strips
        beta = est.flap.flap_angle
        ys, zs = self._geometry.corners(beta)
        for corner, y, z in zip(self._corners, ys.tolist(), zs.tolist(), strict=True):
            corner.y, corner.z = y, z
        per_strip = [GREEN_QUAD if attached else RED_QUAD
                     for attached in strips.attached.tolist()]
        self._strip_marker.colors = [c for quad in per_strip for c in quad] * 2
        start_y, start_z, end_x, end_z = self._geometry.force_lines(
            beta, strips.thrust, est.lift_scale * strips.lift, est.angle_of_attack, ARROW_SCALE)
        points = self._force_marker.points
        for start, end, x, y, z0, x1, z1 in zip(
                points[0::2], points[1::2], self._geometry.line_x.tolist(), start_y.tolist(),
                start_z.tolist(), end_x.tolist(), end_z.tolist(), strict=True):
            start.x, start.y, start.z = x, y, z0
            end.x, end.y, end.z = x1, y, z1
        self._strip_marker.header.stamp = self._force_marker.header.stamp = stamp
        return self._marker_array

    def close(self) -> None:
        if self.input_thread is not None:
            self.input_thread.stop()
        if self.source is not None:
            self.source.stop()

    def publish_diagnostics(self) -> None:
        now = self._now()
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg() if self._log_time is None \
            else to_stamp(now)
        with self._lock:
            snapshot = self.estimator.snapshot(now)
            statuses = with_estimate_policy(estimator_statuses(snapshot), snapshot,
                                            self.missing_joint,
                                            self.stamps if self.source is None else None)
        if self.source is not None:
            wall = time.time()
            if self.source.link is not None:
                statuses = with_input_problems(statuses, link_problems(self.source, wall))
            level, message, values = source_status(self.source, wall)
            if self.source.link is not None:
                self._log_link(self.source.link.health.state, level, message)
            statuses.append((SOURCE_STATUS, level, message, values))
        for name, level, message, values in named(statuses, self.get_name()):
            status = DiagnosticStatus(level=bytes([level]), name=name, message=message,
                                      hardware_id=self.get_fully_qualified_name())
            status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
            array.status.append(status)
        self.pub_diagnostics.publish(array)


def _spin(node: AeroNode) -> None:
    # Everything built so far lives as long as the node: keep the garbage
    # collector's frequent passes (hundreds of allocations a sample) off it.
    gc.freeze()
    if node.source is None or not node.source.log:
        rclpy.spin(node)
        return
    while rclpy.ok() and not node.finished.is_set():  # a log read here: until its end
        rclpy.spin_once(node, timeout_sec=0.1)
    if node.finished.is_set():
        node.publish_means()
        node.publish_diagnostics()
        time.sleep(0.3)  # let the last messages go out


def main(args=None) -> int:
    return run_node("aero_node", AeroNode, _spin, args)


if __name__ == "__main__":
    sys.exit(main())
