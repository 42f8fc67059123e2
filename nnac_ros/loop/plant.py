"""The plant node's loop without ROS: the lockstep step, the realtime tick, the summary.

:class:`LockstepPlant`: the plant is the clock.  :meth:`~LockstepPlant.emit` publishes
y_k (and ``/clock`` at every ``clock_every``-th step and the last); the u that answers it
(:meth:`~LockstepPlant.on_u`) is checked, integrated, and y_(k+1) goes out before the
record of step k (off the critical path: the controller is already computing u_(k+1)).

:class:`RealtimePlant`: at each tick of a Td timer (:meth:`~RealtimePlant.tick`) the latest
u is matched with the y it answers (the controller's record, else an estimate), handed to
the :class:`~nnac_ros.core.timing.InputPolicy` (hold, zero, stop) and integrated; its age
and the tick's timing go to :class:`~nnac_ros.core.timing.TimingStats`.  The loop's
readers are best effort (:data:`nnac_ros.interface.LOOP_RT_QOS`): a u lost on the wire is
never waited for, the next one is applied.  Each u is matched to the y it answers by the
controller's record (``y_step`` of the record whose ``u_seq`` is the u's publication
sequence number), so the u applied has an exact age of ``k - j`` periods (0 = fresh);
with a controller that publishes no record, j is estimated as the newest y published when
the u arrived.  Once the age reaches ``u_timeout_periods`` the u counts as lost and
``u_timeout_action`` applies: hold the last u, apply 0, or stop the run (exit status 4);
with hold or zero a u ``u_stop_periods`` old stops the run too.  A fresh u that comes back
is applied at once.  Every step is on record: ``/plant/record`` carries the u integrated
over step k and its age, so ``nnac analyze --replay`` re-runs the plant offline on exactly
what it integrated; the timing (fresh share, stale runs, ages, sampling error, period,
y -> u latency) is in the SUMMARY and on ``/plant/timing``.

Both keep the run's counters, end it (:meth:`PlantStepper.check_end`: diverged, or the
run's K steps done), build its ``/diagnostics`` status and its SUMMARY fields.  They take
plain values and callables (:class:`PlantIO`), never rclpy objects: a message is anything
with a ``data`` attribute.  The choices that do not change during a run (timing mode, step
stamps on or off) are made once, at construction, so the step itself has no branch on them.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

from nnac_ros.core.metrics import last5_scope
from nnac_ros.core.timing import TimingStats, group_ages
from nnac_ros.interface import EXIT_DIVERGED, EXIT_NO_INPUT, EXIT_OK, U

from . import diagnostics
from .pairing import describe

RING = 4096            # y publish times kept for the latency of late answers (8 s at 2 ms)
U_INDEX_RING = 4096    # u sequence number -> the y step it answers (from the controller's record)
RECORD_WAIT_S = 0.0003     # at a tick, how long to wait for the record of the latest u
#: what the input policy does once no fresh u came for u_timeout_periods
LOST_U_ACTIONS = {"hold": "holding the last u", "zero": "applying the safe input u = 0", "stop": "stopping the run"}
LOST_U_NOW = {**LOST_U_ACTIONS, "stop": "stopping"}
#: the realtime figures of the last /plant/timing in the /diagnostics key/values
TIMING_KEYS = ("fresh_pct", "stale", "longest_stale_run", "safe", "sampling_error_p99_ms",
               "sampling_error_max_ms", "period_p99_ms", "latency_median_ms", "latency_p99_ms", "latency_max_ms")


class NoStamps:
    """The step stamps when they are off (:mod:`nnac_ros.runtime.stepstamps`): nothing is kept."""

    __slots__ = ()

    def mark(self, k: int, point: str) -> None:
        pass

    def save(self) -> None:
        pass


NO_STAMPS = NoStamps()


@dataclass
class PlantIO:
    """What the stepper does through the node: publish y, ``/clock`` of step k (lockstep),
    the record of a step (x_k, Delta_k, the u integrated, its age); say the simulated time
    of step k to the launcher (``progress``); end the run (``end(code, reason)``: it
    raises); log (``info``/``warning``/``error``), the invalid-u warning throttled."""

    publish_y: Callable[[float], None]
    publish_record: Callable[[tuple, float, float, int], None]
    end: Callable[[int, str], None]
    progress: Callable[[int], None]
    log: object
    warn_invalid: Callable[[str], None]
    publish_clock: Callable[[int], None] = lambda k: None


def extra_u_text(extra: int, late: int, guessed: int, topic: str, publishers: int, lockstep: bool) -> str:
    """What the ``extra`` u that answered no new y in the last period were: the
    ``publishers`` the graph shows on ``topic`` when there are several, else what was
    measured (lockstep: u with no y waiting for one; realtime: ``late`` answers to an older
    y than the u held, repeated answers to one y, as a burst after a stall gives, and the
    ``guessed`` ages of u whose record came too late, which can make the next answer look
    old)."""
    what = f"{extra} u that answer no new y in the last period"
    on = f"{publishers} publisher{'' if publishers == 1 else 's'} on {topic}"
    if publishers > 1:
        return f"{what}; {on}"
    if lockstep:
        return f"{what}: each came with no y waiting for its answer (a repeated answer); {on}"
    parts = [f"{late} late (an answer to an older y than the u held)"] if late else []
    if extra - late:
        parts.append(f"{extra - late} repeated (another answer to the y already answered, as in a burst)")
    if guessed:
        parts.append(f"{guessed} ages estimated (the u's record came late)")
    return f"{what}: {', '.join(parts)}; {on}"


class PlantStepper:
    """What both timing modes share: the plant ``sim`` (a :class:`~nnac_ros.core.plant.PlantSim`),
    ``c`` of Delta, the run's length ``steps`` (None: unbounded), the invalid-u bound, the
    run's own metrics (None when a recorder has them) and the counters; the guard of ``/u``
    (:meth:`guard_with`: the guard's pairing needs the subscription whose callback is this
    stepper's ``on_u``)."""

    lockstep = False

    def __init__(self, sim, *, c: float, steps: int | None, u_bound: float, divergence_bound: float,
                 io: PlantIO, metrics=None):
        self.sim, self.c, self.K, self.td = sim, c, steps, sim.td
        self.u_bound, self.divergence_bound = u_bound, divergence_bound
        self.io, self.metrics = io, metrics
        self.guard = self.pairing = None
        self._pub_y, self._pub_record, self._progress = io.publish_y, io.publish_record, io.progress
        self.progress_every = max(1, int(round(1.0 / self.td)))
        self.n_invalid_u = 0
        self.n_extra_u = 0          # u that answer no new y: lockstep, none waited for; realtime, not newer
        self.n_extra_late = 0       # of these (realtime), answers to an older y than the u held

    def guard_with(self, guard) -> None:
        """The :class:`~nnac_ros.loop.guard.ForeignGuard` of /u, looked at before a u is used."""
        self.guard, self.pairing = guard, guard.pairing

    def invalid(self, u: float) -> float:
        """A non-finite u or one beyond ``u_bound``: count it, say so (throttled), apply 0."""
        self.n_invalid_u += 1
        self.io.warn_invalid(f"invalid u = {u!r} (non-finite or |u| > u_bound = {self.u_bound}):"
                             f" applying the safe input u = 0; {self.n_invalid_u} invalid so far")
        return 0.0

    def going(self) -> bool:
        """The run goes on after this step: not diverged and not at its last step."""
        return not self.sim.diverged and (self.K is None or self.sim.k < self.K)

    def check_end(self) -> None:
        """End the run when the plant diverged (exit status 3) or its K steps are done."""
        sim = self.sim
        if sim.diverged:
            self.io.end(EXIT_DIVERGED, f"plant_node: diverged at t = {sim.t:.3f} s "
                        f"(state {tuple(round(v, 4) for v in sim.x)} non-finite or beyond "
                        f"divergence_bound = {self.divergence_bound})")
        elif self.K is not None and sim.k >= self.K:
            self.io.end(EXIT_OK, "")

    def timing_summary(self) -> dict | None:
        """The realtime timing figures now (None in lockstep)."""
        return None

    def status(self, since: Callable[[str, float], float], extra_text: Callable[[int, int, int], str]):
        """(level, message, key/values) of ``/diagnostics`` once stepping: ERROR diverged,
        a foreign publisher on /u; WARN invalid or extra u; ``since(name, value)`` is how
        much a counter grew since the last status."""
        k = self.sim.k
        kv = self.status_values()
        r = diagnostics.Report(f"stepping: {int(since('steps', k))} steps in the last period")
        if self.sim.diverged:
            r.add(diagnostics.ERROR, f"diverged at t = {self.sim.t:.3f} s")
        bad = since("invalid_u", self.n_invalid_u)
        if bad:
            r.add(diagnostics.WARN, f"{int(bad)} invalid u in the last period: safe input applied")
        extra = since("extra_u", self.n_extra_u)
        late = since("extra_late", self.n_extra_late)
        guessed = self.guessed_since(since)
        if extra:
            r.add(diagnostics.WARN, extra_text(int(extra), int(late), int(guessed)))
        p = self.pairing
        p.refresh()
        if p.foreign:
            r.add(diagnostics.ERROR, f"foreign publisher on {U}: {describe(p.foreign)}")
            kv["foreign_u"] = ", ".join(sorted(set(p.foreign.values())))
        self.timing_status(r, kv, since)
        return (*r.result(), kv)

    def waiting_status(self, waiting: list[str]):
        """The status before step 0: OK, waiting for the nodes ``waiting`` (or the matches)."""
        what = ", ".join(waiting) if waiting else "matches"
        return diagnostics.OK, "waiting for " + what + " before step 0", self.status_values()

    def status_values(self) -> dict:
        """The key/values every status has."""
        k = self.sim.k
        return {"steps": k, "t": round(k * self.td, 6), "timing": "lockstep" if self.lockstep else "realtime",
                "invalid_u": self.n_invalid_u, "extra_u": self.n_extra_u}

    def guessed_since(self, since) -> float:
        return 0

    def timing_status(self, r, kv: dict, since) -> None:
        """The realtime part of the status (nothing in lockstep)."""

    def summary(self, wall: float) -> dict:
        """The SUMMARY line's fields after ``wall`` seconds of stepping."""
        k = self.sim.k
        fields = {"steps": k, "t": round(k * self.td, 6), "wall": wall, "steps_per_s": k / wall if wall else 0.0,
                  "invalid_u": self.n_invalid_u, "extra_u": self.n_extra_u, "foreign_u": self.pairing.ever_foreign}
        self.timing_fields(fields)
        if self.metrics is not None:
            m = self.metrics.result()
            if m:
                fields.update(m, last5_scope=last5_scope(m))
        return fields

    def timing_fields(self, fields: dict) -> None:
        """The realtime fields of the SUMMARY (none in lockstep)."""


class LockstepPlant(PlantStepper):
    """Simulated time: step k publishes y_k and waits for the u that answers it.
    ``stamps``: where a step's time goes (``NNAC_STEP_STAMPS``), :data:`NO_STAMPS` when off."""

    lockstep = True

    def __init__(self, sim, *, clock_every: int, stamps=NO_STAMPS, **kw):
        super().__init__(sim, **kw)
        self.clock_every = clock_every
        self.k_last = self.K - 1 if self.K is not None else -1     # /clock of the last step: the reference ends on it
        self.stamps = stamps
        self._pub_clock = self.io.publish_clock
        self.awaiting_u = False

    def emit(self) -> None:
        """Publish step k: y_k, then /clock (every ``clock_every``-th step and the last): y
        is on the loop's critical path, the clock is not (the reference runs
        2 clock_every + 2 samples ahead of it, the recorder stamps the loop's streams by
        their sequence numbers)."""
        k = self.sim.k
        y = self.sim.output()
        self._pub_y(y)
        self.stamps.mark(k, "y_out")
        if self.metrics is not None:
            self.metrics.output(k, y)
        if k % self.clock_every == 0 or k == self.k_last:
            self._pub_clock(k)
        self.stamps.mark(k, "clock_out")      # (every step: the /clock segment is its cost per step)
        self.awaiting_u = True
        if k and k % self.progress_every == 0:
            self._progress(k)

    def on_u(self, msg) -> None:
        """u_k answers y_k: integrate, emit y_(k+1), publish the record of step k, check the end."""
        sim, st = self.sim, self.stamps
        k = sim.k
        st.mark(k, "u_wake")
        p = self.pairing
        if p.changed() or not p.is_paired:
            self.guard.watch()        # (before this u is used: it may be the foreign one's)
        u = msg.data
        if not (math.isfinite(u) and abs(u) <= self.u_bound):
            u = self.invalid(u)
        if not self.awaiting_u:
            self.n_extra_u += 1      # a u with no y outstanding: not this loop's
            return
        self.awaiting_u = False
        x, delta = sim.x, sim.modelling_error(u, self.c)
        sim.step(u)
        if self.metrics is not None:
            self.metrics.applied(k, u)
        st.mark(k, "integrated")
        if self.going():
            self.emit()
        self._pub_record(x, delta, u, 0)
        st.mark(k, "record_out")
        self.check_end()


class RealtimePlant(PlantStepper):
    """Wall-clock time: a Td timer (``timer``, set by the node: its ``scheduled`` is the
    grid instant of the tick being run) steps the plant with the latest u under the input
    policy ``hold``.  ``take_records()`` takes the controller's records waiting now (they
    say which y each u answers)."""

    def __init__(self, sim, *, hold, take_records: Callable[[], object], **kw):
        super().__init__(sim, **kw)
        self.hold = hold
        self.timing = TimingStats(self.td)
        self.take_records = take_records
        self.timer = None
        self.in_timeout = False
        self.last_timing: dict = {}          # the figures of the last /plant/timing
        self._t_pub = [0.0] * RING           # publish time of y_k, at k % RING (latency)
        self._u_index = [(-1, -1)] * U_INDEX_RING     # (u_seq, y_step) at u_seq % ring
        self._crec_cols = None
        self._u_latest = None        # (u, seq, newest y index when it arrived, arrival time) not yet matched
        self._u_seq_last = 0
        self.n_controller_restarts = 0
        self.n_age_estimated = 0     # u applied without their record (age estimated)

    def emit(self) -> None:
        """Publish y_k (step 0; the ticks publish the later ones)."""
        k = self.sim.k
        y = self.sim.output()
        self._pub_y(y)
        if self.metrics is not None:
            self.metrics.output(k, y)
        self._t_pub[k % RING] = time.monotonic()
        if k and k % self.progress_every == 0:
            self._progress(k)

    def on_record(self, msg) -> None:
        """The controller's record (``msg.layout.dim[0].label`` names its columns): which y
        step the u of sequence ``u_seq`` answers."""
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

    def on_u(self, msg, seq: int) -> None:
        """A u of publication sequence number ``seq``: kept as the latest, matched at the tick."""
        p = self.pairing
        if p.changed() or not p.is_paired:
            self.guard.watch()        # (before this u is used: it may be the foreign one's)
        if seq <= self._u_seq_last and not p.foreign:     # the u stream restarted: a new controller
            self.n_controller_restarts += 1
            self.io.log.warning(f"the u stream restarted (sequence {seq} after {self._u_seq_last}): "
                                "a new controller")
            self._u_index = [(-1, -1)] * U_INDEX_RING
        self._u_seq_last = seq
        u = msg.data
        if not (math.isfinite(u) and abs(u) <= self.u_bound):
            u = self.invalid(u)
        self._u_latest = (u, seq, self.sim.k, time.monotonic())

    def match_u(self) -> None:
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
                self.take_records()
                s_, j = self._u_index[seq % U_INDEX_RING]
        if s_ != seq:
            j = k_at                        # no record of it: the newest y published when it arrived
            self.n_age_estimated += 1
        self._u_latest = None
        if self.hold.receive(u, j):
            if self.sim.k - j < RING and j >= 0:
                self.timing.latency.add(t_arr - self._t_pub[j % RING])
        else:
            self.n_extra_u += 1             # not newer than the u held:
            if j < self.hold.j:
                self.n_extra_late += 1      # late, it answers an older y (else another u for the same y)

    def tick(self) -> None:
        """End of step k: apply the latest u (its age, the policy), integrate, emit y_(k+1)."""
        sim = self.sim
        k = sim.k
        now = time.monotonic()
        self.match_u()
        u, age, replaced, stop = self.hold.apply(k)
        # sampling instant of y_(k+1): its error from the grid instant it was due at
        self.timing.step(now - self.timer.scheduled, now, age, replaced)
        if (age >= self.hold.timeout) != self.in_timeout:
            self._timeout_changed(k, age)
        if stop:
            self._stop_no_input(k, age)
        delta = sim.modelling_error(u, self.c)
        x = sim.x
        sim.step(u)
        going = self.going()
        if going:                       # y_(k+1) first: it is on the loop's critical path
            y = sim.output()
            self._pub_y(y)
            self._t_pub[(k + 1) % RING] = time.monotonic()
            if self.metrics is not None:
                self.metrics.output(k + 1, y)
        if self.metrics is not None:
            self.metrics.applied(k, u)
        self._pub_record(x, delta, u, age)
        if not going:
            self.check_end()
        if (k + 1) % self.progress_every == 0:
            self._progress(k + 1)

    def _timeout_changed(self, k: int, age: int) -> None:
        self.in_timeout = lost = not self.in_timeout
        if lost:
            self.io.log.error(f"no fresh u for {age} periods (u_timeout_periods = {self.hold.timeout}): "
                              f"{LOST_U_ACTIONS[self.hold.action]}")
        else:
            self.io.log.info(f"fresh u is back at step {k}")

    def _stop_no_input(self, k: int, age: int) -> None:
        h = self.hold
        limit = (f"u_timeout_periods = {h.timeout}, u_timeout_action = stop" if h.action == "stop"
                 else f"u_stop_periods = {h.stop_periods}")
        self.io.end(EXIT_NO_INPUT, f"plant_node: stopped at t = {k * self.td:.3f} s (step {k}): no fresh u for "
                    f"{age} periods ({limit}); state {tuple(round(v, 4) for v in self.sim.x)}, on record up to "
                    f"step {k - 1}")

    def timing_summary(self) -> dict:
        self.last_timing = st = self.timing.summary()
        return st

    def guessed_since(self, since) -> float:
        return since("age_estimated", self.n_age_estimated)

    def timing_status(self, r, kv: dict, since) -> None:
        """WARN or ERROR: no fresh u (the policy), safe input, stale u in the last period, a
        restarted u stream; the figures of the last /plant/timing."""
        t = self.timing
        n = since("timing_steps", t.steps)
        stale = n - since("fresh", int(t.ages[0]))
        safe = since("safe", t.n_safe)
        if self.in_timeout:
            r.add(diagnostics.ERROR, f"no fresh u for {self.hold.timeout}+ periods: {LOST_U_NOW[self.hold.action]}")
        elif safe:
            r.add(diagnostics.WARN, f"safe input u = 0 applied in {int(safe)} steps of the last period")
        if n and stale > diagnostics.STALE_ERROR_SHARE * n:
            r.add(diagnostics.ERROR, f"stale u in {100.0 * stale / n:.1f} % of the last period's steps: "
                  "the link to the controller does not carry the loop")
        elif n and stale > diagnostics.STALE_WARN_SHARE * n:
            r.add(diagnostics.WARN, f"stale u in {100.0 * stale / n:.1f} % of the last period's steps")
        if since("controller_restarts", self.n_controller_restarts):
            r.add(diagnostics.WARN, "the u stream restarted in the last period (a new controller)")
        st = self.last_timing
        kv.update({key: st[key] for key in TIMING_KEYS if key in st})
        kv["in_timeout"] = self.in_timeout

    def timing_fields(self, fields: dict) -> None:
        st = self.timing.summary()
        fields.update({a: b for a, b in st.items() if a not in ("steps", "age_histogram")})
        fields["ages"] = group_ages(st["age_histogram"])
        fields["controller_restarts"] = self.n_controller_restarts
        fields["ages_estimated"] = self.n_age_estimated
