"""Offline studies over many closed loops: the one runner behind ``nnac montecarlo``
and ``nnac sweep``.

A study is a list of :class:`Run` s, each one offline closed loop
(:func:`nnac_ros.core.sim.simulate`) described by plain data: scenario file,
overrides, run index ``i``, plant perturbation and timing model.  Everything random is
seeded by the run index, never by the worker, so a study gives bit-identical rows
whatever the number of worker processes:

* initial weights: ``controller_node.seed = i``;
* plant perturbation P: every plant coefficient scaled by an independent factor drawn
  from U[1 - P, 1 + P] with ``numpy.random.default_rng(10_000 + i)``;
* synthetic timing (``stale`` P): ``numpy.random.default_rng(20_000 + i)``
  (see :meth:`nnac_ros.core.timing.TimingModel.synthetic`).

:func:`run_many` runs the list in a local process pool (in-process for ``jobs = 1``)
or, with ``scheduler="tcp://HOST:PORT"``, as tasks of an existing Dask cluster (the
``[cluster]`` extra), and returns one row per run, in the order of the list: the same
rows, bit for bit, whatever the engine and the number of workers.
"""
from __future__ import annotations

import math
import os
import re
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nnac_ros import interface
from nnac_ros.core import Scenario, simulate
from nnac_ros.core.params import NODE_SPECS
from nnac_ros.core.plugins import make_plant
from nnac_ros.core.sim import steps_for
from nnac_ros.core.timing import Outage, TimingModel, age_summary
from nnac_ros.interface import UsageError

PERTURB_SEED_BASE = 10_000
STALE_SEED_BASE = 20_000
U_AGE_TOPIC = interface.PLANT_RECORD     # its u_age field: the age of the u applied per step


# ---------------------------------------------------------------------------------------
# checks of the library API (a study called from Python): ValueError naming the argument
# and the allowed range.  The CLI checks the same options where it declares them
# (nnac_ros.runtime.args types), so these see only values that passed there.

def check_seeds(seeds) -> int:
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise UsageError(f"seeds {seeds!r} is invalid; allowed: a whole number >= 1 (the number of runs)")
    return seeds


def check_perturb(perturb) -> float:
    if not (isinstance(perturb, (int, float)) and math.isfinite(perturb) and 0.0 <= perturb < 1.0):
        raise UsageError(f"perturb {perturb!r} is invalid; allowed: a number in [0, 1)")
    return float(perturb)


def check_stale(stale) -> float:
    if not (isinstance(stale, (int, float)) and math.isfinite(stale) and 0.0 <= stale < 1.0):
        raise UsageError(f"stale {stale!r} is invalid; allowed: a probability in [0, 1)")
    return float(stale)


_SCHEDULER_RE = re.compile(r"^tcp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9]([A-Za-z0-9.-]*[A-Za-z0-9])?):([0-9]{1,5})$")
#: How long a study waits for the Dask scheduler to answer [s].
CONNECT_TIMEOUT_S = 10.0
CLUSTER_HINT = "pip install 'nnac-ros[cluster]'"


def check_scheduler(address) -> str:
    """``tcp://HOST:PORT`` (HOST a name, an IPv4 address or ``[IPv6]``, PORT 1-65535):
    the address of a Dask scheduler."""
    m = _SCHEDULER_RE.match(str(address)) if isinstance(address, str) else None
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        raise UsageError(f"--scheduler {address!r}: expected the address of a Dask scheduler as tcp://HOST:PORT, "
                         "e.g. tcp://127.0.0.1:8786")
    return address


