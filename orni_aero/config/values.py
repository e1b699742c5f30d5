# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A validated configuration: :class:`Config` and its read-only sections."""

from __future__ import annotations

import copy
from collections.abc import Iterator, Mapping
from typing import Any

from orni_aero.config.checks import check_consistency, excerpt, validate_value
from orni_aero.config.schema import SCHEMA, ConfigError


class Section(Mapping[str, Any]):
    """Read-only view of one section: ``cfg.wing.span_m`` or ``cfg['wing']['span_m']``."""

    def __init__(self, name: str, values: dict[str, Any]):
        self._name = name
        self._values = values

    def __getattr__(self, leaf: str) -> Any:
        try:
            return self._values[leaf]
        except KeyError:
            raise AttributeError(f"{self._name}.{leaf}") from None

    def __getitem__(self, leaf: str) -> Any:
        return self._values[leaf]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"Section({self._name}, {self._values!r})"


def _flattened(leaves: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """A section's keys, a nested mapping's as dotted names (``signing:
    {key_file: F}`` in ``mavlink`` is ``signing.key_file``), as a ROS params
    file's nesting gives them."""
    for leaf, value in leaves.items():
        if isinstance(value, Mapping):
            yield from _flattened(value, f"{prefix}{leaf}.")
        else:
            yield f"{prefix}{leaf}", value


class Config(Mapping[str, Section]):
    """A complete, validated configuration. Immutable: :meth:`with_values`
    returns a new one."""

    def __init__(self, values: Mapping[str, Mapping[str, Any]] | None = None):
        merged = {sec: {leaf: copy.copy(k.default) for leaf, k in keys.items()}
                  for sec, keys in SCHEMA.items()}
        for section, leaves in (values or {}).items():
            if not isinstance(leaves, Mapping):
                raise ConfigError(f"{excerpt(section)}: expected a mapping of keys, got "
                                  f"{excerpt(leaves)}")
            for leaf, value in _flattened(leaves):
                name = f"{section}.{leaf}"
                merged[section][leaf] = validate_value(name, value)
        check_consistency(merged)
        self._values = merged

    # Mapping protocol over sections
    def __getitem__(self, section: str) -> Section:
        return Section(section, self._values[section])

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __getattr__(self, section: str) -> Section:
        if section.startswith("_"):
            raise AttributeError(section)
        try:
            return Section(section, self._values[section])
        except KeyError:
            raise AttributeError(section) from None

    def get(self, name: str, default: Any = None) -> Any:  # type: ignore[override]
        section, _, leaf = name.partition(".")
        return self._values.get(section, {}).get(leaf, default)

    def with_values(self, updates: Mapping[str, Any]) -> Config:
        """A new Config with dotted keys replaced, validated as a whole."""
        nested = self.to_dict()
        for name, value in updates.items():
            validate_value(name, value)
            section, _, leaf = name.partition(".")
            nested[section][leaf] = value
        return Config(nested)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return copy.deepcopy(self._values)

    def flat(self) -> dict[str, Any]:
        """Dotted names to values, as ROS parameters see them."""
        return {f"{s}.{k}": copy.copy(v) for s, leaves in self._values.items()
                for k, v in leaves.items()}

    def __repr__(self) -> str:
        return f"Config({self._values!r})"
