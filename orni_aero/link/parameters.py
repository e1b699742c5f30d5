# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The node's tunables on the MAVLink parameter protocol (PARAM_REQUEST_LIST,
PARAM_REQUEST_READ, PARAM_SET, each answered with PARAM_VALUE), so that a
ground station's parameter page reads and sets them as it does the
autopilot's, on component 191.

The table (``MAVLINK_PARAMETERS``) maps MAVLink ids (at most 16 characters)
to configuration keys: the schema's keys that name one (``Key.mavlink``;
docs/configuration.md has the column). A PARAM_SET
goes through the same check as any change (the schema's range, the rules,
the node's ROS parameters: ``ros2 param get`` shows the same value); one out
of range, of a key that is not settable, or unsigned on a signed link, is
answered with the unchanged value and a STATUSTEXT saying why.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from orni_aero.config import Config, ConfigError
from orni_aero.config.schema import SCHEMA

MAV_PARAM_TYPE_INT32, MAV_PARAM_TYPE_REAL32 = 6, 9
MAV_SEVERITY_WARNING = 4
#: The longest MAVLink parameter id.
MAX_ID_CHARS = 16


@dataclass(frozen=True)
class MavlinkParameter:
    mavlink_id: str
    key: str
    param_type: int = MAV_PARAM_TYPE_REAL32


def schema_key(key: str):
    section, _, name = key.partition(".")
    return SCHEMA[section][name]


#: The node's parameters as a ground station sees them, in their index order:
#: the schema's keys that name a MAVLink id (Key.mavlink), in its order.
MAVLINK_PARAMETERS = tuple(
    MavlinkParameter(key.mavlink, f"{section}.{name}",
                     MAV_PARAM_TYPE_INT32 if key.kind in (bool, int) else MAV_PARAM_TYPE_REAL32)
    for section, keys in SCHEMA.items() for name, key in keys.items() if key.mavlink)
assert all(len(p.mavlink_id) <= MAX_ID_CHARS for p in MAVLINK_PARAMETERS)
assert len({p.mavlink_id for p in MAVLINK_PARAMETERS}) == len(MAVLINK_PARAMETERS)


def settable(parameter: MavlinkParameter) -> bool:
    """Whether a PARAM_SET may change it: not a key taken at start only."""
    return not schema_key(parameter.key).read_only


class ParameterServer:
    """Answers the parameter protocol from ``current()`` (the node's
    configuration now); ``set_value(key, value)`` makes a change (the node's
    ROS parameters, so that every path agrees) and returns None, or the
    reason it was refused. ``signing``: whether the link is signed (then
    only a signed frame may set)."""

    def __init__(self, current: Callable[[], Config],
                 set_value: Callable[[str, object], str | None], signing: bool = False):
        self.current, self.set_value, self.signing = current, set_value, signing
        self.by_id = {p.mavlink_id: p for p in MAVLINK_PARAMETERS}
        self.refused = 0

    def _value(self, parameter: MavlinkParameter) -> float:
        value = self.current().get(parameter.key)
        return float(value) if not isinstance(value, bool) else float(int(value))

    def _send(self, out, parameter: MavlinkParameter) -> None:
        index = MAVLINK_PARAMETERS.index(parameter)
        out.send(out.mav.param_value_encode(parameter.mavlink_id.encode(),
                                            self._value(parameter), parameter.param_type,
                                            len(MAVLINK_PARAMETERS), index))

    def take(self, msg, out, signed: bool) -> bool:
        """Answer a parameter message through ``out`` (``out.mav`` encodes,
        ``out.send`` sends); True where it was one of the node's."""
        mtype = msg.get_type()
        if mtype == "PARAM_REQUEST_LIST":
            for parameter in MAVLINK_PARAMETERS:
                self._send(out, parameter)
            return True
        if mtype == "PARAM_REQUEST_READ":
            parameter = self._named(msg.param_id)
            if parameter is None and 0 <= msg.param_index < len(MAVLINK_PARAMETERS):
                parameter = MAVLINK_PARAMETERS[msg.param_index]
            if parameter is None:
                return False
            self._send(out, parameter)
            return True
        if mtype == "PARAM_SET":
            parameter = self._named(msg.param_id)
            if parameter is None:
                return False
            why = self._set(parameter, msg.param_value, signed)
            if why is not None:
                self.refused += 1
                out.send(out.mav.statustext_encode(
                    MAV_SEVERITY_WARNING, f"Aero: {parameter.mavlink_id} {why}"[:50].encode()))
            self._send(out, parameter)  # the value now, changed or not
            return True
        return False

    def _named(self, param_id) -> MavlinkParameter | None:
        name = param_id.decode(errors="replace") if isinstance(param_id, bytes) else param_id
        return self.by_id.get(name.rstrip("\x00"))

    def _set(self, parameter: MavlinkParameter, value: float, signed: bool) -> str | None:
        """None where set, else why not (a STATUSTEXT's words)."""
        if self.signing and not signed:
            return "not set: unsigned"
        if not settable(parameter):
            return "not set: read-only"
        key = schema_key(parameter.key)
        if not math.isfinite(value):
            return f"not set: expected {key.allowed()}"[:50]
        if parameter.param_type == MAV_PARAM_TYPE_INT32:
            new = bool(round(value)) if key.kind is bool else int(round(value))
        else:
            new = float(value)
        try:
            self.current().with_values({parameter.key: new})
        except ConfigError:
            return f"not set: range {key._range() or key.allowed()}"
        why = self.set_value(parameter.key, new)
        if why is None:
            return None
        # The node's own check (the rules, the downlink's budget): its
        # reason is in its log and the ROS answer; the text says its kind.
        return "not set: over the budget" if "max_bytes_per_s" in why else "not set: refused"
