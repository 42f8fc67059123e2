"""The machine's floor for a paced loop at period ``td`` (``nnac bench floor``).

Two bare processes on the same rclpy and DDS as the nodes, no nnac control code:

``ping``  first a plain absolute-deadline sleep loop (``time.sleep`` to the grid instant
          ``t0 + k td``, recomputed each tick, as the nodes' loops pace): its lateness
          after each grid instant, p50/p99/max.  Then a node that, on the same grid,
          publishes a ``Float64`` (its tick number) and spins an executor until the
          answer or the next tick: rclpy's public ``rclpy.experimental.EventsExecutor``
          (the default: the leanest public loop, so the floor) or ``SingleThreadedExecutor``
          (``loop="rclpy"``).
``echo``  a node that answers each ping with the same number.

Both ends use the realtime loop's QoS (reliable writers, best-effort readers of depth
1000: :data:`nnac_ros.interface.LOOP_RT_QOS`) and the scheduling ``nnac launch`` gives
the loop's nodes in realtime (``priority="nice"``: niceness -10 and the short slice
where the machine allows, else what it gives).  Figures: the share of ticks whose answer
came before the next tick (``answered_pct``) and the round trip of those answered
(p50/p99/max), the counterpart of the realtime run's fresh u and y -> u latency.  The
absolute figures differ by machine and by load: they mean something only beside a
realtime run measured on the same machine at the same time (``nnac bench realtime``
prints both).
"""
from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time

from nnac_ros.bench._proc import die_with_parent, reap, serve_until
from nnac_ros.interface import UsageError

PING_TOPIC = "/nnac_floor/ping"
PONG_TOPIC = "/nnac_floor/pong"
STOP = -1.0
_ROS_ARGS = ["--ros-args", "--disable-external-lib-logs"]
_CHILD = "import sys; from nnac_ros.bench.floor import main; sys.exit(main())"
#: the longest the handshake (discovery both ways) may take [s]
HANDSHAKE_S = 30.0


def _pct(sorted_vals: list, q: float) -> float:
    if not sorted_vals:
        return float("nan")
    k = min(len(sorted_vals) - 1, max(0, round(q * (len(sorted_vals) - 1))))
    return sorted_vals[k]


def _stats_ms(vals_s: list, prefix: str) -> dict:
    v = sorted(x * 1e3 for x in vals_s)
    return {f"{prefix}_p50_ms": _pct(v, 0.5), f"{prefix}_p99_ms": _pct(v, 0.99),
            f"{prefix}_max_ms": v[-1] if v else float("nan")}


def sleep_lateness(td: float, seconds: float) -> dict:
    """A plain absolute-deadline sleep loop at period ``td`` for ``seconds``: lateness of
    each wake-up after its grid instant [ms], p50/p99/max, and ``ticks``."""
    mono = time.monotonic
    n = max(1, round(seconds / td))
    late = []
    t0 = mono() + td
    for k in range(n):
        due = t0 + k * td
        d = due - mono()
        if d > 0:
            time.sleep(d)
        late.append(mono() - due)
    return {"ticks": n, **_stats_ms(late, "sleep_late")}


LOOPS = ("rclpy", "events")


