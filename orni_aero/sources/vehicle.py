# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Which vehicle's messages a MAVLink log or link is read for: the system
``mavlink.system_id`` names, or else the first that sends vehicle telemetry
(a ground station, 255 and 0 never are), and of it the component
``mavlink.component_id`` names, if one does."""

from __future__ import annotations

from orni_aero.flap_sources import FLAP_SOURCES
from orni_aero.onboard.inputs import carriers

#: Message types that carry vehicle telemetry (for choosing the vehicle): a
#: HEARTBEAT, and every message of an input or of a kind of flap source.
VEHICLE_TYPES = {"HEARTBEAT", *carriers("mavlink"),
                 *(message for kind in FLAP_SOURCES.values() for message in kind.messages)}
MAV_TYPE_GCS = 6
#: A HEARTBEAT's autopilot field of a component that is no autopilot (a
#: gimbal, a camera, a companion computer, a ground station).
MAV_AUTOPILOT_INVALID = 8


class VehicleSelection:
    """``accept(msg, mtype)``: whether a message is the vehicle's. The
    system chosen is ``counts.system_id``; messages of others are counted in
    ``counts.other_system``. DataFlash records (``dataflash``) are all the
    vehicle's: they have no ids."""

    def __init__(self, counts, system_id: int | None, component_id: int | None,
                 dataflash: bool = False):
        self.counts, self.dataflash = counts, dataflash
        self.system_id, self.component_id = system_id or None, component_id or None

    def accept(self, msg, mtype: str) -> bool:
        if self.dataflash:
            return True
        try:
            system, component = msg.get_srcSystem(), msg.get_srcComponent()
        except AttributeError:
            return True
        counts = self.counts
        if counts.system_id is None:
            if self.system_id is not None:
                counts.system_id = self.system_id
            elif mtype in VEHICLE_TYPES and system not in (0, 255) and not (
                    mtype == "HEARTBEAT" and (getattr(msg, "type", None) == MAV_TYPE_GCS
                                              or msg.autopilot == MAV_AUTOPILOT_INVALID)):
                counts.system_id = system
            else:
                return False
        if system != counts.system_id or (
                self.component_id is not None and component != self.component_id):
            counts.other_system += 1
            return False
        return True
