"""The common ``main()`` of every node program (ros2/examples style on Jazzy):
``rclpy.init(); spin; destroy_node(); rclpy.try_shutdown()``, with the node's own
SIGINT/SIGTERM handling (the loop ends with the context up, the last samples are
acknowledged, then the node finishes) and exit statuses a launcher can act on
(:mod:`nnac_ros.interface`, ``EXIT_*``)."""
from __future__ import annotations

import gc
import os
import sys

from ..interface import EXIT_OK, EXIT_PARAMS, MACHINE_LINES_VAR
from .env import ensure_local_discovery
from .netwait import wait_for_network


class StopNode(Exception):
    """Raised from a callback to end ``spin()`` with an exit status."""

    def __init__(self, code: int = EXIT_OK, reason: str = ""):
        super().__init__(reason)
        self.code = code
        self.reason = reason


def _flush_publishers(node, timeout_s: float = 0.1) -> None:
    """Give the last reliable samples of a node that ends (the plant's) a moment to reach
    their readers: wait until every one is acknowledged, at most ``timeout_s`` in all.
    The bound is short on purpose: Fast DDS sends the acknowledgement in answer to the
    writer's heartbeat (every 3 s by default), not on receipt, so waiting for it only
    waits out the timeout (``wait_for_all_acked`` of a sample the reader has at once
    returns after 2.8-3.0 s; a bound of 1 s would cost every node 1 s at exit).
    On this host's shared-memory transport a sample is in the reader's queue when
    ``publish`` returns; the launcher then checks the recorder's counts."""
    import time

    from rclpy.duration import Duration
    end = time.monotonic() + timeout_s
    for pub in list(node.publishers):
        left = end - time.monotonic()
        if left <= 0:
            return
        try:
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        except Exception:  # noqa: BLE001  (best effort at shutdown)
            pass


EXECUTOR_VAR = "NNAC_EXECUTOR"


def events_executor() -> bool:
    """``NNAC_EXECUTOR=events``: the loop nodes spin rclpy's ``EventsExecutor``.  It cannot
    serve a callback that takes the message info (rclpy 7.1.6: ``SystemError: null
    argument to internal routine``), so those subscriptions (the recorder's and the
    realtime loop's sequence numbers, the plant's /yd for the run's metrics without a
    bag) stay FastLoop's or are left out there."""
    return os.environ.get(EXECUTOR_VAR) == "events"


def make_executor(events: bool = False):
    """The node's ordinary executor: rclpy's ``SingleThreadedExecutor``, or with ``events``
    its ``rclpy.experimental.EventsExecutor``.  The data subscriptions and hot timers run
    in :class:`~nnac_ros.ros.fastloop.FastLoop`, which gives this executor a non-blocking
    turn every 100 ms; see :func:`_spin` for ``NNAC_EXECUTOR``."""
    if events:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()


def _spin(node, stopped, drain_on_signal: bool) -> None:
    """Spin ``node`` until ``stopped()`` or the context ends, on :class:`FastLoop`.  For
    comparison (``nnac bench``), ``NNAC_EXECUTOR=single`` spins only rclpy's
    ``SingleThreadedExecutor`` and ``NNAC_EXECUTOR=events`` only its ``EventsExecutor``,
    every callback dispatched by it: lockstep only (the realtime plant's step is a FastLoop
    timer, the realtime controller answers once per batch of y in FastLoop's
    ``after_take``); a node that takes in batches (the recorder, ``loop.poll_period``) keeps
    FastLoop and the plain executor under ``events`` (see :func:`events_executor`)."""
    import rclpy
    hooks = getattr(node, "loop", None)       # FastLoop's contract (fastloop.LoopHooks)
    batched = hooks is not None and hooks.poll_period > 0
    events = events_executor() and not batched
    executor = make_executor(events)
    executor.add_node(node)
    lean = hooks is not None and not events and os.environ.get(EXECUTOR_VAR) != "single"
    try:
        if lean:
            from .fastloop import FastLoop
            FastLoop(node, executor, stop=stopped, drain=drain_on_signal).spin()
        else:
            while not stopped() and rclpy.ok(context=node.context):
                executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown(timeout_sec=0.5)


def run_node(factory, args=None, *, drain_on_signal: bool = False) -> int:
    """Create the node with ``factory()`` inside an initialised rclpy and spin it.

    ``drain_on_signal`` (the recorder): SIGINT/SIGTERM do not shut the context down at
    once; the loop first takes every message already delivered to the node, then returns,
    so that the node can finish (close its bag) with nothing lost."""
    ensure_local_discovery()
    wait_for_network()      # Fast DDS takes the host's interfaces once, at rclpy.init (netwait)
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from .paramdecl import ParameterError
    args = sys.argv if args is None else args
    # Own SIGINT/SIGTERM handling: the loop ends cleanly with the context still up, so
    # the node's last samples are acknowledged (and the recorder drains) before exit.
    stop = {"signal": None}
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    if os.environ.get(MACHINE_LINES_VAR) == "1":     # a mark for `nnac launch --timing`
        rclpy.logging.get_logger("nnac").info("rclpy up")

    def on_signal(signum, frame):
        if stop["signal"] is not None:      # a second signal: give up waiting
            raise KeyboardInterrupt
        stop["signal"] = signum

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    node = None
    code = EXIT_OK
    run_ended = False
    try:
        try:
            node = factory()
        except ValueError as exc:   # values the schema accepts but the model refuses (e.g. a plant's
            raise ParameterError(str(exc)) from None     # relative degree): EXIT_PARAMS, one line
        # Everything allocated so far (modules, the node) is long-lived: move it out of the
        # collector's reach, so a full collection during the run does not walk it and
        # stall the loop (measured: one full collection over the ~10^5 objects of numpy, scipy
        # and rclpy takes ~30 ms on these machines, 15 periods of the loop).
        gc.collect()
        gc.freeze()
        _spin(node, lambda: stop["signal"] is not None, drain_on_signal)
    except StopNode as end:
        code = end.code
        run_ended = code == EXIT_OK         # the run's end (not a signal): the peers end with it
        if end.reason:
            print(end.reason, file=sys.stderr if code else sys.stdout, flush=True)
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        code = EXIT_PARAMS
    except (KeyboardInterrupt, ExternalShutdownException):
        code = EXIT_OK
    finally:
        if node is not None:
            ok = rclpy.ok(context=node.context)
            try:
                node.on_exit(ok)        # (its last counters, its SUMMARY line)
            except Exception as exc:  # noqa: BLE001  (report, still shut down)
                print(f"error while finishing: {exc}", file=sys.stderr, flush=True)
            if ok:
                if hasattr(node, "final_diagnostics"):
                    node.final_diagnostics()
                _flush_publishers(node)     # one moment for every last sample, on_exit's included
                if run_ended and hasattr(node, "await_peers_gone"):
                    node.await_peers_gone()     # teardowns one after the other (Fast DDS deadlock)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
