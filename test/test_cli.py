"""``orni-aero evaluate``: exit codes, JSON keys, the time-series CSV."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from orni_aero.aero.build import evaluate_config
from orni_aero.config import load_config

JSON_KEYS = {"lift_n", "thrust_n", "power_aero_w", "power_mech_w", "efficiency",
             "lift_to_weight", "power_coefficient", "stall_fraction"}


def run(*args):
    return subprocess.run([sys.executable, "-m", "orni_aero", *args],
                          capture_output=True, text=True, timeout=120)


def test_evaluate_json_matches_the_python_api():
    proc = run("evaluate", "--json", "--set", "kinematics.frequency_hz=5")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert JSON_KEYS <= set(out)
    expected = evaluate_config(load_config(overrides=["kinematics.frequency_hz=5"]))
    assert out["lift_n"] == pytest.approx(expected.lift, rel=1e-12)
    assert out["thrust_n"] == pytest.approx(expected.thrust, rel=1e-12)
    assert out["lift_to_weight"] == pytest.approx(expected.lift / (0.040 * 9.80665))


def test_evaluate_timeseries_csv(tmp_path):
    path = tmp_path / "cycle.csv"
    proc = run("evaluate", "--timeseries", str(path), "--set", "model.n_time_steps=50")
    assert proc.returncode == 0, proc.stderr
    with open(path) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 50
    assert list(rows[0]) == ["time_s", "flap_angle_deg", "lift_n", "thrust_n",
                             "power_aero_w", "power_mech_w", "stall_fraction"]
    t = np.array([float(r["time_s"]) for r in rows])
    np.testing.assert_allclose(np.diff(t), 0.25 / 50, rtol=1e-6)
    beta = np.array([float(r["flap_angle_deg"]) for r in rows])
    np.testing.assert_allclose(beta, 30 * np.sin(2 * np.pi * 4 * t), atol=1e-6)
    mean_lift = np.mean([float(r["lift_n"]) for r in rows])
    expected = evaluate_config(load_config(overrides=["model.n_time_steps=50"]))
    assert mean_lift == pytest.approx(expected.lift, rel=1e-7)


@pytest.mark.parametrize("args, fragment", [
    (["--set", "wing.span_m=-1"], "wing.span_m"),
    (["--set", "model.variant=nope"], "model.variant"),
    (["--set", "nonsense"], "expected section.key=value"),
    (["-c", "/nonexistent/config.yaml"], "cannot read"),
    (["--set", "power.alpha_e=1.5"], "power.alpha_e"),
])
def test_bad_input_exits_2_with_the_reason(args, fragment):
    proc = run("evaluate", *args)
    assert proc.returncode == 2
    assert fragment in proc.stderr
    assert proc.stdout == ""


def test_human_readable_output():
    proc = run("evaluate")
    assert proc.returncode == 0
    assert "mean thrust" in proc.stdout and "lift / weight" in proc.stdout
