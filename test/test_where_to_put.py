# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""docs/architecture.md's "where to put", each place checked by adding one
thing there and nothing elsewhere: an input (one record of
onboard/inputs.py), an output (one row of onboard/outputs.py), a command
(its cmd_ and parser in cli.py). The flap source and the variant have
theirs in test_flap_sources.py and test_validation.py.

The record or row is written into the module's own text, which a fresh
process runs as that module before anything imports it: what a developer's
edit of the file does, with no other file touched."""

import json
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from orni_aero import cli
from orni_aero.errors import InputError

ROOT = Path(__file__).resolve().parents[1]

EDITED = textwrap.dedent("""
    import importlib.util, json, sys
    from pathlib import Path
    module, before, insertion, path = sys.argv[1:5]
    source = (Path("orni_aero") / (module.replace(".", "/") + ".py")).read_text()
    assert source.count(before) == 1, "the place to insert is not in the file once"
    source = source.replace(before, insertion + before)
    import orni_aero.onboard  # the package, not yet the edited module
    spec = importlib.util.spec_from_loader(f"orni_aero.{module}", loader=None)
    edited = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = edited
    exec(compile(source, f"{module} (edited)", "exec"), edited.__dict__)

    from orni_aero.config import load_config
    from orni_aero.sources.bag import BagSource
    from orni_aero.sources.mcap_reader import McapReadReport, read_messages
    from orni_aero.replay.driver import replay
    from orni_aero.synthetic.tlog import write_tlog
    cfg = load_config()
    log, bag = path + "/flight.tlog", path + "/flight.mcap"
    write_tlog(log, cfg, flap_rate_hz=100.0)
    result = replay(log, cfg, bag=bag)
    messages = {}
    with open(bag, "rb") as stream:
        for channel, _, data in read_messages(stream, lambda c: True, McapReadReport()):
            messages.setdefault(channel.topic, []).append(data.hex())
    from collections import Counter
    read_back = Counter(e.kind for e in BagSource(bag, cfg).events())
    print(json.dumps({"summary": result.summary, "bag": messages, "read_back": read_back}))
""")


def run_edited(module: str, before: str, insertion: str, tmp_path) -> dict:
    proc = subprocess.run([sys.executable, "-c", EDITED, module, before, insertion,
                           str(tmp_path)], capture_output=True, text=True, timeout=180,
                          cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


def doubles(hex_data: str, skip: int, n: int) -> tuple:
    return struct.unpack_from(f"<{n}d", bytes.fromhex(hex_data), skip)


def test_an_input_is_one_record(tmp_path):
    """A new kind of input, its record alone: a second airspeed carried by
    VFR_HUD's groundspeed on its own topic (the carrier names its stream, as
    the message's other carriers do: the live link asks for it so). The MAVLink reader gives its
    events, the estimator takes them (its method), the bag records its
    topic with the value, and the bag reader gives the events back."""
    record = textwrap.indent(textwrap.dedent('''\
        Input("groundspeed", "groundspeed", TWIST, "the groundspeed [m/s]", "groundspeed",
              "airspeed_sample", alone, lambda msg, joint: float(msg.twist.linear.x),
              _twist_cdr_value(0), _airspeed_packer,
              mavlink=(Carrier("VFR_HUD", lambda m: float(m.groundspeed),
                               stream=MAV_DATA_STREAM_EXTRA2),)),
        '''), "    ")
    out = run_edited("onboard.inputs", ")\nINPUT_OF_KIND", record, tmp_path)
    summary = out["summary"]
    vfr_hud = summary["message_types"]["VFR_HUD"]
    assert summary["input_events"]["groundspeed"] == vfr_hud == 200
    assert len(out["bag"]["/groundspeed"]) == vfr_hud
    assert out["read_back"]["groundspeed"] == vfr_hud
    # The recorded value is the groundspeed the synthetic log wrote: in its
    # still air the airspeed, so each message is the airspeed's message of
    # the same VFR_HUD byte for byte (stamp, body frame, twist.linear.x).
    airspeed = [m for m in out["bag"]["/airspeed"]]
    assert out["bag"]["/groundspeed"] == airspeed
    assert len({doubles(m, 28, 1) for m in airspeed}) > 1  # values that move


def test_an_output_is_one_row(tmp_path):
    """A new output, its row alone: the cycle-mean thrust over the weight.
    The bag records it at the means' rate with the estimate's value (its
    thrust equals the recorded wind_wrench_mean's force.x over the
    weight)."""
    row = ('    Output("aero/thrust_to_weight", FLOAT64, MEANS,\n'
           '           lambda e: e.mean_forces.thrust / e.weight_n),\n')
    out = run_edited("onboard.outputs", '    Output("aero/strips"', row, tmp_path)
    ratios = out["bag"]["/aero/thrust_to_weight"]
    means = out["bag"]["/aero/wind_wrench_mean"]
    assert len(ratios) == len(means) > 100
    from orni_aero.aircraft import weight_n
    from orni_aero.config import load_config
    weight = weight_n(load_config())
    for ratio, mean in zip(ratios[::25], means[::25], strict=True):
        (value,) = doubles(ratio, 4, 1)
        frame_length = struct.unpack_from("<I", bytes.fromhex(mean), 12)[0]
        start = 16 + frame_length
        start += -(start - 4) % 8
        thrust = doubles(mean, start, 1)[0]
        assert value == pytest.approx(thrust / weight, rel=1e-12)


def test_a_command_is_its_function_and_parser(monkeypatch, capsys):
    """A new command, its cmd_ function and parser in cli.py: main gives it
    the exit statuses of every command (0 done, 1 a failure result, 2 bad
    input with one line, 3 an internal error)."""
    def cmd_probe(args) -> int:
        if args.outcome == "bad":
            raise InputError("--outcome bad: the input this command refuses")
        if args.outcome == "bug":
            raise ZeroDivisionError("a bug")
        return {"done": 0, "failed": 1}[args.outcome]
    build = cli.build_parser

    def with_probe():
        parser = build()
        sub = next(a for a in parser._actions if a.dest == "command")
        p = sub.add_parser("probe", help="a command added by a test")
        p.add_argument("--outcome", default="done")
        p.set_defaults(func=cmd_probe)
        return parser
    monkeypatch.setattr(cli, "build_parser", with_probe)
    monkeypatch.delenv("ORNI_AERO_DEBUG", raising=False)
    assert [cli.main(["probe", "--outcome", o]) for o in ("done", "failed", "bad", "bug")] \
        == [0, 1, 2, 3]
    err = capsys.readouterr().err.splitlines()
    assert err == ["orni-aero: error: --outcome bad: the input this command refuses",
                   "orni-aero: internal error (please report it): ZeroDivisionError: a bug"]
