"""Linear scan of an MCAP data section, tolerant of truncation and corruption.

:func:`scan` walks the file record by record from the magic to the DataEnd record and
keeps everything it could parse before the first bad byte. It never raises for a
damaged file; instead :attr:`Scan.stop_reason` says why and where it stopped. The
reader refuses such a file, the verifier reports it, and the recoverer uses exactly
what was kept.
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zstandard

from ._mcap import (MAGIC, MESSAGE_PREFIX, OP_CHANNEL, OP_CHUNK, OP_DATA_END, OP_FOOTER, OP_HEADER,
                    OP_MESSAGE, OP_SCHEMA, BagError, op_name, ChannelRec, MessageBlock, SchemaRec,
                    _Cursor, decompress, message_offsets, parse_channel, parse_chunk_head,
                    parse_schema, walk)

_BQ = struct.Struct("<BQ")


@dataclass
class ChunkInfo:
    offset: int
    length: int
    messages: int
    start_time: int
    end_time: int
    crc: int           # 0 = writer did not store one


@dataclass
class Scan:
    """Everything recovered from one MCAP file's data section."""

    path: Path
    size: int
    profile: str | None = None
    library: str | None = None
    schemas: dict[int, SchemaRec] = field(default_factory=dict)
    channels: dict[int, ChannelRec] = field(default_factory=dict)
    blocks: list[MessageBlock] = field(default_factory=list)
    chunks: list[ChunkInfo] = field(default_factory=list)
    loose_messages: int = 0
    data_end: tuple[int, int] | None = None  # (offset of DataEnd record, stored crc)
    data_crc: int | None = None              # crc32 of bytes before DataEnd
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
        out = {cid: 0 for cid in self.channels}
        for b in self.blocks:
            ids, n = np.unique(b.channel, return_counts=True)
            for cid, k in zip(ids.tolist(), n.tolist()):
                out[cid] = out.get(cid, 0) + k
        return out

    def topic_type(self, cid: int) -> tuple[str, str]:
        ch = self.channels[cid]
        sch = self.schemas.get(ch.schema_id)
        return ch.topic, (sch.name if sch else "")


def read_bytes(path: Path) -> bytes:
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise BagError(f"{path}: file not found") from None
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror or exc}") from None


def _partial_chunk(s: Scan, buf: bytes, rec: int, end: int) -> None:
    """Count the messages of the truncated chunk at ``rec`` as well as possible.

    Exact when every Message record seen so far has one size ``L`` and chunks hold only
    Message records (as this library writes them): the chunk header's uncompressed
    size divided by ``L``. Otherwise the whole Message records found in the part of the
    chunk that still decompresses (a lower bound).
    """
    try:
        c = _Cursor(buf, rec + 9, end)
        _, _, size, _ = struct.unpack("<QQQI", c.take(28))
    except (ValueError, struct.error):
        return
    sizes = {int(x) for b in s.blocks for x in np.unique(b.length)}
    if s.chunks_only_messages and len(sizes) == 1:
        rec_size = sizes.pop() + MESSAGE_PREFIX
        if size % rec_size == 0:
            s.partial_chunk_messages, s.partial_chunk_exact = size // rec_size, True
            return
    try:
        compression = c.string()
        c.take(8)
        data = buf[c.pos:end]
        if compression == "zstd":
            raw = zstandard.ZstdDecompressor().decompressobj().decompress(data)
        elif compression == "":
            raw = data
        else:
            return
    except (ValueError, UnicodeDecodeError, struct.error, zstandard.ZstdError):
        return
    s.partial_chunk_messages = sum(1 for op, _, _ in walk(raw, 0, len(raw)) if op == OP_MESSAGE)


