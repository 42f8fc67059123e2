"""``nnac soak``: a long realtime run with recording; the resident memory of every
process is sampled, and the bag is checked to hold every step.

Pass criteria (the fault issue): each process's RSS stays within 10 % of its value
after the first minute (``--baseline``), and the bag holds every message its
publishers sent (per-step topics = the plant's step count).
"""
from __future__ import annotations

import json
import tempfile
import threading
import time
from pathlib import Path

from . import cliargs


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
    from .bag import bag_info, verify_bag
    from .core import Scenario
    from .launch import Launcher
    tmp = None
    if bag is None:
        tmp = tempfile.mkdtemp(prefix="nnac_soak_")
        bag = str(Path(tmp) / "soak")
    la = Launcher(Scenario.load(scenario), "realtime", duration, bag=bag, record=True)
    box = {}
    th = threading.Thread(target=lambda: box.setdefault("res", la.run()), daemon=True)
    t0 = time.monotonic()
    th.start()
    samples: dict[str, list] = {}
    while th.is_alive():
        time.sleep(sample_every)
        t = time.monotonic() - t0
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
        growth = 100.0 * (max(later) - base) / base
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


def cmd_soak(args) -> int:
    if args.baseline >= args.duration:
        raise ValueError(f"--baseline {args.baseline:g} must be < --duration {args.duration:g} "
                         f"(the memory growth is measured after the baseline)")
    from .core import Scenario
    Scenario.load(args.scenario)            # a bad scenario fails here, before any node starts
    from .progress import Progress
    with Progress(f"soak {args.scenario}", total=args.duration, unit="s") as bar:
        out = soak(args.duration, args.baseline, args.scenario, args.bag, progress=bar)
    print(json.dumps(out, indent=2))
    return 0 if out["ok"] else 1


def register(sub) -> None:
    p = sub.add_parser("soak", help="long realtime run with recording: memory and message-loss check")
    p.add_argument("--duration", type=cliargs.positive, default=600.0, help="run length [s] (default 600)")
    p.add_argument("--baseline", type=cliargs.non_negative, default=60.0,
                   help="RSS reference time [s], < --duration (default: after 1 min)")
    p.add_argument("--scenario", default="robust")
    p.add_argument("--bag", type=cliargs.new_bag_dir, default=None)
    p.set_defaults(func=cmd_soak)
