# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The checks: of one key's value (by the key's kind: :data:`VALUE_CHECKS`),
and the rules that involve more than one key (:data:`RULES`, small named
functions that errors and docs/configuration.md cite)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from orni_aero import flap_sources
from orni_aero.config.schema import (
    DESIGN_VARIABLES,
    HARMONIC_ORDERS,
    MAX_AIRSPEED,
    MAX_HARMONIC,
    MAX_HARMONIC_TERMS,
    MAX_REDUCED_FREQUENCY,
    MAX_STREAM_RATE,
    MIN_STREAM_RATE,
    SCHEMA,
    STREAM_MESSAGES,
    ConfigError,
    Key,
)


def _yaml11_number(value: Any) -> Any:
    """PyYAML follows YAML 1.1, which reads ``1e-6`` (no dot) as a string; ROS's
    parser and people read it as a number, and so do we."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _wrong(name: str, key: Key, value: Any) -> ConfigError:
    return ConfigError(f"{name}: got {excerpt(value)}, expected {key.allowed()}")


def _check_number(name: str, key: Key, value: Any) -> Any:
    given = value
    value = _yaml11_number(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _wrong(name, key, given)
    # Range first, on the float: an integer key given 1e308 is out of range,
    # not a 309-digit integer.
    if not math.isfinite(value) or not key.in_range(float(value)):
        raise _wrong(name, key, given)
    if key.kind is int:
        if isinstance(value, float):
            if not value.is_integer():
                raise _wrong(name, key, given)
            value = int(value)
        return value
    return float(value)


def _check_list(name: str, key: Key, value: Any) -> list:
    wrong = _wrong(name, key, value)
    if not isinstance(value, (list, tuple)):
        raise wrong
    if key.length is not None and len(value) != key.length:
        raise wrong
    if len(value) > max(key.max_items, len(key.choices or ())):
        raise wrong
    if key.choices is not None:
        if any(item not in key.choices for item in value) or len(set(value)) != len(value):
            raise wrong
        return list(value)
    if key.length is None and len(value) < 2:
        raise wrong
    value = [_yaml11_number(item) for item in value]
    for item in value:
        if isinstance(item, bool) or not isinstance(item, (int, float)) \
                or not math.isfinite(item) or not key.in_range(item):
            raise wrong
    return [float(item) for item in value]


def _check_stream_rates(name: str, key: Key, value: Any) -> list[str]:
    """MESSAGE:RATE_HZ strings, as given (a ROS string array)."""
    wrong = ConfigError(f"{name}: got {excerpt(value)}, expected {key.allowed()}")
    if not isinstance(value, (list, tuple)) or len(value) > len(STREAM_MESSAGES):
        raise wrong
    seen = set()
    for item in value:
        message, _, rate = item.partition(":") if isinstance(item, str) else ("", "", "")
        try:
            hz = float(rate)
        except ValueError:
            raise wrong from None
        if (message not in STREAM_MESSAGES or message in seen or not math.isfinite(hz)
                or not MIN_STREAM_RATE <= hz <= MAX_STREAM_RATE):
            raise wrong
        seen.add(message)
    return list(value)


def stream_rates(value: list[str]) -> dict[str, float]:
    """mavlink.stream_rates, as validated, as {message: rate_hz}."""
    return {item.partition(":")[0]: float(item.partition(":")[2]) for item in value}


def _check_harmonics(name: str, key: Key, value: Any) -> list[float]:
    """[k, h, p_deg] triples, nested or flat; returned flat, as floats (the
    form a ROS double-array parameter has), in order of k."""
    wrong = ConfigError(f"{name}: got {excerpt(value)}, expected {key.allowed()}")
    if value is None:  # null; and rcl reads an empty sequence in a params file as unset
        return []
    if not isinstance(value, (list, tuple)) or len(value) > 3 * MAX_HARMONIC_TERMS:
        raise wrong
    if all(isinstance(item, (list, tuple)) for item in value):
        if any(len(item) != 3 for item in value):
            raise wrong
        flat = [x for item in value for x in item]
    else:
        flat = list(value)
    if len(flat) % 3:
        raise wrong
    flat = [_yaml11_number(x) for x in flat]
    if any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
           for x in flat):
        raise wrong
    if flat == [0, 0, 0]:  # "none" as a ROS parameter can say it (no typed empty array)
        return []
    triples = [tuple(float(x) for x in flat[i:i + 3]) for i in range(0, len(flat), 3)]
    orders = [k for k, _, _ in triples]
    if (any(not k.is_integer() or not HARMONIC_ORDERS[0] <= k <= HARMONIC_ORDERS[1]
            for k in orders) or len(set(orders)) != len(orders)
            or any(abs(h) > MAX_HARMONIC or abs(p) > 360 for _, h, p in triples)):
        raise wrong
    return [x for triple in sorted(triples) for x in triple]


def harmonic_triples(flat: list[float]) -> tuple[tuple[int, float, float], ...]:
    """kinematics.flap_harmonics, as validated (flat), as (k, h_k, p_k_deg)."""
    return tuple((int(flat[i]), flat[i + 1], flat[i + 2]) for i in range(0, len(flat), 3))


def excerpt(value: Any, limit: int = 80) -> str:
    """A value as an error quotes it: its repr, cut short."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _check_choice(name: str, key: Key, value: Any) -> str:
    if not isinstance(value, str) or value not in key.choices:
        raise _wrong(name, key, value)
    return value


