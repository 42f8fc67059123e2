"""Float64 ping-pong between two processes: the floor of the lockstep loop.

The measuring parent publishes ``/nnac_pingpong/ping`` and waits for the child
(``python -m nnac_ros.bench.pingpong echo``) to echo it on ``/nnac_pingpong/pong``; one
round trip is two publishes, two takes and two wake-ups, the work of one plant /
controller lockstep step.  Both ends use the network's data QoS
(:data:`nnac_ros.ros.qos.DATA_QOS`) and one of two loops:

``rclpy``     rclpy's ``SingleThreadedExecutor``, callbacks chained (the parent runs
              ``spin_until_future_complete``): what a plain rclpy program gets, the
              baseline figure users compare with.
``fastloop``  the nodes' :class:`nnac_ros.ros.fastloop.FastLoop`, the loop that ships:
              a lean wait set over the data subscriptions, the ordinary executor given a
              turn every 100 ms.
``events``    rclpy's public ``rclpy.experimental.EventsExecutor`` (C++, rclpy >= 7.1 on
              Jazzy), callbacks chained as for ``rclpy``: the public candidate to
              replace ``FastLoop``.

Both processes run with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` in the domain given,
else ``ROS_DOMAIN_ID``, else a private one (:func:`nnac_ros.runtime.env.run_domain`).  The child dies with its parent
(``PR_SET_PDEATHSIG``) and is always reaped: a stop message, SIGTERM, SIGKILL.
"""
from __future__ import annotations

import contextlib
import os
import statistics
import subprocess
import sys
import tempfile
import time

from nnac_ros.bench._proc import die_with_parent, reap, serve_until
from nnac_ros.interface import UsageError

PING_TOPIC = "/nnac_pingpong/ping"
PONG_TOPIC = "/nnac_pingpong/pong"
LOOPS = ("rclpy", "fastloop", "events")
STOP = -1.0                      # ping payload that tells the echo child to exit
_ROS_ARGS = ["--ros-args", "--disable-external-lib-logs"]   # no ~/.ros/log file per run
_CHILD = "import sys; from nnac_ros.bench.pingpong import main; sys.exit(main())"


class _End:
    """One end: a node with one publisher and one subscription, spun by ``loop``.

    ``on_msg(msg)`` gets each message; :meth:`run_until` spins until ``cond()``."""

    def __init__(self, context, name: str, pub_topic: str, sub_topic: str, loop: str):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Float64

        from nnac_ros.ros.qos import DATA_QOS
        if loop not in LOOPS:
            raise UsageError(f"loop must be one of {LOOPS}, got {loop!r}")
        self.loop = loop
        self.context = context
        self.on_msg = lambda msg: None
        self.node = rclpy.create_node(name, context=context, start_parameter_services=False, enable_rosout=False)
        self.pub = self.node.create_publisher(Float64, pub_topic, DATA_QOS)
        sub = self.node.create_subscription(Float64, sub_topic, lambda m: self.on_msg(m), DATA_QOS)
        from nnac_ros.ros.fastloop import LoopHooks
        self.node.loop = LoopHooks()                  # what FastLoop serves
        if loop == "fastloop":
            self.node.loop.add_subscription(sub)
        if loop == "events":
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor(context=context)
        else:
            self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def run_until(self, cond, timeout: float) -> None:
        """Spin until ``cond()`` (checked after every message) or ``timeout`` [s]."""
        deadline = time.monotonic() + timeout
        if self.loop == "fastloop":
            from nnac_ros.ros.fastloop import FastLoop
            FastLoop(self.node, self.executor, stop=lambda: cond() or time.monotonic() > deadline).spin()
            return
        from rclpy.task import Future
        done = Future()
        prev = self.on_msg

        def chained(msg):
            prev(msg)
            if cond() and not done.done():
                done.set_result(True)

        self.on_msg = chained
        try:
            if not cond():
                self.executor.spin_until_future_complete(done, timeout_sec=timeout)
        finally:
            self.on_msg = prev

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.executor.shutdown(timeout_sec=1.0)
        with contextlib.suppress(Exception):
            self.node.destroy_node()


