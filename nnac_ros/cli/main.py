"""The ``nnac`` command line: one entry point, one subcommand per job.

Subcommands import what they need lazily, so ``nnac sim`` never loads rclpy.
"""
from __future__ import annotations

import argparse
import json
import sys

from nnac_ros.interface import UsageError
from nnac_ros.runtime import args as cliargs
from nnac_ros.runtime import settings


def _add_scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="robust",
                   help="packaged scenario name (see `nnac scenarios`) or path to a parameters YAML")
    p.add_argument("--duration", type=cliargs.positive, default=None, help="run length [s] (default: the scenario's)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="NODE.PARAM=VALUE",
                   help="override a parameter, e.g. controller_node.gamma_w=0.5 (repeatable; node 'all' "
                        "for shared ones)")


def cmd_scenarios(args) -> int:
    from nnac_ros.core.scenario import list_extra_scenarios, list_scenarios, resolve_scenario
    names, extras = list_scenarios(), list_extra_scenarios()
    w = max(map(len, [*names, *extras]), default=0)
    for name in names:
        first = resolve_scenario(name).read_text().splitlines()[0].lstrip("# ")
        print(f"{name.ljust(w)}  {first}")
    for name, extra in extras.items():
        first = resolve_scenario(name).read_text().splitlines()[0].lstrip("# ")
        print(f"{name.ljust(w)}  {first} [needs pip install 'nnac-ros[{extra}]']")
    return 0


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


def build_parser() -> argparse.ArgumentParser:
    ap = cliargs.Parser(prog="nnac", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)

    p = sub.add_parser("scenarios", help="list the packaged scenarios")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("sim", help="run a scenario in the offline simulator and print its metrics")
    _add_scenario_args(p)
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--bag", type=cliargs.new_bag_dir, default=None, metavar="DIR",
                   help="also write the run as a rosbag2 MCAP bag")
    p.set_defaults(func=cmd_sim)

    from nnac_ros.cli.bench import register as register_bench  # the benchmarks live in the checkout's nnac_ros/bench/
    register_bench(sub)

    for register in _EXTRA:
        register(sub)
    return ap


def _register_launch(sub):
    from nnac_ros.cli.launch import register
    register(sub)


def _register_montecarlo(sub):
    from nnac_ros.studies.montecarlo import register
    register(sub)


def _register_sweep(sub):
    from nnac_ros.studies.sweep import register
    register(sub)


def _register_design(sub):
    p = sub.add_parser("design", help="check a controller design against the paper's conditions, or synthesize one")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scenario", default=None,     # None: argparse tells "--scenario robust" from the default
                   help="scenario name or parameters YAML (--params is the same; default: robust)")
    g.add_argument("--params", dest="scenario")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="NODE.PARAM=VALUE",
                   help="override a parameter of the scenario (with --synthesize: add it to the file written)")
    p.add_argument("--strict", action="store_true", help="exit 1 when any condition fails")
    p.add_argument("--json", action="store_true")
    s = p.add_argument_group("synthesis (--synthesize: N_L/D_L, N_ad/D_ad and T that pass --strict, as a "
                             "scenario file; nnac_ros/core/synth.py)")
    s.add_argument("--synthesize", action="store_true", help="synthesize a design instead of checking one")
    # synth's checks are the types of its options: the same words from the CLI and from Python
    from nnac_ros.core import synth
    s.add_argument("--relative-degree", dest="syn_r", type=cliargs.checked(synth.check_r, int), default=None,
                   metavar="R", help="relative degree r of the plant (1..5)")
    s.add_argument("--c", dest="syn_c", type=cliargs.checked(synth.check_c), default=None, metavar="C",
                   help="gain c of the model b_hat = c u: the sign and rough size of db/du (12); nonzero")
    s.add_argument("--bandwidth", dest="syn_bw", type=cliargs.checked(synth.check_bandwidth), default=None,
                   metavar="W", help="bandwidth w_b [rad/s] of the linear loop, (s + w_b)^(k + r) (0.01..10)")
    s.add_argument("--order", dest="syn_k", type=int, default=None, metavar="K",    # its range depends on r
                   help="k = deg D_L (default r - 1, the least (17) allows; r - 1..r + 1)")
    s.add_argument("--filter-gain", dest="syn_gain", type=cliargs.checked(synth.check_gain), default=None,
                   metavar="G", help="DC gain G_ad(0) of the error filter (default 4)")
    s.add_argument("--plant", dest="syn_plant", default=None, metavar="NAME",
                   help="plant of the scenario written (default: the built-in plant of relative degree r)")
    s.add_argument("--out", dest="syn_out", default=None, metavar="FILE",
                   help="write the scenario here (default: print it on stdout)")
    p.set_defaults(func=cmd_design)


