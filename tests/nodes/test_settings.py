"""The runtime settings (``nnac_ros.runtime.settings``): one module reads every ``NNAC_*``
variable, lazily; one table documents them (docs/settings.md); each user setting has a
flag whose bad values are one line and exit status 2; a bad variable is refused by name,
by ``nnac launch`` before any node starts and by a node program before rclpy starts."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import run_cli
from nnac_ros import interface
from nnac_ros.interface import UsageError
from nnac_ros.runtime import settings

ROOT = Path(__file__).resolve().parents[2]
SOURCES = ("nnac_ros", "plant_node", "controller_node", "reference_node")
TABLE = re.compile(r"<!-- settings table: [^\n]*-->\n(.*?)<!-- end of settings table -->", re.S)


def test_docs_table_is_the_modules():
    m = TABLE.search((ROOT / "docs" / "settings.md").read_text())
    assert m, "docs/settings.md lacks its generated table"
    assert m.group(1) == settings.markdown_table()
    for s in settings.SETTINGS:
        assert f"`{s.name}`" in m.group(1)


def test_every_setting_has_a_name_kind_and_flag():
    assert len(settings.SETTINGS) == 11 and len(settings.BY_NAME) == 11
    for s in settings.SETTINGS:
        assert s.name.startswith("NNAC_") and s.set_by in (settings.USER, settings.LAUNCHER)
        assert s.read({}) == s.default
        assert s.allowed and s.what and s.flag
    assert settings.MACHINE_LINES.name == interface.MACHINE_LINES_VAR


_READ = re.compile(r"environ\b|getenv")


def test_nnac_variables_are_read_in_the_settings_module_only():
    """No line outside settings.py reads the environment with an NNAC_ name (a quoted
    name, or a constant holding one) on it."""
    names = ("NNAC_", "MACHINE_LINES_VAR", "STAMPS_VAR", "EXECUTOR_VAR", "NET_WAIT_VAR", "STYLE_VAR")
    bad = []
    for top in SOURCES:
        for f in (ROOT / top).rglob("*.py"):
            if f == ROOT / "nnac_ros" / "runtime" / "settings.py":
                continue
            for n, line in enumerate(f.read_text().splitlines(), 1):
                code = line.split("#", 1)[0]
                if _READ.search(code) and any(k in code for k in names) and not re.search(r"env\[[^]]+\] = ", code):
                    bad.append(f"{f.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not bad, bad


_IMPORT_ALL = r"""
import ctypes, importlib, os, pkgutil, sys
roots = tuple(os.path.join(sys.argv[1], p) for p in sys.argv[2:])
loads, reads = [], []
Real = ctypes.CDLL
class Spy(Real):
    def __init__(self, name, *a, **k):
        f = sys._getframe(1).f_code.co_filename
        if f.startswith(roots):
            loads.append(f"{f}: CDLL({name!r})")
        super().__init__(name, *a, **k)
ctypes.CDLL = Spy
class Env(type(os.environ)):
    def __getitem__(self, key):
        if str(key).startswith("NNAC_"):
            reads.append(key)
        return super().__getitem__(key)
os.environ.__class__ = Env
names = []
for top in sys.argv[2:]:
    pkg = importlib.import_module(top)
    names.append(top)
    names += [m.name for m in pkgutil.walk_packages(pkg.__path__, top + ".") if not m.name.endswith("__main__")]
optional, absent = {"mujoco", "distributed", "dask"}, []     # the extras' libraries, when not installed
for name in names:
    try:
        importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name not in optional:
            raise
        absent.append(name)
