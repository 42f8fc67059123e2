"""ROS-free rosbag2 (Jazzy, MCAP storage) bag library for nnac_ros.

Writes bags that ``ros2 bag`` and ``rosbags`` read, reads Float64 / Clock topics into
numpy arrays fast, verifies that a bag is whole and recovers truncated bags.
Dependencies: numpy, mcap, mcap-ros2-support, zstandard, PyYAML. Never imports rclpy.

>>> from nnac_ros.bag import BagWriter, TopicInfo, read_bag, verify_bag  # doctest: +SKIP
"""
from ._mcap import BagError
from .messages import (CDR_FLOAT64_HEADER, CDR_LE_HEADER, CLOCK, DEFINITIONS, FLOAT64,
                       TYPE_HASHES, encode_clock, encode_float64)
from .metadata import CLOCK_QOS, DEFAULT_QOS, qos_profile_yaml
from .reader import BagInfo, Series, TopicStat, bag_info, read_bag, resolve_bag
from .sim_bag import write_sim_bag
from .verify import RecoverReport, VerifyReport, recover_bag, verify_bag
from .writer import DEFAULT_CHUNK_SIZE, BagWriter, TopicInfo

__all__ = [
    "BagError", "BagWriter", "TopicInfo", "DEFAULT_CHUNK_SIZE", "qos_profile_yaml",
    "DEFAULT_QOS", "CLOCK_QOS", "CDR_FLOAT64_HEADER", "CDR_LE_HEADER", "encode_float64",
    "encode_clock", "FLOAT64", "CLOCK", "DEFINITIONS", "TYPE_HASHES",
    "Series", "TopicStat", "BagInfo", "read_bag", "bag_info", "resolve_bag",
    "VerifyReport", "RecoverReport", "verify_bag", "recover_bag", "write_sim_bag",
]
