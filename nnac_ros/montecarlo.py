"""``nnac montecarlo``: robustness beyond one run.

N closed loops offline: run i uses initial-weight seed i and, with ``--perturb P``,
every plant coefficient scaled by an independent factor drawn uniformly from
``[1 - P, 1 + P]`` (``numpy.random.default_rng(10_000 + i)``).  Runs go to a process
pool on all cores.  Reported: the success rate (no divergence), and the distributions
of RMS(e) over the last 5 s and of TV(u).
"""
from __future__ import annotations

import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from .core import Scenario, simulate
from .core.plant import make_plant


def _overrides(scenario: Scenario, i: int, perturb: float) -> list[str]:
    ov = [f"controller_node.seed={i}"]
    if perturb > 0:
        pp = scenario.params()["plant_node"]
        k0 = np.asarray(pp["coefficients"] or make_plant(pp["plant"]).k, float)
        f = np.random.default_rng(10_000 + i).uniform(1.0 - perturb, 1.0 + perturb, k0.size)
        ov.append("plant_node.coefficients=[" + ", ".join(repr(float(v)) for v in k0 * f) + "]")
    return ov


def run_one(args) -> dict:
    path, base_overrides, i, perturb, duration = args
    base = Scenario.load(path, base_overrides)
    sc = Scenario.load(path, list(base_overrides) + _overrides(base, i, perturb))
    m = simulate(sc, duration).metrics
    return {"run": i, "diverged": m["diverged"], "diverged_at": m["diverged_at"],
            "rms_e_last5": m.get("rms_e_last5"), "tv_u": m.get("tv_u"), "max_abs_u": m.get("max_abs_u")}


def _dist(values) -> dict:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "median": float(np.median(v)), "p5": float(np.percentile(v, 5)),
            "p95": float(np.percentile(v, 95)), "max": float(v.max()), "mean": float(v.mean())}


def montecarlo(scenario: str, seeds: int, perturb: float = 0.0, jobs: int | None = None,
               overrides=(), duration: float | None = None, progress=None) -> dict:
    """Run the Monte Carlo study; returns the summary and the per-run rows."""
    if seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {seeds}")
    if not 0.0 <= perturb < 1.0:
        raise ValueError(f"--perturb must be in [0, 1), got {perturb}")
    sc = Scenario.load(scenario, list(overrides))
    path = str(sc.path)
    jobs = jobs or os.cpu_count() or 1
    work = [(path, list(overrides), i, perturb, duration) for i in range(seeds)]
    rows = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futs = [pool.submit(run_one, w) for w in work]
        for n, f in enumerate(as_completed(futs), 1):
            rows.append(f.result())
            if progress:
                progress(n, seeds)
    rows.sort(key=lambda r: r["run"])
    ok = [r for r in rows if not r["diverged"]]
    return {"scenario": sc.name, "seeds": seeds, "perturb": perturb, "success_rate": len(ok) / seeds,
            "rms_e_last5": _dist(r["rms_e_last5"] for r in ok), "tv_u": _dist(r["tv_u"] for r in ok),
            "diverged_at": _dist(r["diverged_at"] for r in rows if r["diverged"]), "runs": rows}


def format_summary(s: dict) -> str:
    lines = [f"{s['scenario']}: {s['seeds']} runs, perturbation +-{100 * s['perturb']:.0f} %, "
             f"success (no divergence) {100 * s['success_rate']:.1f} %"]
    for key, label in (("rms_e_last5", "RMS(e) last 5 s"), ("tv_u", "TV(u)"), ("diverged_at", "diverged at [s]")):
        d = s[key]
        if d.get("n"):
            lines.append(f"  {label:16s} n={d['n']:4d} median {d['median']:.4g}  p5 {d['p5']:.4g}  "
                         f"p95 {d['p95']:.4g}  max {d['max']:.4g}")
    return "\n".join(lines)


def plot_summary(summaries: list[dict], path) -> None:
    """Horizontal box plots of RMS(e) and TV(u) over the non-diverged runs of each study."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.45 * len(summaries) + 1.6), sharey=True)
    labels = [f"{s['scenario']}, ±{100 * s['perturb']:.0f} % ({100 * s['success_rate']:.0f} % ok)" for s in summaries]
    for ax, key, title in ((axes[0], "rms_e_last5", "RMS(e) over the last 5 s"), (axes[1], "tv_u", "TV(u)")):
        data = [[r[key] for r in s["runs"] if not r["diverged"] and r[key] is not None] or [np.nan]
                for s in summaries]
        ax.boxplot(data, tick_labels=labels, vert=False)
        ax.set_xscale("log")
        ax.set_title(title + " (runs that did not diverge)")
        ax.grid(True, axis="x", alpha=0.3)
    axes[0].invert_yaxis()          # shared y: once, first study on top
    axes[0].tick_params(axis="y", labelsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cmd_montecarlo(args) -> int:
    def progress(n, total):
        if n == total or n % max(1, total // 20) == 0:
            print(f"  {n}/{total} runs", file=sys.stderr, flush=True)

    s = montecarlo(args.scenario, args.seeds, args.perturb, args.jobs, args.overrides, args.duration, progress)
    if args.plot:
        plot_summary([s], args.plot)
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        print(format_summary(s))
    return 0


def register(sub) -> None:
    p = sub.add_parser("montecarlo", help="many offline closed loops over seeds and plant perturbations")
    p.add_argument("--scenario", default="robust")
    p.add_argument("--seeds", type=int, default=100)
    p.add_argument("--perturb", type=float, default=0.0, help="scale each plant coefficient by U[1-P, 1+P]")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--duration", type=float, default=None)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="NODE.PARAM=VALUE")
    p.add_argument("--plot", default=None, metavar="PNG")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_montecarlo)
