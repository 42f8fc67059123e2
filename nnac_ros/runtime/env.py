"""Environment for ROS 2 processes of nnac_ros: localhost-only discovery, private domain ids.

Every process of the project that creates a ROS context must run with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID`` of its own, so that
benchmarks, tests and concurrent runs neither leave the machine nor see each other.

* :func:`ros_env` builds the environment of a child process.
* :func:`ensure_local_discovery` sets the same defaults in this process (call it before
  ``rclpy.init``: rcl reads both variables when the context / participant is created).
* :func:`pick_domain_id` picks a domain id that is not in use on this machine.

Fast DDS port formula (RTPS 2.x spec, section 9.6.1.1, Fast DDS defaults
PB=7400, DG=250, PG=2, d0=0, d1=10, d2=1, d3=11), for domain ``D`` and participant index
``p`` (one participant per ROS context, i.e. per process; ``p`` = 0, 1, 2, ... in order of
creation on the host)::

    discovery multicast   PB + DG*D + d0          = 7400 + 250*D
    user multicast        PB + DG*D + d2          = 7401 + 250*D
    discovery unicast     PB + DG*D + d1 + PG*p   = 7410 + 250*D + 2*p
    user unicast          PB + DG*D + d3 + PG*p   = 7411 + 250*D + 2*p

A port must stay below 65536, so D <= 232.  With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
rmw_fastrtps (Jazzy) clears the multicast locators (the 7400+250*D port is not opened),
keeps the default unicast locator (UDP bound on 0.0.0.0:7410+250*D+2p and
0.0.0.0:7411+250*D+2p, plus shared-memory segments ``/dev/shm/fastrtps_port<port>``) and
adds ``127.0.0.1`` as the only initial peer, so discovery announcements go to
127.0.0.1:7410+250*D+2p for p in 0..3 (Fast DDS ``maxInitialPeersRange`` = 4).  A domain is
therefore "in use" when its ``7410+250*D`` port is bound: that is what
:func:`domain_in_use` tests, together with an advisory lock file that
:func:`pick_domain_id` holds for the life of the process that picked the id.

ROS's own coordination (``domain_coordinator``, package ``ros-jazzy-domain-coordinator``, which
launch_testing and ament's isolated test runner use) reserves a domain id ``D`` by holding a
TCP socket bound on port ``32768 + D`` (``domain_coordinator.impl.PORT_BASE``).  The picker
here speaks the same protocol: an id whose coordinator port is held counts as in use, and
:func:`pick_domain_id` holds that port for the id it picks, so ROS test tools and nnac's
launches and tests never share a domain.  It does not use ``domain_coordinator.domain_id()``
itself: that sees only other coordinator users (not a domain that DDS participants
actually use, e.g. nodes started by hand), its reservation lasts a ``with`` block (ours the
life of the process), and an ``OSError`` raised inside that block is swallowed by its retry
loop and comes out as ``RuntimeError: generator didn't stop after throw()``.

Note: on Linux the ephemeral port range is 32768-60999, i.e. domains 102..214.  A domain
in that range works, but an unrelated ephemeral socket may occupy one of its ports; Fast
DDS then silently moves the participant to another port, which peers that probe only the
initial-peer slots 0..3 may not find (eProsima/Fast-DDS#6528).  Hence the default range
below stays at 10..101.
"""
from __future__ import annotations

import atexit
import contextlib
import errno
import fcntl
import os
import random
import socket
from collections.abc import Mapping

from nnac_ros.interface import UsageError

DISCOVERY_RANGE_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DOMAIN_ID_VAR = "ROS_DOMAIN_ID"
LOCALHOST = "LOCALHOST"

#: Domain ids that :func:`pick_domain_id` draws from by default: [low, high), never 0, and
#: below 102 so that every Fast DDS port (<= 7411+250*101+2*p = 32662+2p) stays under the
#: Linux ephemeral range (32768-60999).
DEFAULT_DOMAIN_RANGE = (10, 102)
MAX_DOMAIN_ID = 232  # highest id whose Fast DDS UDP ports fit below 65536

