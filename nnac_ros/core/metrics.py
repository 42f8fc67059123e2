"""Performance metrics, defined once and used by the simulator, the bag analysis,
the reproduction and the Monte Carlo runs alike.

With ``e = yd - y`` sampled at ``Td``:

* ``iae = sum |e| Td``, ``ise = sum e^2 Td``, ``itae = sum t |e| Td``;
* ``rms_e_last5`` and ``max_abs_e_last5``: over the last 5 s of the run (``t >= t_end - 5``),
  or over the whole run when it is not longer (it diverged early, or was short);
  ``last5_window`` = ``[t_from, t_end]`` [s], the window they cover (:func:`last5_scope`
  says it in words);
* ``overshoot_pct``: ``100 max(0, max(y) - yd_end) / |yd_end|`` (step-like references);
* ``settling_time_2pct``: the first time after which ``|y - yd_end| <= 0.02 |yd_end|``
  for the rest of the run (``None`` if never, or if ``yd_end`` is 0);
* ``tv_u = sum |u_k - u_(k-1)|`` over the run and ``tv_u_after5`` over ``t >= 5 s`` (None
  for a run that ends by 5 s: there is no such window);
* ``int_u2 = sum u^2 Td``, ``max_abs_u``;
* final and maximal ``w_norm``, ``v_norm``, ``phi`` (the maximum over the steps where the
  value is defined: a bag's steps without a controller record are NaN);
* ``diverged`` and ``diverged_at`` [s].
"""
from __future__ import annotations

import math

import numpy as np

LAST_WINDOW_S = 5.0
TV_AFTER_S = 5.0


