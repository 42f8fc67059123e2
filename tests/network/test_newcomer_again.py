"""Issue 34, "Tried as a new user would, again": each point a new user hit, as a test.

A closed terminal during a run, nodes started by hand with bad arguments, diagnostics
that name what was measured, the pairing line of a foreign plant, the benches' domain,
no reference sample past the run, labels that say their window, the Monte Carlo figure,
and the README's files and timings."""
from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import run_cli
from nnac_ros import interface

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()
#: the README and the docs/ pages, one text: the examples that write files are spread over both
README_AND_DOCS = "\n".join([README] + [p.read_text() for p in sorted((ROOT / "docs").glob("*.md"))])
NODES = (interface.PLANT_NODE, interface.CONTROLLER_NODE, interface.REFERENCE_NODE, interface.RECORDER_NODE)


def _env(**extra) -> dict:
    from nnac_ros.runtime.env import ros_env
    env = ros_env()
    env.pop(interface.MACHINE_LINES_VAR, None)
    env.update(extra)
    return env


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


# -- 1. SIGHUP and SIGQUIT: the run ends as with Ctrl-C ------------------------------------
def _launch(tmp_path, **kw) -> subprocess.Popen:
    """``nnac launch`` of a long lockstep run recorded to tmp_path/bag, its temporary
    folder under tmp_path/tmp."""
    (tmp_path / "tmp").mkdir(exist_ok=True)
    return subprocess.Popen([sys.executable, "-m", "nnac_ros.cli", "launch", "--duration", "120", "--bag",
                             str(tmp_path / "bag")], cwd=ROOT, env=_env(TMPDIR=str(tmp_path / "tmp")), **kw)


def _read_until(fd: int, pattern: bytes, timeout: float) -> bytes:
    """Read ``fd`` until ``pattern`` appears (fail after ``timeout`` s)."""
    buf = b""
    deadline = time.monotonic() + timeout
    while pattern not in buf:
        left = deadline - time.monotonic()
        if left <= 0:
            pytest.fail(f"timed out after {timeout:g} s waiting for {pattern!r}; got {buf[-500:]!r}")
        r, _, _ = select.select([fd], [], [], min(left, 0.5))
        if r:
            try:
                chunk = os.read(fd, 4096)
            except OSError:
                chunk = b""
            if not chunk:
                pytest.fail(f"the output ended before {pattern!r}: {buf[-500:]!r}")
            buf += chunk
    return buf


def _assert_bag_whole_and_tmp_clean(tmp_path) -> None:
    from nnac_ros.bag import verify_bag
    rep = verify_bag(tmp_path / "bag")
    assert rep.ok, str(rep)
    code, out, err = run_cli(["bag", "info", str(tmp_path / "bag"), "--params"])      # what --replay reads
    assert code == 0 and "ros__parameters" in out, err
    assert list((tmp_path / "tmp").iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGQUIT], ids=["SIGHUP", "SIGQUIT"])
def test_launch_stopped_by_hup_or_quit_ends_as_with_ctrl_c(tmp_path, sig):
    p = _launch(tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _read_until(p.stderr.fileno(), b"t = ", 90)          # the plant steps
        p.send_signal(sig)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 128 + sig, (p.returncode, err)
    assert f"nnac launch: interrupted by {sig.name}" in err.decode(), err
    assert b"Traceback" not in out + err
    _assert_bag_whole_and_tmp_clean(tmp_path)


@pytest.mark.slow
def test_closing_the_terminal_during_launch_leaves_a_whole_bag(tmp_path):
    """The terminal closed: the launcher (its controlling process) gets SIGHUP and can no
    longer write to it (EIO)."""
    import fcntl
    import termios
    master, slave = os.openpty()

    def own_terminal():
        os.setsid()
        fcntl.ioctl(0, termios.TIOCSCTTY, 0)
    try:
        p = _launch(tmp_path, stdin=slave, stdout=slave, stderr=slave, preexec_fn=own_terminal)
    finally:
        os.close(slave)
    try:
        _read_until(master, b"t = ", 90)
    finally:
        os.close(master)                # the terminal goes
    try:
        assert p.wait(timeout=60) == 128 + signal.SIGHUP
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    _assert_bag_whole_and_tmp_clean(tmp_path)


def _start_node(name: str, tmp_path, *ros_args) -> subprocess.Popen:
    """A node started by hand on the robust scenario, its output merged; it says "rclpy
    up" (NNAC_MACHINE_LINES) once its signal handlers are in place."""
    from nnac_ros.core.scenario import resolve_scenario
    argv = [sys.executable, "-m", interface.NODE_MODULES[name], "--ros-args", "--params-file",
            str(resolve_scenario("robust")), *ros_args]
    return subprocess.Popen(argv, cwd=ROOT, env=_env(**{interface.MACHINE_LINES_VAR: "1"}), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGQUIT], ids=["SIGHUP", "SIGQUIT"])
