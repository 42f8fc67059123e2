"""Every bad input to an ``nnac`` command: exit status 2, exactly one line on stderr that
names the offending thing, never a traceback.  Plus what a new user meets first:
``design --json`` of a failing design, bags that are not MCAP, ``play --rate 0``, the
hint for a truncated bag.  No ROS network: ``play`` and ``record`` fail before any
context exists."""
import importlib
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import run_cli

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = str(ROOT / "bags" / "samples" / "robust-lockstep-4s")


@pytest.fixture(scope="module")
def d(tmp_path_factory):
    """A directory of bad inputs."""
    p = tmp_path_factory.mktemp("bad")
    (p / "text.txt").write_text("hello\n")
    (p / "rand.bin").write_bytes(bytes(range(256)) * 8)
    (p / "empty.mcap").write_bytes(b"")
    (p / "dir.yaml").mkdir()
    (p / "emptydir").mkdir()
    (p / "full").mkdir()
    (p / "full" / "x").write_text("x")
    (p / "bad.yaml").write_text("a: [1\n")
    (p / "bin.yaml").write_bytes(b"\x00\xff\xfe\xfa")
    (p / "list.yaml").write_text("- 1\n- 2\n")
    (p / "unk_wild.yaml").write_text("/**:\n  ros__parameters:\n    foo_typo: 1\n")
    (p / "unk_own.yaml").write_text("controller_node:\n  ros__parameters:\n    gama_w: 1\n")
    (p / "unk_node.yaml").write_text("foo_node:\n  ros__parameters: {}\n")
    (p / "badval.yaml").write_text("controller_node:\n  ros__parameters:\n    nl_num: abc\n")
    (p / "nosec.yaml").write_text("controller_node: [1]\n")
    (p / "listmeta").mkdir()
    (p / "listmeta" / "metadata.yaml").write_text("- 1\n")
    return p


