"""The controller node's stepping, free of ROS: what ``controller_node`` does with its
inputs, given as plain values, and with its outputs, given as callables.

* :class:`Lockstep`: one step of the law per y_k, from the k-th y and the k-th sample of
  every reference topic (FIFOs per topic: messages of one topic arrive in order, across
  topics they need not); :class:`StampedLockstep` is the same stepper stamping the
  step's points (``NNAC_STEP_STAMPS``), chosen once at start so that the unstamped step
  checks nothing per step.
* :class:`Realtime`: no dependence on how the plant starts: the first y it gets is
  answered with the law's initial state, whatever the plant did before.  Each y is
  answered at once:

  - the reference runs ahead (reference_node keeps RT_LEAD samples ahead of the newest
    y), so r_k is normally waiting; if it is not (lost, or the reference is late), the
    newest sample before k is used and the record says which (``ref_step``); a y with
    no reference sample at or before it (the reference has not started) is not answered;
  - a y lost on the wire (k jumps by more than one) is caught up: the law steps through
    the missing steps with the last y it has (a zero-order hold on the measurement), so
    its filters, delay line and adaptation stay on the plant's time base, at most
    ``CATCHUP_MAX`` steps (beyond that the law resumes at k without them, and says so);
  - when several y wait at one wake-up (a burst after a stall), the law steps through
    all of them and only the newest is answered on /u.

  Also the y watchdog's decision (``y_timeout``).
* both: the step's record, the run's end (step K - 1 answered), the counters, the
  ``/diagnostics`` status and the summary line at exit.
* :class:`StartWait`: the controller's start barrier (the report of what it waits for,
  the recorder's go-ahead); :class:`DesignCheck`: ``nnac design``'s checks in a thread;
  :func:`resume_law`, :func:`save_law`: the checkpoints.
* :class:`Activation`: the decisions of the managed (lifecycle) node: what state an
  activation starts the law from (``activate_from``), whether a deactivation is possible
  (not in lockstep: the plant waits for every u), and the event it puts on record
  (``/controller/lifecycle``) so that ``--replay`` re-runs the law across it.  While the
  node is inactive the stepper takes no step and publishes nothing: the plant's input
  policy (``u_timeout_action``) applies; after activation it answers from the next y,
  without catching up the inactive span.
* the ros2_control interfaces (realtime only, :func:`interface_refusal`):
  :class:`StampedSteps` (``y_interface`` joint_state: the joint by name, the step from the
  header stamp, the rate check) and :func:`command_values` (``u_interface``
  float64_multi_array).

The node (``controller_node/node.py``) wires topics, timers and parameters to these;
the law's calls and their arguments are exactly the node's, so the bits are too.
"""
from __future__ import annotations

import collections
import threading
import time

from nnac_ros import interface
from nnac_ros.loop import diagnostics
from nnac_ros.loop.pairing import describe

#: realtime: the most steps of lost y the law catches up at once (1 s at 2 ms)
CATCHUP_MAX = 500
#: realtime: reference samples kept, by index (8 s at 2 ms; the reference leads by 100)
REF_RING = 4096
#: realtime: how far back the newest reference sample is looked for when r_k is missing
REF_HOLD_MAX = 1000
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


