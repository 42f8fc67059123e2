"""Two hosts: the plant, the reference and the recorder on one, the controller on the
other, as two network namespaces joined by a veth pair (10.200.0.1/24 and 10.200.0.2/24,
inside the namespaces only).  DDS discovers over that link alone, either by multicast
(``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``: the namespaces have no interface but ``lo`` and
the veth) or with no multicast at all (``LOCALHOST`` and ``ROS_STATIC_PEERS`` = the other
end's address); Fast DDS is confined to UDPv4
(its shared-memory transport would otherwise carry the data past the link: /dev/shm is
not per namespace), and the veth's packet counters show that every step crossed it.  The
lockstep run's bag equals the offline simulator.

Needs root and iproute2: skipped otherwise, with the reason, unless
``NNAC_REQUIRE_NETNS=1`` (set by ``.ci/run``: CI runs as root), which makes it a failure.
"""
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import assert_bag_equals_sim_step_by_step
from nnac_ros.bag import verify_bag
from nnac_ros.core import Scenario, simulate
from nnac_ros.loop.diagnostics import worst_levels

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = "first-order-adaptive"
DURATION = 2.0          # 1000 lockstep steps
ADDR = {"a": "10.200.0.1", "b": "10.200.0.2"}


IP = shutil.which("ip") or shutil.which("ip", path="/usr/sbin:/sbin")


def _ip(*args, check=True):
    return subprocess.run([IP, *args], capture_output=True, text=True, timeout=30, check=check)


def _unavailable() -> str | None:
    if os.geteuid() != 0:
        return "needs root: it creates network namespaces and a veth pair"
    if IP is None:
        return "needs iproute2's `ip` (apt-get install iproute2)"
    return None


def _require_netns() -> None:
    """Skip (with the reason) where namespaces cannot be made; fail instead under
    ``NNAC_REQUIRE_NETNS=1``."""
    why = _unavailable()
    if why is None:
        probe = _ip("netns", "add", f"nnac{os.getpid()}p", check=False)
        if probe.returncode != 0:
            why = f"`ip netns add` failed: {probe.stderr.strip()}"
        else:
            _ip("netns", "del", f"nnac{os.getpid()}p", check=False)
    if why is not None:
        if os.environ.get("NNAC_REQUIRE_NETNS") == "1":
            pytest.fail(f"NNAC_REQUIRE_NETNS=1 but the two-host test cannot run: {why}")
        pytest.skip(why)


@pytest.fixture
def hosts():
    """Two namespaces ``nnac<pid>a`` / ``nnac<pid>b`` joined by a veth pair, lo up;
    removed afterwards (with anything still running in them: only this test's processes)."""
    _require_netns()
    ns = {k: f"nnac{os.getpid()}{k}" for k in ADDR}
    dev = {k: f"{ns[k]}v" for k in ADDR}       # <= 15 characters
    try:
        for k in ADDR:
            _ip("netns", "add", ns[k])
        _ip("link", "add", dev["a"], "netns", ns["a"], "type", "veth", "peer", "name", dev["b"], "netns", ns["b"])
        for k in ADDR:
            _ip("-n", ns[k], "addr", "add", f"{ADDR[k]}/24", "dev", dev[k])
            _ip("-n", ns[k], "link", "set", "lo", "up")
            _ip("-n", ns[k], "link", "set", dev[k], "up")
        yield ns, dev
    finally:
        for k in ADDR:
            pids = _ip("netns", "pids", ns[k], check=False).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            _ip("netns", "del", ns[k], check=False)


def _counters(ns, dev) -> dict:
    st = json.loads(_ip("-n", ns, "-s", "-j", "link", "show", dev).stdout)[0]["stats64"]
    return {"rx": st["rx"]["packets"], "tx": st["tx"]["packets"]}


#: the two ways of discovering the other host (docs/networks.md, "Two machines"): multicast on the
#: host's subnets, or no multicast at all and the other host named as a static peer
DISCOVERY = {"subnet-multicast": {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"},
             "localhost-static-peer": {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": None}}


def _launch_in(ns, other_addr, discovery, *args):
    env = {k: (other_addr if v is None else v) for k, v in DISCOVERY[discovery].items()}
    env.update(FASTDDS_BUILTIN_TRANSPORTS="UDPv4", ROS_DOMAIN_ID=os.environ["ROS_DOMAIN_ID"])
    cmd = [IP, "netns", "exec", ns, "env", *(f"{k}={v}" for k, v in env.items()),
           sys.executable, "-m", "nnac_ros.cli", "launch", "--scenario", SCENARIO, "--duration", str(DURATION),
           "--domain-id", os.environ["ROS_DOMAIN_ID"], *args]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            stdin=subprocess.DEVNULL)


@pytest.mark.slow
@pytest.mark.parametrize("discovery", list(DISCOVERY))
def test_plant_and_controller_on_two_hosts(hosts, tmp_path, discovery):
    ns, dev = hosts
    # the hosts see nothing but their loopback and the link: discovery cannot reach a real interface
    for k in ADDR:
        links = [ln.split(":")[1].strip().split("@")[0] for ln in _ip("-n", ns[k], "-o", "link").stdout.splitlines()]
        assert sorted(links) == sorted(["lo", dev[k]]), links
    before = _counters(ns["a"], dev["a"])
    bag = tmp_path / "bag"
    ctrl = _launch_in(ns["b"], ADDR["a"], discovery, "--only", "controller_node", "--no-bag")
    try:
        rig = _launch_in(ns["a"], ADDR["b"], discovery, "--only", "reference_node", "plant_node", "recorder_node",
                         "--bag", str(bag))
        try:
            rig_out, _ = rig.communicate(timeout=180)
        finally:
            if rig.poll() is None:
                rig.kill()
        # the controller's host ends with the run's last step (it has the run's length)
        ctrl_out, _ = ctrl.communicate(timeout=60)
    finally:
        if ctrl.poll() is None:
            ctrl.kill()
            ctrl.communicate()
    after = _counters(ns["a"], dev["a"])
    assert rig.returncode == 0, rig_out[-3000:]
    assert "nnac launch: ok" in rig_out, rig_out[-3000:]
    assert ctrl.returncode == 0 and "nnac launch: ok" in ctrl_out, ctrl_out[-3000:]
    steps = round(DURATION / 0.002)
    # every step crossed the link: y_k (and /clock, the reference) to the controller, u_k back
    sent, received = after["tx"] - before["tx"], after["rx"] - before["rx"]
    print(f"{discovery}: veth {dev['a']}: {sent} packets sent, {received} received over {steps} steps")
    assert sent >= steps and received >= steps, (sent, received)
    assert verify_bag(str(bag)).ok
    assert_bag_equals_sim_step_by_step(str(bag), simulate(Scenario.load(SCENARIO), duration=DURATION))
    # /diagnostics of both hosts in the rig's bag
    worst = worst_levels(bag)
    assert set(worst) == {"plant_node", "controller_node", "reference_node", "recorder_node"}, worst
    assert all(e["level"] == "OK" for e in worst.values()), worst


def test_without_root_it_skips_with_the_reason_unless_required(monkeypatch):
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    monkeypatch.delenv("NNAC_REQUIRE_NETNS", raising=False)
    with pytest.raises(pytest.skip.Exception, match="needs root"):
        _require_netns()
    monkeypatch.setenv("NNAC_REQUIRE_NETNS", "1")
    with pytest.raises(pytest.fail.Exception, match="NNAC_REQUIRE_NETNS=1 but .* needs root"):
        _require_netns()
