"""The controller node's steppers (nnac_ros.loop.controller) without DDS: lockstep FIFO
pairing, realtime pairing by index with catch-up and the reference store, the run's end,
the watchdog's decision, the diagnostics status, the start barrier and the design check."""
import math
import random

import pytest

from nnac_ros import interface
from nnac_ros.core.scenario import Scenario
from nnac_ros.core.sim import build_controller, steps_for
from nnac_ros.loop import controller as lc
from nnac_ros.loop import diagnostics
from nnac_ros.runtime import stepstamps


class Done(Exception):
    """What the tests' ``finish`` raises (the node raises StopNode)."""


class Outputs:
    """The node's side of a stepper: the u and records sent, the warnings."""

    def __init__(self):
        self.u, self.records, self.invalid, self.lost = [], [], 0, []

    def send_u(self, u):
        self.u.append(u)

    def send_record(self, values):
        self.records.append(values)

    def warn_invalid(self):
        self.invalid += 1

    def finish(self, text):
        raise Done(text)


def _params(**over):
    p = dict(Scenario.load("robust").params()["controller_node"])
    p.update(over)
    return p


def _lockstep(K=None, stamps=None, law=None):
    o = Outputs()
    law = law or build_controller(_params())
    s = lc.lockstep(law, 3, K, o.warn_invalid, o.finish, stamps)
    return s, o, law


def _realtime(K=None, law=None, clock=None):
    o = Outputs()
    law = law or build_controller(_params())
    s = lc.Realtime(law, 3, K, o.warn_invalid, o.finish, o.lost.append, now=clock or (lambda: 0.0))
    return s, o, law


def _inputs(n, seed=1):
    rng = random.Random(seed)
    return [(rng.uniform(-1, 1), tuple(rng.uniform(-1, 1) for _ in range(3))) for _ in range(n)]


class FakeLaw:
    """A law whose u is the step's y plus the reference's first entry; ``bad``: steps on an
    invalid input."""

    def __init__(self, bad=()):
        self.calls, self.bad = [], set(bad)
        self.n_invalid = self.n_saturated = 0

    def step(self, y, ref):
        from nnac_ros.core.controller import ControlOutput
        k = len(self.calls)
        self.calls.append((y, ref))
        valid = k not in self.bad
        self.n_invalid += not valid
        return ControlOutput(y + ref[0], 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, valid=valid)


# -- lockstep -------------------------------------------------------------------------
def test_lockstep_steps_the_law_exactly_as_a_direct_loop():
    """The law's calls and so its bits: the same y and reference tuples, in order, however
    the y and the reference samples interleave."""
    ins = _inputs(200)
    s, o, _ = _lockstep()
    s.start(o.send_u, o.send_record)
    rng = random.Random(2)
    pending = []                  # reference samples still to deliver, per topic
    for y, ref in ins:
        pending.append(list(ref))
        s.on_y(y)
        while pending and rng.random() < 0.7:      # the reference sometimes comes late
            for i, v in enumerate(pending.pop(0)):
                s.refq[i].append(v)
                s.drain()
    for ref in pending:
        for i, v in enumerate(ref):
            s.refq[i].append(v)
            s.drain()
    direct = build_controller(_params())
    want = [direct.step(y, ref) for y, ref in ins]
    assert o.u == [w.u for w in want]           # bit for bit
    assert [r[:4] for r in o.records] == [[float(k), float(k), float(k), float(k + 1)] for k in range(200)]
    assert [r[4:] for r in o.records] == [list(w[1:9]) for w in want]
    assert len(o.records[0]) == len(interface.CONTROLLER_RECORD_FIELDS)
    assert s.steps == s.n_u == 200 and not s.waiting()


def test_lockstep_drops_inputs_before_it_answers_and_waits_for_the_reference():
    s, o, law = _lockstep(law=FakeLaw())
    s.on_y(1.0)
    assert s.waiting()                           # a y waits for its reference
    for i in range(3):
        s.refq[i].append(10.0)
    s.drain()
    assert law.calls == [] and not s.waiting()   # before the handshake: not this run's
    s.start(o.send_u, o.send_record)
    for i in range(3):
        s.refq[i].append(20.0 + i)
        s.drain()
    assert law.calls == [] and not s.waiting()   # the reference runs ahead: it waits in its FIFOs
    s.on_y(2.0)
    assert law.calls == [(2.0, (20.0, 21.0, 22.0))] and o.u == [22.0]


