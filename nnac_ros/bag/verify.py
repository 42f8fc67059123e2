"""Check that a bag is whole and self-consistent (:func:`verify_bag`): the MCAP structure
as :func:`~nnac_ros.bag._scan.scan` reads it (every record and chunk CRC; it names the
first bad byte) and as ``mcap``'s ``StreamReader(validate_crcs=True)`` reads it (to the
closing magic, with the data-section CRC); the summary CRC, which mcap does not check,
and the summary against the data section; that every message decodes as its schema; and
that metadata.yaml agrees with the file. :mod:`nnac_ros.bag.recover` rebuilds a bag.
"""
from __future__ import annotations

import io
import os
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.records import Channel, ChunkIndex, DataEnd, Statistics
from mcap.stream_reader import CRCValidationError, StreamReader
from mcap_ros2.decoder import DecoderFactory

from . import messages
from ._fast import MESSAGE_PREFIX
from ._scan import FOOTER_SIZE, PARSE_ERRORS, Scan, read_bytes, read_footer, scan
from .errors import BagError
from .metadata import METADATA_FILE, METADATA_VERSION, metadata_topic_counts
from .reader import resolve_bag

__all__ = ["VerifyReport", "verify_bag", "open_bag"]


@dataclass
class VerifyReport:
    """Result of :func:`verify_bag`: ``ok`` iff there are no ``problems`` (one line per
    defect, naming the file); messages per topic in the MCAP file(s) and in metadata.yaml
    (None without one); ``notes``, what is not a defect (e.g. a CRC not stored)."""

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
    """One problem line per channel without a cdr schema or with messages that do not
    decode (12-byte Float64 / Clock payloads checked vectorised, the others by mcap_ros2)."""
    problems = []
    for cid, ch in s.channels.items():
        sch = s.schemas.get(ch.schema_id)
        if sch is None or ch.message_encoding != "cdr":
            problems.append(f"{name}: channel {ch.topic} " + (
                f"refers to missing schema {ch.schema_id}" if sch is None else
                f"has message encoding {ch.message_encoding!r}, rosbag2 requires 'cdr'"))
            continue
        bad, first, dec = 0, "", None
        for b in s.blocks:
            sel = b.channel == cid
            offs, lens = b.offsets[sel] + MESSAGE_PREFIX, b.length[sel]
            if sch.name in (messages.FLOAT64, messages.CLOCK):
                fixed = lens == 12
                valid = messages.decode_fixed(np.frombuffer(b.buf, np.uint8), offs[fixed], sch.name)[0]
                if not valid.all():
                    bad += int((~valid).sum())
                    first = first or "bad CDR encapsulation header or Clock nanosec >= 1e9"
                offs, lens = offs[~fixed], lens[~fixed]
            for o, n in zip(offs.tolist(), lens.tolist()):
                try:
                    dec = dec or DecoderFactory().decoder_for("cdr", sch)
                    dec(b.buf[o:o + n])
                except Exception as exc:  # mcap_ros2 raises assorted errors
                    bad, first = bad + 1, first or f"{type(exc).__name__}: {exc}"
        if bad:
            problems.append(f"{name}: {bad} messages on {ch.topic} cannot be decoded as "
                            f"{sch.name} (first: {first})")
    return problems


def _check_summary(buf: bytes, s: Scan, name: str) -> list[str]:
    """The data-section CRC, footer and summary of a file whose data section is whole."""
    footer = read_footer(buf)
    if footer is None:
        return [f"{name}: no footer / closing magic (file not finished)"]
    problems = []
    start, crc, foot = footer.summary_start, footer.summary_crc, len(buf) - 8 - FOOTER_SIZE
    if start and start != s.stop_offset:
        problems.append(f"{name}: summary starts at byte {start}, data section "
                        f"ends at {s.stop_offset}")
    if crc and zlib.crc32(memoryview(buf)[start or foot:foot + FOOTER_SIZE - 4]) != crc:
        problems.append(f"{name}: summary CRC mismatch (stored {crc:#010x}, computed "
                        f"{zlib.crc32(memoryview(buf)[start or foot:foot + FOOTER_SIZE - 4]):#010x})")
    summ: dict[type, list] = {Statistics: [], ChunkIndex: [], Channel: []}
    after = False
    try:
        for r in StreamReader(io.BytesIO(buf), emit_chunks=True, validate_crcs=True).records:
            after = after or isinstance(r, DataEnd)
            if after and type(r) in summ:
                summ[type(r)].append(r)
    except CRCValidationError as exc:
        return problems + [f"{name}: data-section CRC mismatch (stored {exc.expected:#010x}, "
                           f"computed {exc.actual:#010x})"]
    except PARSE_ERRORS as exc:
        return problems + [f"{name}: bad summary section: {type(exc).__name__}: {exc}"]
    if not summ[Statistics]:
        return problems + [f"{name}: no summary statistics"]
    st = summ[Statistics][0]
    has = {"message count": s.message_count, "chunk count": len(s.chunks),
           "time range": s.time_range() or (0, 0),
           "counts per channel": {c: n for c, n in s.channel_counts().items() if n},
           "chunk indexes": [(c.offset, c.length) for c in s.chunks],
           "channels": {cid: ch.topic for cid, ch in s.channels.items()}}
    says = {"message count": st.message_count, "chunk count": st.chunk_count,
            "time range": (st.message_start_time, st.message_end_time),
            "counts per channel": {c: n for c, n in st.channel_message_counts.items() if n},
            "chunk indexes": sorted((c.chunk_start_offset, c.chunk_length) for c in summ[ChunkIndex]),
            "channels": {c.id: c.topic for c in summ[Channel]}}
    for k, v in has.items():
        if says[k] != v:
            detail = "" if isinstance(v, (list, dict)) else f" ({says[k]} vs {v})"
            problems.append(f"{name}: the summary's {k} differs from the data section's{detail}")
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
    if s.data_end is not None and s.data_end[1] == 0:
        notes.append(f"{name}: data-section CRC not stored by the writer")
    if any(c.crc == 0 for c in s.chunks):
        notes.append(f"{name}: {sum(c.crc == 0 for c in s.chunks)} chunks carry no CRC (not checked)")
    if s.whole:
        problems += _check_summary(buf, s, name)
    elif read_footer(buf) is None:
        problems.append(f"{name}: no footer / closing magic (file not finished)")
    return s, problems + _check_decodable(s, name), notes


