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
        res = Launcher(Scenario.load("robust"), "realtime", 20.0, bag=f"{tmp}/rt", record=True).run()
        s = res.summary
        if "fresh_pct" in s:
            print(f"realtime network, robust 20 s: fresh u {s['fresh_pct']:.2f} % of steps, period median "
                  f"{s['period_median_ms']:.3f} ms, p99 {s['period_p99_ms']:.3f} ms, max {s['period_max_ms']:.3f} ms, "
                  f"p99 |period - 2 ms| {s['period_p99_error_ms']:.3f} ms" + ("" if res.code == 0 else f"  [{res.reason}]"))
        else:
            print(f"realtime network: {res.reason}")
