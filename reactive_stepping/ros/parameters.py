"""ROS 2 parameters from the package's config dataclasses (rclpy layer only).

:class:`ConfigParameters` declares one ROS parameter per config field, with a
descriptor (description with unit, floating-point/integer range, read-only
flag), and validates run-time changes through
:func:`reactive_stepping.params.replace_config`: a refused change returns
``SetParametersResult(successful=False, reason=...)`` naming the key and the
bound, and the node keeps its previous config.

:class:`NamedParametersNode` (the base of the package's nodes) makes rclpy's own
refusals name the parameter too: a value of the wrong type ("footstep.q1:
expected a double, got a string 'abc'") and an undeclared name
("undeclared parameter(s): footstep.q9"; rclpy's own message lists none).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.node import Node
from rclpy.parameter import Parameter

from reactive_stepping.errors import ConfigError
from reactive_stepping.params import ParamSpec, param_specs, replace_config

C = TypeVar("C")

_TYPES = {
    float: ParameterType.PARAMETER_DOUBLE,
    int: ParameterType.PARAMETER_INTEGER,
    bool: ParameterType.PARAMETER_BOOL,
    str: ParameterType.PARAMETER_STRING,
    tuple: ParameterType.PARAMETER_DOUBLE_ARRAY,
}


def descriptor_for(spec: ParamSpec) -> ParameterDescriptor:
    """A ParameterDescriptor carrying the spec's description, unit and range."""
    unit = f" [{spec.unit}]" if spec.unit else ""
    desc = ParameterDescriptor(
        name=spec.name,
        type=_TYPES[spec.kind],
        description=f"{spec.description}{unit}",
        read_only=not spec.dynamic,
    )
    if spec.choices:
        desc.additional_constraints = f"one of {list(spec.choices)}"
    if spec.kind is float and (spec.low is not None or spec.high is not None):
        desc.floating_point_range = [
            FloatingPointRange(
                from_value=float(spec.low if spec.low is not None else -1e300),
                to_value=float(spec.high if spec.high is not None else 1e300),
                step=0.0,
            )
        ]
    elif spec.kind is int and (spec.low is not None or spec.high is not None):
        desc.integer_range = [
            IntegerRange(
                from_value=int(spec.low if spec.low is not None else -(2**62)),
                to_value=int(spec.high if spec.high is not None else 2**62),
                step=1,
            )
        ]
    return desc


def _to_python(spec: ParamSpec, value: Any) -> Any:
    if spec.kind is tuple:
        return tuple(float(v) for v in value)
    if spec.kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


class ConfigParameters(Generic[C]):
    """Binds a config dataclass to a node's parameters.

    Args:
        node: The node that owns the parameters.
        config: Initial config (e.g. loaded from YAML); its values become the
            parameters' defaults, so ``--params-file`` overrides still apply.
        on_change: Called with the new validated config after a successful set.
        prefix: Optional namespace of the parameters (``"stabilizer."``).
    """

    def __init__(
        self,
        node: Node,
        config: C,
        on_change: Callable[[C], None] | None = None,
        prefix: str = "",
    ) -> None:
        self._node = node
        self._prefix = prefix
        self._specs = {f"{prefix}{s.name}": s for s in param_specs(config)}
        self._on_change = on_change
        overrides: dict[str, Any] = {}
        for ros_name, spec in self._specs.items():
            value = list(spec.default) if spec.kind is tuple else spec.default
            param = node.declare_parameter(ros_name, value, descriptor_for(spec))
            current = _to_python(spec, param.value)
            if current != spec.default:
                overrides[spec.name] = current
        # Values given on the command line / params file go through validation too.
        self.config: C = replace_config(config, overrides) if overrides else config
        node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        updates: dict[str, Any] = {}
        for p in params:
            spec = self._specs.get(p.name)
            if spec is None:
                continue  # not ours (use_sim_time, ...)
            if not spec.dynamic:
                return SetParametersResult(successful=False, reason=f"{p.name} is read-only")
            updates[spec.name] = _to_python(spec, p.value)
        if not updates:
            return SetParametersResult(successful=True)
        try:
            new = replace_config(self.config, updates)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.config = new
        if self._on_change is not None:
            self._on_change(new)
        return SetParametersResult(successful=True)


_TYPE_NAMES = {
    ParameterType.PARAMETER_NOT_SET: "no value",
    ParameterType.PARAMETER_BOOL: "a bool",
    ParameterType.PARAMETER_INTEGER: "an integer",
    ParameterType.PARAMETER_DOUBLE: "a double",
    ParameterType.PARAMETER_STRING: "a string",
    ParameterType.PARAMETER_BYTE_ARRAY: "a byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "a bool array",
    ParameterType.PARAMETER_INTEGER_ARRAY: "an integer array",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "a double array",
    ParameterType.PARAMETER_STRING_ARRAY: "a string array",
}


class UndeclaredParametersError(ParameterNotDeclaredException):
    """rclpy's ParameterNotDeclaredException, with the names in its message."""

    def __init__(self, names: list[str]) -> None:
        super().__init__(names)
        self.names = names

    def __str__(self) -> str:
        return f"undeclared parameter(s): {', '.join(self.names)}"


class NamedParametersNode(Node):
    """A Node whose parameter refusals always name the parameter (see the module docstring).

    ``set_parameters`` / ``set_parameters_atomically`` (what the ``~/set_parameters*``
    services call) check the names and types first; everything else is rclpy's.
    """

    def _refusal(self, parameters: list[Parameter]) -> SetParametersResult | None:
        undeclared = [p.name for p in parameters if not self.has_parameter(p.name)]
        if undeclared and not self._allow_undeclared_parameters:
            raise UndeclaredParametersError(undeclared)
        for p in parameters:
            if not self.has_parameter(p.name) or p.type_ == Parameter.Type.NOT_SET:
                continue
            descriptor = self.describe_parameter(p.name)
            if not descriptor.dynamic_typing and p.type_.value != descriptor.type:
                expected = _TYPE_NAMES.get(descriptor.type, str(descriptor.type))
                got = _TYPE_NAMES.get(p.type_.value, str(p.type_))
                return SetParametersResult(
                    successful=False, reason=f"{p.name}: expected {expected}, got {got} "
                    f"{p.value!r}",
                )
        return None

    def set_parameters(self, parameter_list: list[Parameter]) -> list[SetParametersResult]:
        """rclpy's, one result per parameter, each refusal naming its parameter."""
        undeclared = [p.name for p in parameter_list if not self.has_parameter(p.name)]
        if undeclared and not self._allow_undeclared_parameters:
            raise UndeclaredParametersError(undeclared)  # before any is set, as rclpy does
        results = []
        for p in parameter_list:
            refusal = self._refusal([p])
            results.append(
                refusal if refusal is not None else super().set_parameters([p])[0]
            )
        return results

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """rclpy's, all or nothing, a refusal naming the parameter."""
        refusal = self._refusal(list(parameter_list))
        return refusal if refusal is not None else super().set_parameters_atomically(
            parameter_list
        )
