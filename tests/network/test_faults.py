"""Faults injected into real network runs: bad input, saturation, parameters, liveness,
divergence, recorder faults.  The table in the closing note of the fault issue lists
what each test observes."""
import math
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParamMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import Float64, String

from helpers import Background, Peer, run_node_with_params, wait_until
from nnac_ros import interface
from nnac_ros.bag import BagError, read_bag, recover_bag, verify_bag
from nnac_ros.core import Scenario
from nnac_ros.ros.launch import Launcher
from nnac_ros.ros.qos import DATA_QOS, READY_QOS

ROOT = Path(__file__).resolve().parents[2]


def _f(v):
    m = Float64()
    m.data = float(v)
    return m


BAD = [math.nan, math.inf, -math.inf, 1e12]


def _inject(peer, tmp_path, topic):
    """A 6 s realtime run with NaN, +-inf and 1e12 published three times each on ``topic``
    (by a second publisher: ``foreign_u = warn`` lets the run go on)."""
    pub = peer.node.create_publisher(Float64, topic, DATA_QOS)
    run = Background("first-order-adaptive", tmp_path, duration=6.0, overrides=["plant_node.foreign_u=warn"])
    # matched to both readers of the topic, the node under test's and the recorder's:
    # a sample published before that would be lost for one of them
    peer.spin_until(lambda: pub.get_subscription_count() >= 2, 20, f"{topic} matched to its node and the recorder")
    for v in BAD * 3:
        pub.publish(_f(v))
        peer.spin_for(0.05)         # spread over the run's steps
    return run.join()


@pytest.mark.slow
def test_bad_u_is_replaced_by_the_safe_input_and_second_publisher_reported(peer, tmp_path):
    res = _inject(peer, tmp_path, interface.U)
    assert res.code == 0, res.reason
    assert res.summary["invalid_u"] >= 8
    logs = "\n".join(res.logs["plant_node"])
    assert "not the paired controller" in logs and "safe input u = 0" in logs
    rec = read_bag(res.bag)[interface.PLANT_RECORD]
    assert np.all(np.isfinite(rec.values))
    assert np.abs(rec.field("u_applied")).max() < 1e3     # no NaN, inf or 1e12 was ever integrated
    from nnac_ros.analysis.replay import replay
    r = replay(res.bag)         # the plant and the reference replay exactly; /u holds this peer's bad samples too
    assert r.first_difference is not None and r.first_difference[0] == interface.U, r.message()


@pytest.mark.slow
def test_saturation_clamps_and_counts(tmp_path):
    lim = 0.6       # the run needs up to 0.74 (nnac sim): the limit binds during the step
    res = Launcher(Scenario.load("first-order-adaptive", [f"controller_node.u_max={lim}",
                                                          f"controller_node.u_min={-lim}"]),
                   "lockstep", 3.0, bag=str(tmp_path / "bag"), domain_id=int(os.environ["ROS_DOMAIN_ID"])).run()
    assert res.code == 0, res.reason
    data = read_bag(res.bag)
    u = data[interface.U].values
    assert np.all(np.abs(u) <= lim) and np.sum(np.abs(u) == lim) > 0
    assert data[interface.CONTROLLER_SATURATED].values[-1] == np.sum(np.abs(u) == lim)


def _set(peer, name, value, ptype=ParameterType.PARAMETER_DOUBLE, target="controller_node"):
    cli = peer.node.create_client(SetParameters, f"/{target}/set_parameters")
    assert cli.wait_for_service(timeout_sec=20), f"no /{target}/set_parameters service in 20 s"
    v = ParameterValue(type=ptype)
    if ptype == ParameterType.PARAMETER_DOUBLE:
        v.double_value = value
    else:
        v.integer_value = value
    fut = cli.call_async(SetParameters.Request(parameters=[ParamMsg(name=name, value=v)]))
    peer.executor.spin_until_future_complete(fut, timeout_sec=20)
    assert fut.done(), f"/{target}/set_parameters did not answer in 20 s"
    return fut.result().results[0]