def parse_amplitudes(text: str) -> list[float]:
    """``"0.5,1,1.2"`` -> ``[0.5, 1.0, 1.2]``, each in the schema's range of
    ``reference_node.amplitude``."""
    spec = NODE_SPECS["reference_node"]["amplitude"]
    lo, hi = spec.lo, spec.hi
    msg = (f"amplitudes {text!r}: expected a comma-separated list of finite numbers in [{lo:g}, {hi:g}] "
           "(reference_node.amplitude), e.g. 0.5,1,1.2")
    parts = [p.strip() for p in str(text).split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise UsageError(msg) from None
    if not vals or not all(math.isfinite(v) and lo <= v <= hi for v in vals):
        raise UsageError(msg)
    return vals


# ---------------------------------------------------------------------------------------
# timing models as data

@dataclass(frozen=True)
class TimingSpec:
    """How each run's :class:`TimingModel` is made.

    Synthetic: ``stale`` (probability of a missed fresh u per step, drawn per run with
    ``default_rng(20_000 + i)``) and ``outages``.  Recorded: ``ages`` (one realtime
    run's age pattern, the same for every run) with the plant's ``timeout_periods`` and
    ``timeout_action`` of that run (``u_timeout_periods``, ``u_timeout_action``).
    """

    stale: float = 0.0
    outages: tuple = ()
    ages: tuple | None = None
    timeout_periods: int = NODE_SPECS["plant_node"]["u_timeout_periods"].default
    timeout_action: str = NODE_SPECS["plant_node"]["u_timeout_action"].default
    source: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "stale", check_stale(self.stale))
        if self.ages is not None and (self.stale or self.outages):
            raise UsageError("--timing-from cannot be combined with --stale or --outage")

    @property
    def active(self) -> bool:
        return bool(self.stale or self.outages or self.ages is not None)

    def model(self, i: int, steps: int, td: float) -> TimingModel | None:
        if self.ages is not None:
            return TimingModel.recorded(np.asarray(self.ages, np.int64), self.timeout_periods, self.timeout_action)
        if not (self.stale or self.outages):
            return None
        return TimingModel.synthetic(steps, td, self.stale, self.outages, seed=STALE_SEED_BASE + i,
                                     timeout_periods=self.timeout_periods)

    def label(self) -> str:
        if self.ages is not None:
            s = age_summary(self.ages)
            return (f"recorded ({self.source or 'bag'}: {s['steps']} steps, {s['fresh_pct']:.2f} % fresh, "
                    f"timeout {self.timeout_periods}, {self.timeout_action})")
        parts = []
        if self.stale:
            parts.append(f"stale {100 * self.stale:g} %")
        parts += [f"outage {o.start:g}:{o.steps}:{o.mode}" for o in self.outages]
        return ", ".join(parts) or "none"

    def to_dict(self) -> dict:
        if self.ages is not None:
            return {"kind": "recorded", "source": self.source, "timeout_periods": self.timeout_periods,
                    "timeout_action": self.timeout_action,
                    **{k: v for k, v in age_summary(self.ages).items() if k != "age_histogram"}}
        return {"kind": "synthetic" if self.active else "none", "stale": self.stale,
                "outages": [f"{o.start:g}:{o.steps}:{o.mode}" for o in self.outages]}


def synthetic_timing(stale: float = 0.0, outages=()) -> TimingSpec:
    """From CLI values: ``stale`` in [0, 1), outages as ``T:N:hold|zero`` strings."""
    parsed = []
    for o in outages:
        if isinstance(o, Outage):
            parsed.append(o)
            continue
        try:
            parsed.append(Outage.parse(o))
        except ValueError as exc:
            raise UsageError(f"{exc}; allowed: T:N:hold or T:N:zero with start T >= 0 [s], N >= 1 [steps]") from None
    return TimingSpec(stale, tuple(parsed))


#: the plant parameters a recorded age pattern is modelled with (TimingSpec fields)
RECORDED_PLANT_PARAMS = {"u_timeout_periods": "timeout_periods", "u_timeout_action": "timeout_action"}


def _recorded_plant_params(custom: dict) -> dict:
    """The plant's ``u_timeout_periods`` and ``u_timeout_action`` of the run, as the
    :class:`TimingSpec` fields they set, from the ``nnac.params`` custom_data entry (a
    YAML text of the scenario's parameters, either ``plant_node: {ros__parameters:
    ...}`` or ``plant_node: {...}``); each one absent is left out."""
    import yaml

    text = (custom or {}).get(interface.BAG_PARAMS)
    if not text:
        return {}
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise UsageError(f"--timing-from: custom_data nnac.params is not YAML ({exc})".replace("\n", " ")) from None
    if not isinstance(doc, dict):
        return {}
    found: dict = {}
    for sec in (doc.get("plant_node"), doc.get("/**"), doc):
        if isinstance(sec, dict) and isinstance(sec.get("ros__parameters"), dict):
            sec = sec["ros__parameters"]
        if not isinstance(sec, dict):
            continue
        for name, field_name in RECORDED_PLANT_PARAMS.items():
            if name in sec and field_name not in found:
                try:
                    found[field_name] = NODE_SPECS["plant_node"][name].check(sec[name], "plant_node")
                except ValueError as exc:
                    raise UsageError(f"--timing-from: nnac.params: {exc}") from None
    return found


