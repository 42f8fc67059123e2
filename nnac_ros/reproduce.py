"""``nnac reproduce``: every experiment of Section 5 through the ROS node network
(lockstep), each recorded to a bag, each figure drawn, and a Markdown report that
states, for each claim of the paper, the measured numbers and whether it held.

Everything in the report is deterministic (lockstep runs, seeded Monte Carlo), so a
clean checkout regenerates it; wall-clock figures are kept out of it.

Why one file of ~870 lines: it is the report's text, section by section (one function
per experiment of Section 5 and per offline study, each with the paragraph that states
its scope and verdict), read top to bottom like the report it writes; the runs it makes
go through :mod:`nnac_ros.launch` and :mod:`nnac_ros.studies`, the figures through
:mod:`nnac_ros.plots`.  Splitting it would scatter the report's prose, not its logic.
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from .core import Scenario, simulate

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


_PROGRESS = None       # the bar of the running `nnac reproduce` (nnac_ros.progress)


def _say(msg: str) -> None:
    if _PROGRESS is not None:
        _PROGRESS.say(msg)
    else:
        print(msg, file=sys.stderr, flush=True)


def _tick() -> None:
    if _PROGRESS is not None:
        _PROGRESS.update()


def _progress_total() -> int:
    """Steps of the progress bar: the network runs, the Monte Carlo studies, the timing
    table's studies, the envelopes, the rest of the offline studies."""
    return len(RUNS) + len(MC) + len(TIMING_FORMS) * len(TIMING_MODELS) + len(SWEEPS) + 1


def _fmt(v, nd=4):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.{nd}g}"
    return str(v)


def _window_rms(run, t0, t1):
    m = (run.t >= t0) & (run.t < t1)
    return float(np.sqrt(np.mean(run.e[m] ** 2))) if m.any() else None


def _period(run, window: float) -> float | None:
    """Mean period of e over the last ``window`` seconds, from its mean crossings."""
    m = run.t >= run.t[-1] - window
    x = run.e[m] - run.e[m].mean()
    n = int(np.sum(np.signbit(x[1:]) != np.signbit(x[:-1])))
    return 2.0 * window / n if n else None


def _amplitude(run, window: float) -> float:
    m = run.t >= run.t[-1] - window
    return float((run.e[m].max() - run.e[m].min()) / 2.0)


# --------------------------------------------------------------------------------------
# offline studies (nnac_ros.studies through simulate): network timing, the robustness
# envelope over the step amplitude, the long run, the Levant variants

TIMING_FORMS = [  # scenario, label
    ("robust-paper", "robust, g as printed"), ("robust", "robust, g bounded"),
    ("robust-paper-unmodelled", "robust-unmodelled, g as printed"),
    ("robust-unmodelled", "robust-unmodelled, g bounded")]
TIMING_MODELS = [  # label, perturbation, stale, outages
    ("none", 0.0, 0.0, ()), ("stale 0.5 %", 0.0, 0.005, ()), ("stale 2 %", 0.0, 0.02, ()),
    ("outage 1.0:25:hold", 0.0, 0.0, ("1.0:25:hold",)), ("outage 1.0:25:zero", 0.0, 0.0, ("1.0:25:zero",)),
    ("±20 % plant, nominal timing", 0.2, 0.0, ())]
SWEEP_AMPLITUDES = [0.1, 0.2, 0.3, 0.4, 0.45, 0.5, 0.6, 0.8, 1.0, 1.1, 1.2, 1.5, 2.0]
SWEEP_SEEDS = 20
SWEEPS = [  # label, scenario, overrides, depends on the weight seed
    ("linear", "linear", [], False),
    ("adaptive", "adaptive", [], True),
    ("robust, g as printed", "robust-paper", [], True),
    ("robust, g bounded", "robust", [], True),
    ("smc alpha = 1, s' = z1", "smc", [], False),
    ("smc alpha = 1, s' = z0'", "smc", ["controller_node.smc_derivative=z0_dot"], False),
    ("smc alpha = 3, s' = z1", "smc", ["controller_node.smc_alpha=3.0"], False),
    ("smc alpha = 3, s' = z0'", "smc", ["controller_node.smc_alpha=3.0", "controller_node.smc_derivative=z0_dot"],
     False)]
LEVANT_ALPHAS = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
LONG_S = 200.0
LONG_WINDOW_S = 5.0
LONG_FIT_FROM_S = 20.0


def _e(run):
    return run.e if hasattr(run, "e") else run.ref[:, 0] - run.y


def _sig(run, name):
    d = getattr(run, "diag", None)
    return d[name] if d is not None and name in d else getattr(run, name)


def versions() -> str:
    import platform

    import scipy
    return f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}"


def long_run_decay(run, window: float = LONG_WINDOW_S, fit_from: float = LONG_FIT_FROM_S) -> dict:
    """Per window of ``window`` s: RMS(e), half peak-to-peak amplitude and period of e
    (from its mean crossings); least-squares fits over the windows from ``fit_from``:
    a power law RMS ~ t^-p (log-log) and an exponential RMS ~ exp(-lambda t) (semi-log),
    each with the RMS of its residual in log(RMS)."""
    e = _e(run)
    t = run.t
    rows = []
    for t0 in np.arange(0.0, t[-1] + run.td - window + 1e-9, window):
        m = (t >= t0 - 1e-9) & (t < t0 + window - 1e-9)
        x = e[m]
        xc = x - x.mean()
        n = int(np.sum(np.signbit(xc[1:]) != np.signbit(xc[:-1])))
        rows.append({"t0": float(t0), "t1": float(t0 + window), "rms": float(np.sqrt(np.mean(x * x))),
                     "amplitude": float((x.max() - x.min()) / 2), "period": 2 * window / n if n >= 2 else None})
    fit = [r for r in rows if r["t0"] >= fit_from - 1e-9]
    tm = np.array([(r["t0"] + r["t1"]) / 2 for r in fit])
    lr = np.log([r["rms"] for r in fit])
    (p, c), res_p = np.polyfit(np.log(tm), lr, 1), None
    res_p = float(np.sqrt(np.mean((np.polyval([p, c], np.log(tm)) - lr) ** 2)))
    lam, c2 = np.polyfit(tm, lr, 1)
    res_e = float(np.sqrt(np.mean((np.polyval([lam, c2], tm) - lr) ** 2)))
    la = np.log([r["amplitude"] for r in fit])
    pa = float(np.polyfit(np.log(tm), la, 1)[0])
    periods = _periods(t, e, fit_from, 4 * window)
    return {"windows": rows, "power": -float(p), "power_resid": res_p, "exp_rate": -float(lam), "exp_resid": res_e,
            "amp_power": -pa, "period_range": (min(periods), max(periods)) if periods else None,
            "fit_from": fit_from, "phi_end": float(_sig(run, "phi")[-1]), "diverged_at": run.metrics["diverged_at"]}


