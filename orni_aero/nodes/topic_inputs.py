# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""aero_node's input topics, the inputs' table's (``onboard/inputs.py``):
subscribed with sensor-data QoS and a deeper queue (a burst of flap samples
while the machine is busy is kept, not dropped), each message's values read
(from its CDR bytes on the input thread: no Python message built per
sample; by rclpy for any other encoding), stamped (the receive time where
the stamp is unset) and judged by the clock, then handed on."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from functools import partial

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.serialization import deserialize_message

from orni_aero.cdr import header_stamp
from orni_aero.nodes.input_thread import InputThread
from orni_aero.nodes.source_reading import message_class
from orni_aero.onboard.events import FLAP
from orni_aero.onboard.inputs import INPUT_TOPICS, cdr_ok, inputs_of_topic
from orni_aero.timing import StampGate, stamp_seconds

#: Queue of each input subscription: a second's flap samples at 100 Hz.
INPUT_DEPTH = 100


#: Flap messages without the flap joint warn while one came this recently [s].
JOINTLESS_WINDOW_S = 5.0


class TopicInputs:
    """Calls ``deliver(sec, nanosec, t, values)`` for each input message whose
    stamp is accepted, with the (kind, value) pairs it carries (at least
    one). A flap_state without the flap joint is counted (``missing_joint``)."""

    def __init__(self, node: Node, cfg, stamps: StampGate, deliver: Callable):
        self._node, self._stamps, self._deliver = node, stamps, deliver
        self.missing_joint = 0
        self.missing_joint_at = -math.inf  # when the latest came (monotonic)
        self.configure(cfg)
        sensor = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=INPUT_DEPTH,
                            reliability=ReliabilityPolicy.BEST_EFFORT,
                            durability=DurabilityPolicy.VOLATILE)
        topics = [(message_class(msg_type), topic, inputs_of_topic(topic))
                  for topic, msg_type in INPUT_TOPICS.items()]
        self.thread = None
        if cfg.inputs.input_thread:
            self.thread = InputThread(
                node, [(msg_type, topic, partial(self._on_serialized, msg_type, carried), True)
                       for msg_type, topic, carried in topics],
                sensor, min_interval_s=cfg.inputs.wakeup_interval_s)
        else:
            overriding = QoSOverridingOptions.with_default_policies()
            for msg_type, topic, carried in topics:
                node.create_subscription(msg_type, topic, partial(self._on_message, carried),
                                         sensor, qos_overriding_options=overriding)

    def configure(self, cfg) -> None:
        """The flap joint's name, and as the bytes it is matched against."""
        self._joint = cfg.inputs.flap_joint
        self._joint_bytes = self._joint.encode()

    def stop(self) -> None:
        if self.thread is not None:
            self.thread.stop()

    def _on_serialized(self, msg_type, carried, buffer: bytes) -> None:
        if not cdr_ok(buffer):  # not plain little-endian CDR: let rclpy read it
            self._on_message(carried, deserialize_message(buffer, msg_type))
            return
        joint = self._joint_bytes
        try:
            values = [(i.kind, i.from_cdr(buffer, joint)) for i in carried]
        except ValueError:  # cut short
            if carried[0].kind != FLAP:
                raise
            values = [(FLAP, None)]  # no flap joint to be read
        self._stamped(*header_stamp(buffer), values)

    def _on_message(self, carried, msg) -> None:
        self._stamped(msg.header.stamp.sec, msg.header.stamp.nanosec,
                      [(i.kind, i.from_message(msg, self._joint)) for i in carried])

    def without_joint_lately(self) -> bool:
        """Whether flap messages without the flap joint came in the last
        JOINTLESS_WINDOW_S (another publisher on the topic, now)."""
        return time.monotonic() - self.missing_joint_at < JOINTLESS_WINDOW_S

    def _stamped(self, sec: int, nanosec: int, values: list) -> None:
        present = [(kind, value) for kind, value in values if value is not None]
        if not present:
            if values[0][0] == FLAP:
                self.missing_joint += 1
                self.missing_joint_at = time.monotonic()
            return
        clock = self._node.get_clock()
        if stamp_seconds(sec, nanosec) <= 0.0:  # unset: the receive time
            sec, nanosec = clock.now().seconds_nanoseconds()
        t = stamp_seconds(sec, nanosec)
        # The stamp within the wall clock's tolerances (inputs.max_future_s and
        # max_past_s). With sim time every stamp is accepted: /clock comes from
        # the same log as the stamps, and arrives on a topic of its own, often a
        # little after them; it is no independent clock to judge by.
        if not clock.ros_time_is_active and not self._stamps.accepts(
                t, stamp_seconds(*clock.now().seconds_nanoseconds())):
            return
        self._deliver(sec, nanosec, t, present)
