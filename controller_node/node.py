"""controller_node: subscribes to /y and the reference, publishes /u and, per step of the
law, its record ``/controller/record`` (the step, the y and reference sample it used, the
sequence number of the u it published, the diagnostics of the law).

Step k is the k-th y of the plant, counted from the plant's first y: the publication
sequence number of the sample on ``/y`` minus one (the writer's own count, so it holds
whatever the controller missed: samples published before it matched, samples lost on
the wire).  The reference sample of step k is likewise the k-th sample of every
reference topic.

lockstep: one u_k per y_k, from the k-th message of /y and the k-th message of every
reference topic (reliable readers), so the network reproduces the offline simulator
exactly.  realtime: best-effort readers (:data:`nnac_ros.interface.LOOP_RT_QOS`: the
newest sample, never a wait for a lost one); each y is answered at once, lost ones are
caught up with y held, a missing reference sample is replaced by the newest before it.
How each timing steps the law is in :mod:`nnac_ros.loop.controller`; this node wires its
topics, parameters and timers to those steppers.  Every step of the law is on record
(``y_step``, ``y_source``, ``ref_step``, ``u_seq``), so ``nnac analyze --replay`` re-runs
the law offline on exactly what it used.

With a run length (``duration`` > 0) the node ends once it has answered the run's last
step (K - 1), as the plant ends after it; with ``duration:=0`` it runs until stopped.

Checkpoints (``checkpoint``: a file; ``checkpoint_period`` [s]): the law's state (NN
weights, phi, filter states) is written periodically and at exit; ``resume_from`` starts
the law from such a file instead of its initial state (a controller restarted mid-run
rejoins: the plant holds or stops by its policy meanwhile).

The node is a managed (lifecycle) node (:mod:`controller_node.lifecycle`; ``autostart``
keeps the behaviour above).  In realtime it can read a ros2_control robot's
``/joint_states`` (``y_interface`` joint_state: :func:`joint_state_input`) and command a
forward command controller (``u_interface`` float64_multi_array: :func:`senders`);
docs/ros2_control.md.
"""
from __future__ import annotations

from dataclasses import fields

from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String

from controller_node.lifecycle import ManagedController
from nnac_ros import interface
from nnac_ros.core.controller import ControllerParams
from nnac_ros.core.sim import build_controller, steps_for
from nnac_ros.interface import EXIT_FOREIGN, EXIT_OK, EXIT_PARAMS, UsageError
from nnac_ros.loop import controller as lc
from nnac_ros.loop.controller import DesignCheck, Realtime, StartWait, lockstep, resume_law, save_law
from nnac_ros.loop.guard import ForeignGuard
from nnac_ros.loop.pairing import Pairing
from nnac_ros.ros.base import NnacNode
from nnac_ros.ros.qos import DATA_QOS, READY_QOS, loop_reader_qos
from nnac_ros.ros.runner import StopNode, run_node
from nnac_ros.runtime import stepstamps

CONTROLLER_FIELDS = {f.name for f in fields(ControllerParams)}


