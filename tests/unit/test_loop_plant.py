"""The plant's steppers (nnac_ros.loop.plant) without DDS: the lockstep step, the realtime
tick, the input policy, the run's end, the diagnostics and the summary."""
import math
import time
from types import SimpleNamespace

import pytest

from nnac_ros.core.metrics import RunningMetrics
from nnac_ros.core.plant import PlantSim
from nnac_ros.core.plugins import make_plant
from nnac_ros.core.timing import InputPolicy
from nnac_ros.interface import EXIT_DIVERGED, EXIT_NO_INPUT, EXIT_OK
from nnac_ros.loop import diagnostics as D
from nnac_ros.loop.plant import NO_STAMPS, LockstepPlant, PlantIO, RealtimePlant, extra_u_text

TD = 0.002
X0 = (0.1, 0.0)


class Ended(Exception):
    def __init__(self, code, reason):
        super().__init__(reason)
        self.code, self.reason = code, reason


class Node:
    """What the node does for the stepper, recorded."""

    def __init__(self):
        self.y, self.records, self.clock, self.progress, self.invalid, self.lines = [], [], [], [], [], []
        self.io = PlantIO(publish_y=self.y.append, publish_record=lambda *r: self.records.append(r),
                          end=self._end, progress=self.progress.append, log=self, warn_invalid=self.invalid.append,
                          publish_clock=self.clock.append)

    def _end(self, code, reason):
        raise Ended(code, reason)

    def info(self, text):
        self.lines.append(("info", text))

    def warning(self, text):
        self.lines.append(("warning", text))

    def error(self, text):
        self.lines.append(("error", text))


class Pairing:
    """A pairing whose graph never changes (one paired controller), or that says it changed."""

    topic = "/u"

    def __init__(self):
        self.is_paired, self.foreign, self.ever_foreign, self.looks = True, {}, [], 0
        self.says_changed = False

    def changed(self):
        return self.says_changed

    def refresh(self):
        pass


class Guard:
    def __init__(self):
        self.pairing = Pairing()
        self.watched = 0

    def watch(self):
        self.watched += 1


class Msg:
    def __init__(self, data):
        self.data = data


def sim(bound=1000.0):
    return PlantSim(make_plant("paper", None, list(X0), {}), td=TD, substeps=4, bound=bound, x0=list(X0))


def lockstep(steps=5, clock_every=2, stamps=NO_STAMPS, bound=1000.0, metrics=None):
    node = Node()
    p = LockstepPlant(sim(bound), clock_every=clock_every, stamps=stamps, c=2.0, steps=steps, u_bound=10.0,
                      divergence_bound=bound, io=node.io, metrics=metrics)
    p.guard_with(Guard())
    return p, node


def test_lockstep_reproduces_the_plant_step_by_step():
    p, node = lockstep(steps=5)
    ref = sim()
    us = [0.5, -0.25, 1.0, 0.0, 2.0]
    p.emit()
    with pytest.raises(Ended) as e:
        for u in us:
            p.on_u(Msg(u))
    assert e.value.code == EXIT_OK and e.value.reason == ""
    ys, records = [], []
    for u in us:
        ys.append(ref.output())
        records.append((ref.x, ref.modelling_error(u, 2.0), u, 0))
        ref.step(u)
    assert node.y == ys                      # y_0 .. y_4: no y after the last step
    assert node.records == records           # bit for bit
    assert p.sim.x == ref.x and p.sim.k == 5
    assert node.clock == [0, 2, 4]           # every clock_every-th step and the last (k = 4)


def test_a_u_with_no_y_waiting_is_not_integrated():
    p, node = lockstep()
    p.emit()
    p.on_u(Msg(0.5))
    p.awaiting_u = False                     # (as if y_1 had not gone out)
    p.on_u(Msg(0.7))
    assert p.n_extra_u == 1 and p.sim.k == 1 and len(node.records) == 1


def test_an_invalid_u_is_replaced_by_zero_and_reported():
    p, node = lockstep()
    p.emit()
    p.on_u(Msg(math.nan))
    p.on_u(Msg(11.0))                        # |u| > u_bound
    assert [r[2] for r in node.records] == [0.0, 0.0] and p.n_invalid_u == 2
    assert node.invalid[0] == ("invalid u = nan (non-finite or |u| > u_bound = 10.0): applying the safe input "
                               "u = 0; 1 invalid so far")
    p.u_bound = 20.0                         # a run-time parameter change
    p.on_u(Msg(11.0))
    assert node.records[-1][2] == 11.0


