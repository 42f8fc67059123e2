"""Analysis of recorded or simulated runs: align a bag's topics into per-step arrays and
compute the same metrics as the offline simulator.  ROS-free (numpy + the bag library).

Alignment (:func:`load_run`):

* **lockstep** bags (``custom_data`` ``timing=lockstep``, or written by the simulator,
  ``nnac.scenario`` set, or ``/y`` logged at exactly ``t0 + k Td``): the k-th message of
  every per-step topic is step k.  The reference runs up to 2 steps ahead, so every
  per-step topic is truncated to the number of ``/y`` messages (and to the ``/u`` /
  ``/yd`` count should the recording have stopped between a y and its u).
* **realtime** bags: each topic is zero-order held onto the ``/y`` log times
  ``t_k``, sampled where in the period it is produced, so that receipt-order jitter of
  a few microseconds between topics published together cannot shift a sample by one
  step: the reference at ``t_k`` (latest at or before, what the controller saw with
  ``y_k``); ``/plant/x*`` (published right after ``y_k``) at the middle of period k;
  ``u`` and the controller diagnostics (the reply to ``y_k``) at the latest before
  ``t_(k+1)``, i.e. what the plant held over period k; ``Delta_k`` (published just
  before ``y_(k+1)``) at the middle of period k+1.  Leading steps with no ``u`` yet get
  the plant's initial hold ``u = 0``.

The time base is the plant's ``t_k = k Td`` in both cases (the realtime plant integrates
exactly ``Td`` per tick); the log times are kept in :attr:`Run.log_time_ns`.
"""
from __future__ import annotations

import math
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import topics as T
from .bag import BagError, read_bag, resolve_bag
from .core.metrics import compute_metrics

__all__ = ["Run", "load_run", "analyze", "run_metrics", "bench_analyze", "COUNTERS"]

#: Counter topics (not per step): metric key -> topic; the last value is reported.
COUNTERS = {"n_saturated": T.CONTROLLER_SATURATED, "invalid_inputs": T.CONTROLLER_INVALID,
            "stale_steps": T.PLANT_STALE, "invalid_u": T.PLANT_INVALID_U,
            "period_p99_ms": T.PLANT_PERIOD_P99}
_DIAG = {name: T.CONTROLLER_DIAG_FMT.format(name) for name in T.CONTROLLER_DIAG}


@dataclass
class Run:
    """One run of a bag as per-step arrays (step k at ``t[k] = k td``).

    Attributes
    ----------
    name : str
        Scenario name (simulator bags) or the bag directory's name.
    path : Path
    timing : {'lockstep', 'realtime'}
    td : float
        Sample period [s].
    t : ndarray
        ``k td`` [s].
    log_time_ns : ndarray of int64
        Log times of the ``/y`` messages.
    y, yd, u : ndarray
    yd_derivs : list of ndarray
        ``yd', ..., yd^(r)`` (as many as the bag has ``/yd_d{i}`` topics).
    e : ndarray
        Tracking error ``yd - y`` (the metrics' definition).
    u_l, u_ad, u_r, e_tilde, w_norm, v_norm, phi, delta : ndarray or None
        Controller diagnostics and the plant's true ``Delta``; None when the bag lacks
        the topic (NaN where a shorter topic ends).
    x : ndarray, shape (n, n_states)
        Plant state (zero columns if the bag has none).
    diverged_at : float or None
        From ``/plant/diverged_at`` (first value), else the simulator's
        ``custom_data`` ``nnac.diverged_at``.
    duration : float or None
        Planned run length if the bag says (simulator bags), else None.
    counters : dict of str -> float
        Last value of each fault counter topic present (see :data:`COUNTERS`).
    custom_data : dict
    missing : list of str
        Diagnostic topics the bag lacks.
    warnings : list of str
        Anything odd found while aligning (short topics, inconsistent diagnostics).
    """

    name: str
    path: Path
    timing: str
    td: float
    t: np.ndarray
    log_time_ns: np.ndarray
    y: np.ndarray
    yd: np.ndarray
    yd_derivs: list
    u: np.ndarray
    e: np.ndarray
    u_l: np.ndarray | None
    u_ad: np.ndarray | None
    u_r: np.ndarray | None
    e_tilde: np.ndarray | None
    w_norm: np.ndarray | None
    v_norm: np.ndarray | None
    phi: np.ndarray | None
    delta: np.ndarray | None
    x: np.ndarray
    diverged_at: float | None = None
    duration: float | None = None
    counters: dict = field(default_factory=dict)
    custom_data: dict = field(default_factory=dict)
    missing: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    @property
    def steps(self) -> int:
        return int(self.t.size)


