# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The flap-source table (orni_aero/flap_sources.py) against pymavlink's own
messages and the documentation: every kind's spec, encoder and decoder round
trip through real MAVLink bytes, its messages are ones the link can ask for
and time, and docs/mavlink.md has a row for each."""

import json
import math
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from orni_aero.config import ConfigError, load_config, parse_flap_source
from orni_aero.flap_angles import flap_decoder, flap_encoder
from orni_aero.flap_sources import FLAP_SOURCE_FORMS, FLAP_SOURCES, parse
from orni_aero.link.autopilot import DATA_STREAM_OF
from orni_aero.sources.autopilot_clock import AUTOPILOT_TIME

DOCS = Path(__file__).resolve().parents[1] / "docs" / "mavlink.md"
#: One argument of each kind, and the edges of its range.
ARGUMENTS = {"servo": (3, 1, 16), "named": ("FLAP", "A", "ABCDEFGHIJ"), "rpm": (5, 1, 8)}


def test_every_kind_has_its_arguments_here_and_a_row_in_the_docs():
    assert set(ARGUMENTS) == set(FLAP_SOURCES)
    docs = DOCS.read_text()
    for name, kind in FLAP_SOURCES.items():
        argument = "N" if kind.channels else "NAME"
        assert re.search(rf"^\| flap `{name}:{argument}`", docs, re.M), name
        assert kind.form in FLAP_SOURCE_FORMS


@pytest.mark.parametrize("name", list(FLAP_SOURCES))
def test_a_spec_is_its_kind_and_argument_within_the_range_only(name):
    kind = FLAP_SOURCES[name]
    for argument in ARGUMENTS[name]:
        assert parse(f"{name}:{argument}") == (name, argument)
        assert parse_flap_source(f"{name}:{argument}") == (name, argument)
    bad = ["0", str(kind.channels + 1), "x", ""] if kind.channels else ["", "ABCDEFGHIJK"]
    for argument in bad:
        assert parse(f"{name}:{argument}") is None
        with pytest.raises(ConfigError, match="mavlink.flap_source: got .* expected servo:N"):
            parse_flap_source(f"{name}:{argument}")
    assert parse(name) is None and parse(f"x{name}:1") is None


def _through_bytes(msg):
    """A message packed and parsed again by pymavlink: what a link delivers."""
    sender = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    receiver = mavlink2.MAVLink(None)
    return receiver.parse_char(msg.pack(sender))


@pytest.mark.parametrize("name", list(FLAP_SOURCES))
def test_the_encoder_and_decoder_round_trip_through_mavlink_bytes(name):
    """An angle (and for a crank, a frequency) encoded as a synthetic log
    encodes it, sent as bytes, read back through the kind's own field and
    decoded as the sources decode it: the angle again (a servo to its 1 us
    resolution; a crank at constant rpm to its integrated phase)."""
    cfg = load_config()
    kind = FLAP_SOURCES[name]
    argument = ARGUMENTS[name][0]
    sender = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    encode, decode = flap_encoder(cfg, kind), flap_decoder(cfg, kind)
    frequency, times = 4.0, [0.01 * i for i in range(30)]
    resolution = {"pwm_us": math.radians(90) / 1000, "rad": 1e-6, "rpm": 1e-5}[kind.unit]
    for t in times:
        angle = 0.3 * math.sin(2 * math.pi * frequency * t)
        msg = _through_bytes(kind.encode(sender, t, encode(angle, frequency), argument))
        readers = kind.mavlink(argument)
        assert msg.get_type() in readers and msg.get_type() in kind.messages
        decoded = decode(t, readers[msg.get_type()](msg))
        if kind.unit == "rpm":  # the crank's own angle: mean + amplitude*sin(2 pi f t)
            crank = math.radians(cfg.mavlink.crank_amplitude_deg)
            angle = crank * math.sin((2 * math.pi * frequency * t) % (2 * math.pi))
        assert decoded == pytest.approx(angle, abs=resolution)
        # Every other source of the kind in the same message reads as not this one.
        for other, value in kind.all_in(msg, msg.get_type()):
            if other == argument:
                assert value == readers[msg.get_type()](msg)


@pytest.mark.parametrize("name", list(FLAP_SOURCES))
def test_the_link_can_ask_for_and_time_every_message_of_a_kind(name):
    kind = FLAP_SOURCES[name]
    arguments = ARGUMENTS[name] if kind.channels is None else range(1, kind.channels + 1)
    for argument in arguments:
        message = kind.stream_message(argument)
        assert message in kind.messages and message in kind.mavlink(argument)
        assert message in DATA_STREAM_OF
        assert hasattr(mavlink2, f"MAVLINK_MSG_ID_{message}")
    for message, flap_message in kind.messages.items():
        assert DATA_STREAM_OF[message] == flap_message.data_stream
        fields = getattr(mavlink2, f"MAVLink_{message.lower()}_message").fieldnames
        if flap_message.autopilot_time is not None:
            assert AUTOPILOT_TIME[message] == flap_message.autopilot_time
            assert flap_message.autopilot_time[0] in fields


def test_a_fourth_kind_is_one_entry(monkeypatch):
    """Added to the table alone, a kind is a valid mavlink.flap_source that the
    configuration, the parser and the sources' messages all know."""
    import dataclasses
    from types import MappingProxyType

    from orni_aero import flap_sources
    tachometer = dataclasses.replace(FLAP_SOURCES["named"], name="tacho",
                                     form="tacho:NAME (1-10 characters)")
    monkeypatch.setattr(flap_sources, "FLAP_SOURCES",
                        MappingProxyType(dict(FLAP_SOURCES) | {"tacho": tachometer}))
    assert parse_flap_source("tacho:WING") == ("tacho", "WING")
    assert load_config(overrides=["mavlink.flap_source=tacho:WING"]).mavlink.flap_source \
        == "tacho:WING"


