# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The estimator's input events: what every source (a MAVLink link or log, a
PX4 log, a rosbag2 bag) yields, and the protocol every source satisfies.
``AeroEstimator.feed`` is the one place an event becomes an estimator call
(``orni-aero replay`` and aero_node reading MAVLink itself both go through
it); the inputs' table (``onboard/inputs.py``) says what carries each kind.
Nothing of ours is imported here, so that a source loads no model."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

#: The kinds of event, and their values: the flap angle [rad, tip up]; the
#: true airspeed [m/s]; the attitude (roll, pitch, yaw) [rad] as MAVLink's
#: ATTITUDE has it (pitch nose up); the static pressure [Pa]; the
#: temperature [degC]; the climb rate [m/s, up positive]; the specific force
#: (x, y, z) [m/s^2] in REP 103 body axes (FLU: +g up at rest).
FLAP, AIRSPEED, ATTITUDE, PRESSURE, TEMPERATURE = ("flap", "airspeed", "attitude",
                                                   "pressure", "temperature")
CLIMB, ACCEL = "climb", "accel"


@dataclass(slots=True)
class Event:
    """One input at its time [s] (log time, or a live link's mapped time)."""

    time: float
    kind: str
    value: object


@runtime_checkable
class Source(Protocol):
    """What every source satisfies (MavlinkSource, UlogSource, BagSource):
    the replay, the bridge and aero_node read any of them the same way."""

    url: str
    #: What the source is ("mavlink", "ulog", "rosbag2"): its diagnostic
    #: status is named so.
    kind: str
    #: A log (read to its end, paced in its own time) or a live link.
    log: bool
    #: The autopilot link of a live MAVLink source (heartbeat, streams,
    #: clock, health), else None.
    link: Any
    #: What was read: messages, bad records, events by kind, log time.
    counts: Any

    def events(self, blocking: bool = False) -> Iterator[Event]:
        """The input events, in time order (a live link's never end)."""

    @property
    def size(self) -> int:
        """A log's size [bytes] (0: a live link), for progress."""

    def position(self) -> int:
        """How far the reading is [bytes]."""

    def stop(self) -> None:
        """Make :meth:`events` end."""

    def check_flap_source(self) -> None:
        """Raise SourceError saying why, where no flap sample was read."""
