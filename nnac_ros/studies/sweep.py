"""``nnac sweep``: success rate and medians of a controller over the values of one or
more parameters (a grid), or over the reference step amplitude (``--amplitudes``).

A sweep is a list of cells; a cell is one set of ``--set NODE.NAME=VALUE`` overrides on
top of the scenario (and of the sweep's own ``--set``), so a cell's run i is exactly
``nnac sim --scenario S --set ... --set controller_node.seed=i``: weight seed i, plant
perturbation and timing seeded by i as in ``nnac montecarlo`` (:mod:`nnac_ros.studies.runner`).
Reported per cell: the success rate (no divergence), the median RMS(e) over the last 5 s
and the median TV(u) over the runs that did not diverge.  Runs go through the runner of
the Monte Carlo study: local processes, or an existing Dask cluster with
``--scheduler tcp://HOST:PORT``.

The values of a parameter (``--values``, comma-separated; vectors in brackets):

* an absolute value: ``0.5``, ``20``, ``tanh``, ``[1, 30, 200]``;
* ``Fx``, a factor of the scenario's value (F a finite number > 0).  A number is
  multiplied by F (integers take values only: ``5,10,20,40``).  A polynomial (a vector,
  coefficients highest power first: N_ad, D_ad, T, N_L, D_L, the pre-filter) is scaled
  in **bandwidth**: p(s) -> p(s/F), the coefficient of s^j divided by F^j, so every root
  is multiplied by F and p(0) is kept.  ``NODE.A+B`` varies several polynomials of one
  node together: ``controller_node.nad_num+nad_den`` with ``2x`` is G_ad(s/2), the error
  filter (14) twice as fast with its gains at s = 0 and s -> inf unchanged;
  ``controller_node.t_num`` with ``2x`` makes 1/T(s) of (44) twice as fast, T(0) kept;
* ``Fg`` (polynomials): a **gain** factor, every coefficient multiplied by F.

Every value is checked against the parameter's range in the schema
(:mod:`nnac_ros.core.params`) and the scenario's rules before anything runs.  Not swept:
``controller_node.seed`` (the run index sets it), ``duration`` (``--duration``) and the
node-only knobs the offline simulator does not read.  The loop's shared constants
(``td``, ``c``, ``relative_degree``) are read by every node and swept as ``all.NAME``.
The command line is :mod:`nnac_ros.cli.sweep`.
"""
from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass

import yaml

from nnac_ros.core import Scenario
from nnac_ros.core import node_params as knobs
from nnac_ros.core.params import LOOP, NODE_SPECS
from nnac_ros.interface import UsageError
from nnac_ros.studies.runner import (
    Run,
    TimingSpec,
    check_perturb,
    check_seeds,
    parse_amplitudes,
    run_many,
    scenario_ref,
    summarize,
)

SWEPT_NODES = ("plant_node", "reference_node", "controller_node")
ALL = "all"
#: the parameters a sweep refuses, and why
NOT_SWEPT = {"seed": "the run index sets it (weight seeds 0..N-1)", "duration": "use --duration"}
NODE_ONLY = frozenset(set(knobs.SHARED) | set(knobs.PLANT) | set(knobs.CONTROLLER) | set(knobs.RECORDER))


