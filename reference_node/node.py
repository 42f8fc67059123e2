"""reference_node: yd, yd', ..., yd^(r) on /yd, /yd_d1, ..., one Float64 topic each.

Sample k is the reference at t_k = k Td, published as the (k+1)-th message of every
topic, from k = 0, in both timings.

lockstep: driven by ``/clock``, which the plant publishes every ``clock_every`` steps; on
the clock of step k it publishes the reference of every step up to k + 2 clock_every +
LEAD (LEAD = 2), so that r_k is waiting at the controller when y_k arrives (the next
clock comes clock_every steps later) and the reference is off the critical path of the
loop: one burst of samples every clock_every steps, not three messages per step.  With a
run length (``duration`` > 0, K steps) no sample goes past the run's last step K - 1, in
either timing: a bag holds as many samples of each reference topic as y.
realtime: driven by the plant's ``/y`` (best effort: the newest y, never a wait for a
lost one): y_k is the k-th y of the plant (its publication sequence number minus one,
so it counts from the plant's first y whatever this node missed), and for it every
sample up to k + RT_LEAD is published; samples 0 .. RT_LEAD go out once the controller
listens, and whenever y come (also before the controller listens).  With a run length
(``duration`` > 0) the node ends once the plant has reached its last step.  A reference that
starts after the plant (a plant that is not nnac's, already running) publishes every
sample from 0 at its first y, so that sample k stays the (k+1)-th message; a controller
that joins later answers from the first y whose sample it has received.  A run-time
change of the reference parameters takes effect RT_LEAD samples later.  The node takes
``/y`` in batches every ``POLL_PERIOD_S`` (10 ms, 5 steps) instead of waking for each y,
and so publishes its samples in bursts: the controller then wakes once per burst for its
reference instead of once per sample and topic, which leaves the two cores to the loop.
Which samples go out when: :mod:`nnac_ros.loop.reference`.
"""
from __future__ import annotations

import time

from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, String

from nnac_ros import interface
from nnac_ros.core.sim import build_reference, steps_for
from nnac_ros.interface import CONTROLLER_NODE, EXIT_OK
from nnac_ros.loop import diagnostics
from nnac_ros.loop.reference import RT_LEAD, ReferenceStepper
from nnac_ros.ros.base import NnacNode
from nnac_ros.ros.fastloop import POLL_PERIOD_S
from nnac_ros.ros.qos import READY_QOS, loop_reader_qos
from nnac_ros.ros.runner import StopNode, run_node

CONTROLLER_WAIT_S = 2.0     # realtime: how long the first lead waits for the controller's readiness


class ReferenceNode(NnacNode):
    """The ROS shell of the reference: topics and timers wired to a
    :class:`~nnac_ros.loop.reference.ReferenceStepper`."""

    node_name = "reference_node"
    diagnostic_function = "reference generator"

    def __init__(self):
        super().__init__()
        p = self.params
        self.ref = build_reference(p)
        self.pubs = [self.float_publisher(t) for t in interface.reference_topics(p["relative_degree"])]
        K = steps_for(p["duration"], p["td"]) if p["duration"] > 0 else None
        self.stepper = s = ReferenceStepper(self.ref, self._publish, K, p["td"], p["clock_every"], self._finish)
        qos = loop_reader_qos(p["timing"])
        if p["timing"] == "lockstep":
            self.sub_clock = self.fast_subscription(Clock, interface.CLOCK_TOPIC, self._on_clock, qos)
        else:
            self.loop.take_in_batches(POLL_PERIOD_S)     # batch takes of /y (FastLoop)
            self.loop.after_take = s.after_take
            self.fast_subscription(Float64, interface.Y, self._on_y, qos, with_info=True)
        self.peers_ready = set()
        self._t_created, self._wait_said = time.monotonic(), False
        self._matched_at = None
        if p["timing"] == "realtime":
            self.create_subscription(String, interface.READY, self._on_ready, READY_QOS)
        self._ready_timer = self.wall_timer(0.02, self._check_ready)

    def _apply_params(self, changes):
        super()._apply_params(changes)
        from dataclasses import replace
        keys = {"signal", "amplitude", "start_time", "frequency", "offset"} & set(changes)
        if keys:
            newp = replace(self.ref.p, **{k: changes[k] for k in keys})
            newp.validate()
            self.ref.p = newp

    def _say_waiting(self, what: str) -> None:
        """Say once, after WAIT_REPORT_S, what the node waits for."""
        if not self._wait_said and time.monotonic() - self._t_created > interface.WAIT_REPORT_S:
            self._wait_said = True
            self.get_logger().info(f"waiting for {what}")

    def _on_ready(self, msg):
        self.peers_ready.add(msg.data)

    def _check_ready(self):
        # wait until the controller (and the recorder) listen; in lockstep until /clock is
        # matched too: the plant starts at once when this node is ready (plant_node._settle_s)
        if not self.outputs_matched([(pub, 1) for pub in self.pubs]):
            self._say_waiting("a subscriber on " + ", ".join(p.topic_name for p in self.pubs if
                                                             p.get_subscription_count() < 1) + " (the controller)"
                              + (" and the recorder" if self.params.get("recording") else ""))
            return
        if self.params["timing"] == "lockstep" and self.sub_clock.get_publisher_count() < 1:
            self._say_waiting("the plant's " + interface.CLOCK_TOPIC)   # (the plant starts once this node is ready)
            return
        if self.params["timing"] == "realtime":
            # the lead goes out once the controller's readers have matched this node's writers
            # too (its readiness says so): best-effort readers drop what comes before; a
            # controller that never announces (not nnac's) gets it after CONTROLLER_WAIT_S
            self._matched_at = self._matched_at or time.monotonic()
            if CONTROLLER_NODE not in self.peers_ready and time.monotonic() - self._matched_at < CONTROLLER_WAIT_S:
                return
            self.stepper.publish_up_to(RT_LEAD)   # r_0 .. r_RT_LEAD wait at the controller for y_0
        self._ready_timer.cancel()
        self.announce_ready()

    def diagnostic_status(self):
        """/diagnostics: the samples published (the reference has no fault state)."""
        n = self.stepper.published
        kv = {"samples": n, "signal": self.ref.p.signal, "topics": len(self.pubs)}
        return diagnostics.OK, f"{n} samples published", kv

    def _publish(self, values) -> None:
        for pub, v in zip(self.pubs, values):
            self.publish_float(pub, v)

    def _finish(self, text: str) -> None:
        raise StopNode(EXIT_OK, text)

    def _on_clock(self, msg: Clock):
        self.stepper.on_clock(msg.clock.sec, msg.clock.nanosec)

    def _on_y(self, msg, seq):
        """realtime: y_k arrived (k = seq - 1)."""
        self.stepper.on_y(seq - 1)


def main(args=None) -> int:
    return run_node(ReferenceNode, args)
