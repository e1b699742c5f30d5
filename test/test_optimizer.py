# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The kinematic optimizer, trim, the power curve and sweeps."""

import csv
import itertools
import json

import numpy as np
import pytest
from common import run_cli

from orni_aero.aircraft import body_drag, evaluate_config
from orni_aero.config import load_config
from orni_aero.design.optimizer import KinematicProblem, optimize, power_required
from orni_aero.design.sweep import paper_figure_sweeps, sweep, sweep_values

REDUCED = ["optimizer.free_variables=[frequency_hz, body_pitch_deg]",
           "kinematics.airspeed_m_s=10", "kinematics.twist_rate_deg_per_m=20"]


def grid_best(cfg, n=31):
    """The best feasible objective over an n x n grid of the same bounds,
    evaluated through the model directly (not the optimizer's code path)."""
    opt = cfg.optimizer
    axes = [np.linspace(*opt[f"{name}_bounds"], n) for name in ("frequency_hz",
                                                                  "body_pitch_deg")]
    best, feasible_points = -np.inf, 0
    for f, pitch in itertools.product(*axes):
        point = cfg.with_values({"kinematics.frequency_hz": float(f),
                                 "kinematics.body_pitch_deg": float(pitch)})
        r = evaluate_config(point)
        if r.lift_to_weight >= opt.min_lift_to_weight and 0 < r.efficiency < 1:
            feasible_points += 1
            best = max(best, r.thrust)
    return best, feasible_points


def test_reduced_problem_beats_every_feasible_grid_point():
    cfg = load_config(overrides=REDUCED)
    result = optimize(cfg)
    best, feasible_points = grid_best(cfg)
    assert feasible_points > 50  # the grid really has a feasible region
    assert result.success
    assert result.results["lift_to_weight"] >= 1.0 - 1e-6
    assert 0 < result.results["efficiency"] < 1
    assert result.results["thrust_n"] >= best
    # Fixed variables stay where the configuration put them.
    assert result.kinematics["airspeed_m_s"] == 10.0
    assert result.kinematics["twist_rate_deg_per_m"] == 20.0
    assert result.free_variables == ["frequency_hz", "body_pitch_deg"]


def test_active_bound_reported_when_thrust_grows_to_the_bound():
    """Thrust grows with frequency while the flow stays attached (4.3-4.7 Hz
    at 10 m/s), and a 10 g aircraft has lift to spare:
    the upper frequency bound is active and no constraint is."""
    cfg = load_config(overrides=["optimizer.free_variables=[frequency_hz]",
                                 "optimizer.frequency_hz_bounds=[4.3, 4.7]",
                                 "optimizer.frequency_hz_initial=4.4", "mass.weight_kg=0.010",
                                 "kinematics.airspeed_m_s=10"])
    result = optimize(cfg)
    assert result.success
    assert result.kinematics["frequency_hz"] == pytest.approx(4.7, abs=1e-9)
    assert result.active_bounds == {"frequency_hz": "upper"}
    assert result.active_constraints == []
    assert result.constraints["lift"] > 0.1
    # The thrust really grows to that bound (so "upper" is the right answer).
    low = evaluate_config(cfg.with_values({"kinematics.frequency_hz": 4.6}))
    high = evaluate_config(cfg.with_values({"kinematics.frequency_hz": 4.7}))
    assert high.thrust > low.thrust


def test_trim_point_really_trims():
    cfg = load_config(overrides=["optimizer.objective=min_power"])
    result = optimize(cfg)
    assert result.success, result.message
    trimmed = evaluate_config(cfg.with_values(
        {f"kinematics.{k}": v for k, v in result.kinematics.items()}))
    drag = body_drag(cfg, result.kinematics["airspeed_m_s"])
    # Within the optimizer's active-constraint tolerance, 0.5 % of the weight.
    assert trimmed.lift_to_weight == pytest.approx(1.0, abs=5e-3)
    assert trimmed.thrust == pytest.approx(drag, abs=5e-3 * cfg.mass.weight_kg * 9.80665)
    assert set(result.active_constraints) == {"lift", "thrust"}
    assert trimmed.power_mech == pytest.approx(result.results["power_mech_w"], rel=1e-12)


