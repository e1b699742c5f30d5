"""The configuration schema as ROS parameters: the same dotted names
(``kinematics.frequency_hz``), declared with dynamic typing so that a params
file's ``4`` for a float key is read as the schema reads it; every value is
checked by the schema, at start and on every change."""

from __future__ import annotations

from collections.abc import Callable

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node

from orni_aero.config import SCHEMA, Config, ConfigError


def _plain(value):
    """rclpy gives arrays as array.array or tuples; the schema wants lists."""
    if isinstance(value, (list, tuple)) or type(value).__name__ == "array":
        return list(value)
    return value


def declare_config(node: Node, sections=None) -> Config:
    """Declare the schema's parameters (all sections, or those named) and
    return the validated configuration. Raises ConfigError naming the key."""
    values: dict[str, dict] = {}
    for section, keys in SCHEMA.items():
        if sections is not None and section not in sections:
            continue
        for leaf, key in keys.items():
            name = f"{section}.{leaf}"
            descriptor = ParameterDescriptor(description=f"{key.help}; {key.allowed()}",
                                             dynamic_typing=True)
            value = node.declare_parameter(name, key.default, descriptor).value
            values.setdefault(section, {})[leaf] = _plain(value)
    return Config(values)


def watch_config(node: Node, current: Callable[[], Config],
                 apply: Callable[[Config], None]) -> None:
    """Validate every parameter change against the schema; refuse a bad one
    with the reason (the old value stays), apply a good one."""
    def on_set(parameters) -> SetParametersResult:
        updates = {p.name: _plain(p.value) for p in parameters
                   if p.name.partition(".")[0] in SCHEMA}
        if not updates:
            return SetParametersResult(successful=True)
        try:
            new = current().with_values(updates)
        except ConfigError as exc:
            node.get_logger().warning(f"parameter change refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        apply(new)
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(on_set)
