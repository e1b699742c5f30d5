# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Bad input, as a hostile user gives it: every command exits 0, 1 (a failure
result) or 2 (bad input, one line on stderr), never with a traceback, in
bounded time and memory; no output marked ok holds a non-finite or absurd
number. Each case reproduced once is a test here; the hypothesis tests
generate the next ones (configurations, argument lists, sample streams)."""

from __future__ import annotations

import contextlib
import io
import json
import math
import shutil
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from orni_aero.aircraft import evaluate_config, model_from_config
from orni_aero.cli import INTERNAL_ERROR, main
from orni_aero.config import (
    MAX_CONFIG_BYTES,
    SCHEMA,
    Config,
    ConfigError,
    load_config,
)
from orni_aero.onboard.admission import MAX_ONBOARD_STRIP_STEPS, check_onboard
from orni_aero.onboard.estimator import AeroEstimator, Estimate
from orni_aero.replay.driver import COLUMNS, RowStore, replay
from orni_aero.synthetic.tlog import write_tlog
from orni_aero.variants import VARIANTS

pytestmark = pytest.mark.edges


def cli(*argv: str) -> tuple[int, str, str]:
    """``orni-aero ARGV`` in this process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(list(argv))
        except SystemExit as exc:  # argparse's exit
            status = exc.code
    return status, out.getvalue(), err.getvalue()


def assert_refused(status: int, err: str, *fragments: str) -> None:
    """Exit 2 with one line that says why."""
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


@pytest.fixture(scope="module")
def demo_log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "demo.tlog"
    write_tlog(str(path), load_config())
    return path


# --- configuration files ------------------------------------------------------------


def billion_laughs(levels: int = 9, width: int = 9) -> str:
    """The YAML alias bomb: ``width**levels`` values from a few hundred bytes."""
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    previous = "a"
    for name in "bcdefghijk"[:levels - 1]:
        lines.append(f"{name}: &{name} [" + ",".join([f"*{previous}"] * width) + "]")
        previous = name
    return "\n".join(lines) + f"\nwing: {{span_m: *{previous}}}\n"


@pytest.mark.parametrize(("content", "fragment"), [
    (b"\xff\xfe\x00binary", "not UTF-8 text"),
    (billion_laughs().encode(), "more than 100000 values once its aliases are expanded"),
    (b"a: &a [*a]\n", "a recursive alias"),
    (b"wing: " + b"[" * 40 + b"]" * 40 + b"\n", "nested deeper than 32 levels"),
    (b"x" * (MAX_CONFIG_BYTES + 1), "larger than 1024 KiB"),
    (b"aero_node:\n  ros__parameters: [1, 2]\n", "ros__parameters must be a mapping"),
    (b"aero_node:\n  ros__parameters:\n    1: 2\n", "parameter names are text, got 1"),
    (b"wing: {span_m: [1, [2\n", "not valid YAML"),
])
def test_a_bad_config_file_is_one_line_of_reason(tmp_path, content, fragment):
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    status, _, err = cli("evaluate", "-c", str(path), "--node", "aero_node")
    assert_refused(status, err, str(path), fragment)
    assert len(err) < 500  # an excerpt at most, never the value


