# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""``orni-aero evaluate``: exit codes, JSON keys, the time-series CSV."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from common import run_cli

from orni_aero.aircraft import evaluate_config
from orni_aero.config import load_config

JSON_KEYS = {"lift_n", "thrust_n", "power_aero_w", "power_mech_w", "efficiency",
             "lift_to_weight", "power_coefficient", "stall_fraction"}


def test_evaluate_json_matches_the_python_api():
    proc = run_cli("evaluate", "--json", "--set", "kinematics.frequency_hz=5")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert JSON_KEYS <= set(out)
    expected = evaluate_config(load_config(overrides=["kinematics.frequency_hz=5"]))
    assert out["lift_n"] == pytest.approx(expected.lift, rel=1e-12)
    assert out["thrust_n"] == pytest.approx(expected.thrust, rel=1e-12)
    assert out["lift_to_weight"] == pytest.approx(expected.lift / (0.040 * 9.80665))


def test_evaluate_timeseries_csv(tmp_path):
    path = tmp_path / "cycle.csv"
    proc = run_cli("evaluate", "--timeseries", str(path), "--set", "model.n_time_steps=50")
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
    (["--set", "mavlink.flap_source=servo:17"], "mavlink.flap_source"),
    (["--set", "mavlink.flap_source=servo:\u00b2"], "mavlink.flap_source"),
    (["--set", "power.alpha_e=1.5"], "power.alpha_e"),
])
def test_bad_input_exits_2_with_the_reason(args, fragment):
    proc = run_cli("evaluate", *args)
    assert proc.returncode == 2
    assert fragment in proc.stderr
    assert proc.stdout == ""


def test_human_readable_output():
    proc = run_cli("evaluate")
    assert proc.returncode == 0
    assert "mean thrust" in proc.stdout and "lift / weight" in proc.stdout


def test_a_steady_wing_has_one_row_of_time_series(tmp_path):
    path = tmp_path / "steady.csv"
    proc = run_cli("evaluate", "--timeseries", str(path), "--set", "kinematics.frequency_hz=0")
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(path)))
    expected = evaluate_config(load_config(overrides=["kinematics.frequency_hz=0"]))
    assert len(rows) == 1 and float(rows[0]["lift_n"]) == pytest.approx(expected.lift,
                                                                         rel=1e-8)


PARAMS_FILE = """
/**:
  ros__parameters:
    mass: {weight_kg: 0.05}
    wing.span_m: 0.5
aero_node:
  ros__parameters:
    mass.weight_kg: 0.06
/optimizer_node:
  ros__parameters:
    mass:
      weight_kg: 0.07
other_node:
  ros__parameters:
    wing.span_m: 9.0
"""


@pytest.mark.parametrize("node, weight", [("aero_node", 0.06), ("optimizer_node", 0.07),
                                          ("nobody", 0.05)])
def test_a_params_file_is_merged_as_rcl_merges_it(tmp_path, node, weight):
    """The wildcard section, then the node's own (``name`` or ``/name``);
    another node's section is not read."""
    path = tmp_path / "params.yaml"
    path.write_text(PARAMS_FILE)
    cfg = load_config(path, node=node)
    assert cfg.mass.weight_kg == weight and cfg.wing.span_m == 0.5
    proc = run_cli("evaluate", "--json", "-c", str(path), "--node", node)
    expected = evaluate_config(cfg)
    assert json.loads(proc.stdout)["lift_to_weight"] == pytest.approx(
        expected.lift_to_weight, rel=1e-12)


def test_the_cli_reads_a_params_file_as_the_node_that_does_the_job(tmp_path):
    """replay reads aero_node's sections, the design commands optimizer_node's."""
    path = tmp_path / "params.yaml"
    path.write_text(PARAMS_FILE)
    proc = run_cli("evaluate", "--json", "-c", str(path))
    expected = evaluate_config(load_config(path, node="optimizer_node"))
    assert json.loads(proc.stdout)["lift_to_weight"] == pytest.approx(
        expected.lift_to_weight, rel=1e-12)


@pytest.mark.parametrize("text, fragment", [
    ("/**:\n  ros__parameters: [1, 2]\n", "ros__parameters must be a mapping"),
    ("/**:\n  ros__parameters:\n    1: 2\n", "parameter names are text"),
    ("/**:\n  ros__parameters:\n    wing.spanm: 0.5\n", "wing.spanm: unknown key"),
])
def test_a_malformed_params_file_is_an_error_naming_what(tmp_path, text, fragment):
    path = tmp_path / "params.yaml"
    path.write_text(text)
    proc = run_cli("evaluate", "-c", str(path))
    assert proc.returncode == 2 and fragment in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


def test_demo_says_that_it_takes_no_config_file():
    proc = run_cli("demo", "-c", "/nonexistent/missing.yaml")
    assert proc.returncode == 2 and "-c is not taken" in proc.stderr


def test_the_core_subpackages_import_no_ros():
    """aero, design, onboard and mavlink are the ROS-free core; the CLI too."""
    code = ("import sys; import orni_aero.aero.model, orni_aero.aircraft, "
            "orni_aero.aircraft, orni_aero.design.optimizer, orni_aero.design.sweep, "
            "orni_aero.onboard.estimator, orni_aero.onboard.markers, "
            "orni_aero.onboard.diagnostics, orni_aero.replay.driver, "
            "orni_aero.synthetic.tlog, orni_aero.cli, orni_aero.report; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs')))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
