"""Exit status 2 means bad input, nothing else: ``nnac`` and the node programs turn a
:class:`~nnac_ros.interface.UsageError` (and argparse's own errors) into one line and
status 2; any other exception, a ``ValueError`` or ``OSError`` included, is a bug and
keeps its traceback (status 1)."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import run_cli
from nnac_ros.interface import EXIT_PARAMS, UsageError

ROOT = Path(__file__).resolve().parents[2]


def test_the_checks_errors_are_usage_errors():
    from nnac_ros.bag import BagError
    from nnac_ros.core.plugins import PlantSpecError
    from nnac_ros.ros.paramdecl import ParameterError
    for cls in (BagError, PlantSpecError, ParameterError):
        assert issubclass(cls, UsageError), cls
    assert issubclass(UsageError, ValueError)          # library callers that catch ValueError still do
    assert issubclass(ParameterError, RuntimeError)    # and those that caught ParameterError as one


@pytest.mark.parametrize("argv, words", [
    (["sim", "--set", "controller_node.gamma_w=-1"], ("gamma_w", "allowed")),
    (["sim", "--scenario", "no-such-scenario"], ("no-such-scenario",)),
    (["analyze", "/no/such/bag"], ("/no/such/bag",)),
    (["design", "--synthesize", "--relative-degree", "2", "--c", "2", "--bandwidth", "1",
      "--out", "/no/such/dir/x.yaml"], ("/no/such/dir/x.yaml",)),
])
def test_a_check_raises_usage_error_and_nnac_exits_2_with_one_line(argv, words):
    code, out, err = run_cli(argv)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, (code, err)
    assert all(w in lines[0] for w in words), lines


@pytest.mark.parametrize("exc", [ValueError("boom"), OSError(5, "boom"), KeyError("boom")])
def test_an_unexpected_error_inside_a_command_propagates(monkeypatch, exc):
    from nnac_ros.core import scenario

    def load(*a, **k):
        raise exc
    monkeypatch.setattr(scenario.Scenario, "load", load)
    with pytest.raises(type(exc), match="boom"):
        run_cli(["sim"])


_BUG_IN_SIM = """
import sys
from nnac_ros.core import scenario
from nnac_ros.cli.main import main
def load(*a, **k):
    raise {exc}
scenario.Scenario.load = load
sys.exit(main(["sim"]))
"""


@pytest.mark.parametrize("exc, code", [("ValueError('boom')", 1), ("OSError(5, 'boom')", 1),
                                       ("__import__('nnac_ros.interface').interface.UsageError('boom')", 2)])
def test_nnac_exits_1_with_a_traceback_for_a_bug_and_2_with_one_line_for_bad_input(exc, code):
    r = subprocess.run([sys.executable, "-c", _BUG_IN_SIM.format(exc=exc)], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == code, (r.returncode, r.stderr)
    if code == 1:
        assert "Traceback (most recent call last)" in r.stderr and "boom" in r.stderr.splitlines()[-1], r.stderr
    else:
        assert r.stderr.strip() == "nnac sim: error: boom", r.stderr


_NODE = """
import sys
from nnac_ros.interface import UsageError
from nnac_ros.ros.runner import run_node
def factory():
    raise {exc}
factory.node_name = "reference_node"
sys.exit(run_node(factory, ["reference_node"]))
"""


@pytest.mark.parametrize("exc, code", [("ValueError('boom')", 1), ("UsageError('reference_node: boom')", EXIT_PARAMS)])
def test_a_node_program_exits_1_with_a_traceback_for_a_bug_and_2_for_a_parameter(exc, code):
    """The factory runs inside an initialised rclpy (a ROS context: localhost discovery,
    the test's domain, from conftest)."""
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    r = subprocess.run([sys.executable, "-c", _NODE.format(exc=exc)], cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == code, (r.returncode, r.stderr)
    if code == 1:
        assert "Traceback (most recent call last)" in r.stderr and "ValueError: boom" in r.stderr, r.stderr
    else:
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert lines == ["error: reference_node: boom"] and "Traceback" not in r.stderr, r.stderr
