"""The streaming MCAP writer under :class:`~nnac_ros.bag.writer.BagWriter`.

Every record but Message and MessageIndex is an :mod:`mcap.records` record written by
mcap's :class:`~mcap.data_stream.RecordBuilder`; those two are packed by
:mod:`nnac_ros.bag._fast` (one at a time or many at once; its docstring has the
measurements against ``mcap.writer.Writer``). mcap's ``Writer`` is not used because it
puts Schema and Channel records inside the open chunk, where a SIGKILLed recorder loses
them with it, and because an array of messages cannot be handed to it.
"""
from __future__ import annotations

import os
import zlib
from typing import IO

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC as MAGIC

from ._fast import message_index, pack_message, pack_messages


def _build(rec: McapRecord) -> bytes:
    b = RecordBuilder()
    rec.write(b)
    return b.end()


class McapFileWriter:
    """Streaming MCAP writer: zstd chunks with CRCs, message indexes, full summary.

    Schema and Channel records go to the data section outside chunks as soon as they
    are added (and are flushed to the OS), so every complete chunk that follows can be
    decoded on its own; they are repeated in the summary. ``flush`` closes the open
    chunk. ``counts`` (messages per channel id) are also the next sequence numbers.
    """

    def __init__(self, fh: IO[bytes], *, profile: str, library: str, chunk_size: int,
                 compression: str) -> None:
        """``compression``: 'zstd' or '' (none)."""
        self._fh = fh
        self._chunk_size = int(chunk_size)
        self._compression = compression
        self._zstd = zstandard.ZstdCompressor(level=3) if compression else None
        self._pos = 0
        self._crc = 0
        self.schemas: list[Schema] = []
        self.channels: list[Channel] = []
        self.counts: dict[int, int] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self.t_min: int | None = None     # log times of the closed chunks
        self.t_max: int | None = None
        self._new_chunk()
        self._emit(MAGIC + _build(Header(profile=profile, library=library)))

    def _emit(self, data: bytes) -> None:
        self._fh.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)

    def _new_chunk(self) -> None:
        self._buf = bytearray()
        self._one: list[tuple[int, int, int]] = []          # (channel, log time, offset)
        self._many: list[tuple[np.ndarray, ...]] = []       # the same, as arrays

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
        self._emit(_build(c))
        self._fh.flush()  # a topic is on disk once added, even if killed before a chunk
        return c.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self.close_chunk()
        rec = _build(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(rec), name=name))
        self._emit(rec)

    def add_message(self, channel_id: int, log_time: int, publish_time: int,
                    data: bytes) -> None:
        seq = self.counts[channel_id]
        self.counts[channel_id] = seq + 1
        self._one.append((channel_id, log_time, len(self._buf)))
        self._buf += pack_message(channel_id, seq, log_time, publish_time, data)
        if len(self._buf) >= self._chunk_size:
            self.close_chunk()

    def add_fixed(self, channel: np.ndarray, log_time: np.ndarray, publish_time: np.ndarray,
                  payload: np.ndarray) -> None:
        """Append many messages whose payloads (``payload``: 1-D, of a void dtype ``V<n>``)
        all have the same size, in the order given."""
        n = len(channel)
        seq = np.empty(n, dtype=np.int64)          # each channel's sequence continues
        for cid in np.unique(channel).tolist():
            m = channel == cid
            k = int(m.sum())
            seq[m] = np.arange(self.counts[cid], self.counts[cid] + k)
            self.counts[cid] += k
        recs = pack_messages(channel, seq, log_time, publish_time, payload)
        size = recs.dtype.itemsize
        i = 0
        while i < n:
            j = min(n, i + max(1, -(-(self._chunk_size - len(self._buf)) // size)))
            self._many.append((channel[i:j].astype(np.int64), log_time[i:j].astype(np.int64),
                               len(self._buf) + np.arange(j - i, dtype=np.int64) * size))
            self._buf += recs[i:j].tobytes()
            if len(self._buf) >= self._chunk_size:
                self.close_chunk()
            i = j

    def close_chunk(self) -> None:
        """Compress and write the open chunk with its message indexes (no-op if empty)."""
        if not self._buf:
            return
        parts = self._many + ([tuple(np.array(self._one, np.int64).T)] if self._one else [])
        ch, lt, offs = (np.concatenate(x) for x in zip(*parts))
        c0, c1 = int(lt.min()), int(lt.max())
        raw = bytes(self._buf)
        data = self._zstd.compress(raw) if self._zstd else raw
        chunk = _build(Chunk(compression=self._compression, data=data,
                             message_start_time=c0, message_end_time=c1,
                             uncompressed_crc=zlib.crc32(raw), uncompressed_size=len(raw)))
        start = self._pos
        self._emit(chunk)
        index_start = self._pos
        offsets: dict[int, int] = {}
        indexes = b""
        for cid in np.unique(ch).tolist():
            offsets[cid] = index_start + len(indexes)
            indexes += message_index(cid, lt[ch == cid], offs[ch == cid])
        self._emit(indexes)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=c0, message_end_time=c1, chunk_start_offset=start,
            chunk_length=len(chunk), message_index_offsets=offsets,
            message_index_length=len(indexes), compression=self._compression,
            compressed_size=len(data), uncompressed_size=len(raw)))
        self.t_min = c0 if self.t_min is None else min(self.t_min, c0)
        self.t_max = c1 if self.t_max is None else max(self.t_max, c1)
        self._new_chunk()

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
            (Opcode.SCHEMA, b"".join(_build(s) for s in self.schemas)),
            (Opcode.CHANNEL, b"".join(_build(c) for c in self.channels)),
            (Opcode.STATISTICS, _build(Statistics(
                message_count=sum(self.counts.values()), schema_count=len(self.schemas),
                channel_count=len(self.channels), attachment_count=0,
                metadata_count=len(self._metadata_indexes),
                chunk_count=len(self._chunk_indexes),
                message_start_time=self.t_min or 0, message_end_time=self.t_max or 0,
                channel_message_counts=dict(self.counts)))),
            (Opcode.CHUNK_INDEX, b"".join(_build(c) for c in self._chunk_indexes)),
            (Opcode.METADATA_INDEX, b"".join(_build(m) for m in self._metadata_indexes)),
        ]
        summary, offsets = bytearray(), bytearray()
        for op, blob in groups:
            if blob:
                offsets += _build(SummaryOffset(group_opcode=op,
                                                group_start=summary_start + len(summary),
                                                group_length=len(blob)))
                summary += blob
        offset_start = summary_start + len(summary)
        summary += offsets
        footer = Footer(summary_start=summary_start, summary_offset_start=offset_start,
                        summary_crc=0)
        # the summary CRC covers the summary and the footer up to its own crc field
        footer.summary_crc = zlib.crc32(_build(footer)[:-4], zlib.crc32(summary))
        self._fh.write(bytes(summary) + _build(footer) + MAGIC)
        self._fh.flush()
