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
    ParamSpec("clock_every", 10, "lockstep: the plant publishes /clock at every clock_every-th step and at the "
              "run's last (as a simulator's clock publish rate): nodes on use_sim_time see the time advance in "
              "steps of clock_every Td, and the reference runs 2 clock_every + 2 samples ahead of it. 1: every "
              "step (each /clock costs the loop its fan-out to every node's time source)", 1, 100000,
              read_only=True),
)

PLANT = specs(
    ParamSpec("u_bound", 1.0e6, "Inputs u with |u| above this are rejected like non-finite ones", 0.0, 1e300),
    ParamSpec("wait_for", ["controller_node", "reference_node"], "Nodes whose readiness (on /nnac/ready) the "
              "plant waits for before its first step", read_only=True),
    ParamSpec("u_timeout_periods", 25, "realtime: a u this many periods old (no fresh u) counts as lost: the "
              "plant applies u_timeout_action from then on", 1, 1000000, read_only=True),
    ParamSpec("u_timeout_action", "hold", "realtime: what the plant applies once the u is lost: hold (the last u), "
              "zero (u = 0), stop (end the run at once, exit status 4); hold and zero also stop at u_stop_periods. "
              "hold by measurement on the paper's plant (open-loop unstable; README, \"A loop on a real network\"): "
              "offline, an outage at t = 5 s with the last u held is survived for 1.5 s, with u = 0 for 0.5 s",
              choices=("hold", "zero", "stop"), read_only=True),
    ParamSpec("u_stop_periods", 125, "realtime: with u_timeout_action hold or zero, a u this many periods old "
              "ends the run (exit status 4, the state on record) before the plant can diverge; 0 = never. 125 "
              "(0.25 s) by measurement on the paper's plant: during its step response (t = 3 s) an outage of 0.2 s, "
              "held or zero, loses every seed", 0, 100000000, read_only=True),
    ParamSpec("foreign_u", "stop", "A publisher on /u other than the controller the plant paired with at start: "
              "stop (end the run before another u is used, exit status 6, naming it) or warn (go on, /diagnostics "
              "at ERROR while it publishes)", choices=("stop", "warn"), read_only=True),
    ParamSpec("start_barrier", "require", "realtime: require: refuse to start (exit status 5, what was measured) "
              "when the probes of the start barrier do not show a link that carries the loop; warn: start anyway",
              choices=("require", "warn"), read_only=True),
)

CONTROLLER = specs(
    ParamSpec("y_timeout", 0.5, "realtime: stop publishing u when no y came for this long [s]", 1e-4, 1e6),
    ParamSpec("strict_design", False, "Refuse to start when the design check fails"),
    ParamSpec("foreign_y", "stop", "A publisher on /y other than the plant the controller paired with: stop "
              "(exit status 6 before another y is used, naming it) or warn (go on, /diagnostics at ERROR while it "
              "publishes)", choices=("stop", "warn"), read_only=True),
    ParamSpec("checkpoint", "", "File the law's state (NN weights, phi, filter states) is written to every "
              "checkpoint_period and at exit; empty: none", read_only=True),
    ParamSpec("checkpoint_period", 1.0, "How often the checkpoint is written [s]", 0.01, 1e6, read_only=True),
    ParamSpec("resume_from", "", "Start the law from this checkpoint file instead of its initial state; "
              "empty: the initial state", read_only=True),
    ParamSpec("autostart", True, "The managed (lifecycle) node configures and activates itself at start, as an "
              "unmanaged node would; false: it waits in 'unconfigured' for the lifecycle services "
              "(/controller_node/change_state; docs/ros2_control.md)", read_only=True),
    ParamSpec("activate_from", "deactivated", "Where a re-activation starts the law: deactivated (the state it "
              "had when deactivated), initial (its initial state) or checkpoint (the resume_from file); the first "
              "activation starts it from resume_from or its initial state",
              choices=("deactivated", "initial", "checkpoint")),
    ParamSpec("y_interface", "float64", "float64: y from /y (std_msgs/Float64); joint_state: y from /joint_states "
              "(sensor_msgs/JointState: joint, field), its step from the header stamp, republished on /y for the "
              "reference and the recorder (realtime only; docs/ros2_control.md)", choices=("float64", "joint_state"),
              read_only=True),
    ParamSpec("joint", "", "y_interface joint_state: the joint's name (found by name in each message)",
              read_only=True),
    ParamSpec("field", "position", "y_interface joint_state: the field of the joint read as y",
              choices=("position", "velocity", "effort"), read_only=True),
    ParamSpec("u_interface", "float64", "float64: u on /u (std_msgs/Float64); float64_multi_array: u as entry "
              "u_index of a std_msgs/Float64MultiArray of u_size entries on /u (a forward_command_controller's "
              "commands; realtime only)", choices=("float64", "float64_multi_array"), read_only=True),
    ParamSpec("u_size", 1, "u_interface float64_multi_array: the command's entries (the controller's joints)", 1,
              1024, read_only=True),
    ParamSpec("u_index", 0, "u_interface float64_multi_array: the entry that is u (0 .. u_size - 1)", 0, 1023,
              read_only=True),
    ParamSpec("u_fill", 0.0, "u_interface float64_multi_array: the value of the other entries", -1e300, 1e300,
              read_only=True),
)

#: the recorder's own parameters (it also declares the plant model: see core.params)
RECORDER = specs(
    ParamSpec("output", "", "Bag directory to create (must not exist, or be empty)", read_only=True),
    ParamSpec("flush_period", 1.0, "Flush the bag file this often [s] (bounds the loss on SIGKILL)", 0.01, 3600.0),
    ParamSpec("params_file", "", "Parameters file of the run, stored in the bag (custom_data nnac.params) so that "
              "`nnac analyze --replay` can re-run it offline", read_only=True),
)
