"""``nnac bench`` and the checkout's ``benchmarks/`` package: found from the checkout,
refused (exit 2, one line) outside one; each benchmark returns its figures (no speed is
asserted); the ping-pong children are reaped."""
import json
from pathlib import Path

import pytest

from helpers import child_pids, run_cli
from nnac_ros import bench

ROOT = Path(__file__).resolve().parents[1]


def test_benchmarks_are_found_in_the_checkout(monkeypatch):
    monkeypatch.chdir(ROOT / "tests")           # a parent of the cwd is the checkout
    assert bench.find_checkout() == ROOT
    mod = bench.load_benchmarks()
    assert Path(mod.__file__).resolve() == ROOT / "benchmarks" / "__init__.py"
    assert mod.ROOT == ROOT


def test_benchmarks_are_not_installed():
    import tomllib
    find = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]["find"]
    assert not any(pat.startswith("benchmarks") for pat in find["include"])


@pytest.mark.parametrize("argv", [["bench", "--quick"], ["bench", "realtime", "--runs", "1"], ["bench", "--json"]])
def test_bench_outside_a_checkout_exits_2_with_one_line(argv, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(bench, "INSTALL_ROOT", tmp_path)     # as a non-editable install: no checkout
    code, out, err = run_cli(argv)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("nnac bench: error:") and "source checkout" in lines[0]
    assert out == "" and "Traceback" not in err


def test_core_and_bag_benchmarks_return_their_figures():
    from benchmarks import bags, core
    c = core.controller_step("robust", 300)
    assert c["steps"] == 300 and 0 < c["median_us"] <= c["p99_us"]
    o = core.offline_run("robust", 1.0, repeats=1)
    assert o["steps"] == 500 and o["best_s"] > 0
    d = bags.decode(n=20_000, topics=4, repeats=1)
    assert d["messages"] == 20_000 and d["read_msgs_per_s"] > 0
    a = bags.analyze(duration=1.0, repeats=1)
    assert a["steps"] == 500 and a["messages"] > 500 and a["analyze_s"] > 0


@pytest.mark.slow
def test_montecarlo_benchmark_local_and_cluster():
    pytest.importorskip("distributed")
    from benchmarks import studies
    r = studies.montecarlo_rate(seeds=2, duration=0.5, jobs=2)
    assert r["local"]["runs_per_s"] > 0 and r["cluster"]["runs_per_s"] > 0 and r["cluster"]["workers"] == 2
    assert r["identical"] is True


@pytest.mark.slow
@pytest.mark.parametrize("loop", ["rclpy", "fastloop", "events"])
def test_pingpong_measures_and_reaps_its_child(loop):
    from benchmarks.pingpong import measure_pingpong
    r = measure_pingpong(300, loop, warmup=20, timeout=60.0)
    assert r["loop"] == loop and r["n"] == 300 and r["rate_hz"] > 0
    assert 0 < r["median_us"] <= r["p99_us"] <= r["max_us"]
    assert child_pids("benchmarks.pingpong") == []


@pytest.mark.slow
def test_bench_quick_json_is_one_object_on_stdout():
    code, out, err = run_cli(["bench", "--quick", "--json", "--steps", "200", "--mc-seeds", "2"])
    assert code == 0, err
    figures = json.loads(out)
    assert figures["quick"] is True
    assert set(figures["controller_step_us"]) == {"linear", "adaptive", "robust", "smc"}
    assert figures["offline_run"]["duration"] == 20.0 and figures["offline_run"]["best_s"] > 0
    assert {"local", "cluster"} <= set(figures["montecarlo"])
    assert "controller step, robust" in err             # the text lines went to stderr