def test_an_empty_ros_parameters_section_is_no_parameters(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("aero_node:\n  ros__parameters:\n")
    status, out, err = cli("evaluate", "-c", str(path), "--node", "aero_node", "--json")
    assert status == 0, err
    assert '"lift_n"' in out


def test_a_huge_bad_value_is_quoted_as_an_excerpt():
    with pytest.raises(ConfigError) as info:
        load_config(overrides=["wing.chord_table_m=[" + ", ".join(["-1"] * 5000) + "]"])
    assert len(str(info.value)) < 400 and "..." in str(info.value)


# --- values the schema accepted once ------------------------------------------------


@pytest.mark.parametrize("override", [
    "wing.span_m=1e308", "kinematics.frequency_hz=1e300", "kinematics.airspeed_m_s=1e-300",
    "wing.n_strips=1e12", "optimizer.multistart=1e9", "model.n_time_steps=1e9",
    "optimizer.max_iterations=1e308", "wing.root_chord_m=1e308", "kinematics.frequency_hz=1e-300",
    "diagnostics.rate_hz=1e-300", "diagnostics.mean_rate_hz=1e308",
    "mavlink.replay_rate=1e-300", "mavlink.flap_source=servo:\u00b2", "air.density_kg_m3=1e-300",
    "optimizer.seed=1e300", "inputs.frame_id=" + "x" * 300,
])
def test_what_once_crashed_or_ran_away_is_refused_naming_the_key(override):
    status, _, err = cli("evaluate", "--set", override)
    assert_refused(status, err, override.partition("=")[0])


def test_every_numeric_key_has_a_finite_range():
    for section, keys in SCHEMA.items():
        for leaf, key in keys.items():
            if key.kind in (int, float) or (key.kind is list and key.choices is None
                                            and key.kind_name is None):
                assert key.low is not None and key.high is not None, f"{section}.{leaf}"
                assert math.isfinite(key.low) and math.isfinite(key.high)


def test_the_reynolds_number_of_the_smallest_strip_is_checked():
    # Each value within its own range; together, a strip below Re = 100.
    overrides = ["kinematics.airspeed_m_s=0.1", "wing.root_chord_m=0.01", "wing.n_strips=500"]
    with pytest.raises(ConfigError, match="smallest strip's Reynolds number"):
        model_from_config(load_config(overrides=overrides))
    model_from_config(load_config(overrides=overrides[1:]))  # at 7 m/s it is fine
    # The CLI says so with its exit code 2 of a bad configuration.
    run = subprocess.run([sys.executable, "-m", "orni_aero", "evaluate"]
                         + [f"--set={o}" for o in overrides], capture_output=True, text=True)
    assert run.returncode == 2 and "smallest strip's Reynolds number" in run.stderr


def test_a_wing_tip_flapping_near_the_speed_of_sound_is_refused():
    # 10 m span, 34 Hz, 90 deg: each within range, the tip at 1700 m/s.
    overrides = ["wing.span_m=10", "kinematics.frequency_hz=34",
                 "kinematics.flap_amplitude_deg=89", "kinematics.twist_rate_deg_per_m=0"]
    with pytest.raises(ConfigError, match="wing tip's flapping speed at most 100 m/s"):
        load_config(overrides=overrides)
    load_config(overrides=overrides[1:])  # on the paper's 0.4 m wing: 66 m/s


def test_the_largest_configuration_evaluates_in_bounded_memory():
    cfg = load_config(overrides=["wing.n_strips=500", "model.n_time_steps=2000"])
    tracemalloc.start()
    try:
        result = evaluate_config(cfg)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert math.isfinite(result.lift)
    assert peak < 300e6


def test_check_onboard_refuses_what_the_estimator_cannot_keep_up_with():
    check_onboard(load_config())
    with pytest.raises(ConfigError, match=f"expected at most {MAX_ONBOARD_STRIP_STEPS}"):
        check_onboard(load_config(overrides=["wing.n_strips=500", "model.n_time_steps=2000"]))


# --- command-line arguments -----------------------------------------------------------


@pytest.mark.parametrize(("argv", "fragment"), [
    (("sweep", "kinematics.frequency_hz", "1", "5", "3", "--plot", "/nonexistent/x.png"),
     "folder /nonexistent does not exist"),
    (("sweep", "kinematics.frequency_hz", "1", "5", "3", "--plot", "{tmp}/x.unknown"),
     "expected a file name ending in .png"),
    (("sweep", "kinematics.frequency_hz", "1", "5", "3", "--plot", "{tmp}/folder.png"),
     "is a folder"),
    (("sweep", "kinematics.frequency_hz", "1", "5", "3", "--csv", "{tmp}"), "is a folder"),
    (("make-log", "{tmp}/x.tlog", "--rate", "0"), "--rate: got '0'"),
    (("make-log", "{tmp}/x.tlog", "--rate", "-5"), "--rate: got '-5'"),
    (("make-log", "{tmp}/x.tlog", "--rate", "nan"), "--rate: got 'nan'"),
    (("make-log", "{tmp}/x.tlog", "--rate", "inf"), "--rate: got 'inf'"),
    (("make-log", "{tmp}/x.tlog", "--rate", "1e-9"), "--rate: got '1e-9'"),
    (("make-log", "{tmp}/x.tlog", "--seed", "-1"), "--seed: got '-1'"),
    (("make-log", "{tmp}/x.tlog", "--flap-source", "servo:17"), "servo:17"),
    (("figures", "--points", "-1", "--out", "{tmp}"), "--points: got '-1'"),
    (("demo", "--rate", "0"), "--rate: got '0'"),
    (("demo", "--rate", "-1"), "--rate: got '-1'"),
    (("demo", "--out", "/proc/x"), "--out /proc/x: cannot write there"),
    (("sweep", "kinematics.frequency_hz", "1", "5", "-3"), "N: got '-3'"),
    (("sweep", "wing.n_strips", "1", "1e308", "3"), "wing.n_strips: got 1e+308"),
    (("sweep", "wing.n_strips", "1", "nan", "3"), "wing.n_strips: got nan"),
    (("power-curve", "--to", "1e308"), "--to: got '1e308'"),
    (("power-curve", "--points", "100000"), "--points: got '100000'"),
    (("replay", "{tmp}/missing.tlog"), "no such log file"),
    (("replay", "{log}", "--plot", "{tmp}/x.txt"), "expected a file name ending in .png"),
    (("replay", "{log}", "--bag", "{tmp}/x.db3"), "ending in .mcap"),
    (("evaluate", "--timeseries", "/nonexistent/t.csv"), "folder /nonexistent"),
])
def test_bad_arguments_are_one_line_of_reason(tmp_path, demo_log, argv, fragment):
    (tmp_path / "folder.png").mkdir()
    argv = [a.format(tmp=tmp_path, log=demo_log) for a in argv]
    status, _, err = cli(*argv)
    assert_refused(status, err, fragment)


def test_a_failure_is_the_problems_not_the_settings():
    """No start and many iterations: SLSQP runs, and a failure says what
    failed and how SLSQP ended."""
    status, out, err = cli("optimize", "--set", "optimizer.multistart=0", "--set",
                           "optimizer.max_iterations=10000", "--set",
                           "optimizer.min_lift_to_weight=50")
    assert status == 1, err
    assert "lift >= 50 x weight fails" in out and "SLSQP:" in out
    assert " 0 SLSQP iterations" not in out
    status, out, err = cli("optimize", "--set", "optimizer.multistart=0", "--set",
                           "optimizer.max_iterations=10000")
    assert status == 0 and "optimum" in out, err


# --- replay at scale ---------------------------------------------------------------------


def test_the_row_store_keeps_at_most_its_limit_evenly_spaced():
    rows = {c: [] for c in COLUMNS}
    store = RowStore(rows, limit=100)
    for i in range(2000):
        store.add((float(i),) + ("ok",) + (0.0,) * (len(COLUMNS) - 2))
    times = rows["time_s"]
    assert len(times) < 100 and times[0] == 0.0
    assert len(set(np.diff(times))) == 1  # one stride: evenly spaced
    assert times[-1] >= 2000 - 2 * np.diff(times)[0]  # to the end


def peak_memory_of_replay(*argv: str) -> int:
    """The peak resident memory [kB] of ``orni-aero replay ARGV``, in a
    process of its own."""
    code = ("import resource, sys\n"
            "from orni_aero.cli import main\n"
            "status = main(sys.argv[1:])\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n"
            "sys.exit(status)\n")
    proc = subprocess.run([sys.executable, "-c", code, "replay", *argv], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return int(proc.stderr.strip().splitlines()[-1])


def test_replay_memory_is_bounded_by_what_is_kept_not_by_the_log(tmp_path, demo_log):
    """Eight flights in one log take the memory of one: rows stream to the
    CSV, every one of them (a plot keeps at most REPLAY_PLOT_ROWS of them:
    the row store's test)."""
    eight = tmp_path / "eight.tlog"
    eight.write_bytes(demo_log.read_bytes() * 8)
    peaks = [peak_memory_of_replay(str(path), "--json", "--csv",
                                   str(tmp_path / f"{path.stem}.csv"))
             for path in (demo_log, eight)]
    with open(tmp_path / "eight.csv") as f:
        assert sum(1 for _ in f) == 1 + 8 * 2000
    assert peaks[1] < 1.15 * peaks[0], peaks


def test_concatenated_logs_are_summed_per_piece(tmp_path, demo_log):
    three = tmp_path / "three.tlog"
    three.write_bytes(demo_log.read_bytes() * 3)
    single = replay(str(demo_log), load_config(), keep_rows=0).summary
    summary = replay(str(three), load_config(), keep_rows=0).summary
    assert summary["time_reversals"] == 2
    assert summary["duration_s"] == pytest.approx(3 * single["duration_s"], rel=1e-6)
    # Each piece is flown afresh, as the first: three times its estimates.
    assert summary["flap_samples"] == 3 * single["flap_samples"]
    assert summary["estimates"] == 3 * single["estimates"]


def test_the_cli_replay_streams_its_csv(tmp_path, demo_log):
    status, out, err = cli("replay", str(demo_log), "--csv", str(tmp_path / "r.csv"))
    assert status == 0, err
    assert "mean lift" in out
    with open(tmp_path / "r.csv") as f:
        assert sum(1 for _ in f) == 2001


# --- property-based: configurations ------------------------------------------------------

NAMES = [f"{s}.{k}" for s, keys in SCHEMA.items() for k in keys]
AWKWARD_NUMBERS = [0, -0.0, 1e-300, 5e-324, 1e308, -1e308, 2**63, -(2**63), 1e-9, 1e9, 0.5,
                   math.nan, math.inf, -math.inf]
SCALARS = st.one_of(
    st.none(), st.booleans(), st.sampled_from(AWKWARD_NUMBERS),
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-(10**30), 10**30),
    st.text(max_size=12), st.sampled_from(["servo:\u00b2", "1e-6", ".inf", "\x00", "seed"]))
ANYTHING = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=5), max_leaves=12)


