"""The report's section "The paper's design and one that satisfies its conditions"
(issue 20): the paper's Section 5 design (``robust``), which fails SPR (22), against the
synthesized design ``robust-synth`` (``nnac design --synthesize --relative-degree 2 --c 2
--bandwidth 3``), which passes every condition, and, to tell the conditions from the
design, the paper's design with its integrator moved off the origin
(``D_L = s^2 + 7 s + 0.5``: passes too).  For each: the design check, one 20 s lockstep
run of the node network (unit step: RMS(e) last 5 s, TV(u)), Monte Carlo over 100 weight
seeds nominal and with +-20 % plant perturbations, and the amplitude envelope; one
realtime network run of the synthesized design; and a synthesized design for relative
degree 3 (the lagged aeropendulum of examples/nnac_example_plants) through the network.

Data: :func:`study`; Markdown: :func:`section`.  ``python -m nnac_ros.report_design``
computes it, writes ``report/design.json`` and prints the section (``--from-json`` renders
a study already computed).
"""
from __future__ import annotations

import json
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path

#: the designs compared: label, scenario, overrides
DESIGNS = (
    ("paper (Section 5)", "robust", ()),
    ("paper, D_L = s^2 + 7 s + 0.5", "robust", ("controller_node.nl_den=[1.0, 7.0, 0.5]",)),
    ("synthesized (robust-synth)", "robust-synth", ()),
)
SEEDS = 100
ENVELOPE_SEEDS = 10
AMPLITUDES = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2, 1.5, 2.0, 3.0)
PERTURB = 0.2
REALTIME_S = 10.0
#: the relative-degree-3 case: the example plug-in's lagged aeropendulum (c = b / T_m = 10),
#: synthesized at w_b = 2 rad/s, with the example's tuning of the robust term
R3 = {"plant": "nnac_example_plants.plants:LaggedAeroPendulum", "c": 10.0, "bandwidth": 2.0,
      "sets": ("controller_node.gamma_phi=0.001", "controller_node.epsilon=5.0")}
EXAMPLE_SRC = Path(__file__).resolve().parents[1] / "examples" / "nnac_example_plants"
BEGIN = "<!-- begin: design comparison (nnac_ros/report_design.py) -->"
END = "<!-- end: design comparison -->"


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


@contextmanager
def _example_on_path():
    """The example plug-in package's source on sys.path and PYTHONPATH (for the nodes),
    unless it is installed."""
    try:
        import nnac_example_plants  # noqa: F401
        yield
        return
    except ImportError:
        pass
    saved = os.environ.get("PYTHONPATH")
    sys.path.insert(0, str(EXAMPLE_SRC))
    os.environ["PYTHONPATH"] = os.pathsep.join([str(EXAMPLE_SRC)] + ([saved] if saved else []))
    try:
        yield
    finally:
        sys.path.remove(str(EXAMPLE_SRC))
        if saved is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = saved


def _network(scen, overrides, bag: Path, mode: str = "lockstep", duration: float | None = None) -> dict:
    """One run of the node network: its code, metrics from the bag, realtime timing and,
    in lockstep, whether it equals ``nnac sim`` (y and u bit for bit)."""
    import shutil

    import numpy as np

    from .analysis import analyze, load_run
    from .core import Scenario, simulate
    from .launch import Launcher
    if bag.exists():
        shutil.rmtree(bag)
    res = Launcher(Scenario.load(scen, list(overrides)), mode, duration, bag=str(bag)).run()
    out = {"code": res.code, "reason": res.reason, "mode": mode, "bag": str(bag)}
    if res.code not in (0, 3):
        return out
    m = analyze(bag)
    out.update({k: m.get(k) for k in ("rms_e_last5", "tv_u", "diverged", "diverged_at", "max_abs_u", "duration")})
    out["timing"] = {k: res.summary.get(k) for k in ("fresh_pct", "longest_stale_run", "sampling_error_p99_ms",
                                                     "latency_p99_ms") if k in res.summary}
    if mode == "lockstep":
        run, sim = load_run(bag), simulate(Scenario.load(scen, list(overrides)), duration)
        n = sim.steps
        out["equal_to_simulator"] = bool(run.y.size >= n and np.array_equal(run.y[:n], sim.y[:n])
                                         and np.array_equal(run.u[:n], sim.u[:n]))
    return out


