"""``nnac reproduce``: every experiment of Section 5 through the ROS node network
(lockstep), each recorded to a bag, each figure drawn, and a Markdown report that
states, for each claim of the paper, the measured numbers and whether it held.

Everything in the report is deterministic (lockstep runs, seeded Monte Carlo), so a
clean checkout regenerates it; wall-clock figures are kept out of it.

The flow: :func:`run_all` makes the runs (the network runs and their figures here, the
offline studies in :mod:`nnac_ros.report.offline`, the sensitivity and design studies in
:mod:`nnac_ros.report.sensitivity` and :mod:`nnac_ros.report.design`);
:func:`report_data` reduces them to ONE JSON-serialisable dict, the verdicts
(:mod:`nnac_ros.report.verdicts`) among it (``nnac reproduce --json`` prints it); and
:func:`write_report` fills the template ``nnac_ros/report/templates/report.md.j2`` with it.
The command line is :mod:`nnac_ros.cli.reproduce`.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from nnac_ros.core import Scenario, simulate
from nnac_ros.report import render
from nnac_ros.report import verdicts as V
from nnac_ros.report.offline import (
    SWEEP_SEEDS,
    SWEEPS,
    TIMING_FORMS,
    TIMING_MODELS,
    Steps,
    delta_carriers,
    offline_studies,
    plot_long,
)

RUNS = [  # name, scenario, overrides
    ("linear", "linear", []),
    ("adaptive", "adaptive", []),
    ("robust", "robust", []),
    ("linear-unmodelled", "linear-unmodelled", []),
    ("adaptive-unmodelled", "adaptive-unmodelled", []),
    ("robust-unmodelled", "robust-unmodelled", []),
    ("smc", "smc", []),
    ("smc-unmodelled", "smc-unmodelled", []),
    ("smc-alpha3", "smc", ["controller_node.smc_alpha=3.0"]),
    ("smc-alpha3-unmodelled", "smc-unmodelled", ["controller_node.smc_alpha=3.0"]),
    ("first-order-linear", "first-order-linear", []),
    ("first-order-adaptive", "first-order-adaptive", []),
    ("first-order-robust", "first-order-robust", []),
]
MC = [  # scenario, perturbation, overrides, label
    ("linear", 0.0, [], "linear"), ("adaptive", 0.0, [], "adaptive"), ("robust", 0.0, [], "robust"),
    ("smc", 0.0, [], "smc alpha = 1"), ("smc", 0.0, ["controller_node.smc_alpha=3.0"], "smc alpha = 3"),
    ("linear", 0.2, [], "linear"), ("adaptive", 0.2, [], "adaptive"), ("robust", 0.2, [], "robust"),
    ("smc", 0.2, [], "smc alpha = 1"), ("smc", 0.2, ["controller_node.smc_alpha=3.0"], "smc alpha = 3"),
    ("robust-unmodelled", 0.0, [], "robust-unmodelled"), ("robust-unmodelled", 0.2, [], "robust-unmodelled")]
SAMPLE_S = 4.0
#: the figures of the report: key, function of nnac_ros.analysis.plots, runs, where, their labels
FIGURES = [
    ("3", "run", ["linear"], "fig3_linear_", None),
    ("4", "compare", ["adaptive", "robust"], "fig4", ["uL + u_ad", "uL + u_ad + uR"]),
    ("5-7", "run", ["robust"], "fig5-7_robust_", None),
    ("8", "compare", ["adaptive-unmodelled", "robust-unmodelled"], "fig8", ["uL + u_ad", "uL + u_ad + uR"]),
    ("8", "run", ["robust-unmodelled"], "fig8_robust_unmodelled_", None),
    ("9", "compare", ["robust", "smc", "smc-alpha3"], "fig9",
     ["robust adaptive", "2-SMC alpha = 1", "2-SMC alpha = 3"]),
    ("10", "compare", ["robust-unmodelled", "smc-unmodelled", "smc-alpha3-unmodelled"], "fig10",
     ["robust adaptive", "2-SMC alpha = 1", "2-SMC alpha = 3"]),
    ("fo", "compare", ["first-order-linear", "first-order-adaptive", "first-order-robust"], "first_order",
     ["linear", "adaptive", "robust"]),
]


def progress_total() -> int:
    """Steps of the progress bar: the network runs, the Monte Carlo studies, the timing
    table's studies, the envelopes, the rest of the offline studies."""
    return len(RUNS) + len(MC) + len(TIMING_FORMS) * len(TIMING_MODELS) + len(SWEEPS) + 1


def _window_rms(run, t0, t1):
    m = (run.t >= t0) & (run.t < t1)
    return float(np.sqrt(np.mean(run.e[m] ** 2))) if m.any() else None


