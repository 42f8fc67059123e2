"""The common ``main()`` of every node program (ros2/examples style on Jazzy):
``rclpy.init(); spin; destroy_node(); rclpy.try_shutdown()``, Ctrl-C and external
shutdown handled, and exit statuses a launcher can act on."""
from __future__ import annotations

import os
import sys

from .env import ensure_local_discovery

EXIT_OK = 0
EXIT_PARAMS = 2        # invalid parameter / design refused at start-up
EXIT_DIVERGED = 3      # the plant's divergence guard stopped the run
EXIT_FAILED = 1


class StopNode(Exception):
    """Raised from a callback to end ``spin()`` with an exit status."""

    def __init__(self, code: int = EXIT_OK, reason: str = ""):
        super().__init__(reason)
        self.code = code
        self.reason = reason


def make_executor():
    """The node's ordinary executor.  By default its data subscriptions and hot timers
    run in :class:`~nnac_ros.ros.fastloop.FastLoop`, which gives this executor a
    non-blocking turn every 20 ms; ``NNAC_EXECUTOR=single`` spins only this executor
    (rclpy's plain SingleThreadedExecutor path, slower)."""
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()


def run_node(factory, args=None) -> int:
    """Create the node with ``factory()`` inside an initialised rclpy and spin it."""
    ensure_local_discovery()
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from .paramdecl import ParameterError
    args = sys.argv if args is None else args
    rclpy.init(args=args)
    node = None
    code = EXIT_OK
    try:
        node = factory()
        executor = make_executor()
        executor.add_node(node)
        try:
            if getattr(node, "fast_subscriptions", None) is not None and os.environ.get("NNAC_EXECUTOR") != "single":
                from .fastloop import FastLoop
                FastLoop(node, executor).spin()
            else:
                executor.spin()
        finally:
            executor.shutdown(timeout_sec=0.5)
    except StopNode as stop:
        code = stop.code
        if stop.reason:
            print(stop.reason, file=sys.stderr if code else sys.stdout, flush=True)
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        code = EXIT_PARAMS
    except (KeyboardInterrupt, ExternalShutdownException):
        code = EXIT_OK
    finally:
        if node is not None:
            try:
                node.on_exit(rclpy.ok(context=node.context))
            except Exception as exc:  # noqa: BLE001  (report, still shut down)
                print(f"error while finishing: {exc}", file=sys.stderr, flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