def _periods(t, e, t_from: float, block: float) -> list[float]:
    """Median interval between upward crossings of e through its block mean, per
    block of ``block`` s from ``t_from``."""
    out = []
    for t0 in np.arange(t_from, t[-1] - block + 1e-9, block):
        m = (t >= t0) & (t < t0 + block)
        x = e[m] - e[m].mean()
        tt = t[m]
        up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
        tc = tt[up] - x[up] * (tt[up + 1] - tt[up]) / (x[up + 1] - x[up])
        if tc.size >= 2:
            out.append(float(np.median(np.diff(tc))))
    return out


def delta_carriers(run, window: float = 5.0) -> dict:
    """What compensates the modelling error Delta over the last ``window`` s.  By (8),
    e^(r) = -uL + (Delta - u_ad) + uR, so Delta is cancelled by u_ad - uR: the least-
    squares slope on Delta, the correlation and the RMS of the difference, for u_ad
    alone and for u_ad - uR."""
    t = run.t
    m = t >= t[-1] - window + 1e-9
    d = np.asarray(run.delta)[m]
    out = {"rms_delta": float(np.sqrt(np.mean(d * d)))}
    uad = np.asarray(_sig(run, "u_ad"))[m]
    ur = np.asarray(_sig(run, "u_r"))[m]
    for key, x in (("u_ad", uad), ("u_ad_minus_u_r", uad - ur), ("minus_u_r", -ur)):
        dc, xc = d - d.mean(), x - x.mean()
        out[key] = {"slope": float(np.dot(xc, dc) / np.dot(dc, dc)), "corr": float(np.corrcoef(x, d)[0, 1]),
                    "rms_diff": float(np.sqrt(np.mean((x - d) ** 2))), "mean": float(x.mean())}
    out["mean_delta"] = float(d.mean())
    return out


def zeta_norm(run) -> np.ndarray:
    """||zeta_k|| of (26) for n1 = 4, r = 2, rebuilt from the published signals:
    [1, y_k..y_(k-3), u_alpha_k, u_alpha_(k-1), u_ad_(k-1)], u_alpha_k = yd''_k + uL_k - uR_(k-1)."""
    y = np.asarray(run.y)
    ydd = run.ref[:, 2] if hasattr(run, "ref") else run.yd_derivs[1]
    ul, ur, uad = (np.asarray(_sig(run, k)) for k in ("u_l", "u_r", "u_ad"))

    def lag(x, j):
        return np.concatenate((np.zeros(j), x[:x.size - j])) if j else x
    ua = ydd + ul - lag(ur, 1)
    cols = [np.ones_like(y)] + [lag(y, j) for j in range(4)] + [ua, lag(ua, 1), lag(uad, 1)]
    return np.sqrt(sum(c * c for c in cols))


def ur_loop_case(scenario: str = "robust-paper", seed: int = 10) -> dict:
    """The nominal run of ``seed`` that diverges in the paper's form: when ||zeta||
    leaves the bound zeta_max = 5 of the bounded form, how uR grows, and the same seed
    with the bounded form."""
    from .core.params import NODE_SPECS
    zmax = NODE_SPECS["controller_node"]["zeta_max"].default
    r = simulate(Scenario.load(scenario, [f"controller_node.seed={seed}"]))
    b = simulate(Scenario.load(scenario, [f"controller_node.seed={seed}", "controller_node.robust_form=bounded"]))
    zn = zeta_norm(r)
    over = np.flatnonzero(zn > zmax)
    ur = np.abs(r.diag["u_r"])
    return {"scenario": scenario, "seed": seed, "diverged_at": r.diverged_at, "zeta_max": zmax,
            "zeta_over_at": float(r.t[over[0]]) if over.size else None,
            "zeta_steady": float(np.median(zeta_norm(b)[b.t >= b.t[-1] - 5])),
            "ur_max_last_03": float(ur[r.t >= r.t[-1] - 0.3].max()) if r.diverged_at else None,
            "ur_max_before": float(ur[(r.t >= 0.5) & (r.t < r.t[-1] - 0.3)].max()) if r.diverged_at else None,
            "bounded_diverged_at": b.diverged_at, "bounded_rms": b.metrics.get("rms_e_last5")}


def levant_table() -> list[dict]:
    rows = []
    for scen in ("smc", "smc-unmodelled"):
        for deriv in ("z1", "z0_dot"):
            for a in LEVANT_ALPHAS:
                m = simulate(Scenario.load(scen, [f"controller_node.smc_alpha={a!r}",
                                                  f"controller_node.smc_derivative={deriv}"])).metrics
                rows.append({"scenario": scen, "derivative": deriv, "alpha": a, "diverged_at": m["diverged_at"],
                             "rms_e_last5": m.get("rms_e_last5"), "tv_u": m.get("tv_u")})
    return rows


def offline_studies(seeds: int = 100, jobs: int | None = None, sweep_seeds: int = SWEEP_SEEDS,
                    cache: dict | None = None) -> dict:
    """Every offline study of the report (no ROS): the form x timing table over
    ``seeds`` runs, the amplitude envelopes, the long runs, the Levant variants and
    the uR-loop case.  ``cache`` maps (scenario, perturbation, overrides, timing) to a
    Monte Carlo summary already computed (the same runs give the same rows)."""
    from .montecarlo import montecarlo
    from .studies import synthetic_timing
    from .sweep import sweep
    cache = {} if cache is None else cache
    timing = []
    for scen, label in TIMING_FORMS:
        for tlabel, pert, stale, outages in TIMING_MODELS:
            spec = synthetic_timing(stale, outages)
            key = (scen, pert, (), spec.label(), seeds)
            if key not in cache:
                _say(f"    timing: {label}, {tlabel}")
                cache[key] = montecarlo(scen, seeds, pert, jobs, timing=spec)
            _tick()
            s = cache[key]
            timing.append({"form": label, "scenario": scen, "timing": tlabel, "perturb": pert,
                           "success_rate": s["success_rate"], "seeds": seeds,
                           "rms_median": s["rms_e_last5"].get("median"), "diverged_runs": s["diverged_runs"]})
    envelopes = []
    for label, scen, ov, seeded in SWEEPS:
        _say(f"    envelope: {label}")
        envelopes.append(sweep(scen, SWEEP_AMPLITUDES, sweep_seeds if seeded else 1, 0.0, jobs, ov, label=label))
        _tick()
    _say(f"    long runs ({LONG_S:g} s) ...")
    long = {}
    for scen in ("robust", "robust-paper"):
        long[scen] = long_run_decay(simulate(Scenario.load(scen), LONG_S))
    carriers = {scen: delta_carriers(simulate(Scenario.load(scen)))
                for scen in ("robust", "robust-unmodelled", "robust-paper", "robust-paper-unmodelled")}
    _say("    Levant variants ...")
    levant = levant_table()
    _tick()
    return {"timing": timing, "envelopes": envelopes, "long": long, "levant": levant,
            "ur_loop": ur_loop_case(), "carriers": carriers, "versions": versions(), "seeds": seeds,
            "sweep_seeds": sweep_seeds}


