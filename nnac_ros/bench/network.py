"""The node network: lockstep steps/s with and without recording, the launcher's
overhead, and realtime runs (``nnac bench realtime``)."""
from __future__ import annotations

import shutil
import tempfile

import numpy as np

from nnac_ros.bench._proc import busy_loops

#: per-step topics whose message count must equal the plant's steps in a whole recording
PER_STEP_TOPICS = ("/y", "/u", "/plant/record", "/plant/delta")


def lockstep(record: bool, scenario: str = "robust", duration: float = 20.0, executor: str | None = None,
             domain_id: int | None = None) -> dict:
    """One lockstep run through :class:`nnac_ros.ros.launch.Launcher` (in ``domain_id``, else as
    the launcher picks: ``ROS_DOMAIN_ID``, else a free one); ``executor="events"``: the loop
    nodes on rclpy's ``EventsExecutor`` (``nnac launch --executor``), for comparison.

    Returns ``code``, ``reason``, ``steps``, ``steps_per_s`` (the plant's stepping rate),
    ``stepping_s`` (the plant's wall time from step 0 to the last), ``wall_s`` (the
    launcher's, processes started to processes ended), ``overhead_s`` (their difference:
    start-up, discovery, readiness, flushes, the recorder's catch-up, shutdown) and, when
    recording, ``messages`` and ``lost`` (per-step topics whose count is not the steps);
    ``timing``: where the wall time went, per node and phase (:func:`nnac_ros.ros.launch.run_timing`);
    ``step_cost``: where a step's time went, segment by segment of the loop's critical path
    (:func:`nnac_ros.runtime.stepstamps.segments`; the stamps are cheap beside a step).
    """
    from nnac_ros.core import Scenario
    from nnac_ros.ros.launch import Launcher
    from nnac_ros.runtime import stepstamps
    with tempfile.TemporaryDirectory(prefix="nnac_bench_lock_") as tmp:
        la = Launcher(Scenario.load(scenario), "lockstep", duration, bag=f"{tmp}/run", record=record,
                      domain_id=domain_id, executor=executor, step_stamps=f"{tmp}/stamps")
        res = la.run()
        s = res.summary
        stepping = float(s.get("wall", float("nan")))
        out = {"record": record, "executor": executor or "fastloop", "code": res.code, "reason": res.reason,
               "steps": int(s.get("steps", 0)), "steps_per_s": float(s.get("steps_per_s", 0.0)),
               "stepping_s": stepping, "wall_s": res.wall_s,
               "overhead_s": res.wall_s - stepping, "timing": res.timing}
        if res.code == 0:
            out["step_cost"] = stepstamps.segments(stepstamps.load(f"{tmp}/stamps"))
        if record and res.code == 0:
            from nnac_ros.bag import bag_info
            info = bag_info(res.bag)
            topics = [t for t in PER_STEP_TOPICS if t in info.topics]
            out["messages"] = info.message_count
            out["per_step_topics"] = topics
            out["lost"] = [t for t in topics if info.topics[t].count != out["steps"]]
    return out


#: the longest floor measurement ``bench_realtime`` makes beside its runs [s]
FLOOR_S = 10.0


def _load(scenario: str, td: float | None):
    from nnac_ros.core import Scenario
    sc = Scenario.load(scenario)
    if td is not None:
        sc.set(f"all.td={td!r}")
    return sc