@st.composite
def value_for(draw, name: str):
    """Any value, or one within (or at the edge of) the key's range."""
    section, _, leaf = name.partition(".")
    key = SCHEMA[section][leaf]
    if key.kind in (int, float) and draw(st.booleans()):
        low, high = key.low, key.high
        value = draw(st.one_of(st.floats(low, high), st.sampled_from([low, high])))
        return round(value) if key.kind is int else value
    return draw(ANYTHING)


@st.composite
def configurations(draw):
    names = draw(st.lists(st.sampled_from(NAMES), min_size=1, max_size=6, unique=True))
    return {name: draw(value_for(name)) for name in names}


@settings(max_examples=120, deadline=None, suppress_health_check=list(HealthCheck))
@given(configurations())
def test_any_configuration_is_refused_or_evaluates_to_finite_numbers(updates):
    try:
        cfg = Config().with_values(updates)
        model_from_config(cfg)  # the rules that need the built wing (its Reynolds number)
    except ConfigError as exc:
        assert len(str(exc)) < 1000
        event("refused: " + str(exc).partition(":")[0])
        return
    event("evaluated")
    # No overflow or 0/0 hidden in a valid configuration (underflow to a
    # denormal or zero is harmless).
    with np.errstate(all="raise", under="ignore"):
        result = evaluate_config(cfg)
    # Finite, and short of absurd: no aircraft the schema admits (10 m span,
    # 100 m/s, 50 Hz) comes near a gigawatt or a meganewton.
    for value in (result.lift, result.thrust):
        assert math.isfinite(value) and abs(value) < 1e6
    for value in (result.power_mech, result.power_aero):
        assert math.isfinite(value) and abs(value) < 1e9


