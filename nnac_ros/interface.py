"""The contracts between the processes of nnac_ros, each written once.

What one process of the network must agree on with another: the node names (and the
module each runs), the topics and their message types, the QoS every publisher offers
(as plain data; :mod:`nnac_ros.ros.qos` turns it into rclpy profiles and
:mod:`nnac_ros.bag.metadata` into the YAML a bag stores), the exit statuses a node gives
its launcher, the lines a node prints for its launcher (``PROGRESS``, ``RECORDED``,
``SUMMARY``: formatted and parsed here only) and the ``custom_data`` keys of a bag, read
here also under the names older bags used.

The ground floor of the package: it imports nothing of the project and no rclpy, so the
core, the bag library, the nodes and the launcher can all take their contracts from it.
"""
from __future__ import annotations

import json
import platform
import signal
from importlib import metadata
from typing import Any, NamedTuple

# -- nodes ---------------------------------------------------------------------------
REFERENCE_NODE = "reference_node"
CONTROLLER_NODE = "controller_node"
PLANT_NODE = "plant_node"
RECORDER_NODE = "recorder_node"
#: the nodes of the control loop, in start order: the plant, which starts the run once
#: the others are ready, last
LOOP_NODES = (REFERENCE_NODE, CONTROLLER_NODE, PLANT_NODE)
#: every node program, in start order (the recorder first: it must see every message)
NODES = (RECORDER_NODE,) + LOOP_NODES
#: the module ``python -m`` runs for each node (``ros2 run nnac_ros <node>``, the launcher)
NODE_MODULES = {REFERENCE_NODE: "reference_node", CONTROLLER_NODE: "controller_node",
                PLANT_NODE: "plant_node", RECORDER_NODE: "nnac_ros.ros.recorder"}
#: the console-script entry point of each node (pyproject ``[project.scripts]``; a test checks it)
NODE_ENTRY_POINTS = {REFERENCE_NODE: "reference_node.node:main", CONTROLLER_NODE: "controller_node.node:main",
                     PLANT_NODE: "plant_node.node:main", RECORDER_NODE: "nnac_ros.ros.recorder:main"}

# -- message types -------------------------------------------------------------------
FLOAT64 = "std_msgs/msg/Float64"
FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
STRING = "std_msgs/msg/String"
CLOCK = "rosgraph_msgs/msg/Clock"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"

# -- topics --------------------------------------------------------------------------
CLOCK_TOPIC = "/clock"
DIAGNOSTICS = "/diagnostics"    # every node's DiagnosticArray (nnac_ros.loop.diagnostics)

# plant_node
Y = "/y"                       # measured output y_k

# Per-step records: one std_msgs/Float64MultiArray per step and node, in both timings,
# its one layout dimension labelled with the field names ("x1,x2,delta,u_applied,u_age").
# The loop signals (/y, /u, the reference) stay one Float64 topic each.  Everything else
# a step produces travels in one message instead of one per value: each published message
# costs its publisher per matched reader and wakes the recorder, and with one Float64
# topic per value (19 per step) the recording took cores from the realtime loop
# (nnac bench realtime; docs/benchmarks.md).
PLANT_RECORD = "/plant/record"
#: plant record of step k: x_k (the state y_k was measured from), the true modelling error
#: Delta_k = c u - b(x_k, u) of eq. (5) for the applied u, the u the plant integrated over
#: step k, and its age in periods (k - j for the controller's u_j; 0 = fresh, always 0 in
#: lockstep)
PLANT_RECORD_TAIL = ("delta", "u_applied", "u_age")
CONTROLLER_RECORD = "/controller/record"

# reference_node: yd and its derivatives, /yd, /yd_d1, ..., /yd_d{r}
YD = "/yd"
YD_DERIV_FMT = "/yd_d{}"

