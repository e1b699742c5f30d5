"""The validation: the measured case read as its source states it, the model
flying the measured stroke and wing, and every case within its tolerance
(a regression of the model fails here)."""

import math
from importlib import resources

import numpy as np
import pytest

from orni_aero.aero.build import kinematics_from_config, model_from_config
from orni_aero.validation import cases, yeo2011


def test_the_measured_lift_is_what_the_source_states():
    """The data's README: a mean of about 0.023 N and an RMS of about 0.072 N."""
    measured = yeo2011.measured()
    assert np.mean(measured.lift) == pytest.approx(0.023, abs=0.001)
    assert np.sqrt(np.mean(measured.lift**2)) == pytest.approx(0.072, abs=0.001)
    assert measured.phase[0] == 0.0 and measured.phase.size == 100


def test_the_model_flies_the_published_stroke():
    cfg = yeo2011.case_config("seed")
    kinematics = kinematics_from_config(cfg)
    t, beta = kinematics.states(64)[:2]
    _, _, _, shift = yeo2011.stroke_harmonics()
    x = 2 * math.pi * yeo2011.FREQUENCY * t - shift  # the paper's phase of model time t
    np.testing.assert_allclose(beta, yeo2011.stroke_angle(x), atol=1e-12)
    # About -18 to +26 deg, as the source says.
    assert math.degrees(beta.min()) == pytest.approx(-18, abs=1)
    assert math.degrees(beta.max()) == pytest.approx(26, abs=1)


def test_the_measured_stroke_is_the_fourier_series():
    """measured_wing_positions.csv against the series fitted to it: within 4
    deg everywhere (3.6 at worst; digitized)."""
    text = resources.files("orni_aero.validation").joinpath(
        "data", "yeo2011", "measured_wing_positions.csv").read_text(encoding="utf-8-sig")
    data = np.array([[float(v) for v in line.split(",")] for line in text.split()])
    series = np.degrees(yeo2011.stroke_angle(2 * math.pi * data[:, 0]))
    assert np.max(np.abs(series - data[:, 1])) < 4.0


def test_the_chord_table_is_the_outline():
    chords = yeo2011.chord_table()
    assert chords[0] == pytest.approx(yeo2011.ROOT_CHORD, abs=1e-4) and chords[-1] == 0.0
    model = model_from_config(yeo2011.case_config("seed"))
    # The ports stand for the whole half-wing: their areas add up to its area.
    port_area = sum(chord * span for ports in yeo2011.PORTS.values()
                    for _, _, chord, span in ports)
    assert model.wing.area / 2 == pytest.approx(port_area, rel=0.05)


def test_the_licence_and_source_travel_with_the_data():
    folder = resources.files("orni_aero.validation").joinpath("data", "yeo2011")
    assert "MIT" in folder.joinpath("LICENSE-PteraSoftware.txt").read_text()
    assert "Yeo" in folder.joinpath("README.md").read_text()


def test_a_check_beyond_its_tolerance_or_not_finite_fails():
    assert cases.Check("c", "q", 0.5, 1.0).passed
    assert not cases.Check("c", "q", -1.5, 1.0).passed
    assert not cases.Check("c", "q", math.nan, 1.0).passed


def test_every_case_is_within_its_tolerance():
    checks, details = cases.run_cases()
    failed = [f"{c.case}: {c.quantity} = {c.value:.4g} (tolerance {c.limit:g})"
              for c in checks if not c.passed]
    assert not failed, failed
    names = {c.case.split()[0] for c in checks}
    assert names == {"exact", "yeo2011", "uvlm"}
    # Both variants, and every stored UVLM case with stall on and off.
    reference = cases.uvlm_reference()
    assert set(reference["cases"]) == set(cases.UVLM_FORCE_SHARE)
    assert len(details["uvlm"]) == 4 * len(reference["cases"])
    assert reference["pterasoftware_version"]


def test_the_stored_uvlm_results_are_converged_in_cycles_and_near_it_in_mesh():
    """What the generator recorded: the 4 Hz flapping's means over two cycles
    and three agree to 0.1 %; half the mesh moves the thrust by under 5 %,
    twice the steady mesh the lift by under 1 %."""
    reference = cases.uvlm_reference()
    stored, convergence = reference["cases"], reference["convergence"]
    flapping = stored["flap30_4hz"]["thrust_n"]
    assert convergence["flap30_4hz_two_cycles"]["thrust_n"] == pytest.approx(flapping,
                                                                             rel=1e-3)
    assert convergence["flap30_4hz_coarse_mesh_two_cycles"]["thrust_n"] == pytest.approx(
        flapping, rel=0.05)
    assert convergence["steady_alpha4_fine_mesh"]["lift_n"] == pytest.approx(
        stored["steady_alpha4"]["lift_n"], rel=0.01)
    # Feathering (+90 deg) takes thrust away, in the UVLM as in the model.
    assert stored["flap30_4hz"]["thrust_n"] > stored["flap30_4hz_twist75"]["thrust_n"] > 0 \
        > stored["flap30_4hz_twist165"]["thrust_n"]


def test_strip_theory_is_within_the_published_uvlm_error_on_the_measured_wing():
    """The headline: on the measured lift, MST's mean absolute error against
    the UVLM's 0.029 N of PteraSoftware's study."""
    measured = yeo2011.measured()
    for variant in ("seed", "delaurier1993"):
        model = yeo2011.modelled(variant)
        metrics = yeo2011.lift_metrics(measured.phase, measured.lift, model.phase, model.lift)
        assert metrics["mean_absolute_error_n"] < yeo2011.UVLM_MEAN_ABSOLUTE_ERROR


def test_validate_writes_its_report(tmp_path):
    from orni_aero.cli import main
    status = main(["validate", "--out", str(tmp_path)])
    assert status == 0
    report = (tmp_path / "validation.md").read_text()
    assert "checks within tolerance" in report and "FAILED" not in report
    for name in ("yeo2011_lift.png", "yeo2011_stations.png", "uvlm_means.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_validate_exits_1_when_a_case_leaves_its_tolerance(tmp_path, monkeypatch):
    from orni_aero.cli import main
    monkeypatch.setattr(cases, "YEO_LIFT_MAE", 0.001)  # tighter than the model is
    assert main(["validate", "--out", str(tmp_path)]) == 1
    assert "**FAILED**" in (tmp_path / "validation.md").read_text()
