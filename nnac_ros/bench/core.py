"""The control core: one controller step, and a whole offline closed loop."""
from __future__ import annotations

import time

import numpy as np

MODES = ("linear", "adaptive", "robust", "smc")


def controller_step(mode: str = "robust", steps: int = 10000) -> dict:
    """Cost of one :meth:`Controller.step` [us], replaying the inputs of a simulated
    robust closed loop of ``steps`` steps: ``median_us``, ``p99_us``."""
    from nnac_ros.core import Scenario, simulate
    from nnac_ros.core.sim import build_controller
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
    return {"mode": mode, "steps": len(ys), "median_us": float(np.median(ts) * 1e6),
            "p99_us": float(np.percentile(ts, 99) * 1e6)}


def offline_run(scenario: str = "robust", duration: float = 20.0, repeats: int = 3) -> dict:
    """Wall time of :func:`nnac_ros.core.simulate` for ``duration`` s of ``scenario``
    (plant included, imports excluded): ``best_s`` of ``repeats``, ``steps``, ``steps_per_s``."""
    from nnac_ros.core import Scenario, simulate
    sc = Scenario.load(scenario)
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        res = simulate(sc, duration)
        times.append(time.perf_counter() - t0)
    best = min(times)
    return {"scenario": scenario, "duration": duration, "steps": res.steps, "best_s": best,
            "steps_per_s": res.steps / best, "runs_s": times}
