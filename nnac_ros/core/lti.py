"""Linear time-invariant blocks of the controller, realised in state space and
discretised at the sample time ``Td``.

Every transfer function of the paper that the controller runs -- the compensator
``N_L/D_L`` (13), the error filter ``G_ad = N_ad/D_ad`` (14), the filter ``T^-1(s)``
of (44), the reference pre-filter of Section 5 -- is a proper (or biproper) rational
function.  :class:`DiscreteLTI` realises it in controller canonical form and
discretises it with the exact zero-order hold (the input is held constant over each
sample, which is exactly what the node network does between two messages):
:func:`scipy.signal.tf2ss`'s realisation, bit for bit, and the matrix exponential of
:func:`nnac_ros.core.numerics.expm` (not scipy's, whose BLAS products give other last
bits on other CPUs; ``tests/unit/test_core_lti_plant.py`` checks both against scipy).
``scipy.signal`` costs 0.5-0.7 s to import, on the start path of every node that builds
a controller; other discretisation methods still use it.

Discrete-time semantics, the same everywhere in nnac_ros::

    y_k     = C x_k + D u_k          (output at step k, uses the input of step k)
    x_{k+1} = A x_k + B u_k          (state update, after the output)

A filter may act on a scalar or, elementwise, on an array: the state then has shape
``(n,) + u.shape``.  ``T^-1`` acts this way on the m-vector psi and the N x m matrix
Psi of (44).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nnac_ros.interface import UsageError

from .numerics import dot, expm


def _as_poly(coeffs, name: str) -> np.ndarray:
    p = np.atleast_1d(np.asarray(coeffs, dtype=float))
    if p.ndim != 1 or p.size == 0:
        raise UsageError(f"{name}: expected a 1-D list of polynomial coefficients, got {coeffs!r}")
    if not np.all(np.isfinite(p)):
        raise UsageError(f"{name}: coefficients must be finite, got {coeffs!r}")
    nz = np.flatnonzero(p)
    if nz.size == 0:
        raise UsageError(f"{name}: polynomial is identically zero")
    return p[nz[0]:]


def tf2ss(num: np.ndarray, den: np.ndarray):
    """``(A, B, C, D)`` of the SISO ``num/den`` (1-D, leading zeros trimmed, proper) in
    controller canonical form: :func:`scipy.signal.tf2ss`'s arithmetic (its
    ``normalize``: both divided by ``den[0]``, leading numerator coefficients within 1e-14
    of zero dropped, as it does with a ``BadCoefficients`` warning)."""
    num, den = num / den[0], den / den[0]
    lead = 0
    while lead < num.size - 1 and abs(num[lead]) <= 1e-14:
        lead += 1
    num = num[lead:]
    k = den.size
    num = np.hstack((np.zeros(k - num.size), num))
    a = np.vstack((-den[1:][np.newaxis, :], np.eye(k - 2, k - 1)))
    b = np.eye(k - 1, 1)
    c = (num[1:] - num[0] * den[1:])[np.newaxis, :]
    d = np.array([[num[0]]])
    return a, b, c, d


def zoh(A: np.ndarray, B: np.ndarray, td: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``Ad = e^(A td)``, ``Bd = int_0^td e^(A s) ds B``
    from one matrix exponential, ``expm([[A, B], [0, 0]] td) = [[Ad, Bd], [0, I]]``.

    ``scipy.signal.cont2discrete(..., method="zoh")``'s construction, with the matrix
    exponential of :func:`~nnac_ros.core.numerics.expm`: the same bits on every CPU
    (scipy's ``expm`` multiplies through BLAS), within ~1e-15 of scipy's.
    """
    n, m = A.shape[0], B.shape[1]
    em = np.vstack((np.hstack((A, B)), np.zeros((m, n + m))))
    ms = expm(td * em)[:n, :]
    return ms[:, :n], ms[:, n:]


def _rows_times(c: np.ndarray, x: np.ndarray):
    """``c_0 x_0 + c_1 x_1 + ...`` over the first axis of ``x``, left to right."""
    acc = c[0] * x[0]
    for ci, xi in zip(c[1:], x[1:]):
        acc = acc + ci * xi
    return acc


