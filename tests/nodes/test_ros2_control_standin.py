"""The ros2_control stand-in (``nnac_ros/bench/plain_ros2_control_robot.py``), plain rclpy
with no nnac import: JointState of three joints every 2 ms, stamped, the middle one the
paper's plant; the middle entry of a Float64MultiArray command is joint2's effort, the
last command held."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from nnac_ros.runtime.env import ros_env

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "nnac_ros" / "bench" / "plain_ros2_control_robot.py"

pytestmark = pytest.mark.slow      # a node process


def test_the_stand_in_imports_nothing_of_nnac():
    text = ROBOT.read_text()
    assert "nnac" not in "".join(ln for ln in text.splitlines() if ln.startswith(("import", "from")))


def test_joint_states_every_2_ms_stamped_and_the_middle_command_held(peer):
    got = []
    peer.node.create_subscription(JointState, "/joint_states", got.append, 10)
    cmd = peer.node.create_publisher(Float64MultiArray, "/nnac_effort_controller/commands", 10)
    proc = subprocess.Popen([sys.executable, str(ROBOT), "--duration", "3"], cwd=ROOT, env=ros_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        peer.spin_until(lambda: len(got) >= 50, 30, "50 JointState messages")
        n0 = len(got)
        cmd.publish(Float64MultiArray(data=[7.0, -0.25, 7.0]))     # joint2's effort; the others ignored
        peer.spin_until(lambda: any(m.effort[1] == -0.25 for m in got[n0:]), 20, "the command applied")
        applied = next(i for i in range(n0, len(got)) if got[i].effort[1] == -0.25)
        peer.spin_until(lambda: len(got) >= applied + 200, 20, "200 more messages")
        later = got[applied:applied + 200]
        assert all(list(m.name) == ["joint1", "joint2", "joint3"] for m in later)
        assert all(m.effort[1] == -0.25 and m.effort[0] == 0.0 and m.position[0] == 0.0 for m in later)  # held
        stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in got])
        dt = np.diff(stamps)
        assert np.all(dt > 0) and abs(np.median(dt) - 0.002) < 0.0002, np.median(dt)
        assert later[-1].velocity[1] != later[0].velocity[1]          # joint2 moves under the effort
    finally:
        out = proc.communicate(timeout=30)[0]
    summary = json.loads(out.strip().splitlines()[-1])
    assert proc.returncode in (0, 3) and summary["steps"] > 0, out
