"""``nnac launch --timing`` (where a run's wall time goes) and the result line of a run
without a bag."""

import pytest

from nnac_ros import interface as I
from nnac_ros.cli.launch import _result_without_bag, timing_lines
from nnac_ros.ros.launch import Child, LaunchResult, run_timing


def _child(name, events, summary=None):
    return Child(name, None, [], summary=summary or {}, events=events)


def test_run_timing_phases_from_events():
    t0 = 1000.0
    kids = [
        _child(I.REFERENCE_NODE, {"spawn": t0, "first_log": t0 + 0.5, "ready": t0 + 0.6, "eof": t0 + 3.2}),
        _child(I.CONTROLLER_NODE, {"spawn": t0 + 0.01, "first_log": t0 + 0.9, "rclpy_up": t0 + 0.8,
                                   "waiting": t0 + 1.0, "ready": t0 + 1.2, "eof": t0 + 3.3}),
        _child(I.PLANT_NODE, {"spawn": t0 + 0.02, "first_log": t0 + 0.7, "step0": t0 + 1.52,
                              "saw_ready": {I.REFERENCE_NODE: t0 + 0.7, I.CONTROLLER_NODE: t0 + 1.3},
                              "eof": t0 + 3.0}, summary={"wall": 1.25}),
        _child(I.RECORDER_NODE, {"spawn": t0 + 0.03, "ready": t0 + 0.9, "eof": t0 + 4.5}),
    ]
    t = run_timing(kids, t0, t0 + 4.6)
    c = t["nodes"][I.CONTROLLER_NODE]
    assert c == {"spawn": 0.01, "first_log": 0.89, "rclpy_up": 0.79, "waiting": 0.99, "ready": 1.19, "exit": 3.29}
    p = t["nodes"][I.PLANT_NODE]
    assert p["barrier_s"] == pytest.approx(0.22)           # the controller, seen last, to step 0
    assert p["step0"] == pytest.approx(1.5) and p["stepping_s"] == 1.25
    assert t["to_step0_s"] == pytest.approx(1.52)
    assert t["stop_s"] == pytest.approx(0.3)                # the plant's end to the controller's exit
    assert t["recorder_final_s"] == pytest.approx(1.5)
    assert t["total_s"] == pytest.approx(4.6)
    lines = timing_lines(t)
    assert len(lines) == 5 and lines[-1].startswith("timing run: to step 0 1.52 s")
    assert "rclpy up 0.79 s" in lines[1] and "barrier 0.22 s" in lines[2]


def test_run_timing_leaves_out_what_never_happened():
    t = run_timing([_child(I.PLANT_NODE, {"spawn": 5.0, "eof": 6.0})], 5.0, 6.5)
    assert t["nodes"][I.PLANT_NODE] == {"spawn": 0.0, "exit": 1.0}
    assert "to_step0_s" not in t and "stop_s" not in t and "recorder_final_s" not in t
    assert timing_lines(t)[-1] == "timing run: total 1.50 s (wall)"


def _res(code, reason="ok", summaries=None):
    s = {"steps": 1000, "t": 2.0, "wall": 0.6}
    return LaunchResult(code, reason, s, None, None, 3.0, summaries=summaries or {I.PLANT_NODE: s})


def test_result_without_bag_says_what_it_cannot_compute():
    line = _result_without_bag(_res(I.EXIT_OK))
    assert line.startswith("result: ran to t = 2.000 s without diverging")
    assert "no bag" in line and "RMS(e)" in line


def test_result_without_bag_diverged_and_stopped():
    assert _result_without_bag(_res(I.EXIT_DIVERGED, "plant_node diverged at t = 1.2 s")).startswith(
        "result: diverged (plant_node diverged at t = 1.2 s)")
    assert "ended early at t = 2.000 s" in _result_without_bag(_res(I.EXIT_NO_INPUT, "no fresh u"))


def test_result_without_bag_uses_a_summary_that_carries_the_metrics():
    m = {"rms_e_last5": 0.0081, "max_abs_e_last5": 0.02, "tv_u": 8.7, "max_abs_u": 3.2, "last5_scope": "last 5 s"}
    line = _result_without_bag(_res(I.EXIT_OK, summaries={I.PLANT_NODE: m}))
    assert line == "result: tracked; RMS(e) last 5 s 0.0081, max |e| last 5 s 0.02, TV(u) 8.7, max |u| 3.2"
    stopped = _result_without_bag(_res(I.EXIT_NO_INPUT, "no fresh u", summaries={I.PLANT_NODE: m}))
    assert stopped.startswith("result: the run ended early") and "RMS(e) last 5 s 0.0081" in stopped


def test_headline_of_a_bag_without_metrics_says_n_a(monkeypatch):
    """A recorder that missed samples can leave analyze without RMS(e): the headline says
    n/a instead of failing on None."""
    import nnac_ros.analysis.runs as A
    from nnac_ros.cli.launch import headline
    monkeypatch.setattr(A, "analyze", lambda bag: {"rms_e_last5": None, "max_abs_e_last5": None, "tv_u": 1.5,
                                                   "max_abs_u": None, "diverged": False})
    res = _res(I.EXIT_OK)
    res.bag = "/nonexistent/bag"
    lines = headline(res, True)
    tracked = next(ln for ln in lines if ln.startswith("result: tracked"))
    assert "RMS(e)" in tracked and "n/a" in tracked and "TV(u) 1.5" in tracked
