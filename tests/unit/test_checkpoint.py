"""Controller checkpoints (nnac_ros.core.checkpoint): a controller restored from a
checkpoint continues bit for bit as the uninterrupted one, for every packaged
scenario's controller and the paths they do not cover; mismatched or broken files are
refused with one line naming the file; writes are atomic."""
import os
import signal
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

from helpers import wait_until
from nnac_ros.core import checkpoint as ckpt
from nnac_ros.core.controller import ControllerParams, RobustAdaptiveController
from nnac_ros.core.scenario import Scenario, list_scenarios
from nnac_ros.core.sim import build_controller, build_plant, build_reference, simulate

K1, K2 = 400, 1100          # checkpoint after K1 steps (before the earliest divergence, smc's ~580), then K2 more


def _params(scenario, overrides=()):
    return Scenario.load(scenario, list(overrides)).params()


def _run(params, K, restart_at=None, how="resume", path=None, make=build_controller):
    """The offline simulator's loop (nnac_ros.core.sim.simulate: y_k, r_k, u_k, plant
    step) for K steps.  With ``restart_at`` the controller is replaced before step
    ``restart_at`` by a fresh one, restored from a checkpoint file written then
    (``how = 'resume'``) or in its initial state (``'initial'``).  Returns the per-step
    rows (y and the 11 fields of the output) and the last controller."""
    pp, rp, cp = params["plant_node"], params["reference_node"], params["controller_node"]
    plant, ref, ctrl = build_plant(pp), build_reference(rp), make(cp)
    rows = []
    for k in range(K):
        if plant.diverged:
            break
        if k == restart_at:
            if how == "resume":
                ckpt.save_checkpoint(ctrl, path)
            ctrl = make(cp)
            if how == "resume":
                res = ckpt.load_checkpoint(ctrl, path)
                assert res.checkpoint.k == k and res.tunables_differ == []
        y = plant.plant.output(plant.x)
        out = ctrl.step(y, ref.output())
        rows.append((y, *out))
        plant.step(out[0])
        ref.step()
    return np.array(rows, dtype=float), ctrl


def _assert_bits_equal(a, b, what):
    assert a.shape == b.shape, f"{what}: {a.shape[0]} steps vs {b.shape[0]}"
    ia, ib = a.view(np.int64), b.view(np.int64)
    bad = np.flatnonzero((ia != ib).reshape(len(ia), -1).any(axis=1))
    assert bad.size == 0, f"{what}: first differs at step {bad[0]}: {a[bad[0]]} vs {b[bad[0]]}"


def _assert_states_equal(sa, sb):
    assert sa.keys() == sb.keys()
    for name in sa:
        x, y = np.asarray(sa[name]), np.asarray(sb[name])
        assert x.shape == y.shape and x.dtype == y.dtype, name
        if x.dtype == np.float64:
            x, y = x.view(np.int64), y.view(np.int64)
        assert np.array_equal(x, y), f"state {name!r} differs"


def _check_resume(params, tmp_path, make=build_controller, K=K1 + K2):
    full, c_full = _run(params, K, make=make)
    assert full.shape[0] > K1, "the run diverged before the checkpoint"
    resumed, c_res = _run(params, K, restart_at=K1, path=tmp_path / "c.npz", make=make)
    _assert_bits_equal(resumed, full, "resumed vs uninterrupted")
    _assert_states_equal(c_res.state(), c_full.state())
    return full


@pytest.mark.parametrize("scenario", list_scenarios())
def test_resumed_controller_continues_bit_for_bit(scenario, tmp_path):
    _check_resume(_params(scenario), tmp_path)


@pytest.mark.parametrize("overrides, fused", [
    ((), False),                                                      # general T^-1 bank, order 1
    (("controller_node.t_num=[0.1, 0.7, 1.0]",), None),               # T^-1 of order 2
    (("controller_node.gamma_v=0.3",), True),                         # fused, V rows corrected
    (("controller_node.u_max=3.0", "controller_node.u_min=-3.0"), True),  # saturation (frozen steps)
    (("controller_node.robust_fn=sgn", "controller_node.phi0=0.2"), True),
    (("controller_node.n1=6", "controller_node.hidden=7"), True),
])
def test_resumed_variants_continue_bit_for_bit(overrides, fused, tmp_path):
    params = _params("robust", overrides)

    def make(cp):
        return RobustAdaptiveController(ControllerParams.from_dict(cp), fused=fused is not False)

    c = make(params["controller_node"])
    if fused is not None:
        assert bool(c.fused) is fused
    full = _check_resume(params, tmp_path, make=make)
    if "u_max=3.0" in " ".join(overrides):
        assert full[:, 10].any() and full[K1:, 10].any(), "no saturated step to test"