class ControllerNode(ManagedController, NnacNode):
    """The ROS shell of the controller: parameters, topics and timers wired to a stepper
    of :mod:`nnac_ros.loop.controller` (:class:`~nnac_ros.loop.controller.Lockstep` or
    :class:`~nnac_ros.loop.controller.Realtime`, chosen once by ``timing``)."""

    node_name = "controller_node"
    leave_after = (interface.REFERENCE_NODE,)      # (it ends with the run too; see NnacNode.await_peers_gone)

    @property
    def diagnostic_function(self):
        return f"{self.params['mode']} controller"

    def __init__(self):
        NnacNode.__init__(self)
        self.start_lifecycle(lambda: build_controller(self.params))    # (controller_node.lifecycle)

    def _configure(self):
        """What configure makes: the law, the design check, the stepper, topics, timers."""
        p, log = self.params, self.get_logger()
        self.ctrl = build_controller(p)
        self.design = DesignCheck(p)      # the node answers only once it is done (_check_outputs)
        self._design_timer = self.wall_timer(0.01, self._design_check_done)
        self._resume()
        if lc.interface_refusal(p):
            raise StopNode(EXIT_PARAMS, lc.interface_refusal(p))
        self.lockstep = p["timing"] == "lockstep"
        K = steps_for(p["duration"], p["td"]) if p["duration"] > 0 else None
        topics, qos = interface.reference_topics(p["relative_degree"]), loop_reader_qos(p["timing"])
        if self.lockstep:
            # NNAC_STEP_STAMPS: where a lockstep step's time goes (printed by nnac bench)
            stamps = stepstamps.from_env(self.node_name, stepstamps.CONTROLLER_POINTS, K)
            self.stepper = lockstep(self.ctrl, len(topics), K, self._warn_invalid, self._finish, stamps)
            on_y = self._on_y_lockstep
        else:
            self.stepper = Realtime(self.ctrl, len(topics), K, self._warn_invalid, self._finish,
                                    lambda text: log.warning(text, throttle_duration_sec=1.0))
            on_y = self._on_y_realtime
            self._after_take = self.stepper.after_take
        self.stepper.deactivate()       # until on_activate
        self._y, self.loop.passive_wanted = self.stepper.on_y, self.stepper.waiting
        with_info = not self.lockstep        # realtime: pairing by the samples' sequence numbers
        if p["y_interface"] == "joint_state":      # (realtime: interface_refusal)
            self.sub_y, self.joint_in = joint_state_input(self, p, qos, self._take_y)
        else:
            self.sub_y = self.fast_subscription(Float64, interface.Y, on_y, qos, with_info=with_info)
        # the reference runs ahead: taken whenever the loop wakes (for y), waited for only
        # while a y waits for its sample (lockstep: passive_wanted)
        self.sub_ref = [self.fast_subscription(Float64, t, reference_callback(self.stepper, i), qos, wake=False,
                                               with_info=with_info) for i, t in enumerate(topics)]
        if not self.lockstep:
            answer_probes(self, qos)
        self.pairing = Pairing(self, self.sub_y)      # whose y the law answers (foreign_y)
        self.guard = ForeignGuard(self.pairing, peer="the paired plant", param="foreign_y", policy=p["foreign_y"],
                                  sample="y", log=log, stop=self._stop_foreign, name_wait_s=0.3)
        self.pub_lifecycle = self.create_publisher(Float64MultiArray, interface.CONTROLLER_LIFECYCLE, DATA_QOS)
        self.start = StartWait(p["recording"], log.info, log.warning)
        if p["recording"]:
            self.create_subscription(String, interface.READY, lambda msg: self.start.recorder_said(msg.data),
                                     READY_QOS)
        self._ready_timer = self.wall_timer(0.02, self._check_ready)
        if not self.lockstep:
            self.wall_timer(0.1, self._watchdog)
        if p["checkpoint"] and p["checkpoint_period"] > 0:
            self.wall_timer(p["checkpoint_period"], self._save_checkpoint)

    # -- start-up ----------------------------------------------------------------
    def _design_check_done(self) -> bool:
        """True once the design check has finished and been logged; a failing design is
        fatal with strict_design (exit status EXIT_PARAMS, one line)."""
        done, stop = self.design.poll(self.params["strict_design"], self.get_logger().info)
        if stop:
            raise StopNode(EXIT_PARAMS, stop)
        if done:
            self._design_timer.cancel()
        return done

    def _resume(self):
        """Start the law from ``resume_from`` (a checkpoint file) when it is set."""
        if self.params["resume_from"]:
            try:
                self.get_logger().info(resume_law(self.ctrl, self.params["resume_from"]))
            except UsageError as exc:
                raise StopNode(EXIT_PARAMS, str(exc)) from None

    def _save_checkpoint(self):
        error = save_law(self.ctrl, self.params["checkpoint"])
        if error:
            self.get_logger().error(error, throttle_duration_sec=10.0)

    def _apply_params(self, changes):
        law = {k: v for k, v in changes.items() if k in CONTROLLER_FIELDS}
        if law:
            self.ctrl.retune(**law)     # raises ValueError (rejected) before anything changes
        super()._apply_params(changes)

    def _check_ready(self):
        # /u only once every input has a publisher: the plant waits for this node's readiness
        subs = [self.sub_y] + self.sub_ref
        if not self.start.inputs_published([s.topic_name for s in subs if s.get_publisher_count() < 1]):
            return
        self._ready_timer.cancel()
        self.pub_u = self.create_publisher(U_TYPES[self.params["u_interface"]], interface.U, DATA_QOS)
        self.pub_record = self.create_publisher(Float64MultiArray, interface.CONTROLLER_RECORD, DATA_QOS)
        self.pub_invalid = self.float_publisher(interface.CONTROLLER_INVALID)
        self.pub_sat = self.float_publisher(interface.CONTROLLER_SATURATED)
        self.wall_timer(1.0, self._publish_counters)
        self.wall_timer(0.1, self._watch_publishers)
        self.guard.pair()
        self._outputs_timer = self.wall_timer(0.01, self._check_outputs)

    def _check_outputs(self):
        """Answer once the design check is done, the recorder gave its go-ahead and the
        outputs are matched (:class:`~nnac_ros.loop.controller.StartWait` says why)."""
        if (self.stepper.active and self._design_check_done()
                and self.start.recorder_go_ahead(self._recorder_reads_inputs)
                and self.outputs_matched([(self.pub_u, 1 if self.lockstep else 0), (self.pub_record, 0)])):
            self._outputs_timer.cancel()
            self.stepper.start(*senders(self.pub_u, self.pub_record, self.params))
            self.announce_ready()

    def _recorder_reads_inputs(self) -> bool:
        """Every input topic has a reader besides this node's in the graph, the recorder's."""
        return all(self.count_subscribers(s.topic_name) >= 2 for s in [self.sub_y] + self.sub_ref)

    # -- the inputs ----------------------------------------------------------------
    def after_take(self):
        """The loop's hook after a batch: the stepper of this configuration (a managed node
        is configured while the loop runs, and may be configured again)."""
        self._after_take()

    def _after_take(self):
        pass

    def _on_y_lockstep(self, msg):
        if self.pairing.changed():
            self._watch_publishers()        # (before this y is used: it may be the foreign one's)
        self._y(msg.data)

    def _on_y_realtime(self, msg, seq):
        self._take_y(seq - 1, msg.data)

    def _take_y(self, k: int, y: float):
        if self.pairing.changed():
            self._watch_publishers()        # (before this y is used: it may be the foreign one's)
        self._y(k, y)

    def _watch_publishers(self) -> None:
        """The publishers on /y against the pairing (foreign_y: :mod:`nnac_ros.loop.guard`),
        once the node has paired (when its outputs are made)."""
        if self.pub_u is not None:
            self.guard.watch()

    def _stop_foreign(self, detail: str) -> None:
        raise StopNode(EXIT_FOREIGN, f"controller_node: stopped after {self.stepper.steps} steps: {detail}")

    # -- what the stepper calls, and the node's reports ---------------------------------
    def _finish(self, text: str) -> None:
        self._publish_counters()
        raise StopNode(EXIT_OK, text)

    def _warn_invalid(self):
        self.get_logger().warning(
            f"invalid input (non-finite or |value| > input_bound = {self.params['input_bound']}): holding "
            f"u = {self.ctrl.last.u:.6g}, adaptation frozen; {self.ctrl.n_invalid} invalid steps so far",
            throttle_duration_sec=1.0)

    def _publish_counters(self):
        self.publish_float(self.pub_invalid, self.ctrl.n_invalid)
        self.publish_float(self.pub_sat, self.ctrl.n_saturated)

    def _watchdog(self):
        said = self.stepper.watchdog(self.params["y_timeout"])
        if said is not None:
            (self.get_logger().warning if said[0] else self.get_logger().info)(said[1])

    def diagnostic_status(self):
        """/diagnostics: :meth:`nnac_ros.loop.controller.Stepper.status`."""
        if self.stepper is None:
            return 0, "unconfigured (lifecycle)", {}
        return self.stepper.status(self.diag_since, self.design, None if self.pub_u is None else self.pairing,
                                   self.params["y_timeout"])

    def on_exit(self, context_ok):
        if self.stepper is None:
            return
        self.stepper.save_stamps()
        if self.pub_u is not None and context_ok:
            self._publish_counters()
        if self.params["checkpoint"] and self.stepper.steps:
            self._save_checkpoint()
        self.get_logger().info(self.stepper.summary())


