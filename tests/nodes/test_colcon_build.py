"""``colcon build`` in a fresh ROS workspace, then ``ros2 run nnac_ros reference_node`` from
its install space, the way ros2cli resolves it (ros2cli is not on PyPI): the install
space's setup script sourced, the package prefix from the ament index
(ament_index_python.get_package_prefix on AMENT_PREFIX_PATH), then the executable file
``<prefix>/lib/nnac_ros/reference_node`` run with ``--ros-args``.

colcon (colcon-core, colcon-python-setup-py, colcon-ros: pyproject's ``test`` extra) runs in
this interpreter and builds with it.  Everything it writes (build/, install/, log/) stays
in the temporary workspace; the checkout is copied, not built in."""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix

from nnac_ros.interface import NODES

ROOT = Path(__file__).resolve().parents[2]
# what a checkout holds that is not the package's source (environments, build output, bags)
NOT_SOURCE = shutil.ignore_patterns(".git", ".venv*", "build", "install", "log", "bags", "__pycache__",
                                    "*.egg-info", ".pytest_cache", ".ruff_cache", "*.so")
# a workspace made from nothing: no parent workspace chained in, no user's colcon defaults
NOT_INHERITED = ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH",
                 "CMAKE_PREFIX_PATH", "COLCON_DEFAULTS_FILE", "COLCON_HOME")


def sourced_env(setup_sh: Path, base: dict) -> dict:
    """The environment after ``. install/setup.sh`` (colcon's POSIX shell script)."""
    out = subprocess.run(["sh", "-c", '. "$1" && env -0', "sh", str(setup_sh)], env=base,
                         capture_output=True, check=True, timeout=60).stdout.decode()
    return dict(kv.split("=", 1) for kv in out.split("\0") if "=" in kv)


@pytest.mark.slow
def test_colcon_build_then_ros2_run_reference_node(tmp_path, monkeypatch):
    ws = tmp_path / "ws"
    shutil.copytree(ROOT, ws / "src" / "nnac_ros", ignore=NOT_SOURCE, symlinks=True)
    env = {k: v for k, v in os.environ.items() if k not in NOT_INHERITED}
    env["COLCON_HOME"] = str(tmp_path / "colcon_home")

    build = subprocess.run([sys.executable, "-m", "colcon", "build"], cwd=ws, env=env,
                           capture_output=True, text=True, timeout=600)
    log = build.stdout + build.stderr
    assert build.returncode == 0, f"colcon build failed (exit {build.returncode}):\n{log[-6000:]}"
    assert "Finished <<< nnac_ros" in log, log[-3000:]

    install = ws / "install" / "nnac_ros"
    assert (install / "share" / "ament_index" / "resource_index" / "packages" / "nnac_ros").is_file()
    assert (install / "share" / "nnac_ros" / "package.xml").read_bytes() == (ROOT / "package.xml").read_bytes()
    # the C kernels: built from pyproject's one declaration, with its flags (no contraction
    # into fused multiply-adds); optional as with pip, so where no compiler works the
    # build says so and the numpy code runs (the same bits)
    assert re.search(r"nnac_ros/core/_fixed\.c .*-ffp-contract=off", log), "colcon did not build nnac_ros.core._fixed"
    built = list(install.glob("lib/python*/site-packages/nnac_ros/core/_fixed*.so"))
    if not built:
        assert 'building extension "nnac_ros.core._fixed" failed' in log, log[-3000:]

    # as a user's shell: the install space's setup script sourced, no venv on PATH
    base = {k: v for k, v in env.items() if k != "COLCON_HOME"}
    base["PATH"] = "/usr/bin:/bin"
    run_env = sourced_env(ws / "install" / "setup.sh", base)
    monkeypatch.setenv("AMENT_PREFIX_PATH", run_env.get("AMENT_PREFIX_PATH", ""))
    prefix = Path(get_package_prefix("nnac_ros"))
    assert prefix == install

    for name in NODES:      # every node where ros2 run looks, a console script of the building python
        f = prefix / "lib" / "nnac_ros" / name
        assert f.is_file() and os.access(f, os.X_OK), f
        assert f.read_text().startswith(f"#!{sys.executable}\n"), f.read_text()[:200]
    exe = prefix / "lib" / "nnac_ros" / "reference_node"
    # an invalid parameter makes the node exit at once (status 2) with its own message: it ran
    p = subprocess.run([str(exe), "--ros-args", "-p", "duration:=-1.0"], cwd=tmp_path, env=run_env,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stdout + p.stderr
    assert "reference_node: parameter 'duration' = -1.0 is invalid" in p.stderr, p.stderr

    # and the code it ran is the install space's, with the kernels the build made
    probe = subprocess.run([sys.executable, "-c", "import reference_node; from nnac_ros.core import numerics; "
                            "print(reference_node.__file__); print(numerics.backend())"],
                           cwd=tmp_path, env=run_env, capture_output=True, text=True, timeout=60, check=True)
    where, backend = probe.stdout.split()
    assert Path(where).is_relative_to(install), where
    assert backend == ("c" if built else "numpy")