class Stepper:
    """What both timings share: the law (``law.step(y, ref)`` and its ``n_invalid``,
    ``n_saturated``), the run length ``K`` (None: until stopped), the counters, the
    outputs (``send_u(u)``, ``send_record(values)``, given by :meth:`start`), and two
    callbacks: ``warn_invalid()`` after a step on an invalid input, ``finish(text)`` once
    the run's last step is answered (it ends the node: it does not return)."""

    lockstep = True

    def __init__(self, law, K: int | None, warn_invalid, finish):
        self.law = law
        self._law_step = law.step
        self.K = K
        self._k_end = K - 1 if K is not None else float("inf")
        self.warn_invalid = warn_invalid
        self.finish = finish
        self.send_u = self.send_record = None
        self.started = False        # outputs made and matched: inputs before are not this run's
        self.active = True          # the lifecycle node is active (autostart: from the start)
        self.answering = False      # started and active: the y are stepped
        self.steps = 0              # steps of the law taken
        self.n_u = 0                # u published (= the publication sequence number of the last)
        self.timed_out = False      # realtime: no y for y_timeout

    def start(self, send_u, send_record) -> None:
        """Answer from now on, on these outputs."""
        self.send_u, self.send_record = send_u, send_record
        self.started = True
        self.answering = self.active

    def activate(self, law=None) -> None:
        """Answer again from the next y (once started), with ``law`` in place of the law
        when given (:meth:`Activation.law_for`)."""
        if law is not None:
            self.law, self._law_step = law, law.step
        self.active = True
        self.answering = self.started

    def deactivate(self) -> None:
        """No step and no u from now on; the law keeps its state."""
        self.active = False
        self.answering = False

    def _done_text(self, k: int) -> str:
        return (f"controller_node: done, the run's last step ({k}) answered; "
                f"{self.steps} steps, {self.n_u} u published")

    def save_stamps(self) -> None:
        """Write the step stamps (at exit; only :class:`StampedLockstep` has any)."""

    def waiting(self) -> bool:
        """Should the loop wait for the reference too (a y waits for its sample)?"""
        return False

    def summary(self) -> str:
        """The line the node logs at exit."""
        return (f"{self.steps} steps, {self.n_u} u published, {self.law.n_invalid} invalid "
                f"inputs, {self.law.n_saturated} saturated{self._summary_extra()}")

    def _summary_extra(self) -> str:
        return ""

    def status(self, since, design: "DesignCheck", pairing, y_timeout: float) -> tuple[int, str, dict]:
        """/diagnostics: STALE no y for y_timeout, WARN invalid inputs or saturation in the
        last period, WARN a design that fails the paper's conditions (``nnac design``),
        WARN (realtime) y lost or reference samples missing in the last period, ERROR a
        foreign publisher on /y.  ``since(name, value)``: a counter's growth in the last
        period; ``pairing``: None before the outputs are made (the node still waits for
        its inputs' publishers)."""
        c = self.law
        kv = {"steps": self.steps, "u_published": self.n_u, "invalid_inputs": c.n_invalid,
              "saturated": c.n_saturated, "y_timeout": self.timed_out, "design": design.state()}
        kv.update(self._status_extra())
        if pairing is None:
            return diagnostics.OK, "waiting for publishers on /y and the reference", kv
        r = diagnostics.Report(f"{int(since('steps', self.steps))} steps in the last period")
        if design.failed:
            r.add(diagnostics.WARN, "design fails the paper's conditions: " + "; ".join(design.failed))
        _warn_if_grew(r, since, "saturated", c.n_saturated, "u saturated in {} steps of the last period")
        _warn_if_grew(r, since, "invalid", c.n_invalid, "{} invalid inputs in the last period: u held, "
                      "adaptation frozen")
        self._status_warnings(r, since)
        pairing.refresh()
        if pairing.foreign:
            r.add(diagnostics.ERROR, f"foreign publisher on {interface.Y}: {describe(pairing.foreign)}")
            kv["foreign_y"] = ", ".join(sorted(set(pairing.foreign.values())))
        if self.timed_out:      # the inputs stopped: that says more than the rest
            return diagnostics.STALE, f"no y for more than y_timeout = {y_timeout} s", kv
        return (*r.result(), kv)

    def _status_extra(self) -> dict:
        return {}

    def _status_warnings(self, r: diagnostics.Report, since) -> None:
        pass


def _warn_if_grew(r: diagnostics.Report, since, name: str, value, text: str) -> None:
    """WARN in the report ``r`` when counter ``name`` grew in the last period: ``text``
    with the increase in place of ``{}``."""
    grew = since(name, value)
    if grew:
        r.add(diagnostics.WARN, text.format(int(grew)))


