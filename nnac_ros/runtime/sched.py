"""Process and thread scheduling of the loop's nodes, ROS-free (``nnac launch --priority``).

Three priorities (:data:`PRIORITIES`):

``normal``  nothing changed (lockstep's default: the recorder must keep up with a loop that
            runs as fast as it can).
``nice``    realtime's default: the plant's and the controller's processes at niceness
            ``LOOP_NICE`` = -10 with a short requested slice (``sched_runtime`` of
            sched_setattr, honoured by Linux >= 6.12), set before exec
            (:func:`pre_exec`), so that every thread of the node, DDS's included, has them.
``rt``      as ros2_control's controller_manager does it: ``nice`` for the process (its DDS
            threads), and the loop thread alone (the node's main thread, which runs
            FastLoop) at ``SCHED_FIFO`` (priority :data:`RT_PRIORITY`, 50 as ros2_control's
            ``thread_priority``), its memory locked (``mlockall``) and optionally pinned to
            one CPU (:func:`enter_realtime`, called by the node at the start of its loop).
            The FIFO policy carries ``SCHED_RESET_ON_FORK``: a thread that DDS creates later
            starts at SCHED_OTHER, so no DDS thread ever runs at the loop's priority.

Why the DDS threads are not FIFO: a FIFO thread runs until it blocks, and the loop thread
waits for samples that DDS's receive threads deliver.  With every thread of a process at
one FIFO priority (``chrt -f 50`` on the launcher) a thread that polls instead of blocking
keeps the threads it waits on off its core; with the loop thread alone at FIFO and the
loop blocking in its wait set between steps, DDS's threads run whenever the loop waits.

Where SCHED_FIFO is refused (no CAP_SYS_NICE and an rtprio limit below the priority; a
container without ``--cap-add=sys_nice``) or the memory cannot be locked (memlock limit),
:func:`refusal` names what to grant in one line and the node runs at ``nice``.

This module makes the system calls (the launcher's flags: :mod:`nnac_ros.cli.launch`);
the ``NNAC_RT_*`` settings are read by :mod:`nnac_ros.runtime.settings`.
"""
from __future__ import annotations

import ctypes
import functools
import os
import resource
import signal
import threading

PRIORITIES = ("nice", "normal", "rt")
LOOP_NICE = -10
#: the loop thread's SCHED_FIFO priority with ``--priority rt`` (ros2_control's default)
RT_PRIORITY = 50
#: what to grant where the real-time policy or the memory lock is refused
GRANT = ("grant CAP_SYS_NICE, or the limits rtprio 99 and memlock unlimited (limits.conf, ulimit -r 99 -l "
         "unlimited), or in a container --cap-add=sys_nice --ulimit rtprio=99 --ulimit memlock=-1")
_CAP_SYS_NICE, _CAP_IPC_LOCK = 23, 14
PR_SET_PDEATHSIG = 1
#: mlockall(2)'s flags: ``MCL_ONFAULT`` (Linux >= 4.4) locks each page when it is first
#: touched instead of faulting in every mapping at once: a Python node's address space holds
#: reservations (thread stacks, DDS segments, allocator arenas) far beyond its resident set
MCL_CURRENT, MCL_FUTURE, MCL_ONFAULT = 1, 2, 4


class _SchedAttr(ctypes.Structure):
    """``struct sched_attr`` of sched_setattr(2)."""
    _fields_ = [("size", ctypes.c_uint32), ("sched_policy", ctypes.c_uint32), ("sched_flags", ctypes.c_uint64),
                ("sched_nice", ctypes.c_int32), ("sched_priority", ctypes.c_uint32),
                ("sched_runtime", ctypes.c_uint64), ("sched_deadline", ctypes.c_uint64),
                ("sched_period", ctypes.c_uint64), ("sched_util_min", ctypes.c_uint32),
                ("sched_util_max", ctypes.c_uint32)]


_SYSCALLS = {"x86_64": (314, 315), "aarch64": (274, 275)}     # sched_setattr, sched_getattr


@functools.cache
def libc():
    """The C library, loaded at the first spawn (not at import) with the functions the
    children's pre-exec code calls already looked up: that code (after fork, before exec,
    in a process with threads) only calls into it and never runs the dynamic loader."""
    c = ctypes.CDLL(None, use_errno=True)
    c.syscall, c.prctl, c.mlockall      # noqa: B018  (ctypes caches a function at its first look-up)
    return c


def sched_attr(pid: int = 0, nice: int | None = None, slice_ns: int | None = None,
               lib=None) -> tuple[int, int] | None:
    """Set (when ``nice`` is given) or read SCHED_OTHER's niceness and requested slice
    (``sched_runtime``: the EEVDF scheduler of Linux >= 6.12 gives a task that asks for
    a short slice an early deadline, so it preempts sooner on wake-up).  Returns
    (nice, slice_ns), or None where the call is unavailable or refused."""
    got = _getattr(pid, lib)
    if nice is None:
        return None if got is None else (got.sched_nice, got.sched_runtime)
    nr = _SYSCALLS.get(os.uname().machine)
    if nr is None:
        return None
    lib = libc() if lib is None else lib
    a = _SchedAttr()
    a.size, a.sched_policy, a.sched_nice, a.sched_runtime = ctypes.sizeof(a), os.SCHED_OTHER, nice, slice_ns
    if lib.syscall(nr[0], pid, ctypes.byref(a), 0) != 0:
        return None
    return nice, slice_ns


