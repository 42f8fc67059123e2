"""Declare a node's parameters from the schema (:mod:`nnac_ros.core.params`), each with
a descriptor (type, range, description, read-only), validate the values the node starts
with, and reject invalid values set at run time with a reason: the same checks as the
offline simulator's, by the same code (:meth:`~nnac_ros.core.paramspec.Schema.validate`)."""
from __future__ import annotations

import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.parameter import Parameter

from ..core.params import NODE_SCHEMAS, NODE_SPECS
from ..core.paramspec import ParamSpec
from ..interface import UsageError
from .rclpy_private import parameter_overrides

_TYPES = {
    "bool": (ParameterType.PARAMETER_BOOL, Parameter.Type.BOOL),
    "integer": (ParameterType.PARAMETER_INTEGER, Parameter.Type.INTEGER),
    "double": (ParameterType.PARAMETER_DOUBLE, Parameter.Type.DOUBLE),
    "string": (ParameterType.PARAMETER_STRING, Parameter.Type.STRING),
    "double_array": (ParameterType.PARAMETER_DOUBLE_ARRAY, Parameter.Type.DOUBLE_ARRAY),
    "string_array": (ParameterType.PARAMETER_STRING_ARRAY, Parameter.Type.STRING_ARRAY),
}
_BIG = 1.0e308


class ParameterError(UsageError, RuntimeError):
    """A parameter the node cannot start with; the message names it and its range (bad
    input: the node exits with status 2, :data:`~nnac_ros.interface.EXIT_PARAMS`)."""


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


#: Parameters rclpy itself declares on every node; ``qos_overrides.*`` are rclpy's QoS overrides.
ROS_BUILTIN = ("use_sim_time", "start_type_description_service")
ROS_BUILTIN_PREFIXES = ("qos_overrides.",)


def _flatten(d: dict, prefix: str = "") -> list[str]:
    out = []
    for k, v in d.items():
        out += _flatten(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}"]
    return out


def ros_arguments(argv) -> tuple[list, list]:
    """The ``--params-file`` files and the ``-p``/``--param`` rules of the ROS part of a
    command line ``argv`` (after ``--ros-args``, up to ``--``), in order; a flag without its
    value at the end gives None (a file) or "" (a rule)."""
    files, params = [], []
    ros, it = False, iter(argv or ())
    for a in it:
        if a == "--ros-args":
            ros = True
        elif a == "--":
            ros = False
        elif ros and a == "--params-file":
            files.append(next(it, None))
        elif ros and a in ("-p", "--param"):
            params.append(next(it, None) or "")
    return files, params


def ros_arg_sources(argv, node_name: str, fqn: str) -> tuple[set, set]:
    """Where the parameter overrides of the node came from, from the command line
    ``argv`` (rclpy merges every source into one dict,
    :func:`~nnac_ros.ros.rclpy_private.parameter_overrides`):
    ``(own, shared)`` -- names set for this node (its section of a ``--params-file``,
    ``-p name:=value``, ``-p node:name:=value``) and names set in wildcard sections
    (``/**``, ``/*``) of a ``--params-file``.  Unreadable files count as nothing: rcl
    has already rejected them before the node exists."""
    import yaml
    own, shared = set(), set()
    files, params = ros_arguments(argv)
    for p in params:
        lhs = p.split(":=", 1)[0]
        target, _, name = lhs.rpartition(":")
        if not target or target.lstrip("/") == node_name or target == fqn:
            own.add(name)
    for f in files:
        try:
            with open(f) as fh:
                doc = yaml.safe_load(fh) or {}
        except (OSError, TypeError, yaml.YAMLError, UnicodeDecodeError):
            continue
        for key, sec in (doc.items() if isinstance(doc, dict) else ()):
            if not isinstance(sec, dict) or not isinstance(sec.get("ros__parameters"), dict):
                continue
            key = str(key)
            last = key.rstrip("/").rsplit("/", 1)[-1]
            names = _flatten(sec["ros__parameters"])
            if last in ("*", "**"):
                shared.update(names)
            elif key in (node_name, fqn) or ("*" in key and last == node_name):
                own.update(names)
    return own, shared


