"""What the nodes share: parameter declaration from the schema, the readiness
handshake on ``/nnac/ready``, Float64 publishing helpers, ``/diagnostics``."""
from __future__ import annotations

import socket

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Float64, String

from nnac_ros.loop import diagnostics

from .. import interface
from .fastloop import FastTimer, LoopHooks
from .paramdecl import declare_all, install_runtime_validation
from .qos import DATA_QOS, READY_QOS

#: at the run's end, the longest a node waits for its peers to leave the graph [s]
PEERS_GONE_S = 1.0
#: and then for their participants' removal to be processed [s]
DISPOSE_GRACE_S = 0.05


class NnacNode(Node):
    """A node whose parameters come from :mod:`nnac_ros.core.params`."""

    node_name = ""
    #: what the node does, in its /diagnostics status name ``<node>: <function>``
    diagnostic_function = "node"

    def __init__(self):
        super().__init__(self.node_name)
        self.params = declare_all(self, self.node_name)
        install_runtime_validation(self, self.node_name, self._apply_params)
        self._ready_pub = None
        #: what FastLoop serves (its contract with the node): the data subscriptions, the hot
        #: timers (the realtime step), the batch hooks; ``loop.hot`` is False while the node
        #: starts up (its ordinary callbacks are then served every START_SLOW_PERIOD_S), True
        #: once it said ready (the plant: once it starts stepping)
        self.loop = LoopHooks(self.after_take, self.passive_wanted)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_deltas = diagnostics.Deltas()
        self._diag_hw = socket.gethostname()
        self._diag_pub = self.create_publisher(DiagnosticArray, diagnostics.TOPIC, DATA_QOS)
        self._diag_timer = self.wall_timer(diagnostics.PERIOD_S, self.publish_diagnostics)

    def _apply_params(self, changes: dict) -> None:
        """Apply run-time parameter changes (already range-checked); raise
        ValueError to reject."""
        self.params.update(changes)

    def wall_timer(self, period: float, callback):
        """A timer on the steady clock: it fires also under ``use_sim_time`` before any
        /clock arrives (start-up handshakes, watchdogs, realtime stepping)."""
        return self.create_timer(period, callback, clock=self._steady)

    def fast_subscription(self, msg_type, topic: str, callback, qos, raw: bool = False, wake: bool = True,
                          with_info: bool = False):
        """A data subscription on the hot path (see :mod:`nnac_ros.ros.fastloop`).  With
        ``wake=False`` its messages are taken whenever the loop wakes for another reason,
        and waited for only while :meth:`passive_wanted` is True.  With ``with_info`` the
        callback is ``callback(msg, seq)``, ``seq`` the sample's publication sequence
        number (1 for the writer's first sample)."""
        if with_info:        # rclpy passes (msg, MessageInfo) to a two-argument callback, and so does FastLoop
            def cb(msg, info, _cb=callback):
                _cb(msg, info["publication_sequence_number"])
        else:
            cb = callback
        sub = self.create_subscription(msg_type, topic, cb, qos, raw=raw)
        self.loop.add_subscription(sub, wake=wake, with_info=with_info)
        return sub

    def drop_entities(self, subscriptions, publishers, timers) -> None:
        """Destroy every subscription, publisher and timer of the node but those given
        (what it had before: a managed node's cleanup), the loop's hooks with them."""
        for sub in [s for s in self.subscriptions if s not in subscriptions]:
            if sub in self.loop.subscriptions:
                self.loop.subscriptions.remove(sub)
                self.loop.passive[:] = [s for s in self.loop.passive if s is not sub]
                self.loop.with_info.pop(sub, None)
            self.destroy_subscription(sub)
        for pub in [p for p in self.publishers if p not in publishers]:
            self.destroy_publisher(pub)
        for timer in [t for t in self.timers if t not in timers]:
            self.destroy_timer(timer)

    def passive_wanted(self) -> bool:
        """Should the loop also wait for the ``wake=False`` subscriptions now?"""
        return True

    def after_take(self) -> None:
        """Called by :class:`~nnac_ros.ros.fastloop.FastLoop` after the messages of one
        wake-up have been taken (nodes that act once per batch override it)."""

    def fast_timer(self, period: float, callback):
        t = FastTimer(period, callback)
        self.loop.add_timer(t)
        return t

    def float_publisher(self, topic: str):
        return self.create_publisher(Float64, topic, DATA_QOS)

    def publish_float(self, pub, value: float) -> None:
        m = Float64()
        m.data = float(value)
        pub.publish(m)

    def outputs_matched(self, pubs_and_min) -> bool:
        """True when every publisher has at least its minimum number of matched
        subscriptions, plus one for the recorder when the network records."""
        rec = 1 if self.params.get("recording") else 0
        pubs_and_min = list(pubs_and_min) + [(self._diag_pub, 0)]   # the recorder records /diagnostics too
        return all(pub.get_subscription_count() >= n + rec for pub, n in pubs_and_min)

    def announce_ready(self) -> None:
        """Tell the plant that this node's inputs are matched (``/nnac/ready``)."""
        if self._ready_pub is None:
            self._ready_pub = self.create_publisher(String, interface.READY, READY_QOS)
        self._ready_pub.publish(String(data=self.get_name()))
        self.get_logger().info("ready")
        self.loop.hot = True

    #: nodes this one lets leave the graph before it destroys its own DDS participant at the
    #: run's end (see :meth:`await_peers_gone`)
    leave_after: tuple = ()

    def await_peers_gone(self, limit_s: float = PEERS_GONE_S) -> None:
        """Before the node is destroyed at the run's end: wait (at most ``limit_s``) until
        the nodes of :attr:`leave_after` that are in the graph have left it, then
        ``DISPOSE_GRACE_S`` for their participants' removal.  Fast DDS 2.14.5 can deadlock
        deleting a participant while it processes a remote writer's removal (the deleting
        thread spins in ``DomainParticipant::set_listener`` holding the lock that the
        discovery thread's ``onWriterDiscovery`` waits for; docs/known-issues.md); the loop's
        nodes all end at the run's last step, so their teardowns are put one after the other
        instead."""
        import time
        names = set(self.leave_after)
        if not names:
            return
        end = time.monotonic() + limit_s
        present = names & set(self.get_node_names())
        if not present:
            return
        while present and time.monotonic() < end:
            time.sleep(0.01)
            present = names & set(self.get_node_names())
        time.sleep(DISPOSE_GRACE_S)

    def on_exit(self, context_ok: bool) -> None:
        """Called once by the runner before the node is destroyed; ``context_ok`` is
        False after a signal already shut the context down (publishing is then
        impossible, printing still works)."""

    # -- /diagnostics ----------------------------------------------------------------
    def diagnostic_status(self) -> tuple[int, str, dict]:
        """(level, message, key/values) of this node now; nodes override it.  It runs
        once per second in the node's thread, between steps of the loop: use the counters
        the node keeps, and :meth:`diag_since` for "in the last period" (no large numpy work)."""
        return diagnostics.OK, "running", {}

    def diag_since(self, name: str, value) -> float:
        """How much counter ``name`` grew since the previous /diagnostics publication."""
        return self._diag_deltas.since(name, value)

    def publish_diagnostics(self) -> None:
        """Publish this node's ``DiagnosticStatus`` on ``/diagnostics`` (the 1 Hz timer,
        and once more when the node ends)."""
        try:
            level, message, values = self.diagnostic_status()
        except Exception as exc:  # noqa: BLE001  (a report must not end the node)
            level, message, values = diagnostics.ERROR, f"diagnostics failed: {exc!r}", {}
        self._diag_deltas.commit()
        st = DiagnosticStatus(level=bytes([int(level)]), name=f"{self.get_name()}: {self.diagnostic_function}",
                              message=message, hardware_id=self._diag_hw,
                              values=[KeyValue(key=str(k), value=diagnostics.fmt(v)) for k, v in values.items()])
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(arr)

    def final_diagnostics(self) -> None:
        """The last /diagnostics status (the run's final state), once: the runner publishes
        it before it gives the node's last samples their moment to reach their readers
        (``runner._flush_publishers``), :meth:`destroy_node` if nobody did."""
        import rclpy
        if self._diag_pub is None or not rclpy.ok(context=self.context):
            return
        try:
            self.publish_diagnostics()
        except Exception:  # noqa: BLE001  (best effort at shutdown)
            pass
        self._diag_pub = None

    def destroy_node(self):
        """A last /diagnostics status (when :meth:`final_diagnostics` was not called)
        before the node goes."""
        pub = self._diag_pub
        if pub is not None:
            from rclpy.duration import Duration
            self.final_diagnostics()
            try:
                pub.wait_for_all_acked(Duration(seconds=0.1))   # see runner._flush_publishers
            except Exception:  # noqa: BLE001  (best effort at shutdown)
                pass
        return super().destroy_node()
