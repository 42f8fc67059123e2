"""What the tests share: a bounded wait on a condition, the ROS peer (a private rclpy
context and node through which a test talks to the nodes under test; the ``peer`` fixture
of conftest.py), and a launcher run in a thread.

rclpy and the launcher are imported on first use, so that the fast subset
(``pytest -m "not slow"``) never loads ROS.
"""
from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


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
        from nnac_ros.ros.launch import Launcher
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
        assert self.result is not None, "the launcher did not finish: " + self.state()
        return self.result

    def state(self) -> str:
        """Each node's status and last lines (what a run that did not finish was doing)."""
        out = []
        for c in self.la.children:
            lines = " | ".join(str(x) for x in list(c.lines)[-4:])
            out.append(f"{c.name} (exit {c.proc.poll()}): {lines}")
        return "; ".join(out)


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


def run_cli(argv) -> tuple:
    """``nnac argv`` in this process: (exit status, stdout, stderr); a usage error that
    argparse ends with ``SystemExit`` gives its status."""
    import io
    from contextlib import redirect_stderr, redirect_stdout

    from nnac_ros.cli import main as cli
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = cli.main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def child_pids(marker: str) -> list:
    """The pids of this process's children whose command line contains ``marker`` (from
    /proc): a benchmark that reaps its processes leaves none."""
    me, pids = os.getpid(), []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{d}/cmdline", "rb") as f:
                cmd = f.read().decode(errors="replace")
        except OSError:
            continue
        if ppid == me and marker in cmd:
            pids.append(int(d))
    return pids


def float_bits(a):
    """The IEEE-754 bits of ``a`` as uint64: equal arrays of these are equal bit for bit
    (NaN payloads and signed zeros included)."""
    import numpy as np
    return np.ascontiguousarray(np.asarray(a, dtype=float)).view(np.uint64)


def assert_bag_is_sim_bit_for_bit(bag, res) -> None:
    """Every series a lockstep recording shares with the simulator's run ``res`` -- y, u,
    the plant record (x, Delta, the u applied), the reference topics and the controller's
    diagnostics -- equal bit for bit over the run's steps."""
    import numpy as np

    from nnac_ros import interface
    from nnac_ros.bag import read_bag
    data = read_bag(bag)
    n = res.steps
    prec, crec = data[interface.PLANT_RECORD], data[interface.CONTROLLER_RECORD]
    assert prec.fields == interface.plant_record_fields(res.n_states)
    got = {interface.Y: data[interface.Y].values, interface.U: data[interface.U].values, "delta": prec.field("delta"),
           "u_applied": prec.field("u_applied")}
    want = {interface.Y: res.y, interface.U: res.u, "delta": res.delta, "u_applied": res.u}
    for i in range(res.n_states):
        got[f"x{i + 1}"], want[f"x{i + 1}"] = prec.field(f"x{i + 1}"), res.x[:, i]
    for i, name in enumerate(interface.reference_topics(res.r)):
        got[name], want[name] = data[name].values, res.ref[:, i]
    for name in ("u_l", "u_ad", "u_r", "e_tilde", "w_norm", "v_norm", "phi"):
        got[name], want[name] = crec.field(name), res.diag[name]
    for key, ref in want.items():
        g = np.asarray(got[key])[:n]
        assert g.size == n, f"{key}: {g.size} samples in the bag, {n} in the simulator"
        bad = np.flatnonzero(float_bits(g) != float_bits(ref))
        assert bad.size == 0, f"{key} differs first at step {bad[0]}: {g[bad[0]]!r} vs {ref[bad[0]]!r}"


