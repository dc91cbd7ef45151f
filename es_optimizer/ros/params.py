"""Declared, typed, documented node parameters with strict checking of the params file.

rclpy silently ignores a params-file entry that no one declares, so a typo such as
``popsiz: 80`` would run the default. Nodes here are created with
``automatically_declare_parameters_from_overrides=True`` and then compare what the file set
against their schema: unknown names and wrong types stop the node with a message naming the
parameter and the valid ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}
_NAMES = {bool: "a bool", int: "an integer", float: "a double", str: "a string"}
_UNSET = {
    bool: Parameter.Type.BOOL,
    int: Parameter.Type.INTEGER,
    float: Parameter.Type.DOUBLE,
    str: Parameter.Type.STRING,
}
#: Parameters every rclpy (Jazzy) node declares by itself.
_BUILTIN = frozenset({"use_sim_time", "start_type_description_service"})


class ParameterError(ValueError):
    """A params-file entry is unknown or has the wrong type."""


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter: its name, default (which fixes its type) and meaning.

    A default of None means "derived at run time" (e.g. the task's Table-4 value); such a
    parameter names its type in ``value_type`` and is declared typed but unset.
    """

    name: str
    default: Any
    description: str
    value_type: type | None = None

    @property
    def type(self) -> type:
        return self.value_type or type(self.default)


def _coerce(spec: ParamSpec, value: Any) -> Any:
    if spec.type is float and type(value) is int:
        return float(value)  # `sigma: 1` in YAML is an integer; accept it for a double
    if type(value) is not spec.type:
        raise ParameterError(f"parameter {spec.name!r} must be {_NAMES[spec.type]}, got {value!r}")
    return value


def declare_parameters(node: Node, specs: list[ParamSpec]) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` and return their values, checking the params file.

    ``node`` must have been created with ``automatically_declare_parameters_from_overrides``
    so that every entry of the params file shows up as a parameter here.
    """
    by_name = {spec.name: spec for spec in specs}
    present = node.list_parameters([], 0).names
    unknown = sorted(name for name in present if name not in by_name and name not in _BUILTIN)
    if unknown:
        raise ParameterError(
            f"unknown parameter(s) {', '.join(map(repr, unknown))} for node "
            f"{node.get_name()!r}; valid parameters: {', '.join(sorted(by_name))}"
        )
    values: dict[str, Any] = {}
    for spec in specs:
        if node.has_parameter(spec.name):
            values[spec.name] = _coerce(spec, node.get_parameter(spec.name).value)
            continue
        descriptor = ParameterDescriptor(
            description=spec.description, type=_TYPES[spec.type], dynamic_typing=False
        )
        if spec.default is None:
            node.declare_parameter(spec.name, _UNSET[spec.type], descriptor)
        else:
            node.declare_parameter(spec.name, spec.default, descriptor)
        values[spec.name] = spec.default
    return values


def override(node: Node, name: str, value: Any) -> None:
    """Set an already declared parameter (used for command-line overrides)."""
    node.set_parameters([Parameter(name, value=value)])
