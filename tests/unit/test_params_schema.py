"""The parameter schema is the one source of defaults, types, ranges and read-only flags:
the packaged scenarios keep their effective values, the core's parameter objects take
their fields from it, ``retune`` its read-only set, the node-only knobs stay out of the
core's computations, and every value is checked by the schema alone."""
import json
import re
from dataclasses import fields
from pathlib import Path

import pytest

from nnac_ros.core import ControllerParams, ReferenceParams, Scenario, paramspec, simulate
from nnac_ros.core import node_params as knobs
from nnac_ros.core.controller import LevantController, RobustAdaptiveController
from nnac_ros.core.params import CONTROLLER_LAW, NODE_SCHEMAS, NODE_SPECS, REFERENCE_SIGNAL
from nnac_ros.core.scenario import list_scenarios, resolve_scenario

TESTS = Path(__file__).resolve().parents[1]
CORE = TESTS.parent / "nnac_ros" / "core"
#: Scenario.load(name).params() of every packaged scenario, as they were when the files
#: still restated the defaults (arrays as lists; ints and floats kept apart)
GOLDEN = json.loads((TESTS / "scenario_params.json").read_text())


def _plain(params: dict) -> dict:
    return {node: {k: list(v) if isinstance(v, tuple) else v for k, v in sorted(d.items())}
            for node, d in params.items()}


@pytest.mark.parametrize("name", list_scenarios())
def test_packaged_scenario_effective_values_unchanged(name):
    now = _plain(Scenario.load(name).params())
    want = GOLDEN[name]
    diff = {(node, k): (want[node].get(k), now[node].get(k)) for node in want for k in set(want[node]) | set(now[node])
            if json.dumps(want[node].get(k)) != json.dumps(now[node].get(k))}
    assert not diff, diff


def test_golden_covers_every_packaged_scenario():
    assert sorted(GOLDEN) == list_scenarios()


@pytest.mark.parametrize("name", list_scenarios())
def test_packaged_scenarios_restate_no_default(name):
    """A scenario writes its choice of law and plant, and what differs from the schema."""
    raw = Scenario.load(name).raw
    for sec, body in raw.items():
        node = "plant_node" if sec == "/**" else sec
        for k, v in body["ros__parameters"].items():
            if (node, k) in (("plant_node", "plant"), ("controller_node", "mode")):
                continue
            assert NODE_SPECS[node][k].check(v, node) != NODE_SPECS[node][k].value, (name, sec, k)
    assert "mode" in raw["controller_node"]["ros__parameters"] and "plant" in raw["plant_node"]["ros__parameters"]


@pytest.mark.parametrize("cls, schema", [(ControllerParams, CONTROLLER_LAW), (ReferenceParams, REFERENCE_SIGNAL)])
def test_parameter_objects_take_fields_and_defaults_from_the_schema(cls, schema):
    assert [f.name for f in fields(cls)] and {f.name for f in fields(cls)} == set(schema.specs)
    p = cls()
    for f in fields(cls):
        assert getattr(p, f.name) == schema.default(f.name), f.name
        assert type(getattr(p, f.name)) is type(schema.default(f.name)), f.name


def test_node_schemas_extend_the_objects_schemas_with_the_same_specs():
    for node, obj in (("controller_node", CONTROLLER_LAW), ("reference_node", REFERENCE_SIGNAL)):
        for name, spec in obj.specs.items():
            assert NODE_SPECS[node][name] is spec, (node, name)
    assert NODE_SPECS["recorder_node"]["plant"].choices == NODE_SPECS["plant_node"]["plant"].choices


def test_objects_are_checked_and_coerced_when_made():
    p = ControllerParams(gamma_w=1, nl_num=[18, 16, 12], hidden=20.0)
    assert p.gamma_w == 1.0 and type(p.gamma_w) is float and p.nl_num == (18.0, 16.0, 12.0)
    assert type(p.hidden) is int
    with pytest.raises(ValueError, match=r"controller_node: parameter 'u_min' = 5.0 must be < u_max = 1.0"):
        ControllerParams(u_min=5.0, u_max=1.0)
    with pytest.raises(ValueError, match=r"reference_node: parameter 'frequency'.*allowed: double \[1e-06"):
        ReferenceParams(frequency=0.0)
    with pytest.raises(ValueError, match="filter_num"):
        ReferenceParams(filter_num=(1.0, 2.0))


