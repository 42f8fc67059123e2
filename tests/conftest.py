"""Every test process runs with localhost-only DDS discovery and a ROS_DOMAIN_ID of its
own, set before anything can create a ROS context."""
import os
import sys
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
if os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] != "LOCALHOST":
    raise RuntimeError("tests must run with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nnac_ros.ros.env import pick_domain_id  # noqa: E402

if "NNAC_TEST_DOMAIN_ID" not in os.environ:
    os.environ["NNAC_TEST_DOMAIN_ID"] = str(pick_domain_id())
os.environ["ROS_DOMAIN_ID"] = os.environ["NNAC_TEST_DOMAIN_ID"]
