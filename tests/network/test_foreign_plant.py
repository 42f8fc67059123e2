"""The controller against a plant that is not nnac's: ``nnac_ros/bench/plain_rclpy_plant.py``,
plain rclpy (no nnac import), the paper's plant on ``/robot/y`` and ``/robot/u`` at a
2 ms wall-clock timer, holding the latest u, publishing y from its first tick with no
start-up handshake.  It is started first; the recorder, the reference and the controller
(remapped with ``--ros-args -r /y:=/robot/y -r /u:=/robot/u``, realtime) join while it
runs (:func:`nnac_ros.bench.foreign.run_foreign`).  The run tracks, the plant got a new u in
nearly every period, and the bag is analysed and replayed (the controller and the
reference: the plant is not nnac's)."""
import pytest

from nnac_ros.analysis.replay import replay
from nnac_ros.analysis.runs import load_run, run_metrics
from nnac_ros.bench.foreign import PLANT, run_foreign

DURATION = 16.0

pytestmark = pytest.mark.slow


def test_the_plant_example_imports_nothing_of_nnac():
    text = PLANT.read_text()
    assert "nnac" not in "".join(ln for ln in text.splitlines() if ln.startswith(("import", "from")))


def _foreign_figures(f) -> dict:
    return {"returncode": f["returncode"], "fresh_pct": f["fresh_pct"], "log": f["logs"]["controller"][-3000:]}


@pytest.fixture(scope="module")
def foreign(tmp_path_factory, run_figures):
    """One run against the plain rclpy plant, for its correctness test and its perf test."""
    return run_figures.keep("foreign", run_foreign(tmp_path_factory.mktemp("foreign"), DURATION), _foreign_figures)


def test_controller_and_reference_against_a_plain_rclpy_plant(foreign):
    f = foreign
    assert f["returncode"] == 0, f"the plant diverged or failed: {f}"
    # the controller names the plant's node, once the graph has its name (never "_NODE_NAME_UNKNOWN_")
    log = f["logs"]["controller"]
    assert "paired with robot on /robot/y" in log and "UNKNOWN" not in log, log[-3000:]
    assert f["steps"] == int(round(DURATION / 0.002))
    assert not f["diverged"] and f["max_abs_y"] < 2.0
    assert f["fresh_pct"] > 0.0, f["logs"]["controller"][-3000:]     # how often: the perf test below
    run = load_run(f["bag"])
    m = run_metrics(run)
    assert m["diverged"] is False and m["rms_e_last5"] < 0.05, m
    # the steps before the controller answered have no record of it: max is over those that have one
    for name in ("w_norm", "v_norm", "phi"):
        assert m[f"{name}_max"] is not None and m[f"{name}_max"] >= abs(m[f"{name}_final"]), (name, m)
    res = replay(f["bag"])
    assert res.identical, res.message()
    assert "not nnac's" in res.message()
    assert res.compared["/u"] > 0.5 * f["steps"]      # (the controller joins 2-5 s in)
    assert res.compared["/yd"] > 0.5 * f["steps"]


@pytest.mark.perf
def test_the_plain_rclpy_plant_gets_a_new_u_in_nearly_every_period(request, run_figures):
    """The same run held to this machine's figure: a new u in more than 75 % of the periods
    once the controller answered (``nnac bench foreign`` compares it with nnac's own plant;
    a plant that misses the controller's answers gets far less)."""
    f = run_figures.of("foreign", request, "foreign", _foreign_figures)
    assert f["returncode"] == 0, f
    assert f["fresh_pct"] > 75.0, (f["fresh_pct"], f["log"])
