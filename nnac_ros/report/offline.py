"""The offline studies of the report (no ROS, :func:`nnac_ros.core.sim.simulate` and
:mod:`nnac_ros.studies.runner`): the form x timing table, the amplitude envelopes, the 200 s
runs and their decay, what carries the modelling error Delta, the Levant variants and the
uR -> zeta -> g -> uR case; and the figure of the long runs.  :func:`offline_studies`
returns them as one JSON-serialisable dict (``data["offline"]`` of
:func:`nnac_ros.report.reproduce.report_data`).
"""
from __future__ import annotations

import math
import sys

import numpy as np

from ..core import Scenario, numerics, simulate


class Steps:
    """The progress of ``nnac reproduce``: messages and steps on a bar of
    :mod:`nnac_ros.runtime.progress` when there is one, messages on stderr otherwise."""

    def __init__(self, bar=None):
        self.bar = bar

    def say(self, msg: str) -> None:
        if self.bar is not None:
            self.bar.say(msg)
        else:
            print(msg, file=sys.stderr, flush=True)

    def tick(self) -> None:
        if self.bar is not None:
            self.bar.update()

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


def versions() -> str:
    import platform

    import scipy
    return f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}"

def long_run_decay(run, window: float = LONG_WINDOW_S, fit_from: float = LONG_FIT_FROM_S) -> dict:
    """Per window of ``window`` s: RMS(e), half peak-to-peak amplitude and period of e
    (from its mean crossings); least-squares fits over the windows from ``fit_from``:
    a power law RMS ~ t^-p (log-log) and an exponential RMS ~ exp(-lambda t) (semi-log),
    each with the RMS of its residual in log(RMS)."""
    e = run.e
    t = run.t
    rows = []
    for t0 in np.arange(0.0, t[-1] + run.td - window + 1e-9, window):
        m = (t >= t0 - 1e-9) & (t < t0 + window - 1e-9)
        x = e[m]
        n = _mean_crossings(x)
        rows.append({"t0": float(t0), "t1": float(t0 + window), "rms": float(np.sqrt(np.mean(x * x))),
                     "amplitude": float((x.max() - x.min()) / 2), "period": 2 * window / n if n >= 2 else None})
    fit = [r for r in rows if r["t0"] >= fit_from - 1e-9]
    tm = np.array([(r["t0"] + r["t1"]) / 2 for r in fit])
    # numerics' log and line fit, not numpy's (SIMD log, LAPACK): the same figures on every CPU
    lr = np.array([numerics.log(r["rms"]) for r in fit])
    ltm = np.array([numerics.log(v) for v in tm])
    p, c = numerics.line_fit(ltm, lr)
    res_p = float(np.sqrt(np.mean((p * ltm + c - lr) ** 2)))
    lam, c2 = numerics.line_fit(tm, lr)
    res_e = float(np.sqrt(np.mean((lam * tm + c2 - lr) ** 2)))
    la = [numerics.log(r["amplitude"]) for r in fit]
    pa = numerics.line_fit(ltm, la)[0]
    periods = _periods(t, e, fit_from, 4 * window)
    return {"windows": rows, "power": -float(p), "power_resid": res_p, "exp_rate": -float(lam), "exp_resid": res_e,
            "amp_power": -pa, "period_range": (min(periods), max(periods)) if periods else None,
            "fit_from": fit_from, "phi_end": float(run.diag["phi"][-1]), "diverged_at": run.metrics["diverged_at"]}


def _mean_crossings(x: np.ndarray) -> int:
    """How often ``x`` crosses its mean."""
    xc = x - x.mean()
    return int(np.sum(np.signbit(xc[1:]) != np.signbit(xc[:-1])))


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
    uad = np.asarray(run.diag["u_ad"])[m]
    ur = np.asarray(run.diag["u_r"])[m]
    for key, x in (("u_ad", uad), ("u_ad_minus_u_r", uad - ur), ("minus_u_r", -ur)):
        dc, xc = d - d.mean(), x - x.mean()
        sxd, sdd, sxx = numerics.vdot(xc, dc), numerics.vdot(dc, dc), numerics.vdot(xc, xc)   # not BLAS
        out[key] = {"slope": sxd / sdd, "corr": sxd / math.sqrt(sxx * sdd),
                    "rms_diff": float(np.sqrt(np.mean((x - d) ** 2))), "mean": float(x.mean())}
    out["mean_delta"] = float(d.mean())
    return out


