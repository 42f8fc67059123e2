"""Plant mujoco (nnac_ros/mujoco): a MuJoCo model as the plant in the simulator, the
studies and the replay (through the network: tests/network/test_mujoco_network.py);
the bag records the model's hash and MuJoCo's version; a missing model, actuator, joint
or sensor ends ``nnac sim``, ``nnac launch`` and ``plant_node`` with exit status 2 and one
line naming it; a scenario whose plant runs elsewhere loads without the plant.

Without the optional extra (``pip install '.[mujoco]'``) the tests that need MuJoCo skip,
saying so; the others (the scenario without its plant, the message that names the extra)
run."""
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from helpers import float_bits, run_cli
from nnac_ros import interface
from nnac_ros.core import Scenario, simulate
from nnac_ros.core.plugins import PlantSpecError, make_plant
from nnac_ros.runtime.env import ros_env

try:
    import mujoco  # noqa: F401
    HAVE_MUJOCO = True
except ImportError:
    HAVE_MUJOCO = False
needs_mujoco = pytest.mark.skipif(not HAVE_MUJOCO, reason="plant mujoco needs the optional extra: "
                                                          "pip install '.[mujoco]' (No module named 'mujoco')")

ROOT = Path(__file__).resolve().parents[2]
PENDULUM = "pkg:nnac_ros/mujoco/models/pendulum.xml"
PEND = dict(mujoco_model=PENDULUM, mujoco_actuator="propeller", mujoco_output="joint:hinge", u_map="thrust")


def pendulum(**changes):
    return make_plant("mujoco", changes.pop("k", None), params={**PEND, **changes})


# -- the plant -------------------------------------------------------------------------

@needs_mujoco
def test_pendulum_closed_forms():
    """y'' of the model as written (J = 0.05 kg m^2, m g l = 0.4 * 9.81 * 0.05 N m, gear 0.1,
    friction loss 0.01 N m, damping 0.02 N m s): from rest the constrained qacc is
    (0.1 ctrl - 0.01) / J once the torque beats the friction; the thrust map is u + 0.5 u |u|."""
    p = pendulum()
    assert (p.relative_degree, p.n_states, p.guarded_states, p.k) == (2, 4, 2, (1.0, 1.0, 1.0))
    assert p.x0 == (0.0, 0.0, 0.0, 0.0) and p.output(p.x0) == 0.0
    for u in (1.0, -2.0, 3.0):
        ctrl = u + 0.5 * u * abs(u)
        assert p.ctrl(u) == ctrl
        want = (0.1 * ctrl - math.copysign(0.01, ctrl)) / 0.05
        assert p.y_r(p.x0, u) == pytest.approx(want, rel=1e-6)
    # at 1 rad, at rest, u = 0: gravity against the friction; with 1 rad/s the damping too
    x = (1.0, 0.0) + p.x0[2:]
    assert p.y_r(x, 0.0) == pytest.approx((-0.4 * 9.81 * 0.05 * math.sin(1.0) + 0.01) / 0.05, rel=1e-6)
    x = (1.0, 1.0) + p.x0[2:]
    assert p.y_r(x, 0.0) == pytest.approx((-0.4 * 9.81 * 0.05 * math.sin(1.0) - 0.02 - 0.01) / 0.05, rel=1e-6)
    # the delta record is c u - b(x, u), eq. (5)
    assert p.modelling_error(x, 0.5, 3.0) == 3.0 * 0.5 - p.y_r(x, 0.5)


@needs_mujoco
def test_integrate_is_a_pure_function_of_the_state_and_u():
    """The state (qpos, qvel, act, time, warm start) is all a step needs: the same (x, u)
    give the same bits whatever was computed in between, and 8 steps equal 4 + 4."""
    p = pendulum()
    x = p.x0
    for _ in range(50):
        x = p.integrate(x, 1.2, 0.0005, 4)
    a = p.integrate(x, -0.7, 0.0005, 8)
    p.y_r((0.3, -2.0, 1.0, 0.0), 5.0)           # other work on the same MjData in between
    p.integrate(p.x0, 3.0, 0.0005, 3)
    b = p.integrate(p.integrate(x, -0.7, 0.0005, 4), -0.7, 0.0005, 4)
    assert float_bits(a).tolist() == float_bits(b).tolist()
    assert float_bits(p.integrate(x, -0.7, 0.0005, 8)).tolist() == float_bits(a).tolist()
    assert a[p.guarded_states] == pytest.approx(50 * 4 * 0.0005 + 8 * 0.0005)      # MuJoCo's time is part of x


