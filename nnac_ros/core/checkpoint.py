"""Controller checkpoints: the state of a controller of :func:`~.controller.make_controller`
written to a file, so that a controller stopped mid-run (killed, restarted) resumes
where it was instead of from its initial state.

The state is what :meth:`~.controller.RobustAdaptiveController.state` gives: the NN
weights ``w, V`` (Lemma 1, adapted by (47)), the T^-1 bank state of the filtered
regressors (44), ``phi`` (47), the states of ``N_L/D_L`` (13), ``G_ad`` (14) and of
``T^-1 g``, the delay lines ``zeta`` (26), ``uR_(k-1)``, the counters and the last
output (Levant's controller: its differentiator state).  A controller restored from it
continues bit for bit as the one that wrote it.

File format: ``numpy.savez`` (``.npz``, read with ``allow_pickle=False``), one array per
state entry and ``header``, a JSON string::

    {"format": "nnac_ros.controller_checkpoint", "version": 1,
     "controller": "RobustAdaptiveController", "mode": "robust", "k": 5000,
     "shapes": {"relative_degree": 2, "n1": 4, "n_in": 8, "hidden": 20,
                "order_N_L/D_L": 2, "order_N_ad/D_ad": 2, "order_T^-1": 1, "fused": true},
     "law_hash": "<sha256 of the structural parameters>", "params": {<every law parameter>}}

``k`` is the number of steps the controller had taken.  A checkpoint is loaded only
into a controller of the same class and structural (read-only) parameters: anything
else is a ``ValueError`` of one line naming the file and what differs.  The tunable
parameters (learning rates, robust term, limits: retunable at run time) may differ;
``tunables`` of :func:`restore` says whose values the controller keeps.

Writes are atomic: the file is written to a temporary file in the same directory and
moved over the target with :func:`os.replace`, so a process killed while writing
leaves the previous checkpoint (or none), never a partial one.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from nnac_ros.interface import UsageError

from .controller import ControllerParams, LevantController, RobustAdaptiveController
from .params import CONTROLLER_LAW

FORMAT = "nnac_ros.controller_checkpoint"
VERSION = 1
#: the parameters a checkpoint must agree on: the structural ones of the law's schema
STRUCTURAL = tuple(sorted(CONTROLLER_LAW.read_only))
TUNABLES = ("keep", "checkpoint", "match")


@dataclass(frozen=True)
class Checkpoint:
    """One controller's state and what it was taken from (the file's header)."""

    controller: str          # class name: RobustAdaptiveController or LevantController
    mode: str
    k: int                   # steps taken when the state was taken
    shapes: dict             # what fixes the shapes of the state (see the module docstring)
    params: dict             # every law parameter (ControllerParams fields; arrays as lists)
    law_hash: str            # sha256 of the structural parameters
    state: dict              # name -> ndarray, as the controller's state() gives
    version: int = VERSION

    def header(self) -> dict:
        return {"format": FORMAT, "version": self.version, "controller": self.controller, "mode": self.mode,
                "k": self.k, "shapes": self.shapes, "law_hash": self.law_hash, "params": self.params}


def _params_json(p: ControllerParams) -> dict:
    return {name: list(v) if isinstance(v, tuple) else v for name, v in asdict(p).items()}


def _law_hash(params: dict) -> str:
    law = {name: params[name] for name in STRUCTURAL}
    return hashlib.sha256(json.dumps(law, sort_keys=True).encode()).hexdigest()


def _shapes(ctrl) -> dict:
    if isinstance(ctrl, LevantController):
        return {"relative_degree": ctrl.r}
    return {"relative_degree": ctrl.r, "n1": ctrl.p.n1, "n_in": ctrl.n_in, "hidden": ctrl.p.hidden,
            "order_N_L/D_L": ctrl.lti_l.order, "order_N_ad/D_ad": ctrl.lti_ad.order,
            "order_T^-1": ctrl.lti_tinv.order, "fused": bool(ctrl.fused)}


def _check_controller(ctrl) -> None:
    if not isinstance(ctrl, (RobustAdaptiveController, LevantController)):
        raise TypeError(f"checkpoint: expected a controller of make_controller(), got {type(ctrl).__name__}")


def snapshot(ctrl) -> Checkpoint:
    """The controller's state now, as a :class:`Checkpoint` (copies; no file I/O, so cheap
    enough for a control loop; :func:`write_checkpoint` can then run elsewhere)."""
    _check_controller(ctrl)
    params = _params_json(ctrl.p)
    return Checkpoint(type(ctrl).__name__, ctrl.p.mode, int(ctrl.k), _shapes(ctrl), params, _law_hash(params),
                      ctrl.state())


def write_checkpoint(cp: Checkpoint, path, *, fsync: bool = False) -> Path:
    """Write ``cp`` to ``path`` (exactly that name; ``.npz`` is not appended) atomically:
    a temporary file in the same directory, then :func:`os.replace`.  ``fsync`` also
    flushes file and directory to the disk (survives a power loss, not only a killed
    process; costs milliseconds).  A file that cannot be written (no such directory, no
    permission) is a ``ValueError`` of one line naming it."""
    path = Path(path)
    d = path.parent
    try:
        fd, tmp = tempfile.mkstemp(dir=d, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise UsageError(f"checkpoint {path}: cannot write ({type(exc).__name__}: {exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, header=np.array(json.dumps(cp.header())), **cp.state)
            if fsync:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    if fsync:
        dfd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    return path


def save_checkpoint(ctrl, path, *, fsync: bool = False) -> Path:
    """Write the controller's state to ``path`` (:func:`snapshot`, then :func:`write_checkpoint`)."""
    return write_checkpoint(snapshot(ctrl), path, fsync=fsync)


