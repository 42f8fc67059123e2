"""Rebuild a whole bag from a damaged one (:func:`recover_bag`), e.g. after SIGKILL: all
readable before the first bad byte, into a new bag with fresh metadata; the report says
what was kept and, when the damaged bag had a metadata.yaml, what was lost."""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from . import messages
from ._scan import Scan, scan
from .errors import BagError
from .metadata import DEFAULT_QOS, metadata_topic_counts
from .verify import open_bag
from .writer import BagWriter, TopicInfo

__all__ = ["RecoverReport", "recover_bag"]


@dataclass
class RecoverReport:
    """Result of :func:`recover_bag`: the new, whole bag ``out``; messages per topic
    recovered, expected (the damaged bag's metadata.yaml) and lost (None, and
    ``lost_total`` ``'unknown'``, without one); the chunks kept whole (CRC checked); the
    messages of the truncated chunk, which is not recovered (None when none was cut or
    its header is cut too): exact if ``partial_chunk_exact`` (records of one size: the
    chunk header's uncompressed size tells), else those of its still-decompressible
    prefix (a lower bound); and where and why reading stopped in each damaged file."""

    out: Path
    recovered: dict[str, int]
    recovered_total: int
    expected: dict[str, int] | None
    lost: dict[str, int] | None
    lost_total: int | Literal["unknown"]
    complete_chunks: int
    partial_chunk_messages: int | None
    partial_chunk_exact: bool
    stop_reasons: list[str]

    def __str__(self) -> str:
        lines = [f"recovered {self.recovered_total} messages into {self.out} "
                 f"({self.complete_chunks} complete chunks); lost: {self.lost_total}"]
        n = self.partial_chunk_messages
        if n is not None and not self.partial_chunk_exact and n == 0:
            lines.append("  a truncated chunk (not recovered): how many messages it held cannot be told from "
                         "what is left of it")
        elif n is not None:
            how = "" if self.partial_chunk_exact else "at least "
            lines.append(f"  truncated chunk held {how}{n} messages (not recovered)")
        lines += [f"  stopped: {r}" for r in self.stop_reasons]
        return "\n".join(lines)


def _qos_string(qos: Any) -> str:
    """metadata.yaml v9 QoS sequence (or v8 string) back to the MCAP YAML string."""
    if isinstance(qos, str):
        return qos
    if not qos:
        return ""
    return yaml.safe_dump(qos, sort_keys=False, default_flow_style=False).strip()


def _copy(s: Scan, w: BagWriter, topics: dict[str, TopicInfo]) -> None:
    """Write the messages of scan ``s`` whose topics are in ``topics``, those of a block
    that share one payload size (every Float64 and Clock message) as one vectorised write."""
    names = sorted({ch.topic for ch in s.channels.values() if ch.topic in topics})
    for b, idx in zip(s.blocks, s.topic_positions({t: i for i, t in enumerate(names)})):
        keep = np.flatnonzero(idx >= 0)
        payloads = b.payload_array(keep)
        if payloads is not None:
            w.write_many(names, idx[keep], b.log_time[keep], b.publish_time[keep], payloads)
        else:
            for i in keep.tolist():
                w.write(names[idx[i]], b.payload(i), int(b.log_time[i]), int(b.publish_time[i]))


def recover_bag(path: str | os.PathLike, out: str | os.PathLike | None = None
                ) -> RecoverReport:
    """Rebuild a whole bag from a damaged (e.g. SIGKILLed, truncated) one.

    Every record of ``path`` (a bag directory or ``.mcap`` file) is read in order up to
    the first bad byte; all messages of every complete chunk whose CRC matches, and every
    complete un-chunked Message record, are written in file order to a new bag ``out``
    (default ``<path>_recovered``, for a file without its ``.mcap``; it must not exist or
    be empty) with fresh metadata. BagError if ``path`` is missing, no file starts with an
    MCAP header, or ``out`` exists.
    """
    p = Path(path)
    bag_dir, files, info, _ = open_bag(p)
    if out is None:
        base = bag_dir if bag_dir is not None and p.is_dir() else p.with_suffix("")
        out = Path(f"{base}_recovered")
    scans = [scan(f) for f in files if f.exists()]
    if not any(s.profile is not None for s in scans):
        raise BagError(f"{p}: no readable MCAP header in {[str(f) for f in files]}; "
                       f"nothing to recover")
    topics: dict[str, TopicInfo] = {}
    for s in scans:
        for ch in s.channels.values():
            sch = s.schemas.get(ch.schema_id)
            if sch is not None and ch.topic not in topics:
                topics[ch.topic] = TopicInfo(
                    ch.topic, sch.name, ch.metadata.get("offered_qos_profiles", DEFAULT_QOS),
                    sch.data.decode("utf-8", "replace"), ch.metadata.get("topic_type_hash", ""))
    for t in (info or {}).get("topics_with_message_count") or []:   # channel records lost
        tm = t.get("topic_metadata") or {}
        name = tm.get("name")
        if name is not None and name not in topics and tm.get("type") in messages.DEFINITIONS:
            topics[name] = TopicInfo(name, tm["type"], _qos_string(tm.get(
                "offered_qos_profiles")) or DEFAULT_QOS, None, tm.get("type_description_hash"))
    custom = dict((info or {}).get("custom_data") or {})
    custom["nnac.recovered_from"] = str(p)
    with BagWriter(out, topics.values(), custom_data=custom) as w:
        for s in scans:
            _copy(s, w, topics)
    recovered = w.counts
    expected = metadata_topic_counts(info) if info is not None else None
    lost = None if expected is None else {t: expected.get(t, 0) - recovered.get(t, 0)
                                          for t in sorted(set(expected) | set(recovered))}
    partial = [s.partial_chunk_messages for s in scans if s.partial_chunk_messages is not None]
    return RecoverReport(
        out=Path(out), recovered=recovered, recovered_total=sum(recovered.values()),
        expected=expected, lost=lost, lost_total="unknown" if lost is None else sum(lost.values()),
        complete_chunks=sum(len(s.chunks) for s in scans),
        partial_chunk_messages=sum(partial) if partial else None,
        partial_chunk_exact=bool(partial) and all(
            s.partial_chunk_exact for s in scans if s.partial_chunk_messages is not None),
        stop_reasons=[f"{s.path}: {s.stop_reason}" for s in scans if not s.whole])
