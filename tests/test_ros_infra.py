"""Tests of the ROS 2 infrastructure in nnac_ros.ros: child environments, domain ids, pub/sub.

This module makes the whole test process localhost-only with a private ROS domain at import
time, before anything calls ``rclpy.init`` (rcl reads both variables when a context is
created).
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from nnac_ros.ros import env as rosenv

# --- network safety: set before any ROS context exists in this process -------------------
if not os.environ.get(rosenv.DISCOVERY_RANGE_VAR, "").strip():
    os.environ[rosenv.DISCOVERY_RANGE_VAR] = rosenv.LOCALHOST
if os.environ.get(rosenv.DOMAIN_ID_VAR, "").strip() in ("", "0"):
    os.environ[rosenv.DOMAIN_ID_VAR] = str(rosenv.pick_domain_id())
TEST_DOMAIN = int(os.environ[rosenv.DOMAIN_ID_VAR])


def test_process_runs_localhost_only():
    assert os.environ[rosenv.DISCOVERY_RANGE_VAR] == "LOCALHOST" or os.environ.get(
        "NNAC_ALLOW_NON_LOCAL_ROS") == "1"
    assert TEST_DOMAIN != 0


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


def test_in_process_pubsub_smoke():
    rclpy = pytest.importorskip("rclpy")
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    ctx = Context()
    rclpy.init(context=ctx, domain_id=TEST_DOMAIN)
    node = executor = None
    try:
        node = rclpy.create_node("nnac_test_smoke", context=ctx,
                                 start_parameter_services=False, enable_rosout=False)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        got: list[float] = []
        pub = node.create_publisher(Float64, "/nnac_test/smoke", qos)
        node.create_subscription(Float64, "/nnac_test/smoke", lambda m: got.append(m.data), qos)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        deadline = time.monotonic() + 10.0
        i = 0
        while not got and time.monotonic() < deadline:  # bounded: ~10 s at most
            i += 1
            pub.publish(Float64(data=float(i)))
            for _ in range(5):
                executor.spin_once(timeout_sec=0.02)
                if got:
                    break
        assert got, "no message received in 10 s"
        assert 1.0 <= got[0] <= float(i)
        # once matched, a burst arrives complete and in order on one reliable topic
        got.clear()
        for k in range(5):
            pub.publish(Float64(data=100.0 + k))
        end = time.monotonic() + 5.0
        while len(got) < 5 and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        assert got == [100.0, 101.0, 102.0, 103.0, 104.0]
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert not ctx.ok()


def test_ament_layout_install_and_wrapper(tmp_path, monkeypatch):
    """The ros2-run layout: marker + executable wrappers under a prefix, found by
    ament_index_python, each wrapper running <prefix>/bin/python -m <module> (also when
    invoked through a symlink), with a sourced system ROS kept out."""
    import subprocess

    from nnac_ros.ros import ament

    prefix = tmp_path / "venv"
    written = ament.install_ament_layout(prefix)
    assert len(written) == 1 + len(ament.EXECUTABLES)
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
    for exe, module in ((prefix / "lib" / "nnac_ros" / "plant_node", "plant_node"),
                        (link, "plant_node"),
                        (prefix / "lib" / "nnac_ros" / "recorder_node", "nnac_ros.recorder")):
        out = subprocess.run([str(exe), "--ros-args", "-p", "a:=1"], env=env,
                             capture_output=True, text=True, timeout=10)
        assert out.returncode == 0, out.stderr
        py, args, pythonpath, ament_path = out.stdout.strip().split("|")
        assert Path(py).resolve() == fake_py.resolve()
        assert args == f"-m {module} --ros-args -p a:=1"
        assert pythonpath == "unset"
        assert ament_path == env["AMENT_PREFIX_PATH"]     # left as the user set it
    # ament_index_python finds the package in that prefix
    pytest.importorskip("ament_index_python")
    from ament_index_python.packages import get_package_prefix

    monkeypatch.setenv("AMENT_PREFIX_PATH", f"/nonexistent:{prefix}")
    assert Path(get_package_prefix("nnac_ros")).resolve() == prefix.resolve()
    assert ament.check_ament_layout(prefix) == []
