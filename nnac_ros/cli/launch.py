"""``nnac launch``: the command line of the launcher (:class:`nnac_ros.ros.launch.Launcher`).

Its flags and their checks, the progress it shows, and the lines a finished run prints:
the headline (the plant's figures, the realtime timing, the run's result from its bag or,
without one, from the nodes' SUMMARY lines), ``--timing``'s lines and the last line.
Registered into the ``nnac`` CLI by :func:`register`.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from nnac_ros import interface
from nnac_ros.core.scenario import Scenario
from nnac_ros.interface import EXIT_DIVERGED, EXIT_FOREIGN, EXIT_NO_INPUT, EXIT_OK, UsageError
from nnac_ros.ros import launch
from nnac_ros.ros.launch import NICED_NODES, Launcher, LaunchResult, say
from nnac_ros.runtime import args as cliargs
from nnac_ros.runtime import settings
from nnac_ros.runtime.env import DISCOVERY_RANGE_VAR, DOMAIN_ID_VAR


def timing_lines(t: dict) -> list[str]:
    """``nnac launch --timing``: one line per node and one for the run."""
    def f(d, k, label):
        return f"{label} {d[k]:.2f} s" if d.get(k) is not None else None

    out = []
    for name, d in t.get("nodes", {}).items():
        parts = [f(d, "spawn", "spawned at"), f(d, "first_log", "first log line"), f(d, "rclpy_up", "rclpy up"),
                 f(d, "waiting", "waiting for inputs"), f(d, "ready", "ready"), f(d, "step0", "step 0"),
                 f(d, "barrier_s", "barrier"), f(d, "stepping_s", "stepping"), f(d, "exit", "exit")]
        out.append(f"timing {name}: " + ", ".join(p for p in parts if p) + " (since its process start)")
    run = [f(t, "to_step0_s", "to step 0"), f(t, "stepping_s", "stepping"), f(t, "stop_s", "stop"),
           f(t, "recorder_final_s", "recorder's finalisation"), f(t, "total_s", "total")]
    out.append("timing run: " + ", ".join(p for p in run if p) + " (wall)")
    return out


#: the metrics a node's SUMMARY may carry for a run without a bag
RESULT_KEYS = ("rms_e_last5", "max_abs_e_last5", "tv_u", "max_abs_u")


def headline(res: LaunchResult, record: bool) -> list[str]:
    """What a finished run shows: the plant's figures, the realtime timing, the run's
    metrics from its bag, and how to look further."""
    s = res.summary
    out = []
    if s:
        out.append(f"plant: {int(s.get('steps', 0))} steps, t = {s.get('t', 0):.3f} s simulated in "
                   f"{s.get('wall', 0):.2f} s wall ({s.get('steps_per_s', 0):,.0f} steps/s)")
    if "fresh_pct" in s:
        out.append(f"timing: fresh u {s['fresh_pct']:.2f} % of steps, longest stale run "
                   f"{int(s.get('longest_stale_run', 0))}, safe input {int(s.get('safe', 0))} steps; sampling error "
                   f"p99 {s.get('sampling_error_p99_ms', float('nan')):.3f} ms (max "
                   f"{s.get('sampling_error_max_ms', float('nan')):.3f}); y->u latency median "
                   f"{s.get('latency_median_ms', float('nan')):.3f} ms, "
                   f"p99 {s.get('latency_p99_ms', float('nan')):.3f} ms")
        if s.get("ages"):
            out[-1] += "; u ages (periods:steps) " + ",".join(f"{a}:{n}" for a, n in s["ages"].items())
        loop = sorted({p for n, p in res.priorities.items() if n in NICED_NODES})
        if loop:
            out[-1] += f"; loop nodes: {', '.join(loop)}"
    if record and res.bag and res.code in (EXIT_OK, EXIT_DIVERGED, EXIT_NO_INPUT, EXIT_FOREIGN):
        try:
            from nnac_ros.analysis.runs import analyze
            m = analyze(res.bag)
        except Exception as exc:  # noqa: BLE001  (the headline must not hide the run's own result)
            out.append(f"metrics: bag not analysable ({exc})")
        else:
            if m.get("diverged"):
                out.append(f"result: diverged at t = {m['diverged_at']:.3f} s")
            elif res.code != EXIT_OK:
                out.append(f"result: the run ended early at t = {s.get('t', float('nan')):.3f} s: {res.reason}")
            else:
                out.append(_tracked_line(m))
            out.append(f"analyse: nnac analyze {res.bag} --plots {res.bag}/plots"
                       + (f"   (exact offline replay: nnac analyze {res.bag} --replay)" if s else ""))
    elif not record and s:
        out.append(_result_without_bag(res))
    return out


def _g(v) -> str:
    """A metric for the headline; ``n/a`` where the bag gave none (e.g. a recorder that
    missed samples)."""
    return "n/a" if v is None else f"{v:.4g}"


def _tracked_line(m: dict) -> str:
    """``result: tracked; RMS(e) ...``: the headline of a run that ended well, from the bag's
    metrics or, without a bag, the plant's SUMMARY (the same definitions and samples)."""
    from nnac_ros.core.metrics import last5_scope
    w = m.get("last5_scope") or last5_scope(m)
    return (f"result: tracked; RMS(e) {w} {_g(m.get('rms_e_last5'))}, max |e| {w} {_g(m.get('max_abs_e_last5'))}, "
            f"TV(u) {_g(m.get('tv_u'))}, max |u| {_g(m.get('max_abs_u'))}")


