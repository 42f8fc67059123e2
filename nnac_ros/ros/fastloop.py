"""A lean executor for the hot path of the nodes.

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set from every entity of the node
(subscriptions, timers, the six parameter services, guard conditions) and dispatches
through tasks on each wake-up; :class:`FastLoop` waits on one ``WaitSet`` that holds only
the data subscriptions.

**Why not rclpy's public ``EventsExecutor``**: it is no faster on these loops (``nnac
bench`` measures all three loops in every run; the figures are in docs/benchmarks.md), and
it cannot do what the nodes need:

* a callback that takes the message info (the publication sequence number, by which the
  realtime loop pairs y, u and the reference and the recorder counts what it got) raises ``SystemError: null argument to
  internal routine``; and it has no passive subscriptions, no batch takes (the recorder),
  no absolute-deadline timers (the realtime step), no hook after a batch (``after_take``).

So FastLoop stays the loop of every node in both timings (one loop, one set of
semantics); ``NNAC_EXECUTOR=events`` runs the lockstep loop nodes on ``EventsExecutor``
for comparison.  The rclpy internals it needs are in :mod:`nnac_ros.ros.rclpy_private`.

**The contract with a node** is its :class:`LoopHooks` (``node.loop``): the node registers
there what the loop serves (subscriptions, timers, batch takes, the hooks below) and says
when it is hot; FastLoop reads nothing else of the node.

:class:`FastLoop` runs that lean loop for the node's data subscriptions and its
periodic hot callbacks (the realtime plant's 2 ms step, on steady-clock deadlines that
do not drift), and gives the node's ordinary executor a non-blocking turn every
``slow_period`` seconds for everything else (every ``START_SLOW_PERIOD_S`` while the
node starts up, ``node.hot`` False): start-up timers, parameter services, the
``use_sim_time`` clock.  Callbacks are the node's own; exceptions raised in them
(``StopNode``) end :meth:`spin` as with rclpy's executors.

After the messages of one wake-up are taken the loop calls the hooks' ``after_take()``:
a node that wants to act once per batch (the realtime controller answers the newest of
several waiting y) does it there.

Subscriptions made with ``wake=False`` (the controller's reference: it runs ahead and is
needed only when a y comes) are not in the wait set: every waiting message of theirs
is taken first, on each wake-up, before the ready ones.  While the hooks'
``passive_wanted()`` says True (a y waits for its reference) they are waited on too.
So in a realtime run the controller wakes about once per step, not about 3 times (for
the y, then for the reference's three topics).

With a poll period (the recorder: ``POLL_PERIOD_S``) the loop does not wake on each
message: it takes every waiting message in a batch every ``poll_period``.  The DDS
layer queues in between (the recorder's histories hold a whole run), and a recorder
that wakes ~100 times a second instead of ~10,000 leaves the cores to the loop.
"""
from __future__ import annotations

import time
from collections.abc import Callable

from .rclpy_private import WaitSet, take_all

SLOW_PERIOD_S = 0.1
#: the slow turn's period while the node starts up (``node.hot`` False: no hot loop yet to
#: keep clear), so that readiness, matching and the start check are not served 0.1 s apart
START_SLOW_PERIOD_S = 0.005
POLL_PERIOD_S = 0.01


class LoopHooks:
    """What a node gives :class:`FastLoop`: its data subscriptions (``wake``: does a
    message wake the loop; ``with_info``: does the callback take the message info), its
    hot timers, an optional poll period (batch takes instead of waking per message), and
    two callbacks: ``after_take()`` once per batch and ``passive_wanted()`` (should the loop
    also wait for the ``wake=False`` subscriptions now).  ``hot``: False while the node
    starts up (its ordinary callbacks are then served every ``START_SLOW_PERIOD_S``)."""

    def __init__(self, after_take: Callable[[], None] = lambda: None,
                 passive_wanted: Callable[[], bool] = lambda: True):
        self.after_take = after_take
        self.passive_wanted = passive_wanted
        self.subscriptions: list = []
        self.passive: list = []
        self.with_info: dict = {}
        self.timers: list = []
        self.poll_period = 0.0
        self.hot = False

    def add_subscription(self, sub, wake: bool = True, with_info: bool = False) -> None:
        self.subscriptions.append(sub)
        self.with_info[sub] = with_info
        if not wake:
            self.passive.append(sub)

    def add_timer(self, timer: "FastTimer") -> None:
        self.timers.append(timer)

    def remove_timer(self, timer: "FastTimer") -> None:
        self.timers.remove(timer)

    def take_in_batches(self, period: float) -> None:
        """Take every waiting message every ``period`` s instead of waking for each."""
        self.poll_period = float(period)

    def take(self, sub) -> int:
        """Take and dispatch every message waiting on ``sub`` (one of the registered)."""
        return take_all(sub, self.with_info.get(sub, False))