class _Node:
    def __init__(self, name: str, pub_topic: str, sub_topic: str, on_msg, loop: str = "events"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Float64

        from nnac_ros.ros.qos import DATA_QOS, LOOP_RT_QOS
        self.node = rclpy.create_node(name, start_parameter_services=False, enable_rosout=False)
        self.pub = self.node.create_publisher(Float64, pub_topic, DATA_QOS)
        self.sub = self.node.create_subscription(Float64, sub_topic, on_msg, LOOP_RT_QOS)
        if loop == "events":
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor()
        else:
            self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.msg = Float64()

    def publish(self, x: float) -> None:
        self.msg.data = float(x)
        self.pub.publish(self.msg)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.executor.shutdown(timeout_sec=1.0)
        with contextlib.suppress(Exception):
            self.node.destroy_node()


def run_ping(td: float, seconds: float, sleep_s: float, parent_pid: int = 0, loop: str = "events") -> int:
    """Child: the sleep loop, then the paced ping-pong; one JSON line on stdout (with the
    domain its context ran in)."""
    die_with_parent(parent_pid)
    from nnac_ros.runtime.env import ensure_local_discovery
    ensure_local_discovery()
    _enter_realtime()       # the sleep loop at the loop thread's policy (the DDS threads: below, once they exist)
    result = {"td_ms": td * 1e3, **sleep_lateness(td, sleep_s)}
    import rclpy
    rclpy.init(args=_ROS_ARGS)
    result["domain_id"] = rclpy.get_default_context().get_domain_id()
    mono = time.monotonic
    got = {}

    def on_pong(msg):
        got.setdefault(msg.data, mono())

    end = _Node(f"nnac_floor_ping_{os.getpid()}", PING_TOPIC, PONG_TOPIC, on_pong, loop)
    result["loop_thread"] = _enter_realtime()
    spin = end.executor.spin_once
    try:
        t_start = mono()
        seq = 0.0                               # 1. handshake: discovery done both ways
        while not got:
            if mono() - t_start > HANDSHAKE_S:
                print(json.dumps({"error": f"no answer from the echo process in {HANDSHAKE_S:g} s"}), flush=True)
                return 1
            seq -= 1.0
            end.publish(seq - 1.0)              # negative, never STOP (-1)
            t_next = mono() + 0.05
            while not got and mono() < t_next:
                spin(timeout_sec=0.01)
        result["handshake_s"] = mono() - t_start
        got.clear()
        n = max(1, round(seconds / td))   # 2. paced: tick k at t0 + k td
        rtt, late, answered = [], [], 0
        t0 = mono() + 10 * td
        for k in range(n):
            due = t0 + k * td
            d = due - mono()
            if d > 0:
                time.sleep(d)
            sent = mono()
            late.append(sent - due)
            key = float(k)
            end.publish(key)
            nxt = due + td
            while key not in got:
                left = nxt - mono()
                if left <= 0:
                    break
                spin(timeout_sec=left)
            t = got.pop(key, None)
            if t is not None and t < nxt:
                answered += 1
                rtt.append(t - sent)
            got.clear()                         # late answers of earlier ticks
        result.update({"ticks": n, "answered": answered, "answered_pct": 100.0 * answered / n,
                       **_stats_ms(rtt, "rtt"), **_stats_ms(late, "ping_late")})
        for _ in range(3):
            end.publish(STOP)
        print(json.dumps(result), flush=True)
        return 0
    finally:
        end.close()
        with contextlib.suppress(Exception):
            rclpy.try_shutdown()


def run_echo(parent_pid: int = 0, loop: str = "events") -> int:
    """Child: answer each ping with its number until ``STOP``, a signal or the parent's end."""
    die_with_parent(parent_pid)
    from nnac_ros.runtime.env import ensure_local_discovery
    ensure_local_discovery()
    import rclpy
    rclpy.init(args=_ROS_ARGS)
    stop = [False]
    end = None

    def echo(msg):
        if msg.data == STOP:
            stop[0] = True
        else:
            end.publish(msg.data)

    end = _Node(f"nnac_floor_echo_{os.getpid()}", PONG_TOPIC, PING_TOPIC, echo, loop)
    _enter_realtime()
    return serve_until(end, lambda: end.executor.spin_once(timeout_sec=0.1), lambda: stop[0], parent_pid)


def _enter_realtime() -> str | None:
    """``priority="rt"`` (``NNAC_RT_PRIORITY`` in the child's environment): this thread, which
    runs the end's loop, at SCHED_FIFO as the loop nodes' (:func:`nnac_ros.runtime.sched.enter_realtime`);
    what it got, or None."""
    from nnac_ros.runtime import sched, settings
    prio = settings.rt_priority()
    if not prio:
        return None
    return sched.enter_realtime(prio, settings.rt_cpu(), settings.rt_lock_memory(), settings.rt_dds_priority())[0]


def measure_floor(td: float = 0.002, seconds: float = 10.0, sleep_s: float | None = None,
                  priority: str = "nice", timeout: float | None = None, loop: str = "events",
                  domain_id: int | None = None) -> dict:
    """The floor at period ``td`` [s]: ``seconds`` of paced ping-pong after ``sleep_s``
    (default ``min(5, seconds / 2)``) of the plain sleep loop, both ends scheduled as
    ``nnac launch`` schedules the loop's nodes with ``priority`` ("nice", "rt" or "normal"), in
    the domain ``domain_id`` (default ``ROS_DOMAIN_ID``, else a free one:
    :func:`nnac_ros.runtime.env.run_domain`).

    Returns ``td_ms``, ``sleep_late_p50/p99/max_ms``, ``answered_pct``, ``answered``,
    ``ticks``, ``rtt_p50/p99/max_ms``, ``ping_late_*_ms``, ``handshake_s``,
    ``priority`` (what the processes got), ``loop``, ``domain_id`` (the ping process's).
    ``RuntimeError`` when a process fails.  ``loop``: the executor of both ends (:data:`LOOPS`).
    """
    if loop not in LOOPS:
        raise UsageError(f"loop must be one of {LOOPS}, got {loop!r}")
    if not 0.0001 <= td <= 1.0:
        raise UsageError(f"td = {td:g} s is out of range; allowed: 0.0001-1 s")
    from nnac_ros.runtime.env import ensure_local_discovery, run_domain
    ensure_local_discovery()
    with run_domain(domain_id) as domain:
        return _measure_floor(td, seconds, sleep_s, priority, timeout, loop, domain)


def _measure_floor(td, seconds, sleep_s, priority, timeout, loop, domain) -> dict:
    from nnac_ros.ros.launch import _pre_exec, priority_of
    from nnac_ros.runtime import sched, settings
    from nnac_ros.runtime.env import ros_env
    sleep_s = min(5.0, seconds / 2) if sleep_s is None else sleep_s
    timeout = timeout if timeout is not None else HANDSHAKE_S + 30.0 + seconds + sleep_s
    env = ros_env(domain_id=domain)
    rt = 0
    if priority == "rt":        # as nnac launch --priority rt: FIFO where granted, else nice
        rt = settings.rt_priority(env) or sched.RT_PRIORITY
        if sched.refusal(rt, False)[0] is not None:
            rt = 0
    env[settings.RT_PRIORITY.name] = str(rt)
    base = [sys.executable, "-c", _CHILD]
    procs = []
    errs = [tempfile.TemporaryFile() for _ in range(2)]
    try:
        echo = subprocess.Popen(base + ["echo", "--loop", loop, "--parent-pid", str(os.getpid())],
                                env=env, cwd=tempfile.gettempdir(),
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=errs[0],
                                preexec_fn=_pre_exec(priority))
        procs.append(echo)
        ping = subprocess.Popen(base + ["ping", "--td", repr(td), "--seconds", repr(seconds), "--sleep-s",
                                        repr(sleep_s), "--loop", loop, "--parent-pid", str(os.getpid())], env=env,
                                cwd=tempfile.gettempdir(), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=errs[1], text=True, preexec_fn=_pre_exec(priority))
        procs.append(ping)
        got = priority_of(ping.pid)
        try:
            out, _ = ping.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"bench floor: the ping process did not end within {timeout:g} s") from None
        last = (out or "").strip().splitlines()[-1:] or [""]
        try:
            res = json.loads(last[0])
        except ValueError:
            errs[1].seek(0)
            raise RuntimeError(f"bench floor: the ping process exited with {ping.returncode}: "
                               f"{errs[1].read().decode(errors='replace')[-1500:]}") from None
        if "error" in res:
            raise RuntimeError(f"bench floor: {res['error']}")
        res["priority"] = res.get("loop_thread") or got
        res["seconds"] = seconds
        res["loop"] = loop
        return res
    finally:
        for p in reversed(procs):
            reap(p, grace=2.0)
        for f in errs:
            f.close()