class Lockstep(Stepper):
    """lockstep: FIFO pairing.  The node appends each y with :meth:`on_y` and each
    reference sample of topic i to ``refq[i]`` followed by :meth:`drain`; every y with a
    sample on every topic is stepped (once answering; before, it is dropped)."""

    def __init__(self, law, n_ref: int, K: int | None, warn_invalid, finish):
        super().__init__(law, K, warn_invalid, finish)
        self.yq = collections.deque()
        self.refq = [collections.deque() for _ in range(n_ref)]

    def waiting(self) -> bool:
        return bool(self.yq)

    def on_y(self, y: float) -> None:
        self.yq.append(y)
        self.drain()

    def drain(self) -> None:
        yq, refq = self.yq, self.refq
        while yq and all(refq):
            y, ref = yq.popleft(), tuple(q.popleft() for q in refq)
            if self.answering:              # inputs before the handshake are not this run's
                self.step(self.steps, y, ref)

    def step(self, k: int, y: float, ref) -> None:
        """Step k of the law on y_k and r_k: u, then the record."""
        out = self._law_step(y, ref)
        self.send_u(out.u)              # u first: it is on the loop's critical path
        self.n_u += 1
        self.send_record([float(k), float(k), float(k), float(self.n_u), *out[1:9]])   # CONTROLLER_RECORD_FIELDS
        self.steps += 1
        if not out.valid:
            self.warn_invalid()
        if k >= self._k_end:            # the run's last step: answered
            self.finish(self._done_text(k))


class StampedLockstep(Lockstep):
    """:class:`Lockstep` stamping the points of ``stepstamps.CONTROLLER_POINTS`` of each
    step into ``stamps`` (a ``StepStamps``): the law and the outputs are wrapped once,
    the step itself is :class:`Lockstep`'s."""

    def __init__(self, law, n_ref: int, K: int | None, warn_invalid, finish, stamps):
        super().__init__(law, n_ref, K, warn_invalid, finish)
        self.stamps = stamps
        mark, law_step = stamps.mark, self._law_step

        def stamped_law_step(y, ref):
            mark(self.steps, "step_start")
            out = law_step(y, ref)
            mark(self.steps, "law_done")
            return out
        self._law_step = stamped_law_step

    def start(self, send_u, send_record) -> None:
        mark = self.stamps.mark

        def stamped_u(u):
            send_u(u)
            mark(self.steps, "u_out")

        def stamped_record(values):
            send_record(values)
            mark(self.steps, "record_out")
        super().start(stamped_u, stamped_record)

    def on_y(self, y: float) -> None:
        self.stamps.mark(self.steps + len(self.yq), "y_wake")
        super().on_y(y)

    def save_stamps(self) -> None:
        self.stamps.save()


def lockstep(law, n_ref: int, K: int | None, warn_invalid, finish, stamps=None) -> Lockstep:
    """The lockstep stepper: stamped when ``stamps`` is given."""
    if stamps is None:
        return Lockstep(law, n_ref, K, warn_invalid, finish)
    return StampedLockstep(law, n_ref, K, warn_invalid, finish, stamps)


