# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The readers: a bounded YAML file or text, ``section.key=value``
overrides, and a ROS params file merged for one node as rcl merges it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from orni_aero.config.checks import excerpt
from orni_aero.config.schema import ConfigError
from orni_aero.config.values import Config


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``section.key=value``; the value is read as YAML (``5``, ``0.4``,
    ``seed``, ``[0.08, 0.05]``)."""
    name, sep, raw = text.partition("=")
    if not sep or "." not in name:
        raise ConfigError(f"{excerpt(text)}: expected section.key=value")
    return name.strip(), read_yaml(raw, name.strip())


#: Bounds on what a configuration file may hold: its size, and the nodes of
#: its document with every alias expanded (a 300-byte "billion laughs" file
#: of nested aliases otherwise expands to gigabytes when validated or quoted).
MAX_CONFIG_BYTES = 1 << 20
MAX_YAML_NODES = 100_000
MAX_YAML_DEPTH = 32


def read_yaml_file(path: str | Path) -> Any:
    """A YAML file's document, or a ConfigError that says why not (unreadable,
    too large, not UTF-8, not YAML, too deep or too many nodes)."""
    try:
        with open(path, "rb") as stream:
            data = stream.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    if len(data) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{path}: larger than {MAX_CONFIG_BYTES // 1024} KiB: not a "
                          "configuration file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start}): not a "
                          "configuration file") from None
    return read_yaml(text, str(path))


def read_yaml(text: str, where: str) -> Any:
    """One YAML document, as yaml.safe_load reads it, after checking that it
    expands to at most MAX_YAML_NODES nodes, MAX_YAML_DEPTH deep."""
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_expansion(node, where)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        reason = " ".join(str(exc).split())
        reason = reason if len(reason) <= 200 else reason[:197] + "..."
        raise ConfigError(f"{where}: not valid YAML: {reason}") from None
    except RecursionError:  # PyYAML's composer recurses per level, before our check
        raise ConfigError(f"{where}: nested deeper than {MAX_YAML_DEPTH} levels: not a "
                          "configuration") from None
    finally:
        loader.dispose()


def _check_expansion(root: yaml.Node, where: str) -> None:
    sizes: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded nodes, depth)
    open_nodes: set[int] = set()

    def visit(node: yaml.Node, depth: int) -> tuple[int, int]:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in open_nodes:
            raise ConfigError(f"{where}: a recursive alias: not a configuration")
        if depth > MAX_YAML_DEPTH:
            raise ConfigError(f"{where}: nested deeper than {MAX_YAML_DEPTH} levels: not "
                              "a configuration")
        open_nodes.add(key)
        if isinstance(node, yaml.MappingNode):
            children = [child for pair in node.value for child in pair]
        elif isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        else:
            children = []
        total, height = 1, 1
        for child in children:
            size, child_height = visit(child, depth + 1)
            total += size
            height = max(height, child_height + 1)
            if total > MAX_YAML_NODES:
                raise ConfigError(f"{where}: more than {MAX_YAML_NODES} values once its "
                                  "aliases are expanded: not a configuration")
        open_nodes.discard(key)
        sizes[key] = (total, height)
        return sizes[key]

    visit(root, 0)


#: Node names in a ROS params file that apply to every node (rcl's wildcards).
WILDCARD_NODES = ("/**", "/*", "**", "*")


def load_config(path: str | Path | None = None,
                overrides: list[str] | tuple[str, ...] = (),
                node: str | None = None) -> Config:
    """Read a YAML file (or the defaults when ``path`` is None), then apply
    ``section.key=value`` overrides in order. A ROS params file is read as
    rcl reads it for the node named ``node``: the wildcard sections
    (``/**``), then the node's own (``node``, ``/node``, ``/**/node``)."""
    values: dict[str, Any] = {}
    if path is not None:
        loaded = read_yaml_file(path)
        if loaded is None:
            loaded = {}
        if not isinstance(loaded, dict):
            raise ConfigError(f"{path}: expected a mapping of sections at the top level")
        values = _node_parameters(loaded, node, path) if _is_params_file(loaded) else loaded
    cfg = Config(values)
    if overrides:
        cfg = cfg.with_values(dict(parse_override(o) for o in overrides))
    return cfg


def _is_params_file(loaded: dict) -> bool:
    return any(isinstance(v, dict) and "ros__parameters" in v for v in loaded.values())


def _node_parameters(loaded: dict, node: str | None, path) -> dict:
    """The sections a ROS params file gives one node, merged key by key as
    rcl merges them: wildcard nodes first, then the node's own section."""
    own = () if node is None else (node, f"/{node}", f"/**/{node}")
    nested: dict = {}
    for names in (WILDCARD_NODES, own):
        for name in names:
            section = loaded.get(name)
            if not isinstance(section, dict) or "ros__parameters" not in section:
                continue
            params = section["ros__parameters"]
            if params is None:  # "ros__parameters:" with nothing under it
                continue
            if not isinstance(params, dict):
                raise ConfigError(f"{path}: {name}: ros__parameters must be a mapping of "
                                  f"parameters, got {type(params).__name__}")
            for key, value in params.items():
                if not isinstance(key, str):
                    raise ConfigError(f"{path}: {name}: parameter names are text, got "
                                      f"{key!r}")
                if isinstance(value, dict):  # nested YAML form
                    for leaf, leaf_value in value.items():
                        nested.setdefault(key, {})[str(leaf)] = leaf_value
                elif "." in key:  # flat dotted form
                    section_name, _, leaf = key.partition(".")
                    nested.setdefault(section_name, {})[leaf] = value
                elif key not in ("use_sim_time",):
                    raise ConfigError(f"{key}: unknown parameter")
    return nested
