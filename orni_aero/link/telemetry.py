# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The estimates down to the pilot over the autopilot link: the cycle means
as NAMED_VALUE_FLOAT (the names are the outputs table's ``telemetry``
column) at telemetry.rate_hz within telemetry.max_bytes_per_s, and
STATUSTEXT on the changes a pilot must hear (:class:`StatusTexts`).

MAVROS gives a ROS user this path with its ``debug_value`` and
``statustext`` plugins; here it needs no MAVROS. What an autopilot does
with a companion's messages is in docs/aircraft.md.

One thread owns a pymavlink connection, so the node hands the downlink its
latest estimate (``offer``, a reference swap) and its status texts (a
deque), and the link's reader sends them (``tick``)."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from orni_aero.config import Config, ConfigError
from orni_aero.onboard.diagnostics import pilot_conditions
from orni_aero.onboard.outputs import telemetry_values

#: A MAVLink 2 frame's bytes beyond its payload (10 header, 2 checksum),
#: and what a signature adds (link id, 6-byte timestamp, 6-byte signature).
MAVLINK2_OVERHEAD, SIGNATURE_BYTES = 12, 13
#: NAMED_VALUE_FLOAT's payload: time_boot_ms, value, name[10].
NAMED_VALUE_FLOAT_PAYLOAD = 18
#: STATUSTEXT's payload: severity, text[50], id, chunk_seq.
STATUSTEXT_PAYLOAD = 54
#: The longest STATUSTEXT text, and the prefix of every one the node sends.
STATUSTEXT_CHARS, STATUSTEXT_PREFIX = 50, "Aero: "
#: MAVLink's MAV_SEVERITY by the diagnostics' levels (OK, WARN, ERROR): OK
#: (a recovery) is NOTICE, WARN is WARNING, ERROR is ERROR (docs/aircraft.md).
SEVERITY_OF_LEVEL = {0: 5, 1: 4, 2: 3}
#: The budget window [s]: bytes sent over the last this many seconds, rated.
BUDGET_WINDOW_S = 5.0


def frame_bytes(payload: int, signed: bool) -> int:
    """The bytes of a MAVLink 2 frame with a payload of this many bytes (at
    most: MAVLink 2 cuts trailing zeros)."""
    return payload + MAVLINK2_OVERHEAD + (SIGNATURE_BYTES if signed else 0)


@dataclass(frozen=True)
class TelemetryPlan:
    """What the configuration asks of the downlink, and what it costs."""

    rate_hz: float
    names: tuple[str, ...]
    signed: bool
    max_bytes_per_s: float

    @property
    def bytes_per_s(self) -> float:
        """The values' bytes a second, at most (every name at every send)."""
        return self.rate_hz * len(self.names) * frame_bytes(NAMED_VALUE_FLOAT_PAYLOAD,
                                                            self.signed)


def telemetry_plan(cfg: Config, names: tuple[str, ...], signed: bool) -> TelemetryPlan:
    """The plan of ``cfg``; ConfigError with the numbers where the values'
    bytes exceed telemetry.max_bytes_per_s."""
    t = cfg.telemetry
    plan = TelemetryPlan(t.rate_hz, names, signed, t.max_bytes_per_s)
    if plan.bytes_per_s > plan.max_bytes_per_s:
        frame = frame_bytes(NAMED_VALUE_FLOAT_PAYLOAD, signed)
        raise ConfigError(
            f"telemetry.rate_hz: {t.rate_hz:g} Hz x {len(names)} values x {frame} bytes"
            f"{' (signed)' if signed else ''} = {plan.bytes_per_s:.0f} B/s exceeds "
            f"telemetry.max_bytes_per_s = {t.max_bytes_per_s:g}; expected a rate of at "
            f"most {t.max_bytes_per_s / (len(names) * frame):.3g} Hz, or a larger budget")
    return plan


#: A condition is said only once it has lasted this long [s]: a flicker
#: (an input late by a moment, then back) is not read aloud to the pilot.
CHANGE_LASTS_S = 1.0


