"""The per-step records (/plant/record, /controller/record: std_msgs/Float64MultiArray
with one labelled dimension): the bag library's encoding is rclpy's, and it decodes what
rclpy publishes (whose padding bytes are not zeroed), vectorised or message by message."""
from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from nnac_ros import interface
from nnac_ros.bag import BagError, BagWriter, TopicInfo, read_bag
from nnac_ros.bag.messages import RecordLayout, decode_records, record_fields


def _rclpy(fields, values) -> bytes:
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=interface.record_label(fields), size=len(fields), stride=len(fields))]
    m.data = [float(v) for v in values]
    return serialize_message(m)


@pytest.mark.parametrize("fields", [interface.plant_record_fields(2), interface.plant_record_fields(3),
                                    interface.CONTROLLER_RECORD_FIELDS, ("a",), ("ab", "c")])
def test_encoding_is_rclpys(fields):
    lay = RecordLayout(fields)
    vals = np.linspace(-1.5, 2.5, len(fields))
    ours, theirs = lay.encode(vals), _rclpy(fields, vals)
    assert len(ours) == len(theirs) == lay.size
    # equal but for the padding bytes, which rclpy leaves unset
    a, b = np.frombuffer(ours, np.uint8), np.frombuffer(theirs, np.uint8)
    mask = np.concatenate([lay.mask, np.ones(8 * len(fields), bool)])
    assert np.array_equal(a[mask], b[mask])
    back = deserialize_message(ours, Float64MultiArray)
    assert back.layout.dim[0].label == interface.record_label(fields) and list(back.data) == list(vals)
    assert record_fields(theirs) == tuple(fields)


def test_decode_tolerates_any_padding_and_rejects_another_layout():
    fields = ("x1", "delta")            # label "x1,delta" + NUL = 9 bytes: 3 padding bytes after it
    lay = RecordLayout(fields)
    assert not lay.mask.all()
    rows = [bytearray(lay.encode([k, -k])) for k in range(4)]
    for i, r in enumerate(rows):
        for j in np.flatnonzero(~lay.mask):
            r[j] = 0x5A + i                 # garbage where rclpy leaves garbage
    buf = np.frombuffer(b"".join(rows), np.uint8)
    offs = np.arange(4) * lay.size
    got_fields, vals = decode_records(buf, offs, np.full(4, lay.size))
    assert got_fields == fields and vals.tolist() == [[k, -k] for k in range(4)]
    other = RecordLayout(("x1", "dalta")).encode([9.0, 9.0])       # same size, another label
    buf2 = np.frombuffer(b"".join(bytes(r) for r in rows[:3]) + other, np.uint8)
    with pytest.raises(ValueError, match="layout"):
        decode_records(buf2, offs, np.full(4, lay.size))


def test_read_bag_decodes_rclpy_records_and_refuses_mixed_fields(tmp_path):
    fields = interface.CONTROLLER_RECORD_FIELDS
    bag = tmp_path / "rec"
    with BagWriter(bag, [TopicInfo(interface.CONTROLLER_RECORD, interface.FLOAT64_ARRAY)]) as w:
        for k in range(50):
            w.write(interface.CONTROLLER_RECORD, _rclpy(fields, np.arange(len(fields)) + k), 1000 + k)
    s = read_bag(bag)[interface.CONTROLLER_RECORD]
    assert s.fields == fields and s.values.shape == (50, len(fields))
    assert np.array_equal(s.field("y_step"), np.arange(50.0))
    assert np.array_equal(s.field("phi"), np.arange(50.0) + fields.index("phi"))
    with pytest.raises(KeyError, match="no field"):
        s.field("zeta")
    mixed = tmp_path / "mixed"
    with BagWriter(mixed, [TopicInfo(interface.PLANT_RECORD, interface.FLOAT64_ARRAY)]) as w:
        w.write(interface.PLANT_RECORD, _rclpy(interface.plant_record_fields(2), range(5)), 1)
        w.write(interface.PLANT_RECORD, _rclpy(interface.plant_record_fields(3), range(6)), 2)
    with pytest.raises(BagError, match="record"):
        read_bag(mixed)
