"""rosbag2 ``metadata.yaml`` (version 9, as ROS 2 Jazzy writes it) and QoS profiles.

Format facts (rosbag2 Jazzy ``rosbag2_storage/yaml.hpp`` and ``qos.cpp``):

* top key ``rosbag2_bagfile_information`` with, in order: version, storage_identifier,
  duration {nanoseconds}, starting_time {nanoseconds_since_epoch}, message_count,
  topics_with_message_count [{topic_metadata {name, type, serialization_format,
  offered_qos_profiles, type_description_hash}, message_count}], compression_format,
  compression_mode, relative_file_paths, files [{path, starting_time, duration,
  message_count}], custom_data, ros_distro.
* from version 9 ``offered_qos_profiles`` in metadata.yaml is a YAML *sequence* of
  profiles with enum names as strings (``keep_last``, ``reliable``...), while in the
  MCAP channel metadata (key ``offered_qos_profiles``) it stays a YAML *string* of the
  same sequence. Version 8 and older used a string with integer enums.
* infinite durations are written as ``sec: 9223372036, nsec: 854775807``.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from .. import interface
from .errors import BagError

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"

_INFINITE = {"sec": 9223372036, "nsec": 854775807}
_CHOICES = {
    "reliability": ("reliable", "best_effort", "system_default"),
    "durability": ("volatile", "transient_local", "system_default"),
    "history": ("keep_last", "keep_all", "system_default"),
}


def qos_profile_yaml(reliability: str = "reliable", durability: str = "volatile",
                     history: str = "keep_last", depth: int = 10) -> str:
    """One offered QoS profile as the YAML string rosbag2 Jazzy stores in MCAP channels: a
    one-element sequence in yaml-cpp block style, deadline / lifespan / liveliness lease
    infinite, liveliness automatic. The three names take the values of ``_CHOICES``;
    ``depth`` is written as given (DDS ignores it for keep_all)."""
    for key, val in (("reliability", reliability), ("durability", durability),
                     ("history", history)):
        if val not in _CHOICES[key]:
            raise ValueError(f"{key} must be one of {_CHOICES[key]}, not {val!r}")
    if int(depth) < 0:
        raise ValueError(f"depth must be >= 0, not {depth}")
    inf = f"\n    sec: {_INFINITE['sec']}\n    nsec: {_INFINITE['nsec']}"
    return (f"- history: {history}\n  depth: {int(depth)}\n  reliability: {reliability}\n"
            f"  durability: {durability}\n  deadline:{inf}\n  lifespan:{inf}\n"
            f"  liveliness: automatic\n  liveliness_lease_duration:{inf}\n"
            f"  avoid_ros_namespace_conventions: false")


#: QoS of a topic registered without one: rclpy's default profile (reliable, volatile,
#: keep_last 10).  The network's own bags declare :data:`NETWORK_QOS` instead.
DEFAULT_QOS = qos_profile_yaml()
#: what every publisher of the node network offers (:data:`nnac_ros.interface.DATA_QOS`):
#: the QoS of every topic of a recorded bag and of a simulated one alike.
NETWORK_QOS = qos_profile_yaml(*interface.DATA_QOS)
#: QoS of /clock as rclcpp::ClockQoS / rosbag2 play offer it: best effort, keep_last(1).
CLOCK_QOS = qos_profile_yaml("best_effort", "volatile", "keep_last", 1)


_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)   # libyaml when available
_Dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def qos_list(qos: str) -> list[dict[str, Any]]:
    """Parse an ``offered_qos_profiles`` YAML string into the v9 metadata.yaml sequence."""
    if not qos.strip():
        return []
    try:
        out = yaml.load(qos, Loader=_Loader)
    except yaml.YAMLError as exc:
        raise ValueError(f"offered_qos_profiles is not valid YAML: {exc}") from None
    if not isinstance(out, list):
        raise ValueError("offered_qos_profiles must be a YAML sequence of profiles")
    return out


def build_metadata(*, file_name: str, topics: list[dict[str, Any]], start_ns: int,
                   duration_ns: int, custom_data: dict[str, str] | None = None
                   ) -> dict[str, Any]:
    """Build the metadata.yaml document for a single-file MCAP bag.

    ``topics`` items: ``{name, type, qos (YAML string), type_hash, count}``.
    """
    total = sum(t["count"] for t in topics)
    return {"rosbag2_bagfile_information": {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(duration_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t["name"], "type": t["type"],
                                "serialization_format": "cdr",
                                "offered_qos_profiles": qos_list(t["qos"]),
                                "type_description_hash": t["type_hash"]},
             "message_count": t["count"]}
            for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name,
                   "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
                   "duration": {"nanoseconds": int(duration_ns)},
                   "message_count": total}],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ROS_DISTRO,
    }}


def dump_metadata(doc: dict[str, Any]) -> str:
    return yaml.dump(doc, Dumper=_Dumper, sort_keys=False, default_flow_style=False,
                     width=4096)


def write_metadata(bag_dir: Path, doc: dict[str, Any]) -> Path:
    """Atomically write ``bag_dir/metadata.yaml``."""
    path = Path(bag_dir) / METADATA_FILE
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(dump_metadata(doc), encoding="utf-8")
    os.replace(tmp, path)
    return path


def load_metadata(bag_dir: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of ``bag_dir/metadata.yaml``; BagError
    if the file is missing, not YAML, or lacks that top-level key."""
    path = Path(bag_dir) / METADATA_FILE
    try:
        doc = yaml.load(path.read_text(encoding="utf-8"), Loader=_Loader)
    except FileNotFoundError:
        raise BagError(f"{path}: no metadata.yaml in the bag directory") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise BagError(f"{path}: cannot read metadata: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("rosbag2_bagfile_information"), dict):
        raise BagError(f"{path}: missing top-level key 'rosbag2_bagfile_information'")
    return doc["rosbag2_bagfile_information"]


def metadata_topic_counts(info: dict[str, Any]) -> dict[str, int]:
    """Per-topic message counts from a loaded metadata mapping."""
    return {t["topic_metadata"]["name"]: int(t["message_count"])
            for t in info.get("topics_with_message_count") or []}
