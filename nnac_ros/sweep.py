"""``nnac sweep``: the robustness envelope of a controller over the reference step
amplitude.

For each amplitude A (``reference_node.amplitude = A``, the unit-less height of the
command step before the pre-filter) and each run i = 0 .. N-1 (weight seed i, plant
perturbation and timing seeded by i as in ``nnac montecarlo``), one offline closed
loop; reported per amplitude: the success rate (no divergence), the median RMS(e)
over the last 5 s and the median TV(u) over the runs that did not diverge.  Runs go
through the same runner as the Monte Carlo study (:mod:`nnac_ros.studies`): local
processes, or an existing Dask cluster with ``--scheduler tcp://HOST:PORT``.
"""
from __future__ import annotations

from .core import Scenario
from .studies import (Run, TimingSpec, check_perturb, check_seeds, parse_amplitudes, print_study, progress_printer,
                      run_many, scenario_ref, summarize)


def sweep(scenario: str, amplitudes, seeds: int = 10, perturb: float = 0.0, jobs: int | None = None,
          overrides=(), duration: float | None = None, progress=None, timing: TimingSpec | None = None,
          label: str | None = None, scheduler: str | None = None) -> dict:
    """Success rate and medians per amplitude; ``amplitudes`` a list of numbers or a
    comma-separated string; ``scheduler`` (``tcp://HOST:PORT``): on that Dask cluster."""
    amps = parse_amplitudes(amplitudes) if isinstance(amplitudes, str) else [float(a) for a in amplitudes]
    if not amps:
        raise ValueError("--amplitudes: expected at least one amplitude")
    check_seeds(seeds)
    check_perturb(perturb)
    timing = timing or TimingSpec()
    sc = Scenario.load(scenario, list(overrides))
    runs = [Run(scenario_ref(sc), tuple(overrides) + (f"reference_node.amplitude={a!r}",), i, perturb, duration,
                timing, tag=k)
            for k, a in enumerate(amps) for i in range(seeds)]
    rows = run_many(runs, jobs, progress, scheduler)
    out = []
    for k, a in enumerate(amps):
        rs = [r for r in rows if r["tag"] == k]
        s = summarize(rs)
        out.append({"amplitude": a, "success_rate": s["success_rate"],
                    "rms_e_last5_median": s["rms_e_last5"].get("median"),
                    "tv_u_median": s["tv_u"].get("median"),
                    "rms_e_last5": s["rms_e_last5"], "tv_u": s["tv_u"],
                    "diverged_at_median": s["diverged_at"].get("median"),
                    "diverged_runs": s["diverged_runs"], "runs": len(rs)})
    return {"scenario": sc.name, "label": label or sc.name, "overrides": list(overrides), "seeds": seeds,
            "perturb": perturb, "duration": duration, "timing": timing.label(), "amplitudes": out}


def format_sweep(s: dict) -> str:
    lines = [f"{s['label']}: {s['seeds']} runs per amplitude, perturbation +-{100 * s['perturb']:.0f} %, "
             f"timing {s['timing']}",
             f"  {'amplitude':>10s} {'success':>8s} {'RMS(e) last 5 s':>16s} {'TV(u)':>10s} {'diverged at':>12s}"]

    def f(v):
        return "-" if v is None else f"{v:.4g}"
    for a in s["amplitudes"]:
        lines.append(f"  {a['amplitude']:>10.4g} {100 * a['success_rate']:>7.0f}% {f(a['rms_e_last5_median']):>16s} "
                     f"{f(a['tv_u_median']):>10s} {f(a['diverged_at_median']):>12s}")
    return "\n".join(lines)


def plot_envelopes(sweeps: list[dict], path) -> None:
    """Success rate, median RMS(e) last 5 s and median TV(u) against the amplitude,
    one line per sweep (controller)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), sharex=True)
    for s in sweeps:
        a = [x["amplitude"] for x in s["amplitudes"]]
        axes[0].plot(a, [100 * x["success_rate"] for x in s["amplitudes"]], marker="o", label=s["label"])
        for ax, key in ((axes[1], "rms_e_last5_median"), (axes[2], "tv_u_median")):
            ax.plot(a, [x[key] if x[key] is not None else float("nan") for x in s["amplitudes"]], marker="o",
                    label=s["label"])
    axes[0].set_ylabel("success (no divergence) [%]")
    axes[0].set_ylim(-5, 105)
    axes[1].set_ylabel("median RMS(e) over the last 5 s")
    axes[2].set_ylabel("median TV(u)")
    for ax in axes[1:]:
        ax.set_yscale("log")
    for ax in axes:
        ax.set_xlabel("reference step amplitude")
        ax.grid(True, alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(4, max(1, len(labels))), fontsize=8)
    n = max((s["seeds"] for s in sweeps), default=0)
    fig.suptitle(f"Robustness envelope (offline; medians over the runs that did not diverge; up to {n} seeds "
                 "per point)", fontsize=10)
    rows = (len(labels) + 3) // 4
    fig.tight_layout(rect=(0, 0.06 * rows + 0.02, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cmd_sweep(args) -> int:
    from .montecarlo import timing_from_args
    amps = parse_amplitudes(args.amplitudes)
    check_seeds(args.seeds)
    check_perturb(args.perturb)
    timing = timing_from_args(args)
    with progress_printer(f"sweep {args.scenario}") as bar:
        s = sweep(args.scenario, amps, args.seeds, args.perturb, args.jobs, args.overrides, args.duration,
                  bar, timing, scheduler=args.scheduler)
    return print_study(s, args, plot_envelopes, format_sweep)


def register(sub) -> None:
    from .montecarlo import add_scheduler_arg, add_timing_args
    p = sub.add_parser("sweep", help="robustness envelope: success rate and medians over reference step "
                                     "amplitudes x seeds (offline)")
    p.add_argument("--scenario", default="robust")
    p.add_argument("--amplitudes", required=True, metavar="A,B,...",
                   help="comma-separated reference step amplitudes, e.g. 0.5,1,1.2")
    p.add_argument("--seeds", type=int, default=10, help="runs per amplitude (weight seeds 0..N-1)")
    p.add_argument("--perturb", type=float, default=0.0, help="scale each plant coefficient by U[1-P, 1+P]")
    add_timing_args(p)
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    add_scheduler_arg(p)
    p.add_argument("--duration", type=float, default=None)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="NODE.PARAM=VALUE")
    p.add_argument("--plot", default=None, metavar="PNG", help="draw the envelope")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_sweep)