class Realtime(Stepper):
    """realtime: pairing by index.  The node gives each y with :meth:`on_y` (k: its
    publication sequence number minus one) and each reference sample to ``refs.put``;
    :meth:`after_take` (once per wake-up of the loop) steps through the y taken, catching
    up lost ones, and answers the newest.  ``warn_lost(text)``: y lost beyond
    ``CATCHUP_MAX``; ``now()``: the monotonic clock of the watchdog."""

    lockstep = False

    def __init__(self, law, n_ref: int, K: int | None, warn_invalid, finish, warn_lost, now=time.monotonic):
        super().__init__(law, K, warn_invalid, finish)
        self.refs = ReferenceStore(n_ref)
        self.warn_lost = warn_lost
        self.now = now
        self._pending = []          # (k, y) taken at this wake-up
        self.k_last = None          # the last step taken
        self.y_last, self.y_last_idx = 0.0, -1
        self.n_caught_up = 0        # steps taken with a held y (lost y)
        self.n_ref_held = 0         # steps taken with an earlier reference sample
        self.n_skipped = 0          # y not answered (no reference yet) or beyond CATCHUP_MAX
        self.n_old = 0              # y older than the last step (out of order, duplicates)
        self.last_y_wall = None

    def on_y(self, k: int, y: float) -> None:
        self._pending.append((k, y))

    def activate(self, law=None) -> None:
        """As :meth:`Stepper.activate`; the steps of the inactive span are not caught up
        (the law was not in the loop: the plant's input policy was)."""
        self._pending, self.k_last = [], None
        super().activate(law)

    def after_take(self) -> None:
        """Answer the y taken at this wake-up (the newest on /u)."""
        if not self._pending:
            return
        pending, self._pending = self._pending, []
        self.last_y_wall = self.now()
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
            self.step(k, y, k, ref, j, publish=k == newest)
            self.y_last, self.y_last_idx = y, k

    def _catch_up(self, k: int) -> None:
        """Steps ``k_last+1 .. k-1`` (their y were lost) with the last y received."""
        first = self.k_last + 1
        if k - first > CATCHUP_MAX:
            self.n_skipped += k - first - CATCHUP_MAX
            self.warn_lost(f"{k - first} y lost (steps {first} .. {k - 1}): the law catches up the "
                           f"last {CATCHUP_MAX} with y held and skips the rest")
            first = k - CATCHUP_MAX
        for i in range(first, k):
            got = self.refs.sample(i)
            if got is None:
                continue
            ref, j = got
            self.step(i, self.y_last, self.y_last_idx, ref, j, publish=False)
            self.n_caught_up += 1

    def step(self, k: int, y: float, y_source: int, ref, ref_step: int, publish: bool) -> None:
        """Step k of the law on the y of step ``y_source`` and the reference sample of
        ``ref_step``; u on /u when ``publish``, the record always."""
        out = self._law_step(y, ref)
        if publish:
            self.send_u(out.u)          # u first: it is on the loop's critical path
            self.n_u += 1
        if ref_step != k:
            self.n_ref_held += 1
        self.send_record([float(k), float(y_source), float(ref_step), float(self.n_u if publish else 0),
                          *out[1:9]])   # CONTROLLER_RECORD_FIELDS
        self.steps += 1
        self.k_last = k
        if not out.valid:
            self.warn_invalid()
        if publish and k >= self._k_end:     # the run's last step: answered
            self.finish(self._done_text(k))

    def watchdog(self, y_timeout: float) -> tuple[bool, str] | None:
        """The y watchdog's decision now: ``(True, warning)`` when y has just been silent
        for more than ``y_timeout``, ``(False, info)`` when it has just come back, else
        None (also before the first y and once the run has had all its steps)."""
        if self.last_y_wall is None or (self.K is not None and self.steps >= self.K):
            return None     # (a run that has had all its steps is over, not silent)
        silent = self.now() - self.last_y_wall
        if silent > y_timeout and not self.timed_out:
            self.timed_out = True
            return True, f"no y for {silent:.3f} s (> y_timeout = {y_timeout} s): no u until y returns"
        if silent <= y_timeout and self.timed_out:
            self.timed_out = False
            return False, "y is back"
        return None

    def _summary_extra(self) -> str:
        return (f", {self.n_caught_up} caught up for lost y, {self.n_ref_held} with an "
                f"earlier reference sample, {self.n_skipped} not answered")

    def _status_extra(self) -> dict:
        return {"caught_up": self.n_caught_up, "ref_held": self.n_ref_held, "skipped": self.n_skipped,
                "old_y": self.n_old}

    def _status_warnings(self, r: diagnostics.Report, since) -> None:
        _warn_if_grew(r, since, "caught_up", self.n_caught_up, "{} y lost in the last period (caught up with y held)")
        _warn_if_grew(r, since, "ref_held", self.n_ref_held,
                      "{} steps with an earlier reference sample in the last period")