def test_lockstep_ends_after_answering_the_runs_last_step():
    s, o, law = _lockstep(K=3, law=FakeLaw(bad={1}))
    s.start(o.send_u, o.send_record)
    for i in range(3):
        for _ in range(4):
            s.refq[i].append(0.0)
    s.on_y(0.0)
    s.on_y(0.0)
    assert o.invalid == 1
    with pytest.raises(Done, match=r"^controller_node: done, the run's last step \(2\) answered; "
                                   r"3 steps, 3 u published$"):
        s.on_y(0.0)
    assert len(o.u) == len(o.records) == 3


def test_lockstep_without_a_run_length_never_ends():
    s, o, _ = _lockstep(K=None, law=FakeLaw())
    s.start(o.send_u, o.send_record)
    for _ in range(50):
        for i in range(3):
            s.refq[i].append(0.0)
        s.on_y(0.0)
    assert s.steps == 50


class FakeStamps:
    def __init__(self):
        self.marks, self.saved = [], False

    def mark(self, k, point):
        self.marks.append((k, point))

    def save(self):
        self.saved = True


def test_stamped_lockstep_stamps_every_point_and_steps_alike():
    st = FakeStamps()
    s, o, _ = _lockstep(stamps=st)
    plain, po, _ = _lockstep()
    assert isinstance(s, lc.StampedLockstep) and type(plain) is lc.Lockstep
    for x in (s, plain):
        x.start((o if x is s else po).send_u, (o if x is s else po).send_record)
    for y, ref in _inputs(5):
        for x in (s, plain):
            for i, v in enumerate(ref):
                x.refq[i].append(v)
                x.drain()
            x.on_y(y)
    assert o.u == po.u and o.records == po.records
    want = [(k, p) for k in range(5) for p in ("y_wake", "step_start", "law_done", "u_out", "record_out")]
    assert st.marks == want
    assert {p for _, p in st.marks} == set(stepstamps.CONTROLLER_POINTS)
    s.save_stamps()
    plain.save_stamps()          # (a no-op)
    assert st.saved


# -- realtime -------------------------------------------------------------------------
def _refs(s, upto, start=0, topics=(0, 1, 2)):
    for j in range(start, upto + 1):
        for i in topics:
            s.refs.put(i, j, 100.0 * j + i)


def test_realtime_answers_only_the_newest_y_of_a_wake_up():
    s, o, law = _realtime(law=FakeLaw())
    s.start(o.send_u, o.send_record)
    _refs(s, 10)
    for k in (2, 0, 1):                     # out of order within one wake-up: sorted
        s.on_y(k, float(k))
    s.after_take()
    assert [c[0] for c in law.calls] == [0.0, 1.0, 2.0]
    assert o.u == [2.0 + 200.0]             # only the newest on /u
    assert [r[:4] for r in o.records] == [[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 0.0], [2.0, 2.0, 2.0, 1.0]]
    s.on_y(1, 1.0)                          # older than the last step
    s.after_take()
    assert s.n_old == 1 and len(law.calls) == 3


def test_realtime_catches_up_lost_y_with_y_held():
    s, o, law = _realtime(law=FakeLaw())
    s.start(o.send_u, o.send_record)
    _refs(s, 20)
    s.on_y(0, 5.0)
    s.after_take()
    s.on_y(4, 9.0)                          # y_1 .. y_3 lost
    s.after_take()
    assert [c[0] for c in law.calls] == [5.0, 5.0, 5.0, 5.0, 9.0]
    assert [r[:4] for r in o.records[1:]] == [[1.0, 0.0, 1.0, 0.0], [2.0, 0.0, 2.0, 0.0], [3.0, 0.0, 3.0, 0.0],
                                              [4.0, 4.0, 4.0, 2.0]]
    assert s.n_caught_up == 3 and s.n_u == 2 and s.k_last == 4


