"""plant_node: integrates the plant at Td and publishes y and, per step, its record.

lockstep (simulated time): the plant is the clock.  Step k: publish ``/y`` = y_k and, at
every ``clock_every``-th step and the last, ``/clock`` = t_k; wait for u_k on ``/u``;
publish the step's record ``/plant/record`` = (x_k, Delta_k, u_k, age 0); integrate
x_(k+1) = RK4(x_k, u_k, Td); go to step k+1.  It runs as fast as the loop allows and
reproduces the offline simulator sample for sample.
realtime: a Td wall-clock timer on a fixed grid t_0 + k Td; at the end of step k it
integrates with the latest u, of a known age, under the input policy ``u_timeout_action``
(:class:`~nnac_ros.loop.plant.RealtimePlant`); the timing is published as JSON on
``/plant/timing`` at 1 Hz and at the end, and printed in SUMMARY.  Step 0 waits for the
start barrier (:mod:`nnac_ros.loop.barrier`: the others' ready, in realtime the probes).

Invalid u (non-finite, or |u| > u_bound) is never integrated: the safe input 0 is
applied instead, counted and reported.  The divergence guard ends the run with exit
status 3 and the message "diverged at t = ...".  A foreign publisher on ``/u``:
``foreign_u`` (:mod:`nnac_ros.loop.guard`).

This module is the ROS shell: parameters, publishers, subscriptions and timers, wired to
the ROS-free steppers of :mod:`nnac_ros.loop`.
"""
from __future__ import annotations

import json
import time

from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String

from nnac_ros import interface
from nnac_ros.core.metrics import RunningMetrics
from nnac_ros.core.sim import build_plant, steps_for
from nnac_ros.core.timing import InputPolicy
from nnac_ros.interface import EXIT_DIVERGED, EXIT_FOREIGN, EXIT_LINK
from nnac_ros.loop.barrier import PROBE, START, Probe, StartBarrier
from nnac_ros.loop.guard import ForeignGuard
from nnac_ros.loop.pairing import Pairing
from nnac_ros.loop.plant import NO_STAMPS, LockstepPlant, PlantIO, RealtimePlant, extra_u_text
from nnac_ros.ros.base import NnacNode
from nnac_ros.ros.qos import DATA_QOS, READY_QOS, loop_reader_qos
from nnac_ros.ros.runner import StopNode, events_executor, run_node
from nnac_ros.runtime import lines, stepstamps