def _check_bool(name: str, key: Key, value: Any) -> bool:
    if not isinstance(value, bool):
        raise _wrong(name, key, value)
    return value


def _check_text(name: str, key: Key, value: Any) -> str:
    if (not isinstance(value, str) or not value or len(value) > key.max_chars
            or not value.isprintable()):
        raise _wrong(name, key, value)
    return value


#: The check of a value by its key's kind: a structured kind (Key.kind_name)
#: by its name, else by the type of the default (a key with choices: one of
#: them).
VALUE_CHECKS = {
    "harmonics": _check_harmonics,
    "stream_rates": _check_stream_rates,
    list: _check_list,
    "choices": _check_choice,
    bool: _check_bool,
    str: _check_text,
    int: _check_number,
    float: _check_number,
}


def value_check(key: Key):
    """The function that checks a value of this key."""
    if key.kind_name is not None:
        return VALUE_CHECKS[key.kind_name]
    if key.choices is not None and key.kind is not list:
        return VALUE_CHECKS["choices"]
    return VALUE_CHECKS[key.kind]


def validate_value(name: str, value: Any) -> Any:
    """Check one dotted key and its value; return the value in its schema type."""
    section, _, leaf = name.partition(".")
    if section not in SCHEMA:
        raise ConfigError(f"{name}: unknown section {section!r}; sections are "
                          + ", ".join(SCHEMA))
    keys = SCHEMA[section]
    if leaf not in keys:
        raise ConfigError(f"{name}: unknown key; {section} has " + ", ".join(keys))
    key = keys[leaf]
    return value_check(key)(name, key, value)


def stroke_reach_deg(kinematics: Mapping[str, Any], flap_amplitude_deg: float) -> float:
    """The largest |flap angle| the stroke can reach [deg]: |m| + beta0*(1 +
    sum |h_k|), a bound that the harmonics' phases may not attain."""
    harmonics_sum = sum(abs(h) for h in kinematics["flap_harmonics"][1::3])
    return abs(kinematics["flap_mean_deg"]) + flap_amplitude_deg * (1.0 + harmonics_sum)


# --- the rules that involve more than one key -------------------------------------------
# Each takes the whole configuration (section -> key -> value, each value
# already checked) and raises ConfigError naming the key to change.

Values = Mapping[str, Mapping[str, Any]]


