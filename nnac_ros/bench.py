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


def _busy_loops(k: int) -> list:
    """K processes that keep a core busy (normal priority), killed by the caller and
    with the parent (PR_SET_PDEATHSIG)."""
    import subprocess
    import sys

    from .launch import _pre_exec
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL,
                             preexec_fn=_pre_exec("normal")) for _ in range(k)]


def bench_realtime(runs: int, load: int = 0, scenario: str = "robust", duration: float = 20.0,
                   record: bool = True, priority: str | None = None, out=print) -> dict:
    """N realtime runs of ``scenario`` (recorded unless ``record`` is False), with ``load``
    busy-loop processes competing for the cores; per run and in total: survived,
    fresh u, longest stale run, sampling error p99, y -> u latency p99."""
    import tempfile

    from .core import Scenario
    from .launch import EXIT_DIVERGED, Launcher
    Scenario.load(scenario)     # a bad scenario fails before anything starts
    rows = []
    hogs = _busy_loops(load)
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
                out(f"run {i + 1}/{runs}: {'survived' if row['survived'] else ('DIVERGED' if row['diverged'] else 'FAILED')}"
                    f", fresh u {_f(row['fresh_pct'], 2)} %, longest stale run {row['longest_stale_run']}, "
                    f"sampling error p99 {_f(row['sampling_error_p99_ms'], 3)} ms (max {_f(row['sampling_error_max_ms'], 2)}),"
                    f" latency p99 {_f(row['latency_p99_ms'], 3)} ms"
                    + ("" if row["survived"] else f"  [{res.reason}]"))
                import shutil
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


def run_bench(args) -> int:
    from .core import Scenario, simulate
    if getattr(args, "what", "all") == "realtime":
        import json
        t = bench_realtime(args.runs, args.load, args.scenario, args.duration, not args.no_bag)
        if args.json:
            print(json.dumps(t, indent=2))
        return 0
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
    print("== bags ==")
    from .bag.bench import bench_decode
    d = bench_decode()
    print(f"Float64 decoding (read_bag): {d['read_msgs_per_s']:,.0f} messages/s "
          f"({d['messages']:,} messages)")
    try:
        from .analysis import bench_analyze
        a = bench_analyze()
        print(f"analysis of a 20 s bag of all topics, no plots: {a['analyze_s']:.3f} s ({a['messages']:,} messages)")
    except ImportError:
        pass
    if args.quick:
        return 0
    print("== ROS 2 network ==")
    _bench_network()
    return 0


def _bench_network() -> None:
    """Lockstep steps/s with and without the recorder, the ping-pong floor measured in
    the same run, and the realtime figures of 20 s."""
    import tempfile

    from .core import Scenario
    from .launch import Launcher
    from .ros.pingpong import measure_pingpong
    pp = measure_pingpong(5000, "single")
    print(f"plain rclpy Float64 ping-pong (SingleThreadedExecutor, 2 processes): {pp['rate_hz']:,.0f} round trips/s")
    with tempfile.TemporaryDirectory() as tmp:
        for record in (False, True):
            res = Launcher(Scenario.load("robust"), "lockstep", 20.0, bag=f"{tmp}/lock{record}",
                           record=record).run()
            s = res.summary
            rate = s.get("steps_per_s", 0.0)
            print(f"lockstep network, robust 20 s, {'with' if record else 'without'} recorder: "
                  f"{rate:,.0f} steps/s ({s.get('wall', 0):.2f} s wall) = {rate / pp['rate_hz']:.2f} of ping-pong"
                  + ("" if res.code == 0 else f"  [{res.reason}]"))
            if record and res.code == 0:
                from .bag import bag_info
                info = bag_info(res.bag)
                lost = [t for t in ("/y", "/u", "/plant/delta") if info.topics[t].count != s.get("steps")]
                print(f"  recorder: {info.message_count:,} messages, per-step topics equal the plant's "
                      f"{int(s.get('steps', 0))} steps: {'yes' if not lost else 'NO: ' + ', '.join(lost)}")
    bench_realtime(1)