# controller_node
U = "/u"
CONTROLLER_DIAG = (   # the order of nnac_ros.core.controller.DIAG_FIELDS (a test checks it)
    "u_l", "u_ad", "u_r", "e", "e_tilde", "w_norm", "v_norm", "phi",
)
#: controller record of one step of the law, published for every step it takes:
#: ``y_step`` k (the step: the k-th y of the plant, counted from the plant's first y),
#: ``y_source`` (the index of the y it used: k, or in realtime the last y received when
#: y_k was lost), ``ref_step`` (the index of the reference sample it used: k, or in
#: realtime the newest one before k when r_k was missing), ``u_seq`` (the publication
#: sequence number of the u published for this step on ``/u``, 0 when none was: in
#: realtime a step caught up for a lost y, or one of a burst answered by its newest),
#: then the diagnostics of the law at that step
CONTROLLER_RECORD_HEAD = ("y_step", "y_source", "ref_step", "u_seq")
CONTROLLER_RECORD_FIELDS = CONTROLLER_RECORD_HEAD + CONTROLLER_DIAG

# readiness handshake: each node publishes its name once its inputs are matched
# (std_msgs/String, READY_QOS); the plant waits for the names in its `wait_for`
# parameter before the first step.
READY = "/nnac/ready"

# realtime start barrier: the plant starts once the controller has answered PROBE_N
# consecutive probes within PROBE_OK_S (std_msgs/Float64MultiArray: the probe id, padded to
# the bytes one step of the loop sends that way, so that the barrier loads the link as the
# run will; not recorded)
PROBE = "/nnac/probe"
PROBE_ACK = "/nnac/probe_ack"
#: bytes a Float64 sample costs on a UDP link beyond its payload: RTPS header (20), INFO_TS
#: (12) and DATA (24) submessages, CDR encapsulation (4), UDP/IPv4 headers (28); rounded
WIRE_OVERHEAD_B = 96


