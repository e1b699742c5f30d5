# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Planforms and the configuration schema."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from orni_aero.aero.wing import make_wing
from orni_aero.config import SCHEMA, Config, ConfigError, load_config, parse_override

ROOT = Path(__file__).resolve().parents[1]


def test_paper_wing_area_and_aspect_ratio():
    wing = make_wing(0.4, 0.08, "semi_elliptical", 20)
    assert wing.area == pytest.approx(0.02513, abs=5e-6)
    assert wing.aspect_ratio == pytest.approx(6.37, abs=5e-3)
    assert round(wing.aspect_ratio, 1) == 6.4  # Table 1


@pytest.mark.parametrize("planform, kwargs, area", [
    ("semi_elliptical", {}, np.pi / 4 * 0.4 * 0.08),
    ("rectangular", {}, 0.4 * 0.08),
    ("tapered", {"taper_ratio": 0.25}, 0.4 * 0.08 * 1.25 / 2),
    ("table", {"chord_table": [0.08, 0.06, 0.02]}, 0.4 * (0.07 + 0.04) / 2),
])
def test_planform_area_and_strip_sum(planform, kwargs, area):
    wing = make_wing(0.4, 0.08, planform, 2000, **kwargs)
    assert wing.area == pytest.approx(area, rel=1e-12)
    assert wing.aspect_ratio == pytest.approx(0.4**2 / area, rel=1e-12)
    # Midpoint strips integrate the chord to the exact area as N grows.
    assert 2 * np.sum(wing.chord) * wing.width == pytest.approx(area, rel=1e-5)
    assert np.all(wing.chord > 0)


def test_shipped_params_file_holds_the_schema_defaults():
    cfg = load_config(ROOT / "config" / "ornithopter.yaml")
    assert cfg.flat() == Config().flat()
    raw = yaml.safe_load((ROOT / "config" / "ornithopter.yaml").read_text())
    params = raw["/**"]["ros__parameters"]

    def names(leaves, prefix=""):  # nested keys (mavlink.signing.*) as rcl names them
        return {n for k, v in leaves.items()
                for n in (names(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k})}
    assert {s: names(v) for s, v in params.items()} == {s: set(v) for s, v in SCHEMA.items()}


def test_plain_yaml_and_overrides(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("wing: {span_m: 0.6, planform: rectangular}\nmodel: {variant: delaurier1993}\n")
    cfg = load_config(path, ["kinematics.frequency_hz=5", "wing.n_strips=12"])
    assert cfg.wing.span_m == 0.6 and cfg.wing.planform == "rectangular"
    assert cfg.model.variant == "delaurier1993"
    assert cfg.kinematics.frequency_hz == 5.0 and isinstance(cfg.kinematics.frequency_hz, float)
    assert cfg.wing.n_strips == 12 and cfg.get("wing.n_strips") == 12
    assert parse_override("wing.chord_table_m=[0.1, 0.05]") == ("wing.chord_table_m", [0.1, 0.05])


@pytest.mark.parametrize("override, message", [
    ("wing.span_m=0", "wing.span_m: got 0, expected a finite number in [0.01, 10]"),
    ("wing.root_chord_m=-0.1", "wing.root_chord_m"),
    ("wing.n_strips=0", "wing.n_strips: got 0, expected an integer in [1, 500]"),
    ("wing.n_strips=2.5", "wing.n_strips"),
    ("wing.planform=delta", "one of semi_elliptical, rectangular, tapered, table"),
    ("model.n_time_steps=7", "model.n_time_steps: got 7, expected an integer in [8, 2000]"),
    ("model.variant=kim2011", "model.variant: got 'kim2011', expected one of seed, delaurier1993"),
    ("kinematics.airspeed_m_s=0", "kinematics.airspeed_m_s"),
    ("kinematics.frequency_hz=-1", "kinematics.frequency_hz"),
    ("kinematics.frequency_hz=.nan", "kinematics.frequency_hz"),
    ("kinematics.frequency_hz=fast", "kinematics.frequency_hz: got 'fast'"),
    ("airfoil.eta_s=1.2", "airfoil.eta_s: got 1.2, expected a finite number in [0, 1]"),
    ("airfoil.alpha_stall_max_deg=90", "airfoil.alpha_stall_max_deg"),
    ("airfoil.alpha_stall_min_deg=-95", "airfoil.alpha_stall_min_deg"),
    ("airfoil.alpha_stall_min_deg=13", "less than airfoil.alpha_stall_max_deg"),
    ("power.alpha_e=-0.1", "power.alpha_e"),
    ("power.beta_e=2", "power.beta_e"),
    ("wing.spam=1", "wing.spam: unknown key; wing has span_m"),
    ("wings.span_m=1", "wings.span_m: unknown section"),
    ("wing.chord_table_m=[0.1, -0.1]", "wing.chord_table_m"),
    ("airfoil.skin_friction=3", "airfoil.skin_friction: got 3, expected true or false"),
])
def test_bad_values_name_the_key_and_the_range(override, message):
    with pytest.raises(ConfigError) as info:
        load_config(overrides=[override])
    assert message in str(info.value)


def test_unknown_key_in_a_file(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("kinematics: {frequncy_hz: 5}\n")
    with pytest.raises(ConfigError, match="kinematics.frequncy_hz: unknown key"):
        load_config(path)


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("wing: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad)


def test_the_documented_table_is_the_schema():
    from pathlib import Path

    from orni_aero.config import RULES, schema_markdown
    docs = (Path(__file__).resolve().parents[1] / "docs" / "configuration.md").read_text()
    assert schema_markdown() in docs
    # Every cross-key rule is named there, in the order it is checked.
    places = [docs.find(f"`{rule.__name__}`") for rule in RULES]
    assert -1 not in places and places == sorted(places)


def test_the_documented_table_is_regenerated_by_the_config_command(tmp_path):
    """`python -m orni_aero.config PAGE` writes the schema's table in place of
    a stale one, keeping the prose around it."""
    import subprocess
    import sys
    from pathlib import Path

    from orni_aero.config import schema_markdown
    page = (Path(__file__).resolve().parents[1] / "docs" / "configuration.md").read_text()
    table = schema_markdown()
    stale = tmp_path / "configuration.md"
    rows = table.splitlines()
    stale.write_text(page.replace(table, "\n".join(rows[:5] + rows[6:]) + "\n"))
    assert table not in stale.read_text()
    done = subprocess.run([sys.executable, "-m", "orni_aero.config", str(stale)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert stale.read_text() == page
