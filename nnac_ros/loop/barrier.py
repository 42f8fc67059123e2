"""The plant's start barrier: when step 0 may go, without ROS.

:class:`StartBarrier` knows who has said ready on ``/nnac/ready`` and decides, each time
the node asks, whether to wait, to probe the link (realtime) or to start; after
:data:`~nnac_ros.interface.WAIT_REPORT_S` of waiting it says once what for.
:class:`Probe` is the realtime handshake: one probe per period, padded to the bytes a step
of the loop sends (:func:`nnac_ros.interface.probe_pad_floats`), so that it loads the link
as the run will (the controller answers each at once), until ``PROBE_MIN_SHARE`` of the
last ``PROBE_N`` came back within ``PROBE_OK_S`` (warm processes, code paths and DDS paths;
a controller still busy with its start-up; a link that carries the loop's bytes: a share,
not a run, so that a lossy link that carries the loop passes), at most ``PROBE_LIMIT_S``;
then its verdict: with ``start_barrier = require`` the plant refuses to start (exit
status 5) with one line saying what it measured and what the loop needs, with ``warn`` it
starts anyway.
"""
from __future__ import annotations

import collections
import statistics
import time
from typing import Callable

from nnac_ros import interface

#: after every awaited node is ready, let the remaining matches settle [s]
SETTLE_S = 0.3
PROBE_N = 100          # 0.2 s of the loop's rhythm: one probe per period
PROBE_OK_S = 0.001
PROBE_MIN_SHARE = 0.8
PROBE_LIMIT_S = 5.0

#: what :meth:`StartBarrier.step` says
WAIT, PROBE, START = "wait", "probe", "start"


def settle_s(lockstep: bool, wait_for) -> float:
    """The pause between "everything matched" and step 0.  No pause in lockstep when the
    plant waits for nnac's controller and reference: each of them says ready only once
    both ends of its loop topics are matched (the controller: its readers of /y and the
    reference have their writers, its /u writer has the plant's reader; the reference:
    its writers have the controller's readers, its /clock reader has the plant's writer),
    and the plant has checked its own, so no first sample can meet an end not yet
    matched (a reliable sample that does waits for the writer's next heartbeat, 3 s).
    Otherwise (a peer that is not nnac's, or realtime without the probe barrier)
    ``SETTLE_S``."""
    nnac_peers = {interface.CONTROLLER_NODE, interface.REFERENCE_NODE} <= set(wait_for)
    return 0.0 if lockstep and nnac_peers else SETTLE_S


class StartBarrier:
    """Who of ``wait_for`` has said ready, and whether step 0 may go; ``log(line)`` says
    once, ``report_after`` s after ``t0``, what the plant still waits for."""

    def __init__(self, wait_for, lockstep: bool, log: Callable[[str], None], *,
                 report_after: float = interface.WAIT_REPORT_S, clock: Callable[[], float] = time.monotonic):
        self.wait_for = tuple(wait_for)
        self.ready: set[str] = set()
        self.settle = settle_s(lockstep, self.wait_for)
        self.log, self.report_after, self.clock = log, report_after, clock
        self.t0 = clock()
        self._said = False
        self._start_at = None

    def said_ready(self, name: str) -> bool:
        """``name`` said ready; True the first time."""
        if name in self.ready:
            return False
        self.ready.add(name)
        return True

    def pair_names(self) -> list[str] | None:
        """Whom to pair with on /u: the controller that said ready, when the plant waited
        for it (else None: every publisher there at the first u)."""
        ctrl = [n for n in self.wait_for if n == interface.CONTROLLER_NODE and n in self.ready]
        return ctrl or None

    def waiting(self) -> list[str]:
        """The awaited nodes that have not said ready."""
        return [n for n in self.wait_for if n not in self.ready]

    def step(self, u_publishers: int, u_topic: str, matched: Callable[[], bool],
             probe_peer: Callable[[], bool]) -> str:
        """:data:`WAIT`, :data:`PROBE` (the controller answers probes: run the
        :class:`Probe`) or :data:`START`.  Before anything else every awaited node has said
        ready and, when it awaits any, ``u_topic`` has a publisher; then ``matched()`` (every
        output has its readers); then, unless probing, the settle pause."""
        waiting = self.waiting()
        if waiting or (self.wait_for and u_publishers < 1):
            if not self._said and self.clock() - self.t0 > self.report_after:
                self._said = True
                self.log("waiting for " + (", ".join(waiting) + " to say ready on " + interface.READY
                                           if waiting else "a publisher on " + u_topic) + " before step 0")
            return WAIT
        if not matched():
            return WAIT
        now = self.clock()
        if probe_peer():
            return PROBE
        if self._start_at is None:
            self._start_at = now + self.settle
            return WAIT
        return START if now >= self._start_at else WAIT