def _fmt_value(v) -> str:
    """A value as the right-hand side of ``--set`` (YAML): floats by their exact repr."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(repr(float(x)) for x in v) + "]"
    s = str(v)
    return s if yaml.safe_load(s) == s else json.dumps(s)


def bandwidth(poly, f: float) -> tuple:
    """p(s) -> p(s/F): coefficients highest power first, the one of s^j divided by F^j
    (roots times F, p(0) kept)."""
    n = len(poly) - 1
    return tuple(float(a) / f ** (n - i) for i, a in enumerate(poly))


def split_values(text: str) -> list[str]:
    """``"0.5x,[1, 2],3"`` -> ``["0.5x", "[1, 2]", "3"]``: commas inside brackets kept."""
    out, depth, cur = [], 0, ""
    for ch in str(text):
        depth += (ch == "[") - (ch == "]")
        if ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
        else:
            cur += ch
    out.append(cur.strip())
    return out


@dataclass(frozen=True)
class Axis:
    """One swept parameter (or several polynomials of one node varied together)."""

    node: str                  # plant_node, reference_node, controller_node or all
    names: tuple               # parameter names
    base: tuple                # the scenario's value of each
    labels: tuple              # as given: "2x", "0.5", "[1, 2]"
    values: tuple              # per label: one value per name

    @property
    def key(self) -> str:
        return f"{self.node}.{'+'.join(self.names)}"

    def overrides(self, k: int) -> list[str]:
        return [f"{self.node}.{n}={_fmt_value(v)}" for n, v in zip(self.names, self.values[k])]

    def value(self, k: int):
        """The value(s) of cell index ``k`` as JSON gives them back: vectors as lists."""
        v = [list(x) if isinstance(x, tuple) else x for x in self.values[k]]
        return v[0] if len(v) == 1 else v


def _spec_kind(node: str, name: str) -> tuple:
    """(spec, the node whose value is the base) of ``node.name``."""
    nodes = SWEPT_NODES if node == ALL else (node,)
    specs = [NODE_SPECS[n][name] for n in nodes if name in NODE_SPECS[n]]
    return specs[0], ("plant_node" if node == ALL else node)


def parse_axis(param: str, values: str, sc: Scenario) -> Axis:
    """``--param NODE.NAME[+NAME2] --values V1,V2,...`` on scenario ``sc`` (overrides
    applied); ``ValueError`` of one line naming the parameter and what is allowed."""
    where = f"--param {param!r}"
    if not isinstance(param, str) or "." not in param:
        raise UsageError(f"{where}: expected NODE.NAME, NODE one of {ALL}, {', '.join(SWEPT_NODES)}, "
                         "e.g. controller_node.gamma_w")
    node, rest = param.split(".", 1)
    if node not in SWEPT_NODES + (ALL,):
        raise UsageError(f"{where}: unknown node {node!r}; allowed: {ALL}, {', '.join(SWEPT_NODES)}")
    names = tuple(n.strip() for n in rest.split("+"))
    known = set(LOOP) if node == ALL else set(NODE_SPECS[node]) - NODE_ONLY - set(LOOP) - set(NOT_SWEPT)
    for n in names:
        if n in NOT_SWEPT:
            raise UsageError(f"{where}: {n} is not swept: {NOT_SWEPT[n]}")
        if node != ALL and n in LOOP:
            raise UsageError(f"{where}: {n} is read by every node of the loop; sweep it as {ALL}.{n}")
        if node == ALL and n not in LOOP and n in set().union(*NODE_SPECS.values()) - NODE_ONLY:
            raise UsageError(f"{where}: {ALL}.NAME is for the loop's shared constants ({', '.join(LOOP)}); "
                             f"name the node that reads {n}")
        if n in NODE_ONLY:
            raise UsageError(f"{where}: {n} is a node-only knob that the offline simulator does not read; "
                             f"sweepable: the physics and design parameters of {node}")
        if n not in known:
            raise UsageError(f"{where}: unknown parameter {n!r} of {node}; sweepable: {', '.join(sorted(known))}")
    if len(set(names)) != len(names):
        raise UsageError(f"{where}: a parameter named twice")
    specs = [_spec_kind(node, n) for n in names]
    kinds = {s.kind for s, _ in specs}
    if len(names) > 1 and kinds != {"double_array"}:
        raise UsageError(f"{where}: only polynomials (vector parameters) are varied together with +")
    params = sc.params()
    base = tuple(params[src][n] for (_, src), n in zip(specs, names))
    items = split_values(values)
    if not items or any(not it for it in items):
        raise UsageError(f"--values {values!r} for {param}: expected a comma-separated list, e.g. 0.5x,2x or 0.5,1")
    labels, vals = [], []
    for it in items:
        vals.append(tuple(_one_value(param, node, n, spec, b, it)
                          for (spec, _), n, b in zip(specs, names, base)))
        labels.append(it)
    return Axis(node, names, base, tuple(labels), tuple(vals))


def _one_value(param: str, node: str, name: str, spec, base, item: str):
    where = f"--values {item!r} for {param}"
    kind = spec.kind
    factor = None
    numeric = kind in ("double", "integer", "double_array")     # strings and booleans take values only
    if numeric and item[-1:] in ("x", "g") and item[:-1].strip() and item[0] not in "[":
        try:
            factor = float(item[:-1])
        except ValueError:
            raise UsageError(f"{where}: a factor is a finite number > 0 followed by x"
                             + (" (bandwidth) or g (gain)" if kind == "double_array" else "") + ", e.g. 0.5x") from None
        if not (math.isfinite(factor) and factor > 0):
            raise UsageError(f"{where}: a factor must be a finite number > 0, e.g. 0.5x or 2x")
        mode = item[-1]
    if factor is not None:
        if kind == "integer":
            raise UsageError(f"{where}: {name} is an integer; give values (e.g. 5,10,20,40), not factors")
        if kind == "double" and mode == "g":
            raise UsageError(f"{where}: Fg (gain) is for polynomials; a number takes Fx, e.g. 2x")
        if kind == "double":
            if base == 0:
                raise UsageError(f"{where}: the scenario's {name} is 0, so factors cannot move it; give values")
            value = float(base) * factor
        elif kind == "double_array" and len(base) == 0:
            raise UsageError(f"{where}: the scenario's {name} is empty; give values")
        else:
            value = bandwidth(base, factor) if mode == "x" else tuple(float(a) * factor for a in base)
    else:
        if len(param.split(".", 1)[1].split("+")) > 1:
            raise UsageError(f"{where}: polynomials varied together take factors (Fx bandwidth, Fg gain), "
                             "not values")
        try:
            value = yaml.safe_load(item)
        except yaml.YAMLError:
            raise UsageError(f"{where}: not a value; allowed: {spec.kind} {spec.allowed()}") from None
    try:
        return spec.check(value, node)
    except ValueError as exc:
        raise UsageError(f"--param {param}: {exc}") from None


def plan(scenario: str, axes_spec, seeds: int = 10, perturb: float = 0.0, overrides=(),
         duration: float | None = None, timing: TimingSpec | None = None) -> tuple:
    """The cells of a sweep and their runs: ``(sc, axes, cells, runs)``; ``axes_spec`` a
    list of ``(param, values)``; cells in grid order (the first parameter slowest), each
    a tuple of value indices; run tag = cell index."""
    check_seeds(seeds)
    check_perturb(perturb)
    timing = timing or TimingSpec()
    sc = Scenario.load(scenario, list(overrides))
    axes = [parse_axis(p, v, sc) for p, v in axes_spec]
    if not axes:
        raise UsageError("--param: expected at least one parameter to sweep")
    keys = [a.key for a in axes]
    for a in axes:
        if keys.count(a.key) > 1 or any(set(a.names) & set(b.names) and a.node == b.node and a is not b
                                         for b in axes):
            raise UsageError(f"--param {a.key}: swept twice")
    cells = list(itertools.product(*(range(len(a.labels)) for a in axes)))
    ref = scenario_ref(sc)
    runs = []
    for k, cell in enumerate(cells):
        cov = [o for a, j in zip(axes, cell) for o in a.overrides(j)]
        try:
            Scenario.load(scenario, list(overrides) + cov)      # every rule of the schema, before anything runs
        except ValueError as exc:
            raise UsageError(f"--param {', '.join(keys)}: the cell {' '.join(cov)}: {exc}") from None
        runs += [Run(ref, tuple(overrides) + tuple(cov), i, perturb, duration, timing, tag=k) for i in range(seeds)]
    return sc, axes, cells, runs


def _cell_summary(rs: list[dict]) -> dict:
    s = summarize(rs)
    return {"success_rate": s["success_rate"], "rms_e_last5_median": s["rms_e_last5"].get("median"),
            "tv_u_median": s["tv_u"].get("median"), "rms_e_last5": s["rms_e_last5"], "tv_u": s["tv_u"],
            "diverged_at_median": s["diverged_at"].get("median"), "diverged_runs": s["diverged_runs"],
            "runs": len(rs)}


def collect(sc, axes, cells, rows, *, seeds, perturb, duration, timing, overrides=(), label=None) -> dict:
    """The summary of a sweep from the rows of its runs (:func:`plan`)."""
    timing = timing or TimingSpec()
    out = []
    for k, cell in enumerate(cells):
        rs = [r for r in rows if r["tag"] == k]
        out.append({"values": {a.key: a.value(j) for a, j in zip(axes, cell)},
                    "labels": {a.key: a.labels[j] for a, j in zip(axes, cell)},
                    "set": [o for a, j in zip(axes, cell) for o in a.overrides(j)], **_cell_summary(rs)})
    return {"scenario": sc.name, "label": label or sc.name, "overrides": list(overrides), "seeds": seeds,
            "perturb": perturb, "duration": duration, "timing": timing.label(),
            "params": [{"param": a.key, "base": a.base[0] if len(a.base) == 1 else [list(b) for b in a.base],
                        "values": list(a.labels)} for a in axes], "cells": out}


def sweep_params(scenario: str, axes_spec, seeds: int = 10, perturb: float = 0.0, jobs: int | None = None,
                 overrides=(), duration: float | None = None, progress=None, timing: TimingSpec | None = None,
                 label: str | None = None, scheduler: str | None = None) -> dict:
    """Success rate and medians per cell of the grid of ``axes_spec`` (``[(param,
    values), ...]``, as ``--param`` / ``--values``); ``scheduler``: on that Dask cluster."""
    sc, axes, cells, runs = plan(scenario, axes_spec, seeds, perturb, overrides, duration, timing)
    rows = run_many(runs, jobs, progress, scheduler)
    return collect(sc, axes, cells, rows, seeds=seeds, perturb=perturb, duration=duration, timing=timing,
                   overrides=overrides, label=label)


def sweep(scenario: str, amplitudes, seeds: int = 10, perturb: float = 0.0, jobs: int | None = None,
          overrides=(), duration: float | None = None, progress=None, timing: TimingSpec | None = None,
          label: str | None = None, scheduler: str | None = None) -> dict:
    """The amplitude envelope: :func:`sweep_params` over ``reference_node.amplitude``;
    ``amplitudes`` a list of numbers or a comma-separated string."""
    amps = parse_amplitudes(amplitudes) if isinstance(amplitudes, str) else [float(a) for a in amplitudes]
    if not amps:
        raise UsageError("--amplitudes: expected at least one amplitude")
    s = sweep_params(scenario, [("reference_node.amplitude", ",".join(repr(a) for a in amps))], seeds, perturb,
                     jobs, overrides, duration, progress, timing, label, scheduler)
    out = [{"amplitude": a, **{k: v for k, v in c.items() if k not in ("values", "labels", "set")}}
           for a, c in zip(amps, s["cells"])]
    return {k: v for k, v in s.items() if k not in ("params", "cells")} | {"amplitudes": out}


def _f(v):
    return "-" if v is None else f"{v:.4g}"


def format_sweep(s: dict) -> str:
    lines = [(f"{s['label']}: {s['seeds']} runs per amplitude, perturbation +-{100 * s['perturb']:.0f} %, "
              f"timing {s['timing']}"),
             f"  {'amplitude':>10s} {'success':>8s} {'RMS(e) last 5 s':>16s} {'TV(u)':>10s} {'diverged at':>12s}"]
    for a in s["amplitudes"]:
        lines.append(f"  {a['amplitude']:>10.4g} {100 * a['success_rate']:>7.0f}% {_f(a['rms_e_last5_median']):>16s} "
                     f"{_f(a['tv_u_median']):>10s} {_f(a['diverged_at_median']):>12s}")
    return "\n".join(lines)


def format_param_sweep(s: dict) -> str:
    keys = [p["param"] for p in s["params"]]
    base = ", ".join(f"{p['param']} = {json.dumps(p['base'])}" for p in s["params"])
    lines = [(f"{s['label']}: {s['seeds']} runs per cell, perturbation +-{100 * s['perturb']:.0f} %, "
              f"timing {s['timing']}; scenario's value: {base}"),
             "  " + " ".join(f"{k:>24s}" for k in keys)
             + f" {'success':>8s} {'RMS(e) last 5 s':>16s} {'TV(u)':>10s} {'diverged at':>12s}"]
    for c in s["cells"]:
        vals = []
        for k in keys:
            lab, v = c["labels"][k], c["values"][k]
            is_num = isinstance(v, (int, float)) and not isinstance(v, bool)
            txt = f"{lab} = {v:.4g}" if is_num and lab.endswith("x") else lab
            vals.append(f"{txt:>24s}")
        lines.append("  " + " ".join(vals) + f" {100 * c['success_rate']:>7.0f}% {_f(c['rms_e_last5_median']):>16s} "
                     f"{_f(c['tv_u_median']):>10s} {_f(c['diverged_at_median']):>12s}")
    return "\n".join(lines)


def plot_envelopes(sweeps: list[dict], path) -> None:
    """Success rate, median RMS(e) last 5 s and median TV(u) against the amplitude,
    one line per sweep (controller)."""
    _plot_lines([(s["label"], [x["amplitude"] for x in s["amplitudes"]], s["amplitudes"]) for s in sweeps],
                path, "reference step amplitude", None, max((s["seeds"] for s in sweeps), default=0),
                "Robustness envelope")


def plot_param_sweep(sweeps: list[dict], path) -> None:
    """Per sweep of ``--param``: the three medians against the first parameter's values
    (in the order given), one line per value of the other parameters."""
    series = []
    for s in sweeps:
        first, *others = [p["param"] for p in s["params"]]
        ticks = s["params"][0]["values"]
        groups: dict = {}
        for c in s["cells"]:
            rest = ", ".join(f"{k} {c['labels'][k]}" for k in others)
            groups.setdefault(rest, []).append(c)
        for rest, cs in groups.items():
            name = s["label"] + (f", {rest}" if rest else "")
            series.append((name, list(range(len(cs))), cs))
        xlabel = first
    _plot_lines(series, path, xlabel, ticks, max((s["seeds"] for s in sweeps), default=0), "Parameter sweep")


def _plot_lines(series, path, xlabel, ticks, seeds, title) -> None:
    from nnac_ros.analysis.plots import plot_study_lines
    plot_study_lines(series, path, xlabel, ticks, seeds, title)
