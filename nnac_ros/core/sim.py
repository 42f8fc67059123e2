"""The offline simulator, with exactly the discrete-time semantics of the node network.

At step ``k`` (``t_k = k Td``):

1. the plant holds ``x_k`` and emits ``y_k = h(x_k)``;
2. the reference emits ``r_k = (yd_k, ..., yd_k^(r))``;
3. the controller computes ``u_k`` from ``y_k`` and ``r_k``;
4. the plant reports ``Delta_k = c u_k - b(x_k, u_k)`` and integrates
   ``x_(k+1) = RK4(x_k, u_k, Td)``.

A run has ``K = round(duration / Td)`` steps (k = 0 .. K-1).

With a :class:`~nnac_ros.core.timing.TimingModel` (realtime timing, replayed or
synthetic) step 4 integrates with ``u_applied_k = u_(k - a_k)`` (0 before the first u,
and where the model applies the safe input), and ``Delta_k`` is that of ``u_applied_k``:
the controller still answers every ``y_k``, as the realtime nodes do.  The divergence guard is
checked on ``x_k`` before it is emitted: a run that diverges at step k records steps
0 .. k-1 and reports ``diverged_at = t_k``.
"""
from __future__ import annotations

import math

import numpy as np

from nnac_ros.interface import UsageError

from .controller import DIAG_FIELDS, ControllerParams, make_controller
from .metrics import compute_metrics
from .plant import PlantSim
from .plugins import make_plant
from .reference import Reference, ReferenceParams
from .run import Run
from .scenario import Scenario


def steps_for(duration: float, td: float) -> int:
    return int(round(duration / td))


def build_plant(p: dict) -> PlantSim:
    """A :class:`PlantSim` from validated ``plant_node`` parameters: the plant their
    ``plant`` spec names (built in, an installed plug-in or ``module:Class``,
    :mod:`nnac_ros.core.plugins`), with their coefficients (and the parameters of its
    own it reads, e.g. ``mujoco_model``).  Raises ``ValueError`` of
    one line naming the plant when it cannot be built (``plant_node`` exits with 2)."""
    plant = make_plant(p["plant"], p["coefficients"] or None, p["initial_state"], p)
    if plant.relative_degree != p["relative_degree"]:
        raise UsageError(f"plant_node: plant {p['plant']!r} has relative degree {plant.relative_degree}, "
                         f"but relative_degree = {p['relative_degree']}")
    return PlantSim(plant, td=p["td"], substeps=p["substeps"], bound=p["divergence_bound"],
                    x0=p["initial_state"])


def build_reference(p: dict) -> Reference:
    return Reference(ReferenceParams(
        signal=p["signal"], amplitude=p["amplitude"], start_time=p["start_time"], frequency=p["frequency"],
        offset=p["offset"], filter_num=tuple(p["filter_num"]), filter_den=tuple(p["filter_den"]),
        relative_degree=p["relative_degree"], td=p["td"]))


def build_controller(p: dict):
    return make_controller(ControllerParams.from_dict(p))


def simulate(scenario: Scenario, duration: float | None = None, timing=None,
             restart_at: int | None = None, resume_from: int | None = None) -> Run:
    """Run a scenario offline.  ``duration`` overrides the scenario's; ``timing`` (a
    :class:`~nnac_ros.core.timing.TimingModel`) gives the u the plant applies per step
    (default: every u on time, as in lockstep).  ``Run.u`` is the controller's
    u; with a timing model ``Run.u_applied`` is what the plant integrated.
    ``restart_at = k``: the controller restarts before step k, from its initial state or
    from the checkpoint taken before step ``resume_from`` (<= k)
    (:class:`~nnac_ros.core.checkpoint.RestartedController`)."""
    params = scenario.params()
    pp, rp, cp = params["plant_node"], params["reference_node"], params["controller_node"]
    td = pp["td"]
    for node, p in (("reference_node", rp), ("controller_node", cp)):
        for k in ("td", "relative_degree", "c"):
            if k in p and p[k] != pp[k]:
                raise UsageError(f"scenario {scenario.name}: {node}.{k} = {p[k]} differs from plant_node.{k} = {pp[k]}")
    duration = pp["duration"] if duration is None else float(duration)
    if not (duration > 0 and math.isfinite(duration)):
        raise UsageError(f"duration must be > 0 s for the offline simulator, got {duration}")
    plant, ref, ctrl = build_plant(pp), build_reference(rp), build_controller(cp)
    if restart_at is not None:
        from .checkpoint import RestartedController
        ctrl = RestartedController(lambda: build_controller(cp), restart_at, resume_from)
    elif resume_from is not None:
        raise UsageError(f"resume_from = {resume_from} needs restart_at (the step the controller restarts at)")
    c = pp["c"]
    r = pp["relative_degree"]
    K = steps_for(duration, td)
    n = plant.plant.n_states
    rows = []                      # (y, u, delta, *ref, *x, *diag) per step: lists are cheaper than
    append = rows.append           # per-element numpy writes in this loop
    diverged_at = None
    us, applied, ages = [], [], []
    # bound methods looked up once (not an attribute lookup per step in the loop)
    ctrl_step, ref_output, ref_step, plant_step = ctrl.step, ref.output, ref.step, plant.step
    y_of, merr = plant.plant.output, plant.plant.modelling_error
    for k in range(K):
        if plant.diverged:
            diverged_at = k * td
            break
        x = plant.x
        y = y_of(x)
        rk = ref_output()
        out = ctrl_step(y, rk)
        u = out[0]
        if timing is not None:
            us.append(u)
            a, zero = timing.at(k)
            u = 0.0 if zero or k - a < 0 else us[k - a]
            applied.append(u)
            ages.append(a)
        append((y, out[0], merr(x, u, c)) + rk + x + out[1:9])
        plant_step(u)
        ref_step()
    a = np.array(rows, dtype=float).reshape(len(rows), 3 + (r + 1) + n + len(DIAG_FIELDS))
    i_ref, i_x, i_d = 3, 3 + r + 1, 3 + r + 1 + n
    res = Run(name=scenario.name, td=td, t=np.arange(len(rows)) * td, y=a[:, 0].copy(), ref=a[:, i_ref:i_x].copy(),
              u=a[:, 1].copy(), diag={name: a[:, i_d + i].copy() for i, name in enumerate(DIAG_FIELDS)},
              x=a[:, i_x:i_d].copy(), delta=a[:, 2].copy(), timing="lockstep" if timing is None else "realtime",
              duration=duration, diverged_at=diverged_at, u_age=np.zeros(len(rows)),
              counters={"n_saturated": ctrl.n_saturated, "invalid_inputs": ctrl.n_invalid})
    res.metrics = compute_metrics(res.t, res.y, res.yd, res.u, td,
                                  w_norm=res.diag["w_norm"], v_norm=res.diag["v_norm"], phi=res.diag["phi"],
                                  diverged_at=diverged_at, duration=duration)
    res.metrics["n_saturated"] = ctrl.n_saturated
    res.plant_environment = plant.plant.environment()
    if timing is not None:
        res.u_applied = np.array(applied, dtype=float)
        res.u_age = np.array(ages, dtype=float)
    return res
