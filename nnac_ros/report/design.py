"""The report's section "The paper's design and one that satisfies its conditions":
the paper's Section 5 design (``robust``), which fails SPR (22), against the
synthesized design ``robust-synth`` (``nnac design --synthesize --relative-degree 2 --c 2
--bandwidth 3``), which passes every condition, and, to tell the conditions from the
design, the paper's design with its integrator moved off the origin
(``D_L = s^2 + 7 s + 0.5``: passes too).  For each: the design check, one 20 s lockstep
run of the node network (unit step: RMS(e) last 5 s, TV(u)), Monte Carlo over 100 weight
seeds nominal and with +-20 % plant perturbations, and the amplitude envelope; one
realtime network run of the synthesized design; and a synthesized design for relative
degree 3 (the lagged aeropendulum of examples/nnac_example_plants) through the network.

Data: :func:`study`; Markdown: :func:`section`.  ``python -m nnac_ros.report.design``
computes it, writes ``report/design.json`` and prints the section (``--from-json`` renders
a study already computed).
"""
from __future__ import annotations

import json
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
BEGIN = "<!-- begin: design comparison (nnac_ros/report/design.py) -->"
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
    from nnac_ros.core.plugins import on_python_path
    with on_python_path(EXAMPLE_SRC):
        yield


def _network(scen, overrides, bag: Path, mode: str = "lockstep", duration: float | None = None) -> dict:
    """One run of the node network: its code, metrics from the bag, realtime timing and,
    in lockstep, whether it equals ``nnac sim`` (y and u bit for bit)."""
    import shutil

    import numpy as np

    from nnac_ros.analysis.runs import analyze, load_run
    from nnac_ros.core import Scenario, simulate
    from nnac_ros.ros.launch import Launcher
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

    from nnac_ros.core import Scenario
    from nnac_ros.core.design import check_design, spr_certificate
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
    :mod:`nnac_ros.report.reproduce` (the same runs give the same rows)."""
    from nnac_ros.studies.montecarlo import montecarlo
    from nnac_ros.studies.runner import TimingSpec
    from nnac_ros.studies.sweep import sweep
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

    from nnac_ros.core import Scenario, simulate
    from nnac_ros.core.synth import scenario_text, synthesize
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


# -- Markdown (templates/design.md.j2 of nnac_ros.report) -------------------------------

def _edge(env: list) -> tuple:
    """(largest amplitude below the first with a divergence at which every run tracked,
    the first amplitude with a divergence)."""
    amps = sorted(env, key=lambda a: a["amplitude"])
    fail = next((a["amplitude"] for a in amps if a["success_rate"] < 1.0), None)
    ok = [a["amplitude"] for a in amps if a["success_rate"] == 1.0 and (fail is None or a["amplitude"] < fail)]
    return (ok[-1] if ok else None), fail


def _ratio(a: dict, b: dict, key: str) -> float | None:
    """Median ``key`` of Monte Carlo summary a over b's."""
    return (a[key]["median"] / b[key]["median"]) if a[key].get("n") and b[key].get("n") else None


def conditions_alone_change_nothing(data: dict) -> bool:
    """The verdict: satisfying the conditions by itself (the paper's design with its
    integrator moved) leaves the median RMS(e) within 10 % of the paper's design's."""
    paper, fixed, _ = data["designs"]
    r = _ratio(fixed["mc"]["0.0"], paper["mc"]["0.0"], "rms_e_last5")
    return r is not None and 0.9 <= r <= 1.1


def context(data: dict) -> dict:
    """Everything templates/design.md.j2 states, from the study's data."""
    paper, fixed, synth = data["designs"]
    nominal = {d["label"]: d["mc"]["0.0"] for d in data["designs"]}
    r3 = data["r3"]
    return {"data": data, "begin": BEGIN, "end": END, "realtime_s": REALTIME_S, "perturb": PERTURB,
            "edges": [_edge(d["envelope"]) for d in data["designs"]],
            "r_fix": _ratio(nominal[fixed["label"]], nominal[paper["label"]], "rms_e_last5"),
            "r_syn": _ratio(nominal[synth["label"]], nominal[paper["label"]], "rms_e_last5"),
            "tv_syn": _ratio(nominal[synth["label"]], nominal[paper["label"]], "tv_u"),
            "same": conditions_alone_change_nothing(data),
            "r3_rms": [m["rms_e_last5"] for m in r3["offline"] if m["rms_e_last5"] is not None],
            "r3_diverged": {k: sum(bool(m["diverged"]) for m in ms) for k, ms in [("offline", r3["offline"]),
                                                                                   *r3["section5"].items()]}}


def section(data: dict) -> str:
    """The report's section (Markdown)."""
    from nnac_ros.report import render
    return render("design.md.j2", **context(data))


def insert_section(report: Path, text: str, before: str = "## Observations beyond the paper") -> None:
    """Put ``text`` into ``report``: in place of an earlier version, else before ``before``."""
    from nnac_ros.report import insert_section as insert
    insert(report, text, BEGIN, END, before)


def main(argv=None) -> int:
    from nnac_ros.runtime.args import Parser, count
    ap = Parser(prog="python -m nnac_ros.report.design", description="The report's design comparison section.")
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