@pytest.mark.slow
def test_runtime_parameters_validated(peer, tmp_path):
    run = Background("first-order-adaptive", tmp_path, duration=8.0)
    bad = _set(peer, "gamma_w", -1.0)
    assert not bad.successful and "gamma_w" in bad.reason
    ro = _set(peer, "hidden", 5, ParameterType.PARAMETER_INTEGER)
    assert not ro.successful
    # the run's length and the plant's integration are fixed at start: refused with a reason
    # (they used to raise inside the callback, or be accepted with no effect)
    dur = _set(peer, "duration", 100.0)
    assert not dur.successful and "read-only" in dur.reason and "duration" in dur.reason
    for name, value, ptype in (("substeps", 8, ParameterType.PARAMETER_INTEGER),
                               ("divergence_bound", 5.0, ParameterType.PARAMETER_DOUBLE)):
        r = _set(peer, name, value, ptype, target="plant_node")
        assert not r.successful and name in r.reason, (name, r.reason)
    ok = _set(peer, "gamma_w", 0.5)
    assert ok.successful, ok.reason
    assert run.join().code == 0


@pytest.mark.slow
def test_strict_design_refuses_the_papers_design(tmp_path):
    p = run_node_with_params("controller_node", tmp_path,
                             "controller_node:\n  ros__parameters:\n    strict_design: true\n", env=dict(os.environ),
                             name="strict.yaml")
    assert p.returncode == 2
    assert "strict_design" in p.stderr and "strictly positive real" in p.stderr


def _plant_without_u(peer, policy):
    """The plant alone in realtime for 2 s under ``policy``: the peer plays the controller and
    the reference, answers the first 50 steps, then falls silent."""
    node = peer.node
    ready = node.create_publisher(String, interface.READY, READY_QOS)
    pub_u = node.create_publisher(Float64, interface.U, DATA_QOS)
    ys = []
    node.create_subscription(Float64, interface.Y, lambda m: ys.append(m.data), DATA_QOS)
    ready.publish(String(data="controller_node"))
    ready.publish(String(data="reference_node"))
    sets = ["plant_node.u_timeout_action=zero", "plant_node.u_stop_periods=0"] if policy == "zero" else []
    la = Launcher(Scenario.load("first-order-adaptive", sets), "realtime", 2.0, only=["plant_node"], record=False,
                  domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    t = threading.Thread(target=lambda: setattr(la, "res", la.run()), daemon=True)
    t.start()

    def answered_50():              # answer the first 50 steps, then fall silent
        if ys:
            pub_u.publish(_f(0.1))
        return len(ys) >= 50
    peer.spin_until(answered_50, 60, lambda: f"50 steps of the plant ({len(ys)} seen)")
    t.join(120)
    assert not t.is_alive(), "the launcher did not finish"
    res = la.res
    return res


def _policy_figures(res) -> dict:
    return {"code": res.code, "reason": res.reason, "stale": res.summary["stale"], "safe": res.summary["safe"]}


@pytest.fixture(scope="module")
def policy_runs(run_figures):
    """The plant's run under an input policy (``policy_runs(policy)``), made once and shared by
    the policy's correctness test and its perf test."""
    runs = {}

    def run(policy):
        if policy not in runs:
            peer = Peer()
            try:
                runs[policy] = run_figures.keep(f"faults/{policy}", _plant_without_u(peer, policy), _policy_figures)
            finally:
                peer.close()
        return runs[policy]
    return run


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["zero", "hold-then-stop"])
def test_plant_applies_its_input_policy_when_u_stops(policy_runs, policy):
    res = policy_runs(policy)
    logs = "\n".join(res.logs["plant_node"])
    if policy == "zero":
        assert res.code == 0, res.reason
        assert res.summary["safe"] > 800 and res.summary["stale"] > 900
        assert "applying the safe input u = 0" in logs
    else:                           # the last u held, then the run stopped at u_stop_periods = 125
        assert res.code == 4, res.reason
        assert "no fresh u for 125 periods (u_stop_periods = 125)" in res.reason and "on record up to" in res.reason
        assert "holding the last u" in logs
        assert res.summary["safe"] == 0 and res.summary["stale"] >= 125


