"""``nnac analyze``, ``nnac compare``, ``nnac bag verify|recover|info`` and ``nnac play``.

The command line of the bag library and of the analysis that reads bags; it lives at the
application floor so that :mod:`nnac_ros.bag` imports nothing above it.  Registered
into the ``nnac`` CLI by :func:`register`.  Everything is imported lazily: only
``nnac play`` loads rclpy.  Exit status 2 for a bag that cannot be read.
"""
from __future__ import annotations

import json
import sys

from nnac_ros.bag import BagError
from nnac_ros.runtime import args as cliargs


def _err(cmd: str, exc: Exception) -> int:
    print(f"nnac {cmd}: error: {cliargs.error_line(exc)}", file=sys.stderr)
    return 2


def _table_keys(rows: dict) -> list[str]:
    from nnac_ros.analysis.runs import COUNTERS
    from nnac_ros.core.metrics import METRIC_LABELS
    keys = [k for k in METRIC_LABELS if any(k in m for m in rows.values())]
    return keys + [k for k in COUNTERS if k not in keys and any(k in m for m in rows.values())]


#: readable names of a realtime run's timing figures (nnac_ros.core.timing summaries)
TIMING_LABELS = {"steps": "steps", "fresh_pct": "fresh u [%]", "stale": "stale steps",
                 "longest_stale_run": "longest stale run", "safe": "safe-input steps"}
_SPREADS = {"sampling_error": "sampling error", "period": "period", "latency": "y->u latency"}


def timing_text(timing: dict) -> str:
    """One line of a run's timing with readable names: ``fresh u [%] 98.2, ..., y->u
    latency median/p99/max 0.41/2.3/7.1 ms`` (the age histogram left to ``--json``)."""
    def num(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)
    parts = [f"{label} {num(timing[k])}" for k, label in TIMING_LABELS.items() if k in timing]
    for key, label in _SPREADS.items():
        got = [timing.get(f"{key}_{q}_ms") for q in ("median", "p99", "max")]
        if any(v is not None for v in got):
            parts.append(f"{label} median/p99/max " + "/".join("-" if v is None else num(v) for v in got) + " ms")
    known = set(TIMING_LABELS) | {f"{k}_{q}_ms" for k in _SPREADS for q in ("median", "p99", "max")}
    parts += [f"{k} {num(v)}" for k, v in timing.items() if k not in known and k != "age_histogram"]
    return ", ".join(parts)


def _report(run, m: dict) -> dict:
    return dict(m, name=run.name, bag=str(run.path), timing=run.timing, steps=run.steps,
                warnings=list(run.warnings), missing_topics=list(run.missing))


def cmd_analyze(args) -> int:
    from nnac_ros.analysis.runs import load_run, run_diagnostics, run_metrics, run_timing
    from nnac_ros.core.metrics import format_table
    if args.replay:
        from nnac_ros.analysis.replay import replay
        try:
            res = replay(args.bag, args.params)
        except BagError as exc:
            return _err("analyze", exc)
        print(json.dumps({"identical": res.identical, "compared": res.compared,
                          "first_difference": res.first_difference, "largest_difference": res.largest_difference,
                          "environment_difference": res.environment_difference}) if args.json else res.message())
        return 0 if res.identical else 1
    try:
        run = load_run(args.bag)
    except BagError as exc:
        return _err("analyze", exc)
    m = run_metrics(run)
    timing = run_timing(run)
    if timing:
        m["timing"] = timing
    try:
        diags = run_diagnostics(run)
    except Exception as exc:  # noqa: BLE001  (mcap / mcap_ros2 raise assorted errors)
        return _err("analyze", BagError(f"{args.bag}: /diagnostics cannot be decoded: {exc}"))
    if diags:
        m["diagnostics"] = diags
    files = []
    if args.plots:
        from nnac_ros.analysis.plots import plot_run
        files = plot_run(run, args.plots)
    if args.json:
        print(json.dumps(dict(_report(run, m), plots=[str(f) for f in files]), indent=2))
        return 0
    print(f"{run.path}: {run.name}, {run.timing}, {run.steps} steps of {run.td * 1e3:g} ms"
          + (f", DIVERGED at t = {run.diverged_at:.3f} s" if run.diverged_at is not None else ""))
    print(format_table({run.name: m}, _table_keys({run.name: m})))
    if timing:
        print("timing: " + timing_text(timing))
    if diags:
        from nnac_ros.loop.diagnostics import format_worst
        print("diagnostics (worst level per node): " + format_worst(diags))
    for w in run.warnings:
        print(f"warning: {w}")
    if run.missing:
        print(f"note: topics not in the bag: {', '.join(run.missing)}")
    for f in files:
        print(f"plot written: {f}")
    return 0