def cmd_design(args) -> int:
    if args.synthesize:
        return cmd_synthesize(args)
    given = [o for o, v in (("--relative-degree", args.syn_r), ("--c", args.syn_c), ("--bandwidth", args.syn_bw),
                            ("--order", args.syn_k), ("--filter-gain", args.syn_gain), ("--plant", args.syn_plant),
                            ("--out", args.syn_out)) if v is not None]
    if given:
        raise UsageError(f"{', '.join(given)}: only with --synthesize")
    from nnac_ros.core import Scenario
    from nnac_ros.core.design import check_design
    sc = Scenario.load(args.scenario or "robust", args.overrides)
    rep = check_design(sc.params()["controller_node"])
    if args.json:
        print(json.dumps({"scenario": sc.name, **rep.to_dict()}, indent=2))
    else:
        print(f"design of scenario {sc.name!r} (controller_node)" + (" with " + ", ".join(args.overrides)
                                                                     if args.overrides else "") + ":")
        print("\n".join(rep.lines()))
    return 1 if (args.strict and not rep.ok) else 0


def cmd_synthesize(args) -> int:
    """``nnac design --synthesize``: synthesize, write the scenario, check it as ``--strict`` does."""
    from pathlib import Path

    from nnac_ros.core import synth
    from nnac_ros.core.design import check_design, spr_certificate
    if args.scenario is not None:
        raise UsageError("--scenario/--params: not with --synthesize (it writes a scenario; check it afterwards "
                         "with nnac design --strict --scenario FILE)")
    missing = [o for o, v in (("--relative-degree", args.syn_r), ("--c", args.syn_c), ("--bandwidth", args.syn_bw))
               if v is None]
    if missing:
        raise UsageError(f"--synthesize needs {', '.join(missing)}")
    if args.syn_k is not None:     # the one option whose range depends on another (r)
        try:
            synth.check_order(args.syn_k, args.syn_r)
        except ValueError as exc:
            raise UsageError(f"--order {exc}") from None
    try:
        plant = args.syn_plant or synth.default_plant(args.syn_r)
    except ValueError as exc:
        raise UsageError(f"--plant: {exc}") from None
    gain = synth.GAD_DC_GAIN if args.syn_gain is None else args.syn_gain
    syn = synth.synthesize(args.syn_r, args.syn_c, args.syn_bw, args.syn_k, gain)
    text = synth.scenario_text(syn, plant, args.overrides)
    if args.syn_out is not None:
        try:
            Path(args.syn_out).write_text(text)
        except OSError as exc:
            raise UsageError(f"--out {args.syn_out}: {exc.strerror or exc}") from None
    rep = check_design(syn.controller_params())
    cert = spr_certificate(syn.controller_params())
    if args.json:
        print(json.dumps({"ok": rep.ok and cert.ok, "out": args.syn_out, "design": syn.controller_params(),
                          "choices": [{"name": c.name, "value": c.value, "reason": c.reason} for c in syn.choices],
                          "conditions": rep.to_dict()["conditions"] + [
                              {"name": cert.name, "ok": cert.ok, "value": cert.value}],
                          "scenario": None if args.syn_out else text}, indent=2))
    elif args.syn_out is None:
        print(text, end="")
    else:
        print("\n".join([c.line() for c in syn.choices] + rep.lines()[:-1] + [cert.line()]
                        + [f"scenario written: {args.syn_out} (nnac design --strict --scenario {args.syn_out})"]))
    return 0 if rep.ok and cert.ok else 1


def _register_reproduce(sub):
    from nnac_ros.report.reproduce import register
    register(sub)


def _register_soak(sub):
    from nnac_ros.studies.soak import register
    register(sub)


def _register_record(sub):
    p = sub.add_parser("record", help="run the recorder alone (the nodes run elsewhere on the graph)")
    p.add_argument("output", type=cliargs.new_bag_dir, help="bag directory to create")
    p.add_argument("--scenario", default="robust", help="scenario whose topics to expect (plant, relative degree)")
    p.add_argument("--timing", choices=("lockstep", "realtime"), default="realtime")
    p.set_defaults(func=cmd_record)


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


_EXTRA: list = [_register_record, _register_launch, _register_montecarlo, _register_sweep, _register_design,
                _register_reproduce, _register_soak]   # further subcommands register here (bag tools, ...)


def _register_bag_tools(sub):   # analyze, compare, bag, play
    from nnac_ros.cli.bag import register
    register(sub)


_EXTRA.append(_register_bag_tools)


def _stdout_gone() -> int:
    """The reader of stdout went away (a pipe into ``head``): point stdout at /dev/null so
    that the interpreter's last flush stays quiet, and exit as a process killed by SIGPIPE
    would (141)."""
    import os
    import signal
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError):
        pass
    return 128 + signal.SIGPIPE


def main(argv=None) -> int:
    ap = build_parser()
    args, extra = ap.parse_known_args(argv)
    if extra:                        # name the subcommand, as every other usage error does
        ap.subcommands().get(cliargs.command_name(args), ap).error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        with settings.overrides(progress=getattr(args, "progress", None)):
            return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:          # `nnac ... | head`: the reader left; end quietly
        return _stdout_gone()
    except UsageError as exc:        # bad input only: anything else is a bug and keeps its traceback
        return cliargs.report(args, exc)


if __name__ == "__main__":
    sys.exit(main())