# (arguments, a word the error line must contain); {d} is the directory of bad inputs, {s} a sample bag
CASES = [
    ([], "cmd"),
    (["nosuch"], "nosuch"),
    (["bag"], "bag_cmd"),
    (["bag", "nope"], "nope"),
    (["scenarios", "extra"], "extra"),
    (["sim", "--duration", "abc"], "--duration"),
    (["sim", "--duration", "0"], "--duration"),
    (["sim", "--duration", "nan"], "--duration"),
    (["sim", "--duration", "-3"], "--duration"),
    (["sim", "--duration", "0.1", "stray"], "stray"),
    (["sim", "--scenario", "nope"], "nope"),
    (["sim", "--scenario", "{d}/bad.yaml"], "bad.yaml"),
    (["sim", "--scenario", "{d}/bin.yaml"], "bin.yaml"),
    (["sim", "--scenario", "{d}/dir.yaml"], "dir.yaml"),
    (["sim", "--scenario", "{d}/text.txt"], "text.txt"),
    (["sim", "--scenario", "{d}/list.yaml"], "list.yaml"),
    (["sim", "--scenario", "{d}/unk_wild.yaml"], "foo_typo"),
    (["sim", "--scenario", "{d}/unk_own.yaml"], "gama_w"),
    (["sim", "--scenario", "{d}/unk_node.yaml"], "foo_node"),
    (["sim", "--scenario", "{d}/badval.yaml"], "nl_num"),
    (["sim", "--scenario", "{d}/nosec.yaml"], "controller_node"),
    (["sim", "--set", "foo"], "foo"),
    (["sim", "--set", "controller_node.gamma_w=abc"], "gamma_w"),
    (["sim", "--set", "controller_node.nope=1"], "nope"),
    (["sim", "--set", "nonode.gamma_w=1"], "nonode"),
    (["sim", "--set", "controller_node.nl_num=[1,"], "nl_num"),
    (["sim", "--set", "controller_node.u_min=200"], "u_min"),
    (["sim", "--set", "controller_node.gamma_w=.nan"], "gamma_w"),
    (["sim", "--set", "controller_node.nad_den=[0, 0]"], "nad_den"),
    (["sim", "--set", "controller_node.nl_num=[]"], "nl_num"),
    (["sim", "--set", "plant_node.coefficients=[1]"], "coefficients"),
    (["sim", "--set", "reference_node.filter_den=[1, 1]"], "filter_den"),
    (["sim", "--set", "all.relative_degree=9"], "relative_degree"),
    (["sim", "--bag", "{d}/text.txt"], "--bag"),
    (["sim", "--bag", "{d}/full"], "--bag"),
    (["design", "--scenario", "robust", "--params", "x.yaml"], "--params"),
    (["design", "--params", "{d}/bad.yaml"], "bad.yaml"),
    (["design", "--params", "{d}/unk_own.yaml", "--json"], "gama_w"),
    (["design", "--set", "controller_node.t_num=[0]"], "t_num"),
    (["montecarlo", "--seeds", "0"], "--seeds"),
    (["montecarlo", "--seeds", "two"], "--seeds"),
    (["montecarlo", "--perturb", "1"], "--perturb"),
    (["montecarlo", "--perturb", "-0.1"], "--perturb"),
    (["montecarlo", "--jobs", "0"], "--jobs"),
    (["montecarlo", "--duration", "-1"], "--duration"),
    (["montecarlo", "--plot", "{d}/emptydir"], "--plot"),
    (["montecarlo", "--plot", "{d}/out.txt"], "--plot"),
    (["montecarlo", "--plot", "{d}/nodir/out.png"], "--plot"),
    (["montecarlo", "--seeds", "2", "--scenario", "nope"], "nope"),
    (["montecarlo", "--seeds", "2", "--set", "controller_node.typo=1"], "typo"),
    (["sweep", "--amplitudes", "1", "--jobs", "0"], "--jobs"),
    (["sweep", "--amplitudes", "1", "--plot", "{d}/emptydir"], "--plot"),
    (["sweep", "--amplitudes", "1", "--perturb", "2"], "--perturb"),
    (["sweep", "--amplitudes", "1", "--duration", "0"], "--duration"),
    (["sweep", "--amplitudes", "1", "--seeds", "0"], "--seeds"),
    (["sweep", "--amplitudes", "1", "--seeds", "1.5"], "--seeds"),
    (["sweep", "--amplitudes", "1", "--stale", "1"], "--stale"),
    (["sweep", "--amplitudes", "1", "--plot", "{d}/out.txt"], "--plot"),
    (["sweep", "--amplitudes", "2e6"], "1e+06"),            # the schema's range of reference_node.amplitude
    (["montecarlo", "--stale", "nan"], "--stale"),
    (["montecarlo", "--duration", "inf"], "--duration"),
    (["reproduce", "--out", "{d}/text.txt"], "--out"),
    (["reproduce", "--seeds", "0"], "--seeds"),
    (["reproduce", "--jobs", "-2"], "--jobs"),
    (["soak", "--duration", "0"], "--duration"),
    (["soak", "--baseline", "-1"], "--baseline"),
    (["soak", "--duration", "10", "--baseline", "20"], "--baseline"),
    (["soak", "--scenario", "nope"], "nope"),
    (["soak", "--bag", "{d}/text.txt"], "--bag"),
    (["analyze", "{d}/text.txt"], "text.txt"),
    (["analyze", "{d}/rand.bin"], "rand.bin"),
    (["analyze", "{d}/empty.mcap"], "empty.mcap"),
    (["analyze", "{d}/nosuch"], "nosuch"),
    (["analyze", "{d}/emptydir"], "emptydir"),
    (["analyze", "{d}/listmeta"], "metadata.yaml"),
    (["analyze", "{s}", "--plots", "{d}/text.txt"], "--plots"),
    (["analyze"], "bag"),
    (["compare"], "BAG"),
    (["compare", "{s}", "{d}/rand.bin"], "rand.bin"),
    (["compare", "{s}", "{s}", "--plots", "{d}/text.txt"], "--plots"),
    (["bag", "verify", "{d}/text.txt"], "text.txt"),
    (["bag", "verify", "{d}/rand.bin"], "rand.bin"),
    (["bag", "verify", "{d}/nosuch"], "nosuch"),
    (["bag", "verify", "{d}/emptydir"], "emptydir"),
    (["bag", "verify", "{d}/listmeta"], "metadata.yaml"),
    (["bag", "info", "{d}/text.txt"], "text.txt"),
    (["bag", "info", "{d}/rand.bin"], "rand.bin"),
    (["bag", "info", "{d}/empty.mcap"], "empty.mcap"),
    (["bag", "info", "{d}/emptydir"], "emptydir"),
    (["bag", "recover", "{d}/rand.bin"], "rand.bin"),
    (["bag", "recover", "{d}/nosuch"], "nosuch"),
    (["bag", "recover", "{s}", "{d}/text.txt"], "text.txt"),
    (["bag", "recover", "{s}", "{d}/full"], "full"),
    (["play", "{d}/rand.bin"], "rand.bin"),
    (["play", "{d}/nosuch"], "nosuch"),
    (["play", "{s}", "--rate", "0"], "--rate"),
    (["play", "{s}", "--rate", "-1"], "--rate"),
    (["play", "{s}", "--rate", "inf"], "--rate"),
    (["play", "{s}", "--topics", "/nope"], "/nope"),
    (["play", "{s}", "--domain-id", "300"], "--domain-id"),
    (["play", "{s}", "--wait-subscribers", "-1"], "--wait-subscribers"),
    (["play", "{s}", "--wait-timeout", "0"], "--wait-timeout"),
    (["record", "{d}/text.txt"], "text.txt"),
    (["record", "{d}/full"], "full"),
    (["record", "{d}/newbag", "--scenario", "nope"], "nope"),
    (["record", "{d}/newbag", "--timing", "fast"], "--timing"),
    (["record"], "output"),
    # nnac launch and nnac bench realtime: refused before any node (or busy loop) starts
    (["launch", "--duration", "0"], "--duration"),
    (["launch", "--duration", "nan"], "--duration"),
    (["launch", "--scenario", "nope"], "nope"),
    (["launch", "--set", "controller_node.gamma_w=-1"], "gamma_w"),
    (["launch", "--priority", "fifo"], "--priority"),
    (["bench", "realtime", "--priority", "fifo"], "--priority"),
    (["launch", "--only", "nosuch"], "nosuch"),
    (["launch", "--bag", "{d}/full"], "full"),
    (["launch", "--domain-id", "500"], "--domain-id"),
    (["launch", "--mode", "fast"], "--mode"),
    (["bench", "realtime", "--runs", "0"], "--runs"),
    (["bench", "ros2-control", "--runs", "0"], "--runs"),
    (["bench", "ros2-control", "--duration", "-1"], "--duration"),
    (["bench", "realtime", "--load", "-1"], "--load"),
    (["bench", "realtime", "--duration", "0"], "--duration"),
    (["bench", "realtime", "--scenario", "nope"], "nope"),
    (["bench", "nosuch"], "nosuch"),
    (["analyze", "{s}", "--replay", "--params", "{d}/bad.yaml"], "bad.yaml"),
]

