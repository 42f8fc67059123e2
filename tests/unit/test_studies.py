"""Tests of the offline studies (nnac_ros.studies.runner, nnac montecarlo with timing models,
nnac sweep): every figure a study reports is checked against single offline runs,
results must not depend on the number of worker processes, and bad input exits 2 with
one line naming the option.  Short runs only (1-1.5 s of simulated time)."""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from nnac_ros.bag import BagWriter, TopicInfo, write_sim_bag
from nnac_ros.cli.main import main
from nnac_ros.core import Scenario, simulate
from nnac_ros.core.timing import Outage, TimingModel
from nnac_ros.studies.montecarlo import montecarlo
from nnac_ros.studies.runner import STALE_SEED_BASE, TimingSpec, synthetic_timing, timing_from_bag
from nnac_ros.studies.sweep import sweep

DUR = 1.5       # robust at amplitude 2 diverges at about 0.6-0.8 s, at 0.5 it does not


def _single(scenario, amplitude, seed, duration=DUR):
    return simulate(Scenario.load(scenario, [f"reference_node.amplitude={amplitude!r}",
                                             f"controller_node.seed={seed}"]), duration).metrics


def test_sweep_matches_single_runs_at_two_amplitudes():
    s = sweep("robust", [0.5, 2.0], seeds=2, duration=DUR, jobs=1)
    assert [a["amplitude"] for a in s["amplitudes"]] == [0.5, 2.0]
    for entry in s["amplitudes"]:
        singles = [_single("robust", entry["amplitude"], i) for i in range(2)]
        ok = [m for m in singles if not m["diverged"]]
        assert entry["success_rate"] == len(ok) / 2
        if ok:
            assert entry["rms_e_last5_median"] == float(np.median([m["rms_e_last5"] for m in ok]))
            assert entry["tv_u_median"] == float(np.median([m["tv_u"] for m in ok]))
        else:
            assert entry["rms_e_last5_median"] is None and entry["tv_u_median"] is None
    # the two amplitudes are on either side of the edge: the test can tell them apart
    assert s["amplitudes"][0]["success_rate"] == 1.0 and s["amplitudes"][1]["success_rate"] == 0.0


