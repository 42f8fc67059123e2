"""Plants: the non-affine system of Section 5, behind a small interface that lets
another SISO plant of known relative degree be added without touching the controller.

A plant is written as python-control writes a system, ``dynamics(x, u) -> dx/dt`` and
``output(x) -> y``, plus what only a simulated plant knows: ``y_r(x, u)``, the r-th
derivative of the output, which is ``b(x, u)`` of (3).  The true modelling error of
(5) is then ``Delta = b_hat(y, u) - b(x, u) = c*u - y^(r)``.

Integration: fixed-step classic RK4 over each sample ``Td`` with ``substeps`` equal
sub-steps (default 4, i.e. 0.5 ms), the input held constant over the sample (ZOH).

Plants outside this module are plug-ins (:mod:`nnac_ros.core.plugins`): a scenario
names one as ``module:Class`` or by the name an installed package registers in the
entry-point group ``nnac_ros.plants``.  A *stepped* plant (``stepped = True``, e.g. the
MuJoCo plant of :mod:`nnac_ros.mujoco`) brings its own integrator: it has no
``dynamics``, and ``integrate`` is its own stepping over the sample.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Callable, ClassVar, Sequence

from nnac_ros.interface import UsageError

from . import numerics  # its sin, not libm's: glibc picks an FMA variant of sin per CPU

_FLOAT_MAX = sys.float_info.max


class Plant:
    """The plant protocol: a SISO plant of known relative degree (built in or a plug-in).

    A plant is an object with the attributes and methods below.  Deriving from
    ``Plant`` is the simple way (it supplies :meth:`integrate`, :meth:`modelling_error`
    and the NaN default of :meth:`y_r`); a class that does not derive from it but has
    the same members is accepted too (:class:`nnac_ros.core.plugins.PluginPlant`
    adapts it).  The simulator and ``plant_node`` build it the same way, so a lockstep
    run of the network is bit-identical to ``nnac sim`` for any plant.

    Construction: ``Class()`` gives the nominal plant; ``Class(k=(k1, ..., kn))``
    the plant with the coefficients of a scenario's ``coefficients`` (which must
    then have ``len(Class().k)`` values).  A constructor may raise ``ValueError`` for
    coefficients it refuses (reported with the plant's name, exit status 2).

    Attributes
    ----------
    n_states : int
        Number of states n >= 1 (may be a property that depends on ``k``).
    relative_degree : int
        Relative degree r of (1), 1 <= r <= 5: ``y^(r)`` is the first derivative of
        the output in which ``u`` appears.  It must equal the scenario's
        ``relative_degree``.
    k : tuple of float, optional
        The coefficients (nominal unless overridden); ``()`` (the default) for a plant
        without any.  ``nnac montecarlo --perturb`` perturbs them.
    name : str, optional
        A short name for messages.

    Methods
    -------
    dynamics(x, u) -> tuple
        Required.  ``dx/dt`` at state ``x`` (a tuple of n floats) and input ``u``
        (float): a tuple of n floats.  Pure: no state of its own.
    output(x) -> float
        Required.  The measured output ``y = h(x)``.
    y_r(x, u) -> float
        Optional.  The true ``b(x, u) = y^(r)`` of (3), so that the plant can report
        the true modelling error (5) ``Delta = c u - b(x, u)`` (Fig. 5).  Without it
        ``Delta`` is recorded as NaN (the controller never reads it).
    integrate(x, u, h, n) -> tuple
        Optional.  ``n`` classic RK4 steps of size ``h`` with ``u`` held; override only
        with the same RK4 written faster.  Required of a stepped plant: its own ``n``
        steps of size ``h`` from ``x`` with ``u`` held, a pure function of its arguments
        (the same ``x`` and ``u`` give the same bits), non-finite states where it failed.
    environment() -> dict
        Optional.  What beyond nnac's own versions decides the plant's bits (a stepped
        plant's engine and model: :mod:`nnac_ros.mujoco`); a bag records it
        (``nnac.plant_environment``) and ``--replay`` compares it.  ``{}`` by default.

    A stepped plant (``stepped = True``) integrates itself: ``dynamics`` is not
    required and not called, ``x0`` is its initial state (the scenario's
    ``initial_state`` is not used), and the divergence guard checks only the first
    ``guarded_states`` components of ``x`` (its physical state: an engine's solver state,
    e.g. MuJoCo's warm-start accelerations, follows them).

    Notes
    -----
    Assumption 2 of the paper asks for ``db/du`` bounded away from 0 with a known sign
    (``c`` of ``b_hat = c u`` takes that sign); the controller cannot check it.
    """

    name: ClassVar[str] = "plant"
    n_states: int = 0
    relative_degree: int = 0
    k: tuple = ()
    #: the plant integrates itself (see the class docstring)
    stepped: ClassVar[bool] = False
    #: a stepped plant's initial state x(0) (n_states floats)
    x0: tuple = ()
    #: how many leading states the divergence guard checks; None: all of them
    guarded_states: int | None = None

    def dynamics(self, x: Sequence[float], u: float) -> tuple:
        raise NotImplementedError

    def output(self, x: Sequence[float]) -> float:
        raise NotImplementedError

    def y_r(self, x: Sequence[float], u: float) -> float:
        """``y^(r) = b(x, u)`` of (3); NaN where the plant does not know it."""
        return math.nan

    def modelling_error(self, x, u: float, c: float) -> float:
        """True modelling error (5) for the model ``b_hat = c*u``: ``c*u - b(x, u)``
        (NaN without :meth:`y_r`)."""
        return c * u - self.y_r(x, u)

    def environment(self) -> dict:
        """What beyond nnac's versions decides this plant's bits (none for an RK4 plant)."""
        return {}

    def integrate(self, x: tuple, u: float, h: float, n: int) -> tuple:
        """``n`` classic RK4 steps of size ``h`` with ``u`` held.  Plants may override
        this with an unrolled version; the result must be the same RK4."""
        f = self.dynamics
        for _ in range(n):
            x = rk4_step(f, x, u, h)
        return x


@dataclass(frozen=True)
class PaperPlant(Plant):
    """The non-affine plant of Section 5.

    ``x1' = x2``,
    ``x2' = k1 x2 + k2 x1^2 x2 + (k3 x1 x2 + k4 u)^3``,
    with the unmodelled state (``unmodelled=True``)
    ``x3' = k5 x1 - k6 x3`` and ``y = x1 + x3``; otherwise ``y = x1``.
    The paper's coefficients are ``k = (1, 1, 2, 1, 1, 0.8)``.  (The extracted text
    prints the square of ``2 x1 x2 + u`` in the reduced model, but Assumption 2
    differentiates a cube: both variants use the cube, see the reading notes.)

    With ``x3``: ``y'' = x2' + x3'' = b2(x, u) + k5 x2 - k6 (k5 x1 - k6 x3)``, still of
    relative degree 2, so ``y_r`` includes those terms.
    """

    unmodelled: bool = False
    k: tuple = (1.0, 1.0, 2.0, 1.0, 1.0, 0.8)
    name: ClassVar[str] = "paper"
    relative_degree: int = 2

    def __post_init__(self):
        if len(self.k) != 6:
            raise UsageError(f"PaperPlant: k must have 6 coefficients, got {len(self.k)}")

    @property
    def n_states(self) -> int:  # type: ignore[override]
        return 3 if self.unmodelled else 2

    def _x2dot(self, x1, x2, u):
        k1, k2, k3, k4 = self.k[:4]
        w = k3 * x1 * x2 + k4 * u
        return k1 * x2 + k2 * x1 * x1 * x2 + w * w * w

    def dynamics(self, x, u):
        x1, x2 = x[0], x[1]
        x2d = self._x2dot(x1, x2, u)
        if self.unmodelled:
            return (x2, x2d, self.k[4] * x1 - self.k[5] * x[2])
        return (x2, x2d)

    def output(self, x):
        return x[0] + x[2] if self.unmodelled else x[0]

    def integrate(self, x, u, h, n):
        """RK4 as :func:`rk4_step`, unrolled for this plant: the four stages of
        ``x2' = f2(x1, x2) = k1 x2 + k2 x1^2 x2 + (k3 x1 x2 + k4 u)^3`` written out in place
        (a Python call per stage cost as much as its arithmetic; several times faster than
        the generic RK4), the same operations in the same order as :meth:`dynamics`."""
        k1c, k2c, k3c, k4c, k5c, k6c = self.k
        unmodelled = self.unmodelled
        x1, x2 = x[0], x[1]
        x3 = x[2] if unmodelled else 0.0
        hh, h6 = 0.5 * h, h / 6.0
        ku = k4c * u
        for _ in range(n):
            # stage i evaluates f at (p_i, a_i): x1' = x2 gives a_i, x2' = f2 gives b_i
            w = k3c * x1 * x2 + ku
            b1 = k1c * x2 + k2c * x1 * x1 * x2 + w * w * w                  # a1 = x2
            p2, a2 = x1 + hh * x2, x2 + hh * b1
            w = k3c * p2 * a2 + ku
            b2 = k1c * a2 + k2c * p2 * p2 * a2 + w * w * w
            p3, a3 = x1 + hh * a2, x2 + hh * b2
            w = k3c * p3 * a3 + ku
            b3 = k1c * a3 + k2c * p3 * p3 * a3 + w * w * w
            p4, a4 = x1 + h * a3, x2 + h * b3
            w = k3c * p4 * a4 + ku
            b4 = k1c * a4 + k2c * p4 * p4 * a4 + w * w * w
            if unmodelled:
                c1 = k5c * x1 - k6c * x3
                c2 = k5c * (x1 + hh * x2) - k6c * (x3 + hh * c1)
                c3 = k5c * (x1 + hh * a2) - k6c * (x3 + hh * c2)
                c4 = k5c * (x1 + h * a3) - k6c * (x3 + h * c3)
                x3 = x3 + h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
            x1 = x1 + h6 * (x2 + 2.0 * a2 + 2.0 * a3 + a4)
            x2 = x2 + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        return (x1, x2, x3) if unmodelled else (x1, x2)

    def y_r(self, x, u):
        x1, x2 = x[0], x[1]
        b = self._x2dot(x1, x2, u)
        if self.unmodelled:
            k5, k6 = self.k[4], self.k[5]
            b += k5 * x2 - k6 * (k5 * x1 - k6 * x[2])
        return b


@dataclass(frozen=True)
class FirstOrderPlant(Plant):
    """A non-affine plant of relative degree 1 (the second plant of the project):

    ``x1' = -k1 x1 + k2 sin(x1) + k3 u + k4 u^3 + k5 x2``,
    ``x2' = -k6 x2 + x1`` (stable internal dynamics), ``y = x1``.

    ``dy/du = k3 + 3 k4 u^2 > 0``, so Assumption 2 holds; ``x2`` is a hidden state the
    controller does not model.
    """

    k: tuple = (1.0, 0.5, 1.0, 0.5, 0.3, 2.0)
    name: ClassVar[str] = "first_order"
    relative_degree: int = 1
    n_states: int = 2

    def dynamics(self, x, u):
        k1, k2, k3, k4, k5, k6 = self.k
        x1, x2 = x
        return (-k1 * x1 + k2 * numerics.sin(x1) + k3 * u + k4 * u * u * u + k5 * x2, -k6 * x2 + x1)

    def output(self, x):
        return x[0]

    def y_r(self, x, u):
        return self.dynamics(x, u)[0]


#: the built-in plants, by name: consulted before the entry points of ``nnac_ros.plants``
#: (:mod:`nnac_ros.core.plugins`); a factory takes ``k=`` (None: the nominal coefficients)
PLANTS: dict[str, Callable[..., Plant]] = {
    "paper": lambda k=None: PaperPlant(False, tuple(k) if k else PaperPlant.k),
    "paper_unmodelled": lambda k=None: PaperPlant(True, tuple(k) if k else PaperPlant.k),
    "first_order": lambda k=None: FirstOrderPlant(tuple(k) if k else FirstOrderPlant.k),
}


def rk4_step(f, x: tuple, u: float, h: float) -> tuple:
    """One classic Runge-Kutta 4 step of ``x' = f(x, u)`` with ``u`` held."""
    k1 = f(x, u)
    k2 = f(tuple(xi + 0.5 * h * ki for xi, ki in zip(x, k1)), u)
    k3 = f(tuple(xi + 0.5 * h * ki for xi, ki in zip(x, k2)), u)
    k4 = f(tuple(xi + h * ki for xi, ki in zip(x, k3)), u)
    h6 = h / 6.0
    return tuple(xi + h6 * (a + 2.0 * b + 2.0 * c + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4))


@dataclass
class PlantSim:
    """Stateful sampled plant: holds ``x_k``, emits ``y_k``, integrates
    ``x_{k+1} = RK4(x_k, u_k, Td)`` with ``substeps`` RK4 steps (a stepped plant:
    ``substeps`` of its own steps of ``Td / substeps``).

    ``bound`` is the divergence guard: once any (guarded) state is non-finite or
    ``|x_i| > bound``, :attr:`diverged` is set and the plant refuses to step.
    """

    plant: Plant
    td: float = 0.002
    substeps: int = 4
    bound: float = 1.0e3
    x0: Sequence[float] | None = None
    k: int = field(default=0, init=False)
    x: tuple = field(default=(), init=False)

    def __post_init__(self):
        if not (self.td > 0 and math.isfinite(self.td)):
            raise UsageError(f"plant: td must be > 0 s, got {self.td!r}")
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= 1000):
            raise UsageError(f"plant: substeps must be an integer in [1, 1000], got {self.substeps!r}")
        if not self.bound > 0:
            raise UsageError(f"plant: divergence bound must be > 0, got {self.bound!r}")
        self.reset(self.x0)

    def reset(self, x0=None) -> None:
        n = self.plant.n_states
        if getattr(self.plant, "stepped", False):     # its own x(0), not the scenario's initial_state
            x0 = self.plant.x0
        if x0 is None or len(x0) == 0:
            x0 = (0.0,) * n
        if len(x0) < n:
            raise UsageError(f"plant: initial_state needs {n} values for plant {self.plant.name!r}, got {len(x0)}")
        self.x = tuple(float(v) for v in x0[:n])
        self.k = 0

    @property
    def t(self) -> float:
        return self.k * self.td

    @property
    def diverged(self) -> bool:
        """Any state non-finite or beyond ``bound`` (``-b <= v <= b`` fails for NaN and,
        with ``b`` at most the largest float, for +-inf)."""
        b = self.bound if self.bound < _FLOAT_MAX else _FLOAT_MAX
        g = getattr(self.plant, "guarded_states", None)
        for v in (self.x if g is None else self.x[:g]):
            if not -b <= v <= b:
                return True
        return False

    def output(self) -> float:
        return self.plant.output(self.x)

    def modelling_error(self, u: float, c: float) -> float:
        return self.plant.modelling_error(self.x, u, c)

    def step(self, u: float) -> None:
        """Integrate over one sample with ``u`` held: ``x_{k+1} = RK4(x_k, u, Td)``."""
        if not math.isfinite(u):
            raise ValueError(f"plant: input u must be finite, got {u!r}")
        x = self.x
        try:
            x = self.plant.integrate(x, u, self.td / self.substeps, self.substeps)
        except (OverflowError, ValueError):  # e.g. sin(inf): the state left every bound
            x = (math.nan,) * len(x)
        self.x = x
        self.k += 1