def scan(path: Path, buf: bytes | None = None) -> Scan:
    """Scan the data section of the MCAP file at ``path`` (bytes ``buf`` if given)."""
    buf = read_bytes(path) if buf is None else buf
    s = Scan(Path(path), len(buf))
    where = str(path)
    if len(buf) < 8 or buf[:8] != MAGIC:
        if not buf or not MAGIC.startswith(bytes(buf[:8])):   # empty, or not MCAP at all: unreadable
            raise BagError(f"{path}: " + ("empty file" if not buf else "not an MCAP file (no MCAP magic at its start)") + "; "
                           f"expected a rosbag2 bag directory or a .mcap file")
        s.stop_reason = f"truncated inside the MCAP magic (file is {len(buf)} bytes)"
        return s
    loose: list[int] = []

    def flush_loose() -> None:
        if loose:
            s.blocks.append(MessageBlock.from_offsets(buf, np.asarray(loose, np.int64)))
            loose.clear()

    pos = 8
    first = True
    for op, rec, stop in walk(buf, 8, len(buf)):
        body = memoryview(buf)[rec + 9:stop]
        pos = stop
        try:
            if first:
                if op != OP_HEADER:
                    raise ValueError("first record is not a Header")
                c = _Cursor(body)
                s.profile, s.library = c.string(), c.string()
                first = False
            elif op == OP_SCHEMA:
                r = parse_schema(body)
                s.schemas[r.id] = r
            elif op == OP_CHANNEL:
                ch = parse_channel(body)
                s.channels[ch.id] = ch
            elif op == OP_MESSAGE:
                if stop - rec < 31:
                    raise ValueError("Message record shorter than its fixed fields")
                loose.append(rec)
                s.loose_messages += 1
            elif op == OP_CHUNK:
                h = parse_chunk_head(buf, rec + 9, stop)
                raw = decompress(memoryview(buf)[h.data_start:h.data_start + h.data_len],
                                 h.compression, h.uncompressed_size)
                if h.crc and zlib.crc32(raw) != h.crc:
                    raise ValueError("chunk CRC mismatch")
                offs, other = message_offsets(raw, f"{where} chunk at {rec}")
                s.chunks_only_messages &= not other
                for iop, a, b in other:
                    if iop == OP_SCHEMA:
                        r = parse_schema(raw[a + 9:b])
                        s.schemas[r.id] = r
                    elif iop == OP_CHANNEL:
                        ch = parse_channel(raw[a + 9:b])
                        s.channels[ch.id] = ch
                block = MessageBlock.from_offsets(raw, offs)
                if (block.length < 0).any():
                    raise ValueError("Message record shorter than its fixed fields")
                flush_loose()
                s.blocks.append(block)
                s.chunks.append(ChunkInfo(rec, stop - rec, len(offs), h.start_time,
                                          h.end_time, h.crc))
            elif op == OP_DATA_END:
                flush_loose()
                s.data_end = (rec, struct.unpack_from("<I", buf, rec + 9)[0])
                s.data_crc = zlib.crc32(memoryview(buf)[:rec])
                s.stop_offset = stop
                return s
            elif op == OP_FOOTER:
                raise ValueError("Footer before DataEnd")
        except (ValueError, BagError, UnicodeDecodeError, struct.error,
                zstandard.ZstdError) as exc:
            flush_loose()
            s.stop_offset = rec
            s.stop_reason = f"bad {op_name(op)} record at byte {rec}: {exc}"
            return s
    flush_loose()
    s.stop_offset = pos
    if first:
        s.stop_reason = f"truncated inside the Header record (file is {len(buf)} bytes)"
    elif pos + 9 > len(buf):
        s.stop_reason = f"truncated at byte {len(buf)} (no DataEnd record; file ends " \
                        f"{len(buf) - pos} bytes into a record header)"
    else:
        op, n = _BQ.unpack_from(buf, pos)
        s.stop_reason = (f"truncated at byte {len(buf)}: {op_name(op)} record at byte {pos} "
                         f"declares {n} bytes, {len(buf) - pos - 9} present (no DataEnd)")
        if op == OP_CHUNK:
            _partial_chunk(s, buf, pos, len(buf))
    return s