# ----------------------------------------------------------------------------- child
def run_echo(loop: str, parent_pid: int = 0) -> int:
    """Child: echo every ping as a pong until a ``STOP`` ping, a signal or the parent's end."""
    die_with_parent(parent_pid)
    from nnac_ros.runtime.env import ensure_local_discovery
    ensure_local_discovery()
    import rclpy

    rclpy.init(args=_ROS_ARGS)
    ctx = rclpy.get_default_context()
    end = _End(ctx, f"nnac_pingpong_echo_{os.getpid()}", PONG_TOPIC, PING_TOPIC, loop)
    stop = [False]
    publish = end.pub.publish

    def echo(msg):
        if msg.data == STOP:
            stop[0] = True
        else:
            publish(msg)

    end.on_msg = echo
    return serve_until(end, lambda: end.run_until(lambda: stop[0], timeout=1.0), lambda: stop[0] or not ctx.ok(),
                       parent_pid)


# ---------------------------------------------------------------------------- parent
def _percentile(sorted_vals: list, q: float) -> float:
    k = min(len(sorted_vals) - 1, max(0, round(q * (len(sorted_vals) - 1))))
    return sorted_vals[k]


def measure_pingpong(n_round_trips: int = 5000, loop: str = "rclpy", *, warmup: int = 200,
                     timeout: float = 60.0, domain_id: int | None = None) -> dict:
    """Float64 round trips between this process and an echo child, both on ``loop``, in
    the domain ``domain_id`` (default ``ROS_DOMAIN_ID``, else a free one:
    :func:`nnac_ros.runtime.env.run_domain`).

    Returns ``rate_hz`` (round trips per second over the ``n_round_trips`` measured after
    ``warmup``), the round-trip latency ``median_us``, ``p99_us``, ``max_us``, ``n``,
    ``loop``, ``startup_s`` (until the first pong: process start and discovery),
    ``domain_id``.  ``RuntimeError`` when the child does not answer within ``timeout`` s
    overall.
    """
    from nnac_ros.runtime.env import ensure_local_discovery, run_domain
    if loop not in LOOPS:
        raise UsageError(f"loop must be one of {LOOPS}, got {loop!r}")
    if int(n_round_trips) < 1:
        raise UsageError("n_round_trips must be >= 1")
    ensure_local_discovery()
    with run_domain(domain_id) as domain:
        return _measure(int(n_round_trips), loop, warmup, timeout, domain)


