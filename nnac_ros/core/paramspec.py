"""The machinery of the parameter schema: one :class:`ParamSpec` per parameter (its
default, type, range, read-only flag and description) and a :class:`Schema`, the
specs of one node with the conditions between them (:class:`Rule`).

A set of values is checked once, by :meth:`Schema.validate`: each value against its
spec (coerced to the spec's type), then every rule whose parameters are all present.
Every error is a ``ValueError`` of one line that names the node, the parameter, the
value and what is allowed.  The parameters themselves are in
:mod:`nnac_ros.core.params` (physics and design) and :mod:`nnac_ros.core.node_params`
(what only the nodes read).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, Callable, Mapping

from nnac_ros.interface import UsageError


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: Any
    description: str
    lo: float | None = None         # inclusive range for numbers (and array elements)
    hi: float | None = None
    choices: tuple | None = None    # for strings
    read_only: bool = False         # structural: changing it at run time is refused
    polynomial: bool = False        # coefficients, highest power first, not all zero

    @property
    def kind(self) -> str:
        d = self.default
        if isinstance(d, bool):
            return "bool"
        if isinstance(d, int):
            return "integer"
        if isinstance(d, float):
            return "double"
        if isinstance(d, str):
            return "string"
        if isinstance(d, (list, tuple)) and d and all(isinstance(v, str) for v in d):
            return "string_array"
        if isinstance(d, (list, tuple)):
            return "double_array"
        raise TypeError(self.name)

    @property
    def value(self) -> Any:
        """The default as a field value: arrays as tuples (immutable, hashable)."""
        return tuple(self.default) if isinstance(self.default, (list, tuple)) else self.default

    def but(self, **changes) -> "ParamSpec":
        """This spec with some attributes changed (e.g. another description)."""
        return replace(self, **changes)

    def allowed(self) -> str:
        if self.choices:
            return " | ".join(self.choices)
        if self.lo is not None or self.hi is not None:
            return f"[{self.lo if self.lo is not None else '-inf'}, {self.hi if self.hi is not None else 'inf'}]"
        return self.kind

    def check(self, value, node: str = "") -> Any:
        """Return the value coerced to the spec's type, or raise ``ValueError`` naming
        the parameter, the value and the allowed range."""
        where = f"{node}: " if node else ""

        def bad(why=""):
            return UsageError(f"{where}parameter '{self.name}' = {value!r} is invalid{why}; "
                              f"allowed: {self.kind} {self.allowed()}")

        k = self.kind
        if k == "bool":
            if not isinstance(value, bool):
                raise bad()
            return value
        if k == "string":
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise bad()
            return value
        if k == "string_array":
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                raise bad()
            return tuple(value)
        if k == "integer":
            if isinstance(value, bool) or not isinstance(value, int):
                if isinstance(value, float) and value.is_integer():
                    value = int(value)
                else:
                    raise bad()
            vals = [value]
        elif k == "double":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise bad()
            value = float(value)
            vals = [value]
        else:
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                value = [value]
            if not isinstance(value, (list, tuple)) or any(
                    isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
                raise bad()
            value = tuple(float(v) for v in value)
            vals = list(value)
        for v in vals:
            if not math.isfinite(v):
                raise bad(" (not finite)")
            if (self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi):
                raise bad(" (out of range)")
        if self.polynomial and not any(v != 0.0 for v in vals):
            raise UsageError(f"{where}parameter '{self.name}' = {list(value)!r} is invalid (no nonzero "
                             "coefficient); allowed: polynomial coefficients, highest power first, not all zero")
        return value


@dataclass(frozen=True)
class Rule:
    """A condition between parameters (or on one, beyond its range): ``test`` gets the
    values of ``names`` in order and returns ``None`` when they are fine, else why not
    (the rest of the sentence ``<node>: parameter '<names[0]>' = <value> ...``), or
    ``(name, why)`` to name another of ``names`` as the one at fault."""

    names: tuple
    test: Callable[..., str | tuple | None]

    def check(self, values: Mapping, node: str) -> None:
        why = self.test(*(values[n] for n in self.names))
        if why is not None:
            name = self.names[0]
            if isinstance(why, tuple):
                name, why = why
            v = values[name]
            raise UsageError(f"{node}: parameter '{name}' = {list(v) if isinstance(v, tuple) else v!r} {why}")


def specs(*items: ParamSpec) -> dict[str, ParamSpec]:
    """A section of the schema: name -> spec, in the order given."""
    return {s.name: s for s in items}


@dataclass(frozen=True)
class Schema:
    """The parameters of one node (or of one object of the core): specs and rules."""

    node: str
    specs: Mapping[str, ParamSpec]
    rules: tuple = field(default=())

    def __contains__(self, name) -> bool:
        return name in self.specs

    def __getitem__(self, name) -> ParamSpec:
        return self.specs[name]

    def extend(self, node: str, *sections: Mapping[str, ParamSpec]) -> "Schema":
        """This schema's specs and rules and more specs, for ``node``."""
        merged = dict(self.specs)
        for sec in sections:
            merged.update(sec)
        return Schema(node, merged, self.rules)

    def default(self, name: str) -> Any:
        return self.specs[name].value

    @property
    def read_only(self) -> frozenset:
        """The structural parameters: fixed once the node (or object) exists."""
        return frozenset(n for n, s in self.specs.items() if s.read_only)

    def validate(self, values: Mapping, *, partial: bool = False) -> dict:
        """Check and coerce ``values``; fill the defaults unless ``partial``.  Unknown
        names are an error (a typo must not pass silently); a rule is applied when all
        its parameters are there."""
        unknown = sorted(set(values) - set(self.specs))
        if unknown:
            raise UsageError(f"{self.node}: unknown parameter(s) {', '.join(unknown)}; "
                             f"known: {', '.join(sorted(self.specs))}")
        out = {} if partial else {k: s.value for k, s in self.specs.items()}
        for k, v in values.items():
            out[k] = self.specs[k].check(v, self.node)
        for rule in self.rules:
            if all(n in out for n in rule.names):
                rule.check(out, self.node)
        return out


class SchemaFields:
    """Base of a frozen dataclass whose fields are the specs of the class attribute
    ``SCHEMA``, with the schema's defaults: an instance is checked once, when it is made
    (values coerced to the schema's types: arrays as tuples), so what holds one can
    trust it."""

    SCHEMA: Schema

    def _values(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __post_init__(self):
        for k, v in self.SCHEMA.validate(self._values()).items():
            object.__setattr__(self, k, v)

    def validate(self) -> None:
        """Check the fields again (an instance is checked when it is made)."""
        self.SCHEMA.validate(self._values())

    @classmethod
    def from_dict(cls, d: Mapping):
        """From a node's parameters (names that are no field, e.g. ``duration``, are left out)."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})