class StartWait:
    """The controller's start barrier, free of ROS.  First the inputs (y and every
    reference topic) need a publisher (:meth:`inputs_published`; it says once, after
    ``interface.WAIT_REPORT_S``, which are missing).  Then, when the network records, the
    recorder's go-ahead (:meth:`recorder_go_ahead`): it said ready (:meth:`recorder_said`),
    its readers on the inputs are in the graph, or ``RECORDER_WAIT_S`` passed.
    ``info(text)``, ``warn(text)``: the node's log."""

    def __init__(self, recording: bool, info, warn, now=time.monotonic):
        self.info, self.warn, self.now = info, warn, now
        self.t0 = now()
        self.recorder_ready = not recording
        self._wait_reported = False

    def inputs_published(self, missing: list[str]) -> bool:
        """True when no input is ``missing`` a publisher; else False, and once, after
        WAIT_REPORT_S, the line saying which are."""
        if not missing:
            return True
        if not self._wait_reported and self.now() - self.t0 > interface.WAIT_REPORT_S:
            self._wait_reported = True
            self.info("waiting for a publisher on " + ", ".join(missing)
                      + " (the plant's y and the reference) before answering")
        return False

    def recorder_said(self, name: str) -> None:
        """A node's readiness on /nnac/ready: the recorder's is its go-ahead."""
        if name == interface.RECORDER_NODE:
            self.recorder_ready = True

    def recorder_go_ahead(self, reads_inputs) -> bool:
        """Always True without recording; with it, True once the recorder said ready,
        ``reads_inputs()`` is True (its readers on the inputs are in the graph: a recorder
        beside a plant that is not nnac's never says ready: it waits for the plant's
        records) or ``RECORDER_WAIT_S`` passed (then it warns, once)."""
        if not self.recorder_ready:
            if reads_inputs():
                self.recorder_ready = True
            elif self.now() - self.t0 >= RECORDER_WAIT_S:
                self.recorder_ready = True
                self.warn(f"no {interface.RECORDER_NODE} said ready on {interface.READY} within "
                          f"{RECORDER_WAIT_S:g} s (recording = true): answering anyway")
        return self.recorder_ready


class DesignCheck:
    """The checks of ``nnac design`` on the controller's parameters, in a thread while
    the node starts up and discovers its peers: they import ``scipy.optimize``, which
    would hold the GIL against the loop if it ran once the loop does, so the node
    answers only after it.  ``check(params)`` returns a report with ``ok``,
    ``failed()`` and ``lines()`` (default: :func:`nnac_ros.core.design.check_design`)."""

    def __init__(self, params: dict, check=None):
        self.failed = None      # None: not checked yet; then the names of the failed conditions
        self._result = []
        params = dict(params)

        def work():
            try:
                if check is None:
                    from nnac_ros.core.design import check_design
                    self._result.append(check_design(params))
                else:
                    self._result.append(check(params))
            except Exception as exc:  # noqa: BLE001  (reported by poll)
                self._result.append(exc)
        self.thread = threading.Thread(target=work, name="nnac-design-check", daemon=True)
        self.thread.start()

    def poll(self, strict: bool, info) -> tuple[bool, str | None]:
        """``(done, why the node stops or None)``: not done while the check runs; once it
        is, its report's lines go to ``info`` (once), and the node stops when the check
        raised, or with ``strict`` on a failing design."""
        if self.failed is not None:
            return True, None
        if not self._result:
            return False, None
        report = self._result[0]
        if isinstance(report, Exception):
            return True, f"controller_node: the design check failed: {report!r}"
        self.failed = [] if report.ok else list(report.failed())
        for line in report.lines():
            info(line)
        if strict and not report.ok:
            return True, "controller_node: strict_design: the design fails " + "; ".join(report.failed())
        return True, None

    def state(self) -> str:
        """The design's state for /diagnostics."""
        if self.failed is None:
            return "being checked"
        return "fails: " + "; ".join(self.failed) if self.failed else "passes"


