"""The control law: regressors, adaptation, tracking, determinism, Levant, validation."""
import math
import subprocess
import sys

import numpy as np
import pytest

from nnac_ros.core import ControllerParams, Scenario, simulate
from nnac_ros.core.controller import LevantController, RobustAdaptiveController
from nnac_ros.core.nn import mlp_forward, regressors


def _net(seed=0, N=8, m=20, scale=0.5):
    rng = np.random.default_rng(seed)
    return rng.standard_normal(m) * scale, rng.standard_normal((N, m)) * scale, rng.standard_normal(N)


def test_Psi_is_gradient_wrt_V_and_psi_plus_linear_term_wrt_w():
    w, V, z = _net()
    s, sigma, u = mlp_forward(w, V, z)
    psi, Psi = regressors(w, z, s, sigma)
    h = 1e-6
    gV = np.zeros_like(V)
    for i in range(V.shape[0]):
        for j in range(V.shape[1]):
            Vp, Vm = V.copy(), V.copy()
            Vp[i, j] += h
            Vm[i, j] -= h
            gV[i, j] = (mlp_forward(w, Vp, z)[2] - mlp_forward(w, Vm, z)[2]) / (2 * h)
    np.testing.assert_allclose(Psi, gV, rtol=1e-6, atol=1e-9)
    gw = np.array([(mlp_forward(w + h * e, V, z)[2] - mlp_forward(w - h * e, V, z)[2]) / (2 * h)
                   for e in np.eye(w.size)])
    np.testing.assert_allclose(psi + (1 - sigma ** 2) * s, gw, rtol=1e-6, atol=1e-9)


def test_taylor_split_of_lemma2():
    """Delta - u_ad = w~^T psi + tr(V~^T Psi) + delta, with delta second order in (w~, V~)."""
    w, V, z = _net(3)
    rng = np.random.default_rng(4)
    dW, dV = rng.standard_normal(w.shape), rng.standard_normal(V.shape)
    rem = []
    for eps in (1e-2, 5e-3):
        ws, Vs = w + eps * dW, V + eps * dV
        s, sigma, u = mlp_forward(w, V, z)
        psi, Psi = regressors(w, z, s, sigma)
        lin = (ws - w) @ psi + np.sum((Vs - V) * Psi)
        # delta of Lemma 2 contains w~^T sigma' V*^T zeta, first order in w~: take it out
        d1 = (ws - w) @ ((1 - sigma ** 2) * (z @ Vs))
        rem.append(abs(mlp_forward(ws, Vs, z)[2] - u - lin - d1))
    assert rem[0] / rem[1] > 3.5   # second order: halving eps divides by ~4


def _ctrl(fused=True, **kw):
    base = dict(Scenario.load("robust").params()["controller_node"])
    base.update(kw)
    return RobustAdaptiveController(ControllerParams.from_dict(base), fused=fused)


def _learn(gamma_w, gamma_v, n=4000, seed=5):
    """Run (47) with e~ = Delta - u_ad and T^-1 = 1 against a fixed ideal network
    (w*, V*) near the initial one; return output and weight errors before and after."""
    c = _ctrl(mode="adaptive", t_num=[1.0], gamma_w=gamma_w, gamma_v=gamma_v, weight_scale=0.3, seed=seed)
    N, m = c.V.shape
    rng = np.random.default_rng(seed + 1)
    w_star = c.w + (0.3 * rng.standard_normal(m) if gamma_w else 0.0)
    V_star = c.V + (0.3 * rng.standard_normal((N, m)) if gamma_v else 0.0)
    Z = rng.uniform(-1, 1, (n, N))
    Z[:, 0] = 1.0

    def errs():
        out = np.mean([(mlp_forward(w_star, V_star, z)[2] - mlp_forward(c.w, c.V, z)[2]) ** 2 for z in Z[:200]])
        return out, np.linalg.norm(c.w - w_star) ** 2 + np.linalg.norm(c.V - V_star) ** 2

    before = errs()
    for z in Z:
        c.adapt(z, mlp_forward(w_star, V_star, z)[2] - mlp_forward(c.w, c.V, z)[2])
    return before, errs()


def test_adaptation_learns_a_fixed_ideal_network():
    """Both layers adapting: the approximation error of the network shrinks."""
    (e0, _), (e1, _) = _learn(25.0, 25.0)
    assert e1 < 0.2 * e0, (e0, e1)


