# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""PX4 ULog replay: a ULog of the demo flight (written by a small writer of
the documented format, read by pyulog) gives the estimates of the .tlog of
the same flight; and files that are not logs fail well."""

import numpy as np
import pytest
from ulog_writer import ulog_of_tlog

from orni_aero.config import load_config
from orni_aero.replay.driver import replay
from orni_aero.sources.common import SourceError
from orni_aero.synthetic.tlog import write_tlog

pytest.importorskip("pyulog")


def test_a_ulog_of_the_demo_flight_replays_as_its_tlog(tmp_path):
    cfg = load_config()
    tlog, ulg = tmp_path / "demo.tlog", tmp_path / "demo.ulg"
    write_tlog(str(tlog), cfg, flap_rate_hz=100.0, seed=0)
    ulog_of_tlog(str(tlog), str(ulg))
    from_tlog, from_ulog = replay(str(tlog), cfg), replay(str(ulg), cfg)
    a, b = from_tlog.summary, from_ulog.summary
    assert b["flap_samples"] == a["flap_samples"] > 1500
    assert b["estimates"] == pytest.approx(a["estimates"], rel=0.01)
    assert b["duration_s"] == pytest.approx(a["duration_s"], rel=0.01)
    for key in ("lift_n", "thrust_n", "lift_mean_n", "angle_of_attack_deg", "flight_path_deg"):
        x = np.array(from_tlog.rows[key], dtype=float)
        y = np.array(from_ulog.rows[key], dtype=float)
        both = np.isfinite(x) & np.isfinite(y)
        assert both.sum() > 0.95 * np.isfinite(x).sum(), key
        # Within 1 % of the quantity's swing over the flight.
        swing = np.ptp(x[both]) or 1.0
        assert np.percentile(np.abs(x[both] - y[both]), 99) <= 0.01 * swing, key
    assert b["calibration"]["lift_factor"] == pytest.approx(
        a["calibration"]["lift_factor"], rel=0.01)


def test_a_ulog_needs_a_servo_flap_source_and_a_readable_file(tmp_path):
    cfg = load_config()
    bad = tmp_path / "broken.ulg"
    bad.write_bytes(b"not a ulog at all")
    with pytest.raises(SourceError, match="not a readable ULog"):
        replay(str(bad), cfg)
    with pytest.raises(SourceError, match="use servo:N"):
        replay(str(bad), cfg, "named:FLAP")

