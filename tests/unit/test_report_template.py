"""The report's template (nnac_ros/report/templates/report.md.j2) filled with a small
hand-made data structure of the shape nnac_ros.report.reproduce.report_data returns, and
``nnac reproduce --json``'s output (no runs: run_all is replaced)."""
import json
from argparse import Namespace

from nnac_ros.cli import reproduce as cli_reproduce
from nnac_ros.report import reproduce
from nnac_ros.report.offline import SWEEPS, TIMING_FORMS, TIMING_MODELS

AMPS = [0.4, 0.45, 1.0, 1.5]


def _metrics(diverged_at=None, rms=0.0074):
    return {"diverged": diverged_at is not None, "diverged_at": diverged_at, "rms_e_last5": rms,
            "max_abs_e_last5": 0.0106, "overshoot_pct": 1.5, "tv_u": 19.24, "tv_u_after5": 6.071,
            "max_abs_u": 2.5, "w_norm_max": 0.4845, "v_norm_max": 1.296, "phi_final": 1.473}


def _envelope(label, rates):
    return {"label": label, "amplitudes": [
        {"amplitude": a, "success_rate": s, "rms_e_last5_median": 0.01 if s else None,
         "tv_u_median": 11.0 if s else None, "diverged_at_median": None if s == 1.0 else 1.25}
        for a, s in zip(AMPS, rates)]}


def _carriers(slope_ad=0.26):
    return {"rms_delta": 0.515, "mean_delta": 0.1,
            "u_ad": {"slope": slope_ad, "corr": 0.9946, "rms_diff": 0.383, "mean": 0.0},
            "u_ad_minus_u_r": {"slope": 0.971, "corr": 0.99987, "rms_diff": 0.0171, "mean": 0.0},
            "minus_u_r": {"slope": 0.711, "corr": 0.99, "rms_diff": 0.2, "mean": 0.0}}


def _long():
    return {"windows": [{"t0": t, "t1": t + 5.0, "rms": 0.006 * (20 / max(t, 20)) ** 0.6, "amplitude": 0.008,
                         "period": 4.8} for t in range(0, 200, 5)],
            "power": 0.62, "power_resid": 0.019, "exp_rate": 0.0069, "exp_resid": 0.083, "amp_power": 0.63,
            "period_range": [4.75, 4.94], "fit_from": 20.0, "phi_end": 3.09, "diverged_at": None}


def data() -> dict:
    """A report's data: every run and study, made up."""
    diverging = {"linear": 1.34, "adaptive": 1.394, "linear-unmodelled": 1.5, "adaptive-unmodelled": 1.82,
                 "smc": 1.158, "smc-unmodelled": 1.284}
    runs = {name: {"metrics": _metrics(diverging.get(name)), "equal_to_simulator": True, "code": 0,
                   "rms_10_15": 0.009187, "rms_15_20": 0.007393} for name, _, _ in reproduce.RUNS}
    rates = {"smc alpha = 1, s' = z1": (1.0, 0.0, 0.0, 0.0), "robust, g bounded": (1.0, 1.0, 1.0, 0.0),
             "robust, g as printed": (1.0, 1.0, 0.95, 0.0)}
    offline = {
        "timing": [{"form": lab, "scenario": s, "timing": t, "perturb": p, "success_rate": 1.0, "seeds": 4,
                    "rms_median": 0.0074, "diverged_runs": []}
                   for s, lab in TIMING_FORMS for t, p, *_ in TIMING_MODELS],
        "envelopes": [_envelope(lab, rates.get(lab, (0.0,) * 4)) for lab, *_ in SWEEPS],
        "long": {"robust": _long(), "robust-paper": _long()},
        "levant": [{"scenario": s, "derivative": d, "alpha": a, "diverged_at": None if a == 3.0 else 1.2,
                    "rms_e_last5": 0.0006, "tv_u": 1.5e4}
                   for s in ("smc", "smc-unmodelled") for d in ("z1", "z0_dot") for a in (1.0, 3.0)],
        "ur_loop": {"scenario": "robust-paper", "seed": 10, "diverged_at": 1.296, "zeta_max": 5.0,
                    "zeta_over_at": 0.998, "zeta_steady": 2.3, "ur_max_last_03": 18.9, "ur_max_before": 2.3,
                    "bounded_diverged_at": None, "bounded_rms": 0.0059},
        "carriers": {"robust": _carriers(), "robust-paper": _carriers(0.189)},
        "versions": "Python 3, numpy 2, scipy 1", "seeds": 4, "sweep_seeds": 2}
    mc = [{"scenario": lab, "seeds": 4, "perturb": p, "success_rate": 0.75, "diverged_runs": [2],
           "rms_e_last5": {"n": 3, "median": 0.0073, "p5": 0.0063, "p95": 0.0084}, "tv_u": {"n": 3, "median": 21.0}}
          for _, p, _, lab in reproduce.MC]
    design = {"ok": False, "lines": ["[FAIL] Gbar = G T strictly positive real (16), (22)"], "min_re_gbar": -0.007135,
              "w_min_re_gbar": 0.309}
    d = {"bags": "bags/reproduce", "runs": runs,
         "robust_run": {"tv_first5": 13.17, "ur_max_first2": 5.082, "ur_max_last5": 0.6056, "carriers": _carriers()},
         "unmodelled_carriers": _carriers(0.131),
         "figures": {k: [f"figures/{k}/compare_error.png"] for k in ("3", "4", "5-7", "8", "9", "10", "fo")},
         "designs": {"robust": design, "first-order-robust": {**design, "ok": True}}, "montecarlo": mc,
         "offline": offline, "sensitivity": None, "design_comparison": None}
    d["claims"] = json.loads(json.dumps(reproduce.claims(d)))
    return d


