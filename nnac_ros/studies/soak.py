"""``nnac soak``: a long realtime run with recording; the resident memory of every
process is sampled, and the bag is checked to hold every step.

Pass criteria: each process's RSS stays within 10 % of its value at the baseline (after
the first minute of the run, counted from the plant's first step, ``--baseline``; half the
run for runs shorter than 2 minutes), and the
bag holds every message its publishers sent (per-step topics = the plant's step count).
The command ends with one summary line (``--json``: the whole result as JSON after it);
the bag is kept (default ``bags/soak-<scenario>-<time>``).
"""
from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from nnac_ros.interface import UsageError
from nnac_ros.runtime import args as cliargs


def rss_kib(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def soak(duration: float = 600.0, baseline: float = 60.0, scenario: str = "robust", bag: str | None = None,
         sample_every: float = 5.0, progress=None) -> dict:
    from nnac_ros.bag import bag_info, verify_bag
    from nnac_ros.core import Scenario
    from nnac_ros.ros.launch import Launcher
    if bag is None:
        bag = default_bag(scenario)
    run_t = [0.0]           # the run's time: the plant's progress (realtime: simulated = wall), 0 before step 0
    la = Launcher(Scenario.load(scenario), "realtime", duration, bag=bag, record=True,
                  progress=lambda t, of: run_t.__setitem__(0, t))
    box = {}
    th = threading.Thread(target=lambda: box.setdefault("res", la.run()), daemon=True)
    th.start()
    samples: dict[str, list] = {}
    while th.is_alive():
        time.sleep(sample_every)
        t = run_t[0]        # the baseline counts from the start of the run, not of the processes
        for c in la.children:
            r = rss_kib(c.proc.pid) if c.proc.poll() is None else None
            if r is not None:
                samples.setdefault(c.name, []).append((t, r))
        if progress:
            progress(t)
    res = box["res"]
    out = {"code": res.code, "reason": res.reason, "summary": res.summary, "bag": bag, "processes": {}}
    ok = res.code == 0
    for name, ss in samples.items():
        base = next((r for t, r in ss if t >= baseline), None)
        later = [r for t, r in ss if t >= baseline]
        if base is None or not later:
            continue
        growth = round(100.0 * (max(later) - base) / base, 2)
        out["processes"][name] = {"rss_at_baseline_kib": base, "rss_max_after_kib": max(later),
                                  "rss_final_kib": later[-1], "growth_pct": growth}
        ok = ok and growth <= 10.0
    if res.code == 0:
        info = bag_info(bag)
        steps = int(res.summary.get("steps", 0))
        per_step = {t: info.topics[t].count for t in ("/y", "/u", "/plant/record") if t in info.topics}
        out["bag"] = {"path": bag, "messages": info.message_count, "per_step_counts": per_step, "steps": steps,
                      "whole": verify_bag(bag).ok}
        # realtime: the plant publishes y once per step; the controller answers every y it gets
        lost = per_step.get("/y", -1) != steps + 1 and per_step.get("/y", -1) != steps
        out["bag"]["lost_y"] = lost
        ok = ok and not lost and out["bag"]["whole"]
    out["ok"] = ok
    return out


def default_bag(scenario: str) -> str:
    """Where a soak records unless told: ``bags/soak-<scenario>-<time>`` (kept)."""
    return str(Path("bags") / f"soak-{Path(scenario).stem}-{time.strftime('%Y%m%d-%H%M%S')}")


def default_baseline(duration: float) -> float:
    """The RSS reference time: after the first minute, or half of a run shorter than 2 min."""
    return min(60.0, duration / 2.0)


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
    baseline = default_baseline(args.duration) if args.baseline is None else args.baseline
    if baseline >= args.duration:
        raise UsageError(f"--baseline {baseline:g} must be < --duration {args.duration:g} "
                         f"(the memory growth is measured after the baseline)")
    from nnac_ros.core import Scenario
    Scenario.load(args.scenario)            # a bad scenario fails here, before any node starts
    bag = args.bag or default_bag(args.scenario)
    from nnac_ros.bag import check_output_dir
    check_output_dir(bag)                   # an unwritable output fails before any node starts
    from nnac_ros.runtime.progress import Progress
    with Progress(f"soak {args.scenario}", total=args.duration, unit="s") as bar:
        out = soak(args.duration, baseline, args.scenario, bag, sample_every=min(5.0, args.duration / 10.0),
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
    from nnac_ros.runtime.args import add_progress
    add_progress(p)
    p.set_defaults(func=cmd_soak)
