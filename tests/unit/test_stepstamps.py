"""Where a lockstep step's time goes: the nodes' step stamps (NNAC_STEP_STAMPS) and the
segments of the loop's critical path that ``nnac bench`` prints from them."""
import numpy as np
import pytest

from nnac_ros.runtime import stepstamps


def _synthetic(n=400, seed=0):
    """Stamps of a loop whose segments are known: each critical segment i lasts 10 (i + 1)
    us plus noise; the controller's record comes 5 us after its u, the plant's /clock 2 us
    after its y and its record 3 us after that."""
    rng = np.random.default_rng(seed)
    crit = stepstamps.CRITICAL_PATH
    t = 1_000_000_000
    plant = {p: np.zeros(n + 1, np.int64) for p in stepstamps.PLANT_POINTS}
    ctrl = {p: np.zeros(n + 1, np.int64) for p in stepstamps.CONTROLLER_POINTS}
    nodes = {"plant": plant, "controller": ctrl}
    node, point, off = crit[0][1]
    nodes[node][point][0] = t
    for k in range(n):
        for i, (_, _, (node, point, off)) in enumerate(crit):
            t += int(1000 * (10 * (i + 1) + rng.uniform(0, 1)))
            if k + off <= n:
                nodes[node][point][k + off] = t
        ctrl["record_out"][k] = ctrl["u_out"][k] + 5000
        if k < n:
            plant["clock_out"][k + 1] = plant["y_out"][k + 1] + 2000
            plant["record_out"][k] = plant["clock_out"][k + 1] + 3000
    return nodes


def test_critical_segments_add_up_to_the_period():
    seg = stepstamps.segments(_synthetic(), skip=10)
    crit = [s for s in seg["segments"] if s["critical"]]
    assert [s["segment"] for s in crit] == [c[0] for c in stepstamps.CRITICAL_PATH]
    for i, s in enumerate(crit):
        assert 10 * (i + 1) <= s["median_us"] <= 10 * (i + 1) + 1, s
    assert sum(s["mean_us"] for s in crit) == pytest.approx(seg["period_mean_us"], abs=1e-6)
    side = [s for s in seg["segments"] if not s["critical"]]
    assert [s["median_us"] for s in side] == [pytest.approx(5.0), pytest.approx(2.0), pytest.approx(3.0)]


def test_steps_not_stamped_are_left_out():
    st = _synthetic()
    st["controller"]["law_done"][200:] = 0          # a run that ended early on the controller's side
    seg = stepstamps.segments(st, skip=10)
    law = next(s for s in seg["segments"] if s["segment"].startswith("controller: the law"))
    assert law["steps"] == 190 and seg["steps"] == 380


def test_stamps_only_when_asked(tmp_path):
    assert stepstamps.from_env("plant_node", stepstamps.PLANT_POINTS, 100, environ={}) is None
    env = {stepstamps.STAMPS_VAR: str(tmp_path / "st")}
    assert stepstamps.from_env("plant_node", stepstamps.PLANT_POINTS, None, environ=env) is None   # no run length
    st = stepstamps.from_env("plant_node", stepstamps.PLANT_POINTS, 3, environ=env)
    st.mark(1, "y_out")
    st.mark(99, "y_out")                             # beyond the run: not stamped, no error
    st.save()
    a = np.load(tmp_path / "st" / "plant_node.npy")
    y_out = stepstamps.PLANT_POINTS.index("y_out")
    assert a.shape == (4, len(stepstamps.PLANT_POINTS)) and a[0].sum() == 0
    assert a[1, y_out] > 0 and a[1].sum() == a[1, y_out]