def resume_law(law, path: str) -> str:
    """Start ``law`` from the checkpoint file ``path``; returns the line to log.  Raises
    UsageError with the line saying why it cannot: the file cannot be read, or is not a
    checkpoint of this law (the node then exits with EXIT_PARAMS)."""
    from nnac_ros.core.checkpoint import load_checkpoint
    from nnac_ros.interface import UsageError
    try:
        load_checkpoint(law, path)
    except (OSError, UsageError) as exc:
        raise UsageError(f"controller_node: resume_from = {path!r}: {exc}") from None
    return f"resumed the law from {path} (w_norm {law.last.w_norm:.6g}, phi {law.last.phi:.6g})"


def save_law(law, path: str) -> str | None:
    """Write ``law``'s state to the checkpoint file ``path``; None, or the line saying
    why it was not written (an OSError while writing).  A path that cannot be written at
    all is the checkpoint module's ValueError, which propagates."""
    from nnac_ros.core.checkpoint import save_checkpoint
    try:
        save_checkpoint(law, path)
    except OSError as exc:
        return f"checkpoint {path!r} not written: {exc}"
    return None


#: ``activate_from``: where a re-activation starts the law (the first activation starts it
#: as configured: its initial state, or ``resume_from``)
ACTIVATE_FROM = ("deactivated", "initial", "checkpoint")
#: the ``event`` of a ``/controller/lifecycle`` record
DEACTIVATED, ACTIVATED = 0.0, 1.0


class Activation:
    """The lifecycle decisions of the controller, free of ROS.  ``timing``: the run's;
    ``build()``: a law in its initial state (``nnac_ros.core.sim.build_controller``)."""

    def __init__(self, timing: str, build):
        self.lockstep = timing == "lockstep"
        self.build = build
        self.activations = 0

    def deactivate_refusal(self) -> str | None:
        """Why a deactivation is refused (None: it is not)."""
        if self.lockstep:
            return ("controller_node: deactivate refused: in lockstep the plant waits for every u; "
                    "a controller is switched out mid-run in realtime (timing:=realtime)")
        return None

    def law_for(self, how: str, resume_from: str):
        """``(law or None, line to log)`` for this activation: None keeps the law as it is
        (the first activation, ``activate_from`` deactivated); raises UsageError when
        ``activate_from`` checkpoint has no ``resume_from`` file to start from."""
        self.activations += 1
        if self.activations == 1 or how == "deactivated":
            return None, "activated: the law goes on from its state"
        law = self.build()
        if how == "initial":
            return law, "activated: the law starts from its initial state"
        if not resume_from:
            from nnac_ros.interface import UsageError
            self.activations -= 1
            raise UsageError("controller_node: activate_from = checkpoint needs resume_from (the checkpoint "
                             "file to start from); allowed: activate_from deactivated | initial | checkpoint")
        return law, "activated: " + resume_law(law, resume_from)

    def record(self, event: float, steps: int, how: str) -> list[float]:
        """The values of a ``/controller/lifecycle`` record (``interface.LIFECYCLE_FIELDS``):
        the event, the law's steps so far (the index of the next controller record), and
        the start of the law (the index of ``activate_from`` in :data:`ACTIVATE_FROM`;
        -1: the law kept its state)."""
        kept = event == DEACTIVATED or self.activations <= 1 or how == "deactivated"
        return [float(event), float(steps), -1.0 if kept else float(ACTIVATE_FROM.index(how))]


#: ``y_interface`` joint_state: the fields of ``sensor_msgs/JointState`` the controller can read
JOINT_FIELDS = ("position", "velocity", "effort")
#: how many stamp intervals the rate check measures (its median) before it decides
RATE_WINDOW = 100
#: the largest relative difference of the measured period from td the rate check accepts
RATE_TOLERANCE = 0.1


