"""Monte Carlo throughput: runs/s on a local process pool and on a Dask cluster of 2
worker processes (a ``LocalCluster`` bound to 127.0.0.1, no dashboard); the rows of
both are checked to be identical."""
from __future__ import annotations

import os
import time


def local_cluster(n_workers: int = 2):
    """A ``distributed.LocalCluster`` of ``n_workers`` single-threaded processes, every
    socket on 127.0.0.1, no dashboard."""
    from distributed import LocalCluster
    return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address=None)


def montecarlo_rate(seeds: int = 40, duration: float = 20.0, perturb: float = 0.2, jobs: int | None = None,
                    workers: int = 2, scenario: str = "robust", progress=None) -> dict:
    """``seeds`` runs of ``scenario`` (``duration`` s each, perturbation ``perturb``)
    locally (``jobs`` processes, default all cores) and on a ``workers``-process
    LocalCluster: ``runs_per_s`` of each (the cluster's start-up excluded, given as
    ``startup_s``, with a warm-up study that makes the workers import nnac_ros) and
    ``identical`` (the two studies' rows equal, bit for bit)."""
    from nnac_ros.studies.montecarlo import montecarlo
    from nnac_ros.studies.runner import same_rows
    jobs = jobs or os.cpu_count() or 1
    t0 = time.perf_counter()
    local = montecarlo(scenario, seeds, perturb, jobs, duration=duration, progress=progress)
    local_s = time.perf_counter() - t0
    out = {"scenario": scenario, "seeds": seeds, "duration": duration, "perturb": perturb,
           "local": {"jobs": jobs, "wall_s": local_s, "runs_per_s": seeds / local_s}}
    try:
        import distributed  # noqa: F401
    except ImportError:
        out["cluster"] = {"skipped": "distributed is not installed (pip install 'nnac-ros[cluster]')"}
        return out
    t0 = time.perf_counter()
    with local_cluster(workers) as cluster:
        # warm-up, not timed: the workers import nnac_ros once, as a long-lived cluster's have
        montecarlo(scenario, workers, perturb, duration=0.1, scheduler=cluster.scheduler_address)
        startup = time.perf_counter() - t0
        t0 = time.perf_counter()
        dist = montecarlo(scenario, seeds, perturb, duration=duration, progress=progress,
                          scheduler=cluster.scheduler_address)
        dist_s = time.perf_counter() - t0
    out["cluster"] = {"workers": workers, "startup_s": startup, "wall_s": dist_s, "runs_per_s": seeds / dist_s}
    out["identical"] = same_rows(local["runs"], dist["runs"])
    return out
