"""Plants as plug-ins (nnac_ros.core.plugins): a plant named as ``module:Class`` (test
modules written here, on sys.path) or by an entry point of ``nnac_ros.plants`` (the
example package under examples/, pip-installed into a directory of this session); the
bad ones end ``nnac sim``, ``nnac launch`` and ``plant_node`` with exit status 2 and one
line naming the plant; a lockstep network run of a plug-in equals ``nnac sim`` bit for
bit; a plant without ``y_r`` records Delta as NaN and the analysis copes."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from helpers import assert_bag_is_sim_bit_for_bit, assert_lockstep_network_is_sim, float_bits, run_cli
from nnac_ros.core import Scenario, simulate
from nnac_ros.core.plant import FirstOrderPlant, PaperPlant, Plant
from nnac_ros.core.plugins import GROUP, PluginPlant, entry_point_plants, load_plant_factory, make_plant, on_python_path
from nnac_ros.runtime.env import ros_env

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "nnac_example_plants"
SCEN_R2 = EXAMPLE / "scenarios" / "aeropendulum-robust.yaml"
SCEN_R3 = EXAMPLE / "scenarios" / "aeropendulum-lag-robust.yaml"

PLUGS = '''
import math
from nnac_ros.core.plant import Plant


class Oscillator(Plant):
    """r = 2, with the true b(x, u) and two coefficients."""
    n_states = 2
    relative_degree = 2
    k = (1.0, 0.5)

    def __init__(self, k=None):
        if k is not None:
            self.k = tuple(k)

    def dynamics(self, x, u):
        return (x[1], -self.k[0] * x[0] - self.k[1] * x[1] + 2.0 * u + 0.3 * math.tanh(u))

    def output(self, x):
        return x[0]

    def y_r(self, x, u):
        return self.dynamics(x, u)[1]


class Duck:
    """No base class, no y_r: Delta is not known."""
    n_states = 2
    relative_degree = 2

    def dynamics(self, x, u):
        return (x[1], -x[0] - x[1] + 2.0 * u + 0.3 * math.tanh(u))

    def output(self, x):
        return x[0]


class NoDynamics(Plant):
    n_states = 2
    relative_degree = 2

    def output(self, x):
        return x[0]


class NoOutput:
    n_states = 2
    relative_degree = 2

    def dynamics(self, x, u):
        return (x[1], u)


class NoStates:
    relative_degree = 2

    def dynamics(self, x, u):
        return (x[1], u)

    def output(self, x):
        return x[0]


class WrongLength(Plant):
    n_states = 2
    relative_degree = 2

    def dynamics(self, x, u):
        return (u,)

    def output(self, x):
        return x[0]


class Refuses(Plant):
    n_states = 2
    relative_degree = 2

    def __init__(self, k=None):
        raise ValueError("mass must be > 0")


class Raises(Plant):
    n_states = 2
    relative_degree = 2

    def dynamics(self, x, u):
        return (x[1], u / x[0])

    def output(self, x):
        return x[0]


NOT_A_CLASS = 3
'''


@pytest.fixture(scope="session")
def plugdir(tmp_path_factory):
    """Test plug-in modules on sys.path (and on PYTHONPATH for the node processes)."""
    d = tmp_path_factory.mktemp("plugs")
    (d / "nnac_test_plugs.py").write_text(PLUGS)
    (d / "nnac_test_broken.py").write_text("def f(:\n")
    with on_python_path(d):
        yield d


@pytest.fixture(scope="session")
def example(tmp_path_factory):
    """The example package, installed with pip (as docs/plants.md says, into a directory of
    this session rather than the venv) and put on sys.path and PYTHONPATH: its entry
    points are then found as those of any installed package."""
    base = tmp_path_factory.mktemp("example")
    src, site = base / "src", base / "site"
    shutil.copytree(EXAMPLE, src, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    p = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--quiet", "--target", str(site),
                        str(src)], check=False, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    with on_python_path(site):
        yield site


def _scenario_file(tmp_path, plant, name="plug", extra=None) -> Path:
    doc = {"plant_node": {"ros__parameters": {"plant": plant, "initial_state": [0.0, 0.0]}},
           "controller_node": {"ros__parameters": {"mode": "robust"}}}
    for node, vals in (extra or {}).items():
        doc.setdefault(node, {"ros__parameters": {}})["ros__parameters"].update(vals)
    f = tmp_path / f"{name}.yaml"
    f.write_text(yaml.safe_dump(doc))
    return f


# -- resolution ------------------------------------------------------------------------

def test_builtin_names_resolve_to_the_builtin_plants():
    assert type(make_plant("paper")) is PaperPlant and not make_plant("paper").unmodelled
    assert make_plant("paper_unmodelled").n_states == 3
    assert type(make_plant("first_order")) is FirstOrderPlant
    k = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert make_plant("paper", k).k == k


def test_module_class_plant_runs_in_the_simulator(plugdir, tmp_path):
    assert load_plant_factory("nnac_test_plugs:Oscillator").__name__ == "Oscillator"
    sc = Scenario.load(str(_scenario_file(tmp_path, "nnac_test_plugs:Oscillator")),
                       ["plant_node.coefficients=[2.0, 0.7]"])
    res = simulate(sc, 2.0)
    assert res.diverged_at is None and res.steps == 1000
    plant = make_plant("nnac_test_plugs:Oscillator", (2.0, 0.7))
    want = [2.0 * u - plant.y_r(tuple(x), u) for x, u in zip(res.x, res.u)]
    assert np.array_equal(float_bits(res.delta), float_bits(want)), "Delta = c u - b(x, u) of the plug-in, bit for bit"


def test_a_plant_without_y_r_records_nan_delta_and_the_analysis_copes(plugdir, tmp_path):
    plant = make_plant("nnac_test_plugs:Duck")
    assert isinstance(plant, PluginPlant) and isinstance(plant, Plant)
    scen = _scenario_file(tmp_path, "nnac_test_plugs:Duck")
    res = simulate(Scenario.load(str(scen)), 2.0)
    assert res.diverged_at is None and np.isnan(res.delta).all() and np.isfinite(res.y).all()
    bag, plots = tmp_path / "bag", tmp_path / "plots"
    code, out, err = run_cli(["sim", "--scenario", str(scen), "--duration", "2", "--bag", str(bag)])
    assert code == 0, err
    code, out, err = run_cli(["analyze", str(bag), "--plots", str(plots)])
    assert code == 0, err
    assert "Traceback" not in out + err and (plots / "adaptive_vs_delta.png").is_file(), out + err
    code, out, err = run_cli(["analyze", str(bag), "--replay"])
    assert code == 0, out + err


def test_entry_points_of_the_installed_example(example):
    eps = entry_point_plants()
    assert {"aeropendulum", "aeropendulum_lag"} <= set(eps), f"entry points of {GROUP}: {sorted(eps)}"
    cls = load_plant_factory("aeropendulum")
    assert cls.__name__ == "AeroPendulum" and cls.__module__ == "nnac_example_plants.plants"
    assert load_plant_factory("nnac_example_plants.plants:AeroPendulum") is cls     # the same class both ways
    assert make_plant("aeropendulum_lag").relative_degree == 3
    code, _, err = run_cli(["sim", "--set", "plant_node.plant=aeropendulm"])
    assert code == 2 and "aeropendulm" in err and "aeropendulum_lag" in err, err   # the error lists what is installed


@pytest.mark.parametrize("scen, r", [(SCEN_R2, 2), (SCEN_R3, 3)])
def test_example_scenarios_track_a_unit_step(example, scen, r):
    sc = Scenario.load(str(scen))
    assert sc.params()["plant_node"]["relative_degree"] == r
    res = simulate(sc)
    m = res.metrics
    assert res.diverged_at is None, res.diverged_at
    assert m["max_abs_e_last5"] < 0.02, m["max_abs_e_last5"]
    assert abs(res.y[-1] - 1.0) < 0.02 and m["overshoot_pct"] < 10.0, (res.y[-1], m["overshoot_pct"])
    assert np.isfinite(res.delta).all()


def test_the_relative_degree_3_example_passes_the_design_check(example):
    from nnac_ros.core.design import check_design
    rep = check_design(Scenario.load(str(SCEN_R3)).params()["controller_node"])
    assert rep.ok, rep.lines()


# -- bad plug-ins: exit 2, one line naming the plant -----------------------------------

# (plant spec, extra --set values, words the error line must contain)
BAD = [
    ("nnac_no_such_module:Plant", [], ["nnac_no_such_module:Plant", "cannot import module 'nnac_no_such_module'"]),
    ("nnac_test_broken:Plant", [], ["nnac_test_broken:Plant", "cannot import", "SyntaxError"]),
    ("nnac_test_plugs:Nope", [], ["nnac_test_plugs:Nope", "no attribute 'Nope'"]),
    ("nnac_test_plugs:NOT_A_CLASS", [], ["NOT_A_CLASS", "not a plant class"]),
    ("nnac_test_plugs:NoDynamics", [], ["NoDynamics", "lacks", "dynamics(x, u)"]),
    ("nnac_test_plugs:NoOutput", [], ["NoOutput", "lacks", "output(x)"]),
    ("nnac_test_plugs:NoStates", [], ["NoStates", "n_states"]),
    ("nnac_test_plugs:WrongLength", [], ["WrongLength", "returned 1 values", "n_states = 2"]),
    ("nnac_test_plugs:Refuses", [], ["Refuses", "mass must be > 0"]),
    ("nnac_test_plugs:Raises", [], ["Raises", "ZeroDivisionError"]),
    ("nnac_test_plugs:Oscillator", ["plant_node.coefficients=[1, 2, 3]"],
     ["nnac_test_plugs:Oscillator", "takes 2 coefficients", "'coefficients' has 3"]),
    ("nnac_test_plugs:Oscillator", ["all.relative_degree=1"], ["nnac_test_plugs:Oscillator", "relative degree 2"]),
    ("nnac_test_plugs:Oscillator", ["plant_node.initial_state=[0.0]"], ["initial_state has 1 values"]),
    ("no_such_plant", [], ["no_such_plant", "unknown plant", "paper", "module:Class"]),
    (":Plant", [], ["':Plant'", "expected module:Class"]),
]


def _check_one_line(code, out, err, words):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, (code, out, err)
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert "Traceback" not in out + err


@pytest.mark.parametrize("cmd", ["sim", "launch"])
@pytest.mark.parametrize("spec, sets, words", BAD, ids=[f"{s} {' '.join(x)}".strip() for s, x, _ in BAD])
def test_bad_plugin_is_one_line_and_exit_2(plugdir, tmp_path, cmd, spec, sets, words):
    argv = [cmd, "--scenario", str(_scenario_file(tmp_path, spec))]
    for s in sets:
        argv += ["--set", s]
    if cmd == "launch":
        argv += ["--no-bag", "--duration", "1"]
    code, out, err = run_cli(argv)
    _check_one_line(code, out, err, words)
    assert err.startswith(f"nnac {cmd}: error: plant_node: parameter 'plant' = "), err


@pytest.mark.slow
@pytest.mark.parametrize("spec, sets, words", [BAD[0], BAD[4], BAD[10]], ids=["not-importable", "incomplete",
                                                                             "coefficients"])
def test_plant_node_exits_2_naming_a_bad_plugin(plugdir, tmp_path, spec, sets, words):
    sc = Scenario.load("robust")
    sc.raw = yaml.safe_load(_scenario_file(tmp_path, spec).read_text())
    for s in sets:
        sc.set(s)
    params = sc.write(tmp_path / "params.yaml")
    p = subprocess.run([sys.executable, "-m", "plant_node", "--ros-args", "--params-file", str(params)],
                       cwd=ROOT, env=ros_env(), check=False, capture_output=True, text=True, timeout=60)
    _check_one_line(p.returncode, p.stdout, p.stderr, words)


# -- through the network: lockstep equals the simulator bit for bit ----------------------

@pytest.mark.slow
def test_nnac_launch_of_the_example_equals_nnac_sim(example, tmp_path):
    """The commands of docs/plants.md: ``nnac launch`` and ``nnac sim --bag`` of the example's
    relative-degree-2 scenario give the same trajectory, bit for bit."""
    bag = tmp_path / "launch"
    env = dict(ros_env(), ROS_DOMAIN_ID=os.environ["ROS_DOMAIN_ID"])
    p = subprocess.run([sys.executable, "-m", "nnac_ros.cli", "launch", "--scenario", str(SCEN_R2), "--duration", "2",
                        "--bag", str(bag)], cwd=ROOT, env=env, check=False, capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stdout + p.stderr
    res = simulate(Scenario.load(str(SCEN_R2)), 2.0)
    assert res.steps == 1000
    assert_bag_is_sim_bit_for_bit(bag, res)


@pytest.mark.slow
@pytest.mark.parametrize("spec, sets", [("aeropendulum_lag", []), ("nnac_test_plugs:Duck", []),
                                        ("nnac_test_plugs:Oscillator", ["plant_node.coefficients=[2.0, 0.7]"])],
                         ids=["entry-point-r3", "no-y_r", "coefficients"])
def test_lockstep_network_equals_the_simulator_for_plugins(example, plugdir, tmp_path, spec, sets):
    """Entry point (r = 3), module:Class without y_r (Delta NaN), and coefficients that
    reach plant_node from the parameters file."""
    scen = SCEN_R3 if spec == "aeropendulum_lag" else _scenario_file(tmp_path, spec)
    res = simulate(Scenario.load(str(scen), sets), 1.0)
    assert_lockstep_network_is_sim(Scenario.load(str(scen), sets), 1.0, tmp_path / "bag", res)


def test_plugin_loading_keeps_the_core_ros_free(example):
    code = ("import sys; from nnac_ros.core.plugins import make_plant; "
            "p = make_plant('aeropendulum'); assert p.n_states == 2; "
            "from nnac_ros.core import Scenario, simulate; "
            f"simulate(Scenario.load({str(SCEN_R2)!r}), 0.1); "
            "assert 'rclpy' not in sys.modules, 'rclpy imported'")
    p = subprocess.run([sys.executable, "-c", code], check=False, env=dict(os.environ), capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr


def test_the_readme_add_a_plant_example_runs(tmp_path, monkeypatch):
    """The class and the scenario of "Add a plant" (docs/plants.md), as written there."""
    import re
    text = (ROOT / "docs" / "plants.md").read_text()
    sec = text[text.index("## Add a plant"):]
    sec = sec[:sec.index("\n## ", 1)]
    # the first of each
    blocks = {lang: body for lang, body in reversed(re.findall(r"```(\w+)\n(.*?)```", sec, re.DOTALL))}
    (tmp_path / "my_plants.py").write_text(blocks["python"])
    (tmp_path / "pendulum.yaml").write_text(blocks["yaml"])
    monkeypatch.syspath_prepend(str(tmp_path))
    res = simulate(Scenario.load(str(tmp_path / "pendulum.yaml")))
    assert res.diverged_at is None and res.metrics["max_abs_e_last5"] < 0.02, res.metrics["max_abs_e_last5"]
