"""Per-step timestamps on the lockstep loop's critical path: where a step's time goes.

With ``NNAC_STEP_STAMPS=DIR`` in its environment (:data:`nnac_ros.runtime.settings.STEP_STAMPS`:
``nnac launch --step-stamps DIR`` sets it), the plant and the controller stamp fixed
points of each lockstep step (``time.perf_counter_ns``: ``CLOCK_MONOTONIC``, one clock for
every process of the host, so stamps of two processes subtract) into a preallocated array,
and write ``DIR/<node>.npy`` at exit.  Without it nothing is stamped (one ``None`` check per
point).  :func:`segments` turns the two files into the step's segments, which add up to
the step period; ``nnac bench`` prints them beside a ping-pong of the same run.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from nnac_ros.runtime import settings

STAMPS_VAR = settings.STEP_STAMPS.name

#: the points each node stamps, in the order a step passes them
PLANT_POINTS = ("u_wake", "integrated", "y_out", "clock_out", "record_out")
CONTROLLER_POINTS = ("y_wake", "step_start", "law_done", "u_out", "record_out")

#: the step's critical path, y_k published to y_(k+1) published: (label, (node, point, step
#: offset) from, to); consecutive, so the segments add up to the period
CRITICAL_PATH = (
    ("y delivery: plant publish -> controller callback", ("plant", "y_out", 0), ("controller", "y_wake", 0)),
    ("controller: queue (waits for the reference)", ("controller", "y_wake", 0), ("controller", "step_start", 0)),
    ("controller: the law (core step)", ("controller", "step_start", 0), ("controller", "law_done", 0)),
    ("controller: u publish", ("controller", "law_done", 0), ("controller", "u_out", 0)),
    ("u delivery: controller publish -> plant callback", ("controller", "u_out", 0), ("plant", "u_wake", 0)),
    ("plant: take u, integrate (RK4)", ("plant", "u_wake", 0), ("plant", "integrated", 0)),
    ("plant: y publish", ("plant", "integrated", 0), ("plant", "y_out", 1)),
)
#: off the critical path, measured too
SIDE = (("controller: record publish (after u)", ("controller", "u_out", 0), ("controller", "record_out", 0)),
        ("plant: /clock publish (after y)", ("plant", "y_out", 1), ("plant", "clock_out", 1)),
        ("plant: record publish (after /clock)", ("plant", "clock_out", 1), ("plant", "record_out", 0)))


class StepStamps:
    """Stamps of ``points`` for steps 0 .. capacity-1 (later steps are not stamped)."""

    def __init__(self, path: Path, points: tuple[str, ...], capacity: int):
        self.path = Path(path)
        self.points = {p: i for i, p in enumerate(points)}
        self.a = np.zeros((capacity, len(points)), dtype=np.int64)
        self._now = time.perf_counter_ns

    def mark(self, k: int, point: str) -> None:
        if 0 <= k < len(self.a):
            self.a[k, self.points[point]] = self._now()

    def save(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        np.save(self.path, self.a)


def from_env(node: str, points: tuple[str, ...], steps: int | None, environ=None) -> StepStamps | None:
    """The node's stamps when ``$NNAC_STEP_STAMPS`` names a directory (and the run has a
    length), else None."""
    d = settings.step_stamps(environ)
    if d is None or not steps:
        return None
    return StepStamps(Path(d) / f"{node}.npy", points, int(steps) + 1)


def load(directory) -> dict[str, dict[str, np.ndarray]]:
    """``{"plant": {point: stamps [ns]}, "controller": {...}}`` from a stamps directory."""
    out = {}
    for node, points in (("plant", PLANT_POINTS), ("controller", CONTROLLER_POINTS)):
        a = np.load(Path(directory) / f"{node}_node.npy")
        out[node] = {p: a[:, i] for i, p in enumerate(points)}
    return out


def segments(stamps: dict, skip: int = 100) -> dict:
    """Mean, median and p90 [us] of every segment over the steps stamped at both ends (the
    first and last ``skip`` steps left out: start-up and end), and the period's; over steps
    stamped at every point the critical segments' means add up to the mean period."""
    n = min(len(v) for node in stamps.values() for v in node.values()) - 1
    ks = np.arange(skip, max(skip, n - skip))

    def at(end):
        node, point, off = end
        return stamps[node][point][ks + off].astype(np.float64)
    rows = []
    for label, a, b in CRITICAL_PATH + SIDE:
        ta, tb = at(a), at(b)
        ok = (ta > 0) & (tb > 0)
        d = (tb - ta)[ok] / 1e3
        rows.append({"segment": label, "critical": (label, a, b) in CRITICAL_PATH,
                     "mean_us": float(np.mean(d)) if d.size else None,
                     "median_us": float(np.median(d)) if d.size else None,
                     "p90_us": float(np.percentile(d, 90)) if d.size else None, "steps": int(d.size)})
    y0, y1 = at(("plant", "y_out", 0)), at(("plant", "y_out", 1))
    period = (y1 - y0)[(y0 > 0) & (y1 > 0)] / 1e3
    return {"segments": rows, "period_median_us": float(np.median(period)) if period.size else None,
            "period_mean_us": float(np.mean(period)) if period.size else None, "steps": int(period.size)}