def _check(scen, overrides) -> dict:
    import numpy as np

    from .core import Scenario
    from .core.design import check_design, spr_certificate
    p = Scenario.load(scen, list(overrides)).params()["controller_node"]
    rep, cert = check_design(p), spr_certificate(p)
    return {"ok": rep.ok and cert.ok, "failed": rep.failed() + ([] if cert.ok else [cert.name]),
            "min_re_gbar": rep.min_re_gbar, "w_min_re_gbar": rep.w_min_re_gbar,
            "gbar0": float(np.polyval(np.polymul(np.polymul(p["nl_den"], p["nad_num"]), p["t_num"]), 0.0)
                           / np.polyval(np.polymul(p["nad_den"], p["nl_num"]), 0.0)),
            "design": {k: list(p[k]) for k in ("nl_num", "nl_den", "nad_num", "nad_den", "t_num")}}


def study(seeds: int = SEEDS, jobs: int | None = None, bags: Path | None = None, network: bool = True,
          envelope_seeds: int = ENVELOPE_SEEDS, cache: dict | None = None) -> dict:
    """Every figure of the section.  ``cache``: Monte Carlo summaries already computed,
    keyed ``(scenario, perturbation, overrides, timing label, seeds)`` as in
    :mod:`nnac_ros.reproduce` (the same runs give the same rows)."""
    from .montecarlo import montecarlo
    from .studies import TimingSpec
    from .sweep import sweep
    bags = Path(bags) if bags is not None else Path("bags") / "reproduce"
    bags.mkdir(parents=True, exist_ok=True)
    cache = {} if cache is None else cache
    t0 = time.monotonic()
    rows = []
    for i, (label, scen, ov) in enumerate(DESIGNS):
        _say(f"design comparison: {label}")
        row = {"label": label, "scenario": scen, "overrides": list(ov), "check": _check(scen, ov), "mc": {}}
        for pert in (0.0, PERTURB):
            key = (scen, pert, tuple(ov), TimingSpec().label(), seeds)
            s = cache.get(key) or montecarlo(scen, seeds, pert, jobs, list(ov))
            row["mc"][str(pert)] = {k: v for k, v in s.items() if k != "runs"}
        env = sweep(scen, list(AMPLITUDES), envelope_seeds, 0.0, jobs, list(ov), label=label)
        row["envelope"] = env["amplitudes"]
        if network:
            row["lockstep"] = _network(scen, ov, bags / f"design-{i}-lockstep")
        rows.append(row)
    data = {"seeds": seeds, "envelope_seeds": envelope_seeds, "perturb": PERTURB, "amplitudes": list(AMPLITUDES),
            "designs": rows}
    if network:
        _say("design comparison: realtime run of robust-synth")
        data["realtime"] = _network("robust-synth", (), bags / "design-synth-realtime", "realtime", REALTIME_S)
    data["r3"] = r3_case(bags, network)
    data["compute_s"] = round(time.monotonic() - t0, 1)
    return data


def r3_case(bags: Path, network: bool = True) -> dict:
    """The synthesized relative-degree-3 design of the lagged aeropendulum: its choices, the
    check, 5 seeds offline and one 20 s lockstep network run."""
    import tempfile

    from .core import Scenario, simulate
    from .core.synth import scenario_text, synthesize
    with _example_on_path():
        syn = synthesize(3, R3["c"], R3["bandwidth"])
        text = scenario_text(syn, R3["plant"], R3["sets"])
        with tempfile.TemporaryDirectory() as d:
            f = Path(d) / "synth-r3.yaml"
            f.write_text(text)
            chk = _check(str(f), ())
            offline = [simulate(Scenario.load(str(f), [f"controller_node.seed={s}"])).metrics for s in range(5)]
            # the same design with Section 5's robust-term tuning, and with the adaptive law alone
            f0 = Path(d) / "synth-r3-section5.yaml"
            f0.write_text(scenario_text(syn, R3["plant"]))
            section5 = {mode: [simulate(Scenario.load(str(f0), [f"controller_node.seed={s}",
                                                                 f"controller_node.mode={mode}"])).metrics
                               for s in range(3)] for mode in ("robust", "adaptive")}
            net = _network(str(f), (), Path(bags) / "design-r3-lockstep") if network else None
    return {"check": chk, "choices": [c.line() for c in syn.choices], "sets": list(R3["sets"]),
            "plant": R3["plant"], "bandwidth": R3["bandwidth"], "c": R3["c"],
            "offline": [{k: m.get(k) for k in ("rms_e_last5", "tv_u", "diverged")} for m in offline],
            "section5": {mode: [{k: m.get(k) for k in ("rms_e_last5", "tv_u", "diverged")} for m in ms]
                         for mode, ms in section5.items()},
            "lockstep": net}