class StatusTexts:
    """The changes a pilot must hear, as (severity, text) once each: a
    diagnostic condition that starts or ends (``update``) and lasts
    ``lasts_s``, at most one text per kind every
    telemetry.statustext_min_interval_s (the latest change waits and goes
    when the interval is over; a change undone meanwhile sends nothing).
    No condition is announced before its input was due: a kind of ``due_s``
    (kind -> its timeout [s]) is not said to be wrong until that long after
    the link came up (``link_up``); before it, nothing is said."""

    #: Kinds that are "lost" only once they were there: silent until first OK.
    SILENT_UNTIL_OK = frozenset({"flap", "tracker"})

    def __init__(self, min_interval_s: float, lasts_s: float = CHANGE_LASTS_S,
                 due_s: dict[str, float] | None = None):
        self.min_interval_s, self.lasts_s = min_interval_s, lasts_s
        self.due_s = due_s or {}
        self.started: float | None = None
        self._state: dict[str, tuple[int, str]] = {}   # kind -> (level, text) last sent
        self._pending: dict[str, tuple[int, str, float]] = {}  # ... and since when
        self._sent_at: dict[str, float] = {}
        self.out: deque[tuple[int, str]] = deque(maxlen=64)

    def link_up(self, now: float) -> None:
        """The link came up (the vehicle heard): the inputs' timeouts run
        from now."""
        if self.started is None:
            self.started = now

    def update(self, kind: str, level: int, text: str, now: float) -> None:
        """The condition ``kind`` is now at ``level`` (0 OK, 1 WARN, 2
        ERROR), said by ``text`` (at most STATUSTEXT_CHARS with the prefix).
        A kind first seen at OK says nothing."""
        if self.started is None:
            return  # no link yet to say it on: its state is taken at link-up
        if level and now - self.started < self.due_s.get(kind, 0.0):
            return  # its input not due yet: no alarm
        if kind in self.SILENT_UNTIL_OK and kind not in self._state:
            if level == 0:
                self._state[kind] = (0, text)
            return
        current = self._state.get(kind, (0, ""))
        if (level, text) == current or (level == 0 and current[0] == 0):
            self._pending.pop(kind, None)
            return
        pending = self._pending.get(kind)
        since = pending[2] if pending is not None and pending[:2] == (level, text) else now
        self._pending[kind] = (level, text, since)
        self.flush(now)

    def flush(self, now: float) -> None:
        for kind, (level, text, since) in list(self._pending.items()):
            if now - since < self.lasts_s or \
                    now - self._sent_at.get(kind, -math.inf) < self.min_interval_s:
                continue
            del self._pending[kind]
            self._state[kind] = (level, text)
            self._sent_at[kind] = now
            self.out.append((SEVERITY_OF_LEVEL[level],
                             (STATUSTEXT_PREFIX + text)[:STATUSTEXT_CHARS]))


#: What the node sends, by kind, for the budget's account.
SENT_KIND = {"NAMED_VALUE_FLOAT": "values", "STATUSTEXT": "texts", "TIMESYNC": "TIMESYNC",
             "HEARTBEAT": "HEARTBEAT", "COMMAND_LONG": "commands",
             "REQUEST_DATA_STREAM": "commands", "COMMAND_ACK": "answers", "PING": "answers",
             "PROTOCOL_VERSION": "answers", "PARAM_VALUE": "parameters"}


class SentBytes:
    """Every frame the node itself sends on the link (pymavlink's send
    callback: values, texts, TIMESYNC, HEARTBEAT, commands, answers,
    parameters; not what it forwards), rated over BUDGET_WINDOW_S, by kind."""

    def __init__(self, clock=None):
        import time
        self._clock = clock or time.time
        self._window: deque[tuple[float, int, str]] = deque()
        self._in_window = 0

    def note(self, mavmsg, *_) -> None:
        """pymavlink's send callback."""
        now = self._clock()
        n = len(mavmsg.get_msgbuf())
        self._window.append((now, n, SENT_KIND.get(mavmsg.get_type(), "other")))
        self._in_window += n
        self._trim(now)

    def _trim(self, now: float) -> None:
        while self._window and self._window[0][0] < now - BUDGET_WINDOW_S:
            self._in_window -= self._window.popleft()[1]

    def in_window(self, now: float) -> int:
        self._trim(now)
        return self._in_window

    def bytes_per_s(self, now: float) -> float:
        return self.in_window(now) / BUDGET_WINDOW_S

    def by_kind(self, now: float) -> dict[str, float]:
        self._trim(now)
        out: dict[str, float] = {}
        for _, n, kind in self._window:
            out[kind] = out.get(kind, 0.0) + n / BUDGET_WINDOW_S
        return dict(sorted(out.items()))


