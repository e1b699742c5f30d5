# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The companion computer's side of a live MAVLink link: the streams asked of
the autopilot, the commands and their acknowledgements, and the link's
health. No ROS here, and no socket: the MAVLink source
(:class:`~orni_aero.sources.mavlink.MavlinkSource`, read by aero_node and
mavlink_bridge alike) feeds these with what it reads and sends what they
give. The autopilot's clock is a reader's (sources.autopilot_clock: a log
stamped as live reads by it too).

* :class:`AutopilotLink` sends the companion's HEARTBEAT, the stream
  requests and TIMESYNC, and hears the answers.
* :class:`StreamRequests` asks for each message of ``mavlink.stream_rates``
  with MAV_CMD_SET_MESSAGE_INTERVAL, one command at a time (a COMMAND_ACK does
  not say which message it answers), and falls back to the older
  REQUEST_DATA_STREAM where the command is refused or not answered.
* :class:`LinkHealth`: silence is WARN, then ERROR; link losses counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from orni_aero.flap_sources import flap_messages
from orni_aero.onboard.inputs import mavlink_messages
from orni_aero.sources.autopilot_clock import AutopilotClock
from orni_aero.sources.vehicle import MAV_AUTOPILOT_INVALID

# MAVLink constants (common.xml), as pymavlink's dialects define them.
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_STATE_ACTIVE = 4
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_RESULT = {0: "accepted", 1: "temporarily rejected", 2: "denied", 3: "unsupported",
              4: "failed", 5: "in progress", 6: "cancelled"}
MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS = 0, 5
#: Each message's REQUEST_DATA_STREAM group: the inputs table's carriers
#: and the flap sources' messages (onboard/inputs.py, flap_sources.py).
DATA_STREAM_OF = {name: stream for name, (stream, _) in mavlink_messages().items()
                  if stream is not None} | {
    name: message.data_stream for name, message in flap_messages().items()}
#: How long to wait for a COMMAND_ACK before asking again [s], and how often.
ACK_TIMEOUT_S, ATTEMPTS = 1.0, 3


@dataclass
class StreamRequest:
    message: str
    message_id: int
    rate_hz: float
    state: str = "not sent"  # "sent", "accepted", or what was done instead
    attempts: int = 0


@dataclass
class StreamRequests:
    """Asks for each stream at its rate, one command at a time. ``poll(now)``
    gives the (kind, arguments) to send: ("interval", (message_id,
    interval_us)) for MAV_CMD_SET_MESSAGE_INTERVAL or ("data_stream",
    (stream_id, rate_hz)) for REQUEST_DATA_STREAM."""

    rates: dict[str, float]
    message_ids: dict[str, int]
    requests: list[StreamRequest] = field(default_factory=list)
    rounds: int = 0
    _pending: StreamRequest | None = None
    _sent_at: float = -math.inf

    def start(self) -> None:
        """A new round: after the autopilot was first seen, a reconnect or
        a reboot."""
        self.rounds += 1
        self.requests = [StreamRequest(name, self.message_ids[name], rate)
                         for name, rate in self.rates.items()]
        self._pending = None

    def poll(self, now: float) -> list[tuple[str, tuple]]:
        out = []
        pending = self._pending
        if pending is not None and now - self._sent_at < ACK_TIMEOUT_S:
            return out
        if pending is not None and pending.attempts >= ATTEMPTS:
            out += self._fall_back(pending, "no answer")
            pending = self._pending = None
        if pending is None:
            pending = next((r for r in self.requests if r.state == "not sent"), None)
            if pending is None:
                return out
            self._pending = pending
        pending.attempts += 1
        pending.state = "sent"
        self._sent_at = now
        out.append(("interval", (pending.message_id, int(round(1e6 / pending.rate_hz)))))
        return out

    def acknowledged(self, result: int, now: float) -> list[tuple[str, tuple]]:
        """A COMMAND_ACK of MAV_CMD_SET_MESSAGE_INTERVAL."""
        pending = self._pending
        if pending is None or result == MAV_RESULT_IN_PROGRESS:
            return []
        self._pending = None
        if result == MAV_RESULT_ACCEPTED:
            pending.state = "accepted"
            return self.poll(now)
        return self._fall_back(pending, MAV_RESULT.get(result, f"result {result}")) \
            + self.poll(now)

    def _fall_back(self, request: StreamRequest, why: str) -> list[tuple[str, tuple]]:
        stream = DATA_STREAM_OF.get(request.message)
        if stream is None:
            request.state = f"{why}; no REQUEST_DATA_STREAM group"
            return []
        # The group's rate: the fastest asked of any message in it.
        rate = max(r.rate_hz for r in self.requests if DATA_STREAM_OF.get(r.message) == stream)
        request.state = f"{why}; REQUEST_DATA_STREAM {stream} at {rate:g} Hz sent"
        return [("data_stream", (stream, max(1, int(round(rate)))))]

    def summary(self) -> dict[str, str]:
        return {f"request {r.message} {r.rate_hz:g} Hz": r.state for r in self.requests}


