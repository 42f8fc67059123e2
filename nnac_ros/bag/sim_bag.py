"""Write an offline simulation run as a bag (``nnac sim --bag DIR``), with the topics and
messages the node network publishes (:mod:`nnac_ros.interface`)."""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .. import interface
from .messages import RecordLayout, encode_clock_array, encode_float64_array
from .metadata import NETWORK_QOS
from .writer import BagWriter, TopicInfo


def sim_topics(res: Any) -> tuple[dict[str, np.ndarray], dict[str, tuple[tuple, np.ndarray]]]:
    """The run's Float64 topics (topic -> values) and record topics (topic -> (fields,
    rows)) as the nodes publish them (``/plant/record``, ``/controller/record``: see
    :mod:`nnac_ros.interface`)."""
    k = res.steps
    floats = {interface.Y: res.y, interface.U: res.u}
    for i, name in enumerate(interface.reference_topics(res.r)):
        floats[name] = res.ref[:, i]
    applied = res.u if res.u_applied is None else res.u_applied
    plant = np.column_stack([res.x.reshape(k, res.n_states), res.delta, applied, res.u_age])
    steps = np.arange(k, dtype=float)       # y_step, y_source, ref_step, u_seq: every step answered in time
    ctrl = np.column_stack([steps, steps, steps, steps + 1.0] + [res.diag[name] for name in interface.CONTROLLER_DIAG])
    records = {interface.PLANT_RECORD: (interface.plant_record_fields(res.n_states), plant),
               interface.CONTROLLER_RECORD: (interface.CONTROLLER_RECORD_FIELDS, ctrl)}
    return floats, records


def write_sim_bag(path: str | os.PathLike, res: Any, params_yaml: str | None = None) -> Path:
    """Write a simulation result with the topics the node network publishes.

    Parameters
    ----------
    path : str or Path
        Bag directory to create (must not exist, or be empty).
    res : nnac_ros.core.run.Run
        A run of :func:`nnac_ros.core.sim.simulate`; its scenario, td, relative degree,
        duration and ``diverged_at`` are stored in ``custom_data`` under the keys the
        recorder uses (:mod:`nnac_ros.interface`, ``BAG_*``), and every topic with the
        QoS the network's publishers offer.
    params_yaml : str, optional
        The run's parameters (a scenario YAML), stored as ``custom_data`` ``nnac.params``
        as the recorder stores them, for ``nnac analyze --replay``.

    Returns
    -------
    Path
        The bag directory. Each step ``k`` carries a ``/clock`` message with the
        simulation time ``t_k`` and one message per topic, all with log time ``t_k`` (ns).
    """
    floats, records = sim_topics(res)
    t_ns = np.rint(np.asarray(res.t, dtype=np.float64) * 1e9).astype(np.int64)
    custom = {interface.BAG_TIMING_MODE: "lockstep", interface.BAG_TD: repr(float(res.td)),
              interface.BAG_RELATIVE_DEGREE: str(res.r), interface.BAG_DURATION: repr(float(res.duration)),
              interface.BAG_WRITTEN_BY: "nnac_ros simulator", interface.BAG_SCENARIO: str(res.name),
              interface.BAG_DIVERGED_AT: str(res.diverged_at), interface.BAG_ENVIRONMENT: interface.environment_json()}
    if params_yaml:
        custom[interface.BAG_PARAMS] = params_yaml
    if getattr(res, "plant_environment", None):
        custom[interface.BAG_PLANT_ENVIRONMENT] = json.dumps(res.plant_environment, sort_keys=True)
    infos = ([TopicInfo(name, interface.FLOAT64, NETWORK_QOS) for name in floats]
             + [TopicInfo(name, interface.FLOAT64_ARRAY, NETWORK_QOS) for name in records])
    # step-major, as a live recording interleaves them (a bag cut short loses whole steps)
    columns = [(interface.CLOCK_TOPIC, encode_clock_array(t_ns).tolist())]
    columns += [(topic, encode_float64_array(np.asarray(v, dtype=np.float64)).tolist()) for topic, v in floats.items()]
    columns += [(topic, RecordLayout(fields).encode_array(rows).tolist()) for topic, (fields, rows) in records.items()]
    clock = TopicInfo(interface.CLOCK_TOPIC, interface.CLOCK, NETWORK_QOS)
    with BagWriter(path, [clock] + infos, custom_data=custom) as bag:
        write = bag.write
        for k, t in enumerate(t_ns.tolist()):
            for topic, payloads in columns:
                write(topic, payloads[k], t)
    return Path(path)
