"""``nnac analyze BAG --replay``: re-run the core offline on what the nodes received,
and compare with the bag sample for sample, bit for bit.

What each node received is in the bag:

* the plant integrated the ``u_applied`` of its ``/plant/record`` (in both timings: in
  lockstep it is ``/u``, or the safe 0 that replaced an invalid u): from ``x(0)`` the
  replayed plant must emit the recorded ``/y`` and report the recorded x_k and Delta_k;
* the controller stepped its law once per record of ``/controller/record``, with the
  y of index ``y_source`` and the reference sample ``ref_step`` (both the step ``y_step``
  itself, but in realtime for a lost y or reference sample), and published a u where
  ``u_seq`` > 0: the replayed controller, fed those, must publish the recorded ``/u`` and
  record (a u stream that restarts, ``u_seq`` back to 1, is a new controller: replayed
  from its initial state; a managed controller re-activated with ``activate_from``
  initial or checkpoint, on record in ``/controller/lifecycle``, is replayed from its
  initial state or the ``resume_from`` file at that step; while it was inactive it took
  no step, so nothing is replayed there);
* the reference publishes its samples in order: the replayed one must give the
  recorded ``/yd, /yd_d1, ...``.

The parameters come from the bag (``custom_data`` ``nnac.params``, written by the
recorder from the launcher's parameters file, and by ``nnac sim --bag``) or from
``--params FILE``.  Parameters changed at run time (``ros2 param set``) are not in the
bag: a run retuned live does not replay, and the first differing step says where.

The replayed signals, aligned into steps as :func:`nnac_ros.analysis.runs.load_run` aligns the
recorded ones, are :attr:`ReplayResult.run`: the same :class:`~nnac_ros.core.run.Run`.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from nnac_ros import interface
from nnac_ros.core.controller import DIAG_FIELDS
from nnac_ros.core.run import Run
from nnac_ros.core.scenario import Scenario
from nnac_ros.core.sim import build_controller, build_plant, build_reference
from nnac_ros.interface import UsageError

from .runs import command_as_u


@dataclass
class ReplayResult:
    identical: bool
    compared: dict            # signal (a topic, or topic[field] of a record) -> samples compared
    first_difference: tuple | None = None    # (signal, step, recorded, replayed)
    replayed: dict = field(default_factory=dict, repr=False)    # topic -> Series: the bag, replayed
    custom_data: dict = field(default_factory=dict, repr=False)
    bag: Path | None = None
    #: (signal, its largest difference in units in the last place: None for a NaN or a
    #: sample one side lacks) over every signal compared; None: no difference
    largest_difference: tuple | None = None
    #: (field, recorded, here): the first field of the recording's nnac.environment that
    #: differs from this process's (interface.environment: the versions first, then the
    #: machine); None: the same environment, or a bag that does not record it
    environment_difference: tuple | None = None
    recorded_environment: dict | None = field(default=None, repr=False)
    #: (field, recorded, here): the first field of the bag's nnac.plant_environment (a plant whose
    #: engine decides its bits: plant mujoco) that differs here; None: the same, or none recorded
    plant_environment_difference: tuple | None = None
    #: the bag records a plant environment (its engine's arithmetic is not nnac's: the machine matters)
    engine_plant: bool = False

    @property
    def run(self) -> Run:
        """The replayed run, aligned as :func:`~nnac_ros.analysis.runs.load_run` aligns the
        recorded one: the bag's streams with every replayed signal in place of the
        recorded one (those not replayed, e.g. ``/y`` of a plant that is not nnac's, as
        recorded), each cut where its replay ends.  ``BagError`` as ``load_run``'s."""
        from nnac_ros.analysis.runs import align_run
        return align_run(dict(self.replayed), self.custom_data, self.bag)

    def message(self) -> str:
        if self.identical:
            n = sum(self.compared.values())
            plant = (f"plant {self.compared[interface.Y]:,} steps" if interface.Y in self.compared
                     else f"no {interface.PLANT_RECORD}: the plant is not nnac's, not replayed")
            return (f"replay identical: {len(self.compared)} signals, {n:,} samples bit for bit "
                    f"({plant}, controller {self.compared.get(interface.U, 0):,} steps)")
        topic, k, rec, rep = self.first_difference
        text = f"replay differs: {topic} at step {k}: recorded {rec!r}, replayed {rep!r}"
        if self.largest_difference is not None:
            sig, ulp = self.largest_difference
            text += (f"; largest difference {ulp:,} ulp ({sig})" if ulp is not None
                     else f"; {sig} differs beyond a last-place difference (NaN, or a sample missing)")
        return text + "; " + self.environment_note()

    def environment_note(self) -> str:
        """Whether the recording's environment is this process's, naming the first field
        that differs (the plant's engine first: its version decides the plant's bits)."""
        if self.plant_environment_difference is not None:
            key, rec, here = self.plant_environment_difference
            return (f"recorded with another plant environment: {key} {rec} there, {here} here (it decides the "
                    "plant's bits)")
        if self.recorded_environment is None:
            return "the bag does not record its environment (nnac.environment)"
        if self.environment_difference is None:
            if not all(k in self.recorded_environment for k in interface.MACHINE):
                return "recorded with the same versions; the bag does not record the machine it was made on"
            return "recorded in this environment (the same versions and machine)"
        key, rec, here = self.environment_difference
        why = ("these versions decide the bits" if key in interface.BITS
               else "the machine: the plant's engine (MuJoCo) gives the same bits only on the same kind of CPU"
               if self.engine_plant else "the machine: nnac's arithmetic gives the same bits on any")
        return f"recorded with another environment: {key} {rec} there, {here} here ({why})"


