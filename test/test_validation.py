# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The validation: the measured case read as its source states it, the model
flying the measured stroke and wing, and every case within its tolerance
(a regression of the model fails here)."""

import math
from importlib import resources

import numpy as np
import pytest

from orni_aero.aircraft import kinematics_from_config, model_from_config
from orni_aero.validation import cases, okamoto, yeo2011
from orni_aero.validation import theodorsen as linear
from orni_aero.variants import VARIANTS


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
    assert names == {"exact", "yeo2011", "uvlm", "okamoto"}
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
    for variant in VARIANTS:
        model = yeo2011.modelled(variant)
        metrics = yeo2011.lift_metrics(measured.phase, measured.lift, model.phase, model.lift)
        assert metrics["mean_absolute_error_n"] < yeo2011.UVLM_MEAN_ABSOLUTE_ERROR


def test_validate_writes_its_report(tmp_path):
    from orni_aero.cli import main
    status = main(["validate", "--out", str(tmp_path)])
    assert status == 0
    report = (tmp_path / "validation.md").read_text()
    assert "checks within tolerance" in report and "FAILED" not in report
    assert "okamoto paper seed" in report and "okamoto_cycle.png" in report
    for name in ("yeo2011_lift.png", "yeo2011_stations.png", "uvlm_means.png",
                 "okamoto_cycle.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_third_variant_is_one_record_through_the_model_and_the_validation(tmp_path,
                                                                             monkeypatch):
    """A variant added as a record alone (here DeLaurier's switches under
    another name and colour) is a model.variant the configuration takes,
    the model runs, and the validation checks, tabulates and plots like the
    two: no list of names elsewhere to extend."""
    import dataclasses
    from types import MappingProxyType

    from orni_aero import variants
    from orni_aero.cli import main
    from orni_aero.config import SCHEMA, load_config
    from orni_aero.validation import report
    third = dataclasses.replace(VARIANTS["delaurier1993"], name="third", plot_color="tab:olive")
    records = MappingProxyType(dict(VARIANTS) | {"third": third})
    for module in (variants, cases, report):
        monkeypatch.setattr(module, "VARIANTS", records)
    monkeypatch.setitem(SCHEMA["model"], "variant", dataclasses.replace(
        SCHEMA["model"]["variant"], choices=tuple(records)))
    cfg = load_config(overrides=["model.variant=third"])
    same = load_config(overrides=["model.variant=delaurier1993"])
    assert model_from_config(cfg).cycle(kinematics_from_config(cfg), 32).lift == \
        model_from_config(same).cycle(kinematics_from_config(same), 32).lift
    assert main(["validate", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "validation.md").read_text()
    for case in ("yeo2011 third", "exact garrick third", "okamoto linear third",
                 "okamoto paper third", "okamoto uvlm third", "uvlm flap30_4hz third"):
        assert case in text, case


def test_validate_exits_1_when_a_case_leaves_its_tolerance(tmp_path, monkeypatch):
    from orni_aero.cli import main
    monkeypatch.setattr(cases, "YEO_LIFT_MAE", 0.001)  # tighter than the model is
    assert main(["validate", "--out", str(tmp_path)]) == 1
    assert "**FAILED**" in (tmp_path / "validation.md").read_text()


# --- the paper's own case: Okamoto & Azuma's heaving and feathering plate ----------


def test_garricks_thrust_in_code_is_the_spec_closed_form_for_a_pure_plunge():
    """The spec's exact check 2: for a pure plunge, Garrick's mean C_T =
    pi*(w*h0/U)^2*(F^2 + G^2), and the seed variant's suction law gives
    pi*(w*h0/U)^2*F; the theory's code must give both (any C(k))."""
    for k in (0.1, 0.32, 1.0):
        c_of_k = linear.theodorsen(k)
        motion = linear.HeavePitch(chord=0.2, airspeed=3.0, reduced_frequency=k,
                                   heave=-0.01j, pitch=0.0, pivot=0.25)
        strouhal = motion.omega * 0.01 / 3.0
        _, _, _, garrick = linear.cycle_coefficients(motion, c_of_k, 64)
        _, _, _, seed = linear.cycle_coefficients(motion, c_of_k, 64, "seed")
        assert garrick == pytest.approx(math.pi * strouhal**2 * abs(c_of_k) ** 2, rel=1e-12)
        assert seed == pytest.approx(math.pi * strouhal**2 * c_of_k.real, rel=1e-12)


def test_theodorsens_lift_in_code_is_thin_airfoil_theory_at_low_frequency():
    """As k -> 0, C(k) -> 1 and the lift of a pitched plate is 2*pi*theta on
    q*c, whatever the pivot; a heave rate hdot is an angle hdot/U."""
    for pivot in (0.0, 0.25, 0.5):
        motion = linear.HeavePitch(chord=0.1, airspeed=10.0, reduced_frequency=1e-6,
                                   heave=0.0, pitch=0.01, pivot=pivot)
        lift = linear.lift_amplitude(motion, linear.theodorsen(1e-6))
        # C(k) = 1 - O(k log k): within 1e-4 at k = 1e-6.
        assert lift / (0.5 * 10.0**2 * 0.1) == pytest.approx(2 * math.pi * 0.01, rel=1e-4)


