"""Micro-benchmark of the bag library (printed by ``nnac bench``)."""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from .reader import read_bag
from .writer import BagWriter, TopicInfo


def bench_decode(n: int = 1_000_000, topics: int = 25, repeats: int = 3) -> dict:
    """Write a bag of ``n`` Float64 messages and time :func:`read_bag` on it.

    Parameters
    ----------
    n : int
        Total messages, spread over ``topics`` Float64 topics with a common time base.
    topics : int
        Number of topics.
    repeats : int
        Reads timed; the best is reported.

    Returns
    -------
    dict
        ``messages``, ``topics``, ``bag_bytes``, ``write_s`` (vectorised table write),
        ``read_s`` (best of ``repeats``), ``read_msgs_per_s``, ``write_msgs_per_s``.
    """
    steps = max(1, n // topics)
    t = np.arange(steps, dtype=np.int64) * 1_000_000
    names = [f"/bench/x{i}" for i in range(topics)]
    cols = {name: np.sin(1e-9 * t + i) for i, name in enumerate(names)}
    with tempfile.TemporaryDirectory(prefix="nnac_bench_") as tmp:
        path = Path(tmp) / "bench"
        t0 = time.perf_counter()
        with BagWriter(path, [TopicInfo.float64(x) for x in names]) as bag:
            bag.write_float64_table(t, cols)
        write_s = time.perf_counter() - t0
        size = sum(f.stat().st_size for f in path.iterdir())
        best = float("inf")
        for _ in range(max(1, repeats)):
            t0 = time.perf_counter()
            data = read_bag(path)
            best = min(best, time.perf_counter() - t0)
        got = sum(len(s.values) for s in data.values())
        if got != steps * topics or not np.array_equal(data[names[-1]].values, cols[names[-1]]):
            raise RuntimeError("bench_decode: read back different data than written")
    return {"messages": got, "topics": topics, "bag_bytes": size, "write_s": write_s,
            "read_s": best, "read_msgs_per_s": got / best, "write_msgs_per_s": got / write_s}
