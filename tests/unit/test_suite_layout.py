"""The suite's own layout: every test file sits in the folder of what it starts (unit/,
nodes/, network/, netns/), the unit tests start nothing of ROS, and the perf tests stay out
of a run that does not ask for them (tests/conftest.py), also when the run names ``-m slow``."""
import ast
import os
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]
FOLDERS = ("unit", "nodes", "network", "netns")
#: what starts a ROS context or node processes from a test: the launcher and its threaded
#: run, the peer (a private rclpy context; also as the ``peer`` fixture), a node program
#: with a parameters file
STARTS_ROS = {"Launcher", "Background", "Peer", "run_node_with_params"}


def test_every_test_file_sits_in_a_folder_by_what_it_starts():
    loose = sorted(p.name for p in TESTS.glob("test_*.py"))
    assert loose == [], f"place these in one of tests/{{{','.join(FOLDERS)}}}/: {loose}"
    folders = {p.parent.name for p in TESTS.rglob("test_*.py")}
    assert folders <= set(FOLDERS), folders - set(FOLDERS)


def _ros_starters(path: Path) -> list:
    tree = ast.parse(path.read_text(), str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and node.id in STARTS_ROS:
            found.append(f"{node.id} (line {node.lineno})")
        elif isinstance(node, ast.alias) and node.name.split(".")[-1] in STARTS_ROS:
            found.append(f"import {node.name} (line {node.lineno})")
        elif isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
            found += [f"the peer fixture in {node.name}" for a in node.args.args if a.arg == "peer"]
    return found


def test_unit_tests_start_no_ros():
    found = {p.name: got for p in sorted((TESTS / "unit").glob("test_*.py")) if (got := _ros_starters(p))}
    assert found == {}, f"these start ROS: move them to tests/nodes/ or tests/network/: {found}"


def test_the_check_sees_what_starts_ros(tmp_path):
    f = tmp_path / "test_x.py"
    f.write_text("from helpers import Background\n\ndef test_a(peer):\n    Launcher(1).run()\n")
    assert len(_ros_starters(f)) == 3


def _collected(*args) -> set:
    p = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", *args],
                       cwd=TESTS.parent, capture_output=True, text=True, timeout=120, env=dict(os.environ))
    assert p.returncode == 0, p.stdout + p.stderr
    return {ln.split("::", 1)[1] for ln in p.stdout.splitlines() if "::" in ln}


def test_perf_tests_run_only_when_asked():
    """A perf test (here the realtime network run's) is collected under ``-m perf``, or named
    by its id; not by default, nor under a ``-m`` that does not name ``perf``."""
    module = "tests/network/test_network.py"
    perf, sibling = "test_realtime_run_is_fresh_at_the_period", "test_realtime_network_runs_with_fresh_inputs"
    for args in ((module,), (module, "-m", "slow")):
        got = _collected(*args)
        assert sibling in got and perf not in got, (args, got)
    assert _collected(module, "-m", "perf") == {perf}
    assert _collected(f"{module}::{perf}") == {perf}