def _result_without_bag(res: LaunchResult) -> str:
    """The result line of a run without a bag: the verdict from the plant's end, and the
    metrics where a node's SUMMARY carries them (:data:`RESULT_KEYS`: the plant's, when
    no recorder runs, :class:`~nnac_ros.core.metrics.RunningMetrics`), the line of a
    recorded run; else says what it cannot compute."""
    s = res.summary
    m = next((sm for sm in res.summaries.values() if all(k in sm for k in RESULT_KEYS)), None)
    if res.code == EXIT_OK and m is not None:
        return _tracked_line(m)
    if res.code == EXIT_DIVERGED:
        head = f"result: diverged ({res.reason})"
    elif res.code != EXIT_OK:
        head = f"result: the run ended early at t = {s.get('t', float('nan')):.3f} s: {res.reason}"
    else:
        head = f"result: ran to t = {s.get('t', float('nan')):.3f} s without diverging"
    if m is None:
        return head + "; no bag: RMS(e), max |e| and TV(u) need one (run without --no-bag)"
    w = m.get("last5_scope", "last 5 s")
    return (head + f"; RMS(e) {w} {_g(m['rms_e_last5'])}, max |e| {w} {_g(m['max_abs_e_last5'])}, "
            f"TV(u) {_g(m['tv_u'])}, max |u| {_g(m['max_abs_u'])}")


def cmd_launch(args) -> int:
    """The ``nnac launch`` subcommand."""
    if args.duration is not None and not (args.duration > 0 and args.duration < 1e7):
        raise UsageError(f"--duration = {args.duration:g} s is invalid; allowed: 0 < duration < 1e7 s "
                         "(nodes started by hand take duration:=0.0 to run until stopped)")
    # the plant's spec is resolved only where the plant runs (--only without plant_node: it runs elsewhere)
    sc = Scenario.load(args.scenario, args.overrides, nodes=args.only or interface.LOOP_NODES)
    bag = args.bag
    record = not args.no_bag
    if record and bag is None:
        bag = str(Path("bags") / f"{sc.name}-{args.mode}-{time.strftime('%Y%m%d-%H%M%S')}")
    tty = sys.stderr.isatty()
    last = [0.0]

    def progress(t, of):
        if tty:
            say(f"\r t = {t:7.3f} / {of:.3f} s (simulated)", sys.stderr, end="")
        elif t - last[0] >= 5.0 - 1e-9:
            last[0] = t
            say(f"t = {t:.3f} / {of:.3f} s", sys.stderr)

    if record:
        from nnac_ros.bag import check_output_dir
        check_output_dir(bag)        # an unwritable output fails before any node starts
    la = Launcher(sc, args.mode, args.duration, only=args.only, bag=bag, record=record,
                  domain_id=args.domain_id, progress=progress, priority=args.priority, verbose=args.verbose,
                  executor=args.executor, step_stamps=args.step_stamps, net_wait_s=args.net_wait,
                  loop_slice_ns=args.loop_slice_ns, lifecycle=args.lifecycle,
                  rt_priority=args.rt_priority, rt_cpu=args.rt_cpu)
    say(f"nnac launch: {sc.name}, {args.mode}, ROS_DOMAIN_ID={la.env.get(DOMAIN_ID_VAR, '0')}, "
        f"{DISCOVERY_RANGE_VAR}={la.env[DISCOVERY_RANGE_VAR]}" + (f", bag {bag}" if record else ""), sys.stderr)
    res = la.run()
    if tty:
        say("", sys.stderr)
    for line in headline(res, record):
        say(line)
    if getattr(args, "timing", False):
        for line in timing_lines(res.timing):
            say(line)
    if res.code == 0:
        say("nnac launch: ok" + (f"; bag {bag}" if record else ""))
    else:
        say(f"nnac launch: {res.reason}", sys.stderr)
    return res.code


