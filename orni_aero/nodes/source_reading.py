# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""What mavlink_bridge and aero_node (reading mavlink.url itself: a MAVLink
link or log, a PX4 log or a bag) share on the ROS
side: the reader of ``mavlink.url``'s source (:class:`SourceReader`: the
wait for a log's first subscriber, its pace and /clock, the end of a log),
the input events as aero_node's input messages, the source's diagnostics
and the lines the link's state changes are logged with, and a
DiagnosticArray of statuses."""

from __future__ import annotations

import importlib
import threading
import time
from collections.abc import Callable

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from orni_aero.onboard.diagnostics import with_input_problems
from orni_aero.onboard.events import FLAP
from orni_aero.onboard.inputs import INPUT_OF_KIND, INPUT_TOPICS, INPUTS, Names
from orni_aero.sources.common import end_of_log, paced, source_status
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


#: The reader asks whether ROS is still up once in this many input events.
READER_OK_EVERY = 64


class SourceReader:
    """A source read on a thread of its own, each event given to
    ``on_event(event)``: a live link's as they come, a log's at
    mavlink.replay_rate in its own time, after a wait for a first subscriber
    to any of ``publishers()`` (its first seconds would go to nobody while
    discovery runs), with /clock from its time on ``clock_publisher``. At a
    log's end its counts are logged (``estimates()``, if given, says how
    many estimates it gave) and :attr:`finished` is set."""

    def __init__(self, node: Node, source, cfg, on_event: Callable, clock_publisher=None,
                 publishers: Callable[[], list] = list,
                 estimates: Callable[[], int] | None = None):
        self._node, self.source, self._mav = node, source, cfg.mavlink
        self._on_event, self._clock = on_event, clock_publisher
        self._publishers, self._estimates = publishers, estimates
        self.finished = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mavlink", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        source, mav = self.source, self._mav
        if source.log:
            wait_for_subscribers(self._publishers())
        events = source.events(blocking=True)
        if source.log:
            events = paced(source, events, mav.replay_rate, mav.max_time_jump_s)
        clock = ClockPublisher(self._clock) if source.log and self._clock else None
        try:
            for count, event in enumerate(events):
                # rclpy.ok() takes a lock and a call into rcl: asked every
                # READER_OK_EVERY events (a tenth of a second at the flap rate).
                if count % READER_OK_EVERY == 0 and not rclpy.ok():
                    return
                if clock is not None:
                    clock.at(event.time)
                self._on_event(event)
        except Exception as exc:  # never let a bad record end the node silently
            if rclpy.ok():  # not a publish in the moment of shutting down
                self._node.get_logger().error(f"mavlink reader stopped: {exc!r}")
        finally:
            if source.log:
                self._node.get_logger().info(end_of_log(
                    source, self._estimates() if self._estimates else None))
                self.finished.set()


def source_statuses(source, log_link: LinkLogger, statuses: list) -> list:
    """``statuses`` with the source's own (named by its kind: "mavlink",
    "ulog", "rosbag2") and, on a
    live link, its problems folded into the inputs' status; the link's state
    changes logged."""
    wall = time.time()
    if source.link is not None:
        statuses = with_input_problems(statuses, source.link.problems(wall))
    level, message, values = source_status(source, wall)
    if source.link is not None:
        log_link(source.link.autopilot.health.state, level, message)
    return [*statuses, (source.kind, level, message, values)]


def diagnostic_array(node: Node, statuses: list, stamp) -> DiagnosticArray:
    """A DiagnosticArray of named statuses (name, level, message, values),
    each with the node's fully qualified name as hardware id."""
    array = DiagnosticArray()
    array.header.stamp = stamp
    for name, level, message, values in statuses:
        status = DiagnosticStatus(level=bytes([level]), name=name, message=message,
                                  hardware_id=node.get_fully_qualified_name())
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array.status.append(status)
    return array