#: Silence that warns and that is an error [s].
SILENCE_WARN_S, SILENCE_ERROR_S = 1.0, 5.0


@dataclass
class LinkHealth:
    """The link's state as diagnostics report it."""

    state: str = "connecting"
    losses: int = 0
    last_message: float = math.nan

    def heard(self, now: float) -> None:
        self.last_message = now

    def level(self, now: float) -> tuple[int, str]:
        """(diagnostic level, message)."""
        if self.state != "connected":
            return 2, f"link {self.state}"
        if math.isnan(self.last_message):
            return 1, "connected, no messages yet"
        silent = now - self.last_message
        if silent > SILENCE_ERROR_S:
            return 2, f"silent for {silent:.1f} s"
        if silent > SILENCE_WARN_S:
            return 1, f"silent for {silent:.1f} s"
        return 0, "receiving"


#: How often the companion sends its HEARTBEAT and a TIMESYNC request [s]
#: (TIMESYNC: 80 round trips a window, of which the fastest counts).
HEARTBEAT_PERIOD_S, TIMESYNC_PERIOD_S, TIMESYNC_HELD_PERIOD_S = 1.0, 0.25, 0.5
#: For TIMESYNC_BURST_S after the link opens or the autopilot reboots, round
#: trips every TIMESYNC_BURST_PERIOD_S [s], so that the clock settles fast.
TIMESYNC_BURST_S, TIMESYNC_BURST_PERIOD_S = 2.0, 0.05
#: Silence after which the next HEARTBEAT of the autopilot asks for the
#: streams again (it may have rebooted, or the link been down) [s].
RESTREAM_SILENCE_S = 3.0
#: How often ``tick`` looks at what is due [s]: it is called at every read
#: (500 times a second and more), the periods it keeps are 50 ms and longer.
TICK_PERIOD_S = 0.01


