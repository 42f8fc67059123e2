"""The bag library: Float64 decoding, and the analysis of a whole run."""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np


def decode(n: int = 1_000_000, topics: int = 25, repeats: int = 3) -> dict:
    """Write a bag of ``n`` Float64 messages over ``topics`` topics (one vectorised table
    write) and time :func:`nnac_ros.bag.read_bag` on it.

    Returns ``messages``, ``topics``, ``bag_bytes``, ``write_s``, ``read_s`` (best of
    ``repeats``), ``read_msgs_per_s``, ``write_msgs_per_s``.
    """
    from nnac_ros.bag import BagWriter, TopicInfo, read_bag
    from nnac_ros.bag.messages import encode_float64_array
    steps = max(1, n // topics)
    t = np.arange(steps, dtype=np.int64) * 1_000_000
    names = [f"/bench/x{i}" for i in range(topics)]
    cols = {name: np.sin(1e-9 * t + i) for i, name in enumerate(names)}
    with tempfile.TemporaryDirectory(prefix="nnac_bench_") as tmp:
        path = Path(tmp) / "bench"
        t0 = time.perf_counter()
        with BagWriter(path, [TopicInfo.float64(x) for x in names]) as bag:   # one vectorised write, step-major
            times = np.repeat(t, topics)
            bag.write_many(names, np.tile(np.arange(topics), steps), times, times,
                           np.stack([encode_float64_array(c) for c in cols.values()], axis=1).reshape(-1))
        write_s = time.perf_counter() - t0
        size = sum(f.stat().st_size for f in path.iterdir())
        best = float("inf")
        for _ in range(max(1, repeats)):
            t0 = time.perf_counter()
            data = read_bag(path)
            best = min(best, time.perf_counter() - t0)
        got = sum(len(s.values) for s in data.values())
        if got != steps * topics or not np.array_equal(data[names[-1]].values, cols[names[-1]]):
            raise RuntimeError("bench decode: read back different data than written")
    return {"messages": got, "topics": topics, "bag_bytes": size, "write_s": write_s,
            "read_s": best, "read_msgs_per_s": got / best, "write_msgs_per_s": got / write_s}


def analyze(duration: float = 20.0, repeats: int = 3) -> dict:
    """Time :func:`nnac_ros.analysis.runs.analyze` (no plots) on a robust simulator bag of
    ``duration`` s with every topic.

    Returns ``steps``, ``messages``, ``bag_bytes``, ``analyze_s`` (best of ``repeats``),
    ``load_run_s`` (the alignment alone), ``metrics_s`` and ``msgs_per_s``.
    """
    from nnac_ros.analysis.runs import analyze as analyze_bag
    from nnac_ros.analysis.runs import load_run
    from nnac_ros.bag import bag_info, write_sim_bag
    from nnac_ros.core import Scenario, simulate
    res = simulate(Scenario.load("robust"), duration=duration)
    with tempfile.TemporaryDirectory(prefix="nnac_bench_analyze_") as tmp:
        path = write_sim_bag(Path(tmp) / "robust", res)
        info = bag_info(path)
        size = sum(f.stat().st_size for f in Path(path).iterdir())
        best_a = best_l = float("inf")
        for _ in range(max(1, repeats)):
            t0 = time.perf_counter()
            m = analyze_bag(path)
            best_a = min(best_a, time.perf_counter() - t0)
            t0 = time.perf_counter()
            load_run(path)
            best_l = min(best_l, time.perf_counter() - t0)
    if m["iae"] != res.metrics["iae"]:
        raise RuntimeError("bench analyze: analyze disagrees with the simulator")
    return {"steps": res.steps, "messages": info.message_count, "bag_bytes": size, "analyze_s": best_a,
            "load_run_s": best_l, "metrics_s": max(0.0, best_a - best_l), "msgs_per_s": info.message_count / best_a}
