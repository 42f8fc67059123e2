"""What the tests share: a bounded wait on a condition, the ROS peer (a private rclpy
context and node through which a test talks to the nodes under test; the ``peer`` fixture
of conftest.py), and a launcher run in a thread.

rclpy and the launcher are imported on first use, so that the fast subset
(``pytest -m "not slow"``) never loads ROS.
"""
from __future__ import annotations

import os
import threading
import time

import pytest


def wait_until(pred, timeout: float, what, step=None, poll: float = 0.01):
    """Return ``pred()`` once it is true; fail the test after ``timeout`` seconds, saying
    what it waited for (``what``: a text, or a callable giving one, e.g. with what was seen).

    ``step`` runs between two checks (default: sleep ``poll`` seconds), e.g. one turn of
    an executor.  The bound is a failure, never a measurement: nothing is asserted about
    how long the condition took."""
    deadline = time.monotonic() + timeout
    while True:
        got = pred()
        if got:
            return got
        if time.monotonic() >= deadline:
            pytest.fail(f"timed out after {timeout:g} s waiting for {what() if callable(what) else what}")
        if step is None:
            time.sleep(poll)
        else:
            step()


class Peer:
    """A private rclpy context (this test run's ROS_DOMAIN_ID, localhost discovery: see
    conftest.py) with one node and its executor."""

    def __init__(self, name: str = "nnac_test_peer"):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self.context = Context()
        rclpy.init(context=self.context)
        try:
            self.node = rclpy.create_node(name, context=self.context)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except BaseException:
            self.context.try_shutdown()
            raise

    def spin_once(self, timeout: float = 0.01) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def spin_for(self, seconds: float) -> None:
        """Run callbacks for ``seconds``: pacing only (e.g. samples spread over a run's
        steps); to wait for something, use :meth:`spin_until`."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin_once()

    def spin_until(self, pred, timeout: float, what):
        """:func:`wait_until` with callbacks running between the checks."""
        return wait_until(pred, timeout, what, step=self.spin_once)

    def close(self) -> None:
        self.node.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()


class Background:
    """A launcher run in a thread; ``started`` is set once the plant steps.

    Realtime fault tests use the relative-degree-1 plant in adaptive mode: they test the
    nodes' fault handling, and keep out of it the robust term's own instability under
    large transients (its loop uR -> zeta -> g -> uR has gain phi (2 + ||V|| + ||w||),
    which exceeds 1 once phi has grown; see the reproduction report)."""

    def __init__(self, scenario, tmp_path, mode="realtime", duration=6.0, overrides=(), **kw):
        from nnac_ros.core import Scenario
        from nnac_ros.launch import Launcher
        self.started = threading.Event()
        self.la = Launcher(Scenario.load(scenario, list(overrides)), mode, duration, bag=str(tmp_path / "bag"),
                           domain_id=int(os.environ["ROS_DOMAIN_ID"]), progress=lambda t, of: self.started.set(),
                           **kw)
        self.result = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        assert self.started.wait(60), "the plant did not start"

    def _run(self):
        self.result = self.la.run()

    def join(self, timeout=120):
        self.thread.join(timeout)
        assert self.result is not None, "the launcher did not finish"
        return self.result


def write_float64_table(bag, t_ns, columns, clock: bool = False) -> None:
    """Write Float64 series on one time base into the open ``BagWriter`` ``bag`` with its
    public vectorised path (``write_many``), step-major as a live recording interleaves
    them: per step the /clock message if ``clock`` (its topic registered here), then each
    column in the given order."""
    import numpy as np

    from nnac_ros.bag import CLOCK, CLOCK_QOS, TopicInfo
    from nnac_ros.bag.messages import encode_clock_array, encode_float64_array
    t = np.asarray(t_ns, dtype=np.int64)
    names, payloads = list(columns), [encode_float64_array(np.asarray(v, np.float64)) for v in columns.values()]
    if clock:
        bag.add_topic(TopicInfo("/clock", CLOCK, CLOCK_QOS))
        names, payloads = ["/clock", *names], [encode_clock_array(t), *payloads]
    times = np.repeat(t, len(names))
    bag.write_many(names, np.tile(np.arange(len(names)), len(t)), times, times,
                   np.stack(payloads, axis=1).reshape(-1))