def test_adaptation_of_hidden_layer_shrinks_weight_error():
    """With w = w*, Delta - u_ad = tr(V~^T Psi) + O(V~^2): V follows the gradient, ||V - V*|| shrinks."""
    (e0, we0), (e1, we1) = _learn(0.0, 25.0)
    assert e1 < 0.1 * e0 and we1 < 0.9 * we0, (e0, e1, we0, we1)


def test_adaptation_of_output_layer_shrinks_output_error():
    """With V = V*, Delta - u_ad = w~^T sigma and psi has the sign of sigma elementwise,
    so the output error shrinks.  ||w - w*|| itself need not: with small V the 20 tanh
    features of 8 inputs are nearly linear, span at most 8 directions, and w is not
    identifiable (measured: it grows from 2.5 to 8.2 while the output error drops 12x)."""
    (e0, _), (e1, _) = _learn(25.0, 0.0, n=8000)
    assert e1 < 0.2 * e0, (e0, e1)


def test_adaptation_frozen_when_saturated():
    c = _ctrl(mode="robust", u_min=-1e-3, u_max=1e-3, phi0=0.5)
    th0, phi0 = c.theta.copy(), c.phi
    for _ in range(50):
        out = c.step(0.0, (1.0, 0.0, 2.0))
        assert out.saturated and abs(out.u) <= 1e-3
    np.testing.assert_array_equal(c.theta, th0)
    assert c.phi == phi0 and c.n_saturated == 50


