"""Message and MessageIndex records, packed and found with numpy: the only MCAP records
this library handles itself (every other one, chunk decompression and CRC checks come
from ``mcap``, :mod:`nnac_ros.bag._scan`), because mcap's per-message objects cost several
times as much per message, in writing, reading and walking the records (the figures:
docs/benchmarks.md).

Record layout (https://mcap.dev/spec): opcode u8, length u64, channel u16, sequence u32,
log time u64, publish time u64, payload.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np
from mcap.opcode import Opcode

from .errors import BagError

#: Bytes of a Message record before its payload: opcode, length, channel, sequence,
#: log time, publish time.
MESSAGE_PREFIX = 1 + 8 + 2 + 4 + 8 + 8

_OP = int(Opcode.MESSAGE)
#: The head of every MCAP record: opcode u8, body length u64.
RECORD_HEAD = struct.Struct("<BQ")
_MSG_HEAD = struct.Struct("<BQHIQQ")
_INDEX_HEAD = struct.Struct("<BQHI")   # MessageIndex: opcode, length, channel, array bytes


def message_dtype(payload: int) -> np.dtype:
    """Packed numpy dtype of a Message record with a fixed ``payload`` size."""
    return np.dtype([("op", "u1"), ("len", "<u8"), ("ch", "<u2"), ("seq", "<u4"),
                     ("log", "<u8"), ("pub", "<u8"), ("data", f"V{payload}")])


def pack_message(channel: int, sequence: int, log_time: int, publish_time: int,
                 data: bytes) -> bytes:
    """One Message record."""
    return _MSG_HEAD.pack(_OP, MESSAGE_PREFIX - 9 + len(data), channel, sequence & 0xFFFFFFFF,
                          log_time, publish_time) + data


def pack_messages(channel: np.ndarray, sequence: np.ndarray, log_time: np.ndarray,
                  publish_time: np.ndarray, payload: np.ndarray) -> np.ndarray:
    """Message records of equal-sized payloads (``payload``: 1-D ``V<n>``), as one array."""
    width = payload.dtype.itemsize
    recs = np.empty(len(channel), dtype=message_dtype(width))
    recs["op"], recs["len"], recs["ch"], recs["seq"] = (_OP, MESSAGE_PREFIX - 9 + width, channel,
                                                       sequence & 0xFFFFFFFF)
    recs["log"], recs["pub"], recs["data"] = log_time, publish_time, payload
    return recs


def message_index(channel: int, log_time: np.ndarray, offset: np.ndarray) -> bytes:
    """A MessageIndex record: (log time, offset) pairs in offset order."""
    order = np.argsort(offset, kind="stable")
    pairs = np.empty((len(offset), 2), dtype="<u8")
    pairs[:, 0], pairs[:, 1] = log_time[order], offset[order]
    return _INDEX_HEAD.pack(int(Opcode.MESSAGE_INDEX), 2 + 4 + pairs.nbytes, channel,
                            pairs.nbytes) + pairs.tobytes()


def gather(u8: np.ndarray, offs: np.ndarray, width: int, dtype: str) -> np.ndarray:
    """Read one little-endian field of ``width`` bytes at each offset in ``offs``."""
    idx = offs[:, None] + np.arange(width, dtype=np.int64)
    return np.ascontiguousarray(u8[idx]).view(dtype).reshape(-1)


def message_offsets(buf: bytes, where: str) -> tuple[np.ndarray, list[tuple[int, int, int]]]:
    """Offsets of the Message records in decompressed chunk ``buf``, and its other records
    as ``(opcode, start, end)``.

    A chunk of equal-sized Message records only (a Float64 / Clock table: every record is
    43 bytes) is checked at once: from record 0 of length ``L``, every ``k*L`` holds
    opcode 0x05 and the same length, so by induction each is a true record boundary.
    Any other chunk is walked record by record. BagError if the records do not tile
    ``buf`` exactly (a corrupt chunk).
    """
    u8 = np.frombuffer(buf, dtype=np.uint8)
    end = len(buf)
    if end >= 9:
        op, n = RECORD_HEAD.unpack_from(buf, 0)
        if op == _OP and end % (9 + n) == 0:
            offs = np.arange(0, end, 9 + n, dtype=np.int64)
            if (u8[offs] == _OP).all() and (gather(u8, offs + 1, 8, "<u8") == n).all():
                return offs, []
    offs, other, pos = [], [], 0
    unpack = RECORD_HEAD.unpack_from
    while pos + 9 <= end:
        op, n = unpack(buf, pos)
        if op == _OP:
            offs.append(pos)
        else:
            other.append((op, pos, pos + 9 + n))
        pos += 9 + n
    if pos != end:
        raise BagError(f"{where}: chunk records do not tile the chunk (corrupt chunk)")
    return np.asarray(offs, dtype=np.int64), other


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
        step, length = int(rec_len[0]) + 9, rec_len - (MESSAGE_PREFIX - 9)
        if step >= MESSAGE_PREFIX and (rec_len == rec_len[0]).all() and (
                len(offs) == 1 or (np.diff(offs) == step).all()):
            # one contiguous run of equal records: read the fields through a structured view
            view = np.frombuffer(buf, dtype=message_dtype(step - MESSAGE_PREFIX),
                                 count=len(offs), offset=int(offs[0]))
            return cls(buf, offs, view["ch"].copy(), view["log"].astype(np.int64),
                       view["pub"].astype(np.int64), length)
        return cls(buf, offs, gather(u8, offs + 9, 2, "<u2"), gather(u8, offs + 15, 8, "<i8"),
                   gather(u8, offs + 23, 8, "<i8"), length)

    def payload(self, i: int) -> bytes:
        """The serialized payload of message ``i``."""
        o = int(self.offsets[i]) + MESSAGE_PREFIX
        return self.buf[o:o + int(self.length[i])]

    def payload_array(self, index: np.ndarray) -> np.ndarray | None:
        """The payloads of messages ``index`` as one ``V<n>`` array, or None when their
        sizes differ."""
        lens = self.length[index]
        if not len(index) or (lens != lens[0]).any():
            return None
        width = int(lens[0])
        if not width:
            return np.zeros(len(index), "V0")
        return gather(np.frombuffer(self.buf, np.uint8), self.offsets[index] + MESSAGE_PREFIX,
                      width, f"V{width}")