# -- Markdown ---------------------------------------------------------------------------

def _g(v, nd=3) -> str:
    return "-" if v is None else f"{v:.{nd}g}"


def _pct(x) -> str:
    return f"{100 * x:.0f} %"


def _poly(d: dict, which: str) -> str:
    des = d["check"]["design"]
    num, den = (des["nl_num"], des["nl_den"]) if which == "nl" else (des["nad_num"], des["nad_den"])
    return f"{[round(v, 4) for v in num]}/{[round(v, 4) for v in den]}"


def _edge(env: list) -> tuple:
    """(largest amplitude below the first with a divergence at which every run tracked,
    the first amplitude with a divergence)."""
    amps = sorted(env, key=lambda a: a["amplitude"])
    fail = next((a["amplitude"] for a in amps if a["success_rate"] < 1.0), None)
    ok = [a["amplitude"] for a in amps if a["success_rate"] == 1.0 and (fail is None or a["amplitude"] < fail)]
    return (ok[-1] if ok else None), fail


def _n_div(ms: list) -> int:
    return sum(bool(m["diverged"]) for m in ms)


def verdict(data: dict) -> str:
    """Does satisfying the conditions change what the controller does?  Read from the figures."""
    paper, fixed, synth = data["designs"]

    def mc(d, p):
        return d["mc"][str(p)]

    def ratio(a, b, k):
        return (a[k]["median"] / b[k]["median"]) if a[k].get("n") and b[k].get("n") else None

    r_fix = ratio(mc(fixed, 0.0), mc(paper, 0.0), "rms_e_last5")
    r_syn = ratio(mc(synth, 0.0), mc(paper, 0.0), "rms_e_last5")
    tv_syn = ratio(mc(synth, 0.0), mc(paper, 0.0), "tv_u")
    e_p, e_s = _edge(paper["envelope"]), _edge(synth["envelope"])
    ok = f"success {{}} / {{}} (nominal / ±{100 * PERTURB:.0f} %)"
    if r_fix is not None and 0.9 <= r_fix <= 1.1:
        t = ("**Verdict.** Satisfying the conditions by itself does not change what the controller does: moving the "
             "integrator of D_L off the origin (s^2 + 7 s + 0.5) makes the paper's design pass every condition, and "
             f"its median RMS(e) is {_g(r_fix)} times the paper's, ")
    else:
        t = ("**Verdict.** Moving the integrator of D_L off the origin (s^2 + 7 s + 0.5) makes the paper's design "
             f"pass every condition and changes its median RMS(e) by a factor {_g(r_fix)}; ")
    t += (ok.format(_pct(mc(fixed, 0.0)["success_rate"]), _pct(mc(fixed, PERTURB)["success_rate"]))
          + f" against {_pct(mc(paper, 0.0)['success_rate'])} / {_pct(mc(paper, PERTURB)['success_rate'])}.  ")
    t += (f"The synthesized design is a different controller (N_L/D_L = {_poly(synth, 'nl')}, G_ad = "
          f"{_poly(synth, 'nad')} against the paper's {_poly(paper, 'nl')} and {_poly(paper, 'nad')}): its median "
          f"RMS(e) is {_g(r_syn)} times the paper's and its median TV(u) {_g(tv_syn)} times, "
          + ok.format(_pct(mc(synth, 0.0)["success_rate"]), _pct(mc(synth, PERTURB)["success_rate"]))
          + f"; every run tracks up to a step of {_g(e_s[0])} (first divergence at {_g(e_s[1])}) against "
          f"{_g(e_p[0])} ({_g(e_p[1])}) for the paper's.  ")
    t += ("What the conditions buy is the proof: with Gbar SPR the Kalman-Yakubovich lemma (24)-(25) and the "
          "stability theorem apply to the design that runs; for the paper's design they do not.\n")
    return t


