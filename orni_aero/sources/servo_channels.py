# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Which servo channels of a MAVLink source carry values and which change:
what the messages say when the configured flap channel never does (a
flapping channel changes in every servo message)."""

from __future__ import annotations

from orni_aero.flap_sources import SERVO

#: Servo messages are looked at for which channels carry values and change
#: once in this many (a flapping channel changes in every one): what only an
#: error message and a warning need costs a tenth.
SERVO_SCAN_EVERY = 10


class ServoChannels:
    """The servo messages (SERVO_OUTPUT_RAW, DataFlash RCOU) of a source,
    looked at one in SERVO_SCAN_EVERY."""

    def __init__(self):
        #: Channels whose value changes, in order; the first value of each.
        self.changing: list[int] = []
        self._first_values: dict[int, int] = {}
        self._watched = list(range(1, SERVO.channels + 1))
        self._changing_known = 0
        self._messages = 0

    def note(self, msg, mtype: str) -> None:
        """A servo message: which channels carry a value (not 0, not
        UINT16_MAX), and which change. Each channel is looked at until it
        has changed."""
        self._messages += 1
        if self._messages % SERVO_SCAN_EVERY != 1:
            return
        first = self._first_values
        for channel in self._watched:
            value = getattr(msg, f"servo{channel}_raw" if mtype == "SERVO_OUTPUT_RAW"
                            else f"C{channel}", 0)
            if not value or value == 65535:
                continue
            seen = first.setdefault(channel, value)
            if seen is value or seen == value:
                continue
            self.changing.append(channel)
        if len(self.changing) != self._changing_known:
            self._changing_known = len(self.changing)
            self._watched = [c for c in self._watched if c not in self.changing]

    @property
    def channels_set(self) -> list[int]:
        """The channels that carry a value, in order."""
        return sorted(self._first_values)
