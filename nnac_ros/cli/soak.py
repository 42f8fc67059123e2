"""``nnac soak``: the command line of :func:`nnac_ros.studies.soak.soak`, and the one line
(``--json``: then the whole result) that a soak ends with."""
from __future__ import annotations

import json

from nnac_ros.interface import UsageError
from nnac_ros.runtime import args as cliargs
from nnac_ros.studies import soak


def summary_line(out: dict, duration: float, baseline: float) -> str:
    """The one line a soak ends with: verdict, memory growth, message loss, the bag."""
    parts = [f"soak {'ok' if out['ok'] else 'FAILED'}: {duration:g} s realtime"]
    if out["code"] != 0:
        parts.append(f"the run failed ({out['reason']})")
    procs = out["processes"]
    if procs:
        worst = max(procs, key=lambda n: procs[n]["growth_pct"])
        parts.append(f"RSS growth after {baseline:g} s at most {procs[worst]['growth_pct']:.2f} % "
                     f"({worst}; limit 10 %)")
    else:
        parts.append(f"no RSS sample after {baseline:g} s")
    b = out["bag"]
    if isinstance(b, dict):
        y = b["per_step_counts"].get("/y", 0)
        parts.append(f"bag {'whole' if b['whole'] else 'NOT whole'}, {y} /y messages for {b['steps']} steps"
                     + (" (y LOST)" if b["lost_y"] else ""))
        parts.append(f"bag {b['path']}")
    else:
        parts.append(f"bag {b}")
    return "; ".join(parts)


def rounded(o, digits: int = 6):
    """``o`` with every float to ``digits`` significant digits (no ``0.20249999999999999``)."""
    if isinstance(o, float):
        return float(f"{o:.{digits}g}")
    if isinstance(o, dict):
        return {k: rounded(v, digits) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [rounded(v, digits) for v in o]
    return o


def cmd_soak(args) -> int:
    baseline = soak.default_baseline(args.duration) if args.baseline is None else args.baseline
    if baseline >= args.duration:
        raise UsageError(f"--baseline {baseline:g} must be < --duration {args.duration:g} "
                         f"(the memory growth is measured after the baseline)")
    from nnac_ros.core import Scenario
    Scenario.load(args.scenario)            # a bad scenario fails here, before any node starts
    bag = args.bag or soak.default_bag(args.scenario)
    from nnac_ros.bag import check_output_dir
    check_output_dir(bag)                   # an unwritable output fails before any node starts
    from nnac_ros.runtime.progress import Progress
    with Progress(f"soak {args.scenario}", total=args.duration, unit="s") as bar:
        out = soak.soak(args.duration, baseline, args.scenario, bag, sample_every=min(5.0, args.duration / 10.0),
                        progress=bar)
    print(summary_line(out, args.duration, baseline))
    if args.json:
        print(json.dumps(rounded(out), indent=2))
    return 0 if out["ok"] else 1


def register(sub) -> None:
    p = sub.add_parser("soak", help="long realtime run with recording: memory and message-loss check")
    p.add_argument("--duration", type=cliargs.positive, default=600.0, metavar="S",
                   help="run length [s] (default 600)")
    p.add_argument("--baseline", type=cliargs.non_negative, default=None, metavar="S",
                   help="RSS reference time [s], < --duration (default 60, or half of a --duration under 120)")
    p.add_argument("--scenario", default="robust",
                   help="packaged scenario name or parameters YAML (default robust)")
    p.add_argument("--bag", type=cliargs.new_bag_dir, default=None, metavar="DIR",
                   help="bag directory (default: bags/soak-<scenario>-<time>, kept)")
    p.add_argument("--json", action="store_true", help="also print the whole result as JSON")
    cliargs.add_progress(p)
    p.set_defaults(func=cmd_soak)
