"""Reference generator: a command signal through a stable pre-filter, giving ``yd`` and
its derivatives up to the relative degree exactly from the filter state.

Section 5: a unit step through ``2/(s^2 + 1.6 s + 2)``.  The filter
``b0 / (s^n + a1 s^(n-1) + ... + an)`` is realised in derivative coordinates
``z = (yd, yd', ..., yd^(n-1))``, whose companion form gives
``yd^(n) = b0 r - an z0 - ... - a1 z_(n-1)``.  It is discretised by exact zero-order
hold (the command is held over each sample; a step at a sample instant is exact), so
``z_k`` are the exact samples of the continuous filter's derivatives.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import numerics
from .lti import zoh  # (the pre-filter's discretisation: scipy.linalg only)
from .numerics import dot
from .params import REFERENCE_SIGNAL
from .paramspec import SchemaFields

_d = REFERENCE_SIGNAL.default


@dataclass(frozen=True)
class ReferenceParams(SchemaFields):
    """The reference generator: the fields of :data:`~nnac_ros.core.params.REFERENCE_SIGNAL`,
    whose defaults (Section 5: a unit step at t = 0 through ``2/(s^2 + 1.6 s + 2)``),
    types, ranges and conditions (an all-pole, Hurwitz pre-filter of order >= r) are
    stated there once.  Valid by construction, frozen."""

    SCHEMA = REFERENCE_SIGNAL

    signal: str = _d("signal")
    amplitude: float = _d("amplitude")
    start_time: float = _d("start_time")
    frequency: float = _d("frequency")          # sine / square [Hz]
    offset: float = _d("offset")
    filter_num: tuple = _d("filter_num")
    filter_den: tuple = _d("filter_den")
    relative_degree: int = _d("relative_degree")
    td: float = _d("td")


class Reference:
    """Stateful reference: :meth:`output` gives ``(yd, yd', ..., yd^(r))`` at step k,
    :meth:`step` advances to k+1."""

    def __init__(self, params: ReferenceParams):
        self.p = params
        den = np.asarray(params.filter_den, float)
        b0 = params.filter_num[0] / den[0]
        a = den[1:] / den[0]                       # a1..an
        n = a.size
        A = np.zeros((n, n))
        A[:-1, 1:] = np.eye(n - 1)
        A[-1, :] = -a[::-1]                        # z_n' = -an z0 - ... - a1 z_{n-1} + b0 r
        B = np.zeros((n, 1))
        B[-1, 0] = b0
        ad, bd = zoh(A, B, params.td)
        # plain floats: the filter has 2-3 states and runs every 2 ms, numpy's per-call
        # overhead would dominate
        self._Ad = [list(map(float, row)) for row in ad]
        self._Bd = [float(v) for v in bd[:, 0]]
        self._a_rev = [float(v) for v in -a[::-1]]
        self._b0 = float(b0)
        self.n = n
        self.r = params.relative_degree
        self.reset()

    def reset(self) -> None:
        self.z = [0.0] * self.n
        self.k = 0

    def command(self, t: float) -> float:
        """The command ``r(t)`` before the pre-filter."""
        p = self.p
        if p.signal == "step":
            return p.offset + (p.amplitude if t >= p.start_time - 1e-12 else 0.0)
        if t < p.start_time - 1e-12:
            return p.offset
        cycles = p.frequency * (t - p.start_time)
        ph = 2.0 * math.pi * (cycles - math.floor(cycles))    # the phase in [0, 2 pi): exact to the period
        if p.signal == "sine":
            return p.offset + p.amplitude * numerics.sin(ph)   # not libm's sin (CPU-dependent)
        return p.offset + (p.amplitude if numerics.sin(ph) >= 0.0 else -p.amplitude)

    def output(self) -> tuple:
        """``(yd, yd', ..., yd^(r))`` at the current step."""
        z = self.z
        if self.r < self.n:
            return tuple(z[: self.r + 1])
        cmd = self.command(self.k * self.p.td)
        return (*z, dot(self._a_rev, z) + self._b0 * cmd)

    def step(self) -> None:
        """``z_(k+1) = Ad z_k + Bd r_k``.  Order 2 (the Section 5 pre-filter) is written
        out (faster than the generic row sums); its ``0.0 +`` is where :func:`sum`
        starts, so both paths round alike."""
        cmd = self.command(self.k * self.p.td)
        z = self.z
        if self.n == 2:
            (a00, a01), (a10, a11) = self._Ad
            b0, b1 = self._Bd
            z0, z1 = z
            self.z = [0.0 + a00 * z0 + a01 * z1 + b0 * cmd, 0.0 + a10 * z0 + a11 * z1 + b1 * cmd]
        else:
            self.z = [dot(row, z) + b * cmd for row, b in zip(self._Ad, self._Bd)]
        self.k += 1
