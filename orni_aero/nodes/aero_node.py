# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""aero_node: live lift, thrust, power and stall state from flap angle and
airspeed. A thin adapter over :class:`orni_aero.onboard.estimator.AeroEstimator`.

Inputs (sensor-data QoS): the topics of the inputs table
(:data:`orni_aero.onboard.inputs.INPUTS`: ``flap_state``, ``airspeed``,
``velocity``, ``imu``, ``air_pressure``, ``air_temperature``; the README's
topic table). Outputs (reliable): see the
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

import rclpy
from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.qos_overriding_options import QoSOverridingOptions
from rosgraph_msgs.msg import Clock

from orni_aero.config import Config
from orni_aero.link.live import open_live
from orni_aero.link.parameters import ParameterServer
from orni_aero.link.telemetry import telemetry_plan
from orni_aero.nodes.parameters import declare_config, watch_config
from orni_aero.nodes.run import run_node
from orni_aero.nodes.source_reading import (
    InputPublishers,
    LinkLogger,
    SourceReader,
    diagnostic_array,
    message_class,
    source_statuses,
    to_stamp,
)
from orni_aero.nodes.strip_markers import StripMarkers
from orni_aero.nodes.topic_inputs import TopicInputs
from orni_aero.onboard.admission import check_onboard
from orni_aero.onboard.diagnostics import (
    estimator_statuses,
    named,
    with_estimate_policy,
)
from orni_aero.onboard.estimator import AeroEstimator, Estimate
from orni_aero.onboard.outputs import MEANS, OUTPUTS, PER_SAMPLE, packers
from orni_aero.sources.opening import open_source
from orni_aero.timing import StampGate, seconds_stamp, stamp_seconds

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
#: The per-sample outputs keep five seconds of samples at 200 Hz for a
#: subscriber that lags on a busy machine (reliable, so none is lost).
RELIABLE_PER_SAMPLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.VOLATILE)