def bag_scenario(bag, params_file: str | os.PathLike | None = None) -> Scenario:
    """The scenario a bag was recorded with (``custom_data`` ``nnac.params``), or the
    parameters file given instead."""
    from nnac_ros.bag.reader import resolve_bag
    if params_file is not None:
        return Scenario.load(str(params_file))
    _, _, info = resolve_bag(bag)
    custom = interface.read_custom_data((info or {}).get("custom_data"))
    text = custom.get(interface.BAG_PARAMS)
    if not text:
        raise UsageError(f"{bag}: the bag holds no parameters (custom_data nnac.params); pass --params FILE, "
                         "the parameters file of the run")
    doc = yaml.safe_load(text)
    return Scenario(custom.get(interface.BAG_SCENARIO, "bag"), None, doc)


def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64)).view(np.int64)


def _ordered(bits: np.ndarray) -> np.ndarray:
    """Float bits as integers in the floats' order: neighbours differ by 1 (-0 and +0 equal)."""
    return np.where(bits < 0, np.int64(-2 ** 63) - bits, bits)


def ulp_distance(recorded, replayed) -> int | None:
    """The largest difference of two equally long float arrays in units in the last
    place (floats between them, +1); None where one side is NaN and the other not."""
    a, b = np.asarray(recorded, dtype=np.float64), np.asarray(replayed, dtype=np.float64)
    nan_a, nan_b = np.isnan(a), np.isnan(b)
    if np.any(nan_a != nan_b):
        return None
    keep = ~nan_a
    if not np.any(keep):
        return 0
    d = np.abs(_ordered(_bits(a[keep])).astype(object) - _ordered(_bits(b[keep])).astype(object))
    return int(d.max())


def _compare(out: dict, topic: str, recorded, replayed) -> tuple | None:
    """None, or ``(topic, step, recorded, replayed, largest difference in ulp)`` of the
    first sample whose bits differ."""
    n = min(len(recorded), len(replayed))
    a, b = _bits(recorded[:n]), _bits(replayed[:n])
    out[topic] = n
    bad = np.flatnonzero(a != b)
    if bad.size:
        k = int(bad[0])
        ulp = ulp_distance(np.asarray(recorded[:n], dtype=float)[bad], np.asarray(replayed[:n], dtype=float)[bad])
        return topic, k, float(recorded[k]), float(replayed[k]), ulp
    return None


