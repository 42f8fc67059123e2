"""Write rosbag2 (ROS 2 Jazzy, storage ``mcap``) bags without ROS; say beforehand
(:func:`check_bag_dir`, :func:`check_output_dir`) whether one can be made at a path.

A bag is a directory ``NAME/`` holding ``NAME_0.mcap`` and ``metadata.yaml``, the layout
``ros2 bag record -s mcap`` produces, so ``ros2 bag info/play`` and ``rosbags`` read it.
The MCAP file (:mod:`nnac_ros.bag._mcap_writer`) has profile ``ros2``, one Schema per
type (``ros2msg``), one Channel per topic (message encoding ``cdr``, metadata
``offered_qos_profiles`` and ``topic_type_hash`` as rosbag2_storage_mcap writes them),
zstd chunks with CRCs and message indexes, a ``rosbag2`` Metadata record, and a summary.

Chunks hold 256 KiB (uncompressed) by default and are written when full or on
:meth:`BagWriter.flush`: a SIGKILLed recorder loses at most the open chunk (~6,100
Float64 messages). zstd on 256 KiB already compresses close to its asymptotic ratio;
larger chunks (rosbag2's default is 768 KiB) would only widen the loss window.
"""
from __future__ import annotations

import os
import threading
from collections.abc import Iterable, Mapping, Sequence
from importlib.metadata import version
from pathlib import Path
from typing import NamedTuple

import numpy as np

from . import messages
from ._mcap_writer import McapFileWriter
from .errors import BagError
from .metadata import DEFAULT_QOS, build_metadata, dump_metadata, qos_list, write_metadata

__all__ = ["TopicInfo", "BagWriter", "DEFAULT_CHUNK_SIZE", "check_bag_dir", "check_output_dir"]

DEFAULT_CHUNK_SIZE = 256 * 1024


class TopicInfo(NamedTuple):
    """A topic to record: name, ROS type (``std_msgs/msg/Float64``), ``offered_qos_profiles``
    as a YAML string (:func:`~nnac_ros.bag.qos_profile_yaml`), the ``ros2msg`` schema text
    and the RIHS01 type hash (both None for the types of :data:`~nnac_ros.bag.DEFINITIONS`,
    which are looked up; an unknown hash is '')."""

    name: str
    type: str
    qos: str = DEFAULT_QOS
    definition: str | None = None
    type_hash: str | None = None

    @classmethod
    def float64(cls, name: str, qos: str = DEFAULT_QOS) -> "TopicInfo":
        """A ``std_msgs/msg/Float64`` topic."""
        return cls(name, messages.FLOAT64, qos)


def check_bag_dir(path: str | os.PathLike) -> None:
    """Check, without creating anything, that a bag directory can be made at ``path``:
    BagError if it exists and is not an empty directory, an existing ancestor is a file,
    or the nearest existing directory is not writable."""
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise BagError(f"{path}: exists and is not a directory")
        if any(path.iterdir()):
            raise BagError(f"{path}: bag directory exists and is not empty")
        probe = path
    else:
        probe = path.parent
        while not probe.exists():
            probe = probe.parent
        if not probe.is_dir():
            raise BagError(f"{path}: {probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise BagError(f"{path}: directory {probe} is not writable")


def check_output_dir(path: str | os.PathLike) -> None:
    """Fail early (ValueError ``recorder: cannot record to PATH: why``) when the recorder
    cannot create a bag at ``path``: :func:`check_bag_dir`, then the directory is really
    created and a probe file written, and all this check created is removed again (a
    read-only file system or a full quota shows only when writing)."""
    p, created = Path(path), []
    try:
        check_bag_dir(p)
        created = [q for q in (p, *p.parents) if not q.exists()]     # deepest first
        p.mkdir(parents=True, exist_ok=True)
        (p / ".nnac_write_probe").write_bytes(b"")
        (p / ".nnac_write_probe").unlink()
    except (BagError, OSError) as exc:
        why = exc.strerror or exc if isinstance(exc, OSError) else exc
        raise BagError(f"recorder: cannot record to {path}: {why}") from None
    finally:
        for d in created:
            try:
                os.rmdir(d)
            except OSError:
                pass


def _times(t: np.ndarray, what: str) -> np.ndarray:
    t = np.asarray(t)
    if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer) or (len(t) and t.min() < 0):
        raise ValueError(f"{what} must be a 1-D integer array of nanoseconds >= 0")
    return t.astype(np.int64, copy=False)


