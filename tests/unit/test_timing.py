"""Network timing as data (core, no ROS): the hold policy, the timing model of the
offline simulator, the statistics, the bounded robust law, and the exact replay of
bags written by the simulator."""
import math

import numpy as np
import pytest

from nnac_ros import interface
from nnac_ros.analysis.replay import replay
from nnac_ros.bag import write_sim_bag
from nnac_ros.core import Scenario, simulate
from nnac_ros.core.controller import robust_gain
from nnac_ros.core.timing import (
    Histogram,
    InputPolicy,
    Outage,
    TimingModel,
    TimingStats,
    age_summary,
    ages_from_misses,
    group_ages,
)


def test_ages_from_misses_counts_periods_since_the_last_fresh_u():
    miss = np.array([1, 0, 0, 1, 1, 1, 0, 1, 0], bool)
    assert ages_from_misses(miss).tolist() == [1, 0, 0, 1, 2, 3, 0, 1, 0]   # before any u: k + 1


def test_age_summary():
    s = age_summary([0, 0, 1, 2, 0, 1, 0, 0, 3, 4, 5, 0])
    assert s["steps"] == 12 and s["longest_stale_run"] == 3
    assert math.isclose(s["fresh_pct"], 100 * 6 / 12)
    assert s["age_histogram"] == {0: 6, 1: 2, 2: 1, 3: 1, 4: 1, 5: 1}


def test_input_policy_ages_and_the_three_timeout_actions():
    h = InputPolicy(timeout_periods=3, action="zero")
    assert h.apply(0) == (0.0, 1, False, False)        # no u yet: hold 0, age k + 1
    assert h.receive(0.5, 0)
    assert h.apply(0) == (0.5, 0, False, False)        # u_0 answers y_0 in time
    assert h.apply(2) == (0.5, 2, False, False)
    assert h.apply(3) == (0.0, 3, True, False)         # 3 periods old: lost, zero applies 0
    assert h.receive(0.7, 1)
    assert h.apply(3) == (0.7, 2, False, False)        # u_1 at the end of step 3: 2 periods old
    assert not h.receive(0.9, 1) and h.u == 0.7        # not newer than the u held: ignored
    hold = InputPolicy(3, "hold", stop_periods=10)
    hold.receive(0.5, 0)
    assert hold.apply(5) == (0.5, 5, False, False)     # lost, the last u held
    assert hold.apply(10) == (0.5, 10, False, True)    # u_stop_periods old: stop
    assert hold.receive(0.6, 11) and hold.apply(11) == (0.6, 0, False, False)   # a fresh u: resumes at once
    stop = InputPolicy(3, "stop")
    stop.receive(0.5, 0)
    assert stop.apply(2)[3] is False and stop.apply(3)[3] is True
    never = InputPolicy(3, "zero", stop_periods=0)
    never.receive(0.5, 0)
    assert never.apply(10 ** 6)[3] is False            # 0: never stops
    with pytest.raises(ValueError, match="u_timeout_action 'drop'; allowed: hold, zero, stop"):
        InputPolicy(3, "drop")


def test_group_ages_groups_the_histogram_as_printed():
    hist = {0: 900, 1: 50, 2: 10, 4: 5, 5: 3, 24: 1, 25: 2, 750: 1, ">1000": 4}
    assert group_ages(hist) == {"0": 900, "1": 50, "2-4": 15, "5-24": 4, ">=25": 7}
    assert group_ages({"0": 3, "7": 1}) == {"0": 3, "5-24": 1}
    assert sum(group_ages(hist).values()) == sum(hist.values())


def test_histogram_percentiles_match_numpy_to_a_bin():
    rng = np.random.default_rng(3)
    x = rng.gamma(2.0, 0.4e-3, 20000)              # seconds, ~0.8 ms mean
    h = Histogram(bin_us=5.0, max_ms=200.0)
    for v in x:
        h.add(float(v))
    for q in (50, 99):
        assert abs(h.percentile_ms(q) - np.percentile(x, q) * 1e3) <= 0.005 + 1e-9
    assert math.isclose(h.summary()["max_ms"], x.max() * 1e3)


def test_timing_stats_summary():
    st = TimingStats(0.002)
    ages = [0, 0, 1, 2, 0, 0, 0, 1, 0, 0]
    for k, a in enumerate(ages):
        st.step(late=1e-4 * k, now=0.002 * k, age=a, safe=False)
    s = st.summary()
    assert s["steps"] == 10 and s["stale"] == 3 and s["longest_stale_run"] == 2
    assert s["age_histogram"] == {"0": 7, "1": 2, "2": 1}
    assert math.isclose(s["period_median_ms"], 2.0, abs_tol=0.005)
    assert math.isclose(s["sampling_error_max_ms"], 0.9)


