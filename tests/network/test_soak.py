"""A short version of the soak run (the 10-minute one is `nnac soak`), through the command
line: realtime with recording, memory of every process flat after the warm-up, every step
in the bag, and the one summary line the command ends with.  One run for both tests."""
import json
import os
import re
import subprocess
import sys

import pytest

DURATION, BASELINE = 16, 6


@pytest.fixture(scope="module")
def soaked(tmp_path_factory):
    """``nnac soak --json`` of the first-order plant for DURATION s (the RSS growth measured
    after BASELINE s): the finished process and its bag's path."""
    bag = tmp_path_factory.mktemp("soak") / "soak"
    p = subprocess.run([sys.executable, "-m", "nnac_ros.cli", "soak", "--duration", str(DURATION), "--baseline",
                        str(BASELINE), "--scenario", "first-order-adaptive", "--bag", str(bag), "--json"],
                       capture_output=True, text=True, timeout=240, env=dict(os.environ, NNAC_PROGRESS="off"))
    return p, bag


def test_short_soak(soaked):
    p, _ = soaked
    assert p.returncode == 0, p.stdout + p.stderr
    out = json.loads(p.stdout.split("\n", 1)[1])
    assert out["code"] == 0, out["reason"]
    assert set(out["processes"]) == {"plant_node", "controller_node", "reference_node", "recorder_node"}
    for name, proc in out["processes"].items():
        assert proc["growth_pct"] <= 10.0, (name, proc)
    assert out["bag"]["whole"] and not out["bag"]["lost_y"], out["bag"]
    assert out["bag"]["per_step_counts"]["/y"] == DURATION * 500


def test_soak_ends_with_one_summary_line(soaked):
    p, bag = soaked
    line = p.stdout.splitlines()[0]
    assert re.match(rf"soak (ok|FAILED): {DURATION} s realtime; ", line), p.stdout
    assert ("soak ok" in line) == (p.returncode == 0)
    assert f"after {BASELINE} s" in line and "bag" in line, line
    assert "e-" not in line and not re.search(r"\d\.\d{5,}", line)    # no float noise
    assert bag.is_dir() and str(bag) in line                            # the bag is kept