def test_restart_from_initial_state_differs_from_resume(tmp_path):
    """The property above could fail: a controller restarted in its initial state does
    not continue as the uninterrupted one."""
    params = _params("robust")
    full, _ = _run(params, K1 + K2)
    restarted, _ = _run(params, K1 + K2, restart_at=K1, how="initial")
    _assert_bits_equal(restarted[:K1], full[:K1], "before the restart")
    n = min(len(restarted), len(full))
    differ = np.flatnonzero(restarted[K1:n, 1] != full[K1:n, 1])
    assert differ.size and differ[0] == 0, "a restart from the initial state gave the same u"
    # and the resumed one carries the learned weights and phi, not the initial ones
    ctrl = build_controller(params["controller_node"])
    fresh = ctrl.state()
    for _ in range(50):
        ctrl.step(0.0, (1.0, 0.0, 0.0))
    path = ckpt.save_checkpoint(ctrl, tmp_path / "c.npz")
    back = build_controller(params["controller_node"])
    ckpt.load_checkpoint(back, path)
    assert back.k == 50 and back.phi == ctrl.phi > fresh["phi"]
    assert not np.array_equal(back.theta, fresh["theta"])


def test_restored_controller_holds_the_restored_last_output_on_invalid_input(tmp_path):
    params = _params("robust")["controller_node"]
    a = build_controller(params)
    for k in range(30):
        a.step(0.01 * k, (1.0, 0.0, 0.0))
    b = build_controller(params)
    ckpt.load_checkpoint(b, ckpt.save_checkpoint(a, tmp_path / "c.npz"))
    ra, rb = a.step(float("nan"), (1.0, 0.0, 0.0)), b.step(float("nan"), (1.0, 0.0, 0.0))
    assert rb == ra and not rb.valid and rb.u == a.last.u != 0.0
    assert (b.n_invalid, b.n_saturated, b.k) == (a.n_invalid, a.n_saturated, a.k) == (1, 0, 30)


def _saved(tmp_path, scenario="robust", overrides=(), name="c.npz"):
    ctrl = build_controller(_params(scenario, overrides)["controller_node"])
    for _ in range(5):
        ctrl.step(0.0, (1.0, 0.0, 0.0))
    return ckpt.save_checkpoint(ctrl, tmp_path / name)


def _one_line_error(fn, *match):
    with pytest.raises(ValueError) as ei:
        fn()
    msg = str(ei.value)
    assert "\n" not in msg, msg
    for m in match:
        assert m in msg, msg
    return msg


@pytest.mark.parametrize("scenario, overrides, match", [
    ("robust", ("controller_node.n1=5",), ("n1 = 4 there, 5 here",)),
    ("adaptive", (), ("mode = 'robust' there, 'adaptive' here",)),
    ("robust", ("controller_node.hidden=10",), ("hidden = 20 there, 10 here",)),
    ("robust", ("controller_node.nad_den=[1.0, 20.0, 100.0]",), ("nad_den",)),
    ("robust", ("controller_node.seed=3",), ("seed = 0 there, 3 here",)),
    ("smc", (), ("written by a RobustAdaptiveController (mode robust)", "LevantController")),
])
def test_checkpoint_of_another_law_is_refused_naming_the_difference(scenario, overrides, match, tmp_path):
    path = _saved(tmp_path)
    other = build_controller(_params(scenario, overrides)["controller_node"])
    before = other.state()
    _one_line_error(lambda: ckpt.load_checkpoint(other, path), f"checkpoint {path}", *match)
    _assert_states_equal(other.state(), before)          # nothing changed


def test_fused_checkpoint_is_refused_by_the_general_path(tmp_path):
    path = _saved(tmp_path)
    general = RobustAdaptiveController(ControllerParams.from_dict(_params("robust")["controller_node"]), fused=False)
    _one_line_error(lambda: ckpt.load_checkpoint(general, path), f"checkpoint {path}", "fused True there, False here")