def cmd_compare(args) -> int:
    from nnac_ros.analysis.runs import load_run, run_metrics
    from nnac_ros.core.metrics import format_table
    runs = []
    for b in args.bags:
        try:
            runs.append(load_run(b))
        except BagError as exc:
            return _err("compare", exc)
    labels, seen = [], {}
    for r in runs:                       # unique column names: name, name#2, ...
        seen[r.name] = seen.get(r.name, 0) + 1
        labels.append(r.name if seen[r.name] == 1 else f"{r.name}#{seen[r.name]}")
    if len(set(labels)) != len(labels):
        labels = [f"{i + 1}:{lab}" for i, lab in enumerate(labels)]
    rows = {lab: run_metrics(r) for lab, r in zip(labels, runs)}
    files = []
    if args.plots:
        from nnac_ros.analysis.plots import plot_compare
        files = plot_compare(runs, args.plots, labels)
    if args.json:
        print(json.dumps({"runs": [_report(r, rows[lab]) | {"label": lab} for lab, r in zip(labels, runs)],
                          "plots": [str(f) for f in files]}, indent=2))
        return 0
    for lab, r in zip(labels, runs):
        print(f"{lab}: {r.path} ({r.timing}, {r.steps} steps)")
        for w in r.warnings:
            print(f"  warning: {w}")
    print(format_table(rows, _table_keys(rows)))
    for f in files:
        print(f"plot written: {f}")
    return 0


def cmd_verify(args) -> int:
    from nnac_ros.bag import verify_bag
    try:
        rep = verify_bag(args.bag)
    except (BagError, OSError) as exc:
        return _err("bag verify", exc)
    print(rep)
    return 0 if rep.ok else 1


def cmd_recover(args) -> int:
    from nnac_ros.bag import recover_bag
    try:
        rep = recover_bag(args.bag, args.out)
    except (BagError, OSError) as exc:
        return _err("bag recover", exc)
    print(rep)
    if rep.lost:
        for topic, n in rep.lost.items():
            print(f"  {topic}: recovered {rep.recovered.get(topic, 0)}, lost {n}")
    return 0


def cmd_info(args) -> int:
    from nnac_ros.bag import bag_info, resolve_bag
    try:
        info = bag_info(args.bag)
        _, _, meta = resolve_bag(args.bag)
    except (BagError, OSError) as exc:
        return _err("bag info", exc)
    custom = (meta or {}).get("custom_data") or {}
    if args.params:
        from nnac_ros.interface import BAG_PARAMS
        if BAG_PARAMS not in custom:
            return _err("bag info", BagError(f"{args.bag}: no {BAG_PARAMS} in the bag's custom_data; "
                                                    f"it has: {', '.join(custom) or 'nothing'}"))
        print(str(custom[BAG_PARAMS]).rstrip("\n"))
        return 0
    dur = info.duration_ns * 1e-9
    print(f"bag:       {info.path}")
    print(f"files:     {', '.join(str(f) for f in info.files)}")
    print(f"messages:  {info.message_count}" + ("" if info.from_summary else " (scanned: no summary)"))
    print(f"start:     {info.start_ns * 1e-9:.9f} s")
    print(f"duration:  {dur:.6f} s")
    if custom:
        print("custom:")
        kw = max(len(str(k)) for k in custom)
        for k, v in custom.items():
            v = str(v)
            if "\n" in v.rstrip("\n"):         # the run's parameters (YAML): one line here
                v = f"({len(v.splitlines())} lines of YAML: nnac bag info {args.bag} --params)"
            print(f"  {str(k).ljust(kw)}  {v}")
    w = max([len(t) for t in info.topics] + [5])
    print("topics:")
    for topic, st in sorted(info.topics.items()):
        print(f"  {topic.ljust(w)}  {st.count:8d}  {st.type}")
    return 0


def cmd_play(args) -> int:
    from nnac_ros.ros.play import play_main
    return play_main(args)


def register(sub) -> None:
    """Add the analysis, bag and play subcommands to the ``nnac`` subparsers ``sub``."""
    p = sub.add_parser("analyze", help="metrics (and the paper's figures) of one recorded or simulated run")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--plots", type=cliargs.output_dir, default=None, metavar="DIR",
                   help="write the figure set as PNGs into DIR")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--replay", action="store_true",
                   help="re-run plant, controller and reference offline on what the nodes received and compare "
                        "bit for bit (exit 0 identical, 1 differs: the first differing topic and step)")
    p.add_argument("--params", default=None, metavar="FILE",
                   help="with --replay: the run's parameters file (default: the one stored in the bag)")
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("compare", help="metrics of several runs side by side, overlay figures")
    p.add_argument("bags", nargs="+", metavar="BAG")
    p.add_argument("--plots", type=cliargs.output_dir, default=None, metavar="DIR",
                   help="write the overlay figures as PNGs into DIR")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("bag", help="bag tools: verify, recover, info")
    bsub = p.add_subparsers(dest="bag_cmd", required=True)
    q = bsub.add_parser("verify", help="check that a bag is whole (exit 0 whole, 1 not whole, 2 unreadable)")
    q.add_argument("bag")
    q.set_defaults(func=cmd_verify)
    q = bsub.add_parser("recover", help="rebuild a whole bag from a damaged one")
    q.add_argument("bag")
    q.add_argument("out", nargs="?", type=cliargs.new_bag_dir, default=None,
                   help="new bag directory (default: BAG_recovered)")
    q.set_defaults(func=cmd_recover)
    q = bsub.add_parser("info", help="topics, types, counts and duration of a bag")
    q.add_argument("bag")
    q.add_argument("--params", action="store_true",
                   help="print only the run's parameters stored in the bag (custom_data nnac.params, YAML)")
    q.set_defaults(func=cmd_info)

    p = sub.add_parser("play", help="republish a bag into the ROS graph with its timing (and /clock)")
    from nnac_ros.ros.play import add_arguments
    add_arguments(p)
    p.set_defaults(func=cmd_play)