@needs_mujoco
def test_nothing_non_finite_reaches_mujoco_and_its_resets_are_divergence():
    """A ctrl that overflows (thrust of 1e200) is never set: NaN state; a finite u so large
    that MuJoCo resets its data (bad qacc) is a NaN state too, which the guard stops."""
    from nnac_ros.core.plant import PlantSim
    p = pendulum()
    assert all(math.isnan(v) for v in p.integrate(p.x0, 1e200, 0.0005, 4))
    assert math.isnan(p.y_r(p.x0, 1e200))
    lin = pendulum(u_map="linear")
    assert all(math.isnan(v) for v in lin.integrate(lin.x0, 1e150, 0.0005, 4))
    sim = PlantSim(lin, td=0.002, substeps=4)
    sim.step(1e150)
    assert sim.diverged
    assert not PlantSim(lin, td=0.002, substeps=4).diverged


@needs_mujoco
def test_coefficients_scale_mass_damping_and_friction_loss():
    p = pendulum()
    assert p.coefficient_names() == ["mass:arm", "damping:hinge", "frictionloss:hinge"]
    rest, moving = p.x0, (0.0, 1.0) + p.x0[2:]
    base = p.y_r(rest, 1.0)
    assert pendulum(k=(2.0, 1.0, 1.0)).y_r(rest, 1.0) == pytest.approx(base / 2, rel=1e-6)   # J doubles
    f3 = pendulum(k=(1.0, 1.0, 3.0)).y_r(rest, 1.0)
    assert f3 == pytest.approx((0.15 - 0.03) / 0.05, rel=1e-6)
    d2 = pendulum(k=(1.0, 2.0, 1.0)).y_r(moving, 0.0) - p.y_r(moving, 0.0)
    assert d2 == pytest.approx(-0.02 / 0.05, rel=1e-6)
    assert pendulum(k=(1.0, 1.0, 1.0)).y_r(moving, 0.3) == p.y_r(moving, 0.3)     # explicit nominal = nominal
    with pytest.raises(PlantSpecError, match="takes 3 coefficients"):
        pendulum(k=(1.0, 1.0))
    with pytest.raises(PlantSpecError, match="frictionloss:hinge"):
        pendulum(k=(1.0, 1.0, 0.0))


@needs_mujoco
def test_sensor_output_and_relative_degree():
    p = pendulum(mujoco_output="sensor:angle")
    x = (0.4, 0.0) + p.x0[2:]
    assert p.relative_degree == 2 and p.output(x) == 0.4 and p.y_r(x, 1.0) == pendulum().y_r(x, 1.0)
    v = pendulum(mujoco_output="sensor:rate")
    assert v.relative_degree == 1 and v.output((0.4, -0.25) + p.x0[2:]) == -0.25


@needs_mujoco
def test_arm_other_joints_held_by_their_servos():
    """The arm's elbow under the controller, every other joint held at the keyframe by its
    position servo: after the scenario's run they are still at home."""
    sc = Scenario.load("mujoco-arm-elbow")
    res = simulate(sc, 6.0)
    assert res.diverged_at is None and abs(res.y[-1] - 1.0) < 0.05
    home = (0.0, 0.0, 0.0, None, 0.0, 1.5708, 0.7854)
    for j, q in enumerate(home):
        if q is not None:
            assert abs(res.x[-1, j] - q) < 0.02, (j, res.x[-1, j])


# -- the scenarios, the simulator, the bag and the replay ---------------------------------

@needs_mujoco
@pytest.mark.parametrize("name, rms", [("mujoco-pendulum", 0.01), ("mujoco-arm-elbow", 0.005)])
def test_the_example_scenarios_track_a_unit_step(name, rms):
    res = simulate(Scenario.load(name))
    assert res.diverged_at is None
    assert res.metrics["rms_e_last5"] < rms and res.metrics["max_abs_u"] < 5.0


@needs_mujoco
def test_the_pendulum_design_passes_the_design_check():
    from nnac_ros.core.design import check_design
    rep = check_design(Scenario.load("mujoco-pendulum").params()["controller_node"])
    assert rep.ok, rep.lines()