def register(sub) -> None:
    p = sub.add_parser("launch", help="run the node network (reference, controller, plant, recorder)")
    p.add_argument("--scenario", default="robust",
                   help="packaged scenario name (see `nnac scenarios`) or path to a parameters YAML (default robust)")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                   help="lockstep: simulated time, the plant waits for each u (reproduces `nnac sim` exactly); "
                        "realtime: 2 ms wall-clock steps, zero-order hold (default lockstep)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="run length in seconds, > 0 (default: the scenario's)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="NODE.PARAM=VALUE",
                   help="override a parameter, e.g. controller_node.gamma_w=0.5 (repeatable; node 'all' for shared)")
    p.add_argument("--only", nargs="+", default=None, metavar="NODE",
                   help="start only these nodes (the others run elsewhere on the same ROS graph)")
    p.add_argument("--bag", default=None, metavar="DIR", help="bag directory (default: bags/<scenario>-<mode>-<time>)")
    p.add_argument("--no-bag", action="store_true", help="do not record")
    p.add_argument("--timing", action="store_true",
                   help="print where the wall time went: per node, process start to its first log line, to "
                        "waiting for inputs, to ready, step 0, exit; the plant's barrier and stepping; the "
                        "stop and the recorder's finalisation")
    p.add_argument("--priority", choices=launch.PRIORITIES, default=None,
                   help="scheduling of the loop's nodes: nice = niceness -10 and a short slice (needs root or "
                        "CAP_SYS_NICE, else normal; the default in realtime), normal (the default in lockstep), "
                        "rt = nice, and SCHED_FIFO loop threads with memory locked (else nice, saying what to "
                        "grant; docs/networks.md)")
    p.add_argument("--domain-id", type=cliargs.domain_id, default=None,
                   help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else a free one is picked)")
    p.add_argument("--lifecycle", action="store_true",
                   help="start controller_node unconfigured (autostart:=false) and configure and activate it "
                        "through its lifecycle services, as a controller manager would (docs/ros2_control.md)")
    _register_rt(p)
    _register_settings(p)
    p.set_defaults(func=cmd_launch)


def _register_rt(p) -> None:
    """The flags of ``--priority rt`` on the parser ``p`` (``nnac launch``): ``--rt-priority N``
    (the loop threads' SCHED_FIFO priority, 1-99; default ``NNAC_RT_PRIORITY``, else
    :data:`nnac_ros.runtime.sched.RT_PRIORITY`) and ``--rt-cpu N`` (the CPU of the loop threads; default
    ``NNAC_RT_CPU``, else any), for ``Launcher(rt_priority=, rt_cpu=)``, which checks the CPU
    against the process's affinity."""
    from nnac_ros.runtime.sched import RT_PRIORITY
    g = p.add_argument_group("real-time scheduling, with --priority rt (docs/networks.md)")
    g.add_argument("--rt-priority", type=cliargs.number(int, 1, 99), default=None, metavar="N",
                   help=f"SCHED_FIFO priority of the plant's and the controller's loop threads, 1 to 99 (default "
                        f"{RT_PRIORITY}; NNAC_RT_PRIORITY); their DDS reception threads one below")
    g.add_argument("--rt-cpu", type=cliargs.number(int, 0, 1023), default=None, metavar="N",
                   help="pin the loop threads to CPU N, one this process may run on (default: any; NNAC_RT_CPU)")


def _register_settings(p) -> None:
    """The flags of the settings (:mod:`nnac_ros.runtime.settings`; each default: its
    ``NNAC_*`` variable, else the setting's default)."""
    g = p.add_argument_group("settings (each also an NNAC_* variable: docs/settings.md)")
    g.add_argument("--verbose", action="store_true", default=None,
                   help="show every line the nodes print, not only their errors and warnings (NNAC_LAUNCH_VERBOSE)")
    g.add_argument("--executor", choices=settings.EXECUTORS, default=None,
                   help="executor of the loop nodes: fastloop (default), single (rclpy's SingleThreadedExecutor) "
                        "or events (rclpy's EventsExecutor, lockstep only), for comparison (NNAC_EXECUTOR)")
    g.add_argument("--step-stamps", type=cliargs.output_dir, default=None, metavar="DIR",
                   help="the plant and the controller stamp each lockstep step and write DIR/<node>.npy "
                        "(NNAC_STEP_STAMPS)")
    g.add_argument("--net-wait", type=cliargs.checked(settings.NET_WAIT_S.check, str), default=None,
                   metavar="S", help="the longest a node waits for the network interfaces that discovery beyond "
                                     f"this host needs, 0 to {settings.NET_WAIT_MAX_S:g} s (default 3; "
                                     "NNAC_NET_WAIT_S)")
    lo, hi = settings.LOOP_SLICE_RANGE_NS
    g.add_argument("--loop-slice-ns", type=cliargs.checked(settings.LOOP_SLICE_NS.check, str), default=None,
                   metavar="NS",
                   help=f"scheduler slice asked for the loop's nodes with --priority nice, {lo} to {hi} ns "
                        f"(default {launch.LOOP_SLICE_NS}; NNAC_LOOP_SLICE_NS)")
