#!/usr/bin/env python3
"""A plant node written with plain rclpy, knowing nothing of nnac_ros: the paper's
Section 5 plant on topics of its own, to be controlled by nnac's controller_node.

    x1' = x2,   x2' = x2 + x1^2 x2 + (2 x1 x2 + u)^3,   y = x1

integrated with classic RK4 over each period ``--td`` of a wall-clock timer (rclpy's
``create_timer``, whose ticks stay on the grid t_0 + k Td), holding the latest u it
received (zero-order hold).  It publishes y on ``--y-topic`` from its first tick,
whether anyone listens or not, takes u from ``--u-topic`` with rclpy's default QoS
(reliable, keep last 10), and has no start-up handshake of any kind: it is the kind of
plant (or robot driver) a user brings.

It counts, per period, whether a new u arrived since its previous y (``fresh``), and at
the end prints one JSON line: steps, fresh share, longest run without a new u, the largest
|y|, and whether the divergence guard (|x| > 1e3) stopped it (exit status 3).

    python -m nnac_ros.bench.plain_rclpy_plant --duration 20 --y-topic /robot/y --u-topic /robot/u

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
from std_msgs.msg import Float64


def f(x, u):
    x1, x2 = x
    w = 2.0 * x1 * x2 + u
    return (x2, x2 + x1 * x1 * x2 + w * w * w)


def rk4(x, u, h):
    k1 = f(x, u)
    k2 = f((x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1]), u)
    k3 = f((x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1]), u)
    k4 = f((x[0] + h * k3[0], x[1] + h * k3[1]), u)
    return tuple(x[i] + h / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(2))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="run length [s] of wall-clock time")
    ap.add_argument("--td", type=float, default=0.002, help="period [s]")
    ap.add_argument("--y-topic", default="/robot/y")
    ap.add_argument("--u-topic", default="/robot/u")
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("robot")
    pub = node.create_publisher(Float64, args.y_topic, 10)
    st = {"u": 0.0, "new_u": False, "x": (0.0, 0.0), "k": 0, "fresh": 0, "run": 0, "longest": 0,
          "max_y": 0.0, "diverged": False, "got_u": False}

    def on_u(msg):
        if math.isfinite(msg.data):
            if not st["got_u"]:
                st["first_u_k"] = st["k"]
            st["u"], st["new_u"], st["got_u"] = msg.data, True, True

    node.create_subscription(Float64, args.u_topic, on_u, 10)
    n_steps = int(round(args.duration / args.td))

    def publish_y():
        m = Float64()
        m.data = float(st["x"][0])
        pub.publish(m)

    def tick():
        if st["k"] >= n_steps or st["diverged"]:
            return
        if st["got_u"]:             # the share counts from the first u on
            if st["new_u"]:
                st["fresh"] += 1
                st["run"] = 0
            else:
                st["run"] += 1
                st["longest"] = max(st["longest"], st["run"])
        st["new_u"] = False
        st["x"] = rk4(st["x"], st["u"], args.td)
        st["k"] += 1
        st["max_y"] = max(st["max_y"], abs(st["x"][0]))
        if not all(math.isfinite(v) and abs(v) < 1e3 for v in st["x"]):
            st["diverged"] = True
            return
        publish_y()

    publish_y()                     # y_0, at once
    node.create_timer(args.td, tick)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    t_end = time.monotonic() + args.duration + 5.0
    try:
        while st["k"] < n_steps and not st["diverged"] and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    answered_steps = st["k"] - st.get("first_u_k", 0)
    out = {"steps": st["k"], "fresh_pct": 100.0 * st["fresh"] / max(1, answered_steps),
           "longest_without_new_u": st["longest"], "max_abs_y": st["max_y"], "diverged": st["diverged"],
           "t_diverged": st["k"] * args.td if st["diverged"] else None}
    print(json.dumps(out), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 3 if st["diverged"] else 0


if __name__ == "__main__":
    sys.exit(main())
