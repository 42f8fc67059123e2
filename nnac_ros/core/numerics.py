"""Arithmetic that gives the same bits on every CPU, C library and Python version.

A bag replays bit for bit only if every value the loop computes is the same on the
machine that replays it.  Three kinds of library kernel break that, each measured by
``tests/unit/test_dispatch.py``'s runs under emulated CPUs:

* **BLAS** (``np.dot``, ``@``, ``tensordot``, ``einsum``, scipy's ``expm``): OpenBLAS
  chooses its kernels per CPU at run time, and they differ in summation order and in
  the use of fused multiply-add;
* **numpy's SIMD dispatch** of transcendental ufuncs (``np.tanh``, ``np.exp``): one
  implementation per instruction-set level, each with its own last bits;
* **the C library's libm** (``math.tanh``, ``math.sin``): glibc picks FMA variants of
  ``sin``, ``exp``, ``expm1`` per CPU, and its versions differ.

What stays is IEEE 754 arithmetic: ``+ - * /`` and ``sqrt`` are correctly rounded on
every conforming machine, in Python's floats and in numpy's elementwise ufuncs alike
(each ufunc call rounds once per element; numpy fuses nothing across calls).  So the
functions here are written with those alone, in an order the code fixes:

* sums add left to right (:func:`total`, :func:`dot`; ``sum()`` of floats is compensated
  since Python 3.12, plainly left to right before), numpy's by ``add.accumulate``, whose
  order is its definition (``r[i] = r[i-1] + a[i]``);
* :class:`VecMat` is ``z^T V`` with each column summed top to bottom;
* :func:`tanh` and :class:`Tanh` evaluate a table of Taylor polynomials made with
  :mod:`decimal` (software arithmetic, correctly rounded), :func:`sin` is fdlibm's
  kernel (Sun Microsystems, 1993, freely distributable) with Cody-Waite reduction;
* :func:`log`, :func:`exp` (the report's fits) are series after an exact reduction;
* :func:`expm` is scaling and squaring with the [13/13] Pade approximant (as scipy's),
  in Python floats.

None of these is correctly rounded; each is within a few units in the last place of
the true value (``tests/unit/test_numerics.py`` checks them against :mod:`decimal`).
"""
from __future__ import annotations

import math
from decimal import Decimal, localcontext
from fractions import Fraction
from functools import partial, reduce
from operator import add, mul
from typing import Callable, NamedTuple

import numpy as np

from nnac_ros.interface import UsageError

__all__ = ["total", "dot", "vdot", "outer", "axpy2", "sin", "tanh", "Tanh", "VecMat", "log", "exp", "exp10",
           "log10", "logspace", "line_fit", "expm", "kernels", "backend", "set_backend"]

try:    # the same kernels in C (_fixed.c), built by pip where a C compiler is found
    from . import _fixed
except ImportError:     # pragma: no cover - exercised by set_backend("numpy")
    _fixed = None
_use_c = _fixed is not None


def backend() -> str:
    """``"c"`` where the compiled kernels are used, else ``"numpy"``: the same bits."""
    return "c" if _use_c else "numpy"


def set_backend(name: str) -> None:
    """Choose the kernels: ``"c"`` (the compiled ones, where built) or ``"numpy"`` (numpy
    and Python floats).  Both give the same bits.  :class:`Tanh` and :class:`VecMat` take
    the backend when they are made; call the functions as ``numerics.sin(x)`` (not a name
    imported from here) to follow a change."""
    global _use_c, sin, vdot, outer, axpy2
    if name not in ("c", "numpy"):
        raise UsageError(f"numerics backend: expected 'c' or 'numpy', got {name!r}")
    if name == "c" and _fixed is None:
        raise UsageError("numerics backend 'c': nnac_ros.core._fixed was not built (no C compiler at install)")
    _use_c = name == "c"
    if _use_c:
        _fixed.set_sin_fallback(_sin_py)
        sin, vdot, outer, axpy2 = _fixed.sin, _fixed.vdot, _fixed.outer, _fixed.axpy2
    else:
        sin, vdot, outer, axpy2 = _sin_py, _vdot_py, _outer_py, _axpy2_py