def test_realtime_catch_up_is_bounded_and_says_so():
    s, o, law = _realtime(law=FakeLaw())
    s.start(o.send_u, o.send_record)
    far = lc.CATCHUP_MAX + 10
    _refs(s, far)
    s.on_y(0, 1.0)
    s.after_take()
    s.on_y(far, 2.0)
    s.after_take()
    lost = far - 1
    assert s.n_caught_up == lc.CATCHUP_MAX and s.n_skipped == lost - lc.CATCHUP_MAX
    assert o.lost == [f"{lost} y lost (steps 1 .. {far - 1}): the law catches up the last {lc.CATCHUP_MAX} "
                      "with y held and skips the rest"]
    assert o.records[1][0] == float(far - lc.CATCHUP_MAX)


def test_realtime_holds_an_earlier_reference_sample_and_skips_a_y_without_one():
    s, o, law = _realtime(law=FakeLaw())
    s.start(o.send_u, o.send_record)
    s.on_y(0, 1.0)
    s.after_take()                          # no reference yet: not answered
    assert s.n_skipped == 1 and law.calls == []
    _refs(s, 3)
    _refs(s, 4, start=4, topics=(0, 1))     # sample 4 incomplete
    s.on_y(1, 1.0)
    s.after_take()
    s.on_y(4, 2.0)                          # r_4 missing: r_3 used; step 2, 3 caught up
    s.after_take()
    assert o.records[-1][:4] == [4.0, 4.0, 3.0, 2.0]
    assert law.calls[-1] == (2.0, (300.0, 301.0, 302.0))
    assert s.n_ref_held == 1


def test_realtime_before_the_handshake_takes_nothing_and_notes_the_y():
    t = [5.0]
    s, o, law = _realtime(law=FakeLaw(), clock=lambda: t[0])
    _refs(s, 5)
    s.on_y(0, 1.0)
    s.after_take()
    assert law.calls == [] and s.last_y_wall == 5.0 and s.k_last is None
    s.after_take()                          # nothing taken: nothing changes
    assert s.last_y_wall == 5.0


def test_realtime_ends_on_the_answered_last_step_only():
    s, o, law = _realtime(K=5, law=FakeLaw())
    s.start(o.send_u, o.send_record)
    _refs(s, 10)
    s.on_y(3, 0.0)
    s.after_take()
    s.on_y(4, 0.0)
    s.on_y(5, 0.0)      # step 4, the last, is stepped but not answered (5 is newer): the run goes on
    with pytest.raises(Done, match=r"^controller_node: done, the run's last step \(5\) answered; "
                                   r"3 steps, 2 u published$"):
        s.after_take()
    assert o.u == [0.0 + 300.0, 0.0 + 500.0] and len(o.records) == 3


def test_realtime_watchdog_says_silence_once_and_return_once():
    t = [0.0]
    s, o, _ = _realtime(K=100, law=FakeLaw(), clock=lambda: t[0])
    assert s.watchdog(0.5) is None           # no y yet
    s.on_y(0, 1.0)
    s.after_take()
    t[0] = 0.4
    assert s.watchdog(0.5) is None
    t[0] = 0.75
    assert s.watchdog(0.5) == (True, "no y for 0.750 s (> y_timeout = 0.5 s): no u until y returns")
    assert s.timed_out and s.watchdog(0.5) is None
    s.on_y(1, 1.0)
    s.after_take()
    assert s.watchdog(0.5) == (False, "y is back") and not s.timed_out
    s.steps = 100                            # the run has had all its steps: over, not silent
    t[0] = 10.0
    assert s.watchdog(0.5) is None


def test_reference_store_by_index_in_a_ring():
    st = lc.ReferenceStore(2, size=8)
    st.put(0, 3, 1.0)
    assert st.newest == -1 and not st.complete(3) and st.sample(3) is None
    st.put(1, 3, 2.0)
    assert st.newest == 3 and st.sample(3) == ((1.0, 2.0), 3)
    assert st.sample(6) == ((1.0, 2.0), 3)            # the newest before it
    st.put(0, 11, 5.0)                                # slot of 3 reused, incomplete
    st.put(1, 11, 6.0)
    assert st.sample(3) is None and st.sample(11) == ((5.0, 6.0), 11)
    far = lc.ReferenceStore(1)
    far.put(0, 0, 1.0)
    assert far.sample(lc.REF_HOLD_MAX) == ((1.0,), 0) and far.sample(lc.REF_HOLD_MAX + 1) is None


# -- reports ----------------------------------------------------------------------------
class FakeDesign:
    def __init__(self, failed):
        self.failed = failed

    def state(self):
        return lc.DesignCheck.state(self)