def section(data: dict) -> str:
    """The report's section (Markdown)."""
    D = data["designs"]
    L = [BEGIN, "## The paper's design and one that satisfies its conditions\n",
         ("The paper's example fails its own SPR condition (22): G of (16) has D_L in its numerator and "
          "D_L = s (s + 7), so Gbar(0) = 0 and no N_ad or T can make Gbar SPR while D_L keeps the integrator.  "
          "`nnac design --synthesize --relative-degree 2 --c 2 --bandwidth 3` (nnac_ros/core/synth.py) gives a design "
          "that passes every condition `nnac design --strict` checks and the grid-free SPR certificate; it is "
          "packaged as `robust-synth`, each choice's reason in the file.  A third column moves only the paper's "
          "integrator, D_L = s^2 + 7 s + 0.5.  Scope: the paper's plant without x3, unit step through "
          f"2/(s^2 + 1.6 s + 2), 20 s; Monte Carlo {data['seeds']} weight seeds (0..{data['seeds'] - 1}), nominal and "
          f"with every plant coefficient scaled by U[{1 - data['perturb']:g}, {1 + data['perturb']:g}]; envelope "
          f"{data['envelope_seeds']} seeds per amplitude; network runs lockstep, 20 s, seed 0.\n"),
         "| | " + " | ".join(d["label"] for d in D) + " |",
         "|---|" + "---|" * len(D)]

    def row(name, f):
        L.append(f"| {name} | " + " | ".join(f(d) for d in D) + " |")
    row("N_L / D_L", lambda d: f"{d['check']['design']['nl_num']} / {d['check']['design']['nl_den']}")
    row("N_ad / D_ad", lambda d: f"{d['check']['design']['nad_num']} / {d['check']['design']['nad_den']}")
    row("T", lambda d: str(d["check"]["design"]["t_num"]))
    row("conditions", lambda d: "all pass" if d["check"]["ok"] else "fails: " + "; ".join(d["check"]["failed"]))
    row("min Re Gbar(jw) (at w)", lambda d: f"{_g(d['check']['min_re_gbar'], 4)} ({_g(d['check']['w_min_re_gbar'])} "
                                            "rad/s)")
    row("Gbar(0)", lambda d: _g(d["check"]["gbar0"], 4))
    if all("lockstep" in d for d in D):
        row("network, lockstep: RMS(e) last 5 s", lambda d: _g(d["lockstep"].get("rms_e_last5")))
        row("network, lockstep: TV(u)", lambda d: _g(d["lockstep"].get("tv_u")))
        row("network == nnac sim (y, u bit for bit)", lambda d: str(d["lockstep"].get("equal_to_simulator")))
    for p in ("0.0", str(data["perturb"])):
        tag = "nominal" if p == "0.0" else f"±{100 * float(p):.0f} %"
        row(f"Monte Carlo {tag}: success", lambda d, p=p: _pct(d["mc"][p]["success_rate"])
            + (f" (diverged: seed {', '.join(map(str, d['mc'][p]['diverged_runs'][:6]))})"
               if 0 < len(d["mc"][p]["diverged_runs"]) <= 6 else ""))
        row(f"Monte Carlo {tag}: RMS(e) last 5 s median [p5, p95]",
            lambda d, p=p: (f"{_g(d['mc'][p]['rms_e_last5']['median'])} [{_g(d['mc'][p]['rms_e_last5']['p5'])}, "
                       f"{_g(d['mc'][p]['rms_e_last5']['p95'])}]") if d["mc"][p]["rms_e_last5"].get("n") else "-")
        row(f"Monte Carlo {tag}: TV(u) median", lambda d, p=p: _g(d["mc"][p]["tv_u"].get("median")))
    row("envelope: every run tracks up to (first divergence at)",
        lambda d: f"{_g(_edge(d['envelope'])[0])} ({_g(_edge(d['envelope'])[1])})")
    L.append("")
    amps = data["amplitudes"]
    L += ["Amplitude envelope (offline, success rate / median RMS(e) last 5 s):\n",
          "| step amplitude | " + " | ".join(d["label"] for d in D) + " |", "|---|" + "---|" * len(D)]
    for a in amps:
        cells = []
        for d in D:
            c = next(x for x in d["envelope"] if abs(x["amplitude"] - a) < 1e-12)
            cells.append(f"{_pct(c['success_rate'])} / {_g(c['rms_e_last5_median'])}")
        L.append(f"| {a:g} | " + " | ".join(cells) + " |")
    L.append("")
    rt = data.get("realtime")
    if rt:
        tm = rt.get("timing", {})
        L.append(f"Realtime, `robust-synth`, {REALTIME_S:g} s, one run: "
                 + (f"RMS(e) last 5 s {_g(rt.get('rms_e_last5'))} (t = {REALTIME_S - 5:g}-{REALTIME_S:g} s, not the "
                    f"15-20 s of the rows above), TV(u) {_g(rt.get('tv_u'))}, "
                    f"{'diverged' if rt.get('diverged') else 'no divergence'}; fresh u {_g(tm.get('fresh_pct'), 4)} % "
                    f"of steps, longest stale run {tm.get('longest_stale_run')}, sampling error p99 "
                    f"{_g(tm.get('sampling_error_p99_ms'))} ms" if rt["code"] in (0, 3) else
                    f"the run failed ({rt['reason']})")
                 + ".  One run on a machine shared with other work: the timing figures are noisy.\n")
    r3 = data["r3"]
    off = r3["offline"]
    rms = [m["rms_e_last5"] for m in off if m["rms_e_last5"] is not None]
    net = r3.get("lockstep")
    check = "all conditions pass" if r3["check"]["ok"] else "FAILS " + "; ".join(r3["check"]["failed"])
    L += ["### Relative degree 3\n",
          (f"`nnac design --synthesize --relative-degree 3 --c {r3['c']:g} --bandwidth {r3['bandwidth']:g} --plant "
           f"{r3['plant']}` " + " ".join(f"`--set {s}`" for s in r3["sets"])
           + f": the lagged aeropendulum of `examples/nnac_example_plants` (y''' = b(x, u), db/du = 10 (1 + |u|)).  "
           f"Design check: {check}.  "
           "The choices:\n"),
          "```", *r3["choices"], "```\n",
          (f"Unit step (1 rad), 20 s, offline, seeds 0-{len(off) - 1}: "
           f"{sum(not m['diverged'] for m in off)}/{len(off)} track, RMS(e) last 5 s {_g(min(rms))}-{_g(max(rms))}"
           + (f"; through the network (lockstep, seed 0): RMS(e) last 5 s {_g(net.get('rms_e_last5'))}, TV(u) "
              f"{_g(net.get('tv_u'))}, equal to `nnac sim`: {net.get('equal_to_simulator')}"
              if net and net["code"] in (0, 3)
              else (f"; the network run failed ({net['reason']})" if net else ""))
           + ".  The `--set` values are the example's tuning of the robust term (its scenario "
             "aeropendulum-lag-robust): with Section 5's gamma_phi = 0.1 and eps = 0.9 the same design diverges in "
             f"{_n_div(r3['section5']['robust'])} of {len(r3['section5']['robust'])} seeds offline (robust law) and "
             f"in {_n_div(r3['section5']['adaptive'])} of {len(r3['section5']['adaptive'])} with the adaptive law "
             "alone (uL + u_ad, no uR): the design conditions do not cover the robust term's learning rate.\n"),
          verdict(data), END]
    return "\n".join(L) + "\n"


