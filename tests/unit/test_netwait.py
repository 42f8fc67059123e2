"""nnac_ros.runtime.netwait: a node waits, before rclpy.init, for the interfaces that discovery
beyond this host needs to be running (Fast DDS takes the interface list once, at the
participant's creation).  The interface list and the route lookup are replaced by fakes;
the two-host test (tests/netns/test_two_hosts.py) runs the real thing."""
import socket

import pytest

from nnac_ros.runtime import netwait

UP, LOWER, RUN, LO = netwait.IFF_UP, netwait.IFF_LOWER_UP, netwait.IFF_RUNNING, netwait.IFF_LOOPBACK


@pytest.fixture
def fake_host(monkeypatch):
    """A host whose interfaces (``host["ifs"]``) and route (``host["route"]``) a test sets."""
    host = {"ifs": [("lo", UP | LO | RUN | LOWER, "127.0.0.1")], "route": {}, "listed": 0}

    def ifs():
        host["listed"] += 1
        return list(host["ifs"])
    monkeypatch.setattr(netwait, "ipv4_interfaces", ifs)
    monkeypatch.setattr(netwait, "_local_addr_to", lambda peer: host["route"].get(peer))
    return host


def test_localhost_only_without_peers_looks_at_nothing(fake_host):
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert netwait.network_pending(env) == [] and fake_host["listed"] == 0
    assert netwait.wait_for_network(5.0, env) < 0.5
    # loopback peers need no interface either
    assert netwait.network_pending({**env, "ROS_STATIC_PEERS": "127.0.0.1;localhost"}) == []


def test_a_static_peer_waits_for_the_interface_its_route_leaves_by(fake_host):
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": "10.200.0.1"}
    assert netwait.network_pending(env) == ["a route to static peer 10.200.0.1"]
    fake_host["route"]["10.200.0.1"] = "10.200.0.2"
    fake_host["ifs"].append(("veth0", UP | LOWER, "10.200.0.2"))        # carrier, not running yet
    assert netwait.network_pending(env) == ["veth0 (10.200.0.2, the way to 10.200.0.1) to be running"]
    fake_host["ifs"][-1] = ("veth0", UP | LOWER | RUN, "10.200.0.2")
    assert netwait.network_pending(env) == []


def test_subnet_waits_for_every_interface_with_a_carrier_to_be_running(fake_host):
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    fake_host["ifs"] += [("eth0", UP | LOWER, "192.0.2.5"), ("eth1", UP, "198.51.100.7")]   # eth1: no carrier
    assert netwait.network_pending(env) == ["eth0 (192.0.2.5) to be running"]
    fake_host["ifs"][1] = ("eth0", UP | LOWER | RUN, "192.0.2.5")
    assert netwait.network_pending(env) == []


def test_wait_returns_once_the_interface_runs(fake_host, monkeypatch):
    env = {"ROS_STATIC_PEERS": "10.200.0.1"}
    fake_host["route"]["10.200.0.1"] = "10.200.0.2"
    fake_host["ifs"].append(("veth0", UP | LOWER, "10.200.0.2"))
    real_ifs = netwait.ipv4_interfaces

    def becomes_running():
        if fake_host["listed"] >= 3:
            fake_host["ifs"][-1] = ("veth0", UP | LOWER | RUN, "10.200.0.2")
        return real_ifs()
    monkeypatch.setattr(netwait, "ipv4_interfaces", becomes_running)
    waited = netwait.wait_for_network(10.0, env)
    assert fake_host["listed"] >= 3 and waited < 5.0


def test_gives_up_after_the_timeout_with_one_line(fake_host, capsys):
    env = {"ROS_STATIC_PEERS": "10.200.0.1"}
    waited = netwait.wait_for_network(0.1, env)
    assert waited >= 0.1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a route to static peer 10.200.0.1" in err[0] and "starting DDS anyway" in err[0]


def test_bad_wait_setting_is_refused_by_name(fake_host):
    from nnac_ros.interface import UsageError
    with pytest.raises(UsageError, match=r"NNAC_NET_WAIT_S='soon' is invalid; allowed: a number from 0 to 60"):
        netwait.wait_for_network(None, {netwait.NET_WAIT_VAR: "soon"})


def test_this_hosts_interfaces_are_read():
    ifs = netwait.ipv4_interfaces()
    lo = [f for f in ifs if f[2] == "127.0.0.1"]
    assert lo and lo[0][1] & LO, ifs
    assert all(socket.inet_aton(a) for _, _, a in ifs)
