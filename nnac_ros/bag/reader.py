"""Read Float64, Clock and record (Float64MultiArray) series out of rosbag2 MCAP bags,
fast and without ROS.

The reader parses chunks itself: each chunk is decompressed once, its records are
walked with ``struct.unpack_from`` to find the Message offsets, and channel, times
and the 12-byte CDR payloads are then gathered with numpy — no per-message objects.
(``mcap.reader`` yields one Python object per message; measured ~20x slower.)
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, NamedTuple

import numpy as np

from . import messages as m
from ._mcap import MESSAGE_PREFIX, BagError, read_summary
from ._scan import Scan, read_bytes, scan
from .metadata import METADATA_FILE, load_metadata

__all__ = ["Series", "TopicStat", "BagInfo", "read_bag", "bag_info", "resolve_bag"]

_SUPPORTED = (m.FLOAT64, m.CLOCK, m.FLOAT64_ARRAY)


class Series(NamedTuple):
    """One topic's samples in log-time order.

    Attributes
    ----------
    log_time_ns : ndarray of int64
        Log (receive) times in ns.
    values : ndarray of float64
        ``data`` for Float64 topics; the clock in seconds for Clock topics; for record
        topics (Float64MultiArray, one labelled dimension) shape ``(m, len(fields))``.
    fields : tuple of str
        Record topics: the field names (the layout label); ``()`` otherwise.
    """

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
    """What a bag's MCAP file(s) contain.

    Attributes
    ----------
    path : Path
    files : list of Path
    topics : dict of topic -> TopicStat
    message_count : int
    start_ns, end_ns, duration_ns : int
        Min / max log time and their difference (0 for an empty bag).
    from_summary : bool
        True if taken from the MCAP summaries, False if from a scan (no summary).
    """

    path: Path
    files: list[Path]
    topics: dict[str, TopicStat]
    message_count: int
    start_ns: int
    end_ns: int
    duration_ns: int
    from_summary: bool


def resolve_bag(path: str | os.PathLike) -> tuple[Path | None, list[Path], dict | None]:
    """Find a bag's MCAP files.

    Parameters
    ----------
    path : str or Path
        A bag directory (its metadata.yaml lists the files; without one, every
        ``*.mcap`` inside is taken in name order) or a single ``.mcap`` file.

    Returns
    -------
    bag_dir : Path or None
        The bag directory (None for a lone .mcap file outside a bag directory).
    files : list of Path
    metadata : dict or None
        The ``rosbag2_bagfile_information`` mapping if a metadata.yaml applies.
    """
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
    parent = p.parent
    if (parent / METADATA_FILE).exists():
        try:
            info = load_metadata(parent)
            if p.name in [Path(str(r)).name for r in info.get("relative_file_paths") or []]:
                return parent, [p], info
        except BagError:
            pass
    return None, [p], None


def _scan_whole(path: Path) -> Scan:
    s = scan(path)
    if not s.whole:
        raise BagError(f"{path}: {s.stop_reason}; the bag is not whole "
                       f"(run `nnac bag recover {path}` first)")
    if s.profile != "ros2":
        raise BagError(f"{path}: MCAP profile is {s.profile!r}, expected 'ros2'")
    return s


def _decode_generic(schema_name: str, schema_text: bytes, payloads: list[bytes],
                    msgtype: str) -> np.ndarray:
    """Slow path for Float64/Clock payloads that are not 12 bytes: mcap_ros2 decoding."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    dec = DecoderFactory().decoder_for("cdr", Schema(id=1, name=schema_name,
                                                     encoding="ros2msg", data=schema_text))
    if msgtype == m.FLOAT64_ARRAY:
        msgs = [dec(p) for p in payloads]
        labels = {tuple(d.label for d in msg.layout.dim) for msg in msgs}
        sizes = {len(msg.data) for msg in msgs}
        if len(labels) != 1 or len(sizes) != 1 or len(next(iter(labels))) != 1:
            raise ValueError("record messages of one topic differ in layout")
        fields = tuple(next(iter(labels))[0].split(","))
        if len(fields) != next(iter(sizes)):
            raise ValueError(f"record label names {len(fields)} fields for {next(iter(sizes))} values")
        return fields, np.array([list(msg.data) for msg in msgs], dtype=np.float64).reshape(len(msgs), len(fields))
    out = np.empty(len(payloads))
    for i, p in enumerate(payloads):
        msg = dec(p)
        out[i] = msg.data if msgtype == m.FLOAT64 else \
            msg.clock.sec + msg.clock.nanosec / 1e9
    return out