def network_runs(bags: Path, steps: Steps) -> dict:
    """Each run of RUNS through the node network in lockstep, recorded to ``bags/<name>``,
    analysed from the bag and compared with the simulator bit for bit."""
    import shutil

    from nnac_ros.analysis.runs import analyze, load_run
    from nnac_ros.ros.launch import Launcher
    results = {}
    for i, (name, scen, ov) in enumerate(RUNS, 1):
        steps.say(f"[{i}/{len(RUNS)}] {name}: node network, lockstep ...")
        bag = bags / name
        if bag.exists():
            shutil.rmtree(bag)
        res = Launcher(Scenario.load(scen, ov), "lockstep", None, bag=str(bag)).run()
        if res.code not in (0, 3):
            raise RuntimeError(f"{name}: the network run failed: {res.reason}")
        m = analyze(bag)
        run = load_run(bag)
        sim = simulate(Scenario.load(scen, ov))
        n = min(sim.steps, run.y.size)
        same = bool(n == sim.steps and np.array_equal(run.y[:n], sim.y[:n]) and np.array_equal(run.u[:n], sim.u[:n]))
        results[name] = {"metrics": m, "run": run, "equal_to_simulator": same, "code": res.code,
                         "rms_10_15": _window_rms(run, 10, 15), "rms_15_20": _window_rms(run, 15, 20)}
        steps.tick()
        steps.say(f"    {'diverged at t = %.3f s' % m['diverged_at'] if m['diverged'] else 'ok'}; "
                  f"network == simulator: {same}")
    return results


def draw_figures(runs: dict, figs: Path) -> dict:
    """The figures of FIGURES: key -> the files drawn."""
    from nnac_ros.analysis.plots import plot_compare, plot_run
    out: dict = {}
    for key, kind, names, where, labels in FIGURES:
        rs = [runs[n] for n in names]
        drawn = plot_run(rs[0], figs, where) if kind == "run" else plot_compare(rs, figs / where, labels)
        out[key] = out.get(key, []) + list(drawn)
    return out


def montecarlo_studies(seeds: int, jobs: int | None, steps: Steps) -> tuple[list, dict]:
    """The studies of MC; and the cache of their summaries for the studies that repeat
    them, keyed (scenario, perturbation, overrides, timing label, seeds)."""
    from nnac_ros.studies.montecarlo import montecarlo
    mc, cache = [], {}
    for scen, pert, ov, label in MC:
        steps.say(f"    {label}, perturbation ±{100 * pert:.0f} %")
        s = montecarlo(scen, seeds, pert, jobs, ov)
        steps.tick()
        cache[(scen, pert, tuple(ov), s["timing"], seeds)] = dict(s)
        s["scenario"] = label
        mc.append(s)
    return mc, cache


def run_all(out: Path, seeds: int = 100, jobs: int | None = None, bags: Path | None = None, progress=None) -> dict:
    """Every run, study and figure of the report (``progress``: a bar of
    :mod:`nnac_ros.runtime.progress`).  What :func:`report_data` reduces."""
    from nnac_ros.studies.montecarlo import plot_summary
    from nnac_ros.studies.sweep import plot_envelopes
    steps = Steps(progress)
    out.mkdir(parents=True, exist_ok=True)
    figs = out / "figures"
    bags = Path(bags) if bags is not None else Path("bags") / "reproduce"
    bags.mkdir(parents=True, exist_ok=True)
    results = network_runs(bags, steps)
    steps.say("figures ...")
    fig = draw_figures({k: v["run"] for k, v in results.items()}, figs)
    steps.say(f"Monte Carlo, {seeds} seeds per study ...")
    mc, cache = montecarlo_studies(seeds, jobs, steps)
    plot_summary(mc, figs / "montecarlo.png")
    from nnac_ros.core.design import check_design  # scipy: imported when used, not by `nnac --help`
    designs = {s: check_design(Scenario.load(s).params()["controller_node"]) for s in ("robust", "first-order-robust")}
    steps.say("offline studies ...")
    offline = offline_studies(seeds, jobs, sweep_seeds=min(SWEEP_SEEDS, seeds), cache=cache, steps=steps)
    plot_envelopes(offline["envelopes"], figs / "envelope.png")
    plot_long(offline["long"], figs / "long_run.png")
    from nnac_ros.report.sensitivity import run as sensitivity_study  # sweeps, network confirmations, figure
    steps.say("sensitivity study ...")
    sensitivity = sensitivity_study(out, min(SWEEP_SEEDS, seeds), jobs, bags=bags)
    from nnac_ros.report.design import study as design_study  # the paper's design against a synthesized one
    steps.say("design comparison ...")
    design_cmp = design_study(seeds, jobs, bags, cache=cache)
    return {"results": results, "figures": fig, "montecarlo": mc, "designs": designs, "offline": offline, "out": out,
            "bags": str(bags), "sensitivity": sensitivity, "design_comparison": design_cmp}