LOCK_DIR = os.path.join("/tmp", "nnac_ros_domains")

# Fast DDS well-known port parameters (see module docstring).
PORT_BASE = 7400
DOMAIN_GAIN = 250
PARTICIPANT_GAIN = 2
OFFSET_D0 = 0
OFFSET_D1 = 10
OFFSET_D2 = 1
OFFSET_D3 = 11

try:
    from domain_coordinator.impl import PORT_BASE as COORDINATOR_PORT_BASE
except ImportError:     # (not installed: the same constant)
    COORDINATOR_PORT_BASE = 32768

_held_locks: dict[int, int] = {}  # domain id -> fd of its lock file, held by this process
_held_ports: dict[int, socket.socket] = {}  # domain id -> its domain_coordinator socket


def fastdds_ports(domain_id: int, participant: int = 0) -> dict[str, int]:
    """The Fast DDS UDP ports of ``participant`` (index on the host) in ``domain_id``."""
    base = PORT_BASE + DOMAIN_GAIN * int(domain_id)
    return {
        "discovery_multicast": base + OFFSET_D0,
        "user_multicast": base + OFFSET_D2,
        "discovery_unicast": base + OFFSET_D1 + PARTICIPANT_GAIN * participant,
        "user_unicast": base + OFFSET_D3 + PARTICIPANT_GAIN * participant,
    }


def _validate_domain_id(domain_id: int) -> int:
    d = int(domain_id)
    if not 0 <= d <= MAX_DOMAIN_ID:
        raise UsageError(f"ROS domain id must be in 0..{MAX_DOMAIN_ID}, got {domain_id!r}")
    return d


def domain_id_from_env(environ: Mapping[str, str] | None = None) -> int | None:
    """``ROS_DOMAIN_ID`` of ``environ`` (default ``os.environ``) as an int, None when unset
    or empty; ``ValueError`` naming it and the allowed range when it is no domain id (rcl
    would refuse it at ``rclpy.init`` with a traceback, Fast DDS with a port error)."""
    text = (os.environ if environ is None else environ).get(DOMAIN_ID_VAR, "").strip()
    if not text:
        return None
    try:
        d = int(text)
    except ValueError:
        d = -1
    if not 0 <= d <= MAX_DOMAIN_ID or not text.isdigit():
        raise UsageError(f"{DOMAIN_ID_VAR}={text!r} is invalid; allowed: an integer 0-{MAX_DOMAIN_ID}")
    return d


def ros_env(base: Mapping[str, str] | None = None, domain_id: int | None = None) -> dict[str, str]:
    """A copy of ``base`` (default: ``os.environ``) fit for a child process that uses ROS.

    * ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is set to ``LOCALHOST`` unless ``base`` already sets
      it to a non-empty value (an explicit user choice is respected).
    * ``ROS_DOMAIN_ID`` is set to ``domain_id`` when one is given, else left as in ``base``.

    Copying ``os.environ`` also carries the ``LD_LIBRARY_PATH`` and
    ``_ROS_WHEELS_BOOTSTRAP_COMPLETE`` that the ros wheels' ``.pth`` bootstrapper set, so a
    child running the same venv's python skips the bootstrapper's re-exec.
    """
    env = dict(os.environ if base is None else base)
    if not env.get(DISCOVERY_RANGE_VAR, "").strip():
        env[DISCOVERY_RANGE_VAR] = LOCALHOST
    if domain_id is not None:
        env[DOMAIN_ID_VAR] = str(_validate_domain_id(domain_id))
    return env


