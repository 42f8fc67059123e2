"""Check that a bag is whole and self-consistent (:func:`verify_bag`).

The MCAP structure (magic, header, every record, chunk CRCs, data-section CRC,
summary, summary CRC, footer), that every message decodes as its schema, and that
metadata.yaml agrees with the file. Rebuilding a damaged bag is
:mod:`nnac_ros.bag.recover`'s.
"""
from __future__ import annotations

import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.summary import Summary
from mcap_ros2.decoder import DecoderFactory

from . import messages as m
from ._fast import MESSAGE_PREFIX
from ._mcap import FOOTER_SIZE, read_footer, summary
from ._scan import Scan, read_bytes, scan
from .errors import BagError
from .metadata import METADATA_FILE, metadata_topic_counts
from .reader import resolve_bag

__all__ = ["VerifyReport", "verify_bag", "open_bag"]


@dataclass
class VerifyReport:
    """Result of :func:`verify_bag`.

    Attributes
    ----------
    path : Path
    ok : bool
        True iff the bag is whole: no problems.
    problems : list of str
        One precise line per defect, naming the file.
    file_counts : dict of topic -> int
        Messages per topic found by reading the MCAP file(s).
    metadata_counts : dict of topic -> int, or None
        Messages per topic according to metadata.yaml (None if it is missing).
    notes : list of str
        Non-fatal observations (e.g. a CRC the writer did not store).
    """

    path: Path
    ok: bool
    problems: list[str]
    file_counts: dict[str, int]
    metadata_counts: dict[str, int] | None
    notes: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        head = f"{self.path}: {'OK, whole' if self.ok else 'NOT WHOLE'} " \
               f"({sum(self.file_counts.values())} messages, {len(self.file_counts)} topics)"
        return "\n".join([head] + [f"  problem: {p}" for p in self.problems]
                         + [f"  note: {n}" for n in self.notes])


def _check_decodable(s: Scan, name: str) -> list[str]:
    """One problem line per channel with undecodable messages."""
    problems = []
    for cid, ch in s.channels.items():
        sch = s.schemas.get(ch.schema_id)
        if sch is None:
            problems.append(f"{name}: channel {ch.topic} refers to missing schema "
                            f"{ch.schema_id}")
            continue
        if ch.message_encoding != "cdr":
            problems.append(f"{name}: channel {ch.topic} has message encoding "
                            f"{ch.message_encoding!r}, rosbag2 requires 'cdr'")
            continue
        bad, first = 0, ""
        dec = None
        for b in s.blocks:
            sel = b.channel == cid
            if not sel.any():
                continue
            offs, lens = b.offsets[sel], b.length[sel]
            if sch.name in (m.FLOAT64, m.CLOCK):
                fixed = lens == 12
                valid = m.fixed_valid(np.frombuffer(b.buf, np.uint8),
                                      offs[fixed] + MESSAGE_PREFIX, sch.name)
                if not valid.all():
                    bad += int((~valid).sum())
                    first = first or "bad CDR encapsulation header or Clock nanosec >= 1e9"
                offs, lens = offs[~fixed], lens[~fixed]
            if len(offs) and dec is None:
                try:
                    dec = DecoderFactory().decoder_for("cdr", sch)
                except Exception as exc:  # mcap_ros2 raises assorted errors
                    problems.append(f"{name}: schema {sch.name} ({sch.encoding}) of "
                                    f"{ch.topic} cannot be parsed: {exc}")
                    break
            for o, n in zip(offs.tolist(), lens.tolist()):
                try:
                    dec(b.buf[o + MESSAGE_PREFIX:o + MESSAGE_PREFIX + n])
                except Exception as exc:
                    bad, first = bad + 1, first or f"{type(exc).__name__}: {exc}"
        if bad:
            problems.append(f"{name}: {bad} messages on {ch.topic} cannot be decoded as "
                            f"{sch.name} (first: {first})")
    return problems


def _check_summary(buf: bytes, s: Scan, name: str) -> list[str]:
    """The footer and summary of a file whose data section is whole, against the scan."""
    footer = read_footer(buf)
    if footer is None:
        return [f"{name}: no footer / closing magic (file not finished)"]
    problems = []
    start, crc = footer.summary_start, footer.summary_crc
    foot = len(buf) - 8 - FOOTER_SIZE
    if start and start != s.stop_offset:
        problems.append(f"{name}: summary starts at byte {start}, data section "
                        f"ends at {s.stop_offset}")
    if crc:
        got = zlib.crc32(memoryview(buf)[start or foot:foot + FOOTER_SIZE - 4])
        if got != crc:
            problems.append(f"{name}: summary CRC mismatch (stored {crc:#010x}, "
                            f"computed {got:#010x})")
    try:
        summ = summary(buf, name)
    except BagError as exc:
        return problems + [str(exc)]
    if summ is None or summ.statistics is None:
        return problems + [f"{name}: no summary statistics"]
    return problems + _compare_summary(s, summ, name)


