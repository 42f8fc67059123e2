"""Check that a bag is whole, and rebuild a whole bag from a damaged one.

:func:`verify_bag` checks the MCAP structure (magic, header, every record, chunk CRCs,
data-section CRC, summary, summary CRC, footer), that every message decodes as its
schema, and that metadata.yaml agrees with the file. :func:`recover_bag` rewrites
everything readable before the first bad byte (e.g. after SIGKILL) into a new bag.
"""
from __future__ import annotations

import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from . import messages as m
from ._mcap import FOOTER_SIZE, MESSAGE_PREFIX, BagError, read_footer, read_summary
from ._scan import Scan, read_bytes, scan
from .metadata import DEFAULT_QOS, METADATA_FILE, metadata_topic_counts
from .reader import resolve_bag
from .writer import BagWriter, TopicInfo

__all__ = ["VerifyReport", "RecoverReport", "verify_bag", "recover_bag"]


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


@dataclass
class RecoverReport:
    """Result of :func:`recover_bag`.

    Attributes
    ----------
    out : Path
        The new, whole bag directory.
    recovered : dict of topic -> int
    recovered_total : int
    expected : dict of topic -> int, or None
        Counts from the damaged bag's metadata.yaml, if it had one.
    lost : dict of topic -> int, or None
        ``expected - recovered`` per topic (None without metadata).
    lost_total : int or 'unknown'
    complete_chunks : int
        Chunks that were whole and passed their CRC (all their messages are kept).
    partial_chunk_messages : int or None
        Messages in the truncated (partial) chunk, which are not recovered since the
        chunk cannot be checked: exact if ``partial_chunk_exact`` (all records of the
        file have one size, so the chunk header's uncompressed size tells), else the
        whole Message records found in its still-decompressible prefix (a lower
        bound). None when no chunk was cut or its header is cut too.
    partial_chunk_exact : bool
    stop_reasons : list of str
        Where and why reading stopped in each damaged file (empty if all whole).
    """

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
        if self.partial_chunk_messages is not None:
            how = "" if self.partial_chunk_exact else "at least "
            lines.append(f"  truncated chunk held {how}{self.partial_chunk_messages} "
                         f"messages (not recovered)")
        lines += [f"  stopped: {r}" for r in self.stop_reasons]
        return "\n".join(lines)


# --------------------------------------------------------------------------- helpers


def _decoder(schema) -> Any:
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    return DecoderFactory().decoder_for("cdr", Schema(id=schema.id, name=schema.name,
                                                      encoding=schema.encoding,
                                                      data=schema.data))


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
                    dec = _decoder(sch)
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
    footer = read_footer(buf)
    if footer is None:
        problems.append(f"{name}: no footer / closing magic (file not finished)")
    elif s.whole:
        summary_start, _, crc = footer
        foot = len(buf) - 8 - FOOTER_SIZE
        if summary_start and summary_start != s.stop_offset:
            problems.append(f"{name}: summary starts at byte {summary_start}, data section "
                            f"ends at {s.stop_offset}")
        if crc:
            got = zlib.crc32(memoryview(buf)[summary_start or foot:foot + FOOTER_SIZE - 4])
            if got != crc:
                problems.append(f"{name}: summary CRC mismatch (stored {crc:#010x}, "
                                f"computed {got:#010x})")
        try:
            summ = read_summary(buf, name)
        except BagError as exc:
            problems.append(str(exc))
            summ = None
        if summ is None or summ.statistics is None:
            problems.append(f"{name}: no summary statistics")
        else:
            problems += _compare_summary(s, summ, name)
    problems += _check_decodable(s, name)
    return s, problems, notes


def _compare_summary(s: Scan, summ, name: str) -> list[str]:
    out = []
    count, t0, t1, per, nchunks = summ.statistics
    if count != s.message_count:
        out.append(f"{name}: summary statistics say {count} messages, data section has "
                   f"{s.message_count}")
    counts = s.channel_counts()
    for cid, n in counts.items():
        if per.get(cid, 0) != n:
            out.append(f"{name}: summary says channel {cid} ({s.channels[cid].topic}) has "
                       f"{per.get(cid, 0)} messages, data section has {n}")
    if nchunks != len(s.chunks):
        out.append(f"{name}: summary says {nchunks} chunks, data section has {len(s.chunks)}")
    index = sorted((o, n) for o, n, _, _ in summ.chunk_indexes)
    if index != [(c.offset, c.length) for c in s.chunks]:
        out.append(f"{name}: chunk indexes do not match the chunks in the data section")
    if s.message_count:
        lo = min(int(b.log_time.min()) for b in s.blocks if len(b.log_time))
        hi = max(int(b.log_time.max()) for b in s.blocks if len(b.log_time))
        if (t0, t1) != (lo, hi):
            out.append(f"{name}: summary time range [{t0}, {t1}] != messages' [{lo}, {hi}]")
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
    times = [b.log_time for b in s.blocks if len(b.log_time)]
    lo = int(min(t.min() for t in times)) if times else None
    hi = int(max(t.max() for t in times)) if times else None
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


