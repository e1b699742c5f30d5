# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""How a live link is, in words and values (its diagnostics): the state of
the autopilot's link, the problems beyond silence, and the figures of what
is heard and sent. Read-only over a :class:`orni_aero.link.live.LiveLink`."""

from __future__ import annotations

#: Problems of a link are judged on their rate over PROBLEM_WINDOW_S: more
#: than PROBLEM_RATE_HZ is said.
PROBLEM_RATE_HZ = 1.0
#: Seconds after the vehicle is first heard by which a command should have
#: been answered (a stream request acknowledged, a TIMESYNC answered).
ANSWER_WITHIN_S = 5.0
#: A stream that comes at less than this share of the rate asked, while
#: echoes come back, has collapsed under the loop.
COLLAPSED_SHARE = 0.5


def exposed_forward(url: str) -> str:
    """The warning for a forward endpoint that listens beyond this machine."""
    return (f"mavlink.forward_url {url} listens beyond this machine, unsigned: anyone on "
            "that network can command the vehicle through it (listen on 127.0.0.1, or set "
            "mavlink.forward_to_autopilot false)")


def stamping(link) -> str:
    """What live samples are stamped with, for diagnostics."""
    if not link.autopilot_stamps:
        return "receive time (mavlink.time_stamps)"
    if link.autopilot.clock.samples == 0:
        return "receive time (no autopilot time seen yet)"
    source = "TIMESYNC" if link.autopilot.timesync_answers else "least-delay offset"
    return f"autopilot time ({source}); receive time for messages without one"


def problems(link, now: float) -> list[tuple[int, str]]:
    """What is wrong beyond silence, as (level, text): garbage on the
    link, messages the node sent coming back (a forwarding loop), a
    stream at a fraction of its rate, a key that is not the autopilot's,
    an autopilot that answers none of the node's commands. ``now``:
    wall-clock seconds."""
    autopilot, rates = link.autopilot, link.rates
    found = []
    bad = link.bad_rate.rate(now)
    if bad > PROBLEM_RATE_HZ:
        found.append((1, f"the link carries garbage: {bad:.0f} bad records a second "
                            "(another sender on the port, a wrong baud rate, radio noise)"))
    echoes = link.echo_rate.rate(now)
    if echoes > PROBLEM_RATE_HZ:
        # A loop: said as an ERROR with what it costs the streams asked for.
        slow = [f"{r.message} at {rates[r.message].rate(now):.0f} of {r.rate_hz:g} Hz"
                for r in autopilot.streams.requests if r.message in rates
                and rates[r.message].rate(now) < COLLAPSED_SHARE * r.rate_hz]
        found.append((2, f"{echoes:.0f} messages a second that the node sent come "
                            f"back (mavlink.forward_url {link.forward_url} loops to the "
                            "link?): dropped" + (f"; {', '.join(slow)}" if slow else "")))
    forward = link.forward
    if forward is not None and forward.exposed and forward.to_autopilot:
        found.append((1, exposed_forward(forward.url)))
    mismatch = link.signing.problem() if link.signing is not None else None
    if mismatch is not None:
        found.append(mismatch)
    heard_for = now - autopilot.target_since
    if mismatch is None and autopilot.request_streams and heard_for > ANSWER_WITHIN_S \
            and not autopilot.acks and not autopilot.timesync_answers:
        found.append((1, f"the autopilot answered none of the node's commands in "
                            f"{heard_for:.0f} s (no stream request acknowledged, no "
                            "TIMESYNC answered): does it reject them, e.g. enforcing "
                            "MAVLink 2 signing?"))
    return found


def status(link, now: float) -> tuple[int, str, dict[str, str]]:
    """(level, message, values) of the link: its state and problems, the
    rate of each message of the vehicle, the stream requests and their
    answers, the autopilot clock, the forwarding, the signing, what the
    node sends by kind (``now``: wall-clock seconds)."""
    autopilot = link.autopilot
    level, message = autopilot.health.level(now)
    found = problems(link, now)
    if found:
        level = max(level, *(problem_level for problem_level, _ in found))
        message = "; ".join([message, *(text for _, text in found)])
    clock = autopilot.clock
    offset = clock.offset()
    values = {"link": autopilot.health.state, "link losses": str(autopilot.health.losses),
              "time stamps": stamping(link),
              "autopilot clock offset [s]": "none yet" if offset is None
              else f"{offset:.4f}",
              "autopilot reboots": str(clock.reboots),
              "TIMESYNC answers": str(autopilot.timesync_answers),
              "stream request rounds": str(autopilot.streams.rounds)}
    values.update({f"rate {name} [Hz]": f"{meter.rate(now):.1f}"
                   for name, meter in sorted(link.rates.items())})
    values.update(autopilot.streams.summary())
    values.update({f"COMMAND_ACK {result}": str(n) for result, n in autopilot.acks.items()})
    values["bad records a second"] = f"{link.bad_rate.rate(now):.1f}"
    values["messages sent that came back (dropped)"] = str(link.forward_echoes)
    if link.forward is not None:
        values[f"forwarded to / from {link.forward_url}"] = \
            f"{link.forwarded[0]} / {link.forwarded[1]}"
        if not link.forward.to_autopilot:
            values["from the forward endpoint, kept from the autopilot"] = \
                str(link.forward.held_back)
    signing = link.signing
    values["signing"] = "off" if signing is None else (
        f"on (link id {signing.link_id}; unsigned frames "
        f"{'dropped' if signing.require_signed else 'accepted'})")
    if signing is not None:
        values.update({f"signed frames {reason}" if reason == "good" else
                       f"frames refused: {reason}": str(signing.rejections[reason])
                       for reason in ("good", "bad signature", "old timestamp",
                                      "replayed timestamp", "unsigned")})
    identity = link.identity
    values["sending as system / component"] = (
        "not yet (the vehicle unheard: HEARTBEAT only)" if identity is None
        else f"{identity[0]} / {identity[1]}")
    values["bytes sent a second"] = f"{link.sent_bytes.bytes_per_s(now):.0f}"
    values.update({f"bytes sent a second: {kind}": f"{rate:.0f}"
                   for kind, rate in link.sent_bytes.by_kind(now).items()})
    values["datagrams from strangers (dropped)"] = str(link.strangers)
    downlink = link.downlink
    if downlink is not None:
        values["telemetry bytes a second"] = f"{downlink.bytes_per_s(now):.0f}"
        values["telemetry budget [B/s]"] = f"{downlink.plan.max_bytes_per_s:g}"
        values.update({f"{kind} sent": str(n) for kind, n in downlink.sent.items()})
        values.update({f"{kind} thinned for the budget": str(n)
                       for kind, n in downlink.thinned.items()})
    return level, message, values