def _getattr(pid: int, lib=None) -> _SchedAttr | None:
    nr = _SYSCALLS.get(os.uname().machine)
    if nr is None:
        return None
    lib = libc() if lib is None else lib
    a = _SchedAttr()
    if lib.syscall(nr[1], pid, ctypes.byref(a), ctypes.sizeof(a), 0) != 0:
        return None
    return a


def pre_exec(priority: str, slice_ns: int):
    """Child pre-exec: own process group, SIGKILL when the parent dies, and the process's
    scheduling: ``nice`` and ``rt`` niceness ``LOOP_NICE`` with the slice ``slice_ns``
    (set before exec, so every thread the node creates, DDS's included, inherits it;
    refused silently: the launcher reports what the node got); ``normal`` nothing.  The
    FIFO policy of ``rt`` is the node's own, on its loop thread (:func:`enter_realtime`)."""
    lib = libc()

    def pre():
        os.setpgrp()
        try:
            lib.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except OSError:
            pass
        if priority in ("nice", "rt"):
            if (sched_attr(0, LOOP_NICE, slice_ns, lib) is None
                    and sched_attr(0, 0, slice_ns, lib) is None):
                try:
                    os.setpriority(os.PRIO_PROCESS, 0, LOOP_NICE)
                except OSError:
                    pass
    return pre


def priority_of(pid: int, slice_ns: int) -> str:
    """What thread ``pid`` (a process's main thread: its loop thread) runs with:
    'FIFO 50', 'nice -10, slice 0.1 ms', 'nice -10' or 'normal' (the slice named when it is
    the one requested, ``slice_ns``)."""
    try:
        if os.sched_getscheduler(pid) & ~os.SCHED_RESET_ON_FORK == os.SCHED_FIFO:
            return f"FIFO {os.sched_getparam(pid).sched_priority}"
    except OSError:
        return "unknown"
    got = sched_attr(pid)
    try:
        n = os.getpriority(os.PRIO_PROCESS, pid) if got is None else got[0]
    except OSError:
        return "unknown"
    parts = [f"nice {n}"] if n else []
    if got and got[1] == slice_ns:
        parts.append(f"slice {slice_ns / 1e6:g} ms")
    return ", ".join(parts) or "normal"


def _capable(bit: int) -> bool:
    """Has this process the capability ``bit`` in its effective set?"""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("CapEff:"):
                    return bool(int(line.split()[1], 16) >> bit & 1)
    except (OSError, ValueError):
        pass
    return False


def fifo_refusal(priority: int) -> str | None:
    """Why SCHED_FIFO at ``priority`` would be refused here, or None: tried on a thread
    made for the purpose (the policy of a thread is its own, so this process's other threads
    are untouched), which ends at once."""
    err = []

    def probe():
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            err.append(exc)

    t = threading.Thread(target=probe, name="nnac-fifo-probe", daemon=True)
    t.start()
    t.join()
    if not err:
        return None
    soft = resource.getrlimit(resource.RLIMIT_RTPRIO)[0]
    limit = "unlimited" if soft == resource.RLIM_INFINITY else str(soft)
    why = "no CAP_SYS_NICE" if not _capable(_CAP_SYS_NICE) else "refused by the kernel or the cgroup"
    return f"SCHED_FIFO {priority} refused ({err[0].strerror}: {why}, rtprio limit {limit})"


def memlock_refusal() -> str | None:
    """Why ``mlockall`` of a whole node would fail here, or None: without CAP_IPC_LOCK
    the memlock limit must be unlimited (a node's memory grows past any small limit, and
    with ``MCL_FUTURE`` an allocation past it would fail)."""
    soft = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0]
    if soft == resource.RLIM_INFINITY or _capable(_CAP_IPC_LOCK):
        return None
    return f"memory not locked (no CAP_IPC_LOCK, memlock limit {soft // 1024} KiB)"


def refusal(priority: int, lock_memory: bool = True) -> tuple[str | None, bool, bool]:
    """``(line, fifo, lock)``: what of ``rt`` this process may have (``fifo``: SCHED_FIFO
    at ``priority``; ``lock``: mlockall, when asked for) and, where something is missing,
    the one line that says what and what to grant (else None)."""
    fifo_why = fifo_refusal(priority)
    lock_why = memlock_refusal() if lock_memory else None
    missing = [w for w in (fifo_why, lock_why) if w]
    if not missing:
        return None, True, lock_memory
    rest = "the loop runs at nice" if fifo_why else "the loop runs at SCHED_FIFO, its memory unlocked"
    return f"--priority rt: {'; '.join(missing)}; {GRANT}; {rest}", fifo_why is None, lock_memory and not lock_why


