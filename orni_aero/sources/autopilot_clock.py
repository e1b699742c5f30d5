# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The autopilot's clock: what a live link and a log stamped as live
(mavlink.log_time_stamps autopilot) both read their messages' times by.

:class:`AutopilotClock` maps a message's own time (``time_boot_ms``,
``time_usec``: the autopilot's time since boot) to the local clock. Transport
delay only ever adds to the receive time, so the smallest receive - autopilot
offset over a sliding window is the offset with the least delay in it (the
delay that remains is the link's least one). Where the autopilot answers
TIMESYNC, each round trip gives the offset with half the round trip taken
off; the median of the fastest quarter of them is used, bounded by the
one-way offset, and followed at 50 ppm. Time going back is a reboot: the
window starts afresh, keeping the link's least delay.
"""

from __future__ import annotations

import math
from collections import deque

from orni_aero.flap_sources import flap_messages
from orni_aero.onboard.inputs import BOOT_MS, mavlink_messages

#: Messages that carry the autopilot's time and where: (field, seconds per
#: unit, the field's wrap-around in its units, 0: none). The inputs table's
#: carriers and the flap sources' messages name theirs; SYSTEM_TIME, which
#: carries no input, is the clock's own.
AUTOPILOT_TIME = {"SYSTEM_TIME": BOOT_MS} | {
    name: time for name, (_, time) in mavlink_messages().items() if time is not None} | {
    name: message.autopilot_time for name, message in flap_messages().items()
    if message.autopilot_time is not None}
#: An autopilot time beyond this [s] is a Unix time (GPS-synchronized), not a
#: time since boot: such messages are stamped on receipt.
MAX_BOOT_TIME_S = 1e8


def autopilot_time(msg, mtype: str, previous: float | None) -> float | None:
    """The message's autopilot time [s since boot], or None where it has none.
    A wrapping field is unwrapped next to ``previous`` (the latest autopilot
    time seen)."""
    spec = AUTOPILOT_TIME.get(mtype)
    if spec is None:
        return None
    name, scale, wrap = spec
    raw = getattr(msg, name, None)
    if not isinstance(raw, int) or raw <= 0:
        return None
    if wrap and previous is not None:
        raw += wrap * round((previous / scale - raw) / wrap)
    t = raw * scale
    return t if t < MAX_BOOT_TIME_S else None


#: The window of the smallest delay [s]: long enough to hold a message that
#: came through fast, short against the drift of two crystals (50 ppm: 1 ms
#: in 20 s).
OFFSET_WINDOW_S = 20.0
#: Autopilot time going back by more than this [s] is a reboot.
REBOOT_BACK_S = 0.5
#: This many messages in a row later than the offset by LATE_RESET_S mean a
#: new time base (a reboot unseen in a gap), not a delay.
LATE_RESET_S, LATE_RESET_COUNT = 1.0, 50
#: How fast the stamps' offset follows a better estimate [s/s] (50 ppm, as far
#: as two crystals drift apart), and the change taken at once instead [s].
MAX_SLEW, SLEW_LIMIT_S, SETTLE_S = 5e-5, 5e-3, 1.0
#: The stamps' offset holds while the estimate stays this close [s]: the
#: estimate wanders by microseconds as round trips come and go, and a held
#: offset keeps the autopilot's own intervals between the flap samples, so
#: that a replay of the link, whose own offset holds too, tracks the same
#: stroke (the loop's agreement: docs/aircraft.md). Within it, the error it
#: adds to a stamp is below a millisecond.
HOLD_S = 5e-4
#: The messages of a clock's first USE_AFTER_S of autopilot time after a
#: (re)start are not used [s]: in them the offset is still being found (the
#: first messages come late by up to a tenth of a second, which the tracker
#: would read as phase jumps). Counted in autopilot time, longer than
#: SETTLE_S by more than those delays, so that a replay of the link (its
#: clock starting at the same first message) uses the very same messages.
USE_AFTER_S = 1.5
#: TIMESYNC answers with a round trip above this [s] are not used.
MAX_TIMESYNC_RTT_S = 0.5


class AutopilotClock:
    """Local time of an autopilot time, by the least-delay offset."""

    def __init__(self):
        self.reboots = 0
        self.samples = 0
        self._window: deque[tuple[float, float]] = deque()  # (local, offset), rising
        self._last_autopilot: float | None = None
        self._late_run = 0
        self._timesync: deque[tuple[float, float, float]] = deque()  # (local, rtt, offset)
        self._used: tuple[float | None, float] = (None, 0.0)  # (offset, when)
        self._slewing = False  # the used offset on its way to the estimate
        self._started = math.inf
        self._first_autopilot = math.inf  # the autopilot time at the (re)start
        #: Whether the latest message's time is one to use (USE_AFTER_S).
        self.settled = False
        self._timesync_cache: float | None = None
        self._latency: float | None = None  # least one-way delay [s], kept over reboots

    @property
    def last_autopilot_time(self) -> float | None:
        return self._last_autopilot

    def _restart(self) -> None:
        # The link's least delay outlives the autopilot's time base: after a
        # reboot it corrects the one-way offset until round trips come again.
        if self._timesync and self._window:
            self._latency = max(0.0, self._window[0][1] - self._timesync_offset())
        self._used = (None, 0.0)
        self._slewing = False
        self._started = math.inf  # set by the next message
        self._first_autopilot = math.inf
        self.settled = False
        self._window.clear()
        self._timesync.clear()
        self._timesync_cache = None
        self._late_run = 0

    def offset(self) -> float | None:
        """local - autopilot [s], or None before the first message: from the
        fast TIMESYNC round trips where there are any, but never above the
        least one-way offset (no message arrives before it was sent); else
        the least one-way offset less the link's delay kept from before a
        reboot; else the least one-way offset."""
        least = self._window[0][1] if self._window else None
        if self._timesync:
            best = self._timesync_offset()
            return best if least is None else min(best, least)
        if least is not None and self._latency is not None:
            return least - self._latency  # the link's delay, from before a reboot
        return least

    def _timesync_offset(self) -> float:
        """The median offset of the fastest quarter of the round trips in
        the window: the fastest alone carries the two directions' difference
        of delay whole (a millisecond on a jittery link), the median of the
        fast ones a share of it."""
        if self._timesync_cache is None:
            fast = sorted(self._timesync, key=lambda entry: entry[1])
            fast = sorted(offset for _, _, offset in fast[:max(1, len(fast) // 4)])
            self._timesync_cache = fast[len(fast) // 2]
        return self._timesync_cache

    def local_time(self, autopilot: float, received: float) -> float:
        """The local time of a message stamped ``autopilot`` [s since boot]
        that arrived at ``received`` (local) [s]."""
        previous = self._last_autopilot
        if previous is not None and autopilot < previous - REBOOT_BACK_S:
            self.reboots += 1
            self._restart()
        self._last_autopilot = autopilot
        self.samples += 1
        if self._started == math.inf:
            self._started, self._first_autopilot = received, autopilot
        offset = received - autopilot
        window = self._window
        current = self.offset()
        if current is not None and offset > current + LATE_RESET_S:
            self._late_run += 1
            if self._late_run >= LATE_RESET_COUNT:
                self.reboots += 1
                self._restart()
        else:
            self._late_run = 0
        # A monotonic deque: the window's minimum is at its front.
        while window and window[-1][1] >= offset:
            window.pop()
        window.append((received, offset))
        while window[0][0] < received - OFFSET_WINDOW_S:
            window.popleft()
        while self._timesync and self._timesync[0][0] < received - OFFSET_WINDOW_S:
            self._timesync.popleft()
            self._timesync_cache = None
        used = self._slewed(self.offset(), received)
        self.settled = (received - self._started >= SETTLE_S
                        and autopilot - self._first_autopilot >= USE_AFTER_S)
        return autopilot + used

    def _slewed(self, target: float, now: float) -> float:
        """The offset the stamps use: it follows the best estimate at
        MAX_SLEW, so that a better round trip moves the stamps smoothly
        rather than by a step the tracker would see as a phase jump, and
        holds while the estimate is within HOLD_S of it (once moving, it
        goes on until it meets the estimate). In the first SETTLE_S after a
        (re)start, and for a change beyond SLEW_LIMIT_S (a new time base),
        the estimate is taken as it is."""
        used, at = self._used
        if (used is None or abs(target - used) > SLEW_LIMIT_S
                or now - self._started < SETTLE_S):
            used, self._slewing = target, False
        elif self._slewing or abs(target - used) > HOLD_S:
            step = MAX_SLEW * max(0.0, now - at)
            used += min(max(target - used, -step), step)
            self._slewing = used != target
        self._used = (used, now)
        return used

    def timesync(self, sent: float, answered_autopilot: float, received: float) -> None:
        """A TIMESYNC round trip: our request left at ``sent`` (local), the
        autopilot stamped its answer ``answered_autopilot`` [s since boot],
        and the answer came back at ``received`` (local)."""
        rtt = received - sent
        if not 0.0 <= rtt <= MAX_TIMESYNC_RTT_S or not math.isfinite(answered_autopilot):
            return
        if self._last_autopilot is not None and \
                answered_autopilot < self._last_autopilot - REBOOT_BACK_S:
            return  # an answer from before a reboot
        offset = 0.5 * (sent + received) - answered_autopilot
        least = self._window[0][1] if self._window else None
        if least is not None and not least - rtt <= offset <= least + rtt:
            return  # of another time base (a reboot between request and answer)
        self._timesync.append((received, rtt, offset))
        self._timesync_cache = None


def settled(clock: AutopilotClock, t: float, counts) -> float | None:
    """``t``, or None in ``clock``'s first moments after a (re)start
    (USE_AFTER_S), counted in ``counts.clock_settling``: a live link's and a
    log's messages alike."""
    if clock.settled:
        return t
    counts.clock_settling += 1
    return None
