"""MCAP records through the ``mcap`` package: framing, parsing, chunk data, footer, summary.

Records are parsed by :mod:`mcap.records` (``Schema.read`` ...), named by
:class:`mcap.opcode.Opcode`, chunks are decompressed and CRC-checked by
:func:`mcap.stream_reader.get_chunk_data_stream`, and the summary section is read by
:meth:`mcap.reader.SeekingReader.get_summary`. What this module adds is the framing
that never trusts a length field beyond the bytes actually present (:func:`walk`), so
that the same code serves reading, verification and recovery of truncated files, and
a strict byte stream under the parsers, so that a field running past its record is an
error instead of a short read.

Message records are the exception: :mod:`nnac_ros.bag._fast` packs and finds them
with numpy (its docstring has the measurements).
"""
from __future__ import annotations

import io
import struct
from collections.abc import Iterator

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import FOOTER_SIZE, make_reader
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, McapRecord,
                          Schema, Statistics)
from mcap.stream_reader import get_chunk_data_stream
from mcap.summary import Summary
from mcap.writer import MCAP0_MAGIC as MAGIC

from ._fast import MESSAGE_PREFIX, MessageBlock, gather  # noqa: F401 (importable from here)
from .errors import BagError

__all__ = ["MAGIC", "FOOTER_SIZE", "Opcode", "op_name", "walk", "read_record", "chunk_data",
           "read_footer", "summary", "PARSE_ERRORS"]

_BQ = struct.Struct("<BQ")
_READERS = {Opcode.HEADER: Header.read, Opcode.SCHEMA: Schema.read,
            Opcode.CHANNEL: Channel.read, Opcode.CHUNK: Chunk.read,
            Opcode.DATA_END: DataEnd.read, Opcode.FOOTER: Footer.read,
            Opcode.STATISTICS: Statistics.read, Opcode.CHUNK_INDEX: ChunkIndex.read}
_COMPRESSIONS = ("", "zstd", "lz4")

#: What parsing a damaged record may raise (mcap, struct, utf-8, zstd and our own).
PARSE_ERRORS: tuple[type[Exception], ...] = (ValueError, McapError, struct.error, BagError)
try:
    import zstandard
    PARSE_ERRORS += (zstandard.ZstdError,)
except ImportError:  # pragma: no cover - zstandard is a dependency
    pass


def op_name(op: int) -> str:
    """``'MessageIndex (0x07)'`` style name of an MCAP opcode (the spec's record name)."""
    try:
        name = "".join(w.capitalize() for w in Opcode(op).name.split("_"))
    except ValueError:
        name = "unknown record"
    return f"{name} (0x{op:02x})"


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


class _Exact(io.BytesIO):
    """A byte stream whose reads never come back short (mcap's reader trusts lengths)."""

    def read(self, n: int | None = -1) -> bytes:
        out = super().read(n)
        if n is not None and n >= 0 and len(out) != n:
            raise ValueError(f"field of {n} bytes runs past the record end")
        return out


def read_record(op: int, body: bytes | memoryview) -> McapRecord | None:
    """The mcap record of opcode ``op`` with body ``body`` (None for the opcodes a bag
    reader skips: Message, MessageIndex, Metadata, attachments, unknown).

    Raises
    ------
    ValueError
        If a field runs past the body or a string is not UTF-8.
    """
    parse = _READERS.get(op)
    return None if parse is None else parse(ReadDataStream(_Exact(bytes(body))))


def chunk_data(chunk: Chunk) -> bytes:
    """The decompressed records of ``chunk``, its CRC checked by mcap when it has one.

    Raises
    ------
    ValueError
        On an unknown compression, a CRC mismatch (mcap's ``CRCValidationError``) or a
        size that differs from the chunk header's.
    """
    if chunk.compression not in _COMPRESSIONS:
        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
    stream, size = get_chunk_data_stream(chunk, validate_crc=True)
    raw = stream.read(size)
    if len(raw) != chunk.uncompressed_size:
        raise ValueError(f"chunk decompressed to {len(raw)} bytes, header says "
                         f"{chunk.uncompressed_size}")
    return raw


def read_footer(buf: memoryview | bytes) -> Footer | None:
    """The Footer record, or None if the file does not end with a footer and the magic."""
    if len(buf) < 8 + FOOTER_SIZE + 8 or bytes(buf[-8:]) != MAGIC:
        return None
    at = len(buf) - 8 - FOOTER_SIZE
    op, n = _BQ.unpack_from(buf, at)
    if op != Opcode.FOOTER or n != FOOTER_SIZE - 9:
        return None
    return read_record(op, buf[at + 9:at + FOOTER_SIZE])


def summary(buf: bytes, where: str) -> Summary | None:
    """The summary section as mcap reads it, or None if the file has no footer/summary.

    Raises
    ------
    BagError
        If the footer points outside the file or the section is not whole records.
    """
    footer = read_footer(buf)
    if footer is None or footer.summary_start == 0:
        return None
    start, end = footer.summary_start, len(buf) - 8 - FOOTER_SIZE
    if not 8 <= start <= end:
        raise BagError(f"{where}: footer points to a summary at offset {start} outside the file")
    last = start
    for _, _, last in walk(buf, start, end):
        pass
    if last != end:
        raise BagError(f"{where}: summary section is not a whole number of records")
    try:
        return make_reader(io.BytesIO(buf)).get_summary()
    except PARSE_ERRORS as exc:
        raise BagError(f"{where}: bad summary section: {exc}") from None


class _LegacySummary:
    """:func:`read_summary`'s result: ``statistics`` as a tuple
    ``(messages, start, end, {channel: count}, chunks)``."""

    def __init__(self, s: Summary) -> None:
        self.schemas, self.channels = s.schemas, s.channels
        st = s.statistics
        self.statistics = None if st is None else (
            st.message_count, st.message_start_time, st.message_end_time,
            dict(st.channel_message_counts), st.chunk_count)


def read_summary(buf: bytes, where: str) -> _LegacySummary | None:
    """Deprecated: :func:`summary` with the statistics as a tuple (``reader.bag_info``
    reads it so; new code takes mcap's :class:`~mcap.summary.Summary` from :func:`summary`)."""
    s = summary(buf, where)
    return None if s is None else _LegacySummary(s)