class Downlink:
    """The telemetry a live link sends: the latest estimate's values every
    1/rate_hz (``offer`` it; one never sent twice), and the status texts.
    ``tick(now, mav, boot_ms_of, extra)`` sends what is due with the link's
    pymavlink ``mav`` (``extra``: writers of the same bytes, the forward
    endpoint); the bytes sent are rated over BUDGET_WINDOW_S."""

    def __init__(self, plan: TelemetryPlan, texts: StatusTexts,
                 link_bytes: SentBytes | None = None):
        self.plan, self.texts = plan, texts
        self._period = 1.0 / plan.rate_hz if plan.rate_hz > 0 else math.inf
        self._next = -math.inf
        self._latest = None
        self._sent_estimate = None
        self.sent = {"NAMED_VALUE_FLOAT": 0, "STATUSTEXT": 0}
        #: Values not sent, and texts dropped, to keep within the budget.
        self.thinned = {"values": 0, "texts": 0}
        self._bytes: deque[tuple[float, int]] = deque()
        #: Everything the node sends on the link, the budget's account (its
        #: own sends alone where none is given).
        self.link_bytes = link_bytes

    def configure(self, cfg: Config) -> None:
        """A changed configuration (a ROS parameter, a MAVLink PARAM_SET):
        the rate and the texts' interval at once. ConfigError where the
        values would exceed the budget (the change is refused)."""
        plan = telemetry_plan(cfg, self.plan.names, self.plan.signed)
        self.plan = plan
        self._period = 1.0 / plan.rate_hz if plan.rate_hz > 0 else math.inf
        self._next = -math.inf
        self.texts.min_interval_s = cfg.telemetry.statustext_min_interval_s

    def _room(self, now: float, n: int) -> bool:
        """Whether ``n`` bytes more keep the link's bytes within the budget
        over the window."""
        sent = (self.link_bytes.in_window(now) if self.link_bytes is not None
                else sum(b for _, b in self._bytes))
        return sent + n <= self.plan.max_bytes_per_s * BUDGET_WINDOW_S

    def offer(self, estimate) -> None:
        """The latest estimate (any thread: a reference swap)."""
        self._latest = estimate

    def hear(self, snapshot) -> None:
        """The estimator's state (an EstimatorSnapshot): its changes a pilot
        must hear become status texts (any thread: a deque)."""
        for kind, level, text in pilot_conditions(snapshot):
            self.texts.update(kind, level, text, snapshot.now)

    def bytes_per_s(self, now: float) -> float:
        while self._bytes and self._bytes[0][0] < now - BUDGET_WINDOW_S:
            self._bytes.popleft()
        return sum(n for _, n in self._bytes) / BUDGET_WINDOW_S

    def tick(self, now: float, mav, boot_ms_of, extra=()) -> None:
        """Send what is due; ``boot_ms_of(estimate)``: the time_boot_ms its
        values go with."""
        texts = self.texts
        texts.link_up(now)
        texts.flush(now)
        signed = self.plan.signed
        while texts.out:
            severity, text = texts.out.popleft()
            if not self._room(now, frame_bytes(STATUSTEXT_PAYLOAD, signed)):
                self.thinned["texts"] += 1  # over the budget even with the values thinned
                continue
            self._send(now, mav, mav.statustext_encode(severity, text.encode()), extra,
                       "STATUSTEXT")
        if now < self._next:
            return
        self._next = now + self._period
        estimate = self._latest
        if estimate is None or estimate is self._sent_estimate:
            return
        values = telemetry_values(estimate)
        # The values give way first: a text may still go out within the budget.
        if not self._room(now, len(values) * frame_bytes(NAMED_VALUE_FLOAT_PAYLOAD, signed)
                          + frame_bytes(STATUSTEXT_PAYLOAD, signed)):
            self.thinned["values"] += 1
            return
        self._sent_estimate = estimate
        autopilot_ms = boot_ms_of(estimate)
        for name, value in values:
            self._send(now, mav, mav.named_value_float_encode(autopilot_ms, name.encode(),
                                                              value), extra,
                       "NAMED_VALUE_FLOAT")

    def _send(self, now: float, mav, msg, extra, kind: str) -> None:
        mav.send(msg)  # packed (and signed) here, and written to the link
        buffer = msg.get_msgbuf()
        for write in extra:
            write(buffer)
        self.sent[kind] += 1
        self._bytes.append((now, len(buffer)))
