"""One run of the loop as per-step arrays, wherever it comes from: the offline simulator
(:func:`nnac_ros.core.sim.simulate`) and a bag (:func:`nnac_ros.analysis.runs.load_run`) give
the same type, with the same meaning of every field.

Step k is at ``t[k] = k td``; every per-step array has one row per step.  What a
source does not hold is None (or empty), as each field says.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..interface import CONTROLLER_DIAG

__all__ = ["Run", "no_diagnostics"]


def no_diagnostics() -> dict:
    """The ``diag`` of a run without the controller's record: every name, None."""
    return dict.fromkeys(CONTROLLER_DIAG)


@dataclass
class Run:
    """One run as per-step arrays (step k at ``t[k] = k td``).

    Attributes
    ----------
    name : str
        The scenario's name (a bag that does not say: the bag's name).
    td : float
        Sample period [s].
    t : ndarray
        ``k td`` [s] (a bag whose recorder started late: from its first step on).
    y : ndarray
        Plant output y_k.
    ref : ndarray, shape (steps, r + 1)
        The reference sample r_k = (yd_k, yd'_k, ..., yd^(r)_k) that the controller
        paired with y_k; ``yd``, ``yd_derivs`` and ``r`` read it.
    u : ndarray
        The u of step k: the controller's (the simulator), what the plant held over the
        step (a bag: ``u_applied`` of ``/plant/record``; without the record ``/u`` by
        index in lockstep, in realtime the latest ``/u`` before t_(k+1)).
    diag : dict of str -> ndarray or None
        The controller's diagnostics of the u applied at step k, every name of
        :data:`nnac_ros.interface.CONTROLLER_DIAG` (``u_l, u_ad, u_r, e, e_tilde,
        w_norm, v_norm, phi``): ``run.diag["u_ad"]``.  Every value is None for a bag
        without ``/controller/record``; NaN where a realtime u has no record.
    x : ndarray, shape (steps, n_states)
        Plant state x_k (no columns: a bag without ``/plant/record``).
    delta : ndarray or None
        The plant's true modelling error Delta_k; None without ``/plant/record``.
    timing : {'lockstep', 'realtime'}
        Lockstep: every u applied at its own step; realtime: a u could be late (a
        realtime recording, or the simulator with a timing model).
    duration : float or None
        The planned run length (None: a bag that does not say).
    diverged_at : float or None
        When the divergence guard tripped [s]; None: it did not.
    u_applied : ndarray or None
        The u the plant integrated where it is not ``u``: the simulator with a timing
        model.  None: ``u`` is what the plant integrated.
    u_age : ndarray or None
        Age in periods (k - j) of the u the plant integrated at step k (0 = fresh);
        None: a bag without ``/plant/record``.
    metrics : dict or None
        The simulator's metrics (:func:`~nnac_ros.core.metrics.compute_metrics` and
        ``n_saturated``); None for a bag's run, whose metrics
        :func:`nnac_ros.analysis.runs.run_metrics` computes.
    counters : dict of str -> float
        The run's fault counters by metric key (:data:`nnac_ros.analysis.runs.COUNTERS`):
        a bag's last value of each counter topic it holds; the simulator's
        ``n_saturated`` and ``invalid_inputs``.
    path : Path or None
        The bag (None: a run of the simulator).
    log_time_ns : ndarray of int64 or None
        Log times of the bag's ``/y`` messages (None: a run of the simulator).
    custom_data : dict
        The bag's ``custom_data`` (empty: a run of the simulator).
    missing : list of str
        Record topics the bag lacks.
    warnings : list of str
        Anything odd found while aligning a bag (short topics, inconsistent diagnostics).
    plant_environment : dict
        What beyond nnac's versions decided the plant's bits (``Plant.environment``:
        plant mujoco's version and model hash); empty for nnac's RK4 plants and bags.
    """

    name: str
    td: float
    t: np.ndarray
    y: np.ndarray
    ref: np.ndarray
    u: np.ndarray
    diag: dict
    x: np.ndarray
    delta: np.ndarray | None
    timing: str = "lockstep"
    duration: float | None = None
    diverged_at: float | None = None
    u_applied: np.ndarray | None = None
    u_age: np.ndarray | None = None
    metrics: dict | None = None
    counters: dict = field(default_factory=dict)
    path: Path | None = None
    log_time_ns: np.ndarray | None = None
    custom_data: dict = field(default_factory=dict)
    missing: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    plant_environment: dict = field(default_factory=dict)

    @property
    def steps(self) -> int:
        return int(self.t.size)

    @property
    def r(self) -> int:
        """The relative degree: how many derivatives of yd the reference gives."""
        return self.ref.shape[1] - 1

    @property
    def n_states(self) -> int:
        return self.x.shape[1]

    @property
    def yd(self) -> np.ndarray:
        return self.ref[:, 0]

    @property
    def yd_derivs(self) -> list:
        """``[yd', ..., yd^(r)]``."""
        return [self.ref[:, i] for i in range(1, self.ref.shape[1])]

    @property
    def e(self) -> np.ndarray:
        """The tracking error ``yd - y`` (the metrics' definition)."""
        return self.ref[:, 0] - self.y
