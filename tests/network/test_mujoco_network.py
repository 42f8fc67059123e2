"""Plant mujoco through the node network: a lockstep run is bit-identical to ``nnac sim``,
a realtime run holds the latest u and replays bit for bit (the plant itself, its
parameters and plant_node alone: tests/nodes/test_mujoco.py).  Without the optional extra
(``pip install '.[mujoco]'``) the module skips, saying so."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import assert_lockstep_network_is_sim
from nnac_ros import interface
from nnac_ros.core import Scenario, simulate
from nnac_ros.runtime.env import ros_env

pytest.importorskip("mujoco", reason="plant mujoco needs the optional extra: pip install '.[mujoco]'")
pytestmark = pytest.mark.slow      # every test here runs the node network

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name, duration", [("mujoco-pendulum", 2.0), ("mujoco-arm-elbow", 1.0)])
def test_lockstep_network_equals_nnac_sim(tmp_path, name, duration):
    res = simulate(Scenario.load(name), duration)
    assert_lockstep_network_is_sim(Scenario.load(name), duration, tmp_path / "bag", res)
    from nnac_ros.analysis.replay import replay
    rep = replay(tmp_path / "bag")
    assert rep.identical, rep.message()
    assert interface.BAG_PLANT_ENVIRONMENT in rep.custom_data     # the recorder's, from the parameters file


def test_realtime_run_holds_the_latest_u_and_replays_bit_for_bit(tmp_path):
    bag = tmp_path / "rt"
    env = dict(ros_env(), ROS_DOMAIN_ID=os.environ["ROS_DOMAIN_ID"])
    p = subprocess.run([sys.executable, "-m", "nnac_ros.cli", "launch", "--scenario", "mujoco-pendulum", "--mode",
                        "realtime", "--duration", "3", "--bag", str(bag)], cwd=ROOT, env=env, check=False,
                       capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stdout + p.stderr
    from nnac_ros.analysis.replay import replay
    rep = replay(bag)
    assert rep.identical, rep.message()
    from nnac_ros.analysis.runs import load_run
    run = load_run(bag)
    assert run.timing == "realtime" and run.steps >= 1400 and run.u_age is not None
