"""Scenarios: ROS 2 parameter files (``node_name: {ros__parameters: {...}}``) that the
nodes read with ``--params-file`` and the offline simulator reads here, so that the
two can never disagree.  Parameters under ``/**`` apply to every node.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import yaml

from ..interface import LOOP_NODES as NODES
from ..interface import PLANT_NODE, RECORDER_NODE, UsageError
from .params import NODE_SPECS, validate_node_params

WILDCARD = "/**"


#: the scenarios of the plants behind an optional extra (nnac_ros.core.plugins.EXTRA_PLANTS), inside the
#: package: extra -> folder.  Resolved by name like the packaged ones, listed apart (they need the extra)
EXTRA_SCENARIO_DIRS = {"mujoco": "mujoco/scenarios"}


def scenario_dir() -> Path:
    return Path(str(resources.files("nnac_ros.core") / "scenarios"))


def scenario_dirs() -> list[Path]:
    """The packaged scenarios' folder, then the extras' (:data:`EXTRA_SCENARIO_DIRS`)."""
    root = Path(str(resources.files("nnac_ros")))
    return [scenario_dir()] + [root / d for d in EXTRA_SCENARIO_DIRS.values()]


def list_scenarios() -> list[str]:
    """The packaged scenarios (those of the optional extras: :func:`list_extra_scenarios`)."""
    return sorted(p.stem for p in scenario_dir().glob("*.yaml"))


def list_extra_scenarios() -> dict[str, str]:
    """The scenarios of the optional extras: name -> the extra they need."""
    root = Path(str(resources.files("nnac_ros")))
    return {p.stem: extra for extra, d in EXTRA_SCENARIO_DIRS.items() for p in sorted((root / d).glob("*.yaml"))}


def resolve_scenario(name_or_path: str) -> Path:
    """A packaged scenario name (``robust``, or one of an extra's: ``mujoco-pendulum``)
    or a path to a YAML file."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p
    for d in scenario_dirs():
        cand = d / f"{name_or_path}.yaml"
        if "/" not in str(name_or_path) and cand.exists():
            return cand
    if p.is_dir():
        raise UsageError(f"scenario {name_or_path!r}: is a directory; expected a parameters file (.yaml, .yml) "
                         f"or a packaged scenario: {', '.join(list_scenarios())}")
    if p.exists():
        raise UsageError(f"scenario {name_or_path!r}: expected a parameters file ending in .yaml or .yml, "
                         f"or a packaged scenario: {', '.join(list_scenarios())}")
    raise UsageError(f"scenario {name_or_path!r}: no such file, nor a packaged scenario; "
                     f"packaged: {', '.join(list_scenarios())}")


@dataclass
class Scenario:
    """The merged, validated parameters of every node of one experiment.

    ``nodes``: the nodes that run here.  Every node's parameters are checked; the plant's
    spec (``plant_node.plant`` and what it reads) is resolved only when ``plant_node`` is
    among them, so a scenario whose plant runs elsewhere (the controller and the
    reference against an outside plant) loads where that plant is not installed."""

    name: str
    path: Path | None
    raw: dict                      # the YAML document as read (after overrides); change it with set()
    nodes: tuple = NODES
    _checked: tuple | None = field(default=None, init=False, repr=False, compare=False)   # (raw, params())

    @classmethod
    def load(cls, name_or_path: str, overrides=(), nodes=NODES) -> "Scenario":
        path = resolve_scenario(name_or_path)
        try:
            with open(path) as f:
                doc = yaml.safe_load(f) or {}
        except UnicodeDecodeError:
            raise UsageError(f"scenario {path}: not a text file; expected a ROS 2 parameters YAML") from None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
            raise UsageError(f"scenario {path}: invalid YAML{at}: {getattr(exc, 'problem', None) or exc}") from None
        if not isinstance(doc, dict):
            raise UsageError(f"scenario {path}: expected a mapping of node names")
        sc = cls(path.stem, path, doc, tuple(nodes))
        for ov in overrides:
            sc.set(ov)
        sc.params()  # validate now, with a clear message
        return sc

    def _section(self, node: str) -> dict:
        sec = self.raw.get(node) or {}
        if not isinstance(sec, dict) or ("ros__parameters" not in sec and sec):
            raise UsageError(f"scenario {self.name}: section {node!r} needs a 'ros__parameters' mapping")
        return dict(sec.get("ros__parameters") or {})

    def node_params(self, node: str) -> dict:
        """Validated parameters of ``node``: schema defaults, then ``/**``, then its own section."""
        if node not in NODE_SPECS:
            raise UsageError(f"unknown node {node!r}; nodes: {', '.join(NODES)}")
        wild = self._section(WILDCARD)
        unknown = sorted(set(wild) - set().union(*NODE_SPECS.values()))
        if unknown:
            raise UsageError(f"scenario {self.name}: unknown parameter(s) {', '.join(unknown)} under {WILDCARD} "
                             f"(a parameter of no node); known: {', '.join(sorted(set().union(*NODE_SPECS.values())))}")
        shared = {k: v for k, v in wild.items() if k in NODE_SPECS[node]}
        return validate_node_params(node, {**shared, **self._section(node)}, resolve_plant=PLANT_NODE in self.nodes)

    def params(self) -> dict[str, dict]:
        """The validated parameters of every node (checked once per content of ``raw``:
        :meth:`load` checks them, later calls reuse that)."""
        if self._checked is None or self._checked[0] is not self.raw:
            for key in self.raw:
                if key != WILDCARD and key not in NODES and key != RECORDER_NODE:
                    raise UsageError(f"scenario {self.name}: unknown section {key!r}; allowed: {WILDCARD}, "
                                     f"{', '.join(NODES)}")
            self._checked = (self.raw, {n: self.node_params(n) for n in NODES})
        return {n: dict(p) for n, p in self._checked[1].items()}

    def set(self, assignment: str) -> None:
        """Apply ``node.param=value`` (``value`` parsed as YAML); ``node`` may be
        ``all`` or ``**`` for the shared section."""
        if "=" not in assignment or "." not in assignment.split("=", 1)[0]:
            raise UsageError(f"--set {assignment!r}: expected node.param=value, e.g. controller_node.gamma_w=0.5")
        lhs, rhs = assignment.split("=", 1)
        node, param = lhs.rsplit(".", 1)
        node = WILDCARD if node in ("all", "**", WILDCARD) else node
        if node != WILDCARD and node not in NODES:
            raise UsageError(f"--set {assignment!r}: unknown node {node!r}; allowed: all, {', '.join(NODES)}")
        known = set().union(*NODE_SPECS.values()) if node == WILDCARD else set(NODE_SPECS[node])
        if param not in known:
            raise UsageError(f"--set {assignment!r}: unknown parameter {param!r} for {node}")
        try:
            value = yaml.safe_load(rhs)
        except yaml.YAMLError as exc:
            raise UsageError(f"--set {assignment!r}: the value is not valid YAML "
                             f"({getattr(exc, 'problem', None) or 'parse error'})") from None
        self.raw = copy.deepcopy(self.raw)
        self.raw.setdefault(node, {}).setdefault("ros__parameters", {})[param] = value

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.raw, sort_keys=False)

    def write(self, path: Path) -> Path:
        """Write the (overridden) scenario as a parameters file for ``--params-file``.

        Integers given where a node expects a double are written as floats, since ROS
        parameter types are strict."""
        doc = {}
        for node, sec in self.raw.items():
            vals = dict((sec or {}).get("ros__parameters") or {})
            for k, v in vals.items():
                spec = None
                for n in (NODES if node == WILDCARD else (node,)):
                    spec = NODE_SPECS.get(n, {}).get(k) or spec
                if spec is not None:
                    vals[k] = _ros_typed(spec.kind, v)
            doc[node] = {"ros__parameters": vals}
        path = Path(path)
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        return path


def _ros_typed(kind: str, v):
    if kind == "double" and isinstance(v, int) and not isinstance(v, bool):
        return float(v)
    if kind == "double_array" and isinstance(v, (list, tuple)):
        return [float(x) for x in v]
    return v