def timing_from_bag(path) -> TimingSpec:
    """The age pattern of a realtime bag: the ``u_age`` of ``/plant/record`` (one per
    step, in log-time order) and the plant's ``u_timeout_periods`` and
    ``u_timeout_action`` from the metadata's ``nnac.params`` (each absent one: the
    schema default)."""
    from nnac_ros.bag import BagError, read_bag, resolve_bag
    want = f"a rosbag2 bag (directory or .mcap) with a {U_AGE_TOPIC} topic (one record per step, field u_age)"
    try:
        _, _, info = resolve_bag(path)
        data = read_bag(path, [U_AGE_TOPIC])
    except (BagError, OSError, ValueError) as exc:
        why = " ".join(str(exc).split())
        raise UsageError(f"--timing-from {path}: expected {want}: {why}") from None
    custom = interface.read_custom_data((info or {}).get("custom_data"))
    if custom.get(interface.BAG_TIMING_MODE) != "realtime":
        raise UsageError(f"--timing-from {path}: expected {want} from a realtime run: this bag is not one "
                         "(custom_data timing is not 'realtime'; a lockstep or simulator run has every age 0)")
    rec = data[U_AGE_TOPIC]
    if "u_age" not in rec.fields and rec.values.size:
        raise UsageError(f"--timing-from {path}: expected {want}: its fields are {list(rec.fields)}")
    a = rec.field("u_age") if rec.values.size else rec.values.reshape(-1)
    if a.size == 0:
        raise UsageError(f"--timing-from {path}: expected {want}: {U_AGE_TOPIC} has no messages")
    if not (np.isfinite(a).all() and (a >= 0).all()):
        raise UsageError(f"--timing-from {path}: {U_AGE_TOPIC} must hold finite ages >= 0 (periods)")
    return TimingSpec(ages=tuple(int(v) for v in np.rint(a)), source=str(path), **_recorded_plant_params(custom))


# ---------------------------------------------------------------------------------------
# the runner

@dataclass(frozen=True)
class Run:
    """One offline closed loop of a study."""

    scenario: str                 # path of the scenario file
    overrides: tuple = ()         # applied first (the study's --set, an amplitude, ...)
    index: int = 0                # run index i: weight seed and the seeds of everything random
    perturb: float = 0.0
    duration: float | None = None
    timing: TimingSpec = field(default_factory=TimingSpec)
    tag: object = None            # carried into the row (e.g. the amplitude of a sweep)


def perturbation_overrides(scenario: Scenario, i: int, perturb: float) -> list[str]:
    """Weight seed i and, with ``perturb`` > 0, the perturbed plant coefficients of run i."""
    ov = [f"controller_node.seed={i}"]
    if perturb > 0:
        pp = scenario.params()["plant_node"]
        k0 = np.asarray(pp["coefficients"] or make_plant(pp["plant"], params=pp).k, float)
        f = np.random.default_rng(PERTURB_SEED_BASE + i).uniform(1.0 - perturb, 1.0 + perturb, k0.size)
        ov.append("plant_node.coefficients=[" + ", ".join(repr(float(v)) for v in k0 * f) + "]")
    return ov


def scenario_ref(sc: Scenario) -> str:
    """How a run names its scenario: a packaged one by name (each worker of a cluster
    resolves it in its own install), any other by its absolute path (which the workers
    must be able to read)."""
    from nnac_ros.core.scenario import scenario_dirs
    path = Path(sc.path).resolve()
    if path.parent in [Path(d).resolve() for d in scenario_dirs()] and path.suffix == ".yaml":
        return path.stem
    return str(path)


def run_scenario(run: Run) -> Scenario:
    """The scenario of ``run``, every override applied."""
    base = Scenario.load(run.scenario, list(run.overrides))
    return Scenario.load(run.scenario, list(run.overrides) + perturbation_overrides(base, run.index, run.perturb))