@needs_mujoco
def test_sim_bag_records_the_model_and_replays_bit_for_bit(tmp_path):
    bag = tmp_path / "bag"
    code, out, err = run_cli(["sim", "--scenario", "mujoco-pendulum", "--duration", "1", "--bag", str(bag)])
    assert code == 0, err
    code, out, err = run_cli(["analyze", str(bag), "--replay"])
    assert code == 0 and out.startswith("replay identical"), out + err
    from nnac_ros.bag.reader import resolve_bag
    custom = interface.read_custom_data(resolve_bag(bag)[2]["custom_data"])
    env = json.loads(custom[interface.BAG_PLANT_ENVIRONMENT])
    from nnac_ros.mujoco import resolve_model, sha256_file
    assert env["mujoco"] == mujoco.__version__ and env["model"] == PENDULUM
    assert env["model_sha256"] == sha256_file(resolve_model(PENDULUM))


@needs_mujoco
def test_replay_refuses_another_model(tmp_path, monkeypatch):
    """The bag's model is a copy in the working directory; changed after the run, the replay
    refuses it: exit 2, one line naming both hashes."""
    monkeypatch.chdir(tmp_path)
    xml = resolve_model_text()
    Path("mine.xml").write_text(xml)
    bag = tmp_path / "bag"
    argv = ["sim", "--scenario", "mujoco-pendulum", "--set", "plant_node.mujoco_model=mine.xml", "--duration", "0.2"]
    assert run_cli(argv + ["--bag", str(bag)])[0] == 0
    Path("mine.xml").write_text(xml.replace('frictionloss="0.01"', 'frictionloss="0.02"'))
    code, out, err = run_cli(["analyze", str(bag), "--replay"])
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert "model differs" in err and "replay refused" in err and "mine.xml" in err


def resolve_model_text() -> str:
    from nnac_ros.mujoco import resolve_model
    return resolve_model(PENDULUM).read_text()


@needs_mujoco
def test_montecarlo_perturbs_the_documented_factors():
    from nnac_ros.studies.runner import perturbation_overrides
    sc = Scenario.load("mujoco-pendulum")
    ov = perturbation_overrides(sc, 3, 0.2)
    k = yaml.safe_load(ov[1].split("=", 1)[1])
    assert ov[1].startswith("plant_node.coefficients=") and len(k) == 3 and all(0.8 <= f <= 1.2 for f in k)
    a = simulate(Scenario.load("mujoco-pendulum", ov), 1.0)
    b = simulate(Scenario.load("mujoco-pendulum", ov[:1]), 1.0)
    assert not (float_bits(a.y) == float_bits(b.y)).all()
    from nnac_ros.studies.montecarlo import montecarlo
    s = montecarlo("mujoco-pendulum", 2, 0.2, jobs=1, duration=1.0)
    assert s["success_rate"] == 1.0 and len(s["runs"]) == 2


# -- bad input: exit 2, one line naming it ----------------------------------------------

BAD = [  # (--set values, words of the line)
    (["plant_node.mujoco_model=no_such_model.xml"], ["'mujoco_model' = 'no_such_model.xml'", "no such model file"]),
    (["plant_node.mujoco_model=pkg:no_such_package/x.xml"], ["mujoco_model", "no installed Python package"]),
    (["plant_node.mujoco_actuator=rotor"], ["'mujoco_actuator' = 'rotor'", "no actuator 'rotor'", "propeller"]),
    (["plant_node.mujoco_output=joint:knee"], ["'mujoco_output' = 'joint:knee'", "no joint 'knee'", "hinge"]),
    (["plant_node.mujoco_output=sensor:torque"], ["'mujoco_output' = 'sensor:torque'", "no sensor 'torque'", "angle"]),
    (["plant_node.mujoco_output=hinge"], ["'mujoco_output' = 'hinge'", "joint:NAME | sensor:NAME"]),
    (["plant_node.mujoco_keyframe=home"], ["'mujoco_keyframe' = 'home'", "no keyframe"]),
    (["plant_node.mujoco_qpos=[0.1, 0.2]"], ["'mujoco_qpos'", "has 2 values", "1 values"]),
    (["plant_node.coefficients=[1.0]"], ["'coefficients'", "takes 3 coefficients"]),
    (["all.relative_degree=1"], ["'plant' = 'mujoco'", "relative degree 2"]),
]


def _one_line(code, out, err, words):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, (code, out, err)
    assert len(lines) == 1 and "Traceback" not in out + err, err
    for w in words:
        assert w in lines[0], (w, lines[0])


@needs_mujoco
@pytest.mark.parametrize("cmd", ["sim", "launch"])
@pytest.mark.parametrize("sets, words", BAD, ids=[s[0].split("=")[0] + "=" + s[0].split("=")[1][:12] for s, _ in BAD])
def test_bad_model_names_exit_2_one_line(cmd, sets, words):
    argv = [cmd, "--scenario", "mujoco-pendulum"] + [a for s in sets for a in ("--set", s)]
    if cmd == "launch":
        argv += ["--no-bag", "--duration", "1"]
    code, out, err = run_cli(argv)
    _one_line(code, out, err, words)
    assert err.startswith(f"nnac {cmd}: error: plant_node: parameter "), err