def _open(path: Path) -> tuple[Path | None, list[Path], dict | None, list[str]]:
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
    bag_dir, files, info, problems = _open(p)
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


def _qos_string(qos: Any) -> str:
    """metadata.yaml v9 QoS sequence (or v8 string) back to the MCAP YAML string."""
    if isinstance(qos, str):
        return qos
    if not qos:
        return ""
    return yaml.safe_dump(qos, sort_keys=False, default_flow_style=False).strip()


def recover_bag(path: str | os.PathLike, out: str | os.PathLike | None = None
                ) -> RecoverReport:
    """Rebuild a whole bag from a damaged (e.g. SIGKILLed, truncated) one.

    Every record is read in order up to the first bad byte; all messages of every
    complete chunk whose CRC matches, and every complete un-chunked Message record,
    are written, in file order, to a new bag with fresh metadata.

    Parameters
    ----------
    path : str or Path
        Damaged bag directory or ``.mcap`` file.
    out : str or Path, optional
        New bag directory; default ``<path>_recovered`` (for a file: the path without
        ``.mcap`` plus ``_recovered``). Must not exist or be empty.

    Returns
    -------
    RecoverReport
        ``lost_total`` is metadata count minus recovered when the damaged bag had a
        metadata.yaml, else ``'unknown'``.

    Raises
    ------
    BagError
        If ``path`` is missing, no file starts with an MCAP header, or ``out`` exists.
    """
    p = Path(path)
    bag_dir, files, info, _ = _open(p)
    if out is None:
        base = bag_dir if bag_dir is not None and p.is_dir() else p.with_suffix("")
        out = Path(f"{base}_recovered")
    scans = [scan(f) for f in files if f.exists()]
    if not any(s.profile is not None for s in scans):
        raise BagError(f"{p}: no readable MCAP header in {[str(f) for f in files]}; "
                       f"nothing to recover")
    meta_topics: dict[str, dict] = {}
    if info is not None:
        for t in info.get("topics_with_message_count") or []:
            tm = t.get("topic_metadata") or {}
            if "name" in tm:
                meta_topics[tm["name"]] = tm
    topics: dict[str, TopicInfo] = {}
    for s in scans:
        for cid in s.channels:
            ch = s.channels[cid]
            sch = s.schemas.get(ch.schema_id)
            if sch is None or ch.topic in topics:
                continue
            topics[ch.topic] = TopicInfo(
                ch.topic, sch.name, ch.metadata.get("offered_qos_profiles", DEFAULT_QOS),
                sch.data.decode("utf-8", "replace"), ch.metadata.get("topic_type_hash", ""))
    for name, tm in meta_topics.items():   # topics whose channel record was lost
        if name not in topics and tm.get("type") in m.DEFINITIONS:
            topics[name] = TopicInfo(name, tm["type"], _qos_string(tm.get(
                "offered_qos_profiles")) or DEFAULT_QOS, None, tm.get("type_description_hash"))
    custom = dict((info or {}).get("custom_data") or {})
    custom["nnac.recovered_from"] = str(p)
    recovered = {name: 0 for name in topics}
    with BagWriter(out, topics.values(), custom_data=custom) as w:
        for s in scans:
            topic_of = {cid: s.channels[cid].topic for cid in s.channels
                        if s.channels[cid].topic in topics}
            for b in s.blocks:
                for topic, n in w._write_block(b, topic_of).items():
                    recovered[topic] += n
    expected = metadata_topic_counts(info) if info is not None else None
    lost = None
    lost_total: int | Literal["unknown"] = "unknown"
    if expected is not None:
        lost = {t: expected.get(t, 0) - recovered.get(t, 0)
                for t in sorted(set(expected) | set(recovered))}
        lost_total = sum(lost.values())
    partial = [s.partial_chunk_messages for s in scans if s.partial_chunk_messages is not None]
    return RecoverReport(
        out=Path(out), recovered=recovered, recovered_total=sum(recovered.values()),
        expected=expected, lost=lost, lost_total=lost_total,
        complete_chunks=sum(len(s.chunks) for s in scans),
        partial_chunk_messages=sum(partial) if partial else None,
        partial_chunk_exact=bool(partial) and all(
            s.partial_chunk_exact for s in scans if s.partial_chunk_messages is not None),
        stop_reasons=[f"{s.path}: {s.stop_reason}" for s in scans if not s.whole])