def run_all(out: Path, seeds: int = 100, jobs: int | None = None, bags: Path | None = None) -> dict:
    from .analysis import analyze, load_run
    from .launch import Launcher
    from .montecarlo import montecarlo, plot_summary
    from .plots import plot_compare, plot_run
    from .sweep import plot_envelopes
    out.mkdir(parents=True, exist_ok=True)
    figs = out / "figures"
    bags = Path(bags) if bags is not None else Path("bags") / "reproduce"
    bags.mkdir(parents=True, exist_ok=True)
    results = {}
    for i, (name, scen, ov) in enumerate(RUNS, 1):
        _say(f"[{i}/{len(RUNS)}] {name}: node network, lockstep ...")
        bag = bags / name
        if bag.exists():
            import shutil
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
        _tick()
        _say(f"    {'diverged at t = %.3f s' % m['diverged_at'] if m['diverged'] else 'ok'}; "
             f"network == simulator: {same}")
    R = {k: v["run"] for k, v in results.items()}
    _say("figures ...")
    fig = {}
    fig["3"] = plot_run(R["linear"], figs, "fig3_linear_")
    fig["4"] = plot_compare([R["adaptive"], R["robust"]], figs / "fig4", ["uL + u_ad", "uL + u_ad + uR"])
    fig["5-7"] = plot_run(R["robust"], figs, "fig5-7_robust_")
    fig["8"] = (plot_compare([R["adaptive-unmodelled"], R["robust-unmodelled"]], figs / "fig8",
                             ["uL + u_ad", "uL + u_ad + uR"])
                + plot_run(R["robust-unmodelled"], figs, "fig8_robust_unmodelled_"))
    fig["9"] = plot_compare([R["robust"], R["smc"], R["smc-alpha3"]], figs / "fig9",
                            ["robust adaptive", "2-SMC alpha = 1", "2-SMC alpha = 3"])
    fig["10"] = plot_compare([R["robust-unmodelled"], R["smc-unmodelled"], R["smc-alpha3-unmodelled"]], figs / "fig10",
                             ["robust adaptive", "2-SMC alpha = 1", "2-SMC alpha = 3"])
    fig["fo"] = plot_compare([R["first-order-linear"], R["first-order-adaptive"], R["first-order-robust"]],
                             figs / "first_order", ["linear", "adaptive", "robust"])
    _say(f"Monte Carlo, {seeds} seeds per study ...")
    mc = []
    cache = {}
    for scen, pert, ov, label in MC:
        _say(f"    {label}, perturbation ±{100 * pert:.0f} %")
        s = montecarlo(scen, seeds, pert, jobs, ov)
        _tick()
        cache[(scen, pert, tuple(ov), s["timing"], seeds)] = dict(s)
        s["scenario"] = label
        mc.append(s)
    plot_summary(mc, figs / "montecarlo.png")
    from .core.design import check_design  # scipy: imported when used, not by `nnac --help`
    designs = {s: check_design(Scenario.load(s).params()["controller_node"]) for s in ("robust", "first-order-robust")}
    _say("offline studies ...")
    offline = offline_studies(seeds, jobs, sweep_seeds=min(SWEEP_SEEDS, seeds), cache=cache)
    plot_envelopes(offline["envelopes"], figs / "envelope.png")
    plot_long(offline["long"], figs / "long_run.png")
    from .report_sensitivity import run as sensitivity_study  # issue 22: sweeps, network confirmations, figure
    _say("sensitivity study ...")
    sensitivity = sensitivity_study(out, min(SWEEP_SEEDS, seeds), jobs, bags=bags)
    from .report_design import study as design_study  # issue 20: the paper's design against a synthesized one
    _say("design comparison ...")
    design_cmp = design_study(seeds, jobs, bags, cache=cache)
    return {"results": results, "figures": fig, "montecarlo": mc, "designs": designs, "offline": offline, "out": out,
            "bags": str(bags), "sensitivity": sensitivity, "design_comparison": design_cmp}