def reference_callback(stepper, i: int):
    """The callback of reference topic ``i``: lockstep, its FIFO and a drain of the
    stepper; realtime, the stepper's store by the sample's index (``seq - 1``)."""
    if stepper.lockstep:
        q, drain = stepper.refq[i], stepper.drain

        def fifo(msg):
            q.append(msg.data)
            drain()
        return fifo
    put = stepper.refs.put

    def store(msg, seq):
        put(i, seq - 1, msg.data)
    return store


def answer_probes(node, qos) -> None:
    """realtime: the plant's start barrier: answer its probes at once, padded as the plant's."""
    publish = node.create_publisher(Float64MultiArray, interface.PROBE_ACK, DATA_QOS).publish
    ack = Float64MultiArray()
    pad = [0.0] * interface.probe_pad_floats(node.params["relative_degree"], to_plant=True)

    def on_probe(msg):
        ack.data = [msg.data[0], *pad] if msg.data else [0.0]
        publish(ack)
    node.fast_subscription(Float64MultiArray, interface.PROBE, on_probe, qos)


def joint_state_input(node, p: dict, qos, take_y):
    """``y_interface`` joint_state: the subscription to /joint_states and its
    :class:`~nnac_ros.loop.controller.StampedSteps`.  Each step it gives is republished on
    /y (the y of step k as the (k+1)-th sample, a held y for a step the robot's stamps
    skipped), so the reference and the recorder see the stamps' time base; the newest goes
    to ``take_y(k, y)``.  A rate that is not 1/td ends the node (exit status 2, one line)."""
    from sensor_msgs.msg import JointState
    steps = lc.StampedSteps(p["joint"], p["field"], p["td"])
    publish, msg, field = node.float_publisher(interface.Y).publish, Float64(), p["field"]

    def on_joint_state(m):
        try:
            got = steps.take(m.name, getattr(m, field), m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)
        except UsageError as exc:
            raise StopNode(EXIT_PARAMS, str(exc)) from None
        for _, y in got:
            msg.data = y
            publish(msg)
        if got:
            take_y(*got[-1])
    return node.fast_subscription(JointState, interface.JOINT_STATES, on_joint_state, qos), steps