def _decode_scan(s: Scan, wanted: set[str] | None) -> dict[str, list[tuple]]:
    """Per topic: list of (log_time, values) array pairs from every block of a scan."""
    by_type: dict[str, dict[int, str]] = {t: {} for t in _SUPPORTED}
    out: dict[str, list[tuple]] = {}
    for cid in s.channels:
        topic, typ = s.topic_type(cid)
        if typ in _SUPPORTED and (wanted is None or topic in wanted):
            by_type[typ][cid] = topic
            out.setdefault(topic, [])
    for block in s.blocks:
        if not len(block.offsets):
            continue
        u8 = np.frombuffer(block.buf, dtype=np.uint8)
        for typ, chans in by_type.items():
            if not chans:
                continue
            ids = np.fromiter(chans, dtype=np.uint16)
            sel = np.isin(block.channel, ids)
            if not sel.any():
                continue
            ch, lt = block.channel[sel], block.log_time[sel]
            offs, lens = block.offsets[sel], block.length[sel]
            if typ == m.FLOAT64_ARRAY:
                _decode_records(s, block, u8, chans, ch, lt, offs, lens, out)
                continue
            vals = np.empty(len(offs))
            fixed = lens == 12
            try:
                vals[fixed] = m.decode_fixed(u8, offs[fixed] + MESSAGE_PREFIX, typ)
            except ValueError as exc:
                raise BagError(f"{s.path}: {typ} message cannot be decoded: {exc}") from None
            if not fixed.all():
                idx = np.flatnonzero(~fixed)
                sch = s.schemas[s.channels[int(ch[idx[0]])].schema_id]
                pl = [block.buf[o + MESSAGE_PREFIX:o + MESSAGE_PREFIX + n]
                      for o, n in zip(offs[idx].tolist(), lens[idx].tolist())]
                try:
                    vals[idx] = _decode_generic(sch.name, sch.data, pl, typ)
                except Exception as exc:  # mcap_ros2 raises assorted errors
                    raise BagError(f"{s.path}: {typ} message cannot be decoded: {exc}") from None
            order = np.lexsort((lt, ch))
            ch, lt, vals = ch[order], lt[order], vals[order]
            cuts = np.flatnonzero(np.diff(ch)) + 1
            for part_ch, part_t, part_v in zip(np.split(ch, cuts), np.split(lt, cuts),
                                               np.split(vals, cuts)):
                out[chans[int(part_ch[0])]].append((part_t, part_v))
    return out


def _decode_records(s, block, u8, chans, ch, lt, offs, lens, out) -> None:
    """Record topics of one block: each channel decoded as one view when its messages share
    one layout (always, for nnac_ros's own), else message by message."""
    for cid in np.unique(ch).tolist():
        sel = ch == cid
        o, n, t = offs[sel], lens[sel], lt[sel]
        try:
            fields, vals = m.decode_records(u8, o + MESSAGE_PREFIX, n)
        except ValueError:
            sch = s.schemas[s.channels[cid].schema_id]
            pl = [block.buf[a + MESSAGE_PREFIX:a + MESSAGE_PREFIX + b] for a, b in zip(o.tolist(), n.tolist())]
            try:
                fields, vals = _decode_generic(sch.name, sch.data, pl, m.FLOAT64_ARRAY)
            except Exception as exc:  # mcap_ros2 raises assorted errors
                raise BagError(f"{s.path}: {chans[cid]}: record message cannot be decoded: {exc}") from None
        order = np.argsort(t, kind="stable")
        out[chans[cid]].append((t[order], vals[order], fields))


def read_bag(path: str | os.PathLike, topics: Iterable[str] | None = None
             ) -> dict[str, Series]:
    """Read the Float64, Clock and record topics of a bag into numpy arrays.

    Parameters
    ----------
    path : str or Path
        Bag directory or ``.mcap`` file.
    topics : iterable of str, optional
        Topics to read (default: every Float64 / Clock / record topic; topics of other
        types are skipped).

    Returns
    -------
    dict of str -> Series
        Samples sorted by log time (stable), one entry per topic (empty arrays for a
        topic without messages).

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
        s = _scan_whole(f)
        for cid in s.channels:
            topic, typ = s.topic_type(cid)
            seen[topic] = typ
        for topic, chunks in _decode_scan(s, wanted).items():
            parts.setdefault(topic, []).extend(chunks)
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
        fields = ()
        if seen.get(topic) == m.FLOAT64_ARRAY:
            layouts = {c[2] for c in chunks}
            if len(layouts) > 1:
                raise BagError(f"{path}: {topic}: record messages with different fields {sorted(layouts)}")
            fields = layouts.pop() if layouts else ()
        if chunks:
            t = np.concatenate([c[0] for c in chunks])
            v = np.concatenate([c[1] for c in chunks])
            if len(t) > 1 and (np.diff(t) < 0).any():
                order = np.argsort(t, kind="stable")
                t, v = t[order], v[order]
        else:
            t = np.zeros(0, np.int64)
            v = np.zeros((0, 0) if fields or seen.get(topic) == m.FLOAT64_ARRAY else 0, np.float64)
        out[topic] = Series(t, v, fields)
    return out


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
        summ = None
        try:
            summ = read_summary(buf, str(f))
        except BagError:
            pass
        if summ is not None and summ.statistics is not None:
            count, t0, t1, per, _ = summ.statistics
            chans = {cid: (c.topic, summ.schemas[c.schema_id].name
                           if c.schema_id in summ.schemas else "")
                     for cid, c in summ.channels.items()}
            counts = {cid: per.get(cid, 0) for cid in chans}
        else:
            from_summary = False
            s = scan(f, buf)
            chans = {cid: s.topic_type(cid) for cid in s.channels}
            counts = s.channel_counts()
            count = sum(counts.values())
            times = [b.log_time for b in s.blocks if len(b.log_time)]
            t0 = int(min(t.min() for t in times)) if times else 0
            t1 = int(max(t.max() for t in times)) if times else 0
        for cid, (topic, typ) in chans.items():
            prev = topics.get(topic, TopicStat(typ, 0))
            topics[topic] = TopicStat(typ, prev.count + counts.get(cid, 0))
        if count:
            lo = t0 if lo is None else min(lo, t0)
            hi = t1 if hi is None else max(hi, t1)
    start, end = (lo, hi) if lo is not None else (0, 0)
    return BagInfo(Path(path), files, topics, sum(t.count for t in topics.values()),
                   start, end, end - start, from_summary)