_mod = importlib.import_module

@pytest.mark.parametrize("call, name", [
    (lambda: _mod("nnac_ros.studies.montecarlo").montecarlo("robust", 0), "seeds 0"),
    (lambda: _mod("nnac_ros.studies.montecarlo").montecarlo("robust", True), "seeds True"),
    (lambda: _mod("nnac_ros.studies.montecarlo").montecarlo("robust", 2, perturb=1.0), "perturb 1.0"),
    (lambda: _mod("nnac_ros.studies.sweep").sweep("robust", [1.0], seeds=0), "seeds 0"),
    (lambda: _mod("nnac_ros.studies.sweep").sweep("robust", "1,x", seeds=1), "amplitudes '1,x'"),
    (lambda: _mod("nnac_ros.studies.runner").TimingSpec(stale=1.0), "stale 1.0"),
], ids=["montecarlo seeds", "montecarlo seeds bool", "montecarlo perturb", "sweep seeds", "sweep amplitudes",
        "stale"])
def test_library_api_rejects_what_the_cli_rejects(call, name):
    """Called from Python (no argparse in front), a study still refuses bad values:
    a ValueError naming the argument and what is allowed, before anything runs."""
    with pytest.raises(ValueError, match="allowed|expected") as exc:
        call()
    assert name in str(exc.value)


