"""Tests of nnac_ros.analysis.runs, nnac_ros.analysis.plots and the bag subcommands of the nnac CLI,
on bags written here with write_sim_bag or BagWriter."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from helpers import write_float64_table
from nnac_ros import interface
from nnac_ros.analysis.runs import analyze, load_run, run_metrics
from nnac_ros.bag import BagError, BagWriter, TopicInfo, read_bag, write_sim_bag
from nnac_ros.cli.main import main
from nnac_ros.core import Scenario, simulate

PNG = b"\x89PNG\r\n\x1a\n"


def encode(v: float) -> bytes:
    from nnac_ros.bag.messages import encode_float64
    return encode_float64(v)


@pytest.fixture(scope="module")
def robust():
    return simulate(Scenario.load("robust"), duration=6)


@pytest.fixture(scope="module")
def linear():
    return simulate(Scenario.load("linear"))        # diverges at ~1.34 s


@pytest.fixture(scope="module")
def robust_bag(tmp_path_factory, robust):
    return write_sim_bag(tmp_path_factory.mktemp("bags") / "robust", robust)


def assert_same_metrics(got: dict, want: dict, exact: bool = True) -> None:
    shared = set(got) & set(want)
    assert {"iae", "ise", "itae", "tv_u", "rms_e_last5", "w_norm_final", "diverged"} <= shared
    for k in sorted(shared):
        a, b = got[k], want[k]
        if exact or not isinstance(b, float):
            assert a == b, f"{k}: analyze {a!r} != simulate {b!r}"
        else:
            assert a == pytest.approx(b, rel=1e-12, abs=1e-12), k


def recorder_bag(path, res, timing: str, diverged_topic: bool = False, ref_extra: int = 2):
    """A bag laid out as recorder_node records the network (see the module docs of
    plant_node, controller_node and reference_node), built from a simulator run: log
    times lag and jitter as measured, and messages of different topics interleave."""
    from nnac_ros.bag.messages import RecordLayout, encode_float64
    from nnac_ros.bag.sim_bag import sim_topics
    floats, records = sim_topics(res)
    n, td_ns = res.steps, int(round(res.td * 1e9))
    rng = np.random.default_rng(7)
    msgs = []                                    # (log time, order, topic, payload)
    ref_topics = interface.reference_topics(res.r)
    if timing == "lockstep":                     # log times are a lagging sim clock, not k Td
        base = np.arange(n) * td_ns - rng.integers(0, td_ns, n)
        base = np.maximum.accumulate(np.maximum(base, 0)) + 10_000_000
    else:                                        # wall clock: a jittery Td timer
        base = 1_700_000_000_000_000_000 + np.arange(n) * td_ns + rng.integers(-200_000, 200_000, n)
    payload = {tp: RecordLayout(fields).encode_array(rows).tolist() for tp, (fields, rows) in records.items()}
    for k in range(n):
        t = int(base[k])
        msgs.append((t, 0, interface.Y, encode_float64(floats[interface.Y][k])))
        # the reply to y_k within 0.3 ms
        msgs.append((t + 300_000, 10, interface.U, encode_float64(floats[interface.U][k])))
        # trailing, up to > Td
        msgs.append((t + int(rng.integers(300_000, 2_800_000)), 11, interface.CONTROLLER_RECORD,
                     payload[interface.CONTROLLER_RECORD][k]))
        nxt = int(base[k + 1]) if k + 1 < n else t + td_ns            # record k with (lockstep: before) y_(k+1)
        msgs.append((nxt + int(rng.integers(-5_000, 5_000)), 30, interface.PLANT_RECORD,
                     payload[interface.PLANT_RECORD][k]))
    ref_vals = {tp: np.concatenate([floats[tp], floats[tp][-1:].repeat(ref_extra)]) for tp in ref_topics}
    for j in range(n + ref_extra):               # the reference runs ahead
        t = int(base[max(0, j - 2)]) if timing == "lockstep" else int(base[0]) - 500_000 + max(0, j - 100) * td_ns
        for i, tp in enumerate(ref_topics):
            msgs.append((t, 40 + i, tp, encode_float64(ref_vals[tp][j])))
    end = int(base[-1]) + 2 * td_ns
    msgs.append((end, 50, interface.CONTROLLER_SATURATED, encode_float64(float(res.counters["n_saturated"]))))
    if diverged_topic:
        msgs.append((end, 51, interface.PLANT_DIVERGED, encode_float64(float(res.diverged_at))))
    last: dict[str, int] = {}                    # one topic arrives in order (reliable FIFO)
    for i, (t, o, tp, v) in enumerate(msgs):
        last[tp] = max(t, last.get(tp, t))
        msgs[i] = (last[tp], o, tp, v)
    msgs.sort(key=lambda m: (m[0], m[1]))
    custom = {"timing": timing, "td": repr(res.td), "relative_degree": str(res.r), "plant": "paper"}
    infos = ([TopicInfo.float64(tp) for tp in [*floats, interface.CONTROLLER_SATURATED]]
             + ([TopicInfo.float64(interface.PLANT_DIVERGED)] if diverged_topic else [])
             + [TopicInfo(tp, interface.FLOAT64_ARRAY) for tp in records])
    with BagWriter(path, infos, custom_data=custom) as w:
        for t, _, tp, v in msgs:
            w.write(tp, v, t)
    return path


# --------------------------------------------------------------------------- analysis


def test_analyze_sim_bag_equals_simulate(robust, robust_bag):
    assert_same_metrics(analyze(robust_bag), robust.metrics)
    run = load_run(robust_bag)
    assert (run.name, run.timing, run.td, run.steps) == ("robust", "lockstep", robust.td, robust.steps)
    np.testing.assert_array_equal(run.t, robust.t)
    np.testing.assert_array_equal(run.y, robust.y)
    np.testing.assert_array_equal(run.yd, robust.ref[:, 0])
    for i, d in enumerate(run.yd_derivs, start=1):
        np.testing.assert_array_equal(d, robust.ref[:, i])
    np.testing.assert_array_equal(run.u, robust.u)
    np.testing.assert_array_equal(run.delta, robust.delta)
    np.testing.assert_array_equal(run.x, robust.x)
    np.testing.assert_array_equal(run.e, robust.ref[:, 0] - robust.y)
    for name in ("u_l", "u_ad", "u_r", "e_tilde", "w_norm", "v_norm", "phi"):
        np.testing.assert_array_equal(run.diag[name], robust.diag[name])
    assert run.diverged_at is None and run.duration == 6.0 and run.missing == []


def test_controller_e_field_is_tracking_error(robust_bag):
    run = load_run(robust_bag)
    rec = read_bag(robust_bag, [interface.CONTROLLER_RECORD])[interface.CONTROLLER_RECORD]
    np.testing.assert_allclose(rec.field("e"), run.e, atol=1e-12)
    assert run.warnings == []


def test_diverged_sim_bag(tmp_path, linear):
    assert linear.diverged_at == pytest.approx(1.34, abs=0.01)
    m = analyze(write_sim_bag(tmp_path / "linear", linear))
    assert m["diverged"] is True and m["diverged_at"] == linear.diverged_at
    assert m["samples"] == linear.steps == round(linear.diverged_at / linear.td)
    assert_same_metrics(m, linear.metrics)


@pytest.mark.parametrize("timing", ["lockstep", "realtime"])
def test_recorder_style_bags_align_to_the_simulator(tmp_path, robust, timing):
    bag = recorder_bag(tmp_path / timing, robust, timing)
    run = load_run(bag)
    assert run.timing == timing and run.steps == robust.steps
    np.testing.assert_array_equal(run.y, robust.y)
    np.testing.assert_array_equal(run.yd, robust.ref[:, 0])
    np.testing.assert_array_equal(run.u, robust.u)
    np.testing.assert_array_equal(run.delta, robust.delta)
    np.testing.assert_array_equal(run.x, robust.x)
    np.testing.assert_array_equal(run.diag["w_norm"], robust.diag["w_norm"])
    m = analyze(bag)
    assert m["n_saturated"] == robust.metrics["n_saturated"]
    shared = {k: v for k, v in robust.metrics.items() if k != "duration"}   # not in a recorded bag
    assert_same_metrics({k: v for k, v in m.items() if k != "duration"}, shared)


def test_realtime_late_reply_is_held(tmp_path):
    """A reply that comes after the next y: the plant held the previous u over that period,
    and the diagnostics of a step are those of the u it applied (by the recorded age)."""
    from nnac_ros.bag.messages import RecordLayout
    bag = tmp_path / "rt"
    ms, t0 = 1_000_000, 10_000_000
    plant, ctrl = RecordLayout(interface.plant_record_fields(2)), RecordLayout(interface.CONTROLLER_RECORD_FIELDS)
    applied, ages = (0.0, 100.0, 101.0, 102.0), (1, 1, 1, 1)     # u_0 came after t_0 + Td: every u a period late
    with BagWriter(bag, [TopicInfo.float64(tp) for tp in (interface.Y, interface.YD, interface.U)]
                   + [TopicInfo(tp, interface.FLOAT64_ARRAY)
                      for tp in (interface.PLANT_RECORD, interface.CONTROLLER_RECORD)],
                   custom_data={"timing": "realtime", "td": "0.002"}) as w:
        for k in range(6):
            w.write_float64(interface.YD, 10.0 + k, t0 - ms)
        for k in range(4):
            w.write_float64(interface.Y, float(k), t0 + 2 * k * ms)
            w.write(interface.U, encode(100.0 + k), t0 + 2 * k * ms + 3 * ms)
            w.write(interface.CONTROLLER_RECORD, ctrl.encode([k, k, k, k + 1, 0, 0, 0, 0, 0, 0, 0, 200.0 + k]),
                    t0 + 2 * k * ms + 3 * ms)
            w.write(interface.PLANT_RECORD, plant.encode([0.0, 0.0, 0.0, applied[k], ages[k]]), t0 + 2 * (k + 1) * ms)
    run = load_run(bag)
    assert run.timing == "realtime" and run.steps == 4
    assert list(run.yd) == [10.0, 11.0, 12.0, 13.0]          # r_k with y_k, by index
    assert list(run.u) == list(applied)
    assert np.isnan(run.diag["phi"][0]) and list(run.diag["phi"][1:]) == [200.0, 201.0, 202.0]   # the record of u_(k-1)
    assert run.warnings == []


def test_recorded_diverged_run(tmp_path, linear):
    run = load_run(recorder_bag(tmp_path / "div", linear, "lockstep", diverged_topic=True))
    assert run.steps == linear.steps and run.diverged_at == linear.diverged_at
    m = run_metrics(run)
    assert m["diverged"] is True and m["diverged_at"] == pytest.approx(1.34, abs=0.01)


def test_missing_diagnostics_and_smc(tmp_path, robust):
    bag = tmp_path / "bare"
    n = robust.steps
    t = np.arange(n, dtype=np.int64) * 2_000_000
    with BagWriter(bag, [TopicInfo.float64(tp) for tp in (interface.Y, interface.YD, interface.U)],
                   custom_data={"timing": "lockstep", "td": "0.002"}) as w:
        write_float64_table(w, t, {interface.Y: robust.y, interface.YD: robust.ref[:, 0], interface.U: robust.u})
    run = load_run(bag)
    assert all(v is None for v in run.diag.values()) and run.delta is None and run.x.shape == (n, 0)
    assert run.missing == [interface.PLANT_RECORD, interface.CONTROLLER_RECORD]
    m = analyze(bag)
    assert "w_norm_final" not in m and m["iae"] == robust.metrics["iae"]
    from nnac_ros.analysis.plots import plot_run
    names = {p.name for p in plot_run(run, tmp_path / "plots")}
    assert names == {"tracking.png", "error.png", "control.png"}

    smc = simulate(Scenario.load("smc"), duration=1)
    m = analyze(write_sim_bag(tmp_path / "smc", smc))
    assert m["w_norm_final"] == 0.0 and m["phi_max"] == 0.0
    assert_same_metrics(m, smc.metrics)


def test_unanalysable_bag(tmp_path):
    bag = tmp_path / "noy"
    with BagWriter(bag, [TopicInfo.float64(interface.U)]) as w:
        w.write_float64(interface.U, 1.0, 0)
    with pytest.raises(BagError, match=r"noy.*/y"):
        load_run(bag)
    assert main(["analyze", str(bag)]) == 2


# --------------------------------------------------------------------------- plots and CLI


def _pngs(files):
    for f in files:
        assert f.exists() and f.stat().st_size > 1000, f
        assert f.read_bytes()[:8] == PNG, f


def test_plots(tmp_path, robust_bag, linear):
    from nnac_ros.analysis.plots import plot_compare, plot_run
    run = load_run(robust_bag)
    files = plot_run(run, tmp_path / "one")
    assert [f.name for f in files] == ["tracking.png", "error.png", "control.png",
                                       "adaptive_vs_delta.png", "weights.png"]
    _pngs(files)
    other = load_run(write_sim_bag(tmp_path / "linear", linear))
    files = plot_compare([other, run], tmp_path / "cmp")
    assert [f.name for f in files] == ["compare_tracking.png", "compare_error.png", "compare_control.png"]
    _pngs(files)


def test_cli_analyze_and_compare(tmp_path, robust, robust_bag, linear, capsys):
    assert main(["analyze", str(robust_bag), "--plots", str(tmp_path / "p")]) == 0
    out = capsys.readouterr().out
    assert "IAE" in out and "robust" in out and "plot written" in out
    _pngs(sorted((tmp_path / "p").glob("*.png")))
    assert main(["analyze", str(robust_bag), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["iae"] == robust.metrics["iae"] and got["timing"] == "lockstep"

    lin = write_sim_bag(tmp_path / "linear", linear)
    assert main(["compare", str(robust_bag), str(lin), "--json", "--plots", str(tmp_path / "c")]) == 0
    got = json.loads(capsys.readouterr().out)
    assert [r["label"] for r in got["runs"]] == ["robust", "linear"]
    assert got["runs"][1]["diverged"] is True and len(got["plots"]) == 3
    assert main(["compare", str(robust_bag), str(robust_bag)]) == 0
    out = capsys.readouterr().out
    assert "robust#2" in out and "diverged" in out


def test_cli_bag_verify_recover_info(tmp_path, robust_bag, capsys):
    import shutil
    assert main(["bag", "verify", str(robust_bag)]) == 0
    assert "OK, whole" in capsys.readouterr().out
    assert main(["bag", "info", str(robust_bag)]) == 0
    out = capsys.readouterr().out
    assert "/controller/record" in out and "3000" in out
    assert ["nnac.scenario", "robust"] in [ln.split() for ln in out.splitlines()]     # one key per line

    broken = tmp_path / "broken"
    shutil.copytree(robust_bag, broken)
    f = next(broken.glob("*.mcap"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size * 2 // 3])       # as after SIGKILL
    assert main(["bag", "verify", str(broken)]) == 1
    assert "problem:" in capsys.readouterr().out
    assert main(["bag", "recover", str(broken), str(tmp_path / "rec")]) == 0
    out = capsys.readouterr().out
    assert "recovered" in out and "lost" in out
    assert main(["bag", "verify", str(tmp_path / "rec")]) == 0
    capsys.readouterr()
    run = load_run(tmp_path / "rec")                    # analysable, cut at a whole step
    assert 0 < run.steps < 3000 and run.diverged_at is None
    assert all(np.isfinite(a).all() for a in (run.yd_derivs[-1], run.diag["phi"], run.x, run.delta))
    assert any("incomplete" in w for w in run.warnings)
    assert main(["bag", "verify", str(tmp_path / "nothing")]) == 2
    assert "nnac bag verify: error" in capsys.readouterr().err
    assert main(["analyze", str(broken)]) == 2


def test_rosbags_reads_the_sim_bag(robust_bag):
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    ours = read_bag(robust_bag)
    seen: dict[str, tuple[list, list]] = {}
    with Reader(robust_bag) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        counts = {c.topic: c.msgcount for c in r.connections}
        for conn, t, raw in r.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            if conn.msgtype == interface.FLOAT64_ARRAY:
                (dim,) = msg.layout.dim
                v = (dim.label, dim.size, list(msg.data))
            else:
                v = msg.data if conn.msgtype == interface.FLOAT64 else msg.clock.sec + msg.clock.nanosec / 1e9
            ts, vs = seen.setdefault(conn.topic, ([], []))
            ts.append(t)
            vs.append(v)
        # the schemas this library writes parse as what they name (rosbags' own msg parser)
        from rosbags.typesys import get_types_from_msg
        for c in r.connections:
            assert c.msgtype in get_types_from_msg(c.msgdef.data, c.msgtype), c.msgtype
    assert set(types) == set(ours) and types[interface.CLOCK_TOPIC] == interface.CLOCK
    assert {types[tp] for tp in ours if tp != interface.CLOCK_TOPIC} == {interface.FLOAT64, interface.FLOAT64_ARRAY}
    for tp, s in ours.items():
        assert counts[tp] == len(s.values) == 3000, tp
        np.testing.assert_array_equal(np.array(seen[tp][0]), s.log_time_ns)
        if types[tp] == interface.FLOAT64_ARRAY:
            assert {v[:2] for v in seen[tp][1]} == {(interface.record_label(s.fields), len(s.fields))}, tp
            np.testing.assert_array_equal(np.array([v[2] for v in seen[tp][1]]), s.values)
        else:
            np.testing.assert_array_equal(np.array(seen[tp][1]), s.values)
    assert math.isclose(ours[interface.CLOCK_TOPIC].values[-1], 5.998)
