"""``nnac sweep``: the command line of :func:`nnac_ros.studies.sweep.sweep` (``--amplitudes``,
the envelope) and :func:`~nnac_ros.studies.sweep.sweep_params` (``--param`` / ``--values``,
a grid); the study options are ``nnac montecarlo``'s (:mod:`nnac_ros.cli.montecarlo`)."""
from __future__ import annotations

import argparse

from nnac_ros.cli.montecarlo import add_study_args, print_study, progress_printer, timing_from_args
from nnac_ros.interface import UsageError
from nnac_ros.runtime import args as cliargs
from nnac_ros.studies.runner import parse_amplitudes
from nnac_ros.studies.sweep import (
    format_param_sweep,
    format_sweep,
    plan,
    plot_envelopes,
    plot_param_sweep,
    sweep,
    sweep_params,
)


def cmd_sweep(args) -> int:
    params, values = args.params or [], args.values or []
    if args.amplitudes is not None and params:
        raise UsageError("--amplitudes and --param: give one of them (for a grid with the amplitude, "
                         "add --param reference_node.amplitude --values A,B,...)")
    if args.amplitudes is None and not params:
        raise UsageError("--param NODE.NAME --values V1,V2,... or --amplitudes A,B,...: expected one of them")
    if len(values) != len(params):
        raise UsageError(f"--values: expected one --values per --param, in order; got {len(params)} --param and "
                         f"{len(values)} --values")
    timing = timing_from_args(args)
    if args.amplitudes is not None:
        with progress_printer(f"sweep {args.scenario}") as bar:
            s = sweep(args.scenario, args.amplitudes, args.seeds, args.perturb, args.jobs, args.overrides,
                      args.duration, bar, timing, scheduler=args.scheduler)
        return print_study(s, args, plot_envelopes, format_sweep)
    axes = list(zip(params, values))
    # bad input: before the bar
    plan(args.scenario, axes, args.seeds, args.perturb, args.overrides, args.duration, timing)
    with progress_printer(f"sweep {args.scenario}") as bar:
        s = sweep_params(args.scenario, axes, args.seeds, args.perturb, args.jobs, args.overrides, args.duration,
                         bar, timing, scheduler=args.scheduler)
    return print_study(s, args, plot_param_sweep, format_param_sweep)


def register(sub) -> None:
    p = sub.add_parser("sweep", help="success rate and medians over the values of parameters (a grid) or of the "
                                     "reference step amplitude, x seeds (offline)",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Each cell is `nnac sim --set NODE.NAME=VALUE ...` with weight seeds 0..N-1.\n"
                       "Values: absolute (0.5, 20, tanh, [1, 30, 200]) or factors of the scenario's value:\n"
                       "  Fx  a number times F; a polynomial (N_ad, D_ad, T, ...) scaled in bandwidth,\n"
                       "      p(s) -> p(s/F) (roots times F, p(0) kept);\n"
                       "  Fg  a polynomial's gain: every coefficient times F.\n"
                       "Integers take values only.  NODE.A+B varies polynomials together, e.g.\n"
                       "controller_node.nad_num+nad_den --values 0.5x,2x is G_ad(s/F) of (14).\n"
                       "The loop's td, c, relative_degree: all.td.  Several --param: the grid.")
    p.add_argument("--scenario", default="robust")
    p.add_argument("--param", dest="params", action="append", default=None, metavar="NODE.NAME",
                   help="a parameter to sweep (repeatable: a grid), e.g. controller_node.gamma_w, all.td, "
                        "controller_node.nad_num+nad_den")
    p.add_argument("--values", dest="values", action="append", default=None, metavar="V1,V2,...",
                   help="its values, one --values per --param: absolute or factors Fx (bandwidth for a "
                        "polynomial), Fg (gain of a polynomial), e.g. 0.25x,0.5x,2x")
    p.add_argument("--amplitudes", type=cliargs.checked(parse_amplitudes, str), default=None,
                   metavar="A,B,...", help="comma-separated reference step amplitudes, e.g. 0.5,1,1.2 (the envelope)")
    p.add_argument("--seeds", type=cliargs.count, default=10, help="runs per cell (weight seeds 0..N-1)")
    add_study_args(p)
    p.add_argument("--plot", type=cliargs.image_file, default=None, metavar="PNG", help="draw the envelope / the sweep")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    cliargs.add_progress(p)
    p.set_defaults(func=cmd_sweep)
