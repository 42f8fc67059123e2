"""Issue 24, "Tried as a new user would, again": each point a new user hit, as a test.

Python versions, /clock from realtime bags, a short soak, machine lines only for the
launcher, nothing left in /tmp, broken pipes, the scope of the last-5-s metrics, the
readable output of scenarios, bag info and analyze, and the commands page (docs/commands.md)
against --help."""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from nnac_ros import interface
from nnac_ros.bag import CLOCK_QOS, BagWriter, TopicInfo, bag_info
from nnac_ros.cli import main as cli

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "bags" / "samples" / "robust-lockstep-4s"
README = (ROOT / "README.md").read_text()
COMMANDS = (ROOT / "docs" / "commands.md").read_text()
DOCS = {p.name: p.read_text() for p in sorted((ROOT / "docs").glob("*.md"))}


def _nnac(*argv, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "nnac_ros.cli", *map(str, argv)], cwd=ROOT,
                          capture_output=True, text=True, timeout=kw.pop("timeout", 120), check=False, **kw)


# -- 0. Python versions ----------------------------------------------------------------
def test_requires_python_admits_every_version_with_ros_wheels():
    import tomllib
    from packaging.specifiers import SpecifierSet
    spec = SpecifierSet(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["requires-python"])
    for v in ("3.10", "3.11", "3.12", "3.13"):       # ros-jazzy-rclpy 7.1.6's wheels
        assert spec.contains(v), (v, str(spec))
    assert not spec.contains("3.9")


def test_ci_and_readme_name_the_tested_versions():
    ci = (ROOT / ".ci" / "run").read_text()
    assert "python3.11 -m venv" in ci and "python3.12" in ci
    assert 'pytest -m "not slow"' in ci.split("python3.12", 1)[1]         # the fast subset on 3.12
    assert re.search(r"Python 3\.11.*3\.12", README, re.DOTALL)


# -- 1. nnac play makes /clock for realtime bags -------------------------------------------
def _realtime_bag(path: Path, n: int = 50, t0: int = 1_765_000_000_000_000_000) -> tuple[Path, list[int]]:
    """A bag as a realtime recording is: /clock listed with no message, system log times."""
    times = [t0 + k * 2_000_000 for k in range(n)]
    topics = [TopicInfo(interface.CLOCK_TOPIC, interface.CLOCK, CLOCK_QOS), TopicInfo.float64(interface.Y)]
    with BagWriter(path, topics) as w:
        for k, t in enumerate(times):
            w.write_float64(interface.Y, float(k), t)
    return path, times


def test_play_makes_clock_for_a_bag_whose_clock_topic_is_empty(tmp_path):
    from nnac_ros.bag import encode_clock
    from nnac_ros.ros.play import load_playlist
    bag, times = _realtime_bag(tmp_path / "rt")
    assert bag_info(bag).topics[interface.CLOCK_TOPIC].count == 0
    pl = load_playlist(bag)
    kinds = [pl.names[j] for j in pl.topic_index]
    assert kinds == [interface.CLOCK_TOPIC, interface.Y] * len(times)
    clocks = [p for p, j in zip(pl.payloads, pl.topic_index) if pl.names[j] == interface.CLOCK_TOPIC]
    assert clocks == [encode_clock(t) for t in times]           # the bag's own time base
    # a bag with clock messages of its own plays those, not made ones
    own = load_playlist(SAMPLE, [interface.Y])
    n_clock = sum(1 for j in own.topic_index if own.names[j] == interface.CLOCK_TOPIC)
    assert n_clock == bag_info(SAMPLE).topics[interface.CLOCK_TOPIC].count


