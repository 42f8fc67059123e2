"""Low-level MCAP I/O shared by the bag writer, reader, verifier and recoverer.

The writer builds non-message records with the ``mcap`` library's record classes
(:mod:`mcap.records`) and builds Message and MessageIndex records itself, vectorised
with numpy, because ``mcap.writer.Writer.add_message`` costs ~10 us per message
(measured: 2.5 s for 250,000 Float64 messages), which is too slow for the offline
simulator. The scanner walks records with ``struct.unpack_from`` and never trusts a
length field beyond the bytes actually present, so the same code serves reading,
verification and recovery of truncated files.

Record layouts follow the MCAP specification (https://mcap.dev/spec).
"""
from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import IO, NamedTuple

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

OP_NAMES = {OP_HEADER: "Header", OP_FOOTER: "Footer", OP_SCHEMA: "Schema",
            OP_CHANNEL: "Channel", OP_MESSAGE: "Message", OP_CHUNK: "Chunk",
            OP_MESSAGE_INDEX: "MessageIndex", OP_CHUNK_INDEX: "ChunkIndex", 0x09: "Attachment",
            0x0A: "AttachmentIndex", OP_STATISTICS: "Statistics", OP_METADATA: "Metadata",
            OP_METADATA_INDEX: "MetadataIndex", OP_SUMMARY_OFFSET: "SummaryOffset",
            OP_DATA_END: "DataEnd"}


def op_name(op: int) -> str:
    """``'Chunk (0x06)'`` style name of an MCAP opcode."""
    return f"{OP_NAMES.get(op, 'unknown record')} (0x{op:02x})"


#: Bytes of a Message record before its payload: opcode, length, channel, sequence,
#: log time, publish time.
MESSAGE_PREFIX = 1 + 8 + 2 + 4 + 8 + 8
FOOTER_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, crc

_BQ = struct.Struct("<BQ")
_MSG_HEAD = struct.Struct("<BQHIQQ")
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, crc


class BagError(Exception):
    """A bag could not be written, read, verified or recovered; the message names the file."""


# --------------------------------------------------------------------------- parsing


class _Cursor:
    """Bounds-checked little-endian field reader over a record body."""

    __slots__ = ("buf", "pos", "end")

    def __init__(self, buf: memoryview | bytes, pos: int = 0, end: int | None = None) -> None:
        self.buf, self.pos = buf, pos
        self.end = len(buf) if end is None else end

    def take(self, n: int) -> memoryview | bytes:
        if n < 0 or self.pos + n > self.end:
            raise ValueError(f"field of {n} bytes runs past the record end")
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return _U16.unpack(self.take(2))[0]

    def u32(self) -> int:
        return _U32.unpack(self.take(4))[0]

    def u64(self) -> int:
        return _U64.unpack(self.take(8))[0]

    def string(self) -> str:
        return bytes(self.take(self.u32())).decode("utf-8")

    def bytes_(self) -> bytes:
        return bytes(self.take(self.u32()))

    def str_map(self) -> dict[str, str]:
        sub = _Cursor(self.take(self.u32()))
        out = {}
        while sub.pos < sub.end:
            key = sub.string()
            out[key] = sub.string()
        return out


class SchemaRec(NamedTuple):
    id: int
    name: str
    encoding: str
    data: bytes


class ChannelRec(NamedTuple):
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


class ChunkHead(NamedTuple):
    start_time: int
    end_time: int
    uncompressed_size: int
    crc: int
    compression: str
    data_start: int  # absolute offset of the compressed bytes
    data_len: int


def parse_schema(body: memoryview | bytes) -> SchemaRec:
    c = _Cursor(body)
    return SchemaRec(c.u16(), c.string(), c.string(), c.bytes_())


def parse_channel(body: memoryview | bytes) -> ChannelRec:
    c = _Cursor(body)
    return ChannelRec(c.u16(), c.u16(), c.string(), c.string(), c.str_map())


def parse_chunk_head(buf: memoryview | bytes, body: int, end: int) -> ChunkHead:
    """Parse a Chunk record whose body spans ``buf[body:end]``."""
    c = _Cursor(buf, body, end)
    start, stop, size, crc = _CHUNK_HEAD.unpack(c.take(28))
    compression = c.string()
    n = c.u64()
    data_start = c.pos
    c.take(n)
    return ChunkHead(start, stop, size, crc, compression, data_start, n)


