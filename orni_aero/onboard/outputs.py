# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""aero_node's outputs, in one table: each with its value in an estimate
(and so the condition under which it is published: a value of None is not
published) and its frame. aero_node's publishers, the bag a replay records
and the README's topic table are read from (or checked against) this, so
that they cannot drift. No ROS here: types are named as rosbag2 names them,
and a value becomes its message's CDR bytes here (:func:`packers`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from orni_aero.cdr import float64_cdr, wrench_packer

WRENCH = "geometry_msgs/msg/WrenchStamped"
FLOAT64 = "std_msgs/msg/Float64"
MARKERS = "visualization_msgs/msg/MarkerArray"
DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"
#: When an output is published: at every flap sample that gives an estimate,
#: at diagnostics.mean_rate_hz while estimates are made, at
#: diagnostics.rate_hz.
PER_SAMPLE, MEANS, STATUS = "per sample", "means", "status"
#: The frame of a wrench: body axes (inputs.frame_id), wind axes
#: (inputs.wind_frame_id).
BODY, WIND = "body", "wind"


@dataclass(frozen=True)
class Output:
    topic: str
    type: str
    rate: str
    #: Its value in an Estimate: a wrench's (force x, force z), a Float64's
    #: float; None: not published for this estimate. None for the outputs
    #: not made of one estimate's values (the markers, the diagnostics).
    value: Callable[[Any], Any] | None = None
    #: A wrench's frame (BODY or WIND).
    frame: str | None = None
    #: Recorded in a replay's bag (the strip markers are not: RViz's view of
    #: the flow, hundreds of points a message, nothing a plot reads).
    in_bag: bool = True
    #: The NAMED_VALUE_FLOAT names its value goes down the autopilot link
    #: as (at most 10 characters; a wrench's for its x and z), at
    #: telemetry.rate_hz: what a pilot sees in the ground station.
    telemetry: tuple[str, ...] = ()


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


OUTPUTS = (
    Output("aero/wrench", WRENCH, PER_SAMPLE,
           lambda e: (e.instant_forces.body_x, e.instant_forces.body_z), BODY),
    Output("aero/wind_wrench", WRENCH, PER_SAMPLE,
           lambda e: (e.instant_forces.thrust, e.instant_forces.lift), WIND),
    Output("aero/power", FLOAT64, PER_SAMPLE, lambda e: e.instant.power_mech),
    Output("aero/stall_fraction", FLOAT64, PER_SAMPLE, lambda e: e.instant.stall_fraction),
    Output("aero/wrench_mean", WRENCH, MEANS,
           lambda e: (e.mean_forces.body_x, e.mean_forces.body_z), BODY),
    Output("aero/wind_wrench_mean", WRENCH, MEANS,
           lambda e: (e.mean_forces.thrust, e.mean_forces.lift), WIND,
           telemetry=("AeroThrust", "AeroLift")),
    # Only where the IMU gives whole cycles of specific force.
    Output("aero/measured_wrench_mean", WRENCH, MEANS, lambda e: e.measured_mean, BODY),
    Output("aero/power_mean", FLOAT64, MEANS, lambda e: e.cycle.power_mech,
           telemetry=("AeroPower",)),
    # Only where a drive is configured (drive.efficiency): the battery's power.
    Output("aero/power_electrical_mean", FLOAT64, MEANS, lambda e: e.power_electrical),
    # Undefined where the cycle gives no thrust power to divide.
    Output("aero/efficiency", FLOAT64, MEANS, lambda e: _finite(e.cycle.efficiency)),
    Output("aero/lift_to_weight", FLOAT64, MEANS, lambda e: e.lift_to_weight,
           telemetry=("AeroLW",)),
    Output("aero/stall_fraction_mean", FLOAT64, MEANS, lambda e: e.cycle.stall_fraction,
           telemetry=("AeroStall",)),
    Output("aero/flap_frequency", FLOAT64, MEANS, lambda e: e.flap.frequency_hz,
           telemetry=("AeroFreq",)),
    # Only while the calibration's lift factor scales what is published.
    Output("aero/lift_factor", FLOAT64, MEANS,
           lambda e: e.lift_scale if e.lift_factor_applied else None,
           telemetry=("AeroKL",)),
    Output("aero/strips", MARKERS, MEANS, in_bag=False),
    Output("/diagnostics", DIAGNOSTICS, STATUS),
)


def packers(body_frame: str, wind_frame: str) -> dict[str, Callable[[int, int, Any], bytes]]:
    """Topic -> function(sec, nanosec, value) -> the message's CDR bytes, for
    each output made of an estimate's values (a Float64 has no stamp)."""
    wrench = {BODY: wrench_packer(body_frame.encode()), WIND: wrench_packer(wind_frame.encode())}
    out = {}
    for o in OUTPUTS:
        if o.type == WRENCH:
            pack = wrench[o.frame]
            out[o.topic] = lambda sec, nanosec, value, pack=pack: pack(sec, nanosec, *value)
        elif o.type == FLOAT64:
            out[o.topic] = lambda sec, nanosec, value: float64_cdr(value)
    return out


#: The longest NAMED_VALUE_FLOAT name (its name field's size).
TELEMETRY_NAME_CHARS = 10
#: Every telemetry name, in the table's order.
TELEMETRY_NAMES = tuple(name for o in OUTPUTS for name in o.telemetry)


def telemetry_values(estimate) -> list[tuple[str, float]]:
    """(name, value) of each telemetry name whose output has a value in
    ``estimate`` (a wrench's x and z, in that order)."""
    out = []
    for o in _TELEMETRY_OUTPUTS:
        value = o.value(estimate)
        if value is None:
            continue
        values = value if o.type == WRENCH else (value,)
        out.extend(zip(o.telemetry, (float(v) for v in values), strict=True))
    return out


_TELEMETRY_OUTPUTS = tuple(o for o in OUTPUTS if o.telemetry)
