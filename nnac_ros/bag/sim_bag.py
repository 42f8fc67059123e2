"""Write an offline simulation run as a bag (``nnac sim --bag DIR``)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .writer import BagWriter, TopicInfo


def write_sim_bag(path: str | os.PathLike, res: Any, params_yaml: str | None = None) -> Path:
    """Write a simulation result with the topics the node network publishes.

    Parameters
    ----------
    path : str or Path
        Bag directory to create (must not exist, or be empty).
    res : SimResult
        Anything with ``t`` (sample times in s, from 0) and ``series()`` returning
        topic -> values arrays of the same length; ``scenario``, ``td``, ``duration``
        and ``diverged_at`` are stored in ``custom_data`` when present.
    params_yaml : str, optional
        The run's parameters (a scenario YAML), stored as ``custom_data`` ``nnac.params``
        as the recorder stores them, for ``nnac analyze --replay``.

    Returns
    -------
    Path
        The bag directory. Each step ``k`` carries a ``/clock`` message with the
        simulation time ``t_k`` and one Float64 message per topic, all with log time
        ``t_k`` (ns).
    """
    series = res.series()
    t_ns = np.rint(np.asarray(res.t, dtype=np.float64) * 1e9).astype(np.int64)
    custom = {f"nnac.{k}": str(getattr(res, k)) for k in
              ("scenario", "td", "duration", "diverged_at") if hasattr(res, k)}
    if params_yaml:
        custom["nnac.params"] = params_yaml
    with BagWriter(path, [TopicInfo.float64(name) for name in series],
                   custom_data=custom) as bag:
        bag.write_float64_table(t_ns, series, clock=True)
    return Path(path)
