"""Tests of nnac_ros.bag: writing, reading, independent readers, verify and recover.

Every bag is written by the test itself; speed is measured by the benchmarks, not here."""
from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2.decoder import DecoderFactory

from helpers import write_float64_table
from nnac_ros import interface
from nnac_ros.bag import (
    CLOCK,
    CLOCK_QOS,
    DEFAULT_QOS,
    FLOAT64,
    BagError,
    BagWriter,
    TopicInfo,
    bag_info,
    check_bag_dir,
    check_output_dir,
    encode_clock,
    encode_float64,
    qos_profile_yaml,
    read_bag,
    read_serialized,
    recover_bag,
    verify_bag,
    write_sim_bag,
)

REPO = Path(__file__).resolve().parents[2]
Y, U = interface.Y, interface.U
#: the network's Float64 topics (the loop signals, the reference and the status counters)
FLOATS = [Y, U, *interface.reference_topics(3), interface.PLANT_STALE, interface.PLANT_INVALID_U,
          interface.CONTROLLER_INVALID, interface.CONTROLLER_SATURATED]
LATE = interface.PLANT_DIVERGED         # a topic first published mid-run


# --------------------------------------------------------------------------- fixtures


def sim_columns(n: int, names: list[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    t = np.arange(n, dtype=np.int64) * 1_000_000 + 5_000_000_000
    rng = np.random.default_rng(1)
    return t, {name: rng.standard_normal(n) for name in names}


def make_table_bag(path: Path, n: int = 20_000, chunk_size: int = 64 * 1024,
                   names: list[str] | None = None) -> tuple[np.ndarray, dict]:
    """A simulator-style bag: many Float64 topics plus /clock on one time base."""
    names = names or FLOATS
    t, cols = sim_columns(n, names)
    with BagWriter(path, [TopicInfo.float64(x) for x in names], chunk_size=chunk_size,
                   custom_data={"nnac.scenario": "test"}) as w:
        write_float64_table(w, t, cols, clock=True)
    return t, cols


def make_message_bag(path: Path, n: int = 3_000, **kw) -> dict[str, tuple[list, list]]:
    """A recorder-style bag written message by message, with a topic added mid-run."""
    want: dict[str, tuple[list, list]] = {Y: ([], []), U: ([], []), "/clock": ([], []),
                                          LATE: ([], [])}
    with BagWriter(path, [TopicInfo.float64(Y), TopicInfo.float64(U),
                          TopicInfo("/clock", CLOCK, CLOCK_QOS)], **kw) as w:
        for k in range(n):
            t = 1_700_000_000_000_000_000 + k * 10_000_000 + (k % 7)
            w.write("/clock", encode_clock(t), t)
            want["/clock"][0].append(t)
            want["/clock"][1].append(t // 10**9 + (t % 10**9) * 1e-9)
            for topic, v in ((Y, np.sin(k * 0.01)), (U, -k * 0.5)):
                w.write_float64(topic, v, t + 1)
                want[topic][0].append(t + 1)
                want[topic][1].append(v)
            if k == n // 2:
                w.add_topic(TopicInfo.float64(LATE))
            if k > n // 2:
                w.write(LATE, encode_float64(k * 1e-3), t + 2, t)
                want[LATE][0].append(t + 2)
                want[LATE][1].append(k * 1e-3)
    return want


def mcap_file(bag: Path) -> Path:
    (f,) = bag.glob("*.mcap")
    return f


def meta(bag: Path) -> dict:
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def chunk_message_counts(f: Path) -> list[tuple[int, int, int]]:
    """(start, end, messages) per chunk, via the mcap library only."""
    data = f.read_bytes()
    summary = make_reader(io.BytesIO(data)).get_summary()
    out = []
    for ci in summary.chunk_indexes:
        raw = data[ci.chunk_start_offset:ci.chunk_start_offset + ci.chunk_length]
        chunk = next(iter(StreamReader(io.BytesIO(raw), skip_magic=True,
                                       emit_chunks=True).records))
        n = sum(type(r).__name__ == "Message" for r in breakup_chunk(chunk, validate_crc=True))
        out.append((ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length, n))
    return out


# --------------------------------------------------------------------------- writing / reading


def test_round_trip_table(tmp_path):
    t, cols = make_table_bag(tmp_path / "sim")
    got = read_bag(tmp_path / "sim")
    assert set(got) == set(cols) | {"/clock"}
    for name, v in cols.items():
        assert got[name].log_time_ns.dtype == np.int64 and got[name].values.dtype == np.float64
        np.testing.assert_array_equal(got[name].log_time_ns, t)
        np.testing.assert_array_equal(got[name].values, v)
    np.testing.assert_array_equal(got["/clock"].log_time_ns, t)
    np.testing.assert_allclose(got["/clock"].values, t * 1e-9, rtol=0, atol=1e-9)
    # reading the .mcap file directly and a topic subset
    sub = read_bag(mcap_file(tmp_path / "sim"), topics=[Y])
    assert list(sub) == [Y]
    np.testing.assert_array_equal(sub[Y].values, cols[Y])


def test_round_trip_messages(tmp_path):
    want = make_message_bag(tmp_path / "rec", chunk_size=4096)
    got = read_bag(tmp_path / "rec")
    for topic, (ts, vs) in want.items():
        np.testing.assert_array_equal(got[topic].log_time_ns, np.array(ts, np.int64))
        np.testing.assert_allclose(got[topic].values, vs, rtol=0, atol=1e-9 if
                                   topic == "/clock" else 0)


def test_series_and_clock_encoding(tmp_path):
    assert encode_float64(1.5) == b"\x00\x01\x00\x00" + np.float64(1.5).tobytes()
    assert encode_clock(3_000_000_007) == b"\x00\x01\x00\x00" + (3).to_bytes(4, "little") \
        + (7).to_bytes(4, "little")
    t = np.array([0, 10, 20], np.int64)
    with BagWriter(tmp_path / "b", [TopicInfo.float64("/a")]) as w:
        write_float64_table(w, t, {"/a": [1.0, 2.0, 3.0]})
        # a big-endian CDR Float64 from some other publisher
        w.write("/a", b"\x00\x00\x00\x00" + np.float64(4.0).byteswap().tobytes(), 30)
    got = read_bag(tmp_path / "b")["/a"]
    assert got.values.tolist() == [1.0, 2.0, 3.0, 4.0]
    assert got.log_time_ns.tolist() == [0, 10, 20, 30]


def test_metadata_yaml(tmp_path):
    t, cols = make_table_bag(tmp_path / "sim", n=1000)
    info = meta(tmp_path / "sim")
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["sim_0.mcap"]
    assert info["ros_distro"] == "jazzy"
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["custom_data"] == {"nnac.scenario": "test"}
    n_topics = len(cols) + 1
    assert info["message_count"] == 1000 * n_topics
    assert info["starting_time"]["nanoseconds_since_epoch"] == int(t[0])
    assert info["duration"]["nanoseconds"] == int(t[-1] - t[0])
    assert info["files"] == [{"path": "sim_0.mcap",
                              "starting_time": {"nanoseconds_since_epoch": int(t[0])},
                              "duration": {"nanoseconds": int(t[-1] - t[0])},
                              "message_count": 1000 * n_topics}]
    by_name = {x["topic_metadata"]["name"]: x for x in info["topics_with_message_count"]}
    assert set(by_name) == set(cols) | {"/clock"}
    y = by_name[Y]
    assert y["message_count"] == 1000
    tm = y["topic_metadata"]
    assert tm["type"] == FLOAT64 and tm["serialization_format"] == "cdr"
    assert tm["type_description_hash"].startswith("RIHS01_705ba9c3")
    # v9: a YAML sequence of profiles with enum names, not a string
    assert tm["offered_qos_profiles"] == yaml.safe_load(DEFAULT_QOS)
    assert tm["offered_qos_profiles"][0]["reliability"] == "reliable"
    clock = by_name["/clock"]["topic_metadata"]
    assert clock["type"] == CLOCK
    assert clock["offered_qos_profiles"][0]["reliability"] == "best_effort"
    assert clock["offered_qos_profiles"][0]["depth"] == 1


def test_qos_profile_yaml():
    q = yaml.safe_load(qos_profile_yaml("best_effort", "transient_local", "keep_all", 3))[0]
    assert q["reliability"] == "best_effort" and q["durability"] == "transient_local"
    assert q["history"] == "keep_all" and q["depth"] == 3
    assert q["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert q["liveliness"] == "automatic" and q["avoid_ros_namespace_conventions"] is False
    assert CLOCK_QOS == qos_profile_yaml("best_effort", "volatile", "keep_last", 1)
    with pytest.raises(ValueError, match="reliability"):
        qos_profile_yaml("sometimes")


def test_mcap_layout_by_mcap_library(tmp_path):
    t, cols = make_table_bag(tmp_path / "sim", n=5000)
    f = mcap_file(tmp_path / "sim")
    with open(f, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == 5000 * (len(cols) + 1)
        assert summary.statistics.chunk_count == len(summary.chunk_indexes) > 1
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        assert all(c.message_index_offsets for c in summary.chunk_indexes)
        assert {s.name: s.encoding for s in summary.schemas.values()} == {
            FLOAT64: "ros2msg", CLOCK: "ros2msg"}
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
        assert [m.name for m in reader.iter_metadata()] == ["rosbag2"]
        values: dict[str, list] = {}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            values.setdefault(channel.topic, []).append(
                decoded.data if channel.topic != "/clock" else
                decoded.clock.sec * 10**9 + decoded.clock.nanosec)
            assert message.log_time == message.publish_time
    for name, v in cols.items():
        np.testing.assert_array_equal(values[name], v)
    np.testing.assert_array_equal(values["/clock"], t)
    # every chunk CRC and the data-section CRC validate in the mcap stream reader
    with open(f, "rb") as fh:
        records = list(StreamReader(fh, validate_crcs=True).records)
    assert type(records[-1]).__name__ == "Footer"
    assert any(type(r).__name__ == "DataEnd" and r.data_section_crc for r in records)


# --------------------------------------------------------------------------- rosbags


def _bag_kinds(tmp_path: Path) -> dict[str, tuple[Path, dict]]:
    """Every kind of bag this library writes, with the values read_bag returns."""
    kinds = {}
    make_table_bag(tmp_path / "table", n=3000, chunk_size=16 * 1024)
    kinds["table"] = tmp_path / "table"
    make_message_bag(tmp_path / "messages", n=500, chunk_size=2048)
    kinds["messages"] = tmp_path / "messages"
    make_message_bag(tmp_path / "uncompressed", n=200, compression=None)
    kinds["uncompressed"] = tmp_path / "uncompressed"
    with BagWriter(tmp_path / "empty", [TopicInfo.float64(Y)]):
        pass
    kinds["empty"] = tmp_path / "empty"
    shutil.copytree(kinds["table"], tmp_path / "cut")
    f = mcap_file(tmp_path / "cut")
    f.write_bytes(f.read_bytes()[: int(f.stat().st_size * 0.6)])
    recover_bag(tmp_path / "cut", tmp_path / "recovered")
    kinds["recovered"] = tmp_path / "recovered"
    return {k: (p, read_bag(p)) for k, p in kinds.items()}


def test_rosbags_reads_every_kind(tmp_path):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    for kind, (bag, ours) in _bag_kinds(tmp_path).items():
        for target in (bag, mcap_file(bag)):
            with Reader(target) as r:
                conns = {c.topic: c for c in r.connections}
                assert set(conns) == set(ours), (kind, target)
                assert r.message_count == sum(len(s.values) for s in ours.values())
                values: dict[str, list] = {t: [] for t in conns}
                times: dict[str, list] = {t: [] for t in conns}
                for c, ts, raw in r.messages():
                    msg = store.deserialize_cdr(raw, c.msgtype)
                    values[c.topic].append(msg.data if c.msgtype == FLOAT64 else
                                           msg.clock.sec + msg.clock.nanosec * 1e-9)
                    times[c.topic].append(ts)
            for topic, c in conns.items():
                assert c.msgtype == (CLOCK if topic == "/clock" else FLOAT64)
                assert c.msgcount == len(ours[topic].values), (kind, topic)
                np.testing.assert_array_equal(times[topic], ours[topic].log_time_ns)
                np.testing.assert_allclose(values[topic], ours[topic].values, rtol=0,
                                           atol=1e-9)
            if target == bag and ours and any(len(s.values) for s in ours.values()):
                with Reader(target) as r:
                    assert r.start_time == min(int(s.log_time_ns[0]) for s in ours.values()
                                               if len(s.values))


# --------------------------------------------------------------------------- verify


def test_verify_good_bags(tmp_path):
    make_table_bag(tmp_path / "sim", n=2000)
    make_message_bag(tmp_path / "rec", n=300, chunk_size=2048)
    for bag in (tmp_path / "sim", tmp_path / "rec"):
        rep = verify_bag(bag)
        assert rep.ok, rep.problems
        assert rep.problems == [] and rep.notes == []
        assert rep.file_counts == rep.metadata_counts
        assert "OK, whole" in str(rep)
    assert verify_bag(mcap_file(tmp_path / "sim")).ok


def _set_count(bag: Path, topic: str, value: int) -> None:
    doc = yaml.safe_load((bag / "metadata.yaml").read_text())
    for t in doc["rosbag2_bagfile_information"]["topics_with_message_count"]:
        if t["topic_metadata"]["name"] == topic:
            t["message_count"] = value
    (bag / "metadata.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))


def test_verify_tampered_metadata(tmp_path):
    make_table_bag(tmp_path / "sim", n=1000)
    bag = tmp_path / "sim"
    _set_count(bag, U, 999)
    rep = verify_bag(bag)
    assert not rep.ok
    assert rep.metadata_counts[U] == 999 and rep.file_counts[U] == 1000
    assert any(f"says {U} has 999 messages, the file has 1000" in p for p in rep.problems), \
        rep.problems
    assert "NOT WHOLE" in str(rep)

    _set_count(bag, U, 1000)
    assert verify_bag(bag).ok
    doc = yaml.safe_load((bag / "metadata.yaml").read_text())
    info = doc["rosbag2_bagfile_information"]
    info["starting_time"]["nanoseconds_since_epoch"] += 1
    info["topics_with_message_count"] = [
        x for x in info["topics_with_message_count"] if x["topic_metadata"]["name"] != Y]
    (bag / "metadata.yaml").write_text(yaml.safe_dump(doc))
    problems = verify_bag(bag).problems
    assert any("starting_time is" in p for p in problems), problems
    assert any(f"topic {Y} (1000 messages in the file) is missing" in p for p in problems)

    (bag / "metadata.yaml").unlink()
    rep = verify_bag(bag)
    assert not rep.ok and any("metadata.yaml: missing" in p for p in rep.problems)


def test_verify_corrupt_chunk(tmp_path):
    make_table_bag(tmp_path / "sim", n=3000)
    f = mcap_file(tmp_path / "sim")
    data = bytearray(f.read_bytes())
    start, end, _ = chunk_message_counts(f)[1]
    data[(start + end) // 2] ^= 0xFF
    f.write_bytes(bytes(data))
    rep = verify_bag(tmp_path / "sim")
    assert not rep.ok
    assert any(f"at byte {start}" in p for p in rep.problems), rep.problems
    with pytest.raises(BagError, match="not whole"):
        read_bag(tmp_path / "sim")


# --------------------------------------------------------------------------- truncation


@pytest.fixture(scope="module")
def original_bag(tmp_path_factory):
    """A simulator bag, what it holds, and its chunks per the mcap library."""
    orig = tmp_path_factory.mktemp("orig") / "sim"
    make_table_bag(orig, n=5_000, chunk_size=16 * 1024)
    return orig, read_bag(orig), chunk_message_counts(mcap_file(orig))


@pytest.mark.parametrize("where", [0.1, 0.5, 0.9, "before_footer", "in_summary",
                                   "after_chunk"])
def test_truncate_verify_recover(tmp_path, original_bag, where):
    orig, original, chunks = original_bag
    n_orig = {k: len(v.values) for k, v in original.items()}
    size = mcap_file(orig).stat().st_size
    if where == "before_footer":
        cut = size - 8 - 29
    elif where == "in_summary":
        cut = size - 200
    elif where == "after_chunk":
        cut = chunks[3][1]  # exactly at the end of chunk 4, before its message indexes
    else:
        cut = int(size * where)

    bag = tmp_path / "cut"
    shutil.copytree(orig, bag)
    f = mcap_file(bag)
    f.write_bytes(f.read_bytes()[:cut])

    rep = verify_bag(bag)
    assert not rep.ok
    assert any("footer" in p or "truncated" in p for p in rep.problems), rep.problems
    data_whole = where in ("before_footer", "in_summary")  # only the summary/footer is cut
    if data_whole:  # read_bag needs only the data section
        assert {k: len(v.values) for k, v in read_bag(bag).items()} == n_orig
    else:
        with pytest.raises(BagError, match="not whole"):
            read_bag(bag)

    res = recover_bag(bag)
    assert res.out == tmp_path / "cut_recovered"
    in_complete = sum(n for _, end, n in chunks if end <= cut)
    assert res.recovered_total == in_complete
    assert res.expected == n_orig
    for topic in n_orig:
        assert res.recovered[topic] + res.lost[topic] == n_orig[topic]
    assert res.lost_total == sum(n_orig.values()) - in_complete
    assert bool(res.stop_reasons) != data_whole
    cut_chunk = [n for start, end, n in chunks if start + 9 + 28 <= cut < end]
    if cut_chunk:  # every record is 43 bytes, so the cut chunk's count is known exactly
        assert res.partial_chunk_messages == cut_chunk[0] and res.partial_chunk_exact
        assert res.lost_total >= res.partial_chunk_messages
    else:
        assert res.partial_chunk_messages is None
    check = verify_bag(res.out)
    assert check.ok, check.problems
    got = read_bag(res.out)
    assert set(got) == set(original)
    for topic, s in got.items():  # the recovered messages are the first ones written
        k = len(s.values)
        np.testing.assert_array_equal(s.values, original[topic].values[:k])
        np.testing.assert_array_equal(s.log_time_ns, original[topic].log_time_ns[:k])
    assert meta(res.out)["custom_data"]["nnac.scenario"] == "test"


def test_recover_without_metadata_and_file_path(tmp_path):
    make_message_bag(tmp_path / "rec", n=2000, chunk_size=4096)
    f = mcap_file(tmp_path / "rec")
    lone = tmp_path / "lone.mcap"
    lone.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    res = recover_bag(lone)
    assert res.out == tmp_path / "lone_recovered"
    assert res.expected is None and res.lost is None and res.lost_total == "unknown"
    assert res.recovered_total > 0
    assert verify_bag(res.out).ok
    info = bag_info(lone)  # no summary: falls back to a scan
    assert not info.from_summary and info.message_count == res.recovered_total
    with pytest.raises(BagError, match="not empty"):
        recover_bag(lone)  # the default output exists now


def test_recover_after_sigkill(tmp_path):
    """A recorder killed with SIGKILL: everything before the last flush() survives."""
    bag = tmp_path / "killed"
    script = textwrap.dedent(f"""
        import os, signal, sys
        sys.path.insert(0, {str(REPO)!r})
        from nnac_ros.bag import CLOCK, CLOCK_QOS, BagWriter, TopicInfo, encode_clock
        w = BagWriter({str(bag)!r}, [TopicInfo.float64("/y"), TopicInfo("/clock", CLOCK, CLOCK_QOS)])
        for k in range(5000):
            w.write_float64("/y", k * 0.5, k * 1000)
            w.write("/clock", encode_clock(k * 1000), k * 1000)
        w.flush()
        w.add_topic(TopicInfo.float64("/u"))
        for k in range(5000, 5100):   # stays in the open chunk, never reaches the disk
            w.write_float64("/y", k * 0.5, k * 1000)
            w.write_float64("/u", 1.0, k * 1000)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=60)
    assert proc.returncode == -9, proc.stderr.decode()
    assert not (bag / "metadata.yaml").exists()
    rep = verify_bag(bag)
    assert not rep.ok
    res = recover_bag(bag)
    assert res.recovered == {"/y": 5000, "/clock": 5000, "/u": 0}
    assert res.lost_total == "unknown"
    got = read_bag(res.out)
    np.testing.assert_array_equal(got["/y"].values, np.arange(5000) * 0.5)
    np.testing.assert_array_equal(got["/clock"].values, np.arange(5000) * 1000 / 1e9)
    assert verify_bag(res.out).ok


# --------------------------------------------------------------------------- errors, misc


def test_writer_errors(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(BagError, match="not empty"):
        BagWriter(tmp_path / "full")
    (tmp_path / "file").write_text("x")
    with pytest.raises(BagError, match="not a directory"):
        BagWriter(tmp_path / "file")
    with pytest.raises(BagError, match="not a directory"):
        BagWriter(tmp_path / "file" / "bag")
    (tmp_path / "empty").mkdir()
    w = BagWriter(tmp_path / "empty", [TopicInfo.float64("/a")])  # an empty dir is fine
    with pytest.raises(BagError, match="not registered"):
        w.write_float64("/b", 1.0, 0)
    with pytest.raises(BagError, match="already registered as"):
        w.add_topic(TopicInfo("/a", CLOCK, CLOCK_QOS))
    with pytest.raises(BagError, match="no message definition"):
        w.add_topic(TopicInfo("/s", "std_msgs/msg/Int32"))     # a type with no built-in definition
    with pytest.raises(ValueError, match=">= 0"):
        w.write_float64("/a", 1.0, -1)
    w.add_topic(TopicInfo.float64("/a"))  # idempotent
    w.add_topic(TopicInfo("/s", "std_msgs/msg/String", definition="string data\n"))
    w.write("/s", b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00", 5)
    w.close()
    w.close()  # idempotent
    with pytest.raises(BagError, match="closed"):
        w.write_float64("/a", 1.0, 0)
    rep = verify_bag(tmp_path / "empty")  # the String message is checked with mcap_ros2
    assert rep.ok, rep.problems
    assert list(read_bag(tmp_path / "empty")) == ["/a"]  # the String topic is skipped
    assert len(read_bag(tmp_path / "empty")["/a"].values) == 0
    with pytest.raises(BagError, match="decodes only"):
        read_bag(tmp_path / "empty", topics=["/s"])
    with pytest.raises(BagError, match="not in bag"):
        read_bag(tmp_path / "empty", topics=["/nope"])
    with pytest.raises(BagError, match="no such bag"):
        read_bag(tmp_path / "missing")


def test_writer_checks_writability_first(tmp_path, monkeypatch):
    monkeypatch.setattr(os, "access", lambda *a, **k: False)
    with pytest.raises(BagError, match=f"{tmp_path} is not writable"):
        BagWriter(tmp_path / "new" / "bag")
    assert not (tmp_path / "new").exists()  # nothing was created


def test_check_bag_dir_and_output_dir(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    (tmp_path / "file").write_text("x")
    for bad, why in ((tmp_path / "full", "not empty"), (tmp_path / "file", "not a directory"),
                     (tmp_path / "file" / "bag", "not a directory")):
        with pytest.raises(BagError, match=why):
            check_bag_dir(bad)
        with pytest.raises(ValueError, match=f"recorder: cannot record to {bad}: .*{why}"):
            check_output_dir(bad)
    new = tmp_path / "a" / "b" / "bag"
    check_bag_dir(new)
    check_output_dir(new)
    assert not (tmp_path / "a").exists()      # the probe removes what it created
    (tmp_path / "empty").mkdir()
    check_output_dir(tmp_path / "empty")
    assert list((tmp_path / "empty").iterdir()) == []


def test_write_many_and_read_serialized(tmp_path):
    """Equal-sized payloads written in one call; every topic read back as CDR bytes."""
    t = np.array([30, 10, 20, 10], np.int64)
    pay = [encode_float64(v) for v in (3.0, 1.0, 2.0, -1.0)]
    with BagWriter(tmp_path / "b", [TopicInfo.float64("/a"), TopicInfo.float64("/b"),
                                    TopicInfo("/s", "std_msgs/msg/String",
                                              definition="string data\n")]) as w:
        w.write_many(["/a", "/b"], np.array([0, 0, 0, 1]), t, t + 1,
                     np.frombuffer(b"".join(pay), "V12"))
        w.write("/s", b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00", 15)
        with pytest.raises(BagError, match="not registered"):
            w.write_many(["/nope"], np.array([0]), t[:1], t[:1], np.frombuffer(pay[0], "V12"))
        with pytest.raises(ValueError, match="one length"):
            w.write_many(["/a"], np.array([0]), t, t, np.frombuffer(pay[0], "V12"))
    assert verify_bag(tmp_path / "b").ok
    got = read_bag(tmp_path / "b")
    assert got["/a"].values.tolist() == [1.0, 2.0, 3.0] and got["/a"].log_time_ns.tolist() == [10, 20, 30]
    assert got["/b"].values.tolist() == [-1.0]
    msgs = read_serialized(tmp_path / "b")
    assert msgs.names == ["/a", "/b", "/s"]
    assert msgs.log_time_ns.tolist() == [10, 10, 15, 20, 30]       # stable among equal times
    assert [msgs.names[i] for i in msgs.topic_index] == ["/a", "/b", "/s", "/a", "/a"]
    assert msgs.payloads[0] == pay[1] and msgs.payloads[1] == pay[3]
    assert msgs.payloads[2].endswith(b"hi\x00")
    only = read_serialized(tmp_path / "b", ["/s", "/nope"])
    assert only.names == ["/s"] and len(only.payloads) == 1
    f = mcap_file(tmp_path / "b")
    f.write_bytes(f.read_bytes()[:f.stat().st_size // 3])   # inside the data section
    with pytest.raises(BagError, match="not whole"):
        read_serialized(tmp_path / "b")


def test_writer_cleans_up_on_bad_topic(tmp_path):
    with pytest.raises(BagError, match="no message definition"):
        BagWriter(tmp_path / "bag", [TopicInfo("/s", "std_msgs/msg/Int32")])
    assert not (tmp_path / "bag").exists()


def test_verify_undecodable_message(tmp_path):
    with BagWriter(tmp_path / "b", [TopicInfo.float64("/a")]) as w:
        w.write_float64("/a", 1.0, 0)
        w.write("/a", b"\x00\x09\x00\x00" + bytes(8), 1)   # unknown encapsulation kind
    rep = verify_bag(tmp_path / "b")
    assert not rep.ok
    assert any("1 messages on /a cannot be decoded as std_msgs/msg/Float64" in p
               for p in rep.problems), rep.problems


def test_bag_info(tmp_path):
    t, cols = make_table_bag(tmp_path / "sim", n=1000)
    info = bag_info(tmp_path / "sim")
    assert info.from_summary
    assert info.topics[Y] == (FLOAT64, 1000) and info.topics["/clock"] == (CLOCK, 1000)
    assert info.message_count == 1000 * (len(cols) + 1)
    assert (info.start_ns, info.duration_ns) == (int(t[0]), int(t[-1] - t[0]))


def test_write_sim_bag(tmp_path):
    """A simulator run as a bag: /clock, /y and /u at t_k, verified whole."""
    from nnac_ros.core import Scenario, simulate

    res = simulate(Scenario.load("robust"), duration=0.2)
    bag = write_sim_bag(tmp_path / "run", res)
    assert verify_bag(bag).ok
    got = read_bag(bag)
    t_ns = np.rint(res.t * 1e9).astype(np.int64)
    for topic, want in ((Y, res.y), (U, res.u)):
        np.testing.assert_array_equal(got[topic].values, want)
        np.testing.assert_array_equal(got[topic].log_time_ns, t_ns)
    np.testing.assert_allclose(got["/clock"].values, res.t, rtol=0, atol=1e-9)
    assert meta(bag)["custom_data"]["nnac.scenario"] == res.name


def test_no_rclpy_and_no_upward_import():
    """Every module of the bag library imports neither rclpy nor the application above it."""
    code = textwrap.dedent("""
        import importlib, pkgutil, sys
        import nnac_ros.bag as bag
        for m in pkgutil.iter_modules(bag.__path__):
            importlib.import_module(f"nnac_ros.bag.{m.name}")
        assert "rclpy" not in sys.modules
        above = sorted(n for n in sys.modules if n.startswith("nnac_ros.")
                       and not n.startswith("nnac_ros.bag") and n != "nnac_ros.interface")
        assert not above, above
    """)
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)
