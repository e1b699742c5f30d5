# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""What every source shares, whatever its format: the counts it keeps and
the trust it gives a log's time (SourceCounts), its errors (SourceError),
the pacing of a log at a multiple of real time (paced), and its diagnostic
status (source_status, named by the source's ``kind``: "mavlink", "ulog",
"rosbag2")."""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field

from orni_aero.errors import InputError
from orni_aero.onboard.events import AIRSPEED, FLAP, Event

#: A step back in a log's time stamps larger than this [s] is a jump (smaller
#: ones are the jitter of interleaved messages).
TIME_REVERSAL_S = 1.0
#: A jump forward larger than this [s] is a jump too, unless
#: mavlink.max_time_jump_s says otherwise.
MAX_TIME_JUMP_S = 5.0
#: A jump is believed (a new segment of the log: logs concatenated, a
#: reboot, a pause) once this many messages in a row agree with the new time;
#: fewer are records with a corrupt stamp, dropped and counted.
JUMP_CONFIRMATIONS = 3


class SourceError(InputError):
    """The log or link cannot give what was asked (with what it does have)."""


class SourceBase:
    """The defaults of the source protocol (onboard.events.Source) that not
    every format has: a source sets what it knows, and inherits the rest."""

    link = None
    truncated = False
    assumptions: tuple[str, ...] | list[str] = ()
    warnings: tuple[str, ...] | list[str] = ()
    servo_channels_changing: tuple[int, ...] | list[int] = ()
    onboard_values = None
    flap_boot_ms = None

    def input_problem(self, name: str) -> str | None:
        return None

    def describe_contents(self) -> str:
        types = ", ".join(f"{t} {n}" for t, n in self.counts.by_type.most_common(12))
        return (f"{self.counts.messages} messages ({types or 'none'}); "
                f"{self.counts.bad_records} bad records")


@dataclass
class SourceCounts:
    """What the source read: every message, by type, and what went wrong;
    and the log's time, trusted where it agrees with its neighbours
    (:meth:`trusted`)."""

    messages: int = 0
    bad_records: int = 0
    #: A live link's frames of message ids the dialect lacks (forwarded raw).
    unknown_ids: int = 0
    undecodable: int = 0
    other_system: int = 0
    #: Messages of an autopilot clock's first moments, not used (their
    #: stamps' offset was still being found: sources/autopilot_clock.USE_AFTER_S).
    clock_settling: int = 0
    by_type: Counter = field(default_factory=Counter)
    events: Counter = field(default_factory=Counter)
    first_time: float = math.nan
    last_time: float = math.nan
    system_id: int | None = None
    #: Jumps of the log's clock, back by more than TIME_REVERSAL_S and forward
    #: by more than the largest jump, each confirmed by JUMP_CONFIRMATIONS
    #: messages: each starts a new segment of the log.
    time_reversals: int = 0
    time_jumps: int = 0
    #: Messages whose stamp agreed with neither the log's time nor a new one
    #: (a corrupt stamp): dropped.
    time_outliers: int = 0
    #: Bytes a log reader skipped as unreadable (DataFlash), in bad_records too.
    skipped_bytes: int = 0
    max_jump_s: float = MAX_TIME_JUMP_S
    _earlier_segments_s: float = 0.0
    _segment_start: float = math.nan

    @property
    def segments(self) -> int:
        """Segments of the log so far (0 before its first message)."""
        if math.isnan(self.first_time):
            return 0
        return 1 + self.time_reversals + self.time_jumps

    def _agrees(self, t: float, after: float) -> bool:
        return -TIME_REVERSAL_S <= t - after <= self.max_jump_s

    def _accept(self, t: float) -> None:
        if math.isnan(self.first_time):
            self.first_time = self._segment_start = self.last_time = t
        else:
            self.last_time = max(self.last_time, t)

    def _start_segment(self, t: float) -> None:
        if t < self.last_time:
            self.time_reversals += 1
        else:
            self.time_jumps += 1
        self._earlier_segments_s += self.last_time - self._segment_start
        self._segment_start = self.last_time = t

    def trusted(self, items):
        """The (time, payload) items whose time agrees with the log's: a
        jump, forward or back, is held until JUMP_CONFIRMATIONS items in a
        row agree with it (a new segment: :attr:`segments` counts it before
        its first item comes out), and items that agree with neither are
        dropped (``time_outliers``). Never waits longer than those few items."""
        held: list = []
        for item in items:
            t = item[0]
            if math.isnan(self.first_time) or (not held and self._agrees(t, self.last_time)):
                self._accept(t)
                yield item
            elif held and self._agrees(t, self.last_time):
                self.time_outliers += len(held)  # the jump was a few bad stamps
                held = []
                self._accept(t)
                yield item
            elif held and self._agrees(t, held[-1][0]):
                held.append(item)
                if len(held) >= JUMP_CONFIRMATIONS:
                    self._start_segment(held[0][0])
                    for earlier in held:
                        self._accept(earlier[0])
                        yield earlier
                    held = []
            else:
                self.time_outliers += len(held)
                held = [item]
        self.time_outliers += len(held)

    def note_time(self, t: float) -> None:
        """A time trusted as it is (a live link's clock)."""
        self._accept(t)

    @property
    def duration_s(self) -> float:
        """The time the log covers: the sum over its segments."""
        if math.isnan(self.first_time):
            return 0.0
        return self._earlier_segments_s + self.last_time - self._segment_start


def paced(source, events: Iterator[Event], rate: float, longest_wait_s: float
          ) -> Iterator[Event]:
    """A log's events at ``rate`` times real time (0: as fast as they come),
    each segment of its time at its own pace (SourceCounts.segments), and
    never a wait longer than ``longest_wait_s``: what mavlink_bridge and
    aero_node replaying a log in one process both do."""
    log_start = wall_start = None
    segment = 0
    for event in events:
        if rate > 0:
            if log_start is None or source.counts.segments != segment:
                segment = source.counts.segments
                log_start, wall_start = event.time, time.monotonic()
            delay = wall_start + (event.time - log_start) / rate - time.monotonic()
            if delay > longest_wait_s:
                wall_start -= delay - longest_wait_s
                delay = longest_wait_s
            if delay > 0:
                time.sleep(delay)
        yield event


#: The window over which a live link's bad records and echoes are rated [s],
#: and the rate of either that is a problem [Hz].
#: A live link's problems (link.live) are judged on their rate over this
#: window [s].
PROBLEM_WINDOW_S = 5.0


def source_status(source, now: float) -> tuple[int, str, dict[str, str]]:
    """(level, message, values) of a source: for a log, what was read; for a
    live link, what was read and the link's own status (link.live.LiveLink:
    its state, rates, streams, clock, forwarding, signing; ``now``:
    wall-clock seconds)."""
    c = source.counts
    values = {"messages": str(c.messages), "bad records": str(c.bad_records),
              "undecodable records": str(c.undecodable),
              "messages from other systems": str(c.other_system),
              "vehicle system id": str(c.system_id), "flap samples": str(c.events[FLAP]),
              "airspeed samples": str(c.events[AIRSPEED])}
    if source.link is None:
        level, message = (0, f"{c.messages} messages read") if c.messages else \
            (1, "no messages yet")
        values.update({"time segments": str(c.segments),
                       "records with a stamp out of line": str(c.time_outliers)})
        return level, message, values
    level, message, link_values = source.link.status(now)
    values.update(link_values)
    return level, message, values


def end_of_log(source, estimates: int | None = None) -> str:
    """The line a node logs at the end of a log it read."""
    c = source.counts
    line = (f"end of log: {c.messages} messages, {c.bad_records} bad records, "
            f"{c.other_system} from other systems, {c.events[FLAP]} flap samples")
    return line if estimates is None else f"{line}, {estimates} estimates"

