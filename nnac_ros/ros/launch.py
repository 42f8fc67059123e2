"""``nnac launch``: the Python launcher of the node network (ros2 launch is not on PyPI).

It writes the scenario (with ``--set`` overrides, the timing mode and the duration) as
one parameters file, starts every node as its own process with ``--params-file``,
shows the plant's progress in simulated time, and stops everything at the end:
SIGINT, then SIGTERM after a grace period, then SIGKILL.  Children run in their own
process groups and die with the launcher (``PR_SET_PDEATHSIG``); Ctrl-C, SIGTERM, SIGHUP
(the terminal closed) and SIGQUIT to the launcher stop them the same way
(:data:`~nnac_ros.interface.STOP_SIGNALS`), the bag finalised.  The run's parameter files
are in a temporary folder ``nnac_launch_<pid>_*`` that the run removes; one left by a
launcher that was killed (SIGKILL) is removed at the next start (:func:`clean_stale_workdirs`).
Exit status (:mod:`nnac_ros.interface`, ``EXIT_*``):
0 success, 3 the plant diverged, 4 the plant stopped the run by its input policy (no
fresh u), 5 the plant refused a link that cannot carry the loop, 6 a foreign publisher
commands the plant, 2 bad arguments or a node refused its parameters, 1 any other failure,
128 + the signal when interrupted; the last line names the node and what happened.  After
the plant ends the launcher waits for the recorder while it still records, saying so every
``RECORDER_CATCHUP_S``, and at most ``RECORDER_CATCHUP_S`` once it records nothing more: it
never sits silent.  The
nodes talk to the launcher in protocol lines on stdout (``PROGRESS``, ``RECORDED``,
``SUMMARY``: :func:`nnac_ros.interface.parse_line`).

One object, :class:`Launcher`, whose whole life is one run, holds the process
management (spawn, priorities set before exec, process groups, the stop sequence,
reaping) and the run's state machine (start, divergence, the recorder's catch-up): each
step of the run needs both.  The command line (``nnac launch``, its flags and the lines it
prints) is :mod:`nnac_ros.cli.launch`.

Scheduling (:mod:`nnac_ros.runtime.sched`): realtime runs default to ``--priority nice``:
the loop's nodes (plant and controller; the reference runs ahead of the loop) at niceness
-10 with a short requested slice, set before exec, so every thread of the node (DDS's
included) has them; the recorder at the normal priority, so that on a busy machine the
scheduler serves the loop first and the recorder (whose queues hold a whole run) catches
up in between.  Where a negative niceness is refused the nodes run at nice 0 and the
launcher says what they got.  ``--priority rt`` adds what ros2_control's controller_manager
does: the plant's and the controller's loop threads at SCHED_FIFO (``NNAC_RT_PRIORITY``,
default 50), their memory locked and, with ``NNAC_RT_CPU``, pinned to one CPU; their DDS
threads stay at nice -10, and the reference and the recorder as with ``nice``.  Where
SCHED_FIFO or the memory lock is refused the launcher says in one line what to grant and
the run goes on at ``nice``.  Lockstep runs keep every node at normal priority unless
asked: there the recorder must keep up with a loop that runs as fast as it can.
"""
from __future__ import annotations

import dataclasses
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from nnac_ros import interface
from nnac_ros.core.scenario import Scenario
from nnac_ros.interface import (
    EXIT_DIVERGED,
    EXIT_FAILED,
    EXIT_FOREIGN,
    EXIT_LINK,
    EXIT_NO_INPUT,
    EXIT_OK,
    EXIT_PARAMS,
    UsageError,
)
from nnac_ros.runtime import sched, settings
from nnac_ros.runtime.env import (
    DOMAIN_ID_VAR,
    domain_id_from_env,
    pick_domain_id,
    pid_alive,
    ros_env,
)

#: the plant's own ends of a run: its status is the launcher's, its last line the reason
PLANT_ENDS = (EXIT_DIVERGED, EXIT_NO_INPUT, EXIT_LINK, EXIT_FOREIGN)
#: after the plant ends, the longest the launcher waits for a recorder that records nothing
#: more (and how often it says that it waits for one that still does) [s]
RECORDER_CATCHUP_S = 4.0
RECORDER_QUIET_S = 0.25     # nodes elsewhere (--only): the recorder's count still for this long = caught up

