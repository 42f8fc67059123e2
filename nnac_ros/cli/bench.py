"""``nnac bench``: the benchmarks of :mod:`nnac_ros.bench`, which print figures.

``nnac bench`` prints every figure (``--json``: one JSON object on stdout, the lines on
stderr); ``nnac bench realtime`` runs N realtime runs (:mod:`nnac_ros.bench.network`) beside
the machine's floor, ``nnac bench floor`` the floor alone (:mod:`nnac_ros.bench.floor`).
They ship with the package: a pip install measures its own machine.
"""
from __future__ import annotations

import json
import sys

from nnac_ros.runtime import args as cliargs


def run_bench(args) -> int:
    from nnac_ros.core import Scenario
    from nnac_ros.runtime.progress import Progress
    if args.what != "all":
        Scenario.load(args.scenario)    # a bad scenario fails before anything runs
    if args.domain_id is None:
        from nnac_ros.runtime.env import domain_id_from_env
        domain_id_from_env()            # a ROS_DOMAIN_ID that is no domain id fails before anything runs
    dom = {"domain_id": args.domain_id}
    if args.runs is None:
        args.runs = 1 if args.what == "floor" else 10
    text = sys.stderr if args.json else sys.stdout

    def run(label: str, unit: str, bench, *pos, **kw) -> int:
        """One benchmark under a progress bar, its lines as text, its figures as JSON."""
        with Progress(label, unit=unit) as bar:
            figures = bench(*pos, out=lambda line: bar.say(line, file=text), progress=bar, **kw)
        if args.json:
            print(json.dumps(figures, indent=2))
        return 0

    if args.what == "foreign":
        from nnac_ros.bench.foreign import bench_foreign
        return run("bench foreign", "pair", bench_foreign, args.runs, args.duration, args.scenario, not args.no_bag,
                   **dom)
    if args.what == "ros2-control":
        from nnac_ros.bench.ros2_control import bench_ros2_control
        return run("bench ros2-control", "pair", bench_ros2_control, args.runs, args.duration, args.scenario,
                   not args.no_bag, **dom)
    if args.what == "impair":
        from nnac_ros.bench.impair import bench_impair
        return run("bench impair", "run", bench_impair, args.runs, args.duration, args.scenario, **dom)
    if args.what == "floor":
        from nnac_ros.bench.floor import bench_floor
        return run("bench floor", "run", bench_floor, args.runs, args.td or 0.002, args.duration, **dom)
    if args.what == "realtime":
        from nnac_ros.bench.network import bench_realtime
        return run("bench realtime", "run", bench_realtime, args.runs, args.load, args.scenario, args.duration,
                   not args.no_bag, args.priority, td=args.td, **dom)
    from nnac_ros.bench.suite import run_suite
    with Progress("nnac bench", unit="benchmark") as bar:
        figures = run_suite(args.steps, args.quick, args.mc_seeds, say=lambda line: bar.say(line, file=text),
                            progress=bar, **dom)
    if args.json:
        print(json.dumps(figures, indent=2))
    return 0

def register(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks that print figures (`nnac bench realtime` for realtime runs, "
                                     "`nnac bench floor` for the machine's floor)")
    p.add_argument("what", nargs="?", choices=("all", "realtime", "floor", "foreign", "ros2-control", "impair"),
                   default="all",
                   help="all (default): core, bags, Monte Carlo, network; realtime: N realtime runs with recording "
                        "and the machine's floor measured beside them; floor: the floor alone (two bare rclpy "
                        "processes: an absolute-deadline sleep loop's lateness, a paced ping-pong at --td); "
                        "foreign: N pairs of runs, the controller against a plain-rclpy plant "
                        "(nnac_ros/bench/plain_rclpy_plant.py) and against nnac's own plant; ros2-control: the same "
                        "against a ros2_control stand-in (JointState in, Float64MultiArray out: "
                        "nnac_ros/bench/plain_ros2_control_robot.py); impair: the two-host rig "
                        "(root) with loss, partitions, a bandwidth cap and a controller restart, N runs each")
    p.add_argument("--steps", type=cliargs.number(int, 100, 10**7), default=10000,
                   help="controller steps to time (default 10000)")
    p.add_argument("--mc-seeds", type=cliargs.number(int, 2, 100000), default=40,
                   help="Monte Carlo runs timed locally and on the LocalCluster (default 40)")
    p.add_argument("--quick", action="store_true", help="skip the ROS benchmarks")
    p.add_argument("--runs", type=cliargs.number(int, 1, 1000), default=None,
                   help="realtime, floor, foreign, impair: number of runs (1-1000, default 10; floor 1)")
    p.add_argument("--load", type=cliargs.number(int, 0, 64), default=0,
                   help="realtime: busy-loop processes competing for the cores (0-64, default 0)")
    p.add_argument("--scenario", default="robust", help="realtime: scenario (default robust)")
    p.add_argument("--duration", type=cliargs.number(float, 0.1, 3600.0), default=20.0,
                   help="realtime, floor: seconds per run (0.1-3600, default 20)")
    p.add_argument("--no-bag", action="store_true", help="realtime: do not record (for comparison)")
    from nnac_ros.runtime.sched import PRIORITIES
    p.add_argument("--priority", choices=PRIORITIES, default=None,
                   help="realtime: nnac launch --priority of the runs and of the floor (default nice)")
    p.add_argument("--td", type=cliargs.number(float, 0.0001, 1.0), default=None, metavar="S",
                   help="realtime, floor: the loop period Td in seconds (0.0001-1; default: the scenario's, "
                        "0.002 for floor)")
    p.add_argument("--json", action="store_true",
                   help="print every figure as one JSON object on stdout (the text lines go to stderr)")
    p.add_argument("--domain-id", type=cliargs.domain_id, default=None,
                   help="ROS_DOMAIN_ID of every process the benchmarks start (default: $ROS_DOMAIN_ID, else a "
                        "free one per run)")
    from nnac_ros.runtime.args import add_progress
    add_progress(p)
    p.set_defaults(func=run_bench)