def test_differing_tunables_keep_checkpoint_or_match(tmp_path):
    params = _params("robust")["controller_node"]
    a = build_controller(params)
    a.retune(gamma_w=0.5)                  # retuned live before the checkpoint
    for k in range(40):
        a.step(0.02 * k, (1.0, 0.0, 0.0))
    path = ckpt.save_checkpoint(a, tmp_path / "c.npz")

    keep = build_controller(params)
    res = ckpt.load_checkpoint(keep, path)
    assert keep.p.gamma_w == 0.9 and res.tunables_differ == ["gamma_w: 0.9 -> 0.5"]

    took = build_controller(params)
    assert ckpt.load_checkpoint(took, path, tunables="checkpoint").tunables_differ == ["gamma_w: 0.9 -> 0.5"]
    assert took.p.gamma_w == 0.5
    for k in range(40):
        ra, rt, rk = (c.step(0.01 * k, (1.0, 0.0, 0.0)) for c in (a, took, keep))
        assert rt == ra, k
    assert rk.w_norm != ra.w_norm

    strict = build_controller(params)
    _one_line_error(lambda: ckpt.load_checkpoint(strict, path, tunables="match"),
                    f"checkpoint {path}", "gamma_w = 0.5 there, 0.9 here")
    _one_line_error(lambda: ckpt.load_checkpoint(strict, path, tunables="other"), "keep | checkpoint | match")


def test_header_records_law_shapes_and_step(tmp_path):
    cp = ckpt.read_checkpoint(_saved(tmp_path))
    assert (cp.controller, cp.mode, cp.k, cp.version) == ("RobustAdaptiveController", "robust", 5, ckpt.VERSION)
    assert cp.shapes == {"relative_degree": 2, "n1": 4, "n_in": 8, "hidden": 20, "order_N_L/D_L": 2,
                         "order_N_ad/D_ad": 2, "order_T^-1": 1, "fused": True}
    assert cp.params == ckpt._params_json(ControllerParams.from_dict(_params("robust")["controller_node"]))
    assert cp.law_hash == ckpt._law_hash(cp.params)
    other = ckpt.read_checkpoint(_saved(tmp_path, overrides=("controller_node.gamma_w=0.5",), name="d.npz"))
    assert other.law_hash == cp.law_hash                                   # a tunable: the same law
    assert ckpt.read_checkpoint(_saved(tmp_path, "adaptive", name="e.npz")).law_hash != cp.law_hash


