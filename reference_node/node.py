"""reference_node: yd, yd', ..., yd^(r) on /yd, /yd_d1, ..., one Float64 topic each.

lockstep: driven by ``/clock``; on the clock of step k it publishes the reference of
every step up to k + LEAD (LEAD = 2), so that r_k is waiting at the controller when
y_k arrives and the reference is off the critical path of the loop.  The k-th message
on each topic is the sample of step k.
realtime: a 2 ms wall-clock timer publishes the sample of the current time, time 0
being the plant's first y (before it, sample 0 is repeated).
"""
from __future__ import annotations

from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

from nnac_ros import topics as T
from nnac_ros.core.sim import build_reference
from nnac_ros.ros.base import NnacNode
from nnac_ros.ros.qos import DATA_QOS
from nnac_ros.ros.runner import run_node

LEAD = 2


class ReferenceNode(NnacNode):
    node_name = "reference_node"

    def __init__(self):
        super().__init__()
        p = self.params
        self.ref = build_reference(p)
        self.td = p["td"]
        self.pubs = [self.float_publisher(t) for t in T.reference_topics(p["relative_degree"])]
        self.published = 0        # samples published so far (= index of the next one)
        if p["timing"] == "lockstep":
            self.fast_subscription(Clock, T.CLOCK_TOPIC, self._on_clock, DATA_QOS)
        self._ready_timer = self.wall_timer(0.02, self._check_ready)
        self._rt_timer = None
        self._t0 = None

    def _apply_params(self, changes):
        super()._apply_params(changes)
        from dataclasses import replace
        keys = {"signal", "amplitude", "start_time", "frequency", "offset"} & set(changes)
        if keys:
            newp = replace(self.ref.p, **{k: changes[k] for k in keys})
            newp.validate()
            self.ref.p = newp

    def _check_ready(self):
        # inputs: none but /clock in lockstep; wait until the controller listens
        if self.outputs_matched([(pub, 1) for pub in self.pubs]):
            self._ready_timer.cancel()
            self.announce_ready()
            if self.params["timing"] == "realtime":
                # the reference's time starts with the plant's: at its first y.  Until then
                # sample 0 is published on every tick, so the controller has a reference.
                self.create_subscription(Float64, T.Y, self._on_first_y, DATA_QOS)
                self._rt_timer = self.fast_timer(self.td, self._on_rt_timer)

    def _publish_next(self):
        for pub, v in zip(self.pubs, self.ref.output()):
            self.publish_float(pub, v)
        self.ref.step()
        self.published += 1

    def _on_clock(self, msg: Clock):
        k = round((msg.clock.sec * 1_000_000_000 + msg.clock.nanosec) / (self.td * 1e9))
        while self.published <= k + LEAD:
            self._publish_next()

    def _on_first_y(self, msg):
        if self._t0 is None:
            self._t0 = self._steady.now()

    def _on_rt_timer(self):
        if self._t0 is None:
            for pub, v in zip(self.pubs, self.ref.output()):
                self.publish_float(pub, v)
            return
        elapsed = (self._steady.now() - self._t0).nanoseconds * 1e-9
        # catch up to the wall clock (a late timer must not slow the reference's time)
        while self.published * self.td < elapsed - self.td:
            self.ref.step()
            self.published += 1
        self._publish_next()


def main(args=None) -> int:
    return run_node(ReferenceNode, args)