def test_the_guard_is_looked_at_before_the_u_is_used():
    p, _ = lockstep()
    p.emit()
    p.on_u(Msg(0.1))
    assert p.guard.watched == 0
    p.pairing.says_changed = True
    p.on_u(Msg(0.1))
    assert p.guard.watched == 1
    p.pairing.says_changed, p.pairing.is_paired = False, False
    p.on_u(Msg(0.1))
    assert p.guard.watched == 2


def test_divergence_ends_the_run_with_the_state():
    p, node = lockstep(steps=None, bound=0.2)
    p.emit()
    with pytest.raises(Ended) as e:
        for _ in range(10000):
            p.on_u(Msg(10.0))
    assert e.value.code == EXIT_DIVERGED
    assert e.value.reason.startswith(f"plant_node: diverged at t = {p.sim.t:.3f} s (state (")
    assert e.value.reason.endswith("non-finite or beyond divergence_bound = 0.2)")
    assert len(node.y) == p.sim.k            # no y of the diverged state


class Stamps:
    def __init__(self):
        self.marks = []

    def mark(self, k, point):
        self.marks.append((k, point))


def test_the_step_stamps_are_marked_in_the_order_of_the_step():
    st = Stamps()
    p, _ = lockstep(stamps=st)
    p.emit()
    p.on_u(Msg(0.1))
    assert st.marks == [(0, "y_out"), (0, "clock_out"), (0, "u_wake"), (0, "integrated"), (1, "y_out"),
                        (1, "clock_out"), (0, "record_out")]


def test_progress_once_per_simulated_second():
    p, node = lockstep(steps=None)
    p.emit()
    for _ in range(1000):
        p.on_u(Msg(0.0))
    assert node.progress == [500, 1000]


def test_the_summary_and_metrics_of_a_run_without_recorder():
    m = RunningMetrics(TD)
    p, node = lockstep(steps=None, metrics=m)
    p.emit()
    for k in range(20):
        m.reference(k, 0.0)
        p.on_u(Msg(0.0))
    f = p.summary(0.5)
    assert f["steps"] == 20 and f["t"] == 0.04 and f["steps_per_s"] == 40.0 and f["foreign_u"] == []
    assert "ages" not in f                   # (realtime only)
    assert f["max_abs_e_last5"] == max(abs(y) for y in node.y) and f["last5_scope"]


def test_the_lockstep_status():
    p, _ = lockstep(steps=None)
    deltas = D.Deltas()
    since = deltas.since
    level, message, kv = p.waiting_status(["controller_node"])
    assert (level, message) == (D.OK, "waiting for controller_node before step 0")
    assert kv == {"steps": 0, "t": 0.0, "timing": "lockstep", "invalid_u": 0, "extra_u": 0}
    p.emit()
    p.on_u(Msg(math.inf))
    level, message, kv = p.status(since, lambda *a: "extra")
    assert (level, message) == (D.WARN, "1 invalid u in the last period: safe input applied")
    assert kv["invalid_u"] == 1 and kv["steps"] == 1
    deltas.commit()                          # (the node does, after each status)
    level, message, _ = p.status(since, lambda *a: "extra")
    assert (level, message) == (D.OK, "stepping: 0 steps in the last period")


# -- realtime ------------------------------------------------------------------------
def record(u_seq, y_step):
    label = "y_step,y_source,ref_step,u_seq,u"
    return SimpleNamespace(layout=SimpleNamespace(dim=[SimpleNamespace(label=label)]),
                           data=[float(y_step), 0.0, float(y_step), float(u_seq), 0.0])


def realtime(action="hold", timeout=3, stop_periods=0, steps=None):
    node = Node()
    p = RealtimePlant(sim(), hold=InputPolicy(timeout, action, stop_periods), take_records=lambda: None,
                      c=2.0, steps=steps, u_bound=10.0, divergence_bound=1000.0, io=node.io)
    p.guard_with(Guard())
    p.timer = SimpleNamespace(scheduled=time.monotonic())
    p.emit()
    return p, node


def test_realtime_applies_the_u_that_answers_each_y_with_its_age():
    p, node = realtime()
    p.tick()                                   # no u yet: 0, of age k + 1
    assert node.records[-1][2:] == (0.0, 1)
    p.on_record(record(1, 1))
    p.on_u(Msg(0.5), 1)
    p.tick()                                   # step 1, the u answers y_1: fresh
    assert node.records[-1][2:] == (0.5, 0)
    p.tick()                                   # held one period
    assert node.records[-1][2:] == (0.5, 1)
    assert p.timing.steps == 3 and p.timing.ages[0] == 1 and p.n_age_estimated == 0
    assert len(node.y) == 4                    # y_0 .. y_3