def test_fast_path_equals_generic_path():
    """The fused order-1 T^-1 path is the same arithmetic as the general filter bank."""
    res = simulate(Scenario.load("robust"), duration=3.0)
    a = _ctrl()
    b = _ctrl(fused=False)
    assert a.fused and not b.fused
    for k in range(res.steps):
        ra = a.step(float(res.y[k]), tuple(map(float, res.ref[k])))
        rb = b.step(float(res.y[k]), tuple(map(float, res.ref[k])))
        assert ra.u == pytest.approx(rb.u, rel=1e-9, abs=1e-12), k
    np.testing.assert_allclose(a.theta, b.theta, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("scenario", ["robust", "robust-unmodelled"])
@pytest.mark.parametrize("seed", [*range(3), *(pytest.param(s, marks=pytest.mark.slow) for s in range(3, 10))])
def test_robust_mode_tracks_unit_step(scenario, seed):
    """Ten initial weight draws; seeds 3-9 (7 s of 20 s runs) only in the full suite."""
    res = simulate(Scenario.load(scenario, [f"controller_node.seed={seed}"]))
    m = res.metrics
    assert not m["diverged"]
    assert m["rms_e_last5"] <= 0.02, m


def test_runs_are_bit_identical():
    a = simulate(Scenario.load("robust"), duration=4.0)
    b = simulate(Scenario.load("robust"), duration=4.0)
    for name in ("y", "u", "delta", "x", "ref"):
        x, y = getattr(a, name), getattr(b, name)
        bad = np.flatnonzero((x != y).reshape(len(x), -1).any(axis=1))
        assert bad.size == 0, f"{name} differs first at step {bad[:1]}"


def test_linear_mode_diverges_and_is_reported_as_a_result():
    res = simulate(Scenario.load("linear"))
    assert res.metrics["diverged"] and 0.0 < res.diverged_at < 20.0
    assert res.steps == round(res.diverged_at / res.td)
    assert np.all(np.isfinite(res.u))


def test_invalid_input_holds_last_output_and_freezes_everything():
    c = _ctrl()
    for k in range(20):
        good = c.step(0.01 * k, (0.1, 0.0, 0.0))
    th = c.theta.copy()
    for bad in (math.nan, math.inf, -math.inf, 1e9):
        out = c.step(bad, (0.1, 0.0, 0.0))
        assert not out.valid and out.u == good.u
        out = c.step(0.0, (bad, 0.0, 0.0))
        assert not out.valid and out.u == good.u
    np.testing.assert_array_equal(c.theta, th)
    assert c.n_invalid == 8
    assert c.step(0.2, (0.1, 0.0, 0.0)).valid


def test_levant_controller_bounded_and_defined_at_origin():
    p = ControllerParams(mode="smc")
    c = LevantController(p)
    assert c.step(0.0, (0.0, 0.0, 0.0)).u == 0.0
    rng = np.random.default_rng(0)
    for y in rng.standard_normal(500):
        assert abs(c.step(float(y), (0.0, 0.0, 0.0)).u) <= p.smc_alpha + 1e-12


def test_levant_differentiator_estimates_derivative():
    """The robust exact differentiator converges on s = sin t (|s''| <= 1 <= L)."""
    c = LevantController(ControllerParams(mode="smc", smc_l=40.0))
    td = 0.002
    errs = []
    for k in range(5000):
        t = k * td
        sdot = c.z1
        c.step(math.sin(t), (0.0, 0.0, 0.0))
        if t > 3:
            errs.append(abs(sdot - math.cos(t)))
    # discrete-time accuracy of the differentiator is O(L Td) (Levant 2003): 40 * 0.002 = 0.08
    assert max(errs) < 0.25 and float(np.median(errs)) < 0.05, (max(errs), np.median(errs))


@pytest.mark.parametrize("param,value,msg", [
    ("gamma_w", -1.0, "gamma_w"), ("mode", "pid", "mode"), ("hidden", 0, "hidden"),
    ("epsilon", 0.0, "epsilon"), ("u_min", 200.0, "u_min"), ("n1", 2, "n1"),
])
def test_bad_parameters_name_the_parameter_and_range(param, value, msg):
    with pytest.raises(ValueError, match=msg) as ei:
        ControllerParams.from_dict({param: value})
    assert "allowed" in str(ei.value) or "must be" in str(ei.value)


def test_scenario_overrides_and_errors():
    sc = Scenario.load("robust", ["controller_node.gamma_w=0.5", "all.duration=2"])
    p = sc.params()
    assert p["controller_node"]["gamma_w"] == 0.5 and p["plant_node"]["duration"] == 2.0
    with pytest.raises(ValueError, match="unknown parameter"):
        Scenario.load("robust", ["controller_node.gama_w=0.5"])
    with pytest.raises(ValueError, match="packaged"):
        Scenario.load("no-such-scenario")


def test_core_imports_no_rclpy():
    code = ("import sys, nnac_ros.core, nnac_ros.core.sim, nnac_ros.core.metrics, nnac_ros.cli.main;"
            "from nnac_ros.core import Scenario, simulate; simulate(Scenario.load('robust'), 0.1);"
            "bad = [m for m in sys.modules if m.startswith('rclpy')]; assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_diagnostic_names_follow_the_output_record():
    from nnac_ros import interface
    from nnac_ros.core.controller import DIAG_FIELDS, ControlOutput
    out = ControlOutput(*range(9))
    assert tuple(interface.CONTROLLER_DIAG) == tuple(DIAG_FIELDS)
    assert [getattr(out, n) for n in DIAG_FIELDS] == list(out[1:9])


@pytest.mark.parametrize("fused", [True, False])
def test_controller_regressors_are_those_of_lemma2(fused):
    """The controller's buffered regressor code computes (35) bit for bit as the plain
    formulas of nnac_ros.core.nn do (the same roundings: only the calls differ)."""
    c = _ctrl(fused=fused)
    rng = np.random.default_rng(9)
    z = np.concatenate([[1.0], rng.uniform(-1, 1, c.n_in - 1)])
    w0, V0 = c.w.copy(), c.V.copy()
    s, sigma, _ = mlp_forward(w0, V0, z)
    c.adapt(z, 0.0, frozen=True)
    psi, Psi = regressors(w0, z, s, sigma)
    assert np.array_equal(c.R[0], psi) and np.array_equal(c.R[1:], Psi)


def test_controller_step_network_output_is_that_of_lemma1():
    """Along a closed-loop run, each step's u_ad and ||w|| are exactly mlp_forward's
    w^T tanh(V^T zeta) and the root of the squares added left to right (within 1e-15 of
    numpy's norm), at the weights the step started from."""
    res = simulate(Scenario.load("robust"), duration=1.0)
    c = _ctrl()
    nd = c.p.n1 - c.r - 1                 # the u_ad taps of zeta (26)
    for k in range(res.steps):
        w0, V0, tail = c.w.copy(), c.V.copy(), c.zeta[-nd:]
        out = c.step(float(res.y[k]), tuple(map(float, res.ref[k])))
        zeta = np.array(c.zeta[:-nd] + tail)   # this step's zeta, before u_ad_k is shifted in
        assert zeta[0] == 1.0 and zeta[1] == res.y[k]
        assert out.u_ad == mlp_forward(w0, V0, zeta)[2] == res.diag["u_ad"][k]
        sq = w0[0] * w0[0]
        for v in w0[1:]:
            sq = sq + v * v
        assert out.w_norm == math.sqrt(sq) == pytest.approx(float(np.linalg.norm(w0)), rel=1e-15)