#: ``u_interface``: the message type of /u
U_TYPES = {"float64": Float64, "float64_multi_array": Float64MultiArray}


def senders(pub_u, pub_record, p: dict):
    """``send_u(u)`` and ``send_record(values)``: what the stepper publishes with (u as
    ``u_interface`` says)."""
    u_pub, rec_pub, rec = pub_u.publish, pub_record.publish, Float64MultiArray()
    n = len(interface.CONTROLLER_RECORD_FIELDS)
    rec.layout.dim = [MultiArrayDimension(label=interface.record_label(interface.CONTROLLER_RECORD_FIELDS),
                                          size=n, stride=n)]
    if p["u_interface"] == "float64_multi_array":
        values, cmd = lc.command_values(p["u_size"], p["u_index"], p["u_fill"]), Float64MultiArray()
        cmd.layout.dim = [MultiArrayDimension(label=interface.record_label(lc.command_fields(p["u_size"])),
                                              size=p["u_size"], stride=p["u_size"])]   # (a bag's record)

        def send_u(u):
            cmd.data = values(u)
            u_pub(cmd)
        return send_u, send_record_with(rec_pub, rec)

    def send_u(u):
        m = Float64()
        m.data = u
        u_pub(m)

    return send_u, send_record_with(rec_pub, rec)


def send_record_with(rec_pub, rec):
    """``send_record(values)``: the controller's record on ``rec_pub``, in ``rec``."""
    def send_record(values):
        rec.data = values
        rec_pub(rec)
    return send_record


def main(args=None) -> int:
    return run_node(ControllerNode, args)
