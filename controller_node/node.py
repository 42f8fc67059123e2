"""controller_node: subscribes to /y and the reference, publishes /u and, per step of the
law, its record ``/controller/record`` (the step, the y and reference sample it used, the
sequence number of the u it published, the diagnostics of the law).

Step k is the k-th y of the plant, counted from the plant's first y: the publication
sequence number of the sample on ``/y`` minus one (the writer's own count, so it holds
whatever the controller missed: samples published before it matched, samples lost on
the wire).  The reference sample of step k is likewise the k-th sample of every
reference topic.

lockstep: one u_k per y_k, from the k-th message of /y and the k-th message of every
reference topic (reliable readers, FIFOs per topic: messages of one topic arrive in
order, across topics they need not), so the network reproduces the offline simulator
exactly.
realtime: best-effort readers (:data:`nnac_ros.interface.LOOP_RT_QOS`: the newest sample,
never a wait for a lost one), and no dependence on how the plant starts: the controller
answers the first y it gets with the law's initial state, whatever the plant did before
(published y before this node was up, at another rate, with no readiness message).
Each y is answered at once:

* the reference runs ahead (reference_node keeps RT_LEAD samples ahead of the newest y),
  so r_k is normally waiting; if it is not (lost, or the reference is late), the newest
  sample before k is used and the record says which (``ref_step``); a y with no
  reference sample at or before it (the reference has not started) is not answered;
* a y lost on the wire (k jumps by more than one) is caught up: the law steps through
  the missing steps with the last y it has (a zero-order hold on the measurement), so
  its filters, delay line and adaptation stay on the plant's time base, at most
  ``CATCHUP_MAX`` steps (beyond that the law resumes at k without them, and says so);
* when several y wait at one wake-up (a burst after a stall), the law steps through all
  of them and only the newest is answered on /u.

Every step of the law is on record (``/controller/record``: ``y_step``, ``y_source``,
``ref_step``, ``u_seq``), so ``nnac analyze --replay`` re-runs the law offline on exactly
what it used.

With a run length (``duration`` > 0) the node ends once it has answered the run's last
step (K - 1), as the plant ends after it; with ``duration:=0`` it runs until stopped.

Checkpoints (``checkpoint``: a file; ``checkpoint_period`` [s]): the law's state (NN
weights, phi, filter states) is written periodically and at exit; ``resume_from`` starts
the law from such a file instead of its initial state (a controller restarted mid-run
rejoins: the plant holds or stops by its policy meanwhile).
"""
from __future__ import annotations

import collections
import time
from dataclasses import fields

from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String

from nnac_ros import interface
from nnac_ros.core.controller import ControllerParams
from nnac_ros.core.sim import build_controller
from nnac_ros.interface import EXIT_FOREIGN, EXIT_OK, EXIT_PARAMS
from nnac_ros.loop import diagnostics
from nnac_ros.loop.pairing import Pairing, describe, resolve_names
from nnac_ros.ros.base import NnacNode
from nnac_ros.ros.qos import DATA_QOS, READY_QOS, loop_reader_qos
from nnac_ros.ros.runner import StopNode, run_node
from nnac_ros.runtime import stepstamps

CONTROLLER_FIELDS = {f.name for f in fields(ControllerParams)}
#: realtime: the most steps of lost y the law catches up at once (1 s at 2 ms)
CATCHUP_MAX = 500
#: realtime: reference samples kept, by index (8 s at 2 ms; the reference leads by 100)
REF_RING = 4096
#: realtime: how far back the newest reference sample is looked for when r_k is missing
REF_HOLD_MAX = 1000
#: a node that is still waiting after this long says what for, once [s]
WAIT_REPORT_S = 2.0
#: recording: how long the controller waits for the recorder's readiness before it answers
#: (a recorder that is not nnac's never says ready: then it goes on, saying so) [s]
RECORDER_WAIT_S = 5.0


