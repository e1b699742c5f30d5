# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The estimator's input events: what every source (a MAVLink link or log, a
PX4 log, a rosbag2 bag) yields, and :func:`feed`, the one place an event
becomes an estimator call (``orni-aero replay`` and aero_node reading
MAVLink itself both go through it). No ROS here."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from orni_aero.onboard.estimator import AeroEstimator, Estimate, Refusal

#: The kinds of event, and their values: the flap angle [rad, tip up]; the
#: true airspeed [m/s]; the attitude (roll, pitch, yaw) [rad] as MAVLink's
#: ATTITUDE has it (pitch nose up); the static pressure [Pa]; the
#: temperature [degC]; the climb rate [m/s, up positive]; the specific force
#: (x, y, z) [m/s^2] in REP 103 body axes (FLU: +g up at rest).
FLAP, AIRSPEED, ATTITUDE, PRESSURE, TEMPERATURE = ("flap", "airspeed", "attitude",
                                                   "pressure", "temperature")
CLIMB, ACCEL = "climb", "accel"
KINDS = (FLAP, AIRSPEED, ATTITUDE, PRESSURE, TEMPERATURE, CLIMB, ACCEL)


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


def feed(estimator: AeroEstimator, event: Event) -> Estimate | Refusal | None:
    """Give one event to the estimator: a flap sample's estimate or refusal,
    None for the other inputs (which the estimator keeps for the next)."""
    t, kind, value = event.time, event.kind, event.value
    if kind == FLAP:
        return estimator.flap_sample(t, value)
    if kind == AIRSPEED:
        estimator.airspeed_sample(t, value)
    elif kind == ATTITUDE:
        estimator.pitch_sample(t, value[1])
    elif kind == CLIMB:
        estimator.velocity_sample(t, value)
    elif kind == ACCEL:
        estimator.accel_sample(t, *value)
    elif kind == PRESSURE:
        estimator.air_data_sample(t, pressure_pa=value)
    elif kind == TEMPERATURE:
        estimator.air_data_sample(t, temperature_c=value)
    return None
