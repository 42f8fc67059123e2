"""Realtime runs of the paper's plant with the packaged robust controller, recorded:
every step on record, and the bag replays offline bit for bit, also with stalls
injected into the controller."""
import json
import os
import signal
import time

import numpy as np
import pytest
from std_msgs.msg import Float64

from helpers import Background, wait_until
from nnac_ros import interface
from nnac_ros.analysis.replay import replay
from nnac_ros.bag import read_bag, verify_bag
from nnac_ros.bag.reader import resolve_bag
from nnac_ros.core.timing import age_summary
from nnac_ros.ros.qos import DATA_QOS

pytestmark = pytest.mark.slow      # every test here runs the node network


def _custom(bag) -> dict:
    _, _, info = resolve_bag(bag)
    return info["custom_data"]


def test_realtime_robust_on_the_paper_plant_is_on_record_and_replays(tmp_path):
    run = Background("robust", tmp_path, duration=4.0)
    res = run.join()
    assert res.code == 0, res.reason
    s = res.summary
    assert s["steps"] == 2000 and 0.0 <= s["fresh_pct"] <= 100.0, s
    data = read_bag(res.bag)
    assert verify_bag(res.bag).ok
    for topic in (interface.Y, interface.PLANT_RECORD):
        assert len(data[topic].values) == 2000, topic
    prec, crec = data[interface.PLANT_RECORD], data[interface.CONTROLLER_RECORD]
    steps = crec.field("y_step")
    # the law stepped once per step of the plant, in order, from the first y on; of a burst
    # of waiting y only the newest was answered on /u (u_seq 0 for the others)
    assert np.array_equal(steps, np.arange(steps[0], 2000.0)) and steps[0] <= 5, steps[:10]
    u_seq = crec.field("u_seq")
    sent = u_seq > 0
    assert np.array_equal(u_seq[sent], np.arange(1.0, sent.sum() + 1)) and len(data[interface.U].values) == sent.sum()
    ages = prec.field("u_age")
    assert ages.min() >= 0 and abs(age_summary(ages.astype(int))["fresh_pct"] - s["fresh_pct"]) < 1e-6
    fresh = np.flatnonzero(ages == 0)       # a fresh step applies the u that answers this step's y
    assert fresh.size                       # the loop answers (how often is a figure: nnac bench realtime)
    u_of_step = dict(zip(steps[sent].astype(int).tolist(), data[interface.U].values.tolist()))
    # a fresh step applied the u the controller sent for it, except where the plant had to
    # estimate the age (the u's record came too late): an estimated u can be called fresh at
    # one step at most, its own arrival step, which may be one the controller answered later
    applied = prec.field("u_applied")
    wrong = [k for k in fresh.tolist() if k not in u_of_step or applied[k] != u_of_step[k]]
    assert len(wrong) <= s["ages_estimated"], (wrong[:10], s["ages_estimated"])
    timing = json.loads(_custom(res.bag)["nnac.timing"])
    assert timing["steps"] == 2000 and timing["stale"] == int((ages > 0).sum())
    assert timing["latency_median_ms"] > 0 and timing["sampling_error_median_ms"] >= 0   # measured, not bounded
    r = replay(res.bag)
    assert r.identical, r.message()
    assert r.compared[interface.U] == sent.sum() and r.compared[interface.Y] == 2000


def test_realtime_run_with_injected_stalls_replays_identically(tmp_path, peer):
    ys = []
    peer.node.create_subscription(Float64, interface.Y, lambda m: ys.append(m.data), DATA_QOS)
    run = Background("robust", tmp_path, duration=5.0)
    ctrl = run.la.pid("controller_node")
    for _ in range(2):                      # two stalls of the controller, 15 plant steps each
        n0 = len(ys)
        peer.spin_until(lambda n0=n0: len(ys) >= n0 + 100, 20, "100 plant steps with the controller running")
        os.kill(ctrl, signal.SIGSTOP)
        try:
            n1, t1 = len(ys), time.monotonic()
            # 15 more y reach this peer and 50 ms (25 periods) passed: the ys this peer
            # counts may have been published before the stop, the clock bounds the stall
            wait_until(lambda n1=n1, t1=t1: len(ys) >= n1 + 15 and time.monotonic() - t1 >= 0.05, 20,
                       "15 plant steps with the controller stopped", step=lambda: peer.spin_once(0.001))
        finally:
            os.kill(ctrl, signal.SIGCONT)
    res = run.join()
    assert res.code in (0, 3), res.reason       # diverged or not, the bag must replay
    ages = read_bag(res.bag)[interface.PLANT_RECORD].field("u_age")
    assert age_summary(ages.astype(int))["longest_stale_run"] >= 10
    r = replay(res.bag)
    assert r.identical, r.message()


def test_launch_prints_the_runs_headline_once(tmp_path):
    import subprocess
    import sys
    bag = tmp_path / "bag"
    p = subprocess.run([sys.executable, "-m", "nnac_ros.cli", "launch", "--scenario", "robust", "--mode", "realtime",
                        "--duration", "2", "--bag", str(bag)], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ))
    assert p.returncode == 0, p.stderr
    out = p.stdout.splitlines()
    assert sum(line.startswith("plant: 1000 steps") for line in out) == 1
    assert "SUMMARY" not in p.stdout + p.stderr              # the plant's summary is shown once, as 'plant:'
    assert any(line.startswith("timing: fresh u") and "latency" in line for line in out)
    # a 2 s run: its "last 5 s" metrics are over the whole run, and the line says so
    assert any(line.startswith("result: tracked; RMS(e) t = 0-2 s, the whole run") for line in out)
    assert f"nnac analyze {bag}" in p.stdout
    assert "no y for" not in p.stderr                         # the end of a run is not a timeout