def test_mujoco_parameters_of_another_plant_are_refused():
    code, out, err = run_cli(["sim", "--scenario", "robust", "--set", "plant_node.mujoco_actuator=propeller"])
    _one_line(code, out, err, ["'mujoco_actuator' = 'propeller'", "plant 'paper' does not read it"])


def test_without_the_extra_the_line_names_it(monkeypatch):
    """A plant behind an extra that is not installed: exit 2, the line says what to install."""
    from nnac_ros.core import plugins
    monkeypatch.setitem(plugins.EXTRA_PLANTS, "mujoco", ("nnac_no_such_package_for_the_test", "mujoco"))
    plugins.load_plant_factory.cache_clear()
    try:
        code, out, err = run_cli(["sim", "--scenario", "mujoco-pendulum"])
    finally:
        plugins.load_plant_factory.cache_clear()
    _one_line(code, out, err, ["'plant' = 'mujoco'", "pip install 'nnac-ros[mujoco]'"])


@needs_mujoco
@pytest.mark.slow
@pytest.mark.parametrize("sets, words", [BAD[0], BAD[2], BAD[3]], ids=["model", "actuator", "joint"])
def test_plant_node_exits_2_naming_a_missing_model_actuator_or_joint(tmp_path, sets, words):
    params = Scenario.load("mujoco-pendulum", sets, nodes=()).write(tmp_path / "params.yaml")
    p = subprocess.run([sys.executable, "-m", "plant_node", "--ros-args", "--params-file", str(params)],
                       cwd=ROOT, env=ros_env(), check=False, capture_output=True, text=True, timeout=60)
    _one_line(p.returncode, p.stdout, p.stderr, words)


# -- a scenario whose plant runs elsewhere -----------------------------------------------

def test_controller_and_reference_load_without_the_plant(tmp_path):
    """Only the controller and the reference run here: the plant (not installed) is not
    resolved, its other parameters still checked; with the plant it fails, naming it."""
    f = tmp_path / "outside.yaml"
    f.write_text("plant_node:\n  ros__parameters:\n    plant: robot_lab_plant_not_installed\n"
                 "controller_node:\n  ros__parameters:\n    mode: robust\n")
    only = ("controller_node", "reference_node")
    sc = Scenario.load(str(f), nodes=only)
    assert sc.params()["plant_node"]["plant"] == "robot_lab_plant_not_installed"
    assert sc.params()["controller_node"]["mode"] == "robust"
    sc.write(tmp_path / "p.yaml")                # the parameters file for the nodes
    with pytest.raises(ValueError, match="robot_lab_plant_not_installed.*unknown plant"):
        Scenario.load(str(f))
    with pytest.raises(ValueError, match="substeps"):
        Scenario.load(str(f), ["plant_node.substeps=0"], nodes=only)
    from nnac_ros.ros.launch import Launcher
    la = Launcher(Scenario.load(str(f), nodes=only), only=list(only), record=False, domain_id=0)
    assert la.only == list(only)


# -- the report's section ------------------------------------------------------------------

def test_report_section_states_its_study():
    """report/REPORT.md holds the section rendered from report/mujoco.json, and with the
    MuJoCo that computed it the first runs of the study give the rows recorded there."""
    from nnac_ros.report import mujoco as R
    data = json.loads((ROOT / "report" / R.JSON).read_text())
    text = (ROOT / "report" / "REPORT.md").read_text()
    assert R.section(data).strip() in text
    nominal, perturbed = data["studies"]
    assert (nominal["perturb"], perturbed["perturb"], perturbed["seeds"]) == (0.0, 0.2, 20)
    assert f"{100 * perturbed['success_rate']:.0f} % ({perturbed['tracked']} of 20)" in text
    assert perturbed["tracked"] == sum(not r["diverged"] for r in perturbed["runs"])
    if not HAVE_MUJOCO or mujoco.__version__ != data["mujoco"]:
        pytest.skip(f"re-running the study's first runs needs MuJoCo {data['mujoco']}")
    from nnac_ros.studies.montecarlo import montecarlo
    again = montecarlo(R.SCENARIO, 2, 0.2, jobs=1)
    for got, want in zip(again["runs"], perturbed["runs"]):
        assert got["rms_e_last5"] == pytest.approx(want["rms_e_last5"], rel=1e-9), (got, want)