def optimizer_bounds_within_kinematics(values: Values) -> None:
    """Each design variable's bounds within its kinematics key's range,
    lower < upper, and the initial guess within them."""
    opt = values["optimizer"]
    for name in DESIGN_VARIABLES:
        low, high = opt[f"{name}_bounds"]
        kinematics_key = SCHEMA["kinematics"][name]
        for bound in (low, high):
            if not kinematics_key.in_range(bound):
                raise ConfigError(f"optimizer.{name}_bounds: got {[low, high]!r}, expected "
                                  f"bounds within kinematics.{name}'s "
                                  f"{kinematics_key.allowed()}")
        if not low < high:
            raise ConfigError(f"optimizer.{name}_bounds: got {[low, high]!r}, expected "
                              "lower < upper")
        initial = opt[f"{name}_initial"]
        if not low <= initial <= high:
            raise ConfigError(f"optimizer.{name}_initial: got {initial!r}, expected a value "
                              f"within optimizer.{name}_bounds [{low:g}, {high:g}]")


def tip_twist_below_90_deg(values: Values) -> None:
    """The dynamic twist at the tip, |theta0|*b/2, below 90 deg."""
    kinematics = values["kinematics"]
    tip_twist = abs(kinematics["twist_rate_deg_per_m"]) * values["wing"]["span_m"] / 2
    if tip_twist >= 90.0:
        raise ConfigError(
            f"kinematics.twist_rate_deg_per_m: got {kinematics['twist_rate_deg_per_m']!r}, "
            f"expected a dynamic twist at the tip |theta0|*b/2 below 90 deg (it is "
            f"{tip_twist:.0f} deg on this {values['wing']['span_m']:g} m wing)")


def tip_flapping_speed_bounded(values: Values) -> None:
    """The tip's largest flapping speed, beta' * b/2 with |beta'| <=
    beta0*w*(1 + sum k |h_k|), at most MAX_AIRSPEED: an ornithopter's wing
    tip stays far below the speed of sound."""
    kinematics = values["kinematics"]
    harmonics = kinematics["flap_harmonics"]
    rate_bound = 1.0 + sum(abs(k * h) for k, h in zip(harmonics[0::3], harmonics[1::3],
                                                      strict=True))
    tip_speed = (2 * math.pi * kinematics["frequency_hz"] * math.radians(
        kinematics["flap_amplitude_deg"]) * rate_bound * values["wing"]["span_m"] / 2)
    if tip_speed > MAX_AIRSPEED:
        raise ConfigError(
            f"kinematics.frequency_hz: got {kinematics['frequency_hz']!r}, expected the "
            f"wing tip's flapping speed at most {MAX_AIRSPEED:g} m/s (it reaches "
            f"{tip_speed:.0f} m/s with this amplitude and span)")


def reduced_frequency_bounded(values: Values) -> None:
    """The root chord's reduced frequency pi*f*c0/U at most
    MAX_REDUCED_FREQUENCY (Eq. 9's quasi-steady wake)."""
    kinematics = values["kinematics"]
    reduced = (math.pi * kinematics["frequency_hz"] * values["wing"]["root_chord_m"]
               / kinematics["airspeed_m_s"])
    if reduced > MAX_REDUCED_FREQUENCY:
        raise ConfigError(
            f"kinematics.frequency_hz: got {kinematics['frequency_hz']!r}, expected a reduced "
            f"frequency k = pi*f*c0/U of at most {MAX_REDUCED_FREQUENCY:g} (it is "
            f"{reduced:.3g} at U = {kinematics['airspeed_m_s']:g} m/s, c0 = "
            f"{values['wing']['root_chord_m']:g} m): quasi-steady strip theory does not "
            "reach that far")


def stroke_within_90_deg(values: Values) -> None:
    """A stroke with harmonics within +-90 deg (stroke_reach_deg)."""
    kinematics = values["kinematics"]
    reach = stroke_reach_deg(kinematics, kinematics["flap_amplitude_deg"])
    if kinematics["flap_harmonics"] and reach >= 90.0:
        raise ConfigError(
            f"kinematics.flap_harmonics: got {excerpt(kinematics['flap_harmonics'])}, "
            f"expected a stroke within +-90 deg: |flap_mean_deg| + flap_amplitude_deg*(1 + "
            f"sum |h_k|) is {reach:.1f} deg")


