"""A MuJoCo model as nnac's plant: a *stepped* plant (:class:`nnac_ros.core.plant.Plant`,
``stepped = True``) that integrates with MuJoCo's own integrator, contacts and friction.

State.  ``x`` is the part of MuJoCo's state that ``mj_step`` reads and changes
(``mjSTATE_FULLPHYSICS | mjSTATE_WARMSTART``, in this order):

    x = (qpos (nq), qvel (nv), act (na), time, history, qacc_warmstart (nv), plugin state, plastic state)

(MuJoCo packs time first; here the physical state comes first, so that the divergence
guard checks ``x[:nq + nv + na]``, ``guarded_states``).  The solver's warm start is part
of it because MuJoCo's iterative constraint solver (friction loss, contacts, limits)
starts from it: without it a step from the same physical state would not give the same
bits.  What else a step reads is fixed for the run: ``qfrc_applied`` and
``xfrc_applied`` are 0, mocap, equality activation and user data the model's, and the
``ctrl`` of every actuator but the controlled one that of ``mujoco_keyframe`` (0 without
one): e.g. the targets of the position servos that hold an arm's other joints.

Step.  ``integrate(x, u, h, n)`` sets ``x`` (``mj_setState``), the controlled actuator's
``ctrl`` from u (``u_map``), sets ``opt.timestep = h`` (``Td / substeps``) and calls
``mj_step`` n times with the model's own integrator, then reads the state back
(``mj_getState``).  A pure function of its arguments: the simulator, lockstep
``plant_node`` and ``nnac analyze --replay`` give the same bits with the same MuJoCo on
the same kind of CPU (MuJoCo's arithmetic uses libm and SIMD of its build, unlike
nnac's own: :mod:`nnac_ros.core.numerics`).  When MuJoCo finds a bad (non-finite or
huge) qpos, qvel or qacc it resets its data, and a ctrl beyond 1e10 it sets to 0; that
step returns a NaN state instead, so the divergence guard ends the run.  A non-finite ctrl never reaches MuJoCo.

Output ``mujoco_output``: ``joint:NAME`` is the joint's position (a hinge or slide);
``sensor:NAME`` a one-dimensional sensor of the types of :data:`SENSOR_DEGREE`,
evaluated by ``mj_forward`` at ``x``.

Relative degree r of (1): 2 for a position (joint, jointpos, actuatorpos, tendonpos),
1 for a velocity sensor, one more when the controlled actuator has activation dynamics
(``dyntype`` not none, and not ``actearly``).  ``y_r(x, u) = b(x, u)`` of (3), for the
true modelling error (5): the output joint's acceleration ``qacc`` at (x, u) by
``mj_forward`` (joint, jointpos and jointvel outputs without activation dynamics), NaN
otherwise.

Coefficients ``k`` (``nnac montecarlo --perturb`` scales them): scale factors, nominal 1,
in this order (:meth:`MujocoPlant.coefficient_names`):

1. the mass of every body but the world (1 .. nbody - 1, model order), its inertia
   scaled with it (the same shape);
2. the damping of every degree of freedom (0 .. nv - 1);
3. the friction loss of every degree of freedom (0 .. nv - 1);

then ``mj_setConst`` recomputes what the compiler derives from them.  Every factor must
be > 0.
"""
from __future__ import annotations

import math
from typing import ClassVar

import mujoco
import numpy as np

from ..core.plant import Plant
from ..core.plugins import PlantSpecError
from . import PARAMETERS, SPEC, environment_of, resolve_model

#: the part of MuJoCo's state a step reads and changes (see the module docstring)
STATE = int(mujoco.mjtState.mjSTATE_FULLPHYSICS) | int(mujoco.mjtState.mjSTATE_WARMSTART)
_S = mujoco.mjtSensor
#: the sensors an output may be: type -> relative degree without activation dynamics
SENSOR_DEGREE = {_S.mjSENS_JOINTPOS: 2, _S.mjSENS_JOINTVEL: 1, _S.mjSENS_ACTUATORPOS: 2,
                 _S.mjSENS_ACTUATORVEL: 1, _S.mjSENS_TENDONPOS: 2, _S.mjSENS_TENDONVEL: 1}
