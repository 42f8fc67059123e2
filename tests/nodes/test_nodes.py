"""Each node alone, against a test publisher and subscriber in a private rclpy context
(the ``peer`` fixture)."""
import math
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, String

from helpers import run_node_with_params
from nnac_ros import interface
from nnac_ros.core import Scenario, simulate
from nnac_ros.ros.qos import DATA_QOS, READY_QOS

N = 150

pytestmark = pytest.mark.slow       # every test here starts a node process


@pytest.fixture(scope="module")
def run():
    return simulate(Scenario.load("robust"), duration=N * 0.002)


def _f(v):
    m = Float64()
    m.data = float(v)
    return m


def _controller_with_peer_as_plant_and_reference(peer, start, *ros_args):
    """Start controller_node with the peer as its plant (publishing /y, collecting /u)
    and its reference; return (the u received, the /y publisher, the reference
    publishers, the process) once the node has made its handshake (/nnac/ready, from when
    it takes inputs) and every topic is matched both ways (a sample sent before its reader
    matched would be lost for good)."""
    node = peer.node
    got = []
    sub_u = node.create_subscription(Float64, interface.U, lambda m: got.append(m.data), DATA_QOS)
    pub_y = node.create_publisher(Float64, interface.Y, DATA_QOS)
    pub_r = [node.create_publisher(Float64, t, DATA_QOS) for t in interface.reference_topics(2)]
    ready = []
    node.create_subscription(String, interface.READY, lambda m: ready.append(m.data), READY_QOS)
    proc = start("controller_node", *ros_args)
    peer.spin_until(lambda: "controller_node" in ready and sub_u.get_publisher_count() >= 1
                    and all(p.get_subscription_count() >= 1 for p in [pub_y, *pub_r]), 20,
                    "the controller's handshake and its topics matched")
    return got, pub_y, pub_r, proc


def test_controller_node_alone(peer, start, run):
    got, pub_y, pub_r, _ = _controller_with_peer_as_plant_and_reference(peer, start, "-p", "use_sim_time:=true")
    for k in range(N):
        for i, p in enumerate(pub_r):      # reference first, as it runs ahead in the network
            p.publish(_f(run.ref[k, i]))
        pub_y.publish(_f(run.y[k]))
        peer.spin_until(lambda k=k: len(got) > k, 20, f"u of step {k}")
    np.testing.assert_array_equal(np.array(got), run.u)


def test_controller_in_realtime_holds_bad_inputs_and_reports_them(peer, start, run):
    """Non-finite or out-of-bound y and reference samples (the peer is the plant and the
    reference): every u stays finite, the u of a bad step is the last valid one, the node
    counts and says it.  (In realtime the controller pairs by sequence number: the inputs
    come from the one writer of each topic, as from a real plant and reference.)"""
    got, pub_y, pub_r, proc = _controller_with_peer_as_plant_and_reference(peer, start, "-p", "timing:=realtime")
    bad_y, bad_yd = {20: math.nan, 40: math.inf, 41: 1e12}, {60: -math.inf, 80: math.nan}
    for k in range(100):
        for i, p in enumerate(pub_r):
            p.publish(_f(bad_yd.get(k, run.ref[k, 0]) if i == 0 else run.ref[k, i]))
        pub_y.publish(_f(bad_y.get(k, run.y[k])))
        peer.spin_until(lambda k=k: len(got) > k, 20, f"u of step {k}")
    u = np.array(got)
    assert np.all(np.isfinite(u))
    np.testing.assert_array_equal(u[:20], run.u[:20])           # good inputs: the offline law exactly
    for k in (*bad_y, *bad_yd):
        assert u[k] == u[k - 1], k                              # a bad step holds the last valid u
    proc.send_signal(2)
    out, _ = proc.communicate(timeout=20)
    assert "invalid input (non-finite or |value| > input_bound" in out and "adaptation frozen" in out
    assert f"{len(bad_y) + len(bad_yd)} invalid inputs" in out, out[-2000:]


def test_plant_node_alone(peer, start, run):
    node = peer.node
    ys = []
    node.create_subscription(Float64, interface.Y, lambda m: ys.append(m.data), DATA_QOS)
    node.create_subscription(Clock, interface.CLOCK_TOPIC, lambda m: None, DATA_QOS)   # as the reference would
    ready = node.create_publisher(String, interface.READY, READY_QOS)
    pub_u = node.create_publisher(Float64, interface.U, DATA_QOS)
    ready.publish(String(data="controller_node"))
    ready.publish(String(data="reference_node"))
    start("plant_node", "-p", f"duration:={N * 0.002}")
    for k in range(N):
        peer.spin_until(lambda k=k: len(ys) > k, 20, f"y of step {k}")
        pub_u.publish(_f(run.u[k]))
    np.testing.assert_array_equal(np.array(ys), run.y)


def test_reference_node_alone(peer, start, run):
    node = peer.node
    got = {t: [] for t in interface.reference_topics(2)}
    subs = [node.create_subscription(Float64, t, lambda m, t=t: got[t].append(m.data), DATA_QOS) for t in got]
    pub_c = node.create_publisher(Clock, interface.CLOCK_TOPIC, DATA_QOS)
    start("reference_node", "-p", "use_sim_time:=true")
    # matched, not merely discovered: every reference topic reaches this peer (a sample sent
    # before its reader matched would be lost for good), and both /clock readers of the node
    # (rclpy's time source and the reference's own) are matched to this publisher
    # and the node itself says its outputs are matched (/nnac/ready, writer side)
    ready = []
    node.create_subscription(String, interface.READY, lambda m: ready.append(m.data), READY_QOS)
    peer.spin_until(lambda: all(sub.get_publisher_count() >= 1 for sub in subs) and pub_c.get_subscription_count() >= 2
                    and "reference_node" in ready, 20, "the reference's handshake and its topics matched")
    for k in range(N):
        ns = k * 2_000_000
        clock = Clock(clock=Time(sec=ns // 10**9, nanosec=ns % 10**9))
        pub_c.publish(clock)
        sent = [time.monotonic()]

        def answered(k=k, clock=clock, sent=sent):
            # /clock has two readers in the node (rclpy's time source and the reference's own);
            # a sample sent before the second one matched is lost: send it again (the
            # reference publishes up to k + 2 on the clock of k, so a repeat is harmless)
            if time.monotonic() - sent[0] > 0.2:
                pub_c.publish(clock)
                sent[0] = time.monotonic()
            return all(len(v) >= min(N, k + 3) for v in got.values())
        peer.spin_until(answered, 20, f"the reference's samples up to step {k + 2}")
    for i, t in enumerate(interface.reference_topics(2)):
        np.testing.assert_array_equal(np.array(got[t][:N]), run.ref[:, i])


def test_node_refuses_invalid_parameter_at_start(tmp_path):
    p = run_node_with_params("controller_node", tmp_path, "controller_node:\n  ros__parameters:\n    gamma_phi: -0.5\n",
                             name="bad.yaml")
    assert p.returncode == 2
    assert "gamma_phi" in p.stderr and "-0.5" in p.stderr and "0.0" in p.stderr