class AeroNode(Node):
    def __init__(self):
        super().__init__("aero_node")
        self.cfg = declare_config(self)
        cost = check_onboard(self.cfg)  # a configuration it cannot run on: exit 2
        self.estimator = AeroEstimator(self.cfg)
        self.stamps = StampGate(self.cfg.inputs.max_future_s, self.cfg.inputs.max_past_s)
        # The inputs may arrive on a thread of their own; the estimator is shared.
        self._lock = threading.Lock()
        watch_config(self, lambda: self.cfg, self._reconfigure, self._check)
        # The latest published instant and its stamp, one tuple so that the
        # timer thread reads a matching pair.
        self._published: tuple[Estimate, int, int] | None = None

        self.source = self.reader = self.downlink = None
        self.finished = threading.Event()  # a log read here: its end (the reader's)
        self._log_time: float | None = None  # a log's time, read in one process
        self.topic_inputs = None
        if self.cfg.mavlink.url != "-":
            self._read_mavlink()
        else:
            self.topic_inputs = TopicInputs(self, self.cfg, self.stamps, self._deliver)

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

    def _read_mavlink(self) -> None:
        """mavlink.url set: the MAVLink source (a live link with its autopilot
        link, or a log) read on a thread of its own, straight into the
        estimator: no ROS message per sample. A log is replayed at
        mavlink.replay_rate in its own time: outputs are stamped with it, the
        node's freshness is judged by it, and /clock is published from it
        for the tools and nodes on sim time; the node ends with the log."""
        self.source = open_source(self.cfg.mavlink.url, self.cfg, open_live=open_live)
        # A live link: the estimates down to the pilot (link/telemetry.py),
        # and the node's tunables on the MAVLink parameter protocol.
        link = self.source.link
        if link is not None:  # a live MAVLink link
            self.downlink = link.open_downlink(self.cfg)
            link.serve_parameters(ParameterServer(lambda: self.cfg, self._set_from_mavlink,
                                                  signing=link.signing is not None))
            for warning in link.warnings():
                self.get_logger().warning(warning)
        clock = self.create_publisher(Clock, "/clock", RELIABLE) if self.source.log else None
        rate = self.cfg.inputs.republish_rate_hz
        self.republish = InputPublishers(
            self, self.cfg.inputs.frame_id, self.cfg.inputs.flap_joint,
            qos_profile_sensor_data, 1.0 / rate) if rate > 0 else None
        self._log_link = LinkLogger(self)
        self._segment = 1
        # Started once the publishers exist (the end of __init__).
        self.reader = SourceReader(
            self, self.source, self.cfg, self._on_event, clock,
            publishers=lambda: [p for p, _ in self._per_sample_outputs],
            estimates=lambda: self.estimator.counters.estimates)
        self.finished = self.reader.finished

    def _on_event(self, event) -> None:
        """One event of the source read here: to the estimator (a new piece
        of a log starts it afresh), a flap sample's estimate published at
        the event's time."""
        if self.source.log:
            self._log_time = event.time
        if self.republish is not None:
            self.republish.publish(event.kind, event.value, event.time)
        with self._lock:
            if self.source.counts.segments != self._segment:  # another piece of the log
                self._segment = self.source.counts.segments
                self.estimator.start_afresh()
            result = self.estimator.feed(event)
        if isinstance(result, Estimate):
            self._publish_instant(result, *seconds_stamp(event.time))

    # -- configuration -------------------------------------------------------

    def _start_timers(self) -> None:
        for timer in self._timers:
            self.destroy_timer(timer)
        d = self.cfg.diagnostics
        self._timers = [self.create_timer(1.0 / d.rate_hz, self.publish_diagnostics),
                        self.create_timer(1.0 / d.mean_rate_hz, self.publish_means)]

    def _check(self, cfg: Config) -> None:
        """A changed configuration the node can run on (ConfigError else):
        the model on board, the downlink within its budget."""
        check_onboard(cfg)
        if self.downlink is not None:
            telemetry_plan(cfg, self.downlink.plan.names, self.downlink.plan.signed)

    def _set_from_mavlink(self, key: str, value) -> str | None:
        """A PARAM_SET from the ground station, as a ROS parameter change (the
        same checks; ``ros2 param get`` then shows it): None, or why not."""
        result = self.set_parameters([Parameter(key, value=value)])[0]
        return None if result.successful else result.reason

    def _reconfigure(self, cfg: Config) -> None:
        rates_changed = (cfg.diagnostics.rate_hz != self.cfg.diagnostics.rate_hz
                         or cfg.diagnostics.mean_rate_hz != self.cfg.diagnostics.mean_rate_hz)
        self.cfg = cfg
        self.stamps.max_future_s = cfg.inputs.max_future_s
        self.stamps.max_past_s = cfg.inputs.max_past_s
        with self._lock:
            self.estimator.configure(cfg)
            self._apply_to_outputs(cfg)
        if self.downlink is not None:
            self.downlink.configure(cfg)  # checked within the budget already
        if rates_changed:
            self._start_timers()
        self.get_logger().info("parameters changed: configuration applied")

    def _apply_to_outputs(self, cfg: Config) -> None:
        """What the per-sample path keeps of the configuration: the flap joint
        as the bytes it is matched against, the frames, the strip markers."""
        if self.topic_inputs is not None:
            self.topic_inputs.configure(cfg)
        pack = packers(cfg.inputs.frame_id, cfg.inputs.wind_frame_id)
        self._per_sample = [(publisher.publish, o.value, pack[o.topic])
                            for publisher, o in self._per_sample_outputs]
        self._means = [(publisher.publish, o.value, pack[o.topic])
                       for publisher, o in self._mean_outputs]
        self._strip_markers = StripMarkers(self.estimator.wing, cfg.inputs.frame_id)

    # -- inputs ----------------------------------------------------------------

    def _now(self) -> float:
        """The node's time: a log's own while one is read here, else the clock's."""
        if self._log_time is not None:
            return self._log_time
        return stamp_seconds(*self.get_clock().now().seconds_nanoseconds())

    def _deliver(self, sec: int, nanosec: int, t: float, values: list) -> None:
        """The values of one input message at its stamp, to the estimator; a
        flap sample's estimate published at that stamp."""
        with self._lock:
            for kind, value in values:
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
        if self.downlink is not None:
            self.downlink.offer(est)
        for publish, value_of, pack in self._means:
            value = value_of(est)
            if value is not None:
                publish(pack(sec, nanosec, value))
        if self.pub_strips.get_subscription_count():  # the costliest message here
            self.pub_strips.publish(self._strip_markers.at(est, Time(sec=sec, nanosec=nanosec)))

    def close(self) -> None:
        if self.topic_inputs is not None:
            self.topic_inputs.stop()
        if self.source is not None:
            self.source.stop()

    def publish_diagnostics(self) -> None:
        now = self._now()
        with self._lock:
            snapshot = self.estimator.snapshot(now)
            topics = self.topic_inputs
            statuses = with_estimate_policy(estimator_statuses(snapshot), snapshot,
                                            topics.missing_joint if topics else 0,
                                            self.stamps if self.source is None else None,
                                            topics is not None and topics.without_joint_lately())
        if self.downlink is not None:
            self.downlink.hear(snapshot)
        if self.source is not None:
            statuses = source_statuses(self.source, self._log_link, statuses)
        stamp = self.get_clock().now().to_msg() if self._log_time is None else to_stamp(now)
        self.pub_diagnostics.publish(diagnostic_array(self, named(statuses, self.get_name()),
                                                      stamp))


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