def simulate_run(run: Run):
    """The :class:`~nnac_ros.core.run.Run` of one run."""
    sc = run_scenario(run)
    pp = sc.params()["plant_node"]
    duration = pp["duration"] if run.duration is None else run.duration
    timing = run.timing.model(run.index, steps_for(duration, pp["td"]), pp["td"])
    return simulate(sc, run.duration, timing=timing)


def run_one(run: Run) -> dict:
    res = simulate_run(run)
    m = res.metrics
    row = {"run": run.index, "diverged": m["diverged"], "diverged_at": m["diverged_at"],
           "rms_e_last5": m.get("rms_e_last5"), "tv_u": m.get("tv_u"), "max_abs_u": m.get("max_abs_u")}
    if run.tag is not None:
        row["tag"] = run.tag
    return row


def run_many(runs: list[Run], jobs: int | None = None, progress=None, scheduler: str | None = None) -> list[dict]:
    """Every run; rows in the order of ``runs``.

    Without ``scheduler``: a local pool of ``jobs`` processes (default: all cores;
    1 = in this process).  With ``scheduler`` (``tcp://HOST:PORT``): one task per run on
    that Dask cluster (``jobs`` is then ignored: the cluster's workers decide).
    ``progress(done, total)`` is called as runs finish."""
    if scheduler is not None:
        return _run_on_cluster(runs, scheduler, progress)      # connect() checks the address
    jobs = jobs or os.cpu_count() or 1
    if jobs < 1:
        raise UsageError(f"--jobs must be >= 1, got {jobs}")
    n = len(runs)
    rows: list = [None] * n
    if jobs == 1 or n <= 1:
        for k, r in enumerate(runs):
            rows[k] = run_one(r)
            if progress:
                progress(k + 1, n)
        return rows
    with ProcessPoolExecutor(max_workers=min(jobs, n)) as pool:
        futs = {pool.submit(run_one, r): k for k, r in enumerate(runs)}
        for done, f in enumerate(as_completed(futs), 1):
            rows[futs[f]] = f.result()
            if progress:
                progress(done, n)
    return rows


def connect(scheduler: str, timeout: float | None = None):
    """A ``distributed.Client`` of the scheduler at ``scheduler``; ``ValueError`` (one
    line: the CLI exits 2) when ``distributed`` is missing or nothing answers."""
    check_scheduler(scheduler)
    try:
        from distributed import Client
    except ImportError:
        raise UsageError(f"--scheduler needs Dask's distributed package: {CLUSTER_HINT}") from None
    timeout = CONNECT_TIMEOUT_S if timeout is None else timeout
    try:
        return Client(scheduler, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise UsageError(f"--scheduler {scheduler}: no Dask scheduler answered within {timeout:g} s ({why})") from None


def _run_on_cluster(runs: list[Run], scheduler: str, progress=None) -> list[dict]:
    """One Dask task per run (``pure=False``: every run is computed, none deduplicated).
    Each run carries its own seeds (its index), so where it runs does not matter."""
    from distributed import as_completed as dask_completed
    n = len(runs)
    rows: list = [None] * n
    client = connect(scheduler)
    try:
        futs = client.map(run_one, runs, pure=False)
        index = {f.key: k for k, f in enumerate(futs)}
        for done, f in enumerate(dask_completed(futs, loop=client.loop), 1):
            rows[index[f.key]] = f.result()
            if progress:
                progress(done, n)
            f.release()
    finally:
        client.close()
    return rows


def same_rows(a: list[dict], b: list[dict]) -> bool:
    """True when two studies' rows are equal bit for bit (every float by its exact
    ``repr``, NaN equal to NaN)."""
    import json
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def dist(values) -> dict:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "median": float(np.median(v)), "p5": float(np.percentile(v, 5)),
            "p95": float(np.percentile(v, 95)), "max": float(v.max()), "mean": float(v.mean())}


def summarize(rows: list[dict]) -> dict:
    """Success rate (no divergence) and the distributions over the runs that did not diverge."""
    ok = [r for r in rows if not r["diverged"]]
    return {"runs": len(rows), "success_rate": len(ok) / len(rows) if rows else float("nan"),
            "rms_e_last5": dist(r["rms_e_last5"] for r in ok), "tv_u": dist(r["tv_u"] for r in ok),
            "diverged_at": dist(r["diverged_at"] for r in rows if r["diverged"]),
            "diverged_runs": [r["run"] for r in rows if r["diverged"]]}