NODES = interface.LOOP_NODES
#: stopped first when the plant ends the run
_BUT_PLANT = tuple(n for n in interface.LOOP_NODES if n != interface.PLANT_NODE)
GRACE_S = 5.0
LOOP_NICE = sched.LOOP_NICE
#: the requested EEVDF slice of the loop's nodes by default [ns] (``--loop-slice-ns``, ``NNAC_LOOP_SLICE_NS``)
LOOP_SLICE_NS = settings.LOOP_SLICE_NS.default
PRIORITIES = sched.PRIORITIES
#: the nodes niced in realtime (and at SCHED_FIFO with ``rt``): the reference runs 100
#: samples ahead, off the critical path; the recorder's queues hold a whole run
NICED_NODES = (interface.CONTROLLER_NODE, interface.PLANT_NODE)
START_TIMEOUT_S = 60.0
#: the loop nodes' CPU by thread is sampled every this many turns of the launcher's loop (0.5 s)
THREAD_SAMPLE_EVERY = 25


#: the prefix of the run's temporary folder, ``nnac_launch_<pid>_<random>``
WORKDIR_PREFIX = "nnac_launch_"
#: a folder of the prefix without a pid (made before the pid was in its name) counts as
#: stale once no process names it on its command line (the nodes' ``--params-file``) and it
#: is older than this [s]
LEGACY_WORKDIR_AGE_S = 600.0


def say(text: str, stream=None, end: str = "\n") -> None:
    """Print ``text`` to ``stream`` (default stdout) and flush.  A stream that is gone (the
    terminal was closed: EIO; a pipe whose reader left) is pointed at /dev/null instead, so
    that neither this line nor a later one, nor the interpreter's last flush, breaks the
    stop of a run."""
    stream = sys.stdout if stream is None else stream
    try:
        print(text, file=stream, end=end, flush=True)
    except (OSError, ValueError):
        try:
            fd = os.open(os.devnull, os.O_WRONLY)
            os.dup2(fd, stream.fileno())
            os.close(fd)
        except (OSError, ValueError, AttributeError):
            pass


def _named_on_a_command_line(path: str) -> bool:
    """Does a running process (of any user whose /proc entry is readable) have ``path`` in
    its arguments?"""
    needle = os.fsencode(path)
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    if needle in f.read():
                        return True
            except OSError:
                continue
    return False


def clean_stale_workdirs(tmp: str | None = None) -> list[Path]:
    """Remove the parameter folders that launchers killed before their end left in ``tmp``
    (default ``tempfile.gettempdir()``): only this user's directories named
    ``nnac_launch_<pid>_*`` whose pid is not alive, and of the older ``nnac_launch_*`` (no
    pid) those that no running process names and that are older than
    ``LEGACY_WORKDIR_AGE_S``.  Returns the folders removed."""
    tmp = Path(tmp or tempfile.gettempdir())
    removed = []
    try:
        entries = [e for e in os.scandir(tmp) if e.name.startswith(WORKDIR_PREFIX)]
    except OSError:
        return removed
    for e in entries:
        try:
            st = e.stat(follow_symlinks=False)
        except OSError:
            continue
        if not e.is_dir(follow_symlinks=False) or st.st_uid != os.getuid():
            continue
        m = re.fullmatch(rf"{WORKDIR_PREFIX}(\d+)_\w+", e.name)
        if m:
            stale = not pid_alive(int(m.group(1)))
        else:
            stale = time.time() - st.st_mtime > LEGACY_WORKDIR_AGE_S and not _named_on_a_command_line(e.path)
        if stale:
            shutil.rmtree(e.path, ignore_errors=True)
            removed.append(Path(e.path))
    return removed


def _pre_exec(priority: str = "normal", slice_ns: int = LOOP_SLICE_NS):
    """Child pre-exec (:func:`nnac_ros.runtime.sched.pre_exec`): own process group,
    SIGKILL when the launcher dies, the process's niceness and slice for ``nice`` and
    ``rt``.  The recorder is never niced above 0: niced +10 in a loaded soak its DDS
    receive threads starved and the publishers' histories overflowed (measured)."""
    return sched.pre_exec(priority, slice_ns)


def priority_of(pid: int, slice_ns: int = LOOP_SLICE_NS) -> str:
    """What a running node's loop thread runs with (:func:`nnac_ros.runtime.sched.priority_of`)."""
    return sched.priority_of(pid, slice_ns)


@dataclasses.dataclass
class Child:
    name: str
    proc: subprocess.Popen
    lines: list
    summary: dict = dataclasses.field(default_factory=dict)
    #: wall-clock instants (``time.time()``) of the child's life: ``spawn``, the first line,
    #: the lines of :data:`PHASE_LINES` (from the ROS log line's own stamp), ``summary``,
    #: ``eof`` (its output closed: it exited)
    events: dict = dataclasses.field(default_factory=dict)


