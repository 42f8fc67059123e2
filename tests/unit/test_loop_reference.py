"""The reference node's stepper (nnac_ros.loop.reference) without DDS: samples in order,
never past the run's last step, the lockstep lead ahead of /clock, the realtime lead
ahead of the newest y, and the run's end."""
import pytest

from nnac_ros.core.scenario import Scenario
from nnac_ros.core.sim import build_reference
from nnac_ros.loop.reference import LEAD, RT_LEAD, ReferenceStepper


class Done(Exception):
    pass


def _finish(text):
    raise Done(text)


def _stepper(K=None, clock_every=1, td=0.002):
    p = dict(Scenario.load("robust").params()["reference_node"])
    sent = []
    s = ReferenceStepper(build_reference(p), sent.append, K, td, clock_every, _finish)
    return s, sent, p


def test_samples_are_the_generators_in_order():
    s, sent, p = _stepper()
    s.publish_up_to(49)
    direct = build_reference(p)
    want = []
    for _ in range(50):
        want.append(direct.output())
        direct.step()
    assert sent == want and s.published == 50
    s.publish_up_to(10)                     # never again, never out of order
    assert len(sent) == 50


def test_lockstep_leads_the_clock_and_ends_at_the_last_step():
    s, sent, _ = _stepper(K=100, clock_every=5)
    s.on_clock(0, 0)
    assert s.published == 2 * 5 + LEAD + 1
    s.on_clock(0, 20_000_000)               # step 10 (t = 20 ms at td = 2 ms)
    assert s.published == 10 + 2 * 5 + LEAD + 1
    s.on_clock(0, 190_000_000)              # step 95: the lead stops at K - 1
    assert s.published == 100
    with pytest.raises(Done, match=r"^reference_node: done, the run's last step \(99\) reached; "
                                   r"100 samples published$"):
        s.on_clock(0, 198_000_000)
    assert len(sent) == 100


def test_step_of_a_clock_time_rounds_to_the_nearest_step():
    s, _, _ = _stepper(td=0.002)
    assert s.step_of_clock(0, 999_999_999) == 500
    assert s.step_of_clock(3, 2_000_000) == 1501


def test_realtime_keeps_rt_lead_ahead_of_the_newest_y():
    s, sent, _ = _stepper(K=1000)
    s.after_take()                          # no y yet: nothing
    assert sent == []
    for k in (3, 1, 2):
        s.on_y(k)
    assert s.k_newest == 3
    s.after_take()
    assert s.published == 3 + RT_LEAD + 1
    with pytest.raises(Done, match=r"the run's last step \(999\) reached"):
        s.on_y(999)
        s.after_take()
    assert s.published == 1000


def test_without_a_run_length_it_never_ends():
    s, _, _ = _stepper(K=None)
    s.on_y(10**6)
    s.after_take()
    s.check_done(10**7)
    assert s.published == 10**6 + RT_LEAD + 1
