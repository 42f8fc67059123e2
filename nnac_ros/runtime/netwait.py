"""Wait, before ``rclpy.init``, for the network interfaces that discovery beyond this host needs.

Fast DDS (2.14) takes the list of this host's IPv4 interfaces once, when the participant
is created (``getifaddrs(3)``, interfaces with ``IFF_RUNNING`` only), and never again: the
addresses it announces to other participants (its metatraffic and default unicast
locators) and its per-interface output sockets come from that list.  An interface that is
up, with an address and a carrier (``IFF_LOWER_UP``), but whose operational state the kernel
has not set yet (``IFF_RUNNING`` comes from the linkwatch work, which runs up to 1 s after
the carrier event), is left out; a participant created in that window announces
``127.0.0.1`` only and the other host never reaches it, for the life of the process.  This
happens to a node started just after its link came up (a boot, a cable, a fresh veth in a
network namespace: the two-host test).

:func:`wait_for_network` waits (at most ``NNAC_NET_WAIT_S``, default 3 s:
:data:`nnac_ros.runtime.settings.NET_WAIT_S`, ``nnac launch --net-wait S``) until

* each static peer (``ROS_STATIC_PEERS``, not loopback) is routed through an interface that
  is ``IFF_RUNNING``, and
* with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``, no IPv4 interface is in that window (up and
  with a carrier but not running).

With localhost-only discovery and no static peers (every test and local run) it returns at
once without looking at the interfaces.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import socket
import sys
import time

from nnac_ros.runtime import settings

NET_WAIT_VAR = settings.NET_WAIT_S.name
NET_WAIT_S = settings.NET_WAIT_S.default
STATIC_PEERS_VAR = "ROS_STATIC_PEERS"

IFF_UP = 0x1
IFF_LOOPBACK = 0x8
IFF_RUNNING = 0x40
IFF_LOWER_UP = 0x10000


class _Sockaddr(ctypes.Structure):
    _fields_ = [("sa_family", ctypes.c_ushort), ("sa_data", ctypes.c_ubyte * 14)]


class _Ifaddrs(ctypes.Structure):
    pass


_Ifaddrs._fields_ = [("ifa_next", ctypes.POINTER(_Ifaddrs)), ("ifa_name", ctypes.c_char_p),
                     ("ifa_flags", ctypes.c_uint), ("ifa_addr", ctypes.POINTER(_Sockaddr)),
                     ("ifa_netmask", ctypes.POINTER(_Sockaddr)), ("ifa_ifu", ctypes.POINTER(_Sockaddr)),
                     ("ifa_data", ctypes.c_void_p)]

_libc = None


def ipv4_interfaces() -> list[tuple[str, int, str]]:
    """``(name, flags, address)`` of every IPv4 address of this host, from ``getifaddrs(3)``
    (the call Fast DDS makes); [] if it cannot be made."""
    global _libc
    if _libc is None:
        _libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        _libc.getifaddrs.argtypes = [ctypes.POINTER(ctypes.POINTER(_Ifaddrs))]
        _libc.freeifaddrs.argtypes = [ctypes.POINTER(_Ifaddrs)]
    head = ctypes.POINTER(_Ifaddrs)()
    if _libc.getifaddrs(ctypes.byref(head)) != 0:
        return []
    out = []
    try:
        p = head
        while p:
            ifa = p.contents
            if ifa.ifa_addr and ifa.ifa_addr.contents.sa_family == socket.AF_INET:
                addr = socket.inet_ntoa(bytes(ifa.ifa_addr.contents.sa_data[2:6]))
                out.append((ifa.ifa_name.decode(errors="replace"), ifa.ifa_flags, addr))
            p = ifa.ifa_next
    finally:
        _libc.freeifaddrs(head)
    return out


def _static_peers(environ) -> list[str]:
    """The IPv4 addresses of the non-loopback static peers (names resolved; unresolvable ones
    left out)."""
    peers = []
    for p in environ.get(STATIC_PEERS_VAR, "").replace(",", ";").split(";"):
        p = p.strip()
        if not p:
            continue
        try:
            a = socket.gethostbyname(p)
        except OSError:
            continue
        if not a.startswith("127."):
            peers.append(a)
    return peers


def _local_addr_to(peer: str) -> str | None:
    """The address of this host that the route to ``peer`` leaves from (None: no route yet)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.connect((peer, 9))            # a UDP connect sends nothing: a route lookup
        return s.getsockname()[0]
    except OSError:
        return None
    finally:
        s.close()


def network_pending(environ=None) -> list[str]:
    """What discovery beyond this host still waits for ([] when nothing)."""
    environ = os.environ if environ is None else environ
    peers = _static_peers(environ)
    subnet = environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip().upper() == "SUBNET"
    if not peers and not subnet:
        return []
    ifs = ipv4_interfaces()
    pending = []
    for peer in peers:
        local = _local_addr_to(peer)
        if local is None:
            pending.append(f"a route to static peer {peer}")
            continue
        for name, flags, addr in ifs:
            if addr == local and not flags & IFF_LOOPBACK and not flags & IFF_RUNNING:
                pending.append(f"{name} ({addr}, the way to {peer}) to be running")
    if subnet:
        for name, flags, addr in ifs:
            carrier = (flags & (IFF_UP | IFF_LOWER_UP)) == (IFF_UP | IFF_LOWER_UP)
            if carrier and not flags & (IFF_RUNNING | IFF_LOOPBACK):
                pending.append(f"{name} ({addr}) to be running")
    return sorted(set(pending))


def wait_for_network(timeout_s: float | None = None, environ=None) -> float:
    """Wait until :func:`network_pending` is empty, at most ``timeout_s`` (default
    ``$NNAC_NET_WAIT_S``, else 3 s; 0: do not wait; a bad value raises
    :class:`~nnac_ros.interface.UsageError`).  Returns the time waited [s]; says on stderr
    what it gave up on."""
    if timeout_s is None:
        timeout_s = settings.net_wait_s(environ)
    environ = os.environ if environ is None else environ
    t0 = time.monotonic()
    pending = network_pending(environ)
    while pending and time.monotonic() - t0 < timeout_s:
        time.sleep(0.02)
        pending = network_pending(environ)
    if pending:
        print(f"nnac: after {timeout_s:g} s still waiting for {', '.join(pending)}; starting DDS anyway "
              f"(this participant may not be reachable from other hosts)", file=sys.stderr, flush=True)
    return time.monotonic() - t0