def interface_refusal(p: dict) -> str | None:
    """Why the controller's ``y_interface``/``u_interface`` parameters cannot run (one
    line), or None: the ros2_control interfaces are realtime only, ``joint_state`` needs
    ``joint``, ``u_index`` must be below ``u_size``."""
    if (p["y_interface"] != "float64" or p["u_interface"] != "float64") and p["timing"] == "lockstep":
        return ("controller_node: y_interface joint_state and u_interface float64_multi_array are realtime only "
                "(timing:=realtime); lockstep reads /y and writes /u as Float64")
    if p["y_interface"] == "joint_state" and not p["joint"]:
        return "controller_node: y_interface joint_state needs joint (the joint's name in /joint_states)"
    if p["u_interface"] == "float64_multi_array" and p["u_index"] >= p["u_size"]:
        return (f"controller_node: u_index = {p['u_index']} is not below u_size = {p['u_size']}; "
                f"allowed: u_index 0 .. {p['u_size'] - 1}")
    return None


class StampedSteps:
    """``y_interface`` joint_state, free of ROS: the y of joint ``joint`` (found by name in
    each message, whatever the order of joints) and its step from the message's header
    stamp: step k is the sample stamped ``t0 + k td``, ``t0`` the first stamp.  The rate
    is measured on the first ``RATE_WINDOW`` intervals: a median period that is not td
    (within ``RATE_TOLERANCE``) is refused in one line.  A stamp that does not move
    forward is a bad input: the sample is not used (``n_backwards``)."""

    def __init__(self, joint: str, field: str, td: float, window: int = RATE_WINDOW):
        self.joint, self.field, self.td, self.window = joint, field, td, window
        self.t0 = self.t_last = None
        self.k_last = -1
        self.y_last = 0.0
        self.intervals: list[float] = []
        self.n_backwards = 0        # samples whose stamp did not move forward
        self.n_without_joint = 0    # messages without the joint (or its field)

    def take(self, names, values, stamp_s: float) -> list[tuple[int, float]]:
        """The steps this message gives, ``(k, y)`` in order: the steps since the last one
        with the y held, then this sample's; empty when the sample is not used.  Raises
        UsageError when the measured rate is not 1/td."""
        try:
            y = float(values[list(names).index(self.joint)])
        except (ValueError, IndexError):
            self.n_without_joint += 1
            return []
        if self.t_last is not None and stamp_s <= self.t_last:
            self.n_backwards += 1
            return []
        if self.t0 is None:
            self.t0 = stamp_s
        else:
            self._check_rate(stamp_s - self.t_last)
        self.t_last = stamp_s
        k = int(round((stamp_s - self.t0) / self.td))
        if k <= self.k_last:        # (a stamp within half a period of the last one)
            self.n_backwards += 1
            return []
        steps = [(i, self.y_last) for i in range(self.k_last + 1, k)] + [(k, y)]
        self.k_last, self.y_last = k, y
        return steps

    def _check_rate(self, dt: float) -> None:
        if len(self.intervals) >= self.window:
            return
        self.intervals.append(dt)
        if len(self.intervals) == self.window:
            period = sorted(self.intervals)[self.window // 2]
            if abs(period / self.td - 1.0) > RATE_TOLERANCE:
                from nnac_ros.interface import UsageError
                raise UsageError(f"controller_node: /joint_states comes every {period * 1e3:.3f} ms (the median of "
                                 f"{self.window} stamp intervals), not td = {self.td * 1e3:g} ms: set td to the "
                                 "controller manager's period (1 / update_rate)")


def command_fields(u_size: int) -> tuple[str, ...]:
    """The names of a command's entries in its layout label (``u0, u1, ...``): a bag reads
    the command as a record (a forward_command_controller ignores the layout)."""
    return tuple(f"u{i}" for i in range(u_size))


def command_values(u_size: int, u_index: int, fill: float):
    """``u_interface`` float64_multi_array: ``values(u)``, the command's entries: ``fill``
    everywhere but ``u_index``, which is u."""
    base = [float(fill)] * u_size

    def values(u: float) -> list[float]:
        out = list(base)
        out[u_index] = u
        return out
    return values
