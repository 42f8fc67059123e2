#!/usr/bin/env python3
"""A stand-in for a ros2_control robot, written with plain rclpy and knowing nothing of
nnac_ros: what a ``joint_state_broadcaster`` and a ``forward_command_controller`` (effort)
show a controller of the robot.

Three joints, ``joint1``, ``joint2``, ``joint3``; the middle one is the paper's Section 5
plant (position x1, velocity x2, effort the input u),

    x1' = x2,   x2' = x2 + x1^2 x2 + (2 x1 x2 + u)^3,

integrated with classic RK4 over each period ``--td`` of a wall-clock timer (the dynamics
of ``plain_rclpy_plant.py`` beside this file, imported from it); the other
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

try:                        # joint2's dynamics: the paper's plant, as the plain rclpy plant beside this file has it
    from plain_rclpy_plant import rk4
except ImportError:         # (run as a module: python -m nnac_ros.bench.plain_ros2_control_robot)
    from .plain_rclpy_plant import rk4

JOINTS = ["joint1", "joint2", "joint3"]
CONTROLLED = 1      # joint2: the middle one


class Robot:
    """joint2 stepped at each tick of the controller manager's timer, the command held."""

    def __init__(self, node, args):
        self.node, self.td = node, args.td
        self.n_steps = int(round(args.duration / args.td))
        self.pub = node.create_publisher(JointState, args.joint_states, 10)
        node.create_subscription(Float64MultiArray, args.commands, self.on_command, 10)
        self.msg = JointState(name=list(JOINTS))
        self.x, self.effort, self.k = (0.0, 0.0), 0.0, 0
        self.first_command_k = None     # the tick of the first command (the share counts from it)
        self.new_command = False
        self.n_fresh = self.stale_run = self.longest_stale = 0
        self.max_pos, self.diverged = 0.0, False

    def on_command(self, msg):
        if len(msg.data) == len(JOINTS) and math.isfinite(msg.data[CONTROLLED]):
            if self.first_command_k is None:
                self.first_command_k = self.k
            self.effort, self.new_command = msg.data[CONTROLLED], True

    def publish_state(self):
        m = self.msg
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.position = [0.0, float(self.x[0]), 0.0]
        m.velocity = [0.0, float(self.x[1]), 0.0]
        m.effort = [0.0, float(self.effort), 0.0]
        self.pub.publish(m)

    def done(self) -> bool:
        return self.k >= self.n_steps or self.diverged

    def tick(self):
        if self.done():
            return
        if self.first_command_k is not None:
            self.n_fresh += self.new_command
            self.stale_run = 0 if self.new_command else self.stale_run + 1
            self.longest_stale = max(self.longest_stale, self.stale_run)
        self.new_command = False
        self.x = rk4(self.x, self.effort, self.td)
        self.k += 1
        self.max_pos = max(self.max_pos, abs(self.x[0]))
        self.diverged = not all(math.isfinite(v) and abs(v) < 1e3 for v in self.x)
        if not self.diverged:
            self.publish_state()

    def summary(self) -> dict:
        answered = self.k - (self.first_command_k or 0)
        return {"steps": self.k, "fresh_pct": 100.0 * self.n_fresh / max(1, answered),
                "longest_without_new_command": self.longest_stale, "max_abs_position": self.max_pos,
                "diverged": self.diverged, "t_diverged": self.k * self.td if self.diverged else None}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="run length [s] of wall-clock time")
    ap.add_argument("--td", type=float, default=0.002, help="period [s] (the controller manager's)")
    ap.add_argument("--joint-states", default="/joint_states")
    ap.add_argument("--commands", default="/nnac_effort_controller/commands")
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("robot")
    robot = Robot(node, args)
    robot.publish_state()
    node.create_timer(args.td, robot.tick)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    give_up = time.monotonic() + args.duration + 5.0
    try:
        while not robot.done() and time.monotonic() < give_up:
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    print(json.dumps(robot.summary()), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 3 if robot.diverged else 0


if __name__ == "__main__":
    sys.exit(main())
