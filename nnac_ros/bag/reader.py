"""Read rosbag2 MCAP bags without ROS: Float64, Clock and record (Float64MultiArray)
topics into numpy arrays (:func:`read_bag`: each chunk decompressed once, channel, times
and payloads gathered columnwise by :mod:`nnac_ros.bag._fast`, payloads of an unusual
layout decoded by ``mcap_ros2``), any topic as serialized messages and what a bag holds
(:func:`read_serialized`, :func:`bag_info`: through ``mcap``).
"""
from __future__ import annotations

import io
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

from . import messages
from ._fast import MESSAGE_PREFIX
from ._scan import PARSE_ERRORS, Scan, read_bytes, read_footer, scan
from .errors import BagError
from .metadata import METADATA_FILE, load_metadata

__all__ = ["Series", "TopicStat", "BagInfo", "SerializedMessages", "read_bag", "bag_info",
           "read_serialized", "resolve_bag"]

_SUPPORTED = (messages.FLOAT64, messages.CLOCK, messages.FLOAT64_ARRAY)


class Series(NamedTuple):
    """One topic's samples in log-time order: log (receive) times in ns (int64), and the
    values (float64): ``data`` of Float64 topics, the clock in seconds of Clock topics,
    shape ``(m, len(fields))`` for record topics (Float64MultiArray, one dimension whose
    label names the ``fields``; ``()`` for the others)."""

    log_time_ns: np.ndarray
    values: np.ndarray
    fields: tuple = ()

    def field(self, name: str) -> np.ndarray:
        """One field of a record topic, as a 1-D array."""
        if name not in self.fields:
            raise KeyError(f"record has no field {name!r}; it has {list(self.fields)}")
        return self.values[:, self.fields.index(name)]


class TopicStat(NamedTuple):
    type: str
    count: int


@dataclass
class BagInfo:
    """What a bag's MCAP file(s) contain: ``start_ns``, ``end_ns`` and ``duration_ns`` are
    the min / max log time and their difference (0 for an empty bag); ``from_summary``
    is False when a file had no readable summary and was scanned."""

    path: Path
    files: list[Path]
    topics: dict[str, TopicStat]
    message_count: int
    start_ns: int
    end_ns: int
    duration_ns: int
    from_summary: bool


class SerializedMessages(NamedTuple):
    """Messages of a bag in log-time order (file order among equal times): ``topic_index``
    indexes ``names`` (the topics read, sorted); ``payloads`` are the CDR bytes."""

    names: list[str]
    log_time_ns: np.ndarray
    topic_index: np.ndarray
    payloads: list[bytes]


def resolve_bag(path: str | os.PathLike) -> tuple[Path | None, list[Path], dict | None]:
    """``(bag_dir, files, metadata)`` of a bag directory (its metadata.yaml lists the
    files; without one, every ``*.mcap`` inside in name order) or of one ``.mcap`` file
    (``bag_dir`` None outside a bag directory); ``metadata`` is the
    ``rosbag2_bagfile_information`` mapping if a metadata.yaml applies, else None."""
    p = Path(path)
    if p.is_dir():
        if (p / METADATA_FILE).exists():
            info = load_metadata(p)
            rel = info.get("relative_file_paths")
            if not isinstance(rel, list) or not rel:
                raise BagError(f"{p / METADATA_FILE}: relative_file_paths is missing or empty")
            return p, [p / Path(str(r)).name for r in rel], info
        files = sorted(p.glob("*.mcap"))
        if not files:
            raise BagError(f"{p}: no metadata.yaml and no .mcap file in the directory")
        return p, files, None
    if not p.exists():
        raise BagError(f"{p}: no such bag directory or file")
    try:   # a file of a bag directory, if its metadata.yaml lists it
        info = load_metadata(p.parent) if (p.parent / METADATA_FILE).exists() else {}
        if p.name in [Path(str(r)).name for r in info.get("relative_file_paths") or []]:
            return p.parent, [p], info
    except BagError:
        pass
    return None, [p], None


def _not_whole(path: Path, why: str) -> BagError:
    return BagError(f"{path}: {why}; the bag is not whole (run `nnac bag recover {path}` first)")