class ReferenceStore:
    """The reference samples received in realtime, by index (sample j of every topic is
    the (j+1)-th sample its writer published), in a ring of ``REF_RING``."""

    def __init__(self, n_topics: int, size: int = REF_RING):
        self.size = size
        self.val = [[0.0] * n_topics for _ in range(size)]
        self.idx = [[-1] * n_topics for _ in range(size)]
        self.n = n_topics
        self.newest = -1         # the newest index complete on every topic

    def put(self, topic: int, j: int, value: float) -> None:
        slot = j % self.size
        self.val[slot][topic] = value
        self.idx[slot][topic] = j
        if j > self.newest and all(i == j for i in self.idx[slot]):
            self.newest = j

    def complete(self, j: int) -> bool:
        return all(i == j for i in self.idx[j % self.size])

    def sample(self, k: int):
        """``(ref, j)``: the sample of step k, or the newest complete one before it
        (at most ``REF_HOLD_MAX`` back); None if there is none."""
        if self.complete(k):
            return tuple(self.val[k % self.size]), k
        j, lo = min(k - 1, self.newest), max(-1, k - REF_HOLD_MAX - 1)
        while j > lo:
            if self.complete(j):
                return tuple(self.val[j % self.size]), j
            j -= 1
        return None


class ControllerNode(NnacNode):
    node_name = "controller_node"
    leave_after = (interface.REFERENCE_NODE,)      # (it ends with the run too; see NnacNode.await_peers_gone)

    @property
    def diagnostic_function(self):
        return f"{self.params['mode']} controller"

    def __init__(self):
        super().__init__()
        p = self.params
        self.ctrl = build_controller(p)
        self._design_check_start()
        self._resume()
        self.r = p["relative_degree"]
        self.lockstep = p["timing"] == "lockstep"
        self.K = round(p["duration"] / p["td"]) if p["duration"] > 0 else None
        # NNAC_STEP_STAMPS: where a lockstep step's time goes (printed by nnac bench)
        self._stamps = (stepstamps.from_env(self.node_name, stepstamps.CONTROLLER_POINTS, self.K)
                        if self.lockstep else None)
        self.ref_topics = interface.reference_topics(self.r)
        qos = loop_reader_qos(p["timing"])
        if self.lockstep:
            self.yq = collections.deque()
            self.refq = [collections.deque() for _ in self.ref_topics]
            self.sub_y = self.fast_subscription(Float64, interface.Y, self._on_y_lockstep, qos)
            # the reference runs ahead: taken whenever the loop wakes (for y), waited for only
            # while a y waits for its sample (passive_wanted)
            self.sub_ref = [self.fast_subscription(Float64, t, self._make_ref_fifo(i), qos, wake=False)
                            for i, t in enumerate(self.ref_topics)]
        else:
            self.refs = ReferenceStore(len(self.ref_topics))
            self._pending = []          # (k, y) taken at this wake-up
            self.sub_y = self.fast_subscription(Float64, interface.Y, self._on_y_realtime, qos, with_info=True)
            self.sub_ref = [self.fast_subscription(Float64, t, self._make_ref_store(i), qos, wake=False,
                                                   with_info=True)
                            for i, t in enumerate(self.ref_topics)]
            # the plant's realtime start barrier: answer its probes at once, padded as the plant's
            self.pub_ack = self.create_publisher(Float64MultiArray, interface.PROBE_ACK, DATA_QOS)
            self._ack = Float64MultiArray()
            self._ack_pad = [0.0] * interface.probe_pad_floats(self.r, to_plant=True)
            self.fast_subscription(Float64MultiArray, interface.PROBE, self._on_probe, qos)
        self.pairing = Pairing(self, self.sub_y)      # whose y the law answers (foreign_y)
        self.pub_u = None
        self.answering = False      # outputs made and matched (see _check_outputs)
        self._record = Float64MultiArray()
        n = len(interface.CONTROLLER_RECORD_FIELDS)
        self._record.layout.dim = [MultiArrayDimension(label=interface.record_label(interface.CONTROLLER_RECORD_FIELDS),
                                                       size=n, stride=n)]
        self.steps = 0              # steps of the law taken
        self.k_last = None          # realtime: the last step taken
        self.y_last, self.y_last_idx = 0.0, -1
        self.n_u = 0                # u published (= the publication sequence number of the last)
        self.n_caught_up = 0        # realtime: steps taken with a held y (lost y)
        self.n_ref_held = 0         # realtime: steps taken with an earlier reference sample
        self.n_skipped = 0          # realtime: y not answered (no reference yet) or beyond CATCHUP_MAX
        self.n_old = 0              # realtime: y older than the last step (out of order, duplicates)
        self.last_y_wall = None
        self.timed_out = False
        self._t_created = time.monotonic()
        self._wait_reported = False
        self._recorder_ready = not p["recording"]
        if p["recording"]:
            self.create_subscription(String, interface.READY, self._on_ready, READY_QOS)
        self._ready_timer = self.wall_timer(0.02, self._check_ready)
        self.wall_timer(0.1, self._watchdog)
        if p["checkpoint"] and p["checkpoint_period"] > 0:
            self.wall_timer(p["checkpoint_period"], self._save_checkpoint)

    # -- start-up ----------------------------------------------------------------
    def _design_check_start(self):
        """The checks of ``nnac design``, in a thread while the node starts up: they need
        ``scipy.optimize`` (0.1-0.3 s to import here; ``scipy.signal``, 0.5-0.7 s, stays off
        this path: :func:`nnac_ros.core.design.step_response`), and the node discovers its
        peers meanwhile.  :meth:`_design_check_done` logs the report and,
        with strict_design, ends the node on a failing design; the node says ready, and so
        answers, only after it (:meth:`_check_outputs`): a thread importing while the loop
        runs would hold the GIL against it (measured: 2 s lockstep runs stepped 0.6-1 s
        longer)."""
        import threading
        self.design_failed = None       # None: not checked yet; then the names of the failed conditions
        self._design_result = []
        params = dict(self.params)

        def work():
            try:
                from nnac_ros.core.design import check_design
                self._design_result.append(check_design(params))
            except Exception as exc:  # noqa: BLE001  (reported by _design_check_done)
                self._design_result.append(exc)
        threading.Thread(target=work, name="nnac-design-check", daemon=True).start()
        self._design_timer = self.wall_timer(0.01, self._design_check_done)

    def _design_check_done(self) -> bool:
        """True once the design check has finished and been logged; a failing design is
        fatal with strict_design (exit status EXIT_PARAMS, one line)."""
        if self.design_failed is not None:
            return True
        if not self._design_result:
            return False
        self._design_timer.cancel()
        report = self._design_result[0]
        if isinstance(report, Exception):
            raise StopNode(EXIT_PARAMS, f"controller_node: the design check failed: {report!r}")
        self.design_failed = [] if report.ok else list(report.failed())
        for line in report.lines():
            self.get_logger().info(line)
        if self.params["strict_design"] and not report.ok:
            raise StopNode(EXIT_PARAMS, "controller_node: strict_design: the design fails "
                           + "; ".join(report.failed()))
        return True

    def _resume(self):
        """Start the law from ``resume_from`` (a checkpoint file) when it is set."""
        path = self.params["resume_from"]
        if not path:
            return
        from nnac_ros.core.checkpoint import load_checkpoint
        try:
            load_checkpoint(self.ctrl, path)
        except (OSError, ValueError) as exc:
            raise StopNode(EXIT_PARAMS, f"controller_node: resume_from = {path!r}: {exc}") from None
        self.get_logger().info(f"resumed the law from {path} (w_norm {self.ctrl.last.w_norm:.6g}, "
                               f"phi {self.ctrl.last.phi:.6g})")

    def _save_checkpoint(self):
        from nnac_ros.core.checkpoint import save_checkpoint
        try:
            save_checkpoint(self.ctrl, self.params["checkpoint"])
        except OSError as exc:
            self.get_logger().error(f"checkpoint {self.params['checkpoint']!r} not written: {exc}",
                                    throttle_duration_sec=10.0)

    def _apply_params(self, changes):
        law = {k: v for k, v in changes.items() if k in CONTROLLER_FIELDS}
        if law:
            self.ctrl.retune(**law)     # raises ValueError (rejected) before anything changes
        super()._apply_params(changes)

    def _check_ready(self):
        # create /u only once every input has a publisher: the plant waits for this node's
        # readiness before its first step
        subs = [self.sub_y] + self.sub_ref
        if all(s.get_publisher_count() >= 1 for s in subs):
            self._ready_timer.cancel()
            self.pub_u = self.float_publisher(interface.U)
            self.pub_record = self.create_publisher(Float64MultiArray, interface.CONTROLLER_RECORD, DATA_QOS)
            self.pub_invalid = self.float_publisher(interface.CONTROLLER_INVALID)
            self.pub_sat = self.float_publisher(interface.CONTROLLER_SATURATED)
            self.wall_timer(1.0, self._publish_counters)
            self.wall_timer(0.1, self._watch_publishers)
            self.get_logger().info(f"paired with {self.pairing.pair()} on {self.sub_y.topic_name}")
            self._outputs_timer = self.wall_timer(0.01, self._check_outputs)
        elif not self._wait_reported and time.monotonic() - self._t_created > WAIT_REPORT_S:
            self._wait_reported = True
            missing = [s.topic_name for s in subs if s.get_publisher_count() < 1]
            self.get_logger().info("waiting for a publisher on " + ", ".join(missing)
                                   + " (the plant's y and the reference) before answering")

    def _check_outputs(self):
        """Answer once the design check is done, the recorder has said ready (when the network
        records: :meth:`_on_ready`, at most ``RECORDER_WAIT_S``) and the outputs are
        matched: by the recorder too when the network records (a restarted controller's
        first records would otherwise be lost for the bag) and, in lockstep, /u by the
        plant (its reliable u_0 must not go out before the plant's reader is matched: the
        plant then starts without a settling pause, see plant_node's ``_settle_s``)."""
        if not self._design_check_done():
            return          # (the check in its thread, the loop not yet running: no contention)
        if not self._recorder_go_ahead():
            return
        if self.outputs_matched([(self.pub_u, 1 if self.lockstep else 0), (self.pub_record, 0)]):
            self._outputs_timer.cancel()
            self.answering = True
            self.announce_ready()

    def _recorder_go_ahead(self) -> bool:
        """recording: the recorder said ready (:meth:`_on_ready`), its readers on the
        inputs are in the graph (:meth:`_recorder_reads_inputs`), or ``RECORDER_WAIT_S``
        passed (then it says so); always True without recording."""
        if not self._recorder_ready:
            if self._recorder_reads_inputs():
                self._recorder_ready = True
            elif time.monotonic() - self._t_created >= RECORDER_WAIT_S:
                self._recorder_ready = True
                self.get_logger().warning(f"no {interface.RECORDER_NODE} said ready on {interface.READY} within "
                                          f"{RECORDER_WAIT_S:g} s (recording = true): answering anyway")
        return self._recorder_ready

    def _recorder_reads_inputs(self) -> bool:
        """recording: every input topic (y and the reference) has a reader besides this
        node's in the graph, the recorder's (a recorder beside a plant that is not nnac's
        never says ready: it waits for the plant's records)."""
        return all(self.count_subscribers(s.topic_name) >= 2 for s in [self.sub_y] + self.sub_ref)

    def _on_ready(self, msg):
        """recording: the recorder's readiness (its readers have every topic's publisher,
        this node's input /y among them), or its readers on the inputs in the graph
        (:meth:`_recorder_reads_inputs`): only then are the inputs of the first step this
        node answers in the bag, so that the run replays from it (a plant that is not
        nnac's does not wait for the recorder)."""
        if msg.data == interface.RECORDER_NODE:
            self._recorder_ready = True

    # -- lockstep: FIFO pairing ------------------------------------------------------
    def passive_wanted(self) -> bool:
        return self.lockstep and bool(self.yq)

    def _make_ref_fifo(self, i):
        q = self.refq[i]

        def cb(msg):
            q.append(msg.data)
            self._drain()
        return cb

    def _on_y_lockstep(self, msg):
        if self.pairing.changed():
            self._watch_publishers()        # (before this y is used: it may be the foreign one's)
        self.last_y_wall = time.monotonic()
        if self._stamps is not None:
            self._stamps.mark(self.steps + len(self.yq), "y_wake")
        self.yq.append(msg.data)
        self._drain()

    def _drain(self):
        yq, refq = self.yq, self.refq
        while yq and all(refq):
            y, ref = yq.popleft(), tuple(q.popleft() for q in refq)
            if self.answering:              # inputs before the handshake are not this run's
                k = self.steps
                self._step(k, y, k, ref, k, publish=True)

    # -- realtime: pairing by index --------------------------------------------------
    def _make_ref_store(self, i):
        put = self.refs.put

        def cb(msg, seq):
            put(i, seq - 1, msg.data)
        return cb

    def _on_y_realtime(self, msg, seq):
        if self.pairing.changed():
            self._watch_publishers()        # (before this y is used: it may be the foreign one's)
        self._pending.append((seq - 1, msg.data))

    def _watch_publishers(self) -> None:
        """The publishers on /y against the pairing (foreign_y: stop or warn); the paired
        plant's name once the graph has it, if it had not at the pairing."""
        if self.pub_u is None:
            return
        learned = self.pairing.learned_line()
        if learned:
            self.get_logger().info(learned)
        if not self.pairing.changed():
            return
        rejoined = self.pairing.rejoined
        fresh = self.pairing.check()
        if self.pairing.rejoined != rejoined:
            self.get_logger().warning(f"the paired plant came back on {self.sub_y.topic_name}")
        if not fresh:
            return
        fresh = resolve_names(self.pairing, fresh, 0.3 if self.params["foreign_y"] == "stop" else 0.0)
        what = (f"a publisher on {self.sub_y.topic_name} that is not the paired plant "
                f"({self.pairing.names_text()}): {describe(fresh)}")
        if self.params["foreign_y"] == "stop":
            raise StopNode(EXIT_FOREIGN, f"controller_node: stopped after {self.steps} steps: {what} "
                           "(foreign_y = stop; no y of it was used)")
        self.get_logger().error(f"{what}; going on (foreign_y = warn)")

    def _on_probe(self, msg):
        a = self._ack
        a.data = [msg.data[0], *self._ack_pad] if msg.data else [0.0]
        self.pub_ack.publish(a)

    def after_take(self):
        """realtime: answer the y taken at this wake-up (the newest on /u)."""
        if self.lockstep or not self._pending:
            return
        pending, self._pending = self._pending, []
        self.last_y_wall = time.monotonic()
        if not self.answering:
            return
        if len(pending) > 1:
            pending.sort()
        newest = pending[-1][0]
        for k, y in pending:
            if self.k_last is not None and k <= self.k_last:
                self.n_old += 1
                continue
            got = self.refs.sample(k)
            if got is None:             # no reference at or before k yet: not answered
                self.n_skipped += 1
                continue
            if self.k_last is not None and k - self.k_last > 1:
                self._catch_up(k)
            ref, j = got
            self._step(k, y, k, ref, j, publish=k == newest)
            self.y_last, self.y_last_idx = y, k

    def _catch_up(self, k: int) -> None:
        """Steps ``k_last+1 .. k-1`` (their y were lost) with the last y received."""
        first = self.k_last + 1
        if k - first > CATCHUP_MAX:
            self.n_skipped += k - first - CATCHUP_MAX
            self.get_logger().warning(f"{k - first} y lost (steps {first} .. {k - 1}): the law catches up the "
                                      f"last {CATCHUP_MAX} with y held and skips the rest",
                                      throttle_duration_sec=1.0)
            first = k - CATCHUP_MAX
        for i in range(first, k):
            got = self.refs.sample(i)
            if got is None:
                continue
            ref, j = got
            self._step(i, self.y_last, self.y_last_idx, ref, j, publish=False)
            self.n_caught_up += 1

    # -- one step of the law -----------------------------------------------------------
    def _step(self, k: int, y: float, y_source: int, ref, ref_step: int, publish: bool) -> None:
        st = self._stamps
        if st is not None:
            st.mark(k, "step_start")
        out = self.ctrl.step(y, ref)
        if st is not None:
            st.mark(k, "law_done")
        if publish:
            m = Float64()
            m.data = out.u
            self.pub_u.publish(m)           # u first: it is on the loop's critical path
            self.n_u += 1
            if st is not None:
                st.mark(k, "u_out")
        if ref_step != k:
            self.n_ref_held += 1
        rec = self._record
        rec.data = [float(k), float(y_source), float(ref_step), float(self.n_u if publish else 0),
                    *out[1:9]]       # CONTROLLER_RECORD_FIELDS
        self.pub_record.publish(rec)
        if st is not None:
            st.mark(k, "record_out")
        self.steps += 1
        self.k_last = k
        if not out.valid:
            self._warn_invalid()
        if self.K is not None and k >= self.K - 1 and publish:     # the run's last step: answered
            self._publish_counters()
            raise StopNode(EXIT_OK, f"controller_node: done, the run's last step ({k}) answered; "
                           f"{self.steps} steps, {self.n_u} u published")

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
                                      "no u until y returns")
        elif silent <= self.params["y_timeout"] and self.timed_out:
            self.timed_out = False
            self.get_logger().info("y is back")

    def diagnostic_status(self):
        """/diagnostics: STALE no y for y_timeout, WARN invalid inputs or saturation in the
        last period, WARN a design that fails the paper's conditions (``nnac design``),
        WARN (realtime) y lost or reference samples missing in the last period."""
        c = self.ctrl
        kv = {"steps": self.steps, "u_published": self.n_u, "invalid_inputs": c.n_invalid,
              "saturated": c.n_saturated, "y_timeout": self.timed_out,
              "design": ("being checked" if self.design_failed is None else
                         "fails: " + "; ".join(self.design_failed) if self.design_failed else "passes")}
        if not self.lockstep:
            kv.update({"caught_up": self.n_caught_up, "ref_held": self.n_ref_held, "skipped": self.n_skipped,
                       "old_y": self.n_old})
        if self.pub_u is None:
            return diagnostics.OK, "waiting for publishers on /y and the reference", kv
        r = diagnostics.Report(f"{int(self.diag_since('steps', self.steps))} steps in the last period")
        if self.design_failed:
            r.add(diagnostics.WARN, "design fails the paper's conditions: " + "; ".join(self.design_failed))
        self._warn_if_grew(r, "saturated", c.n_saturated, "u saturated in {} steps of the last period")
        self._warn_if_grew(r, "invalid", c.n_invalid, "{} invalid inputs in the last period: u held, adaptation frozen")
        if not self.lockstep:
            self._warn_if_grew(r, "caught_up", self.n_caught_up, "{} y lost in the last period (caught up with y held)")
            self._warn_if_grew(r, "ref_held", self.n_ref_held,
                               "{} steps with an earlier reference sample in the last period")
        self.pairing.refresh()
        if self.pairing.foreign:
            r.add(diagnostics.ERROR, f"foreign publisher on {interface.Y}: {describe(self.pairing.foreign)}")
            kv["foreign_y"] = ", ".join(sorted(set(self.pairing.foreign.values())))
        if self.timed_out:      # the inputs stopped: that says more than the rest
            return diagnostics.STALE, f"no y for more than y_timeout = {self.params['y_timeout']} s", kv
        return (*r.result(), kv)

    def _warn_if_grew(self, r, name: str, value, text: str) -> None:
        """WARN in the report ``r`` when counter ``name`` grew in the last period: ``text``
        with the increase in place of ``{}``."""
        grew = self.diag_since(name, value)
        if grew:
            r.add(diagnostics.WARN, text.format(int(grew)))

    def on_exit(self, context_ok):
        if self._stamps is not None:
            self._stamps.save()
        if self.pub_u is not None and context_ok:
            self._publish_counters()
        if self.params["checkpoint"] and self.steps:
            self._save_checkpoint()
        extra = "" if self.lockstep else (f", {self.n_caught_up} caught up for lost y, {self.n_ref_held} with an "
                                          f"earlier reference sample, {self.n_skipped} not answered")
        self.get_logger().info(f"{self.steps} steps, {self.n_u} u published, {self.ctrl.n_invalid} invalid "
                               f"inputs, {self.ctrl.n_saturated} saturated{extra}")


def main(args=None) -> int:
    return run_node(ControllerNode, args)
