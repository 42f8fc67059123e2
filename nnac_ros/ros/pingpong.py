"""Plain rclpy ``std_msgs/Float64`` ping-pong between two processes: the reference rate.

The measuring parent publishes ``/nnac_pingpong/ping`` and waits for the child
(``python -m nnac_ros.ros.pingpong echo``) to echo it on ``/nnac_pingpong/pong``; one round
trip is two publishes, two takes and two executor wake-ups, the same work as one step of
the plant/controller lockstep loop.  :func:`measure_pingpong` returns the round-trip rate
and latency; ``nnac bench`` prints it next to the lockstep network's steps/s.

Executors (``executor=``, used by both processes unless ``child_executor`` says otherwise):

``single``     ``SingleThreadedExecutor``; callbacks chain the next ping, the parent runs
               ``spin_until_future_complete`` (the same loop as ``spin``).
``spin_once``  ``SingleThreadedExecutor.spin_once`` called once per expected message.
``events``     ``rclpy.experimental.EventsExecutor`` (C++ events queue), callbacks chained.
``waitset``    no executor: a hand-rolled loop on one ``_rclpy.WaitSet`` and
               ``take_message`` (what ``rclpy.wait_for_message`` does, without re-creating
               the subscription each time).

Both processes run with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a private domain
id (picked by :func:`nnac_ros.ros.env.pick_domain_id` unless given).  The child is always
reaped: a stop message, then SIGTERM, then SIGKILL; it also dies with its parent
(``PR_SET_PDEATHSIG``).

Run ``python -m nnac_ros.ros.pingpong bench [-n N] [--executor E]`` to print a measurement.
"""
from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

from .env import ensure_local_discovery, pick_domain_id, release_domain_id, ros_env

PING_TOPIC = "/nnac_pingpong/ping"
PONG_TOPIC = "/nnac_pingpong/pong"
EXECUTORS = ("single", "spin_once", "events", "waitset")
STOP = -1.0  # ping payload that tells the echo child to exit
_ROS_ARGS = ["--ros-args", "--disable-external-lib-logs"]  # no ~/.ros/log file per run

_PROJECT_ROOT = str(Path(__file__).resolve().parents[2])  # the dir that holds nnac_ros/


def _qos(depth: int = 10):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


class _Endpoint:
    """One side of the ping-pong: a node, a publisher, a subscription, an executor.

    ``on_msg`` is called with each received message (a ``Float64``, or ``bytes`` if
    ``raw``).  ``pump(timeout)`` processes what arrives within ``timeout`` seconds (at most
    one wait); ``run_until(cond, timeout)`` keeps the executor spinning, callbacks chained,
    until ``cond()`` is true.
    """

    def __init__(self, context, name: str, pub_topic: str, sub_topic: str, executor: str,
                 raw: bool = False):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Float64

        if executor not in EXECUTORS:
            raise ValueError(f"executor must be one of {EXECUTORS}, got {executor!r}")
        self.kind = executor
        self.context = context
        self.on_msg: Callable[[Any], None] = lambda msg: None
        self.node = rclpy.create_node(name, context=context, start_parameter_services=False,
                                      enable_rosout=False)
        self.pub = self.node.create_publisher(Float64, pub_topic, _qos())
        self.sub = self.node.create_subscription(Float64, sub_topic, self._callback, _qos(),
                                                 raw=raw)
        self.executor = None
        self._waitset = None
        if executor in ("single", "spin_once"):
            self.executor = SingleThreadedExecutor(context=context)
            self.executor.add_node(self.node)
        elif executor == "events":
            from rclpy.experimental import EventsExecutor

            self.executor = EventsExecutor(context=context)
            self.executor.add_node(self.node)
        else:
            from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
            from rclpy.signals import SignalHandlerGuardCondition

            self._rclpy = _rclpy
            self._waitset = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, context.handle)
            self._sigint_gc = SignalHandlerGuardCondition(context=context)

    def _callback(self, msg) -> None:
        self.on_msg(msg)

    def pump(self, timeout: float) -> None:
        if self._waitset is None:
            self.executor.spin_once(timeout_sec=timeout)
            return
        ws = self._waitset
        ws.clear_entities()
        ws.add_subscription(self.sub.handle)
        ws.add_guard_condition(self._sigint_gc.handle)
        ws.wait(int(timeout * 1e9))
        if self.sub.handle.pointer in ws.get_ready_entities("subscription"):
            taken = self.sub.handle.take_message(self.sub.msg_type, self.sub.raw)
            if taken is not None:
                self.on_msg(taken[0])

    def run_until(self, cond: Callable[[], bool], timeout: float) -> None:
        """Spin until ``cond()`` (checked after each callback / wait) or ``timeout``."""
        deadline = time.monotonic() + timeout
        if self.kind in ("single", "events"):
            from rclpy.task import Future

            done = Future()
            prev = self.on_msg

            def chained(msg, _prev=prev):
                _prev(msg)
                if cond() and not done.done():
                    done.set_result(True)

            self.on_msg = chained
            try:
                if not cond():
                    self.executor.spin_until_future_complete(done, timeout_sec=timeout)
            finally:
                self.on_msg = prev
            return
        while not cond() and self.context.ok():
            left = deadline - time.monotonic()
            if left <= 0:
                return
            self.pump(min(left, 1.0))

    def close(self) -> None:
        with contextlib.suppress(Exception):
            if self.executor is not None:
                self.executor.shutdown(timeout_sec=1.0)
        with contextlib.suppress(Exception):
            if self._waitset is not None:
                self._sigint_gc.destroy()
                self._waitset.destroy_when_not_in_use()
        with contextlib.suppress(Exception):
            self.node.destroy_node()


