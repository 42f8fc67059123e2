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
it names the test itself."""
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