def test_the_report_renders_every_section_with_its_numbers_and_verdicts():
    text = reproduce.render_report(data())
    lines = text.splitlines()
    heads = [ln for ln in lines if ln.startswith("#")]
    assert heads[0] == "# Reproduction of Mohammad-Hoseini, Farrokhi & Koshkouei, Section 5"
    for h in ("## Runs", "## The paper's claims", "## Design check of the paper's controller (`nnac design`)",
              "## Robustness envelope over the step amplitude (offline, `nnac sweep`)",
              "## Network timing faults (offline, `nnac montecarlo --stale/--outage`)",
              "## The Levant comparison: alpha and the derivative estimate (offline)",
              "## A second plant, of relative degree 1", "## Observations beyond the paper"):
        assert h in heads, h
    assert [h[:6] for h in heads if h.startswith("### ")] == [f"### {i}." for i in range(1, 8)]
    assert "| linear | 1.34 | 0.0074 | 0.0106 | 1.5 | 19.24 | 6.071 | 2.5 | bit-identical |" in lines
    assert "**Partly.** With the paper's parameters the loop is not almost unstable" in text      # claim 1
    assert "**Does not hold.** uL + u_ad: diverges at t = 1.394 s.  " in lines                  # claim 2, md break
    assert "its period stays 4.75-4.94 s" in text and "RMS(e) ~ t^-0.62" in text
    assert "**Partly.** u_ad alone follows Delta in shape" in text                               # claim 3
    assert "| robust | 0.260 | 0.9946 | 0.383 | 0.971 | 0.99987 | 0.0171 | 0.711 | 0.515 |" in lines
    assert "**Holds.** TV(u) over the first 5 s = 13.17, over the remaining 15 s = 6.071" in text  # claim 4
    assert "with s' = z1 it tracks up to amplitude 0.4" in text and "diverges from 0.45 up" in text  # claim 7
    assert "nominal plant, s' = z1: alpha in {3}" in text
    assert "| robust | ±0 % | 4 | 75 % | 0.0073 [0.0063, 0.0084] | 21 | 2 |" in lines
    assert "| 1.5 | 0 % | 0 % | 0 % | 0 % | 0 % | 0 % | 0 % | 0 % |" in lines
    assert "- **robust, g as printed**: every seed tracks up to amplitude 0.45; first failures at 1 (95 % success)" \
        in text
    assert "| robust, g as printed | 100 % | 100 % | 100 % | 100 % | 100 % | 100 % |" in lines
    assert "Stale steps at these rates change no form's success rate." in text
    assert "the nominal seed-10 run diverges at t = 1.296 s" in text
    assert "![compare_error](figures/3/compare_error.png)" in lines
    assert text.endswith("the node-network issue for the measured fresh-u rates.\n\n")
    assert "<!-- begin:" not in text                   # no sensitivity or design section without their data


def test_a_verdict_that_changes_changes_its_word():
    d = data()
    d["runs"]["linear"]["metrics"].update(diverged=False, diverged_at=None)
    d["runs"]["robust-unmodelled"]["metrics"]["rms_e_last5"] = 0.5
    d["claims"] = reproduce.claims(d)
    text = reproduce.render_report(d)
    assert "**Holds.** It oscillates." in text
    assert "**Does not hold.** robust: RMS(e) last 5 s = 0.5;" in text


def test_json_prints_the_reports_data(monkeypatch, tmp_path, capsys):
    made = data()
    monkeypatch.setattr(reproduce, "run_all", lambda *a, **k: {"made": True})
    monkeypatch.setattr(reproduce, "report_data", lambda raw: made if raw == {"made": True} else None)
    args = Namespace(out=str(tmp_path), seeds=4, jobs=1, bags=None, samples=False, json=True)
    assert cli_reproduce.cmd_reproduce(args) == 0
    got = json.loads(capsys.readouterr().out)
    assert set(got) == {"bags", "runs", "robust_run", "unmodelled_carriers", "figures", "designs", "montecarlo",
                        "offline", "sensitivity", "design_comparison", "claims"}
    assert got["claims"]["1"]["verdict"] is None and got["claims"]["4"]["verdict"] is True
    assert (tmp_path / "REPORT.md").read_text() == reproduce.render_report(got)        # the JSON renders the report
    assert json.loads((tmp_path / "metrics.json").read_text())["runs"]["robust"]["tv_u"] == 19.24
