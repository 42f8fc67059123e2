"""What the node tests here share: ``start``, a node process on the robust scenario."""
import subprocess
import sys
from pathlib import Path

import pytest

from nnac_ros.core import Scenario
from nnac_ros.runtime.env import ros_env

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def start(tmp_path):
    """``start(module, *ros_args)``: a node process on the robust scenario's parameters,
    stopped after the test."""
    procs = []

    def start(module, *extra):
        f = Scenario.load("robust").write(tmp_path / "p.yaml")
        cmd = [sys.executable, "-m", module, "--ros-args", "--params-file", str(f), *extra]
        p = subprocess.Popen(cmd, cwd=ROOT, env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.terminate()
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
