"""ROS-free rosbag2 (Jazzy, MCAP storage) bag library for nnac_ros, over ``mcap`` and
``mcap_ros2``, with what they lack: a writer whose bags survive a killed recorder,
vectorised Message paths (``_fast``), rosbag2 metadata.yaml, verification and recovery
of damaged bags. No command line here (``nnac bag`` is :mod:`nnac_ros.bag_cli`); never
imports rclpy.

Modules, each importing only the ones before it: ``errors`` · ``_fast`` (Message
records, vectorised) · ``messages`` (types, CDR) · ``metadata`` (metadata.yaml, QoS) ·
``_scan`` (an MCAP file record by record, truncation-tolerant) ·
``_mcap_writer`` · ``writer`` (:class:`BagWriter`) · ``reader`` (:func:`read_bag`,
:func:`read_serialized`, :func:`bag_info`) · ``verify`` · ``recover`` · ``sim_bag``.
"""
from .errors import BagError
from .messages import CLOCK, DEFINITIONS, FLOAT64, TYPE_HASHES, encode_clock, encode_float64
from .metadata import CLOCK_QOS, DEFAULT_QOS, qos_profile_yaml
from .reader import (BagInfo, SerializedMessages, Series, TopicStat, bag_info, read_bag,
                     read_serialized, resolve_bag)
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