class FastLoop:
    """The lean loop of ``node``, whose :class:`LoopHooks` (``node.loop``) say what it serves;
    ``executor`` (the node's ordinary one) gets a non-blocking turn every ``slow_period``."""

    def __init__(self, node, executor, slow_period: float = SLOW_PERIOD_S, stop=None, drain: bool = False):
        self.hooks = hooks = node.loop
        self.poll_period = hooks.poll_period     # > 0: take in batches every poll_period instead of on each message
        self.node = node
        self.stop = stop or (lambda: False)
        self.drain_on_stop = drain
        self.ex = executor
        self.slow_period = slow_period
        self._ws = None
        self._n = -1

    def _rebuild(self, subs):
        self._ws = WaitSet(self.node.context, subs)
        passive = set(self.hooks.passive)
        self._active = [s for s in subs if s not in passive]
        self._passive = [s for s in subs if s in passive]
        self._n = len(subs)

    def spin(self) -> None:
        ex, hooks = self.ex, self.hooks
        ctx = self.node.context
        next_slow = 0.0
        mono = time.monotonic
        after_take, take = hooks.after_take, hooks.take
        while ctx.ok():
            if self.stop():
                if self.drain_on_stop:
                    self.drain()
                return
            subs = hooks.subscriptions
            if len(subs) != self._n:
                self._rebuild(subs)
            now = mono()
            deadline = next_slow
            for t in hooks.timers:
                if t.next_at < deadline:
                    deadline = t.next_at
            if subs and self.poll_period:
                time.sleep(max(0.0, min(deadline - now, self.poll_period)))
                for s in subs:
                    take(s)
                after_take()
            elif subs:
                passive = self._passive
                ready = self._ws.wait(subs if passive and hooks.passive_wanted() else self._active,
                                      max(0.0, deadline - now))
                for s in passive:
                    take(s)
                for s in ready:
                    if s not in passive:
                        take(s)
                after_take()
            else:
                time.sleep(max(0.0, min(deadline - now, self.slow_period)))
            now = mono()
            for t in hooks.timers:
                if now >= t.next_at:
                    t.fire(now)
            if now >= next_slow:
                ex.spin_once(timeout_sec=0.0)
                next_slow = mono() + (self.slow_period if hooks.hot else START_SLOW_PERIOD_S)


    def drain(self, quiet_s: float = 0.15, limit_s: float = 30.0) -> int:
        """Take every message already delivered to the data subscriptions, until none has
        come for ``quiet_s`` (or ``limit_s`` passed); returns how many."""
        n = 0
        end = time.monotonic() + limit_s
        last = time.monotonic()
        subs, take = self.hooks.subscriptions, self.hooks.take
        while time.monotonic() < end and time.monotonic() - last < quiet_s:
            got = sum(take(s) for s in subs)
            if got:
                n += got
                last = time.monotonic()
            else:
                time.sleep(0.005)
        return n


class FastTimer:
    """A periodic callback run by :class:`FastLoop` on steady-clock deadlines
    ``t0 + k * period`` (a late tick does not shift the later ones)."""

    RESYNC_PERIODS = 50

    def __init__(self, period: float, callback):
        self.period = period
        self.callback = callback
        self.next_at = time.monotonic() + period
        self.scheduled = self.next_at - period    # the deadline of the tick being run
        self.resyncs = 0

    def fire(self, now: float) -> None:
        """Run the tick due at ``next_at`` (late ticks run back to back, catching up)."""
        self.scheduled = self.next_at
        self.next_at += self.period
        if self.next_at < now - self.RESYNC_PERIODS * self.period:   # hopelessly late (suspended)
            self.next_at = now + self.period
            self.resyncs += 1
        self.callback()
