# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Time, shared by every layer: ROS stamps (sec, nanosec) and seconds, and
input health as diagnostic_updater's FrequencyStatus and TimeStampStatus
judge it: the rate of each input (:class:`RateMeter`), and stamps too far
from the clock (:class:`StampGate`)."""

from __future__ import annotations

import math
from collections import deque

NANOSECONDS = 1_000_000_000


def stamp_seconds(sec: int, nanosec: int) -> float:
    """A ROS time stamp (sec, nanosec) as seconds."""
    return sec + 1e-9 * nanosec


def seconds_stamp(t: float) -> tuple[int, int]:
    """Seconds as a ROS time stamp (sec, nanosec), nanosec in [0, 1e9). The
    whole seconds are split off first (exactly), so that the nanoseconds keep
    all the fraction has: ``stamp_seconds`` of the result gives ``t`` back."""
    sec = math.floor(t)
    nanosec = round((t - sec) * NANOSECONDS)
    if nanosec == NANOSECONDS:
        sec, nanosec = sec + 1, 0
    return int(sec), int(nanosec)


#: How long a rejected stamp keeps the inputs status at WARN [s].
STAMP_PROBLEM_S = 5.0


class RateMeter:
    """Messages per second over the latest ``window_s`` of their times."""

    def __init__(self, window_s: float = 2.0):
        self.window_s = window_s
        self._times: deque[float] = deque()

    def note(self, t: float) -> None:
        times = self._times
        if times and t < times[-1]:
            times.clear()  # the time went back: a new count
        times.append(t)
        while t - times[0] > self.window_s:
            times.popleft()

    def rate(self, now: float | None = None) -> float:
        """[Hz]; 0 with fewer than two messages in the window (before ``now``
        less the window, where given)."""
        times = self._times
        if now is not None:
            while times and now - times[0] > self.window_s:
                times.popleft()
        if len(times) < 2 or times[-1] <= times[0]:
            return 0.0
        return (len(times) - 1) / (times[-1] - times[0])


class StampGate:
    """Rejects (and counts) a sample stamped more than ``max_future_s`` ahead
    of the clock or ``max_past_s`` behind it: a sender's clock an hour off
    would otherwise keep an input "fresh" for an hour, or never."""

    def __init__(self, max_future_s: float, max_past_s: float):
        self.max_future_s, self.max_past_s = max_future_s, max_past_s
        self.future = self.past = 0
        self.worst_future_s = self.worst_past_s = 0.0
        self.last_rejected = -math.inf  # the clock's time of the latest rejection

    def accepts(self, stamp: float, now: float) -> bool:
        ahead = stamp - now
        if ahead > self.max_future_s:
            self.future += 1
            self.worst_future_s = max(self.worst_future_s, ahead)
        elif -ahead > self.max_past_s:
            self.past += 1
            self.worst_past_s = max(self.worst_past_s, -ahead)
        else:
            return True
        self.last_rejected = now
        return False

    def values(self) -> dict[str, str]:
        return {"stamps from the future": str(self.future),
                "stamps too old": str(self.past)}

    def problem(self, now: float) -> str | None:
        """What was rejected, while the latest rejection is recent
        (STAMP_PROBLEM_S): the counts stay, the warning passes."""
        if now - self.last_rejected > STAMP_PROBLEM_S:
            return None
        parts = []
        if self.future:
            parts.append(f"{self.future} samples stamped up to {self.worst_future_s:.3g} s "
                         f"ahead of the clock rejected (more than {self.max_future_s:g} s)")
        if self.past:
            parts.append(f"{self.past} samples stamped up to {self.worst_past_s:.3g} s "
                         f"behind the clock rejected (more than {self.max_past_s:g} s)")
        return "; ".join(parts) or None