#: node log lines that mark a phase of a node's start: (phase, the line's text after the
#: node name, compared with startswith)
PHASE_LINES = (("rclpy_up", "rclpy up"), ("waiting", "waiting for a publisher"), ("ready", "ready"),
               ("step0", "starting: "))
_ROS_STAMP = re.compile(r"^\[\w+\] \[(\d+\.\d+)\] \[(\w+)\]: (.*)$")


@dataclasses.dataclass
class LaunchResult:
    code: int
    reason: str
    summary: dict           # the fields of the plant's SUMMARY line
    bag: str | None
    domain_id: int | None
    wall_s: float
    logs: dict = dataclasses.field(default_factory=dict)   # node -> its output lines
    priorities: dict = dataclasses.field(default_factory=dict)   # node -> the scheduling it ran with
    timing: dict = dataclasses.field(default_factory=dict)       # where the wall time went: :func:`run_timing`
    summaries: dict = dataclasses.field(default_factory=dict)    # node -> its SUMMARY fields
    cpu: dict = dataclasses.field(default_factory=dict)          # loop node -> its CPU per step: :func:`cpu_per_step`


class Launcher:
    """One run of the node network.  The settings (:mod:`nnac_ros.runtime.settings`) given
    here (``verbose``, ``loop_slice_ns``: the launcher's; ``executor``, ``step_stamps``,
    ``net_wait_s``: its nodes', passed on in their environment) win over the environment's;
    a bad one, given or inherited, raises :class:`~nnac_ros.interface.UsageError` before any
    node starts."""

    def __init__(self, scenario: Scenario, mode: str = "lockstep", duration: float | None = None,
                 only=None, bag: str | None = None, record: bool = True, domain_id: int | None = None,
                 progress=None, extra_args: dict | None = None, workdir: str | None = None,
                 priority: str | None = None, *, verbose: bool | None = None, executor: str | None = None,
                 step_stamps: str | None = None, net_wait_s: float | None = None,
                 loop_slice_ns: int | None = None, lifecycle: bool = False, rt_priority: int | None = None,
                 rt_cpu: int | None = None):
        #: the controller as a managed node driven by the launcher (autostart:=false, then
        #: configure and activate through its lifecycle services: :meth:`transition`)
        self.lifecycle = bool(lifecycle)
        self._lifecycle_refused = None
        self.only = list(only or NODES) + ([interface.RECORDER_NODE] if record and not only else [])
        for n in self.only:
            if n not in interface.NODES:
                raise UsageError(f"--only: unknown node {n!r}; allowed: {', '.join(NODES)}, {interface.RECORDER_NODE}")
        sc = scenario
        sc.set(f"all.timing={mode}")
        if duration is not None:
            sc.set(f"all.duration={float(duration)}")
        self.record = record and interface.RECORDER_NODE in self.only
        if self.record:
            sc.set(f"{interface.PLANT_NODE}.wait_for=[{interface.CONTROLLER_NODE}, {interface.REFERENCE_NODE}, "
                   f"{interface.RECORDER_NODE}]")
            sc.set("all.recording=true")
        sc.params()  # validate before anything starts
        self.scenario = sc
        self.mode = mode
        self.bag = bag
        self.env = ros_env()
        self.domain_id = domain_id
        if domain_id is None and domain_id_from_env() is None:     # (ValueError: one that is no domain id)
            self.domain_id = pick_domain_id()
        if self.domain_id is not None:
            self.env[DOMAIN_ID_VAR] = str(self.domain_id)
        self.env[settings.MACHINE_LINES.name] = "1"     # the nodes print protocol lines for this launcher
        self._node_settings(executor=executor, step_stamps=step_stamps, net_wait_s=net_wait_s)
        self.verbose = settings.launch_verbose() if verbose is None else bool(verbose)
        self.loop_slice_ns = (settings.loop_slice_ns() if loop_slice_ns is None
                              else _given(settings.LOOP_SLICE_NS, loop_slice_ns))
        self.progress = progress
        self.extra_args = extra_args or {}
        # the run's parameter files: in ``workdir`` if given, else in a temporary
        # directory that run() makes and removes
        self.workdir = Path(workdir) if workdir else None
        self.children: list[Child] = []
        self._stop_requested = None
        if priority is not None and priority not in PRIORITIES:
            raise UsageError(f"--priority {priority!r}: allowed: {', '.join(PRIORITIES)}")
        self.priority = priority or ("nice" if mode == "realtime" else "normal")
        self.priorities: dict[str, str] = {}
        self.cpu: dict[str, dict] = {}
        self._cpu_samples = -1
        self._rt_settings(rt_priority, rt_cpu)

    def _rt_settings(self, rt_priority, rt_cpu) -> None:
        """``--priority rt``'s FIFO priority (given, else ``NNAC_RT_PRIORITY`` when > 0, else
        :data:`~nnac_ros.runtime.sched.RT_PRIORITY`), CPU and memory lock, checked; the
        environment of the nodes that must not have them is cleared of them."""
        self.rt = None
        for s in (settings.RT_PRIORITY, settings.RT_DDS_PRIORITY, settings.RT_CPU, settings.RT_LOCK_MEMORY):
            s.read(self.env)        # a bad inherited value: the launcher's one line
        if self.priority != "rt":
            return
        named = "--rt-priority" if rt_priority is not None else settings.RT_PRIORITY.name
        prio = _given(settings.RT_PRIORITY, rt_priority) if rt_priority is not None else (
            settings.rt_priority(self.env) or sched.RT_PRIORITY)
        if not 1 <= prio <= 99:
            raise UsageError(f"{named} {prio}: allowed: 1 to 99 (the SCHED_FIFO priority of the loop threads)")
        named = "--rt-cpu" if rt_cpu is not None else settings.RT_CPU.name
        cpu = _given(settings.RT_CPU, rt_cpu) if rt_cpu is not None else settings.rt_cpu(self.env)
        try:
            sched.check_cpu(cpu)
        except ValueError as exc:
            raise UsageError(f"{named} {cpu}: {exc}") from None
        self.rt = {"priority": prio, "cpu": cpu, "lock": settings.rt_lock_memory(self.env)}

    def _env_of(self, name: str) -> dict:
        """The environment of node ``name``: the run's, with the real-time settings only
        for the loop's nodes under ``--priority rt`` (and only what :meth:`_check_rt` found
        this host grants)."""
        env = dict(self.env)
        rt = self.rt if name in NICED_NODES else None
        env[settings.RT_PRIORITY.name] = str(rt["priority"] if rt and rt["fifo"] else 0)
        env.pop(settings.RT_CPU.name, None)
        if rt and rt["cpu"] is not None:
            env[settings.RT_CPU.name] = str(rt["cpu"])
        env[settings.RT_LOCK_MEMORY.name] = "1" if rt and rt["lock"] else "0"
        return env

    def _check_rt(self) -> None:
        """``--priority rt``: what of it this host grants; where something is missing, the
        one line that says what to grant (the run goes on at ``nice``)."""
        if self.rt is None:
            return
        line, fifo, lock = sched.refusal(self.rt["priority"], self.rt["lock"])
        self.rt.update(fifo=fifo, lock=lock and fifo)
        if line:
            say(f"nnac launch: {line}", sys.stderr)

    def _sample_cpu(self) -> None:
        """The loop nodes' CPU time so far (utime and stime of /proc/PID/stat), kept per node:
        ``step0`` (the first sample once the plant steps) and ``last`` (the latest while the
        node runs): their difference over the steps is the CPU per step.  Every
        ``THREAD_SAMPLE_EVERY`` samples also by thread group (``threads_step0``,
        ``threads_last``: :func:`nnac_ros.runtime.sched.thread_cpu`)."""
        self._cpu_samples += 1
        n = self._cpu_samples
        for c in self.children:
            if c.name in NICED_NODES and c.proc.returncode is None:
                got = sched.cpu_times(c.proc.pid)
                if got is None:
                    continue
                d = self.cpu.setdefault(c.name, {})
                d.setdefault("step0", got)
                d["last"] = got
                if n % THREAD_SAMPLE_EVERY == 0:
                    threads = sched.thread_cpu(c.proc.pid)
                    last = d.get("threads_last")
                    # (a node that ends its run ends its DDS threads first: keep the sample before)
                    if threads is not None and (last is None or all(threads[g] >= last[g] for g in last)):
                        d.setdefault("threads_step0", threads)
                        d["threads_last"] = threads

    def _node_settings(self, **given) -> None:
        """The nodes' settings in their environment: each one given replaces the inherited
        value; an inherited one is checked here, so that a bad value is the launcher's one
        line, not a node's."""
        for key, value in given.items():
            s = getattr(settings, key.upper())
            if value is None:
                s.read(self.env)
            else:
                self.env[s.name] = s.text(_given(s, value))

    # -- processes ---------------------------------------------------------------
    def _cmd(self, name: str, params_file: Path) -> list:
        cmd = [sys.executable, "-m", interface.NODE_MODULES[name], "--ros-args", "--params-file", str(params_file)]
        if self.mode == "lockstep" and name != interface.PLANT_NODE:
            cmd += ["-p", "use_sim_time:=true"]
        if name == interface.CONTROLLER_NODE and self.lifecycle:
            cmd += ["-p", "autostart:=false"]
        if name == interface.RECORDER_NODE:
            plant = self.scenario.params()[interface.PLANT_NODE]["plant"]
            cmd += ["-p", f"output:={self.bag}", "-p", f"plant:={plant}", "-p", f"params_file:={params_file}"]
        extra = self.extra_args.get(name)
        if extra:   # a node-specific file, after the scenario's: it wins over it (a plain -p would not)
            import yaml
            f = self.workdir / f"{name}.extra.yaml"
            params = {k: yaml.safe_load(str(v)) for k, v in extra.items()}
            f.write_text(yaml.safe_dump({name: {"ros__parameters": params}}))
            cmd += ["--params-file", str(f)]
        return cmd

    def _spawn(self, name: str, params_file: Path) -> Child:
        t_spawn = time.time()
        proc = subprocess.Popen(self._cmd(name, params_file), env=self._env_of(name), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True, bufsize=1,
                                preexec_fn=_pre_exec(self.priority if name in NICED_NODES else "normal",
                                                     self.loop_slice_ns))
        self.priorities[name] = priority_of(proc.pid, self.loop_slice_ns)
        child = Child(name, proc, [], events={"spawn": t_spawn})
        threading.Thread(target=self._reader, args=(child,), daemon=True).start()
        self.children.append(child)
        return child

    def _reader(self, child: Child) -> None:
        ev = child.events
        for line in child.proc.stdout:
            line = line.rstrip("\n")
            ev.setdefault("first_line", time.time())
            kind, fields = interface.parse_line(line) or (None, None)
            if kind == interface.PROGRESS:
                if self.progress:
                    self.progress(float(fields.get("t", 0.0)), float(fields.get("of", 0.0)))
                continue
            if kind == interface.RECORDED:
                child.summary = dict(fields, at=time.monotonic())
                continue
            summary = kind == interface.SUMMARY
            if summary:
                child.summary = fields
                ev["summary"] = time.time()
            else:
                m = _ROS_STAMP.match(line)
                if m:
                    ev.setdefault("first_log", float(m.group(1)))
                    text = m.group(3)
                    for phase, start in PHASE_LINES:
                        if text.startswith(start):
                            ev.setdefault(phase, float(m.group(1)))
                    if text.endswith(" is ready"):     # the plant's barrier: who it saw ready, when
                        ev.setdefault("saw_ready", {}).setdefault(text[: -len(" is ready")], float(m.group(1)))
            child.lines.append(line)
            if self.verbose or (not summary and (
                    "error" in line.lower() or "warn" in line.lower())):
                say(f"[{child.name}] {line}", sys.stderr)
        ev["eof"] = time.time()

    def transition(self, name: str, label: str, timeout_s: float = 10.0) -> bool:
        """Ask node ``name`` for lifecycle transition ``label`` (configure, activate,
        deactivate, cleanup, shutdown) through its standard services, from a process of its
        own with the nodes' environment (:mod:`nnac_ros.ros.lifecycle`); True when it succeeded."""
        from .lifecycle import TRANSITIONS
        if label not in TRANSITIONS:
            raise UsageError(f"lifecycle transition {label!r}: allowed: {' | '.join(TRANSITIONS)}")
        done = subprocess.run([sys.executable, "-m", "nnac_ros.ros.lifecycle", name, label], env=self.env,
                              stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=timeout_s + 20.0)
        return done.returncode == 0

    def lifecycle_state(self, name: str) -> str:
        """The lifecycle state of node ``name`` (``unconfigured``, ``inactive``, ``active``, ...)."""
        done = subprocess.run([sys.executable, "-m", "nnac_ros.ros.lifecycle", name, "get"], env=self.env,
                              stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=30.0)
        return done.stdout.strip() if done.returncode == 0 else ""

    def _drive_lifecycle(self) -> None:
        """``lifecycle``: configure, then activate the controller once it is up."""
        for label in ("configure", "activate"):
            if not self.transition(interface.CONTROLLER_NODE, label, timeout_s=30.0):
                self._lifecycle_refused = f"{interface.CONTROLLER_NODE} refused {label}"
                return

    def request_stop(self) -> None:
        """Stop the run as SIGINT would (for callers running :meth:`run` in a thread)."""
        self._stop_requested = signal.SIGINT

    def pid(self, name: str) -> int | None:
        """The process id of a running node (for fault-injection tests)."""
        return next((c.proc.pid for c in self.children if c.name == name and c.proc.poll() is None), None)

    def _signal_all(self, sig, names=None) -> None:
        for c in self.children:
            if c.proc.poll() is None and (names is None or c.name in names):
                try:
                    os.killpg(c.proc.pid, sig)
                except ProcessLookupError:
                    pass

    def stop_all(self, first=interface.LOOP_NODES, include_recorder=True) -> None:
        """SIGINT, wait, SIGTERM, wait, SIGKILL: nodes first, the recorder last, so that
        it records every message the others sent."""
        groups = (list(first), [interface.RECORDER_NODE]) if include_recorder else (list(first),)
        for group in groups:
            self._signal_all(signal.SIGINT, group)
            for sig, wait in ((signal.SIGTERM, GRACE_S), (signal.SIGKILL, 2.0)):
                deadline = time.monotonic() + wait
                while time.monotonic() < deadline and any(
                        c.proc.poll() is None for c in self.children if c.name in group):
                    time.sleep(0.02)
                self._signal_all(sig, group)
        stopped = {n for g in groups for n in g}
        for c in self.children:         # reap what was stopped (not the recorder still at work)
            if c.name in stopped:
                try:
                    c.proc.wait(timeout=2.0)
                except subprocess.TimeoutExpired:
                    pass

    def _last_words(self, child: Child) -> str:
        """The node's reason for ending: its last line that starts with its name (how a
        node words the reason it stops: ``plant_node: diverged at ...``), else its last
        line that is not a protocol line."""
        lines = [ln.strip() for ln in child.lines if ln.strip() and interface.parse_line(ln) is None]
        for line in reversed(lines):
            if line.startswith(f"{child.name}: "):
                return line
        return re.sub(r"^\[\w+\] \[[\d.]+\] \[\w+\]: ", "", lines[-1]) if lines else ""

    # -- run -------------------------------------------------------------------------
    def run(self) -> LaunchResult:
        t0 = time.monotonic()
        own_dir = self.workdir is None
        if own_dir:
            clean_stale_workdirs()
            self.workdir = Path(tempfile.mkdtemp(prefix=f"{WORKDIR_PREFIX}{os.getpid()}_"))
        main = threading.current_thread() is threading.main_thread()
        old = {s: signal.getsignal(s) for s in interface.STOP_SIGNALS} if main else {}

        def on_signal(signum, frame):
            self._stop_requested = signum

        for s in old:       # (signals reach only the main thread; run() elsewhere is for tests)
            signal.signal(s, on_signal)
        t_wall0 = time.time()
        res = None
        try:
            res = self._run(self.scenario.write(self.workdir / "params.yaml"), t0)
            return res
        finally:
            self.stop_all()
            if res is not None:
                for c in self.children:         # the reader threads see each output's end
                    deadline = time.monotonic() + 1.0
                    while "eof" not in c.events and time.monotonic() < deadline:
                        time.sleep(0.01)
                res.timing = run_timing(self.children, t_wall0, time.time())
            for s, h in old.items():
                signal.signal(s, h)
            if own_dir:
                shutil.rmtree(self.workdir, ignore_errors=True)
                self.workdir = None

    def _run(self, params_file, t0) -> LaunchResult:
        self._check_rt()
        for name in (n for n in interface.NODES if n in self.only):      # the start order
            self._spawn(name, params_file)
        plant = next((c for c in self.children if c.name == interface.PLANT_NODE), None)
        started = time.monotonic()
        if self.lifecycle and interface.CONTROLLER_NODE in self.only:
            threading.Thread(target=self._drive_lifecycle, daemon=True).start()

        def result(code, reason):
            return LaunchResult(code, reason, plant.summary if plant else {}, self.bag, self.domain_id,
                                time.monotonic() - t0, {c.name: c.lines for c in self.children},
                                dict(self.priorities), summaries={c.name: c.summary for c in self.children},
                                cpu=cpu_per_step(self.cpu, int(plant.summary.get("steps", 0)) if plant else 0))

        stepping = False
        while True:
            if self._lifecycle_refused:
                ctrl = next(c for c in self.children if c.name == interface.CONTROLLER_NODE)
                return result(EXIT_PARAMS, f"{self._lifecycle_refused}: {self._last_words(ctrl)}")
            if plant is not None and "step0" in plant.events:
                if not stepping:        # the loop threads have their scheduling by now
                    stepping = True
                    for c in self.children:
                        if c.name in NICED_NODES and c.proc.poll() is None:
                            self.priorities[c.name] = priority_of(c.proc.pid, self.loop_slice_ns)
                self._sample_cpu()
            if self._stop_requested is not None:
                return result(interface.exit_for_signal(self._stop_requested),
                              f"interrupted by {signal.Signals(self._stop_requested).name}")
            for c in self.children:
                rc = c.proc.poll()
                if rc is None:
                    continue
                if c is plant:
                    if rc == EXIT_OK:
                        return self._finish(result)
                    if rc in PLANT_ENDS:
                        self.stop_all(first=_BUT_PLANT, include_recorder=False)
                        self._wait_recorder(int(c.summary.get("steps", 0)))
                        return result(rc, self._last_words(c).replace("plant_node: ", "plant_node "))
                if rc == EXIT_OK and c.name in interface.LOOP_NODES:
                    continue                # the controller and the reference end with the run's last step
                if rc == EXIT_FOREIGN:      # a node refused a foreign publisher: its reason is the run's
                    self.stop_all(first=_BUT_PLANT, include_recorder=False)
                    self._wait_recorder(int(plant.summary.get("steps", 0)) if plant else 0)
                    return result(rc, self._last_words(c).replace(f"{c.name}: ", f"{c.name} "))
                return result(EXIT_PARAMS if rc == EXIT_PARAMS else EXIT_FAILED,
                              f"{c.name} exited with status {rc}: {self._last_words(c)}")
            if plant is None and all(c.proc.poll() is not None for c in self.children):
                return result(EXIT_OK, "ok" if self.children else "nothing to run")
            if plant is not None and not plant.lines and time.monotonic() - started > START_TIMEOUT_S:
                return result(EXIT_FAILED, f"{interface.PLANT_NODE} did not start within {START_TIMEOUT_S:.0f} s")
            time.sleep(0.02)

    def _wait_recorder(self, steps: int, timeout: float = RECORDER_CATCHUP_S, limit: float = 120.0) -> None:
        """Let the recorder catch up: until it has every y and every plant record of the
        run (exact: one each per step) and, unless every loop node is the launcher's and
        has ended, its count of data messages (all but the 1 Hz /diagnostics, its own
        included) has not grown for ``RECORDER_QUIET_S``: the other nodes' last counters.
        While its count grows (a lockstep recording behind its loop) it is waited for,
        saying so every ``timeout`` seconds; once it has
        not grown for ``timeout`` seconds the launcher says what it lacks and goes on
        (``nnac bag verify`` names the missing samples)."""
        rec = next((c for c in self.children if c.name == interface.RECORDER_NODE), None)
        if rec is None:
            return
        # every loop node ours and ended: all they sent is at the recorder, whose drain at
        # SIGINT takes it (FastLoop.drain: until nothing came for 0.15 s); otherwise (--only:
        # nodes elsewhere still sending) wait until its count stops growing
        ours = {c.name for c in self.children if c.proc.poll() is not None}
        quiet = 0.0 if set(interface.LOOP_NODES) <= ours else RECORDER_QUIET_S
        t0 = time.monotonic()
        last, since, said = -1, t0, t0
        while rec.proc.poll() is None:
            now = time.monotonic()
            s = rec.summary
            data = s.get("data", -1)
            if data != last:
                last, since = data, now
            if min(s.get("y", -1), s.get("plant_record", -1)) >= steps and now - since >= quiet:
                return
            if now - since > timeout or now - t0 > limit:
                say(f"nnac launch: the recorder has {s.get('y', 0)} y and {s.get('plant_record', 0)} plant records "
                    f"of {steps} steps and has recorded nothing for {now - since:.1f} s; stopping it (nnac bag "
                    "verify names what is missing)", sys.stderr)
                return
            if now - said > timeout:
                said = now
                say(f"nnac launch: waiting for the recorder to catch up: {s.get('y', 0)} of {steps} y", sys.stderr)
            time.sleep(0.02)

    def _finish(self, result) -> LaunchResult:
        """The plant ended the run: stop the nodes, let the recorder drain, stop it."""
        plant = next(c for c in self.children if c.name == interface.PLANT_NODE)
        self.stop_all(first=_BUT_PLANT, include_recorder=False)
        self._wait_recorder(int(plant.summary.get("steps", 0)))
        self.stop_all()
        rec = next((c for c in self.children if c.name == interface.RECORDER_NODE), None)
        if rec is not None and rec.proc.returncode not in (EXIT_OK, None):
            return result(EXIT_FAILED, f"{interface.RECORDER_NODE} exited with status {rec.proc.returncode}: "
                          f"{self._last_words(rec)}")
        return result(EXIT_OK, "ok")


