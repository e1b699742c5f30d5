"""The configuration schema as ROS parameters: the same dotted names
(``kinematics.frequency_hz``), each with its description and range, and
every value checked by the schema: at start (unknown keys included) and on
every change."""

from __future__ import annotations

import sys
from collections.abc import Callable

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node

from orni_aero.config import SCHEMA, Config, ConfigError, Key, validate_value


def _plain(value):
    """rclpy gives arrays as array.array or tuples; the schema wants lists."""
    if isinstance(value, (list, tuple)) or type(value).__name__ == "array":
        return list(value)
    return value


#: Parameters rclpy itself may take from a params file, besides the schema's.
ROS_PARAMETERS = ("use_sim_time", "start_type_description_service")
#: The largest finite double: the open end of a descriptor range.
FLOAT_MAX = sys.float_info.max
INT64 = (-(2**63), 2**63 - 1)


def descriptor_of(name: str, key: Key, read_only: bool = False) -> ParameterDescriptor:
    """The parameter's description, valid values and range, as ROS tools
    (rqt_reconfigure, ``ros2 param describe``) show them. Dynamic typing, so
    that a params file's ``4`` for a float key is read as the schema reads
    it; the range applies to values of the key's own type, and the schema
    checks every value in any case (open bounds among them)."""
    descriptor = ParameterDescriptor(name=name, description=f"{key.help}; {key.allowed()}",
                                     dynamic_typing=True, read_only=read_only or key.read_only)
    if key.kind is float and (key.low is not None or key.high is not None):
        low = -FLOAT_MAX if key.low is None else 0.0 if key.zero else key.low
        high = FLOAT_MAX if key.high is None else key.high
        descriptor.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                              to_value=float(high))]
    elif key.kind is int and (key.low is not None or key.high is not None):
        low = INT64[0] if key.low is None else int(key.low)
        high = INT64[1] if key.high is None else int(key.high)
        descriptor.integer_range = [IntegerRange(from_value=low, to_value=high)]
    return descriptor


def _refuse_unknown_parameters(node: Node) -> None:
    """A key in the params file (or a ``-p``) that the schema does not know
    is an error, as it is for the command line: a typo (``wing.spanm``)
    would otherwise run with the default silently. rclpy keeps what the
    params files and ``-p`` gave as the node's parameter overrides."""
    overrides = getattr(node, "_parameter_overrides", {})
    for name, parameter in overrides.items():
        if name in ROS_PARAMETERS or name.startswith("qos_overrides."):
            continue
        validate_value(name, _plain(parameter.value))


def declare_config(node: Node, read_only: bool = False) -> Config:
    """Declare the schema's parameters and return the validated
    configuration. Raises ConfigError naming the key, for a key the schema
    does not know too. ``read_only``: the node applies its configuration at
    start only (changes at run time are refused, not ignored)."""
    _refuse_unknown_parameters(node)
    values: dict[str, dict] = {}
    for section, keys in SCHEMA.items():
        for leaf, key in keys.items():
            name = f"{section}.{leaf}"
            value = node.declare_parameter(name, key.default,
                                           descriptor_of(name, key, read_only)).value
            values.setdefault(section, {})[leaf] = _plain(value)
    return Config(values)


def watch_config(node: Node, current: Callable[[], Config],
                 apply: Callable[[Config], None],
                 check: Callable[[Config], None] | None = None) -> None:
    """Validate every parameter change against the schema, then with
    ``check`` (which raises ConfigError for a configuration the node cannot
    run on); refuse a bad one with the reason (the old value stays), apply a
    good one."""
    def on_set(parameters) -> SetParametersResult:
        updates = {p.name: _plain(p.value) for p in parameters
                   if p.name.partition(".")[0] in SCHEMA}
        if not updates:
            return SetParametersResult(successful=True)
        try:
            new = current().with_values(updates)
            if check is not None:
                check(new)
        except ConfigError as exc:
            node.get_logger().warning(f"parameter change refused: {exc}",
                                      throttle_duration_sec=1.0)
            return SetParametersResult(successful=False, reason=str(exc))
        apply(new)
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(on_set)