def _port_free(port: int) -> bool:
    """True if a UDP socket can bind 127.0.0.1:``port`` (no SO_REUSEADDR)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
    except OSError as exc:
        if exc.errno in (errno.EADDRINUSE, errno.EACCES):
            return False
        raise
    finally:
        s.close()
    return True


def _coordinator_socket(domain_id: int) -> socket.socket | None:
    """domain_coordinator's reservation of ``domain_id``: a TCP socket bound on
    ``('', 32768 + D)`` (never listening: it sends and accepts nothing), or None when
    another process holds it."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)     # (not inheritable: PEP 446)
    try:
        s.bind(("", COORDINATOR_PORT_BASE + domain_id))
    except OSError as exc:
        s.close()
        if exc.errno in (errno.EADDRINUSE, errno.EACCES):
            return None
        raise
    return s


def domain_in_use(domain_id: int) -> bool:
    """Cheap check whether some process on this host uses ``domain_id``.

    True when another process holds our lock file for it or domain_coordinator's
    reservation (TCP port 32768+D), or when the discovery ports of participant 0 (unicast
    7410+250*D, or multicast 7400+250*D) are bound.
    """
    d = _validate_domain_id(domain_id)
    if d in _held_locks:
        return True
    ports = fastdds_ports(d, 0)
    if not (_port_free(ports["discovery_unicast"]) and _port_free(ports["discovery_multicast"])):
        return True
    probe = _coordinator_socket(d)
    if probe is None:
        return True
    probe.close()
    path = os.path.join(LOCK_DIR, f"{d}.lock")
    if not os.path.exists(path):
        return False
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


def _try_lock(domain_id: int) -> bool:
    path = os.path.join(LOCK_DIR, f"{domain_id}.lock")
    for _ in range(5):
        os.makedirs(LOCK_DIR, mode=0o1777, exist_ok=True)
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except FileNotFoundError:       # the directory went with the last lock in it: again
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            return False
        try:        # the file its holder removed when it let go is no lock: take the path's
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    else:
        return False
    port = _coordinator_socket(domain_id)       # ROS tools that use domain_coordinator see it taken
    if port is None:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
        return False
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    if not _held_locks:
        atexit.register(_release_all, os.getpid())
    _held_locks[domain_id] = fd
    _held_ports[domain_id] = port
    return True


def _release_all(owner: int) -> None:
    """At exit: let go of every id this process picked, lock files removed (a forked child
    shares the locks' open files and must not release them: only the owner does)."""
    if os.getpid() == owner:
        for d in list(_held_locks):
            release_domain_id(d)


def pid_alive(pid: int) -> bool:
    """Is process ``pid`` alive (of any user)?"""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:     # another user's process
        return True
    return True


def clean_stale_locks() -> list[int]:
    """Remove the lock files in ``LOCK_DIR`` that a process killed before its exit handler
    (SIGKILL, a signal it did not handle) left behind: only this user's files, each only
    when nobody holds its lock (``flock``) and the process id written in it is not alive.
    Removed while held, as :func:`release_domain_id` does, so a picker that opened the file
    meanwhile finds it gone and takes a new one.  Returns the domain ids cleaned."""
    try:
        names = os.listdir(LOCK_DIR)
    except OSError:
        return []
    cleaned = []
    for name in names:
        stem, dot, ext = name.partition(".")
        if not (stem.isdigit() and dot and ext == "lock"):
            continue
        path = os.path.join(LOCK_DIR, name)
        try:
            fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
        except OSError:
            continue
        try:
            if os.fstat(fd).st_uid != os.getuid():
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue                # held: its owner lives
            try:
                if os.stat(path).st_ino != os.fstat(fd).st_ino:
                    continue            # replaced meanwhile by a new holder's
                text = os.read(fd, 32).decode(errors="replace").strip()
                if text.isdigit() and pid_alive(int(text)):
                    continue
                os.unlink(path)
                cleaned.append(int(stem))
            except OSError:
                pass
            finally:
                fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)
    if cleaned:
        try:
            os.rmdir(LOCK_DIR)          # only when nothing else is in it
        except OSError:
            pass
    return cleaned


