# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""`orni-aero inspect LOG`: what a log holds for estimation, and the replay
command line it suggests, checked by running that command."""

import json
import shlex
from pathlib import Path

import pytest
from common import run_cli

from orni_aero.config import load_config
from orni_aero.synthetic.flight import Segment
from orni_aero.synthetic.tlog import write_tlog

STEADY = [Segment(6.0, (4.0, 4.0), (7.0, 7.0), body_pitch_deg=4.0)]
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "mavlink"


def inspected(path) -> dict:
    proc = run_cli("inspect", path, "--json")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_inspect_finds_the_flapping_channel_and_its_command_replays(tmp_path):
    log = tmp_path / "flight.tlog"
    write_tlog(str(log), load_config(), STEADY, flap_source="servo:3", flap_rate_hz=200.0)
    report = inspected(log)
    best = report["flap_sources"][0]
    assert best["flap_source"] == "servo:3" and best["trackable"]
    assert best["rate_hz"] == pytest.approx(200.0, rel=0.1)
    assert best["dominant_frequency_hz"] == pytest.approx(4.0, abs=0.2)
    assert best["amplitude_deg"] == pytest.approx(30.0, rel=0.1)
    assert set(report["inputs"]) == {"airspeed", "attitude", "climb rate", "accelerometer",
                                     "air data"}
    assert report["inputs"]["airspeed"]["VFR_HUD"]["rate_hz"] == pytest.approx(10.0, rel=0.1)
    assert report["estimable"] and "--flap-source servo:3" in report["suggested_command"]
    command = shlex.split(report["suggested_command"])[1:]  # after "orni-aero"
    proc = run_cli(*command, "--json")
    assert proc.returncode == 0 and json.loads(proc.stdout)["estimates"] > 800
    text = run_cli("inspect", log)
    assert text.returncode == 0 and "suggested: orni-aero replay" in text.stdout


def test_inspect_says_why_a_log_cannot_be_estimated(tmp_path):
    slow = tmp_path / "slow.tlog"
    write_tlog(str(slow), load_config(), STEADY, flap_rate_hz=10.0)
    report = inspected(slow)
    assert not report["estimable"]
    [servo] = [c for c in report["flap_sources"] if c["flap_source"] == "servo:1"]
    assert not servo["trackable"] and any("samples a second" in r for r in servo["why_not"])
    assert "8 or more samples a flap cycle" in report["why_not"][0]


def test_inspect_finds_a_px4_actuator_instance_and_a_bags_joint(tmp_path):
    from ulog_writer import ulog_of_tlog
    log = tmp_path / "flight.tlog"
    write_tlog(str(log), load_config(), STEADY, flap_rate_hz=200.0)
    ulg = tmp_path / "flight.ulg"
    ulog_of_tlog(str(log), str(ulg), multi_ids={"actuator_outputs": 1})
    report = inspected(ulg)
    assert report["kind"] == "PX4 ULog" and report["estimable"]
    assert "--set mavlink.actuator_instance=1" in report["suggested_command"]
    bag = tmp_path / "flight.mcap"
    assert run_cli("replay", log, "--bag", bag).returncode == 0
    report = inspected(bag)
    assert report["flap_sources"][0]["flap_source"] == "joint flap" and report["estimable"]


@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared/data/mavlink is not here")
@pytest.mark.parametrize("name", ["uavlogviewer_vtol_sitl.tlog", "pymavlink_test_arduplane.BIN"])
def test_inspect_reads_foreign_logs_and_their_parameters(name):
    """Logs of aircraft that do not flap: nothing to track, said so; the
    autopilot's output functions found."""
    report = inspected(SHARED / name)
    assert not report["estimable"]
    assert not any(c["trackable"] for c in report["flap_sources"])
    if name.endswith(".tlog"):
        assert any(k.startswith("SERVO") and k.endswith("_FUNCTION") for k in report["parameters"])


def test_inspect_finds_an_rpm_flap_source(tmp_path):
    """A crank driven by a motor whose rpm is logged (rpm:1): its flap
    frequency is the rpm over 60 and the gear ratio."""
    log = tmp_path / "crank.tlog"
    write_tlog(str(log), load_config(), STEADY, flap_source="rpm:1", flap_rate_hz=100.0)
    report = inspected(log)
    [crank] = [c for c in report["flap_sources"] if c["flap_source"] == "rpm:1"]
    assert crank["trackable"] and crank["dominant_frequency_hz"] == pytest.approx(4.0, abs=0.2)
    assert report["suggested_command"].endswith("--flap-source rpm:1")
