"""Every test process runs with localhost-only DDS discovery and a ROS_DOMAIN_ID of its
own, set before anything can create a ROS context.

The tests sit in folders by what they start: ``unit/`` (no ROS context, no node process),
``nodes/`` (rclpy in-process, single node programs or a few of them), ``network/`` (the node
network through the launcher) and ``netns/`` (two hosts as network namespaces).  What they
share stays here, beside this file: ``helpers.py`` (importable from every folder),
``scenario_params.json`` and ``dispatch_probe.py``.

Fixtures: ``peer``, the test's own ROS node in a private context (tests/helpers.py).
Markers (pyproject.toml): ``slow`` on every test that starts ROS node processes or runs
long; ``pytest -m "not slow"`` runs the rest (core, bag, CLI) without ROS.  ``perf`` on the
tests that hold a run to a speed figure (freshness, rate, how soon): they depend on the
machine, so a run leaves them out unless its ``-m`` names ``perf`` (``pytest -m perf``) or
it names the test itself.  A perf test reads the figures of the run its correctness sibling
made: in the same session through their module's fixture, or from an earlier session's
``--run-figures FILE`` (default ``$NNAC_TEST_RUN_FIGURES``: ``.ci/run`` runs the suite, then
``-m perf`` on the same file, so that no run is launched twice)."""
import json
import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
if os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] != "LOCALHOST":
    raise RuntimeError("tests must run with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST")

# The installed nnac_ros, not the checkout's copy beside it: `python -m pytest` puts the working
# directory first on sys.path, and the checkout's copy lacks what pip built (the C kernels of
# nnac_ros.core.numerics).  The checkout stays at the end: nnac_ros/bench/ and examples/ are not
# installed, and a checkout that is not installed still runs.
TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() not in (ROOT, TESTS)] + [str(ROOT)]
sys.path.insert(0, str(TESTS))         # helpers.py, for the tests of every folder

from nnac_ros.runtime.env import pick_domain_id  # noqa: E402

if "NNAC_TEST_DOMAIN_ID" not in os.environ:
    os.environ["NNAC_TEST_DOMAIN_ID"] = str(pick_domain_id())
os.environ["ROS_DOMAIN_ID"] = os.environ["NNAC_TEST_DOMAIN_ID"]

from helpers import Peer  # noqa: E402


def pytest_addoption(parser):
    parser.addoption("--run-figures", metavar="FILE", default=os.environ.get("NNAC_TEST_RUN_FIGURES") or None,
                     help="a JSON file for the speed figures of the runs the tests launch: written by this "
                          "session, read by a later `-m perf` one, whose perf tests then check those runs' "
                          "figures instead of launching the runs again (default: $NNAC_TEST_RUN_FIGURES)")


class RunFigures:
    """The speed figures of the runs a session launched (JSON-able dicts by key), kept in the
    ``--run-figures`` file if one was given, so that a later session's perf tests read them."""

    def __init__(self, path):
        self.path = Path(path) if path else None

    def _all(self) -> dict:
        return json.loads(self.path.read_text()) if self.path and self.path.is_file() else {}

    def keep(self, key: str, run, figures):
        """``run``, with ``figures(run)`` kept under ``key``."""
        if self.path:
            self.path.write_text(json.dumps({**self._all(), key: figures(run)}))
        return run

    def of(self, key: str, request, run_fixture: str, figures) -> dict:
        """The figures kept under ``key`` by an earlier session, else ``figures`` of this
        session's run (the fixture ``run_fixture``: made now if no test asked for it yet)."""
        kept = self._all().get(key)
        return kept if kept is not None else figures(request.getfixturevalue(run_fixture))


@pytest.fixture(scope="session")
def run_figures(request):
    """This session's :class:`RunFigures` (the ``--run-figures`` file, or none)."""
    return RunFigures(request.config.getoption("--run-figures"))


@pytest.fixture
def peer():
    """The test's side of the conversation with the nodes under test: a :class:`helpers.Peer`
    (``.node``, ``.executor``, ``.spin_until(pred, timeout, what)``), closed afterwards."""
    p = Peer()
    yield p
    p.close()


def _named(config, item) -> bool:
    """Whether the command line names ``item`` itself (``path::test``, with or without its
    parameters), not only its file or folder."""
    for arg in config.args:
        path, sep, rest = arg.partition("::")
        if sep and item.path == Path(config.invocation_params.dir, path).resolve():
            name = item.nodeid.partition("::")[2]
            if name == rest or name.startswith(rest + "["):
                return True
    return False


def pytest_collection_modifyitems(config, items):
    """Mark the short soak slow, and leave the perf tests out of a run that did not ask for
    them.  A ``-m "not perf"`` in addopts would not do: a user's own ``-m slow`` replaces it
    (pytest keeps the last ``-m``), and would bring the perf tests back in."""
    # the short soak (tests/network/test_soak.py: 24 s of the whole network in realtime) has
    # no mark of its own: it is given one here
    for item in items:
        if item.path.name == "test_soak.py":
            item.add_marker(pytest.mark.slow)
    if "perf" in (config.option.markexpr or ""):
        return
    keep, perf = [], []
    for item in items:
        (perf if item.get_closest_marker("perf") and not _named(config, item) else keep).append(item)
    if perf:
        config.hook.pytest_deselected(items=perf)
        items[:] = keep
