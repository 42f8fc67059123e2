"""controller_node: subscribes to /y and the reference, publishes /u and, per step, its
record ``/controller/record`` (the y step answered, the diagnostics of the law).

lockstep: one u_k per y_k, computed from the k-th message of /y and the k-th message of
every reference topic (FIFOs per topic: messages of one reliable topic arrive in order,
across topics they need not), so the network reproduces the offline simulator exactly.
realtime: the same pairing: the reference runs LEAD samples ahead of the plant (see
reference_node), so ``r_k`` is waiting when ``y_k`` arrives and each y is answered at
once, in order; the record's ``y_step`` says which y each u answers.  A realtime run
is therefore the offline simulator with the plant's recorded u ages
(``nnac analyze --replay``).  When no y came for ``y_timeout`` seconds it says so.
"""
from __future__ import annotations

import collections
import time

from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from nnac_ros import topics as T
from nnac_ros.interface import EXIT_PARAMS
from dataclasses import fields

from nnac_ros.core.controller import ControllerParams
# scipy.signal (the design check, the LTI blocks) is imported here, before rclpy starts
# DDS, as every node did before nnac_ros.core imported it lazily: imported during node
# construction instead, the two-host test (controller alone on one network namespace)
# lost discovery over the link every time (measured, 5 of 5; cause not found)
import scipy.signal  # noqa: E402,F401
from nnac_ros.core.sim import build_controller
from nnac_ros.ros import diagnostics as D
from nnac_ros.ros.base import NnacNode
from nnac_ros.ros.qos import DATA_QOS
from nnac_ros.ros.runner import StopNode, run_node


CONTROLLER_FIELDS = {f.name for f in fields(ControllerParams)}


