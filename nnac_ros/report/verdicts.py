"""The verdicts of the report, one small function per claim of the paper, and the
figures read off the studies that the report's sentences state (amplitude edges,
windows of the long run, seed sets).  Every function takes the JSON data of
:func:`nnac_ros.report.reproduce.report_data` (or a part of it) and returns plain values; a
verdict is True (holds), False (does not hold) or None (partly).
"""
from __future__ import annotations

#: claim 3: a signal "follows" Delta in size when its least-squares slope on Delta is
#: within this of 1, in shape when its correlation with Delta is at least FOLLOWS_CORR
FOLLOWS_SLOPE = 0.2
FOLLOWS_CORR = 0.9
#: claim 6: the RMS(e) over the last 5 s below which the unmodelled loop "compensates"
COMPENSATES_RMS = 0.02


# -- lookups -----------------------------------------------------------------------------

def window(long: dict, t0: float) -> dict:
    """The window of a long run that starts nearest ``t0``."""
    return min(long["windows"], key=lambda r: abs(r["t0"] - t0))


def envelope(off: dict, label: str) -> dict:
    return next(e for e in off["envelopes"] if e["label"] == label)


def edge(env: dict) -> tuple:
    """(largest amplitude below the first failing one at which every run tracked,
    smallest amplitude at which some run diverged): their rows, or None."""
    amps = sorted(env["amplitudes"], key=lambda a: a["amplitude"])
    fail = next((a for a in amps if a["success_rate"] < 1.0), None)
    ok = [a for a in amps if a["success_rate"] == 1.0 and (fail is None or a["amplitude"] < fail["amplitude"])]
    return (ok[-1] if ok else None), fail


def at(env: dict, amplitude: float) -> dict | None:
    return next((a for a in env["amplitudes"] if abs(a["amplitude"] - amplitude) < 1e-12), None)


def timing_cells(off: dict) -> dict:
    """The network timing table as ``{form: {timing: row}}``."""
    by: dict = {}
    for x in off["timing"]:
        by.setdefault(x["form"], {})[x["timing"]] = x
    return by


# -- one verdict per claim ---------------------------------------------------------------

def claim1(linear: dict):
    """Fig. 3, "almost unstable": partly when the linear loop diverges (it is unstable),
    holds when it only oscillates."""
    return None if linear["diverged"] else True


def claim2_adaptive(adaptive: dict) -> bool:
    """Fig. 4, uL + u_ad "leaves a tracking error": it must at least stay bounded."""
    return not adaptive["diverged"]


def claim2_robust(long: dict):
    """Fig. 4, uL + u_ad + uR "gives asymptotic tracking": holds when the long run does
    not diverge, its last window's RMS(e) is below half the 20 s window's and the fitted
    power of the decay is positive; partly otherwise (it tracks within 20 s)."""
    w20, wend = window(long, 20), long["windows"][-1]
    return True if long["diverged_at"] is None and wend["rms"] < 0.5 * w20["rms"] and long["power"] > 0 else None


def follows(carrier: dict):
    """Claim 3 for one signal against Delta: holds in size (slope near 1, correlated),
    partly in shape only (correlated), does not hold otherwise."""
    if carrier["corr"] < FOLLOWS_CORR:
        return False
    return True if abs(carrier["slope"] - 1.0) <= FOLLOWS_SLOPE else None


def claim3(carriers: dict) -> tuple:
    """Fig. 5, "u_ad follows Delta": (u_ad alone, u_ad - uR) from :func:`follows`."""
    return follows(carriers["u_ad"]), follows(carriers["u_ad_minus_u_r"])


def claim4(tv_first5: float, tv_after5: float) -> bool:
    """Fig. 6, chattering at the start, smooth afterwards: less TV(u) over the last 15 s
    than over the first 5 s."""
    return bool(tv_after5 < tv_first5)


def claim5(robust: dict) -> bool:
    """Fig. 7, the weights stay bounded: the run did not diverge and its weight norms
    are finite."""
    return not robust["diverged"] and all(robust[k] is not None and robust[k] < float("inf")
                                          for k in ("w_norm_max", "v_norm_max"))


def claim6(robust_unmodelled: dict) -> bool:
    """Fig. 8, the robust law compensates the unmodelled state: no divergence and
    RMS(e) over the last 5 s below COMPENSATES_RMS."""
    return bool(not robust_unmodelled["diverged"] and robust_unmodelled["rms_e_last5"] < COMPENSATES_RMS)


def claim7(smc1: dict, smc3: dict, alpha1_edge) -> tuple:
    """Figs. 9-10, both controllers track the unit step: (with the paper's alpha = 1,
    for the steps below alpha = 1's envelope edge (None when there is none), with
    alpha = 3)."""
    return not smc1["diverged"], (True if alpha1_edge is not None else None), not smc3["diverged"]


