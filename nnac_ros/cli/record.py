"""``nnac record``: the recorder node alone (the other nodes run elsewhere on the graph),
its parameters from the scenario's plant."""
from __future__ import annotations

from nnac_ros.runtime import args as cliargs


def cmd_record(args) -> int:
    from nnac_ros.bag import check_output_dir
    from nnac_ros.core import Scenario
    from nnac_ros.ros.recorder import main as recorder_main
    check_output_dir(args.output)
    p = Scenario.load(args.scenario).params()["plant_node"]
    ros_args = ["nnac-record", "--ros-args", "-p", f"output:={args.output}", "-p", f"plant:={p['plant']}",
                "-p", f"relative_degree:={p['relative_degree']}", "-p", f"timing:={args.timing}",
                "-p", f"td:={p['td']}"]
    if args.timing == "lockstep":
        ros_args += ["-p", "use_sim_time:=true"]
    return recorder_main(ros_args)


def register(sub) -> None:
    p = sub.add_parser("record", help="run the recorder alone (the nodes run elsewhere on the graph)")
    p.add_argument("output", type=cliargs.new_bag_dir, help="bag directory to create")
    p.add_argument("--scenario", default="robust", help="scenario whose topics to expect (plant, relative degree)")
    p.add_argument("--timing", choices=("lockstep", "realtime"), default="realtime")
    p.set_defaults(func=cmd_record)