def _measure(n_round_trips: int, loop: str, warmup: int, timeout: float, domain: int) -> dict:
    """The round trips on one loop, in a context of its own.

    Long because the child's start, the handshake, the timed loop and the teardown share
    one context and one deadline; split, each piece would take them all as arguments."""
    import rclpy
    from rclpy.context import Context
    from std_msgs.msg import Float64

    from nnac_ros.runtime.env import ros_env
    t_start = time.perf_counter()
    deadline = time.monotonic() + timeout
    env = ros_env(domain_id=domain)
    # the child imports nnac_ros as this process does (the installed package) and this
    # checkout's benchmarks package by its path
    cmd = [sys.executable, "-c", _CHILD, "echo", "--loop", loop, "--parent-pid", str(os.getpid())]
    ctx = Context()
    end = proc = None
    stopped = False
    errlog = tempfile.TemporaryFile()
    try:
        proc = subprocess.Popen(cmd, env=env, cwd=tempfile.gettempdir(), stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=errlog)
        rclpy.init(args=_ROS_ARGS, context=ctx, domain_id=domain)
        end = _End(ctx, f"nnac_pingpong_{os.getpid()}", PING_TOPIC, PONG_TOPIC, loop)
        ping = Float64()
        publish = end.pub.publish

        def check_child():
            if proc.poll() is not None:
                errlog.seek(0)
                err = errlog.read().decode(errors="replace")[-2000:]
                raise RuntimeError(f"pingpong echo child exited with {proc.returncode}: {err}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"pingpong: no answer from the echo child in {timeout:g} s")

        # 1. handshake: ping until a pong comes back (discovery done both ways)
        last = [None]

        def store(msg):
            last[0] = msg.data
        end.on_msg = store
        seq = 0.0
        while last[0] != seq or seq == 0.0:
            check_child()
            seq += 1.0
            ping.data = seq
            publish(ping)
            end.run_until(lambda seq=seq: last[0] == seq, timeout=0.2)
        startup_s = time.perf_counter() - t_start

        # 2. warm-up and measured round trips, each pong sending the next ping
        total = warmup + n_round_trips
        lat_ns: list[int] = []
        perf_ns = time.perf_counter_ns
        st = {"count": 0, "seq": seq + 1.0, "sent": 0, "t0": 0, "t1": 0}

        def on_pong(msg):
            if msg.data != st["seq"]:
                return                              # a late handshake pong
            now = perf_ns()
            st["count"] += 1
            c = st["count"]
            if c > warmup:
                lat_ns.append(now - st["sent"])
            if c == warmup:
                st["t0"] = now
            if c == total:
                st["t1"] = now
                return
            st["seq"] += 1.0
            ping.data = st["seq"]
            st["sent"] = perf_ns()
            publish(ping)

        end.on_msg = on_pong
        ping.data = st["seq"]
        st["sent"] = st["t0"] = perf_ns()
        publish(ping)
        while st["count"] < total:
            check_child()
            end.run_until(lambda: st["count"] >= total, timeout=1.0)
        wall_s = (st["t1"] - st["t0"]) / 1e9
        lat_us = sorted(x / 1e3 for x in lat_ns)
        result = {"rate_hz": n_round_trips / wall_s, "median_us": statistics.median(lat_us),
                  "p99_us": _percentile(lat_us, 0.99), "max_us": lat_us[-1], "n": n_round_trips, "loop": loop,
                  "startup_s": startup_s, "domain_id": ctx.get_domain_id()}
        ping.data = STOP                           # while our publisher still exists
        for _ in range(3):
            publish(ping)
        stopped = True
        return result
    finally:
        if proc is not None:
            reap(proc, grace=2.0 if stopped else 0.0)
        if end is not None:
            end.close()
        with contextlib.suppress(Exception):
            rclpy.try_shutdown(context=ctx)
        errlog.close()


def main(argv=None) -> int:
    from nnac_ros.runtime.args import Parser, domain_id
    ap = Parser(prog="python -m nnac_ros.bench.pingpong", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("echo", help="child: echo pings as pongs")
    e.add_argument("--loop", choices=LOOPS, default="rclpy")
    e.add_argument("--parent-pid", type=int, default=0)
    b = sub.add_parser("measure", help="print one measurement per loop")
    b.add_argument("-n", type=int, default=5000)
    b.add_argument("--loop", choices=LOOPS, action="append")
    b.add_argument("--domain-id", type=domain_id, default=None,
                   help="ROS_DOMAIN_ID of both processes (default: $ROS_DOMAIN_ID, else a free one)")
    args = ap.parse_args(argv)
    if args.cmd == "echo":
        return run_echo(args.loop, args.parent_pid)
    try:
        for loop in args.loop or LOOPS:
            r = measure_pingpong(args.n, loop, domain_id=args.domain_id)
            print(f"{loop:8s} {r['rate_hz']:8,.0f} round trips/s, median {r['median_us']:.0f} us, "
                  f"p99 {r['p99_us']:.0f} us (start-up {r['startup_s']:.2f} s, ROS_DOMAIN_ID {r['domain_id']})",
                  flush=True)
    except UsageError as exc:       # (ROS_DOMAIN_ID)
        return ap.refuse(exc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