def assert_bag_equals_sim_step_by_step(bag, res) -> None:
    """The bag of a lockstep network run holds, step by step, what the offline simulator's
    ``res`` computed: every stream's values (to 1e-12), the per-step records' fields, /clock
    every clock_every-th step and the last, and every sample stamped at its step's time."""
    import numpy as np

    from nnac_ros import interface
    from nnac_ros.bag import read_bag
    from nnac_ros.core import Scenario
    data = read_bag(bag)
    n = res.steps
    prec, crec = data[interface.PLANT_RECORD], data[interface.CONTROLLER_RECORD]
    assert prec.fields == interface.plant_record_fields(res.n_states)
    assert crec.fields == interface.CONTROLLER_RECORD_FIELDS
    pairs = {interface.Y: data[interface.Y].values, interface.U: data[interface.U].values, "delta": prec.field("delta"),
             "u_applied": prec.field("u_applied"), "u_age": prec.field("u_age"), "y_step": crec.field("y_step")}
    want = {interface.Y: res.y, interface.U: res.u, "delta": res.delta, "u_applied": res.u, "u_age": np.zeros(n),
            "y_step": np.arange(n, dtype=float)}
    for i, name in enumerate(interface.reference_topics(res.r)):
        pairs[name], want[name] = data[name].values, res.ref[:, i]
    for i in range(res.n_states):
        pairs[f"x{i + 1}"], want[f"x{i + 1}"] = prec.field(f"x{i + 1}"), res.x[:, i]
    for name in ("e", "u_l", "u_ad", "u_r", "e_tilde", "w_norm", "v_norm", "phi"):
        pairs[name], want[name] = crec.field(name), res.diag[name]
    for topic, ref in want.items():
        got = pairs[topic][:n]
        assert got.size == n, f"{topic}: {got.size} samples in the bag, {n} in the simulator"
        bad = np.flatnonzero(np.abs(got - ref) > 1e-12)
        assert bad.size == 0, f"{topic} differs first at step {bad[0]}: {got[bad[0]]!r} vs {ref[bad[0]]!r}"
    # /clock: every clock_every-th step (default 10) and the last, each at its step's time
    every = Scenario.load("robust").params()["plant_node"]["clock_every"]
    clock_steps = sorted(set(range(0, n, every)) | ({n - 1} if res.diverged_at is None else set()))
    t = data[interface.CLOCK_TOPIC].values
    np.testing.assert_allclose(t, np.array(clock_steps) * res.td, rtol=0, atol=1e-9)
    # the loop's streams are stamped at their step's simulated time, to the nanosecond of
    # the plant's /clock of that step
    step_ns = np.array([int(round(k * res.td * 1e9)) for k in range(n)], dtype=np.int64)
    np.testing.assert_array_equal(data[interface.CLOCK_TOPIC].log_time_ns, step_ns[clock_steps])
    for topic in (interface.Y, interface.PLANT_RECORD, interface.U, interface.CONTROLLER_RECORD,
                  *interface.reference_topics(res.r)):
        got = np.asarray(data[topic].log_time_ns[:n], dtype=np.int64)
        assert np.array_equal(got, step_ns), (topic, np.flatnonzero(got != step_ns)[:5])


def assert_lockstep_network_is_sim(scenario, duration: float, bag, res) -> None:
    """Run ``scenario`` (a loaded Scenario) through the node network in lockstep for
    ``duration`` s, recorded to ``bag``: it ends normally and records ``res`` (the
    simulator's run of the same scenario) bit for bit."""
    from nnac_ros.ros.launch import Launcher
    out = Launcher(scenario, "lockstep", duration, bag=str(bag), domain_id=int(os.environ["ROS_DOMAIN_ID"])).run()
    assert out.code == 0, out.reason
    assert_bag_is_sim_bit_for_bit(bag, res)


def run_node_with_params(node: str, tmp_path, extra: str, env=None, name: str = "extra.yaml"):
    """``python -m node`` on the robust scenario's parameters file and then ``extra`` (YAML
    text, written to ``tmp_path / name``) as a second one, in ``env`` (default
    ``ros_env()``): the finished process, its output as text."""
    from nnac_ros.core import Scenario
    from nnac_ros.runtime.env import ros_env
    scen = Scenario.load("robust").write(tmp_path / "p.yaml")
    f = tmp_path / name
    f.write_text(extra)
    return subprocess.run([sys.executable, "-m", node, "--ros-args", "--params-file", str(scen), "--params-file",
                           str(f)], cwd=ROOT, env=ros_env() if env is None else env, capture_output=True, text=True,
                          timeout=60)


def end_ros_test(proc, executor, node, context) -> None:
    """The end of a test that ran ``proc`` against its own rclpy ``node``: kill the process
    if it still runs, then shut down the executor, the node and the context (each of the
    first three may be None: the test failed before it was made)."""
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait(timeout=10)
    if executor is not None:
        executor.shutdown(timeout_sec=1.0)
    if node is not None:
        node.destroy_node()
    context.try_shutdown()


def expm_decimal(a):
    """e^A in 50-digit decimal arithmetic (Taylor series of A 2^-s, squared s times): the
    exact value to compare a float matrix exponential with."""
    from decimal import Decimal, localcontext

    import numpy as np
    with localcontext() as ctx:
        ctx.prec = 50
        n = a.shape[0]
        norm = max(sum(abs(v) for v in a[:, j]) for j in range(n))
        s = max(0, int(np.ceil(np.log2(max(norm, 1e-300)))) + 4)
        A = [[Decimal(float(v)) / 2 ** s for v in row] for row in a]

        def mm(x, y):
            return [[sum(x[i][k] * y[k][j] for k in range(n)) for j in range(n)] for i in range(n)]
        term = [[Decimal(int(i == j)) for j in range(n)] for i in range(n)]
        e = [row[:] for row in term]
        for k in range(1, 40):
            term = [[v / k for v in row] for row in mm(term, A)]
            e = [[x + y for x, y in zip(r1, r2)] for r1, r2 in zip(e, term)]
        for _ in range(s):
            e = mm(e, e)
        return np.array([[float(v) for v in row] for row in e])


def without_rt() -> None:
    """Pre-exec of a child that may not have SCHED_FIFO: rtprio limit 0 and (for root)
    CAP_SYS_NICE out of its bounding set (PR_CAPBSET_DROP), so that the program it execs
    lacks it: the situation of a user without the capability or a container without
    ``--cap-add=sys_nice``."""
    import ctypes
    import resource
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    ctypes.CDLL(None).prctl(24, 23, 0, 0, 0)       # PR_CAPBSET_DROP, CAP_SYS_NICE