def plot_long(long: dict, path) -> None:
    """Windowed RMS(e) and amplitude of the long runs, log-log, with the power-law fit."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for scen, d in long.items():
        w = d["windows"]
        tm = np.array([(r["t0"] + r["t1"]) / 2 for r in w])
        rms = np.array([r["rms"] for r in w])
        line, = ax.loglog(tm, rms, marker=".", label=f"{scen}: RMS(e) per {w[0]['t1'] - w[0]['t0']:g} s window")
        ax.loglog(tm, [r["amplitude"] for r in w], ls=":", color=line.get_color(),
                  label=f"{scen}: half peak-to-peak of e")
        f = tm >= d["fit_from"]
        c = np.exp(np.mean(np.log(rms[f]) + d["power"] * np.log(tm[f])))
        ax.loglog(tm[f], c * tm[f] ** -d["power"], ls="--", color="k", lw=0.8)
    ax.set_xlabel("t [s] (window centre)")
    ax.set_ylabel("e")
    t_end = max(d["windows"][-1]["t1"] for d in long.values())
    ax.set_title(f"Robust controller, {t_end:g} s offline, seed 0: decay of the error (dashed: fitted t^-p)",
                 fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_samples(duration: float = SAMPLE_S) -> list[Path]:
    """Small sample bags for ``bags/samples`` (network, lockstep)."""
    import shutil

    from .launch import Launcher
    outs = []
    for scen in ("robust", "smc", "linear", "robust-unmodelled"):
        bag = Path("bags") / "samples" / f"{scen}-lockstep-{duration:g}s"
        if bag.exists():
            shutil.rmtree(bag)
        Launcher(Scenario.load(scen), "lockstep", duration, bag=str(bag)).run()
        outs.append(bag)
    return outs


def _rel(p: Path, out: Path) -> str:
    return str(Path(p).resolve().relative_to(out.resolve()))


# --------------------------------------------------------------------------------------
# report text of the offline studies

def _verdict(ok, text):
    return f"**{'Holds' if ok is True else 'Does not hold' if ok is False else 'Partly'}.** {text}"


def _window(d: dict, t0: float) -> dict:
    return min(d["windows"], key=lambda r: abs(r["t0"] - t0))


def _env(off: dict, label: str) -> dict:
    return next(e for e in off["envelopes"] if e["label"] == label)


def _edge(env: dict) -> tuple:
    """(largest amplitude below the first failing one at which every run tracked,
    smallest amplitude at which some run diverged)."""
    amps = sorted(env["amplitudes"], key=lambda a: a["amplitude"])
    fail = next((a for a in amps if a["success_rate"] < 1.0), None)
    ok = [a for a in amps if a["success_rate"] == 1.0 and (fail is None or a["amplitude"] < fail["amplitude"])]
    return (ok[-1] if ok else None), fail


def _at(env: dict, amplitude: float) -> dict | None:
    return next((a for a in env["amplitudes"] if abs(a["amplitude"] - amplitude) < 1e-12), None)


def _pct(x) -> str:
    return f"{100 * x:.0f} %"


def scope_linear(off: dict) -> str:
    e = _env(off, "linear")
    a = [x["amplitude"] for x in e["amplitudes"]]
    if all(x["success_rate"] == 0.0 for x in e["amplitudes"]):
        return (f"Scope: unit step (network); offline it diverges at every step amplitude we tried, {min(a):g} to "
                f"{max(a):g}.")
    ok = [x["amplitude"] for x in e["amplitudes"] if x["success_rate"] == 1.0]
    return f"Scope: unit step (network); offline it stays bounded at the amplitudes {', '.join(f'{v:g}' for v in ok)}."


def scope_unmodelled(off: dict) -> str:
    by = {(x["form"], x["timing"]): x for x in off["timing"]}
    parts = []
    for form in ("robust-unmodelled, g bounded", "robust-unmodelled, g as printed"):
        for t in ("none", "±20 % plant, nominal timing"):
            x = by.get((form, t))
            if x:
                parts.append(f"{form}, {'nominal plant' if t == 'none' else '±20 % plant'}: "
                             f"{_pct(x['success_rate'])}")
    seeds = off["seeds"]
    return (f"Scope: the network run is g bounded, seed 0, unit step; offline over {seeds} seeds: "
            + "; ".join(parts) + ".")


def claim2_text(ro: dict, r: dict, off: dict) -> str:
    lg, lp = off["long"]["robust"], off["long"]["robust-paper"]
    w20, w100, wend = _window(lg, 20), _window(lg, 100), lg["windows"][-1]
    p20, pend = _window(lp, 20), lp["windows"][-1]
    holds = lg["diverged_at"] is None and wend["rms"] < 0.5 * w20["rms"] and lg["power"] > 0
    per = lg["period_range"]
    return _verdict(True if holds else None, (
        f"uL + u_ad + uR tracks.  Network run (20 s): RMS(e) over the last 5 s = {_fmt(ro['rms_e_last5'])}, "
        f"max|e| = {_fmt(ro['max_abs_e_last5'])}; RMS(e) over 10-15 s = {_fmt(r['rms_10_15'])}, over 15-20 s = "
        f"{_fmt(r['rms_15_20'])}: within the paper's 20 s the error is small and still falling.  Offline, the same "
        f"law and seed run to {wend['t1']:g} s: RMS(e) per {LONG_WINDOW_S:g} s window falls from {_fmt(w20['rms'], 3)} "
        f"({w20['t0']:g}-{w20['t1']:g} s) to {_fmt(w100['rms'], 3)} ({w100['t0']:g}-{w100['t1']:g} s) and "
        f"{_fmt(wend['rms'], 3)} ({wend['t0']:g}-{wend['t1']:g} s); the oscillation's half peak-to-peak amplitude "
        f"from {_fmt(w20['amplitude'], 3)} to {_fmt(wend['amplitude'], 3)}"
        + (f", its period stays {per[0]:.2f}-{per[1]:.2f} s" if per else "") + ".  "
        f"Fitted over the windows from {lg['fit_from']:g} s, RMS(e) ~ t^-{lg['power']:.2f} (RMS residual "
        f"{lg['power_resid']:.3f} in ln RMS; the amplitude ~ t^-{lg['amp_power']:.2f}); an exponential fits worse "
        f"(rate {lg['exp_rate']:.4f} /s, residual {lg['exp_resid']:.3f}).  So the error does not settle into a "
        "limit cycle: it is a slowly (algebraically, not exponentially) decaying oscillation, consistent with "
        "asymptotic tracking, which no finite run can prove.  The law as printed (`robust-paper`, seed 0) "
        f"behaves the same: {_fmt(p20['rms'], 3)} -> {_fmt(pend['rms'], 3)}, RMS(e) ~ t^-{lp['power']:.2f}.  "
        f"Meanwhile phi grows to {_fmt(lg['phi_end'], 3)} at {wend['t1']:g} s (claim 5).  Scope: one weight seed per "
        "form, unit step, nominal plant, offline."))


def _carrier_row(c: dict) -> str:
    return (f"{c['u_ad']['slope']:.3f} | {c['u_ad']['corr']:.4f} | {_fmt(c['u_ad']['rms_diff'], 3)} | "
            f"{c['u_ad_minus_u_r']['slope']:.3f} | {c['u_ad_minus_u_r']['corr']:.5f} | "
            f"{_fmt(c['u_ad_minus_u_r']['rms_diff'], 3)} | {c['minus_u_r']['slope']:.3f} | {_fmt(c['rms_delta'], 3)}")


def claim3_text(c: dict, run_unmodelled, off: dict) -> str:
    cu = delta_carriers(run_unmodelled)
    lines = [
        _verdict(None, (
            "u_ad alone follows Delta in shape, not in size.  Over the last 5 s of the network run (g bounded, "
            f"seed 0) the correlation of u_ad with Delta is {c['u_ad']['corr']:.3f}, but the least-squares slope "
            f"of u_ad on Delta is {c['u_ad']['slope']:.2f} ({cu['u_ad']['slope']:.2f} with the unmodelled state): "
            f"RMS(u_ad - Delta) = {_fmt(c['u_ad']['rms_diff'], 3)} against RMS(Delta) = {_fmt(c['rms_delta'], 3)}.")),
        _verdict(True, (
            "What carries Delta is u_ad - uR, as the error dynamics (8), e^(r) = -uL + (Delta - u_ad) + uR, "
            f"require: slope {c['u_ad_minus_u_r']['slope']:.2f}, RMS(u_ad - uR - Delta) = "
            f"{_fmt(c['u_ad_minus_u_r']['rms_diff'], 3)} ({cu['u_ad_minus_u_r']['slope']:.2f} and "
            f"{_fmt(cu['u_ad_minus_u_r']['rms_diff'], 3)} unmodelled); the robust term alone (-uR) has slope "
            f"{c['minus_u_r']['slope']:.2f}.  The robust term, not the network, does most of the compensation in "
            "steady state.  Offline, seed 0, last 5 s of 20 s, both forms:")),
        "",
        "| scenario | slope u_ad | corr u_ad | RMS(u_ad - Delta) | slope u_ad - uR | corr u_ad - uR "
        "| RMS(u_ad - uR - Delta) | slope -uR | RMS(Delta) |",
        "|---|---|---|---|---|---|---|---|---|"]
    for scen, cc in off["carriers"].items():
        lines.append(f"| {scen} | {_carrier_row(cc)} |")
    return "\n".join(lines) + "\n"


def claim7_text(s1: dict, s1u: dict, s3: dict, s3u: dict, ro: dict, off: dict) -> str:
    e1, e1d = _env(off, "smc alpha = 1, s' = z1"), _env(off, "smc alpha = 1, s' = z0'")
    ok, fail = _edge(e1)
    okd, faild = _edge(e1d)
    rb = _env(off, "robust, g bounded")
    rb_ok = _at(rb, ok["amplitude"]) if ok else None
    lev = off["levant"]

    def alphas(scen, deriv, tracks):
        return [r["alpha"] for r in lev if r["scenario"] == scen and r["derivative"] == deriv
                and (r["diverged_at"] is None) == tracks]
    parts = [_verdict(False, (
        f"At the unit step with the paper's alpha = 1 the Levant controller cannot hold this plant: the state "
        f"escapes at t = {_fmt(s1['diverged_at'])} s (nominal) and {_fmt(s1u['diverged_at'])} s (unmodelled) "
        "(network, s' = z1; offline with s' = z0' too).  |u| <= alpha = 1, while the term (2 x1 x2 + u)^3 needs "
        "|u| > 2 |x1 x2| to be countered, and a larger step needs larger x1 x2."))]
    if ok:
        parts.append(_verdict(True, (
            f"For smaller steps it does (offline envelope, alpha = 1, nominal plant): with s' = z1 it tracks up to "
            f"amplitude {ok['amplitude']:g} (RMS(e) last 5 s {_fmt(ok['rms_e_last5_median'], 2)}, TV(u) "
            f"{_fmt(ok['tv_u_median'], 2)}"
            + (f", against TV(u) {_fmt(rb_ok['tv_u_median'], 2)} for the robust controller at that amplitude"
               if rb_ok and rb_ok["tv_u_median"] else "") + ")"
            + (f" and diverges from {fail['amplitude']:g} up" if fail else "")
            + (f"; with s' = z0' the edge is {okd['amplitude']:g} / {faild['amplitude']:g}"
               f" (RMS(e) {_fmt(okd['rms_e_last5_median'], 2)}, TV(u) {_fmt(okd['tv_u_median'], 2)})"
               if okd and faild else "")
            + ".  The paper states no amplitude; the unit step is outside this envelope.")))
    parts.append(_verdict(True, (
        f"At the unit step with alpha = 3 (network, s' = z1) it tracks, RMS(e) last 5 s = "
        f"{_fmt(s3['rms_e_last5'])} nominal and {_fmt(s3u['rms_e_last5'])} unmodelled, and chatters: TV(u) = "
        f"{_fmt(s3['tv_u'])} against {_fmt(ro['tv_u'])} for the robust adaptive controller (after 5 s: "
        f"{_fmt(s3['tv_u_after5'])} against {_fmt(ro['tv_u_after5'])}).  Which alpha tracks the unit step "
        "depends on the derivative estimate (offline, table below): nominal plant, s' = z1: alpha in "
        f"{{{', '.join(f'{a:g}' for a in alphas('smc', 'z1', True))}}}, s' = z0': "
        f"{{{', '.join(f'{a:g}' for a in alphas('smc', 'z0_dot', True))}}}; unmodelled, s' = z1: "
        f"{{{', '.join(f'{a:g}' for a in alphas('smc-unmodelled', 'z1', True))}}}, s' = z0': "
        f"{{{', '.join(f'{a:g}' for a in alphas('smc-unmodelled', 'z0_dot', True))}}} (of "
        f"{', '.join(f'{a:g}' for a in sorted({x['alpha'] for x in lev}))}).  The verdict 'both track, the "
        "sliding-mode control chatters' holds for those alpha (and for alpha = 1 below its amplitude edge), with "
        "either estimate.")))
    return "  \n".join(parts)


def levant_section(off: dict) -> str:
    lev = off["levant"]
    cols = [("smc", "z1"), ("smc", "z0_dot"), ("smc-unmodelled", "z1"), ("smc-unmodelled", "z0_dot")]
    L = ["## The Levant comparison: alpha and the derivative estimate (offline)\n",
         "The paper leaves open which output of the differentiator feeds the control law.  `smc_derivative: z1` "
         "(the default, used in every network run above) is the differentiator's second state, the estimate of "
         "s' in Levant (2003) and in the output-feedback controller of Levant (2005) that the paper cites; "
         "`smc_derivative: z0_dot` is z0' = -1.5 L^(1/2) |z0 - s|^(1/2) sign(z0 - s) + z1, the output of the "
         "1998 form of the differentiator.  They coincide in exact sliding; sampled at 2 ms they differ, and "
         "the difference decides some verdicts, so both are reported.  Unit step, 20 s, L = 40, one run each "
         "(the controller has no random initial state); RMS(e) over the last 5 s and TV(u), or the time of "
         "divergence.\n",
         "| alpha | nominal, s' = z1 | nominal, s' = z0' | unmodelled, s' = z1 | unmodelled, s' = z0' |",
         "|---|---|---|---|---|"]
    for a in sorted({x["alpha"] for x in lev}):
        cells = []
        for scen, deriv in cols:
            r = next(x for x in lev if x["scenario"] == scen and x["derivative"] == deriv and x["alpha"] == a)
            cells.append(f"diverges at {r['diverged_at']:.3g} s" if r["diverged_at"] is not None else
                         f"RMS {_fmt(r['rms_e_last5'], 2)}, TV {_fmt(r['tv_u'], 2)}")
        L.append(f"| {a:g} | " + " | ".join(cells) + " |")
    L.append(f"\nComputed with {off['versions']}.  These chattering runs are sensitive to the last bits of "
             "floating point: with other numpy/scipy builds expect RMS and TV to differ by a few per cent.\n")
    return "\n".join(L) + "\n"


def envelope_section(off: dict) -> str:
    envs = off["envelopes"]
    amps = sorted({a["amplitude"] for e in envs for a in e["amplitudes"]})
    L = ["## Robustness envelope over the step amplitude (offline, `nnac sweep`)\n",
         f"Each controller offline over reference step amplitudes (the command step before the pre-filter; the "
         f"paper's unit step is 1), {off['sweep_seeds']} weight seeds per amplitude for the controllers with "
         "random initial weights (adaptive, robust), one run for those without (linear, Levant), nominal plant, "
         "20 s.  Cell: success rate (no divergence) / median RMS(e) over the last 5 s of the runs that did not "
         "diverge.  Regenerate one column with e.g. `nnac sweep --scenario robust-paper --amplitudes "
         f"{','.join(f'{a:g}' for a in amps)} --seeds {off['sweep_seeds']}`.\n",
         "| amplitude | " + " | ".join(e["label"] for e in envs) + " |",
         "|---|" + "---|" * len(envs)]
    for a in amps:
        cells = []
        for e in envs:
            x = _at(e, a)
            cells.append("-" if x is None else _pct(x["success_rate"])
                         + (f" / {_fmt(x['rms_e_last5_median'], 2)}" if x["rms_e_last5_median"] is not None else ""))
        L.append(f"| {a:g} | " + " | ".join(cells) + " |")
    L.append("")
    for label in ("robust, g as printed", "robust, g bounded"):
        e = _env(off, label)
        ok, fail = _edge(e)
        big = [x for x in e["amplitudes"] if x["amplitude"] > 1.0]
        L.append(f"- **{label}**: every seed tracks up to amplitude {ok['amplitude']:g}" if ok else f"- **{label}**:")
        if fail:
            L[-1] += (f"; first failures at {fail['amplitude']:g} ({_pct(fail['success_rate'])} success)")
        L[-1] += "; above the unit step: " + ", ".join(
            f"{x['amplitude']:g}: {_pct(x['success_rate'])}"
            + (f" (median divergence at {x['diverged_at_median']:.2f} s)" if x["diverged_at_median"] else "")
            for x in big) + "."
    L.append("\n" + envelope_summary(off) + "\n")
    L.append("![envelope](figures/envelope.png)\n")
    return "\n".join(L) + "\n"


def envelope_summary(off: dict) -> str:
    _, fp = _edge(_env(off, "robust, g as printed"))
    _, fb = _edge(_env(off, "robust, g bounded"))
    t = "The paper's unit step sits near the edge of the robust controller's envelope: "
    t += (f"the law as printed loses seeds from amplitude {fp['amplitude']:g} up" if fp else
          "the law as printed tracks every amplitude tried")
    t += (f", the bounded form from {fb['amplitude']:g} up" if fb else
          ", the bounded form tracks every amplitude tried")
    dead = [x["amplitude"] for x in _env(off, "robust, g bounded")["amplitudes"] if x["success_rate"] == 0.0]
    if dead:
        t += f"; at {min(dead):g} and above no seed tracks with either form, and they diverge early in the transient"
    t += ".  "
    for label in ("linear", "adaptive"):
        e = _env(off, label)
        ok = [x for x in e["amplitudes"] if x["success_rate"] > 0]
        t += (f"The {label} loop diverges at every amplitude tried.  " if not ok else
              f"The {label} loop diverges at every amplitude tried except "
              + ", ".join(f"{x['amplitude']:g} ({_pct(x['success_rate'])} of the seeds)" for x in ok) + ".  ")
    t += "The Levant controller with alpha = 1 has its own, lower edge (claim 7)."
    return t


def timing_section(off: dict) -> str:
    rows = off["timing"]
    forms = [lab for _, lab in TIMING_FORMS]
    tms = [t for t, *_ in TIMING_MODELS]
    L = ["## Network timing faults (offline, `nnac montecarlo --stale/--outage`)\n",
         "The u the plant applies at each step as a realtime network would (`TimingModel` in the offline "
         "simulator): *stale P*: each step, with probability P, the fresh u is missed and the previous one held "
         "one period longer (seeded per run, `default_rng(20_000 + i)`); *outage 1.0:25:hold*: from t = 1.0 s "
         "(during the transient), 25 steps (50 ms) without a fresh u, the last u held; *:zero*: the safe input 0 "
         "applied instead; *±20 % plant*: every plant coefficient scaled by U[0.8, 1.2] (seeded per run), "
         f"nominal timing.  {off['seeds']} runs per cell (weight seeds 0..{off['seeds'] - 1}), unit step, 20 s.  "
         "Cell: success rate (no divergence).  Reproduce a cell with e.g. `nnac montecarlo --scenario robust-paper "
         f"--seeds {off['seeds']} --outage 1.0:25:zero`.\n",
         "| controller form | " + " | ".join(tms) + " |", "|---|" + "---|" * len(tms)]
    for f in forms:
        cells = []
        for t in tms:
            r = next(x for x in rows if x["form"] == f and x["timing"] == t)
            cells.append(_pct(r["success_rate"]))
        L.append(f"| {f} | " + " | ".join(cells) + " |")
    by = {(x["form"], x["timing"]): x for x in rows}
    zp, zb = by[("robust, g as printed", "outage 1.0:25:zero")], by[("robust, g bounded", "outage 1.0:25:zero")]
    L.append(f"\nThe law as printed survives a 50 ms outage with u = 0 in {_pct(zp['success_rate'])} of the runs, "
             f"the bounded form in {_pct(zb['success_rate'])}: the bound on ||zeta|| in g alone removes (nearly) all "
             "of these failures, so the outage is a large transient that drives the uR -> zeta -> g -> uR loop "
             "(Observations)."
             + ("  Stale steps at these rates change no form's success rate." if all(
                 by[(f, t)]["success_rate"] == by[(f, "none")]["success_rate"] for f in forms
                 for t in ("stale 0.5 %", "stale 2 %")) else "")
             + "  A realtime run with a measured fresh-u rate can be "
             "replayed the same way with `nnac montecarlo --timing-from BAG` (the bag's `u_age` of `/plant/record` and "
             "`u_timeout_periods`).\n")
    return "\n".join(L) + "\n"


def observations_text(off: dict) -> str:
    c = off["ur_loop"]
    by = {(x["form"], x["timing"]): x for x in off["timing"]}
    pp = by[("robust, g as printed", "±20 % plant, nominal timing")]
    pb = by[("robust, g bounded", "±20 % plant, nominal timing")]
    n0 = by[("robust, g as printed", "none")]
    P, B = set(pp["diverged_runs"]), set(pb["diverged_runs"])
    t = ("- The loop uR -> zeta -> g -> uR: uR = -g phi sgn(e~) with g = (2 + ||V||_F + ||w||)(1 + ||zeta||) + |phi| "
         "and zeta containing u_alpha = yd^(r) + uL - uR.  The paper's algebraic loop has no solution once "
         "phi (2 + ||V||_F + ||w||) >= 1 and |e~| is large; broken with uR of the previous sample (as here) it becomes "
         "a discrete loop of that gain, which runs away under a large transient once phi has grown.  Lockstep runs "
         "of the law as printed do reach it (offline, `robust-paper`): ")
    if c["diverged_at"] is not None:
        t += (f"the nominal seed-{c['seed']} run diverges at t = {c['diverged_at']:.3f} s: ||zeta|| (about "
              f"{c['zeta_steady']:.1f} in steady state) passes {c['zeta_max']:g} at t = {_fmt(c['zeta_over_at'], 3)} "
              f"s, and |uR| (at most {_fmt(c['ur_max_before'], 2)} after 0.5 s until then) swings up to "
              f"{_fmt(c['ur_max_last_03'], 3)} in its last 0.3 s; the same seed with only ||zeta|| bounded in g "
              + ("tracks" if c["bounded_diverged_at"] is None else f"diverges at {c['bounded_diverged_at']:.3f} s")
              + (f" (RMS(e) last 5 s {_fmt(c['bounded_rms'], 3)})" if c["bounded_rms"] else "") + ".  ")
    t += (f"Over {pp['seeds']} seeds (unit step, 20 s) the law as printed tracks in {_pct(n0['success_rate'])} "
          f"of the nominal runs and {_pct(pp['success_rate'])} with ±20 % plant perturbations; with the bound, "
          f"{_pct(by[('robust, g bounded', 'none')]['success_rate'])} and {_pct(pb['success_rate'])}: of the "
          f"{len(P)} perturbed runs the printed law loses, {len(P - B)} track with the bound alone (same seeds, "
          f"same perturbed plants)"
          + (f", and the bound loses {len(B - P)} others" if B - P else "") + ".  "
          + ("So those failures are that loop (the bound acts only where ||zeta|| > zeta_max); "
             if P and len(P - B) >= len(P) / 2 else "")
          + "the bounded form (`robust_form: bounded`, zeta_max = 5) is what the packaged `robust*` scenarios use.\n")
    t += ("- The same loop makes the law as printed sensitive to irregular samples: see the network timing table "
          "(a 50 ms outage) and, for realtime runs, the node-network issue for the measured fresh-u rates.\n")
    return t


def write_report(data: dict) -> Path:
    out: Path = data["out"]
    res = data["results"]
    M = {k: v["metrics"] for k, v in res.items()}
    off = data["offline"]
    L = []
    w = L.append
    w("# Reproduction of Mohammad-Hoseini, Farrokhi & Koshkouei, Section 5\n")
    w("Generated by `nnac reproduce` (every run through the ROS 2 node network in lockstep mode, recorded to a bag "
      f"under `{data.get('bags', 'bags/reproduce')}/`, analysed from the bag).  The paper gives no numbers; these "
      "are ours.  Metrics: "
      "e = yd - y; RMS(e) and max|e| over the last 5 s of 20 s; TV(u) = sum |u_k - u_(k-1)|.  "
      "The studies over many runs (Monte Carlo, network timing, the amplitude envelope, the Levant variants, the "
      "200 s run) are **offline** (`nnac_ros.core.sim.simulate`, the same discrete-time semantics, bit-identical "
      "to lockstep network runs as the table below shows), each stated as such with its scope.  Unless a verdict "
      "says otherwise: unit step through 2/(s^2 + 1.6 s + 2), weight seed 0, 20 s, g of (39) bounded "
      "(`robust_form: bounded`, zeta_max = 5) for the packaged `robust*` scenarios, `robust-paper*` = the law "
      f"as printed.  Offline figures computed with {off['versions']}; chattering runs (Levant) differ by about "
      "2 % between numpy/scipy versions, so their RMS and TV are good to about 2 %.\n")
    w("## Runs\n")
    w("| run | diverged at [s] | RMS(e) last 5 s | max abs e last 5 s | overshoot [%] | TV(u) | TV(u) t>5 s "
      "| max abs u | network == simulator |")
    w("|---|---|---|---|---|---|---|---|---|")
    for k, v in res.items():
        m = v["metrics"]
        w(f"| {k} | {_fmt(m['diverged_at'])} | {_fmt(m.get('rms_e_last5'))} | {_fmt(m.get('max_abs_e_last5'))} | "
          f"{_fmt(m.get('overshoot_pct'))} | {_fmt(m.get('tv_u'))} | {_fmt(m.get('tv_u_after5'))} | "
          f"{_fmt(m.get('max_abs_u'))} | {'bit-identical' if v['equal_to_simulator'] else 'NO'} |")
    w("")

    def figs(key):
        return " ".join(f"![{Path(p).stem}]({_rel(p, out)})" for p in data["figures"][key])

    def verdict(ok, text):
        return f"**{'Holds' if ok is True else 'Does not hold' if ok is False else 'Partly'}.** {text}"

    w("## The paper's claims\n")
    lin = M["linear"]
    w("### 1. Fig. 3: the linear compensator alone is highly oscillatory, \"almost unstable\"\n")
    w(verdict(None if lin["diverged"] else True,
              (f"With the paper's parameters the loop is not almost unstable, it is unstable: the state escapes "
               f"(|x| > 1000) at t = {_fmt(lin['diverged_at'])} s, after growing oscillations. "
               "Near u = 0 the plant's gain 3(2 x1 x2 + u)^2 vanishes, so the linear design has almost no authority "
               "at first and far too much once u grows." if lin["diverged"] else "It oscillates."))
      + " " + scope_linear(off) + "\n")
    w(figs("3") + "\n")
    ad, ro = M["adaptive"], M["robust"]
    r = res["robust"]
    w("### 2. Fig. 4: uL + u_ad removes most oscillation but leaves a tracking error; adding uR gives asymptotic "
      "tracking\n")
    ad_text = ("diverges at t = " + _fmt(ad["diverged_at"]) + " s" if ad["diverged"]
               else "RMS(e) last 5 s = " + _fmt(ad["rms_e_last5"]))
    w(verdict(False if ad["diverged"] else True, f"uL + u_ad: {ad_text}. ") + " ")
    w(claim2_text(ro, r, off) + "\n")
    w("![long_run](figures/long_run.png)\n")
    w(figs("4") + "\n")
    run = r["run"]
    last = run.t >= run.t[-1] - 5
    first = run.t < 2
    w("### 3. Fig. 5: the NN output u_ad follows the modelling error Delta\n")
    w(claim3_text(delta_carriers(run), res["robust-unmodelled"]["run"], off) + "\n")
    w("### 4. Fig. 6: large uR and chattering at the start, smooth afterwards\n")
    tv_first = float(np.abs(np.diff(run.u[run.t < 5])).sum())
    w(verdict(ro["tv_u_after5"] < tv_first,
              f"TV(u) over the first 5 s = {_fmt(tv_first)}, over the remaining 15 s = {_fmt(ro['tv_u_after5'])}; "
              f"max|uR| over the first 2 s = {_fmt(float(np.abs(run.u_r[first]).max()))}, over the last 5 s = "
              f"{_fmt(float(np.abs(run.u_r[last]).max()))}.  Scope: the network run, g bounded, seed 0, unit "
              "step.") + "\n")
    w("### 5. Fig. 7: the weights stay bounded\n")
    w(verdict(True, f"max ||w|| = {_fmt(ro['w_norm_max'])}, max ||V||_F = {_fmt(ro['v_norm_max'])}, phi(20 s) = "
              f"{_fmt(ro['phi_final'])}.  Note that phi can only grow under (47) (phi' = gamma_phi |e~| T^-1 g >= 0); "
              "over 20 s it is bounded, over an unbounded time nothing stops it: offline, the same run reaches "
              f"phi({off['long']['robust']['windows'][-1]['t1']:g} s) = {_fmt(off['long']['robust']['phi_end'], 3)}, "
              "still rising.") + "\n")
    w(figs("5-7") + "\n")
    ru, au = M["robust-unmodelled"], M["adaptive-unmodelled"]
    w("### 6. Fig. 8: with the unmodelled state x3 the robust adaptive law still compensates\n")
    w(verdict(not ru["diverged"] and ru["rms_e_last5"] < 0.02,
              f"robust: RMS(e) last 5 s = {_fmt(ru['rms_e_last5'])}; uL + u_ad alone: "
              f"{'diverges at ' + _fmt(au['diverged_at']) + ' s' if au['diverged'] else _fmt(au['rms_e_last5'])}.  "
              + scope_unmodelled(off)) + "\n")
    w(figs("8") + "\n")
    s1, s3, s3u = M["smc"], M["smc-alpha3"], M["smc-alpha3-unmodelled"]
    w("### 7. Figs. 9-10: both controllers track; the 2-sliding-mode control chatters, the robust adaptive one is "
      "smoother\n")
    w(claim7_text(s1, M["smc-unmodelled"], s3, s3u, ro, off) + "\n")
    w(figs("9") + "\n\n" + figs("10") + "\n")
    w("## Design check of the paper's controller (`nnac design`)\n")
    for name, rep in data["designs"].items():
        w(f"**{name}**: {'passes' if rep.ok else 'fails'} the paper's conditions.\n")
        w("```\n" + "\n".join(rep.lines()) + "\n```\n")
    w("The paper's own design is not SPR: D_L = s (s + 7) puts a zero of Gbar at s = 0 (Gbar(0) = 0), and "
      f"Re Gbar(jw) dips below zero, to {_fmt(data['designs']['robust'].min_re_gbar)} at w = "
      f"{_fmt(data['designs']['robust'].w_min_re_gbar)} rad/s.  The stability proof (Kalman-Yakubovich, (24)-(25)) "
      "therefore does not apply to the example as printed; the controller works in simulation anyway.\n")
    w("## Robustness beyond one run (offline, `nnac montecarlo`)\n")
    w("Each study: initial-weight seeds 0..N-1; with perturbation P every plant coefficient is scaled by U[1-P, 1+P] "
      "(seeded per run); unit step, 20 s.  `robust` is the bounded form of g (the packaged scenario); the law as "
      "printed (`robust-paper`) is in the network timing table below, in its columns 'none' and '±20 % plant'.\n")
    w("| controller | perturbation | runs | success (no divergence) | RMS(e) last 5 s median [p5, p95] | TV(u) median "
      "| diverged runs (seed) |")
    w("|---|---|---|---|---|---|---|")
    for s in data["montecarlo"]:
        rm, tv = s["rms_e_last5"], s["tv_u"]
        w(f"| {s['scenario']} | ±{100 * s['perturb']:.0f} % | {s['seeds']} | {100 * s['success_rate']:.0f} % | "
          + (f"{_fmt(rm['median'])} [{_fmt(rm['p5'])}, {_fmt(rm['p95'])}]" if rm.get("n") else "-")
          + f" | {_fmt(tv['median']) if tv.get('n') else '-'} | "
          + (", ".join(map(str, s["diverged_runs"][:12])) + (" ..." if len(s["diverged_runs"]) > 12 else "")
             if 0 < len(s["diverged_runs"]) < s["seeds"] else ("all" if s["diverged_runs"] else "none")) + " |")
    w("\n![montecarlo](figures/montecarlo.png)\n")
    w(envelope_section(off))
    w(timing_section(off))
    w(levant_section(off))
    w("## A second plant, of relative degree 1\n")
    fo = {k: M[k] for k in ("first-order-linear", "first-order-adaptive", "first-order-robust")}
    w("`x1' = -x1 + 0.5 sin x1 + u + 0.5 u^3 + 0.3 x2`, `x2' = -2 x2 + x1`, `y = x1` (x2 unmodelled), with "
      "N_L/D_L = (10 s + 20)/(s + 1), G_ad = 20 (s + 2)/(s + 3), T = 1, n1 = 3; the design passes "
      "`nnac design --strict` (above).\n")
    w("| mode | RMS(e) last 5 s | TV(u) |")
    w("|---|---|---|")
    for k, m in fo.items():
        w(f"| {k} | {_fmt(m['rms_e_last5'])} | {_fmt(m['tv_u'])} |")
    w("\nThe method carries over to relative degree 1: the linear loop leaves a steady error (no integrator), the "
      "adaptive term removes it, and here the robust term adds a small error of its own (its smoothed "
      "tanh(e~/0.9) term keeps pushing while phi grows).\n")
    w(figs("fo") + "\n")
    if data.get("sensitivity") is not None:
        from .report_sensitivity import section as sensitivity_section
        w(sensitivity_section(data["sensitivity"]))
    if data.get("design_comparison") is not None:
        from .report_design import section as design_section
        w(design_section(data["design_comparison"]))
    w("## Observations beyond the paper\n")
    w(observations_text(off))
    report = out / "REPORT.md"
    report.write_text("\n".join(L) + "\n")
    summary = {k: {kk: vv for kk, vv in v["metrics"].items()} for k, v in res.items()}
    (out / "metrics.json").write_text(json.dumps({"runs": summary, "montecarlo": [
        {k: v for k, v in s.items() if k != "runs"} for s in data["montecarlo"]]}, indent=2))
    return report


def cmd_reproduce(args) -> int:
    global _PROGRESS
    from .progress import Progress
    t0 = time.monotonic()
    with Progress("reproduce", total=_progress_total(), unit="step") as _PROGRESS:
        try:
            data = run_all(Path(args.out), args.seeds, args.jobs, args.bags)
        finally:
            _PROGRESS = None
    report = write_report(data)
    if args.samples:
        write_samples()
    _say(f"report: {report} ({time.monotonic() - t0:.0f} s)")
    print(report)
    return 0


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="run Section 5 through the node network and write the report")
    p.add_argument("--out", default="report", help="report directory (default: report/)")
    p.add_argument("--seeds", type=int, default=100, help="Monte Carlo runs per study")
    p.add_argument("--jobs", type=int, default=None)
    p.add_argument("--samples", action="store_true", help="also rewrite the sample bags in bags/samples/")
    p.add_argument("--bags", default=None, metavar="DIR",
                   help="where the runs' bags go (default: bags/reproduce/; replaced run by run)")
    p.set_defaults(func=cmd_reproduce)
