# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Estimator inputs from MAVLink, over pymavlink: live links (udp, tcp,
serial URLs as pymavlink takes them) and logs (.tlog, DataFlash .bin).

Which message and record carries which input, in which unit, is the inputs
table's (:data:`orni_aero.onboard.inputs.INPUTS`: each input's MAVLink and
DataFlash carriers; docs/mavlink.md shows it); the flap angle's, from
``mavlink.flap_source``, the messages and records of its kind in
:mod:`orni_aero.flap_sources`, through the decoder
:func:`orni_aero.flap_angles.flap_decoder` builds.

A live link is a :class:`orni_aero.link.live.LiveLink` (the connection and
all that is said on it), whose messages are read here; it is made by
:func:`orni_aero.link.live.open_live`, and nothing here imports
:mod:`orni_aero.link` (a log's replay loads none of it).

Messages from other systems (and components, if one is chosen), corrupt
records (pymavlink's BAD_DATA) and records that fail to decode are counted,
never raised. Times are pymavlink's ``_timestamp``: the logging time in a
.tlog, the log's clock in a .bin, the receive time on a live link.
"""

from __future__ import annotations

import math
import os
from collections import Counter, deque
from collections.abc import Iterator

from orni_aero.config import Config, parse_flap_source
from orni_aero.flap_angles import flap_decoder
from orni_aero.flap_sources import FLAP_SOURCES
from orni_aero.onboard.events import FLAP, Event
from orni_aero.onboard.inputs import carriers
from orni_aero.sources.autopilot_clock import AutopilotClock, autopilot_time, settled
from orni_aero.sources.common import (
    SourceBase,
    SourceCounts,
    SourceError,
)
from orni_aero.sources.mavlink_logs import (
    LOG_SUFFIXES,
    ONBOARD_VALUE_TYPES,
    LogReader,
    is_log,
    onboard_value,
)
from orni_aero.sources.servo_channels import ServoChannels
from orni_aero.sources.vehicle import VehicleSelection

#: The node's own values a log read holds at most before they are taken
#: (an hour's at the default rate).
ONBOARD_VALUES_KEPT = 65536


class MavlinkSource(SourceBase):
    """Reads MAVLink messages and yields estimator input events."""

    #: What the source is: its diagnostic status is named so.
    kind = "mavlink"

    def __init__(self, url: str, cfg: Config, flap_source: str | None = None,
                 link_opener=None):
        self.url = url
        self.log = is_log(url)
        if url.lower().endswith(LOG_SUFFIXES) and not self.log:
            raise SourceError(f"{url}: no such log file")
        mav = cfg.mavlink
        self.flap_kind, self.flap_arg = parse_flap_source(flap_source or mav.flap_source)
        self._flap = FLAP_SOURCES[self.flap_kind]
        self._flap_angle = flap_decoder(cfg, self._flap)
        self.counts = SourceCounts()
        self._best_rank: dict[str, int] = {}
        self._stopped = False
        #: Which servo channels carry values, and which change.
        self.servo = ServoChannels()
        self.servo_channels_changing = self.servo.changing
        self.counts.max_jump_s = mav.max_time_jump_s
        if not self.log and os.path.isfile(url):
            raise SourceError(f"{url}: not a log type known here; expected a MAVLink "
                              "telemetry log (.tlog), an ArduPilot DataFlash log (.bin, "
                              ".log), a PX4 log (.ulg) or a rosbag2 bag (.mcap, .db3, a "
                              "bag folder)")
        self._dataflash = self.log and not url.lower().endswith(".tlog")
        self._vehicle = VehicleSelection(self.counts, mav.system_id, mav.component_id,
                                         self._dataflash)
        self._handlers = self._input_handlers("dataflash" if self._dataflash else "mavlink")
        #: The node's own component: how a log tells its values from others'.
        self._source_component = mav.source_component
        #: A .tlog stamped as live (mavlink.log_time_stamps autopilot): its clock.
        self._log_clock = (AutopilotClock() if self.log and url.lower().endswith(".tlog")
                           and mav.log_time_stamps == "autopilot" else None)
        #: The autopilot time [ms] of the latest flap sample (None: unknown),
        #: and of the latest ones by their time, for the downlink.
        self.flap_boot_ms: int | None = None
        self._flap_autopilot_s: float | None = None
        #: A log's values that the node itself sent, (time_boot_ms, name,
        #: value) in order, for the replay to take; and their counts by name.
        self.onboard_values: deque = deque(maxlen=ONBOARD_VALUES_KEPT)
        self.onboard_counts: Counter = Counter()
        #: A live link (link.live.LiveLink: the connection and all that is
        #: said on it, made by ``link_opener`` from the URL, the configuration,
        #: these counts and the message the flap source needs streamed), or
        #: None for a log. Nothing here imports orni_aero.link: a live link's
        #: reader is opened by link.live.open_live.
        self.link = None
        self._log_reader = None
        if self.log:
            self._log_reader = LogReader(url, self.counts)
        elif link_opener is None:
            raise SourceError(f"{url}: a live link, not a log file (a live link is opened "
                              "by orni_aero.link.live.open_live)")
        else:
            self.link = link_opener(url, cfg, self.counts,
                                    self._flap.stream_message(self.flap_arg))

    # -- progress (logs) ------------------------------------------------------------

    @property
    def size(self) -> int:
        return self._log_reader.size if self._log_reader else 0

    def position(self) -> int:
        return self._log_reader.position() if self._log_reader else 0  # 0: a live link

    @property
    def truncated(self) -> bool:
        """Whether the log's last record was cut."""
        return self._log_reader is not None and self._log_reader.truncated

    # -- message handlers ---------------------------------------------------------

    def _flap_handlers(self, raw_values: dict) -> dict:
        """A handler per message of the flap source: an Event(t, FLAP, angle)
        where the message carries the source's value (the table's raw value,
        through its decoder), none where it does not."""
        def handler_of(raw_value):
            def handler(m, t):
                raw = raw_value(m)
                angle = None if raw is None else self._flap_angle(t, raw)
                return [] if angle is None else [Event(t, FLAP, angle)]
            return handler
        return {mtype: handler_of(raw_value) for mtype, raw_value in raw_values.items()}

    def _carried(self, carried: list) -> callable:
        """A handler for one message type of the inputs' table
        (``onboard/inputs.py``): an event for each input it carries. Of an
        input that several messages carry (ranked), only the best one seen
        so far gives events, so that one source of each input is used."""
        best = self._best_rank
        if len(carried) == 1 and carried[0][1].rank is None:  # the usual: one input, as is
            kind, value_of = carried[0][0], carried[0][1].value

            def alone(m, t):
                value = value_of(m)
                return [] if value is None else [Event(t, kind, value)]
            return alone

        def handler(m, t):
            events = []
            for kind, carrier in carried:
                rank = carrier.rank
                if rank is not None:
                    if rank > best.get(kind, rank):
                        continue
                    best[kind] = rank
                value = carrier.value(m)
                if value is not None:
                    events.append(Event(t, kind, value))
            return events
        return handler

    def _input_handlers(self, which: str) -> dict:
        """MAVLink message (``mavlink``) or DataFlash record (``dataflash``)
        type -> function(msg, t) returning events: the inputs' table's
        carriers, and the flap source's messages."""
        flap = getattr(self._flap, which)
        if flap is None:
            raise SourceError(f"{self.url}: {self._flap.dataflash_missing}")
        handlers = {message: self._carried(carried)
                    for message, carried in carriers(which).items()}
        return handlers | self._flap_handlers(flap(self.flap_arg))

    # -- reading -------------------------------------------------------------------

    def read(self, blocking: bool = False):
        """The next message (None at the end of a log, or after 0.1 s without
        one on a live link), counted. A live link that fails is reopened with
        a backoff."""
        return self._log_reader.read() if self.link is None else self.link.read(blocking)

    def events(self, blocking: bool = False) -> Iterator[Event]:
        """Input events in the order of the messages. A log ends at its end; a
        live link ends when ``stop()`` is called. A log's time is trusted where
        it agrees with its neighbours (SourceCounts.trusted)."""
        counts, handlers, link = self.counts, self._handlers, self.link
        messages = self._messages(blocking)
        log = self.log
        if log:
            messages = counts.trusted(messages)
        for t, msg, mtype in messages:
            if log and mtype in ONBOARD_VALUE_TYPES:
                self._note_onboard_value(msg, mtype)
            handler = handlers.get(mtype)
            if handler is None:
                continue
            try:
                produced = handler(msg, t)
            except (AttributeError, TypeError, ValueError, IndexError):
                counts.undecodable += 1
                continue
            for event in produced:
                counts.events[event.kind] += 1
                if event.kind == FLAP and (log or link is not None
                                           and link.downlink is not None):
                    self._note_flap_boot_ms(msg, mtype, event.time)  # the loop's key
                yield event

    # -- the node's own estimates, and the flap samples they are of ------------

    def _note_flap_boot_ms(self, msg, mtype: str, t: float) -> None:
        """The autopilot time [ms] of the flap sample just read (None where
        its message has none): what the node's telemetry names an estimate
        by (time_boot_ms), so that a replay finds the estimate it is of."""
        if self._dataflash:
            raw = getattr(msg, "TimeUS", None)
            seconds = raw * 1e-6 if isinstance(raw, (int, float)) else None
        else:
            seconds = autopilot_time(msg, mtype, self._flap_autopilot_s)
        self._flap_autopilot_s = seconds if seconds is not None else self._flap_autopilot_s
        self.flap_boot_ms = round(seconds * 1000) & 0xFFFFFFFF if seconds is not None else None
        if self.link is not None:
            self.link.flap_sample(t, self.flap_boot_ms)

    def _note_onboard_value(self, msg, mtype: str) -> None:
        """A value the node itself sent, logged: kept for the replay to
        compare, counted by name."""
        value = onboard_value(msg, mtype, self._source_component)
        if value is not None:
            self.onboard_counts[value[1]] += 1
            self.onboard_values.append(value)

    def _messages(self, blocking: bool):
        """(time, message, type) of each message of the vehicle, counted; a
        live message's time is its autopilot time on this clock."""
        counts = self.counts
        while not self._stopped:
            msg = self.read(blocking)
            if msg is None:
                if self.log:
                    return
                continue
            mtype = msg.get_type()
            if mtype.startswith("UNKNOWN_") and not self.log:
                counts.unknown_ids += 1  # a live link's raw frame: forwarded, not read
                continue
            if mtype == "BAD_DATA" or mtype.startswith("UNKNOWN_"):
                # Corrupt bytes; or a message id no dialect here knows, whose
                # checksum cannot be checked (garbage passes as one).
                counts.bad_records += 1
                if self.log:
                    counts.skipped_bytes += len(getattr(msg, "data", b"") or b"")
                continue
            counts.messages += 1
            counts.by_type[mtype] += 1
            if mtype == "SERVO_OUTPUT_RAW" or mtype == "RCOU":
                self.servo.note(msg, mtype)
            t = getattr(msg, "_timestamp", None)
            if t is None or not math.isfinite(t):
                continue
            if not self._vehicle.accept(msg, mtype):  # every message: selection, counts
                continue
            if self.link is not None:
                t = self.link.timed(msg, mtype, t)
                if t is None:
                    continue
                counts.note_time(t)
            elif self._log_clock is not None:
                t = self._log_time(msg, mtype, t)
                if t is None:
                    continue
            yield t, msg, mtype

    def _log_time(self, msg, mtype: str, logged: float) -> float:
        """A .tlog message's time as aero_node stamped it live: its autopilot
        time on the logging clock (the same least-delay mapping), where it
        has one; else the logging time (None in the clock's first moments, as
        live). A ground station's logging times carry the radio's jitter;
        the autopilot's do not."""
        clock = self._log_clock
        autopilot = autopilot_time(msg, mtype, clock.last_autopilot_time)
        if autopilot is None:
            return logged
        return settled(clock, clock.local_time(autopilot, logged), self.counts)

    def stop(self) -> None:
        self._stopped = True
        if self.link is not None:
            self.link.stop()

    def check_flap_source(self) -> None:
        """After reading: a log that gave no flap sample says what it has;
        of servo channels, which ones carry values."""
        if self.counts.events[FLAP]:
            return
        servo = "SERVO_OUTPUT_RAW" if not self._dataflash else "RCOU"
        # The messages of the flap source's kind (flap_sources.py).
        wanted = " or ".join(self._flap.dataflash(self.flap_arg) if self._dataflash
                             else self._flap.messages)
        spec = f"{self.flap_kind}:{self.flap_arg}"
        servo_messages = self.counts.by_type[servo]
        if self.flap_kind == "servo" and servo_messages:
            carrying = self.servo.channels_set
            raise SourceError(
                f"{self.url}: no flap samples for flap source {spec}: servo channel "
                f"{self.flap_arg} is never set in the {servo_messages} {servo} messages; "
                + (f"channels that carry values: {', '.join(map(str, carrying))} "
                   "(--flap-source servo:N)"
                   if carrying else "no channel carries a value"))
        raise SourceError(
            f"{self.url}: no flap samples for flap source {spec} ({wanted}); "
            f"the log has {self.describe_contents()}")