def _in_place(s, replayed, start: int = 0):
    """The recorded Series ``s`` with replayed samples in place of its own from index
    ``start``, cut where they end; ``replayed``: the samples, or (a record) field -> samples."""
    from nnac_ros.bag.reader import Series
    cols = list(replayed.items()) if isinstance(replayed, dict) else [(None, replayed)]
    n = max(0, min([len(s.values) - start] + [len(c) for _, c in cols]))
    v = s.values[:start + n].copy()
    for f, c in cols:
        if f is None:
            v[start:start + n] = np.asarray(c, dtype=float)[:n]
        else:
            v[start:start + n, s.fields.index(f)] = np.asarray(c, dtype=float)[:n]
    return Series(s.log_time_ns[:start + n], v, s.fields)


def _replay_plant(plant, pp: dict, prec, y_rec, compared: dict, diffs: list) -> tuple:
    """The plant (a fresh :class:`~nnac_ros.core.plant.PlantSim`) from x(0) on the u it
    integrated: its /y and record must come out.  Returns the replayed /y, x and Delta."""
    u_applied = prec.field("u_applied")
    n_x = plant.plant.n_states
    ys, xs, deltas = [], [], []
    for u in u_applied.tolist():
        ys.append(plant.output())
        xs.append(plant.x)
        deltas.append(plant.modelling_error(u, pp["c"]))
        plant.step(u)
        if plant.diverged:
            break
    if not plant.diverged:
        ys.append(plant.output())        # y_K after the last step (a realtime plant emits it)
    xs = np.array(xs, dtype=float).reshape(len(xs), n_x)
    diffs.append(_compare(compared, interface.Y, y_rec, ys))
    for i, f in enumerate(interface.plant_record_fields(n_x)[:n_x]):
        diffs.append(_compare(compared, f"{interface.PLANT_RECORD}[{f}]", prec.field(f), xs[:, i]))
    diffs.append(_compare(compared, f"{interface.PLANT_RECORD}[delta]", prec.field("delta"), deltas))
    return ys, xs, deltas


def _values(data: dict, topic: str) -> np.ndarray:
    s = data.get(topic)
    return s.values if s is not None else np.zeros(0)


def replay(bag, params_file=None) -> ReplayResult:
    """Replay the plant, the controller and the reference of ``bag`` offline."""
    from nnac_ros.bag import read_bag
    from nnac_ros.bag.reader import resolve_bag
    p = bag_scenario(bag, params_file).params()
    data = read_bag(bag)
    compared: dict[str, int] = {}
    diffs = []
    prec, crec = data.get(interface.PLANT_RECORD), data.get(interface.CONTROLLER_RECORD)
    has_plant = prec is not None and bool(prec.fields)
    replayed = dict(data)       # the bag's streams, each replayed signal in place of the recorded one
    custom = interface.read_custom_data((resolve_bag(bag)[2] or {}).get("custom_data"))
    plant_diff = None
    if has_plant:
        plant = build_plant(p["plant_node"])
        plant_diff = _plant_environment(bag, custom, plant.plant.environment())
        ys, xs, deltas = _replay_plant(plant, p["plant_node"], prec, _values(data, interface.Y), compared, diffs)
        if interface.Y in data:
            replayed[interface.Y] = _in_place(data[interface.Y], ys)
        names = interface.plant_record_fields(xs.shape[1])[:xs.shape[1]]
        replayed[interface.PLANT_RECORD] = _in_place(prec, {**{f: xs[:, i] for i, f in enumerate(names)},
                                                            "delta": deltas})
    elif crec is None or not crec.fields:
        raise UsageError(f"{bag}: the bag has neither {interface.PLANT_RECORD} (the u the plant integrated) nor "
                         f"{interface.CONTROLLER_RECORD}: nothing to replay")
    seqs = interface.read_sequences(custom)
    command_as_u(data, custom)          # (u_interface float64_multi_array)
    refs, off_r = _replay_reference(data, p["reference_node"], seqs, compared, diffs, replayed)
    _replay_controller(data, p["controller_node"], seqs, refs, off_r, compared, diffs, replayed)
    found = [d for d in diffs if d is not None]
    first = min(found, key=lambda d: d[1])[:4] if found else None     # the earliest step (ties: plant first)
    largest = None
    if found:
        unbounded = next((d for d in found if d[4] is None), None)
        largest = (unbounded[0], None) if unbounded else max(((d[0], d[4]) for d in found), key=lambda t: t[1])
    y_rec = _values(data, interface.Y)
    if first is None and has_plant and compared.get(interface.Y, 0) < len(y_rec):
        first = (interface.Y, compared[interface.Y], float(y_rec[compared[interface.Y]]), None)   # recorded beyond
        largest = (interface.Y, None)
    recorded_env, env_diff = _environments(custom)
    return ReplayResult(first is None, compared, first, replayed, custom, Path(bag), largest, env_diff, recorded_env,
                        plant_diff, interface.BAG_PLANT_ENVIRONMENT in custom)


