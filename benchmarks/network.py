"""The node network: lockstep steps/s with and without recording, the launcher's
overhead, and realtime runs (``nnac bench realtime``)."""
from __future__ import annotations

import shutil
import tempfile

import numpy as np

from ._proc import busy_loops

#: per-step topics whose message count must equal the plant's steps in a whole recording
PER_STEP_TOPICS = ("/y", "/u", "/plant/record", "/plant/delta")


def lockstep(record: bool, scenario: str = "robust", duration: float = 20.0) -> dict:
    """One lockstep run through :class:`nnac_ros.launch.Launcher`.

    Returns ``code``, ``reason``, ``steps``, ``steps_per_s`` (the plant's stepping rate),
    ``stepping_s`` (the plant's wall time from step 0 to the last), ``wall_s`` (the
    launcher's, processes started to processes ended), ``overhead_s`` (their difference:
    start-up, discovery, readiness, flushes, the recorder's catch-up, shutdown) and, when
    recording, ``messages`` and ``lost`` (per-step topics whose count is not the steps).
    """
    from nnac_ros.core import Scenario
    from nnac_ros.launch import Launcher
    with tempfile.TemporaryDirectory(prefix="nnac_bench_lock_") as tmp:
        res = Launcher(Scenario.load(scenario), "lockstep", duration, bag=f"{tmp}/run", record=record).run()
        s = res.summary
        stepping = float(s.get("wall", float("nan")))
        out = {"record": record, "code": res.code, "reason": res.reason, "steps": int(s.get("steps", 0)),
               "steps_per_s": float(s.get("steps_per_s", 0.0)), "stepping_s": stepping, "wall_s": res.wall_s,
               "overhead_s": res.wall_s - stepping}
        if record and res.code == 0:
            from nnac_ros.bag import bag_info
            info = bag_info(res.bag)
            topics = [t for t in PER_STEP_TOPICS if t in info.topics]
            out["messages"] = info.message_count
            out["per_step_topics"] = topics
            out["lost"] = [t for t in topics if info.topics[t].count != out["steps"]]
    return out


def bench_realtime(runs: int, load: int = 0, scenario: str = "robust", duration: float = 20.0,
                   record: bool = True, priority: str | None = None, out=print, progress=None) -> dict:
    """``runs`` realtime runs of ``scenario`` (recorded unless ``record`` is False), with
    ``load`` busy-loop processes competing for the cores; per run and in total: survived,
    fresh u, longest stale run, sampling error p99, y -> u latency p99."""
    from nnac_ros.core import Scenario
    from nnac_ros.interface import EXIT_DIVERGED
    from nnac_ros.launch import Launcher
    Scenario.load(scenario)     # a bad scenario fails before anything starts
    rows = []
    hogs = busy_loops(load)
    try:
        with tempfile.TemporaryDirectory(prefix="nnac_bench_rt_") as tmp:
            for i in range(runs):
                res = Launcher(Scenario.load(scenario), "realtime", duration, bag=f"{tmp}/run{i}", record=record,
                               priority=priority).run()
                s = res.summary
                row = {"run": i, "code": res.code, "survived": res.code == 0,
                       "diverged": res.code == EXIT_DIVERGED, "reason": res.reason,
                       **{k: s.get(k) for k in ("steps", "fresh_pct", "longest_stale_run", "safe",
                                                "sampling_error_p99_ms", "sampling_error_max_ms",
                                                "latency_median_ms", "latency_p99_ms", "period_max_ms")}}
                rows.append(row)
                verdict = "survived" if row["survived"] else ("DIVERGED" if row["diverged"] else "FAILED")
                out(f"realtime run {i + 1}/{runs}: {verdict}, fresh u {_f(row['fresh_pct'], 2)} %, longest stale "
                    f"run {row['longest_stale_run']}, sampling error p99 {_f(row['sampling_error_p99_ms'], 3)} ms "
                    f"(max {_f(row['sampling_error_max_ms'], 2)}), latency p99 {_f(row['latency_p99_ms'], 3)} ms"
                    + ("" if row["survived"] else f"  [{res.reason}]"))
                if progress:
                    progress(i + 1, runs)
                shutil.rmtree(f"{tmp}/run{i}", ignore_errors=True)
    finally:
        for h in hogs:
            h.kill()
            h.wait()

    def med(key):
        v = [r[key] for r in rows if r.get(key) is not None]
        return float(np.median(v)) if v else float("nan")

    total = {"scenario": scenario, "runs": runs, "load": load, "recording": record, "duration": duration,
             "survived": sum(r["survived"] for r in rows), "fresh_pct_median": med("fresh_pct"),
             "fresh_pct_min": min((r["fresh_pct"] for r in rows if r.get("fresh_pct") is not None), default=None),
             "longest_stale_run_max": max((r["longest_stale_run"] or 0 for r in rows), default=0),
             "sampling_error_p99_ms_median": med("sampling_error_p99_ms"),
             "latency_p99_ms_median": med("latency_p99_ms"), "rows": rows}
    out(f"realtime {scenario} {duration:g} s, {'with' if record else 'without'} recording, load {load}: "
        f"survived {total['survived']}/{runs}; fresh u median {_f(total['fresh_pct_median'], 2)} % "
        f"(min {_f(total['fresh_pct_min'], 2)}); longest stale run {total['longest_stale_run_max']}; "
        f"sampling error p99 median {_f(total['sampling_error_p99_ms_median'], 3)} ms; latency p99 median "
        f"{_f(total['latency_p99_ms_median'], 3)} ms")
    return total


def _f(v, nd: int) -> str:
    return "n/a" if v is None or v != v else f"{v:.{nd}f}"
