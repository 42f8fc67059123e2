"""The controller on the ros2_control stand-in (``nnac_ros/bench/plain_ros2_control_robot.py``,
plain rclpy: JointState of three joints at 2 ms, stamped, the middle one controlled; a
Float64MultiArray command, the last one held) through ``y_interface:=joint_state`` and
``u_interface:=float64_multi_array``, in realtime (:func:`nnac_ros.bench.ros2_control.run_ros2_control`).
Mid-run the test deactivates the controller for 0.2 s through its lifecycle services: the
robot held the last command, the run tracks after activate, and the bag replays bit for bit."""
import threading
import time

import numpy as np
import pytest
from lifecycle_msgs.srv import ChangeState
from sensor_msgs.msg import JointState

from helpers import wait_until
from nnac_ros.analysis.replay import replay
from nnac_ros.analysis.runs import load_run, run_metrics
from nnac_ros.bench.ros2_control import run_ros2_control

pytestmark = pytest.mark.slow      # the node network

DURATION = 20.0
INACTIVE_S = 0.2


def _transition(peer, client, label) -> bool:
    assert client.wait_for_service(timeout_sec=30.0), client.srv_name
    req = ChangeState.Request()
    req.transition.label = label
    future = client.call_async(req)
    peer.spin_until(future.done, 20, f"the answer to {label}")
    return future.result().success


def test_tracks_the_stand_in_through_a_deactivation_and_replays(tmp_path, peer):
    states = []
    peer.node.create_subscription(JointState, "/joint_states", states.append, 100)
    change = peer.node.create_client(ChangeState, "/controller_node/change_state")
    out = {}
    t = threading.Thread(target=lambda: out.update(run_ros2_control(tmp_path, DURATION)), daemon=True)
    t.start()
    # 13 s of the robot's time: the controller joined and tracks the step taken at 6 s, settled
    peer.spin_until(lambda: len(states) >= 6500, 60, "13 s of the robot's joint states")
    assert _transition(peer, change, "deactivate")
    n0, t0 = len(states), time.monotonic()
    wait_until(lambda: time.monotonic() - t0 >= INACTIVE_S, 5, "the inactive span", step=lambda: peer.spin_once(0.001))
    held = [m.effort[1] for m in states[n0 + 15:]]          # (commands already on their way may still land)
    assert _transition(peer, change, "activate")
    t.join(DURATION + 120)
    assert out.get("returncode") == 0 and not out["diverged"], {k: v for k, v in out.items() if k != "logs"}
    assert len(held) >= 50 and len(set(held)) == 1, held[:20]       # the robot held the last command
    assert list(states[-1].name) == ["joint1", "joint2", "joint3"]
    m = run_metrics(load_run(out["bag"]))
    assert m["diverged"] is False and m["rms_e_last5"] < 0.05, m   # (the last 5 s hold the span)
    r = replay(out["bag"])
    assert r.identical, r.message()
    assert r.compared["/u"] > 0.5 * DURATION / 0.002 * 0.5, r.compared
    assert np.isfinite(m["rms_e_last5"])