def _plant_environment(bag, custom: dict, here: dict):
    """The bag's ``nnac.plant_environment`` against the replayed plant's: ``ValueError``
    (a replay refused, exit 2) when the model file's sha256 differs; else the first other
    field that differs (the engine's version), or None."""
    import json

    text = custom.get(interface.BAG_PLANT_ENVIRONMENT)
    try:
        recorded = json.loads(text) if text else {}
    except ValueError:
        recorded = {}
    if not isinstance(recorded, dict) or not recorded:
        return None
    sha = recorded.get("model_sha256")
    if sha and sha != here.get("model_sha256"):
        raise UsageError(f"{bag}: the plant's model differs from the recorded one: {here.get('model_path')} has "
                         f"sha256 {str(here.get('model_sha256'))[:16]}..., the bag was recorded with "
                         f"{recorded.get('model')} of sha256 {sha[:16]}...: replay refused (the same model file "
                         "is needed; --params FILE can name it)")
    for key in sorted(recorded):
        if key not in ("model", "model_path", "model_sha256") and recorded[key] != here.get(key):
            return key, recorded[key], here.get(key)
    return None


def _environments(custom: dict) -> tuple:
    """The recording's ``nnac.environment`` (None: the bag has none) and its first field
    that differs from this process's."""
    import json

    text = custom.get(interface.BAG_ENVIRONMENT)
    try:
        recorded = json.loads(text) if text else None
    except ValueError:
        recorded = None
    if not isinstance(recorded, dict):
        return None, None
    return recorded, interface.first_difference(recorded, interface.environment())


def _replay_reference(data, rp, seqs, compared, diffs, replayed) -> tuple[list, int]:
    """The reference re-generated and compared.  Sample j is the (j+1)-th of its stream; a
    recorder that started late holds them from sample ``first`` on (``nnac.sequences``).
    Returns the recorded streams, cut to start at the same sample, and that sample's index."""
    ref = build_reference(rp)
    ref_topics = interface.reference_topics(rp["relative_degree"])
    r_off = {t: (seqs[t][0] - 1 if t in seqs else 0) for t in ref_topics}
    cut = dict.fromkeys(ref_topics, 0)
    if len(set(r_off.values())) > 1:      # start every reference topic at the same sample
        top = max(r_off.values())
        cut = {t: top - r_off[t] for t in ref_topics}
        r_off = dict.fromkeys(ref_topics, top)
    refs_cut = {t: _values(data, t)[cut[t]:] for t in ref_topics}
    off_r = r_off[ref_topics[0]]
    n_ref = min(len(refs_cut[t]) for t in ref_topics)
    rs = []
    for j in range(off_r + n_ref):
        if j >= off_r:
            rs.append(ref.output())
        ref.step()
    rs = np.array(rs, dtype=float).reshape(n_ref, len(ref_topics))
    for i, topic in enumerate(ref_topics):
        diffs.append(_compare(compared, topic, refs_cut[topic], rs[:, i]))
        if topic in data:
            replayed[topic] = _in_place(data[topic], rs[:, i], cut[topic])
    return [refs_cut[t][:n_ref] for t in ref_topics], off_r


