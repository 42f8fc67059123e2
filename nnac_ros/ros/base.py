"""What the three nodes share: parameter declaration from the schema, the readiness
handshake on ``/nnac/ready``, Float64 publishing helpers."""
from __future__ import annotations

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64, String

from .. import topics as T
from .paramdecl import declare_all, install_runtime_validation
from .qos import DATA_QOS

READY_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       history=HistoryPolicy.KEEP_LAST, depth=10)


class NnacNode(Node):
    """A node whose parameters come from :mod:`nnac_ros.core.params`."""

    node_name = ""

    def __init__(self):
        super().__init__(self.node_name)
        self.params = declare_all(self, self.node_name)
        install_runtime_validation(self, self.node_name, self._apply_params)
        self._ready_pub = None
        self.fast_subscriptions = []   # data subscriptions, served by FastLoop's lean wait set
        self.fast_timers = []          # hot periodic callbacks (the realtime step)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)

    def _apply_params(self, changes: dict) -> None:
        """Apply run-time parameter changes (already range-checked); raise
        ValueError to reject."""
        self.params.update(changes)

    def wall_timer(self, period: float, callback):
        """A timer on the steady clock: it fires also under ``use_sim_time`` before any
        /clock arrives (start-up handshakes, watchdogs, realtime stepping)."""
        return self.create_timer(period, callback, clock=self._steady)

    def fast_subscription(self, msg_type, topic: str, callback, qos, raw: bool = False):
        """A data subscription on the hot path (see :mod:`nnac_ros.ros.fastloop`)."""
        sub = self.create_subscription(msg_type, topic, callback, qos, raw=raw)
        self.fast_subscriptions.append(sub)
        return sub

    def fast_timer(self, period: float, callback):
        from .fastloop import FastTimer
        t = FastTimer(period, callback)
        self.fast_timers.append(t)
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
        return all(pub.get_subscription_count() >= n + rec for pub, n in pubs_and_min)

    def announce_ready(self) -> None:
        """Tell the plant that this node's inputs are matched (``/nnac/ready``)."""
        if self._ready_pub is None:
            self._ready_pub = self.create_publisher(String, T.READY, READY_QOS)
        self._ready_pub.publish(String(data=self.get_name()))
        self.get_logger().info("ready")

    def on_exit(self, context_ok: bool) -> None:
        """Called once by the runner before the node is destroyed; ``context_ok`` is
        False after a signal already shut the context down (publishing is then
        impossible, printing still works)."""
