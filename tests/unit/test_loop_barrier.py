"""The plant's start barrier (nnac_ros.loop.barrier) on a clock held by the test, no DDS."""
import pytest

from nnac_ros import interface
from nnac_ros.loop import barrier as B

BOTH = (interface.CONTROLLER_NODE, interface.REFERENCE_NODE)


class Clock:
    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


def make(wait_for=BOTH, lockstep=True):
    said, clock = [], Clock()
    return B.StartBarrier(wait_for, lockstep, said.append, clock=clock), said, clock


def step(b, publishers=1, matched=True, probe=False):
    return b.step(publishers, "/u", lambda: matched, lambda: probe)


def test_it_waits_for_every_node_to_say_ready_and_says_so_once():
    b, said, clock = make()
    assert step(b) == B.WAIT and said == []
    clock.t += interface.WAIT_REPORT_S + 0.01
    assert step(b) == B.WAIT
    assert said == ["waiting for controller_node, reference_node to say ready on /nnac/ready before step 0"]
    clock.t += 10.0
    assert b.said_ready("controller_node") and not b.said_ready("controller_node")
    assert step(b) == B.WAIT and len(said) == 1        # once only
    assert b.waiting() == ["reference_node"]


def test_it_waits_for_a_publisher_on_u():
    b, said, clock = make()
    for n in BOTH:
        b.said_ready(n)
    clock.t += interface.WAIT_REPORT_S + 0.01
    assert step(b, publishers=0) == B.WAIT
    assert said == ["waiting for a publisher on /u before step 0"]


def test_matches_are_asked_only_once_everyone_is_ready():
    b, _, _ = make()
    asked = []

    def matched():
        asked.append(1)
        return False
    assert b.step(1, "/u", matched, lambda: False) == B.WAIT and asked == []
    for n in BOTH:
        b.said_ready(n)
    assert b.step(1, "/u", matched, lambda: False) == B.WAIT and asked == [1]


def test_lockstep_with_nnacs_peers_starts_without_a_pause():
    b, _, _ = make()
    for n in BOTH:
        b.said_ready(n)
    assert step(b) == B.WAIT          # the start instant is set
    assert step(b) == B.START         # and it is now


@pytest.mark.parametrize("wait_for, lockstep", [(BOTH, False), ((interface.CONTROLLER_NODE,), True), ((), True)])
def test_otherwise_the_matches_settle_first(wait_for, lockstep):
    b, _, clock = make(wait_for, lockstep)
    for n in wait_for:
        b.said_ready(n)
    assert B.settle_s(lockstep, wait_for) == B.SETTLE_S
    assert step(b, publishers=0 if not wait_for else 1) == B.WAIT
    clock.t += B.SETTLE_S / 2
    assert step(b) == B.WAIT
    clock.t += B.SETTLE_S / 2
    assert step(b) == B.START


def test_a_controller_that_answers_probes_is_probed():
    b, _, _ = make(lockstep=False)
    for n in BOTH:
        b.said_ready(n)
    assert step(b, probe=True) == B.PROBE
    assert step(b, matched=False, probe=True) == B.WAIT


def test_the_plant_pairs_with_the_ready_controller_only():
    b, _, _ = make()
    assert b.pair_names() is None
    b.said_ready("reference_node")
    assert b.pair_names() is None
    b.said_ready("controller_node")
    assert b.pair_names() == ["controller_node"]
    b2, _, _ = make(wait_for=("reference_node",))
    b2.said_ready("controller_node")
    assert b2.pair_names() is None


def _answer(probe, now, rtt):
    pid = probe.send(now)
    return probe.ack(pid, now + rtt)


def test_the_probe_passes_on_enough_fast_round_trips():
    p = B.Probe(0.0, 0.002, 2)
    now, line = 0.0, None
    for i in range(B.PROBE_N):
        assert line is None
        line = _answer(p, now, 0.0002 if i % 10 else 0.005)    # one in ten too slow: 90 % >= 80 %
        now += 0.002
    assert line is not None
    assert line.startswith(f"start barrier: {B.PROBE_N} probes, {int(0.9 * B.PROBE_N)} of the last {B.PROBE_N} "
                           "round trips within 1 ms, "), line


def test_late_and_repeated_answers_count_as_not_answered():
    p = B.Probe(0.0, 0.002, 2)
    first = p.send(0.0)
    second = p.send(0.002)                  # the first was not answered within its period
    assert list(p.ok) == [False]
    assert p.ack(first, 0.0021) is None     # late: its round trip is kept, not its success
    assert list(p.ok) == [False] and len(p.rtt) == 1
    assert p.ack(second, 0.0022) is None
    assert p.ack(second, 0.0023) is None    # repeated: ignored
    assert list(p.ok) == [False, True] and len(p.rtt) == 2
    assert p.ack(999, 0.003) is None        # never sent


def test_the_time_up_verdict_says_what_was_measured():
    p = B.Probe(0.0, 0.002, 2)
    p.send(0.0)
    assert p.send(B.PROBE_LIMIT_S + 0.001) is None
    refuse, line = p.verdict("require")
    need = interface.loop_bits_per_s(2, 0.002)
    assert refuse
    assert line == (f"plant_node: start barrier: in {B.PROBE_LIMIT_S:g} s the controller answered 0 of the last 0 "
                    f"probes within 1 ms (needed: 80% of {B.PROBE_N}); round trip median none came back; the loop "
                    f"needs about {need[0] / 1e6:.1f} Mbit/s to the controller and {need[1] / 1e6:.1f} Mbit/s back, "
                    "each y answered within 2 ms: refusing to start (start_barrier = require; start_barrier:=warn "
                    "starts anyway)")
    refuse, line = p.verdict("warn")
    assert not refuse and line.endswith("; starting anyway (start_barrier = warn)")


def test_the_verdict_gives_the_median_round_trip():
    p = B.Probe(0.0, 0.002, 1)
    for i, rtt in enumerate((0.002, 0.003, 0.004)):
        _answer(p, i * 0.01, rtt)
    _, line = p.verdict("warn")
    assert "round trip median 3 ms" in line and "answered 0 of the last 3" in line, line
