# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""What mavlink_bridge and aero_node (reading MAVLink itself) share on the ROS
side: the source of ``mavlink.url``, the wait for a log's first subscriber,
the input events as aero_node's input messages, a log's /clock, and the
lines the link's state changes are logged with."""

from __future__ import annotations

import importlib
import time

import rclpy
from builtin_interfaces.msg import Time
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from orni_aero.onboard.events import FLAP
from orni_aero.onboard.inputs import INPUT_OF_KIND, INPUT_TOPICS, INPUTS, Names
from orni_aero.timing import seconds_stamp

#: How long a log replay waits for a subscriber before it starts [s].
LOG_SUBSCRIBER_WAIT_S = 10.0
#: The log time between two /clock messages of a replay [s].
CLOCK_PERIOD_S = 0.01


def wait_for_subscribers(publishers) -> None:
    """A log's first seconds would go to nobody while discovery runs: wait (a
    while, LOG_SUBSCRIBER_WAIT_S) for a subscriber to any of ``publishers``."""
    deadline = time.monotonic() + LOG_SUBSCRIBER_WAIT_S
    while (rclpy.ok() and time.monotonic() < deadline
           and not any(p.get_subscription_count() for p in publishers)):
        time.sleep(0.05)


def to_stamp(t: float) -> Time:
    sec, nanosec = seconds_stamp(t)
    return Time(sec=sec, nanosec=nanosec)


def message_class(name: str):
    """The message class of a type named as rosbag2 names it
    (``geometry_msgs/msg/WrenchStamped``)."""
    package, _, message = name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), message)


class InputPublishers:
    """aero_node's input topics, published from events: a message of the
    inputs' table (``onboard/inputs.py``) for each, packed into its CDR bytes
    there (what a replay's bag records too). ``min_interval_s`` > 0
    publishes each kind at most that often (a bag of the inputs, not every
    sample)."""

    def __init__(self, node: Node, frame_id: str, joint: str, qos, min_interval_s: float = 0.0):
        publishers = {topic: node.create_publisher(message_class(msg_type), topic, qos)
                      for topic, msg_type in INPUT_TOPICS.items()}
        names = Names(joint.encode(), frame_id.encode())
        self._publish = {i.kind: (publishers[i.topic].publish, i.packer(names)) for i in INPUTS}
        self.flap = publishers[INPUT_OF_KIND[FLAP].topic]
        self._min_interval = min_interval_s
        self._last = dict.fromkeys(self._publish, -float("inf"))

    def publish(self, kind: str, value, t: float) -> None:
        """One event at time ``t`` [s], as its message."""
        if self._min_interval:
            if t - self._last[kind] < self._min_interval:
                return
            self._last[kind] = t
        publish, pack = self._publish[kind]
        publish(pack(*seconds_stamp(t), value))


class LinkLogger:
    """A line when the link's state or level changes, not one a message."""

    def __init__(self, node: Node):
        self._node = node
        self._logged = ("connected", 0)

    def __call__(self, state: str, level: int, message: str) -> None:
        if (state, level) == self._logged:
            return
        self._logged = (state, level)
        # One call site a severity: rclpy refuses a site whose severity changes.
        log = self._node.get_logger()
        if level == 0:
            log.info(message)
        elif level == 1:
            log.warning(message)
        else:
            log.error(message)


class ClockPublisher:
    """/clock of a log replay, from the log's time: at most every
    CLOCK_PERIOD_S of it (rosbag2's player publishes 40 Hz; a message per
    input sample would wake every sim-time node at the flap rate)."""

    def __init__(self, publisher):
        self._publisher = publisher
        self._next = -float("inf")

    def at(self, t: float) -> None:
        if t >= self._next or t < self._next - 2 * CLOCK_PERIOD_S:  # a new segment too
            self._next = t + CLOCK_PERIOD_S
            self._publisher.publish(Clock(clock=to_stamp(t)))
