"""An MCAP file read record by record, tolerant of truncation and corruption.

Records are parsed by :mod:`mcap.records`, chunks decompressed and CRC-checked by
:func:`mcap.stream_reader.get_chunk_data_stream`. What this module adds is framing that
never trusts a length beyond the bytes present (:func:`walk`) and a strict byte stream
under mcap's parsers (a field running past its record is an error, not a short read),
so that one :func:`scan` serves reading, verification and recovery of a damaged file:
it keeps all it could parse before the first bad byte, and :attr:`Scan.stop_reason`
says why and where it stopped. Message records are :mod:`nnac_ros.bag._fast`'s.
"""
from __future__ import annotations

import io
import struct
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import FOOTER_SIZE
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, McapRecord, Schema
from mcap.stream_reader import get_chunk_data_stream
from mcap.writer import MCAP0_MAGIC as MAGIC

from ._fast import MESSAGE_PREFIX, RECORD_HEAD, MessageBlock, message_offsets
from .errors import BagError

_READERS = {Opcode.HEADER: Header.read, Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read,
            Opcode.CHUNK: Chunk.read, Opcode.DATA_END: DataEnd.read, Opcode.FOOTER: Footer.read}

#: What parsing a damaged record may raise (mcap, struct, utf-8, zstd and our own).
PARSE_ERRORS = (ValueError, McapError, struct.error, BagError, zstandard.ZstdError)


def op_name(op: int) -> str:
    """``'MessageIndex (0x07)'`` style name of an MCAP opcode (the spec's record name)."""
    try:
        name = "".join(w.capitalize() for w in Opcode(op).name.split("_"))
    except ValueError:
        name = "unknown record"
    return f"{name} (0x{op:02x})"


def walk(buf: memoryview | bytes, pos: int, end: int) -> Iterator[tuple[int, int, int]]:
    """Yield ``(opcode, record_start, body_end)`` for each whole record in ``buf[pos:end]``;
    stop silently at the first record whose length runs past ``end``."""
    unpack = RECORD_HEAD.unpack_from
    while pos + 9 <= end:
        op, n = unpack(buf, pos)
        stop = pos + 9 + n
        if stop > end:
            return
        yield op, pos, stop
        pos = stop


class _Exact(io.BytesIO):
    """A byte stream whose reads never come back short (mcap's parsers trust lengths)."""

    def read(self, n: int | None = -1) -> bytes:
        out = super().read(n)
        if n is not None and n >= 0 and len(out) != n:
            raise ValueError(f"field of {n} bytes runs past the record end")
        return out


def read_record(op: int, body: bytes | memoryview) -> McapRecord | None:
    """The mcap record of opcode ``op`` with body ``body`` (None for the opcodes a scan
    skips: Message, indexes, Metadata, the summary's, unknown); ValueError if a field runs
    past the body or a string is not UTF-8."""
    parse = _READERS.get(op)
    return None if parse is None else parse(ReadDataStream(_Exact(bytes(body))))


def read_footer(buf: memoryview | bytes) -> Footer | None:
    """The Footer record, or None if the file does not end with a footer and the magic."""
    if len(buf) < 8 + FOOTER_SIZE + 8 or bytes(buf[-8:]) != MAGIC:
        return None
    at = len(buf) - 8 - FOOTER_SIZE
    op, n = RECORD_HEAD.unpack_from(buf, at)
    if op != Opcode.FOOTER or n != FOOTER_SIZE - 9:
        return None
    return read_record(op, buf[at + 9:at + FOOTER_SIZE])


class ChunkInfo(NamedTuple):
    offset: int
    length: int
    crc: int           # 0 = writer did not store one


@dataclass
class Scan:
    """Everything recovered from one MCAP file's data section."""

    path: Path
    profile: str | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    blocks: list[MessageBlock] = field(default_factory=list)
    chunks: list[ChunkInfo] = field(default_factory=list)
    data_end: tuple[int, int] | None = None  # (offset of DataEnd record, stored crc)
    stop_offset: int = 0
    stop_reason: str | None = None           # None: data section complete
    partial_chunk_messages: int | None = None
    partial_chunk_exact: bool = False
    chunks_only_messages: bool = True        # no Schema/Channel/... records inside chunks

    @property
    def whole(self) -> bool:
        return self.stop_reason is None

    @property
    def message_count(self) -> int:
        return sum(len(b.offsets) for b in self.blocks)

    def channel_counts(self) -> dict[int, int]:
        ids, n = np.unique(np.concatenate([np.zeros(0, np.uint16)] + [b.channel for b in self.blocks]),
                           return_counts=True)
        return {cid: 0 for cid in self.channels} | dict(zip(ids.tolist(), n.tolist()))

    def topic_type(self, cid: int) -> tuple[str, str]:
        ch = self.channels[cid]
        sch = self.schemas.get(ch.schema_id)
        return ch.topic, (sch.name if sch else "")

    def time_range(self) -> tuple[int, int] | None:
        """(min, max) log time of the messages kept, or None without messages."""
        times = [b.log_time for b in self.blocks if len(b.log_time)]
        return (int(min(t.min() for t in times)), int(max(t.max() for t in times))) if times else None

    def topic_positions(self, pos: Mapping[str, int]) -> list[np.ndarray]:
        """Per block, per message: ``pos[topic]`` of its topic, -1 for topics not in ``pos``."""
        hi = max([0, *self.channels, *(int(b.channel.max()) for b in self.blocks if len(b.channel))])
        lut = np.full(hi + 1, -1, dtype=np.int64)
        for cid, ch in self.channels.items():
            lut[cid] = pos.get(ch.topic, -1)
        return [lut[b.channel] for b in self.blocks]

    def define(self, rec) -> None:
        """Keep a Schema or Channel record (the one place both are dispatched)."""
        if isinstance(rec, Schema):
            self.schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            self.channels[rec.id] = rec