def test_write_leaves_no_temporary_file_and_replaces_atomically(tmp_path, monkeypatch):
    path = _saved(tmp_path)
    assert sorted(os.listdir(tmp_path)) == ["c.npz"]
    first = path.read_bytes()
    ctrl = build_controller(_params("robust")["controller_node"])

    def torn(f, **arrays):                 # dies half-way through writing
        f.write(b"PK\x03\x04 partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(ckpt.np, "savez", torn)
    with pytest.raises(KeyboardInterrupt):
        ckpt.save_checkpoint(ctrl, path)
    assert sorted(os.listdir(tmp_path)) == ["c.npz"] and path.read_bytes() == first
    assert ckpt.read_checkpoint(path).k == 5


def test_unwritable_checkpoint_path_is_one_line(tmp_path, monkeypatch):
    ctrl = build_controller(_params("robust")["controller_node"])
    bad = tmp_path / "no-such-dir" / "c.npz"
    _one_line_error(lambda: ckpt.save_checkpoint(ctrl, bad), f"checkpoint {bad}: cannot write", "No such file")
    assert not bad.parent.exists()
    monkeypatch.chdir(tmp_path)
    rel = ckpt.save_checkpoint(ctrl, "c.npz")                  # a bare file name: the working directory
    assert rel.name == "c.npz" and ckpt.read_checkpoint(tmp_path / "c.npz").k == 0


def test_a_writer_killed_at_any_moment_leaves_a_whole_checkpoint(tmp_path):
    """A process writing checkpoints back to back is SIGKILLed: the file is whole."""
    path = tmp_path / "c.npz"
    code = textwrap.dedent(f"""
        from nnac_ros.core import checkpoint as ckpt
        from nnac_ros.core.controller import ControllerParams, make_controller
        c = make_controller(ControllerParams())
        while True:
            c.step(0.0, (1.0, 0.0, 0.0))
            ckpt.save_checkpoint(c, {str(path)!r})
    """)
    proc = subprocess.Popen([sys.executable, "-c", code])
    try:
        wait_until(lambda: path.exists() and ckpt.read_checkpoint(path).k >= 20, 60, "20 checkpoints written")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    cp = ckpt.read_checkpoint(path)
    assert cp.k >= 20
    ckpt.restore(RobustAdaptiveController(ControllerParams()), cp)
    with zipfile.ZipFile(path) as z:
        assert z.testzip() is None


def test_broken_files_are_refused_in_one_line(tmp_path):
    good = _saved(tmp_path)
    ctrl = build_controller(_params("robust")["controller_node"])
    cases = {"missing": ("no such file",), "text": ("not an nnac_ros controller checkpoint",),
             "torn": ("not an nnac_ros controller checkpoint",), "npy": ("not an nnac_ros",),
             "foreign": ("not an nnac_ros controller checkpoint",), "future": ("format version 99",),
             "dir": ("is a directory",)}
    data = good.read_bytes()
    (tmp_path / "text").write_text("hello\n")
    (tmp_path / "torn").write_bytes(data[: len(data) // 2])
    np.save(tmp_path / "npy", np.zeros(3))
    os.replace(tmp_path / "npy.npy", tmp_path / "npy")
    with open(tmp_path / "foreign", "wb") as f:
        np.savez(f, a=np.zeros(2))
    cp = ckpt.read_checkpoint(good)
    ckpt.write_checkpoint(ckpt.Checkpoint(**{**cp.__dict__, "version": 99}), tmp_path / "future")
    (tmp_path / "dir").mkdir()
    before = ctrl.state()
    for name, match in cases.items():
        bad = tmp_path / name
        _one_line_error(lambda bad=bad: ckpt.load_checkpoint(ctrl, bad), f"checkpoint {bad}:", *match)
    _assert_states_equal(ctrl.state(), before)


def test_load_state_checks_every_entry_before_changing_anything():
    ctrl = build_controller(_params("robust")["controller_node"])
    good = ctrl.state()
    before = ctrl.state()
    bad_shape = {**good, "zeta": np.zeros(7)}
    _one_line_error(lambda: ctrl.load_state(bad_shape), "'zeta'", "shape (7,)", "expected numbers of shape (8,)")
    missing = {k: v for k, v in good.items() if k != "phi"}
    _one_line_error(lambda: ctrl.load_state(missing), "no entry 'phi'")
    _one_line_error(lambda: ctrl.load_state({**good, "theta": np.full((9, 20), "x")}), "'theta'")
    _assert_states_equal(ctrl.state(), before)
    smc = build_controller(_params("smc")["controller_node"])
    _one_line_error(lambda: smc.load_state({**smc.state(), "z": np.zeros(3)}), "'z'")


def _signals(res):
    return np.column_stack([res.y, res.u, res.x, res.delta, *res.diag.values()])


def test_simulate_models_a_restart_from_a_checkpoint_or_the_initial_state():
    sc = Scenario.load("robust")
    full = simulate(sc, duration=3.0)
    resumed = simulate(sc, duration=3.0, restart_at=K1, resume_from=K1)
    _assert_bits_equal(_signals(resumed), _signals(full), "simulate resumed vs uninterrupted")
    assert resumed.counters == full.counters and resumed.metrics == full.metrics
    for kw in ({"restart_at": K1}, {"restart_at": K1, "resume_from": K1 - 100}):
        other = simulate(sc, duration=3.0, **kw)
        n = min(other.steps, full.steps)
        _assert_bits_equal(_signals(other)[:K1], _signals(full)[:K1], f"{kw} before the restart")
        assert other.u[K1] != full.u[K1], kw
        assert (other.u[K1:n] != full.u[K1:n]).sum() > (n - K1) // 2, kw


def test_simulate_restart_arguments_are_checked():
    sc = Scenario.load("robust")
    _one_line_error(lambda: simulate(sc, duration=0.1, restart_at=-1), "restart_at = -1", ">= 0")
    _one_line_error(lambda: simulate(sc, duration=0.1, restart_at=5, resume_from=6),
                    "resume_from = 6", "0 .. restart_at = 5")
    _one_line_error(lambda: simulate(sc, duration=0.1, resume_from=3), "resume_from = 3 needs restart_at")
