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
#: The battery: (voltage [V], current drawn [A], positive discharging).
BATTERY = "battery"
#: The sideslip angle beta [rad], positive with the relative wind from the
#: right (the nose left of the airflow), as an air-data vane measures it.
SIDESLIP = "sideslip"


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
    #: A live MAVLink source's link (link.live.LiveLink: the connection and
    #: all said on it, its status, the downlink, the parameters), else None.
    link: Any
    #: What was read: messages, bad records, events by kind, log time.
    counts: Any
    #: The flap source's kind and its argument (a channel, a name).
    flap_kind: str
    flap_arg: Any
    #: Whether a log's recording was cut (read up to the cut).
    truncated: bool
    #: What a replay's summary says: inputs the format lacked and what stood
    #: in (``assumptions``), and what the reader found amiss (``warnings``).
    assumptions: list[str]
    warnings: list[str]
    #: Servo channels that change (for a flap source that never does).
    servo_channels_changing: list[int]
    #: The node's own values that a log holds, (time_boot_ms, name, value)
    #: in order, and the autopilot time [ms] of the latest flap sample;
    #: None where the format holds none of the node's values.
    onboard_values: Any
    flap_boot_ms: int | None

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

    def input_problem(self, name: str) -> str | None:
        """Why input ``name`` gave nothing where the log has it in a form
        that cannot be read (None: absent, or fine)."""

    def describe_contents(self) -> str:
        """What was read, for an error about a missing source."""
