"""Message and MessageIndex records, packed and found with numpy: the only MCAP records
this library handles itself (every other one, chunk decompression and CRC checks come
from ``mcap``, :mod:`nnac_ros.bag._scan`), because mcap's per-message objects cost too
much. mcap 1.6 against this module on 250,000 Float64 messages of 25 topics, best of 3,
on this project's 2-core machine with nothing else running:

======================================  ==============  ======================
path                                    mcap            here
======================================  ==============  ======================
write one message at a time             3.2 us/msg      1.0 us/msg
  (``Writer.add_message``; a bare
  ``records.Message.write``: 1.5)
write equal-sized payloads in bulk      3.2 us/msg      0.22 us/msg
  (``BagWriter.write_many``)
read every message (``iter_messages``)  1.84 s          0.075 s (``read_bag``)
walk every record                       0.78 s          0.033 s (``_scan.scan``)
  (``StreamReader(validate_crcs)``)
======================================  ==============  ======================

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
    recs["op"] = _OP
    recs["len"] = MESSAGE_PREFIX - 9 + width
    recs["ch"] = channel
    recs["seq"] = sequence & 0xFFFFFFFF
    recs["log"] = log_time
    recs["pub"] = publish_time
    recs["data"] = payload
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
    """Offsets of Message records in decompressed chunk ``buf`` plus its other records.

    Runs of equal-sized Message records (the usual case: every Float64 / Clock record
    is 43 bytes) are found with numpy: from a record boundary ``p`` with length ``L``
    the candidates ``p + k*L`` are checked for opcode 0x05 and the same length; by
    induction each one that passes is a true record boundary, so this is exact.
    The other records come back as ``(opcode, start, end)``.

    Raises
    ------
    BagError
        If the records do not tile ``buf`` exactly (a corrupt chunk).
    """
    u8 = np.frombuffer(buf, dtype=np.uint8)
    runs: list[np.ndarray] = []
    single: list[int] = []
    other: list[tuple[int, int, int]] = []
    unpack = RECORD_HEAD.unpack_from
    pos, end, window, scalar_left = 0, len(buf), 64, 0
    try:
        while pos < end:
            op, n = unpack(buf, pos)
            step = 9 + n
            if op != _OP:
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
            ok = (u8[cand] == _OP) & (gather(u8, cand + 1, 8, "<u8") == n)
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