class ControllerNode(NnacNode):
    node_name = "controller_node"

    @property
    def diagnostic_function(self):
        return f"{self.params['mode']} controller"

    def __init__(self):
        super().__init__()
        p = self.params
        self.ctrl = build_controller(p)
        self._design_check()
        self.r = p["relative_degree"]
        self.lockstep = p["timing"] == "lockstep"
        self.K = round(p["duration"] / p["td"]) if p["duration"] > 0 else None
        self.ref_topics = T.reference_topics(self.r)
        self.yq = collections.deque()
        self.refq = [collections.deque() for _ in self.ref_topics]
        self.sub_y = self.fast_subscription(Float64, T.Y, self._on_y, DATA_QOS)
        # the reference runs ahead: taken whenever the loop wakes (for y), waited for only
        # while a y waits for its sample (passive_wanted)
        self.sub_ref = [self.fast_subscription(Float64, t, self._make_ref_cb(i), DATA_QOS, wake=False)
                        for i, t in enumerate(self.ref_topics)]
        self.pub_u = None
        self._record = Float64MultiArray()
        n = len(T.CONTROLLER_RECORD_FIELDS)
        self._record.layout.dim = [MultiArrayDimension(label=T.record_label(T.CONTROLLER_RECORD_FIELDS), size=n,
                                                       stride=n)]
        if not self.lockstep:      # the plant's realtime start barrier: answer its probes at once
            self.pub_ack = self.float_publisher(T.PROBE_ACK)
            self.fast_subscription(Float64, T.PROBE, self.pub_ack.publish, DATA_QOS)
        self.steps = 0
        self.last_y_wall = None
        self.timed_out = False
        self._ready_timer = self.wall_timer(0.02, self._check_ready)
        self.wall_timer(0.1, self._watchdog)

    def _design_check(self):
        """The checks of ``nnac design``, logged at start-up; fatal with strict_design."""
        from nnac_ros.core.design import check_design
        report = check_design(self.params)
        self.design_failed = [] if report.ok else list(report.failed())
        for line in report.lines():
            self.get_logger().info(line)
        if self.params["strict_design"] and not report.ok:
            raise StopNode(EXIT_PARAMS, "controller_node: strict_design: the design fails "
                           + "; ".join(report.failed()))

    def _apply_params(self, changes):
        law = {k: v for k, v in changes.items() if k in CONTROLLER_FIELDS}
        if law:
            self.ctrl.retune(**law)     # raises ValueError (rejected) before anything changes
        super()._apply_params(changes)

    def _check_ready(self):
        # create /u only once every input has a publisher: the plant waits for this node's
        # readiness before its first step
        if self.sub_y.get_publisher_count() >= 1 and all(s.get_publisher_count() >= 1 for s in self.sub_ref):
            self._ready_timer.cancel()
            self.pub_u = self.float_publisher(T.U)
            self.pub_record = self.create_publisher(Float64MultiArray, T.CONTROLLER_RECORD, DATA_QOS)
            self.pub_invalid = self.float_publisher(T.CONTROLLER_INVALID)
            self.pub_sat = self.float_publisher(T.CONTROLLER_SATURATED)
            self.wall_timer(1.0, self._publish_counters)
            self.announce_ready()

    def passive_wanted(self) -> bool:
        return bool(self.yq)

    def _make_ref_cb(self, i):
        q = self.refq[i]

        def cb(msg):
            q.append(msg.data)
            self._drain()
        return cb

    def _on_y(self, msg):
        self.last_y_wall = time.monotonic()
        self.yq.append(msg.data)
        self._drain()

    def _drain(self):
        yq, refq = self.yq, self.refq
        while yq and all(refq):
            self._step(yq.popleft(), tuple(q.popleft() for q in refq))

    def _step(self, y, ref):
        if self.pub_u is None:      # not ready: inputs before the handshake are not this run's
            return
        out = self.ctrl.step(y, ref)
        m = Float64()
        m.data = out.u
        self.pub_u.publish(m)           # u first: it is on the loop's critical path
        rec = self._record
        rec.data = [float(self.steps), *out[1:9]]     # CONTROLLER_RECORD_FIELDS
        self.pub_record.publish(rec)
        self.steps += 1
        if self.steps == self.K:        # lockstep: the last step, publish the final counters
            self._publish_counters()
        if not out.valid:
            self._warn_invalid()

    def _warn_invalid(self):
        self.get_logger().warning(
            f"invalid input (non-finite or |value| > input_bound = {self.params['input_bound']}): holding "
            f"u = {self.ctrl.last.u:.6g}, adaptation frozen; {self.ctrl.n_invalid} invalid steps so far",
            throttle_duration_sec=1.0)

    def _publish_counters(self):
        self.publish_float(self.pub_invalid, self.ctrl.n_invalid)
        self.publish_float(self.pub_sat, self.ctrl.n_saturated)

    def _watchdog(self):
        if self.lockstep or self.last_y_wall is None or (self.K is not None and self.steps >= self.K):
            return      # (a run that has had all its steps is over, not silent)
        silent = time.monotonic() - self.last_y_wall
        if silent > self.params["y_timeout"] and not self.timed_out:
            self.timed_out = True
            self.get_logger().warning(f"no y for {silent:.3f} s (> y_timeout = {self.params['y_timeout']} s): "
                                      "not publishing u until y returns")
        elif silent <= self.params["y_timeout"] and self.timed_out:
            self.timed_out = False
            self.get_logger().info("y is back")

    def diagnostic_status(self):
        """/diagnostics: STALE no y for y_timeout, WARN invalid inputs or saturation in the
        last period, WARN a design that fails the paper's conditions (``nnac design``)."""
        c = self.ctrl
        kv = {"steps": self.steps, "invalid_inputs": c.n_invalid, "saturated": c.n_saturated,
              "y_timeout": self.timed_out, "design": "fails: " + "; ".join(self.design_failed)
              if self.design_failed else "passes"}
        if self.pub_u is None:
            return D.OK, "waiting for publishers on /y and the reference", kv
        r = D.Report(f"{int(self.diag_since('steps', self.steps))} steps in the last period")
        if self.design_failed:
            r.add(D.WARN, "design fails the paper's conditions: " + "; ".join(self.design_failed))
        sat = self.diag_since("saturated", c.n_saturated)
        if sat:
            r.add(D.WARN, f"u saturated in {int(sat)} steps of the last period")
        bad = self.diag_since("invalid", c.n_invalid)
        if bad:
            r.add(D.WARN, f"{int(bad)} invalid inputs in the last period: u held, adaptation frozen")
        if self.timed_out:      # the inputs stopped: that says more than the rest
            return D.STALE, f"no y for more than y_timeout = {self.params['y_timeout']} s", kv
        return (*r.result(), kv)

    def on_exit(self, context_ok):
        if self.pub_u is not None and context_ok:
            self._publish_counters()
        self.get_logger().info(f"{self.steps} steps, {self.ctrl.n_invalid} invalid inputs, "
                               f"{self.ctrl.n_saturated} saturated")


def main(args=None) -> int:
    return run_node(ControllerNode, args)