# -- the figures the sentences state -----------------------------------------------------

def linear_scope(off: dict) -> dict:
    """Claim 1's scope: the amplitudes of the linear loop's envelope, and those at which
    it stayed bounded."""
    amps = envelope(off, "linear")["amplitudes"]
    return {"all_diverge": all(x["success_rate"] == 0.0 for x in amps),
            "amplitudes": [x["amplitude"] for x in amps],
            "bounded": [x["amplitude"] for x in amps if x["success_rate"] == 1.0]}


def unmodelled_scope(off: dict) -> list:
    """Claim 6's scope: (form, plant, success rate) of the unmodelled rows of the timing table."""
    by = timing_cells(off)
    return [(form, "nominal plant" if t == "none" else "±20 % plant", by[form][t]["success_rate"])
            for form in ("robust-unmodelled, g bounded", "robust-unmodelled, g as printed")
            for t in ("none", "±20 % plant, nominal timing") if t in by.get(form, {})]


def long_figures(off: dict) -> dict:
    """Claim 2: the windows of the long runs the sentence names."""
    lg, lp = off["long"]["robust"], off["long"]["robust-paper"]
    return {"w20": window(lg, 20), "w100": window(lg, 100), "wend": lg["windows"][-1],
            "p20": window(lp, 20), "pend": lp["windows"][-1], "verdict": claim2_robust(lg)}


def levant_alphas(off: dict) -> dict:
    """Claim 7: the alphas that track the unit step, per scenario and derivative estimate."""
    lev = off["levant"]
    return {f"{s}/{d}": [r["alpha"] for r in lev if r["scenario"] == s and r["derivative"] == d
                         and r["diverged_at"] is None]
            for s in ("smc", "smc-unmodelled") for d in ("z1", "z0_dot")} | {
        "all": sorted({x["alpha"] for x in lev})}


def claim7_figures(off: dict, runs: dict) -> dict:
    """Claim 7: alpha = 1's envelope edges with either derivative estimate, the robust
    controller at that amplitude, the Levant alphas and the verdicts."""
    ok, fail = edge(envelope(off, "smc alpha = 1, s' = z1"))
    okd, faild = edge(envelope(off, "smc alpha = 1, s' = z0'"))
    rb_ok = at(envelope(off, "robust, g bounded"), ok["amplitude"]) if ok else None
    m = {k: v["metrics"] for k, v in runs.items()}
    return {"ok": ok, "fail": fail, "okd": okd, "faild": faild, "robust_at_ok": rb_ok,
            "alphas": levant_alphas(off), "verdicts": claim7(m["smc"], m["smc-alpha3"], ok)}


def envelope_figures(off: dict) -> dict:
    """The envelope section: the amplitudes, each cell, both robust forms' edges, the
    amplitudes at which no bounded seed tracks, and the linear and adaptive loops'
    amplitudes that track at all."""
    envs = off["envelopes"]
    amps = sorted({a["amplitude"] for e in envs for a in e["amplitudes"]})
    forms = {}
    for label in ("robust, g as printed", "robust, g bounded"):
        e = envelope(off, label)
        ok, fail = edge(e)
        forms[label] = {"ok": ok, "fail": fail, "big": [x for x in e["amplitudes"] if x["amplitude"] > 1.0]}
    return {"amplitudes": amps, "cells": [[at(e, a) for e in envs] for a in amps], "forms": forms,
            "dead": [x["amplitude"] for x in envelope(off, "robust, g bounded")["amplitudes"]
                     if x["success_rate"] == 0.0],
            "tracks": {label: [x for x in envelope(off, label)["amplitudes"] if x["success_rate"] > 0]
                       for label in ("linear", "adaptive")}}


def timing_figures(off: dict, forms: list, timings: list) -> dict:
    """The timing section and the Observations: the table's cells, whether stale steps
    change any form's success rate, and the printed and bounded laws' lost seeds."""
    by = timing_cells(off)
    P = set(by["robust, g as printed"]["±20 % plant, nominal timing"]["diverged_runs"])
    B = set(by["robust, g bounded"]["±20 % plant, nominal timing"]["diverged_runs"])
    return {"by": by, "forms": forms, "timings": timings,
            "stale_harmless": all(by[f][t]["success_rate"] == by[f]["none"]["success_rate"]
                                  for f in forms for t in ("stale 0.5 %", "stale 2 %")),
            "printed_lost": len(P), "bound_rescues": len(P - B), "bound_loses": len(B - P),
            "loop_explains": bool(P and len(P - B) >= len(P) / 2)}
