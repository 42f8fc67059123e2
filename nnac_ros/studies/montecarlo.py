"""``nnac montecarlo``: robustness beyond one run.

N closed loops offline: run i uses initial-weight seed i and, with ``--perturb P``,
every plant coefficient scaled by an independent factor drawn uniformly from
``[1 - P, 1 + P]`` (``numpy.random.default_rng(10_000 + i)``).  With a timing model the
plant applies u as a realtime network would: ``--stale P`` (each step's fresh u missed
with probability P, ``default_rng(20_000 + i)``), ``--outage T:N:hold|zero``
(repeatable) or ``--timing-from BAG`` (the age pattern, ``u_age`` of ``/plant/record``, of a realtime
bag, the same for every run).  Runs go to a local process pool, or with
``--scheduler tcp://HOST:PORT`` to an existing Dask cluster (:mod:`nnac_ros.studies.runner`),
seeded per run, so results do not depend on the engine or on ``--jobs``.  Reported: the success rate
(no divergence), and the distributions of RMS(e) over the last 5 s and of TV(u).  The
command line is :mod:`nnac_ros.cli.montecarlo`.
"""
from __future__ import annotations

import numpy as np

from nnac_ros.core import Scenario
from nnac_ros.studies.runner import (
    Run,
    TimingSpec,
    check_perturb,
    check_scheduler,
    check_seeds,
    perturbation_overrides,
    run_many,
    run_one,
    scenario_ref,
    summarize,
)

__all__ = ["montecarlo", "format_summary", "plot_summary", "run_one", "perturbation_overrides"]


def montecarlo(scenario: str, seeds: int, perturb: float = 0.0, jobs: int | None = None,
               overrides=(), duration: float | None = None, progress=None,
               timing: TimingSpec | None = None, scheduler: str | None = None) -> dict:
    """Run the Monte Carlo study; returns the summary and the per-run rows.

    ``scheduler`` (``tcp://HOST:PORT``): run on that Dask cluster instead of a local pool
    of ``jobs`` processes; the rows are the same either way."""
    check_seeds(seeds)
    check_perturb(perturb)
    timing = timing or TimingSpec()
    sc = Scenario.load(scenario, list(overrides))
    runs = [Run(scenario_ref(sc), tuple(overrides), i, perturb, duration, timing) for i in range(seeds)]
    rows = run_many(runs, jobs, progress, scheduler)
    s = summarize(rows)
    return {"scenario": sc.name, "seeds": seeds, "perturb": perturb, "duration": duration,
            "rms_e_window": rms_window(duration if duration is not None else sc.params()["plant_node"]["duration"]),
            "timing": timing.label(), "timing_model": timing.to_dict(), "success_rate": s["success_rate"],
            "rms_e_last5": s["rms_e_last5"], "tv_u": s["tv_u"], "diverged_at": s["diverged_at"],
            "diverged_runs": s["diverged_runs"], "runs": rows}


def rms_window(duration: float) -> str:
    """The window of a run's ``rms_e_last5`` for a run of ``duration`` s (that does not
    diverge), in the words of :func:`~nnac_ros.core.metrics.last5_scope`."""
    from nnac_ros.core.metrics import LAST_WINDOW_S, last5_scope
    return last5_scope({"last5_window": [max(0.0, duration - LAST_WINDOW_S), duration]})


def format_summary(s: dict) -> str:
    lines = [f"{s['scenario']}: {s['seeds']} runs, perturbation +-{100 * s['perturb']:.0f} %, "
             f"timing {s.get('timing', 'none')}, success (no divergence) {100 * s['success_rate']:.1f} %"]
    rms = f"RMS(e) {s.get('rms_e_window', 'last 5 s')}"
    for key, label in (("rms_e_last5", rms), ("tv_u", "TV(u)"), ("diverged_at", "diverged at [s]")):
        d = s[key]
        if d.get("n"):
            lines.append(f"  {label:16s} n={d['n']:4d} median {d['median']:.4g}  p5 {d['p5']:.4g}  "
                         f"p95 {d['p95']:.4g}  max {d['max']:.4g}")
    return "\n".join(lines)


def plot_summary(summaries: list[dict], path) -> None:
    """Horizontal box plots of RMS(e) and TV(u) over the non-diverged runs of each study
    (one row per study): each value axis linear, or log where the runs span a decade or
    more (:func:`~nnac_ros.analysis.plots.readable_scale`), with its title and the window it covers."""
    from nnac_ros.analysis.plots import _plt, readable_scale
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.45 * len(summaries) + 2.2), sharey=True)
    labels = [f"{s['scenario']}, ±{100 * s['perturb']:.0f} % ({100 * s['success_rate']:.0f} % ok)" for s in summaries]
    windows = sorted({s.get("rms_e_window", "last 5 s") for s in summaries})
    window = windows[0] if len(windows) == 1 else "the last 5 s, or the whole run when shorter"
    for ax, key, title, xlabel in (
            (axes[0], "rms_e_last5", f"RMS(e), {window}", "RMS(e) of a run, e = yd - y"),
            (axes[1], "tv_u", "TV(u), the whole run", "TV(u) of a run, the sum of |u_k - u_(k-1)|")):
        data = [[r[key] for r in s["runs"] if not r["diverged"] and r[key] is not None] or [np.nan]
                for s in summaries]
        ax.boxplot(data, tick_labels=labels, vert=False)
        readable_scale(ax, np.concatenate([np.asarray(d, float) for d in data]), "x")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(xlabel)
        ax.grid(True, axis="x", which="both", alpha=0.3)
    axes[0].set_ylabel("study: scenario, plant perturbation\n(share of runs that did not diverge)", fontsize=9)
    axes[0].invert_yaxis()          # shared y: once, first study on top
    axes[0].tick_params(axis="y", labelsize=8)
    n = sorted({s["seeds"] for s in summaries})
    fig.suptitle(f"Monte Carlo, offline: the runs that did not diverge ({'/'.join(map(str, n))} runs per study; "
                 "box: quartiles and median, whiskers: 1.5 IQR)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _scheduler_type(s):
    """``--scheduler``'s argparse type: ``nnac montecarlo``, ``nnac sweep`` and
    ``python -m nnac_ros.report.sensitivity``."""
    import argparse
    try:
        return check_scheduler(s)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).replace("--scheduler ", "", 1)) from None