FOURTH_KIND = textwrap.dedent("""
    import json, sys
    from types import MappingProxyType
    from orni_aero import flap_sources as fs
    # A fourth kind, added to the table alone (before anything reads it): the
    # index N of MAVLink's DEBUG message, its value the angle [rad].
    DEBUG = fs.FlapSourceKind(
        name="debug", form="debug:N (N 1-9, a DEBUG message's index)", channels=9,
        unit="rad",
        messages=MappingProxyType({"DEBUG": fs.FlapMessage(fs.MAV_DATA_STREAM_EXTRA3,
                                                           ("time_boot_ms", 1e-3, 0))}),
        mavlink=lambda n: {"DEBUG": lambda m: float(m.value) if m.ind == n else None},
        dataflash=None, dataflash_missing="a DataFlash log has no DEBUG; use servo:N",
        ulog_topic=None, ulog_field=None, stream_message=lambda n: "DEBUG",
        encode=lambda mav, t, angle, n: mav.debug_encode(int(t * 1000) & 0xFFFFFFFF, n,
                                                         float(angle)),
        all_in=lambda m, mtype: [(int(m.ind), float(m.value))] if mtype == "DEBUG" else [])
    fs.FLAP_SOURCES = MappingProxyType(dict(fs.FLAP_SOURCES) | {"debug": DEBUG})
    from orni_aero.config import load_config
    from orni_aero.sources.common import SourceError
    from orni_aero.replay.driver import replay
    from orni_aero.replay.inspect import inspect
    from orni_aero.synthetic.tlog import write_tlog
    path = sys.argv[1]
    cfg = load_config(overrides=["mavlink.flap_source=debug:3"])
    write_tlog(path, cfg, flap_source="debug:3", flap_rate_hz=100.0)
    result = replay(path, cfg)
    try:
        replay(path, cfg, flap_source="debug:4")
        missing = None
    except SourceError as exc:
        missing = str(exc)
    print(json.dumps({"summary": result.summary, "inspect": inspect(path, cfg),
                      "missing": missing}))
""")


def test_a_fourth_kind_runs_through_a_synthetic_log_replay_and_inspect(tmp_path):
    """The fourth kind, added to the table alone, in a fresh process: the
    synthetic log carries it (its encoder), the replay reads it (its
    messages, the vehicle chosen by them) and estimates from it, inspect
    finds it trackable and suggests it, and a source of that kind that the
    log lacks is named with the kind's messages."""
    proc = subprocess.run([sys.executable, "-c", FOURTH_KIND, str(tmp_path / "debug.tlog")],
                          capture_output=True, text=True, timeout=120,
                          cwd=Path(__file__).resolve().parents[1])
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    summary, report = out["summary"], out["inspect"]
    assert summary["message_types"]["DEBUG"] == summary["flap_samples"] == 2000
    assert summary["system_id"] == 1 and summary["estimates"] > 1800
    best = report["flap_sources"][0]
    assert best["flap_source"] == "debug:3" and best["trackable"]
    assert report["suggested_command"].endswith("--flap-source debug:3")
    assert "no flap samples for flap source debug:4 (DEBUG)" in out["missing"]
