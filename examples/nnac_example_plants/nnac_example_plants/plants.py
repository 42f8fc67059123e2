"""Two non-affine plants for nnac_ros, written to the plant protocol of
:class:`nnac_ros.core.plant.Plant`.

Both are an *aeropendulum*: an arm on a horizontal pivot, driven by a propeller at its
tip whose thrust is a nonlinear function of the motor command ``u`` (normalised),

    F(u) / k_F = u + kappa u |u|       (the linear and the quadratic part of propeller thrust),

so ``b(x, u)`` of (3) is non-affine in ``u`` with ``db/du`` proportional to
``1 + 2 kappa |u| >= 1``: bounded away from zero with a known (positive) sign, as
Assumption 2 asks.  The output is the arm angle ``y = theta`` [rad].

* :class:`AeroPendulum` (relative degree 2): the thrust follows ``u`` at once.
* :class:`LaggedAeroPendulum` (relative degree 3): the motor and propeller reach the
  commanded thrust with a first-order lag of time constant ``T_m``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from nnac_ros.core.plant import Plant


def thrust(u: float, kappa: float) -> float:
    """Normalised propeller thrust ``u + kappa u |u|``."""
    return u + kappa * u * abs(u)


@dataclass(frozen=True)
class AeroPendulum(Plant):
    """Aeropendulum, relative degree 2.

    ``x1' = x2``,
    ``x2' = -a sin(x1) - d x2 + b (u + kappa u |u|)``,  ``y = x1``,

    with ``x1`` the arm angle [rad] (0 = hanging), ``x2`` its rate [rad/s] and the
    coefficients ``k = (a, d, b, kappa)``:

    * ``a = m g l_c / J`` [1/s^2], gravity (the small-oscillation frequency is sqrt(a)),
    * ``d = beta / J`` [1/s], viscous friction of the pivot,
    * ``b = l k_F / J`` [1/s^2], torque of a unit command,
    * ``kappa`` [-], the quadratic share of the thrust.

    Nominal: a counterweighted arm with ``sqrt(a) = 2`` rad/s (period 3.1 s), light
    damping ``d = 0.4`` /s, ``b = 2`` /s^2 and ``kappa = 0.5``, so
    ``db/du = 2 (1 + |u|)``.  Holding the arm at 1 rad takes ``u + 0.5 u |u| = 2 sin(1)``,
    u ~ 1.1.
    """

    k: tuple = (4.0, 0.4, 2.0, 0.5)
    name: ClassVar[str] = "aeropendulum"
    n_states: ClassVar[int] = 2
    relative_degree: ClassVar[int] = 2

    def __post_init__(self):
        if len(self.k) != 4:
            raise ValueError(f"AeroPendulum: k = (a, d, b, kappa) has 4 coefficients, got {len(self.k)}")
        if not (self.k[2] > 0 and self.k[3] >= 0):
            raise ValueError(f"AeroPendulum: needs b > 0 and kappa >= 0 (db/du > 0), got b = {self.k[2]}, "
                             f"kappa = {self.k[3]}")

    def dynamics(self, x, u):
        a, d, b, kappa = self.k
        x1, x2 = x
        return (x2, -a * math.sin(x1) - d * x2 + b * thrust(u, kappa))

    def output(self, x):
        return x[0]

    def y_r(self, x, u):
        """``y'' = b(x, u) = x2'``."""
        return self.dynamics(x, u)[1]


@dataclass(frozen=True)
class LaggedAeroPendulum(Plant):
    """Aeropendulum with a motor lag, relative degree 3.

    ``x1' = x2``,
    ``x2' = -a sin(x1) - d x2 + b x3``,
    ``x3' = (u + kappa u |u| - x3) / T_m``,  ``y = x1``,

    with ``x3`` the normalised thrust ``F / k_F`` and ``k = (a, d, b, kappa, T_m)``:
    the coefficients of :class:`AeroPendulum` and the time constant ``T_m`` [s] of the
    motor and propeller.  Then

    ``y''' = b(x, u) = -a cos(x1) x2 - d x2' + (b / T_m) (u + kappa u |u| - x3)``,

    and ``db/du = (b / T_m)(1 + 2 kappa |u|) >= b / T_m``.
    Nominal: as :class:`AeroPendulum` with ``T_m = 0.2`` s, so ``db/du = 10 (1 + |u|)``.
    """

    k: tuple = (4.0, 0.4, 2.0, 0.5, 0.2)
    name: ClassVar[str] = "aeropendulum_lag"
    n_states: ClassVar[int] = 3
    relative_degree: ClassVar[int] = 3

    def __post_init__(self):
        if len(self.k) != 5:
            raise ValueError(f"LaggedAeroPendulum: k = (a, d, b, kappa, T_m) has 5 coefficients, got {len(self.k)}")
        if not (self.k[2] > 0 and self.k[3] >= 0 and self.k[4] > 0):
            raise ValueError(f"LaggedAeroPendulum: needs b > 0, kappa >= 0 and T_m > 0, got k = {list(self.k)}")

    def dynamics(self, x, u):
        a, d, b, kappa, tm = self.k
        x1, x2, x3 = x
        return (x2, -a * math.sin(x1) - d * x2 + b * x3, (thrust(u, kappa) - x3) / tm)

    def output(self, x):
        return x[0]

    def y_r(self, x, u):
        """``y''' = -a cos(x1) x2 - d x2' + b x3'``."""
        a, d, b, kappa, tm = self.k
        x1, x2, x3 = x
        x2d = -a * math.sin(x1) - d * x2 + b * x3
        return -a * math.cos(x1) * x2 - d * x2d + b * (thrust(u, kappa) - x3) / tm
