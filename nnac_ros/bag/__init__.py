"""ROS-free rosbag2 (Jazzy, MCAP) bags over ``mcap`` and ``mcap_ros2``, with what they lack:
a writer whose bags survive a killed recorder, vectorised Message paths, rosbag2 metadata.yaml,
verification and recovery (the command line: :mod:`nnac_ros.cli.bag`). Each module imports only
those before it: ``errors`` ``_fast`` ``messages`` ``metadata`` ``_scan`` ``_mcap_writer`` ``writer``
``reader`` ``verify`` ``recover`` ``sim_bag``.
"""
from .errors import BagError
from .messages import CLOCK, DEFINITIONS, FLOAT64, TYPE_HASHES, encode_clock, encode_float64
from .metadata import CLOCK_QOS, DEFAULT_QOS, qos_profile_yaml
from .reader import BagInfo, SerializedMessages, Series, TopicStat, bag_info, read_bag, read_serialized, resolve_bag
from .recover import RecoverReport, recover_bag
from .sim_bag import write_sim_bag
from .verify import VerifyReport, verify_bag
from .writer import DEFAULT_CHUNK_SIZE, BagWriter, TopicInfo, check_bag_dir, check_output_dir

__all__ = [
    "BagError", "BagWriter", "TopicInfo", "DEFAULT_CHUNK_SIZE", "qos_profile_yaml", "DEFAULT_QOS",
    "CLOCK_QOS", "encode_float64", "encode_clock", "FLOAT64", "CLOCK", "DEFINITIONS", "TYPE_HASHES",
    "Series", "TopicStat", "BagInfo", "read_bag", "bag_info", "resolve_bag", "VerifyReport",
    "RecoverReport", "verify_bag", "recover_bag", "write_sim_bag", "check_bag_dir",
    "check_output_dir", "SerializedMessages", "read_serialized",
]
