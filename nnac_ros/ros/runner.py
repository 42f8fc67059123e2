"""The common ``main()`` of every node program (ros2/examples style on Jazzy):
``rclpy.init(); spin; destroy_node(); rclpy.try_shutdown()``, with the node's own
handling of SIGINT, SIGTERM, SIGHUP and SIGQUIT (:data:`~nnac_ros.interface.STOP_SIGNALS`:
the loop ends with the context up, the last samples are acknowledged, then the node
finishes), its command line and settings checked before rclpy sees them
(:func:`check_node_args`, :mod:`nnac_ros.runtime.settings`), and exit statuses a launcher
can act on (:mod:`nnac_ros.interface`, ``EXIT_*``): bad input
(:class:`~nnac_ros.interface.UsageError`) is one line and ``EXIT_PARAMS``; anything else is a
bug and keeps its traceback."""
from __future__ import annotations

import gc
import os
import re
import sys

from nnac_ros.runtime import settings
from nnac_ros.runtime.env import domain_id_from_env, ensure_local_discovery
from nnac_ros.runtime.netwait import wait_for_network

from ..interface import EXIT_OK, EXIT_PARAMS, STOP_SIGNALS, UsageError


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


EXECUTOR_VAR = settings.EXECUTOR.name


def events_executor() -> bool:
    """``NNAC_EXECUTOR=events`` (``nnac launch --executor events``): the loop nodes spin
    rclpy's ``EventsExecutor``.  It cannot
    serve a callback that takes the message info (rclpy 7.1.6: ``SystemError: null
    argument to internal routine``), so those subscriptions (the recorder's and the
    realtime loop's sequence numbers, the plant's /yd for the run's metrics without a
    bag) stay FastLoop's or are left out there."""
    return settings.executor() == "events"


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
    lean = hooks is not None and not events and settings.executor() != "single"
    _enter_realtime(node)
    try:
        if lean:
            from .fastloop import FastLoop
            FastLoop(node, executor, stop=stopped, drain=drain_on_signal).spin()
        else:
            while not stopped() and rclpy.ok(context=node.context):
                executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown(timeout_sec=0.5)


def _enter_realtime(node) -> None:
    """``NNAC_RT_PRIORITY`` > 0 (``nnac launch --priority rt`` sets it for the plant and the
    controller; a node started by hand takes it from its environment): this thread, which
    runs the loop, goes SCHED_FIFO with its memory locked and, with ``NNAC_RT_CPU``, pinned
    (:func:`nnac_ros.runtime.sched.enter_realtime`).  Called once the node is built, so
    that the DDS threads made so far keep the process's policy; those made later start at
    SCHED_OTHER (``SCHED_RESET_ON_FORK``).  A refusal is one warning line naming what to
    grant, and the node runs on at its niceness."""
    prio = settings.rt_priority()
    if not prio:
        return
    from nnac_ros.runtime import sched
    got, line = sched.enter_realtime(prio, settings.rt_cpu(), settings.rt_lock_memory(),
                                     settings.rt_dds_priority())
    log = node.get_logger()
    if line:
        log.warning(line)
    log.info(f"loop thread: {got}")


#: what rcl says of a ROS argument it cannot parse, and what the node asks for instead
_ROS_ARG_HINTS = {"remap rule": "expected -r FROM:=TO, e.g. -r /y:=/robot/y",
                  "parameter override rule": "expected -p NAME:=VALUE, e.g. -p duration:=5.0",
                  "log level": "expected --log-level LEVEL: debug, info, warn, error or fatal"}


def _params_files(args) -> list[str]:
    """The ``--params-file`` files of the ROS part of ``args``."""
    from .paramdecl import ros_arguments
    return [f for f in ros_arguments(args)[0] if f is not None]


