"""The loop through an impaired link between two hosts (:mod:`nnac_ros.bench.impair`, one run
per case; ``nnac bench impair --runs N`` gives the table): packet loss, partitions, a
bandwidth cap and a controller restart.  Root, iproute2 and nftables are needed: the
cases skip with the reason otherwise, and fail instead under ``NNAC_REQUIRE_NETNS=1``
(``.ci/run``)."""
import os

import pytest

from nnac_ros.bench.impair import impair_run
from nnac_ros.bench.netrig import unavailable

pytestmark = pytest.mark.slow
DURATION = 10.0         # the event at t = 5 s, 5 s after it


@pytest.fixture
def rig_ok():
    why = unavailable(need_nft=True)
    if why is not None:
        if os.environ.get("NNAC_REQUIRE_NETNS") == "1":
            pytest.fail(f"NNAC_REQUIRE_NETNS=1 but the impairment tests cannot run: {why}")
        pytest.skip(why)


@pytest.fixture(scope="module")
def impaired(tmp_path_factory, run_figures):
    """The run of an impairment case (``impaired(case)``), made once and shared by the case's
    correctness test and its perf test."""
    runs = {}

    def run(case, duration=DURATION):
        if case not in runs:
            r = impair_run(case, tmp_path_factory.mktemp(case), duration, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
            runs[case] = run_figures.keep(f"impair/{case}", r, _figures)
        return runs[case]
    return run


def _figures(r) -> dict:
    return {k: r.get(k) for k in ("outcome", "message", "fresh_pct", "resumed_after_periods")}


def _run(case, impaired, duration=DURATION):
    r = impaired(case, duration)
    ctx = f"{case}: {r['outcome']} {r['message']}\n{r.get('log', '')[-2500:]}"
    # whatever happened: the launcher ended within a few seconds of the plant, the bag verifies
    assert r["launcher_after_plant_s"] is not None and r["launcher_after_plant_s"] < 5.0, ctx
    assert r.get("bag_ok", False), (ctx, r.get("bag_problems"))
    return r, ctx


@pytest.mark.parametrize("case", ["loss1", "loss5"])
def test_packet_loss_is_survived(rig_ok, impaired, case):
    r, ctx = _run(case, impaired)
    assert r["outcome"] == "survived", ctx
    assert r["fresh_pct"] > 0.0, ctx           # how often: test_packet_loss_keeps_the_loop_fresh (perf)


@pytest.mark.perf
@pytest.mark.parametrize("case, fresh_min", [("loss1", 90.0), ("loss5", 80.0)])
def test_packet_loss_keeps_the_loop_fresh(rig_ok, request, run_figures, case, fresh_min):
    """The runs of the loss cases held to this machine's figure: the share of fresh steps."""
    f = run_figures.of(f"impair/{case}", request, "impaired", lambda impaired: _figures(impaired(case)))
    assert f["outcome"] == "survived", f
    assert f["fresh_pct"] >= fresh_min, f


def test_a_100_ms_partition_is_survived_and_the_loop_resumes(rig_ok, impaired):
    r, ctx = _run("part100ms", impaired)
    assert r["outcome"] == "survived", ctx
    assert r["longest_stale_run"] >= 40, ctx       # the partition did cut the loop (50 periods)
    assert r["resumed_after_periods"] is not None, ctx      # how soon: the perf test below


@pytest.mark.perf
def test_the_loop_resumes_within_25_periods_of_a_100_ms_partition(rig_ok, request, run_figures):
    """Fresh u back within a few periods of the link (``nnac bench impair`` measures it); the
    bound guards against a loop stuck on stale samples."""
    f = run_figures.of("impair/part100ms", request, "impaired", lambda impaired: _figures(impaired("part100ms")))
    assert f["outcome"] == "survived", f
    assert f["resumed_after_periods"] is not None and f["resumed_after_periods"] <= 25, f


def test_a_2_s_partition_never_diverges_silently(rig_ok, impaired):
    r, ctx = _run("part2s", impaired)
    assert r["outcome"] in ("survived", "stopped"), ctx
    if r["outcome"] == "stopped":
        assert r["code"] == 4 and "no fresh u" in r["message"], ctx
    else:
        assert r["resumed_after_periods"] is not None, ctx


def test_a_link_too_slow_for_the_loop_is_refused_with_what_was_measured(rig_ok, impaired):
    r, ctx = _run("cap1mbit", impaired)
    assert r["outcome"] == "refused" and r["code"] == 5, ctx
    assert "refusing to start" in r["message"] and "Mbit/s" in r["message"] and "round trip" in r["message"], ctx


@pytest.mark.parametrize("case", ["restart", "restart-cold"])
def test_a_restarted_controller_rejoins_from_its_checkpoint_or_its_initial_state(rig_ok, impaired, case):
    r, ctx = _run(case, impaired, duration=14.0)        # (a new controller process takes 2-4 s to join)
    assert r["outcome"] == "survived", ctx
    assert r["resumed_after_periods"] is not None, ctx          # fresh u came back with the new controller
    after, initial, saved = r["w_norm_after_restart"], r["w_norm_initial"], r["w_norm_checkpoint"]
    gap = abs(saved - initial)
    assert gap > 1e-3, ctx          # the weights had moved by the restart: the two ways can be told apart
    if case == "restart":           # resumed from the checkpoint written at exit: the weights go on
        assert abs(after - saved) < 0.1 * gap, (saved, after, initial)
    else:                           # from the initial state
        assert abs(after - initial) < 0.1 * gap, (saved, after, initial)
