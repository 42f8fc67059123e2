"""Topic names and message types of the nnac_ros network: the single source of truth.

The offline simulator, the nodes, the recorder and the bag tools all take their
topic names from here, so a bag written by ``nnac sim --bag`` and one recorded from
the node network carry the same topics.
"""
from __future__ import annotations

FLOAT64 = "std_msgs/msg/Float64"
CLOCK = "rosgraph_msgs/msg/Clock"

CLOCK_TOPIC = "/clock"

# plant_node
Y = "/y"                       # measured output y_k
PLANT_DELTA = "/plant/delta"   # true modelling error Delta_k = c*u_k - b(x_k, u_k), eq. (5)
PLANT_STATE_FMT = "/plant/x{}"  # /plant/x1, /plant/x2, ...

# reference_node: yd and its derivatives, /yd, /yd_d1, ..., /yd_d{r}
YD = "/yd"
YD_DERIV_FMT = "/yd_d{}"

# controller_node
U = "/u"
CONTROLLER_DIAG = (   # the order of nnac_ros.core.controller.DIAG_FIELDS (a test checks it)
    "u_l", "u_ad", "u_r", "e", "e_tilde", "w_norm", "v_norm", "phi",
)
CONTROLLER_DIAG_FMT = "/controller/{}"


def reference_topics(r: int) -> list[str]:
    """The reference topics for relative degree ``r``: yd, yd', ..., yd^(r)."""
    return [YD] + [YD_DERIV_FMT.format(i) for i in range(1, r + 1)]


def plant_state_topics(n: int) -> list[str]:
    return [PLANT_STATE_FMT.format(i) for i in range(1, n + 1)]


def controller_diag_topics() -> list[str]:
    return [CONTROLLER_DIAG_FMT.format(name) for name in CONTROLLER_DIAG]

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

# realtime: every step on record (per step, from the plant and the controller)
PLANT_U_APPLIED = "/plant/u_applied"   # the u the plant integrated over step k (realtime)
PLANT_U_AGE = "/plant/u_age"           # its age in periods: k - j for u_j; 0 = fresh (realtime)
CONTROLLER_Y_STEP = "/controller/y_step"   # j: the y step that each u answers
PLANT_TIMING = "/plant/timing"         # std_msgs/String, JSON: the realtime timing summary (1 Hz, final)