class FakePairing:
    def __init__(self, foreign=None):
        self.foreign, self.refreshed = foreign or {}, 0

    def refresh(self):
        self.refreshed += 1


def test_status_keys_levels_and_messages():
    deltas = diagnostics.Deltas()
    s, o, law = _realtime(law=FakeLaw(bad={0}))
    kv_before = s.status(deltas.since, FakeDesign(None), None, 0.5)
    assert kv_before[:2] == (diagnostics.OK, "waiting for publishers on /y and the reference")
    assert list(kv_before[2]) == ["steps", "u_published", "invalid_inputs", "saturated", "y_timeout", "design",
                                  "caught_up", "ref_held", "skipped", "old_y"]
    assert kv_before[2]["design"] == "being checked"
    s.start(o.send_u, o.send_record)
    _refs(s, 5)
    s.on_y(0, 1.0)
    s.after_take()
    s.on_y(3, 1.0)
    s.after_take()
    pairing = FakePairing({(1, 2, 3): "/intruder"})
    level, msg, kv = s.status(deltas.since, FakeDesign(["(30)"]), pairing, 0.5)
    assert level == diagnostics.ERROR and pairing.refreshed == 1
    assert msg.startswith("foreign publisher on /y: '/intruder'") and kv["foreign_y"] == "/intruder"
    assert kv["design"] == "fails: (30)" and kv["caught_up"] == 2
    deltas.commit()
    level, msg, kv = s.status(deltas.since, FakeDesign(["(30)"]), FakePairing(), 0.5)
    assert (level, msg) == (diagnostics.WARN, "design fails the paper's conditions: (30)")
    deltas.commit()
    level, msg, _ = s.status(deltas.since, FakeDesign([]), FakePairing(), 0.5)
    assert (level, msg) == (diagnostics.OK, "0 steps in the last period")
    s.timed_out = True
    assert s.status(deltas.since, FakeDesign([]), FakePairing(), 0.5)[:2] == (
        diagnostics.STALE, "no y for more than y_timeout = 0.5 s")


def test_status_warns_of_invalid_inputs_and_lockstep_has_no_realtime_keys():
    deltas = diagnostics.Deltas()
    s, o, law = _lockstep(law=FakeLaw(bad={0}))
    s.start(o.send_u, o.send_record)
    for i in range(3):
        s.refq[i].append(0.0)
    s.on_y(0.0)
    level, msg, kv = s.status(deltas.since, FakeDesign([]), FakePairing(), 0.5)
    assert (level, msg) == (diagnostics.WARN, "1 invalid inputs in the last period: u held, adaptation frozen")
    assert "caught_up" not in kv and kv["design"] == "passes" and kv["y_timeout"] is False


def test_summary_lines():
    s, _, _ = _lockstep(law=FakeLaw())
    assert s.summary() == "0 steps, 0 u published, 0 invalid inputs, 0 saturated"
    r, _, _ = _realtime(law=FakeLaw())
    assert r.summary() == ("0 steps, 0 u published, 0 invalid inputs, 0 saturated, 0 caught up for lost y, "
                           "0 with an earlier reference sample, 0 not answered")


# -- start-up ----------------------------------------------------------------------------
def test_start_wait_says_once_what_it_waits_for():
    t, said = [0.0], []
    w = lc.StartWait(False, said.append, said.append, now=lambda: t[0])
    assert not w.inputs_published(["/y"]) and said == []
    t[0] = interface.WAIT_REPORT_S + 0.1
    assert not w.inputs_published(["/y", "/yd"])
    assert not w.inputs_published(["/y"])
    assert said == ["waiting for a publisher on /y, /yd (the plant's y and the reference) before answering"]
    assert w.inputs_published([])
    assert w.recorder_go_ahead(lambda: False)      # without recording


