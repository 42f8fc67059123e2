"""The message types the bag library knows natively, and their CDR encodings.

Definitions are in the ``ros2msg`` schema encoding as rosbag2_storage_mcap writes
them (root definition, then one ``====...`` + ``MSG: pkg/Type`` block per dependency;
comments omitted). Type hashes are the RIHS01 hashes shipped by Jazzy in
``share/<pkg>/msg/<Type>.json`` (identical to ``rosbags`` ``hash_rihs01``).
"""
from __future__ import annotations

import struct

import numpy as np

from .. import interface

FLOAT64, CLOCK, STRING, FLOAT64_ARRAY = interface.FLOAT64, interface.CLOCK, interface.STRING, interface.FLOAT64_ARRAY
DIAGNOSTIC_ARRAY = interface.DIAGNOSTIC_ARRAY

_SEP = "=" * 80

#: ros2msg schema text per type.
DEFINITIONS: dict[str, str] = {
    FLOAT64: "float64 data\n",
    CLOCK: ("builtin_interfaces/Time clock\n"
            f"\n{_SEP}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"),
    STRING: "string data\n",
    FLOAT64_ARRAY: ("MultiArrayLayout layout\nfloat64[] data\n"
                    f"\n{_SEP}\nMSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n"
                    f"\n{_SEP}\nMSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n"),
    # dependencies depth first, each level in sorted order (rosbag2's MessageDefinitionCache)
    DIAGNOSTIC_ARRAY: ("std_msgs/Header header\nDiagnosticStatus[] status\n"
                       f"\n{_SEP}\nMSG: diagnostic_msgs/DiagnosticStatus\n"
                       "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\n"
                       "byte level\nstring name\nstring message\nstring hardware_id\nKeyValue[] values\n"
                       f"\n{_SEP}\nMSG: diagnostic_msgs/KeyValue\nstring key\nstring value\n"
                       f"\n{_SEP}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
                       f"\n{_SEP}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"),
}

#: RIHS01 type description hashes (rosbag2 metadata ``type_description_hash``).
TYPE_HASHES: dict[str, str] = {
    FLOAT64: "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
    CLOCK: "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
    STRING: "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    FLOAT64_ARRAY: "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
    DIAGNOSTIC_ARRAY: "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
}

#: CDR encapsulation header: representation identifier CDR_LE (0x0001), options 0.
CDR_LE_HEADER = b"\x00\x01\x00\x00"
#: Float64 and Clock payloads (12 bytes each: the header and a float64, or int32 sec and
#: uint32 nanosec), as numpy records of either byte order.
_FIXED = {FLOAT64: np.dtype([("hdr", "V4"), ("data", "<f8")]),
          CLOCK: np.dtype([("hdr", "V4"), ("sec", "<i4"), ("nanosec", "<u4")])}


def decode_string(cdr: bytes) -> str:
    """``std_msgs/msg/String`` from CDR: header, uint32 length (with the NUL), bytes."""
    (n,) = struct.unpack_from("<I", cdr, 4)
    return bytes(cdr[8:8 + n]).rstrip(b"\0").decode("utf-8")


def encode_float64(value: float) -> bytes:
    """CDR (little endian) of ``std_msgs/msg/Float64(data=value)``: 12 bytes."""
    return CDR_LE_HEADER + struct.pack("<d", value)


def encode_clock(t_ns: int) -> bytes:
    """CDR of ``rosgraph_msgs/msg/Clock`` for time ``t_ns`` nanoseconds: 12 bytes."""
    return CDR_LE_HEADER + struct.pack("<iI", *divmod(int(t_ns), 1_000_000_000))


def encode_float64_array(values: np.ndarray) -> np.ndarray:
    """Vectorised :func:`encode_float64`: one ``V12`` element per value."""
    out = np.empty(len(values), dtype=_FIXED[FLOAT64])
    out["hdr"], out["data"] = np.void(CDR_LE_HEADER), values
    return out.view("V12")


def encode_clock_array(t_ns: np.ndarray) -> np.ndarray:
    """Vectorised :func:`encode_clock`: one ``V12`` element per time."""
    out = np.empty(len(t_ns), dtype=_FIXED[CLOCK])
    out["hdr"] = np.void(CDR_LE_HEADER)
    out["sec"], out["nanosec"] = np.divmod(np.asarray(t_ns, dtype=np.int64), 1_000_000_000)
    return out.view("V12")