def _check_file(f: Path) -> tuple[Scan | None, list[str], list[str]]:
    """Structural checks of one MCAP file: (scan, problems, notes)."""
    name = str(f)
    if not f.exists():
        return None, [f"{name}: file listed in metadata.yaml does not exist"], []
    buf = read_bytes(f)
    s = scan(f, buf)
    problems, notes = [], []
    if not s.whole:
        problems.append(f"{name}: {s.stop_reason}")
    if s.profile is not None and s.profile != "ros2":
        problems.append(f"{name}: MCAP profile is {s.profile!r}, rosbag2 requires 'ros2'")
    if s.data_end is not None:
        if s.data_end[1] == 0:
            notes.append(f"{name}: data-section CRC not stored by the writer")
        elif s.data_end[1] != s.data_crc:
            problems.append(f"{name}: data-section CRC mismatch (stored {s.data_end[1]:#010x}, "
                            f"computed {s.data_crc:#010x})")
    unchecked = sum(1 for c in s.chunks if c.crc == 0)
    if unchecked:
        notes.append(f"{name}: {unchecked} chunks carry no CRC (not checked)")
    if s.whole:
        problems += _check_summary(buf, s, name)
    elif read_footer(buf) is None:
        problems.append(f"{name}: no footer / closing magic (file not finished)")
    problems += _check_decodable(s, name)
    return s, problems, notes


def _compare_summary(s: Scan, summ: Summary, name: str) -> list[str]:
    out = []
    st = summ.statistics
    if st.message_count != s.message_count:
        out.append(f"{name}: summary statistics say {st.message_count} messages, data section "
                   f"has {s.message_count}")
    per = st.channel_message_counts
    for cid, n in s.channel_counts().items():
        if per.get(cid, 0) != n:
            out.append(f"{name}: summary says channel {cid} ({s.channels[cid].topic}) has "
                       f"{per.get(cid, 0)} messages, data section has {n}")
    if st.chunk_count != len(s.chunks):
        out.append(f"{name}: summary says {st.chunk_count} chunks, data section has "
                   f"{len(s.chunks)}")
    index = sorted((c.chunk_start_offset, c.chunk_length) for c in summ.chunk_indexes)
    if index != [(c.offset, c.length) for c in s.chunks]:
        out.append(f"{name}: chunk indexes do not match the chunks in the data section")
    span = s.time_range()
    if span is not None and (st.message_start_time, st.message_end_time) != span:
        out.append(f"{name}: summary time range [{st.message_start_time}, "
                   f"{st.message_end_time}] != messages' [{span[0]}, {span[1]}]")
    for cid, ch in s.channels.items():
        if cid not in summ.channels or summ.channels[cid].topic != ch.topic:
            out.append(f"{name}: channel {cid} ({ch.topic}) missing from the summary")
    return out


def _file_stats(s: Scan) -> tuple[dict[str, int], dict[str, str], int | None, int | None]:
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    for cid, n in s.channel_counts().items():
        topic, typ = s.topic_type(cid)
        counts[topic] = counts.get(topic, 0) + n
        types[topic] = typ
    lo, hi = s.time_range() or (None, None)
    return counts, types, lo, hi


