"""``nnac sim``: one scenario in the offline simulator (:func:`nnac_ros.core.simulate`),
its metrics as a table or JSON, optionally the run as a bag."""
from __future__ import annotations

import argparse
import json

from nnac_ros.runtime import args as cliargs


def _add_scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="robust",
                   help="packaged scenario name (see `nnac scenarios`) or path to a parameters YAML")
    p.add_argument("--duration", type=cliargs.positive, default=None, help="run length [s] (default: the scenario's)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="NODE.PARAM=VALUE",
                   help="override a parameter, e.g. controller_node.gamma_w=0.5 (repeatable; node 'all' "
                        "for shared ones)")


def cmd_sim(args) -> int:
    from nnac_ros.core import Scenario, simulate
    from nnac_ros.core.metrics import format_table
    sc = Scenario.load(args.scenario, args.overrides)
    res = simulate(sc, args.duration)
    if args.bag:
        import yaml

        from nnac_ros.bag.sim_bag import write_sim_bag
        write_sim_bag(args.bag, res, yaml.safe_dump(sc.raw, sort_keys=False))
    m = dict(res.metrics, scenario=sc.name, steps=res.steps)
    if args.json:
        print(json.dumps(m, indent=2))
    else:
        print(f"scenario {sc.name}: {res.steps} steps of {res.td * 1e3:g} ms"
              + (f", DIVERGED at t = {res.diverged_at:.3f} s" if res.diverged_at is not None else ""))
        print(format_table({sc.name: m}))
        if args.bag:
            print(f"bag written: {args.bag}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("sim", help="run a scenario in the offline simulator and print its metrics")
    _add_scenario_args(p)
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--bag", type=cliargs.new_bag_dir, default=None, metavar="DIR",
                   help="also write the run as a rosbag2 MCAP bag")
    p.set_defaults(func=cmd_sim)