def floor_line(f: dict) -> str:
    """One line of the floor's figures."""
    loop = {"events": ", EventsExecutor", "rclpy": ", SingleThreadedExecutor"}.get(f.get("loop"), "")
    if f.get("domain_id") is not None:
        loop += f", ROS_DOMAIN_ID {f['domain_id']}"
    return (f"floor at Td = {f['td_ms']:g} ms ({f['seconds']:g} s, {f['priority']}{loop}): answered before the next "
            f"tick {f['answered_pct']:.2f} %; round trip p50 {f['rtt_p50_ms']:.3f} ms, p99 {f['rtt_p99_ms']:.3f} "
            f"ms, max {f['rtt_max_ms']:.2f} ms; sleep loop late p50 {f['sleep_late_p50_ms']:.3f} ms, p99 "
            f"{f['sleep_late_p99_ms']:.3f} ms, max {f['sleep_late_max_ms']:.2f} ms")


def bench_floor(runs: int = 1, td: float = 0.002, seconds: float = 10.0, priority: str = "nice", out=print,
                progress=None, domain_id: int | None = None) -> dict:
    """``runs`` floor measurements at ``td`` in ``domain_id`` (see :func:`measure_floor`);
    each printed, and the medians."""
    import numpy as np
    rows = []
    for i in range(runs):
        f = measure_floor(td, seconds, priority=priority, domain_id=domain_id)
        rows.append(f)
        out(floor_line(f))
        if progress:
            progress(i + 1, runs)
    keys = ("answered_pct", "rtt_p50_ms", "rtt_p99_ms", "rtt_max_ms", "sleep_late_p50_ms", "sleep_late_p99_ms",
            "sleep_late_max_ms")
    total = {"td_ms": td * 1e3, "runs": runs, "seconds": seconds,
             **{f"{k}_median": float(np.median([r[k] for r in rows])) for k in keys}, "rows": rows}
    if runs > 1:
        out(f"floor at Td = {td * 1e3:g} ms, {runs} runs: answered median {total['answered_pct_median']:.2f} %; "
            f"round trip p99 median {total['rtt_p99_ms_median']:.3f} ms; sleep loop late p99 median "
            f"{total['sleep_late_p99_ms_median']:.3f} ms")
    return total


