"""Spinning helpers that avoid two rclpy pitfalls measured on the PyPI Jazzy wheels.

1. ``rclpy.experimental.EventsExecutor`` never runs a callback when it is spun without a
   timeout: ``spin()``, ``spin_once()`` and ``spin_until_future_complete(f)`` busy-loop
   at 100 % CPU and execute nothing (its events queue waits until
   ``steady_clock::time_point::max()``, which overflows in a build whose libstdc++
   converts the deadline to ``system_clock`` for ``pthread_cond_timedwait``).  With a
   finite timeout (up to ~1e9 s) it works and is ~2x faster than the
   ``SingleThreadedExecutor``.  :func:`spin` always passes one.

2. The ``SingleThreadedExecutor`` costs ~75 us of Python per callback even when messages
   are already queued (~200 us per wake-up); a hand-rolled loop on one
   ``_rclpy.WaitSet`` costs ~5 us per raw message.  :class:`SubscriptionDrainer` is that
   loop, for a node that only has subscriptions (the recorder).
"""
from __future__ import annotations

import time
from typing import Any, Callable, Iterable

#: Longest single wait handed to an executor (s); short enough for a responsive stop check.
POLL_S = 0.5


def spin(executor, *, until: Callable[[], bool] | None = None,
         timeout_sec: float | None = None, poll_sec: float = POLL_S) -> bool:
    """Spin ``executor`` (any rclpy executor, EventsExecutor included) with finite waits.

    Returns True when ``until()`` became true, False when ``timeout_sec`` elapsed or the
    context was shut down.  Exceptions raised by callbacks propagate as with
    ``executor.spin()``; with the EventsExecutor, ``ExternalShutdownException`` is raised
    when the context is shut down while spinning, as in rclpy's own executors.
    """
    from rclpy.task import Future

    end = None if timeout_sec is None else time.monotonic() + timeout_sec
    ctx = executor.context
    events = not hasattr(executor, "_wait_for_ready_callbacks")  # the C++ EventsExecutor
    never = Future()
    while ctx.ok():
        if until is not None and until():
            return True
        wait = poll_sec
        if end is not None:
            wait = min(wait, end - time.monotonic())
            if wait <= 0:
                return False
        if events:
            # runs every ready callback until the wait ends (spin_once would stop after one)
            executor.spin_until_future_complete(never, timeout_sec=wait)
        else:
            executor.spin_once(timeout_sec=wait)
    return False


class SubscriptionDrainer:
    """Wait on a set of subscriptions and take every queued message, without an executor.

    ``drain(handler, timeout_sec)`` waits until at least one subscription has data (or
    the timeout, or SIGINT via rclpy's signal guard condition), then takes all queued
    messages of every ready subscription, calling ``handler(subscription, msg)`` for
    each (``msg`` is ``bytes`` for ``raw=True`` subscriptions), and returns the number
    taken.  The subscriptions' own callbacks are not called.  Calling ``drain`` in a loop
    with a short ``time.sleep`` in between batches wake-ups (what a recorder wants).
    """

    def __init__(self, node, subscriptions: Iterable[Any]):
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.signals import SignalHandlerGuardCondition

        self.node = node
        self.context = node.context
        self.subscriptions = list(subscriptions)
        self._by_ptr = {s.handle.pointer: s for s in self.subscriptions}
        self._sigint = SignalHandlerGuardCondition(context=self.context)
        self._ws = _rclpy.WaitSet(len(self.subscriptions), 1, 0, 0, 0, 0, self.context.handle)

    def drain(self, handler: Callable[[Any, Any], None], timeout_sec: float = POLL_S) -> int:
        ws = self._ws
        ws.clear_entities()
        for s in self.subscriptions:
            ws.add_subscription(s.handle)
        ws.add_guard_condition(self._sigint.handle)
        ws.wait(max(0, int(timeout_sec * 1e9)))
        n = 0
        for ptr in ws.get_ready_entities("subscription"):
            sub = self._by_ptr[ptr]
            h, msg_type, raw = sub.handle, sub.msg_type, sub.raw
            while True:
                taken = h.take_message(msg_type, raw)
                if taken is None:
                    break
                handler(sub, taken[0])
                n += 1
        return n

    def destroy(self) -> None:
        self._sigint.destroy()
        self._ws.destroy_when_not_in_use()
