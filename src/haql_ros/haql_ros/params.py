"""``declare_config``: every node declares and validates its parameters the same way.

    class SimulatorNode(ConfigNode):
        def __init__(self):
            super().__init__("simulator")
            values = declare_config(self, SimConfig)   # a config dataclass or a {name: Param} table

Through rclpy's public API only: a :class:`ConfigNode` lets rclpy declare every override it parsed
(``-p``, params files; ``automatically_declare_parameters_from_overrides``), and ``declare_config`` reads them
back, undeclares them and declares the node's own parameters. At start-up it refuses unknown (misspelt)
parameter overrides, checks every override with :func:`haql_core.params.check_values` (types with int -> float
coercion, finiteness, ranges, choices) and declares each parameter with its description, range, read-only flag
and the checked value (so ``alpha:=1`` becomes 1.0 instead of an rclpy type error). Any refusal is a
:class:`UsageError` (one line, exit code 2 through :func:`haql_ros.node_main.run_node`). Writable parameters
set at run time are checked with the same table by a set-parameters callback.
"""

from __future__ import annotations

from typing import Any, Mapping

import dataclasses

from haql_core.params import Param, ParamError, check_values, params_from_dataclass
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.node import Node

from haql_ros.node_main import UsageError

__all__ = ["ConfigNode", "declare_config", "descriptor"]

#: parameters every rclpy node declares itself (rclpy's TimeSource and type description service)
BUILTIN = ("use_sim_time", "start_type_description_service")


class ConfigNode(Node):
    """A node whose parameters :func:`declare_config` declares: rclpy declares the overrides it parsed first."""

    def __init__(self, node_name: str, **kwargs) -> None:
        try:
            super().__init__(node_name, automatically_declare_parameters_from_overrides=True, **kwargs)
        except (ParameterException, TypeError, ValueError) as exc:  # e.g. -p topics:=[] (a value without a type)
            raise UsageError(f"parameter: {str(exc).splitlines()[0]}") from None


_ARRAY_TYPES = {
    float: ParameterType.PARAMETER_DOUBLE_ARRAY,
    str: ParameterType.PARAMETER_STRING_ARRAY,
    int: ParameterType.PARAMETER_INTEGER_ARRAY,
    bool: ParameterType.PARAMETER_BOOL_ARRAY,
}


def descriptor(name: str, p: Param) -> ParameterDescriptor:
    """The ROS descriptor of a parameter: description, read-only, range (``ros2 param describe``)."""
    d = ParameterDescriptor(name=name, description=p.doc, read_only=p.read_only)
    if p.kind is list:
        d.type = _ARRAY_TYPES[type(p.default[0]) if p.default else str]
    if p.choices:
        d.additional_constraints = "one of: " + ", ".join(map(str, p.choices))
    elif p.range_text():
        d.additional_constraints = "range " + p.range_text()
    if p.lo is not None and p.hi is not None and p.kind is int:
        d.integer_range = [IntegerRange(from_value=int(p.lo), to_value=int(p.hi), step=1)]
    elif p.lo is not None and p.hi is not None and p.kind is float and not p.lo_open:
        d.floating_point_range = [FloatingPointRange(from_value=float(p.lo), to_value=float(p.hi), step=0.0)]
    return d


def overrides(node: ConfigNode) -> dict:
    """``{name: value}`` of the parameter overrides given to ``node`` (``--ros-args -p``, params files).

    rclpy declared them when it built the :class:`ConfigNode`; rclpy's own parameters are left out.
    """
    return {name: p.value for name, p in node.get_parameters_by_prefix("").items() if name not in BUILTIN}


def declare_config(node: ConfigNode, config: type | Mapping[str, Param], readme: str = "") -> dict[str, Any]:
    """Check the overrides of ``node`` against ``config``, declare every parameter; return the checked values.

    ``config`` is a :func:`haql_core.params.config_field` dataclass or a ``{name: Param}`` table.

    Raises:
        UsageError: an unknown parameter or a bad value (one line naming it; ``readme`` is appended as a hint).
    """
    if not isinstance(node, ConfigNode):
        raise TypeError("declare_config needs a haql_ros.params.ConfigNode (it reads the overrides rclpy declared)")
    table = params_from_dataclass(config) if dataclasses.is_dataclass(config) else config
    hint = f" (see {readme})" if readme else ""
    given = overrides(node)
    try:
        values = check_values(table, given)
    except ParamError as exc:
        raise UsageError(f"{exc}{hint}") from None
    try:
        for name in given:
            node.undeclare_parameter(name)
        for name, p in table.items():
            node.declare_parameter(name, values[name], descriptor(name, p), ignore_override=True)
    except (ParameterException, TypeError, ValueError) as exc:
        raise UsageError(f"parameter: {str(exc).splitlines()[0]}{hint}") from None

    def on_set(params) -> SetParametersResult:
        for prm in params:
            if prm.name in table:
                try:
                    table[prm.name].check(prm.name, prm.value)
                except ParamError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values