def check_unknown_overrides(node, node_name: str, argv=None) -> None:
    """Refuse parameter overrides the node's schema does not know (a typo must not pass
    silently, as in ``nnac sim``).  Under ``/**`` a name of another node's schema is
    fine (a shared file serves every node); a name of no schema is an error anywhere.
    Raises :class:`ParameterError` naming the parameter(s) and the known ones."""
    import sys
    specs = NODE_SPECS[node_name]
    every = set().union(*NODE_SPECS.values())
    names = [n for n in parameter_overrides(node)
             if n not in specs and n not in ROS_BUILTIN and not n.startswith(ROS_BUILTIN_PREFIXES)]
    if not names:
        return
    argv = sys.argv if argv is None else argv
    own, shared = ros_arg_sources(argv, node_name, node.get_fully_qualified_name())
    sources_known = "--ros-args" in (argv or ())     # else (args not from sys.argv) only names of no schema
    bad = []
    for n in sorted(names):
        if n not in every:
            bad.append(n)
        elif sources_known and (n in own or n not in shared):
            owners = [k for k, v in NODE_SPECS.items() if n in v]
            bad.append(f"{n} (a parameter of {', '.join(owners)})")
    if bad:
        raise ParameterError(f"{node_name}: unknown parameter(s) {', '.join(bad)}; known: "
                             f"{', '.join(sorted(set(specs) | set(ROS_BUILTIN)))}")


def declare_all(node, node_name: str) -> dict:
    """Declare every parameter of ``node_name`` on ``node`` and return the validated
    values.  Raises :class:`ParameterError` naming the parameter, value and range, or an
    unknown parameter given to the node (:func:`check_unknown_overrides`)."""
    specs = NODE_SPECS[node_name]
    check_unknown_overrides(node, node_name)
    values = {}
    for name, spec in specs.items():
        _, ptype = _TYPES[spec.kind]
        default = list(spec.default) if isinstance(spec.default, (list, tuple)) else spec.default
        # an empty array default is declared by its type: rclpy takes the type of [] as BYTE_ARRAY
        # and would refuse a double array given for it (plant_node's coefficients)
        value = ptype if isinstance(default, list) and not default else Parameter(name, ptype, default).value
        try:
            p = node.declare_parameter(name, value, descriptor(spec), ignore_override=False)
        except Exception as exc:  # rclpy's InvalidParameterValue/Type exceptions
            override = parameter_overrides(node).get(name)
            shown = override.value if override is not None else "?"
            raise ParameterError(f"{node_name}: parameter '{name}' = {shown!r} is invalid; allowed: "
                                 f"{spec.kind} {spec.allowed()} ({type(exc).__name__}: {exc})") from None
        v = p.value if p.value is not None else default     # None: declared by type and not given
        values[name] = list(v) if spec.kind.endswith("_array") else v
    try:
        return NODE_SCHEMAS[node_name].validate(values)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None


def install_runtime_validation(node, node_name: str, apply) -> None:
    """Reject invalid run-time ``set_parameters`` with a reason: the node's values with
    the changes must pass the schema (ranges and the conditions between parameters, as
    at start-up); on success call ``apply(changes: dict)`` (which may itself raise
    ValueError to reject).  Read-only parameters are refused by rclpy (descriptor)."""
    schema = NODE_SCHEMAS[node_name]

    def on_set(params):
        given = {p.name: (list(p.value) if schema[p.name].kind.endswith("_array") else p.value)
                 for p in params if p.name in schema}
        if not given:
            return SetParametersResult(successful=True)
        try:
            checked = schema.validate({**getattr(node, "params", {}), **given}, partial=True)
            apply({k: checked[k] for k in given})
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