def test_without_the_controllers_record_the_age_is_estimated():
    p, node = realtime()
    p.tick()
    p.on_u(Msg(0.25), 1)                       # arrived when y_1 was the newest
    p.tick()
    assert node.records[-1][2:] == (0.25, 0) and p.n_age_estimated == 1


def test_an_older_answer_is_extra_and_late():
    p, _ = realtime()
    p.tick()
    p.tick()
    p.on_record(record(1, 2))
    p.on_u(Msg(0.5), 1)
    p.tick()
    p.on_record(record(2, 1))                  # answers y_1, older than the y_2 held
    p.on_u(Msg(0.7), 2)
    p.tick()
    assert p.n_extra_u == 1 and p.n_extra_late == 1


def test_a_restarted_u_stream_is_a_new_controller():
    p, node = realtime()
    p.on_u(Msg(0.1), 5)
    p.tick()
    p.on_u(Msg(0.1), 1)
    assert p.n_controller_restarts == 1
    assert ("warning", "the u stream restarted (sequence 1 after 5): a new controller") in node.lines


def test_a_lost_u_is_said_once_and_its_return_too():
    p, node = realtime(action="zero", timeout=3)
    p.on_record(record(1, 0))
    p.on_u(Msg(0.5), 1)
    for _ in range(4):
        p.tick()
    assert [r[2] for r in node.records] == [0.5, 0.5, 0.5, 0.0]       # age 3: the safe input
    assert node.lines == [("error", "no fresh u for 3 periods (u_timeout_periods = 3): applying the safe input "
                                    "u = 0")]
    kv = p.status(D.Deltas().since, lambda *a: "")[2]
    assert kv["in_timeout"] is True
    p.on_record(record(2, 4))
    p.on_u(Msg(0.2), 2)
    p.tick()
    assert node.lines[-1] == ("info", "fresh u is back at step 4") and node.records[-1][2:] == (0.2, 0)


@pytest.mark.parametrize("action, stop_periods, limit", [
    ("stop", 0, "u_timeout_periods = 3, u_timeout_action = stop"),
    ("hold", 5, "u_stop_periods = 5")])
def test_no_fresh_u_stops_the_run(action, stop_periods, limit):
    p, node = realtime(action=action, timeout=3, stop_periods=stop_periods)
    with pytest.raises(Ended) as e:
        for _ in range(10):
            p.tick()
    k = 2 if action == "stop" else 4
    assert e.value.code == EXIT_NO_INPUT
    assert e.value.reason.startswith(f"plant_node: stopped at t = {k * TD:.3f} s (step {k}): no fresh u for "
                                     f"{k + 1} periods ({limit}); state (")
    assert e.value.reason.endswith(f"on record up to step {k - 1}")
    assert len(node.records) == k


def test_realtime_ends_after_its_steps_and_sums_up():
    p, node = realtime(steps=3)
    with pytest.raises(Ended) as e:
        for _ in range(5):
            p.tick()
    assert e.value.code == EXIT_OK and len(node.records) == 3 and len(node.y) == 3
    st = p.timing_summary()
    assert st["steps"] == 3 and p.last_timing is st
    f = p.summary(1.0)
    assert f["steps"] == 3 and f["ages"] and f["controller_restarts"] == 0 and "age_histogram" not in f
    level, message, kv = p.status(D.Deltas().since, lambda *a: "")
    assert kv["timing"] == "realtime" and kv["stale"] == 3
    assert level == D.ERROR and "stale u in 100.0 % of the last period's steps" in message


@pytest.mark.parametrize("pubs, lockstep_, late, says", [
    (1, False, 3, "3 late (an answer to an older y than the u held), 1 repeated (another answer to the y "
                  "already answered, as in a burst), 2 ages estimated (the u's record came late); 1 publisher on /u"),
    (1, True, 0, "each came with no y waiting for its answer (a repeated answer); 1 publisher on /u"),
    (2, False, 1, "4 u that answer no new y in the last period; 2 publishers on /u")])
def test_extra_u_text(pubs, lockstep_, late, says):
    text = extra_u_text(4, late, 2, "/u", pubs, lockstep_)
    assert text.startswith("4 u that answer no new y in the last period") and text.endswith(says), text