@pytest.mark.parametrize("k", cases.OKAMOTO_LINEAR_FREQUENCIES)
@pytest.mark.parametrize("variant", VARIANTS)
def test_the_paper_case_at_a_tenth_of_its_amplitude_is_theodorsen_and_garrick(variant, k):
    """Heave 0.068 c and feathering 0.67 deg: the model's C_L over the cycle
    and its mean C_T against Theodorsen and Garrick in closed form, within
    the Jones-Scherer approximation's tolerance of the plunging case with the
    exact C(k), and within the amplitude's second-order terms with the
    model's own C'(k)."""
    motion = okamoto.motion(0.1, k)
    cycle = okamoto.section_cycle(okamoto.section_model(variant, friction=False, eta_s=1.0),
                                  motion, 360)
    law = VARIANTS[variant].linear_suction_law
    for c_of_k, lift_tolerance, thrust_tolerance in (
            (linear.theodorsen(k), 0.07, VARIANTS[variant].garrick_tolerance),
            (linear.jones_scherer_2d(k), 0.005, 0.01)):
        _, lift, _, thrust = linear.cycle_coefficients(motion, c_of_k, 360, law)
        rms = np.sqrt(np.mean((cycle.lift_coefficient - lift) ** 2))
        assert rms < lift_tolerance * np.max(np.abs(lift))
        assert cycle.mean_thrust_coefficient == pytest.approx(thrust, rel=thrust_tolerance)


def test_the_paper_case_as_the_paper_ran_it():
    """Re 8e3, h1/c 0.68, k 0.32, psi -93 deg, theta1 6.7 deg: positive mean
    thrust (the paper's claim), friction costs thrust, the C_L fundamental's
    timing near Theodorsen's, and the seed variant's strip stalls on both
    strokes near the largest heave rate (two stretches of the cycle)."""
    from orni_aero.validation.report import stall_bands

    motion = okamoto.motion()
    phase, theory, _, _ = linear.cycle_coefficients(motion, linear.theodorsen(0.32), 360)
    _, theory_phase = cases.fundamental(theory, phase)
    for variant in VARIANTS:
        paper = okamoto.section_cycle(okamoto.section_model(variant), motion, 360)
        inviscid = okamoto.section_cycle(okamoto.section_model(variant, friction=False),
                                         motion, 360)
        assert 0 < paper.mean_thrust_coefficient < inviscid.mean_thrust_coefficient
        _, model_phase = cases.fundamental(paper.lift_coefficient, paper.phase)
        assert abs(model_phase - theory_phase) < cases.OKAMOTO_PHASE_TOLERANCE_DEG
    seed = okamoto.section_cycle(okamoto.section_model("seed"), motion, 360)
    bands = stall_bands(seed.attached, seed.phase)
    # The downstroke's fastest point is wt = 0 (h = h1 sin wt, down positive),
    # the upstroke's wt = pi: each stalled stretch holds one of them.
    assert any(start <= 0.5 <= end for start, end in bands)
    assert any(start == 0.0 for start, _ in bands)
    assert any(end == pytest.approx(1.0) for _, end in bands)


def test_the_stored_okamoto_uvlm_runs_are_converged_and_two_dimensional():
    """The generator's record: two cycles against three within 0.1 % in mean
    C_T, a mesh half as fine within 5 %, a finer one within 2 %; the UVLM's
    mean C_T rises towards the 2-D limit with the aspect ratio."""
    runs = cases.uvlm_reference()["okamoto"]["runs"]
    mean = {name: run["mean_thrust_coefficient"] for name, run in runs.items()}
    assert mean["ar8_two_cycles"] == pytest.approx(mean["ar8"], rel=1e-3)
    assert mean["ar8_coarser_mesh"] == pytest.approx(mean["ar8"], rel=0.05)
    assert mean["ar8_finer_mesh"] == pytest.approx(mean["ar8"], rel=0.02)
    assert 0 < mean["ar8"] < mean["ar16"]
    for run in runs.values():
        assert run["aspect_ratio"] in (8, 16) and run["scale"] == 1.0


def test_validate_exits_1_when_the_model_leaves_the_paper_case(tmp_path, monkeypatch):
    """A regression of Eq. 7 (F' ten per cent high) moves the paper's case
    past its tolerances: validate exits 1 and the report names it."""
    from orni_aero.aero import model as model_module
    from orni_aero.cli import main

    exact = model_module.theodorsen_jones_scherer

    def perturbed(k_squared, c1, c2):
        f_prime, g_prime_over_k = exact(k_squared, c1, c2)
        return 1.1 * f_prime, g_prime_over_k
    monkeypatch.setattr(model_module, "theodorsen_jones_scherer", perturbed)
    assert main(["validate", "--out", str(tmp_path)]) == 1
    failed = [line for line in (tmp_path / "validation.md").read_text().splitlines()
              if "**FAILED**" in line]
    assert any(line.startswith("| okamoto linear") for line in failed)
