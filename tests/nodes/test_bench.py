"""``nnac bench`` and the benchmarks of :mod:`nnac_ros.bench`: they ship with the package
and run from outside a checkout; each benchmark returns its figures (no speed is
asserted); the ping-pong children are reaped."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

from helpers import child_pids, run_cli

ROOT = Path(__file__).resolve().parents[2]


def test_the_benchmarks_are_part_of_the_installed_package():
    import nnac_ros.bench
    find = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]["find"]
    assert "nnac_ros*" in find["include"]
    here = Path(nnac_ros.bench.__file__).resolve().parent
    assert (here / "floor.py").is_file() and (here / "plain_rclpy_plant.py").is_file()


@pytest.mark.slow
def test_bench_floor_runs_from_outside_a_checkout(tmp_path):
    """``nnac bench floor --runs 1`` from an empty folder, with nothing of the checkout on
    the path: CI installs the package without -e, so this runs the installed copy."""
    nnac = shutil.which("nnac", path=os.path.dirname(sys.executable)) or shutil.which("nnac")
    assert nnac, "the nnac console script is not installed"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    p = subprocess.run([nnac, "bench", "floor", "--runs", "1", "--duration", "0.5", "--json"], cwd=tmp_path,
                       env=env, capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stdout + p.stderr
    rows = json.loads(p.stdout)["rows"]
    assert len(rows) == 1 and rows[0]["ticks"] == 250
    assert "Td = 2 ms" in p.stderr and "Traceback" not in p.stderr


def test_core_and_bag_benchmarks_return_their_figures():
    from nnac_ros.bench import bags, core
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
    from nnac_ros.bench import studies
    r = studies.montecarlo_rate(seeds=2, duration=0.5, jobs=2)
    assert r["local"]["runs_per_s"] > 0 and r["cluster"]["runs_per_s"] > 0 and r["cluster"]["workers"] == 2
    assert r["identical"] is True


@pytest.mark.slow
@pytest.mark.parametrize("loop", ["rclpy", "fastloop", "events"])
def test_pingpong_measures_and_reaps_its_child(loop):
    from nnac_ros.bench.pingpong import measure_pingpong
    r = measure_pingpong(300, loop, warmup=20, timeout=60.0)
    assert r["loop"] == loop and r["n"] == 300 and r["rate_hz"] > 0
    assert 0 < r["median_us"] <= r["p99_us"] <= r["max_us"]
    assert child_pids("nnac_ros.bench.pingpong") == []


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