def robust_figures(run) -> dict:
    """Claims 3 and 4 from the network run of ``robust``: TV(u) over the first 5 s, max|uR|
    over the first 2 s and the last 5 s, what carries Delta over the last 5 s."""
    u_r = np.abs(run.diag["u_r"])
    return {"tv_first5": float(np.abs(np.diff(run.u[run.t < 5])).sum()),
            "ur_max_first2": float(u_r[run.t < 2].max()), "ur_max_last5": float(u_r[run.t >= run.t[-1] - 5].max()),
            "carriers": delta_carriers(run)}


def claims(data: dict) -> dict:
    """The verdict of each claim and the figures its sentences state, from the rest of
    the report's data."""
    off, runs = data["offline"], data["runs"]
    m = {k: v["metrics"] for k, v in runs.items()}
    rb = data["robust_run"]
    return {"1": {"verdict": V.claim1(m["linear"]), "scope": V.linear_scope(off)},
            "2": {"adaptive": V.claim2_adaptive(m["adaptive"]), **V.long_figures(off)},
            "3": {"verdicts": V.claim3(rb["carriers"])},
            "4": {"verdict": V.claim4(rb["tv_first5"], m["robust"]["tv_u_after5"])},
            "5": {"verdict": V.claim5(m["robust"])},
            "6": {"verdict": V.claim6(m["robust-unmodelled"]), "scope": V.unmodelled_scope(off)},
            "7": V.claim7_figures(off, runs),
            "envelope": V.envelope_figures(off),
            "timing": V.timing_figures(off, [lab for _, lab in TIMING_FORMS], [t for t, *_ in TIMING_MODELS])}


def report_data(raw: dict) -> dict:
    """:func:`run_all`'s results reduced to what the report states, as one JSON-serialisable
    dict: the network runs' metrics, the figures' paths relative to the report, the
    design checks' lines, the Monte Carlo summaries without their runs, the offline,
    sensitivity and design studies, and :func:`claims`."""
    out = Path(raw["out"]).resolve()
    res = raw["results"]
    data = {
        "bags": raw.get("bags", "bags/reproduce"),
        "runs": {k: {kk: v[kk] for kk in ("metrics", "equal_to_simulator", "code", "rms_10_15", "rms_15_20")}
                 for k, v in res.items()},
        "robust_run": robust_figures(res["robust"]["run"]),
        "unmodelled_carriers": delta_carriers(res["robust-unmodelled"]["run"]),
        "figures": {k: [str(Path(p).resolve().relative_to(out)) for p in ps] for k, ps in raw["figures"].items()},
        "designs": {k: {"ok": rep.ok, "lines": rep.lines(), "min_re_gbar": rep.min_re_gbar,
                        "w_min_re_gbar": rep.w_min_re_gbar} for k, rep in raw["designs"].items()},
        "montecarlo": [{k: v for k, v in s.items() if k != "runs"} for s in raw["montecarlo"]],
        "offline": raw["offline"], "sensitivity": raw.get("sensitivity"),
        "design_comparison": raw.get("design_comparison")}
    data = json.loads(json.dumps(data))       # what --json prints is what the template reads
    data["claims"] = json.loads(json.dumps(claims(data)))
    return data


def render_report(data: dict) -> str:
    """The report's Markdown from :func:`report_data`."""
    from nnac_ros.report.design import section as design_section
    from nnac_ros.report.sensitivity import section as sensitivity_section
    return render("report.md.j2", d=data, off=data["offline"], runs=data["runs"],
                  m={k: v["metrics"] for k, v in data["runs"].items()}, c=data["claims"],
                  sensitivity=sensitivity_section(data["sensitivity"]) if data.get("sensitivity") else None,
                  design=design_section(data["design_comparison"]) if data.get("design_comparison") else None)


def write_report(data: dict, out: Path) -> Path:
    """``out/REPORT.md`` and ``out/metrics.json`` from :func:`report_data`."""
    report = Path(out) / "REPORT.md"
    report.write_text(render_report(data))
    from nnac_ros.report.mujoco import reinsert  # the MuJoCo plant's section, from its own study's data (if run)
    reinsert(Path(out))
    (Path(out) / "metrics.json").write_text(json.dumps({"runs": {k: v["metrics"] for k, v in data["runs"].items()},
                                                        "montecarlo": data["montecarlo"]}, indent=2))
    return report


def write_samples(duration: float = SAMPLE_S) -> list[Path]:
    """Small sample bags for ``bags/samples`` (network, lockstep)."""
    import shutil

    from nnac_ros.ros.launch import Launcher
    outs = []
    for scen in ("robust", "smc", "linear", "robust-unmodelled"):
        bag = Path("bags") / "samples" / f"{scen}-lockstep-{duration:g}s"
        if bag.exists():
            shutil.rmtree(bag)
        Launcher(Scenario.load(scen), "lockstep", duration, bag=str(bag)).run()
        outs.append(bag)
    return outs