def pick_domain_id(
    low: int = DEFAULT_DOMAIN_RANGE[0],
    high: int = DEFAULT_DOMAIN_RANGE[1],
    *,
    rng: random.Random | None = None,
    lock: bool = True,
) -> int:
    """Pick a random ROS domain id in ``[low, high)`` that looks free on this host.

    An id is skipped when :func:`domain_in_use` says so.  With ``lock`` (default) the id's
    lock file ``/tmp/nnac_ros_domains/<id>.lock`` is held (``flock``), and so is
    domain_coordinator's reservation (TCP port 32768+id), until :func:`release_domain_id`
    or the end of this process, so concurrent callers (pytest workers, parallel
    benchmarks, ROS test tools) never pick the same id.  Children inherit nothing: the
    lock fd is close-on-exec, the parent holds it for them.  Lock files of dead owners are
    removed first (:func:`clean_stale_locks`).
    """
    low = max(1, int(low))
    high = min(MAX_DOMAIN_ID + 1, int(high))
    if low >= high:
        raise ValueError(f"empty domain id range [{low}, {high})")
    clean_stale_locks()
    candidates = list(range(low, high))
    (rng or random.SystemRandom()).shuffle(candidates)
    for d in candidates:
        if domain_in_use(d):
            continue
        if not lock or _try_lock(d):
            return d
    raise RuntimeError(f"no free ROS domain id in [{low}, {high})")


def release_domain_id(domain_id: int) -> None:
    """Release the lock that :func:`pick_domain_id` took on ``domain_id`` (no-op if none)."""
    port = _held_ports.pop(int(domain_id), None)
    if port is not None:
        port.close()
    fd = _held_locks.pop(int(domain_id), None)
    if fd is not None:
        try:    # removed while still held, so nothing is left in /tmp: a process that opened
            # it meanwhile finds it gone once it gets the lock, and takes a new one (_try_lock)
            os.unlink(os.path.join(LOCK_DIR, f"{int(domain_id)}.lock"))
            os.rmdir(LOCK_DIR)                  # only when it was the last one
        except OSError:
            pass
        try:
            fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)


@contextlib.contextmanager
def run_domain(domain_id: int | None = None):
    """The domain a benchmark's processes use, for a ``with`` block: ``domain_id`` when
    given, else ``ROS_DOMAIN_ID`` when set (:func:`domain_id_from_env`), else a free one
    that :func:`pick_domain_id` reserves and that is released at the end of the block.
    ``ValueError`` for an id out of 0..MAX_DOMAIN_ID or a ``ROS_DOMAIN_ID`` that is none."""
    d = _validate_domain_id(domain_id) if domain_id is not None else domain_id_from_env()
    picked = d is None
    if picked:
        d = pick_domain_id()
    try:
        yield d
    finally:
        if picked:
            release_domain_id(d)


def ensure_local_discovery(domain_id: int | None = None, *, pick: bool = False) -> dict[str, str]:
    """Set this process's ROS discovery defaults in ``os.environ``; call before ``rclpy.init``.

    * ``ROS_AUTOMATIC_DISCOVERY_RANGE`` defaults to ``LOCALHOST`` (an explicit non-empty
      value is kept).
    * ``ROS_DOMAIN_ID``, when not already set (or empty), is set to ``domain_id`` if given,
      or to a fresh :func:`pick_domain_id` if ``pick``; otherwise it is left alone.

    Returns the two values now in force (``ROS_DOMAIN_ID`` may be absent).
    """
    if not os.environ.get(DISCOVERY_RANGE_VAR, "").strip():
        os.environ[DISCOVERY_RANGE_VAR] = LOCALHOST
    if not os.environ.get(DOMAIN_ID_VAR, "").strip():
        if domain_id is not None:
            os.environ[DOMAIN_ID_VAR] = str(_validate_domain_id(domain_id))
        elif pick:
            os.environ[DOMAIN_ID_VAR] = str(pick_domain_id())
    return {k: os.environ[k] for k in (DISCOVERY_RANGE_VAR, DOMAIN_ID_VAR) if k in os.environ}