def test_start_wait_recorder_go_ahead():
    t, warned = [0.0], []
    w = lc.StartWait(True, None, warned.append, now=lambda: t[0])
    assert not w.recorder_go_ahead(lambda: False)
    w.recorder_said("plant_node")
    assert not w.recorder_go_ahead(lambda: False)
    w.recorder_said(interface.RECORDER_NODE)
    assert w.recorder_go_ahead(lambda: False) and warned == []
    w2 = lc.StartWait(True, None, warned.append, now=lambda: t[0])
    assert w2.recorder_go_ahead(lambda: True)      # its readers on the inputs are in the graph
    w3 = lc.StartWait(True, None, warned.append, now=lambda: t[0])
    t[0] = lc.RECORDER_WAIT_S
    assert w3.recorder_go_ahead(lambda: False) and w3.recorder_go_ahead(lambda: False)
    assert warned == [f"no {interface.RECORDER_NODE} said ready on {interface.READY} within 5 s "
                      "(recording = true): answering anyway"]


class FakeReport:
    def __init__(self, ok):
        self.ok = ok

    def failed(self):
        return [] if self.ok else ["(30)", "(31)"]

    def lines(self):
        return ["design: line 1", "design: line 2"]


def _design(check, strict=False):
    d = lc.DesignCheck({"a": 1}, check=check)
    d.thread.join(10)
    assert not d.thread.is_alive()
    logged = []
    return d, d.poll(strict, logged.append), logged


def test_design_check_passes_fails_and_stops_with_strict_design():
    d, got, logged = _design(lambda p: FakeReport(True))
    assert got == (True, None) and logged == ["design: line 1", "design: line 2"] and d.state() == "passes"
    assert d.poll(False, logged.append) == (True, None) and len(logged) == 2      # logged once
    d, got, _ = _design(lambda p: FakeReport(False))
    assert got == (True, None) and d.failed == ["(30)", "(31)"] and d.state() == "fails: (30); (31)"
    d, got, _ = _design(lambda p: FakeReport(False), strict=True)
    assert got == (True, "controller_node: strict_design: the design fails (30); (31)")

    def broken(p):
        raise RuntimeError("no scipy")
    d, got, logged = _design(broken)
    assert got == (True, "controller_node: the design check failed: RuntimeError('no scipy')")
    assert logged == [] and d.state() == "being checked"


def test_design_check_not_done_while_it_runs():
    import threading
    gate = threading.Event()
    d = lc.DesignCheck({}, check=lambda p: (gate.wait(10), FakeReport(True))[1])
    assert d.poll(False, print) == (False, None) and d.state() == "being checked"
    gate.set()
    d.thread.join(10)
    assert d.poll(False, lambda line: None) == (True, None)


def test_resume_and_save_law(tmp_path, monkeypatch):
    law = build_controller(_params())
    for y, ref in _inputs(20):
        law.step(y, ref)
    path = str(tmp_path / "law.npz")
    assert lc.save_law(law, path) is None
    again = build_controller(_params())
    line = lc.resume_law(again, path)
    assert line.startswith(f"resumed the law from {path} (w_norm ")
    assert again.last == law.last
    with pytest.raises(ValueError, match=r"^controller_node: resume_from = '/nonexistent/x.npz': "):
        lc.resume_law(again, "/nonexistent/x.npz")
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="cannot write"):      # (the checkpoint module's one-line error)
        lc.save_law(law, str(tmp_path / "file" / "x.npz"))

    def disk_full(ctrl, path):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr("nnac_ros.core.checkpoint.save_checkpoint", disk_full)
    assert lc.save_law(law, path) == f"checkpoint {path!r} not written: [Errno 28] No space left on device"


# -- the run length ----------------------------------------------------------------------
def test_steps_for_is_round_of_duration_over_td_everywhere():
    """The nodes' K: ``steps_for`` (``int(round(duration / td))``) and the former
    ``round(duration / td)`` agree: round of a float already is an int, rounded half to
    even alike.  Checked at ties and across the parameter ranges (td 1e-5 .. 1 s, duration
    0 .. 1e7 s)."""
    rng = random.Random(3)
    cases = [(0.003, 0.002), (0.001, 0.002), (0.005, 0.002), (20.0, 0.002), (1e7, 1e-5), (1e-5, 1.0)]
    cases += [(rng.uniform(0, 1e7), 10 ** rng.uniform(-5, 0)) for _ in range(20000)]
    cases += [(k * td / 2, td) for td in (1e-5, 0.002, 0.3, 1.0) for k in range(0, 200)]
    for duration, td in cases:
        assert steps_for(duration, td) == round(duration / td)
        assert type(steps_for(duration, td)) is int and type(round(duration / td)) is int
    assert not math.isnan(steps_for(1e7, 1e-5))
