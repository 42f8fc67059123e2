"""``nnac launch --priority rt`` through the node network: a 2 s realtime run at Td = 1 ms
with the loop threads at SCHED_FIFO ends within a bound (a loop that livelocks is killed
and fails the test, it does not hang it), and where the policy is refused (rtprio limit 0,
no CAP_SYS_NICE) one line says what to grant and the run goes on."""
import os
import re
import signal
import subprocess
import sys

import pytest

from helpers import without_rt

#: the longest a 2 s run may take, start-up, discovery and the recorder's end included [s]
BOUND_S = 90.0
LAUNCH = ["-m", "nnac_ros.cli", "launch", "--mode", "realtime", "--duration", "2", "--set", "all.td=0.001",
          "--priority", "rt"]


def _launch(tmp_path, preexec=None) -> tuple[int, str, str]:
    """The launcher in its own process group; killed with its nodes after ``BOUND_S``."""
    def pre():
        os.setpgrp()
        if preexec:
            preexec()

    p = subprocess.Popen([sys.executable, *LAUNCH, "--bag", str(tmp_path / "bag")], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, preexec_fn=pre, env=dict(os.environ))
    try:
        out, err = p.communicate(timeout=BOUND_S)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
        pytest.fail(f"nnac launch --priority rt did not end within {BOUND_S:g} s (livelock?):\n{out}\n{err}")
    return p.returncode, out, err


@pytest.mark.slow
def test_a_realtime_run_under_priority_rt_ends_within_its_bound(tmp_path):
    from nnac_ros.runtime import sched
    code, out, err = _launch(tmp_path)
    assert code == 0, out + err
    assert re.search(r"^plant: 2000 steps", out, re.MULTILINE), out
    loop = re.search(r"loop nodes: ([^;\n]+)", out)
    assert loop, out
    if sched.fifo_refusal(sched.RT_PRIORITY) is None:     # (root, CI): the loop threads got it
        assert loop.group(1) == "FIFO 50", out
        assert "--priority rt:" not in err, err


@pytest.mark.slow
def test_priority_rt_without_the_capability_says_what_to_grant_in_one_line_and_runs(tmp_path):
    code, out, err = _launch(tmp_path, preexec=without_rt)
    assert code == 0, out + err
    said = [ln for ln in err.splitlines() if "--priority rt:" in ln]
    assert len(said) == 1, err
    assert said[0].startswith("nnac launch: --priority rt: SCHED_FIFO 50 refused (") and "rtprio limit 0" in said[0]
    assert "--cap-add=sys_nice --ulimit rtprio=99 --ulimit memlock=-1" in said[0]
    assert re.search(r"^plant: 2000 steps", out, re.MULTILINE), out
    assert "FIFO" not in re.search(r"loop nodes: ([^;\n]+)", out).group(1), out


@pytest.mark.slow
def test_bench_realtime_priority_rt_prints_the_floor_and_the_cpu_per_step():
    """Each run's line has the plant's and the controller's CPU per step, the totals their
    medians, beside the floor measured at the same priority."""
    p = subprocess.run([sys.executable, "-m", "nnac_ros.cli", "bench", "realtime", "--runs", "1", "--duration", "2",
                        "--td", "0.001", "--priority", "rt", "--progress", "off"], capture_output=True, text=True,
                       timeout=BOUND_S + 60)
    text = p.stdout + p.stderr
    assert p.returncode == 0, text
    run = next(ln for ln in text.splitlines() if ln.startswith("realtime run 1/1:"))
    got = dict(re.findall(r"(controller_node|plant_node) (\d+) us \(user", run))
    assert set(got) == {"controller_node", "plant_node"}, run
    assert all(10 < int(v) < 1000 for v in got.values()), run     # a 1 ms step's CPU: neither none nor all
    assert re.search(r"CPU per step median controller_node \d+ us, plant_node \d+ us", text), text
    assert re.search(r"^floor at Td = 1 ms .*answered before the next tick", text, re.MULTILINE), text
    assert "beside the floor (same run, Td = 1 ms)" in text, text