class Kernels(NamedTuple):
    """The kernels of the current backend, bound once (:func:`kernels`) for a hot loop."""

    tanh: Callable[[float], float]
    vdot: Callable
    outer: Callable
    axpy2: Callable


def kernels() -> Kernels:
    """The kernels of the backend in force (builds the tanh table on first use)."""
    if _use_c:
        return Kernels(partial(_fixed.tanh1, _tanh_table()), _fixed.vdot, _fixed.outer, _fixed.axpy2)
    return Kernels(_tanh_py, _vdot_py, _outer_py, _axpy2_py)


def tanh(x: float) -> float:
    """tanh of a float: the same bits as :class:`Tanh` gives for it (for a hot loop, bind
    :func:`kernels`' ``tanh`` instead: this one looks the backend up on every call)."""
    return _fixed.tanh1(_tanh_table(), x) if _use_c else _tanh_py(x)


def total(xs) -> float:
    """x0 + x1 + ..., left to right (``0.0 + x0 + x1 + ...``, as ``sum()`` before 3.12)."""
    return reduce(add, xs, 0.0)


def dot(a, b) -> float:
    """a0 b0 + a1 b1 + ..., left to right."""
    return reduce(add, map(mul, a, b), 0.0)


def _vdot_py(a: np.ndarray, b: np.ndarray) -> float:
    """``vdot(a, b)``: ``a_0 b_0 + a_1 b_1 + ...`` of two contiguous float64 arrays of one
    size (any shape, read in C order), left to right from the first product (``np.dot``
    goes through BLAS)."""
    return float(np.add.accumulate(np.multiply(a, b).reshape(-1))[-1])