def test_retune_refuses_exactly_the_read_only_parameters():
    assert CONTROLLER_LAW.read_only == {"mode", "td", "c", "relative_degree", "nl_num", "nl_den", "nad_num",
                                        "nad_den", "t_num", "hidden", "n1", "weight_scale", "seed", "phi0"}
    base = Scenario.load("robust").params()["controller_node"]
    c = RobustAdaptiveController(ControllerParams.from_dict(base))
    lev = LevantController(ControllerParams(mode="smc"))
    for name in sorted(CONTROLLER_LAW.read_only):
        for ctrl in (c, lev):
            with pytest.raises(ValueError, match=rf"{name} cannot change at run time"):
                ctrl.retune(**{name: getattr(ctrl.p, name)})
    c.retune(gamma_w=0.5, u_max=50.0)
    assert c.p.gamma_w == 0.5 and c.p.u_max == 50.0
    with pytest.raises(ValueError, match="u_min"):
        c.retune(u_min=60.0)
    assert c.p.u_max == 50.0 and c.p.u_min == -100.0


def test_node_only_knobs_are_not_read_by_the_core():
    """The core's computations never read a node-only knob (the scenario reader and the
    schema itself know them, to check the files that carry them)."""
    names = set(knobs.SHARED) | set(knobs.PLANT) | set(knobs.CONTROLLER) | set(knobs.RECORDER)
    skip = {"params.py", "node_params.py", "paramspec.py", "scenario.py", "__init__.py"}
    for f in sorted(CORE.glob("*.py")):
        if f.name in skip:
            continue
        text = f.read_text()
        for n in names:
            assert not re.search(rf"""\[["']{n}["']\]|get\(["']{n}["']""", text), (f.name, n)
    core_names = set().union(*(s.specs for s in (CONTROLLER_LAW, REFERENCE_SIGNAL)))
    assert not names & core_names


def test_every_value_is_checked_by_the_schema_once_per_boundary(monkeypatch):
    """Offline, the scenario's values are checked when the file is read, and each object
    of the core once when it is made (it was five times for the controller's)."""
    calls = []
    orig = paramspec.Schema.validate

    def counting(self, values, **kw):
        calls.append(self.node)
        return orig(self, values, **kw)

    monkeypatch.setattr(paramspec.Schema, "validate", counting)
    sc = Scenario.load("robust", ["controller_node.gamma_w=0.5"])
    assert sorted(calls) == ["controller_node", "plant_node", "reference_node"]
    calls.clear()
    simulate(sc, 0.01)
    assert sorted(calls) == ["controller_node", "reference_node"]


def test_scenario_set_rechecks():
    sc = Scenario.load("robust")
    assert sc.params()["controller_node"]["gamma_w"] == 0.9
    sc.set("controller_node.gamma_w=0.25")
    assert sc.params()["controller_node"]["gamma_w"] == 0.25
    sc.set("controller_node.u_min=500")
    with pytest.raises(ValueError, match="u_min"):
        sc.params()


def test_packaged_files_name_no_value_twice():
    """Each packaged file writes a parameter at most once (a value that is the schema's
    default is the schema's to state)."""
    for name in list_scenarios():
        text = resolve_scenario(name).read_text()
        keys = re.findall(r"^    (\w+):", text, re.M)
        assert len(keys) == len(set(keys)), name


def test_runtime_validation_uses_the_schema_and_the_node_values():
    from rclpy.parameter import Parameter

    from nnac_ros.ros.paramdecl import install_runtime_validation

    class Node:
        params = NODE_SCHEMAS["controller_node"].validate({})

        def add_on_set_parameters_callback(self, cb):
            self.cb = cb

    node, applied = Node(), []
    install_runtime_validation(node, "controller_node", applied.append)
    r = node.cb([Parameter("gamma_w", Parameter.Type.DOUBLE, -1.0)])
    assert not r.successful and "gamma_w" in r.reason and "allowed" in r.reason
    r = node.cb([Parameter("u_min", Parameter.Type.DOUBLE, 200.0)])
    assert not r.successful and "u_min" in r.reason and "u_max" in r.reason
    r = node.cb([Parameter("gamma_w", Parameter.Type.DOUBLE, 0.5)])
    assert r.successful and applied == [{"gamma_w": 0.5}]
