"""Design checks against the paper's conditions, before anything runs (``nnac design``).

For a design (N_L/D_L, N_ad/D_ad, T, relative degree r):

1. the compensator closes a Hurwitz loop: ``s^r D_L + N_L`` (denominator of (16));
2. the degree conditions (17) ``k = deg D_L >= deg N_L >= r - 1``, (18)
   ``deg D_ad = deg D_L``, (19) ``rho = k + r - deg N_ad`` (reported), (20)
   ``deg N_ad + deg T = k + r - 1``;
3. ``G_ad = N_ad/D_ad`` stable, minimum phase and ``G_ad(0) != 0`` (14);
4. ``Gbar = G T = D_L N_ad T / (D_ad (s^r D_L + N_L))`` of (16), (22) strictly positive
   real: Hurwitz, ``Re Gbar(jw) > 0`` for every w (minimum and where it occurs are
   reported), and, for relative degree 1, ``lim w^2 Re Gbar(jw) > 0``;
5. the step response of ``T^-1(s)`` has no overshoot (used in the proof of Lemma 3).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from . import numerics


@dataclass
class Condition:
    name: str
    ok: bool
    value: str

    def __post_init__(self):
        self.ok = bool(self.ok)          # numpy comparisons give numpy.bool_, which json rejects

    def line(self) -> str:
        return f"[{'PASS' if self.ok else 'FAIL'}] {self.name}: {self.value}"


@dataclass
class DesignReport:
    conditions: list = field(default_factory=list)
    min_re_gbar: float = math.nan
    w_min_re_gbar: float = math.nan

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.conditions)

    def failed(self) -> list[str]:
        return [c.name for c in self.conditions if not c.ok]

    def lines(self) -> list[str]:
        verdict = f"design {'PASSES' if self.ok else 'FAILS'} the paper's conditions"
        return [c.line() for c in self.conditions] + [verdict]

    def to_dict(self) -> dict:
        """Plain JSON types only: ``bool``/``float``/``str``, and None where a number is
        undefined (NaN, e.g. the SPR minimum in smc mode), so that strict parsers accept it."""
        def num(x):
            x = float(x)
            return x if math.isfinite(x) else None
        return {"ok": bool(self.ok), "min_re_gbar": num(self.min_re_gbar), "w_min_re_gbar": num(self.w_min_re_gbar),
                "conditions": [{"name": c.name, "ok": bool(c.ok), "value": str(c.value)} for c in self.conditions]}


def _trim(p) -> np.ndarray:
    p = np.atleast_1d(np.asarray(p, float))
    nz = np.flatnonzero(p)
    return p[nz[0]:] if nz.size else np.zeros(1)


def _deg(p) -> int:
    return _trim(p).size - 1


def _hurwitz(p) -> tuple[bool, float]:
    r = np.roots(_trim(p))
    m = float(np.max(r.real)) if r.size else -math.inf
    return m < 0, m


def step_response(den, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The unit-step response of ``1/den(s)`` on :func:`scipy.signal.step`'s default grid
    (``n`` points over 7 time constants of the slowest pole), by the exact zero-order hold
    of :class:`~nnac_ros.core.lti.DiscreteLTI`: the step is constant over every sample, so
    its samples are the continuous response's, as ``lsim``'s are.  ``scipy.signal`` (0.5 s
    to import) stays off the controller node's start path, where this check runs."""
    from .lti import DiscreteLTI
    poles = np.roots(_trim(den))
    slowest = float(np.min(np.abs(poles.real))) if poles.size else 0.0
    t = np.linspace(0.0, 7.0 / (slowest or 1.0), n)
    return t, DiscreteLTI.from_tf([1.0], den, float(t[1] - t[0])).simulate(np.ones(n))


def check_design(params: dict) -> DesignReport:
    """Check the controller design in validated ``controller_node`` parameters."""
    with np.errstate(all="ignore"):        # a pole on the axis shows in the report, not as warnings
        return _check_design(params)