import json
print(json.dumps({"modules": len(names), "absent": absent, "loads": loads, "reads": sorted(set(reads))}))
"""


def test_importing_every_module_reads_no_setting_and_loads_no_library():
    env = dict(os.environ, NNAC_LOOP_SLICE_NS="not a number", NNAC_EXECUTOR="bogus", NNAC_NET_WAIT_S="soon",
               NNAC_PROGRESS="loud", NNAC_LAUNCH_VERBOSE="maybe", NNAC_MACHINE_LINES="yes",
               NNAC_STEP_STAMPS=__file__, NNAC_RT_PRIORITY="max", NNAC_RT_CPU="any", NNAC_RT_LOCK_MEMORY="perhaps",
               NNAC_RT_DDS_PRIORITY="-3")
    r = subprocess.run([sys.executable, "-c", _IMPORT_ALL, str(ROOT), *SOURCES], env=env, cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["modules"] > 60 and len(got["absent"]) <= 1, got     # (nnac_ros.mujoco.plant without the extra)
    assert got["loads"] == [] and got["reads"] == [], got


# -- reading: values, errors, overrides ---------------------------------------------------
def test_values_are_read_when_asked(monkeypatch, tmp_path):
    monkeypatch.setenv("NNAC_EXECUTOR", " Events ")
    monkeypatch.setenv("NNAC_NET_WAIT_S", "0.5")
    monkeypatch.setenv("NNAC_STEP_STAMPS", str(tmp_path / "st"))
    monkeypatch.setenv("NNAC_LAUNCH_VERBOSE", "yes")
    monkeypatch.setenv("NNAC_LOOP_SLICE_NS", "200000")
    monkeypatch.setenv("NNAC_PROGRESS", "off")
    assert settings.executor() == "events" and settings.net_wait_s() == 0.5
    assert settings.step_stamps() == tmp_path / "st" and settings.launch_verbose() is True
    assert settings.loop_slice_ns() == 200_000 and settings.progress_style() == "off"
    monkeypatch.setenv("NNAC_EXECUTOR", "")
    assert settings.executor() == "fastloop"        # empty: the default


@pytest.mark.parametrize("name, value", [("NNAC_EXECUTOR", "multi"), ("NNAC_NET_WAIT_S", "61"),
                                         ("NNAC_NET_WAIT_S", "nan"), ("NNAC_PROGRESS", "loud"),
                                         ("NNAC_LAUNCH_VERBOSE", "maybe"), ("NNAC_LOOP_SLICE_NS", "5"),
                                         ("NNAC_LOOP_SLICE_NS", "1e5"), ("NNAC_STEP_STAMPS", __file__),
                                         ("NNAC_RT_PRIORITY", "100"), ("NNAC_RT_PRIORITY", "-1"),
                                         ("NNAC_RT_PRIORITY", "high"), ("NNAC_RT_DDS_PRIORITY", "100"),
                                         ("NNAC_RT_CPU", "-1"), ("NNAC_RT_CPU", "1024"),
                                         ("NNAC_RT_LOCK_MEMORY", "maybe")])
def test_a_bad_user_value_is_refused_by_name_with_its_range(name, value):
    s = settings.BY_NAME[name]
    with pytest.raises(UsageError) as exc:
        s.read({name: value})
    assert str(exc.value) == f"{name}={value!r} is invalid; allowed: {s.allowed}"


def test_a_bad_protocol_value_breaks_the_contract_not_the_input():
    with pytest.raises(settings.SettingContractError, match="NNAC_MACHINE_LINES='yes' breaks the contract"):
        settings.machine_lines({interface.MACHINE_LINES_VAR: "yes"})
    assert not issubclass(settings.SettingContractError, ValueError)
    assert settings.machine_lines({interface.MACHINE_LINES_VAR: "1"}) is True
    assert settings.machine_lines({}) is False


def test_an_override_wins_over_the_environment_within_its_block(monkeypatch):
    monkeypatch.setenv("NNAC_PROGRESS", "lines")
    with settings.overrides(progress="off", executor=None):
        assert settings.progress_style() == "off"
        assert settings.progress_style({"NNAC_PROGRESS": "bar"}) == "bar"      # an explicit environment
    assert settings.progress_style() == "lines"
    with pytest.raises(ValueError, match="allowed: bar, lines or off"):
        with settings.overrides(progress="loud"):
            pass


# -- flags ----------------------------------------------------------------------------
def _one_line_2(argv, *words):
    code, out, err = run_cli(argv)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1, (code, err)
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


@pytest.mark.parametrize("argv, words", [
    (["--executor", "multi"], ("--executor", "fastloop", "single", "events")),
    (["--net-wait", "61"], ("--net-wait", "'61' is invalid; allowed: a number from 0 to 60")),
    (["--net-wait", "soon"], ("--net-wait", "'soon' is invalid; allowed: a number from 0 to 60")),
    (["--loop-slice-ns", "5"], ("--loop-slice-ns", "'5' is invalid; allowed: an integer from 100000 to 100000000")),
    (["--loop-slice-ns", "0.2ms"], ("--loop-slice-ns", "an integer from 100000 to 100000000")),
    (["--step-stamps", __file__], ("--step-stamps", "a directory")),
    (["--verbose=yes"], ("--verbose",)),
])
def test_a_bad_launch_flag_is_one_line_and_exit_2(argv, words):
    line = _one_line_2(["launch", "--no-bag", "--duration", "0.1", *argv], *words)
    assert line.startswith("nnac launch: error: ")


@pytest.mark.parametrize("cmd", ["reproduce", "montecarlo", "sweep", "soak", "bench"])
def test_a_bad_progress_flag_is_one_line_and_exit_2(cmd):
    line = _one_line_2([cmd, "--progress", "loud"], "--progress", "bar", "lines", "off")
    assert line.startswith(f"nnac {cmd}: error: ")


@pytest.mark.parametrize("name, value", [("NNAC_EXECUTOR", "multi"), ("NNAC_NET_WAIT_S", "-1"),
                                         ("NNAC_LAUNCH_VERBOSE", "maybe"), ("NNAC_LOOP_SLICE_NS", "5"),
                                         ("NNAC_STEP_STAMPS", __file__), ("NNAC_RT_PRIORITY", "100"),
                                         ("NNAC_RT_CPU", "x"), ("NNAC_RT_LOCK_MEMORY", "maybe")])
def test_launch_refuses_a_bad_variable_before_any_node_starts(monkeypatch, name, value):
    monkeypatch.setenv(name, value)
    line = _one_line_2(["launch", "--no-bag", "--duration", "0.1"], name, repr(value), "allowed: ")
    assert line == f"nnac launch: error: {name}={value!r} is invalid; allowed: {settings.BY_NAME[name].allowed}"


def test_the_launch_flags_reach_the_nodes_and_win_over_the_variables(monkeypatch, tmp_path):
    from nnac_ros.core import Scenario
    from nnac_ros.ros.launch import LOOP_SLICE_NS, Launcher
    monkeypatch.setenv("NNAC_EXECUTOR", "single")
    monkeypatch.setenv("NNAC_LAUNCH_VERBOSE", "1")
    la = Launcher(Scenario.load("robust"), "lockstep", 0.1, record=False, domain_id=0, executor="events",
                  step_stamps=str(tmp_path / "st"), net_wait_s=0.5, verbose=False, loop_slice_ns=200_000)
    assert la.env["NNAC_EXECUTOR"] == "events" and la.env["NNAC_STEP_STAMPS"] == str(tmp_path / "st")
    assert la.env["NNAC_NET_WAIT_S"] == "0.5" and la.env[interface.MACHINE_LINES_VAR] == "1"
    assert la.verbose is False and la.loop_slice_ns == 200_000
    la = Launcher(Scenario.load("robust"), "lockstep", 0.1, record=False, domain_id=0)
    assert la.env["NNAC_EXECUTOR"] == "single" and la.verbose is True and la.loop_slice_ns == LOOP_SLICE_NS
    with pytest.raises(UsageError, match="NNAC_NET_WAIT_S 99 is invalid; allowed: a number from 0 to 60"):
        Launcher(Scenario.load("robust"), "lockstep", 0.1, record=False, domain_id=0, net_wait_s=99)


def test_the_progress_flag_is_the_setting_while_the_command_runs(monkeypatch):
    from nnac_ros.cli import montecarlo
    seen = []
    monkeypatch.setenv("NNAC_PROGRESS", "bar")
    monkeypatch.setattr(montecarlo, "cmd_montecarlo", lambda args: seen.append(settings.progress_style()) or 0)
    assert run_cli(["montecarlo", "--progress", "off"])[0] == 0
    assert run_cli(["montecarlo"])[0] == 0
    assert seen == ["off", "bar"] and settings.progress_style() == "bar"


def test_a_node_program_refuses_a_bad_variable_before_rclpy(tmp_path):
    env = dict(os.environ, NNAC_EXECUTOR="multi")
    r = subprocess.run([sys.executable, "-m", "reference_node", "--ros-args", "-p", "duration:=0.1"], env=env,
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == interface.EXIT_PARAMS and len(lines) == 1, (r.returncode, r.stderr)
    assert lines[0] == ("error: reference_node: NNAC_EXECUTOR='multi' is invalid; allowed: fastloop, single "
                        "or events"), lines
