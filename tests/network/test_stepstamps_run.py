"""The nodes' step stamps (NNAC_STEP_STAMPS) of a real lockstep run through the launcher:
every step of both nodes stamped at every point, and the critical segments add up to the
period (the stamps themselves, on synthetic data: tests/unit/test_stepstamps.py)."""
import numpy as np
import pytest

from nnac_ros.runtime import stepstamps


@pytest.mark.slow
def test_a_lockstep_run_stamps_every_step_of_both_nodes(tmp_path, monkeypatch):
    from nnac_ros.core import Scenario
    from nnac_ros.ros.launch import Launcher
    monkeypatch.setenv(stepstamps.STAMPS_VAR, str(tmp_path / "st"))
    res = Launcher(Scenario.load("robust"), "lockstep", 1.0, bag=str(tmp_path / "bag"), record=False).run()
    assert res.code == 0, res.reason
    st = stepstamps.load(tmp_path / "st")
    for node, points in st.items():
        for p, a in points.items():
            assert (a[:500] > 0).all(), (node, p)            # 500 steps: every one stamped at every point
    seg = stepstamps.segments(st, skip=50)
    crit = [s for s in seg["segments"] if s["critical"]]
    assert seg["steps"] == 400 and all(s["steps"] == 400 for s in crit)
    assert sum(s["mean_us"] for s in crit) == pytest.approx(seg["period_mean_us"], rel=1e-9)
    assert all(np.isfinite(s["median_us"]) for s in seg["segments"])