def read_checkpoint(path) -> Checkpoint:
    """The checkpoint in ``path``; ``ValueError`` of one line naming the file when it is
    missing, not a checkpoint, or of another format version."""
    where = f"checkpoint {path}"
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):      # a bare .npy array: a bad file, not a bad type
            raise ValueError("not an .npz archive")  # noqa: TRY004
        with z:
            files = z.files
            header = str(z["header"]) if "header" in files else None
            state = {name: z[name] for name in files if name != "header"}
    except FileNotFoundError:
        raise UsageError(f"{where}: no such file") from None
    except IsADirectoryError:
        raise UsageError(f"{where}: is a directory; expected a checkpoint file (.npz)") from None
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        # not a zip (np.load then refuses pickles with ValueError), a bare .npy, a torn file
        raise UsageError(f"{where}: not an nnac_ros controller checkpoint ({type(exc).__name__})") from None
    try:
        header = json.loads(header) if header is not None else None
    except json.JSONDecodeError:
        header = None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise UsageError(f"{where}: not an nnac_ros controller checkpoint (no {FORMAT} header)")
    if header.get("version") != VERSION:
        raise UsageError(f"{where}: format version {header.get('version')!r}; this nnac_ros reads version {VERSION}")
    try:
        return Checkpoint(header["controller"], header["mode"], int(header["k"]), dict(header["shapes"]),
                          dict(header["params"]), header["law_hash"], state, header["version"])
    except (KeyError, TypeError, ValueError) as exc:
        raise UsageError(f"{where}: header incomplete ({type(exc).__name__}: {exc})") from None


def _show(v) -> str:
    return repr(list(v) if isinstance(v, tuple) else v)


