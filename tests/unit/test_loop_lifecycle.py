"""The managed controller's decisions without DDS (nnac_ros.loop.controller): an
inactive stepper takes no step and sends nothing, an activation answers from the next y
without catching up the inactive span, the law keeps its state or starts again as
``activate_from`` says, lockstep refuses a deactivation, and the lifecycle records; the
ros2_control interfaces: the joint by name, the step from the stamp, the rate check, the command."""
import pytest

from nnac_ros import interface
from nnac_ros.core.checkpoint import save_checkpoint
from nnac_ros.core.scenario import Scenario
from nnac_ros.core.sim import build_controller
from nnac_ros.interface import UsageError
from nnac_ros.loop import controller as lc

REF = (1.0, 0.0, 0.0)


def _params():
    return dict(Scenario.load("robust").params()["controller_node"])


def _realtime():
    sent, records = [], []
    law = build_controller(_params())
    s = lc.Realtime(law, 3, None, lambda: None, lambda text: None, lambda text: None, now=lambda: 0.0)
    for j in range(2000):
        for i, r in enumerate(REF):
            s.refs.put(i, j, r)
    s.start(sent.append, records.append)
    return s, sent, records


def _feed(s, ks, y=0.1):
    for k in ks:
        s.on_y(k, y)
        s.after_take()


def test_an_inactive_stepper_takes_no_step_and_resumes_without_catching_up():
    s, sent, records = _realtime()
    _feed(s, range(0, 10))
    assert s.steps == 10 and len(sent) == 10
    s.deactivate()
    _feed(s, range(10, 110))
    assert s.steps == 10 and len(sent) == 10 and len(records) == 10      # nothing while inactive
    s.activate()
    _feed(s, range(110, 115))
    assert s.steps == 15 and len(sent) == 15
    assert [r[0] for r in records[10:]] == [110.0, 111.0, 112.0, 113.0, 114.0]    # no catch-up of 10..109
    assert s.n_caught_up == 0


def test_an_activation_keeps_the_law_or_starts_it_again_as_activate_from_says(tmp_path):
    p = _params()
    a = lc.Activation("realtime", lambda: build_controller(p))
    assert a.law_for("initial", "") == (None, "activated: the law goes on from its state")   # the first: as configured
    assert a.record(lc.ACTIVATED, 0, "initial") == [1.0, 0.0, -1.0]
    assert a.law_for("deactivated", "")[0] is None
    law, text = a.law_for("initial", "")
    assert law is not None and "initial state" in text and a.record(lc.ACTIVATED, 7, "initial") == [1.0, 7.0, 1.0]
    with pytest.raises(UsageError, match="activate_from = checkpoint needs resume_from"):
        a.law_for("checkpoint", "")
    ck = tmp_path / "law.npz"
    trained = build_controller(p)
    for _ in range(50):
        trained.step(0.3, REF)
    save_checkpoint(trained, str(ck))
    law, text = a.law_for("checkpoint", str(ck))
    assert "resumed the law from" in text and law.last.w_norm == trained.last.w_norm
    assert a.record(lc.DEACTIVATED, 9, "checkpoint") == [0.0, 9.0, -1.0]
    assert len(interface.LIFECYCLE_FIELDS) == len(a.record(lc.ACTIVATED, 0, "initial"))


def test_the_law_after_a_re_activation_from_its_initial_state_is_a_fresh_one():
    s, sent, _ = _realtime()
    _feed(s, range(0, 50), y=0.5)
    fresh = build_controller(_params())
    s.deactivate()
    s.activate(build_controller(_params()))
    _feed(s, [60], y=0.5)
    assert sent[-1] == fresh.step(0.5, REF).u


def test_lockstep_refuses_a_deactivation_in_one_line():
    why = lc.Activation("lockstep", lambda: None).deactivate_refusal()
    assert "lockstep" in why and "timing:=realtime" in why and "\n" not in why
    assert lc.Activation("realtime", lambda: None).deactivate_refusal() is None