class Probe:
    """The probe phase, started at ``since``: ids to send, their round trips, the verdict.
    ``relative_degree`` and ``td`` size what the loop needs (for the verdict's line)."""

    def __init__(self, since: float, td: float, relative_degree: int):
        self.since, self.td, self.relative_degree = since, td, relative_degree
        self.id = -1
        self.n = 0
        self.sent: dict[int, float] = {}
        self.answered: set[int] = set()
        self.ok = collections.deque(maxlen=PROBE_N)
        self.rtt = collections.deque(maxlen=PROBE_N)

    def send(self, now: float) -> int | None:
        """The id of the probe to send now, or None: the time is up (see :meth:`verdict`)."""
        if now - self.since > PROBE_LIMIT_S:
            return None
        last = self.id
        if last >= 0 and last not in self.answered:
            self.ok.append(False)          # not answered within its period
            self.n += 1
        pid = self.id = last + 1
        self.sent[pid] = now
        self.sent.pop(pid - 2 * PROBE_N, None)
        self.answered.discard(pid - 2 * PROBE_N)
        return pid

    def ack(self, pid: int, now: float) -> str | None:
        """Probe ``pid`` came back at ``now``; the line to say when the barrier is passed, else None."""
        sent = self.sent.get(pid)
        if sent is None or pid in self.answered:
            return None
        self.answered.add(pid)
        self.rtt.append(now - sent)
        if pid != self.id:
            return None                    # late: counted as not answered when the next probe went
        ok = self.ok
        ok.append(now - sent < PROBE_OK_S)
        self.n += 1
        if len(ok) >= PROBE_N and sum(ok) >= PROBE_MIN_SHARE * PROBE_N:
            return (f"start barrier: {self.n} probes, {sum(ok)} of the last {PROBE_N} round trips "
                    f"within {PROBE_OK_S * 1e3:g} ms, {now - self.since:.3f} s")
        return None

    def verdict(self, policy: str) -> tuple[bool, str]:
        """The barrier's time is up: (refuse to start, the line saying so) under the
        ``start_barrier`` ``policy`` (``require``: refuse, exit status 5; ``warn``: start anyway)."""
        what = self.measured()
        if policy == "require":
            return True, (f"plant_node: {what}: refusing to start (start_barrier = require; "
                          "start_barrier:=warn starts anyway)")
        return False, what + "; starting anyway (start_barrier = warn)"

    def measured(self) -> str:
        """What the barrier measured in its time and what the loop needs (one line)."""
        ok, rtt = self.ok, self.rtt
        med = f"{statistics.median(rtt) * 1e3:.3g} ms" if rtt else "none came back"
        need = interface.loop_bits_per_s(self.relative_degree, self.td)
        return (f"start barrier: in {PROBE_LIMIT_S:g} s the controller answered {sum(ok)} of the last {len(ok)} "
                f"probes within {PROBE_OK_S * 1e3:g} ms (needed: {PROBE_MIN_SHARE:.0%} of {PROBE_N}); round trip "
                f"median {med}; the loop needs about {need[0] / 1e6:.1f} Mbit/s to the controller and "
                f"{need[1] / 1e6:.1f} Mbit/s back, each y answered within {self.td * 1e3:g} ms")
