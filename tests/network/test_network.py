"""The whole node network through the launcher: lockstep equals the offline simulator,
realtime runs, failures are reported, Ctrl-C / SIGTERM leave no process behind."""
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from helpers import assert_bag_equals_sim_step_by_step, wait_until
from nnac_ros import interface
from nnac_ros.bag import read_bag, verify_bag
from nnac_ros.core import Scenario, simulate
from nnac_ros.ros.launch import Launcher

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow      # every test here runs the node network


def _launch(scenario, tmp_path, mode="lockstep", duration=None, overrides=(), record=True, **kw):
    sc = Scenario.load(scenario, list(overrides))
    bag = str(tmp_path / f"{scenario}-{mode}") if record else None
    la = Launcher(sc, mode, duration, bag=bag, record=record,
                  domain_id=int(os.environ["ROS_DOMAIN_ID"]), **kw)
    return la.run(), bag


@pytest.mark.parametrize("scenario", ["robust", "smc"])
def test_lockstep_network_equals_offline_simulator(scenario, tmp_path):
    res = simulate(Scenario.load(scenario))
    out, bag = _launch(scenario, tmp_path)
    if res.diverged_at is None:
        assert out.code == 0, out.reason
        assert out.summary["steps"] == res.steps == 10000
    else:   # the Levant controller with alpha = 1 lets this plant escape: same step, same message
        assert out.code == 3, out.reason
        assert f"diverged at t = {res.diverged_at:.3f}" in out.reason
    assert verify_bag(bag).ok
    assert_bag_equals_sim_step_by_step(bag, res)


def test_lockstep_bag_counts_match_the_plant(tmp_path):
    out, bag = _launch("robust-unmodelled", tmp_path, duration=2.0)
    assert out.code == 0, out.reason
    data = read_bag(bag)
    k = int(out.summary["steps"])
    assert k == 1000
    for topic in [interface.Y, interface.U, interface.PLANT_RECORD, interface.CONTROLLER_RECORD]:
        assert len(data[topic].values) == k, topic
    every = Scenario.load("robust-unmodelled").params()["plant_node"]["clock_every"]
    assert len(data[interface.CLOCK_TOPIC].values) == len(range(0, k, every)) + 1      # and the last step
    assert data[interface.PLANT_RECORD].fields == interface.plant_record_fields(3)
    for topic in interface.reference_topics(2):     # ahead of the loop, but never past its last step
        assert data[topic].values.size == k, topic


def _realtime_figures(run) -> dict:
    out, _ = run
    s = out.summary or {}
    return {"code": out.code, "reason": out.reason, "fresh_pct": s.get("fresh_pct"),
            "period_median_ms": s.get("period_median_ms")}


@pytest.fixture(scope="module")
def realtime_run(tmp_path_factory, run_figures):
    """One 4 s realtime run of the relative-degree-1 plant, recorded (the paper's robust loop
    is fragile in realtime: see the report), for its correctness test and its perf test."""
    run = _launch("first-order-robust", tmp_path_factory.mktemp("realtime"), mode="realtime", duration=4.0)
    return run_figures.keep("network/realtime", run, _realtime_figures)


def test_realtime_network_runs_with_fresh_inputs(realtime_run):
    out, bag = realtime_run
    assert out.code == 0, out.reason
    s = out.summary
    assert s["steps"] == 2000
    # fresh = the answer to this step's y arrived in time (age 0); how often is a figure of
    # the machine (test_realtime_run_is_fresh_at_the_period, perf): here only that it answers
    assert s["fresh_pct"] > 0.0, s
    data = read_bag(bag)
    assert data[interface.Y].values.size == 2000 and verify_bag(bag).ok
    assert np.all(np.isfinite(data[interface.U].values))


@pytest.mark.perf
def test_realtime_run_is_fresh_at_the_period(request, run_figures):
    """The same run held to this machine's figures: 80 % of the steps fresh (recording costs
    some points of it: ``nnac bench realtime``), the period's median within 0.1 ms of 2 ms."""
    f = run_figures.of("network/realtime", request, "realtime_run", _realtime_figures)
    assert f["code"] == 0, f["reason"]
    assert f["fresh_pct"] >= 80.0, f
    assert 1.9 <= f["period_median_ms"] <= 2.1, f


def test_node_failing_to_start_is_named(tmp_path):
    out, _ = _launch("robust", tmp_path, duration=1.0, record=False,
                     extra_args={"controller_node": {"gamma_w": "-5.0"}})
    assert out.code == 2
    assert "controller_node" in out.reason and "gamma_w" in out.reason


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupting_the_launcher_leaves_no_process(sig, tmp_path):
    bag = tmp_path / "bag"
    env = dict(os.environ)
    p = subprocess.Popen([sys.executable, "-m", "nnac_ros.cli", "launch", "--scenario", "first-order-robust",
                          "--mode", "realtime", "--duration", "60", "--bag", str(bag),
                          "--set", "plant_node.u_timeout_periods=25"],
                         cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []

    def read():
        for line in p.stdout:
            lines.append(line)

    threading.Thread(target=read, daemon=True).start()
    wait_until(lambda: any(line.startswith("t = ") for line in lines) or p.poll() is not None, 60,
               lambda: "the plant to step; the launcher said:\n" + "".join(lines))   # the plant is stepping
    assert p.poll() is None, "".join(lines)
    children = subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True, text=True).stdout.split()
    assert len(children) == 4, f"the launcher runs {len(children)} nodes, expected 4"
    p.send_signal(sig)
    p.wait(timeout=30)
    out = "".join(lines)
    assert p.returncode != 0

    def gone(pid):          # exited (a zombie not yet reaped by init counts as exited)
        try:
            return "zombie" in Path(f"/proc/{pid}/status").read_text().lower()
        except FileNotFoundError:
            return True
    wait_until(lambda: all(gone(pid) for pid in children), 5,
               lambda: f"the launcher's children to exit; still running: {[c for c in children if not gone(c)]}")
    # the recorder finalised the bag on its SIGINT
    assert bag.exists(), out
    assert verify_bag(bag).ok, out