def _decode_generic(sch, payloads: list[bytes], msgtype: str):
    """``(fields, values)`` of payloads that the vectorised decoders refuse, by mcap_ros2."""
    from mcap_ros2.decoder import DecoderFactory

    dec = DecoderFactory().decoder_for("cdr", sch)
    msgs = [dec(p) for p in payloads]
    if msgtype == messages.FLOAT64:
        return (), np.array([msg.data for msg in msgs], np.float64)
    if msgtype == messages.CLOCK:
        return (), np.array([msg.clock.sec + msg.clock.nanosec / 1e9 for msg in msgs], np.float64)
    layouts = {(tuple(d.label for d in msg.layout.dim), len(msg.data)) for msg in msgs}
    (labels, size), = layouts if len(layouts) == 1 else [((), -1)]
    fields = tuple(labels[0].split(",")) if len(labels) == 1 else ()
    if len(fields) != size:
        raise ValueError("record messages of one topic must share one dimension, its label "
                         "naming each value")
    return fields, np.array([list(msg.data) for msg in msgs], np.float64).reshape(len(msgs), size)


def _decode(s: Scan, cid: int, typ: str, block) -> tuple:
    """``(log_time, values, fields)`` of channel ``cid``'s messages in one block: 12-byte
    Float64 / Clock payloads and one-layout records as numpy views, others by mcap_ros2."""
    sel = np.flatnonzero(block.channel == cid)
    offs, lens = block.offsets[sel] + MESSAGE_PREFIX, block.length[sel]
    u8 = np.frombuffer(block.buf, np.uint8)
    topic = s.channels[cid].topic
    try:
        if typ != messages.FLOAT64_ARRAY and (lens == 12).all():
            valid, vals = messages.decode_fixed(u8, offs, typ)
            if not valid.all():
                raise ValueError("payload is not plain CDR (encapsulation header not 00 00 / 00 01)"
                                 " or a Clock nanosec >= 1e9")
            return block.log_time[sel], vals, ()
        if typ == messages.FLOAT64_ARRAY:
            try:
                fields, vals = messages.decode_records(u8, offs, lens)
                return block.log_time[sel], vals, fields
            except ValueError:   # not one layout: message by message
                pass
        pl = [block.buf[o:o + n] for o, n in zip(offs.tolist(), lens.tolist())]
        fields, vals = _decode_generic(s.schemas[s.channels[cid].schema_id], pl, typ)
        return block.log_time[sel], vals, fields
    except Exception as exc:  # mcap_ros2 raises assorted errors
        raise BagError(f"{s.path}: {topic}: {typ} message cannot be decoded: {exc}") from None


def read_bag(path: str | os.PathLike, topics: Iterable[str] | None = None
             ) -> dict[str, Series]:
    """Read the Float64, Clock and record topics of a bag (directory or ``.mcap`` file)
    into numpy arrays: topic -> :class:`Series`, sorted by log time (stable), empty arrays
    for a topic without messages. ``topics`` defaults to every topic of those types.

    Raises
    ------
    BagError
        If the bag is missing, not whole (truncated / corrupt), a requested topic is
        absent or of an unsupported type, or a message cannot be decoded.
    """
    _, files, _ = resolve_bag(path)
    wanted = None if topics is None else set(topics)
    parts: dict[str, list[tuple]] = {}
    seen: dict[str, str] = {}
    for f in files:
        s = scan(f)
        if not s.whole:
            raise _not_whole(f, s.stop_reason)
        if s.profile != "ros2":
            raise BagError(f"{f}: MCAP profile is {s.profile!r}, expected 'ros2'")
        chans = {}
        for cid in s.channels:
            topic, typ = s.topic_type(cid)
            seen[topic] = typ
            if typ in _SUPPORTED and (wanted is None or topic in wanted):
                chans[cid] = (topic, typ)
                parts.setdefault(topic, [])
        for block in s.blocks:
            for cid in np.unique(block.channel).tolist():
                if cid in chans:
                    parts[chans[cid][0]].append(_decode(s, cid, chans[cid][1], block))
    if wanted is not None:
        missing = sorted(wanted - set(seen))
        if missing:
            raise BagError(f"{path}: topics not in bag: {missing}; bag has {sorted(seen)}")
        bad = sorted(t for t in wanted if seen[t] not in _SUPPORTED)
        if bad:
            raise BagError(f"{path}: read_bag decodes only {list(_SUPPORTED)}; "
                           + ", ".join(f"{t} is {seen[t]}" for t in bad))
    out: dict[str, Series] = {}
    for topic, chunks in parts.items():
        fields = {c[2] for c in chunks}
        if len(fields) > 1:
            raise BagError(f"{path}: {topic}: record messages with different fields {sorted(fields)}")
        fields = fields.pop() if fields else ()
        if chunks:
            t = np.concatenate([c[0] for c in chunks])
            v = np.concatenate([c[1] for c in chunks])
            if len(t) > 1 and (np.diff(t) < 0).any():
                order = np.argsort(t, kind="stable")
                t, v = t[order], v[order]
        else:
            t = np.zeros(0, np.int64)
            v = np.zeros((0, 0) if seen[topic] == messages.FLOAT64_ARRAY else 0, np.float64)
        out[topic] = Series(t, v, fields)
    return out