def test_outage_parse_and_bad_input():
    assert Outage.parse("1.0:25:zero") == Outage(1.0, 25, "zero")
    for bad in ("1:25", "x:25:hold", "1:0:hold", "1:2:drop", "-1:3:hold"):
        with pytest.raises(ValueError, match="--outage"):
            Outage.parse(bad)


def test_on_time_timing_model_equals_lockstep_bit_for_bit():
    sc = Scenario.load("robust")
    a = simulate(sc, 2.0)
    b = simulate(sc, 2.0, timing=TimingModel(np.zeros(1000, int), np.zeros(1000, bool)))
    assert np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u) and np.array_equal(b.u_applied, a.u)


def test_outage_applies_the_held_or_the_safe_input():
    sc = Scenario.load("robust")
    k0, n = 500, 25
    hold = simulate(sc, 2.0, timing=TimingModel.synthetic(1000, 0.002, outages=[Outage(1.0, n, "hold")]))
    zero = simulate(sc, 2.0, timing=TimingModel.synthetic(1000, 0.002, outages=[Outage(1.0, n, "zero")]))
    assert np.all(hold.u_applied[k0:k0 + n] == hold.u[k0 - 1])        # the last u before the outage
    assert np.all(zero.u_applied[k0:k0 + n] == 0.0)
    assert np.array_equal(zero.u_applied[:k0], zero.u[:k0]) and zero.u_applied[k0 + n] == zero.u[k0 + n]


def test_bounded_gain_equals_the_printed_one_inside_the_bound():
    args = (0.4, 1.2, 2.3, 0.8)
    assert robust_gain(*args, zeta_max=math.inf) == robust_gain(*args, zeta_max=5.0)
    assert robust_gain(0.4, 1.2, 9.0, 0.8, 5.0) == (2 + 1.2 + 0.4) * (1 + 5.0) + 0.8
    assert robust_gain(0.4, 1.2, 9.0, 0.8, 5.0) < robust_gain(0.4, 1.2, 9.0, 0.8, math.inf)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bounded_law_survives_the_outage_that_breaks_the_printed_one(seed):
    """A 25-step u = 0 outage at t = 1 s (the transient): the law as printed runs away
    through its uR -> zeta -> g -> uR loop, the bounded form tracks (what docs/semantics.md
    and the report say, for these seeds)."""
    tm = TimingModel.synthetic(10000, 0.002, outages=[Outage(1.0, 25, "zero")])
    paper = simulate(Scenario.load("robust-paper", [f"controller_node.seed={seed}"]), timing=tm)
    bounded = simulate(Scenario.load("robust", [f"controller_node.seed={seed}"]), timing=tm)
    assert paper.diverged_at is not None
    assert bounded.diverged_at is None and bounded.metrics["rms_e_last5"] < 0.02


@pytest.mark.parametrize("scenario", ["robust", "smc", "first-order-adaptive"])
def test_simulator_bags_replay_identically(tmp_path, scenario):
    import yaml
    sc = Scenario.load(scenario)
    res = simulate(sc, 1.0)
    write_sim_bag(tmp_path / "b", res, yaml.safe_dump(sc.raw))
    r = replay(tmp_path / "b")
    assert r.identical, r.message()
    assert r.compared[interface.U] == res.steps and r.compared[interface.Y] == res.steps


def test_replay_names_the_first_differing_topic_and_step(tmp_path):
    import yaml
    sc = Scenario.load("robust")
    res = simulate(sc, 1.0)
    res.u[123] = np.nextafter(res.u[123], np.inf)      # one ulp
    write_sim_bag(tmp_path / "b", res, yaml.safe_dump(sc.raw))
    r = replay(tmp_path / "b")
    # the recorded u differs from the law's at step 123; so may the plant's Delta there,
    # which the plant computed from the u it held (c u - y^(r)), one ulp off
    assert not r.identical and r.first_difference[1] == 123
    assert r.first_difference[0] in (interface.U, f"{interface.PLANT_RECORD}[delta]")
    assert f"{r.first_difference[0]} at step 123" in r.message()
    assert r.largest_difference[1] is not None and r.largest_difference[1] >= 1


def test_replay_without_parameters_asks_for_them(tmp_path):
    res = simulate(Scenario.load("robust"), 0.1)
    write_sim_bag(tmp_path / "b", res)
    with pytest.raises(ValueError, match="--params"):
        replay(tmp_path / "b")
    assert replay(tmp_path / "b", Scenario.load("robust").path).identical