def _outer_py(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """``outer(a, b, out)``: ``out_ij = a_i b_j`` (a rank-1 product, not through BLAS)."""
    np.multiply(a.reshape(-1, 1), b.reshape(1, -1), out.reshape(a.size, b.size))


def _axpy2_py(k: float, a: float, x: np.ndarray, t: np.ndarray, out_t: np.ndarray, out_x: np.ndarray) -> None:
    """``axpy2(k, a, x, t, out_t, out_x)``: ``out_t = k x + t`` and ``out_x = a x``
    elementwise, the two products rounded apart from the sum (no fused multiply-add)."""
    np.multiply(x, k, out_x)
    np.add(out_x, t, out_t)
    np.multiply(x, a, out_x)


class VecMat:
    """``out = z^T V`` for ``z`` of length N and ``V`` of shape (N, m), all contiguous,
    each column summed from row 0 down: ``s_j = (...((z_0 V_0j + z_1 V_1j) + z_2 V_2j) ...)``."""

    def __init__(self, n: int, m: int):
        self._c = _fixed.vecmat if _use_c else None
        self._prod = np.zeros((n, m))
        self._acc = np.zeros((n, m))
        self._last = self._acc[-1]

    def __call__(self, z: np.ndarray, V: np.ndarray, out: np.ndarray) -> np.ndarray:
        if self._c is not None:
            self._c(z, V, out)
            return out
        np.multiply(V, z[:, None], self._prod)
        np.add.accumulate(self._prod, 0, None, self._acc)
        np.copyto(out, self._last)
        return out


# ---------------------------------------------------------------------------------
# tanh: Taylor polynomials about the centres c_j = j / 64, |j| <= 1280 (|c| <= 20)
# ---------------------------------------------------------------------------------
#  tanh(c_j + u / 64) = sum_k b_jk u^k,  |u| <= 1/2,  k = 0..7.
#  The nearest singularity of tanh is i pi/2 away, so in u the series converges within
#  64 pi / 2 ~ 100: the terms fall by at least 200x each, and the first one left out is
#  below 4e-19 (below 1/4 ulp of tanh(c) for every centre but 0, where tanh is odd and
#  the error is 1e-20 relative).  Past |x| = 20.01 the nearest centre is 20, where the
#  polynomial is 1.0 (tanh(x) is within 1e-17 of 1 there).
_H = 64                   # centres per unit of x
_J = 1280                 # centres on each side of 0
_K = 8                    # coefficients per centre (degree 7)
_MAGIC = 6755399441055744.0      # 1.5 2^52: q + _MAGIC rounds q to an integer in its low bits
_MAGIC_BITS = int(np.array(_MAGIC).view(np.int64))
_Q_LIMIT = float(_H * (_J + 10))  # |q| beyond this is clamped (tanh is +-1 there)
_table = None
_table_rows = None


def _tanh_table() -> np.ndarray:
    """The coefficients ``b_jk`` as an array of shape (K, 2 J + 1), column ``j + J`` for
    centre ``j / H``, made with :mod:`decimal` (40 digits) on first use (~50 ms)."""
    global _table, _table_rows
    if _table is not None:
        return _table
    # d^k tanh / dx^k = P_k(T), T = tanh x: P_0 = T, P_(k+1) = P_k'(T) (1 - T^2)
    polys = [[0, 1]]
    for _ in range(1, _K):
        dp = [i * c for i, c in enumerate(polys[-1])][1:]
        q = [0] * (len(dp) + 2)
        for i, c in enumerate(dp):
            q[i] += c
            q[i + 2] -= c
        while q[-1] == 0:
            q.pop()
        polys.append(q)
    rows = [[0.0] * _K for _ in range(2 * _J + 1)]
    with localcontext() as ctx:
        ctx.prec = 40
        step = (Decimal(2) / _H).exp()          # e^(2 c) advances by this per centre
        e2c = Decimal(1)
        scale = [Decimal(math.factorial(k)) * Decimal(_H) ** k for k in range(_K)]
        for j in range(_J + 1):
            T = (e2c - 1) / (e2c + 1)
            for k, p in enumerate(polys):
                v = Decimal(0)
                for c in reversed(p):
                    v = v * T + c
                b = float(v / scale[k])
                rows[_J + j][k] = b
                rows[_J - j][k] = b if k % 2 else -b     # tanh is odd: b_(-j)k = (-1)^(k+1) b_jk
            e2c *= step
    rows[_J] = [0.0 if k % 2 == 0 else b for k, b in enumerate(rows[_J])]   # exactly odd at 0
    _table_rows = rows
    _table = np.ascontiguousarray(np.array(rows).T)
    return _table


def _estrin(b, u: float) -> float:
    """``sum_k b_k u^k`` (8 coefficients) in Estrin's order, as :class:`Tanh` does."""
    u2 = u * u
    e0 = (b[0] + b[1] * u) + (b[2] + b[3] * u) * u2
    e1 = (b[4] + b[5] * u) + (b[6] + b[7] * u) * u2
    return e0 + e1 * (u2 * u2)


def _tanh_py(x: float) -> float:
    """``tanh(x)`` of a float: the same bits as :class:`Tanh` gives for it."""
    q = x * _H
    if q != q:
        return q
    q = min(max(q, -_Q_LIMIT), _Q_LIMIT)
    j = round(q)                                 # half to even, as q + 1.5 2^52 rounds
    u = q - j                                    # exact
    if _table_rows is None:
        _tanh_table()
    return _estrin(_table_rows[min(max(j, -_J), _J) + _J], u)


class Tanh:
    """Elementwise tanh of a vector of length ``m`` in 16 numpy calls, each an exact
    elementwise operation or a gather:

    1. ``q = 64 s`` (exact), clamped to +-82560;
    2. ``j = round(q)`` and its column of the table from the bits of ``q + 1.5 2^52``;
    3. ``u = q - j`` (exact), in [-1/2, 1/2];
    4. the columns ``b_.j`` gathered and ``sum_k b_jk u^k`` in Estrin's order:
       ``((b0 + b1 u) + (b2 + b3 u) u^2) + ((b4 + b5 u) + (b6 + b7 u) u^2) u^4``.

    NaN stays NaN (``u`` is NaN); +-inf gives +-1."""

    def __init__(self, m: int):
        self._table = _tanh_table()
        self._c = _fixed.tanh if _use_c else None
        self._h = np.full(m, float(_H))
        self._hi = np.full(m, _Q_LIMIT)
        self._lo = np.full(m, -_Q_LIMIT)
        self._magic = np.full(m, _MAGIC)
        self._offset = np.full(m, _MAGIC_BITS - _J, dtype=np.int64)
        self._q = np.zeros(m)
        self._r = np.zeros(m)
        self._r_bits = self._r.view(np.int64)
        self._idx = np.zeros(m, dtype=np.int64)
        self._u = np.zeros(m)
        self._u2 = np.zeros(m)
        self._coef = np.zeros((_K, m))
        self._c_even, self._c_odd = self._coef[0::2], self._coef[1::2]
        self._t4 = np.zeros((_K // 2, m))
        self._e1 = np.zeros((_K // 2, m))
        self._e1_even, self._e1_odd = self._e1[0::2], self._e1[1::2]
        self._t2 = np.zeros((_K // 4, m))
        self._e2 = np.zeros((_K // 4, m))
        self._e2_0, self._e2_1 = self._e2[0], self._e2[1]
        self._t1 = np.zeros(m)

    def __call__(self, s: np.ndarray, out: np.ndarray) -> np.ndarray:
        """``out = tanh(s)`` (contiguous float64 arrays of length m)."""
        if self._c is not None:
            self._c(self._table, s, out)
            return out
        q, r, u, u2, t1 = self._q, self._r, self._u, self._u2, self._t1
        mul, add, sub = np.multiply, np.add, np.subtract
        mul(s, self._h, q)
        np.minimum(q, self._hi, out=q)
        np.maximum(q, self._lo, out=q)
        add(q, self._magic, r)                      # round(q) + 1.5 2^52, exactly
        sub(self._r_bits, self._offset, self._idx)
        sub(r, self._magic, r)                      # round(q)
        sub(q, r, u)                                # u, exact
        self._table.take(self._idx, 1, self._coef, "clip")
        mul(self._c_odd, u, self._t4)
        add(self._c_even, self._t4, self._e1)       # b0 + b1 u, b2 + b3 u, ...
        mul(u, u, u2)
        mul(self._e1_odd, u2, self._t2)
        add(self._e1_even, self._t2, self._e2)
        mul(u2, u2, u2)                             # u^4
        mul(self._e2_1, u2, t1)
        return add(self._e2_0, t1, out)


# ---------------------------------------------------------------------------------
# sin: fdlibm's kernels (k_sin.c, k_cos.c) after a three-part Cody-Waite reduction
# ---------------------------------------------------------------------------------
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_INV_PIO2 = float.fromhex("0x1.45f306dc9c883p-1")    # 2/pi
# pi/2 as three 33-bit parts with their tails (fdlibm e_rem_pio2.c): n * part is exact
_PIO2 = ((float.fromhex("0x1.921fb544p+0"), float.fromhex("0x1.0b4611a626331p-34")),
         (float.fromhex("0x1.0b4611a6p-34"), float.fromhex("0x1.3198a2e037073p-69")),
         (float.fromhex("0x1.3198a2ep-69"), float.fromhex("0x1.b839a252049c1p-104")))
_REDUCE_LIMIT = 823549.6      # 2^19 pi/2: beyond, the reduction is exact in rationals
_pio2_exact = None


def _sin_kernel(x: float, y: float) -> float:
    z = x * x
    v = z * x
    r = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


def _cos_kernel(x: float, y: float) -> float:
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


def _pio2_fraction() -> Fraction:
    """pi/2 to 1200 bits (Machin's formula in integers), for the reduction of huge x."""
    global _pio2_exact
    if _pio2_exact is None:
        one = 1 << 1230

        def arctan_inv(n: int) -> int:
            term = total_ = one // n
            k, n2, sign = 1, n * n, -1
            while term:
                term //= n2
                total_ += sign * (term // (2 * k + 1))
                k, sign = k + 1, -sign
            return total_

        _pio2_exact = Fraction(2 * (4 * arctan_inv(5) - arctan_inv(239)), one)
    return _pio2_exact


def _reduce(x: float) -> tuple[int, float, float]:
    """``x = n pi/2 + (y0 + y1)``, ``|y0| <~ pi/4``: fdlibm's e_rem_pio2.c, its second and
    third rounds where the first cancelled more than 16 and 49 bits; beyond
    :data:`_REDUCE_LIMIT`, exactly in rationals."""
    if abs(x) < _REDUCE_LIMIT:
        fn = float(round(x * _INV_PIO2))
        (p1, p1t), (p2, p2t), (p3, p3t) = _PIO2
        r = x - fn * p1
        w = fn * p1t
        y0 = r - w
        ex = math.frexp(x)[1]
        if ex - math.frexp(y0)[1] > 16:
            t = r
            w = fn * p2
            r = t - w
            w = fn * p2t - ((t - r) - w)
            y0 = r - w
            if ex - math.frexp(y0)[1] > 49:
                t = r
                w = fn * p3
                r = t - w
                w = fn * p3t - ((t - r) - w)
                y0 = r - w
        return int(fn), y0, (r - y0) - w
    pio2 = _pio2_fraction()
    xf = Fraction(x)
    n = round(xf / pio2)
    rest = xf - n * pio2
    y0 = float(rest)
    return n, y0, float(rest - Fraction(y0))


def _sin_py(x: float) -> float:
    """``sin(x)`` of a float (fdlibm's algorithm); ValueError for +-inf, as :func:`math.sin`."""
    if abs(x) < 0.7853981633974483:            # pi/4: no reduction
        if abs(x) < 7.450580596923828e-09:     # 2^-27: sin x = x in double
            return x
        z = x * x
        return x + (z * x) * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    if x != x:
        return x
    if math.isinf(x):
        raise ValueError("math domain error")
    n, y0, y1 = _reduce(x)
    n &= 3
    if n == 0:
        return _sin_kernel(y0, y1)
    if n == 1:
        return _cos_kernel(y0, y1)
    if n == 2:
        return -_sin_kernel(y0, y1)
    return -_cos_kernel(y0, y1)


# ---------------------------------------------------------------------------------
# log, exp (for the report's fits): series after an exact reduction by powers of 2
# ---------------------------------------------------------------------------------
_LN2_HI = float.fromhex("0x1.62e42feep-1")           # ln 2 in 32 bits: k * _LN2_HI is exact
_LN2_LO = float.fromhex("0x1.a39ef35793c76p-33")
_SQRT_HALF = 0.7071067811865476


def log(x: float) -> float:
    """Natural logarithm of a float: ``x = m 2^k`` (exact), ``m`` in [1/sqrt 2, sqrt 2),
    ``log m = 2 atanh(s)``, ``s = (m - 1)/(m + 1)`` (|s| < 0.172) by its series to s^25.
    ValueError for x <= 0, as :func:`math.log`."""
    if not x > 0.0:
        if x != x:
            return x
        raise ValueError("math domain error")
    if x == math.inf:
        return x
    m, k = math.frexp(x)                     # x = m 2^k, m in [0.5, 1)
    if m < _SQRT_HALF:
        m, k = m * 2.0, k - 1
    s = (m - 1.0) / (m + 1.0)
    z = s * s
    acc = 1.0 / 25.0
    for n in range(23, 0, -2):
        acc = acc * z + 1.0 / n
    return k * _LN2_HI + (k * _LN2_LO + 2.0 * s * acc)


def exp(x: float) -> float:
    """e^x of a float: ``x = k ln 2 + r`` (Cody-Waite, |r| <= ln 2 / 2), ``e^r`` by its
    Taylor series to r^17, times 2^k (exact)."""
    if x != x:
        return x
    if x > 709.782712893384:
        return math.inf
    if x < -745.1332191019412:
        return 0.0
    k = round(x / 0.6931471805599453)
    r = (x - k * _LN2_HI) - k * _LN2_LO
    acc = 1.0 / 17.0
    for n in range(16, 0, -1):
        acc = 1.0 + acc * r / n
    return math.ldexp(acc, k)


_LN10 = 2.302585092994046


def exp10(x: float) -> float:
    """10^x as :func:`exp` of x ln 10 (Python's ``10 ** x`` is libm's pow)."""
    return exp(x * _LN10)


def log10(x: float) -> float:
    """log_10 x as :func:`log` x / ln 10."""
    return log(x) / _LN10


def logspace(start: float, stop: float, num: int) -> np.ndarray:
    """``np.logspace(start, stop, num)``'s grid with :func:`exp10` (numpy's is its power
    ufunc, dispatched per SIMD level)."""
    return np.array([exp10(float(v)) for v in np.linspace(start, stop, num)])


def line_fit(x, y) -> tuple[float, float]:
    """The least-squares line ``y ~ a x + b`` (``np.polyfit(x, y, 1)``'s, which solves
    through LAPACK): ``a = sum (x - xm)(y - ym) / sum (x - xm)^2``, sums left to right."""
    x, y = [float(v) for v in x], [float(v) for v in y]
    if len(x) != len(y) or len(x) < 2:
        raise ValueError(f"line_fit: expected two sequences of one length >= 2, got {len(x)} and {len(y)}")
    xm, ym = total(x) / len(x), total(y) / len(y)
    xc, yc = [v - xm for v in x], [v - ym for v in y]
    a = dot(xc, yc) / dot(xc, xc)
    return a, ym - a * xm


# ---------------------------------------------------------------------------------
# expm: Higham's scaling and squaring with the [13/13] Pade approximant, in Python floats
# ---------------------------------------------------------------------------------
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152


def _matmul(a: list, b: list) -> list:
    cols = list(zip(*b))
    return [[dot(row, col) for col in cols] for row in a]


def _lincomb(terms, n: int) -> list:
    """sum_i c_i M_i (M None: the identity), left to right."""
    out = [[0.0] * n for _ in range(n)]
    for c, m in terms:
        for i in range(n):
            row = out[i]
            if m is None:
                row[i] = row[i] + c
            else:
                mi = m[i]
                for j in range(n):
                    row[j] = row[j] + c * mi[j]
    return out


def _solve(a: list, b: list) -> list:
    """X with A X = B: Gaussian elimination with partial pivoting (the first largest)."""
    n = len(a)
    m = [ra[:] + rb[:] for ra, rb in zip(a, b)]
    for k in range(n):
        p = max(range(k, n), key=lambda i: abs(m[i][k]))
        if m[p][k] == 0.0:
            raise ValueError("expm: singular Pade denominator")
        m[k], m[p] = m[p], m[k]
        pivot = m[k]
        for i in range(k + 1, n):
            f = m[i][k] / pivot[k]
            if f != 0.0:
                row = m[i]
                for j in range(k, len(row)):
                    row[j] = row[j] - f * pivot[j]
    x = [[0.0] * len(b[0]) for _ in range(n)]
    for i in range(n - 1, -1, -1):
        row = m[i]
        for j in range(len(b[0])):
            acc = row[n + j]
            for k in range(i + 1, n):
                acc = acc - row[k] * x[k][j]
            x[i][j] = acc / row[i]
    return x


def _norm1(m: list) -> float:
    return max((total(abs(row[j]) for row in m) for j in range(len(m))), default=0.0)


def _squarings(A: list) -> int:
    """The least s >= 0 with ``min(max(d6, d8), max(d8, d10)) <= theta_13 2^s``,
    ``d_k = ||A^k||_1^(1/k)`` (Al-Mohy and Higham 2009, as scipy's expm): the powers'
    norms, not ``||A||``, decide, so a companion matrix with large coefficients and
    small eigenvalues is not over-scaled.  Compared as ``||A^k|| <= t^k`` (no pow())."""
    A2 = _matmul(A, A)
    A4 = _matmul(A2, A2)
    A6 = _matmul(A4, A2)
    n6, n8, n10 = _norm1(A6), _norm1(_matmul(A4, A4)), _norm1(_matmul(A4, A6))
    s = 0
    while True:
        t = math.ldexp(_THETA13, s)
        t2 = t * t
        t6 = t2 * t2 * t2
        t8 = t6 * t2
        if n8 <= t8 and (n6 <= t6 or n10 <= t8 * t2):
            break
        s += 1
    return s + _ell([[math.ldexp(v, -s) for v in row] for row in A])


_C27 = float(Fraction(math.factorial(13) ** 2, math.factorial(26) * math.factorial(27)))


def _ell(A: list) -> int:
    """Al-Mohy and Higham's correction ``ell(A, 13)``: the further squarings that keep the
    Pade approximant's backward error below the unit roundoff where ``A`` is far from
    normal: the least k >= 0 with ``c_27 || |A|^27 ||_1 / ||A||_1 <= 2^-53 2^(26 k)``."""
    norm = _norm1(A)
    if norm == 0.0:
        return 0
    absA = [[abs(v) for v in row] for row in A]
    p, power, e = None, absA, 27            # |A|^27 by squaring
    while e:
        if e & 1:
            p = power if p is None else _matmul(p, power)
        e >>= 1
        if e:
            power = _matmul(power, power)
    alpha = _C27 * _norm1(p) / norm
    k = 0
    while alpha > math.ldexp(1.0, 26 * k - 53):
        k += 1
    return k


def expm(a) -> np.ndarray:
    """``e^A`` of a small square matrix: scaling and squaring with the [13/13] Pade
    approximant and the scaling of Al-Mohy and Higham (2009), as
    :func:`scipy.linalg.expm` does (without its lower-order approximants), in Python
    floats and a fixed order of operations."""
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"expm: expected a square matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("expm: the matrix has non-finite entries")
    n = a.shape[0]
    rows = a.tolist()
    s = _squarings(rows)
    A = [[math.ldexp(v, -s) for v in row] for row in rows]
    b = _PADE13
    A2 = _matmul(A, A)
    A4 = _matmul(A2, A2)
    A6 = _matmul(A4, A2)
    u = _matmul(A6, _lincomb(((b[13], A6), (b[11], A4), (b[9], A2)), n))
    u = _matmul(A, _lincomb(((1.0, u), (b[7], A6), (b[5], A4), (b[3], A2), (b[1], None)), n))
    v = _matmul(A6, _lincomb(((b[12], A6), (b[10], A4), (b[8], A2)), n))
    v = _lincomb(((1.0, v), (b[6], A6), (b[4], A4), (b[2], A2), (b[0], None)), n)
    e = _solve(_lincomb(((1.0, v), (-1.0, u)), n), _lincomb(((1.0, v), (1.0, u)), n))
    for _ in range(s):
        e = _matmul(e, e)
    return np.array(e, dtype=float).reshape(n, n)


sin = vdot = outer = axpy2 = None          # bound by set_backend
set_backend("c" if _fixed is not None else "numpy")
