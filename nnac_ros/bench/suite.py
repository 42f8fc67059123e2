"""Every benchmark of ``nnac bench``, in one run: the figures as text lines and as one
JSON-able dict.

Order: the core and the bags (no ROS), Monte Carlo locally and on a 2-worker
LocalCluster, then (unless ``quick``) the ROS 2 network: the two ping-pongs, lockstep
robust 20 s without and with recording (each rate also as a ratio to the rclpy
ping-pong of the same run, the baseline of the performance issue), the launcher's
overhead, and one realtime run.
"""
from __future__ import annotations

import os
import platform


def run_suite(steps: int = 10000, quick: bool = False, mc_seeds: int = 40, say=print, progress=None,
              domain_id: int | None = None) -> dict:
    """Run the benchmarks; ``say(line)`` gets each figure as text, ``progress(done,
    total)`` the count of benchmarks done; the ROS ones in ``domain_id`` (default
    ``ROS_DOMAIN_ID``, else a free one each).  Returns every figure.

    Long because it is the suite's table of contents: one block per benchmark, each
    printing its lines, in the order ``nnac bench`` prints them."""
    from nnac_ros import __version__ as nnac_version
    from nnac_ros.bench import bags, core, network, pingpong, studies
    plan = ["controller", "offline", "decode", "analyze", "montecarlo"]
    if not quick:
        plan += ["pingpong rclpy", "pingpong fastloop", "pingpong events", "lockstep", "lockstep recorded",
                 "lockstep events", "lockstep events recorded", "realtime"]
    done = [0]

    def tick():
        done[0] += 1
        if progress:
            progress(done[0], len(plan))

    out: dict = {"nnac_ros": nnac_version, "python": platform.python_version(), "cpus": os.cpu_count(),
                 "machine": platform.machine(), "quick": quick}
    if progress:
        progress(0, len(plan))

    say("== core ==")
    out["controller_step_us"] = {}
    for mode in core.MODES:
        c = core.controller_step(mode, steps)
        out["controller_step_us"][mode] = {"median": c["median_us"], "p99": c["p99_us"]}
        say(f"controller step, {mode:8s}: median {c['median_us']:6.1f} us, p99 {c['p99_us']:6.1f} us")
    tick()
    off = core.offline_run("robust", 20.0)
    out["offline_run"] = off
    say(f"offline simulate, robust 20 s ({off['steps']} steps, plant included): best of 3 {off['best_s']:.3f} s "
        f"= {off['steps_per_s']:,.0f} steps/s")
    tick()

    say("== bags ==")
    d = bags.decode()
    out["bag_decode"] = d
    say(f"Float64 decoding (read_bag): {d['read_msgs_per_s']:,.0f} messages/s ({d['messages']:,} messages)")
    tick()
    a = bags.analyze()
    out["bag_analyze"] = a
    say(f"analysis of a 20 s bag of all topics, no plots: {a['analyze_s']:.3f} s ({a['messages']:,} messages)")
    tick()

    say("== Monte Carlo ==")
    mc = studies.montecarlo_rate(seeds=mc_seeds)
    out["montecarlo"] = mc
    say(f"montecarlo robust 20 s x {mc['seeds']} seeds, local pool of {mc['local']['jobs']}: "
        f"{mc['local']['runs_per_s']:.2f} runs/s")
    cl = mc["cluster"]
    if "skipped" in cl:
        say(f"montecarlo on a LocalCluster: skipped ({cl['skipped']})")
    else:
        say(f"montecarlo on a {cl['workers']}-worker LocalCluster (127.0.0.1): {cl['runs_per_s']:.2f} runs/s "
            f"(cluster start {cl['startup_s']:.2f} s not counted); rows identical to the local run: "
            f"{'yes' if mc['identical'] else 'NO'}")
    tick()
    if quick:
        return out

    say("== ROS 2 network ==")
    pp = {}
    for loop, label in (("rclpy", "rclpy SingleThreadedExecutor"), ("fastloop", "nnac FastLoop"),
                        ("events", "rclpy EventsExecutor")):
        pp[loop] = pingpong.measure_pingpong(5000, loop, domain_id=domain_id)
        say(f"Float64 ping-pong, 2 processes, {label}: {pp[loop]['rate_hz']:,.0f} round trips/s "
            f"(median {pp[loop]['median_us']:.0f} us)")
        tick()
    out["pingpong"] = pp
    base, fast = pp["rclpy"]["rate_hz"], pp["fastloop"]["rate_hz"]
    out["lockstep"] = {}
    for record in (False, True):
        r = network.lockstep(record, domain_id=domain_id)
        r["ratio_to_pingpong"] = r["steps_per_s"] / base
        r["ratio_to_fastloop_pingpong"] = r["steps_per_s"] / fast
        out["lockstep"]["with_recording" if record else "without_recording"] = r
        say(f"lockstep robust 20 s, {'with' if record else 'without'} recording: {r['steps_per_s']:,.0f} steps/s "
            f"= {r['ratio_to_pingpong']:.2f} x the rclpy ping-pong ({r['ratio_to_fastloop_pingpong']:.2f} x "
            f"FastLoop's); launcher {r['wall_s']:.2f} s wall for {r['stepping_s']:.2f} s of stepping "
            f"(overhead {r['overhead_s']:.2f} s)" + ("" if r["code"] == 0 else f"  [{r['reason']}]"))
        if "step_cost" in r:
            sc = r["step_cost"]
            say(f"  a step, {sc['period_mean_us']:.0f} us on average (median {sc['period_median_us']:.0f}); "
                f"FastLoop's round trip {1e6 / fast:.0f} us:")
            for seg in sc["segments"]:
                say(f"    {seg['segment']:<55} mean {seg['mean_us']:6.1f}  median {seg['median_us']:6.1f}  "
                    f"p90 {seg['p90_us']:6.1f} us" + ("" if seg["critical"] else "  (off the critical path)"))
        if record and r["code"] == 0:
            say(f"  recorder: {r['messages']:,} messages; per-step topics ({', '.join(r['per_step_topics'])}) "
                f"hold every step: {'yes' if not r['lost'] else 'NO: ' + ', '.join(r['lost'])}")
        tick()
    out["launch_overhead_s"] = out["lockstep"]["with_recording"]["overhead_s"]
    # the same two runs with the loop nodes on rclpy's public EventsExecutor (NNAC_EXECUTOR=events)
    out["lockstep_events"] = {}
    for record in (False, True):
        r = network.lockstep(record, executor="events", domain_id=domain_id)
        r.pop("step_cost", None)
        r["ratio_to_fastloop_pingpong"] = r["steps_per_s"] / fast
        key = "with_recording" if record else "without_recording"
        out["lockstep_events"][key] = r
        ours = out["lockstep"][key]["steps_per_s"]
        say(f"lockstep robust 20 s, {'with' if record else 'without'} recording, loop nodes on EventsExecutor: "
            f"{r['steps_per_s']:,.0f} steps/s against FastLoop's {ours:,.0f} ({r['steps_per_s'] / ours:.2f} x)"
            + ("" if r["code"] == 0 else f"  [{r['reason']}]"))
        tick()
    out["realtime"] = network.bench_realtime(1, out=say, domain_id=domain_id)
    tick()
    return out