def read_bytes(path: Path) -> bytes:
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise BagError(f"{path}: file not found") from None
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror or exc}") from None


def _partial_chunk(s: Scan, buf: bytes, rec: int, end: int) -> None:
    """Count the messages of the truncated chunk at ``rec``: exactly when every Message
    record seen has one size ``L`` and chunks hold only Message records (as this library
    writes them: the uncompressed size over ``L``), else those in the part that still
    decompresses (a lower bound). The header is read field by field as
    :meth:`mcap.records.Chunk.read` does, since mcap cannot parse a cut record."""
    head = ReadDataStream(io.BytesIO(buf[rec + 9:end]))
    try:
        head.read8(), head.read8()              # message start, end time
        size = head.read8()
        head.read4()                            # crc
    except PARSE_ERRORS:
        return
    sizes = {int(x) for b in s.blocks for x in np.unique(b.length)}
    if s.chunks_only_messages and len(sizes) == 1:
        rec_size = sizes.pop() + MESSAGE_PREFIX
        if size % rec_size == 0:
            s.partial_chunk_messages, s.partial_chunk_exact = size // rec_size, True
            return
    try:
        compression = head.read_prefixed_string()
        head.read8()                            # data length (cut)
        data = buf[rec + 9 + head.count:end]
        if compression == "zstd":
            raw = zstandard.ZstdDecompressor().decompressobj().decompress(data)
        elif compression == "":
            raw = data
        else:
            return
    except PARSE_ERRORS:
        return
    s.partial_chunk_messages = sum(1 for op, _, _ in walk(raw, 0, len(raw))
                                   if op == Opcode.MESSAGE)


def _add_chunk(s: Scan, chunk: Chunk, rec: int, stop: int) -> None:
    """Keep the records of ``chunk``, decompressed and its CRC checked by mcap when it has
    one; ValueError on an unknown compression, a CRC mismatch or a wrong size."""
    if chunk.compression not in ("", "zstd", "lz4"):
        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
    stream, size = get_chunk_data_stream(chunk, validate_crc=True)
    raw = stream.read(size)
    if len(raw) != chunk.uncompressed_size:
        raise ValueError(f"chunk decompressed to {len(raw)} bytes, header says "
                         f"{chunk.uncompressed_size}")
    offs, other = message_offsets(raw, f"{s.path} chunk at {rec}")
    s.chunks_only_messages &= not other
    for op, a, b in other:
        s.define(read_record(op, raw[a + 9:b]))
    block = MessageBlock.from_offsets(raw, offs)
    if (block.length < 0).any():
        raise ValueError("Message record shorter than its fixed fields")
    s.blocks.append(block)
    s.chunks.append(ChunkInfo(rec, stop - rec, chunk.uncompressed_crc))


def scan(path: Path, buf: bytes | None = None) -> Scan:
    """Scan the data section of the MCAP file at ``path`` (bytes ``buf`` if given)."""
    buf = read_bytes(path) if buf is None else buf
    s = Scan(Path(path))
    if buf[:8] != MAGIC:
        if not buf or not MAGIC.startswith(bytes(buf[:8])):   # empty, or not MCAP at all: unreadable
            why = "empty file" if not buf else "not an MCAP file (no MCAP magic at its start)"
            raise BagError(f"{path}: {why}; expected a rosbag2 bag directory or a .mcap file")
        s.stop_reason = f"truncated inside the MCAP magic (file is {len(buf)} bytes)"
        return s
    loose: list[int] = []          # Message records outside chunks, since the last block

    def flush_loose() -> None:
        if loose:
            s.blocks.append(MessageBlock.from_offsets(buf, np.asarray(loose, np.int64)))
            loose.clear()

    pos = 8
    for op, rec, stop in walk(buf, 8, len(buf)):
        pos = stop
        try:
            r = None if op == Opcode.MESSAGE else read_record(op, memoryview(buf)[rec + 9:stop])
            if rec == 8:
                if not isinstance(r, Header):
                    raise ValueError("first record is not a Header")
                s.profile = r.profile
            elif op == Opcode.MESSAGE:
                if stop - rec < MESSAGE_PREFIX:
                    raise ValueError("Message record shorter than its fixed fields")
                loose.append(rec)
            elif isinstance(r, Footer):
                raise ValueError("Footer before DataEnd")
            elif isinstance(r, (Chunk, DataEnd)):
                flush_loose()
                if isinstance(r, DataEnd):
                    s.data_end, s.stop_offset = (rec, r.data_section_crc), stop
                    return s
                _add_chunk(s, r, rec, stop)
            else:
                s.define(r)
        except PARSE_ERRORS as exc:
            flush_loose()
            s.stop_offset = rec
            s.stop_reason = f"bad {op_name(op)} record at byte {rec}: {exc}"
            return s
    flush_loose()
    s.stop_offset = pos
    if pos == 8:
        s.stop_reason = f"truncated inside the Header record (file is {len(buf)} bytes)"
    elif pos + 9 > len(buf):
        s.stop_reason = f"truncated at byte {len(buf)} (no DataEnd record; file ends " \
                        f"{len(buf) - pos} bytes into a record header)"
    else:
        op, n = RECORD_HEAD.unpack_from(buf, pos)
        s.stop_reason = (f"truncated at byte {len(buf)}: {op_name(op)} record at byte {pos} "
                         f"declares {n} bytes, {len(buf) - pos - 9} present (no DataEnd)")
        if op == Opcode.CHUNK:
            _partial_chunk(s, buf, pos, len(buf))
    return s