def test_every_node_ends_cleanly_on_hup_and_quit(tmp_path, sig):
    bag = tmp_path / "bag"
    procs = {n: _start_node(n, tmp_path, *(["-p", f"output:={bag}"] if n == interface.RECORDER_NODE else []))
             for n in NODES}
    outs = {}
    try:
        for p in procs.values():
            _read_until(p.stdout.fileno(), b"rclpy up", 60)
        for p in procs.values():
            p.send_signal(sig)
        for name, p in procs.items():
            outs[name] = p.communicate(timeout=60)[0].decode(errors="replace")
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.communicate()
    for name, p in procs.items():
        assert p.returncode == 0, (name, p.returncode, outs.get(name, "")[-1500:])
        assert "Traceback" not in outs[name], (name, outs[name])
    rec = interface.parse_line(_lines(outs[interface.RECORDER_NODE])[-1])
    assert rec is not None and rec[0] == interface.SUMMARY and rec[1]["bag"] == str(bag), outs
    from nnac_ros.bag import verify_bag
    assert verify_bag(bag).ok


# -- 1. what killed launchers and pickers leave behind is cleaned at the next start ---------
def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_launch_folders_of_dead_launchers_are_removed(tmp_path):
    from nnac_ros.ros.launch import LEGACY_WORKDIR_AGE_S, clean_stale_workdirs
    dead = tmp_path / f"nnac_launch_{_dead_pid()}_abcd1234"
    alive = tmp_path / f"nnac_launch_{os.getpid()}_efgh5678"
    old = tmp_path / "nnac_launch_k2j4h5g6"              # (no pid in its name: made by an older launcher)
    young = tmp_path / "nnac_launch_q1w2e3r4"
    named = tmp_path / "nnac_launch_z9x8c7v6"
    other = tmp_path / "not_ours_12"
    for d in (dead, alive, old, young, named, other):
        d.mkdir()
        (d / "params.yaml").write_text("/**: {ros__parameters: {}}\n")
    stale_t = time.time() - 2 * LEGACY_WORKDIR_AGE_S
    for d in (old, named):
        os.utime(d, (stale_t, stale_t))
    # a node of a live run names its folder on its command line (--params-file)
    holder = subprocess.Popen([sys.executable, "-c", "import sys; print(flush=True); sys.stdin.read()",
                               str(named / "params.yaml")], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        holder.stdout.readline()            # running, its command line in place
        removed = clean_stale_workdirs(str(tmp_path))
    finally:
        holder.communicate(b"", timeout=30)
    assert sorted(removed) == sorted([dead, old])
    assert sorted(x.name for x in tmp_path.iterdir()) == sorted(x.name for x in (alive, young, named, other))


def test_a_launcher_names_its_folder_with_its_pid_and_cleans_at_start(tmp_path, monkeypatch):
    """:meth:`Launcher.run` cleans before it makes its own folder, named with its pid."""
    import tempfile

    from nnac_ros.core import Scenario
    from nnac_ros.ros.launch import Launcher
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    stale = tmp_path / f"nnac_launch_{_dead_pid()}_abcd1234"
    stale.mkdir()
    la = Launcher(Scenario.load("robust"), "lockstep", 0.1, only=[], record=False, domain_id=0)
    seen = []
    monkeypatch.setattr(la, "_run", lambda params, t0: seen.append((params, stale.exists())) or None)
    la.run()
    (params, stale_there), = seen
    assert not stale_there and params.parent.name.startswith(f"nnac_launch_{os.getpid()}_")
    assert list(tmp_path.iterdir()) == []


def test_stale_domain_lock_files_are_removed_only_when_their_owner_is_dead(tmp_path, monkeypatch):
    from nnac_ros.runtime import env as rosenv
    lock_dir = tmp_path / "nnac_ros_domains"
    lock_dir.mkdir()
    monkeypatch.setattr(rosenv, "LOCK_DIR", str(lock_dir))
    (lock_dir / "11.lock").write_text(f"{_dead_pid()}\n")       # its owner was killed
    (lock_dir / "12.lock").write_text("")                       # killed before it wrote its pid
    (lock_dir / "13.lock").write_text(f"{os.getpid()}\n")       # a live owner's (not holding it: kept)
    (lock_dir / "notes.txt").write_text("x")
    code = ("import fcntl, os, sys; fd = os.open(sys.argv[1], os.O_RDWR); fcntl.flock(fd, fcntl.LOCK_EX); "
            "print('held', flush=True); sys.stdin.read()")
    (lock_dir / "14.lock").write_text(f"{_dead_pid()}\n")       # held by a live process (a stale pid in it)
    holder = subprocess.Popen([sys.executable, "-c", code, str(lock_dir / "14.lock")], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert sorted(rosenv.clean_stale_locks()) == [11, 12]
    finally:
        holder.communicate("", timeout=30)
    assert sorted(x.name for x in lock_dir.iterdir()) == ["13.lock", "14.lock", "notes.txt"]


# -- 2. nodes started by hand: bad arguments are one line and exit 2 ----------------------
BAD_ARGS = [
    (["--ros-args", "--params-file", "{d}/missing.yaml"], ["missing.yaml", "no such file"]),
    (["--ros-args", "--params-file", "{d}/malformed.yaml"], ["malformed.yaml", "Sequences"]),
    (["--ros-args", "--params-file", "{d}"], ["--params-file", "a directory"]),
    (["--ros-args", "--params-file"], ["--params-file", "No file path"]),
    (["--ros-args", "-r", "/y"], ["remap rule", "'-r /y'", "FROM:=TO"]),
    (["--ros-args", "-p", "duration"], ["parameter override rule", "'-p duration'", "NAME:=VALUE"]),
    (["--ros-args", "--bogus"], ["unknown ROS argument", "--bogus"]),
]
#: what rclpy let pass (the node ran as if nothing were wrong): tested on the programs, with a bound
UNSEEN_ARGS = [(["--bogus"], ["unknown argument", "--bogus", "--ros-args"]),
               (["--bogus", "--ros-args", "-p", "duration:=1.0"], ["unknown argument", "--bogus"]),
               (["--ros-args", "--params-file", "{d}/word.yaml"], ["word.yaml", "not a parameters file"])]


@pytest.fixture
def bad_dir(tmp_path):
    (tmp_path / "malformed.yaml").write_text("a: [1\n")
    (tmp_path / "word.yaml").write_text("hello\n")
    return tmp_path


def _node_main(name: str):
    """The node program's entry point (its console script's ``main``)."""
    import importlib
    module, func = interface.NODE_ENTRY_POINTS[name].split(":")
    return getattr(importlib.import_module(module), func)


@pytest.mark.parametrize("node", NODES)
@pytest.mark.parametrize("args, words", BAD_ARGS, ids=[" ".join(a) for a, _ in BAD_ARGS])
def test_node_refuses_bad_arguments_in_one_line(node, args, words, bad_dir, capsys):
    """Before rclpy.init (which would raise RCLError with a traceback, or run as if
    nothing were wrong): exit status 2, one line naming the argument."""
    argv = [node] + [a.format(d=bad_dir) for a in args]
    assert _node_main(node)(argv) == interface.EXIT_PARAMS
    out, err = capsys.readouterr()
    lines = _lines(err)
    assert len(lines) == 1 and out == "", (out, err)
    assert lines[0].startswith(f"error: {node}: "), lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])