def insert_section(report: Path, text: str, before: str = "## Observations beyond the paper") -> None:
    """Put ``text`` into ``report``: in place of an earlier version, else before ``before``."""
    doc = report.read_text()
    if BEGIN in doc and END in doc:
        a, b = doc.index(BEGIN), doc.index(END) + len(END)
        doc = doc[:a] + text.rstrip("\n") + doc[b:]
    elif before in doc:
        i = doc.index(before)
        doc = doc[:i] + text + "\n" + doc[i:]
    else:
        doc = doc.rstrip("\n") + "\n\n" + text
    report.write_text(doc)


def main(argv=None) -> int:
    from .cliargs import Parser, count
    ap = Parser(prog="python -m nnac_ros.report_design", description="The report's design comparison section.")
    ap.add_argument("--out", default="report", help="report directory (default: report/)")
    ap.add_argument("--seeds", type=count, default=SEEDS)
    ap.add_argument("--envelope-seeds", type=count, default=ENVELOPE_SEEDS)
    ap.add_argument("--jobs", type=count, default=None)
    ap.add_argument("--bags", default=None, help="where the network runs' bags go (default: bags/reproduce/)")
    ap.add_argument("--no-network", dest="network", action="store_false")
    ap.add_argument("--from-json", dest="from_json", default=None, metavar="JSON")
    ap.add_argument("--insert", action="store_true", help="put the section into OUT/REPORT.md")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.from_json:
        data = json.loads(Path(args.from_json).read_text())
    else:
        data = study(args.seeds, args.jobs, args.bags, args.network, args.envelope_seeds)
        out.mkdir(parents=True, exist_ok=True)
        (out / "design.json").write_text(json.dumps(data, indent=1))
    text = section(data)
    if args.insert and (out / "REPORT.md").exists():
        insert_section(out / "REPORT.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
