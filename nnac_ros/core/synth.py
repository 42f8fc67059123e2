"""Design synthesis (``nnac design --synthesize``): a compensator N_L/D_L (13), an error
filter G_ad = N_ad/D_ad (14) and a filter T(s) (20) that pass every condition that
:func:`~nnac_ros.core.design.check_design` checks, for a plant of relative degree r.

The steps, and the condition that drives each (equation numbers are the paper's):

1. ``k = deg D_L``: the least that (17) ``k >= deg N_L >= r - 1`` allows, ``k = r - 1``,
   unless an order is asked for (``order >= r - 1``).
2. The linear loop ``P(s) = s^r D_L + N_L`` (the denominator of (16)) is placed at the
   bandwidth: ``P = (s + w_b)^(k + r)``, Hurwitz.  ``D_L`` is the quotient of ``P`` by
   ``s^r`` and ``N_L`` the remainder (degree ``r - 1``, as (17) allows).  Then
   ``D_L(0)`` is the coefficient of ``s^r`` in ``P``, nonzero: no integrator in ``D_L``,
   which (22) needs (``Gbar(0) = N_ad(0) T(0) D_L(0) / (D_ad(0) P(0))`` must be > 0).
3. ``D_ad``: degree ``k`` (18), roots at ``10 w_b, 20 w_b, ...`` (stable (14), and the
   high bandwidth Section 5 asks of the filter; its roots at 10 and 20 for a loop at
   about 1 rad/s).
4. ``T(s) = (s / (m w_b) + 1)^(r - 1)``: degree ``k + r - 1 - deg N_ad`` by (20) with
   ``deg N_ad = k``; real roots, so the step response of ``T^-1`` has no overshoot; ``m``
   is the first of :data:`T_CANDIDATES` (1 first: T then cancels r - 1 roots of ``P``)
   whose programme below ends nearest the sliding polynomial.
5. ``N_ad`` (degree ``k``) by linear programmes (:func:`scipy.optimize.linprog`):
   ``Re Gbar(jw) = Re[N_ad(jw) D_L(jw) T(jw) / (D_ad(jw) P(jw))]`` is linear in the
   coefficients of ``N_ad``.  With the margin of ``N_ad`` the least of
   ``Re Gbar(jw_i) (1 + w_i^2 / w_b^2)`` over a log grid and of ``lim w^2 Re Gbar(jw) / w_b^2``
   (22), every coefficient of ``N_ad`` positive (for ``k <= 2`` exactly Hurwitz: minimum
   phase, ``G_ad(0) != 0`` (14)) and ``N_ad`` normalised: first the largest margin ``t*``,
   then the ``N_ad`` nearest (weighted L1) the sliding polynomial ``(s + w_b)^k`` with a
   margin of at least ``min(t_target, t*/2)`` (``t_target`` that of the sliding
   polynomial itself, so it is kept whenever it is SPR on the grid).  ``e~ = G_ad e`` is
   then a sliding variable ``(d/dt + w_b)^k e`` below the poles of ``D_ad``.  Last,
   ``N_ad`` is scaled to ``G_ad(0) = 4`` (``filter_gain``; Section 5: 1.5, the example
   r = 3 design: 4): with a small ``G_ad(0)`` the weights learn a steady offset slowly.
   Solved at ``w_b = 1`` and scaled ``s -> s / w_b``, which changes none of the conditions.
6. The design as written (coefficients rounded to 7 significant digits) is checked
   exactly: :func:`~nnac_ros.core.design.check_design` and the polynomial certificate
   :func:`~nnac_ros.core.design.spr_certificate`.

The model gain ``c`` of ``b_hat = c u`` does not enter these transfer functions; it is
written to the scenario, where (12) asks ``sgn c = sgn(db/du)`` and
``|c| > |db/du| / 2`` of the plant.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from nnac_ros.interface import UsageError

from . import numerics

#: the bandwidth w_b [rad/s] the synthesizer accepts: the error filter's poles at 10 and
#: 20 w_b stay a decade below the Nyquist rate pi/Td of the 2 ms loop (1571 rad/s)
BANDWIDTH_RANGE = (0.01, 10.0)
#: relative degrees the synthesizer accepts (the schema's range of relative_degree)
R_RANGE = (1, 5)
#: |c| of b_hat = c u (the schema's range of c, zero excluded)
C_RANGE = (1e-6, 1e6)
#: multiples m of w_b tried for the roots of T(s)
T_CANDIDATES = (1.0, 2.0, 0.5, 3.0, 5.0, 10.0)
#: D_ad roots at these multiples of w_b (Section 5: 10 and 20 for a loop at ~1 rad/s)
DAD_MULTIPLES = (10.0, 20.0, 30.0, 40.0, 50.0)
#: default DC gain G_ad(0) of the error filter (Section 5: 1.5; the example r = 3 design: 4)
GAD_DC_GAIN = 4.0
#: the filter gains the synthesizer accepts
GAIN_RANGE = (1e-3, 1e4)
SIGNIFICANT = 7


@dataclass
class Choice:
    """One synthesized block, its value and the condition that drove it."""

    name: str
    value: str
    reason: str

    def line(self) -> str:
        return f"{self.name} = {self.value}: {self.reason}"


@dataclass
class Synthesis:
    """A synthesized design: the controller_node polynomials and why each is what it is."""

    r: int
    k: int
    c: float
    bandwidth: float
    nl_num: list
    nl_den: list
    nad_num: list
    nad_den: list
    t_num: list
    margin: float                       # the LP's t (grid), for the chosen T
    filter_gain: float = GAD_DC_GAIN    # G_ad(0)
    choices: list = field(default_factory=list)

    def controller_params(self) -> dict:
        """The design as controller_node parameters (what check_design reads)."""
        return {"relative_degree": self.r, "mode": "robust", "nl_num": self.nl_num, "nl_den": self.nl_den,
                "nad_num": self.nad_num, "nad_den": self.nad_den, "t_num": self.t_num}


def check_r(r) -> None:
    lo, hi = R_RANGE
    if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or not lo <= r <= hi:
        raise UsageError(f"{r!r} is invalid; allowed: relative degree r, an integer from {lo} to {hi}")


def check_c(c) -> None:
    lo, hi = C_RANGE
    if not (isinstance(c, (int, float)) and math.isfinite(c) and lo <= abs(c) <= hi):
        raise UsageError(f"{c!r} is invalid; allowed: the gain c of b_hat = c u, nonzero, {lo:g} <= |c| <= {hi:g} "
                         f"(its sign that of db/du, (12))")


def check_bandwidth(bandwidth) -> None:
    lo, hi = BANDWIDTH_RANGE
    if not (isinstance(bandwidth, (int, float)) and math.isfinite(bandwidth) and lo <= bandwidth <= hi):
        raise UsageError(f"{bandwidth!r} is invalid; allowed: a bandwidth from {lo:g} to {hi:g} rad/s")


def check_order(order, r) -> None:
    if isinstance(order, bool) or not (isinstance(order, (int, np.integer)) and r - 1 <= order <= r + 1):
        raise UsageError(f"{order!r} is invalid; allowed: k = deg D_L, an integer from {r - 1} to {r + 1} "
                         f"((17) needs k >= r - 1)")


def check_gain(gain) -> None:
    lo, hi = GAIN_RANGE
    if not (isinstance(gain, (int, float)) and math.isfinite(gain) and lo <= gain <= hi):
        raise UsageError(f"{gain!r} is invalid; allowed: a DC gain G_ad(0) from {lo:g} to {hi:g}")


def check_request(r, c, bandwidth, order=None, filter_gain=GAD_DC_GAIN) -> None:
    """Raise ValueError naming the impossible part of a request, and what is allowed."""
    for what, check in (("relative degree", lambda: check_r(r)), ("control gain c", lambda: check_c(c)),
                        ("bandwidth", lambda: check_bandwidth(bandwidth)),
                        ("order", lambda: order is None or check_order(order, r)),
                        ("filter gain", lambda: check_gain(filter_gain))):
        try:
            check()
        except ValueError as exc:
            raise UsageError(f"{what} {exc}") from None


def _scaled(p, wb: float, power: int) -> np.ndarray:
    """``wb^power p(s / wb)``: the polynomial ``p`` of the design at bandwidth 1 for
    bandwidth ``wb`` (``power`` = the degree of the monic polynomial it belongs to)."""
    n = len(p) - 1
    return np.asarray(p, float) * wb ** (power - n + np.arange(n + 1))


def _round(p) -> list:
    return [float(f"{v:.{SIGNIFICANT}g}") for v in np.asarray(p, float)]


def _lim_w2_re(num, den) -> float:
    """``lim_{w->inf} w^2 Re[num(jw)/den(jw)]`` for ``deg den - deg num >= 1``: with
    ``den = s^p + a1 s^(p-1) + ...`` and ``num = b1 s^(p-1) + b2 s^(p-2) + ...`` (``b2 = 0``
    when p = 1), ``num/den = b1/s + (b2 - a1 b1)/s^2 + ...``, so the limit is ``a1 b1 - b2``."""
    p = len(den) - 1
    b = np.zeros(p + 1)                       # num padded to degree p (b[0] = 0)
    b[p + 1 - len(num):] = num
    a = np.asarray(den, float) / den[0]
    b = b / den[0]
    b1, b2 = b[1], (b[2] if p >= 2 else 0.0)
    return float(a[1] * b1 - b2)


def _lp_nad(dl, pcl, dad, tp, k: int):
    """The linear programmes of step 5, at bandwidth 1 for a given T: the largest margin
    ``t*``, then the N_ad nearest the sliding polynomial ``(s + 1)^k`` (weighted L1
    distance) whose margin is at least ``min(t_target, t*/2)``.  Returns
    ``(distance, margin, N_ad)`` (``N_ad(1) = 2^k``), or None when no margin is positive."""
    from scipy.optimize import linprog
    w = numerics.logspace(-4, 5, 1200)       # numerics: the same grid on every CPU
    s = 1j * w
    num_t, den = np.polymul(dl, tp), np.polymul(dad, pcl)
    h = np.polyval(num_t, s) / np.polyval(den, s)
    f = 1.0 / (1.0 + w ** 2)                            # Re of 1/(s + 1): the margin's yardstick
    basis = np.stack([np.real(s ** (k - i) * h) / f for i in range(k + 1)], axis=1)   # (grid, k+1)
    lim = np.array([_lim_w2_re(np.polymul(np.eye(k + 1)[i], num_t), den) for i in range(k + 1)])
    rows = np.vstack([basis, lim])                      # margin_j(n) = rows_j . n >= t, j over grid and w = inf
    target = np.poly(np.full(k, -1.0)) if k else np.ones(1)
    n_eq = np.ones((1, k + 1))                          # N_ad(1) = sum of the coefficients = 2^k
    pos = [(1e-3 * target.sum(), None)] * (k + 1)       # positive coefficients (Hurwitz for k <= 2)
    # 1: max t over z = [n, t]
    res = linprog(np.r_[np.zeros(k + 1), -1.0], A_ub=np.hstack([-rows, np.ones((rows.shape[0], 1))]),
                  b_ub=np.zeros(rows.shape[0]), A_eq=np.hstack([n_eq, [[0.0]]]), b_eq=[target.sum()],
                  bounds=pos + [(None, 1e6)], method="highs")
    if res.status != 0 or res.x[-1] <= 0:
        return None
    t_best = float(res.x[-1])
    t_target = float(np.min(rows @ target))
    t_min = min(t_target, 0.5 * t_best) if t_target > 0 else 0.5 * t_best
    # 2: min sum d_i / target_i over z = [n, d], |n_i - target_i| <= d_i, margin >= t_min
    eye = np.eye(k + 1)
    a_ub = np.vstack([np.hstack([-rows, np.zeros((rows.shape[0], k + 1))]),
                      np.hstack([eye, -eye]), np.hstack([-eye, -eye])])
    b_ub = np.r_[-t_min * np.ones(rows.shape[0]), target, -target]
    res = linprog(np.r_[np.zeros(k + 1), 1.0 / target], A_ub=a_ub, b_ub=b_ub,
                  A_eq=np.hstack([n_eq, np.zeros((1, k + 1))]), b_eq=[target.sum()],
                  bounds=pos + [(0, None)] * (k + 1), method="highs")
    if res.status != 0:
        return None
    nad = res.x[:k + 1]
    return float(res.fun), float(np.min(rows @ nad)), nad


def synthesize(r: int, c: float, bandwidth: float, order: int | None = None,
               filter_gain: float = GAD_DC_GAIN) -> Synthesis:
    """Synthesize N_L/D_L, N_ad/D_ad and T for relative degree ``r`` at ``bandwidth``
    [rad/s] (module docstring); raises ValueError for an impossible request or when no
    candidate passes the exact check."""
    check_request(r, c, bandwidth, order, filter_gain)
    from .design import check_design, spr_certificate
    wb = float(bandwidth)
    k = r - 1 if order is None else int(order)
    # Solved at w_b = 1 and scaled by s -> s / w_b: SPR, Hurwitz, the degrees and the LP's
    # margin do not change under that scaling, and the LP stays well conditioned.
    pcl = np.poly(np.full(k + r, -1.0))                        # (s + 1)^(k + r)
    dl, nl = pcl[:k + 1], pcl[k + 1:]                          # P = s^r D_L + N_L
    dad = np.poly(-np.array(DAD_MULTIPLES[:k])) if k else np.ones(1)
    best = None
    for m in T_CANDIDATES:
        tp = np.poly(np.full(r - 1, -m)) / m ** (r - 1) if r > 1 else np.ones(1)
        found = _lp_nad(dl, pcl, dad, tp, k)
        if found is not None and (best is None or found[0] < best[0] - 1e-9):
            best = (*found, m, tp)
        if r == 1:
            break                                              # T = 1: nothing to choose
    if best is None:
        raise UsageError(f"no design found for r = {r}, k = {k}: the SPR programme (22) has no positive margin "
                         f"for any T(s) tried")
    dist, t, nad, m, tp = best
    nad = nad * (filter_gain * dad[-1] / nad[-1])              # G_ad(0) = N_ad(0) / D_ad(0)
    nl, dl, nad, dad, tp = (_scaled(p, wb, lead) for p, lead in
                            ((nl, pcl.size - 1), (dl, k), (nad, k), (dad, k), (tp, 0)))
    syn = Synthesis(r, k, float(c), wb, _round(nl), _round(dl), _round(nad), _round(dad), _round(tp), t,
                    float(filter_gain))
    from .params import NODE_SPECS
    for name in ("nl_num", "nl_den", "nad_num", "nad_den", "t_num"):
        try:
            NODE_SPECS["controller_node"][name].check(getattr(syn, name), "controller_node")   # the schema's range
        except ValueError as exc:
            raise UsageError(f"no design within the parameter ranges for r = {r}, bandwidth {wb:g} rad/s: "
                             f"{exc}") from None
    rep = check_design(syn.controller_params())
    cert = spr_certificate(syn.controller_params())
    if not (rep.ok and cert.ok):
        raise UsageError(f"no design found for r = {r}, bandwidth {wb:g} rad/s, k = {k}: the best candidate "
                         f"fails {', '.join(rep.failed() + ([] if cert.ok else [cert.name]))}")
    mult = ", ".join(f"{v:g} w_b" for v in DAD_MULTIPLES[:k])
    kept = dist < 1e-6
    syn.choices = [
        Choice("k = deg D_L", str(k), "(17) k >= deg N_L >= r - 1: the least order allowed" if order is None
               else "(17) k >= deg N_L >= r - 1: as requested"),
        Choice("s^r D_L + N_L", f"(s + {wb:g})^{k + r}", "denominator of (16) Hurwitz, every linear pole at the "
               "bandwidth"),
        Choice("N_L/D_L", f"{syn.nl_num} / {syn.nl_den}", "the quotient and remainder of that polynomial by s^r "
               "(17); D_L(0) != 0, no integrator, since SPR (22) needs Gbar(0) > 0"),
        Choice("D_ad", str(syn.nad_den), f"(18) deg D_ad = k; roots at {mult or 'none (k = 0)'}: stable (14), "
               "the high bandwidth of Section 5"),
        Choice("T", str(syn.t_num), f"(20) deg T = k + r - 1 - deg N_ad = {r - 1}; real roots (T^-1 step "
               "response without overshoot)"
               + (f" at {m:g} w_b: the first of {', '.join(f'{v:g}' for v in T_CANDIDATES)} "
                  "w_b with the least LP distance below" if r > 1 else "")),
        Choice("N_ad", str(syn.nad_num), (f"the sliding polynomial (s + {wb:g})^{k}" if kept else
               f"the nearest to the sliding polynomial (s + {wb:g})^{k} (weighted L1 distance {dist:.3g})")
               + f" that the SPR linear programme (22) accepts: margin {t:.3g} (Re Gbar(jw) >= "
               f"margin Re 1/(jw/w_b + 1) on the grid, times N_ad's scale); positive coefficients (Hurwitz for "
               f"k <= 2: (14)); scaled to G_ad(0) = {filter_gain:g}"),
        Choice("c", f"{c:g}", "as given: (12) needs sgn c = sgn(db/du) and |c| > |db/du|/2 of the plant"),
    ]
    return syn


#: the plant-independent parts of a synthesized scenario that depend on r
def reference_filter(r: int) -> tuple[list, list] | None:
    """A pre-filter of order >= r (the reference rule: yd^(r) from its state): Section 5's
    2/(s^2 + 1.6 s + 2) for r <= 2, times 2/(s + 2) per extra order; None = the default."""
    if r <= 2:
        return None
    den = np.array([1.0, 1.6, 2.0])
    for _ in range(r - 2):
        den = np.polymul(den, [1.0, 2.0])
    return [float(2.0 ** (r - 1))], [float(v) for v in den]


def default_plant(r: int) -> str:
    """The built-in plant of relative degree ``r`` (``first_order`` for 1, ``paper`` for 2)."""
    from .plant import PLANTS
    for name, factory in PLANTS.items():
        if factory().relative_degree == r:
            return name
    raise UsageError(f"no built-in plant has relative degree {r}; allowed: a plant of relative degree {r} "
                     f"(an installed plug-in or module:Class)")


def scenario_text(syn: Synthesis, plant: str, overrides=(), title: str | None = None) -> str:
    """The synthesized design as a scenario file (``nnac sim/launch --scenario FILE``):
    only what differs from the schema's defaults, each choice's reason as a comment.
    ``overrides`` (``node.param=value``, as ``--set``) are added as given, and said so.
    The text is checked: it loads, and the plant has relative degree ``syn.r``."""
    import yaml

    from .params import NODE_SPECS
    from .scenario import WILDCARD, Scenario
    shared, ctrl, ref = {}, {"mode": "robust"}, {}

    def put(sec, node, name, value):
        if NODE_SPECS[node][name].check(value, node) != NODE_SPECS[node][name].value:
            sec[name] = value

    put(shared, "controller_node", "relative_degree", syn.r)
    put(shared, "controller_node", "c", float(syn.c))
    for name in ("nl_num", "nl_den", "nad_num", "nad_den", "t_num"):
        put(ctrl, "controller_node", name, getattr(syn, name))
    n1 = max(4, syn.r + 1)
    put(ctrl, "controller_node", "n1", n1)
    filt = reference_filter(syn.r)
    if filt is not None:
        put(ref, "reference_node", "filter_num", filt[0])
        put(ref, "reference_node", "filter_den", filt[1])
    doc = {}
    if shared:
        doc[WILDCARD] = {"ros__parameters": shared}
    doc["plant_node"] = {"ros__parameters": {"plant": plant}}
    doc["controller_node"] = {"ros__parameters": ctrl}
    if ref:
        doc["reference_node"] = {"ros__parameters": ref}
    extra = Scenario("overrides", None, {})
    for ov in overrides:
        extra.set(ov)
    for node, sec in extra.raw.items():
        doc.setdefault(node, {"ros__parameters": {}})["ros__parameters"].update(sec["ros__parameters"])
    head = title or (f"Synthesized design (nnac design --synthesize), relative degree {syn.r}, bandwidth "
                     f"{syn.bandwidth:g} rad/s, plant {plant}: passes `nnac design --strict`")
    cmd = (f"nnac design --synthesize --relative-degree {syn.r} --c {syn.c:g} --bandwidth {syn.bandwidth:g}"
           + ("" if syn.k == syn.r - 1 else f" --order {syn.k}")
           + ("" if syn.filter_gain == GAD_DC_GAIN else f" --filter-gain {syn.filter_gain:g}")
           + f" --plant {plant}" + "".join(f" --set {ov}" for ov in overrides))
    lines = [f"# {head}", f"# {cmd}",
             "# What drove each choice (equation numbers are the paper's; nnac_ros/core/synth.py):"]
    lines += [f"#   {ch.line()}" for ch in syn.choices]
    if filt is not None:
        lines.append(f"#   reference pre-filter {filt[0]} / {filt[1]}: order >= r, so yd^(r) comes from its state")
    if n1 != 4:
        lines.append(f"#   n1 = {n1}: n1 >= r + 1 (the delay lines of (26))")
    for ov in overrides:
        lines.append(f"#   {ov}: asked for with --set (not a condition of the design)")
    lines += ["# Every parameter not written here is the schema's default (nnac_ros/core/params.py):",
              "# the paper's Section 5 values (learning rates, eps, 20 hidden neurons, a unit step, 20 s)."]
    body = []
    for node, sec in doc.items():         # block mappings, flow lists: the packaged files' layout
        body += [f"{node}:", "  ros__parameters:"]
        for name, value in sec["ros__parameters"].items():
            flow = yaml.safe_dump(value, default_flow_style=True, width=10_000).strip()
            body.append(f"    {name}: {flow.removesuffix('...').strip()}")
    text = "\n".join(lines + body) + "\n"
    _check_text(text, syn.r)
    return text


def _check_text(text: str, r: int) -> None:
    """The written scenario loads, and its plant has relative degree ``r``."""
    import tempfile
    from pathlib import Path

    from .scenario import Scenario
    from .sim import build_plant
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "synthesized.yaml"
        f.write_text(text)
        params = Scenario.load(str(f)).params()
    build_plant(params["plant_node"])