def decompress(data: bytes | memoryview, compression: str, size: int) -> bytes:
    """Decompress chunk records; raise ``ValueError`` on any mismatch."""
    if compression == "":
        out = bytes(data)
    elif compression == "zstd":
        out = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    elif compression == "lz4":
        try:
            import lz4.frame  # type: ignore[import-untyped]
        except ImportError as exc:  # pragma: no cover - lz4 comes with rosbags
            raise ValueError("lz4-compressed chunk but the lz4 package is not installed") from exc
        out = lz4.frame.decompress(bytes(data))
    else:
        raise ValueError(f"unsupported chunk compression {compression!r}")
    if len(out) != size:
        raise ValueError(f"chunk decompressed to {len(out)} bytes, header says {size}")
    return out


def walk(buf: memoryview | bytes, pos: int, end: int) -> Iterator[tuple[int, int, int]]:
    """Yield ``(opcode, record_start, body_end)`` for each whole record in ``buf[pos:end]``.

    Stops silently at the first record whose length runs past ``end``; the caller
    compares the last ``body_end`` with ``end`` to detect truncation.
    """
    unpack = _BQ.unpack_from
    while pos + 9 <= end:
        op, n = unpack(buf, pos)
        stop = pos + 9 + n
        if stop > end:
            return
        yield op, pos, stop
        pos = stop