def flap_source_of_a_kind(values: Values) -> None:
    """mavlink.flap_source names a kind of orni_aero.flap_sources."""
    parse_flap_source(values["mavlink"]["flap_source"])


def servo_calibration_not_flat(values: Values) -> None:
    """The servo calibration's two PWM values differ."""
    mav = values["mavlink"]
    if mav["servo_pwm_min_us"] == mav["servo_pwm_max_us"]:
        raise ConfigError("mavlink.servo_pwm_max_us: must differ from mavlink.servo_pwm_min_us "
                          f"({mav['servo_pwm_min_us']!r})")


def tracker_frequencies_ordered(values: Values) -> None:
    tracker = values["tracker"]
    if tracker["min_frequency_hz"] >= tracker["max_frequency_hz"]:
        raise ConfigError(f"tracker.min_frequency_hz: got {tracker['min_frequency_hz']!r}, "
                          "expected less than tracker.max_frequency_hz "
                          f"({tracker['max_frequency_hz']!r})")


def input_warnings_before_errors(values: Values) -> None:
    """An input's age warns before it stops estimates."""
    inputs = values["inputs"]
    for name in ("flap", "airspeed"):
        warn, error = inputs[f"{name}_warn_timeout_s"], inputs[f"{name}_error_timeout_s"]
        if warn >= error:
            raise ConfigError(f"inputs.{name}_warn_timeout_s: got {warn!r}, expected less "
                              f"than inputs.{name}_error_timeout_s ({error!r})")


def lift_factor_range_holds_the_model(values: Values) -> None:
    """The calibration's lift factors bracket 1, the model itself (the prior)."""
    low, high = values["calibration"]["lift_factor_range"]
    if not low < 1.0 < high:
        raise ConfigError(f"calibration.lift_factor_range: got {[low, high]!r}, expected "
                          "lower < 1 < upper (the model itself, a lift factor of 1, is the "
                          "prior)")


def stall_angles_ordered(values: Values) -> None:
    airfoil = values["airfoil"]
    if airfoil["alpha_stall_min_deg"] >= airfoil["alpha_stall_max_deg"]:
        raise ConfigError(
            "airfoil.alpha_stall_min_deg: got "
            f"{airfoil['alpha_stall_min_deg']!r}, expected less than "
            f"airfoil.alpha_stall_max_deg ({airfoil['alpha_stall_max_deg']!r})"
        )


def signed_link_has_a_key(values: Values) -> None:
    """Unsigned frames are dropped only where the node has a key to check."""
    mav = values["mavlink"]
    if mav["signing.require_signed"] and mav["signing.key_file"] == "-":
        raise ConfigError("mavlink.signing.require_signed: true needs "
                          "mavlink.signing.key_file (a file with the signing key), got '-'")


#: The cross-key rules, in the order they are checked (the first broken one
#: is the error). The rule that needs the built wing, a strip's Reynolds
#: number, is the aircraft's: orni_aero.aircraft.check_reynolds_number.
RULES = (
    optimizer_bounds_within_kinematics,
    tip_twist_below_90_deg,
    tip_flapping_speed_bounded,
    reduced_frequency_bounded,
    stroke_within_90_deg,
    flap_source_of_a_kind,
    servo_calibration_not_flat,
    tracker_frequencies_ordered,
    input_warnings_before_errors,
    lift_factor_range_holds_the_model,
    stall_angles_ordered,
    signed_link_has_a_key,
)


def check_consistency(values: Values) -> None:
    """Every rule of :data:`RULES`."""
    for rule in RULES:
        rule(values)


def parse_flap_source(spec: str) -> tuple[str, int | str]:
    """``servo:3`` -> ("servo", 3); ``named:FLAP`` -> ("named", "FLAP"): a kind
    of orni_aero.flap_sources and its argument."""
    parsed = flap_sources.parse(spec)
    if parsed is None:
        raise ConfigError(f"mavlink.flap_source: got {excerpt(spec)}, expected "
                          f"{flap_sources.FLAP_SOURCE_FORMS}")
    return parsed
