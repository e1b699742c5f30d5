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
PROBLEM_WINDOW_S, PROBLEM_RATE_HZ = 5.0, 1.0
#: Seconds after the vehicle is first heard by which a command should have
#: been answered (a stream request acknowledged, a TIMESYNC answered).
ANSWER_WITHIN_S = 5.0
#: A stream that comes at less than this share of the rate asked, while
#: echoes come back, has collapsed under the loop.
COLLAPSED_SHARE = 0.5


def link_problems(source, now: float) -> list[tuple[int, str]]:
    """What is wrong with a live link beyond silence, as (level, text):
    garbage on it, messages the node sent coming back (a forwarding loop),
    a stream at a fraction of its rate, an autopilot that answers none of
    the node's commands (one that enforces MAVLink 2 signing rejects them
    all). ``now``: wall-clock seconds."""
    link = source.link
    problems = []
    bad = source.bad_rate.rate(now)
    if bad > PROBLEM_RATE_HZ:
        problems.append((1, f"the link carries garbage: {bad:.0f} bad records a second "
                            "(another sender on the port, a wrong baud rate, radio noise)"))
    echoes = source.echo_rate.rate(now)
    if echoes > PROBLEM_RATE_HZ:
        # A loop: said as an ERROR with what it costs the streams asked for.
        slow = [f"{r.message} at {source.rates[r.message].rate(now):.0f} of {r.rate_hz:g} Hz"
                for r in link.streams.requests if r.message in source.rates
                and source.rates[r.message].rate(now) < COLLAPSED_SHARE * r.rate_hz]
        problems.append((2, f"{echoes:.0f} messages a second that the node sent come back "
                            f"(mavlink.forward_url {source.forward_url} loops to the link?): "
                            "dropped" + (f"; {', '.join(slow)}" if slow else "")))
    forward = source.forward
    if forward is not None and forward.exposed and forward.to_autopilot:
        problems.append((1, exposed_forward(forward.url)))
    signing = source.signing
    mismatch = signing.problem() if signing is not None else None
    if mismatch is not None:
        problems.append(mismatch)
    heard_for = now - link.target_since
    if mismatch is None and link.request_streams and heard_for > ANSWER_WITHIN_S \
            and not link.acks and not link.timesync_answers:
        problems.append((1, f"the autopilot answered none of the node's commands in "
                            f"{heard_for:.0f} s (no stream request acknowledged, no TIMESYNC "
                            "answered): does it reject them, e.g. enforcing MAVLink 2 "
                            "signing?"))
    return problems


def exposed_forward(url: str) -> str:
    """The warning for a forward endpoint that listens beyond this machine."""
    return (f"mavlink.forward_url {url} listens beyond this machine, unsigned: anyone on "
            "that network can command the vehicle through it (listen on 127.0.0.1, or set "
            "mavlink.forward_to_autopilot false)")


def source_status(source, now: float) -> tuple[int, str, dict[str, str]]:
    """(level, message, values) of a source: for a log, what was read; for a
    live link, its state, the rate of each message of the vehicle, the
    stream requests and their answers, the autopilot clock and the
    forwarding (``now``: wall-clock seconds)."""
    c = source.counts
    link = getattr(source, "link", None)
    if link is None:
        level, message = (0, f"{c.messages} messages read") if c.messages else \
            (1, "no messages yet")
    else:
        level, message = link.health.level(now)
        problems = link_problems(source, now)
        if problems:
            level = max(level, *(problem_level for problem_level, _ in problems))
            message = "; ".join([message, *(text for _, text in problems)])
    values = {"messages": str(c.messages), "bad records": str(c.bad_records),
              "undecodable records": str(c.undecodable),
              "messages from other systems": str(c.other_system),
              "vehicle system id": str(c.system_id), "flap samples": str(c.events[FLAP]),
              "airspeed samples": str(c.events[AIRSPEED])}
    if link is None:
        values.update({"time segments": str(c.segments),
                       "records with a stamp out of line": str(c.time_outliers)})
        return level, message, values
    clock = link.clock
    offset = clock.offset()
    values.update({"link": link.health.state, "link losses": str(link.health.losses),
                   "time stamps": source.stamping(),
                   "autopilot clock offset [s]": "none yet" if offset is None
                   else f"{offset:.4f}",
                   "autopilot reboots": str(clock.reboots),
                   "TIMESYNC answers": str(link.timesync_answers),
                   "stream request rounds": str(link.streams.rounds)})
    values.update({f"rate {name} [Hz]": f"{meter.rate(now):.1f}"
                   for name, meter in sorted(source.rates.items())})
    values.update(link.streams.summary())
    values.update({f"COMMAND_ACK {result}": str(n) for result, n in link.acks.items()})
    values["bad records a second"] = f"{source.bad_rate.rate(now):.1f}"
    values["messages sent that came back (dropped)"] = str(source.forward_echoes)
    if source.forward is not None:
        values[f"forwarded to / from {source.forward_url}"] = \
            f"{source.forwarded[0]} / {source.forwarded[1]}"
        if not source.forward.to_autopilot:
            values["from the forward endpoint, kept from the autopilot"] = \
                str(source.forward.held_back)
    signing = getattr(source, "signing", None)
    values["signing"] = "off" if signing is None else (
        f"on (link id {signing.link_id}; unsigned frames "
        f"{'dropped' if signing.require_signed else 'accepted'})")
    if signing is not None:
        values.update({f"signed frames {reason}" if reason == "good" else
                       f"frames refused: {reason}": str(signing.rejections[reason])
                       for reason in ("good", "bad signature", "old timestamp",
                                      "replayed timestamp", "unsigned")})
    identity = getattr(source, "identity", None)
    values["sending as system / component"] = (
        "not yet (the vehicle unheard: HEARTBEAT only)" if identity is None
        else f"{identity[0]} / {identity[1]}")
    sent_bytes = getattr(source, "sent_bytes", None)
    if sent_bytes is not None:
        values["bytes sent a second"] = f"{sent_bytes.bytes_per_s(now):.0f}"
        values.update({f"bytes sent a second: {kind}": f"{rate:.0f}"
                       for kind, rate in sent_bytes.by_kind(now).items()})
    values["datagrams from strangers (dropped)"] = str(getattr(source, "strangers", 0))
    downlink = getattr(source, "downlink", None)
    if downlink is not None:
        values["telemetry bytes a second"] = f"{downlink.bytes_per_s(now):.0f}"
        values["telemetry budget [B/s]"] = f"{downlink.plan.max_bytes_per_s:g}"
        values.update({f"{kind} sent": str(n) for kind, n in downlink.sent.items()})
        values.update({f"{kind} thinned for the budget": str(n)
                       for kind, n in downlink.thinned.items()})
    return level, message, values


def end_of_log(source, estimates: int | None = None) -> str:
    """The line a node logs at the end of a log it read."""
    c = source.counts
    line = (f"end of log: {c.messages} messages, {c.bad_records} bad records, "
            f"{c.other_system} from other systems, {c.events[FLAP]} flap samples")
    return line if estimates is None else f"{line}, {estimates} estimates"

