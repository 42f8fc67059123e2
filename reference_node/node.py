"""reference_node: yd, yd', ..., yd^(r) on /yd, /yd_d1, ..., one Float64 topic each.

lockstep: driven by ``/clock``; on the clock of step k it publishes the reference of
every step up to k + LEAD (LEAD = 2), so that r_k is waiting at the controller when
y_k arrives and the reference is off the critical path of the loop.  The k-th message
on each topic is the sample of step k.
realtime: the same samples, driven by the plant's ``/y``: samples 0 .. RT_LEAD are
published once the controller listens, and for ``y_k`` every sample up to k + RT_LEAD
(a run-time change of the reference parameters takes effect RT_LEAD samples later).
The node takes ``/y`` in batches every ``POLL_PERIOD_S`` (10 ms, 5 steps) instead of
waking for each y, and so publishes its samples in bursts: the controller then wakes
once per burst for its reference instead of once per sample and topic, which leaves
the two cores to the loop (the lead stays above RT_LEAD - 5 samples).  The
k-th message is again the sample of step k (t_k = t_0 + k Td on the plant's wall-clock
grid), so the controller pairs ``y_k`` with ``r_k`` as in lockstep, and a realtime run
can be replayed offline exactly.  The reference is off the loop's critical path: its
samples wait at the controller before the y they belong to arrives.
"""
from __future__ import annotations

from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

from nnac_ros import topics as T
from nnac_ros.core.sim import build_reference
from nnac_ros.ros import diagnostics as D
from nnac_ros.ros.base import NnacNode
from nnac_ros.ros.fastloop import POLL_PERIOD_S
from nnac_ros.ros.qos import DATA_QOS
from nnac_ros.ros.runner import run_node

LEAD = 2            # lockstep: samples ahead of /clock
RT_LEAD = 100       # realtime: samples ahead of /y (0.2 s): a late reference never holds up the loop


class ReferenceNode(NnacNode):
    node_name = "reference_node"
    diagnostic_function = "reference generator"

    def __init__(self):
        super().__init__()
        p = self.params
        self.ref = build_reference(p)
        self.td = p["td"]
        self.pubs = [self.float_publisher(t) for t in T.reference_topics(p["relative_degree"])]
        self.published = 0        # samples published so far (= index of the next one)
        self.n_y = 0
        if p["timing"] == "lockstep":
            self.fast_subscription(Clock, T.CLOCK_TOPIC, self._on_clock, DATA_QOS)
        else:
            self.poll_period = POLL_PERIOD_S     # batch takes of /y (FastLoop)
            self.fast_subscription(Float64, T.Y, self._on_y, DATA_QOS)
        self._ready_timer = self.wall_timer(0.02, self._check_ready)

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
            if self.params["timing"] == "realtime":
                self._publish_up_to(RT_LEAD)   # r_0 .. r_RT_LEAD wait at the controller for y_0
            self.announce_ready()

    def diagnostic_status(self):
        """/diagnostics: the samples published (the reference has no fault state)."""
        kv = {"samples": self.published, "signal": self.ref.p.signal, "topics": len(self.pubs)}
        return D.OK, f"{self.published} samples published", kv

    def _publish_next(self):
        for pub, v in zip(self.pubs, self.ref.output()):
            self.publish_float(pub, v)
        self.ref.step()
        self.published += 1

    def _publish_up_to(self, k: int) -> None:
        while self.published <= k:
            self._publish_next()

    def _on_clock(self, msg: Clock):
        k = round((msg.clock.sec * 1_000_000_000 + msg.clock.nanosec) / (self.td * 1e9))
        self._publish_up_to(k + LEAD)

    def _on_y(self, msg):
        """realtime: y_k arrived (the k-th y), keep the reference LEAD samples ahead."""
        self._publish_up_to(self.n_y + RT_LEAD)
        self.n_y += 1


def main(args=None) -> int:
    return run_node(ReferenceNode, args)
