"""Node-only knobs: parameters that the ROS nodes read and the core never does (the
start-up handshake, the realtime timeouts and guards, the recorder).  They are plain
data, ROS-free, so that a scenario file that carries them is checked offline too
(``nnac sim`` on the file of a realtime run); the physics and the design are in
:mod:`nnac_ros.core.params`, which composes each node's schema from both.
"""
from __future__ import annotations

from .paramspec import ParamSpec, specs

#: declared by every node (under ``/**`` in a scenario file)
SHARED = specs(
    ParamSpec("recording", False, "A recorder is part of the network: every publisher waits until it is "
              "matched by the recorder before the run starts, so that no message is missed", read_only=True),
    ParamSpec("timing", "lockstep", "lockstep: simulated time, the plant waits for each u; "
              "realtime: 2 ms wall-clock timer, zero-order hold", choices=("lockstep", "realtime"), read_only=True),
)

PLANT = specs(
    ParamSpec("u_bound", 1.0e6, "Inputs u with |u| above this are rejected like non-finite ones", 0.0, 1e300),
    ParamSpec("wait_for", ["controller_node", "reference_node"], "Nodes whose readiness (on /nnac/ready) the "
              "plant waits for before its first step", read_only=True),
    ParamSpec("u_timeout_periods", 25, "realtime: once the u the plant holds is this many periods old (no "
              "fresh u), apply the safe input u = 0", 1, 1000000, read_only=True),
)

CONTROLLER = specs(
    ParamSpec("y_timeout", 0.5, "realtime: stop publishing u when no y came for this long [s]", 1e-4, 1e6),
    ParamSpec("strict_design", False, "Refuse to start when the design check fails"),
)

#: the recorder's own parameters (it also declares the plant model: see core.params)
RECORDER = specs(
    ParamSpec("output", "", "Bag directory to create (must not exist, or be empty)", read_only=True),
    ParamSpec("flush_period", 1.0, "Flush the bag file this often [s] (bounds the loss on SIGKILL)", 0.01, 3600.0),
    ParamSpec("params_file", "", "Parameters file of the run, stored in the bag (custom_data nnac.params) so that "
              "`nnac analyze --replay` can re-run it offline", read_only=True),
)