class PlantNode(NnacNode):
    """The ROS shell of the plant: parameters, publishers, subscriptions and timers, wired
    to the steppers of :mod:`nnac_ros.loop` (the step, the start barrier, the guard of /u)."""

    node_name = "plant_node"
    diagnostic_function = "plant simulation"
    leave_after = (interface.CONTROLLER_NODE, interface.REFERENCE_NODE)     # (they end with the run too)

    def __init__(self):
        super().__init__()
        p = self.params
        self.sim = sim = build_plant(p)
        self.td = p["td"]
        K = steps_for(p["duration"], self.td) if p["duration"] > 0 else None
        self.lockstep = p["timing"] == "lockstep"
        self.pub_clock = self.create_publisher(Clock, interface.CLOCK_TOPIC, DATA_QOS)
        self.pub_y = self.float_publisher(interface.Y)
        self.pub_record = self.create_publisher(Float64MultiArray, interface.PLANT_RECORD, DATA_QOS)
        self.pub_stale = self.float_publisher(interface.PLANT_STALE)
        self.pub_invalid = self.float_publisher(interface.PLANT_INVALID_U)
        self.pub_p99 = self.float_publisher(interface.PLANT_PERIOD_P99)
        self.pub_diverged = self.float_publisher(interface.PLANT_DIVERGED)
        qos = loop_reader_qos(p["timing"])
        # no recorder: the run's headline metrics from the plant's own samples and the
        # reference's yd (SUMMARY; `nnac launch --no-bag` prints the result line of a bag)
        metrics = None if p["recording"] or events_executor() else RunningMetrics(self.td)
        log = self.get_logger()
        io = PlantIO(publish_y=float_sender(self.pub_y), publish_record=record_sender(self.pub_record, sim),
                     end=self._end, progress=progress_line(self.td, K), log=log,
                     warn_invalid=lambda text: log.warning(text, throttle_duration_sec=1.0),
                     publish_clock=clock_sender(self.pub_clock, self.td))
        kw = dict(c=p["c"], steps=K, u_bound=p["u_bound"], divergence_bound=p["divergence_bound"], io=io,
                  metrics=metrics)
        if self.lockstep:
            # NNAC_STEP_STAMPS: where a lockstep step's time goes (printed by nnac bench)
            stamps = stepstamps.from_env(self.node_name, stepstamps.PLANT_POINTS, K) or NO_STAMPS
            self.plant = LockstepPlant(sim, clock_every=p["clock_every"], stamps=stamps, **kw)
        else:
            self.pub_timing = self.create_publisher(String, interface.PLANT_TIMING, DATA_QOS)
            self.pub_probe = self.create_publisher(Float64MultiArray, interface.PROBE, DATA_QOS)
            self._probe_msg = Float64MultiArray()
            self._probe_pad = [0.0] * interface.probe_pad_floats(p["relative_degree"], to_plant=False)
            self.sub_ack = self.fast_subscription(Float64MultiArray, interface.PROBE_ACK, self._on_probe_ack, qos)
            hold = InputPolicy(p["u_timeout_periods"], p["u_timeout_action"], p["u_stop_periods"])
            self.plant = RealtimePlant(sim, hold=hold, take_records=lambda: self.loop.take(self.sub_crec), **kw)
        self.sub_u = self.fast_subscription(Float64, interface.U, self.plant.on_u, qos, with_info=not self.lockstep)
        if not self.lockstep:     # the controller's record says which y each u answers; taken whenever the loop wakes
            self.sub_crec = self.fast_subscription(Float64MultiArray, interface.CONTROLLER_RECORD,
                                                   self.plant.on_record, qos, wake=False)
        if metrics is not None:
            put = metrics.reference
            self.fast_subscription(Float64, interface.YD, lambda msg, seq: put(seq - 1, msg.data), qos,
                                   with_info=True)
        self.pairing = Pairing(self, self.sub_u)      # who may command the plant (foreign_u)
        self.barrier = StartBarrier(p["wait_for"], self.lockstep, log.info)
        self.guard = ForeignGuard(
            self.pairing, peer="the paired controller", param="foreign_u", policy=p["foreign_u"], sample="u",
            log=log, stop=self._stop_foreign, pair_late=True, pair_names=self.barrier.pair_names,
            rejoin_note=" (a new endpoint of the same node, the old one gone)",
            warn_note=": its u cannot be told from the controller's")
        self.plant.guard_with(self.guard)
        self._probe = None      # the probe phase (realtime, see _check_start)
        self.create_subscription(String, interface.READY, self._on_ready, READY_QOS)
        self.started = False
        self._t_wall0 = self._t_end = None
        self._start_timer = self.wall_timer(0.02, self._check_start)

    # -- what the steppers do through the node -------------------------------------
    def _end(self, code: int, reason: str) -> None:
        """End the run: the counters (and the divergence time) on their topics, then exit ``code``."""
        self._t_end = time.perf_counter()
        if code == EXIT_DIVERGED:
            self.publish_float(self.pub_diverged, self.sim.t)
        self._publish_counters()
        raise StopNode(code, reason)

    def _stop_foreign(self, detail: str) -> None:
        self._end(EXIT_FOREIGN, f"plant_node: stopped at t = {self.sim.t:.3f} s (step {self.sim.k}): {detail}")

    def _apply_params(self, changes: dict) -> None:
        super()._apply_params(changes)
        if "u_bound" in changes:
            self.plant.u_bound = changes["u_bound"]

    # -- start-up ---------------------------------------------------------------------
    def _on_ready(self, msg):
        if self.barrier.said_ready(msg.data):
            self.get_logger().info(f"{msg.data} is ready")

    def _outputs(self) -> list:
        """Every output, with the readers it needs (the recorder's too, when recording) before step 0."""
        wait_for = self.params["wait_for"]
        outs = [(self.pub_y, 1 if "controller_node" in wait_for else 0)] + [
            (p, 0) for p in (self.pub_record, self.pub_stale, self.pub_invalid, self.pub_p99, self.pub_diverged)]
        if self.lockstep:
            return outs + [(self.pub_clock, 1 if "reference_node" in wait_for else 0)]
        return outs + [(self.pub_timing, 0)]

    def _check_start(self):
        if self.started:
            return
        what = self.barrier.step(self.sub_u.get_publisher_count(), self.sub_u.topic_name,
                                 lambda: self.outputs_matched(self._outputs()), self._probe_peer)
        if what == PROBE and self._probe is None:       # one probe per period, on the loop's own timer
            self._probe = Probe(time.monotonic(), self.td, self.params["relative_degree"])
            self._probe_timer = self.fast_timer(self.td, self._probe_send)
        elif what == START:
            self._start()

    def _probe_peer(self) -> bool:
        return (not self.lockstep and self.sub_ack.get_publisher_count() >= 1
                and self.pub_probe.get_subscription_count() >= 1)

    def _probe_send(self):
        """One probe per period; once the barrier's time is up, refuse to start
        (start_barrier = require) or start anyway."""
        pid = self._probe.send(time.monotonic())
        if pid is not None:
            self._probe_msg.data = [float(pid), *self._probe_pad]
            self.pub_probe.publish(self._probe_msg)
            return
        refuse, line = self._probe.verdict(self.params["start_barrier"])
        if refuse:
            raise StopNode(EXIT_LINK, line)
        self.get_logger().warning(line)
        self._start()

    def _on_probe_ack(self, msg):
        if self.started or self._probe is None or not msg.data:
            return
        line = self._probe.ack(int(msg.data[0]), time.monotonic())
        if line:
            self.get_logger().info(line)
            self._start()

    def _start(self) -> None:
        self._start_timer.cancel()
        if self._probe is not None:
            self.loop.remove_timer(self._probe_timer)
        self.started = True
        self.loop.hot = True
        if self.sub_u.get_publisher_count() >= 1:
            self.guard.pair()
            self.guard.watch()        # any other publisher there now is foreign
        self.wall_timer(0.1, self.guard.watch)
        K = self.plant.K
        self.get_logger().info(f"starting: {self.params['timing']}, "
                               f"{K if K is not None else 'unbounded'} steps of {self.td * 1e3:g} ms")
        self._t_wall0 = time.perf_counter()
        self.plant.emit()
        if not self.lockstep:
            self.plant.timer = self.fast_timer(self.td, self.plant.tick)
        self.wall_timer(1.0, self._publish_counters)

    # -- reporting ----------------------------------------------------------------------
    def _publish_counters(self):
        self.publish_float(self.pub_invalid, self.plant.n_invalid_u)
        st = self.plant.timing_summary()    # (realtime; also the figures of /diagnostics)
        if st is not None:
            self.publish_float(self.pub_stale, st["stale"])
            if "period_p99_ms" in st:
                self.publish_float(self.pub_p99, st["period_p99_ms"])
            self.pub_timing.publish(String(data=json.dumps(st)))

    def diagnostic_status(self):
        """/diagnostics: ERROR diverged or safe input now, WARN invalid/extra u, safe input or
        many stale u in the last period; the realtime figures of the last /plant/timing."""
        if self.started:
            return self.plant.status(self.diag_since, self._extra_u_text)
        return self.plant.waiting_status(self.barrier.waiting())

    def _extra_u_text(self, extra: int, late: int, guessed: int = 0) -> str:
        """:func:`~nnac_ros.loop.plant.extra_u_text` with the publishers the graph shows on /u now."""
        topic = self.sub_u.topic_name
        return extra_u_text(extra, late, guessed, topic, self.count_publishers(topic), self.lockstep)

    def on_exit(self, context_ok):
        if self.lockstep:
            self.plant.stamps.save()
        if not self.started:
            return
        if context_ok:
            self._publish_counters()
        wall = (self._t_end or time.perf_counter()) - self._t_wall0
        lines.emit(interface.SUMMARY, interface.PLANT_NODE, **self.plant.summary(wall))