def read_serialized(path: str | os.PathLike, topics: Iterable[str] | None = None
                    ) -> SerializedMessages:
    """The serialized messages of ``topics`` (default: every topic; those the bag lacks are
    ignored) of a whole bag, read by ``mcap``'s stream reader, which checks every CRC.
    Nothing is deserialised, so every message type works (``nnac play``). BagError if the
    bag is missing, unreadable or not whole."""
    _, files, _ = resolve_bag(path)
    rows: list[tuple[int, str, bytes]] = []
    names: set[str] = set()
    for f in files:
        topic_of: dict[int, str] = {}
        try:
            for r in StreamReader(io.BytesIO(read_bytes(f)), validate_crcs=True).records:
                if isinstance(r, Channel):
                    topic_of[r.id] = r.topic
                elif isinstance(r, Message):
                    rows.append((r.log_time, topic_of[r.channel_id], r.data))
        except (*PARSE_ERRORS, KeyError) as exc:
            raise _not_whole(f, f"{type(exc).__name__}: {exc}") from None
        names |= set(topic_of.values())
    names = sorted(names if topics is None else names & set(topics))
    pos = {t: i for i, t in enumerate(names)}
    rows = sorted((r for r in rows if r[1] in pos), key=lambda r: r[0])   # stable
    return SerializedMessages(names, np.array([r[0] for r in rows], np.int64),
                              np.array([pos[r[1]] for r in rows], np.int64), [r[2] for r in rows])


def bag_info(path: str | os.PathLike) -> BagInfo:
    """Topics, types, counts, start and duration of a bag, from its MCAP file(s).

    Uses each file's summary (statistics, channels, schemas) when present and falls
    back to a scan otherwise, so it also works on a truncated file (it then reports
    what is readable).
    """
    _, files, _ = resolve_bag(path)
    topics: dict[str, TopicStat] = {}
    lo, hi, from_summary = None, None, True
    for f in files:
        buf = read_bytes(f)
        try:
            summ = make_reader(io.BytesIO(buf)).get_summary() if read_footer(buf) else None
        except Exception:  # a damaged summary (mcap raises assorted errors): scan instead
            summ = None
        if summ is not None and summ.statistics is not None:
            st = summ.statistics
            chans = {cid: (c.topic, summ.schemas[c.schema_id].name if c.schema_id in summ.schemas
                           else "") for cid, c in summ.channels.items()}
            counts, span = st.channel_message_counts, (st.message_start_time, st.message_end_time)
            count = st.message_count
        else:
            from_summary = False
            s = scan(f, buf)
            chans = {cid: s.topic_type(cid) for cid in s.channels}
            counts, span = s.channel_counts(), s.time_range() or (0, 0)
            count = sum(counts.values())
        for cid, (topic, typ) in chans.items():
            prev = topics.get(topic, TopicStat(typ, 0))
            topics[topic] = TopicStat(typ, prev.count + counts.get(cid, 0))
        if count:
            lo = span[0] if lo is None else min(lo, span[0])
            hi = span[1] if hi is None else max(hi, span[1])
    start, end = (lo, hi) if lo is not None else (0, 0)
    return BagInfo(Path(path), files, topics, sum(t.count for t in topics.values()),
                   start, end, end - start, from_summary)