def _given(setting, value):
    """``value`` of a setting given to the launcher, checked: :class:`UsageError` naming it."""
    try:
        return setting.check(value)
    except ValueError as exc:
        raise UsageError(f"{setting.name} {exc}") from None


def cpu_per_step(samples: dict, steps: int) -> dict:
    """Per loop node, from :meth:`Launcher._sample_cpu`'s samples: ``cpu_s`` (user + system
    CPU time from the plant's step 0 to the node's last sample), ``user_us`` and
    ``system_us`` per step, ``per_step_us`` (their sum), ``threads_us`` (per thread group
    of :data:`~nnac_ros.runtime.sched.THREAD_GROUPS`, per step, from the samples by
    thread: the shares of the whole); empty for a node without samples or a run without
    steps."""
    out = {}
    for name, d in samples.items():
        if "step0" in d and steps > 0:
            u = d["last"][0] - d["step0"][0]
            k = d["last"][1] - d["step0"][1]
            out[name] = {"cpu_s": u + k, "steps": steps, "user_us": u / steps * 1e6, "system_us": k / steps * 1e6,
                         "per_step_us": (u + k) / steps * 1e6}
            t0, t1 = d.get("threads_step0"), d.get("threads_last")
            if t0 and t1 and t1 is not t0:
                total = sum(t1.values()) - sum(t0.values())
                if total > 0:
                    out[name]["threads_us"] = {g: (t1[g] - t0[g]) / total * out[name]["per_step_us"] for g in t1}
    return out


