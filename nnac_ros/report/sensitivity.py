"""The sensitivity study of the report: the Conclusions' "the proposed method
is not very sensitive to these constants and functions" and the Abstract's "no
restrictive conditions on the design parameters for achieving the systems stability are
required", judged with ``nnac sweep --param`` (:mod:`nnac_ros.studies.sweep`).

For each constant of Section 5 (learning rates gamma_w, gamma_V, gamma_phi of (47), the
width eps of tanh(e~/eps) (56), c of v = c u (12), the NN size: hidden neurons m and the
delay-line length n1 of (26), the scale of the "small" initial weights, the error filter
G_ad = N_ad/D_ad of (14), the filter T of (20)-(22)) and for the sample time Td: one
sweep on the packaged ``robust`` scenario (g of (39) bounded) and on ``robust-paper``
(the law as printed), unit step, 20 s, weight seeds 0..N-1, offline.  Per cell: the
success rate (no divergence), the median RMS(e) over the last 5 s and the median TV(u).
Filters are swept in bandwidth (G_ad(s/F), T(s/F): ``Fx`` of :mod:`nnac_ros.studies.sweep`),
integers and Td by value.  For the filter cells the design check (:mod:`nnac_ros.core.design`)
says which of the paper's conditions hold; for the c cells, how often condition (12)
holds along the run of seed 0.  Cells that reverse a verdict (a factor within [1/2, 2]
that loses seeds against the paper's value) are confirmed by a lockstep run of the node
network (:func:`confirm`).

Data: :func:`study` (one :func:`~nnac_ros.studies.runner.run_many` over every cell: a local pool
or ``scheduler`` a Dask cluster, the same rows); Markdown: :func:`section`; figure:
:func:`plot`.  ``python -m nnac_ros.report.sensitivity`` runs it alone and writes
``report/sensitivity.json``, ``report/figures/sensitivity.png`` and the section into
``report/REPORT.md``; ``nnac reproduce`` runs it with the rest of the report.
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from nnac_ros.core import numerics

FACTORS = "0.1x,0.25x,0.5x,1x,2x,4x,10x"
SEEDS = 20
LAWS = (("robust", "g bounded"), ("robust-paper", "g as printed"))
#: success may drop by this much (one seed of 20) and the median RMS(e) change by this
#: factor either way before a cell counts as sensitive
SUCCESS_TOL = 0.05
RMS_RATIO = 2.0
SPR = "Gbar = G T strictly positive real (16), (22)"      # the condition's name in nnac_ros.core.design
BEGIN = "<!-- begin: sensitivity study (nnac_ros/report/sensitivity.py) -->"
END = "<!-- end: sensitivity study -->"


@dataclass(frozen=True)
class Constant:
    key: str
    label: str            # as the paper writes it
    param: str            # nnac sweep --param
    values: str           # nnac sweep --values
    how: str              # what a factor means


CONSTANTS = (
    Constant("gamma_w", "gamma_w (47), 0.9", "controller_node.gamma_w", FACTORS, "factor"),
    Constant("gamma_v", "gamma_V (47), 0.9", "controller_node.gamma_v", FACTORS, "factor"),
    Constant("gamma_phi", "gamma_phi (47), 0.1", "controller_node.gamma_phi", FACTORS, "factor"),
    Constant("epsilon", "width of tanh(e~/0.9) (56)", "controller_node.epsilon", FACTORS, "factor"),
    Constant("c", "c of v = c u (12), 2", "all.c", FACTORS, "factor"),
    Constant("weight_scale", "initial weights, std 0.1", "controller_node.weight_scale", FACTORS, "factor"),
    Constant("hidden", "hidden neurons m, 20", "controller_node.hidden", "5,10,20,40,80", "value"),
    Constant("n1", "delay-line length n1 (26), 4", "controller_node.n1", "3,4,6,8", "value"),
    Constant("g_ad", "G_ad = N_ad/D_ad (14), bandwidth", "controller_node.nad_num+nad_den", FACTORS,
             "bandwidth: G_ad(s/F)"),
    Constant("t", "T(s) = 0.5 s + 1 (20)-(22), bandwidth", "controller_node.t_num", FACTORS,
             "bandwidth: T(s/F), 1/T F times faster"),
    Constant("td", "sample time Td, 2 ms", "all.td", "0.001,0.002,0.005,0.01,0.02", "value"),
)


def _factor(cell: dict, key: str, base) -> float:
    lab = cell["labels"][key]
    if lab.endswith("x"):
        return float(lab[:-1])
    return float(cell["values"][key]) / float(base)


def _design(sc_name: str, cell_set: list) -> dict:
    from nnac_ros.core import Scenario
    from nnac_ros.core.design import check_design
    p = Scenario.load(sc_name, cell_set).params()["controller_node"]
    rep = check_design(p)
    spr = next(c for c in rep.conditions if c.name == SPR)
    ev = {k: float(np.polyval(p[k], 0.0)) for k in ("nl_num", "nl_den", "nad_num", "nad_den", "t_num")}
    den0 = ev["nad_den"] * ev["nl_num"]                 # D_ad(0) (0^r D_L(0) + N_L(0)), r >= 1
    gbar0 = ev["nl_den"] * ev["nad_num"] * ev["t_num"] / den0 if den0 else math.inf    # (16), (22) at s = 0
    return {"ok": rep.ok, "failed": rep.failed(), "min_re_gbar": rep.min_re_gbar, "w_min_re_gbar": rep.w_min_re_gbar,
            "spr": spr.ok, "gbar0": gbar0}


def condition12(sc_name: str, cell_set: list, seed: int = 0, duration: float | None = None) -> dict | None:
    """How often (12) holds along run ``seed``: |c| > |db/du| / 2 > 0 and sgn c = sgn db/du
    (db/du of the plant by central differences of its y^(r) = b(x, u)), over the steps
    before any divergence."""
    from nnac_ros.core import Scenario, simulate
    from nnac_ros.core.plugins import make_plant
    sc = Scenario.load(sc_name, list(cell_set) + [f"controller_node.seed={seed}"])
    p = sc.params()["plant_node"]
    plant = make_plant(p["plant"], p["coefficients"] or None, params=p)
    res = simulate(sc, duration)
    c = p["c"]
    h = 1e-6
    ok = 0
    for x, u in zip(res.x, res.u):
        xs = tuple(float(v) for v in x)
        db = (plant.y_r(xs, float(u) + h) - plant.y_r(xs, float(u) - h)) / (2 * h)
        ok += bool(np.sign(db) == np.sign(c) and abs(c) > abs(db) / 2 > 0)
    return {"steps": int(res.steps), "holds_pct": 100.0 * ok / max(1, res.steps), "diverged_at": res.diverged_at}


def study(seeds: int = SEEDS, jobs: int | None = None, scheduler: str | None = None, duration: float | None = None,
          constants=CONSTANTS, laws=LAWS, progress=None, conditions: bool = True) -> dict:
    """Every cell of every constant for every law, in one run list (one pool, or one
    submission to the Dask cluster at ``scheduler``); returns the sweeps by law and
    constant, plus the design check of the filter cells and condition (12) of the c
    cells (``conditions``)."""
    from nnac_ros.studies.runner import run_many
    from nnac_ros.studies.sweep import collect, plan
    plans, runs = [], []
    for scen, _ in laws:
        for c in constants:
            sc, axes, cells, rs = plan(scen, [(c.param, c.values)], seeds, duration=duration)
            j = len(plans)
            plans.append((scen, c, sc, axes, cells))
            runs += [replace(r, tag=(j, r.tag)) for r in rs]
    rows = run_many(runs, jobs, progress, scheduler)
    by = {}
    for j, (scen, c, sc, axes, cells) in enumerate(plans):
        rs = [{**r, "tag": r["tag"][1]} for r in rows if r["tag"][0] == j]
        s = collect(sc, axes, cells, rs, seeds=seeds, perturb=0.0, duration=duration, timing=None)
        base = s["params"][0]["base"]
        for cell in s["cells"]:
            cell["factor"] = _factor(cell, c.param, base) if c.key not in ("g_ad", "t") else \
                float(cell["labels"][c.param][:-1])
            if conditions and c.key in ("g_ad", "t"):
                cell["design"] = _design(scen, cell["set"])
            if conditions and c.key == "c" and scen == laws[0][0]:
                cell["condition12"] = condition12(scen, cell["set"], duration=duration)
        by.setdefault(scen, {})[c.key] = s
    return {"seeds": seeds, "duration": duration, "laws": [list(x) for x in laws],
            "constants": [c.__dict__ for c in constants], "sweeps": by, "runs": len(runs)}


# ---------------------------------------------------------------------------------------
# verdicts

def baseline(cells: list[dict]) -> dict:
    return min(cells, key=lambda c: abs(numerics.log(c["factor"])))     # numerics: not libm's


def surprising(data: dict) -> list[dict]:
    """Cells within a factor of 2 of the paper's value that lose seeds against it: the
    ones that reverse a verdict, biggest loss first, one per (law, constant)."""
    out = []
    for scen, sweeps in data["sweeps"].items():
        for key, s in sweeps.items():
            b = baseline(s["cells"])
            near = [c for c in s["cells"] if 0.5 - 1e-9 <= c["factor"] <= 2 + 1e-9 and c is not b
                    and c["success_rate"] < b["success_rate"] - SUCCESS_TOL - 1e-12]
            if near:
                c = min(near, key=lambda c: c["success_rate"])
                lost = [i for i in c["diverged_runs"] if i not in b["diverged_runs"]]
                out.append({"scenario": scen, "constant": key, "set": c["set"],
                            "label": c["labels"][s["params"][0]["param"]],
                            "loss": b["success_rate"] - c["success_rate"], "seed": (lost or c["diverged_runs"])[0]})
    return sorted(out, key=lambda x: -x["loss"])


# ---------------------------------------------------------------------------------------
# network confirmation of the cells that reverse a verdict

def confirm(data: dict, bags: Path, limit: int | None = None) -> list[dict]:
    """A lockstep run of the node network, recorded to ``bags/sensitivity-<n>``, for each
    :func:`surprising` cell (one per law and constant; the first ``limit`` of them when
    given), at the seed the cell lost; compared with :func:`~nnac_ros.core.sim.simulate`
    of the same scenario."""
    import shutil

    from nnac_ros.analysis.runs import analyze, load_run
    from nnac_ros.core import Scenario, simulate
    from nnac_ros.ros.launch import Launcher
    out = []
    for s in surprising(data)[:limit]:
        sets = list(s["set"]) + [f"controller_node.seed={s['seed']}"]
        bag = Path(bags) / f"sensitivity-{len(out) + 1}"
        if bag.exists():
            shutil.rmtree(bag)
        res = Launcher(Scenario.load(s["scenario"], sets), "lockstep", None, bag=str(bag)).run()
        m = analyze(bag)
        run = load_run(bag)
        sim = simulate(Scenario.load(s["scenario"], sets))
        n = min(sim.steps, run.y.size)
        same = bool(n == sim.steps and np.array_equal(run.y[:n], sim.y[:n]) and np.array_equal(run.u[:n], sim.u[:n]))
        base = baseline(data["sweeps"][s["scenario"]][s["constant"]]["cells"])
        out.append({**s, "bag": str(bag), "code": res.code, "diverged": bool(m["diverged"]),
                    "diverged_at": m["diverged_at"], "sim_diverged_at": sim.diverged_at, "equal_to_simulator": same,
                    "baseline_tracks": s["seed"] not in base["diverged_runs"]})
    return out


# ---------------------------------------------------------------------------------------
# figure

def plot(data: dict, path) -> None:
    """One panel per constant: success rate (solid, left axis) and median RMS(e) over the
    last 5 s (dashed, right axis, log) against the factor of the paper's value, one colour
    per law."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    consts = data["constants"]
    ncol = 4
    nrow = (len(consts) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
    colours = ("tab:blue", "tab:red", "tab:green")
    handles = []
    for ax, c in zip(axes.flat, consts):
        ax2 = ax.twinx()
        for (scen, law), col in zip(data["laws"], colours):
            cells = sorted(data["sweeps"][scen][c["key"]]["cells"], key=lambda x: x["factor"])
            f = [x["factor"] for x in cells]
            ax.plot(f, [100 * x["success_rate"] for x in cells], "-o", color=col, ms=4, label=f"{law}: success")
            ax2.plot(f, [x["rms_e_last5_median"] if x["rms_e_last5_median"] is not None else float("nan")
                         for x in cells], "--s", color=col, ms=3, alpha=0.7, label=f"{law}: RMS(e)")
            if not handles or len(handles) < 2 * len(data["laws"]):
                handles += [ax.get_lines()[-1], ax2.get_lines()[-1]]
        ax.axvline(1.0, color="0.6", lw=0.8)
        ax.set_xscale("log")
        f = sorted(x["factor"] for x in data["sweeps"][data["laws"][0][0]][c["key"]]["cells"])
        ax.set_xticks(f, [f"{v:g}" for v in f])
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax2.set_yscale("log")
        ax.set_ylim(-5, 105)
        ax.set_title(c["label"], fontsize=9)
        ax.set_xlabel("factor of the paper's value", fontsize=8)
        ax.tick_params(labelsize=7)
        ax2.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    for ax in axes.flat[len(consts):]:
        ax.axis("off")
    axes[0, 0].set_ylabel("success [%] (solid)", fontsize=8)
    fig.legend(handles, [h.get_label() for h in handles], loc="lower right", fontsize=8, bbox_to_anchor=(0.98, 0.04))
    fig.suptitle(f"Sensitivity (offline; unit step, 20 s, {data['seeds']} weight seeds per point; dashed: median "
                 "RMS(e) over the last 5 s of the runs that did not diverge, right axis)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ---------------------------------------------------------------------------------------
# verdicts of the Markdown (templates/sensitivity.md.j2 of nnac_ros.report)

def _contiguous(cells, bad) -> tuple:
    """(lowest, highest) factor of the run of cells around the paper's value with not bad(cell, baseline)."""
    cs = sorted(cells, key=lambda c: c["factor"])
    b = baseline(cs)
    lo = hi = cs.index(b)
    while lo > 0 and not bad(cs[lo - 1], b):
        lo -= 1
    while hi < len(cs) - 1 and not bad(cs[hi + 1], b):
        hi += 1
    return cs[lo]["factor"], cs[hi]["factor"]


def _loses(c, b) -> bool:
    return c["success_rate"] < b["success_rate"] - SUCCESS_TOL - 1e-12


def _rms_moves(c, b) -> bool:
    x, y = c["rms_e_last5_median"], b["rms_e_last5_median"]
    if x is None or y is None:
        return (x is None) != (y is None)
    return not (1 / RMS_RATIO <= x / y <= RMS_RATIO)


def _wide(cells, lo, hi) -> bool:
    """Does [lo, hi] reach a factor of 2 either way (or the neighbours of the paper's
    value, for values that are not factors of 2 apart)?"""
    fs = sorted(c["factor"] for c in cells)
    below = [f for f in fs if f < 1 - 1e-9]
    above = [f for f in fs if f > 1 + 1e-9]
    need_lo = max([f for f in below if f >= 0.5 - 1e-9] or below[-1:] or [1.0])
    need_hi = min([f for f in above if f <= 2 + 1e-9] or above[:1] or [1.0])
    return lo <= need_lo + 1e-9 and hi >= need_hi - 1e-9


def verdicts(data: dict) -> list[dict]:
    """Per constant and law: the factors over which no seed is lost (beyond one) and
    over which the median RMS(e) stays within RMS_RATIO; insensitive when both reach a
    factor of 2 either way (or the neighbouring values)."""
    out = []
    for c in data["constants"]:
        for scen, law in data["laws"]:
            cells = data["sweeps"][scen][c["key"]]["cells"]
            t = _contiguous(cells, _loses)
            r = _contiguous(cells, lambda x, b: _loses(x, b) or _rms_moves(x, b))
            fs = sorted(x["factor"] for x in cells)
            out.append({"constant": c["key"], "label": c["label"], "law": law, "tracks": t, "rms": r,
                        "tested": (fs[0], fs[-1]), "insensitive": _wide(cells, *r), "keeps_seeds": _wide(cells, *t)})
    return out


def conclusions(data: dict) -> dict:
    """The Conclusions' "not very sensitive to these constants": partly when some constant
    keeps every seed over a factor of 2 either way for both laws, does not hold when none
    does.  The constants by class (insensitive; seeds kept, RMS moves; sensitive, with the
    laws that lose seeds) and the verdict word."""
    V = verdicts(data)
    keys = list(dict.fromkeys(v["constant"] for v in V))
    lab = {v["constant"]: v["label"] for v in V}
    ins = [lab[k] for k in keys if all(v["insensitive"] for v in V if v["constant"] == k)]
    kept = [lab[k] for k in keys if lab[k] not in ins and all(v["keeps_seeds"] for v in V if v["constant"] == k)]
    lost = [(lab[k], [v["law"] for v in V if v["constant"] == k and not v["keeps_seeds"]])
            for k in keys if lab[k] not in ins + kept]
    return {"rows": V, "insensitive": ins, "kept": kept, "lost": lost,
            "verdict": "Partly" if ins or kept else "Does not hold"}


def _shown(path: str) -> str:
    """A bag path relative to the working directory when it is below it."""
    p = Path(path)
    try:
        return str(p.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _window(cells, law_name) -> str:
    """The factors that lose no seed (beyond one) against the paper's value."""
    b = baseline(cells)
    ok = sorted(c["factor"] for c in cells if not _loses(c, b))
    return f"{law_name}: " + (", ".join(f"{f:g}x" for f in ok) if ok else "none")


def table_rows(data: dict) -> list[dict]:
    """The sensitivity table: per constant and cell, its value, each law's cell and the
    conditions (the design check of a filter cell, condition (12) of a c cell)."""
    laws, rows = data["laws"], []
    for c in data["constants"]:
        sweeps = [data["sweeps"][scen][c["key"]] for scen, _ in laws]
        param = sweeps[0]["params"][0]["param"]
        for k, cell in enumerate(sweeps[0]["cells"]):
            lab, v = cell["labels"][param], cell["values"][param]
            d = cell.get("design")
            rows.append({"label": c["label"] if k == 0 else "", "baseline": cell["factor"] == 1,
                         "value": f"{lab} = {v:.4g}" if lab.endswith("x") and isinstance(v, float) else lab,
                         "laws": [s["cells"][k] for s in sweeps], "design": d,
                         "other_failed": [f for f in d["failed"] if f != SPR] if d else [],
                         "condition12": cell.get("condition12")})
    return rows


def td_rows(data: dict) -> list[dict]:
    """Per law: the sample times that lose no seed (beyond one) against 2 ms, and those that do."""
    out = []
    for scen, law in data["laws"]:
        cells = sorted(data["sweeps"][scen]["td"]["cells"], key=lambda c: c["factor"])
        b = baseline(cells)
        out.append({"law": law, "ok": [c for c in cells if not _loses(c, b)],
                    "bad": [c for c in cells if _loses(c, b)]})
    return out


def abstract(data: dict) -> dict:
    """The Abstract's "no restrictive conditions on the design parameters": what the
    example meets of the conditions, where Gbar is (strictly) positive real, how often (12)
    holds per c, which factors keep the seeds, and the larger c that meet (12) yet lose seeds."""
    laws, sw = data["laws"], data["sweeps"]
    first = laws[0][0]
    gad, tt, cc = (sorted(sw[first][k]["cells"], key=lambda c: c["factor"]) for k in ("g_ad", "t", "c"))
    base = baseline(gad)["design"]
    pr_g = [c for c in gad if c["design"]["min_re_gbar"] > -1e-6]
    pr_t = [c for c in tt if c["design"]["min_re_gbar"] > -1e-6]
    c12 = {c["factor"]: c["condition12"]["holds_pct"] for c in cc if "condition12" in c}

    def kept(scen):
        """(cells that keep the seeds, cells) among the filter cells where Gbar is positive real."""
        k = n = 0
        for key in ("g_ad", "t"):
            cells = sw[scen][key]["cells"]
            b = baseline(cells)
            sel = [c for c in cells if c["design"]["min_re_gbar"] > -1e-6]
            k, n = k + sum(not _loses(c, b) for c in sel), n + len(sel)
        return k, n
    more = [f for f, v in c12.items() if c12.get(1.0) is not None and v >= c12[1.0] and f > 1]
    lost_more = {law: [f"{f:g}x" for f in more if _loses(next(c for c in sw[scen]["c"]["cells"] if c["factor"] == f),
                                                         baseline(sw[scen]["c"]["cells"]))] for scen, law in laws}
    return {"base": base, "other_fail": [f for f in base["failed"] if f != SPR],
            "spr_g": [f"{c['factor']:g}x" for c in gad if c["design"]["spr"]],
            "spr_t": [f"{c['factor']:g}x" for c in tt if c["design"]["spr"]],
            "pr": [f"G_ad {c['factor']:g}x" for c in pr_g] + [f"T {c['factor']:g}x" for c in pr_t],
            "zero0": all(c["design"]["gbar0"] == 0 for c in gad + tt),
            "c12": sorted(c12.items()), "c12_base": c12.get(1.0),
            "pr_kept": [(law, *kept(scen)) for scen, law in laws],
            "windows": {k: "; ".join(_window(sw[scen][k]["cells"], law) for scen, law in laws)
                        for k in ("g_ad", "t", "c", "gamma_phi", "td")},
            "lost_more": {law: v for law, v in lost_more.items() if v}}


def context(data: dict, figure: str = "figures/sensitivity.png") -> dict:
    """Everything templates/sensitivity.md.j2 states, from the study's data."""
    return {"data": data, "figure": figure, "begin": BEGIN, "end": END, "factors": FACTORS, "ratio": RMS_RATIO,
            "table": table_rows(data), "conclusions": conclusions(data), "td": td_rows(data),
            "confirm": [{**c, "shown": _shown(c["bag"])} for c in data.get("confirm", [])],
            "abstract": abstract(data), "spr": SPR}


def section(data: dict, figure: str = "figures/sensitivity.png") -> str:
    """The report's section: scope, figure, table, the two verdicts, the network runs."""
    from nnac_ros.report import render
    return render("sensitivity.md.j2", **context(data, figure))


def insert_section(report: Path, text: str, before: str = "## Observations beyond the paper") -> None:
    """Put ``text`` into ``report``: in place of an earlier version (between BEGIN and
    END), else before the heading ``before`` (else at the end)."""
    from nnac_ros.report import insert_section as insert
    insert(report, text, BEGIN, END, before)


def run(out: Path, seeds: int = SEEDS, jobs: int | None = None, scheduler: str | None = None,
        bags: Path | None = None, network: bool = True, progress=None) -> dict:
    """The study, its network confirmations, ``out/sensitivity.json`` and
    ``out/figures/sensitivity.png``; returns the data (:func:`section` renders it)."""
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    data = study(seeds, jobs, scheduler, progress=progress)
    data["compute_s"] = round(time.monotonic() - t0, 1)
    data["confirm"] = []
    (out / "sensitivity.json").write_text(json.dumps(data, indent=1))
    if network:
        data["confirm"] = confirm(data, Path(bags or Path("bags") / "reproduce"))
        (out / "sensitivity.json").write_text(json.dumps(data, indent=1))
    plot(data, out / "figures" / "sensitivity.png")
    return data


def main(argv=None) -> int:
    import argparse

    from nnac_ros.runtime.args import Parser, count
    from nnac_ros.studies.montecarlo import _scheduler_type
    ap = Parser(prog="python -m nnac_ros.report.sensitivity",
                description="The sensitivity study of the report: sweeps, network confirmations, figure, section.")
    ap.add_argument("--out", default="report", help="report directory (default: report/)")
    ap.add_argument("--seeds", type=count, default=SEEDS)
    ap.add_argument("--jobs", type=count, default=None)
    ap.add_argument("--scheduler", type=_scheduler_type, default=None, metavar="tcp://HOST:PORT")
    ap.add_argument("--bags", default=None, help="where the network runs' bags go (default: bags/reproduce/)")
    ap.add_argument("--no-network", dest="network", action="store_false", help="skip the network confirmations")
    ap.add_argument("--from-json", dest="from_json", default=None, metavar="JSON",
                    help="render the section from a study already computed (no runs)")
    ap.add_argument("--confirm", action="store_true",
                    help="with --from-json: run the network confirmations of that study again and rewrite "
                         "OUT/sensitivity.json")
    ap.add_argument("--json-only", dest="json_only", action="store_true",
                    help="print the study's table rows as JSON instead of writing the report")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.confirm and not args.from_json:
        ap.error("--confirm needs --from-json JSON (the study whose cells to confirm)")
    if args.from_json:
        data = json.loads(Path(args.from_json).read_text())
        if args.confirm:
            data["confirm"] = confirm(data, Path(args.bags or Path("bags") / "reproduce"))
            (out / "sensitivity.json").write_text(json.dumps(data, indent=1))
    else:
        from nnac_ros.runtime.progress import Progress
        with Progress("sensitivity", unit="run") as bar:
            data = run(out, args.seeds, args.jobs, args.scheduler, args.bags, args.network and not args.json_only,
                       progress=bar)
    if args.json_only:
        print(json.dumps(data["sweeps"], sort_keys=True))
        return 0
    report = out / "REPORT.md"
    if report.exists():
        insert_section(report, section(data))
        print(report)
    else:
        print(section(data))
    del argparse
    return 0


if __name__ == "__main__":
    sys.exit(main())
