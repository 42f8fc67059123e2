"""nnac_ros.core.numerics: accuracy against decimal arithmetic, the order of its sums,
its edge cases, and the C kernels giving the numpy code's bits."""
import math
import random
from decimal import Decimal, localcontext

import numpy as np
import pytest

from nnac_ros.core import numerics

BACKENDS = ["c", "numpy"] if numerics.backend() == "c" else ["numpy"]


@pytest.fixture(params=BACKENDS)
def backend(request):
    numerics.set_backend(request.param)
    yield request.param
    numerics.set_backend(BACKENDS[0])


def _ulps(a: float, b: float) -> float:
    return 0.0 if a == b else abs(a - b) / math.ulp(b)


def _tanh_decimal(x: float) -> float:
    if abs(x) > 40:
        return math.copysign(1.0, x)
    with localcontext() as ctx:
        ctx.prec = 45
        d = Decimal(x)
        if abs(x) < 1e-6:
            return float(d - d ** 3 / 3 + 2 * d ** 5 / 15)
        e = (2 * d).exp()
        return float((e - 1) / (e + 1))


def _points(seed: int) -> list:
    rng = random.Random(seed)
    return ([rng.uniform(-25.0, 25.0) for _ in range(6000)] + [rng.uniform(-0.02, 0.02) for _ in range(1000)]
            + [10 ** rng.uniform(-300, -3) * rng.choice((-1, 1)) for _ in range(500)]
            + [j / 64 + 1 / 128 for j in range(-1290, 1290, 7)]         # halfway between centres
            + [0.0, 20.0, -20.0, 20.0078125, 19.99, 1e300, -1e300, 5e-324])


def test_tanh_within_two_ulp_of_decimal(backend):
    xs = _points(1)
    vec = numerics.Tanh(len(xs))(np.array(xs), np.zeros(len(xs)))
    worst_scalar = max(_ulps(numerics.tanh(x), _tanh_decimal(x)) for x in xs)
    worst_vector = max(_ulps(v, _tanh_decimal(x)) for x, v in zip(xs, vec.tolist()))
    assert worst_scalar <= 2 and worst_vector <= 2, (worst_scalar, worst_vector)


def test_tanh_scalar_and_vector_give_the_same_bits_and_edge_values(backend):
    xs = _points(2) + [math.nan, math.inf, -math.inf]
    vec = numerics.Tanh(len(xs))(np.array(xs), np.zeros(len(xs))).tolist()
    for x, v in zip(xs, vec):
        s = numerics.tanh(x)
        assert (s == v and math.copysign(1, s) == math.copysign(1, v)) or (math.isnan(s) and math.isnan(v)), x
    assert math.isnan(numerics.tanh(math.nan))
    assert numerics.tanh(math.inf) == 1.0 and numerics.tanh(-math.inf) == -1.0
    assert numerics.tanh(25.0) == 1.0 and numerics.tanh(-1e300) == -1.0
    assert all(-1.0 <= v <= 1.0 for v in vec if v == v)


def test_sin_within_one_ulp_of_libm_and_exact_for_huge_arguments(backend):
    rng = random.Random(3)
    xs = ([rng.uniform(-10.0, 10.0) for _ in range(5000)] + [rng.uniform(-8e5, 8e5) for _ in range(2000)]
          + [10 ** rng.uniform(-20, -1) for _ in range(500)] + [math.pi, 2 * math.pi, 1e-9, 0.7853981633974483])
    assert max(_ulps(numerics.sin(x), math.sin(x)) for x in xs) <= 1
    # beyond 2^19 pi/2 the reduction is exact: sin(1e22) = -0.852200849767188801772705893...
    assert numerics.sin(1e22) == -0.8522008497671888
    assert numerics.sin(-1e22) == 0.8522008497671888
    assert -1.0 <= numerics.sin(1.7e308) <= 1.0
    assert math.isnan(numerics.sin(math.nan))
    with pytest.raises(ValueError):
        numerics.sin(math.inf)


def test_sums_add_left_to_right_from_the_first_term(backend):
    rng = np.random.default_rng(4)
    z, V = rng.standard_normal(8), rng.standard_normal((8, 20)) * 10 ** rng.uniform(-3, 3, (8, 20))
    s = numerics.VecMat(8, 20)(z, V, np.zeros(20))
    for j in range(20):
        acc = z[0] * V[0, j]
        for i in range(1, 8):
            acc = acc + z[i] * V[i, j]
        assert s[j] == acc
    a, b = rng.standard_normal(160), rng.standard_normal(160)
    acc = a[0] * b[0]
    for i in range(1, 160):
        acc = acc + a[i] * b[i]
    assert numerics.vdot(a, b) == acc
    assert numerics.vdot(a.reshape(8, 20), b.reshape(8, 20)) == acc       # any shape, C order
    out = np.zeros((8, 20))
    numerics.outer(z, V[0], out)
    assert np.array_equal(out, z[:, None] * V[0][None, :])
    t, ot, ox = rng.standard_normal(50), np.zeros(50), np.zeros(50)
    numerics.axpy2(0.3, -0.7, a[:50], t, ot, ox)
    assert np.array_equal(ot, 0.3 * a[:50] + t) and np.array_equal(ox, -0.7 * a[:50])