class AutopilotLink:
    """What the bridge says to the autopilot over a pymavlink connection:
    its HEARTBEAT, the stream requests and TIMESYNC, and what it hears back.
    ``tick(now)`` sends what is due; ``heard(msg, mtype, now)`` takes each
    message of the vehicle. One thread owns the connection (pymavlink is not
    thread-safe), so both are called from the reader."""

    def __init__(self, rates: dict[str, float], flap_message: str,
                 request_streams: bool = True):
        from pymavlink.dialects.v20 import ardupilotmega as mavlink2

        self.connection = None  # given by connected()
        self.request_streams = request_streams
        names = {(flap_message if name == "flap" else name): rate
                 for name, rate in rates.items()}
        ids = {name: getattr(mavlink2, f"MAVLINK_MSG_ID_{name}") for name in names}
        self.streams = StreamRequests(names, ids)
        self.clock = AutopilotClock()
        self.health = LinkHealth()
        self.target: tuple[int, int] | None = None
        #: (system, component) the node sends as, once known: a COMMAND_ACK
        #: counts only where it is addressed so.
        self.identity: tuple[int, int] | None = None
        #: HEARTBEATs of the vehicle that are not its autopilot's (a gimbal,
        #: a camera, another companion: MAV_AUTOPILOT_INVALID), and
        #: COMMAND_ACKs addressed to others: never taken for the autopilot's.
        self.not_autopilot = 0
        self.acks_for_others = 0
        #: When the vehicle was first heard (wall-clock seconds; inf before).
        self.target_since = math.inf
        self.acks: dict[str, int] = {}
        self.timesync_answers = 0
        self._next_heartbeat = self._next_timesync = self._next_tick = -math.inf
        self._burst_until = math.inf
        self._last_vehicle_heartbeat = -math.inf
        self._timesync_sent: dict[int, float] = {}

    def connected(self, connection) -> None:
        """A (re)opened connection: ask for everything again."""
        self.connection = connection
        self.health.state = "connected"
        self._next_heartbeat = self._next_timesync = self._next_tick = -math.inf
        self._burst_until = math.inf  # from the first TIMESYNC sent: see tick
        if self.target is not None:
            self.streams.start()
            self._last_vehicle_heartbeat = math.inf  # asked already: not again at its next

    def lost(self, why: str) -> None:
        self.health.state = f"lost ({why}), reconnecting"
        self.health.losses += 1

    def tick(self, now: float) -> None:
        if now < self._next_tick or not self.request_streams \
                or self.health.state != "connected":
            return
        self._next_tick = now + TICK_PERIOD_S
        mav = self.connection.mav
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + HEARTBEAT_PERIOD_S
            mav.heartbeat_send(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                               MAV_STATE_ACTIVE)
        if self.target is None:
            return
        if now >= self._next_timesync:
            if self._burst_until == math.inf:
                self._burst_until = now + TIMESYNC_BURST_S
            burst = now < self._burst_until  # round trips fast while the clock settles
            # Once the clock holds its offset, round trips at half the rate:
            # they cost the radio's budget (telemetry.max_bytes_per_s).
            self._next_timesync = now + (TIMESYNC_BURST_PERIOD_S if burst else
                                         TIMESYNC_HELD_PERIOD_S if self.clock.settled
                                         else TIMESYNC_PERIOD_S)
            ns = int(now * 1e9)
            self._timesync_sent = {ns: now}  # only the latest request is answered
            mav.timesync_send(0, ns)
        self._send(self.streams.poll(now))

    def _send(self, commands) -> None:
        system, component = self.target
        mav = self.connection.mav
        for kind, args in commands:
            if kind == "interval":
                message_id, interval_us = args
                mav.command_long_send(system, component, MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                      message_id, interval_us, 0, 0, 0, 0, 0)
            else:
                stream, rate = args
                mav.request_data_stream_send(system, component, stream, rate, 1)

    def heard(self, msg, mtype: str, now: float) -> None:
        """Every message of the chosen vehicle, at its receive time."""
        self.health.heard(now)
        if mtype == "HEARTBEAT":
            if msg.autopilot == MAV_AUTOPILOT_INVALID or (
                    self.target is not None and self.target != (msg.get_srcSystem(),
                                                                msg.get_srcComponent())
                    and now - self._last_vehicle_heartbeat <= RESTREAM_SILENCE_S):
                self.not_autopilot += 1  # a gimbal, a camera: not the autopilot
                return
            if self.target is None or now - self._last_vehicle_heartbeat > RESTREAM_SILENCE_S:
                if self.target is None:
                    self.target_since = now
                self.target = (msg.get_srcSystem(), msg.get_srcComponent())
                self.streams.start()
                self._next_tick = -math.inf  # the requests at the next read
            self._last_vehicle_heartbeat = now
        elif mtype == "COMMAND_ACK" and msg.command == MAV_CMD_SET_MESSAGE_INTERVAL:
            if (msg.target_system, msg.target_component) != self.identity \
                    or (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
                self.acks_for_others += 1  # another's (a ground station's request)
                return
            name = MAV_RESULT.get(msg.result, f"result {msg.result}")
            self.acks[name] = self.acks.get(name, 0) + 1
            if self.request_streams and self.target is not None:
                self._send(self.streams.acknowledged(msg.result, now))
        elif mtype == "TIMESYNC" and msg.tc1 != 0:
            sent = self._timesync_sent.pop(msg.ts1, None)
            if sent is not None:
                self.timesync_answers += 1
                self.clock.timesync(sent, msg.tc1 * 1e-9, now)

    def rebooted(self) -> None:
        """The autopilot's time went back: its stream settings are gone, and
        the clock wants round trips at once."""
        self._next_timesync = self._next_tick = -math.inf
        self._burst_until = math.inf
        if self.target is not None:
            self.streams.start()