_SLIDING = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
#: the warnings with which MuJoCo resets its data (a bad state or acceleration) or zeroes a ctrl beyond 1e10
_BAD = (int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQVEL),
        int(mujoco.mjtWarning.mjWARN_BADQACC), int(mujoco.mjtWarning.mjWARN_BADCTRL))
_MAXVAL = 1e10      # mjMAXVAL: MuJoCo's bound on a ctrl (and on qpos, qvel, qacc)
U_MAPS = ("linear", "thrust")


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _names(m, obj, n: int) -> list[str]:
    return [mujoco.mj_id2name(m, obj, i) or f"#{i}" for i in range(n)]


class MujocoPlant(Plant):
    """A MuJoCo model as a SISO plant (see the module docstring).  Built from the
    ``plant_node`` parameters of :data:`nnac_ros.mujoco.PARAMETERS` (a scenario's
    ``plant: mujoco``); every refusal is a ``PlantSpecError`` naming the parameter."""

    name: ClassVar[str] = SPEC
    stepped: ClassVar[bool] = True
    plant_parameters: ClassVar[tuple] = PARAMETERS
    environment_of = staticmethod(environment_of)

    def __init__(self, k=None, mujoco_model: str = "", mujoco_actuator: str = "", mujoco_output: str = "",
                 u_map: str = "linear", mujoco_keyframe: str = "", mujoco_qpos=(), mujoco_qvel=()):
        path = resolve_model(mujoco_model)
        try:
            m = (mujoco.MjModel.from_binary_path if path.suffix == ".mjb" else mujoco.MjModel.from_xml_path)(str(path))
        except Exception as exc:  # noqa: BLE001  (MuJoCo's compiler says what is wrong with the file)
            raise PlantSpecError(SPEC, f"MuJoCo cannot load {path}: {_one_line(exc)}", "mujoco_model") from None
        d = mujoco.MjData(m)
        self.model, self.data, self.path = m, d, path
        self._env = environment_of({"mujoco_model": mujoco_model})
        if u_map not in U_MAPS:
            raise PlantSpecError(SPEC, f"allowed: {' | '.join(U_MAPS)}", "u_map")
        self._thrust = u_map == "thrust"
        self._aid = self._actuator(mujoco_actuator)
        self._output(mujoco_output)
        self.k = self._coefficients(k)
        self._initial(mujoco_keyframe, mujoco_qpos, mujoco_qvel)

    # -- construction --------------------------------------------------------------
    def _actuator(self, name: str) -> int:
        m = self.model
        aid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name) if name else -1
        if aid < 0:
            have = ", ".join(_names(m, mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu)) or "none"
            raise PlantSpecError(SPEC, f"no actuator {name!r} in {self.path.name}; allowed: {have}", "mujoco_actuator")
        return aid

    def _output(self, spec: str) -> None:
        """y, the relative degree and whether y_r is known, from ``mujoco_output``."""
        m = self.model
        kind, _, name = str(spec).partition(":")
        dyn = int(m.actuator_dyntype[self._aid]) != int(mujoco.mjtDyn.mjDYN_NONE) and not m.actuator_actearly[self._aid]
        self._qadr = self._sadr = self._acc_dof = None
        if kind == "joint":
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                have = ", ".join(_names(m, mujoco.mjtObj.mjOBJ_JOINT, m.njnt)) or "none"
                raise PlantSpecError(SPEC, f"no joint {name!r} in {self.path.name}; allowed: {have}", "mujoco_output")
            if int(m.jnt_type[jid]) not in _SLIDING:
                raise PlantSpecError(SPEC, f"joint {name!r} is not a hinge or slide joint (its position is not one "
                                           "number)", "mujoco_output")
            self._qadr, r, acc = int(m.jnt_qposadr[jid]), 2, int(m.jnt_dofadr[jid])
        elif kind == "sensor":
            sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
            if sid < 0:
                have = ", ".join(_names(m, mujoco.mjtObj.mjOBJ_SENSOR, m.nsensor)) or "none"
                raise PlantSpecError(SPEC, f"no sensor {name!r} in {self.path.name}; allowed: {have}",
                                     "mujoco_output")
            st = mujoco.mjtSensor(int(m.sensor_type[sid]))
            if st not in SENSOR_DEGREE or int(m.sensor_dim[sid]) != 1:
                allowed = ", ".join(t.name.removeprefix("mjSENS_").lower() for t in SENSOR_DEGREE)
                raise PlantSpecError(SPEC, f"sensor {name!r} is a {st.name.removeprefix('mjSENS_').lower()} sensor of "
                                           f"dimension {int(m.sensor_dim[sid])}; allowed: one-dimensional {allowed}",
                                     "mujoco_output")
            self._sadr, r = int(m.sensor_adr[sid]), SENSOR_DEGREE[st]
            joint = st in (_S.mjSENS_JOINTPOS, _S.mjSENS_JOINTVEL)
            acc = int(m.jnt_dofadr[m.sensor_objid[sid]]) if joint else None
        else:
            raise PlantSpecError(SPEC, "allowed: joint:NAME | sensor:NAME", "mujoco_output")
        self.relative_degree = r + dyn
        self._acc_dof = None if dyn else acc

    def _coefficients(self, k) -> tuple:
        """Scale the masses, damping and friction loss by ``k`` (module docstring)."""
        m, d = self.model, self.data
        nb, nv = m.nbody - 1, m.nv
        k = (1.0,) * (nb + 2 * nv) if k is None else tuple(float(v) for v in k)
        if len(k) != nb + 2 * nv:
            raise PlantSpecError(SPEC, f"takes {nb + 2 * nv} coefficients ({nb} body masses, {nv} damping and {nv} "
                                       f"friction loss factors), got {len(k)}", "coefficients")
        bad = [self.coefficient_names()[i] for i, v in enumerate(k) if not (v > 0 and math.isfinite(v))]
        if bad:
            raise PlantSpecError(SPEC, f"every factor must be > 0 and finite; not so for {', '.join(bad)}",
                                 "coefficients")
        f = np.asarray(k)
        m.body_mass[1:] *= f[:nb]
        m.body_inertia[1:] *= f[:nb, None]
        m.dof_damping[:] *= f[nb:nb + nv]
        m.dof_frictionloss[:] *= f[nb + nv:]
        mujoco.mj_setConst(m, d)
        return k

    def coefficient_names(self) -> list[str]:
        """The names of the factors of ``k``, in order: ``mass:BODY``, ``damping:DOF``,
        ``frictionloss:DOF`` (a dof named by its joint)."""
        m = self.model
        bodies = _names(m, mujoco.mjtObj.mjOBJ_BODY, m.nbody)[1:]
        dofs = [(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[i])) or f"#{i}")
                + (f"[{i - int(m.jnt_dofadr[m.dof_jntid[i]])}]" if m.jnt_type[m.dof_jntid[i]] < 2 else "")
                for i in range(m.nv)]
        return [f"mass:{b}" for b in bodies] + [f"damping:{j}" for j in dofs] + [f"frictionloss:{j}" for j in dofs]

    def _initial(self, keyframe: str, qpos, qvel) -> None:
        m, d = self.model, self.data
        if keyframe:
            kid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, keyframe)
            if kid < 0:
                have = ", ".join(_names(m, mujoco.mjtObj.mjOBJ_KEY, m.nkey)) or "none"
                raise PlantSpecError(SPEC, f"no keyframe {keyframe!r} in {self.path.name}; allowed: {have}",
                                     "mujoco_keyframe")
            mujoco.mj_resetDataKeyframe(m, d, kid)
        else:
            mujoco.mj_resetData(m, d)
        for name, v, n, dst in (("mujoco_qpos", qpos, m.nq, d.qpos), ("mujoco_qvel", qvel, m.nv, d.qvel)):
            if v is not None and len(v):
                if len(v) != n:
                    raise PlantSpecError(SPEC, f"has {len(v)} values; allowed: [] or {n} values (the model's "
                                               f"{name.removeprefix('mujoco_')})", name)
                dst[:] = v
        d.time = 0.0
        self._ctrl0 = d.ctrl.copy()         # the other actuators' ctrl for the whole run
        self._ctrl0[self._aid] = 0.0
        d.ctrl[:] = self._ctrl0
        self.n_phys = m.nq + m.nv + m.na
        self.n_states = mujoco.mj_stateSize(m, STATE)
        self.guarded_states = self.n_phys
        self._buf = np.zeros(self.n_states)
        self._ctrl = d.ctrl                 # views into MjData: an attribute lookup makes a new array each time
        self._warn = d.warning.number
        self._h = None
        self.x0 = self._get()

    # -- MuJoCo's state <-> x ---------------------------------------------------------
    def _get(self) -> tuple:
        """x = (qpos, qvel, act, time, rest) from MuJoCo's (time, qpos, qvel, act, rest)."""
        mujoco.mj_getState(self.model, self.data, self._buf, STATE)
        v, p = self._buf.tolist(), self.n_phys
        return tuple(v[1:p + 1] + v[:1] + v[p + 1:])

    def _set(self, x, c: float) -> None:
        """MuJoCo's state from x, and the controlled actuator's ctrl (the others keep theirs)."""
        p = self.n_phys
        self._buf[:] = (x[p], *x[:p], *x[p + 1:])
        mujoco.mj_setState(self.model, self.data, self._buf, STATE)
        self._ctrl[self._aid] = c

    def _clear_bad(self) -> bool:
        """Whether MuJoCo flagged a bad state, acceleration or ctrl since the last call; then
        the flags are cleared and the other actuators' ctrl restored (a reset zeroes it)."""
        w = self._warn
        if not any(w[i] for i in _BAD):
            return False
        w[list(_BAD)] = 0
        self._ctrl[:] = self._ctrl0
        return True

    def ctrl(self, u: float) -> float:
        """The controlled actuator's ctrl for u (``u_map``)."""
        return u + 0.5 * u * abs(u) if self._thrust else u

    # -- the plant protocol ---------------------------------------------------------
    def environment(self) -> dict:
        """The MuJoCo version, the model and its file's sha256 (``nnac.plant_environment``)."""
        return dict(self._env)

    def output(self, x) -> float:
        if self._qadr is not None:
            return x[self._qadr]
        self._set(x, 0.0)
        mujoco.mj_forward(self.model, self.data)
        return float(self.data.sensordata[self._sadr])

    def y_r(self, x, u: float) -> float:
        """``y^(r) = b(x, u)``: the output joint's qacc at (x, u), by ``mj_forward``."""
        c = self.ctrl(u)
        if self._acc_dof is None or not abs(c) <= _MAXVAL:
            return math.nan
        self._set(x, c)
        mujoco.mj_forward(self.model, self.data)
        return float(self.data.qacc[self._acc_dof])

    def integrate(self, x, u: float, h: float, n: int) -> tuple:
        """``n`` steps of ``mj_step`` of size ``h`` from ``x`` with the ctrl of u held."""
        c = self.ctrl(u)
        if not abs(c) <= _MAXVAL:           # (NaN too) MuJoCo would set it to 0: never passed on
            return (math.nan,) * self.n_states
        m, d = self.model, self.data
        if h != self._h:
            m.opt.timestep = h
            self._h = h
        self._clear_bad()                   # (flags left by y_r's or output's mj_forward)
        self._set(x, c)
        for _ in range(n):
            mujoco.mj_step(m, d)
        if self._clear_bad():               # MuJoCo reset its data: the state left every bound
            return (math.nan,) * self.n_states
        return self._get()
