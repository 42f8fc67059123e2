"""Every test process runs with localhost-only DDS discovery and a ROS_DOMAIN_ID of its
own, set before anything can create a ROS context.

Fixtures: ``peer``, the test's own ROS node in a private context (tests/helpers.py).
Marker: ``slow`` (pyproject.toml) on every test that starts ROS node processes or runs
long; ``pytest -m "not slow"`` runs the rest (core, bag, CLI) without ROS."""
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
ROOT = Path(__file__).resolve().parents[1]
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != ROOT] + [str(ROOT)]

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


def pytest_collection_modifyitems(items):
    # the short soak (tests/test_soak.py: 24 s of the whole network in realtime) has no
    # mark of its own: it is given one here
    for item in items:
        if item.path.name == "test_soak.py":
            item.add_marker(pytest.mark.slow)