#: The sections of the model, with the choices that select its code paths.
MODEL_SECTIONS = ("wing", "airfoil", "mass", "kinematics", "air", "power", "model", "body")


@st.composite
def valid_configurations(draw):
    """Every numeric key of the model's sections within its range (often at an
    edge), with any planform and variant: the combinations of valid values."""
    updates = {}
    for section in MODEL_SECTIONS:
        for leaf, key in SCHEMA[section].items():
            if key.kind in (int, float) and draw(st.booleans()):
                high = min(key.high, 60) if key.kind is int else key.high
                # The edges themselves, or the nearest doubles inside open ones.
                low = math.nextafter(key.low, high) if key.low_open else key.low
                high = math.nextafter(high, low) if key.high_open else high
                value = draw(st.one_of(st.floats(low, high), st.sampled_from([low, high])))
                updates[f"{section}.{leaf}"] = round(value) if key.kind is int else value
    updates["wing.planform"] = draw(st.sampled_from(["semi_elliptical", "rectangular",
                                                     "tapered", "table"]))
    updates["model.variant"] = draw(st.sampled_from(list(VARIANTS)))
    return updates


@settings(max_examples=120, deadline=None, suppress_health_check=list(HealthCheck))
@given(valid_configurations())
def test_valid_values_combined_are_refused_or_evaluate_to_finite_numbers(updates):
    test_any_configuration_is_refused_or_evaluates_to_finite_numbers.hypothesis.inner_test(
        updates)


@settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck))
@given(configurations())
def test_any_override_text_through_the_cli_exits_0_or_2(updates):
    argv = ["evaluate", "--json"]
    for name, value in updates.items():
        text = yaml.safe_dump(value, default_flow_style=True).strip()
        text = text.removesuffix("...").strip()
        argv += ["--set", f"{name}={text}"]
    status, out, err = cli(*argv)
    event(f"exit {status}")
    assert status in (0, 2), err
    assert "Traceback" not in err and "internal error" not in err
    if status == 0:
        assert "NaN" not in out and "Infinity" not in out


# --- property-based: command lines ---------------------------------------------------------

COMMANDS = {
    "evaluate": (["--json"], ["--timeseries", "{tmp}/t.csv"]),
    "sweep": (["kinematics.frequency_hz", "1", "5", "3"], ["--csv", "{tmp}/s.csv"]),
    "replay": (["{log}", "--json"], ["--csv", "{tmp}/r.csv"]),
    "make-log": (["{tmp}/m.tlog"], []),
}
OPTION_VALUES = st.sampled_from(["0", "-1", "3", "nan", "inf", "1e308", "-1e-300", "2.5", "",
                                 "servo:17", "servo:3", "x", "\u00b2", "{tmp}", "/proc/x",
                                 "{tmp}/a.png", "{tmp}/a.foo", "kinematics.airspeed_m_s",
                                 "wing.n_strips", "--json"])
OPTIONS = {"evaluate": ["--set", "--timeseries", "-c"],
           "sweep": ["--plot", "--csv", "--set"],
           "replay": ["--flap-source", "--csv", "--plot", "--topic", "--bag"],
           "make-log": ["--rate", "--seed", "--flap-source"]}


@st.composite
def command_lines(draw):
    command = draw(st.sampled_from(sorted(COMMANDS)))
    positional, _ = COMMANDS[command]
    argv = [command, *positional]
    if command == "sweep":  # the positional arguments themselves, now and then
        argv[1:5] = [draw(st.one_of(st.just(a), OPTION_VALUES)) for a in argv[1:5]]
    for _ in range(draw(st.integers(0, 3))):
        argv += [draw(st.sampled_from(OPTIONS[command])), draw(OPTION_VALUES)]
    return argv


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(command_lines())
def test_any_command_line_exits_0_1_or_2_with_no_traceback(tmp_path_factory, demo_log,
                                                           argv):
    tmp = tmp_path_factory.mktemp("cli")
    argv = [a.format(tmp=tmp, log=demo_log) for a in argv]
    with contextlib.chdir(tmp):  # a relative output file lands in tmp, not here
        status, out, err = cli(*argv)
    event(f"exit {status}")
    assert status in (0, 1, 2) and status != INTERNAL_ERROR, (argv, err)
    assert "Traceback" not in err, (argv, err)
    if status == 2:
        assert err.strip(), argv
    shutil.rmtree(tmp, ignore_errors=True)