@dataclass(frozen=True)
class DiscreteLTI:
    """A SISO transfer function ``num(s)/den(s)`` discretised at ``td``.

    Parameters
    ----------
    A, B, C, D : ndarray
        Discrete state-space matrices, shapes (n, n), (n,), (n,), scalar.
    td : float
        Sample time [s].
    num, den : ndarray
        The continuous-time polynomials it came from (highest power first).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    td: float
    num: np.ndarray
    den: np.ndarray

    @classmethod
    def from_tf(cls, num, den, td: float, method: str = "zoh", name: str = "transfer function") -> "DiscreteLTI":
        """Realise ``num/den`` and discretise it at ``td`` (``method`` as in
        :func:`scipy.signal.cont2discrete`; default exact zero-order hold)."""
        num = _as_poly(num, f"{name} numerator")
        den = _as_poly(den, f"{name} denominator")
        if num.size > den.size:
            raise UsageError(
                f"{name}: improper (numerator degree {num.size - 1} > denominator degree {den.size - 1})")
        if not (td > 0 and np.isfinite(td)):
            raise UsageError(f"{name}: sample time td must be > 0, got {td!r}")
        n = den.size - 1
        if n == 0:  # static gain
            return cls(np.zeros((0, 0)), np.zeros(0), np.zeros(0), float(num[0] / den[0]), td, num, den)
        a, b, c, d = tf2ss(num, den)
        if method == "zoh":
            ad, bd = zoh(a, b, td)
            cd, dd = c, d
        else:
            from scipy import signal  # here, not at import: see nnac_ros.core's docstring
            ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), td, method=method)
        return cls(np.ascontiguousarray(ad), np.ascontiguousarray(bd[:, 0]), np.ascontiguousarray(cd[0]),
                   float(dd[0, 0]), td, num, den)

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @property
    def strictly_proper(self) -> bool:
        return self.D == 0.0

    def initial_state(self, shape=()) -> np.ndarray:
        """A zero state for an input of the given shape: ``(n,) + shape``."""
        return np.zeros((self.order,) + tuple(shape))

    def output(self, x: np.ndarray, u):
        """``y_k = C x_k + D u_k`` (elementwise over the trailing axes of ``x``), summed
        left to right (not through BLAS: the same bits on every CPU)."""
        if self.order == 0:
            return self.D * u
        return _rows_times(self.C, x) + self.D * u

    def update(self, x: np.ndarray, u) -> np.ndarray:
        """``x_{k+1} = A x_k + B u_k``; returns the new state (sums as :meth:`output`)."""
        if self.order == 0:
            return x
        return np.stack([_rows_times(row, x) + b * np.asarray(u) for row, b in zip(self.A, self.B)])

    def simulate(self, u: np.ndarray, x0=None) -> np.ndarray:
        """Run the filter over a sequence ``u`` (first axis is time); for tests and
        offline use."""
        u = np.asarray(u, dtype=float)
        x = self.initial_state(u.shape[1:]) if x0 is None else np.array(x0, dtype=float)
        out = np.empty_like(u)
        for k in range(u.shape[0]):
            out[k] = self.output(x, u[k])
            x = self.update(x, u[k])
        return out


class ScalarFilter:
    """Stateful, allocation-free runner of a :class:`DiscreteLTI` on a scalar signal.

    Written with plain floats because the controller runs two of these per 2 ms step
    and numpy's per-call overhead would dominate for 2-state
    filters; orders 1 and 2 have unrolled paths.
    """

    __slots__ = ("A", "B", "C", "D", "n", "x", "output", "update")

    def __init__(self, lti: DiscreteLTI):
        self.n = lti.order
        self.A = [list(map(float, row)) for row in lti.A]
        self.B = [float(v) for v in lti.B]
        self.C = [float(v) for v in lti.C]
        self.D = float(lti.D)
        self.reset()
        impl = {0: (self._out0, self._upd0), 1: (self._out1, self._upd1), 2: (self._out2, self._upd2)}
        self.output, self.update = impl.get(self.n, (self._outn, self._updn))

    def reset(self, x0=None) -> None:
        self.x = [0.0] * self.n if x0 is None else [float(v) for v in x0]

    def step(self, u: float) -> float:
        """Output at this step, then advance the state."""
        y = self.output(u)
        self.update(u)
        return y

    # y_k = C x_k + D u_k
    def _out0(self, u):
        return self.D * u

    def _out1(self, u):
        return self.C[0] * self.x[0] + self.D * u

    def _out2(self, u):
        c, x = self.C, self.x
        return c[0] * x[0] + c[1] * x[1] + self.D * u

    def _outn(self, u):
        return dot(self.C, self.x) + self.D * u

    # x_{k+1} = A x_k + B u_k
    def _upd0(self, u):
        pass

    def _upd1(self, u):
        self.x[0] = self.A[0][0] * self.x[0] + self.B[0] * u

    def _upd2(self, u):
        (a00, a01), (a10, a11) = self.A
        x0, x1 = self.x
        self.x = [a00 * x0 + a01 * x1 + self.B[0] * u, a10 * x0 + a11 * x1 + self.B[1] * u]

    def _updn(self, u):
        x = self.x
        self.x = [dot(row, x) + b * u for row, b in zip(self.A, self.B)]
