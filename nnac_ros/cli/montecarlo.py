"""``nnac montecarlo``: the command line of :func:`nnac_ros.studies.montecarlo.montecarlo`,
and the options and the ending it shares with ``nnac sweep`` (:mod:`nnac_ros.cli.sweep`):
the plant perturbation, the timing model (``--stale``, ``--outage``, ``--timing-from``),
the workers or the Dask cluster, the progress bar, ``--plot`` and ``--json``."""
from __future__ import annotations

import json
import sys

from nnac_ros.interface import UsageError
from nnac_ros.runtime import args as cliargs
from nnac_ros.studies.montecarlo import _scheduler_type, format_summary, montecarlo, plot_summary
from nnac_ros.studies.runner import TimingSpec, synthetic_timing, timing_from_bag


def progress_printer(label: str = "runs"):
    """A :class:`nnac_ros.runtime.progress.Progress` for a study (a bar on a terminal, a few
    lines otherwise)."""
    from nnac_ros.runtime.progress import Progress
    return Progress(label, unit="run")


def print_study(s: dict, args, plot, text) -> int:
    """The end of ``nnac montecarlo`` and ``nnac sweep``: the figure (``--plot``), then the
    summary as JSON (``--json``) or as ``text(s)``; returns the exit status."""
    if args.plot:
        plot([s], args.plot)
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        print(text(s))
        if args.plot:
            print(f"plot written: {args.plot}", file=sys.stderr)
    return 0


def timing_from_args(args) -> TimingSpec:
    """The timing model of ``--stale`` / ``--outage`` / ``--timing-from``."""
    stale, outages, bag = getattr(args, "stale", 0.0), getattr(args, "outages", []), getattr(args, "timing_from", None)
    if bag is not None:
        if stale or outages:
            raise UsageError("--timing-from cannot be combined with --stale or --outage (a recorded pattern "
                             "or a synthetic one)")
        return timing_from_bag(bag)
    return synthetic_timing(stale, outages)


def cmd_montecarlo(args) -> int:
    timing = timing_from_args(args)
    with progress_printer(f"montecarlo {args.scenario}") as bar:
        s = montecarlo(args.scenario, args.seeds, args.perturb, args.jobs, args.overrides, args.duration,
                       bar, timing, args.scheduler)
    return print_study(s, args, plot_summary, format_summary)


def add_timing_args(p) -> None:
    p.add_argument("--stale", type=cliargs.fraction, default=0.0, metavar="P",
                   help="timing: miss each step's fresh u with probability P in [0, 1) (seeded per run)")
    p.add_argument("--outage", dest="outages", action="append", default=[], metavar="T:N:hold|zero",
                   help="timing: from t = T [s], N steps without a fresh u, holding the last u or applying 0 "
                        "(repeatable)")
    p.add_argument("--timing-from", dest="timing_from", default=None, metavar="BAG",
                   help="timing: the age pattern (u_age of /plant/record) of a realtime bag, "
                        "with its plant's u_timeout_periods and u_timeout_action")


def add_scheduler_arg(p) -> None:
    p.add_argument("--scheduler", type=_scheduler_type, default=None, metavar="tcp://HOST:PORT",
                   help="run on this existing Dask cluster instead of local processes (needs the [cluster] "
                        "extra; results are the same)")


def add_study_args(p) -> None:
    """The options ``nnac montecarlo`` and ``nnac sweep`` share, each with its check."""
    p.add_argument("--perturb", type=cliargs.fraction, default=0.0, metavar="P",
                   help="scale each plant coefficient by U[1-P, 1+P], P in [0, 1)")
    add_timing_args(p)
    p.add_argument("--jobs", type=cliargs.count, default=None, help="worker processes (default: all cores)")
    add_scheduler_arg(p)
    p.add_argument("--duration", type=cliargs.positive, default=None, metavar="S",
                   help="run length [s] (default: the scenario's)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="NODE.PARAM=VALUE")


def register(sub) -> None:
    p = sub.add_parser("montecarlo", help="many offline closed loops over seeds, plant perturbations and "
                                          "network timing")
    p.add_argument("--scenario", default="robust")
    p.add_argument("--seeds", type=cliargs.count, default=100, help="runs (weight seeds 0..N-1)")
    add_study_args(p)
    p.add_argument("--plot", type=cliargs.image_file, default=None, metavar="PNG")
    p.add_argument("--json", action="store_true")
    cliargs.add_progress(p)
    p.set_defaults(func=cmd_montecarlo)