def float_sender(pub):
    """``publish(y)`` of one Float64 message, reused (its data is copied at publication)."""
    m, publish = Float64(), pub.publish

    def publish_y(y: float) -> None:
        m.data = y
        publish(m)
    return publish_y


def record_sender(pub, sim):
    """``publish(x, delta, u, age)`` of ``/plant/record`` of step k: x_k, Delta_k, the u
    integrated over step k, its age (one message, reused, its layout naming the fields)."""
    fields = interface.plant_record_fields(sim.plant.n_states)
    m, publish = Float64MultiArray(), pub.publish
    m.layout.dim = [MultiArrayDimension(label=interface.record_label(fields), size=len(fields), stride=len(fields))]

    def publish_record(x, delta: float, u: float, age: int) -> None:
        m.data = [*x, delta, u, float(age)]
        publish(m)
    return publish_record


def clock_sender(pub, td: float):
    """``publish(k)`` of ``/clock`` = t_k."""
    def publish_clock(k: int) -> None:
        ns = int(round(k * td * 1e9))
        pub.publish(Clock(clock=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))
    return publish_clock


def progress_line(td: float, steps: int | None):
    """``progress(k)``: the launcher's progress line (simulated time of step k, of the run's length)."""
    of = round(steps * td, 6) if steps else 0.0

    def progress(k: int) -> None:
        lines.emit(interface.PROGRESS, interface.PLANT_NODE, t=round(k * td, 6), of=of)
    return progress


def main(args=None) -> int:
    return run_node(PlantNode, args)
