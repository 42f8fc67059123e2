"""Analysis of recorded or simulated runs: align a bag's topics into per-step arrays and
compute the same metrics as the offline simulator.  ROS-free (numpy + the bag library).

Alignment (:func:`load_run`), by message index in both timings, exact:

* step k is the k-th ``/y`` message (y_k) and the k-th sample of every reference topic
  (the controller pairs them so, in both timings; the reference runs ahead and is
  truncated to the steps);
* the k-th ``/plant/record``: x_k, Delta_k, the u the plant integrated over step k and
  its age a_k (0 = fresh; always 0 in lockstep), so ``Run.u`` is what the plant held;
* the controller's diagnostics of step k are those of the u it applied: the
  ``/controller/record`` of step j (its ``y_step``), j = k - a_k (NaN before the first u).
* **lockstep** bags (``custom_data`` ``nnac.timing_mode=lockstep``, as the recorder and
  the simulator write it, or ``/y`` logged at exactly ``t0 + k Td``): a recording cut
  inside its last step (SIGKILL, recovered bag) loses that step whole, so every array
  has the same length without padding (a topic much shorter than the rest is padded
  with NaN instead, with a warning).
* A bag without records (another recorder's, of /y, /yd, /u only): ``u`` by index in
  lockstep; in realtime the latest ``/u`` logged before ``t_(k+1)``.

The time base is the plant's ``t_k = k Td`` in both cases (the realtime plant integrates
exactly ``Td`` per tick); the log times are kept in :attr:`Run.log_time_ns`.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from nnac_ros import interface
from nnac_ros.bag import BagError, read_bag, resolve_bag
from nnac_ros.core.metrics import compute_metrics
from nnac_ros.core.run import Run, no_diagnostics

__all__ = ["Run", "load_run", "analyze", "run_metrics", "COUNTERS"]

#: Counter topics (not per step): metric key -> topic; the last value is reported.
COUNTERS = {"n_saturated": interface.CONTROLLER_SATURATED, "invalid_inputs": interface.CONTROLLER_INVALID,
            "stale_steps": interface.PLANT_STALE, "invalid_u": interface.PLANT_INVALID_U,
            "period_p99_ms": interface.PLANT_PERIOD_P99}


def _float_or_none(s) -> float | None:
    try:
        v = float(s)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _custom(path: Path) -> dict:
    """The bag's custom_data under the current keys (older bags' too: see :mod:`nnac_ros.interface`)."""
    _, _, info = resolve_bag(path)
    return interface.read_custom_data((info or {}).get("custom_data"))


def _align_starts(data: dict, seqs: dict) -> int:
    """Trim the loop's streams of ``data`` (in place) so that each starts at the same step
    k0, and return k0.  A recorder that started after the plant (a plant that is not
    nnac's, already running) holds y from sample ``first`` of the plant's stream, and the
    reference from its own first sample (custom_data ``nnac.sequences``); without that
    key every stream starts at step 0."""
    from nnac_ros.bag.reader import Series
    streams = [t for t in data
               if t in seqs and (t in (interface.Y, interface.PLANT_RECORD) or t.startswith(interface.YD))]
    if not streams:
        return 0
    k0 = max(seqs[t][0] - 1 for t in streams)
    for t in streams:
        d = k0 - (seqs[t][0] - 1)
        if d > 0:
            s = data[t]
            data[t] = Series(s.log_time_ns[d:], s.values[d:], s.fields)
    return k0


def _period_and_timing(ty: np.ndarray, custom: dict, path: Path) -> tuple[float, str]:
    """The sample period (custom_data, else the median /y interval) and the timing mode
    (custom_data, else lockstep where /y is logged at exactly t0 + k Td)."""
    td = _float_or_none(custom.get(interface.BAG_TD))
    if td is None or td <= 0:
        if len(ty) < 2:
            raise BagError(f"{path}: cannot tell the sample period: no td in custom_data "
                           f"and fewer than 2 /y messages")
        td = float(np.median(np.diff(ty))) * 1e-9
    timing = custom.get(interface.BAG_TIMING_MODE)
    if timing is None:
        k = np.arange(len(ty), dtype=np.int64)
        timing = "lockstep" if np.array_equal(ty - ty[0], np.rint(k * td * 1e9).astype(np.int64)) \
            else "realtime"
    if timing not in ("lockstep", "realtime"):
        raise BagError(f"{path}: custom_data {interface.BAG_TIMING_MODE} is {timing!r}, expected lockstep or realtime")
    return td, timing


def _steps(data: dict, timing: str, r: int, prec, crec) -> int:
    """How many steps the run has: those of /y and /yd; in lockstep of /u too, and a
    recording cut inside its last step(s) loses them whole; a realtime run the plant
    stopped has no record of its last y."""
    n = min(len(data[tp].values) for tp in (interface.Y, interface.YD))
    if timing == "lockstep":
        n = min(n, len(data[interface.U].values))
        n_all = min([n] + [len(data[tp].values) for tp in interface.reference_topics(r)[1:]]
                    + [len(rec.values) for rec in (prec, crec) if rec is not None])
        if n - n_all <= 2:          # a recording cut inside its last step(s): drop them whole
            n = n_all
    elif prec is not None and len(prec.values) == n - 1:
        n -= 1                      # a realtime run the plant stopped: its last y has no record
    return n


def _applied_diagnostics(crec, age, k0: int, n: int) -> dict:
    """The controller's diagnostics of the u applied at each of the n steps from k0:
    those of the record of step j = k - age_k (its last, if several; NaN where there is
    none)."""
    j = k0 + np.arange(n) - (np.nan_to_num(age, nan=-1e9).astype(np.int64) if age is not None else 0)
    steps = crec.field("y_step").astype(np.int64)
    row_of = np.full(max(int(steps.max()) + 1 if steps.size else 0, n), -1, dtype=np.int64)
    ok_steps = steps >= 0
    row_of[steps[ok_steps]] = np.flatnonzero(ok_steps)      # the record of each step (its last, if several)
    ok = (j >= 0) & (j < row_of.size)
    rows = np.where(ok, row_of[np.clip(j, 0, row_of.size - 1)], -1)
    ok &= rows >= 0
    diag = {}
    for name in interface.CONTROLLER_DIAG:
        v = crec.field(name)
        diag[name] = np.where(ok, v[np.clip(rows, 0, len(v) - 1)], np.nan)
    return diag


def _signal_warnings(y, yd, u, diag_e, timing: str) -> list[str]:
    """Steps where y, yd or u is undefined; in lockstep, a controller record whose e is
    not yd - y (mislabelled diagnostics)."""
    out, e = [], yd - y
    for label, arr in (("/y", y), ("/yd", yd), ("/u", u)):
        if np.isnan(arr).any():
            out.append(f"{label} is undefined (NaN) at {int(np.isnan(arr).sum())} of {y.size} steps")
    ok = np.isfinite(e) & np.isfinite(diag_e) if diag_e is not None else np.zeros(0, bool)
    if timing == "lockstep" and ok.any():
        dev = float(np.abs(diag_e[ok] - e[ok]).max())
        if dev > 1e-9 * max(1.0, float(np.abs(e[ok]).max())):
            out.append(f"{interface.CONTROLLER_RECORD}[e] differs from yd - y by up to {dev:.3g}: the controller "
                       f"diagnostics in this bag may be mislabelled")
    return out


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
    return align_run(read_bag(path), _custom(path), path)


def command_as_u(data: dict, custom: dict) -> None:
    """A controller with ``u_interface`` float64_multi_array published u as entry
    ``u_index`` of its command (``u0, u1, ...``: ``loop.controller.command_fields``) on a
    remapped /u: that entry becomes ``data[/u]`` (in place) when /u itself has nothing."""
    if interface.U in data and len(data[interface.U].values):
        return
    import yaml
    try:
        cp = (yaml.safe_load(custom.get(interface.BAG_PARAMS) or "") or {}).get(interface.CONTROLLER_NODE, {})
    except yaml.YAMLError:
        return
    cp = (cp or {}).get("ros__parameters", {}) or {}
    if cp.get("u_interface") != "float64_multi_array":
        return
    from nnac_ros.bag.reader import Series
    from nnac_ros.loop.controller import command_fields
    fields = command_fields(int(cp.get("u_size", 1)))
    for s in list(data.values()):
        if tuple(s.fields) == fields and len(s.values):
            data[interface.U] = Series(s.log_time_ns, s.field(f"u{int(cp.get('u_index', 0))}").copy())
            return


def align_run(data: dict, custom: dict, path: Path) -> Run:
    """The :class:`Run` of a bag's streams (see the module doc): ``data`` is topic ->
    :class:`~nnac_ros.bag.reader.Series` as :func:`~nnac_ros.bag.read_bag` gives it (its
    entries are trimmed in place), ``custom`` the bag's custom_data under the current
    keys, ``path`` the bag.  :func:`load_run` aligns what a bag recorded, the replay
    (:attr:`nnac_ros.analysis.replay.ReplayResult.run`) what it re-ran."""
    command_as_u(data, custom)
    missing_req = [tp for tp in (interface.Y, interface.YD, interface.U) if tp not in data or not len(data[tp].values)]
    if missing_req:
        raise BagError(f"{path}: cannot analyse: no messages on {missing_req} "
                       f"(bag has {sorted(data)})")
    k0 = _align_starts(data, interface.read_sequences(custom))
    ty = data[interface.Y].log_time_ns
    td, timing = _period_and_timing(ty, custom, path)
    td_ns = int(round(td * 1e9))
    warnings: list[str] = []
    r = 0
    while interface.YD_DERIV_FMT.format(r + 1) in data:
        r += 1
    prec = data.get(interface.PLANT_RECORD)
    crec = data.get(interface.CONTROLLER_RECORD)
    prec = prec if prec is not None and len(prec.values) else None
    crec = crec if crec is not None and len(crec.values) else None
    n = _steps(data, timing, r, prec, crec)
    if n < len(ty):
        warnings.append(f"the last {len(ty) - n} of {len(ty)} steps are incomplete (some topics "
                        f"end earlier) and were dropped")

    def by_index(values, name):
        v = np.asarray(values, dtype=float)[:n]
        if len(v) < n:
            warnings.append(f"{name} has {len(v)} messages for {n} steps; padded with NaN")
            v = np.concatenate([v, np.full(n - len(v), np.nan)])
        return v.copy()

    y = by_index(data[interface.Y].values, interface.Y)
    yd = by_index(data[interface.YD].values, interface.YD)       # r_k answers y_k, in both timings
    derivs = [by_index(data[interface.YD_DERIV_FMT.format(i)].values, interface.YD_DERIV_FMT.format(i))
              for i in range(1, r + 1)]
    missing = []
    if prec is not None:        # step k: x_k, Delta_k, the u integrated over step k and its age
        fields = [f for f in prec.fields if f.startswith("x")]
        x = np.column_stack([by_index(prec.field(f), f"{interface.PLANT_RECORD}[{f}]") for f in fields]) \
            if fields else np.zeros((n, 0))
        delta = by_index(prec.field("delta"), f"{interface.PLANT_RECORD}[delta]")
        u = by_index(prec.field("u_applied"), f"{interface.PLANT_RECORD}[u_applied]")
        age = by_index(prec.field("u_age"), f"{interface.PLANT_RECORD}[u_age]")
    else:
        missing.append(interface.PLANT_RECORD)
        x, delta, age = np.zeros((n, 0)), None, None
        if timing == "lockstep":
            u = by_index(data[interface.U].values, interface.U)
        else:       # no record of what the plant held: the latest u before t_(k+1)
            su = data[interface.U]
            nxt = np.append(ty[1:n], ty[n - 1] + td_ns) if n else ty[:0]
            jj = np.searchsorted(su.log_time_ns, nxt, side="left") - 1
            u = np.where(jj >= 0, su.values[np.maximum(jj, 0)], 0.0)
    diag = no_diagnostics() if crec is None else _applied_diagnostics(crec, age, k0, n)
    if crec is None:
        missing.append(interface.CONTROLLER_RECORD)
    warnings += _signal_warnings(y, yd, u, diag["e"], timing)
    diverged_at = None
    if interface.PLANT_DIVERGED in data and len(data[interface.PLANT_DIVERGED].values):
        diverged_at = _float_or_none(data[interface.PLANT_DIVERGED].values[0])
    else:
        diverged_at = _float_or_none(custom.get(interface.BAG_DIVERGED_AT))
    duration = _float_or_none(custom.get(interface.BAG_DURATION))
    if duration is not None and diverged_at is None and k0 + n < int(round(duration / td)):
        warnings.append(f"the run ends after {k0 + n} of {int(round(duration / td))} planned steps "
                        f"without diverging: the recording is incomplete")
    counters = {key: float(data[tp].values[-1]) for key, tp in COUNTERS.items()
                if tp in data and len(data[tp].values)}
    name = custom.get(interface.BAG_SCENARIO) or (path.name if path.is_dir() else path.stem)
    return Run(name=name, td=td, t=(k0 + np.arange(n)) * td, y=y, ref=np.column_stack([yd] + derivs), u=u,
               diag=diag, x=x, delta=delta, timing=timing, duration=duration, diverged_at=diverged_at, u_age=age,
               counters=counters, path=path, log_time_ns=ty[:n].copy(), custom_data=custom, missing=missing,
               warnings=warnings)


def run_timing(run: Run) -> dict:
    """A realtime run's timing: the plant's own summary (custom_data ``nnac.timing``:
    fresh share, stale runs, sampling error, period, y -> u latency) and, recomputed
    from the ``u_age`` of ``/plant/record``, the fresh share, longest stale run and age
    histogram."""
    import json

    from nnac_ros.core.timing import age_summary
    out = {}
    text = run.custom_data.get(interface.BAG_TIMING)
    if text:
        try:
            out.update(json.loads(text))
        except ValueError:
            pass
    if run.timing != "realtime" or run.u_age is None:
        return out
    ages = run.u_age[np.isfinite(run.u_age)]        # (NaN: steps past the end of the records)
    a = age_summary(ages.astype(np.int64))
    out.update({"fresh_pct": a["fresh_pct"], "longest_stale_run": a["longest_stale_run"],
                "age_histogram": {str(k): v for k, v in a["age_histogram"].items()}, "steps": a["steps"]})
    return out


def run_diagnostics(run: Run) -> dict:
    """The worst ``/diagnostics`` level seen per node (``{}`` for a bag without it, e.g. a
    simulator bag): see :func:`nnac_ros.loop.diagnostics.worst_levels`."""
    from nnac_ros.loop.diagnostics import worst_levels
    return worst_levels(run.path)


def run_metrics(run: Run) -> dict:
    """:func:`~nnac_ros.core.metrics.compute_metrics` of a :class:`Run`, plus its counters."""
    m = compute_metrics(run.t, run.y, run.yd, run.u, run.td, w_norm=run.diag["w_norm"],
                        v_norm=run.diag["v_norm"], phi=run.diag["phi"], diverged_at=run.diverged_at,
                        duration=run.duration)
    m.update(run.counters)
    return m


def analyze(bag: str | os.PathLike) -> dict:
    """Metrics of the run in ``bag``, with the simulator's definitions.

    For a lockstep bag of a scenario they equal ``simulate(scenario).metrics`` key for
    key (``n_saturated`` comes from the ``/controller/saturated`` counter when present).
    """
    return run_metrics(load_run(bag))