@pytest.mark.slow
@pytest.mark.perf
def test_the_plant_stops_within_300_stale_periods(request, run_figures):
    """The hold-then-stop run held to this machine's figure: stopped at u_stop_periods = 125,
    it has no more than 300 stale periods on record (the rest: answers late to the first
    steps, and how soon the stop ends the run)."""
    f = run_figures.of("faults/hold-then-stop", request, "policy_runs",
                       lambda runs: _policy_figures(runs("hold-then-stop")))
    assert f["code"] == 4, f["reason"]
    assert 125 <= f["stale"] <= 300, f


@pytest.mark.slow
def test_dead_node_stops_the_run_and_the_bag_is_finalised(peer, tmp_path):
    us = []
    peer.node.create_subscription(Float64, interface.U, lambda m: us.append(m.data), DATA_QOS)
    run = Background("first-order-adaptive", tmp_path, duration=30.0)
    # killed mid-run: once the controller is in the loop (its answers reach this peer)
    peer.spin_until(lambda: len(us) >= 100, 30, lambda: f"100 u from the controller ({len(us)} seen)")
    os.kill(run.la.pid("controller_node"), signal.SIGKILL)
    res = run.join()
    assert res.code == 1
    assert "controller_node exited with status -9" in res.reason
    assert verify_bag(res.bag).ok


@pytest.mark.slow
def test_divergence_is_reported_and_the_bag_is_whole(diverged_linear_run):
    res = diverged_linear_run
    assert res.code == 3
    assert "diverged at t = 1.340 s" in res.reason
    assert verify_bag(res.bag).ok
    data = read_bag(res.bag)
    assert data[interface.PLANT_DIVERGED].values.tolist() == [pytest.approx(1.34)]
    assert data[interface.Y].values.size == 670


def _recoverable_now(bag, probes: Path):
    """What ``nnac bag recover`` would restore from the bag being written, now (None
    before its file has a header); each probe writes its own copy under ``probes``."""
    probes.mkdir(exist_ok=True)
    try:
        return recover_bag(bag, probes / str(len(list(probes.iterdir()))))
    except BagError:
        return None


@pytest.mark.slow
def test_recorder_sigkill_leaves_a_recoverable_bag(tmp_path):
    run = Background("first-order-adaptive", tmp_path, mode="realtime", duration=30.0)

    def enough_on_disk():           # the recorder has flushed a chunk or more: > 1000 messages
        rep = _recoverable_now(run.la.bag, tmp_path / "probes")
        return rep is not None and rep.recovered_total > 1000 and rep.complete_chunks >= 1
    wait_until(enough_on_disk, 30, "a flushed chunk of > 1000 messages in the recorder's bag", poll=0.2)
    os.kill(run.la.pid("recorder_node"), signal.SIGKILL)
    res = run.join()
    assert res.code == 1 and "recorder_node exited with status -9" in res.reason
    assert not verify_bag(res.bag).ok
    rep = recover_bag(res.bag)
    assert rep.recovered_total > 1000 and rep.complete_chunks >= 1
    assert verify_bag(rep.out).ok


def test_unwritable_bag_path_fails_before_any_node_starts(tmp_path):
    p = subprocess.run([sys.executable, "-m", "nnac_ros.cli", "launch", "--bag", "/proc/nnac/bag"], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert "cannot record to /proc/nnac/bag" in p.stderr
    assert "ROS_DOMAIN_ID" not in p.stderr      # it stopped before launching anything
