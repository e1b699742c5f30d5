# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The node as a MAVLink component of the vehicle: what is addressed to it,
and its answers (the MAVLink developer guide's command, ping and parameter
protocols).

* COMMAND_LONG and COMMAND_INT addressed to the node's (system, component),
  or broadcast, get a COMMAND_ACK: MAV_CMD_REQUEST_MESSAGE for
  PROTOCOL_VERSION is answered with it (ACCEPTED); anything else is
  MAV_RESULT_UNSUPPORTED.
* A PING request (target 0/0) is answered with a PING to the requester.
* The parameter protocol serves the node's tunables
  (:mod:`orni_aero.link.parameters`), where a parameter table is given.
* Nothing addressed to another component is answered.
"""

from __future__ import annotations

import struct
from collections import Counter

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

MAV_CMD_REQUEST_MESSAGE = 512
MAVLINK_MSG_ID_PROTOCOL_VERSION = 300
MAV_RESULT_ACCEPTED, MAV_RESULT_UNSUPPORTED = 0, 3
#: PROTOCOL_VERSION's versions: MAVLink 2.0 spoken, 1.0 the least.
PROTOCOL_VERSION, MIN_PROTOCOL_VERSION = 200, 100

COMMANDS = ("COMMAND_LONG", "COMMAND_INT")


class ProtocolVersionMessage(mavlink2.MAVLink_message):
    """PROTOCOL_VERSION (common.xml, id 300), which pymavlink's dialects
    lack: the versions of MAVLink the node speaks. Its CRC extra (217) and
    layout are the C library's (mavlink_msg_protocol_version.h)."""

    id = MAVLINK_MSG_ID_PROTOCOL_VERSION
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash",
                  "library_version_hash"]
    ordered_fieldnames = fieldnames
    fieldtypes = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name: dict = {}
    native_format = bytearray(b"<HHHBB")
    orders = [0, 1, 2, 3, 4]
    lengths = [1, 1, 1, 8, 8]
    array_lengths = [0, 0, 0, 8, 8]
    crc_extra = 217
    unpacker = struct.Struct("<HHH8B8B")
    instance_field = None
    instance_offset = -1

    def __init__(self, version: int, min_version: int, max_version: int,
                 spec_version_hash: list[int], library_version_hash: list[int]):
        super().__init__(ProtocolVersionMessage.id, ProtocolVersionMessage.msgname)
        self._fieldnames = ProtocolVersionMessage.fieldnames
        self._instance_field, self._instance_offset = None, -1
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash = list(spec_version_hash)
        self.library_version_hash = list(library_version_hash)

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self.unpacker.pack(
            self.version, self.min_version, self.max_version, *self.spec_version_hash,
            *self.library_version_hash), force_mavlink1=force_mavlink1)


# Known to the dialect, so that a PROTOCOL_VERSION heard is decoded (and its
# checksum checked) like any message, not dropped as an unknown id.
mavlink2.mavlink_map.setdefault(MAVLINK_MSG_ID_PROTOCOL_VERSION, ProtocolVersionMessage)
PARAMETER_MESSAGES = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET")


def target_of(msg) -> tuple[int, int] | None:
    """(target_system, target_component) of a targeted message; None for a
    message that names no target (a broadcast by its kind)."""
    system = getattr(msg, "target_system", None)
    if system is None:
        return None
    return system, getattr(msg, "target_component", 0)


def addressed_to(target: tuple[int, int] | None, identity: tuple[int, int]) -> str | None:
    """"node" where ``target`` is the node itself, "broadcast" where it
    takes in every component of the node's system (or every system), None
    where it is another's."""
    if target is None:
        return "broadcast"
    system, component = target
    if system == 0 or (system == identity[0] and component == 0):
        return "broadcast"
    if (system, component) == identity:
        return "node"
    return None


class Component:
    """Answers what is addressed to the node. ``take(msg, mav)`` answers on
    ``mav`` (the side the message came from) and says whether the message was
    the node's alone (answered, to go nowhere else). ``answered`` counts the
    answers by message type; ``parameters`` serves the parameter protocol."""

    def __init__(self, parameters=None):
        self.identity: tuple[int, int] | None = None
        self.parameters = parameters
        self.answered: Counter = Counter()

    def take(self, msg, mav, signed: bool = True, send=None) -> bool:
        """Answer ``msg`` if it is for the node; True if it was the node's
        alone. The answers are made with ``mav`` (the link's: its ids, its
        sequence and its signing's one stream of timestamps) and sent by
        ``send(message)`` (default ``mav.send``: on the link; the forward
        endpoint writes the same bytes there instead). ``signed``: whether
        the frame passed a signature check (or no signing is configured):
        only then may it set a parameter."""
        out = _Answers(mav, send or mav.send)
        identity = self.identity
        if identity is None:
            return False
        mtype = msg.get_type()
        if mtype in COMMANDS:
            whom = addressed_to(target_of(msg), identity)
            if whom is None:
                return False
            self._command(msg, out)
            return whom == "node"
        if mtype == "PING":
            if msg.target_system == 0 and msg.target_component == 0:
                out.send(mav.ping_encode(msg.time_usec, msg.seq, msg.get_srcSystem(),
                                         msg.get_srcComponent()))
                self.answered["PING"] += 1
            return addressed_to(target_of(msg), identity) == "node"
        if mtype in PARAMETER_MESSAGES and self.parameters is not None:
            whom = addressed_to(target_of(msg), identity)
            if whom is None:
                return False
            if self.parameters.take(msg, out, signed):
                self.answered[mtype] += 1
            return whom == "node"
        return False

    def _command(self, msg, out: _Answers) -> None:
        command = msg.command
        result = MAV_RESULT_UNSUPPORTED
        if command == MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == \
                MAVLINK_MSG_ID_PROTOCOL_VERSION:
            out.send(ProtocolVersionMessage(PROTOCOL_VERSION, MIN_PROTOCOL_VERSION,
                                            PROTOCOL_VERSION, [0] * 8, [0] * 8))
            result = MAV_RESULT_ACCEPTED
            self.answered["PROTOCOL_VERSION"] += 1
        out.send(out.mav.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(),
                                            msg.get_srcComponent()))
        self.answered["COMMAND_ACK"] += 1


class _Answers:
    """How answers go out: encoded with ``mav``, sent with ``send``."""

    def __init__(self, mav, send):
        self.mav, self.send = mav, send
