"""Tests of the ROS 2 infrastructure in nnac_ros.ros: child environments, domain ids, pub/sub.

The test process itself is localhost-only with a private ROS domain from conftest.py on.
"""
from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from helpers import wait_until
from nnac_ros.runtime import env as rosenv

TEST_DOMAIN = int(os.environ[rosenv.DOMAIN_ID_VAR])


def _environ(pid: int) -> dict[str, str]:
    """The environment a process was started with (/proc/<pid>/environ)."""
    raw = Path(f"/proc/{pid}/environ").read_bytes()
    return dict(kv.split("=", 1) for kv in raw.decode(errors="replace").split("\0") if "=" in kv)


@pytest.mark.slow
@pytest.mark.parametrize("user_range", [None, "", "OFF"])
def test_launched_nodes_run_localhost_only_unless_the_user_chose(monkeypatch, tmp_path, user_range):
    """What a node started by the launcher really runs with: discovery LOCALHOST when the
    user set nothing (or an empty value), the user's own choice otherwise (OFF: no
    discovery at all, still nothing off this machine), and the user's ROS_DOMAIN_ID kept
    when the launcher is given none."""
    from nnac_ros.core import Scenario
    from nnac_ros.ros.launch import Launcher
    if user_range is None:
        monkeypatch.delenv(rosenv.DISCOVERY_RANGE_VAR)
    else:
        monkeypatch.setenv(rosenv.DISCOVERY_RANGE_VAR, user_range)
    la = Launcher(Scenario.load("first-order-adaptive"), "realtime", 1.0, only=["reference_node"], record=False,
                  workdir=str(tmp_path))
    monkeypatch.undo()                  # (this process is back to LOCALHOST before anything else runs)
    res = []
    t = threading.Thread(target=lambda: res.append(la.run()), daemon=True)
    t.start()
    try:
        wait_until(lambda: la.pid("reference_node") or res, 30, "the launcher to start reference_node")
        assert not res, f"the launcher ended first: {res[0].reason}"
        env = _environ(la.pid("reference_node"))
    finally:
        la.request_stop()
        t.join(60)
    assert not t.is_alive(), "the launcher did not stop"
    assert env[rosenv.DISCOVERY_RANGE_VAR] == (user_range or "LOCALHOST")
    assert env[rosenv.DOMAIN_ID_VAR] == str(TEST_DOMAIN)


def test_ros_env_sets_localhost_and_domain():
    base = {"PATH": "/usr/bin", "FOO": "1"}
    env = rosenv.ros_env(base, domain_id=42)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == "42"
    assert env["PATH"] == "/usr/bin" and env["FOO"] == "1"
    assert base == {"PATH": "/usr/bin", "FOO": "1"}  # not mutated


