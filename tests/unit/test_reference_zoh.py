"""The reference pre-filter's zero-order hold without scipy: within 1e-12 of
``scipy.signal.cont2discrete(..., method="zoh")``, and scipy.signal stays off the
reference's start path."""
import subprocess
import sys

import numpy as np
import pytest

from nnac_ros.core.reference import Reference, ReferenceParams, zoh


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_zoh_matches_cont2discrete(n):
    from scipy import signal as sps
    rng = np.random.default_rng(100 + n)
    for i in range(40):
        A = rng.normal(size=(n, n)) * rng.uniform(0.1, 30.0)
        B = rng.normal(size=(n, 1))
        td = 10 ** rng.uniform(-4, -1)
        ad, bd, *_ = sps.cont2discrete((A, B, np.eye(n), np.zeros((n, 1))), td, method="zoh")
        a2, b2 = zoh(A, B, td)
        for ours, theirs in ((a2, ad), (b2, bd)):
            scale = max(1.0, float(np.max(np.abs(theirs))))
            assert np.max(np.abs(ours - theirs)) <= 1e-12 * scale, f"n = {n}, case {i}, td = {td}"


def test_zoh_closed_form_first_order():
    a, b, td = -2.0, 3.0, 0.01           # x' = a x + b u: Ad = e^(a td), Bd = b (e^(a td) - 1) / a
    ad, bd = zoh(np.array([[a]]), np.array([[b]]), td)
    assert ad[0, 0] == pytest.approx(np.exp(a * td), rel=1e-14)
    assert bd[0, 0] == pytest.approx(b * (np.exp(a * td) - 1.0) / a, rel=1e-13)


def test_reference_does_not_import_scipy_signal():
    code = ("import sys; from nnac_ros.core.reference import Reference, ReferenceParams; "
            "r = Reference(ReferenceParams()); r.step(); print('scipy.signal' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "False"


def test_section5_filter_samples_the_step_response():
    """2/(s^2 + 1.6 s + 2), unit step: z_k against the closed-form step response."""
    p = ReferenceParams()
    r = Reference(p)
    wn, zeta = np.sqrt(2.0), 1.6 / (2 * np.sqrt(2.0))
    wd = wn * np.sqrt(1 - zeta ** 2)
    for _ in range(500):
        r.step()
    t = r.k * p.td
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))
    assert r.z[0] == pytest.approx(y, abs=1e-12)