def test_a_stepper_activated_before_its_start_answers_only_once_started():
    law = build_controller(_params())
    s = lc.lockstep(law, 3, None, lambda: None, lambda text: None)
    s.deactivate()
    s.activate()
    assert not s.answering
    sent = []
    s.start(sent.append, lambda v: None)
    assert s.answering
    s.on_y(0.1)
    for i, r in enumerate(REF):
        s.refq[i].append(r)
    s.drain()
    assert len(sent) == 1


# -- the ros2_control interfaces ---------------------------------------------------------
def _steps(td=0.002):
    return lc.StampedSteps("joint2", "position", td, window=10)


def test_the_joint_is_found_by_name_and_its_step_is_the_stamp():
    s = _steps()
    assert s.take(["joint2", "joint1"], [0.5, 9.0], 100.0) == [(0, 0.5)]
    assert s.take(["joint1", "joint3", "joint2"], [9.0, 9.0, 0.6], 100.002) == [(1, 0.6)]
    assert s.take(["joint1"], [9.0], 100.004) == [] and s.n_without_joint == 1
    # a stamp two periods on: the skipped step is given with the y held, then this one
    assert s.take(["joint2"], [0.8], 100.006) == [(2, 0.6), (3, 0.8)]


def test_a_stamp_that_does_not_move_forward_is_a_bad_input():
    s = _steps()
    s.take(["joint2"], [0.5], 10.0)
    s.take(["joint2"], [0.6], 10.002)
    assert s.take(["joint2"], [0.7], 10.001) == [] and s.take(["joint2"], [0.7], 10.002) == []
    assert s.n_backwards == 2
    assert s.take(["joint2"], [0.7], 10.004) == [(2, 0.7)]


def test_a_rate_that_is_not_one_over_td_is_refused_in_one_line():
    s = _steps()
    with pytest.raises(UsageError) as err:
        for i in range(20):
            s.take(["joint2"], [0.0], 5.0 + i * 0.01)       # 100 Hz against td = 2 ms
    assert "every 10.000 ms" in str(err.value) and "td = 2 ms" in str(err.value) and "\n" not in str(err.value)
    ok = _steps()
    for i in range(20):
        ok.take(["joint2"], [0.0], 5.0 + i * 0.002 + (0.0001 if i % 2 else 0.0))   # jitter within the tolerance
    assert ok.k_last == 19


def test_the_command_holds_u_at_its_index_and_fill_elsewhere():
    values = lc.command_values(3, 1, -0.5)
    assert values(2.0) == [-0.5, 2.0, -0.5] and values(3.0) == [-0.5, 3.0, -0.5]
    assert lc.command_fields(3) == ("u0", "u1", "u2")


@pytest.mark.parametrize("over, words", [
    ({"y_interface": "joint_state", "joint": "j", "timing": "lockstep"}, ("realtime only", "timing:=realtime")),
    ({"u_interface": "float64_multi_array", "timing": "lockstep"}, ("realtime only",)),
    ({"y_interface": "joint_state", "timing": "realtime"}, ("needs joint",)),
    ({"u_interface": "float64_multi_array", "u_size": 3, "u_index": 3, "timing": "realtime"},
     ("u_index = 3", "u_size = 3", "0 .. 2")),
])
def test_interface_combinations_that_cannot_run_are_refused_in_one_line(over, words):
    p = {**_params(), **over}
    why = lc.interface_refusal(p)
    assert why and "\n" not in why and all(w in why for w in words), why
    assert lc.interface_refusal(_params()) is None


def test_the_lifecycle_client_refuses_a_label_in_one_line(capsys):
    from nnac_ros.ros.lifecycle import main
    assert main(["controller_node", "jump"]) == 2
    err = capsys.readouterr().err.strip()
    assert "'jump'" in err and "configure | activate | deactivate | cleanup | shutdown | get" in err
    assert "\n" not in err
    assert main(["controller_node"]) == 2 and "usage" in capsys.readouterr().err