def zeta_norm(scenario: Scenario, run) -> np.ndarray:
    """||zeta_k|| of (26) along ``run`` of ``scenario`` (any n1 and r), the norm the
    controller's gain g of Lemma 3 takes: ``run``'s y_k and reference replayed through
    the controller itself, its delay lines read as each step shifts them in."""
    from ..core.controller import ControllerParams, make_controller
    ctrl = make_controller(ControllerParams.from_dict(scenario.params()["controller_node"]))
    shift, norms = ctrl._shift_in, []

    def shift_in(y, u_alpha):
        z = shift(y, u_alpha)
        norms.append(math.sqrt(sum([x * x for x in z])))
        return z
    ctrl._shift_in = shift_in
    for y, ref in zip(run.y.tolist(), run.ref.tolist()):
        ctrl.step(y, tuple(ref))
    return np.array(norms)


def ur_loop_case(scenario: str = "robust-paper", seed: int = 10) -> dict:
    """The nominal run of ``seed`` that diverges in the paper's form: when ||zeta||
    leaves the bound zeta_max = 5 of the bounded form, how uR grows, and the same seed
    with the bounded form."""
    from ..core.params import NODE_SPECS
    zmax = NODE_SPECS["controller_node"]["zeta_max"].default
    sr = Scenario.load(scenario, [f"controller_node.seed={seed}"])
    sb = Scenario.load(scenario, [f"controller_node.seed={seed}", "controller_node.robust_form=bounded"])
    r, b = simulate(sr), simulate(sb)
    zn = zeta_norm(sr, r)
    over = np.flatnonzero(zn > zmax)
    ur = np.abs(r.diag["u_r"])
    return {"scenario": scenario, "seed": seed, "diverged_at": r.diverged_at, "zeta_max": zmax,
            "zeta_over_at": float(r.t[over[0]]) if over.size else None,
            "zeta_steady": float(np.median(zeta_norm(sb, b)[b.t >= b.t[-1] - 5])),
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
                    cache: dict | None = None, steps: Steps | None = None) -> dict:
    """Every offline study of the report (no ROS): the form x timing table over
    ``seeds`` runs, the amplitude envelopes, the long runs, the Levant variants and
    the uR-loop case.  ``cache`` maps (scenario, perturbation, overrides, timing) to a
    Monte Carlo summary already computed (the same runs give the same rows)."""
    from nnac_ros.studies.montecarlo import montecarlo
    from nnac_ros.studies.runner import synthetic_timing
    from nnac_ros.studies.sweep import sweep
    cache = {} if cache is None else cache
    steps = steps or Steps()
    timing = []
    for scen, label in TIMING_FORMS:
        for tlabel, pert, stale, outages in TIMING_MODELS:
            spec = synthetic_timing(stale, outages)
            key = (scen, pert, (), spec.label(), seeds)
            if key not in cache:
                steps.say(f"    timing: {label}, {tlabel}")
                cache[key] = montecarlo(scen, seeds, pert, jobs, timing=spec)
            steps.tick()
            s = cache[key]
            timing.append({"form": label, "scenario": scen, "timing": tlabel, "perturb": pert,
                           "success_rate": s["success_rate"], "seeds": seeds,
                           "rms_median": s["rms_e_last5"].get("median"), "diverged_runs": s["diverged_runs"]})
    envelopes = []
    for label, scen, ov, seeded in SWEEPS:
        steps.say(f"    envelope: {label}")
        envelopes.append(sweep(scen, SWEEP_AMPLITUDES, sweep_seeds if seeded else 1, 0.0, jobs, ov, label=label))
        steps.tick()
    steps.say(f"    long runs ({LONG_S:g} s) ...")
    long = {}
    for scen in ("robust", "robust-paper"):
        long[scen] = long_run_decay(simulate(Scenario.load(scen), LONG_S))
    carriers = {scen: delta_carriers(simulate(Scenario.load(scen)))
                for scen in ("robust", "robust-unmodelled", "robust-paper", "robust-paper-unmodelled")}
    steps.say("    Levant variants ...")
    levant = levant_table()
    steps.tick()
    return {"timing": timing, "envelopes": envelopes, "long": long, "levant": levant,
            "ur_loop": ur_loop_case(), "carriers": carriers, "versions": versions(), "seeds": seeds,
            "sweep_seeds": sweep_seeds}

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