def probe_pad_floats(r: int, to_plant: bool) -> int:
    """Padding (float64s) of a barrier probe so that one probe costs about the bytes one
    step of the loop sends that way: plant -> controller y and r + 1 reference samples;
    controller -> plant (and its recorder) u and the controller record."""
    if to_plant:
        wire = 2 * WIRE_OVERHEAD_B + 8 + 8 * len(CONTROLLER_RECORD_FIELDS) + 24 + 8 * len(CONTROLLER_RECORD_FIELDS) + 16
    else:
        wire = (r + 2) * (WIRE_OVERHEAD_B + 8)
    return max(0, (wire - WIRE_OVERHEAD_B - 24) // 8)


def loop_bits_per_s(r: int, td: float) -> tuple[float, float]:
    """(to the controller, to the plant): what the realtime loop sends each way [bit/s],
    from :func:`probe_pad_floats`' estimate of one step's bytes."""
    return tuple(8.0 * (WIRE_OVERHEAD_B + 24 + 8 * (1 + probe_pad_floats(r, d))) / td for d in (False, True))

# fault / liveness diagnostics (Float64 counters, published at 1 Hz and at the end)
PLANT_STALE = "/plant/stale_steps"
PLANT_PERIOD_P99 = "/plant/period_p99"
PLANT_INVALID_U = "/plant/invalid_u"
CONTROLLER_INVALID = "/controller/invalid_inputs"
CONTROLLER_SATURATED = "/controller/saturated"
PLANT_DIVERGED = "/plant/diverged_at"   # published once, with t [s], when the divergence guard trips
COUNTER_TOPICS = (PLANT_STALE, PLANT_INVALID_U, PLANT_PERIOD_P99, PLANT_DIVERGED, CONTROLLER_INVALID,
                  CONTROLLER_SATURATED)

#: controller_node with y_interface joint_state reads this (sensor_msgs/JointState, a
#: joint_state_broadcaster's), and republishes the y it takes, per step, on Y
JOINT_STATES = "/joint_states"

#: the managed controller's transitions (Float64MultiArray, LIFECYCLE_FIELDS): published at each
#: activation and deactivation, so that ``--replay`` re-runs the law across them
CONTROLLER_LIFECYCLE = "/controller/lifecycle"
LIFECYCLE_FIELDS = ("event", "steps", "activate_from")

PLANT_TIMING = "/plant/timing"         # std_msgs/String, JSON: the realtime timing summary (1 Hz, final)

#: published from start-up or only now and then: a recorder does not wait for them
#: before it declares itself ready
STATUS_TOPICS = COUNTER_TOPICS + (PLANT_TIMING, DIAGNOSTICS, CONTROLLER_LIFECYCLE)


def reference_topics(r: int) -> list[str]:
    """The reference topics for relative degree ``r``: yd, yd', ..., yd^(r)."""
    return [YD] + [YD_DERIV_FMT.format(i) for i in range(1, r + 1)]


def plant_record_fields(n: int) -> tuple[str, ...]:
    """The fields of ``/plant/record`` for a plant of ``n`` states."""
    return tuple(f"x{i}" for i in range(1, n + 1)) + PLANT_RECORD_TAIL


def record_label(fields) -> str:
    """The layout label of a record message: its field names, comma separated."""
    return ",".join(fields)


def network_topics(r: int, timing: str = "lockstep") -> list[tuple[str, str]]:
    """(topic, type) of everything the network publishes for relative degree ``r`` and
    ``timing`` (the plant model does not change the topics: its state travels in
    ``/plant/record``); the handshake topics under ``/nnac/`` aside."""
    floats = [Y, U] + reference_topics(r) + list(COUNTER_TOPICS)
    out = ([(CLOCK_TOPIC, CLOCK)] + [(t, FLOAT64) for t in floats]
           + [(PLANT_RECORD, FLOAT64_ARRAY), (CONTROLLER_RECORD, FLOAT64_ARRAY), (DIAGNOSTICS, DIAGNOSTIC_ARRAY),
              (CONTROLLER_LIFECYCLE, FLOAT64_ARRAY)])
    if timing == "realtime":
        out.append((PLANT_TIMING, STRING))
    return out


# -- QoS -------------------------------------------------------------------------------
class Qos(NamedTuple):
    """A QoS profile as plain data (rosbag2's enum names; the other policies are the
    defaults: deadline, lifespan and lease infinite, liveliness automatic)."""

    reliability: str = "reliable"
    durability: str = "volatile"
    history: str = "keep_last"
    depth: int = 10


#: what every publisher offers, ``/clock`` included, in both timings, and so what every bag
#: (recorded or simulated) declares: reliable (a lockstep run must never skip a step, and
#: the recorder wants every sample), volatile, keep-last with a depth that covers the
#: reference's lead and bursts and bounds how far a (recording) reader may lag.  Also what
#: the loop's readers ask for in lockstep.
DATA_QOS = Qos(depth=1000)
#: what the loop's readers ask for in realtime (the controller's /y and reference, the
#: reference's /y, the plant's /u and /controller/record, the barrier's probes): best
#: effort, so that a sample lost on the wire is never waited for.  With a reliable reader
#: one lost packet holds back every later sample until the writer's next heartbeat repairs
#: it (Fast DDS: 3 s by default); a control loop wants the newest sample, not every sample.
#: The writers stay reliable, so the recorder (RECORDER_QOS) still gets every sample.  The
#: depth covers a burst of samples taken at one wake-up (the reference's 100-sample lead).
LOOP_RT_QOS = Qos(reliability="best_effort", depth=1000)
#: the recorder's subscriptions: a whole 20 s lockstep run per topic, so a recorder that
#: is behind loses nothing
RECORDER_QOS = Qos(depth=100000)
#: ``/nnac/ready``: a node that comes late still sees who is ready
READY_QOS = Qos(durability="transient_local", depth=10)

# -- exit statuses ---------------------------------------------------------------------
EXIT_OK = 0
EXIT_FAILED = 1        # any other failure
EXIT_PARAMS = 2        # invalid parameter / design refused at start-up; bad arguments
EXIT_DIVERGED = 3      # the plant's divergence guard stopped the run
EXIT_NO_INPUT = 4      # realtime: no fresh u for u_stop_periods (or u_timeout_periods with action stop)
EXIT_LINK = 5          # realtime: the start barrier found a link that cannot carry the loop
EXIT_FOREIGN = 6       # a publisher other than the paired one commands the plant (foreign_u = stop)


class UsageError(ValueError):
    """Bad input: a value, file, path or setting the user gave that nnac_ros refuses.

    The one exception the checks raise for what the user can fix: ``nnac`` reports it in
    one line with exit status 2 (:data:`EXIT_PARAMS`), a node program likewise; any other
    exception is a bug and keeps its traceback (exit status 1).  A ``ValueError``, so that
    a caller from Python that catches ``ValueError`` still catches it."""


def exit_for_signal(signum: int) -> int:
    """The shell's status of a run ended by signal ``signum`` (130 for SIGINT)."""
    return 128 + int(signum)


#: the signals that end a node or the launcher as Ctrl-C does (the run's end handled, the
#: bag finalised): SIGINT, SIGTERM, SIGHUP (the terminal was closed) and SIGQUIT (Ctrl-\)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)
#: a node still waiting for the others at start after this long says what for, once [s]
WAIT_REPORT_S = 2.0


# -- stdout protocol (node -> launcher) ------------------------------------------------
#: the plant's progress in simulated time: ``t`` [s], ``of`` (the run's length, 0 = unbounded)
PROGRESS = "PROGRESS"
#: the recorder's counts, 4 times a second: ``y`` (messages of /y), ``total``
RECORDED = "RECORDED"
#: a node's last word: the plant's figures (steps, t, wall, steps_per_s, invalid_u,
#: extra_u and in realtime the timing summary, ``ages`` its age histogram), the
#: recorder's (recorded, bag)
SUMMARY = "SUMMARY"
LINE_KINDS = (PROGRESS, RECORDED, SUMMARY)
#: the environment variable that asks a node for these lines: ``nnac launch`` sets it to
#: "1" for every node it starts; a node started without it (by hand) prints lines for a
#: person instead (:mod:`nnac_ros.runtime.lines`)
MACHINE_LINES_VAR = "NNAC_MACHINE_LINES"


def _plain(o: Any) -> Any:
    item = getattr(o, "item", None)     # numpy scalars
    return item() if callable(item) else str(o)


def format_line(kind: str, **fields: Any) -> str:
    """One protocol line: ``KIND {json}`` (one line, no newline)."""
    if kind not in LINE_KINDS:
        raise ValueError(f"protocol line kind {kind!r}; allowed: {', '.join(LINE_KINDS)}")
    return f"{kind} {json.dumps(fields, separators=(',', ':'), default=_plain)}"


def parse_line(line: str) -> tuple[str, dict] | None:
    """``(kind, fields)`` of a protocol line, or None for any other output."""
    kind, _, rest = line.strip().partition(" ")
    if kind not in LINE_KINDS or not rest.startswith("{"):
        return None
    try:
        fields = json.loads(rest)
    except ValueError:
        return None
    return (kind, fields) if isinstance(fields, dict) else None


# -- bag custom_data -------------------------------------------------------------------
# Written by the recorder and the simulator alike (values are strings).
BAG_TIMING_MODE = "nnac.timing_mode"     # lockstep or realtime
BAG_TD = "nnac.td"                       # sample time Td [s]
BAG_RELATIVE_DEGREE = "nnac.relative_degree"
BAG_DURATION = "nnac.duration"           # planned run length [s] (absent: until stopped)
BAG_PARAMS = "nnac.params"               # the run's parameters (YAML text), for replay (when given)
BAG_WRITTEN_BY = "nnac.written_by"       # "nnac_ros recorder_node" or "nnac_ros simulator"
# Written where known:
BAG_PLANT = "nnac.plant"                 # plant model (the recorder; the simulator's is in nnac.params)
BAG_SCENARIO = "nnac.scenario"           # scenario name (the simulator; a recorder is not told it)
BAG_DIVERGED_AT = "nnac.diverged_at"     # t [s] the guard tripped, "None" (the simulator; a recording has the topic)
BAG_TIMING = "nnac.timing"               # realtime: the plant's last /plant/timing summary (JSON)
#: the recorder's view of each stream's publication sequence numbers (JSON: topic ->
#: [first, last, [[from, to], ...] the sequence numbers it never got]): the bag's i-th
#: message of a topic is the writer's sample ``first + i`` where no gap lies before it, so
#: the k-th y of the plant is known even when the recorder started after the plant
BAG_SEQUENCES = "nnac.sequences"

#: what computed the run (JSON, :func:`environment`): the versions that decide the bits
#: (:data:`BITS`) and the machine (:data:`MACHINE`), which does not (the arithmetic of
#: nnac_ros.core.numerics is the same on every CPU): a replay names the field that differs
BAG_ENVIRONMENT = "nnac.environment"
#: what beyond those versions decides the plant's bits (JSON, ``Plant.environment``): for plant mujoco the
#: MuJoCo version, the model as named, the file found and its sha256; absent for nnac's RK4 plants.  A
#: replay refuses a bag whose model's sha256 is not the file's here
BAG_PLANT_ENVIRONMENT = "nnac.plant_environment"

#: the fields that decide a run's bits, in the order a replay names a difference
BITS = ("nnac_ros", "python", "numpy", "scipy")
#: the fields that tell the machine (the same bits on any of them)
MACHINE = ("machine", "cpu", "simd", "blas")


def _dist_version(dist: str):
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith(("model name", "Model", "Hardware")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _simd() -> list:
    """numpy's dispatched SIMD levels found on this CPU (what ``numpy.show_runtime()``
    calls "found"), after ``NPY_DISABLE_CPU_FEATURES``."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:       # numpy < 2
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    return [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]


def _blas() -> str:
    """The BLAS libraries loaded in this process and the kernels each chose."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return "unknown (threadpoolctl not installed)"
    libs = [f"{i.get('internal_api')} {i.get('version')} {i.get('architecture') or ''}".strip()
            for i in threadpool_info() if i.get("user_api") == "blas"]
    return ", ".join(sorted(libs)) or "none loaded"


def environment() -> dict:
    """This process's environment: :data:`BITS` and :data:`MACHINE`."""
    return {"python": platform.python_version(), "numpy": _dist_version("numpy"), "scipy": _dist_version("scipy"),
            "nnac_ros": _dist_version("nnac-ros"), "machine": platform.machine(), "cpu": _cpu_model(),
            "simd": _simd(), "blas": _blas()}


def environment_json() -> str:
    """:func:`environment` as the bag's ``nnac.environment`` value (JSON, sorted keys)."""
    return json.dumps(environment(), sort_keys=True)


def first_difference(recorded: dict, here: dict):
    """``(field, recorded value, value here)`` of the first field of :data:`BITS`, then of
    :data:`MACHINE`, that differs (a field a bag does not hold is not compared); None."""
    for key in BITS + MACHINE:
        if key in recorded and recorded.get(key) != here.get(key):
            return key, recorded.get(key), here.get(key)
    return None


def same_bits(recorded: dict, here: dict) -> bool:
    """Whether a run recorded in ``recorded`` gives the same bits here: every field of
    :data:`BITS` the recording holds is equal (nnac_ros: where it holds one)."""
    return all(recorded.get(k) == here.get(k) for k in BITS if k in recorded or k != "nnac_ros")


#: the keys older bags used: recorder bags before the keys were shared
_OLD_KEYS = {"timing": BAG_TIMING_MODE, "td": BAG_TD, "relative_degree": BAG_RELATIVE_DEGREE,
             "plant": BAG_PLANT, "recorded_by": BAG_WRITTEN_BY}


def read_sequences(custom: dict) -> dict[str, tuple[int, int, list]]:
    """``BAG_SEQUENCES`` of a bag's custom data (current keys): topic -> (first, last,
    gaps); ``{}`` when the bag has none (the simulator's, older recorders')."""
    text = custom.get(BAG_SEQUENCES)
    if not text:
        return {}
    try:
        doc = json.loads(text)
        return {str(t): (int(v[0]), int(v[1]), [(int(a), int(b)) for a, b in v[2]]) for t, v in doc.items()}
    except (ValueError, TypeError, IndexError):
        return {}


def read_custom_data(custom: dict | None) -> dict[str, str]:
    """A bag's ``custom_data`` under the current keys (``BAG_*``), also for bags written
    before the recorder and the simulator shared them; an old simulator bag (``nnac.scenario``
    and no timing mode) is a lockstep run."""
    out = {str(k): str(v) for k, v in (custom or {}).items()}
    for old, new in _OLD_KEYS.items():
        if old in out and new not in out:
            out[new] = out[old]
    if BAG_TIMING_MODE not in out and BAG_SCENARIO in out:
        out[BAG_TIMING_MODE] = "lockstep"
    return out
