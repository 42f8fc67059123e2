"""The real-time settings of a node started by hand (``NNAC_RT_*``, docs/networks.md): a
bad value is exit status 2 and one line naming it, before rclpy starts; ``nnac launch
--priority rt`` refuses a CPU the process may not use in one line."""
import os
import subprocess
import sys

import pytest

from helpers import run_cli


@pytest.mark.parametrize("name, value, words", [
    ("NNAC_RT_PRIORITY", "100", ("NNAC_RT_PRIORITY='100' is invalid; allowed: an integer from 0 to 99",)),
    ("NNAC_RT_DDS_PRIORITY", "-3", ("NNAC_RT_DDS_PRIORITY='-3' is invalid",)),
    ("NNAC_RT_CPU", "1023", ("NNAC_RT_CPU=1023: CPU 1023 is not one this process may run on; allowed: ",)),
    ("NNAC_RT_LOCK_MEMORY", "maybe", ("NNAC_RT_LOCK_MEMORY='maybe' is invalid",))])
def test_a_node_refuses_a_bad_rt_setting_in_one_line(name, value, words):
    env = dict(os.environ, **{name: value})
    p = subprocess.run([sys.executable, "-m", "reference_node"], env=env, capture_output=True, text=True,
                       timeout=120)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr and lines[0].startswith("error: reference_node: "), lines
    for w in words:
        assert w in lines[0], lines[0]


def test_launch_priority_rt_refuses_a_cpu_it_may_not_use_in_one_line(monkeypatch):
    monkeypatch.setenv("NNAC_RT_CPU", "1023")
    code, out, err = run_cli(["launch", "--mode", "realtime", "--priority", "rt", "--no-bag", "--duration", "0.1"])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1, (code, err)
    assert lines[0].startswith("nnac launch: error: NNAC_RT_CPU 1023: CPU 1023 is not one this process may run "
                               "on; allowed: "), lines
