"""ROS-free rosbag2 (Jazzy, MCAP storage) bag library for nnac_ros.

Writes bags that ``ros2 bag`` and ``rosbags`` read, reads Float64 / Clock topics into
numpy arrays fast, reads any topic's serialized messages, verifies that a bag is whole
and recovers truncated bags. Built on the ``mcap`` package's records, opcodes, readers
and CRC checks; only Message records are packed and scanned by hand, vectorised
(``_fast.py`` says why, with measurements). No command line here (``nnac bag`` is
:mod:`nnac_ros.bag_cli`). Dependencies: numpy, mcap, mcap-ros2-support, zstandard,
PyYAML. Never imports rclpy.

One concern per module, each importing only the ones before it:
``errors`` · ``_fast`` (vectorised Message records) · ``_mcap`` (mcap records, chunks,
summary) · ``messages`` (types, CDR) · ``metadata`` (metadata.yaml, QoS) · ``outdir``
(can a bag be made here?) · ``_scan`` (truncation-tolerant scan) · ``_mcap_writer`` ·
``writer`` (:class:`BagWriter`) · ``reader`` (:func:`read_bag`, :func:`bag_info`) ·
``serialized`` · ``verify`` · ``recover`` · ``sim_bag``.

>>> from nnac_ros.bag import BagWriter, TopicInfo, read_bag, verify_bag  # doctest: +SKIP
"""
from .errors import BagError
from .messages import (CDR_FLOAT64_HEADER, CDR_LE_HEADER, CLOCK, DEFINITIONS, FLOAT64,
                       TYPE_HASHES, encode_clock, encode_float64)
from .metadata import CLOCK_QOS, DEFAULT_QOS, qos_profile_yaml
from .outdir import check_bag_dir, check_output_dir
from .reader import (BagInfo, SerializedMessages, Series, TopicStat, bag_info, read_bag,
                     read_serialized, resolve_bag)
from .recover import RecoverReport, recover_bag
from .sim_bag import write_sim_bag
from .verify import VerifyReport, verify_bag
from .writer import DEFAULT_CHUNK_SIZE, BagWriter, TopicInfo

__all__ = [
    "BagError", "BagWriter", "TopicInfo", "DEFAULT_CHUNK_SIZE", "qos_profile_yaml",
    "DEFAULT_QOS", "CLOCK_QOS", "CDR_FLOAT64_HEADER", "CDR_LE_HEADER", "encode_float64",
    "encode_clock", "FLOAT64", "CLOCK", "DEFINITIONS", "TYPE_HASHES",
    "Series", "TopicStat", "BagInfo", "read_bag", "bag_info", "resolve_bag",
    "VerifyReport", "RecoverReport", "verify_bag", "recover_bag", "write_sim_bag",
    "check_bag_dir", "check_output_dir", "SerializedMessages", "read_serialized",
]
