"""plant_node: integrates the plant at Td and publishes y and, per step, its record.

lockstep (simulated time): the plant is the clock.  Step k: publish ``/y`` = y_k and, at
every ``clock_every``-th step and the last, ``/clock`` = t_k; wait for u_k on ``/u``;
publish the step's record ``/plant/record`` = (x_k, Delta_k, u_k, age 0); integrate
x_(k+1) = RK4(x_k, u_k, Td); go to step k+1.  It runs as fast as the loop allows and
reproduces the offline simulator sample for sample.
realtime: a Td wall-clock timer on a fixed grid t_0 + k Td; at the end of step k it
integrates with the latest u (zero-order hold, :class:`~nnac_ros.core.timing.InputPolicy`).
The loop's readers are best effort (:data:`nnac_ros.interface.LOOP_RT_QOS`): a u lost on
the wire is never waited for, the next one is applied.  Each u is matched to the y it
answers by the controller's record (``y_step`` of the record whose ``u_seq`` is the u's
publication sequence number), so the u applied has an exact age of ``k - j`` periods (0 =
fresh); with a controller that publishes no record, j is estimated as the newest y
published when the u arrived.  Once the age reaches ``u_timeout_periods`` the u counts as
lost and ``u_timeout_action`` applies: hold the last u, apply 0, or stop the run (exit
status 4); with hold or zero a u ``u_stop_periods`` old stops the run too.  A fresh u
that comes back is applied at once.  Every step is on record: ``/plant/record`` carries
the u integrated over step k and its age, so ``nnac analyze --replay`` re-runs the plant
offline on exactly what it integrated; the timing (fresh share, stale runs, ages,
sampling error, period, y -> u latency: :class:`~nnac_ros.core.timing.TimingStats`) is
published as JSON on ``/plant/timing`` at 1 Hz and at the end, and printed in SUMMARY.

The realtime start barrier sends one probe per period, padded to the bytes a step of the
loop sends (:func:`nnac_ros.interface.probe_pad_floats`), so that it loads the link as
the run will; the controller answers each at once.  The run starts once
``PROBE_MIN_SHARE`` of the last ``PROBE_N`` probes came back within ``PROBE_OK_S``.
Otherwise, after ``PROBE_LIMIT_S``, with ``start_barrier = require`` the plant refuses to
start (exit status 5) with one line saying what it measured and what the loop needs.

Invalid u (non-finite, or |u| > u_bound) is never integrated: the safe input 0 is
applied instead, counted and reported.  The divergence guard ends the run with exit
status 3 and the message "diverged at t = ...".
"""
from __future__ import annotations

import collections
import json
import math
import time

from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String

from nnac_ros import interface
from nnac_ros.core.metrics import RunningMetrics, last5_scope
from nnac_ros.core.sim import build_plant, steps_for
from nnac_ros.core.timing import InputPolicy, TimingStats, group_ages
from nnac_ros.interface import EXIT_DIVERGED, EXIT_FOREIGN, EXIT_LINK, EXIT_NO_INPUT, EXIT_OK
from nnac_ros.loop import diagnostics
from nnac_ros.loop.pairing import Pairing, describe, resolve_names
from nnac_ros.ros.base import NnacNode
from nnac_ros.ros.qos import DATA_QOS, READY_QOS, loop_reader_qos
from nnac_ros.ros.runner import StopNode, events_executor, run_node
from nnac_ros.runtime import lines, stepstamps

SETTLE_S = 0.3     # after every awaited node is ready, let the remaining matches settle
# realtime start barrier: probe round trips plant -> controller -> plant, one per period,
# until PROBE_MIN_SHARE of the last PROBE_N came back within PROBE_OK_S (warm processes, code
# paths and DDS paths; a controller still busy with its start-up; a link that carries the
# loop's bytes: a share, not a run, so that a lossy link that carries the loop passes), at
# most PROBE_LIMIT_S
PROBE_N = 100          # 0.2 s of the loop's rhythm: one probe per period
PROBE_OK_S = 0.001
PROBE_MIN_SHARE = 0.8
PROBE_LIMIT_S = 5.0
U_INDEX_RING = 4096    # u sequence number -> the y step it answers (from the controller's record)
RECORD_WAIT_S = 0.0003     # at a tick, how long to wait for the record of the latest u
WAIT_REPORT_S = 2.0        # still waiting for the others after this long: say what for, once


