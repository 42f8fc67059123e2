"""The robust adaptive output-feedback controller of the paper, and its reduced modes.

(One module on purpose: one sample of the law, equations (13)-(56) in the paper's
order, reads in one place, with Levant's comparison controller and the parameter
record beside it.  Why the hot path is written as it is: ``RobustAdaptiveController.step``.)

One sample of the controller at step k, given ``y_k`` and ``(yd_k, ..., yd_k^(r))``
(all equation numbers are the paper's):

1. ``e_k = yd_k - y_k``.
2. ``uL_k = (N_L/D_L) e`` (13) and ``e~_k = G_ad e = (N_ad/D_ad) e`` (14): discrete
   filters with direct feed-through (``y = C x + D e``), so both use ``e_k``.
3. ``u_alpha_k = yd^(r)_k + uL_k - uR_(k-1)``.  ``u_alpha = yd^(r) + uL - uR`` (below
   (26)) depends on ``uR_k``, which depends on ``zeta_k`` through ``g``: the algebraic
   loop is broken with the robust term of the previous sample.
4. ``zeta_k`` from the tapped delay lines of (26):
   ``[1, y_k, ..., y_(k-n1+1), u_alpha_k, ..., u_alpha_(k-n1+r+1), u_ad_(k-1), ...,
   u_ad_(k-n1+r+1)]``; for n1 = 4, r = 2 the 8-vector of Section 5.
5. ``u_ad_k = w_k^T tanh(V_k^T zeta_k)`` (Lemma 1).
6. ``g_k = (2 + ||V_k||_F + ||w_k||)(1 + ||zeta_k||) + |phi_k|`` (Lemma 3) and
   ``uR_k = -g_k phi_k sgn(e~_k)`` (39), ``sgn`` replaced by the chosen smoothing
   (56): ``sgn``, ``sat(e/eps)``, ``tanh(e/eps)`` or ``e/(|e| + delta)``.
   ``robust_form = bounded`` uses ``min(||zeta_k||, zeta_max)`` in place of
   ``||zeta_k||`` (see :func:`robust_gain`); ``paper`` is the law as printed.
7. ``v_k = yd^(r)_k + uL_k + u_ad_k - uR_k`` (7) and, inverting ``b_hat = c u``,
   ``u_k = v_k / c``; then clamped to ``[u_min, u_max]``.
8. Adaptation (47) with the regressors filtered by ``T^-1(s)`` (44), integrated by
   forward Euler over ``Td``:
   ``w_(k+1) = w_k + Td gamma_w e~_k psi_f,k``,
   ``V_(k+1) = V_k + Td gamma_V e~_k Psi_f,k``,
   ``phi_(k+1) = phi_k + Td gamma_phi |e~_k| (T^-1 g)_k``.
   ``psi_f,k = C_T X_k + D_T psi_k`` where ``X`` is the state of the discretised
   ``T^-1`` bank acting elementwise on ``[psi, Psi, g]``.

Modes: ``linear`` (``v = yd^(r) + uL``), ``adaptive`` (adds ``u_ad``, adapts
``w, V``), ``robust`` (adds ``uR``, adapts ``phi`` too).

Anti-windup: in a step where ``u`` was clamped, the adaptation of ``w``, ``V`` and
``phi`` is skipped (conditional integration), so the weights do not learn to push
against a limit the plant never sees.  Invalid input (non-finite or beyond
``input_bound``) is not absorbed: the step holds the last valid output, and nothing
(filters, delay lines, weights) advances.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from nnac_ros.interface import UsageError

from . import numerics
from .lti import DiscreteLTI, ScalarFilter
from .nn import initial_weights, nn_input_size
from .numerics import Tanh, VecMat, dot
from .params import CONTROLLER_LAW
from .paramspec import SchemaFields


class ControlOutput(NamedTuple):
    """Every signal of one controller step that the paper plots (Figs. 3-10)."""

    u: float
    u_l: float
    u_ad: float
    u_r: float
    e: float
    e_tilde: float
    w_norm: float
    v_norm: float
    phi: float
    saturated: bool = False
    valid: bool = True


#: the diagnostics published next to u, in the order of ControlOutput (out[1:9])
DIAG_FIELDS = ControlOutput._fields[1:9]


_default = CONTROLLER_LAW.default


@dataclass(frozen=True)
class ControllerParams(SchemaFields):
    """Design of the controller: the fields of :data:`~nnac_ros.core.params.CONTROLLER_LAW`,
    whose defaults (the paper's Section 5 values), types, ranges and read-only flags are
    stated there once.  Where they enter the law (module docstring):

    * ``td`` the sample time Td of the Euler steps of (47); ``c`` the model
      ``b_hat(y, u) = c u`` inverted in (7); ``relative_degree`` r.
    * ``nl_num``, ``nl_den``: N_L/D_L of (13); ``nad_num``, ``nad_den``: N_ad/D_ad of (14);
      ``t_num``: T(s) of (20)-(22), whose inverse filters the regressors (44).
    * ``hidden``: the m tanh neurons of Lemma 1; ``n1``: the delay lines of (26).
    * ``gamma_w``, ``gamma_v``, ``gamma_phi``: the learning rates of (47);
      ``weight_scale``, ``seed``, ``phi0``: their initial values (the paper leaves them open).
    * ``robust_fn``, ``epsilon``, ``delta``: sgn of (39) or its approximations (56),
      Remark 2; ``robust_form``, ``zeta_max``: the gain g of Lemma 3 (:func:`robust_gain`).
    * ``smc_alpha``, ``smc_l``, ``smc_derivative``: Levant's controller (Section 5).
    * ``u_min``, ``u_max``, ``input_bound``: actuator limits and the input guard.

    An instance is valid by construction (checked once, when it is made; values coerced
    to the schema's types), and frozen: :meth:`retuned` gives a changed copy.
    """

    SCHEMA = CONTROLLER_LAW

    mode: str = _default("mode")
    td: float = _default("td")
    c: float = _default("c")
    relative_degree: int = _default("relative_degree")
    nl_num: tuple = _default("nl_num")
    nl_den: tuple = _default("nl_den")
    nad_num: tuple = _default("nad_num")
    nad_den: tuple = _default("nad_den")
    t_num: tuple = _default("t_num")
    hidden: int = _default("hidden")
    n1: int = _default("n1")
    gamma_w: float = _default("gamma_w")
    gamma_v: float = _default("gamma_v")
    gamma_phi: float = _default("gamma_phi")
    robust_fn: str = _default("robust_fn")
    robust_form: str = _default("robust_form")
    zeta_max: float = _default("zeta_max")
    epsilon: float = _default("epsilon")
    delta: float = _default("delta")
    weight_scale: float = _default("weight_scale")
    seed: int = _default("seed")
    phi0: float = _default("phi0")
    smc_alpha: float = _default("smc_alpha")
    smc_l: float = _default("smc_l")
    smc_derivative: str = _default("smc_derivative")
    u_min: float = _default("u_min")
    u_max: float = _default("u_max")
    input_bound: float = _default("input_bound")

    def retuned(self, **changes) -> "ControllerParams":
        """A copy with ``changes``; the structural (read-only) parameters of the schema
        are refused: they need a new controller."""
        fixed = sorted(CONTROLLER_LAW.read_only & set(changes))
        if fixed:
            raise UsageError(f"controller: {', '.join(fixed)} cannot change at run time")
        return replace(self, **changes)


def robust_gain(w_norm: float, v_norm: float, zeta_norm: float, phi: float, zeta_max: float) -> float:
    """The gain ``g`` of the robust term uR = -g phi sgn(e~) (39).

    As printed (Lemma 3): ``g = (2 + ||V||_F + ||w||)(1 + ||zeta||) + |phi|``.  With
    ``zeta_max < inf`` (``robust_form = bounded``) ``||zeta||`` is replaced by
    ``min(||zeta||, zeta_max)``.

    Why: zeta holds u_alpha = yd^(r) + uL - uR of the current and past samples (26), so
    uR feeds back into its own gain.  Linearised, uR_k ~ k5 uR_(k-1) + k6 uR_(k-2) with
    k_i = phi (2 + ||V||_F + ||w||) sgn'(e~) zeta_i / ||zeta||: positive feedback that
    runs away once that loop gain passes 1, which a large transient (an outage, a
    second reference step, a perturbed plant) reaches.  The bound caps the loop gain.
    It stays within the paper's analysis: the bounds (33)-(34) on the approximation
    error, and with them Lemma 3, are stated on a compact set of zeta, and the bound
    only fixes that set explicitly; in steady state ||zeta|| is about 2.3 on the
    Section 5 example, so zeta_max = 5 is inactive there and acts in the transient.
    """
    zn = zeta_norm if zeta_norm < zeta_max else zeta_max
    return (2.0 + v_norm + w_norm) * (1.0 + zn) + abs(phi)


def _smooth_sign(fn: str, eps: float, delta: float, tanh):
    """The choice of ``sgn`` in (39) and its smooth approximations (56) and Remark 2
    (``tanh``: :mod:`~nnac_ros.core.numerics`', not libm's, whose bits depend on the CPU)."""
    if fn == "sgn":
        return lambda e: (e > 0) - (e < 0)
    if fn == "sat":
        return lambda e: max(-1.0, min(1.0, e / eps))
    if fn == "tanh":
        return lambda e: tanh(e / eps)
    return lambda e: e / (abs(e) + delta)


_new_output = tuple.__new__


def _common_state(ctrl) -> dict:
    """The step count, the saturated/invalid counters and the last output of a controller."""
    last = ctrl.last
    return {"counts": np.array([ctrl.k, ctrl.n_saturated, ctrl.n_invalid], dtype=np.int64),
            "last": np.array(last[:9], dtype=np.float64), "last_flags": np.array(last[9:], dtype=bool)}


def _checked_state(state, shapes: dict) -> dict:
    """``state``'s entries as arrays, each checked for presence, a numeric dtype and its shape."""
    shapes = {**shapes, "counts": (3,), "last": (9,), "last_flags": (2,)}
    out = {}
    for name, shape in shapes.items():
        if name not in state:
            raise UsageError(f"controller state: no entry {name!r}; expected {', '.join(shapes)}")
        a = np.asarray(state[name])
        if a.shape != tuple(shape) or a.dtype.kind not in "biuf":
            raise UsageError(f"controller state: {name!r} is {a.dtype} of shape {a.shape}, "
                             f"expected numbers of shape {tuple(shape)}")
        out[name] = a
    return out


def _load_common_state(ctrl, s: dict) -> None:
    ctrl.k, ctrl.n_saturated, ctrl.n_invalid = (int(v) for v in s["counts"])
    ctrl.last = ControlOutput(*s["last"].tolist(), *(bool(v) for v in s["last_flags"]))


class RobustAdaptiveController:
    """Stateful runner of the control law above (modes linear, adaptive, robust).

    ``step(y, ref)`` takes the output ``y_k`` and ``ref = (yd_k, ..., yd_k^(r))`` and
    returns a :class:`ControlOutput`.
    """

    def __init__(self, params: ControllerParams, fused: bool = True):
        """``fused=False`` runs the general T^-1 filter bank even where the fused order-1
        path applies (the same arithmetic: for checking one against the other)."""
        if params.mode == "smc":
            raise ValueError("controller: mode 'smc' is the Levant controller; use make_controller()")
        p = self.p = params
        self._allow_fused = bool(fused)
        self.r = p.relative_degree
        self.lti_l = DiscreteLTI.from_tf(p.nl_num, p.nl_den, p.td, name="N_L/D_L (13)")
        self.lti_ad = DiscreteLTI.from_tf(p.nad_num, p.nad_den, p.td, name="N_ad/D_ad (14)")
        self.lti_tinv = DiscreteLTI.from_tf([1.0], p.t_num, p.td, name="T^-1(s) (44)")
        self.n_in = nn_input_size(p.n1, self.r)
        self._adapt = p.mode in ("adaptive", "robust")
        self._robust = p.mode == "robust"
        self.reset()

    def reset(self) -> None:
        p = self.p
        m, N = p.hidden, self.n_in
        self.f_l = ScalarFilter(self.lti_l)
        self.f_ad = ScalarFilter(self.lti_ad)
        self.f_g = ScalarFilter(self.lti_tinv)            # T^-1 g of (45)-(47)
        w0, V0 = initial_weights(N, m, p.weight_scale, p.seed)
        # Theta = [w^T; V], shape (N+1, m); the regressors R = [psi^T; Psi] of (35) have
        # the same shape.  With T^-1 of order 1 (T(s) = 0.5 s + 1 in Section 5) the
        # filter state X and Theta evolve together as one linear map per step,
        #   [Theta; X]_{k+1} = [[1, k_k], [0, a]] [Theta; X]_k + [0; R_k],
        # k_k = Td gamma e~_k c_T b_T (47), so (44) and (47) cost one matrix product.
        # Buffers S (scratch row for s, then Theta) are double-buffered; the views into
        # both are made once here (a view costs about as much as a small ufunc).
        self._buffers = [np.zeros((2, N + 2, m)), np.zeros((2, N + 2, m))]
        self._buffers[0][0, 1] = w0
        self._buffers[0][0, 2:] = V0
        self._buffer_views = [self._views(S) for S in self._buffers]
        self._current = 0
        self._bind()
        self.R = np.zeros((N + 1, m))
        self._regressor_w, self._regressor_v = self.R[0], self.R[1:]
        self._dsigma_terms = np.zeros((2, m))
        # [s o sigma'; w o sigma'], the row w o sigma' also as a 1 x m matrix
        self._s_dsigma, self._w_dsigma = self._dsigma_terms[0], self._dsigma_terms[1]
        self._w_dsigma_row = self._dsigma_terms[1:]
        self._sigma = np.zeros(m)
        self._kernels = numerics.kernels()     # the same bits on every CPU (numerics)
        self._tanh = Tanh(m)
        self._vecmat = VecMat(N, m)
        self._dsigma = np.zeros(m)
        self._ones = np.ones(m)
        self._zeta_buf = np.zeros(N)           # zeta as an array, filled in place each step
        self.phi = float(p.phi0)
        self.zeta = [1.0] + [0.0] * (N - 1)
        T = self.lti_tinv
        self._fused = self._allow_fused and T.order == 1 and T.D == 0.0 and T.B[0] != 0.0
        if self._fused:
            # scaled state Xh = X / b_T: Xh_{k+1} = a Xh_k + R_k, (T^-1 R)_k = c_T b_T Xh_k
            self._tinv_a = float(T.A[0, 0])
        else:
            self.X = np.zeros((T.order, N + 1, m))
        self._derive()
        self.u_r_prev = 0.0
        self.n_saturated = 0
        self.n_invalid = 0
        self.k = 0
        n1, r = p.n1, self.r
        self._n_u_alpha = n1 - r
        self._n_u_ad = n1 - r - 1
        self.last = ControlOutput(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self._w_norm(), self._v_norm(), self.phi)

    @property
    def fused(self) -> bool:
        """True when (44) and (47) run as the fused order-1 update (see :meth:`reset`)."""
        return self._fused

    def state(self) -> dict:
        """A copy of everything a later :meth:`step` reads: the weights ``theta = [w^T; V]``
        and the T^-1 bank state ``X`` of (44) (scaled by ``1/b_T`` on the fused path), the
        states of the filters (13), (14) and of ``T^-1 g``, the delay lines ``zeta`` (26),
        ``phi`` (47), ``uR_(k-1)``, the counters and the last output.  Name -> ndarray
        (0-d for scalars), so that :meth:`load_state` on a controller of the same
        parameters continues bit for bit (:mod:`nnac_ros.core.checkpoint` writes it)."""
        f64 = np.float64
        return {
            "theta": self.theta.copy(), "X": np.array(self.X, dtype=f64),
            "f_l": np.array(self.f_l.x, dtype=f64), "f_ad": np.array(self.f_ad.x, dtype=f64),
            "f_g": np.array(self.f_g.x, dtype=f64), "zeta": np.array(self.zeta, dtype=f64),
            "phi": np.array(self.phi, dtype=f64), "u_r_prev": np.array(self.u_r_prev, dtype=f64),
            **_common_state(self),
        }

    def load_state(self, state) -> None:
        """Make this controller continue from ``state`` (a :meth:`state` of a controller of
        the same structural parameters).  Arrays are written into the existing buffers
        (the double-buffered views stay bound); every entry is checked before anything is
        changed, and a missing entry or another shape raises a one-line ``ValueError``."""
        N, m = self.n_in, self.p.hidden
        shapes = {"theta": (N + 1, m), "X": self.X.shape, "f_l": (self.f_l.n,), "f_ad": (self.f_ad.n,),
                  "f_g": (self.f_g.n,), "zeta": (N,), "phi": (), "u_r_prev": ()}
        s = _checked_state(state, shapes)
        np.copyto(self.theta, s["theta"])
        np.copyto(self.X, s["X"])
        for f, name in ((self.f_l, "f_l"), (self.f_ad, "f_ad"), (self.f_g, "f_g")):
            f.reset(s[name])
        self.zeta = s["zeta"].tolist()
        self.phi = float(s["phi"])
        self.u_r_prev = float(s["u_r_prev"])
        _load_common_state(self, s)

    def adapt(self, z, e_tilde: float, g: float = 1.0, frozen: bool = False) -> None:
        """One adaptation step alone, at the network input ``z`` (zeta) with the error
        ``e_tilde`` and robust gain ``g``: the regressors (35) of the current weights
        (left in ``R``), the T^-1 bank (44) and the laws (47); ``frozen`` skips the weight
        update as a saturated step does.  :meth:`step` runs the same update on its own zeta."""
        z = np.ascontiguousarray(z, dtype=float)
        s = self._vecmat(z, self.V, self._hidden_in)
        self._adapt_step(z, s, self._tanh(s, self._sigma), g, e_tilde, frozen)

    def _derive(self) -> None:
        """Constants derived from the parameters (again after :meth:`retune`)."""
        p = self.p
        self._robust_sign = _smooth_sign(p.robust_fn, p.epsilon, p.delta, self._kernels.tanh)
        self._zeta_max = p.zeta_max if p.robust_form == "bounded" else math.inf
        self._rate_phi = p.td * p.gamma_phi             # the leading product of the phi law (47)
        if self._fused:
            cb = float(self.lti_tinv.C[0] * self.lti_tinv.B[0])
            self._rate_w = p.td * p.gamma_w * cb
            self._rate_v = p.td * p.gamma_v * cb

    def retune(self, **changes) -> None:
        """Change tunable parameters at run time (learning rates, robust term, limits);
        the structural ones (read-only in the schema: filters, network size, mode) need
        a new controller (:meth:`ControllerParams.retuned`)."""
        self.p = self.p.retuned(**changes)
        self._derive()

    @staticmethod
    def _views(S):
        stacked = S.reshape(2, -1)
        return (stacked,           # _stacked: [Theta block; X block], what the fused map acts on
                stacked[0],        # _stacked_theta
                stacked[1],        # _stacked_x
                S[0, 0],           # _hidden_in: scratch row for s = V^T zeta
                S[0, 1:],          # theta = [w^T; V]
                S[0, 1],           # w
                S[0, 2:],          # V
                S[1, 1:])          # X: T^-1 bank state (scaled), same shape as theta

    def _bind(self) -> None:
        """Point the named views at the current buffer of the double-buffered state."""
        (self._stacked, self._stacked_theta, self._stacked_x, self._hidden_in, self.theta, self.w, self.V,
         self.X) = self._buffer_views[self._current]

    def _w_norm(self) -> float:
        return math.sqrt(self._kernels.vdot(self.w, self.w))

    def _v_norm(self) -> float:
        return math.sqrt(self._kernels.vdot(self.V, self.V))

    def _inputs_valid(self, y, ref) -> bool:
        """``y`` and every entry of ``ref`` finite with magnitude <= ``input_bound``, and
        ``ref`` long enough.  ``input_bound`` is finite (schema), so ``-b <= v <= b`` is
        that test in one comparison: NaN and +-inf fail it."""
        b = self.p.input_bound
        if not -b <= y <= b or len(ref) <= self.r:
            return False
        for v in ref:
            if not -b <= v <= b:
                return False
        return True

    def _shift_in(self, y: float, u_alpha: float) -> list:
        """Tapped delay lines (26): zeta = [1, y_k..y_(k-n1+1), u_alpha_k..., u_ad_(k-1)...]."""
        z = self.zeta
        n1, na = self.p.n1, self._n_u_alpha
        self.zeta = z = [1.0, y, *z[1:n1], u_alpha, *z[1 + n1:n1 + na], *z[1 + n1 + na:]]
        return z

    def step(self, y: float, ref) -> ControlOutput:
        """One sample of the control law (steps 1-8 of the module docstring).

        Written for speed at the sizes of Section 5 (zeta of 8, 20 neurons), where
        numpy's cost is per call, not per element: preallocated buffers
        and ``out=`` everywhere, scalars as Python floats.  The products, sums and tanh
        are :mod:`~nnac_ros.core.numerics`' (no BLAS, no libm, no SIMD dispatch: the same
        bits on every CPU); every operation is the one the plain formulas of the
        docstring call for."""
        if not self._inputs_valid(y, ref):
            self.n_invalid += 1
            return self.last._replace(valid=False)
        p = self.p
        yd_r = ref[self.r]
        e = ref[0] - y
        u_l = self.f_l.output(e)                                 # (13)
        e_t = self.f_ad.output(e)                                # (14)
        u_ad = u_r = w_norm = v_norm = 0.0
        if self._adapt:
            zl = self._shift_in(y, yd_r + u_l - self.u_r_prev)   # u_alpha_k with uR_(k-1)
            z = self._zeta_buf
            z[:] = zl
            w = self.w
            vdot = self._kernels.vdot
            s = self._vecmat(z, self.V, self._hidden_in)         # s = V^T zeta
            sigma = self._tanh(s, self._sigma)
            u_ad = vdot(w, sigma)                                # Lemma 1
            w_norm = math.sqrt(vdot(w, w))
            v_norm = math.sqrt(vdot(self.V, self.V))
            g = robust_gain(w_norm, v_norm, math.sqrt(dot(zl, zl)), self.phi, self._zeta_max)
            if self._robust:
                u_r = -g * self.phi * self._robust_sign(e_t)     # (39) with (56)
        v = yd_r + u_l + u_ad - u_r                              # (7)
        u = v / p.c                                              # b_hat(y, u) = c u inverted
        sat = False
        if not math.isfinite(u):  # never pass a non-finite value to the actuator
            self.n_invalid += 1
            u, sat = 0.0, True
        elif u > p.u_max:
            u, sat = p.u_max, True
        elif u < p.u_min:
            u, sat = p.u_min, True
        if sat:
            self.n_saturated += 1
        if self._adapt:
            self._adapt_step(z, s, sigma, g, e_t, sat)
            nd = self._n_u_ad
            if nd:
                zl[-nd:] = [u_ad, *zl[-nd:-1]]
        self.f_l.update(e)
        self.f_ad.update(e)
        self.u_r_prev = u_r
        self.k += 1
        # tuple.__new__ skips the NamedTuple's Python-level __new__ (a Python call per step)
        out = _new_output(ControlOutput, (u, u_l, u_ad, u_r, e, e_t, w_norm, v_norm, self.phi, sat, True))
        self.last = out
        return out

    def _adapt_step(self, z, s, sigma, g, e_t, frozen) -> None:
        """Regressors (35) through the T^-1 bank (44) and the adaptation laws (47),
        forward Euler over Td; ``frozen`` (saturated step) skips the weight update."""
        R = self.R
        if s is not self._hidden_in:   # callers other than step() (tests) pass their own s
            self._hidden_in[:] = s
        dsigma = np.multiply(sigma, sigma, self._dsigma)
        np.subtract(self._ones, dsigma, dsigma)                # sigma' = 1 - sigma^2
        np.multiply(self._hidden_in, dsigma, self._s_dsigma)   # [s o sigma'; w o sigma']
        np.multiply(self.w, dsigma, self._w_dsigma)
        np.subtract(sigma, self._s_dsigma, self._regressor_w)  # psi = sigma - sigma' s
        p = self.p
        g_f = self.f_g.output(g)
        self.f_g.update(g)
        if self._fused:
            kern = self._kernels
            kern.outer(z, self._w_dsigma, self._regressor_v)   # Psi = zeta (w o sigma')^T
            gain = 0.0 if frozen else e_t
            cur = self._current
            nxt = self._current = 1 - cur
            # [Theta; X] <- [Theta + k X; a X], k = Td gamma e~ c_T b_T (47), elementwise
            nxt_views = self._buffer_views[nxt]
            kern.axpy2(self._rate_w * gain, self._tinv_a, self._stacked_x, self._stacked_theta,
                       nxt_views[1], nxt_views[2])
            self._bind()
            if self._rate_v != self._rate_w and gain:    # gamma_V != gamma_w: correct the V rows
                self.V += ((self._rate_v - self._rate_w) * gain) * self._buffer_views[cur][7][1:]
            np.add(self.X, R, self.X)
        else:
            np.multiply.outer(z, self._w_dsigma, out=self._regressor_v)   # Psi = zeta (w o sigma')^T
            T = self.lti_tinv
            R_f = T.output(self.X, R)
            if not frozen:
                self.w += (p.td * e_t * p.gamma_w) * R_f[0]
                self.V += (p.td * e_t * p.gamma_v) * R_f[1:]
            self.X = T.update(self.X, R)
        if self._robust and not frozen:
            self.phi += self._rate_phi * abs(e_t) * g_f


class LevantController:
    """Levant's output-feedback quasi-continuous 2-sliding-mode controller, the
    paper's comparison (Section 5, Levant 2005), with the robust exact differentiator
    (Levant 1998/2003) for ``s_dot``.

    ``s = y - yd``;
    differentiator ``z0' = -1.5 L^(1/2) |z0 - s|^(1/2) sign(z0 - s) + z1``,
    ``z1' = -1.1 L sign(z0 - s)``, integrated by forward Euler over ``Td``.  The
    derivative estimate ``s_dot`` is a choice the paper leaves open
    (``smc_derivative``):

    * ``z1`` (default): the differentiator's second state.  Levant, "Higher-order
      sliding modes, differentiation and output-feedback control", Int. J. Control 76
      (2003): in the recursive form each ``z_i`` estimates ``s^(i)``, so ``z1 ~ s'``.
    * ``z0_dot``: the right-hand side of the first equation,
      ``z0' = -1.5 L^(1/2) |z0 - s|^(1/2) sign(z0 - s) + z1``.  Levant, "Robust exact
      differentiation via sliding mode technique", Automatica 34 (1998): there the
      differentiator is ``x' = u``, ``u = u1 - lambda |x - f|^(1/2) sign(x - f)``,
      ``u1' = -alpha sign(x - f)``, and its output, the estimate of ``f'``, is ``u``
      (``= z0'``).  In exact (continuous) sliding both coincide; sampled, ``z0'``
      carries the discontinuous correction term and chatters more, ``z1`` lags by
      one integration.

    Both are computed from the state of step k before it is advanced.
    Control ``u = -alpha (s_dot + |s|^(1/2) sign s) / (|s_dot| + |s|^(1/2))``, defined
    as 0 where ``s = s_dot = 0`` (the 0/0 point; the law is bounded by ``alpha``).
    ``u`` goes to the plant directly (it is not divided by ``c``).  The diagnostics
    that do not exist for this law (uL, u_ad, uR, e~, norms, phi) are reported as 0.
    """

    def __init__(self, params: ControllerParams):
        if params.relative_degree != 2:
            raise UsageError("controller: mode 'smc' (Levant's 2-sliding-mode law) needs relative_degree = 2, "
                             f"got {params.relative_degree}")
        self.p = params
        self.reset()

    def reset(self) -> None:
        self.z0 = 0.0
        self.z1 = 0.0
        self.n_saturated = 0
        self.n_invalid = 0
        self.k = 0
        self.last = ControlOutput(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def state(self) -> dict:
        """A copy of the differentiator state ``z0, z1``, the counters and the last output
        (as :meth:`RobustAdaptiveController.state`)."""
        return {"z": np.array([self.z0, self.z1], dtype=np.float64), **_common_state(self)}

    def load_state(self, state) -> None:
        """Continue from ``state`` (a :meth:`state`); see :meth:`RobustAdaptiveController.load_state`."""
        s = _checked_state(state, {"z": (2,)})
        self.z0, self.z1 = s["z"].tolist()
        _load_common_state(self, s)

    _inputs_valid = RobustAdaptiveController._inputs_valid

    def retune(self, **changes) -> None:
        """Change smc_alpha, smc_l, smc_derivative, limits at run time (the structural
        parameters are refused as in :meth:`ControllerParams.retuned`)."""
        self.p = self.p.retuned(**changes)

    @property
    def r(self) -> int:
        return self.p.relative_degree

    def step(self, y: float, ref) -> ControlOutput:
        if not self._inputs_valid(y, ref):
            self.n_invalid += 1
            return self.last._replace(valid=False)
        p = self.p
        s = y - ref[0]
        d = self.z0 - s
        sq_l = math.sqrt(p.smc_l)
        sgn_d = (d > 0) - (d < 0)
        z0_dot = -1.5 * sq_l * math.sqrt(abs(d)) * sgn_d + self.z1
        # z1 estimates s' (Levant 2003); z0' is the 1998 form's output (smc_derivative)
        s_dot = self.z1 if p.smc_derivative == "z1" else z0_dot
        self.z0 += p.td * z0_dot
        self.z1 += p.td * (-1.1 * p.smc_l * sgn_d)
        rs = math.sqrt(abs(s))
        den = abs(s_dot) + rs
        u = 0.0 if den == 0.0 else -p.smc_alpha * (s_dot + rs * ((s > 0) - (s < 0))) / den
        sat = False
        if u > p.u_max:
            u, sat = p.u_max, True
        elif u < p.u_min:
            u, sat = p.u_min, True
        self.n_saturated += sat
        self.k += 1
        out = ControlOutput(u, 0.0, 0.0, 0.0, -s, 0.0, 0.0, 0.0, 0.0, sat, True)
        self.last = out
        return out


def make_controller(params: ControllerParams):
    """The controller of ``params.mode``."""
    return LevantController(params) if params.mode == "smc" else RobustAdaptiveController(params)
