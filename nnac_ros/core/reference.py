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
from scipy import signal as sps

SIGNALS = ("step", "sine", "square")


@dataclass(frozen=True)
class ReferenceParams:
    signal: str = "step"
    amplitude: float = 1.0
    start_time: float = 0.0
    frequency: float = 0.1          # sine / square [Hz]
    offset: float = 0.0
    filter_num: tuple = (2.0,)
    filter_den: tuple = (1.0, 1.6, 2.0)
    relative_degree: int = 2
    td: float = 0.002

    def validate(self) -> None:
        if self.signal not in SIGNALS:
            raise ValueError(f"reference: signal must be one of {SIGNALS}, got {self.signal!r}")
        for name in ("amplitude", "start_time", "frequency", "offset", "td"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ValueError(f"reference: {name} must be finite, got {v!r}")
        if self.td <= 0:
            raise ValueError(f"reference: td must be > 0, got {self.td}")
        if self.signal != "step" and self.frequency <= 0:
            raise ValueError(f"reference: frequency must be > 0 Hz for {self.signal}, got {self.frequency}")
        if len(self.filter_num) != 1:
            raise ValueError("reference: filter_num must be a constant gain [b0] (an all-pole pre-filter), "
                             f"got {list(self.filter_num)}")
        n = len(self.filter_den) - 1
        if n < self.relative_degree:
            raise ValueError(f"reference: filter_den {list(self.filter_den)} has order {n}; allowed: order >= the "
                             f"relative degree ({self.relative_degree}), to give yd^(r) from its state")
        if self.filter_den[0] == 0:
            raise ValueError("reference: filter_den must have a nonzero leading coefficient")
        if not np.all(np.real(np.roots(self.filter_den)) < 0):
            raise ValueError(f"reference: pre-filter denominator {list(self.filter_den)} is not Hurwitz")


class Reference:
    """Stateful reference: :meth:`output` gives ``(yd, yd', ..., yd^(r))`` at step k,
    :meth:`step` advances to k+1."""

    def __init__(self, params: ReferenceParams):
        params.validate()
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
        ad, bd, *_ = sps.cont2discrete((A, B, np.eye(n), np.zeros((n, 1))), params.td, method="zoh")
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
        ph = 2.0 * math.pi * p.frequency * (t - p.start_time)
        if p.signal == "sine":
            return p.offset + p.amplitude * math.sin(ph)
        return p.offset + (p.amplitude if math.sin(ph) >= 0.0 else -p.amplitude)

    def output(self) -> tuple:
        """``(yd, yd', ..., yd^(r))`` at the current step."""
        z = self.z
        if self.r < self.n:
            return tuple(z[: self.r + 1])
        cmd = self.command(self.k * self.p.td)
        return tuple(z) + (sum(a * zi for a, zi in zip(self._a_rev, z)) + self._b0 * cmd,)

    def step(self) -> None:
        cmd = self.command(self.k * self.p.td)
        z = self.z
        self.z = [sum(a * zi for a, zi in zip(row, z)) + b * cmd for row, b in zip(self._Ad, self._Bd)]
        self.k += 1
