"""``nnac bench``: benchmarks that print figures (no pass/fail)."""
from __future__ import annotations

import time

import numpy as np


def _controller_cost(mode: str, steps: int) -> tuple[float, float]:
    """Median and p99 cost [us] of one controller step, replaying a recorded closed loop."""
    from .core import Scenario, simulate
    from .core.sim import build_controller
    sc = Scenario.load("robust")
    run = simulate(sc, duration=steps * sc.params()["plant_node"]["td"])
    ys = [float(v) for v in run.y]
    refs = [tuple(map(float, r)) for r in run.ref]
    ctrl = build_controller(Scenario.load("robust", [f"controller_node.mode={mode}"]).params()["controller_node"])
    pc = time.perf_counter
    ts = np.empty(len(ys))
    for k in range(len(ys)):
        t0 = pc()
        ctrl.step(ys[k], refs[k])
        ts[k] = pc() - t0
    return float(np.median(ts) * 1e6), float(np.percentile(ts, 99) * 1e6)


def run_bench(args) -> int:
    from .core import Scenario, simulate
    print("== core ==")
    for mode in ("linear", "adaptive", "robust", "smc"):
        med, p99 = _controller_cost(mode, args.steps)
        print(f"controller step, {mode:8s}: median {med:6.1f} us, p99 {p99:6.1f} us")
    sc = Scenario.load("robust")
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        res = simulate(sc)
        times.append(time.perf_counter() - t0)
    best = min(times)
    print(f"offline simulator, robust 20 s ({res.steps} steps, plant included): best of 3 {best:.3f} s "
          f"= {res.steps / best:,.0f} steps/s")
    extra = getattr(run_bench, "extra", [])
    for fn in extra:
        fn(args)
    return 0
