# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The downlink's parts without ROS (issue 31): the telemetry names as one
column of the outputs table (and the README's), the frame sizes against
pymavlink's own bytes, the budget, the status texts' rules, and the values
a Downlink writes, parsed back from its bytes."""

import io
import re
from pathlib import Path

import pytest
from common import feed_flight
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from orni_aero.config import ConfigError, load_config
from orni_aero.link.telemetry import (
    NAMED_VALUE_FLOAT_PAYLOAD,
    STATUSTEXT_CHARS,
    Downlink,
    StatusTexts,
    frame_bytes,
    telemetry_plan,
)
from orni_aero.onboard.estimator import AeroEstimator, Estimate
from orni_aero.onboard.outputs import (
    OUTPUTS,
    TELEMETRY_NAME_CHARS,
    TELEMETRY_NAMES,
    telemetry_values,
)
from orni_aero.synthetic.flight import Segment, synthesize

ROOT = Path(__file__).resolve().parents[1]


def test_the_names_fit_the_field_are_distinct_and_are_the_readmes():
    assert len(set(TELEMETRY_NAMES)) == len(TELEMETRY_NAMES)
    assert all(0 < len(name) <= TELEMETRY_NAME_CHARS and name.isascii()
               for name in TELEMETRY_NAMES)
    # Each row of the README's topic table names its topics' telemetry.
    rows = {}
    for line in (ROOT / "README.md").read_text().splitlines():
        cells = line.split("|")
        if len(cells) > 5 and cells[3].strip().startswith("out"):
            for topic in re.findall(r"`([^`]+)`", cells[1]):
                rows[topic] = set(re.findall(r"`([^`]+)`", cells[5]))
    for o in OUTPUTS:
        assert set(o.telemetry) <= rows[o.topic], o.topic
    assert set().union(*rows.values()) == set(TELEMETRY_NAMES)


def _packed(msg, signed: bool) -> bytes:
    mav = mavlink2.MAVLink(io.BytesIO(), srcSystem=1, srcComponent=191)
    if signed:
        mav.signing.secret_key = bytes(range(32))
        mav.signing.sign_outgoing = True
    return msg.pack(mav)


@pytest.mark.parametrize("signed", [False, True])
def test_a_frame_is_as_long_as_pymavlink_packs_it(signed):
    value = mavlink2.MAVLink_named_value_float_message(123456, b"AeroThrust", -1.5)
    assert len(_packed(value, signed)) == frame_bytes(NAMED_VALUE_FLOAT_PAYLOAD, signed)


def test_a_rate_beyond_the_budget_is_refused_with_the_numbers():
    names = TELEMETRY_NAMES
    cfg = load_config(overrides=["telemetry.rate_hz=2", "telemetry.max_bytes_per_s=640"])
    plan = telemetry_plan(cfg, names, signed=False)
    assert plan.bytes_per_s == 2 * len(names) * 30
    with pytest.raises(ConfigError, match=rf"2 Hz x {len(names)} values x 43 bytes "
                       rf"\(signed\) = {2 * len(names) * 43} B/s exceeds "
                       r"telemetry.max_bytes_per_s = 500"):
        telemetry_plan(load_config(overrides=["telemetry.max_bytes_per_s=500"]), names,
                       signed=True)
    assert telemetry_plan(load_config(overrides=["telemetry.rate_hz=0"]), names,
                          False).bytes_per_s == 0


def test_status_texts_say_each_change_once_at_most_every_interval():
    texts = StatusTexts(min_interval_s=5.0, lasts_s=0.0)
    texts.link_up(0.0)
    texts.update("flap", 2, "flap input lost", 0.0)  # never there yet: silent
    texts.update("airspeed", 2, "airspeed missing", 0.0)
    assert list(texts.out) == [(3, "Aero: airspeed missing")]
    texts.out.clear()
    texts.update("flap", 0, "flap input back", 1.0)    # there: silent (nothing changed)
    texts.update("flap", 2, "flap input lost", 2.0)
    texts.update("flap", 0, "flap input back", 3.0)    # within 5 s of the last: waits
    texts.update("airspeed", 2, "airspeed missing", 3.0)  # unchanged: nothing
    assert list(texts.out) == [(3, "Aero: flap input lost")]
    texts.flush(6.9)
    assert len(texts.out) == 1
    texts.flush(7.0)
    assert list(texts.out)[-1] == (5, "Aero: flap input back")
    # A change undone before its turn says nothing.
    texts.out.clear()
    texts.update("flap", 2, "flap input lost", 8.0)
    texts.update("flap", 0, "flap input back", 9.0)
    texts.flush(20.0)
    assert not texts.out
    texts.update("stall", 1, "x" * 80, 30.0)
    assert len(texts.out[-1][1]) == STATUSTEXT_CHARS and texts.out[-1][0] == 4


def test_no_condition_is_announced_before_its_input_was_due_nor_a_flicker():
    """Issue 36, item 8: at link-up the airspeed has not come yet: no
    "airspeed missing" until its timeout has run from link-up; a change
    said only once it has lasted (CHANGE_LASTS_S), so a flicker says
    nothing; and a real absence is still said."""
    texts = StatusTexts(min_interval_s=5.0, due_s={"airspeed": 2.0})
    texts.update("airspeed", 2, "airspeed missing", 0.0)  # before the link: nothing
    texts.link_up(10.0)
    for t in (10.0, 10.5, 11.0, 11.9):  # within its timeout of link-up
        texts.update("airspeed", 2, "airspeed missing", t)
    texts.update("airspeed", 0, "airspeed back", 12.0)  # it came: nothing was said
    texts.update("stall", 1, "stall 40% of the span", 12.5)  # a flicker of 0.4 s
    texts.update("stall", 0, "stall over", 12.9)
    texts.flush(20.0)
    assert not texts.out
    for t in (30.0, 30.5, 31.0):  # gone for good: said once it has lasted 1 s
        texts.update("airspeed", 2, "airspeed missing", t)
    assert list(texts.out) == [(3, "Aero: airspeed missing")]


def test_the_downlink_writes_the_latest_estimates_values_at_its_rate():
    cfg = load_config()
    estimator = AeroEstimator(cfg)
    flight = synthesize([Segment(3.0)], rate_hz=200.0, seed=2)
    estimates = [r for r in feed_flight(estimator, flight) if isinstance(r, Estimate)]
    assert estimates
    link = io.BytesIO()
    mav = mavlink2.MAVLink(link, srcSystem=7, srcComponent=191)
    forwarded = []
    downlink = Downlink(telemetry_plan(cfg, TELEMETRY_NAMES, False), StatusTexts(5.0))
    downlink.offer(estimates[-2])
    downlink.tick(100.0, mav, lambda e: 4321, (forwarded.append,))
    downlink.tick(100.2, mav, lambda e: 4521, (forwarded.append,))  # not yet due (2 Hz)
    downlink.offer(estimates[-1])
    downlink.tick(100.5, mav, lambda e: 4821, (forwarded.append,))
    downlink.tick(101.0, mav, lambda e: 5321, (forwarded.append,))  # the same estimate: not again
    parser = mavlink2.MAVLink(None)
    sent = parser.parse_buffer(link.getvalue())
    assert b"".join(forwarded) == link.getvalue()  # the same bytes both ways
    assert [m.get_type() for m in sent] == ["NAMED_VALUE_FLOAT"] * len(sent)
    first, second = (telemetry_values(e) for e in estimates[-2:])
    assert [(m.name, m.time_boot_ms) for m in sent] == \
        [(n, 4321) for n, _ in first] + [(n, 4821) for n, _ in second]
    for m, (_, value) in zip(sent, first + second, strict=True):
        assert m.value == pytest.approx(value, rel=1e-6, abs=1e-30)  # float32 on the wire
    assert downlink.sent["NAMED_VALUE_FLOAT"] == len(sent)
    assert downlink.bytes_per_s(101.0) == pytest.approx(len(link.getvalue()) / 5.0)


def test_an_onboard_csv_of_a_log_without_the_nodes_values_is_refused_in_words(tmp_path):
    """`replay --onboard-csv` of a log that holds none of aero_node's own
    values writes nothing and says why (the rows are tested on a real
    ground station's log in test_ros_telemetry.py)."""
    from common import run_cli

    from orni_aero.synthetic.tlog import write_tlog

    log = tmp_path / "flight.tlog"
    write_tlog(str(log), load_config(), [Segment(3.0, (4.0, 4.0), (7.0, 7.0))],
               flap_rate_hz=100.0)
    proc = run_cli("replay", log, "--onboard-csv", tmp_path / "onboard.csv")
    assert proc.returncode == 0, proc.stderr
    assert "--onboard-csv" in proc.stderr and "holds none of the node's own values" \
        in proc.stderr
    assert not (tmp_path / "onboard.csv").exists()
    campaign = run_cli("replay", log, log, "--onboard-csv", tmp_path / "onboard.csv")
    assert campaign.returncode == 2 and "--onboard-csv: one log only" in campaign.stderr


def test_what_the_pilot_is_told_is_what_the_statuses_judge():
    """Issue 37, item 6: one judgement. Over a flight that flaps, glides,
    flaps again and loses its airspeed for 2 s, at every tenth flap sample:
    the pilot hears "flap input lost" and "airspeed missing" exactly where
    the inputs status says ERROR for that input, "tracker lock lost" exactly
    where the tracker status is not OK (a glide is a locked tracker in
    both), and each condition's level is its status's."""
    from orni_aero.onboard.diagnostics import (
        ERROR,
        OK,
        input_judgement,
        inputs_status,
        pilot_conditions,
        tracker_status,
    )
    cfg = load_config()
    estimator = AeroEstimator(cfg)
    flight = synthesize([Segment(3.0), Segment(3.0, frequency_hz=(0.0, 0.0)),
                         Segment(4.0)], rate_hz=200.0)
    airspeed = flight.airspeed.copy()
    airspeed[(flight.time > 7.0) & (flight.time < 9.0)] = float("nan")  # invalid: missing
    seen = {"tracker": set(), "airspeed": set(), "gliding locked": 0}
    for i, t in enumerate(flight.time):
        estimator.airspeed_sample(t, float(airspeed[i]))
        estimator.flap_sample(t, float(flight.flap_angle[i]))
        if i % 10:
            continue
        for now in (t, t + 1.5):  # and as if the flap input had stopped
            snapshot = estimator.snapshot(now)
            told = {kind: (level, text) for kind, level, text in pilot_conditions(snapshot)}
            for name in ("flap", "airspeed"):
                level, problem = input_judgement(snapshot, name)
                assert (told[name][0] == ERROR) == (level == ERROR), (now, name, told)
                if problem:  # the inputs status says the same, at least as loud
                    _, status_level, message, _ = inputs_status(snapshot)
                    assert problem in message and status_level >= level, (problem, message)
            tracker = tracker_status(snapshot)
            assert (told["tracker"][0] == OK) == (tracker[1] == OK), (now, told, tracker)
            seen["tracker"].add(told["tracker"][1])
            seen["airspeed"].add(told["airspeed"][1])
            seen["gliding locked"] += "gliding" in tracker[2] and told["tracker"][0] == OK
    assert seen["tracker"] == {"tracker locked", "tracker lock lost"}
    assert seen["airspeed"] == {"airspeed missing", "airspeed back"}
    assert seen["gliding locked"] > 0