def _stats(scans: Iterable[Scan]) -> tuple[dict[str, int], dict[str, str], tuple | None]:
    """Messages and type per topic, and the (first, last) log time, of some scanned files."""
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    spans = []
    for s in scans:
        for cid, n in s.channel_counts().items():
            topic, types[topic] = s.topic_type(cid)
            counts[topic] = counts.get(topic, 0) + n
        spans += [s.time_range()] if s.time_range() else []
    return counts, types, (min(a for a, _ in spans), max(b for _, b in spans)) if spans else None


def _compare_metadata(info: dict, mp: Path, files: list[Path], scans: dict[Path, Scan]) -> list[str]:
    """Problems where metadata.yaml (at ``mp``) disagrees with the MCAP file(s)."""
    out: list[str] = []
    counts, types, span = _stats(scans.values())
    try:
        if info["version"] > METADATA_VERSION:
            out.append(f"{mp}: version {info['version']} is newer than Jazzy's {METADATA_VERSION}")
        if info["storage_identifier"] != "mcap":
            out.append(f"{mp}: storage_identifier is {info['storage_identifier']!r}, expected 'mcap'")
        if info.get("compression_mode", ""):
            out.append(f"{mp}: compression_mode {info['compression_mode']!r} is not supported "
                       f"(bag files must be plain MCAP)")
        meta = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
        for topic in sorted(set(meta) | set(counts)):
            if topic not in meta:
                out.append(f"{mp}: topic {topic} ({counts[topic]} messages in the file) is "
                           f"missing from metadata.yaml")
                continue
            tm, n = meta[topic]["topic_metadata"], int(meta[topic]["message_count"])
            if topic not in counts:
                out.append(f"{mp}: lists topic {topic} ({n} messages) that is not in the file")
                continue
            if tm["type"] != types[topic]:
                out.append(f"{mp}: topic {topic} has type {tm['type']} in metadata.yaml but "
                           f"{types[topic]} in the file")
            if tm.get("serialization_format") != "cdr":
                out.append(f"{mp}: topic {topic} serialization_format is "
                           f"{tm.get('serialization_format')!r}, not 'cdr'")
            if n != counts[topic]:
                out.append(f"{mp}: says {topic} has {n} messages, the file has {counts[topic]}")
        listed = {Path(str(e.get("path", ""))).name: e for e in info.get("files") or []}
        entries = [("", info, span, sum(counts.values()))]   # (what, entry, span, messages)
        for f in files:
            if f.name not in listed:
                out.append(f"{mp}: no 'files' entry for {f.name}")
            elif f in scans:
                fc, _, fspan = _stats([scans[f]])
                entries.append((f"files entry {f.name} ", listed[f.name], fspan, sum(fc.values())))
        for what, e, sp, n in entries:
            said = [("message_count", int(e["message_count"]), n, "")]
            if sp:
                said += [("starting_time", int(e["starting_time"]["nanoseconds_since_epoch"]), sp[0], " ns"),
                         ("duration", int(e["duration"]["nanoseconds"]), sp[1] - sp[0], " ns")]
            out += [f"{mp}: {what}{key} is {v}{u}, the file has {want}{u}"
                    for key, v, want, u in said if v != want]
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
    missing = bag_dir is not None and info is None and p.is_dir()
    return bag_dir, files, info, [f"{p / METADATA_FILE}: missing (bag directory has no "
                                  f"metadata.yaml)"] if missing else []


def verify_bag(path: str | os.PathLike) -> VerifyReport:
    """Check that a bag (a directory, with its metadata.yaml, or a lone ``.mcap`` file) is
    whole and self-consistent: the report is not ``ok`` if the MCAP structure is damaged
    (truncated, a bad CRC, no summary or footer), a message does not decode as its schema,
    or metadata.yaml disagrees with the file (topics, types, counts, start, duration,
    files entries). BagError if ``path`` does not exist or is not a bag."""
    p = Path(path)
    bag_dir, files, info, problems = open_bag(p)
    notes: list[str] = []
    scans: dict[Path, Scan] = {}
    for f in files:
        s, prob, note = _check_file(f)
        problems += prob
        notes += note
        if s is not None:
            scans[f] = s
    meta_counts = None
    if info is not None:
        problems += _compare_metadata(info, (bag_dir or p.parent) / METADATA_FILE, files, scans)
        try:
            meta_counts = metadata_topic_counts(info)
        except (KeyError, TypeError, ValueError):
            meta_counts = None
    return VerifyReport(p, not problems, problems, _stats(scans.values())[0], meta_counts, notes)
