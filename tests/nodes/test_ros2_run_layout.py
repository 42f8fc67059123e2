"""`ros2 run nnac_ros <node>` resolves the way ros2cli resolves it: the package prefix
from the ament index (ament_index_python.get_package_prefix, AMENT_PREFIX_PATH), then an
executable file named like the node in <prefix>/lib/nnac_ros/, then it runs."""
import os
import subprocess
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix

from nnac_ros.core import Scenario
from nnac_ros.interface import NODE_ENTRY_POINTS, NODES

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def prefix(monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix + os.pathsep + os.environ.get("AMENT_PREFIX_PATH", ""))
    return Path(get_package_prefix("nnac_ros"))


def test_package_is_in_the_ament_index(prefix):
    assert prefix == Path(sys.prefix)
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "nnac_ros").is_file()
    assert (prefix / "share" / "nnac_ros" / "package.xml").is_file()


def test_pyproject_lists_the_nodes_of_the_interface():
    """pyproject cannot import the node list: it must spell the same one."""
    import tomllib
    proj = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert {k: v for k, v in proj["project"]["scripts"].items() if k in NODES} == NODE_ENTRY_POINTS
    files = proj["tool"]["setuptools"]["data-files"]["lib/nnac_ros"]
    assert sorted(files) == sorted(f"nnac_ros/ros/ament/lib/{n}" for n in NODES)
    wrappers = {(ROOT / f).read_text() for f in files}
    assert len(wrappers) == 1          # one script, four names


@pytest.mark.parametrize("name", NODES)
def test_executables_are_installed_with_the_executable_bit(prefix, name):
    exe = prefix / "lib" / "nnac_ros" / name
    assert exe.is_file() and os.access(exe, os.X_OK), exe


@pytest.mark.slow
def test_ros2_run_style_invocation_runs_the_node(prefix, tmp_path):
    """Run the executable as ros2 run would (by its path, with --ros-args); an invalid
    parameter makes the node exit at once with its own message, proving it ran."""
    f = Scenario.load("robust").write(tmp_path / "p.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller_node:\n  ros__parameters:\n    hidden: 0\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = "/usr/bin:/bin"          # not the venv's python on PATH: the wrapper finds its own
    p = subprocess.run([str(prefix / "lib" / "nnac_ros" / "controller_node"), "--ros-args", "--params-file", str(f),
                        "--params-file", str(bad)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stderr
    assert "parameter 'hidden'" in p.stderr