class PlantNode(NnacNode):
    node_name = "plant_node"
    diagnostic_function = "plant simulation"
    leave_after = (interface.CONTROLLER_NODE, interface.REFERENCE_NODE)     # (they end with the run too)
    RING = 4096     # y publish times kept for the latency of late answers (8 s at 2 ms)

    def __init__(self):
        super().__init__()
        p = self.params
        self.sim = build_plant(p)
        self.td = p["td"]
        self.c = p["c"]
        self.K = steps_for(p["duration"], self.td) if p["duration"] > 0 else None
        self.lockstep = p["timing"] == "lockstep"
        self.clock_every = p["clock_every"]
        self._k_last = self.K - 1 if self.K is not None else -1     # /clock of the last step: the reference ends on it
        # NNAC_STEP_STAMPS: where a lockstep step's time goes (printed by nnac bench)
        self._stamps = stepstamps.from_env(self.node_name, stepstamps.PLANT_POINTS, self.K) if self.lockstep else None
        self.pub_clock = self.create_publisher(Clock, interface.CLOCK_TOPIC, DATA_QOS)
        self.pub_y = self.float_publisher(interface.Y)
        self.pub_record = self.create_publisher(Float64MultiArray, interface.PLANT_RECORD, DATA_QOS)
        fields = interface.plant_record_fields(self.sim.plant.n_states)
        self._record = Float64MultiArray()
        self._record.layout.dim = [MultiArrayDimension(label=interface.record_label(fields), size=len(fields),
                                                       stride=len(fields))]
        self.pub_stale = self.float_publisher(interface.PLANT_STALE)
        self.pub_invalid = self.float_publisher(interface.PLANT_INVALID_U)
        self.pub_p99 = self.float_publisher(interface.PLANT_PERIOD_P99)
        self.pub_diverged = self.float_publisher(interface.PLANT_DIVERGED)
        qos = loop_reader_qos(p["timing"])
        if not self.lockstep:
            self.pub_timing = self.create_publisher(String, interface.PLANT_TIMING, DATA_QOS)
            self.pub_probe = self.create_publisher(Float64MultiArray, interface.PROBE, DATA_QOS)
            self._probe_msg = Float64MultiArray()
            self._probe_pad = [0.0] * interface.probe_pad_floats(p["relative_degree"], to_plant=False)
            self.sub_ack = self.fast_subscription(Float64MultiArray, interface.PROBE_ACK, self._on_probe_ack, qos)
            self.sub_u = self.fast_subscription(Float64, interface.U, self._on_u_realtime, qos, with_info=True)
            # the controller's record says which y each u answers; taken whenever the loop wakes
            self.sub_crec = self.fast_subscription(Float64MultiArray, interface.CONTROLLER_RECORD, self._on_crec, qos,
                                                   wake=False)
            self._u_index = [(-1, -1)] * U_INDEX_RING     # (u_seq, y_step) at u_seq % ring
            self._crec_cols = None
            self._u_latest = None        # (u, seq, newest y index when it arrived) not yet matched
            self._u_seq_last = 0
            self.n_controller_restarts = 0
            self.n_age_estimated = 0     # u applied without their record (age estimated)
        else:
            self.sub_u = self.fast_subscription(Float64, interface.U, self._on_u, qos)
        # no recorder: the run's headline metrics from the plant's own samples and the
        # reference's yd (SUMMARY; `nnac launch --no-bag` prints the result line of a bag)
        self.metrics = None if p["recording"] or events_executor() else RunningMetrics(self.td)
        if self.metrics is not None:
            put = self.metrics.reference
            self.fast_subscription(Float64, interface.YD, lambda msg, seq: put(seq - 1, msg.data), qos,
                                   with_info=True)
        self.pairing = Pairing(self, self.sub_u)      # who may command the plant (foreign_u)
        self._probe = None      # the probe phase's state (see _probe_send)
        self.probe_report = ""
        self.ready = set()
        self.create_subscription(String, interface.READY, self._on_ready, READY_QOS)
        self.started = False
        self.awaiting_u = False
        self.hold = InputPolicy(p["u_timeout_periods"], p["u_timeout_action"], p["u_stop_periods"])
        self.timing = TimingStats(self.td)
        self._t_pub = [0.0] * self.RING        # publish time of y_k, at k % RING (latency)
        self._in_timeout = False
        self.n_invalid_u = 0
        self.n_extra_u = 0          # u that answer no new y: lockstep, none waited for; realtime, not newer
        self.n_extra_late = 0       # of these (realtime), answers to an older y than the u held
        self._start_at = None
        self._t_wall0 = None
        self._t_end = None
        self._progress_every = max(1, int(round(1.0 / self.td)))
        self._t_created, self._wait_said = time.monotonic(), False
        self._start_timer = self.wall_timer(0.02, self._check_start)

    # -- start-up ---------------------------------------------------------------
    def _on_ready(self, msg):
        if msg.data not in self.ready:
            self.ready.add(msg.data)
            self.get_logger().info(f"{msg.data} is ready")

    def _check_start(self):
        if self.started:
            return
        waiting = [n for n in self.params["wait_for"] if n not in self.ready]
        if waiting or (self.params["wait_for"] and self.sub_u.get_publisher_count() < 1):
            if not self._wait_said and time.monotonic() - self._t_created > WAIT_REPORT_S:
                self._wait_said = True
                self.get_logger().info("waiting for " + (", ".join(waiting) + " to say ready on " + interface.READY
                                                         if waiting else "a publisher on " + self.sub_u.topic_name)
                                       + " before step 0")
            return
        # every output must be matched by the recorder (when recording) before step 0
        outs = [(self.pub_y, 1 if "controller_node" in self.params["wait_for"] else 0)] + [
            (p, 0) for p in (self.pub_record, self.pub_stale, self.pub_invalid, self.pub_p99, self.pub_diverged)]
        if not self.lockstep:
            outs.append((self.pub_timing, 0))
        if self.lockstep:
            outs.append((self.pub_clock, 1 if "reference_node" in self.params["wait_for"] else 0))
        if not self.outputs_matched(outs):
            return
        now = time.monotonic()
        if not self.lockstep and self.sub_ack.get_publisher_count() >= 1 \
                and self.pub_probe.get_subscription_count() >= 1:
            self._probe_tick(now)
            return
        if self._start_at is None:
            self._start_at = now + self._settle_s()
            return
        if now < self._start_at:
            return
        self._start()

    def _settle_s(self) -> float:
        """The pause between "everything matched" and step 0.  No pause in lockstep when the
        plant waits for nnac's controller and reference: each of them says ready only once
        both ends of its loop topics are matched (the controller: its readers of /y and the
        reference have their writers, its /u writer has the plant's reader; the reference:
        its writers have the controller's readers, its /clock reader has the plant's writer),
        and the plant has checked its own, so no first sample can meet an end not yet
        matched (a reliable sample that does waits for the writer's next heartbeat, 3 s).
        Otherwise (a peer that is not nnac's, or realtime without the probe barrier)
        ``SETTLE_S``."""
        nnac_peers = {interface.CONTROLLER_NODE, interface.REFERENCE_NODE} <= set(self.params["wait_for"])
        return 0.0 if self.lockstep and nnac_peers else SETTLE_S

    def _probe_tick(self, now: float) -> None:
        """Start the probe phase: one probe per period, on the loop's own timer."""
        if self._probe is None:
            self._probe = {"id": -1, "sent": {}, "answered": set(), "since": now, "n": 0,
                           "ok": collections.deque(maxlen=PROBE_N), "rtt": collections.deque(maxlen=PROBE_N)}
            self._probe_timer = self.fast_timer(self.td, self._probe_send)

    def _probe_send(self):
        pr, now = self._probe, time.monotonic()
        if now - pr["since"] > PROBE_LIMIT_S:
            self._probe_verdict(now)
            return
        last = pr["id"]
        if last >= 0 and last not in pr["answered"]:
            pr["ok"].append(False)          # not answered within its period
            pr["n"] += 1
        pid = pr["id"] = last + 1
        pr["sent"][pid] = now
        pr["sent"].pop(pid - 2 * PROBE_N, None)
        pr["answered"].discard(pid - 2 * PROBE_N)
        m = self._probe_msg
        m.data = [float(pid), *self._probe_pad]
        self.pub_probe.publish(m)

    def _on_probe_ack(self, msg):
        pr = self._probe
        if self.started or pr is None or not msg.data:
            return
        pid = int(msg.data[0])
        sent = pr["sent"].get(pid)
        if sent is None or pid in pr["answered"]:
            return
        now = time.monotonic()
        pr["answered"].add(pid)
        pr["rtt"].append(now - sent)
        if pid != pr["id"]:
            return                          # late: counted as not answered when the next probe went
        pr["ok"].append(now - sent < PROBE_OK_S)
        pr["n"] += 1
        ok = pr["ok"]
        if len(ok) >= PROBE_N and sum(ok) >= PROBE_MIN_SHARE * PROBE_N:
            self.probe_report = (f"start barrier: {pr['n']} probes, {sum(ok)} of the last {PROBE_N} round trips "
                                 f"within {PROBE_OK_S * 1e3:g} ms, {now - pr['since']:.3f} s")
            self.get_logger().info(self.probe_report)
            self._start()

    def _probe_verdict(self, now: float) -> None:
        """The barrier's time is up: refuse to start (start_barrier = require) or start anyway."""
        import statistics
        pr = self._probe
        ok, rtt = pr["ok"], pr["rtt"]
        med = f"{statistics.median(rtt) * 1e3:.3g} ms" if rtt else "none came back"
        need = interface.loop_bits_per_s(self.params["relative_degree"], self.td)
        what = (f"start barrier: in {PROBE_LIMIT_S:g} s the controller answered {sum(ok)} of the last {len(ok)} "
                f"probes within {PROBE_OK_S * 1e3:g} ms (needed: {PROBE_MIN_SHARE:.0%} of {PROBE_N}); round trip "
                f"median {med}; the loop needs about {need[0] / 1e6:.1f} Mbit/s to the controller and "
                f"{need[1] / 1e6:.1f} Mbit/s back, each y answered within {self.td * 1e3:g} ms")
        if self.params["start_barrier"] == "require":
            raise StopNode(EXIT_LINK, f"plant_node: {what}: refusing to start (start_barrier = require; "
                           "start_barrier:=warn starts anyway)")
        self.probe_report = what + "; starting anyway (start_barrier = warn)"
        self.get_logger().warning(self.probe_report)
        self._start()

    def _start(self) -> None:
        self._start_timer.cancel()
        if self._probe is not None:
            self.loop.remove_timer(self._probe_timer)
        self.started = True
        self.loop.hot = True
        if self.sub_u.get_publisher_count() >= 1:
            self.get_logger().info(f"paired with {self.pairing.pair(self._pair_names())} on {self.sub_u.topic_name}")
            self._watch_publishers()        # any other publisher there now is foreign
        self.wall_timer(0.1, self._watch_publishers)
        self.get_logger().info(f"starting: {self.params['timing']}, "
                               f"{self.K if self.K is not None else 'unbounded'} steps of {self.td * 1e3:g} ms")
        self._t_wall0 = time.perf_counter()
        self._emit()
        if not self.lockstep:
            self._tick_timer = self.fast_timer(self.td, self._on_tick)
        self.wall_timer(1.0, self._publish_counters)

    # -- one step ----------------------------------------------------------------
    def _emit(self):
        """Publish step k: y_k, then /clock (lockstep, every ``clock_every``-th step and the
        last): y is on the loop's critical path, the clock is not (the reference runs
        2 clock_every + 2 samples ahead of it, the recorder stamps the loop's streams by
        their sequence numbers)."""
        k = self.sim.k
        m = Float64()
        m.data = self.sim.output()
        self.pub_y.publish(m)
        if self._stamps is not None:
            self._stamps.mark(k, "y_out")
        if self.metrics is not None:
            self.metrics.output(k, m.data)
        if self.lockstep:
            if k % self.clock_every == 0 or k == self._k_last:
                ns = int(round(k * self.td * 1e9))
                self.pub_clock.publish(Clock(clock=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))
            if self._stamps is not None:
                self._stamps.mark(k, "clock_out")      # (every step: the /clock segment is its cost per step)
        self._t_pub[k % self.RING] = time.monotonic()
        self.awaiting_u = True
        if k and k % self._progress_every == 0:
            self._progress(k)

    def _safe_u(self, u: float) -> float:
        if math.isfinite(u) and abs(u) <= self.params["u_bound"]:
            return u
        self.n_invalid_u += 1
        self.get_logger().warning(f"invalid u = {u!r} (non-finite or |u| > u_bound = {self.params['u_bound']}):"
                                  f" applying the safe input u = 0; {self.n_invalid_u} invalid so far",
                                  throttle_duration_sec=1.0)
        return 0.0

    def _publish_record(self, x, delta: float, u: float, age: int) -> None:
        """``/plant/record`` of step k: x_k, Delta_k, the u integrated over step k, its age."""
        m = self._record
        m.data = [*x, delta, u, float(age)]
        self.pub_record.publish(m)

    def _advance(self, u: float):
        """lockstep: integrate to k+1 and emit y_(k+1), then publish the record of step k
        (off the loop's critical path: the controller is already computing u_(k+1)); check
        the guard and the end."""
        k, st = self.sim.k, self._stamps
        x, delta = tuple(self.sim.x), self.sim.modelling_error(u, self.c)
        self.sim.step(u)
        if self.metrics is not None:
            self.metrics.applied(k, u)
        if st is not None:
            st.mark(k, "integrated")
        if self._going():
            self._emit()
        self._publish_record(x, delta, u, 0)
        if st is not None:
            st.mark(k, "record_out")
        self._check_end()

    def _going(self) -> bool:
        """The run goes on after this step: not diverged and not at its last step."""
        return not self.sim.diverged and (self.K is None or self.sim.k < self.K)

    def _check_end(self):
        if self.sim.diverged:
            self._t_end = time.perf_counter()
            self.publish_float(self.pub_diverged, self.sim.t)
            self._publish_counters()
            raise StopNode(EXIT_DIVERGED, f"plant_node: diverged at t = {self.sim.t:.3f} s "
                           f"(state {tuple(round(v, 4) for v in self.sim.x)} non-finite or beyond "
                           f"divergence_bound = {self.params['divergence_bound']})")
        if self.K is not None and self.sim.k >= self.K:
            self._t_end = time.perf_counter()
            self._publish_counters()
            raise StopNode(EXIT_OK, "")

    def _on_u(self, msg):
        """lockstep: u_k answers y_k; integrate and emit y_(k+1)."""
        if self._stamps is not None:
            self._stamps.mark(self.sim.k, "u_wake")
        if self.pairing.changed() or not self.pairing.is_paired:
            self._watch_publishers()        # (before this u is used: it may be the foreign one's)
        u = self._safe_u(msg.data)
        if not self.awaiting_u:
            self.n_extra_u += 1      # a u with no y outstanding: not this loop's
            return
        self.awaiting_u = False
        self._advance(u)

    def _on_crec(self, msg):
        """realtime: the controller's record: which y step the u of sequence ``u_seq`` answers."""
        if self._crec_cols is None:
            dims = msg.layout.dim
            names = dims[0].label.split(",") if dims else []
            if "u_seq" not in names or "y_step" not in names:
                self._crec_cols = ()        # not nnac's record: estimate the ages instead
                return
            self._crec_cols = (names.index("u_seq"), names.index("y_step"))
        if not self._crec_cols:
            return
        d = msg.data
        seq = int(d[self._crec_cols[0]])
        if seq > 0:
            self._u_index[seq % U_INDEX_RING] = (seq, int(d[self._crec_cols[1]]))

    def _on_u_realtime(self, msg, seq):
        if self.pairing.changed() or not self.pairing.is_paired:
            self._watch_publishers()        # (before this u is used: it may be the foreign one's)
        if seq <= self._u_seq_last and not self.pairing.foreign:     # the u stream restarted: a new controller
            self.n_controller_restarts += 1
            self.get_logger().warning(f"the u stream restarted (sequence {seq} after {self._u_seq_last}): "
                                      "a new controller")
            self._u_index = [(-1, -1)] * U_INDEX_RING
        self._u_seq_last = seq
        self._u_latest = (self._safe_u(msg.data), seq, self.sim.k, time.monotonic())

    def _match_u(self) -> None:
        """Hand the latest u to the policy with the index of the y it answers."""
        got = self._u_latest
        if got is None:
            return
        u, seq, k_at, t_arr = got
        s_, j = self._u_index[seq % U_INDEX_RING]
        if s_ != seq and self._crec_cols:
            # the controller publishes the record right after the u: it may be a few us behind
            deadline = time.monotonic() + RECORD_WAIT_S
            while s_ != seq and time.monotonic() < deadline:
                self.loop.take(self.sub_crec)
                s_, j = self._u_index[seq % U_INDEX_RING]
        if s_ != seq:
            j = k_at                        # no record of it: the newest y published when it arrived
            self.n_age_estimated += 1
        self._u_latest = None
        if self.hold.receive(u, j):
            if self.sim.k - j < self.RING and j >= 0:
                self.timing.latency.add(t_arr - self._t_pub[j % self.RING])
        else:
            self.n_extra_u += 1             # not newer than the u held:
            if j < self.hold.j:
                self.n_extra_late += 1      # late, it answers an older y (else another u for the same y)

    def _on_tick(self):
        """End of step k: apply the latest u (its age, the policy), integrate, emit y_(k+1)."""
        k = self.sim.k
        now = time.monotonic()
        self._match_u()
        u, age, replaced, stop = self.hold.apply(k)
        # sampling instant of y_(k+1): its error from the grid instant it was due at
        self.timing.step(now - self._tick_timer.scheduled, now, age, replaced)
        lost = age >= self.hold.timeout
        if lost != self._in_timeout:
            self._in_timeout = lost
            if lost:
                what = {"hold": "holding the last u", "zero": "applying the safe input u = 0",
                        "stop": "stopping the run"}[self.hold.action]
                self.get_logger().error(f"no fresh u for {age} periods (u_timeout_periods = {self.hold.timeout}): "
                                        f"{what}")
            else:
                self.get_logger().info(f"fresh u is back at step {k}")
        if stop:
            self._stop_no_input(k, age)
        delta = self.sim.modelling_error(u, self.c)
        x = self.sim.x
        self.sim.step(u)
        going = self._going()
        if going:                       # y_(k+1) first: it is on the loop's critical path
            m = Float64()
            m.data = self.sim.output()
            self.pub_y.publish(m)
            self._t_pub[(k + 1) % self.RING] = time.monotonic()
            if self.metrics is not None:
                self.metrics.output(k + 1, m.data)
        if self.metrics is not None:
            self.metrics.applied(k, u)
        self._publish_record(x, delta, u, age)
        if not going:
            self._check_end()
        if (k + 1) % self._progress_every == 0:
            self._progress(k + 1)

    def _pair_names(self):
        """Whom to pair with on /u: the controller that said ready, when the plant waited
        for it (else every publisher there at the first u)."""
        ctrl = [n for n in self.params["wait_for"] if n == interface.CONTROLLER_NODE and n in self.ready]
        return ctrl or None

    def _watch_publishers(self) -> None:
        """The publishers on /u against the pairing (foreign_u: stop or warn); the paired
        controller's name once the graph has it, if it had not at the pairing."""
        if not self.pairing.is_paired:
            if self.sub_u.get_publisher_count() >= 1:
                paired = self.pairing.pair(self._pair_names())
                self.get_logger().info(f"paired with {paired} on {self.sub_u.topic_name}")
            if not self.pairing.is_paired:
                return
        learned = self.pairing.learned_line()
        if learned:
            self.get_logger().info(learned)
        if not self.pairing.changed():
            return
        rejoined = self.pairing.rejoined
        fresh = self.pairing.check()
        if self.pairing.rejoined != rejoined:
            self.get_logger().warning(f"the paired controller came back on {self.sub_u.topic_name} (a new endpoint "
                                      "of the same node, the old one gone)")
        if not fresh:
            return
        # the run stops: wait up to 1 s for the graph to name the foreign publisher's node (on a
        # loaded machine 0.3 s was seen not to be enough: '_NODE_NAME_UNKNOWN_' in the reason)
        fresh = resolve_names(self.pairing, fresh, 1.0 if self.params["foreign_u"] == "stop" else 0.0)
        what = (f"a publisher on {self.sub_u.topic_name} that is not the paired controller "
                f"({self.pairing.names_text()}): {describe(fresh)}")
        if self.params["foreign_u"] == "stop":
            self._t_end = time.perf_counter()
            self._publish_counters()
            raise StopNode(EXIT_FOREIGN, f"plant_node: stopped at t = {self.sim.t:.3f} s (step {self.sim.k}): {what} "
                           "(foreign_u = stop; no u of it was used)")
        self.get_logger().error(f"{what}; going on (foreign_u = warn): its u cannot be told from the controller's")

    def _stop_no_input(self, k: int, age: int) -> None:
        self._t_end = time.perf_counter()
        self._stopped_no_input = True
        self._publish_counters()
        limit = (f"u_timeout_periods = {self.hold.timeout}, u_timeout_action = stop" if self.hold.action == "stop"
                 else f"u_stop_periods = {self.hold.stop_periods}")
        raise StopNode(EXIT_NO_INPUT, f"plant_node: stopped at t = {k * self.td:.3f} s (step {k}): no fresh u for "
                       f"{age} periods ({limit}); state {tuple(round(v, 4) for v in self.sim.x)}, on record up to "
                       f"step {k - 1}")

    # -- reporting -----------------------------------------------------------------
    def _progress(self, k: int) -> None:
        """The launcher's progress line (simulated time of step k, of the run's length)."""
        lines.emit(interface.PROGRESS, interface.PLANT_NODE, t=round(k * self.td, 6),
                   of=round(self.K * self.td, 6) if self.K else 0.0)

    def _publish_counters(self):
        self.publish_float(self.pub_invalid, self.n_invalid_u)
        if not self.lockstep:
            st = self._timing_summary = self.timing.summary()    # (also the figures of /diagnostics)
            self.publish_float(self.pub_stale, st["stale"])
            if "period_p99_ms" in st:
                self.publish_float(self.pub_p99, st["period_p99_ms"])
            self.pub_timing.publish(String(data=json.dumps(st)))

    TIMING_KEYS = ("fresh_pct", "stale", "longest_stale_run", "safe", "sampling_error_p99_ms",
                   "sampling_error_max_ms", "period_p99_ms", "latency_median_ms", "latency_p99_ms", "latency_max_ms")

    def diagnostic_status(self):
        """/diagnostics: ERROR diverged or safe input now, WARN invalid/extra u, safe input or
        many stale u in the last period; the realtime figures of the last /plant/timing."""
        k = self.sim.k
        kv = {"steps": k, "t": round(k * self.td, 6), "timing": self.params["timing"],
              "invalid_u": self.n_invalid_u, "extra_u": self.n_extra_u}
        if not self.started:
            waiting = [n for n in self.params["wait_for"] if n not in self.ready]
            what = ", ".join(waiting) if waiting else "matches"
            return diagnostics.OK, "waiting for " + what + " before step 0", kv
        r = diagnostics.Report(f"stepping: {int(self.diag_since('steps', k))} steps in the last period")
        if self.sim.diverged:
            r.add(diagnostics.ERROR, f"diverged at t = {self.sim.t:.3f} s")
        bad = self.diag_since("invalid_u", self.n_invalid_u)
        if bad:
            r.add(diagnostics.WARN, f"{int(bad)} invalid u in the last period: safe input applied")
        extra = self.diag_since("extra_u", self.n_extra_u)
        late = self.diag_since("extra_late", self.n_extra_late)
        guessed = 0 if self.lockstep else self.diag_since("age_estimated", self.n_age_estimated)
        if extra:
            r.add(diagnostics.WARN, self._extra_u_text(int(extra), int(late), int(guessed)))
        self.pairing.refresh()
        if self.pairing.foreign:
            r.add(diagnostics.ERROR, f"foreign publisher on {interface.U}: {describe(self.pairing.foreign)}")
            kv["foreign_u"] = ", ".join(sorted(set(self.pairing.foreign.values())))
        if not self.lockstep:
            t = self.timing
            n = self.diag_since("timing_steps", t.steps)
            stale = n - self.diag_since("fresh", int(t.ages[0]))
            safe = self.diag_since("safe", t.n_safe)
            if self._in_timeout:
                what = {"hold": "holding the last u", "zero": "applying the safe input u = 0",
                        "stop": "stopping"}[self.hold.action]
                r.add(diagnostics.ERROR, f"no fresh u for {self.hold.timeout}+ periods: {what}")
            elif safe:
                r.add(diagnostics.WARN, f"safe input u = 0 applied in {int(safe)} steps of the last period")
            if n and stale > diagnostics.STALE_ERROR_SHARE * n:
                r.add(diagnostics.ERROR, f"stale u in {100.0 * stale / n:.1f} % of the last period's steps: "
                      "the link to the controller does not carry the loop")
            elif n and stale > diagnostics.STALE_WARN_SHARE * n:
                r.add(diagnostics.WARN, f"stale u in {100.0 * stale / n:.1f} % of the last period's steps")
            restarts = self.diag_since("controller_restarts", self.n_controller_restarts)
            if restarts:
                r.add(diagnostics.WARN, "the u stream restarted in the last period (a new controller)")
            st = getattr(self, "_timing_summary", None) or {}
            kv.update({key: st[key] for key in self.TIMING_KEYS if key in st})
            kv["in_timeout"] = self._in_timeout
        return (*r.result(), kv)

    def _extra_u_text(self, extra: int, late: int, guessed: int = 0) -> str:
        """What the ``extra`` u that answered no new y in the last period were: the
        publishers the graph shows on /u when there are several, else what was measured
        (lockstep: u with no y waiting for one; realtime: ``late`` answers to an older y
        than the u held, repeated answers to one y, as a burst after a stall gives, and the
        ``guessed`` ages of u whose record came too late, which can make the next answer
        look old)."""
        topic = self.sub_u.topic_name
        what = f"{extra} u that answer no new y in the last period"
        pubs = self.count_publishers(topic)
        on = f"{pubs} publisher{'' if pubs == 1 else 's'} on {topic}"
        if pubs > 1:
            return f"{what}; {on}"
        if self.lockstep:
            return f"{what}: each came with no y waiting for its answer (a repeated answer); {on}"
        parts = [f"{late} late (an answer to an older y than the u held)"] if late else []
        if extra - late:
            parts.append(f"{extra - late} repeated (another answer to the y already answered, as in a burst)")
        if guessed:
            parts.append(f"{guessed} ages estimated (the u's record came late)")
        return f"{what}: {', '.join(parts)}; {on}"

    def on_exit(self, context_ok):
        if self._stamps is not None:
            self._stamps.save()
        if not self.started:
            return
        if context_ok:
            self._publish_counters()
        wall = (self._t_end or time.perf_counter()) - self._t_wall0
        k = self.sim.k
        fields = {"steps": k, "t": round(k * self.td, 6), "wall": wall, "steps_per_s": k / wall if wall else 0.0,
                  "invalid_u": self.n_invalid_u, "extra_u": self.n_extra_u, "foreign_u": self.pairing.ever_foreign}
        if not self.lockstep:
            st = self.timing.summary()
            fields.update({a: b for a, b in st.items() if a not in ("steps", "age_histogram")})
            fields["ages"] = group_ages(st["age_histogram"])
            fields["controller_restarts"] = self.n_controller_restarts
            fields["ages_estimated"] = self.n_age_estimated
        if self.metrics is not None:
            m = self.metrics.result()
            if m:
                fields.update(m, last5_scope=last5_scope(m))
        lines.emit(interface.SUMMARY, interface.PLANT_NODE, **fields)


def main(args=None) -> int:
    return run_node(PlantNode, args)