class BagWriter:
    """Write a rosbag2 MCAP bag directory; thread-safe.

    Parameters
    ----------
    path_dir : str or Path
        Bag directory to create; it may exist only if empty. Checked (writable, not a
        file) before anything is created, else :class:`BagError`.
    topics : iterable of TopicInfo
        Topics known at the start; more can be added with :meth:`add_topic`.
    chunk_size : int
        Uncompressed chunk size in bytes (default 256 KiB; see module doc).
    compression : {'zstd', None}
    custom_data : mapping of str to str, optional
        Written to metadata.yaml ``custom_data`` (the dict can change until :meth:`close`).
    """

    def __init__(self, path_dir: str | os.PathLike, topics: Iterable[TopicInfo] = (), *,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, compression: str | None = "zstd",
                 custom_data: Mapping[str, str] | None = None) -> None:
        self.path = Path(path_dir)
        check_bag_dir(self.path)
        if chunk_size < 1024:
            raise ValueError(f"chunk_size must be >= 1024 bytes, not {chunk_size}")
        if compression not in ("zstd", None, ""):
            raise ValueError(f"compression must be 'zstd' or None, not {compression!r}")
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.file_path = self.path / f"{self.path.name}_0.mcap"
        created = not self.path.exists()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.file_path, "xb")
        except OSError as exc:
            raise BagError(f"{self.path}: cannot create bag: {exc.strerror or exc}") from None
        self._lock = threading.Lock()
        self._topics: dict[str, tuple[TopicInfo, int]] = {}
        self._schemas: dict[str, int] = {}
        self._closed = False
        try:
            self._w = McapFileWriter(self._fh, profile="ros2", chunk_size=chunk_size,
                                     library=f"nnac_ros.bag (mcap-python {version('mcap')} records)",
                                     compression=compression or "")
            for t in topics:
                self.add_topic(t)
        except BaseException:  # leave nothing half-made behind
            self._fh.close()
            self.file_path.unlink(missing_ok=True)
            if created:
                self.path.rmdir()
            raise

    def add_topic(self, info: TopicInfo) -> None:
        """Register a topic (idempotent for an identical name and type); BagError if the
        name has another type, the type's definition is unknown and not given, or the
        QoS string is not valid YAML."""
        with self._lock:
            self._ensure_open()
            old = self._topics.get(info.name)
            if old is not None:
                if old[0].type != info.type:
                    raise BagError(f"{self.file_path}: topic {info.name} already registered "
                                   f"as {old[0].type}, not {info.type}")
                return
            definition = messages.DEFINITIONS.get(info.type) if info.definition is None else info.definition
            if definition is None:
                raise BagError(f"{self.file_path}: no message definition known for type "
                               f"{info.type} (topic {info.name}); pass TopicInfo(definition=...)")
            try:
                qos_list(info.qos)
            except ValueError as exc:
                raise BagError(f"{self.file_path}: topic {info.name}: {exc}") from None
            type_hash = messages.TYPE_HASHES.get(info.type, "") if info.type_hash is None else info.type_hash
            info = info._replace(definition=definition, type_hash=type_hash)
            sid = self._schemas.get(info.type)
            if sid is None:
                encoding = "ros2idl" if definition.startswith("=" * 80 + "\nIDL: ") else "ros2msg"
                sid = self._schemas[info.type] = self._w.add_schema(
                    info.type, encoding, definition.encode())
            cid = self._w.add_channel(info.name, sid, "cdr", {
                "offered_qos_profiles": info.qos, "topic_type_hash": type_hash})
            self._topics[info.name] = (info, cid)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far per topic."""
        return {name: self._w.counts[cid] for name, (_, cid) in self._topics.items()}

    def _ensure_open(self) -> None:
        if self._closed:
            raise BagError(f"{self.file_path}: bag is closed")

    def _channel(self, topic: str, msgtype: str | None = None) -> int:
        try:
            info, cid = self._topics[topic]
        except KeyError:
            raise BagError(f"{self.file_path}: topic {topic} is not registered "
                           f"(call add_topic first)") from None
        if msgtype is not None and info.type != msgtype:
            raise BagError(f"{self.file_path}: topic {topic} has type {info.type}, not {msgtype}")
        return cid

    def write(self, topic: str, cdr_bytes: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, *, msgtype: str | None = None) -> None:
        """Write one serialized (CDR) message to a registered topic: ``cdr_bytes``
        including its 4-byte encapsulation header, ``log_time_ns`` (rosbag2
        ``recv_timestamp``) and ``publish_time_ns`` (``send_timestamp``, default the log
        time) in ns >= 0; with ``msgtype``, BagError unless the topic has that type."""
        pub = log_time_ns if publish_time_ns is None else publish_time_ns
        if log_time_ns < 0 or pub < 0:
            raise ValueError(f"message times must be >= 0 ns (topic {topic})")
        with self._lock:
            self._ensure_open()
            self._w.add_message(self._channel(topic, msgtype), int(log_time_ns), int(pub),
                                bytes(cdr_bytes))

    def write_float64(self, topic: str, value: float, log_time_ns: int) -> None:
        """Write one ``std_msgs/msg/Float64`` message (publish time = log time)."""
        self.write(topic, messages.encode_float64(value), log_time_ns, msgtype=messages.FLOAT64)

    def write_many(self, topics: Sequence[str], index: np.ndarray, log_time_ns: np.ndarray,
                   publish_time_ns: np.ndarray, payloads: np.ndarray) -> None:
        """Write many serialized messages whose payloads all have one size (vectorised), in
        the order given: message ``i`` to ``topics[index[i]]`` (registered topics) with
        times in ns >= 0 and payload ``payloads[i]`` (1-D, of a void dtype ``V<size>``,
        e.g. from :func:`~nnac_ros.bag.messages.encode_float64_array`)."""
        log_t = _times(log_time_ns, "log_time_ns")
        pub_t = _times(publish_time_ns, "publish_time_ns")
        index, p = np.asarray(index), np.asarray(payloads)
        if not (len(index) == len(log_t) == len(pub_t) == len(p)) or p.ndim != 1 \
                or p.dtype.kind != "V":
            raise ValueError("write_many: index, times and payloads must be 1-D of one length, "
                             "payloads of a void dtype V<size>")
        with self._lock:
            self._ensure_open()
            cids = np.asarray([self._channel(t) for t in topics], dtype=np.uint16)
            if len(index):
                self._w.add_fixed(cids[index], log_t, pub_t, p)

    def flush(self, fsync: bool = False) -> None:
        """Write the open chunk to disk (so a killed process loses nothing before it);
        with ``fsync`` also ``os.fsync`` the file (survives power loss too)."""
        with self._lock:
            if not self._closed:
                self._w.flush(fsync)

    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write metadata.yaml. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            w = self._w
            w.close_chunk()
            start, end = w.t_min or 0, w.t_max or 0
            doc = build_metadata(
                file_name=self.file_path.name, start_ns=start, duration_ns=end - start,
                custom_data=self.custom_data,
                topics=[{"name": t.name, "type": t.type, "qos": t.qos, "type_hash": t.type_hash,
                         "count": w.counts[cid]} for t, cid in self._topics.values()])
            try:
                w.add_metadata("rosbag2", {"serialized_metadata": dump_metadata(
                    doc["rosbag2_bagfile_information"])})
                w.finish()
            finally:
                self._fh.close()
            write_metadata(self.path, doc)

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