def test_infeasible_problem_is_a_clear_failure():
    result = optimize(load_config(overrides=["mass.weight_kg=0.4"]))
    assert not result.success
    assert result.message.startswith("no feasible point")
    assert any(word in result.message for word in ("lift", "efficiency", "thrust"))
    assert min(result.constraints.values()) < 0  # the reported point is infeasible


def test_results_are_deterministic():
    cfg = load_config(overrides=REDUCED + ["optimizer.multistart=3", "optimizer.seed=7"])
    a, b = optimize(cfg), optimize(cfg)
    assert a.kinematics == b.kinematics and a.results == b.results


def test_one_model_evaluation_per_design_point():
    problem = KinematicProblem(load_config(overrides=REDUCED))
    z = problem.initial_point()
    problem.objective_value(z)
    problem.constraint_values(z)
    problem.objective_gradient(z)
    problem.constraint_jacobian(z)
    assert problem.evaluations == 1 + len(z)


def test_power_curve_marks_speeds_without_trim():
    cfg = load_config(overrides=["optimizer.multistart=1"])
    trims = power_required(cfg, [3.0, 9.0, 11.0])
    assert not trims[0].success  # no trim at 3 m/s within Table 3's bounds
    assert trims[1].success and trims[2].success
    for trim, speed in zip(trims[1:], (9.0, 11.0), strict=True):
        assert trim.kinematics["airspeed_m_s"] == speed
        assert trim.results["lift_to_weight"] >= 1 - 1e-6
        assert trim.results["thrust_to_drag"] >= 1 - 1e-4
    # Body drag grows as U^2: trimming faster takes more power.
    assert trims[2].results["power_mech_w"] > trims[1].results["power_mech_w"]


def test_thrust_and_power_rise_with_frequency_while_flow_is_attached():
    cfg = load_config(overrides=["kinematics.airspeed_m_s=10"])
    result = sweep(cfg, "kinematics.frequency_hz", np.linspace(1.0, 8.0, 30))
    attached = result.columns["stall_fraction"] == 0
    assert np.count_nonzero(attached) >= 10
    thrust = result.columns["thrust_n"][attached]
    assert np.all(np.diff(thrust) > 0)
    assert np.all(np.diff(result.columns["power_coefficient"][attached]) > 0)


def test_sweep_matches_evaluate_and_validates_each_value():
    cfg = load_config()
    result = sweep(cfg, "wing.span_m", np.array([0.3, 0.5]))
    for i, span in enumerate((0.3, 0.5)):
        expected = evaluate_config(cfg.with_values({"wing.span_m": span}))
        assert result.columns["lift_n"][i] == pytest.approx(expected.lift, rel=1e-12)
    assert list(sweep_values("wing.n_strips", 4, 6.4, 7)) == [4, 5, 6]
    from orni_aero.config import ConfigError
    with pytest.raises(ConfigError, match="kinematics.airspeed_m_s"):
        sweep(cfg, "kinematics.airspeed_m_s", np.array([-1.0, 5.0]))
    with pytest.raises(ConfigError, match="not a numeric key"):
        sweep_values("model.variant", 0, 1, 3)


def test_paper_figure_sweeps_span_the_bounds():
    sweeps = paper_figure_sweeps(load_config(), n=5)
    assert [name for name, _, _ in sweeps] == ["fig4_frequency", "fig5_airspeed",
                                                "fig6_twist", "fig7_pitch"]
    _, _, frequency = sweeps[0]
    assert frequency.values[0] == 0.5 and frequency.values[-1] == 10.0


# --- the command line ------------------------------------------------------------