# ----------------------------------------------------------------------------- child
def _die_with_parent(parent_pid: int) -> None:
    """SIGTERM this process when its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``)."""
    with contextlib.suppress(Exception):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    if parent_pid and os.getppid() != parent_pid:  # parent already gone before prctl
        os._exit(0)


def run_echo(executor: str = "single", raw: bool = False, parent_pid: int = 0) -> int:
    """Child side: echo every ping as a pong until a ``STOP`` ping, SIGTERM or parent death."""
    _die_with_parent(parent_pid)
    ensure_local_discovery()
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=_ROS_ARGS)  # default context: installs rclpy's SIGINT/SIGTERM handlers
    ctx = rclpy.get_default_context()
    ep = _Endpoint(ctx, f"nnac_pingpong_echo_{os.getpid()}", PONG_TOPIC, PING_TOPIC, executor,
                   raw=raw)
    stop = [False]
    pub = ep.pub

    if raw:
        import struct

        stop_bytes = b"\x00\x01\x00\x00" + struct.pack("<d", STOP)

        def echo(msg):
            if msg == stop_bytes:
                stop[0] = True
            else:
                pub.publish(msg)
    else:
        def echo(msg):
            if msg.data == STOP:
                stop[0] = True
            else:
                pub.publish(msg)

    ep.on_msg = echo
    try:
        while not stop[0] and ctx.ok():
            if parent_pid and os.getppid() != parent_pid:
                break
            ep.run_until(lambda: stop[0], timeout=1.0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        ep.close()
        with contextlib.suppress(Exception):
            rclpy.try_shutdown()
    return 0


# ---------------------------------------------------------------------------- parent
def _percentile(sorted_vals: list[float], q: float) -> float:
    if not sorted_vals:
        return float("nan")
    k = min(len(sorted_vals) - 1, max(0, round(q * (len(sorted_vals) - 1))))
    return sorted_vals[k]


def _stop_child(proc: subprocess.Popen, grace: float = 2.0) -> None:
    """Reap ``proc``: wait ``grace`` s (it was told to stop), then SIGTERM, then SIGKILL."""
    if proc.poll() is not None:
        return
    if grace > 0:
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=grace)
            return
    proc.terminate()
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=grace)
        return
    proc.kill()
    proc.wait()


