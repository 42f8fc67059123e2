"""LTI blocks against scipy, RK4 order, reference derivatives."""
import math

import numpy as np
import pytest
from scipy import signal

from helpers import expm_decimal
from nnac_ros.core.lti import DiscreteLTI, ScalarFilter
from nnac_ros.core.plant import PaperPlant, Plant, PlantSim, rk4_step
from nnac_ros.core.reference import Reference, ReferenceParams

TD = 0.002
PAPER_TFS = [
    ([18.0, 16.0, 12.0], [1.0, 7.0, 0.0]),          # N_L/D_L, biproper, integrator
    ([50.0, 300.0, 300.0], [1.0, 30.0, 200.0]),     # N_ad/D_ad, biproper
    ([1.0], [0.5, 1.0]),                             # T^-1, strictly proper
    ([2.0], [1.0, 1.6, 2.0]),                        # reference pre-filter
]


@pytest.mark.parametrize("num,den", PAPER_TFS)
def test_discrete_lti_matches_scipy_dlsim(num, den):
    rng = np.random.default_rng(1)
    u = rng.standard_normal(500)
    lti = DiscreteLTI.from_tf(num, den, TD)
    sysd = signal.cont2discrete(signal.tf2ss(num, den), TD, method="zoh")
    _, yref, _ = signal.dlsim(sysd[:4] + (TD,), u)
    np.testing.assert_allclose(lti.simulate(u), yref[:, 0], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("order", [1, 2, 3, 4, 6])
def test_realisation_matches_scipy(order):
    """DiscreteLTI's own tf2ss gives the bits of scipy.signal.tf2ss, and its zoh
    (numerics.expm, not scipy's BLAS-bound expm) is no further from the exact one (50-digit
    decimal) than 4x scipy's cont2discrete or 1e-14 of the largest entry (scipy 1.18 is within
    4e-16 of it on an order-6 companion matrix where ours is within 4e-15): the paper's transfer
    functions, random ones of every numerator degree, a leading numerator coefficient below
    1e-14, a denominator not monic."""
    import warnings

    from nnac_ros.core.lti import _as_poly, tf2ss
    rng = np.random.default_rng(order)
    cases = [tf for tf in PAPER_TFS if len(tf[1]) - 1 == order]
    for _ in range(30):
        den = np.poly(-rng.uniform(0.1, 40.0, order)) * rng.uniform(0.2, 5.0)
        num = rng.normal(size=rng.integers(1, order + 2)) * 10 ** rng.uniform(-2, 2)
        cases.append((num, den))
    cases.append(([1e-15, 2.0, 3.0][-order - 1:] if order >= 2 else [1e-15, 2.0], [2.0] + [1.0] * order))
    for num, den in cases:
        td = 10 ** rng.uniform(-4, -1)
        lti = DiscreteLTI.from_tf(num, den, td)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", signal.BadCoefficients)
            cont = signal.tf2ss(num, den)
            a, b, c, d, _ = signal.cont2discrete(cont, td, method="zoh")
        for ours, theirs in zip(tf2ss(_as_poly(num, "num"), _as_poly(den, "den")), cont):
            assert np.array_equal(ours, theirs), (num, den)
        assert np.array_equal(lti.C, c[0]) and lti.D == d[0, 0]
        # the discretisation: no further from the exact zoh (50 digits) than scipy's
        n = order
        em = np.zeros((n + 1, n + 1))
        em[:n, :n], em[:n, n] = cont[0], cont[1][:, 0]
        exact = expm_decimal(em * td)[:n]
        for ours, theirs, ex in ((lti.A, a, exact[:, :n]), (lti.B, b[:, 0], exact[:, n])):
            err, err_scipy = np.max(np.abs(ours - ex)), np.max(np.abs(theirs - ex))
            bound = max(4 * err_scipy, 1e-14 * max(1.0, float(np.max(np.abs(ex)))))
            assert err <= bound, (num, den, td, err, err_scipy)


def test_building_a_controller_does_not_import_scipy_signal():
    """scipy.signal (0.5-0.7 s to import) stays off the controller node's start path: its
    law and its design check."""
    import subprocess
    import sys
    code = ("import sys; from nnac_ros.core.sim import build_controller; from nnac_ros.core import Scenario; "
            "from nnac_ros.core.design import check_design; p = Scenario.load('robust').params()['controller_node']; "
            "c = build_controller(p); c.step(0.1, (0.0, 0.0, 0.0)); check_design(p); "
            "print('scipy.signal' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("den", [[0.5, 1.0], [1.0, 1.6, 2.0], [1.0, 0.4, 4.0], [1.0, 6.0, 11.0, 6.0], [2.0, 3.0]])
def test_design_step_response_equals_scipy_step(den):
    """The design check's step response of 1/den (T^-1 of (44)) is scipy.signal.step's:
    the same time grid, the same samples to 1e-12."""
    from nnac_ros.core.design import step_response
    t, y = step_response(den, 4000)
    t2, y2 = signal.step(signal.lti([1.0], den), N=4000)
    np.testing.assert_allclose(t, t2, rtol=1e-12)
    np.testing.assert_allclose(y, y2, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("num,den", PAPER_TFS)
def test_zoh_step_response_is_exact_at_samples(num, den):
    """For a step input, ZOH is exact: samples equal the continuous response (lsim)."""
    n = 1000
    t = np.arange(n) * TD
    _, ycont, _ = signal.lsim((num, den), np.ones(n), t)
    lti = DiscreteLTI.from_tf(num, den, TD)
    np.testing.assert_allclose(lti.simulate(np.ones(n)), ycont, rtol=1e-6, atol=1e-8)


def test_filter_acts_elementwise_on_arrays():
    lti = DiscreteLTI.from_tf([1.0], [0.5, 1.0], TD)
    rng = np.random.default_rng(2)
    u = rng.standard_normal((300, 8, 20))
    out = lti.simulate(u)
    for i, j in [(0, 0), (3, 7), (7, 19)]:
        np.testing.assert_allclose(out[:, i, j], lti.simulate(u[:, i, j]), rtol=0, atol=1e-15)


@pytest.mark.parametrize("num,den", PAPER_TFS + [([3.0, 1.0, 2.0, 5.0], [1.0, 4.0, 6.0, 4.0])])
def test_scalar_filter_equals_discrete_lti(num, den):
    lti = DiscreteLTI.from_tf(num, den, TD)
    f = ScalarFilter(lti)
    u = np.sin(np.arange(400) * 0.05)
    ours = [f.step(float(v)) for v in u]
    np.testing.assert_allclose(ours, lti.simulate(u), rtol=1e-12, atol=1e-13)


def test_lti_rejects_improper_and_bad_input():
    with pytest.raises(ValueError, match="improper"):
        DiscreteLTI.from_tf([1.0, 0.0, 0.0], [1.0, 1.0], TD)
    with pytest.raises(ValueError, match="td"):
        DiscreteLTI.from_tf([1.0], [1.0, 1.0], 0.0)
    with pytest.raises(ValueError, match="finite"):
        DiscreteLTI.from_tf([math.nan], [1.0, 1.0], TD)


@pytest.mark.parametrize("unmodelled", [False, True])
def test_rk4_fourth_order_convergence(unmodelled):
    """Halving the RK4 step divides the global error by about 16."""
    plant = PaperPlant(unmodelled)
    x0 = (0.2, -0.1, 0.05)[: plant.n_states]
    u = lambda t: 0.8 * math.sin(3.0 * t)  # noqa: E731 (held per sample)

    def run(substeps):
        sim = PlantSim(plant, td=0.02, substeps=substeps, x0=x0)
        for k in range(50):
            sim.step(u(k * 0.02))
        return np.array(sim.x)

    ref = run(256)
    errs = [np.abs(run(n) - ref).max() for n in (1, 2, 4)]
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(12.0 < r < 20.0 for r in ratios), (errs, ratios)


@pytest.mark.parametrize("unmodelled", [False, True])
def test_unrolled_rk4_equals_generic(unmodelled):
    p = PaperPlant(unmodelled)
    x = (0.3, -0.2, 0.1)[: p.n_states]
    assert p.integrate(x, 0.7, 5e-4, 4) == Plant.integrate(p, x, 0.7, 5e-4, 4)
    assert rk4_step(p.dynamics, x, 0.7, 5e-4) == Plant.integrate(p, x, 0.7, 5e-4, 1)


def test_modelling_error_is_c_u_minus_y_r():
    p = PaperPlant(True)
    x, u = (0.3, 0.4, -0.2), 0.5
    # y'' for y = x1 + x3, by finite differences of y' = x2 + x3' along the flow
    h = 1e-6
    yd1 = lambda x: x[1] + (x[0] - 0.8 * x[2])  # noqa: E731
    dx = p.dynamics(x, u)
    x2 = tuple(a + h * b for a, b in zip(x, dx))
    assert p.y_r(x, u) == pytest.approx((yd1(x2) - yd1(x)) / h, rel=1e-5)
    assert p.modelling_error(x, u, 2.0) == pytest.approx(2.0 * u - p.y_r(x, u))


def test_plant_divergence_guard():
    sim = PlantSim(PaperPlant(False), bound=10.0, x0=(0.0, 0.0))
    for _ in range(2000):
        if sim.diverged:
            break
        sim.step(3.0)
    assert sim.diverged
    with pytest.raises(ValueError, match="finite"):
        sim.step(math.nan)


def test_reference_derivatives_exact_from_filter_state():
    ref = Reference(ReferenceParams())
    n = 8000
    out = np.empty((n, 3))
    for k in range(n):
        out[k] = ref.output()
        ref.step()
    t = np.arange(n) * TD
    _, y, _ = signal.lsim(([2.0], [1.0, 1.6, 2.0]), np.ones(n), t)
    _, yd, _ = signal.lsim(([2.0, 0.0], [1.0, 1.6, 2.0]), np.ones(n), t)
    np.testing.assert_allclose(out[:, 0], y, atol=1e-8)
    np.testing.assert_allclose(out[1:, 1], yd[1:], atol=1e-8)
    # yd'' = 2 r - 2 yd - 1.6 yd'
    np.testing.assert_allclose(out[:, 2], 2.0 - 2.0 * out[:, 0] - 1.6 * out[:, 1], atol=1e-12)
    assert out[-1, 0] == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("sig", ["sine", "square"])
def test_reference_signals(sig):
    ref = Reference(ReferenceParams(signal=sig, frequency=0.5, amplitude=2.0))
    cmds = [ref.command(k * TD) for k in range(2000)]
    assert max(cmds) == pytest.approx(2.0, abs=1e-3) and min(cmds) == pytest.approx(-2.0, abs=1e-3)


def test_reference_rejects_bad_params():
    with pytest.raises(ValueError, match="relative degree"):
        Reference(ReferenceParams(relative_degree=3))
    with pytest.raises(ValueError, match="signal"):
        Reference(ReferenceParams(signal="ramp"))
    with pytest.raises(ValueError, match="Hurwitz"):
        Reference(ReferenceParams(filter_den=(1.0, -1.0, 2.0)))