# --- property-based: sample streams ----------------------------------------------------------

KINDS = ("flap", "airspeed", "pitch", "climb", "accel", "pressure", "temperature")
SAMPLE_VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                          st.sampled_from([0.0, -0.0, 1e308, -1e308, 1e-300, 0.5, 7.0]))


@st.composite
def sample_streams(draw):
    """A flapping stream with hostile samples mixed in: bad values, stamps
    that repeat, go back or jump far."""
    events, t = [], 100.0
    for i in range(draw(st.integers(200, 1500))):
        hostile_stamp = draw(st.integers(0, 299)) == 0
        t += draw(st.sampled_from([0.0, -0.5, 3.0, 1e-9, 1e6])) if hostile_stamp else 0.002
        if draw(st.integers(0, 19)) == 0:
            events.append((t, draw(st.sampled_from(KINDS)), draw(SAMPLE_VALUES)))
        else:
            events.append((t, "flap", 0.5 * math.sin(2 * math.pi * 4 * t)))
            if i % 10 == 0:
                events.append((t, "airspeed", 7.0))
    return events


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(sample_streams())
def test_any_sample_stream_gives_finite_estimates_or_reasons(events):
    estimator = AeroEstimator(load_config())
    weight = 0.040 * 9.80665
    estimates = 0
    for t, kind, value in events:
        if kind == "flap":
            result = estimator.flap_sample(t, value)
            if isinstance(result, Estimate):
                forces = (result.instant_forces.lift, result.instant_forces.thrust,
                          result.mean_forces.lift,
                          result.mean_forces.thrust, result.instant.power_mech)
                assert all(math.isfinite(f) and abs(f) < 1e4 * weight for f in forces)
                estimates += 1
            else:
                assert result.reasons
        elif kind == "airspeed":
            estimator.airspeed_sample(t, value)
        elif kind == "pitch":
            estimator.pitch_sample(t, value)
        elif kind == "climb":
            estimator.velocity_sample(t, value)
        elif kind == "accel":
            estimator.accel_sample(t, value, 0.0, 9.8)
        elif kind == "pressure":
            estimator.air_data_sample(t, pressure_pa=value)
        else:
            estimator.air_data_sample(t, temperature_c=value)
    event("estimated" if estimates else "no estimate")


def test_a_log_under_a_bin_folder_is_read_never_executed(tmp_path, demo_log):
    """pymavlink's mavlink_connection runs any existing file whose path holds
    /bin/ as a program; a log is opened by its reader instead."""
    folder = tmp_path / "bin"
    folder.mkdir()
    marker = tmp_path / "executed"
    evil = folder / "flight.tlog"
    evil.write_text(f"#!/bin/sh\ntouch {marker}\n")
    evil.chmod(0o755)
    status, _, err = cli("replay", str(evil), "--json")
    assert_refused(status, err, "no flap samples")
    assert not marker.exists()
    good = folder / "demo.tlog"
    good.write_bytes(demo_log.read_bytes())
    status, out, err = cli("replay", str(good), "--json")
    assert status == 0, err
    expected = replay(str(demo_log), load_config(), keep_rows=0).summary["estimates"]
    assert json.loads(out)["estimates"] == expected > 1000


def test_a_file_of_unknown_type_is_an_error_naming_the_accepted_ones(tmp_path, demo_log):
    other = tmp_path / "flight.px4log"
    other.write_bytes(demo_log.read_bytes())
    status, _, err = cli("replay", str(other), "--json")
    assert_refused(status, err, "not a log type known here", ".tlog", ".bin", ".ulg", ".mcap")
