"""``nnac play``: a bag republished by a subprocess arrives complete, in order, with its values."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import end_ros_test
from nnac_ros import interface
from nnac_ros.bag import BagWriter, TopicInfo, read_bag, write_sim_bag
from nnac_ros.core import Scenario, simulate
from nnac_ros.runtime.env import ros_env

REPO = Path(__file__).resolve().parents[2]


def _sim_bag(tmp_path: Path, steps: int = 200) -> Path:
    sc = Scenario.load("robust")
    res = simulate(sc, duration=steps * sc.params()["plant_node"]["td"])
    assert res.steps == steps
    return write_sim_bag(tmp_path / "robust200", res)


def test_playlist_order_and_synthesised_clock(tmp_path):
    from nnac_ros.bag import encode_clock
    from nnac_ros.ros.play import load_playlist

    bag = tmp_path / "noclock"
    with BagWriter(bag, [TopicInfo.float64(interface.Y), TopicInfo.float64(interface.U)]) as w:
        for k in range(5):
            w.write_float64(interface.Y, float(k), 1000 + 10 * k)
            w.write_float64(interface.U, -float(k), 1000 + 10 * k + 3)
    pl = load_playlist(bag, [interface.Y])
    assert pl.names == [interface.Y, interface.CLOCK_TOPIC] and pl.topics[interface.CLOCK_TOPIC] == interface.CLOCK
    kinds = [pl.names[j] for j in pl.topic_index]
    assert kinds == [interface.CLOCK_TOPIC, interface.Y] * 5               # a clock just before each time
    assert list(pl.log_time_ns) == [t for k in range(5) for t in (1000 + 10 * k,) * 2]
    assert pl.payloads[0] == encode_clock(1000)
    assert len(load_playlist(bag, clock=False)) == 10
    with pytest.raises(Exception, match="/nope"):
        load_playlist(bag, ["/nope"])


@pytest.mark.slow
def test_play_subprocess_delivers_every_message(tmp_path):
    rclpy = pytest.importorskip("rclpy")
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    bag = _sim_bag(tmp_path)
    want = read_bag(bag, [interface.Y])[interface.Y].values
    assert len(want) == 200
    domain = int(os.environ["ROS_DOMAIN_ID"])
    env = ros_env(domain_id=domain)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = executor = proc = None
    got: list[float] = []
    try:
        node = rclpy.create_node("nnac_test_play", context=ctx, start_parameter_services=False,
                                 enable_rosout=False)
        qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                         history=HistoryPolicy.KEEP_LAST, depth=1000)
        node.create_subscription(Float64, interface.Y, lambda m: got.append(m.data), qos)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        proc = subprocess.Popen(
            [sys.executable, "-m", "nnac_ros.ros.play", str(bag), "--rate", "10", "--topics", interface.Y,
             "--wait-subscribers", "1", "--wait-timeout", "30"],
            env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 45.0
        while len(got) < len(want) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if proc.poll() is not None and proc.returncode != 0:
                break
        out, err = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
        assert proc.returncode == 0, f"play exited {proc.returncode}:\n{out}\n{err}"
        end = time.monotonic() + 1.0          # nothing more may arrive after the last one
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    finally:
        end_ros_test(proc, executor, node, ctx)
    assert "ROS_DOMAIN_ID=%d" % domain in out
    assert f"published={2 * len(want)}" in out          # /y and the bag's /clock
    np.testing.assert_array_equal(np.array(got), want)   # every message, in order, exact values