def test_ros_env_keeps_explicit_user_choices():
    env = rosenv.ros_env({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "7"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert env["ROS_DOMAIN_ID"] == "7"
    # an empty value is not a choice
    env = rosenv.ros_env({"ROS_AUTOMATIC_DISCOVERY_RANGE": ""})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_DOMAIN_ID" not in env
    # an explicit domain_id argument wins over base
    assert rosenv.ros_env({"ROS_DOMAIN_ID": "7"}, domain_id=8)["ROS_DOMAIN_ID"] == "8"


def test_ros_env_defaults_to_os_environ(monkeypatch):
    monkeypatch.setenv("NNAC_TEST_MARKER", "x")
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    env = rosenv.ros_env(domain_id=99)
    assert env["NNAC_TEST_MARKER"] == "x"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == "99"
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in os.environ  # os.environ untouched


@pytest.mark.parametrize("bad", [-1, 233, 1000])
def test_ros_env_rejects_bad_domain(bad):
    with pytest.raises(ValueError):
        rosenv.ros_env({}, domain_id=bad)


def test_fastdds_port_formula():
    assert rosenv.fastdds_ports(0) == {
        "discovery_multicast": 7400, "user_multicast": 7401,
        "discovery_unicast": 7410, "user_unicast": 7411,
    }
    p = rosenv.fastdds_ports(42, participant=3)
    assert p["discovery_unicast"] == 7400 + 250 * 42 + 10 + 2 * 3
    assert p["user_unicast"] == 7400 + 250 * 42 + 11 + 2 * 3


def test_pick_domain_id_locks_and_releases():
    a = rosenv.pick_domain_id()
    try:
        lo, hi = rosenv.DEFAULT_DOMAIN_RANGE
        assert lo <= a < hi and a != 0
        assert rosenv.domain_in_use(a)  # we hold its lock
        b = rosenv.pick_domain_id()
        try:
            assert b != a
        finally:
            rosenv.release_domain_id(b)
    finally:
        rosenv.release_domain_id(a)
    rosenv.release_domain_id(a)  # idempotent
    with pytest.raises(ValueError):
        rosenv.pick_domain_id(10, 10)


def test_ensure_local_discovery(monkeypatch):
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    got = rosenv.ensure_local_discovery(domain_id=77)
    assert got == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": "77"}
    assert os.environ["ROS_DOMAIN_ID"] == "77"
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    got = rosenv.ensure_local_discovery(domain_id=78)  # explicit values are kept
    assert got == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF", "ROS_DOMAIN_ID": "77"}


@pytest.mark.slow
def test_in_process_pubsub_smoke(peer):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    node = peer.node
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    got: list[float] = []
    pub = node.create_publisher(Float64, "/nnac_test/smoke", qos)
    node.create_subscription(Float64, "/nnac_test/smoke", lambda m: got.append(m.data), qos)
    sent = [0]

    def received():         # publish until the first sample arrives (the reader matches late)
        if not got:
            sent[0] += 1
            pub.publish(Float64(data=float(sent[0])))
            for _ in range(5):
                peer.spin_once(0.02)
                if got:
                    break
        return got
    wait_until(received, 10, "the first sample on /nnac_test/smoke")
    assert 1.0 <= got[0] <= float(sent[0])
    # once matched, a burst arrives complete and in order on one reliable topic
    got.clear()
    for k in range(5):
        pub.publish(Float64(data=100.0 + k))
    peer.spin_until(lambda: len(got) >= 5, 5, lambda: f"a burst of 5 samples ({got} so far)")
    assert got == [100.0, 101.0, 102.0, 103.0, 104.0]


def test_ament_layout_install_and_wrapper(tmp_path, monkeypatch):
    """The ros2-run layout: marker + executable wrappers under a prefix, found by
    ament_index_python, each wrapper running <prefix>/bin/python on its node (also when
    invoked through a symlink), with a sourced system ROS kept out."""
    import subprocess

    from nnac_ros.ros import ament

    prefix = tmp_path / "venv"
    written = ament.install_ament_layout(prefix)
    manifest = [p for p in written if p.name == "package.xml"]    # written from a source checkout only
    assert len(written) == 1 + len(ament.EXECUTABLES) + len(manifest) and len(manifest) <= 1
    assert all(p.parent.name == "nnac_ros" and p.parent.parent.name == "share" for p in manifest)
    for name in ament.EXECUTABLES:
        assert os.access(prefix / "lib" / "nnac_ros" / name, os.X_OK)
    # a stand-in interpreter that reports how it was called
    (prefix / "bin").mkdir()
    fake_py = prefix / "bin" / "python"
    fake_py.write_text('#!/bin/sh\necho "$0|$*|${PYTHONPATH-unset}|$AMENT_PREFIX_PATH"\n')
    fake_py.chmod(0o755)
    link = tmp_path / "elsewhere" / "plant"
    link.parent.mkdir()
    link.symlink_to(prefix / "lib" / "nnac_ros" / "plant_node")
    env = dict(os.environ, PYTHONPATH="/opt/ros/jazzy/lib/python3.12/site-packages",
               AMENT_PREFIX_PATH=f"/opt/ros/jazzy:{prefix}")
    for exe, name in ((prefix / "lib" / "nnac_ros" / "plant_node", "plant_node"),
                      (link, "plant_node"),
                      (prefix / "lib" / "nnac_ros" / "recorder_node", "recorder_node")):
        out = subprocess.run([str(exe), "--ros-args", "-p", "a:=1"], env=env,
                             capture_output=True, text=True, timeout=10)
        assert out.returncode == 0, out.stderr
        py, args, pythonpath, ament_path = out.stdout.strip().split("|")
        assert Path(py).resolve() == fake_py.resolve()
        assert args == f"-m nnac_ros.ros.ament exec {name} --ros-args -p a:=1"
        assert pythonpath == "unset"
        assert ament_path == env["AMENT_PREFIX_PATH"]     # left as the user set it
    # ament_index_python finds the package in that prefix
    pytest.importorskip("ament_index_python")
    from ament_index_python.packages import get_package_prefix

    monkeypatch.setenv("AMENT_PREFIX_PATH", f"/nonexistent:{prefix}")
    assert Path(get_package_prefix("nnac_ros")).resolve() == prefix.resolve()
    assert ament.check_ament_layout(prefix) == []


def test_a_node_lets_its_peers_leave_before_its_own_teardown(monkeypatch):
    """At the run's end a node waits, bounded, until the peers of ``leave_after`` have left
    the graph (Fast DDS 2.14.5 can deadlock deleting a participant while a remote writer's
    removal is processed): it returns at once when none is there, after they left, or at
    the limit."""
    import time

    from nnac_ros.ros import base

    class Fake:
        leave_after = ("controller_node", "reference_node")

        def __init__(self, gone_after):
            self.calls, self.gone_after = 0, gone_after

        def get_node_names(self):
            self.calls += 1
            return ["recorder_node"] + (["controller_node"] if self.calls <= self.gone_after else [])

    monkeypatch.setattr(base, "DISPOSE_GRACE_S", 0.0)
    f = Fake(gone_after=0)
    base.NnacNode.await_peers_gone(f, limit_s=5.0)
    assert f.calls == 1                                   # nobody to wait for
    f = Fake(gone_after=3)
    t0 = time.monotonic()
    base.NnacNode.await_peers_gone(f, limit_s=5.0)
    assert f.calls == 4 and time.monotonic() - t0 < 1.0   # waited until the controller left
    f = Fake(gone_after=10 ** 9)
    t0 = time.monotonic()
    base.NnacNode.await_peers_gone(f, limit_s=0.2)
    assert 0.2 <= time.monotonic() - t0 < 1.0             # bounded
