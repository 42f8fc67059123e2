"""The runs that tests of several modules here read, each launched once per session."""
import os

import pytest


@pytest.fixture(scope="session")
def diverged_linear_run(tmp_path_factory):
    """The linear scenario in lockstep to its divergence at t = 1.34 s, recorded: the
    :class:`~nnac_ros.ros.launch.LaunchResult` that the fault tests (the report and the
    bag: test_faults.py) and the diagnostics' worst levels (test_diagnostics.py) read."""
    from nnac_ros.core import Scenario
    from nnac_ros.ros.launch import Launcher
    return Launcher(Scenario.load("linear"), "lockstep", None, bag=str(tmp_path_factory.mktemp("linear") / "bag"),
                    domain_id=int(os.environ["ROS_DOMAIN_ID"])).run()
