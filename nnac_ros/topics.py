"""Topic names and message types of the nnac_ros network: the single source of truth.

The offline simulator, the nodes, the recorder and the bag tools all take their
topic names from here, so a bag written by ``nnac sim --bag`` and one recorded from
the node network carry the same topics.
"""
from __future__ import annotations

FLOAT64 = "std_msgs/msg/Float64"
CLOCK = "rosgraph_msgs/msg/Clock"

CLOCK_TOPIC = "/clock"

FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"

# plant_node
Y = "/y"                       # measured output y_k

# Per-step records: one std_msgs/Float64MultiArray per step and node, in both timings,
# its one layout dimension labelled with the field names ("x1,x2,delta,u_applied,u_age").
# The loop signals (/y, /u, the reference) stay one Float64 topic each.  Everything else
# a step produces travels in one message instead of one per value: each published message
# costs its publisher ~17 us per matched reader and wakes the recorder, and with one
# Float64 topic per value (19 per step) the recording took a third of the two cores from
# the realtime loop (nnac bench realtime).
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
#: controller record of the j-th u: j (the y step it answers: y_j with r_j), then the
#: diagnostics of that step
CONTROLLER_RECORD_FIELDS = ("y_step",) + CONTROLLER_DIAG


def reference_topics(r: int) -> list[str]:
    """The reference topics for relative degree ``r``: yd, yd', ..., yd^(r)."""
    return [YD] + [YD_DERIV_FMT.format(i) for i in range(1, r + 1)]


def plant_record_fields(n: int) -> tuple[str, ...]:
    """The fields of ``/plant/record`` for a plant of ``n`` states."""
    return tuple(f"x{i}" for i in range(1, n + 1)) + PLANT_RECORD_TAIL


def record_label(fields) -> str:
    """The layout label of a record message: its field names, comma separated."""
    return ",".join(fields)

# readiness handshake: each node publishes its name once its inputs are matched
# (std_msgs/String, reliable, transient local); the plant waits for the names in its
# `wait_for` parameter before the first step.
READY = "/nnac/ready"
STRING = "std_msgs/msg/String"

# realtime start barrier: the plant starts once the controller has answered PROBE_N
# consecutive probes within PROBE_OK_S (Float64 probe ids; not recorded)
PROBE = "/nnac/probe"
PROBE_ACK = "/nnac/probe_ack"

# fault / liveness diagnostics (Float64 counters, published at 1 Hz and at the end)
PLANT_STALE = "/plant/stale_steps"
PLANT_PERIOD_P99 = "/plant/period_p99"
PLANT_INVALID_U = "/plant/invalid_u"
CONTROLLER_INVALID = "/controller/invalid_inputs"
CONTROLLER_SATURATED = "/controller/saturated"
PLANT_DIVERGED = "/plant/diverged_at"   # published once, with t [s], when the divergence guard trips

PLANT_TIMING = "/plant/timing"         # std_msgs/String, JSON: the realtime timing summary (1 Hz, final)