@pytest.mark.slow
def test_play_realtime_bag_into_a_use_sim_time_node(tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64

    from helpers import end_ros_test, wait_until
    from nnac_ros.ros.qos import DATA_QOS
    from nnac_ros.runtime.env import ros_env

    bag, times = _realtime_bag(tmp_path / "rt", n=100)
    ctx = Context()
    rclpy.init(context=ctx)
    node = executor = proc = None
    seen: list[tuple[float, int]] = []           # (y, the node's ROS time when it arrived)
    try:
        node = rclpy.create_node("nnac_test_sim_time", context=ctx, start_parameter_services=False,
                                 parameter_overrides=[Parameter("use_sim_time", value=True)])
        node.create_subscription(Float64, interface.Y,
                                 lambda m: seen.append((m.data, node.get_clock().now().nanoseconds)), DATA_QOS)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        proc = subprocess.Popen([sys.executable, "-m", "nnac_ros.ros.play", str(bag), "--wait-subscribers", "2",
                                 "--wait-timeout", "30"], cwd=ROOT, env=ros_env(), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        wait_until(lambda: len(seen) == len(times), 45.0, lambda: f"{len(times)} /y messages, got {len(seen)}",
                   step=lambda: executor.spin_once(timeout_sec=0.02))
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
    finally:
        end_ros_test(proc, executor, node, ctx)
    assert [y for y, _ in seen] == [float(k) for k in range(len(times))]
    now = [t for _, t in seen]
    # the node's time is the bag's: each y arrives after the clock of its own log time
    assert all(t >= times[0] for t in now), (now[:3], times[0])
    assert max(now) == times[-1] and now == sorted(now)


# -- 2. nnac soak ----------------------------------------------------------------------
def test_soak_help_shows_the_default_baseline():
    out = _nnac("soak", "--help").stdout
    assert "--duration S" in out and "--baseline S" in out and "default 60" in out and "--json" in out


def test_soak_short_duration_gets_a_baseline_inside_it():
    from nnac_ros.studies.soak import default_baseline
    for d in (2.0, 10.0, 119.0, 600.0):
        assert 0 < default_baseline(d) < d
    assert default_baseline(600.0) == 60.0


def test_soak_summary_line_is_readable():
    from nnac_ros.cli.soak import summary_line
    out = {"ok": True, "code": 0, "reason": "ok",
           "processes": {"plant_node": {"growth_pct": 0.2}, "recorder_node": {"growth_pct": 1.25}},
           "bag": {"path": "bags/soak-x", "whole": True, "steps": 5000, "lost_y": False,
                   "per_step_counts": {"/y": 5000}}}
    line = summary_line(out, 10.0, 5.0)
    assert "\n" not in line and line.startswith("soak ok")
    assert "1.25 %" in line and "recorder_node" in line and "5000 /y messages for 5000 steps" in line
    assert "bags/soak-x" in line


def test_soak_json_has_no_float_noise():
    from nnac_ros.cli.soak import rounded
    got = rounded({"a": 0.20249999999999999 + 1e-17, "b": [1.0 / 3.0, 7], "c": "x", "d": {"e": 123456789.123}})
    assert got == {"a": 0.2025, "b": [0.333333, 7], "c": "x", "d": {"e": 123457000.0}}
# (the summary line of a real soak: tests/network/test_soak.py)


# -- 3. machine lines only for the launcher ----------------------------------------------
def test_nodes_print_machine_lines_only_when_asked(capsys, monkeypatch):
    from nnac_ros.runtime import lines
    monkeypatch.setenv(interface.MACHINE_LINES_VAR, "1")
    lines.emit(interface.SUMMARY, interface.PLANT_NODE, steps=10, t=0.02, wall=0.5, steps_per_s=20.0, invalid_u=0,
               extra_u=0)
    assert interface.parse_line(capsys.readouterr().out)[0] == interface.SUMMARY
    monkeypatch.delenv(interface.MACHINE_LINES_VAR)
    lines.emit(interface.SUMMARY, interface.PLANT_NODE, steps=10, t=0.02, wall=0.5, steps_per_s=20.0, invalid_u=0,
               extra_u=0)
    out = capsys.readouterr().out
    assert interface.parse_line(out) is None and out.startswith("plant_node: done, 10 steps, t = 0.020 s")
    lines.emit(interface.SUMMARY, interface.RECORDER_NODE, recorded=7, bag="bags/x")
    out = capsys.readouterr().out
    assert "7 messages recorded in bags/x" in out and "nnac analyze bags/x" in out
    for t in (1.0, 2.0, 5.0, 6.0, 10.0):            # by hand: progress every 5 s of simulated time
        lines.emit(interface.PROGRESS, interface.PLANT_NODE, t=t, of=20.0)
    shown = [ln for ln in capsys.readouterr().out.splitlines() if ln]
    assert all(ln.startswith("plant_node: t = ") for ln in shown) and 1 <= len(shown) <= 3, shown
    assert not any("PROGRESS" in ln for ln in shown)


def test_launcher_asks_its_nodes_for_machine_lines():
    from nnac_ros.core import Scenario
    from nnac_ros.ros.launch import Launcher
    la = Launcher(Scenario.load("robust"), "lockstep", 0.1, record=False, domain_id=0)
    assert la.env[interface.MACHINE_LINES_VAR] == "1"
    assert interface.MACHINE_LINES_VAR not in os.environ or os.environ[interface.MACHINE_LINES_VAR] != "1"


@pytest.mark.slow
def test_nodes_started_by_hand_print_lines_for_a_person():
    """docs/nodes.md's "Run the nodes by hand" (lockstep, no recorder): the plant's stdout is
    sentences, its result at the end; no protocol line from any node."""
    import signal

    from nnac_ros.core.scenario import resolve_scenario
    from nnac_ros.runtime.env import ros_env
    params = str(resolve_scenario("robust"))
    env = ros_env()
    env.pop(interface.MACHINE_LINES_VAR, None)
    others = {}
    try:
        for name in (interface.REFERENCE_NODE, interface.CONTROLLER_NODE):
            others[name] = subprocess.Popen(
                [sys.executable, "-m", interface.NODE_MODULES[name], "--ros-args", "--params-file", params,
                 "-p", "use_sim_time:=true"], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL, text=True)
        plant = subprocess.run([sys.executable, "-m", interface.NODE_MODULES[interface.PLANT_NODE], "--ros-args",
                                "--params-file", params, "-p", "duration:=0.5"], cwd=ROOT, env=env, capture_output=True,
                               text=True, timeout=120, check=False)
    finally:
        for p in others.values():          # (they may end with the plant, or keep running)
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        outs = {}
        for name, p in others.items():
            try:
                outs[name] = p.communicate(timeout=20)[0]
            except subprocess.TimeoutExpired:
                p.kill()
                outs[name] = p.communicate()[0]
    assert plant.returncode == 0, plant.stdout + plant.stderr
    assert "plant_node: done, 250 steps, t = 0.500 s" in plant.stdout, plant.stdout
    for name, out in dict(outs, plant_node=plant.stdout).items():
        assert not [ln for ln in out.splitlines() if interface.parse_line(ln)], (name, out)


# -- 4. nothing left in /tmp ---------------------------------------------------------------
def test_launcher_made_but_not_run_leaves_no_directory(tmp_path, monkeypatch):
    from nnac_ros.core import Scenario
    from nnac_ros.ros.launch import Launcher
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    Launcher(Scenario.load("robust"), "lockstep", 0.1, record=False, domain_id=0)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_launch_and_sim_leave_nothing_in_tmp(tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))
    p = _nnac("launch", "--duration", "0.2", "--bag", tmp_path / "b", env=env)
    assert p.returncode == 0, p.stdout + p.stderr
    p = _nnac("sim", "--duration", "0.2", env=env)
    assert p.returncode == 0, p.stderr
    assert sorted(x.name for x in tmp.iterdir()) == []


def _picker(lock_dir: Path, lo: int, hi: int, hold: str = "") -> subprocess.Popen:
    code = ("import sys, time\nfrom nnac_ros.runtime import env\n"
            f"env.LOCK_DIR = {str(lock_dir)!r}\n"
            f"print(env.pick_domain_id({lo}, {hi}), flush=True)\n"
            + ("sys.stdin.readline()\n" if hold else ""))
    return subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def test_a_picked_domain_id_leaves_no_lock_file(tmp_path):
    from nnac_ros.runtime import env as rosenv
    lock_dir = tmp_path / "nnac_ros_domains"
    lo, hi = rosenv.DEFAULT_DOMAIN_RANGE
    free = [d for d in range(lo, hi) if not rosenv.domain_in_use(d)]
    d = free[len(free) // 2]
    holder = _picker(lock_dir, d, d + 1, hold="yes")
    try:
        assert int(holder.stdout.readline()) == d
        assert (lock_dir / f"{d}.lock").exists()              # held while the process lives
        other = _picker(lock_dir, d, d + 1)
        _, err = other.communicate(timeout=60)
        assert other.returncode != 0 and "no free ROS domain id" in err
    finally:
        holder.communicate("\n", timeout=60)                # the holder exits normally
    assert holder.returncode == 0
    assert not lock_dir.exists(), list(lock_dir.iterdir())   # its lock file and the empty directory went
    again = _picker(lock_dir, d, d + 1)
    out, err = again.communicate(timeout=60)
    assert again.returncode == 0 and int(out) == d, err      # free again, and again nothing left
    assert not lock_dir.exists()


# -- 6. broken pipes -------------------------------------------------------------------
@pytest.mark.parametrize("argv", [["bag", "info", SAMPLE], ["scenarios"], ["--help"]])
def test_output_into_a_closed_pipe_ends_quietly(argv):
    r, w = os.pipe()
    os.close(r)                    # the reader is gone before the first write: `| head -0`
    try:
        p = subprocess.run([sys.executable, "-m", "nnac_ros.cli", *map(str, argv)], cwd=ROOT, stdout=w,
                           stderr=subprocess.PIPE, text=True, timeout=60, check=False)
    finally:
        os.close(w)
    assert p.stderr == "", p.stderr
    assert p.returncode in (0, 141), p.returncode         # 141: as a process killed by SIGPIPE


# -- 7. the scope of the last-5-s metrics ---------------------------------------------------
def test_diverged_run_says_over_which_window():
    from nnac_ros.core import Scenario, simulate
    from nnac_ros.core.metrics import format_table, last5_scope
    res = simulate(Scenario.load("linear"))
    assert res.diverged_at is not None and res.diverged_at < 5.0
    m = res.metrics
    assert m["last5_window"][0] == 0.0 and m["last5_window"][1] == pytest.approx(res.diverged_at, abs=0.01)
    scope = last5_scope(m)
    assert scope.startswith("t = 0-1.3") and "whole run" in scope
    row = next(ln for ln in format_table({"linear": m}).splitlines() if ln.startswith("RMS(e)"))
    assert scope in row
    full = simulate(Scenario.load("robust"), 6.0).metrics
    assert last5_scope(full) == "last 5 s" and full["last5_window"] == [pytest.approx(1.0), pytest.approx(6.0)]
    assert "whole run" not in format_table({"robust": full})


# -- 9. smaller points --------------------------------------------------------------------
def test_scenarios_columns_stay_aligned(capsys):
    assert cli.main(["scenarios"]) == 0
    rows = capsys.readouterr().out.splitlines()
    starts = {re.search(r"\s{2,}(\S)", r).start(1) for r in rows}
    assert len(rows) >= 10 and len(starts) == 1, rows


def test_bag_info_keeps_the_parameters_off_the_custom_lines(capsys):
    assert cli.main(["bag", "info", str(SAMPLE)]) == 0
    out = capsys.readouterr().out
    assert "ros__parameters" not in out
    assert re.search(r"^  nnac\.params\s+\(\d+ lines of YAML: nnac bag info .* --params\)$", out, re.MULTILINE), out
    assert cli.main(["bag", "info", str(SAMPLE), "--params"]) == 0
    assert "ros__parameters" in capsys.readouterr().out


def test_analyze_labels_are_readable(capsys):
    from nnac_ros.analysis.runs import COUNTERS
    from nnac_ros.core.metrics import METRIC_LABELS
    assert all(k in METRIC_LABELS for k in COUNTERS)
    assert cli.main(["analyze", str(SAMPLE)]) == 0
    out = capsys.readouterr().out
    for k in COUNTERS:
        assert not re.search(rf"^{k}\b", out, re.MULTILINE), k
    from nnac_ros.cli.bag import timing_text
    line = timing_text({"steps": 100, "fresh_pct": 98.0, "stale": 2, "longest_stale_run": 1, "safe": 0,
                        "sampling_error_median_ms": 0.1, "sampling_error_p99_ms": 1.1, "sampling_error_max_ms": 2.0,
                        "latency_median_ms": 0.4, "latency_p99_ms": 2.3, "latency_max_ms": 7.0,
                        "age_histogram": {"0": 98, "1": 2}})
    assert "_" not in line and "fresh u [%] 98" in line and "y->u latency median/p99/max 0.4/2.3/7 ms" in line


def test_commands_page_agrees_with_help():
    """Every option of every subcommand's --help appears in the synopsis of that command on
    docs/commands.md (the code block under its heading), every option a synopsis shows
    exists, and every subcommand has its section."""
    rows = {}
    for sec in COMMANDS.split("\n## `nnac ")[1:]:
        name = re.match(r"[a-z]+", sec).group(0)
        synopsis = re.search(r"```text\n(.*?)```", sec, re.DOTALL).group(1)
        assert all(ln.startswith((f"nnac {name}", " ")) for ln in synopsis.splitlines()), (name, synopsis)
        rows.setdefault(name, []).append(synopsis)
    subs = cli.build_parser().subcommands()
    assert set(rows) == {name.split()[0] for name in subs}
    opts: dict[str, set] = {}          # row -> the options of its subcommands ("bag info" is in `nnac bag`'s)
    for name, sp in subs.items():
        opts.setdefault(name.split()[0], set()).update(
            o for a in sp._actions for o in a.option_strings if o.startswith("--") and o != "--help")
    for name, have in opts.items():
        shown = set(re.findall(r"--[a-z][a-z-]*", " ".join(rows[name])))
        assert shown <= have, (name, shown - have)
        missing = {o for o in have - shown if o not in HIDDEN_FROM_TABLE.get(name, ())}
        assert not missing, (name, missing)


#: options the table leaves to --help: the flags of the settings, whose table is docs/settings.md
_SETTINGS_FLAGS = ("--progress",)
HIDDEN_FROM_TABLE: dict = {"launch": ("--verbose", "--executor", "--step-stamps", "--net-wait", "--loop-slice-ns"),
                           **{cmd: _SETTINGS_FLAGS for cmd in ("reproduce", "montecarlo", "sweep", "soak", "bench")}}


def test_sweep_figure_marks_diverged_points_and_labels_its_log_axes(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from nnac_ros.analysis.plots import plot_study_lines
    figs = []
    save = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (figs.append(self), save(self, *a, **k))[1])
    cells = [{"success_rate": 1.0, "rms_e_last5_median": 0.001, "tv_u_median": 3.0},
             {"success_rate": 1.0, "rms_e_last5_median": 0.05, "tv_u_median": 300.0},
             {"success_rate": 0.0, "rms_e_last5_median": None, "tv_u_median": None}]
    out = plot_study_lines([("robust", [0.5, 1.0, 3.0], cells)], tmp_path / "s.png", "amplitude", None, 4,
                           "Robustness envelope")
    assert out.is_file() and len(figs) == 1
    fig = figs[0]
    for ax in fig.axes[1:]:
        marks = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
        assert len(marks) == 1 and list(marks[0].get_xdata()) == [3.0]      # the diverged amplitude
        assert ax.get_yscale() == "log"
        lo, hi = ax.get_ylim()
        assert len([t for t in ax.get_yticks() if lo <= t <= hi]) >= 4, ax.get_yticks()
    assert "robust" in fig._suptitle.get_text()
    assert [t.get_text() for lg in fig.legends for t in lg.get_texts()] == ["every run diverged (no median)"]


def test_studies_name_their_figure_as_analyze_does(tmp_path):
    p = _nnac("sweep", "--scenario", "robust", "--amplitudes", "0.5", "--seeds", "1", "--duration", "0.2",
              "--jobs", "1", "--plot", tmp_path / "s.png", env=dict(os.environ, NNAC_PROGRESS="off", MPLBACKEND="Agg"))
    assert p.returncode == 0, p.stderr
    assert f"plot written: {tmp_path / 's.png'}" in p.stderr and "figure:" not in p.stderr


def test_readme_has_no_words_of_how_the_project_was_built():
    for doc in (README, (ROOT / "bags" / "README.md").read_text(), *DOCS.values()):
        for words in ("closing note", "issue 9", "before these changes", "Before the per-step records"):
            assert words.lower() not in doc.lower(), words


def test_design_names_the_scenario_it_checked():
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-m", "nnac_ros.cli", "design"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.splitlines()[0] == "design of scenario 'robust' (controller_node):"
    out = subprocess.run([sys.executable, "-m", "nnac_ros.cli", "design", "--scenario", "robust-synth", "--json"],
                         capture_output=True, text=True, timeout=60)
    import json
    assert json.loads(out.stdout)["scenario"] == "robust-synth"
