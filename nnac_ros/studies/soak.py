"""``nnac soak``: a long realtime run with recording; the resident memory of every
process is sampled, and the bag is checked to hold every step.

Pass criteria: each process's RSS stays within 10 % of its value at the baseline (after
the first minute of the run, counted from the plant's first step, ``--baseline``; half the
run for runs shorter than 2 minutes), and the
bag holds every message its publishers sent (per-step topics = the plant's step count).
The command ends with one summary line (``--json``: the whole result as JSON after it);
the bag is kept (default ``bags/soak-<scenario>-<time>``).  The command line, with its
summary line, is :mod:`nnac_ros.cli.soak`.
"""
from __future__ import annotations

import threading
import time
from pathlib import Path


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
