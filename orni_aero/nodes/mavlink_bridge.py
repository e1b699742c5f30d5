# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""mavlink_bridge: aero_node's input topics from a MAVLink link or log.

``mavlink.url`` is a live link (udpin:0.0.0.0:14550, tcp:host:port,
/dev/ttyACM0,921600) or a log (.tlog, .bin, .ulg). On a live link the bridge
announces itself (HEARTBEAT, an onboard controller, 1 Hz), asks for
``mavlink.stream_rates`` (MAV_CMD_SET_MESSAGE_INTERVAL, else
REQUEST_DATA_STREAM; again after a reconnect or an autopilot reboot) unless
``mavlink.request_streams`` is false, and stamps each message with its own
autopilot time mapped to the wall clock (``mavlink.time_stamps``; the receive
time for messages without one). A link that fails is reopened with a backoff;
its state, the rate of every message and the answers to the requests are in
``/diagnostics``: silence is WARN after 1 s and ERROR after 5 s. With
``mavlink.forward_url`` every message also goes, both ways, to a second
endpoint (a ground station, MAVROS).

A log is replayed in its own time: messages are stamped with log time,
``/clock`` is published (run aero_node with ``use_sim_time:=true``), and the
pace is ``mavlink.replay_rate`` times real time (0: as fast as possible;
aero_node may then drop samples, for the fastest offline work use ``orni-aero
replay``). At the end of a log the bridge reports its counts and exits.

Published (sensor-data QoS): ``flap_state``, ``airspeed``, ``velocity``
(the climb rate as twist.linear.z, local level ENU), ``imu`` (REP 103
orientation from ATTITUDE; specific force, FLU, from SCALED_IMU and the like,
each in a message of its own), ``air_pressure``, ``air_temperature``; and
``/diagnostics`` with the counts of messages, bad records and messages from
other systems.
"""

from __future__ import annotations

import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock

from orni_aero.config import ConfigError
from orni_aero.link.live import open_live
from orni_aero.nodes.parameters import declare_config
from orni_aero.nodes.run import run_node
from orni_aero.nodes.source_reading import (
    InputPublishers,
    LinkLogger,
    SourceReader,
    diagnostic_array,
    source_statuses,
)
from orni_aero.onboard.diagnostics import named
from orni_aero.sources.opening import open_source

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class MavlinkBridge(Node):
    def __init__(self):
        super().__init__("mavlink_bridge")
        self.cfg = declare_config(self, read_only=True)  # the link is opened once
        url = self.cfg.mavlink.url
        if url == "-":
            raise ConfigError("mavlink.url: not set; expected a MAVLink link "
                              "(udpin:0.0.0.0:14550, tcp:host:port, /dev/ttyACM0,921600) "
                              "or a .tlog/.bin/.ulg log or a rosbag2 bag")
        self.source = open_source(url, self.cfg, open_live=open_live)
        self.inputs = InputPublishers(self, self.cfg.inputs.frame_id, self.cfg.inputs.flap_joint,
                                      qos_profile_sensor_data)
        clock = self.create_publisher(Clock, "/clock", RELIABLE) if self.source.log else None
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", RELIABLE)
        self.create_timer(1.0, self.publish_diagnostics)
        self._log_link = LinkLogger(self)
        mode = (f"log, {self.cfg.mavlink.replay_rate:g} x real time"
                if self.source.log else "live link")
        self.get_logger().info(f"{url} ({mode}), flap source {self.cfg.mavlink.flap_source}")
        # Each event as its message, stamped with log time; on a live link
        # with the autopilot's time, mapped, or the receive time.
        self.reader = SourceReader(
            self, self.source, self.cfg,
            lambda event: self.inputs.publish(event.kind, event.value, event.time),
            clock, publishers=lambda: [self.inputs.flap])
        self.finished = self.reader.finished
        self.reader.start()

    def close(self) -> None:
        self.source.stop()

    def publish_diagnostics(self) -> None:
        statuses = named(source_statuses(self.source, self._log_link, []), self.get_name())
        self.pub_diagnostics.publish(diagnostic_array(self, statuses,
                                                      self.get_clock().now().to_msg()))


def _spin(node: MavlinkBridge) -> None:
    """Until the end of the log (or of the process, on a live link)."""
    while rclpy.ok() and not node.finished.is_set():
        rclpy.spin_once(node, timeout_sec=0.1)
    if node.finished.is_set():
        node.publish_diagnostics()
        time.sleep(0.3)  # let the last messages go out


def main(args=None) -> int:
    return run_node("mavlink_bridge", MavlinkBridge, _spin, args)


if __name__ == "__main__":
    sys.exit(main())