def _rcl_reason(exc: BaseException) -> str:
    """rcl's message about a bad ROS argument in one line, without its source locations
    (``, at /project/src/...c:271``) and with what is expected instead of a lexer detail."""
    text = re.sub(r",? at /\S+:\d+", "", str(exc))
    text = " ".join(text.replace("Failed to parse ROS arguments: ", "").split())
    for what, hint in _ROS_ARG_HINTS.items():
        if f"parse {what}" in text:
            return text.split(". Error:", 1)[0] + f"; {hint}"
    return text


def check_node_args(node_name: str, args) -> None:
    """Refuse what rclpy.init would refuse with a traceback, and what it would let pass
    unseen: a ``--params-file`` that is missing, unreadable or not a parameters file rcl
    parses, a malformed remap (``-r /y``) or parameter rule, an unknown ROS option, an
    argument that is no ROS argument at all (``reference_node --bogus``: ``ros2 run`` puts
    the user's arguments before ``--ros-args``), a ``ROS_DOMAIN_ID`` that is no domain
    id and a bad value of a node's setting (``NNAC_EXECUTOR``, ``NNAC_NET_WAIT_S``,
    ``NNAC_STEP_STAMPS``).  Raises :class:`~nnac_ros.ros.paramdecl.ParameterError` naming it (exit status 2
    and one line, as for a bad parameter value)."""
    from rclpy.utilities import remove_ros_args

    from .paramdecl import ParameterError
    for f in _params_files(args):
        if not os.path.isfile(f) or not os.access(f, os.R_OK):
            why = "no such file" if not os.path.exists(f) else (
                "a directory" if os.path.isdir(f) else "not readable")
            raise ParameterError(f"{node_name}: --params-file {f}: {why}")
    try:
        rest = remove_ros_args(list(args))
    except Exception as exc:  # noqa: BLE001  (rclpy's RCLInvalidROSArgsError, UnknownROSArgsError)
        if type(exc).__name__ == "UnknownROSArgsError":
            raise ParameterError(f"{node_name}: unknown ROS argument(s) {' '.join(_named_args(exc))} after "
                                 "--ros-args; allowed: --params-file FILE, -p NAME:=VALUE, -r FROM:=TO and the "
                                 "other options of ROS 2's --ros-args") from None
        raise ParameterError(f"{node_name}: {_rcl_reason(exc)}") from None
    for f in _params_files(args):       # (rcl takes a file of one word, "hello", for an empty one)
        doc = _yaml_document(f)
        if doc is not None and not isinstance(doc, dict):
            raise ParameterError(f"{node_name}: --params-file {f}: not a parameters file: a {type(doc).__name__} "
                                 "where node sections are expected (NODE: {ros__parameters: {NAME: VALUE}})")
    if rest[1:]:
        raise ParameterError(f"{node_name}: unknown argument(s) {' '.join(rest[1:])}; a node takes only ROS "
                             f"arguments: {node_name} --ros-args --params-file FILE -p NAME:=VALUE -r FROM:=TO")
    try:
        domain_id_from_env()
        settings.executor()
        settings.net_wait_s()
        settings.step_stamps()
        settings.rt_priority()
        settings.rt_dds_priority()
        settings.rt_lock_memory()
        cpu = settings.rt_cpu()
        if cpu is not None:
            from nnac_ros.runtime.sched import check_cpu
            try:
                check_cpu(cpu)
            except ValueError as exc:
                raise UsageError(f"{settings.RT_CPU.name}={cpu}: {exc}") from None
    except UsageError as exc:
        raise ParameterError(f"{node_name}: {exc}") from None


def _yaml_document(path: str):
    """The YAML document in ``path``; None when it is empty or not YAML that PyYAML reads
    (rcl, which has read it, is the judge then)."""
    import yaml
    try:
        with open(path, encoding="utf-8") as fh:
            return yaml.safe_load(fh)
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return None


def _named_args(exc: BaseException) -> list[str]:
    """The arguments an ``UnknownROSArgsError`` names (its message is a Python list)."""
    import ast
    try:
        got = ast.literal_eval(str(exc))
    except (ValueError, SyntaxError):
        return [str(exc)]
    return [str(a) for a in got] if isinstance(got, list) else [str(got)]


