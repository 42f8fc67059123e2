#!/usr/bin/env python3
"""A stand-in for a ros2_control robot, written with plain rclpy and knowing nothing of
nnac_ros: what a ``joint_state_broadcaster`` and a ``forward_command_controller`` (effort)
show a controller of the robot.

Three joints, ``joint1``, ``joint2``, ``joint3``; the middle one is the paper's Section 5
plant (position x1, velocity x2, effort the input u),

    x1' = x2,   x2' = x2 + x1^2 x2 + (2 x1 x2 + u)^3,

integrated with classic RK4 over each period ``--td`` of a wall-clock timer; the other
two joints stand still.  Every period it publishes ``sensor_msgs/msg/JointState`` on
``--joint-states`` (default ``/joint_states``) for the three joints, its header stamped
with the node's clock at the tick, as the broadcaster does; it takes
``std_msgs/msg/Float64MultiArray`` commands on ``--commands`` (default
``/nnac_effort_controller/commands``, one value per joint), applies the middle entry as
joint2's effort and holds the last command it got, as the forward command controller
does.  No start-up handshake of any kind.

At the end it prints one JSON line: steps, the share of periods with a new command since
the previous one (``fresh_pct``, counted from the first command), the longest run without
one, the largest |position| of joint2, and whether its divergence guard (|x| > 1e3)
stopped it (exit status 3).

    python -m nnac_ros.bench.plain_ros2_control_robot --duration 20

(Run it with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ROS_DOMAIN_ID of your own
while trying things out.)
"""
import argparse
import json
import math
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

JOINTS = ["joint1", "joint2", "joint3"]
CONTROLLED = 1      # joint2: the middle one


def joint2_rates(x, u):
    """The paper's plant, as joint2's dynamics: (position', velocity')."""
    pos, vel = x
    w = 2.0 * pos * vel + u
    return (vel, vel + pos * pos * vel + w * w * w)


def rk4_step(x, u, h):
    """One classic Runge-Kutta step of ``joint2_rates`` over ``h``."""
    a = joint2_rates(x, u)
    b = joint2_rates((x[0] + 0.5 * h * a[0], x[1] + 0.5 * h * a[1]), u)
    c = joint2_rates((x[0] + 0.5 * h * b[0], x[1] + 0.5 * h * b[1]), u)
    d = joint2_rates((x[0] + h * c[0], x[1] + h * c[1]), u)
    return tuple(x[i] + h / 6.0 * (a[i] + 2 * b[i] + 2 * c[i] + d[i]) for i in range(2))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="run length [s] of wall-clock time")
    ap.add_argument("--td", type=float, default=0.002, help="period [s] (the controller manager's)")
    ap.add_argument("--joint-states", default="/joint_states")
    ap.add_argument("--commands", default="/nnac_effort_controller/commands")
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("robot")
    pub = node.create_publisher(JointState, args.joint_states, 10)
    st = {"effort": 0.0, "new": False, "x": (0.0, 0.0), "k": 0, "fresh": 0, "run": 0, "longest": 0,
          "max_pos": 0.0, "diverged": False, "got": False}

    def on_command(msg):
        if len(msg.data) == len(JOINTS) and math.isfinite(msg.data[CONTROLLED]):
            if not st["got"]:
                st["first_k"] = st["k"]
            st["effort"], st["new"], st["got"] = msg.data[CONTROLLED], True, True

    node.create_subscription(Float64MultiArray, args.commands, on_command, 10)
    n_steps = int(round(args.duration / args.td))
    js = JointState(name=list(JOINTS))

    def publish_state():
        js.header.stamp = node.get_clock().now().to_msg()
        pos, vel = st["x"]
        js.position = [0.0, float(pos), 0.0]
        js.velocity = [0.0, float(vel), 0.0]
        js.effort = [0.0, float(st["effort"]), 0.0]
        pub.publish(js)

    def tick():
        if st["k"] >= n_steps or st["diverged"]:
            return
        if st["got"]:               # the share counts from the first command on
            if st["new"]:
                st["fresh"] += 1
                st["run"] = 0
            else:
                st["run"] += 1
                st["longest"] = max(st["longest"], st["run"])
        st["new"] = False
        st["x"] = rk4_step(st["x"], st["effort"], args.td)
        st["k"] += 1
        st["max_pos"] = max(st["max_pos"], abs(st["x"][0]))
        if not all(math.isfinite(v) and abs(v) < 1e3 for v in st["x"]):
            st["diverged"] = True
            return
        publish_state()

    publish_state()
    node.create_timer(args.td, tick)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    t_end = time.monotonic() + args.duration + 5.0
    try:
        while st["k"] < n_steps and not st["diverged"] and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    answered = st["k"] - st.get("first_k", 0)
    out = {"steps": st["k"], "fresh_pct": 100.0 * st["fresh"] / max(1, answered),
           "longest_without_new_command": st["longest"], "max_abs_position": st["max_pos"],
           "diverged": st["diverged"], "t_diverged": st["k"] * args.td if st["diverged"] else None}
    print(json.dumps(out), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 3 if st["diverged"] else 0


if __name__ == "__main__":
    sys.exit(main())