def run_timing(children, t0: float, t_end: float) -> dict:
    """Where a run's wall time went, from each child's :attr:`Child.events` (seconds).

    Per node: ``spawn`` (since the launcher started), ``first_log`` (process start to its
    first log line: interpreter, imports, rclpy up and the node's construction; an upper
    bound of ``rclpy_up``), ``rclpy_up`` (to a log line "rclpy up", where a node prints
    one), ``waiting`` (to "waiting for a
    publisher": constructed, discovery under way), ``ready`` (to its "ready": its inputs
    matched), ``exit`` (to its output's end).  The plant: ``barrier_s`` (the last node it
    saw ready to its step 0), ``step0`` (process start to step 0), ``stepping_s`` (its own
    wall time of the steps).  The run: ``to_step0_s``, ``stepping_s``, ``stop_s`` (the
    plant's end of stepping, its SUMMARY line, else its exit, to the last loop node's exit,
    the plant's own included: never negative, though the controller and the reference
    leave before the plant, which waits for them), ``recorder_final_s`` (the plant's end to
    the recorder's exit: its catch-up and the bag's finalisation), ``total_s``.  A phase a
    node never reached (or reports no line for) is absent."""
    out: dict = {"nodes": {}}
    plant_end = None
    for c in children:
        ev = c.events
        sp = ev.get("spawn", t0)
        d = {"spawn": round(sp - t0, 3)}
        for k in ("first_log", "rclpy_up", "waiting", "ready", "step0", "eof"):
            if k in ev:
                d["exit" if k == "eof" else k] = round(ev[k] - sp, 3)
        if c.name == interface.PLANT_NODE:
            if "step0" in ev and ev.get("saw_ready"):
                d["barrier_s"] = round(ev["step0"] - max(ev["saw_ready"].values()), 3)
                d["saw_ready"] = {n: round(t - sp, 3) for n, t in ev["saw_ready"].items()}
            if "wall" in c.summary:
                d["stepping_s"] = round(float(c.summary["wall"]), 3)
            plant_end = ev.get("summary", ev.get("eof")) if "eof" in ev else None
            if "step0" in ev:
                out["to_step0_s"] = round(ev["step0"] - t0, 3)
                out["stepping_s"] = d.get("stepping_s")
        out["nodes"][c.name] = d
    if plant_end is not None:
        loop_ends = [c.events["eof"] for c in children if c.name in _BUT_PLANT and "eof" in c.events]
        if loop_ends:
            plant_exit = next(c.events["eof"] for c in children if c.name == interface.PLANT_NODE)
            out["stop_s"] = round(max(loop_ends + [plant_exit]) - plant_end, 3)
        rec = next((c for c in children if c.name == interface.RECORDER_NODE and "eof" in c.events), None)
        if rec is not None:
            out["recorder_final_s"] = round(rec.events["eof"] - plant_end, 3)
    out["total_s"] = round(t_end - t0, 3)
    return out