def decode_fixed(u8: np.ndarray, payload_offsets: np.ndarray, msgtype: str
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``(valid, values)`` of the 12-byte Float64 or Clock payloads at ``payload_offsets``
    in ``u8``: ``data``, or the clock in seconds, of CDR_LE or CDR_BE payloads; ``valid``
    is False where the header is not plain CDR (00 01 / 00 00) or a nanosec >= 1e9."""
    rows = np.ascontiguousarray(u8[payload_offsets[:, None] + np.arange(12)])
    little = rows[:, 1] == 1
    le = rows.view(_FIXED[msgtype]).reshape(-1)
    be = rows.view(_FIXED[msgtype].newbyteorder(">")).reshape(-1)
    valid = (rows[:, 0] == 0) & (rows[:, 1] <= 1)
    if msgtype == FLOAT64:
        return valid, np.where(little, le["data"], be["data"])
    nsec = np.where(little, le["nanosec"], be["nanosec"])
    return valid & (nsec < 1_000_000_000), np.where(little, le["sec"], be["sec"]) + nsec / 1e9


class RecordLayout:
    """The CDR of a per-step record: a std_msgs/msg/Float64MultiArray with one dimension
    whose label names the ``fields``. After the 4-byte header (alignment relative to the
    body): uint32 dim count (1) | uint32 label length incl. NUL | label, NUL | pad to 4 |
    uint32 size | uint32 stride | uint32 data_offset (0) | uint32 data count | pad to 8 |
    float64 data[count]. Every message of one record topic has this one layout, so the
    doubles are the last 8 n bytes of equal-length payloads: a topic is one numpy view."""

    def __init__(self, fields):
        self.fields = tuple(fields)
        n = len(self.fields)
        label = ",".join(self.fields).encode("utf-8") + b"\0"
        head = struct.pack("<II", 1, len(label)) + label
        pad4 = -len(head) % 4
        pad8 = -(len(head) + pad4 + 16) % 8
        self.prefix = CDR_LE_HEADER + head + bytes(pad4) + struct.pack("<IIII", n, n, 0, n) + bytes(pad8)
        self.size = len(self.prefix) + 8 * n
        # the bytes of the prefix that must match: all but the padding (rclpy leaves it unset)
        self.mask = np.array([True] * (4 + len(head)) + [False] * pad4 + [True] * 16 + [False] * pad8)

    def encode(self, values) -> bytes:
        return self.prefix + np.asarray(values, dtype="<f8").tobytes()

    def encode_array(self, values: np.ndarray) -> np.ndarray:
        """One ``V{size}`` payload per row of ``values`` (shape (m, n))."""
        v = np.ascontiguousarray(np.asarray(values, dtype="<f8")).reshape(-1, len(self.fields))
        out = np.empty((len(v), self.size), dtype=np.uint8)
        out[:, :len(self.prefix)] = np.frombuffer(self.prefix, np.uint8)
        out[:, len(self.prefix):] = v.view(np.uint8).reshape(len(v), -1)
        return out.reshape(-1).view(f"V{self.size}")


def record_fields(cdr: bytes) -> tuple[str, ...]:
    """The field names of one record message (its layout label), or raise ValueError when
    the payload is not a little-endian one-dimension Float64MultiArray."""
    if len(cdr) < 16 or bytes(cdr[:4]) != CDR_LE_HEADER:
        raise ValueError("not a little-endian CDR Float64MultiArray")
    ndim, nlab = struct.unpack_from("<II", cdr, 4)
    if ndim != 1 or 12 + nlab > len(cdr):
        raise ValueError(f"a record has one layout dimension, this message has {ndim}")
    fields = tuple(bytes(cdr[12:12 + nlab]).rstrip(b"\0").decode("utf-8").split(","))
    lay = RecordLayout(fields)
    if len(cdr) != lay.size:
        raise ValueError(f"record of {len(fields)} fields has {len(cdr)} bytes, expected {lay.size}")
    return fields


def decode_records(u8: np.ndarray, payload_offsets: np.ndarray, lengths: np.ndarray) -> tuple:
    """Decode record payloads (``payload_offsets``/``lengths`` into ``u8``) of one topic:
    ``(fields, values)``, values of shape (m, n).  Raises ValueError when the messages
    do not share one layout (then the caller decodes them one by one)."""
    if not len(payload_offsets):
        return (), np.zeros((0, 0))
    first = int(payload_offsets[0])
    fields = record_fields(u8[first:first + int(lengths[0])].tobytes())
    lay = RecordLayout(fields)
    if not (lengths == lay.size).all():
        raise ValueError("record messages of one topic differ in size")
    rows = u8[payload_offsets[:, None] + np.arange(lay.size)]
    ref = np.frombuffer(lay.prefix, np.uint8)
    if not (rows[:, :len(ref)][:, lay.mask] == ref[lay.mask]).all():
        raise ValueError("record messages of one topic differ in layout")
    vals = np.ascontiguousarray(rows[:, len(ref):]).view("<f8").reshape(len(rows), len(fields))
    return fields, vals