def test_sweep_json_cli_matches_nnac_sim_json(capsys):
    assert main(["sweep", "--scenario", "robust", "--amplitudes", "0.5,2", "--seeds", "1", "--duration",
                 str(DUR), "--jobs", "1", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert [set(a) >= {"amplitude", "success_rate", "rms_e_last5_median", "tv_u_median"}
            for a in s["amplitudes"]] == [True, True]
    for entry in s["amplitudes"]:
        assert main(["sim", "--scenario", "robust", "--duration", str(DUR), "--json",
                     "--set", f"reference_node.amplitude={entry['amplitude']}", "--set", "controller_node.seed=0"]) == 0
        m = json.loads(capsys.readouterr().out)
        assert entry["success_rate"] == (0.0 if m["diverged"] else 1.0)
        if not m["diverged"]:
            assert entry["rms_e_last5_median"] == m["rms_e_last5"]
            assert entry["tv_u_median"] == m["tv_u"]
    assert s["amplitudes"][1]["success_rate"] == 0.0 < s["amplitudes"][0]["success_rate"]


def test_montecarlo_with_timing_matches_single_simulate_runs():
    spec = synthetic_timing(0.05, ["0.5:25:zero"])
    s = montecarlo("robust-paper", 3, 0.0, jobs=1, duration=DUR, timing=spec)
    assert s["timing"] == "stale 5 %, outage 0.5:25:zero"
    steps = int(round(DUR / 0.002))
    for row in s["runs"]:
        i = row["run"]
        tm = TimingModel.synthetic(steps, 0.002, 0.05, [Outage.parse("0.5:25:zero")], seed=STALE_SEED_BASE + i)
        m = simulate(Scenario.load("robust-paper", [f"controller_node.seed={i}"]), DUR, timing=tm).metrics
        assert row["diverged"] == m["diverged"] and row["diverged_at"] == m["diverged_at"]
        assert row["rms_e_last5"] == m["rms_e_last5"] and row["tv_u"] == m["tv_u"]
    # the timing model matters: the same runs without it differ
    plain = montecarlo("robust-paper", 3, 0.0, jobs=1, duration=DUR)
    assert [r["tv_u"] for r in plain["runs"]] != [r["tv_u"] for r in s["runs"]]
    # runs differ from each other: the stale pattern is seeded per run
    tms = [TimingModel.synthetic(steps, 0.002, 0.05, seed=STALE_SEED_BASE + i).ages for i in range(2)]
    assert not np.array_equal(*tms)


def test_results_do_not_depend_on_the_number_of_jobs():
    kw = dict(perturb=0.2, duration=1.0, timing=synthetic_timing(0.02, ["0.4:10:hold"]))
    one = montecarlo("robust", 4, jobs=1, **kw)
    two = montecarlo("robust", 4, jobs=2, **kw)
    assert one["runs"] == two["runs"] and one["success_rate"] == two["success_rate"]
    s1 = sweep("robust", [0.5, 1.0], seeds=2, duration=1.0, jobs=1, perturb=0.2)
    s2 = sweep("robust", [0.5, 1.0], seeds=2, duration=1.0, jobs=2, perturb=0.2)
    assert s1 == s2


def _age_bag(path, ages, params: dict | None):
    custom = {"timing": "realtime"}
    if params is not None:
        custom["nnac.params"] = yaml.safe_dump(params)
    t_ns = (np.arange(len(ages)) * 2_000_000).astype(np.int64) + 10**18      # realtime: system time
    from nnac_ros import interface
    from nnac_ros.bag.messages import RecordLayout
    lay = RecordLayout(interface.plant_record_fields(2))
    with BagWriter(path, [TopicInfo(interface.PLANT_RECORD, interface.FLOAT64_ARRAY), TopicInfo.float64("/y")],
                   custom_data=custom) as bag:
        for t, a in zip(t_ns.tolist(), ages):
            bag.write_float64("/y", 0.0, t)
            bag.write(interface.PLANT_RECORD, lay.encode([0.0, 0.0, 0.0, 0.0, float(a)]), t)
    return path


def _plant_params(**values):
    return {"plant_node": {"ros__parameters": values}}


def _recorded_rows(ages, timeout, action):
    """The rows of the two runs simulated directly with the recorded pattern."""
    return [simulate(Scenario.load("robust-paper", [f"controller_node.seed={i}"]), 1.0,
                     timing=TimingModel.recorded(ages, timeout, action)).metrics for i in range(2)]


def test_timing_from_bag_replays_the_recorded_ages(tmp_path, capsys):
    ages = np.zeros(500, np.int64)
    ages[200:206] = np.arange(1, 7)          # 6 periods without a fresh u: past a timeout of 3, not of 25
    ages[300] = 1
    bag = _age_bag(tmp_path / "rt", ages, _plant_params(u_timeout_periods=3, u_timeout_action="zero"))
    spec = timing_from_bag(bag)
    assert (spec.timeout_periods, spec.timeout_action) == (3, "zero") and list(spec.ages) == list(ages)
    s = montecarlo("robust-paper", 2, jobs=1, duration=1.0, timing=spec)
    for row, m in zip(s["runs"], _recorded_rows(ages, 3, "zero")):
        assert row["tv_u"] == m["tv_u"] and row["rms_e_last5"] == m["rms_e_last5"]
    # without nnac.params: the schema defaults 25 and hold, so no step applies the safe input
    spec25 = timing_from_bag(_age_bag(tmp_path / "rt25", ages, None))
    assert (spec25.timeout_periods, spec25.timeout_action) == (25, "hold")
    s25 = montecarlo("robust-paper", 2, jobs=1, duration=1.0, timing=spec25)
    assert [r["tv_u"] for r in s25["runs"]] != [r["tv_u"] for r in s["runs"]]
    # and through the CLI
    assert main(["montecarlo", "--scenario", "robust-paper", "--seeds", "2", "--duration", "1.0", "--jobs", "1",
                 "--timing-from", str(bag), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["timing_model"]["kind"] == "recorded" and out["timing_model"]["timeout_periods"] == 3
    assert out["timing_model"]["timeout_action"] == "zero"
    assert [r["tv_u"] for r in out["runs"]] == [r["tv_u"] for r in s["runs"]]


@pytest.mark.parametrize("params", [_plant_params(u_timeout_periods=3, u_timeout_action="hold"),
                                    _plant_params(u_timeout_periods=3)], ids=["hold", "default"])
def test_timing_from_a_bag_recorded_with_hold_models_hold(tmp_path, params):
    """A plant that held the last u past u_timeout_periods (hold, also the default when
    the bag's parameters do not name the action): no step of the model applies 0."""
    ages = np.zeros(500, np.int64)
    ages[200:206] = np.arange(1, 7)
    spec = timing_from_bag(_age_bag(tmp_path / "rt", ages, params))
    assert (spec.timeout_periods, spec.timeout_action) == (3, "hold")
    model = spec.model(0, len(ages), 0.002)
    assert not model.zero.any() and list(model.ages) == list(ages)
    s = montecarlo("robust-paper", 2, jobs=1, duration=1.0, timing=spec)
    hold, zero = _recorded_rows(ages, 3, "hold"), _recorded_rows(ages, 3, "zero")
    assert [r["tv_u"] for r in s["runs"]] == [m["tv_u"] for m in hold] != [m["tv_u"] for m in zero]


def test_timing_spec_rejects_recorded_with_synthetic():
    with pytest.raises(ValueError, match="--timing-from"):
        TimingSpec(stale=0.1, ages=(0, 0, 1))


@pytest.fixture(scope="module")
def bag_without_age(tmp_path_factory):
    d = tmp_path_factory.mktemp("noage") / "sim"
    write_sim_bag(d, simulate(Scenario.load("robust"), 0.05))
    return d


@pytest.mark.parametrize("argv,option", [
    (["sweep", "--amplitudes", "0.5,x"], "--amplitudes"),
    (["sweep", "--amplitudes", "0.5,,1"], "--amplitudes"),
    (["sweep", "--amplitudes", "nan"], "--amplitudes"),
    (["sweep", "--amplitudes", "1", "--seeds", "0"], "--seeds"),
    (["sweep", "--amplitudes", "1", "--perturb", "1.0"], "--perturb"),
    (["sweep", "--amplitudes", "1", "--perturb", "-0.1"], "--perturb"),
    (["montecarlo", "--seeds", "0"], "--seeds"),
    (["montecarlo", "--perturb", "1.5"], "--perturb"),
    (["montecarlo", "--stale", "1.0"], "--stale"),
    (["montecarlo", "--stale", "-0.01"], "--stale"),
    (["montecarlo", "--outage", "1.0:x:zero"], "--outage"),
    (["montecarlo", "--outage", "1.0:25"], "--outage"),
    (["montecarlo", "--outage", "1.0:25:drop"], "--outage"),
    (["montecarlo", "--outage=-1:25:hold"], "--outage"),
    (["montecarlo", "--outage", "1.0:0:hold"], "--outage"),
    (["sweep", "--amplitudes", "1", "--stale", "2"], "--stale"),
    (["montecarlo", "--timing-from", "{tmp}"], "--timing-from"),
    (["montecarlo", "--timing-from", "{tmp}/missing"], "--timing-from"),
    (["montecarlo", "--timing-from", "{tmp}/file.mcap"], "--timing-from"),
    (["montecarlo", "--timing-from", "{noage}"], "--timing-from"),
    (["montecarlo", "--timing-from", "{noage}", "--stale", "0.1"], "--timing-from"),
])
def test_bad_input_exits_2_with_one_line_naming_the_option(argv, option, tmp_path, bag_without_age, capsys):
    (tmp_path / "file.mcap").write_text("not an mcap file\n")
    argv = [a.format(tmp=tmp_path, noage=bag_without_age) for a in argv] + ["--seeds" if "--seeds" not in argv
                                                                            else "--jobs", "1"]
    try:
        code = main(argv)
    except SystemExit as exc:          # rejected by the argument parser itself
        code = exc.code
    assert code == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert option in lines[0] and "Traceback" not in cap.err
    assert any(w in lines[0] for w in ("[", ">=", "expected", "allowed", "cannot")), lines[0]
    assert cap.out == ""