def _lines(text):
    return [ln for ln in text.splitlines() if ln.strip()]


@pytest.mark.parametrize("argv, name", CASES, ids=[" ".join(a) or "(none)" for a, _ in CASES])
def test_bad_input_is_one_line_and_exit_2(d, argv, name):
    argv = [a.format(d=d, s=SAMPLE) for a in argv]
    code, out, err = run_cli(argv)
    lines = _lines(err)
    assert code == 2, (code, out, err)
    assert len(lines) == 1, err
    assert name in lines[0], lines[0]
    assert lines[0].startswith("nnac"), lines[0]
    assert "Traceback" not in err + out
    if argv and argv[0] == "play":
        assert "playing" not in out                # the error comes before anything starts
    if argv and argv[0] == "record":
        assert not (d / "newbag").exists()


def test_entry_point_prints_no_traceback(d):
    """The real ``python -m nnac_ros.cli`` (nothing caught by the test harness)."""
    for argv in (["sim", "--scenario", str(d / "bad.yaml")], ["bag", "verify", str(d / "rand.bin")]):
        p = subprocess.run([sys.executable, "-m", "nnac_ros.cli", *argv], cwd=ROOT, capture_output=True,
                           text=True, timeout=120)
        assert p.returncode == 2 and len(_lines(p.stderr)) == 1 and "Traceback" not in p.stderr, p.stderr


# -- what a new user met first, one test each ---------------------------------------------

@pytest.mark.parametrize("argv", [["--scenario", "robust"], ["--scenario", "linear"],
                                  ["--scenario", "robust-unmodelled"], ["--scenario", "smc"],
                                  ["--params", str(ROOT / "nnac_ros" / "core" / "scenarios" / "robust.yaml")]])
def test_design_json_is_strict_json(argv):
    code, out, err = run_cli(["design", "--json", *argv])
    assert code == 0, err

    def reject(c):
        raise AssertionError(f"not strict JSON: {c}")
    rep = json.loads(out, parse_constant=reject)
    assert isinstance(rep["ok"], bool) and all(isinstance(c["ok"], bool) for c in rep["conditions"])
    v = rep["min_re_gbar"]
    assert v is None or (isinstance(v, float) and math.isfinite(v))
    if argv[-1] != "smc":
        assert rep["ok"] is False and v is not None       # the paper's design fails its SPR condition
    code, _, _ = run_cli(["design", "--json", "--strict", *argv])
    assert code == (0 if rep["ok"] else 1)


@pytest.mark.parametrize("sub", ["verify", "info", "recover"])
@pytest.mark.parametrize("name", ["text.txt", "rand.bin"])
def test_not_mcap_is_unreadable(d, sub, name):
    code, out, err = run_cli(["bag", sub, str(d / name)])
    assert code == 2 and "not an MCAP file" in err and "NOT WHOLE" not in out and "topics:" not in out


def test_truncated_bag_points_to_nnac_bag_recover(tmp_path):
    from nnac_ros.bag.sim_bag import write_sim_bag
    from nnac_ros.core import Scenario, simulate
    bag = tmp_path / "b"
    write_sim_bag(bag, simulate(Scenario.load("robust"), 0.2))
    f = next(bag.glob("*.mcap"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    code, _, err = run_cli(["analyze", str(bag)])
    assert code == 2 and "nnac bag recover" in err and "recover_bag" not in err, err
    assert run_cli(["bag", "verify", str(bag)])[0] == 1          # damaged, not unreadable