def _controller_schedule(crec, n_y: int, off_y: int, off_r: int, n_ref: int, n_u: int):
    """Per replayed step: the indices of the y and reference sample it used (into the bag's
    streams) and its u's sequence number (0: not published); the count of steps the bag
    holds the inputs of.  Without the controller's record: the j-th y with the j-th sample."""
    if crec is None or not crec.fields:
        n_c = min(n_u, n_y, n_ref)
        steps = np.arange(n_c)
        return n_c, steps, steps, np.arange(1, n_c + 1)
    n_c = len(crec.values)
    y_step = crec.field("y_step").astype(np.int64)
    y_src = crec.field("y_source").astype(np.int64) if "y_source" in crec.fields else y_step
    r_src = crec.field("ref_step").astype(np.int64) if "ref_step" in crec.fields else y_step
    u_seq = crec.field("u_seq").astype(np.int64) if "u_seq" in crec.fields else np.arange(1, n_c + 1)
    y_src, r_src = y_src - off_y, r_src - off_r
    beyond = np.flatnonzero((y_src < 0) | (y_src >= n_y) | (r_src < 0) | (r_src >= n_ref))
    if beyond.size:         # steps whose inputs the bag does not hold (a recording cut short)
        n_c = int(beyond[0])
    return n_c, y_src, r_src, u_seq


def _restarts(u_seq, n_c: int) -> set:
    """Steps where a new controller took over (the u stream's sequence falls): the one
    after the old controller's last published u."""
    restarts, last_pos, last_seq = set(), -1, 0
    for i in range(n_c):
        if u_seq[i] > 0:
            if u_seq[i] <= last_seq:
                restarts.add(last_pos + 1)
            last_pos, last_seq = i, u_seq[i]
    return restarts


def _activations(events) -> dict:
    """Controller record index -> how a re-activation started the law (``activate_from``),
    from ``/controller/lifecycle``: the activations that did not keep the law's state."""
    if events is None or not events.fields or "activate_from" not in events.fields:
        return {}
    from nnac_ros.loop.controller import ACTIVATE_FROM
    return {int(k): ACTIVATE_FROM[int(how)] for k, how in zip(events.field("steps"), events.field("activate_from"))
            if how >= 0}


def _activated_law(cp: dict, how: str):
    """The law as a re-activation with ``activate_from`` = ``how`` started it."""
    ctrl = build_controller(cp)
    if how == "checkpoint":
        from nnac_ros.core.checkpoint import load_checkpoint
        load_checkpoint(ctrl, cp["resume_from"])
    return ctrl


def _replay_controller(data, cp, seqs, refs, off_r, compared, diffs, replayed) -> None:
    """The controller re-run on the y and the reference sample each step of its record used."""
    crec = data.get(interface.CONTROLLER_RECORD)
    y_rec = _values(data, interface.Y)
    off_y = seqs[interface.Y][0] - 1 if interface.Y in seqs else 0
    n_ref = min((len(r) for r in refs), default=0)
    n_c, y_src, r_src, u_seq = _controller_schedule(crec, len(y_rec), off_y, off_r, n_ref,
                                                    len(_values(data, interface.U)))
    restarts = _restarts(u_seq, n_c)
    activations = _activations(data.get(interface.CONTROLLER_LIFECYCLE))
    ctrl = build_controller(cp)
    outs, us = [], []
    for i in range(n_c):
        if i in restarts:
            ctrl = build_controller(cp)     # a new controller, replayed from its initial state
        if i in activations:
            ctrl = _activated_law(cp, activations[i])
        o = ctrl.step(float(y_rec[y_src[i]]), tuple(float(r[r_src[i]]) for r in refs))
        outs.append(o)
        if u_seq[i] > 0:
            us.append(o.u)
    diffs.append(_compare(compared, interface.U, _values(data, interface.U), us))
    if interface.U in data:
        replayed[interface.U] = _in_place(data[interface.U], us)
    if crec is not None and crec.fields:
        diag = {name: [o[1 + i] for o in outs] for i, name in enumerate(DIAG_FIELDS)}
        for name, v in diag.items():
            diffs.append(_compare(compared, f"{interface.CONTROLLER_RECORD}[{name}]", crec.field(name)[:n_c], v))
        replayed[interface.CONTROLLER_RECORD] = _in_place(crec, diag)