def message_offsets(buf: bytes, where: str) -> tuple[np.ndarray, list[tuple[int, int, int]]]:
    """Offsets of Message records in decompressed chunk ``buf`` plus its other records.

    Runs of equal-sized Message records (the usual case: every Float64 / Clock record
    is 43 bytes) are found with numpy: from a record boundary ``p`` with length ``L``
    the candidates ``p + k*L`` are checked for opcode 0x05 and the same length; by
    induction each one that passes is a true record boundary, so this is exact.

    Raises
    ------
    BagError
        If the records do not tile ``buf`` exactly (a corrupt chunk).
    """
    u8 = np.frombuffer(buf, dtype=np.uint8)
    runs: list[np.ndarray] = []
    single: list[int] = []
    other: list[tuple[int, int, int]] = []
    unpack = _BQ.unpack_from
    pos, end, window, scalar_left = 0, len(buf), 64, 0
    try:
        while pos < end:
            op, n = unpack(buf, pos)
            step = 9 + n
            if op != OP_MESSAGE:
                other.append((op, pos, pos + step))
                pos += step
                continue
            kmax = min((end - pos) // step, window)
            if scalar_left or kmax < 4:
                single.append(pos)
                pos += step
                scalar_left = max(0, scalar_left - 1)
                continue
            cand = pos + np.arange(1, kmax, dtype=np.int64) * step
            ok = (u8[cand] == OP_MESSAGE) & (gather(u8, cand + 1, 8, "<u8") == n)
            bad = np.flatnonzero(~ok)
            k = 1 + (int(bad[0]) if len(bad) else kmax - 1)  # records accepted, incl. pos
            runs.append(pos + np.arange(k, dtype=np.int64) * step)
            pos += k * step
            if k == kmax:
                window *= 4
            else:
                window = 64
                scalar_left = 0 if k >= 16 else 32
    except struct.error:
        pos = end + 1
    if pos != end:
        raise BagError(f"{where}: chunk records do not tile the chunk (corrupt chunk)")
    if single:
        runs.append(np.asarray(single, dtype=np.int64))
    offs = np.concatenate(runs) if runs else np.zeros(0, np.int64)
    if single and len(runs) > 1:
        offs.sort()
    return offs, other


def gather(u8: np.ndarray, offs: np.ndarray, width: int, dtype: str) -> np.ndarray:
    """Read one little-endian field of ``width`` bytes at each offset in ``offs``."""
    idx = offs[:, None] + np.arange(width, dtype=np.int64)
    return np.ascontiguousarray(u8[idx]).view(dtype).reshape(-1)


@dataclass
class MessageBlock:
    """Message records of one decompressed chunk (or loose records), decoded columnwise."""

    buf: bytes
    offsets: np.ndarray      # record start offsets in buf
    channel: np.ndarray      # uint16
    log_time: np.ndarray     # int64 (uint64 on disk; ROS times fit in int64)
    publish_time: np.ndarray
    length: np.ndarray       # payload length

    @classmethod
    def from_offsets(cls, buf: bytes, offs: np.ndarray) -> "MessageBlock":
        u8 = np.frombuffer(buf, dtype=np.uint8)
        if len(offs) == 0:
            e = np.zeros(0, np.int64)
            return cls(buf, e, e.astype(np.uint16), e, e, e)
        rec_len = gather(u8, offs + 1, 8, "<i8")
        step = int(rec_len[0]) + 9
        if step >= MESSAGE_PREFIX and (rec_len == rec_len[0]).all() and (
                len(offs) == 1 or (np.diff(offs) == step).all()):
            # one contiguous run of equal records: read the fields through a structured view
            view = np.frombuffer(buf, dtype=message_dtype(step - MESSAGE_PREFIX),
                                 count=len(offs), offset=int(offs[0]))
            return cls(buf, offs, view["ch"].copy(), view["log"].astype(np.int64),
                       view["pub"].astype(np.int64), rec_len - (MESSAGE_PREFIX - 9))
        return cls(
            buf, offs,
            gather(u8, offs + 9, 2, "<u2"),
            gather(u8, offs + 15, 8, "<i8"),
            gather(u8, offs + 23, 8, "<i8"),
            rec_len - (MESSAGE_PREFIX - 9),
        )

    def payload(self, i: int) -> bytes:
        o = int(self.offsets[i]) + MESSAGE_PREFIX
        return self.buf[o:o + int(self.length[i])]


# --------------------------------------------------------------------------- summary


@dataclass
class Summary:
    """What the footer and summary section of an MCAP file say."""

    schemas: dict[int, SchemaRec] = field(default_factory=dict)
    channels: dict[int, ChannelRec] = field(default_factory=dict)
    statistics: tuple | None = None  # (msg_count, start, end, {channel: count}, chunk_count)
    chunk_indexes: list[tuple[int, int, int, int]] = field(default_factory=list)
    #: (chunk_start_offset, chunk_length, message_start_time, message_end_time)


def read_footer(buf: memoryview | bytes) -> tuple[int, int, int] | None:
    """Return ``(summary_start, summary_offset_start, summary_crc)`` or None if absent."""
    if len(buf) < 8 + FOOTER_SIZE + 8 or bytes(buf[-8:]) != MAGIC:
        return None
    f = len(buf) - 8 - FOOTER_SIZE
    op, n = _BQ.unpack_from(buf, f)
    if op != OP_FOOTER or n != 20:
        return None
    return struct.unpack_from("<QQI", buf, f + 9)


def read_summary(buf: memoryview | bytes, where: str) -> Summary | None:
    """Parse the summary section, or return None if the file has no footer/summary."""
    footer = read_footer(buf)
    if footer is None or footer[0] == 0:
        return None
    start, end = footer[0], len(buf) - 8 - FOOTER_SIZE
    if not 8 <= start <= end:
        raise BagError(f"{where}: footer points to a summary at offset {start} outside the file")
    s = Summary()
    pos = start
    for op, rec, stop in walk(buf, start, end):
        body = buf[rec + 9:stop]
        pos = stop
        try:
            if op == OP_SCHEMA:
                r = parse_schema(body)
                s.schemas[r.id] = r
            elif op == OP_CHANNEL:
                ch = parse_channel(body)
                s.channels[ch.id] = ch
            elif op == OP_STATISTICS:
                c = _Cursor(body)
                count = c.u64()
                c.u16(), c.u32(), c.u32(), c.u32()
                chunks = c.u32()
                t0, t1 = c.u64(), c.u64()
                n_bytes = c.u32()
                per = _Cursor(c.take(n_bytes))
                counts = {}
                while per.pos < per.end:
                    cid = per.u16()
                    counts[cid] = per.u64()
                s.statistics = (count, t0, t1, counts, chunks)
            elif op == OP_CHUNK_INDEX:
                c = _Cursor(body)
                t0, t1, off, length = c.u64(), c.u64(), c.u64(), c.u64()
                s.chunk_indexes.append((off, length, t0, t1))
        except (ValueError, struct.error) as exc:
            raise BagError(f"{where}: bad {op_name(op)} record in summary at byte {rec}: {exc}")
    if pos != end:
        raise BagError(f"{where}: summary section is not a whole number of records")
    return s


# --------------------------------------------------------------------------- writing


def _record(op: int, body: bytes) -> bytes:
    return _BQ.pack(op, len(body)) + body


def _build(rec) -> bytes:
    b = RecordBuilder()
    rec.write(b)
    return b.end()


def message_dtype(payload: int) -> np.dtype:
    """Packed numpy dtype of a Message record with a fixed ``payload`` size."""
    return np.dtype([("op", "u1"), ("len", "<u8"), ("ch", "<u2"), ("seq", "<u4"),
                     ("log", "<u8"), ("pub", "<u8"), ("data", f"V{payload}")])


class McapFileWriter:
    """Streaming MCAP writer: zstd chunks with CRCs, message indexes, full summary.

    Schema and Channel records go to the data section outside chunks as soon as they
    are added (and are flushed to the OS), so every complete chunk that follows can be
    decoded on its own; they are repeated in the summary. ``flush`` closes the open
    chunk.
    """

    def __init__(self, fh: IO[bytes], *, profile: str, library: str, chunk_size: int,
                 compression: str) -> None:
        if compression not in ("zstd", ""):
            raise ValueError(f"compression must be 'zstd' or '' (none), not {compression!r}")
        self._fh = fh
        self._chunk_size = int(chunk_size)
        self._compression = compression
        self._zstd = zstandard.ZstdCompressor(level=3) if compression else None
        self._pos = 0
        self._crc = 0
        self.schemas: list[Schema] = []
        self.channels: list[Channel] = []
        self.counts: dict[int, int] = {}
        self._seq: dict[int, int] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self.t_min: int | None = None
        self.t_max: int | None = None
        self._new_chunk()
        self._emit(MAGIC + _build(Header(profile=profile, library=library)))

    # -- output ---------------------------------------------------------------
    def _emit(self, data: bytes) -> None:
        self._fh.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)

    def _new_chunk(self) -> None:
        self._buf = bytearray()
        self._idx: dict[int, list] = {}  # channel -> [times list, offsets list]
        self._idx_arrays: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
        self._c0: int | None = None
        self._c1: int | None = None

    # -- definitions ------------------------------------------------------------
    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        s = Schema(id=len(self.schemas) + 1, name=name, encoding=encoding, data=data)
        self.schemas.append(s)
        self._emit(_build(s))
        return s.id

    def add_channel(self, topic: str, schema_id: int, encoding: str,
                    metadata: dict[str, str]) -> int:
        c = Channel(id=len(self.channels) + 1, topic=topic, message_encoding=encoding,
                    metadata=dict(metadata), schema_id=schema_id)
        self.channels.append(c)
        self.counts[c.id] = 0
        self._seq[c.id] = 0
        self._emit(_build(c))
        self._fh.flush()  # a topic is on disk once added, even if killed before a chunk
        return c.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self.close_chunk()
        rec = _build(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(rec), name=name))
        self._emit(rec)

    # -- messages ---------------------------------------------------------------
    def _times(self, t0: int, t1: int) -> None:
        self._c0 = t0 if self._c0 is None else min(self._c0, t0)
        self._c1 = t1 if self._c1 is None else max(self._c1, t1)

    def add_message(self, channel_id: int, log_time: int, publish_time: int,
                    data: bytes) -> None:
        seq = self._seq[channel_id]
        self._seq[channel_id] = seq + 1
        self.counts[channel_id] += 1
        idx = self._idx.get(channel_id)
        if idx is None:
            idx = self._idx[channel_id] = [[], []]
        idx[0].append(log_time)
        idx[1].append(len(self._buf))
        self._buf += _MSG_HEAD.pack(OP_MESSAGE, 22 + len(data), channel_id, seq & 0xFFFFFFFF,
                                    log_time, publish_time)
        self._buf += data
        self._times(log_time, log_time)
        if len(self._buf) >= self._chunk_size:
            self.close_chunk()

    def add_fixed(self, channel: np.ndarray, log_time: np.ndarray, publish_time: np.ndarray,
                  payload: np.ndarray) -> None:
        """Append many messages whose payloads all have the same size, in the order given.

        ``payload`` is a 1-D array of a void dtype ``V<n>`` (one element per message).
        """
        n = len(channel)
        if n == 0:
            return
        if (log_time < 0).any() or (publish_time < 0).any():
            raise ValueError("message times must be >= 0 ns")
        width = payload.dtype.itemsize
        recs = np.empty(n, dtype=message_dtype(width))
        recs["op"] = OP_MESSAGE
        recs["len"] = 22 + width
        recs["ch"] = channel
        recs["log"] = log_time
        recs["pub"] = publish_time
        recs["data"] = payload
        # per-channel sequence numbers continue each channel's count
        seq = np.empty(n, dtype=np.int64)
        for cid in np.unique(channel):
            cid = int(cid)
            m = channel == cid
            k = int(m.sum())
            seq[m] = np.arange(self._seq[cid], self._seq[cid] + k)
            self._seq[cid] += k
            self.counts[cid] += k
        recs["seq"] = seq & 0xFFFFFFFF
        size = recs.dtype.itemsize
        i = 0
        while i < n:
            room = max(1, -(-(self._chunk_size - len(self._buf)) // size))
            j = min(n, i + room)
            part = recs[i:j]
            base = len(self._buf)
            self._buf += part.tobytes()
            offs = base + np.arange(j - i, dtype=np.int64) * size
            ch = part["ch"]
            lt = part["log"].astype(np.int64)
            for cid in np.unique(ch):
                m = ch == cid
                self._idx_arrays.setdefault(int(cid), []).append((lt[m], offs[m]))
            self._times(int(lt.min()), int(lt.max()))
            if len(self._buf) >= self._chunk_size:
                self.close_chunk()
            i = j

    def close_chunk(self) -> None:
        """Compress and write the open chunk with its message indexes (no-op if empty)."""
        if not self._buf:
            return
        raw = bytes(self._buf)
        data = self._zstd.compress(raw) if self._zstd else raw
        chunk = _build(Chunk(compression=self._compression, data=data,
                             message_start_time=self._c0, message_end_time=self._c1,
                             uncompressed_crc=zlib.crc32(raw), uncompressed_size=len(raw)))
        start = self._pos
        self._emit(chunk)
        index_start = self._pos
        offsets: dict[int, int] = {}
        parts = []
        for cid in sorted(set(self._idx) | set(self._idx_arrays)):
            times = [np.asarray(a[0], np.int64) for a in self._idx_arrays.get(cid, [])]
            offs = [np.asarray(a[1], np.int64) for a in self._idx_arrays.get(cid, [])]
            if cid in self._idx:
                times.append(np.asarray(self._idx[cid][0], np.int64))
                offs.append(np.asarray(self._idx[cid][1], np.int64))
            t, o = np.concatenate(times), np.concatenate(offs)
            order = np.argsort(o, kind="stable")
            pairs = np.empty((len(o), 2), dtype="<u8")
            pairs[:, 0], pairs[:, 1] = t[order], o[order]
            body = _U16.pack(cid) + _U32.pack(pairs.nbytes) + pairs.tobytes()
            offsets[cid] = index_start + sum(len(p) for p in parts)
            parts.append(_record(OP_MESSAGE_INDEX, body))
        self._emit(b"".join(parts))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._c0, message_end_time=self._c1, chunk_start_offset=start,
            chunk_length=len(chunk), message_index_offsets=offsets,
            message_index_length=self._pos - index_start, compression=self._compression,
            compressed_size=len(data), uncompressed_size=len(raw)))
        self.t_min = self._c0 if self.t_min is None else min(self.t_min, self._c0)
        self.t_max = self._c1 if self.t_max is None else max(self.t_max, self._c1)
        self._new_chunk()

    def time_range(self) -> tuple[int, int] | None:
        """(min, max) log time of all messages added so far, or None if there are none."""
        lo = [x for x in (self.t_min, self._c0) if x is not None]
        hi = [x for x in (self.t_max, self._c1) if x is not None]
        return (min(lo), max(hi)) if lo else None

    def flush(self, fsync: bool = False) -> None:
        self.close_chunk()
        self._fh.flush()
        if fsync:
            os.fsync(self._fh.fileno())

    def finish(self) -> None:
        """Close the data section and write the summary, summary offsets and footer."""
        self.close_chunk()
        self._emit(_build(DataEnd(data_section_crc=self._crc)))
        summary_start = self._pos
        groups: list[tuple[int, bytes]] = [
            (OP_SCHEMA, b"".join(_build(s) for s in self.schemas)),
            (OP_CHANNEL, b"".join(_build(c) for c in self.channels)),
            (OP_STATISTICS, _build(Statistics(
                message_count=sum(self.counts.values()), schema_count=len(self.schemas),
                channel_count=len(self.channels), attachment_count=0,
                metadata_count=len(self._metadata_indexes),
                chunk_count=len(self._chunk_indexes),
                message_start_time=self.t_min or 0, message_end_time=self.t_max or 0,
                channel_message_counts=dict(self.counts)))),
            (OP_CHUNK_INDEX, b"".join(_build(c) for c in self._chunk_indexes)),
            (OP_METADATA_INDEX, b"".join(_build(m) for m in self._metadata_indexes)),
        ]
        summary = bytearray()
        offsets = bytearray()
        for op, blob in groups:
            if blob:
                offsets += _build(SummaryOffset(group_opcode=op,
                                                group_start=summary_start + len(summary),
                                                group_length=len(blob)))
                summary += blob
        offset_start = summary_start + len(summary)
        summary += offsets
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, offset_start), crc)
        self._fh.write(bytes(summary) + _build(Footer(summary_start=summary_start,
                                                      summary_offset_start=offset_start,
                                                      summary_crc=crc)) + MAGIC)
        self._fh.flush()