def _f(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def compute_metrics(t, y, yd, u, td: float, *, w_norm=None, v_norm=None, phi=None,
                    diverged_at: float | None = None, duration: float | None = None) -> dict:
    """Metrics of one run; arrays are samples at ``t = k Td``.

    ``duration`` is the planned run length: a run that diverged early is marked, and its
    windowed metrics are over what exists.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    yd = np.asarray(yd, float)
    u = np.asarray(u, float)
    n = t.size
    out: dict = {"samples": int(n), "td": td,
                 "duration": float(duration) if duration is not None else (float(t[-1] + td) if n else 0.0),
                 "diverged": diverged_at is not None,
                 "diverged_at": diverged_at}
    if n == 0:
        return out
    e = yd - y
    ae = np.abs(e)
    out["iae"] = _f(ae.sum() * td)
    out["ise"] = _f((e * e).sum() * td)
    out["itae"] = _f((t * ae).sum() * td)
    t_end = t[-1] + td
    last = t >= t_end - LAST_WINDOW_S - 1e-9
    out["rms_e_last5"] = _f(np.sqrt(np.mean(e[last] ** 2)))
    out["max_abs_e_last5"] = _f(ae[last].max())
    out["last5_window"] = [round(float(t[last][0]), 9), round(float(t_end), 9)]
    yd_end = yd[-1]
    if abs(yd_end) > 1e-9:
        out["overshoot_pct"] = _f(100.0 * max(0.0, (y.max() - yd_end) / abs(yd_end)))
        outside = np.abs(y - yd_end) > 0.02 * abs(yd_end)
        if not outside[-1]:
            idx = np.flatnonzero(outside)
            out["settling_time_2pct"] = _f(t[idx[-1] + 1]) if idx.size else _f(t[0])
        else:
            out["settling_time_2pct"] = None
    else:
        out["overshoot_pct"] = None
        out["settling_time_2pct"] = None
    du = np.abs(np.diff(u))
    out["tv_u"] = _f(du.sum())
    after = t[1:] >= TV_AFTER_S - 1e-9
    out["tv_u_after5"] = _f(du[after].sum()) if after.any() else None
    out["int_u2"] = _f((u * u).sum() * td)
    out["max_abs_u"] = _f(np.abs(u).max())
    for name, arr in (("w_norm", w_norm), ("v_norm", v_norm), ("phi", phi)):
        if arr is not None and len(arr):
            a = np.asarray(arr, float)
            out[f"{name}_final"] = _f(a[-1])
            defined = a[~np.isnan(a)]
            out[f"{name}_max"] = _f(np.abs(defined).max()) if defined.size else None
    return out


METRIC_LABELS = {
    "iae": "IAE", "ise": "ISE", "itae": "ITAE", "rms_e_last5": "RMS(e) last 5 s",
    "max_abs_e_last5": "max|e| last 5 s", "overshoot_pct": "overshoot [%]",
    "settling_time_2pct": "2% settling [s]", "tv_u": "TV(u)", "tv_u_after5": "TV(u) t>5 s",
    "int_u2": "int u^2", "max_abs_u": "max|u|", "w_norm_final": "||w|| final", "w_norm_max": "||w|| max",
    "v_norm_final": "||V||F final", "v_norm_max": "||V||F max", "phi_final": "phi final", "phi_max": "phi max",
    "diverged": "diverged", "diverged_at": "diverged at [s]",
    # the fault counters of a recorded run (nnac_ros.analysis.runs.COUNTERS)
    "n_saturated": "saturated steps", "invalid_inputs": "invalid inputs (controller)",
    "stale_steps": "stale steps (plant)", "invalid_u": "invalid u (plant)", "period_p99_ms": "period p99 [ms]",
}
#: the metrics over the last 5 s of a run (their window: ``last5_window``)
LAST5_KEYS = ("rms_e_last5", "max_abs_e_last5")


def last5_scope(m: dict) -> str:
    """Which window the ``*_last5`` metrics of ``m`` cover: ``"last 5 s"``, or for a run
    of at most 5 s (short, or one that diverged early) the whole run,
    ``"t = 0-1.34 s, the whole run"``."""
    w = m.get("last5_window")
    if not w or (w[1] - w[0] >= LAST_WINDOW_S - 1e-6 and w[0] > 1e-9):
        return f"last {LAST_WINDOW_S:g} s"
    return f"t = {w[0]:.3g}-{w[1]:.3g} s, the whole run"


def format_table(rows: dict[str, dict], keys=None) -> str:
    """A plain-text table: one column per run (``rows`` maps run name -> metrics)."""
    keys = keys or [k for k in METRIC_LABELS if any(k in m for m in rows.values())]
    names = list(rows)
    w0 = max(len(METRIC_LABELS.get(k, k)) for k in keys) + 2

    def fmt(v):
        if v is None:
            return "-"
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    def cell(k, m):
        text = fmt(m.get(k))
        scope = last5_scope(m)
        if k in LAST5_KEYS and m.get(k) is not None and not scope.startswith("last"):
            text += f" ({scope})"      # a short run: the window is the whole run
        w = m.get("last5_window")
        if k == "tv_u_after5" and m.get(k) is None and w:
            text += f" (the run ends at {w[1]:.3g} s)"      # no t > 5 s
        return text

    cells = {n: [cell(k, rows[n]) for k in keys] for n in names}
    cols = [max([12, len(n) + 2] + [len(c) + 2 for c in cells[n]]) for n in names]
    lines = ["".ljust(w0) + "".join(n.rjust(c) for n, c in zip(names, cols))]
    for i, k in enumerate(keys):
        lines.append(METRIC_LABELS.get(k, k).ljust(w0)
                     + "".join(cells[n][i].rjust(c) for n, c in zip(names, cols)))
    return "\n".join(lines)


class RunningMetrics:
    """The launcher's headline metrics of a run that has no bag, gathered by the plant as
    the run goes, in constant memory, with :func:`compute_metrics`' definitions:
    ``rms_e_last5``, ``max_abs_e_last5`` and ``last5_window`` from the last
    ``LAST_WINDOW_S`` of y_k and u_k (rings indexed by step) and yd_k (the k-th sample of
    the reference, as in a bag; kept by step, as it runs ahead of the loop), ``tv_u`` and
    ``max_abs_u`` running over the whole run.  The same samples as the bag of the run
    (y_k, yd_k, u_applied of step k), so the same figures (``tv_u`` summed as it goes:
    equal to the bag's to ~1e-13 relative)."""

    def __init__(self, td: float):
        self.td = td
        self.size = int(LAST_WINDOW_S / td + 1e-6) + 3
        self.y = [math.nan] * self.size
        self.yd = {}                        # step -> yd (the reference runs ahead: not a ring)
        self.u = [math.nan] * self.size
        self.n = 0                          # steps with their u applied: 0 .. n-1
        self.tv_u = 0.0
        self.max_abs_u = 0.0

    def output(self, k: int, y: float) -> None:
        """y_k was published."""
        self.y[k % self.size] = y

    def reference(self, k: int, yd: float) -> None:
        """The k-th sample of the reference (yd_k) arrived."""
        if k >= self.n - self.size:
            self.yd[k] = yd

    def applied(self, k: int, u: float) -> None:
        """u was integrated over step k (steps come in order)."""
        if self.n:
            self.tv_u += abs(u - self.u[(k - 1) % self.size])
        self.u[k % self.size] = u
        self.max_abs_u = max(self.max_abs_u, abs(u))
        self.n = k + 1
        self.yd.pop(k + 1 - self.size, None)        # out of every window from now on

    def result(self) -> dict:
        """``rms_e_last5``, ``max_abs_e_last5``, ``last5_window`` (None where a yd_k of the
        window never came), ``tv_u``, ``max_abs_u``; ``{}`` before the first step."""
        n = self.n
        if not n:
            return {}
        ks = np.arange(max(0, n - self.size + 1), n)
        slots = ks % self.size
        yd = np.array([self.yd.get(int(k), math.nan) for k in ks])
        m = compute_metrics(ks * self.td, np.array(self.y)[slots], yd, np.array(self.u)[slots], self.td)
        return {"rms_e_last5": m["rms_e_last5"], "max_abs_e_last5": m["max_abs_e_last5"],
                "last5_window": m["last5_window"], "tv_u": _f(self.tv_u), "max_abs_u": _f(self.max_abs_u)}