def _run_node_program(node: str, args, env=None, timeout: float = 30.0) -> subprocess.CompletedProcess:
    """The node program as the README starts it; a node that runs as if nothing were wrong
    is stopped after ``timeout`` s (and the test fails on its status)."""
    p = subprocess.Popen([sys.executable, "-m", interface.NODE_MODULES[node], *args], cwd=ROOT,
                         env=env or _env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
        err += f"\n(still running after {timeout:g} s: killed)"
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


NODE_PROGRAM_ARGS = [(["--ros-args", "-r", "/y"], ["remap rule"]),
                     (["--ros-args", "--params-file", "{d}/missing.yaml"], ["missing.yaml"])] + UNSEEN_ARGS


@pytest.mark.parametrize("node", NODES)
@pytest.mark.parametrize("args, words", NODE_PROGRAM_ARGS, ids=[" ".join(a) for a, _ in NODE_PROGRAM_ARGS])
def test_node_program_started_by_hand_exits_2_with_one_line(node, args, words, bad_dir):
    """Nothing else on stderr (rcl's own "Failed to parse global arguments" line included),
    no traceback."""
    p = _run_node_program(node, [a.format(d=bad_dir) for a in args])
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    lines = _lines(p.stderr)
    assert len(lines) == 1 and lines[0].startswith(f"error: {node}: ") and p.stdout == "", p.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


@pytest.mark.parametrize("value", ["abc", "233"])
def test_node_refuses_a_bad_ros_domain_id(value):
    p = _run_node_program(interface.REFERENCE_NODE, [], env=_env(ROS_DOMAIN_ID=value))
    lines = _lines(p.stderr)
    assert p.returncode == 2 and len(lines) == 1, (p.returncode, p.stderr)
    assert f"ROS_DOMAIN_ID='{value}'" in lines[0] and "0-232" in lines[0], lines


@pytest.mark.slow
@pytest.mark.parametrize("node", NODES)
@pytest.mark.parametrize("param, word", [("duration:=-1.0", "'duration' = -1.0"), ("gama_w:=0.5", "gama_w")])
def test_node_refuses_a_bad_parameter_value_in_one_line(node, param, word, tmp_path):
    """Values rcl parses but the node's schema refuses (out of range, unknown)."""
    extra = ["-p", f"output:={tmp_path / 'bag'}"] if node == interface.RECORDER_NODE else []
    from nnac_ros.core.scenario import resolve_scenario
    p = subprocess.run([sys.executable, "-m", interface.NODE_MODULES[node], "--ros-args", "--params-file",
                        str(resolve_scenario("robust")), *extra, "-p", param], cwd=ROOT, env=_env(),
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    lines = _lines(p.stderr)
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in p.stderr, p.stderr


# -- 3. the plant's diagnostic names a second publisher only when the graph shows one -------
class _PlantLike:
    """What ``PlantNode._extra_u_text`` reads of the plant: its /u subscription, the graph's
    count of publishers there, the timing."""

    def __init__(self, publishers: int, lockstep: bool):
        self.sub_u = type("Sub", (), {"topic_name": "/u"})()
        self._n = publishers
        self.lockstep = lockstep

    def count_publishers(self, topic):
        assert topic == "/u"
        return self._n


@pytest.mark.parametrize("pubs, lockstep, late, says", [
    (1, False, 3, "3 late (an answer to an older y than the u held), 1 repeated (another answer to the y "
                  "already answered, as in a burst); 1 publisher on /u"),
    (1, False, 0, "4 repeated (another answer to the y already answered, as in a burst); 1 publisher on /u"),
    (1, True, 0, "each came with no y waiting for its answer (a repeated answer); 1 publisher on /u"),
    (2, False, 1, "; 2 publishers on /u"),
    (2, True, 0, "; 2 publishers on /u")])
def test_extra_u_names_what_was_measured(pubs, lockstep, late, says):
    from plant_node.node import PlantNode
    text = PlantNode._extra_u_text(_PlantLike(pubs, lockstep), 4, late)
    assert text.startswith("4 u that answer no new y in the last period") and text.endswith(says), text
    assert "second publisher" not in text


@pytest.mark.slow
def test_one_controller_with_late_answers_is_not_called_a_second_publisher(tmp_path):
    """The only publisher on /u (this test's node, named controller_node, ready for the
    controller and the reference) answers each y_k with the record of its u (``y_step``,
    ``u_seq``) and the u; every 10th answer is to an older y, k - 5, every 10th but one a
    repeated answer to y_(k-1).  The plant's WARN says what it measured and "1 publisher
    on /u"."""
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String

    from helpers import Peer
    from nnac_ros.core import Scenario
    from nnac_ros.loop import diagnostics as D
    from nnac_ros.ros.qos import DATA_QOS, READY_QOS
    params = Scenario.load("first-order-adaptive", ["all.timing=realtime", "all.duration=6.0"]).write(
        tmp_path / "p.yaml")
    peer = Peer(interface.CONTROLLER_NODE)
    node = peer.node
    pub_u = node.create_publisher(Float64, interface.U, DATA_QOS)
    pub_rec = node.create_publisher(Float64MultiArray, interface.CONTROLLER_RECORD, DATA_QOS)
    fields = interface.CONTROLLER_RECORD_FIELDS
    rec = Float64MultiArray()
    rec.layout.dim = [MultiArrayDimension(label=interface.record_label(fields), size=len(fields), stride=len(fields))]
    st = {"k": -1, "u_seq": 0}

    def answer(msg):
        st["k"] += 1
        k = st["k"]
        j = k - 5 if k % 10 == 0 and k > 10 else k - 1 if k % 10 == 5 and k > 10 else k
        st["u_seq"] += 1
        row = [0.0] * len(fields)
        row[fields.index("y_step")], row[fields.index("u_seq")] = float(j), float(st["u_seq"])
        rec.data = row
        pub_rec.publish(rec)                # (before the u: the plant finds it when the u comes)
        pub_u.publish(Float64(data=0.0))
    node.create_subscription(Float64, interface.Y, answer, DATA_QOS)
    ready = node.create_publisher(String, interface.READY, READY_QOS)
    for name in (interface.CONTROLLER_NODE, interface.REFERENCE_NODE):
        ready.publish(String(data=name))
    warns = []
    node.create_subscription(DiagnosticArray, D.TOPIC, lambda m: warns.extend(
        st.message for st in m.status if st.name.startswith("plant_node") and "answer no new y" in st.message),
        DATA_QOS)
    proc = subprocess.Popen([sys.executable, "-m", "plant_node", "--ros-args", "--params-file", str(params)],
                            cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        peer.spin_until(lambda: warns or proc.poll() is not None, 60, "a WARN about u that answer no new y")
        assert warns, proc.communicate(timeout=30)[0][-2000:]
    finally:
        proc.kill()
        proc.communicate()
        peer.close()
    assert "second publisher" not in warns[0] and "late (an answer to an older y" in warns[0], warns[0]
    assert "repeated (another answer to the y already answered" in warns[0] and "; 1 publisher on /u" in warns[0]


# -- 4. the pairing line waits for the graph's name of the paired node ----------------------
class _Graph:
    """A node's graph API as :class:`~nnac_ros.loop.pairing.Pairing` reads it: the
    endpoints on a topic, whose node names may not be known yet."""

    UNKNOWN_NS, UNKNOWN_NAME = "_NODE_NAMESPACE_UNKNOWN_", "_NODE_NAME_UNKNOWN_"

    def __init__(self, *gids):
        self.names = {g: None for g in gids}

    def get_publishers_info_by_topic(self, topic):
        return [type("Info", (), {"endpoint_gid": list(g), "node_namespace": "/" if n else self.UNKNOWN_NS,
                                  "node_name": n or self.UNKNOWN_NAME})() for g, n in self.names.items()]


def test_pairing_says_not_yet_known_and_names_the_node_when_it_comes():
    from nnac_ros.loop.pairing import Pairing
    graph = _Graph((1, 2), (3, 4))
    sub = type("Sub", (), {"topic_name": "/robot/y", "get_publisher_count": lambda self: 2})()
    pairing = Pairing(graph, sub)
    text = pairing.pair()
    assert "UNKNOWN" not in text and text == "2 publishers whose node is not yet known in the graph"
    assert pairing.learned_line() is None               # the graph still does not know
    graph.names[(1, 2)] = "robot"
    assert pairing.learned_line() == "paired with robot on /robot/y (its node's name, now known in the graph)"
    assert pairing.learned_line() is None               # said once
    assert pairing.names_text() == "robot and a publisher whose node is not yet known in the graph"
    graph.names[(3, 4)] = "robot_twin"
    assert "robot_twin" in pairing.learned_line() and pairing.names_text() == "robot and robot_twin"
    assert pairing.check() == {}                        # the named endpoints are the paired ones, not foreign


# -- 5. every bench runs in the domain it is given, ROS_DOMAIN_ID honoured ------------------
BENCH_BAD_DOMAIN = [(["bench", "floor", "--domain-id", "233"], {}, "--domain-id"),
                    (["bench", "floor", "--domain-id", "abc"], {}, "--domain-id"),
                    (["bench", "realtime", "--domain-id", "-1"], {}, "--domain-id"),
                    (["bench", "floor"], {"ROS_DOMAIN_ID": "abc"}, "ROS_DOMAIN_ID='abc'"),
                    (["bench", "foreign"], {"ROS_DOMAIN_ID": "300"}, "ROS_DOMAIN_ID='300'"),
                    (["bench", "--quick"], {"ROS_DOMAIN_ID": "x1"}, "ROS_DOMAIN_ID='x1'"),
                    (["launch", "--no-bag"], {"ROS_DOMAIN_ID": "abc"}, "ROS_DOMAIN_ID='abc'")]


@pytest.mark.parametrize("argv, env, word", BENCH_BAD_DOMAIN,
                         ids=[" ".join(a) + str(e) for a, e, _ in BENCH_BAD_DOMAIN])
def test_bench_refuses_a_bad_domain_in_one_line(argv, env, word, monkeypatch):
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    code, out, err = run_cli(argv)
    lines = _lines(err)
    assert code == 2 and len(lines) == 1, (code, out, err)
    assert word in lines[0] and lines[0].startswith("nnac ") and "232" in lines[0], lines[0]


@pytest.mark.parametrize("module", ["nnac_ros.bench.floor", "nnac_ros.bench.pingpong"])
def test_bench_modules_refuse_a_bad_domain_in_one_line(module):
    for args, env in ((["--domain-id", "999"], {}), ([], {"ROS_DOMAIN_ID": "abc"})):
        p = subprocess.run([sys.executable, "-m", module, "measure", *args], cwd=ROOT, env=_env(**env),
                           capture_output=True, text=True, timeout=60)
        lines = _lines(p.stderr)
        assert p.returncode == 2 and len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
        assert ("--domain-id" in lines[0]) == bool(args) and ("ROS_DOMAIN_ID" in lines[0]) == bool(env), lines


def test_run_domain_takes_the_given_id_then_the_environment_then_a_free_one(monkeypatch):
    from nnac_ros.runtime import env as rosenv
    monkeypatch.setenv("ROS_DOMAIN_ID", "77")
    with rosenv.run_domain(42) as d:
        assert d == 42
    with rosenv.run_domain() as d:
        assert d == 77
    monkeypatch.delenv("ROS_DOMAIN_ID")
    with rosenv.run_domain() as d:
        assert rosenv.DEFAULT_DOMAIN_RANGE[0] <= d < rosenv.DEFAULT_DOMAIN_RANGE[1] and d in rosenv._held_locks
    assert d not in rosenv._held_locks                     # released with the block
    with pytest.raises(ValueError, match="0-232"):
        monkeypatch.setenv("ROS_DOMAIN_ID", "abc")
        with rosenv.run_domain():
            pass


def _free_domain() -> int:
    from nnac_ros.runtime import env as rosenv
    lo, hi = rosenv.DEFAULT_DOMAIN_RANGE
    return next(d for d in range(hi - 1, lo, -1) if not rosenv.domain_in_use(d))


@pytest.mark.slow
def test_bench_floor_runs_in_the_domain_given_or_the_environments():
    import json
    d = _free_domain()
    code, out, err = run_cli(["bench", "floor", "--duration", "0.4", "--domain-id", str(d), "--json"])
    assert code == 0, err
    assert json.loads(out)["rows"][0]["domain_id"] == d and f"ROS_DOMAIN_ID {d}" in err
    from nnac_ros.bench.floor import measure_floor
    from nnac_ros.bench.pingpong import measure_pingpong
    assert measure_floor(0.002, 0.3, sleep_s=0.1, priority="normal")["domain_id"] == int(os.environ["ROS_DOMAIN_ID"])
    assert measure_pingpong(50, "rclpy", warmup=10, domain_id=d)["domain_id"] == d


# -- 6. no reference sample past the run's last step -----------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_bag_holds_as_many_reference_samples_as_y(tmp_path, mode):
    from nnac_ros.bag import bag_info
    from nnac_ros.core import Scenario
    from nnac_ros.ros.launch import Launcher
    res = Launcher(Scenario.load("robust"), mode, 0.5, bag=str(tmp_path / "bag"),
                   domain_id=int(os.environ["ROS_DOMAIN_ID"])).run()
    assert res.code == 0, res.reason
    counts = {t: s.count for t, s in bag_info(res.bag).topics.items()}
    steps = int(res.summary["steps"])
    assert steps == 250 and counts[interface.Y] == steps
    for topic in interface.reference_topics(2):
        assert counts[topic] == steps, (topic, counts[topic], steps)


# -- 7. labels that say the window they cover ----------------------------------------------
@pytest.mark.parametrize("duration, scope", [(2.0, "t = 0-2 s, the whole run"), (5.0, "t = 0-5 s, the whole run"),
                                             (7.0, "last 5 s")])
def test_the_last5_window_is_named_the_same_in_sim_and_launch(duration, scope):
    """``sim`` (its table) and ``launch`` (its result line) say the same window: a run of
    at most 5 s is the whole run, also at exactly 5 s."""
    from nnac_ros.cli.launch import _tracked_line
    from nnac_ros.core import Scenario, simulate
    from nnac_ros.core.metrics import format_table, last5_scope
    m = simulate(Scenario.load("robust"), duration).metrics
    assert last5_scope(m) == scope
    row = next(ln for ln in format_table({"robust": m}).splitlines() if ln.startswith("RMS(e)"))
    assert ("(" + scope + ")" in row) == (duration <= 5.0), row
    assert f"RMS(e) {scope} " in _tracked_line(m)


@pytest.mark.parametrize("duration", [2.0, 5.0])
def test_tv_after_5_s_of_a_run_that_ends_by_then_is_no_number(duration):
    from nnac_ros.core import Scenario, simulate
    from nnac_ros.core.metrics import format_table
    m = simulate(Scenario.load("robust"), duration).metrics
    assert m["tv_u_after5"] is None and m["tv_u"] > 0
    row = next(ln for ln in format_table({"robust": m}).splitlines() if ln.startswith("TV(u) t>5 s"))
    assert row.endswith(f"- (the run ends at {duration:g} s)"), row
    longer = simulate(Scenario.load("robust"), 5.5).metrics
    assert longer["tv_u_after5"] is not None and longer["tv_u_after5"] > 0


def test_max_of_a_diagnostic_undefined_at_some_steps_is_over_the_others():
    """A foreign-plant bag: steps before the controller answered have no controller record
    (NaN); max is over the steps that have one, as final is."""
    import numpy as np

    from nnac_ros.core.metrics import compute_metrics, format_table
    n = 100
    t = np.arange(n) * 0.002
    w = np.concatenate([np.full(40, np.nan), np.linspace(0.1, 0.5, 60)])
    m = compute_metrics(t, np.zeros(n), np.ones(n), np.zeros(n), 0.002, w_norm=w, v_norm=w, phi=-w)
    for name in ("w_norm", "v_norm", "phi"):
        assert m[f"{name}_max"] == pytest.approx(0.5) and abs(m[f"{name}_final"]) == pytest.approx(0.5)
    table = format_table({"run": m})
    assert not re.search(r"^(\|\|w\|\||phi) max\s+-$", table, re.MULTILINE), table
    none = compute_metrics(t, np.zeros(n), np.ones(n), np.zeros(n), 0.002, w_norm=np.full(n, np.nan))
    assert none["w_norm_max"] is None and none["w_norm_final"] is None


def test_recover_does_not_say_at_least_0_messages():
    from nnac_ros.bag.recover import RecoverReport
    kw = dict(out=Path("x"), recovered={}, recovered_total=10, expected=None, lost=None, lost_total="unknown",
              complete_chunks=1, stop_reasons=[])
    text = str(RecoverReport(partial_chunk_messages=0, partial_chunk_exact=False, **kw))
    assert "at least 0" not in text and "cannot be told" in text, text
    assert "held at least 3 messages" in str(RecoverReport(partial_chunk_messages=3, partial_chunk_exact=False, **kw))
    assert "held 4 messages" in str(RecoverReport(partial_chunk_messages=4, partial_chunk_exact=True, **kw))


def test_launch_timing_has_no_negative_stop():
    """The controller and the reference leave before the plant, which waits for them to be
    gone (its SUMMARY line comes before that wait)."""
    from nnac_ros.cli.launch import timing_lines
    from nnac_ros.ros.launch import Child, run_timing
    t0 = 1000.0
    kids = [Child(interface.REFERENCE_NODE, None, [], events={"spawn": t0, "eof": t0 + 3.05}),
            Child(interface.CONTROLLER_NODE, None, [], events={"spawn": t0, "eof": t0 + 3.06}),
            Child(interface.PLANT_NODE, None, [], summary={"wall": 2.0},
                  events={"spawn": t0, "step0": t0 + 0.9, "summary": t0 + 2.9, "eof": t0 + 3.10}),
            Child(interface.RECORDER_NODE, None, [], events={"spawn": t0, "eof": t0 + 3.5})]
    t = run_timing(kids, t0, t0 + 3.6)
    assert t["stop_s"] == pytest.approx(0.2) and t["recorder_final_s"] == pytest.approx(0.6)
    assert not re.search(r" -\d", timing_lines(t)[-1]), timing_lines(t)[-1]


def test_help_is_plain_text():
    from nnac_ros.cli import main as cli
    ap = cli.build_parser()
    for name, p in {"nnac": ap, **ap.subcommands()}.items():
        text = p.format_help()
        assert "``" not in text and ":func:" not in text and ":class:" not in text, (name, text[:300])
    code, out, _ = run_cli(["--help"])
    assert code == 0 and "The nnac command line" in out


def test_an_unknown_progress_style_is_refused_by_name(monkeypatch, capsys):
    import io

    from nnac_ros.interface import UsageError
    from nnac_ros.runtime import progress
    monkeypatch.setenv("NNAC_PROGRESS", "foo")
    s = io.StringIO()
    with pytest.raises(UsageError, match=r"NNAC_PROGRESS='foo' is invalid; allowed: bar, lines or off"):
        progress.Progress("montecarlo", stream=s)
    monkeypatch.setenv("NNAC_PROGRESS", "lines")
    with progress.Progress("montecarlo", stream=s) as p:
        p(1, 2)
    assert s.getvalue().splitlines()[0] == "  montecarlo: 1/2 runs"
    monkeypatch.setenv("NNAC_PROGRESS", "off")
    with progress.Progress("x", stream=s) as p:
        p(1, 2)
    assert capsys.readouterr().err == ""


# -- 8. the Monte Carlo figure: readable value axes with titles ------------------------------
def _study(name, perturb, rms, tv, duration=20.0):
    from nnac_ros.studies.montecarlo import rms_window
    runs = [{"run": i, "diverged": False, "diverged_at": None, "rms_e_last5": r, "tv_u": t, "max_abs_u": 1.0}
            for i, (r, t) in enumerate(zip(rms, tv))]
    return {"scenario": name, "seeds": len(runs), "perturb": perturb, "success_rate": 1.0, "runs": runs,
            "rms_e_window": rms_window(duration)}


def _saved_figure(monkeypatch, summaries, path):
    from matplotlib.figure import Figure

    from nnac_ros.studies.montecarlo import plot_summary
    figs = []
    save = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (figs.append(self), save(self, *a, **k))[1])
    plot_summary(summaries, path)
    assert Path(path).is_file() and len(figs) == 1
    return figs[0]


def _shown_ticks(fig, ax):
    """The major tick labels of ``ax``'s x axis that are drawn inside its limits, with their extents."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    canvas = FigureCanvasAgg(fig)           # (the figure was closed: a canvas to lay it out again)
    canvas.draw()
    lo, hi = ax.get_xlim()
    r = canvas.get_renderer()
    return [(t.get_text(), t.get_window_extent(r)) for tick, t in
            ((tk, tk.label1) for tk in ax.xaxis.get_major_ticks()) if lo <= tick.get_loc() <= hi and t.get_text()]


@pytest.mark.parametrize("spread", ["narrow", "wide"])
def test_montecarlo_box_plot_axes_are_readable_and_titled(spread, tmp_path, monkeypatch):
    import numpy as np
    rng = np.random.default_rng(0)
    if spread == "narrow":      # the paper's robust scenario over seeds: 0.065-0.067
        rms = [list(0.065 + 0.002 * rng.random(50)) for _ in range(2)]
    else:
        rms = [list(10 ** rng.uniform(-3.5, -1.0, 50)) for _ in range(2)]
    studies = [_study("robust", 0.0, rms[0], list(20 + rng.random(50))),
               _study("robust", 0.2, rms[1], list(21 + rng.random(50)))]
    fig = _saved_figure(monkeypatch, studies, tmp_path / f"mc-{spread}.png")
    rms_ax, tv_ax = fig.axes[:2]
    assert rms_ax.get_xscale() == ("linear" if spread == "narrow" else "log")
    assert tv_ax.get_xscale() == "linear"
    for ax in (rms_ax, tv_ax):
        ticks = _shown_ticks(fig, ax)
        assert 3 <= len(ticks) <= 8, [t for t, _ in ticks]
        assert all(re.fullmatch(r"[\d.e+-]+", t) for t, _ in ticks), [t for t, _ in ticks]   # plain numbers
        assert ax.xaxis.get_offset_text().get_text() == ""
        boxes = [b for _, b in ticks]
        assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:]), [t for t, _ in ticks]
        assert ax.get_xlabel() and ax.get_title()
    assert "last 5 s" in rms_ax.get_title() and "RMS(e)" in rms_ax.get_xlabel() and "TV(u)" in tv_ax.get_xlabel()
    assert rms_ax.get_ylabel()


def test_montecarlo_summary_and_figure_say_the_window_of_a_short_run(tmp_path, monkeypatch):
    from nnac_ros.studies.montecarlo import format_summary
    s = _study("robust", 0.0, [0.08, 0.09, 0.085], [10.0, 11.0, 10.5], duration=2.0)
    s.update({k: {"n": 3, "median": 1.0, "p5": 1.0, "p95": 1.0, "max": 1.0} for k in ("rms_e_last5", "tv_u")},
             diverged_at={"n": 0})
    assert "RMS(e) t = 0-2 s, the whole run" in format_summary(s)
    fig = _saved_figure(monkeypatch, [s], tmp_path / "mc.png")
    assert "t = 0-2 s, the whole run" in fig.axes[0].get_title()


# -- 9. the README's examples write into an ignored folder -----------------------------------
def _written_by_readme() -> list[str]:
    """The files the examples of the README and of docs/ write: ``--out FILE``, ``> FILE``,
    ``P=$PWD/FILE`` (the parameters file written from Python), "e.g. `FILE`" of a file to
    write, ``--plots DIR`` and the folder put on ``PYTHONPATH``."""
    text = README_AND_DOCS
    found = re.findall(r"--out ([\w./$-]+\.(?:yaml|py))", text) + re.findall(r"> (\S+\.(?:yaml|py))", text)
    found += re.findall(r"P=\$PWD/([^;\s]+)", text) + re.findall(r"e\.g\. `([^`]+\.(?:py|yaml))`", text)
    found += [p.lstrip("/") + "/" for p in re.findall(r"PYTHONPATH=\$PWD(\S*)", text)]
    found += [p + "/" for p in re.findall(r"--plots (\S+)", text) if not p.startswith("DIR")]
    return found


def test_readme_examples_write_under_an_ignored_folder():
    written = _written_by_readme()
    assert len(written) >= 8, written
    outside = [p for p in written if not p.startswith(("scratch/", "bags/"))]
    assert not outside, f"README examples that write into the checkout's root: {outside}"
    ignored = [ln.strip() for ln in (ROOT / ".gitignore").read_text().splitlines()]
    assert "scratch/" in ignored and "bags/*" in ignored
    assert "mkdir -p scratch" in README and "`scratch/`" in README


# -- 10. the README's timings as measured, and where Python 3.12 is ---------------------------
def test_readme_states_measured_timings_and_how_to_find_python_3_12():
    assert "under a minute" not in README
    fast = next(p for p in README.split("\n\n") if 'pytest -m "not slow"' in p)
    assert re.search(r"\d+ s\b", fast) and "measured" in fast, fast
    install = (ROOT / "docs" / "install.md").read_text()         # the README links there for Python 3.12
    assert "docs/install.md#python-versions" in README
    assert "pyenv whence python3.12" in install and "/usr/bin/python3.12" in install