def main(argv=None) -> int:
    from nnac_ros.runtime.args import Parser, domain_id
    ap = Parser(prog="python -m nnac_ros.bench.floor", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("ping")
    p.add_argument("--td", type=float, required=True)
    p.add_argument("--seconds", type=float, required=True)
    p.add_argument("--sleep-s", type=float, required=True)
    p.add_argument("--parent-pid", type=int, default=0)
    p.add_argument("--loop", choices=LOOPS, default="events")
    e = sub.add_parser("echo")
    e.add_argument("--parent-pid", type=int, default=0)
    e.add_argument("--loop", choices=LOOPS, default="events")
    m = sub.add_parser("measure", help="print one floor measurement per loop")
    m.add_argument("--td", type=float, default=0.002)
    m.add_argument("--seconds", type=float, default=10.0)
    m.add_argument("--loop", choices=LOOPS, action="append")
    m.add_argument("--domain-id", type=domain_id, default=None,
                   help="ROS_DOMAIN_ID of both processes (default: $ROS_DOMAIN_ID, else a free one)")
    args = ap.parse_args(argv)
    if args.cmd == "ping":
        return run_ping(args.td, args.seconds, args.sleep_s, args.parent_pid, args.loop)
    if args.cmd == "echo":
        return run_echo(args.parent_pid, args.loop)
    try:
        for loop in args.loop or ["events"]:
            print(floor_line(measure_floor(args.td, args.seconds, loop=loop, domain_id=args.domain_id)), flush=True)
    except UsageError as exc:       # (ROS_DOMAIN_ID)
        return ap.refuse(exc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
