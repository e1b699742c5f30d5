# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""What mavlink_bridge and aero_node (reading MAVLink itself) share on the ROS
side: the source of ``mavlink.url``, the wait for a log's first subscriber,
the input events as aero_node's input messages, a log's /clock, and the
lines the link's state changes are logged with."""

from __future__ import annotations

import time

import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure, Imu, JointState, Temperature

from orni_aero.aero.frames import quaternion_rep103
from orni_aero.onboard.events import ACCEL, AIRSPEED, ATTITUDE, CLIMB, FLAP, PRESSURE, TEMPERATURE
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


#: Input topics and their message types, by the kind of event each carries
#: (the imu carries the attitude and the specific force, each in a message
#: of its own).
INPUT_TOPICS = {FLAP: ("flap_state", JointState), AIRSPEED: ("airspeed", TwistStamped),
                CLIMB: ("velocity", TwistStamped), ATTITUDE: ("imu", Imu),
                ACCEL: ("imu", Imu), PRESSURE: ("air_pressure", FluidPressure),
                TEMPERATURE: ("air_temperature", Temperature)}


class InputPublishers:
    """aero_node's input topics, published from events: ``flap_state``,
    ``airspeed``, ``velocity`` (the climb rate as twist.linear.z, local level
    ENU), ``imu`` (REP 103 orientation from the attitude; the specific force,
    FLU), ``air_pressure``, ``air_temperature``. ``min_interval_s`` > 0
    publishes each kind at most that often (a bag of the inputs, not every
    sample)."""

    def __init__(self, node: Node, frame_id: str, joint: str, qos, min_interval_s: float = 0.0):
        publishers = {}
        self._publishers = {}
        for kind, (topic, msg_type) in INPUT_TOPICS.items():
            if topic not in publishers:
                publishers[topic] = node.create_publisher(msg_type, topic, qos)
            self._publishers[kind] = publishers[topic]
        self.flap = self._publishers[FLAP]
        self._frame_id, self._joint = frame_id, joint
        self._min_interval = min_interval_s
        self._last = dict.fromkeys(INPUT_TOPICS, -float("inf"))

    def publish(self, kind: str, value, t: float) -> None:
        """One event at time ``t`` [s], as its message."""
        if self._min_interval:
            if t - self._last[kind] < self._min_interval:
                return
            self._last[kind] = t
        stamp = to_stamp(t)
        if kind == FLAP:
            msg = JointState(name=[self._joint], position=[float(value)])
        elif kind == AIRSPEED:
            msg = TwistStamped()
            msg.header.frame_id = self._frame_id
            msg.twist.linear.x = float(value)
        elif kind == CLIMB:  # a local level ENU frame, as MAVROS's velocity_local
            msg = TwistStamped()
            msg.header.frame_id = "map"
            msg.twist.linear.z = float(value)
        elif kind == ACCEL:  # specific force alone: the orientation is not given
            msg = Imu()
            msg.header.frame_id = self._frame_id
            a = msg.linear_acceleration
            a.x, a.y, a.z = (float(v) for v in value)
            msg.orientation_covariance[0] = -1.0
            msg.angular_velocity_covariance[0] = -1.0
        elif kind == ATTITUDE:
            msg = Imu()
            msg.header.frame_id = self._frame_id
            q = quaternion_rep103(*value)
            msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = q
            msg.angular_velocity_covariance[0] = -1.0  # not given
            msg.linear_acceleration_covariance[0] = -1.0
        elif kind == PRESSURE:
            msg = FluidPressure(fluid_pressure=float(value))
        elif kind == TEMPERATURE:
            msg = Temperature(temperature=float(value))
        else:
            return
        msg.header.stamp = stamp
        self._publishers[kind].publish(msg)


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
