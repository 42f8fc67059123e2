import numpy as np
import pytest

from nnac_ros.core.metrics import compute_metrics

TD = 0.002


def test_metrics_on_known_signals():
    n = 10000
    t = np.arange(n) * TD
    yd = np.ones(n)
    y = np.where(t < 1.0, 0.0, 1.0)          # error 1 for the first second, then 0
    y[(t >= 1.0) & (t < 1.5)] = 1.1          # 10 % overshoot for half a second
    u = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    m = compute_metrics(t, y, yd, u, TD)
    assert m["iae"] == pytest.approx(1.0 + 0.5 * 0.1, rel=1e-9)
    assert m["ise"] == pytest.approx(1.0 + 0.5 * 0.01, rel=1e-9)
    assert m["rms_e_last5"] == 0.0 and m["max_abs_e_last5"] == 0.0
    assert m["overshoot_pct"] == pytest.approx(10.0)
    assert m["settling_time_2pct"] == pytest.approx(1.5)
    assert m["tv_u"] == pytest.approx(2.0 * (n - 1))
    assert m["tv_u_after5"] == pytest.approx(2.0 * np.sum(t[1:] >= 5.0))
    assert m["int_u2"] == pytest.approx(n * TD)
    assert m["max_abs_u"] == 1.0 and not m["diverged"]


def test_metrics_of_a_diverged_run():
    t = np.arange(100) * TD
    m = compute_metrics(t, np.zeros(100), np.ones(100), np.zeros(100), TD, diverged_at=0.2, duration=20.0)
    assert m["diverged"] and m["diverged_at"] == 0.2 and m["duration"] == 20.0
    assert m["settling_time_2pct"] is None


@pytest.mark.parametrize("duration,lead", [(20.0, 100), (6.0, 22), (3.0, 1)])
def test_running_metrics_equal_the_runs(duration, lead):
    """The plant's running headline metrics (no bag) equal compute_metrics over the whole
    run, with the reference ``lead`` samples ahead; a yd that never came gives None."""
    from nnac_ros.core import Scenario, simulate
    from nnac_ros.core.metrics import RunningMetrics
    r = simulate(Scenario.load("robust"), duration=duration)
    rm = RunningMetrics(r.td)
    for j in range(lead):
        rm.reference(j, r.ref[j, 0])
    for k in range(r.steps):
        if k + lead < r.steps:
            rm.reference(k + lead, r.ref[k + lead, 0])
        rm.output(k, r.y[k])
        rm.applied(k, r.u[k])
    got, m = rm.result(), r.metrics
    for key in ("rms_e_last5", "max_abs_e_last5", "last5_window", "max_abs_u"):
        assert got[key] == m[key], key
    assert got["tv_u"] == pytest.approx(m["tv_u"], rel=1e-12)
    assert len(rm.yd) <= rm.size + lead           # constant memory
    rm.yd.pop(r.steps - 3)
    assert rm.result()["rms_e_last5"] is None
