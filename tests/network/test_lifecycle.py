"""The controller as a managed (lifecycle) node in a realtime run that ``nnac launch``
drives through the standard lifecycle services (``Launcher(lifecycle=True)``: the
controller starts with ``autostart:=false``, then configure and activate): mid-run the
test deactivates it for 0.2 s through ``/controller_node/change_state`` and activates it
again.  While it is inactive it publishes no u and the plant's input policy (hold) applies;
after activate the run tracks again, and the bag replays bit for bit across the span."""
import time

import numpy as np
import pytest
from lifecycle_msgs.srv import ChangeState, GetState
from std_msgs.msg import Float64

from helpers import Background, wait_until
from nnac_ros import interface
from nnac_ros.analysis.replay import replay
from nnac_ros.analysis.runs import load_run, run_metrics
from nnac_ros.bag import read_bag
from nnac_ros.ros.qos import DATA_QOS

pytestmark = pytest.mark.slow      # the node network

INACTIVE_S = 0.2
DURATION = 10.0
#: as the fault tests: the first-order plant in adaptive mode (helpers.Background says why)
SCENARIO = "first-order-adaptive"


def _call(peer, client, request, state=lambda: ""):
    assert client.wait_for_service(timeout_sec=20.0), client.srv_name
    future = client.call_async(request)
    peer.spin_until(future.done, 20, lambda: f"the answer of {client.srv_name}: {state()}")
    return future.result()


def _transition(peer, client, label, state) -> bool:
    req = ChangeState.Request()
    req.transition.label = label
    return _call(peer, client, req, state).success


# activate_from = deactivated (the default) on a run through the lifecycle services:
# tests/network/test_ros2_control.py, replayed bit for bit as well
@pytest.mark.parametrize("activate_from", ["initial"])
def test_deactivate_and_activate_mid_run_holds_u_then_tracks_and_replays(tmp_path, peer, activate_from):
    ys = []
    peer.node.create_subscription(Float64, interface.Y, lambda m: ys.append(m.data), DATA_QOS)
    change = peer.node.create_client(ChangeState, "/controller_node/change_state")
    get = peer.node.create_client(GetState, "/controller_node/get_state")
    # u_stop_periods: the inactive span and the services' answers (served every 0.1 s) fit in
    run = Background(SCENARIO, tmp_path, duration=DURATION, lifecycle=True,
                     overrides=["plant_node.u_stop_periods=500", f"controller_node.activate_from={activate_from}"])
    peer.spin_until(lambda: len(ys) >= 3000, 30, "6 s of plant steps with the controller active (the step settled)")
    assert _call(peer, get, GetState.Request()).current_state.label == "active"
    assert _transition(peer, change, "deactivate", run.state)
    t0 = time.monotonic()
    wait_until(lambda: time.monotonic() - t0 >= INACTIVE_S, 5, "the inactive span", step=lambda: peer.spin_once(0.001))
    assert _call(peer, get, GetState.Request()).current_state.label == "inactive", run.state()
    assert _transition(peer, change, "activate", run.state), run.state()
    res = run.join()
    assert res.code == 0, res.reason
    data = read_bag(res.bag)
    crec, prec = data[interface.CONTROLLER_RECORD], data[interface.PLANT_RECORD]
    steps = crec.field("y_step").astype(int)
    gaps = np.flatnonzero(np.diff(steps) > 1)
    # the law took no step while inactive: one gap of at least the span in its record
    big = [i for i in gaps if steps[i + 1] - steps[i] >= int(INACTIVE_S / 0.002)]
    assert len(big) == 1, (steps[gaps], steps[gaps + 1])
    first, last = steps[big[0]] + 1, steps[big[0] + 1] - 1
    # the plant's policy (hold) applied: no fresh u in the span, the last u held
    applied, ages = prec.field("u_applied"), prec.field("u_age")
    span = slice(first + 10, last)     # (u of steps answered just before may still arrive)
    assert np.all(applied[span] == applied[first + 10]) and np.all(ages[span] > 0), ages[first:last + 1]
    events = data[interface.CONTROLLER_LIFECYCLE]
    kinds = events.field("event").tolist()
    assert kinds[-2:] == [0.0, 1.0], kinds       # deactivated, activated, on record
    # how the law started again: kept (-1) or its initial state (1); the replay follows it
    assert events.field("activate_from")[-1] == {"deactivated": -1.0, "initial": 1.0}[activate_from]
    m = run_metrics(load_run(res.bag))      # (the last 5 s hold the span: tracking resumed)
    assert m["diverged"] is False and m["rms_e_last5"] < 0.05, m
    r = replay(res.bag)
    assert r.identical, r.message()


def test_nnac_launch_lifecycle_drives_the_controller_and_equals_the_simulator(tmp_path):
    """``nnac launch --lifecycle`` (lockstep): the controller starts unconfigured, the
    launcher configures and activates it through its services, and the run is the
    offline simulator's bit for bit."""
    import subprocess
    import sys

    from helpers import assert_bag_equals_sim_step_by_step
    from nnac_ros.core import Scenario, simulate
    bag = tmp_path / "bag"
    p = subprocess.run([sys.executable, "-m", "nnac_ros.cli", "launch", "--scenario", "robust", "--duration", "0.5",
                        "--lifecycle", "--bag", str(bag)], capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "nnac launch: ok" in p.stdout
    assert_bag_equals_sim_step_by_step(bag, simulate(Scenario.load("robust"), duration=0.5))
