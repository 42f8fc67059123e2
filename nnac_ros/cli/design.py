"""``nnac design``: check a controller design against the paper's conditions
(:func:`nnac_ros.core.design.check_design`), or with ``--synthesize`` make one that
passes them (:mod:`nnac_ros.core.synth`) and write it as a scenario."""
from __future__ import annotations

import json

from nnac_ros.interface import UsageError
from nnac_ros.runtime import args as cliargs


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


def register(sub) -> None:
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
