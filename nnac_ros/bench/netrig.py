"""Two hosts on one machine, and the impairments of a real network between them.

Two network namespaces ``nnac<tag>a`` / ``nnac<tag>b`` joined by a veth pair
(10.200.0.1/24 and 10.200.0.2/24, inside the namespaces only: nothing reaches a real
interface).  DDS runs over that link alone: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
with the other end as ``ROS_STATIC_PEERS``, and Fast DDS confined to UDPv4 (its
shared-memory transport would carry the data past the link: /dev/shm is not per
namespace).

Impairments (the kernel has no netem here):

* packet loss: an nftables rule on each end's egress of the veth, ``meta l4proto udp
  numgen random mod 100 < N drop``, so N % of the UDP packets are lost each way;
* a bandwidth cap: ``tc qdisc ... tbf`` on each end;
* a partition: ``ip link set DEV down`` for a while, then up.

Needs root, iproute2 (``ip``, ``tc``) and nftables (``nft``).
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

ADDR = {"a": "10.200.0.1", "b": "10.200.0.2"}
_PATH = "/usr/sbin:/sbin:/usr/bin:/bin"
IP = shutil.which("ip") or shutil.which("ip", path=_PATH)
TC = shutil.which("tc") or shutil.which("tc", path=_PATH)
NFT = shutil.which("nft") or shutil.which("nft", path=_PATH)


def unavailable(need_nft: bool = False) -> str | None:
    """Why the rig cannot be made here (None: it can)."""
    if os.geteuid() != 0:
        return "needs root: it creates network namespaces and a veth pair"
    if IP is None or TC is None:
        return "needs iproute2's `ip` and `tc` (apt-get install iproute2)"
    if need_nft and NFT is None:
        return "needs nftables' `nft` for packet loss (apt-get install nftables)"
    return None


def _run(*cmd, check=True, input=None):
    return subprocess.run(list(cmd), capture_output=True, text=True, timeout=30, check=check, input=input)


class Rig:
    """The two namespaces, made on ``__enter__`` and removed (with every process still in
    them) on ``__exit__``."""

    def __init__(self, tag: str | None = None):
        tag = tag or str(os.getpid())
        self.ns = {k: f"nnac{tag}{k}" for k in ADDR}
        self.dev = {k: f"{self.ns[k]}v"[:15] for k in ADDR}
        self._timers: list[threading.Thread] = []
        #: (what, time.time()) of each impairment event, as it happened: "down", "up"
        self.events: list[tuple[str, float]] = []

    def __enter__(self) -> "Rig":
        try:
            for k in ADDR:
                _run(IP, "netns", "add", self.ns[k])
            _run(IP, "link", "add", self.dev["a"], "netns", self.ns["a"], "type", "veth", "peer", "name",
                 self.dev["b"], "netns", self.ns["b"])
            for k in ADDR:
                _run(IP, "-n", self.ns[k], "addr", "add", f"{ADDR[k]}/24", "dev", self.dev[k])
                _run(IP, "-n", self.ns[k], "link", "set", "lo", "up")
                _run(IP, "-n", self.ns[k], "link", "set", self.dev[k], "up")
        except BaseException:
            self.__exit__()
            raise
        return self

    def join_events(self) -> None:
        """Wait for the impairments scheduled in threads to be over."""
        for t in self._timers:
            t.join(timeout=10)

    def __exit__(self, *exc) -> None:
        self.join_events()
        for k in ADDR:
            pids = _run(IP, "netns", "pids", self.ns[k], check=False).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            _run(IP, "netns", "del", self.ns[k], check=False)

    # -- impairments -------------------------------------------------------------------
    def loss(self, percent: int) -> None:
        """Drop ``percent`` % of the UDP packets leaving each end of the link."""
        for k in ADDR:
            rules = (f"table inet nnac_loss {{\n chain out {{\n  type filter hook output priority 0; policy accept;\n"
                     f'  oifname "{self.dev[k]}" meta l4proto udp numgen random mod 100 < {int(percent)} drop\n'
                     " }\n}\n")
            _run(IP, "netns", "exec", self.ns[k], NFT, "-f", "-", input=rules)

    def rate(self, kbit: int) -> None:
        """Cap each end's egress at ``kbit`` kbit/s (token bucket, 400 ms of queue)."""
        for k in ADDR:
            _run(IP, "netns", "exec", self.ns[k], TC, "qdisc", "add", "dev", self.dev[k], "root", "tbf",
                 "rate", f"{int(kbit)}kbit", "burst", "16kb", "latency", "400ms")

    def partition(self, seconds: float, after: float = 0.0) -> None:
        """Take the link down for ``seconds``, ``after`` seconds from now (in a thread)."""
        def go():
            time.sleep(after)
            _run(IP, "-n", self.ns["a"], "link", "set", self.dev["a"], "down", check=False)
            self.events.append(("down", time.time()))
            time.sleep(seconds)
            _run(IP, "-n", self.ns["a"], "link", "set", self.dev["a"], "up", check=False)
            self.events.append(("up", time.time()))
        t = threading.Thread(target=go, daemon=True)
        t.start()
        self._timers.append(t)

    def counters(self, side: str = "a") -> dict:
        st = json.loads(_run(IP, "-n", self.ns[side], "-s", "-j", "link", "show", self.dev[side]).stdout)[0]["stats64"]
        return {"rx": st["rx"]["packets"], "tx": st["tx"]["packets"], "tx_dropped": st["tx"].get("dropped", 0)}

    # -- processes ---------------------------------------------------------------------
    def env(self, side: str, domain_id: int) -> dict:
        other = ADDR["b" if side == "a" else "a"]
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": other,
                "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "ROS_DOMAIN_ID": str(domain_id)}

    def popen(self, side: str, domain_id: int, argv: list[str], **kw) -> subprocess.Popen:
        """``argv`` in namespace ``side`` with the rig's DDS environment."""
        cmd = [IP, "netns", "exec", self.ns[side], "env", *(f"{k}={v}" for k, v in self.env(side, domain_id).items()),
               *argv]
        kw.setdefault("stdout", subprocess.PIPE)
        kw.setdefault("stderr", subprocess.STDOUT)
        return subprocess.Popen(cmd, text=True, stdin=subprocess.DEVNULL, **kw)

    def launch(self, side: str, domain_id: int, *args: str) -> subprocess.Popen:
        """``nnac launch ARGS`` in namespace ``side``."""
        return self.popen(side, domain_id, [sys.executable, "-m", "nnac_ros.cli", "launch", "--domain-id",
                                            str(domain_id), *args])