def test_c_kernels_give_the_numpy_code_bits():
    if numerics.backend() != "c":
        pytest.fail("nnac_ros.core._fixed is not built: pip install needs a C compiler (docs/install.md)")
    rng = np.random.default_rng(5)
    s = np.concatenate([rng.uniform(-25, 25, 4000), [np.nan, np.inf, -np.inf, 0.0, -0.0, 1e300]])
    z, V = rng.standard_normal(9), rng.standard_normal((9, 30))
    got = {}
    for b in ("c", "numpy"):
        numerics.set_backend(b)
        got[b] = (numerics.Tanh(s.size)(s, np.zeros(s.size)).tobytes(),
                  numerics.VecMat(9, 30)(z, V, np.zeros(30)).tobytes(), numerics.vdot(V, V),
                  [numerics.sin(float(x)) for x in rng.uniform(-1e6, 1e6, 300)])
        rng = np.random.default_rng(5)
        rng.uniform(-25, 25, 4000), rng.standard_normal(9), rng.standard_normal((9, 30))
    numerics.set_backend("c")
    assert got["c"] == got["numpy"]


def test_kernels_refuse_bad_buffers():
    if numerics.backend() != "c":
        pytest.fail("nnac_ros.core._fixed is not built")
    t = numerics.Tanh(4)
    with pytest.raises(ValueError):
        t(np.zeros(4), np.zeros(5))
    with pytest.raises(TypeError):
        t(np.zeros(4, dtype=np.float32), np.zeros(4))
    with pytest.raises(ValueError):
        numerics.vdot(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError):
        numerics.VecMat(2, 3)(np.zeros(2), np.zeros((3, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="expected 'c' or 'numpy'"):
        numerics.set_backend("fortran")


def test_expm_is_no_further_from_the_exact_value_than_scipy_and_refuses_bad_input():
    from scipy.linalg import expm

    from helpers import expm_decimal
    rng = np.random.default_rng(6)
    for n in range(1, 8):
        for _ in range(20):
            a = rng.standard_normal((n, n)) * 10 ** rng.uniform(-3, 1)
            exact = expm_decimal(a)
            scale = max(1.0, float(np.max(np.abs(exact))))
            err, err_scipy = (float(np.max(np.abs(m - exact))) / scale for m in (numerics.expm(a), expm(a)))
            assert err <= max(4 * err_scipy, 1e-14), (n, err, err_scipy)
    assert np.array_equal(numerics.expm(np.zeros((3, 3))), np.eye(3))
    with pytest.raises(ValueError, match="square"):
        numerics.expm(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        numerics.expm(np.array([[np.nan]]))


def _decimal(fn, x: float) -> float:
    with localcontext() as ctx:
        ctx.prec = 40
        return float(getattr(Decimal(x), fn)())


def test_log_and_exp_within_three_ulp_of_decimal_and_the_line_fit_is_polyfits():
    rng = random.Random(7)
    xs = [10 ** rng.uniform(-300, 300) for _ in range(3000)] + [rng.uniform(0.5, 2.0) for _ in range(3000)] + \
        [1.0, 2.0, 0.5, 5e-324, 1.7e308]
    assert max(_ulps(numerics.log(x), _decimal("ln", x)) for x in xs) <= 3
    ys = [rng.uniform(-700.0, 700.0) for _ in range(3000)] + [rng.uniform(-1.0, 1.0) for _ in range(3000)] + [0.0]
    assert max(_ulps(numerics.exp(y), _decimal("exp", y)) for y in ys) <= 3
    assert numerics.exp10(2.0) == pytest.approx(100.0, rel=1e-15)
    assert numerics.log10(1000.0) == pytest.approx(3.0, rel=1e-15)
    np.testing.assert_allclose(numerics.logspace(-4, 5, 50), np.logspace(-4, 5, 50), rtol=1e-14)
    with pytest.raises(ValueError):
        numerics.log(0.0)
    assert numerics.exp(-1000.0) == 0.0 and numerics.exp(1000.0) == math.inf
    x = np.linspace(1.0, 10.0, 40)
    y = 3 * x + 1 + np.sin(x)
    np.testing.assert_allclose(numerics.line_fit(x, y), np.polyfit(x, y, 1), rtol=1e-13)
    with pytest.raises(ValueError, match="line_fit"):
        numerics.line_fit([1.0], [2.0])