def test_optimize_json_keys():
    proc = run_cli("optimize", "--json", *sum((["--set", o] for o in REDUCED), []))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["success"] is True
    assert set(out["kinematics"]) >= {"frequency_hz", "airspeed_m_s", "flap_amplitude_deg",
                                      "twist_rate_deg_per_m", "body_pitch_deg",
                                      "twist_phase_deg"}
    for key in ("lift_n", "thrust_n", "power_aero_w", "power_mech_w", "efficiency",
                "lift_to_weight", "power_coefficient", "stall_fraction", "message"):
        assert key in out


def test_optimize_infeasible_exits_1_and_bad_input_exits_2():
    proc = run_cli("optimize", "--set", "mass.weight_kg=0.4", "--set", "optimizer.multistart=0")
    assert proc.returncode == 1
    assert "no feasible point" in proc.stdout
    proc = run_cli("optimize", "--set", "optimizer.frequency_hz_bounds=[5, 1]")
    assert proc.returncode == 2 and "lower < upper" in proc.stderr


def test_sweep_csv_and_plot(tmp_path):
    csv_path, png = tmp_path / "s.csv", tmp_path / "s.png"
    proc = run_cli("sweep", "kinematics.frequency_hz", "2", "6", "5", "--csv", str(csv_path),
               "--plot", str(png))
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(csv_path)))
    assert [float(r["kinematics.frequency_hz"]) for r in rows] == [2, 3, 4, 5, 6]
    expected = evaluate_config(load_config(overrides=["kinematics.frequency_hz=3"]))
    assert float(rows[1]["thrust_n"]) == pytest.approx(expected.thrust, rel=1e-8)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert run_cli("sweep", "model.variant", "0", "1", "3").returncode == 2


def test_figures_and_power_curve_files(tmp_path):
    proc = run_cli("figures", "--out", str(tmp_path / "fig"), "--points", "8")
    assert proc.returncode == 0, proc.stderr
    for name in ("fig4_frequency", "fig5_airspeed", "fig6_twist", "fig7_pitch"):
        assert (tmp_path / "fig" / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    csv_path = tmp_path / "pc.csv"
    proc = run_cli("power-curve", "--from", "3", "--to", "9", "--points", "2", "--csv",
               str(csv_path), "--plot", str(tmp_path / "pc.png"),
               "--set", "optimizer.multistart=1")
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(csv_path)))
    assert rows[0]["trimmed"] == "0" and rows[0]["power_mech_w"] == ""
    assert rows[1]["trimmed"] == "1" and float(rows[1]["power_mech_w"]) > 0


CRANK = ["kinematics.flap_harmonics=[[2, 0.2, 90], [3, 0.1, 200]]"]


def test_the_design_tools_honour_the_stroke_harmonics():
    """A sweep point and the optimizer's result are evaluations of the
    configured stroke, harmonics included (which change the numbers)."""
    cfg = load_config(overrides=CRANK)
    result = sweep(cfg, "kinematics.frequency_hz", [3.0, 5.0])
    for i, f in enumerate((3.0, 5.0)):
        point = evaluate_config(cfg.with_values({"kinematics.frequency_hz": f}))
        assert result.columns["thrust_n"][i] == pytest.approx(point.thrust, rel=1e-12)
        sinusoid = evaluate_config(load_config(overrides=[f"kinematics.frequency_hz={f}"]))
        assert abs(point.thrust / sinusoid.thrust - 1) > 0.05
    opt = load_config(overrides=CRANK + ["optimizer.multistart=0", "optimizer.objective=min_power",
                                         "optimizer.free_variables=[frequency_hz, "
                                         "flap_amplitude_deg]"])
    found = optimize(opt)
    at = opt.with_values({f"kinematics.{k}": v for k, v in found.kinematics.items()})
    assert found.results["power_mech_w"] == pytest.approx(evaluate_config(at).power_mech,
                                                          rel=1e-9)
    assert at.kinematics.flap_harmonics == opt.kinematics.flap_harmonics  # kept fixed