def _say(text: str, err: bool = False) -> None:
    """Print a line; a terminal that is gone (closed: SIGHUP, EIO) is not an error of the node."""
    try:
        print(text, file=sys.stderr if err else sys.stdout, flush=True)
    except (OSError, ValueError):
        pass


def run_node(factory, args=None, *, drain_on_signal: bool = False) -> int:
    """Create the node with ``factory()`` inside an initialised rclpy and spin it.

    ``drain_on_signal`` (the recorder): a stop signal does not shut the context down at
    once; the loop first takes every message already delivered to the node, then returns,
    so that the node can finish (close its bag) with nothing lost."""
    from .paramdecl import ParameterError
    args = sys.argv if args is None else args
    try:
        check_node_args(factory.node_name, args)
    except ParameterError as exc:
        _say(f"error: {exc}", err=True)
        return EXIT_PARAMS
    ensure_local_discovery()
    wait_for_network()      # Fast DDS takes the host's interfaces once, at rclpy.init (netwait)
    import signal

    import rclpy
    from rclpy.signals import SignalHandlerOptions
    # Own stop-signal handling: the loop ends cleanly with the context still up, so the
    # node's last samples are acknowledged (and the recorder drains) before exit.
    stop = {"signal": None}
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)

    def on_signal(signum, frame):
        if stop["signal"] is not None:      # a second signal: give up waiting
            raise KeyboardInterrupt
        stop["signal"] = signum

    for sig in STOP_SIGNALS:
        signal.signal(sig, on_signal)
    if settings.machine_lines():     # a mark for `nnac launch --timing`
        rclpy.logging.get_logger("nnac").info("rclpy up")
    return _run(factory, lambda: stop["signal"] is not None, drain_on_signal)


def _run(factory, stopped, drain_on_signal: bool) -> int:
    """Construct the node, spin it until ``stopped()`` or its end, finish it; the exit status."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    node = None
    code = EXIT_OK
    run_ended = False
    try:
        node = factory()    # (UsageError: a parameter the model refuses, e.g. a plant's relative degree)
        # Everything allocated so far (modules, the node) is long-lived: move it out of the
        # collector's reach, so a full collection during the run does not walk it and
        # stall the loop (a full collection over the objects of numpy, scipy and rclpy takes
        # several periods of the loop: docs/benchmarks.md).
        gc.collect()
        gc.freeze()
        _spin(node, stopped, drain_on_signal)
    except StopNode as end:
        code = end.code
        run_ended = code == EXIT_OK         # the run's end (not a signal): the peers end with it
        if end.reason:
            _say(end.reason, err=bool(code))
    except UsageError as exc:       # (ParameterError is one): EXIT_PARAMS, one line
        _say(f"error: {exc}", err=True)
        code = EXIT_PARAMS
    except (KeyboardInterrupt, ExternalShutdownException):
        code = EXIT_OK
    finally:
        if node is not None:
            _finish(node, run_ended)
        rclpy.try_shutdown()
    return code


def _finish(node, run_ended: bool) -> None:
    """The node's end: its last words (``on_exit``), last /diagnostics and samples while
    the context is up, the peers' teardowns first at the run's end, then the node goes."""
    import rclpy
    ok = rclpy.ok(context=node.context)
    try:
        node.on_exit(ok)        # (its last counters, its SUMMARY line)
    except Exception as exc:  # noqa: BLE001  (report, still shut down)
        _say(f"error while finishing: {exc}", err=True)
    if ok:
        if hasattr(node, "final_diagnostics"):
            node.final_diagnostics()
        _flush_publishers(node)     # one moment for every last sample, on_exit's included
        if run_ended and hasattr(node, "await_peers_gone"):
            node.await_peers_gone()     # teardowns one after the other (Fast DDS deadlock)
    node.destroy_node()