def _float_or_none(s) -> float | None:
    try:
        v = float(s)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _custom(path: Path) -> dict:
    _, _, info = resolve_bag(path)
    return {str(k): str(v) for k, v in ((info or {}).get("custom_data") or {}).items()}


def _zoh(series, at_ns: np.ndarray, strict: bool = False) -> np.ndarray:
    """Latest value at (or, if ``strict``, strictly before) each time; NaN before the first."""
    idx = np.searchsorted(series.log_time_ns, at_ns, side="left" if strict else "right") - 1
    out = series.values[np.maximum(idx, 0)] if len(series.values) else np.full(len(at_ns), np.nan)
    return np.where(idx >= 0, out, np.nan)


def load_run(bag: str | os.PathLike) -> Run:
    """Read a bag and align its signals into per-step arrays (see the module doc).

    Parameters
    ----------
    bag : str or Path
        Bag directory or ``.mcap`` file, recorded by ``recorder_node`` or written by
        ``nnac sim --bag``.

    Returns
    -------
    Run

    Raises
    ------
    BagError
        If the bag cannot be read, or lacks ``/y``, ``/yd`` or ``/u``.
    """
    path = Path(bag)
    custom = _custom(path)
    data = read_bag(path)
    missing_req = [tp for tp in (T.Y, T.YD, T.U) if tp not in data or not len(data[tp].values)]
    if missing_req:
        raise BagError(f"{path}: cannot analyse: no messages on {missing_req} "
                       f"(bag has {sorted(data)})")
    ty = data[T.Y].log_time_ns
    td = _float_or_none(custom.get("td", custom.get("nnac.td")))
    if td is None or td <= 0:
        if len(ty) < 2:
            raise BagError(f"{path}: cannot tell the sample period: no td in custom_data "
                           f"and fewer than 2 /y messages")
        td = float(np.median(np.diff(ty))) * 1e-9
    td_ns = int(round(td * 1e9))
    sim = "nnac.scenario" in custom
    timing = custom.get("timing") or ("lockstep" if sim else None)
    if timing is None:
        k = np.arange(len(ty), dtype=np.int64)
        timing = "lockstep" if np.array_equal(ty - ty[0], np.rint(k * td * 1e9).astype(np.int64)) \
            else "realtime"
    if timing not in ("lockstep", "realtime"):
        raise BagError(f"{path}: custom_data timing is {timing!r}, expected lockstep or realtime")
    warnings: list[str] = []
    r = 0
    while T.YD_DERIV_FMT.format(r + 1) in data:
        r += 1
    x_topics = []
    while T.PLANT_STATE_FMT.format(len(x_topics) + 1) in data:
        x_topics.append(T.PLANT_STATE_FMT.format(len(x_topics) + 1))

    if timing == "lockstep":
        n = min(len(data[tp].values) for tp in (T.Y, T.YD, T.U))
        if n < len(ty):
            warnings.append(f"{len(ty) - n} trailing /y messages without /yd or /u dropped")

        def get(topic, kind=None):
            v = data[topic].values[:n]
            if len(v) < n:
                warnings.append(f"{topic} has {len(v)} messages for {n} steps; padded with NaN")
                v = np.concatenate([v, np.full(n - len(v), np.nan)])
            return v.astype(float, copy=True)
    else:
        n = len(ty)
        nxt = np.append(ty[1:], ty[-1] + td_ns)               # t_(k+1)
        mid = (ty + nxt) // 2                                  # middle of period k
        mid_next = np.append(mid[1:], nxt[-1] + td_ns // 2)    # middle of period k+1
        at = {"ref": (ty, False), "x": (mid, False), "ctrl": (nxt, True), "delta": (mid_next, False)}

        def get(topic, kind):
            when, strict = at[kind]
            return _zoh(data[topic], when, strict)

    y = get(T.Y, "ref") if timing == "lockstep" else data[T.Y].values.astype(float, copy=True)
    yd = get(T.YD, "ref")
    derivs = [get(T.YD_DERIV_FMT.format(i), "ref") for i in range(1, r + 1)]
    u = get(T.U, "ctrl")
    if timing == "realtime":
        lead = np.isnan(u) & (np.cumsum(~np.isnan(u)) == 0)
        u[lead] = 0.0
    diag, missing = {}, []
    for name, topic in _DIAG.items():
        if topic in data and len(data[topic].values):
            diag[name] = get(topic, "ctrl")
        else:
            diag[name] = None
            missing.append(topic)
    delta = get(T.PLANT_DELTA, "delta") if T.PLANT_DELTA in data else None
    if delta is None:
        missing.append(T.PLANT_DELTA)
    x = np.column_stack([get(tp, "x") for tp in x_topics]) if x_topics else np.zeros((n, 0))
    e = yd - y
    if diag["e"] is not None and timing == "lockstep" and n:
        dev = float(np.nanmax(np.abs(diag["e"] - e))) if np.isfinite(diag["e"]).any() else 0.0
        if dev > 1e-9 * max(1.0, float(np.nanmax(np.abs(e)))):
            warnings.append(f"{_DIAG['e']} differs from yd - y by up to {dev:.3g}: the controller "
                            f"diagnostics in this bag may be mislabelled")

    diverged_at = None
    if T.PLANT_DIVERGED in data and len(data[T.PLANT_DIVERGED].values):
        diverged_at = _float_or_none(data[T.PLANT_DIVERGED].values[0])
    elif sim:
        diverged_at = _float_or_none(custom.get("nnac.diverged_at"))
    counters = {key: float(data[tp].values[-1]) for key, tp in COUNTERS.items()
                if tp in data and len(data[tp].values)}
    name = custom.get("nnac.scenario") or (path.name if path.is_dir() else path.stem)
    return Run(name=name, path=path, timing=timing, td=td, t=np.arange(n) * td,
               log_time_ns=ty[:n].copy(), y=y, yd=yd, yd_derivs=derivs, u=u, e=e,
               u_l=diag["u_l"], u_ad=diag["u_ad"], u_r=diag["u_r"], e_tilde=diag["e_tilde"],
               w_norm=diag["w_norm"], v_norm=diag["v_norm"], phi=diag["phi"], delta=delta, x=x,
               diverged_at=diverged_at, duration=_float_or_none(custom.get("nnac.duration")),
               counters=counters, custom_data=custom, missing=missing, warnings=warnings)


def run_metrics(run: Run) -> dict:
    """:func:`~nnac_ros.core.metrics.compute_metrics` of a :class:`Run`, plus its counters."""
    m = compute_metrics(run.t, run.y, run.yd, run.u, run.td, w_norm=run.w_norm,
                        v_norm=run.v_norm, phi=run.phi, diverged_at=run.diverged_at,
                        duration=run.duration)
    m.update(run.counters)
    return m


def analyze(bag: str | os.PathLike) -> dict:
    """Metrics of the run in ``bag``, with the simulator's definitions.

    For a lockstep bag of a scenario they equal ``simulate(scenario).metrics`` key for
    key (``n_saturated`` comes from the ``/controller/saturated`` counter when present).
    """
    return run_metrics(load_run(bag))


def bench_analyze(duration: float = 20.0, repeats: int = 3) -> dict:
    """Time :func:`analyze` (no plots) on a robust simulator bag with every topic.

    Parameters
    ----------
    duration : float
        Simulated run length [s] (default 20 s: 10 000 steps, 17 topics).
    repeats : int
        Timed analyses; the best is reported.

    Returns
    -------
    dict
        ``steps``, ``messages``, ``bag_bytes``, ``analyze_s`` (best), ``load_run_s``
        (best alignment alone), ``metrics_s`` (``analyze_s - load_run_s``),
        ``msgs_per_s``, ``target_s`` (1.0) and ``ok`` (``analyze_s <= target_s``).
    """
    from .bag import bag_info, write_sim_bag
    from .core import Scenario, simulate

    res = simulate(Scenario.load("robust"), duration=duration)
    with tempfile.TemporaryDirectory(prefix="nnac_bench_analyze_") as tmp:
        path = write_sim_bag(Path(tmp) / "robust", res)
        info = bag_info(path)
        size = sum(f.stat().st_size for f in path.iterdir())
        best_a = best_l = float("inf")
        for _ in range(max(1, repeats)):
            t0 = time.perf_counter()
            m = analyze(path)
            best_a = min(best_a, time.perf_counter() - t0)
            t0 = time.perf_counter()
            load_run(path)
            best_l = min(best_l, time.perf_counter() - t0)
    if m["iae"] != res.metrics["iae"]:
        raise RuntimeError("bench_analyze: analyze disagrees with the simulator")
    return {"steps": res.steps, "messages": info.message_count, "bag_bytes": size,
            "analyze_s": best_a, "load_run_s": best_l, "metrics_s": max(0.0, best_a - best_l),
            "msgs_per_s": info.message_count / best_a, "target_s": 1.0, "ok": best_a <= 1.0}
