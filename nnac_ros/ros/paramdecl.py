"""Declare a node's parameters from the core's schema (:mod:`nnac_ros.core.params`),
each with a descriptor (type, range, description, read-only), validate the values the
node starts with, and reject invalid values set at run time with a reason."""
from __future__ import annotations

import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, \
    SetParametersResult
from rclpy.parameter import Parameter

from ..core.params import NODE_SPECS, ParamSpec

_TYPES = {
    "bool": (ParameterType.PARAMETER_BOOL, Parameter.Type.BOOL),
    "integer": (ParameterType.PARAMETER_INTEGER, Parameter.Type.INTEGER),
    "double": (ParameterType.PARAMETER_DOUBLE, Parameter.Type.DOUBLE),
    "string": (ParameterType.PARAMETER_STRING, Parameter.Type.STRING),
    "double_array": (ParameterType.PARAMETER_DOUBLE_ARRAY, Parameter.Type.DOUBLE_ARRAY),
    "string_array": (ParameterType.PARAMETER_STRING_ARRAY, Parameter.Type.STRING_ARRAY),
}
_BIG = 1.0e308


class ParameterError(RuntimeError):
    """A parameter the node cannot start with; the message names it and its range."""


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    ptype, _ = _TYPES[spec.kind]
    d = ParameterDescriptor(name=spec.name, type=ptype, read_only=spec.read_only,
                            description=spec.description + (f" (allowed: {spec.allowed()})" if spec.lo is not None
                                                             or spec.choices else ""))
    lo = -_BIG if spec.lo is None or math.isinf(spec.lo) else spec.lo
    hi = _BIG if spec.hi is None or math.isinf(spec.hi) else spec.hi
    if spec.kind == "double" and (spec.lo is not None or spec.hi is not None):
        d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(min(hi, _BIG)), step=0.0)]
    elif spec.kind == "integer" and (spec.lo is not None or spec.hi is not None):
        d.integer_range = [IntegerRange(from_value=int(max(lo, -2**63)), to_value=int(min(hi, 2**63 - 1)), step=1)]
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(spec.choices)
    return d


def declare_all(node, node_name: str) -> dict:
    """Declare every parameter of ``node_name`` on ``node`` and return the validated
    values.  Raises :class:`ParameterError` naming the parameter, value and range."""
    specs = NODE_SPECS[node_name]
    values = {}
    for name, spec in specs.items():
        _, ptype = _TYPES[spec.kind]
        default = list(spec.default) if isinstance(spec.default, (list, tuple)) else spec.default
        try:
            p = node.declare_parameter(name, Parameter(name, ptype, default).value, descriptor(spec),
                                       ignore_override=False)
        except Exception as exc:  # rclpy's InvalidParameterValue/Type exceptions
            override = node._parameter_overrides.get(name)
            shown = override.value if override is not None else "?"
            raise ParameterError(f"{node_name}: parameter '{name}' = {shown!r} is invalid; allowed: "
                                 f"{spec.kind} {spec.allowed()} ({type(exc).__name__}: {exc})") from None
        v = p.value
        values[name] = list(v) if spec.kind.endswith("_array") else v
    from ..core.params import validate_node_params
    try:
        return validate_node_params(node_name, values)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None


def install_runtime_validation(node, node_name: str, apply) -> None:
    """Reject invalid run-time ``set_parameters`` with a reason; on success call
    ``apply(changes: dict)`` (which may itself raise ValueError to reject)."""
    specs = NODE_SPECS[node_name]

    def on_set(params):
        changes = {}
        for p in params:
            spec = specs.get(p.name)
            if spec is None:
                continue
            try:
                v = p.value
                changes[p.name] = spec.check(list(v) if spec.kind.endswith("_array") else v, node_name)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if changes:
            try:
                apply(changes)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