def bench_realtime(runs: int, load: int = 0, scenario: str = "robust", duration: float = 20.0,
                   record: bool = True, priority: str | None = None, out=print, progress=None,
                   td: float | None = None, floor: bool = True, domain_id: int | None = None) -> dict:
    """``runs`` realtime runs of ``scenario`` (recorded unless ``record`` is False) at the
    period ``td`` (default: the scenario's), with ``load`` busy-loop processes competing
    for the cores; per run and in total: survived, fresh u, longest stale run, sampling
    error p99, y -> u latency p99, and the plant's and the controller's CPU per step (user +
    system time of the process from step 0 to its end, over the steps: ``row["cpu"]``,
    ``total["cpu_per_step_us_median"]``).  ``priority``: ``nnac launch --priority`` (the
    floor is measured at the same).  With ``floor`` (default), the machine's floor
    (:func:`nnac_ros.bench.floor.measure_floor`, ``min(duration, FLOOR_S)`` s at the same
    period and load, before the runs) is printed beside the totals, with the differences
    (``total["floor"]``, ``total["vs_floor"]``).  Every process runs in ``domain_id`` (default
    ``ROS_DOMAIN_ID``, else a free one per run)."""
    from nnac_ros.interface import PLANT_NODE
    from nnac_ros.ros.launch import Launcher
    sc0 = _load(scenario, td)     # a bad scenario or period fails before anything starts
    period = float(sc0.params()[PLANT_NODE]["td"])
    rows = []
    fl = None
    hogs = busy_loops(load)
    try:
        if floor:
            from nnac_ros.bench.floor import floor_line, measure_floor
            fl = measure_floor(period, min(duration, FLOOR_S), priority=priority or "nice", domain_id=domain_id)
            out(floor_line(fl))
        with tempfile.TemporaryDirectory(prefix="nnac_bench_rt_") as tmp:
            for i in range(runs):
                res = Launcher(_load(scenario, td), "realtime", duration, bag=f"{tmp}/run{i}", record=record,
                               priority=priority, domain_id=domain_id).run()
                rows.append(_row(i, runs, res, out))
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
             "td_ms": period * 1e3,
             "survived": sum(r["survived"] for r in rows), "fresh_pct_median": med("fresh_pct"),
             "fresh_pct_min": min((r["fresh_pct"] for r in rows if r.get("fresh_pct") is not None), default=None),
             "longest_stale_run_max": max((r["longest_stale_run"] or 0 for r in rows), default=0),
             "sampling_error_p99_ms_median": med("sampling_error_p99_ms"),
             "latency_p99_ms_median": med("latency_p99_ms"), "rows": rows,
             "cpu_per_step_us_median": {n: float(np.median(v)) for n, v in _cpu_columns(rows).items()}}
    out(f"realtime {scenario} {duration:g} s at Td = {period * 1e3:g} ms, {'with' if record else 'without'} "
        f"recording, load {load}: "
        f"survived {total['survived']}/{runs}; fresh u median {_f(total['fresh_pct_median'], 2)} % "
        f"(min {_f(total['fresh_pct_min'], 2)}); longest stale run {total['longest_stale_run_max']}; "
        f"sampling error p99 median {_f(total['sampling_error_p99_ms_median'], 3)} ms; latency p99 median "
        f"{_f(total['latency_p99_ms_median'], 3)} ms; CPU per step median "
        + (", ".join(f"{n} {v:.0f} us" for n, v in total["cpu_per_step_us_median"].items()) or "n/a"))
    if fl is not None:
        total["floor"] = fl
        total["vs_floor"] = vs = {
            "fresh_pct_minus_answered_pct": total["fresh_pct_median"] - fl["answered_pct"],
            "latency_p99_minus_rtt_p99_ms": total["latency_p99_ms_median"] - fl["rtt_p99_ms"],
            "sampling_error_p99_minus_sleep_late_p99_ms": total["sampling_error_p99_ms_median"]
            - fl["sleep_late_p99_ms"]}
        out(f"beside the floor (same run, Td = {period * 1e3:g} ms): fresh u {_f(total['fresh_pct_median'], 2)} % vs "
            f"answered {fl['answered_pct']:.2f} % ({_d(vs['fresh_pct_minus_answered_pct'], 2)} points); latency p99 "
            f"{_f(total['latency_p99_ms_median'], 3)} vs round trip p99 {fl['rtt_p99_ms']:.3f} ms "
            f"({_d(vs['latency_p99_minus_rtt_p99_ms'], 3)} ms); sampling error p99 "
            f"{_f(total['sampling_error_p99_ms_median'], 3)} vs sleep loop late p99 {fl['sleep_late_p99_ms']:.3f} ms "
            f"({_d(vs['sampling_error_p99_minus_sleep_late_p99_ms'], 3)} ms)")
    return total


def _row(i: int, runs: int, res, out) -> dict:
    """Run ``i``'s figures from its :class:`~nnac_ros.ros.launch.LaunchResult`, printed in one line."""
    from nnac_ros.interface import EXIT_DIVERGED
    s = res.summary
    row = {"run": i, "code": res.code, "survived": res.code == 0,
           "diverged": res.code == EXIT_DIVERGED, "reason": res.reason,
           **{k: s.get(k) for k in ("steps", "fresh_pct", "longest_stale_run", "safe",
                                    "sampling_error_p99_ms", "sampling_error_max_ms",
                                    "latency_median_ms", "latency_p99_ms", "period_max_ms")}}
    row["cpu"] = res.cpu
    verdict = "survived" if row["survived"] else ("DIVERGED" if row["diverged"] else "FAILED")
    out(f"realtime run {i + 1}/{runs}: {verdict}, fresh u {_f(row['fresh_pct'], 2)} %, longest stale "
        f"run {row['longest_stale_run']}, sampling error p99 {_f(row['sampling_error_p99_ms'], 3)} ms "
        f"(max {_f(row['sampling_error_max_ms'], 2)}), latency p99 {_f(row['latency_p99_ms'], 3)} ms"
        + _cpu_text(res.cpu) + ("" if row["survived"] else f"  [{res.reason}]"))
    return row


def _cpu_text(cpu: dict) -> str:
    """``; CPU per step plant_node 210 us (user 170, system 40; loop 150, dds reception 30,
    dds other 5, other 25), ...`` of one run."""
    if not cpu:
        return ""
    def threads(c):
        t = c.get("threads_us")
        return "; " + ", ".join(f"{g} {v:.0f}" for g, v in t.items()) if t else ""

    return "; CPU per step " + ", ".join(f"{n} {c['per_step_us']:.0f} us (user {c['user_us']:.0f}, system "
                                         f"{c['system_us']:.0f}{threads(c)})" for n, c in sorted(cpu.items()))


def _cpu_columns(rows: list) -> dict:
    """Per loop node, its CPU per step [us] in each run that has one."""
    out: dict = {}
    for r in rows:
        for n, c in sorted((r.get("cpu") or {}).items()):
            out.setdefault(n, []).append(c["per_step_us"])
    return out


def _d(v, nd: int) -> str:
    return "n/a" if v is None or v != v else f"{v:+.{nd}f}"


def _f(v, nd: int) -> str:
    return "n/a" if v is None or v != v else f"{v:.{nd}f}"