def restore(ctrl, cp: Checkpoint, *, tunables: str = "keep", source: str = "checkpoint") -> list[str]:
    """Make ``ctrl`` continue from ``cp``.

    The controller class and every structural parameter must agree (else ``ValueError``
    of one line starting with ``source`` and naming what differs, here and there).
    ``tunables`` is for the tunable parameters that differ: ``keep`` (default) keeps the
    controller's own (a restarted node runs with the parameters it was started with),
    ``checkpoint`` retunes the controller to the checkpoint's (the law as it ran when
    the state was taken, e.g. after a live retune), ``match`` refuses.  Returns the
    differing tunables, one ``name: here -> there`` string each (to report)."""
    _check_controller(ctrl)
    if tunables not in TUNABLES:
        raise UsageError(f"restore: tunables = {tunables!r}; allowed: {' | '.join(TUNABLES)}")
    if cp.controller != type(ctrl).__name__:
        raise UsageError(f"{source}: written by a {cp.controller} (mode {cp.mode}), this is a "
                         f"{type(ctrl).__name__} (mode {ctrl.p.mode})")
    here = _params_json(ctrl.p)
    missing = sorted(set(here) - set(cp.params))
    if missing:
        raise UsageError(f"{source}: its parameters lack {', '.join(missing)}")
    diff = [f"{n} = {_show(cp.params[n])} there, {_show(here[n])} here" for n in STRUCTURAL if cp.params[n] != here[n]]
    shapes = _shapes(ctrl)
    diff += [f"{n} {cp.shapes.get(n)!r} there, {v!r} here" for n, v in shapes.items()
             if cp.shapes.get(n) != v and n not in here]
    if diff:
        raise UsageError(f"{source}: of another controller law: {'; '.join(diff)}")
    changed = {n: cp.params[n] for n in here if n not in STRUCTURAL and cp.params[n] != here[n]}
    report = [f"{n}: {_show(here[n])} -> {_show(v)}" for n, v in changed.items()]
    if changed and tunables == "match":
        raise UsageError(f"{source}: tunable parameters differ: "
                         + "; ".join(f"{n} = {_show(v)} there, {_show(here[n])} here" for n, v in changed.items()))
    try:
        new_p = ctrl.p.retuned(**changed) if changed and tunables == "checkpoint" else None
        ctrl.load_state(cp.state)
    except ValueError as exc:
        raise UsageError(f"{source}: {exc}") from None
    if new_p is not None:
        ctrl.retune(**changed)
    return report


class Resumed(NamedTuple):
    """What :func:`load_checkpoint` restored."""

    checkpoint: Checkpoint
    tunables_differ: list     # ``name: here -> there`` for each tunable parameter that differs


def load_checkpoint(ctrl, path, *, tunables: str = "keep") -> Resumed:
    """Restore ``ctrl`` from the checkpoint file ``path`` (:func:`read_checkpoint`, then
    :func:`restore`; every error a one-line ``ValueError`` naming the file)."""
    cp = read_checkpoint(path)
    return Resumed(cp, restore(ctrl, cp, tunables=tunables, source=f"checkpoint {path}"))


class RestartedController:
    """A controller restarted once, for the offline simulator: before step ``restart_at``
    the controller of ``make()`` is replaced by a new one, restored from the snapshot
    taken before step ``resume_from`` (``<= restart_at``) or, with ``resume_from =
    None``, in its initial state.  Steps ``resume_from .. restart_at - 1`` are thus
    lost, as after the last periodic checkpoint of a killed node.  The restart itself
    takes no time here (an outage of the realtime network, during which the plant
    applies its own policy, is a timing model's business).  ``n_saturated`` and
    ``n_invalid`` count the steps of the run (the restored counters may replay some)."""

    def __init__(self, make, restart_at: int, resume_from: int | None = None):
        if restart_at < 0:
            raise UsageError(f"restart_at = {restart_at}; allowed: a step index >= 0")
        if resume_from is not None and not 0 <= resume_from <= restart_at:
            raise UsageError(f"resume_from = {resume_from}; allowed: a step 0 .. restart_at = {restart_at}")
        self._make, self._at, self._cp_at = make, restart_at, resume_from
        self.ctrl = make()
        self._k = 0
        self._snap = None
        self._before = (0, 0)

    def step(self, y, ref):
        k = self._k
        self._k = k + 1
        if k == self._cp_at:
            self._snap = snapshot(self.ctrl)
        if k == self._at:
            old, new = self.ctrl, self._make()
            if self._snap is not None:
                restore(new, self._snap)
            self._before = (old.n_saturated - new.n_saturated, old.n_invalid - new.n_invalid)
            self.ctrl = new
        return self.ctrl.step(y, ref)

    @property
    def n_saturated(self) -> int:
        return self.ctrl.n_saturated + self._before[0]

    @property
    def n_invalid(self) -> int:
        return self.ctrl.n_invalid + self._before[1]