def _compare_metadata(info: dict, meta_path: Path, files: list[Path], scans: dict[Path, Scan],
                      counts: dict[str, int], types: dict[str, str],
                      lo: int | None, hi: int | None) -> list[str]:
    """Problems where metadata.yaml disagrees with the MCAP file(s)."""
    out: list[str] = []
    mp = str(meta_path)

    def get(d: dict, *keys: str) -> Any:
        for k in keys:
            if not isinstance(d, dict) or k not in d:
                raise KeyError(".".join(keys))
            d = d[k]
        return d

    try:
        if get(info, "version") > 9:
            out.append(f"{mp}: version {info['version']} is newer than Jazzy's 9")
        if get(info, "storage_identifier") != "mcap":
            out.append(f"{mp}: storage_identifier is {info['storage_identifier']!r}, "
                       f"expected 'mcap'")
        if info.get("compression_mode", ""):
            out.append(f"{mp}: compression_mode {info['compression_mode']!r} is not supported "
                       f"(bag files must be plain MCAP)")
        meta_topics = {}
        for t in get(info, "topics_with_message_count"):
            tm = get(t, "topic_metadata")
            meta_topics[get(tm, "name")] = (get(tm, "type"), int(get(t, "message_count")),
                                            tm.get("serialization_format"))
        for topic in sorted(set(meta_topics) | set(counts)):
            if topic not in meta_topics:
                out.append(f"{mp}: topic {topic} ({counts[topic]} messages in the file) is "
                           f"missing from metadata.yaml")
                continue
            typ, n, fmt = meta_topics[topic]
            if topic not in counts:
                out.append(f"{mp}: lists topic {topic} ({n} messages) that is not in the file")
                continue
            if typ != types[topic]:
                out.append(f"{mp}: topic {topic} has type {typ} in metadata.yaml but "
                           f"{types[topic]} in the file")
            if fmt != "cdr":
                out.append(f"{mp}: topic {topic} serialization_format is {fmt!r}, not 'cdr'")
            if n != counts[topic]:
                out.append(f"{mp}: says {topic} has {n} messages, "
                           f"the file has {counts[topic]}")
        total = sum(counts.values())
        if int(get(info, "message_count")) != total:
            out.append(f"{mp}: message_count is {info['message_count']}, the file has {total}")
        if total:
            start = int(get(info, "starting_time", "nanoseconds_since_epoch"))
            dur = int(get(info, "duration", "nanoseconds"))
            if start != lo:
                out.append(f"{mp}: starting_time is {start} ns, first message is at {lo} ns")
            if dur != hi - lo:
                out.append(f"{mp}: duration is {dur} ns, messages span {hi - lo} ns")
        listed = {Path(str(e.get("path", ""))).name: e for e in info.get("files") or []}
        for f in files:
            e = listed.get(f.name)
            s = scans.get(f)
            if e is None:
                out.append(f"{mp}: no 'files' entry for {f.name}")
                continue
            if s is None:
                continue
            fc, _, flo, fhi = _file_stats(s)
            if int(e.get("message_count", -1)) != sum(fc.values()):
                out.append(f"{mp}: files entry {f.name} says {e.get('message_count')} "
                           f"messages, the file has {sum(fc.values())}")
            if flo is not None:
                fs = int(get(e, "starting_time", "nanoseconds_since_epoch"))
                fd = int(get(e, "duration", "nanoseconds"))
                if fs != flo or fd != fhi - flo:
                    out.append(f"{mp}: files entry {f.name} start/duration {fs}/{fd} ns, "
                               f"file has {flo}/{fhi - flo} ns")
    except (KeyError, TypeError, ValueError) as exc:
        out.append(f"{mp}: malformed metadata ({type(exc).__name__}: {exc})")
    return out


def open_bag(path: Path) -> tuple[Path | None, list[Path], dict | None, list[str]]:
    """Like resolve_bag, but an unreadable metadata.yaml becomes a problem line."""
    p = Path(path)
    try:
        bag_dir, files, info = resolve_bag(p)
    except BagError as exc:
        if p.is_dir() and (p / METADATA_FILE).exists():
            files = sorted(p.glob("*.mcap"))
            if not files:                  # nothing but a broken metadata.yaml: unreadable
                raise BagError(f"{exc}; and no .mcap file in {p}") from None
            return p, files, None, [str(exc)]
        raise
    problems = []
    if bag_dir is not None and info is None and p.is_dir():
        problems.append(f"{p / METADATA_FILE}: missing (bag directory has no metadata.yaml)")
    return bag_dir, files, info, problems


# --------------------------------------------------------------------------- API


def verify_bag(path: str | os.PathLike) -> VerifyReport:
    """Check that a bag is whole and self-consistent.

    Parameters
    ----------
    path : str or Path
        Bag directory (checked with its metadata.yaml) or a lone ``.mcap`` file.

    Returns
    -------
    VerifyReport
        ``ok`` is False with one line per problem if the MCAP structure is damaged
        (truncated, bad CRC, missing summary/footer), a message does not decode as its
        schema, or metadata.yaml disagrees with the file (topics, types, counts,
        start, duration, files entries).

    Raises
    ------
    BagError
        If ``path`` does not exist.
    """
    p = Path(path)
    bag_dir, files, info, problems = open_bag(p)
    notes: list[str] = []
    scans: dict[Path, Scan] = {}
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    lo = hi = None
    for f in files:
        s, prob, note = _check_file(f)
        problems += prob
        notes += note
        if s is None:
            continue
        scans[f] = s
        fc, ft, flo, fhi = _file_stats(s)
        for topic, n in fc.items():
            counts[topic] = counts.get(topic, 0) + n
        types.update(ft)
        if flo is not None:
            lo = flo if lo is None else min(lo, flo)
            hi = fhi if hi is None else max(hi, fhi)
    meta_counts = None
    if info is not None:
        meta_path = (bag_dir or p.parent) / METADATA_FILE
        problems += _compare_metadata(info, meta_path, files, scans, counts, types, lo, hi)
        try:
            meta_counts = metadata_topic_counts(info)
        except (KeyError, TypeError, ValueError):
            meta_counts = None
    return VerifyReport(p, not problems, problems, counts, meta_counts, notes)
