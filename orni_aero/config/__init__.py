# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""One configuration schema for the YAML file, the CLI and the ROS parameters.

A package of three parts: :mod:`~orni_aero.config.schema` (the keys and
limits), :mod:`~orni_aero.config.checks` (a value's check and the cross-key
rules), :mod:`~orni_aero.config.readers` (YAML files, overrides, ROS params
files); :mod:`~orni_aero.config.values` holds :class:`Config`. Import from
``orni_aero.config``.

Keys are nested ``section.key`` names with the unit in the name (``_m``,
``_deg``, ``_hz``...). Degrees appear only here, at the edge; the model takes
SI radians (see :mod:`orni_aero.aircraft`).

Every key is declared once in :data:`SCHEMA` with its type, default, range and
meaning. Loading a YAML file, applying ``--set section.key=value`` overrides
and setting a ROS parameter all go through :func:`validate_value` and
:func:`check_consistency`, so the same bad value gets the same message
everywhere: the key, what it got and what is allowed.
"""


from orni_aero.config.checks import (
    RULES,
    check_consistency,
    harmonic_triples,
    parse_flap_source,
    stream_rates,
    stroke_reach_deg,
    validate_value,
)
from orni_aero.config.readers import (
    MAX_CONFIG_BYTES,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    WILDCARD_NODES,
    load_config,
    parse_override,
    read_yaml,
    read_yaml_file,
)
from orni_aero.config.schema import (
    DESIGN_VARIABLES,
    HARMONIC_ORDERS,
    MAX_AIRSPEED,
    MAX_HARMONIC,
    MAX_HARMONIC_TERMS,
    MAX_REDUCED_FREQUENCY,
    MAX_STREAM_RATE,
    MAX_TABLE_ITEMS,
    MIN_AIRSPEED,
    MIN_FREQUENCY,
    MIN_REPLAY_RATE,
    MIN_STREAM_RATE,
    OBJECTIVES,
    PLANFORMS,
    SCHEMA,
    STREAM_MESSAGES,
    TABLE3,
    ConfigError,
    Key,
    schema_markdown,
)
from orni_aero.config.values import Config, Section

__all__ = [
    "DESIGN_VARIABLES", "HARMONIC_ORDERS", "MAX_AIRSPEED", "MAX_CONFIG_BYTES", "MAX_HARMONIC",
    "MAX_HARMONIC_TERMS", "MAX_REDUCED_FREQUENCY", "MAX_STREAM_RATE", "MAX_TABLE_ITEMS",
    "MAX_YAML_DEPTH", "MAX_YAML_NODES", "MIN_AIRSPEED", "MIN_FREQUENCY", "MIN_REPLAY_RATE",
    "MIN_STREAM_RATE", "OBJECTIVES", "PLANFORMS", "RULES", "SCHEMA", "STREAM_MESSAGES",
    "TABLE3", "WILDCARD_NODES", "Config", "ConfigError", "Key", "Section",
    "check_consistency", "harmonic_triples", "load_config", "parse_flap_source",
    "parse_override", "read_yaml", "read_yaml_file", "schema_markdown", "stream_rates",
    "stroke_reach_deg", "validate_value",
]
