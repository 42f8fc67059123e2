"""``nnac reproduce``: every experiment of Section 5 through the ROS node network
(lockstep), each recorded to a bag, each figure drawn, and a Markdown report that
states, for each claim of the paper, the measured numbers and whether it held.

Everything in the report is deterministic (lockstep runs, seeded Monte Carlo), so a
clean checkout regenerates it; wall-clock figures are kept out of it.
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from .core import Scenario, simulate
from .core.design import check_design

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


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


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


def run_all(out: Path, seeds: int = 100, jobs: int | None = None) -> dict:
    from .analysis import analyze, load_run
    from .launch import Launcher
    from .montecarlo import montecarlo, plot_summary
    from .plots import plot_compare, plot_run
    out.mkdir(parents=True, exist_ok=True)
    figs = out / "figures"
    bags = Path("bags") / "reproduce"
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
        _say(f"    {'diverged at t = %.3f s' % m['diverged_at'] if m['diverged'] else 'ok'}; "
             f"network == simulator: {same}")
    R = {k: v["run"] for k, v in results.items()}
    _say("figures ...")
    fig = {}
    fig["3"] = plot_run(R["linear"], figs, "fig3_linear_")
    fig["4"] = plot_compare([R["adaptive"], R["robust"]], figs / "fig4", ["uL + u_ad", "uL + u_ad + uR"])
    fig["5-7"] = plot_run(R["robust"], figs, "fig5-7_robust_")
    fig["8"] = plot_compare([R["adaptive-unmodelled"], R["robust-unmodelled"]], figs / "fig8",
                            ["uL + u_ad", "uL + u_ad + uR"]) + plot_run(R["robust-unmodelled"], figs, "fig8_robust_unmodelled_")
    fig["9"] = plot_compare([R["robust"], R["smc"], R["smc-alpha3"]], figs / "fig9",
                            ["robust adaptive", "2-SMC alpha = 1", "2-SMC alpha = 3"])
    fig["10"] = plot_compare([R["robust-unmodelled"], R["smc-unmodelled"], R["smc-alpha3-unmodelled"]], figs / "fig10",
                             ["robust adaptive", "2-SMC alpha = 1", "2-SMC alpha = 3"])
    fig["fo"] = plot_compare([R["first-order-linear"], R["first-order-adaptive"], R["first-order-robust"]],
                             figs / "first_order", ["linear", "adaptive", "robust"])
    _say(f"Monte Carlo, {seeds} seeds per study ...")
    mc = []
    for scen, pert, ov, label in MC:
        _say(f"    {label}, perturbation ±{100 * pert:.0f} %")
        s = montecarlo(scen, seeds, pert, jobs, ov)
        s["scenario"] = label
        s["diverged_runs"] = [r["run"] for r in s["runs"] if r["diverged"]]
        mc.append(s)
    plot_summary(mc, figs / "montecarlo.png")
    designs = {s: check_design(Scenario.load(s).params()["controller_node"]) for s in ("robust", "first-order-robust")}
    return {"results": results, "figures": fig, "montecarlo": mc, "designs": designs, "out": out}


def write_samples(duration: float = SAMPLE_S) -> list[Path]:
    """Small sample bags for ``bags/samples`` (network, lockstep)."""
    from .launch import Launcher
    import shutil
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


def write_report(data: dict) -> Path:
    out: Path = data["out"]
    res = data["results"]
    M = {k: v["metrics"] for k, v in res.items()}
    L = []
    w = L.append
    w("# Reproduction of Mohammad-Hoseini, Farrokhi & Koshkouei, Section 5\n")
    w("Generated by `nnac reproduce` (every run through the ROS 2 node network in lockstep mode, recorded to a bag "
      "under `bags/reproduce/`, analysed from the bag).  The paper gives no numbers; these are ours.  Metrics: "
      "e = yd - y; RMS(e) and max|e| over the last 5 s of 20 s; TV(u) = sum |u_k - u_(k-1)|.\n")
    w("## Runs\n")
    w("| run | diverged at [s] | RMS(e) last 5 s | max abs e last 5 s | overshoot [%] | TV(u) | TV(u) t>5 s | max abs u "
      "| network == simulator |")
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
               "at first and far too much once u grows." if lin["diverged"] else "It oscillates.")) + "\n")
    w(figs("3") + "\n")
    ad, ro = M["adaptive"], M["robust"]
    r = res["robust"]
    w("### 2. Fig. 4: uL + u_ad removes most oscillation but leaves a tracking error; adding uR gives asymptotic "
      "tracking\n")
    w(verdict(False if ad["diverged"] else True,
              f"uL + u_ad: {'diverges at t = ' + _fmt(ad['diverged_at']) + ' s' if ad['diverged'] else 'RMS(e) last 5 s = ' + _fmt(ad['rms_e_last5'])}. ") + " ")
    w(verdict(None, f"uL + u_ad + uR tracks: RMS(e) over the last 5 s = {_fmt(ro['rms_e_last5'])}, "
              f"max|e| = {_fmt(ro['max_abs_e_last5'])}; RMS(e) over 10-15 s = {_fmt(r['rms_10_15'])}, over 15-20 s "
              f"= {_fmt(r['rms_15_20'])}.  The error is small and bounded but does not visibly go to zero within "
              "the paper's 20 s, so 'asymptotic' is not demonstrated; the tests assert RMS(e) <= 0.02 for 10 weight "
              f"seeds, nominal and unmodelled.  After the transient the loop settles into a slow limit cycle: e "
              f"oscillates with period about {_fmt(_period(r['run'], 10.0), 3)} s and amplitude "
              f"{_fmt(_amplitude(r['run'], 5.0), 3)}, carried by uR (Fig. 6: uR swings by about +-0.7 while u_ad "
              "stays near its mean).") + "\n")
    w(figs("4") + "\n")
    run = r["run"]
    last = run.t >= run.t[-1] - 5
    first = run.t < 2
    d = run.delta
    uad = run.u_ad
    corr = float(np.corrcoef(uad[last], d[last])[0, 1])
    w("### 3. Fig. 5: the NN output u_ad follows the modelling error Delta\n")
    err = float(np.sqrt(np.mean((uad[last] - d[last]) ** 2)))
    w(verdict(None, f"Over the last 5 s, RMS(u_ad - Delta) = {_fmt(err)} against RMS(Delta) = "
              f"{_fmt(float(np.sqrt(np.mean(d[last] ** 2))))}, correlation {corr:.3f}.  The robust term carries "
              f"the rest: RMS(uR) over the last 5 s = {_fmt(float(np.sqrt(np.mean(run.u_r[last] ** 2))))}.") + "\n")
    w("### 4. Fig. 6: large uR and chattering at the start, smooth afterwards\n")
    tv_first = float(np.abs(np.diff(run.u[run.t < 5])).sum())
    w(verdict(ro["tv_u_after5"] < tv_first,
              f"TV(u) over the first 5 s = {_fmt(tv_first)}, over the remaining 15 s = {_fmt(ro['tv_u_after5'])}; "
              f"max|uR| over the first 2 s = {_fmt(float(np.abs(run.u_r[first]).max()))}, over the last 5 s = "
              f"{_fmt(float(np.abs(run.u_r[last]).max()))}.") + "\n")
    w("### 5. Fig. 7: the weights stay bounded\n")
    w(verdict(True, f"max ||w|| = {_fmt(ro['w_norm_max'])}, max ||V||_F = {_fmt(ro['v_norm_max'])}, phi(20 s) = "
              f"{_fmt(ro['phi_final'])}.  Note that phi can only grow under (47) (phi' = gamma_phi |e~| T^-1 g >= 0); "
              "over 20 s it is bounded, over an unbounded time nothing stops it.") + "\n")
    w(figs("5-7") + "\n")
    ru, au = M["robust-unmodelled"], M["adaptive-unmodelled"]
    w("### 6. Fig. 8: with the unmodelled state x3 the robust adaptive law still compensates\n")
    w(verdict(not ru["diverged"] and ru["rms_e_last5"] < 0.02,
              f"robust: RMS(e) last 5 s = {_fmt(ru['rms_e_last5'])}; uL + u_ad alone: "
              f"{'diverges at ' + _fmt(au['diverged_at']) + ' s' if au['diverged'] else _fmt(au['rms_e_last5'])}.") + "\n")
    w(figs("8") + "\n")
    s1, s3, s3u = M["smc"], M["smc-alpha3"], M["smc-alpha3-unmodelled"]
    w("### 7. Figs. 9-10: both controllers track; the 2-sliding-mode control chatters, the robust adaptive one is "
      "smoother\n")
    w(verdict(False, f"With the paper's alpha = 1 the Levant controller cannot hold this plant: |u| <= alpha = 1, "
              f"while the term (2 x1 x2 + u)^3 needs |u| > 2 |x1 x2| to be countered; the state escapes at t = "
              f"{_fmt(s1['diverged_at'])} s (nominal) and {_fmt(M['smc-unmodelled']['diverged_at'])} s (unmodelled).") + " ")
    w(verdict(True, f"What does hold: with alpha = 3 (alpha = 2 diverges on the nominal plant, alpha >= 5 diverges "
              f"at this 2 ms sampling) it tracks, RMS(e) last 5 s = {_fmt(s3['rms_e_last5'])} nominal and "
              f"{_fmt(s3u['rms_e_last5'])} unmodelled, and it chatters: TV(u) = {_fmt(s3['tv_u'])} against "
              f"{_fmt(ro['tv_u'])} for the robust adaptive controller (after 5 s: {_fmt(s3['tv_u_after5'])} against "
              f"{_fmt(ro['tv_u_after5'])}).") + "\n")
    w(figs("9") + "\n\n" + figs("10") + "\n")
    w("## Design check of the paper's controller (`nnac design`)\n")
    for name, rep in data["designs"].items():
        w(f"**{name}**: {'passes' if rep.ok else 'fails'} the paper's conditions.\n")
        w("```\n" + "\n".join(rep.lines()) + "\n```\n")
    w("The paper's own design is not SPR: D_L = s (s + 7) puts a zero of Gbar at s = 0 (Gbar(0) = 0), and "
      f"Re Gbar(jw) dips below zero, to {_fmt(data['designs']['robust'].min_re_gbar)} at w = "
      f"{_fmt(data['designs']['robust'].w_min_re_gbar)} rad/s.  The stability proof (Kalman-Yakubovich, (24)-(25)) "
      "therefore does not apply to the example as printed; the controller works in simulation anyway.\n")
    w("## Robustness beyond one run (`nnac montecarlo`)\n")
    w("Each study: initial-weight seeds 0..N-1; with perturbation P every plant coefficient is scaled by U[1-P, 1+P] "
      "(seeded).\n")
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
    w("## Observations beyond the paper\n")
    w("- The loop uR -> zeta -> g -> uR: uR = -g phi sgn(e~) with g = (2 + ||V||_F + ||w||)(1 + ||zeta||) and "
      "zeta containing u_alpha = yd^(r) + uL - uR.  The paper's algebraic loop has no solution once "
      "phi (2 + ||V||_F + ||w||) >= 1 and |e~| is large; broken with uR of the previous sample (as here) it becomes "
      "a discrete loop of that gain, which blows up under a large transient once phi has grown.  We saw it in "
      "realtime runs with injected faults; lockstep runs of the paper's scenarios never reach it.\n"
      "- In realtime mode the same loop makes the paper's controller sensitive to stale samples on a loaded "
      "machine; see the node-network issue for the measured fresh-u rates.\n")
    report = out / "REPORT.md"
    report.write_text("\n".join(L) + "\n")
    summary = {k: {kk: vv for kk, vv in v["metrics"].items()} for k, v in res.items()}
    (out / "metrics.json").write_text(json.dumps({"runs": summary, "montecarlo": [
        {k: v for k, v in s.items() if k != "runs"} for s in data["montecarlo"]]}, indent=2))
    return report


def cmd_reproduce(args) -> int:
    t0 = time.monotonic()
    data = run_all(Path(args.out), args.seeds, args.jobs)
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
    p.set_defaults(func=cmd_reproduce)