def measure_pingpong(
    n_round_trips: int = 5000,
    executor: str = "single",
    *,
    child_executor: str | None = None,
    raw_echo: bool = False,
    warmup: int = 200,
    domain_id: int | None = None,
    timeout: float = 60.0,
) -> dict:
    """Measure Float64 round trips between this process and an echo child process.

    Returns ``{"rate_hz", "median_us", "p99_us", "mean_us", "max_us", "n", "executor",
    "child_executor", "domain_id", "startup_s"}``: ``rate_hz`` is round trips per second
    over the ``n_round_trips`` measured ones (after ``warmup`` unmeasured ones), the
    latencies are per round trip.  Raises ``RuntimeError`` if the child does not answer
    within ``timeout`` seconds overall.  The child is reaped in every case.
    """
    import rclpy
    from rclpy.context import Context
    from std_msgs.msg import Float64

    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    child_executor = child_executor or executor
    if child_executor not in EXECUTORS:
        raise ValueError(f"child_executor must be one of {EXECUTORS}, got {child_executor!r}")
    n_round_trips = int(n_round_trips)
    if n_round_trips < 1:
        raise ValueError("n_round_trips must be >= 1")

    ensure_local_discovery()
    picked = domain_id is None
    domain = pick_domain_id() if picked else int(domain_id)
    t_start = time.perf_counter()
    deadline = time.monotonic() + timeout

    env = ros_env(domain_id=domain)
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (_PROJECT_ROOT, env.get("PYTHONPATH", "")) if p)
    cmd = [sys.executable, "-m", "nnac_ros.ros.pingpong", "echo", "--executor",
           child_executor, "--parent-pid", str(os.getpid())]
    if raw_echo:
        cmd.append("--raw")

    ctx = Context()
    ep = None
    proc = None
    stop_sent = False
    errlog = tempfile.TemporaryFile()
    try:
        proc = subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=errlog)
        rclpy.init(args=_ROS_ARGS, context=ctx, domain_id=domain)
        ep = _Endpoint(ctx, f"nnac_pingpong_{os.getpid()}", PING_TOPIC, PONG_TOPIC, executor)
        ping = Float64()
        last = [None]

        def check_child():
            if proc.poll() is not None:
                errlog.seek(0)
                err = errlog.read().decode(errors="replace")[-2000:]
                raise RuntimeError(f"pingpong echo child exited with {proc.returncode}: {err}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"pingpong: no answer from the echo child in {timeout} s")

        # 1. handshake: ping until a pong comes back (covers discovery in both directions)
        def store(msg):
            last[0] = msg.data

        ep.on_msg = store
        seq = 0.0
        while True:
            check_child()
            seq += 1.0
            ping.data = seq
            ep.pub.publish(ping)
            ep.run_until(lambda: last[0] == seq, timeout=0.2)
            if last[0] == seq:
                break
        startup_s = time.perf_counter() - t_start

        # 2. warm-up and measured round trips
        lat_ns: list[int] = []
        total = warmup + n_round_trips
        count = [0]
        t_sent = [0]
        perf_ns = time.perf_counter_ns
        publish = ep.pub.publish
        seq += 1.0

        if executor in ("single", "events"):
            state = {"seq": seq}
            marks = {}

            def on_pong(msg):
                if msg.data != state["seq"]:
                    return  # stale handshake pong
                now = perf_ns()
                count[0] += 1
                if count[0] > warmup:
                    lat_ns.append(now - t_sent[0])
                if count[0] == warmup:
                    marks["t0"] = now
                elif count[0] == total:
                    marks["t1"] = now
                if count[0] < total:
                    state["seq"] += 1.0
                    ping.data = state["seq"]
                    t_sent[0] = perf_ns()
                    publish(ping)

            ep.on_msg = on_pong
            ping.data = seq
            t_sent[0] = marks["t0"] = perf_ns()
            publish(ping)
            while count[0] < total:
                check_child()
                ep.run_until(lambda: count[0] >= total, timeout=1.0)
            t0, t1 = marks["t0"], marks["t1"]
        else:
            ep.on_msg = store
            pump = ep.pump
            t0 = perf_ns()
            for i in range(total):
                if i == warmup:
                    t0 = perf_ns()
                ping.data = seq
                t_sent[0] = perf_ns()
                publish(ping)
                while last[0] != seq:
                    pump(1.0)
                    if last[0] != seq:
                        check_child()
                if i >= warmup:
                    lat_ns.append(perf_ns() - t_sent[0])
                seq += 1.0
            t1 = perf_ns()
        wall_ns = t1 - t0

        lat_us = sorted(x / 1e3 for x in lat_ns)
        result = {
            "rate_hz": n_round_trips / (wall_ns / 1e9),
            "median_us": statistics.median(lat_us),
            "p99_us": _percentile(lat_us, 0.99),
            "mean_us": statistics.fmean(lat_us),
            "max_us": lat_us[-1],
            "n": n_round_trips,
            "executor": executor,
            "child_executor": child_executor,
            "domain_id": domain,
            "startup_s": startup_s,
        }
        # tell the child to stop while our publisher still exists
        ping.data = STOP
        for _ in range(3):
            publish(ping)
        stop_sent = True
        return result
    finally:
        if proc is not None:
            _stop_child(proc, grace=2.0 if stop_sent else 0.0)
        if ep is not None:
            ep.close()
        with contextlib.suppress(Exception):
            rclpy.try_shutdown(context=ctx)
        errlog.close()
        if picked:
            release_domain_id(domain)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m nnac_ros.ros.pingpong", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("echo", help="child: echo pings as pongs")
    e.add_argument("--executor", choices=EXECUTORS, default="single")
    e.add_argument("--raw", action="store_true", help="raw (serialized) subscription")
    e.add_argument("--parent-pid", type=int, default=0)
    b = sub.add_parser("bench", help="measure and print a JSON line")
    b.add_argument("-n", type=int, default=5000)
    b.add_argument("--executor", choices=EXECUTORS, default="single")
    b.add_argument("--child-executor", choices=EXECUTORS, default=None)
    b.add_argument("--raw-echo", action="store_true")
    b.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args(argv)
    if args.cmd == "echo":
        return run_echo(args.executor, raw=args.raw, parent_pid=args.parent_pid)
    for _ in range(args.repeat):
        r = measure_pingpong(args.n, args.executor, child_executor=args.child_executor,
                             raw_echo=args.raw_echo)
        print(json.dumps({k: round(v, 1) if isinstance(v, float) else v for k, v in r.items()}),
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
