"""The runtime settings of nnac_ros: the one module that reads ``NNAC_*`` from the environment.

Every setting is a :class:`Setting` in :data:`SETTINGS`: its name, type, allowed values,
default, what it does, who sets it and the command-line flag that sets it.
``docs/settings.md`` holds the same table (:func:`markdown_table`; a test keeps the two
equal).  Nothing is read at import: each value is read by a function call, when it is
needed (``nnac --help`` and an import of the package read nothing).

Two kinds of setting, told apart by :attr:`Setting.set_by`:

* **user**: a person sets it (or its flag, which ``nnac launch`` passes on to its child
  nodes in the same variable: the nodes are separate processes, and a node started by hand
  with ``ros2 run`` takes it from its environment).  A bad value is the user's mistake: it
  is refused with :class:`~nnac_ros.interface.UsageError`, one line naming the variable and
  its allowed values (exit status 2 from ``nnac`` and from a node).
* **launcher**: a protocol variable that ``nnac launch`` sets for its child nodes.  A bad
  value breaks the contract between two parts of nnac_ros, not a user's input: it raises
  :class:`SettingContractError` (a ``RuntimeError``: a traceback and exit status 1).

A flag given on the command line wins over the variable (:func:`overrides`).
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import os
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from nnac_ros import interface
from nnac_ros.interface import UsageError

USER = "user"
LAUNCHER = "launcher"


class SettingContractError(RuntimeError):
    """A protocol variable that ``nnac launch`` sets for its nodes holds a value outside the
    contract: a bug of whatever set it, not bad input."""


@dataclasses.dataclass(frozen=True)
class Setting:
    """One ``NNAC_*`` variable.

    ``parse(text)`` turns the variable's text into the value, raising ``ValueError`` for a
    value outside :attr:`allowed`; an unset or empty variable is :attr:`default`."""
    name: str
    type: str
    allowed: str
    default: Any
    default_text: str
    what: str
    set_by: str
    flag: str
    parse: Callable[[str], Any] = dataclasses.field(repr=False, compare=False)

    def read(self, environ: Mapping[str, str] | None = None) -> Any:
        """The value in ``environ`` (default ``os.environ``), a flag's override first;
        a bad value raises :class:`UsageError` (a user's setting) or
        :class:`SettingContractError` (the launcher's)."""
        if environ is None and self.name in _overrides:
            return _overrides[self.name]
        raw = (os.environ if environ is None else environ).get(self.name)
        if raw is None or not raw.strip():
            return self.default
        try:
            return self.parse(raw.strip())
        except ValueError:
            if self.set_by == LAUNCHER:
                raise SettingContractError(f"{self.name}={raw!r} breaks the contract between nnac launch and its "
                                           f"nodes; allowed: {self.allowed}") from None
            raise UsageError(f"{self.name}={raw!r} is invalid; allowed: {self.allowed}") from None

    def check(self, value: Any) -> Any:
        """``value`` as the flag gives it (text or already converted), checked the same way:
        ``ValueError`` naming the allowed values."""
        try:
            return self.parse(str(value).strip())
        except ValueError:
            raise ValueError(f"{value!r} is invalid; allowed: {self.allowed}") from None

    def text(self, value: Any) -> str:
        """The variable's text for ``value`` (what the launcher puts in a child's environment)."""
        if isinstance(value, bool):
            return "1" if value else "0"
        return f"{value:g}" if isinstance(value, float) else str(value)


def _choice(*allowed: str) -> Callable[[str], str]:
    def parse(text: str) -> str:
        v = text.lower()
        if v not in allowed:
            raise ValueError(text)
        return v
    return parse


def _number(kind, lo, hi) -> Callable[[str], Any]:
    def parse(text: str):
        v = kind(text)
        if (kind is float and not math.isfinite(v)) or not lo <= v <= hi:
            raise ValueError(text)
        return v
    return parse


_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


def _switch(text: str) -> bool:
    v = text.lower()
    if v in _TRUE:
        return True
    if v in _FALSE:
        return False
    raise ValueError(text)


def _protocol_switch(text: str) -> bool:
    if text not in ("0", "1"):
        raise ValueError(text)
    return text == "1"


def _directory(text: str) -> Path:
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise ValueError(text)
    return p


def _words(choices) -> str:
    """``a, b or c``."""
    return ", ".join(choices[:-1]) + " or " + choices[-1]


EXECUTORS = ("fastloop", "single", "events")
PROGRESS_STYLES = ("bar", "lines", "off")
NET_WAIT_MAX_S = 60.0
#: the EEVDF scheduler clamps a requested slice to 0.1 .. 100 ms
LOOP_SLICE_RANGE_NS = (100_000, 100_000_000)

EXECUTOR = Setting(
    "NNAC_EXECUTOR", "choice", _words(EXECUTORS), "fastloop", "fastloop",
    "the executor of the loop nodes: fastloop (nnac's loop over rclpy's wait set), single (rclpy's "
    "SingleThreadedExecutor only) or events (rclpy's EventsExecutor; lockstep only), for comparison",
    USER, "nnac launch --executor", _choice(*EXECUTORS))
STEP_STAMPS = Setting(
    "NNAC_STEP_STAMPS", "directory", "a directory (existing or to be made)", None, "unset: no stamps",
    "the plant and the controller stamp each lockstep step's fixed points and write DIR/NODE.npy at exit "
    "(nnac bench prints the segments)",
    USER, "nnac launch --step-stamps DIR", _directory)
NET_WAIT_S = Setting(
    "NNAC_NET_WAIT_S", "seconds", f"a number from 0 to {NET_WAIT_MAX_S:g}", 3.0, "3",
    "how long a node waits before rclpy.init for the interfaces that discovery beyond this host needs "
    "(static peers, SUBNET discovery); 0: do not wait",
    USER, "nnac launch --net-wait S", _number(float, 0.0, NET_WAIT_MAX_S))
PROGRESS = Setting(
    "NNAC_PROGRESS", "choice", _words(PROGRESS_STYLES), None, "unset: a bar on a terminal, plain lines otherwise",
    "the style of the progress of long commands on stderr (reproduce, montecarlo, sweep, soak, bench)",
    USER, "--progress of those commands", _choice(*PROGRESS_STYLES))
LAUNCH_VERBOSE = Setting(
    "NNAC_LAUNCH_VERBOSE", "switch", f"{', '.join(_TRUE)} (on); {', '.join(_FALSE)} (off)", False, "0",
    "nnac launch shows every line its nodes print (else only their errors and warnings)",
    USER, "nnac launch --verbose", _switch)
LOOP_SLICE_NS = Setting(
    "NNAC_LOOP_SLICE_NS", "integer [ns]", f"an integer from {LOOP_SLICE_RANGE_NS[0]} to {LOOP_SLICE_RANGE_NS[1]}",
    100_000, "100000",
    "the scheduler slice (sched_setattr's sched_runtime, Linux >= 6.12) that nnac launch asks for the loop's "
    "nodes in realtime with --priority nice",
    USER, "nnac launch --loop-slice-ns NS", _number(int, *LOOP_SLICE_RANGE_NS))
RT_PRIORITY_RANGE = (0, 99)
RT_PRIORITY = Setting(
    "NNAC_RT_PRIORITY", "integer", f"an integer from {RT_PRIORITY_RANGE[0]} to {RT_PRIORITY_RANGE[1]}", 0, "0 (off)",
    "a loop node's loop thread runs at SCHED_FIFO at this priority (ros2_control's thread_priority; its DDS "
    "reception threads: NNAC_RT_DDS_PRIORITY), its memory locked; 0: no real-time policy.  nnac launch "
    "--priority rt sets it for the plant and the controller (there: the FIFO priority, default 50)",
    USER, "nnac launch --priority rt", _number(int, *RT_PRIORITY_RANGE))
RT_DDS_PRIORITY = Setting(
    "NNAC_RT_DDS_PRIORITY", "integer", f"an integer from {RT_PRIORITY_RANGE[0]} to {RT_PRIORITY_RANGE[1]}", None,
    "unset: NNAC_RT_PRIORITY - 1",
    "with NNAC_RT_PRIORITY: the SCHED_FIFO priority of the node's DDS reception threads (Fast DDS's dds.shm.*, "
    "dds.udp.*, dds.tcp.*), which deliver the samples the loop thread waits for; 0: they keep SCHED_OTHER",
    USER, "(the variable)", _number(int, *RT_PRIORITY_RANGE))
RT_CPU = Setting(
    "NNAC_RT_CPU", "integer", "a CPU index from 0 to 1023 that the process may run on", None, "unset: any CPU",
    "with NNAC_RT_PRIORITY: the CPU the loop thread is pinned to (ros2_control's cpu_affinity)",
    USER, "(the variable)", _number(int, 0, 1023))
RT_LOCK_MEMORY = Setting(
    "NNAC_RT_LOCK_MEMORY", "switch", f"{', '.join(_TRUE)} (on); {', '.join(_FALSE)} (off)", True, "1",
    "with NNAC_RT_PRIORITY: lock the node's memory (mlockall, ros2_control's lock_memory)",
    USER, "(the variable)", _switch)
MACHINE_LINES = Setting(
    interface.MACHINE_LINES_VAR, "protocol switch", "1 or 0", False, "0 (lines for a person)",
    "a node prints protocol lines (PROGRESS, RECORDED, SUMMARY) for its launcher instead of sentences",
    LAUNCHER, "(set by nnac launch for its nodes)", _protocol_switch)

#: every setting, in the order of the table
SETTINGS = (EXECUTOR, STEP_STAMPS, NET_WAIT_S, PROGRESS, LAUNCH_VERBOSE, LOOP_SLICE_NS, RT_PRIORITY,
            RT_DDS_PRIORITY, RT_CPU, RT_LOCK_MEMORY, MACHINE_LINES)
BY_NAME = {s.name: s for s in SETTINGS}

_overrides: dict[str, Any] = {}


@contextlib.contextmanager
def overrides(**values) -> Iterator[None]:
    """Within the block, the settings named (by their lower-case short names, e.g.
    ``progress="off"``) take these values instead of the environment's; None leaves one
    as it is.  For flags that stand for a setting in this process."""
    saved = dict(_overrides)
    try:
        for key, value in values.items():
            if value is not None:
                s = globals()[key.upper()]
                _overrides[s.name] = s.check(value)
        yield
    finally:
        _overrides.clear()
        _overrides.update(saved)


def executor(environ=None) -> str:
    """:data:`EXECUTOR`: ``fastloop``, ``single`` or ``events``."""
    return EXECUTOR.read(environ)


def step_stamps(environ=None) -> Path | None:
    """:data:`STEP_STAMPS`: the stamps' directory, or None."""
    return STEP_STAMPS.read(environ)


def net_wait_s(environ=None) -> float:
    """:data:`NET_WAIT_S` [s]."""
    return NET_WAIT_S.read(environ)


def progress_style(environ=None) -> str | None:
    """:data:`PROGRESS`: ``bar``, ``lines``, ``off`` or None (by the stream)."""
    return PROGRESS.read(environ)


def launch_verbose(environ=None) -> bool:
    """:data:`LAUNCH_VERBOSE`."""
    return LAUNCH_VERBOSE.read(environ)


def loop_slice_ns(environ=None) -> int:
    """:data:`LOOP_SLICE_NS` [ns]."""
    return LOOP_SLICE_NS.read(environ)


def rt_priority(environ=None) -> int:
    """:data:`RT_PRIORITY`: the loop thread's SCHED_FIFO priority, 0 for none."""
    return RT_PRIORITY.read(environ)


def rt_dds_priority(environ=None) -> int | None:
    """:data:`RT_DDS_PRIORITY`: the DDS reception threads' SCHED_FIFO priority, 0 for none,
    None for the default (the loop thread's minus 1)."""
    return RT_DDS_PRIORITY.read(environ)


def rt_cpu(environ=None) -> int | None:
    """:data:`RT_CPU`: the loop thread's CPU, or None."""
    return RT_CPU.read(environ)


def rt_lock_memory(environ=None) -> bool:
    """:data:`RT_LOCK_MEMORY`."""
    return RT_LOCK_MEMORY.read(environ)


def machine_lines(environ=None) -> bool:
    """:data:`MACHINE_LINES`: the launcher asked for protocol lines."""
    return MACHINE_LINES.read(environ)


def markdown_table() -> str:
    """The table of every setting (``docs/settings.md`` holds it)."""
    rows = ["| Variable | Type | Allowed | Default | What it does | Set by | Flag |",
            "|---|---|---|---|---|---|---|"]
    for s in SETTINGS:
        who = "a user" if s.set_by == USER else "nnac launch, for its child nodes"
        cells = [f"`{s.name}`", s.type, s.allowed, s.default_text, s.what, who, s.flag]
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(rows) + "\n"