def _check_design(params: dict) -> DesignReport:
    r = int(params["relative_degree"])
    nl, dl = _trim(params["nl_num"]), _trim(params["nl_den"])
    nad, dad = _trim(params["nad_num"]), _trim(params["nad_den"])
    tp = _trim(params["t_num"])
    rep = DesignReport()
    add = rep.conditions.append
    if params.get("mode") == "smc":
        add(Condition("Levant controller (no linear design to check)", True, "smc mode"))
        return rep
    sr = np.zeros(r + 1)
    sr[0] = 1.0
    cl = np.polyadd(np.polymul(sr, dl), nl)                          # s^r D_L + N_L
    ok, m = _hurwitz(cl)
    add(Condition("closed loop s^r D_L + N_L Hurwitz", ok, f"max Re(root) = {m:.4g}, poly {np.round(cl, 6).tolist()}"))
    k = _deg(dl)
    add(Condition("(17) deg D_L >= deg N_L >= r - 1", k >= _deg(nl) >= r - 1,
                  f"k = deg D_L = {k}, deg N_L = {_deg(nl)}, r - 1 = {r - 1}"))
    add(Condition("(18) deg D_ad = deg D_L", _deg(dad) == k, f"deg D_ad = {_deg(dad)}, deg D_L = {k}"))
    rho = k + r - _deg(nad)
    add(Condition("(19) relative degree of G: rho = k + r - deg N_ad >= r", rho >= r and _deg(nad) <= k,
                  f"rho = {rho}"))
    add(Condition("(20) deg N_ad + deg T = k + r - 1", _deg(nad) + _deg(tp) == k + r - 1,
                  f"{_deg(nad)} + {_deg(tp)} vs {k + r - 1}"))
    ok_d, md = _hurwitz(dad)
    ok_n, mn = _hurwitz(nad)
    gad0 = float(np.polyval(nad, 0.0) / np.polyval(dad, 0.0)) if np.polyval(dad, 0.0) != 0 else math.inf
    add(Condition("G_ad stable, minimum phase, G_ad(0) != 0 (14)", ok_d and ok_n and gad0 != 0 and math.isfinite(gad0),
                  f"max Re(pole) = {md:.4g}, max Re(zero) = {mn:.4g}, G_ad(0) = {gad0:.4g}"))
    num = np.polymul(np.polymul(dl, nad), tp)
    den = np.polymul(dad, cl)
    ok_h, mh = _hurwitz(den)
    rel = _deg(den) - _deg(num)
    w = numerics.logspace(-4, 5, 4000)       # numerics: the same grid on every CPU
    re = np.real(np.polyval(num, 1j * w) / np.polyval(den, 1j * w))
    i = int(np.argmin(re))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    exp10 = numerics.exp10
    f = lambda lw: float(np.real(np.polyval(num, 1j * exp10(lw)) / np.polyval(den, 1j * exp10(lw))))  # noqa: E731
    res = optimize.minimize_scalar(f, bounds=(numerics.log10(lo), numerics.log10(hi)), method="bounded")
    wmin, remin = (exp10(res.x), res.fun) if res.fun < re[i] else (w[i], re[i])
    rep.min_re_gbar, rep.w_min_re_gbar = float(remin), float(wmin)
    re0 = float(np.real(np.polyval(num, 0) / np.polyval(den, 0))) if np.polyval(den, 0) != 0 else math.inf
    spr = ok_h and remin > 0 and re0 > 0 and rel >= 0
    detail = (f"Hurwitz: {ok_h}; relative degree {rel}; min Re Gbar(jw) = {remin:.4g} at w = {wmin:.4g} rad/s; "
              f"Gbar(0) = {re0:.4g}")
    if rel == 1:
        # lim_{w -> inf} w^2 Re Gbar(jw), evaluated far above every pole and zero
        lim = float(np.real((1j * 1e6) ** 2 * np.polyval(num, 1j * 1e6) / np.polyval(den, 1j * 1e6)) * -1)
        spr = spr and lim > 0
        detail += f"; lim w^2 Re Gbar = {lim:.4g}"
    elif rel != 0:
        spr = False
        detail += " (an SPR function has relative degree 0 or 1)"
    add(Condition("Gbar = G T strictly positive real (16), (22)", spr, detail))
    if _hurwitz(tp)[0]:
        t, y = step_response(tp, 4000)
        final = 1.0 / float(np.polyval(tp, 0.0))
        over = max(0.0, (float(np.max(y)) - final) / abs(final)) * 100.0
        add(Condition("T^-1(s) step response without overshoot", over <= 1e-6, f"overshoot {over:.3g} %"))
    else:
        add(Condition("T^-1(s) step response without overshoot", False, "T(s) is not Hurwitz"))
    return rep


def spr_certificate(params: dict) -> Condition:
    """SPR of ``Gbar = G T`` (16), (22) decided without a frequency grid.

    ``Re Gbar(jw) |den(jw)|^2 = Re[num(jw) conj(den(jw))] = R(w^2)`` with ``R`` a real
    polynomial; with ``den`` Hurwitz and relative degree 1, ``Gbar`` is SPR exactly when
    ``R(0) > 0``, the leading coefficient of ``R`` (which is ``lim w^2 Re Gbar`` times a
    positive factor) is > 0 with ``deg R = p - 1``, and ``R`` has no real root ``x >= 0``
    (its roots by :func:`numpy.roots`; a root counts as real when its imaginary part is
    below 1e-7 of its modulus)."""
    r = int(params["relative_degree"])
    dl, nl = _trim(params["nl_den"]), _trim(params["nl_num"])
    sr = np.zeros(r + 1)
    sr[0] = 1.0
    num = np.polymul(np.polymul(dl, _trim(params["nad_num"])), _trim(params["t_num"]))
    den = np.polymul(_trim(params["nad_den"]), np.polyadd(np.polymul(sr, dl), nl))
    name = "Gbar SPR, polynomial certificate (no grid)"
    p = _deg(den)
    if _deg(num) != p - 1 or not _hurwitz(den)[0]:
        return Condition(name, False, f"relative degree {p - _deg(num)}, den Hurwitz: {_hurwitz(den)[0]}")

    def in_w(poly):             # poly(jw) as a polynomial in w (complex coefficients)
        n = poly.size - 1
        return poly * (1j ** np.arange(n, -1, -1))
    prod = np.polymul(in_w(num), np.conj(in_w(den)))
    rw = np.real(prod)                                    # even polynomial in w
    rx = _trim(rw[::-1][::2][::-1])                       # coefficients of R(x), x = w^2
    roots = np.roots(rx) if rx.size > 1 else np.zeros(0)
    bad = [z for z in roots if abs(z.imag) <= 1e-7 * max(abs(z), 1e-300) and z.real >= 0]
    ok = rx[-1] > 0 and rx[0] > 0 and _deg(rx) == p - 1 and not bad
    return Condition(name, ok, f"R(0) = {rx[-1]:.4g}, leading {rx[0]:.4g}, deg R = {_deg(rx)} (p - 1 = {p - 1}), "
                               f"real roots x >= 0: {len(bad)}")