def check_cpu(cpu: int | None) -> int | None:
    """``cpu`` if this process may run on it (None passes); ``ValueError`` naming the
    allowed CPUs otherwise."""
    if cpu is None:
        return None
    allowed = sorted(os.sched_getaffinity(0))
    if cpu not in allowed:
        raise ValueError(f"CPU {cpu} is not one this process may run on; allowed: "
                         f"{', '.join(map(str, allowed))}")
    return cpu


#: the name prefixes of Fast DDS 2.14's reception threads (one per input locator: the
#: shared-memory ports, UDP and TCP sockets); its other threads (timed events ``dds.ev``,
#: the asynchronous writer ``dds.asyn``, the shared-memory watchdog ``dds.shm.wdog``) keep
#: the process's policy
DDS_RECEPTION_THREADS = ("dds.shm.", "dds.udp.", "dds.tcp.")


def dds_reception_threads() -> list[int]:
    """The thread ids of this process's DDS reception threads (by their names)."""
    out = []
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/comm") as f:
                name = f.read().strip()
        except OSError:
            continue
        if name.startswith(DDS_RECEPTION_THREADS) and name != "dds.shm.wdog":
            out.append(int(tid))
    return out


def enter_realtime(priority: int, cpu: int | None = None, lock_memory: bool = True,
                   dds_priority: int | None = None) -> tuple[str, str | None]:
    """Make the calling thread the real-time loop thread: ``SCHED_FIFO`` at ``priority``
    with ``SCHED_RESET_ON_FORK`` (threads made later start at SCHED_OTHER), the DDS
    reception threads (:func:`dds_reception_threads`, which deliver what the loop waits
    for, and block in between) at ``SCHED_FIFO`` ``dds_priority`` (default ``priority - 1``;
    0: left at SCHED_OTHER), the process's memory locked (``mlockall(MCL_CURRENT |
    MCL_FUTURE | MCL_ONFAULT)``: what it touches stays in memory; when ``lock_memory`` and
    the limits allow it) and the thread pinned to ``cpu`` (when given: :func:`check_cpu`
    first).  Returns ``(got, line)``: what the thread runs with, in words, and the one line
    saying what was refused and what to grant (None when nothing was).  Nothing is raised
    for a refusal: the loop then runs at the process's niceness."""
    line, fifo, lock = refusal(priority, lock_memory)
    got = []
    if fifo:
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(priority))
        got.append(f"SCHED_FIFO {priority}")
        dds = priority - 1 if dds_priority is None else dds_priority
        if dds > 0:
            tids = dds_reception_threads()
            for tid in tids:
                os.sched_setscheduler(tid, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(dds))
            got.append(f"{len(tids)} DDS reception threads at SCHED_FIFO {dds}")
    else:
        got.append("nice")
    if lock:
        lib = libc()
        if lib.mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) == 0:
            got.append("memory locked")
        else:
            e = ctypes.get_errno()
            line = (line + "; " if line else "--priority rt: ") + f"mlockall failed ({os.strerror(e)}); {GRANT}"
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})
        got.append(f"CPU {cpu}")
    return ", ".join(got), line


_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def cpu_times(pid: int) -> tuple[float, float] | None:
    """(user, system) CPU time of process ``pid`` so far [s] (utime and stime of
    /proc/PID/stat, every thread's), or None when it is gone."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return int(fields[11]) * _TICK_S, int(fields[12]) * _TICK_S


#: the groups of a node's threads in :func:`thread_cpu`
THREAD_GROUPS = ("loop", "dds reception", "dds other", "other")


def thread_cpu(pid: int) -> dict[str, float] | None:
    """User + system CPU time of process ``pid``'s threads so far [s], by group
    (:data:`THREAD_GROUPS`): its loop thread (the main thread), Fast DDS's reception
    threads (:data:`DDS_RECEPTION_THREADS`), its other ``dds.*`` threads, the rest
    (rclpy's, the logger's, the libraries'); None when the process is gone.  Threads that
    ended before the call are not counted."""
    out = dict.fromkeys(THREAD_GROUPS, 0.0)
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return None
    for tid in tids:
        try:
            with open(f"/proc/{pid}/task/{tid}/stat", "rb") as f:
                raw = f.read()
        except OSError:
            continue
        name = raw[raw.index(b"(") + 1: raw.rindex(b")")].decode(errors="replace")
        fields = raw.rsplit(b")", 1)[1].split()
        if int(tid) == pid:
            group = "loop"
        elif name.startswith(DDS_RECEPTION_THREADS) and name != "dds.shm.wdog":
            group = "dds reception"
        elif name.startswith("dds."):
            group = "dds other"
        else:
            group = "other"
        out[group] += (int(fields[11]) + int(fields[12])) * _TICK_S
    return out
