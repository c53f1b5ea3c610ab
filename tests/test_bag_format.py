"""The bag format without a graph: schema text, the writer's records and indexes, recover, bad bags, the
free-space check."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from conftest import HELI
from heli_bag.storage import BagError, BagWriter, iter_messages, read_info, recover
from heli_msgs_py.schema import SchemaError, message_definition, qos_yaml


# -- pure: schemas, writer, reader ------------------------------------------------------------
def test_message_definition_is_rosbag2s_full_text():
    """Root .msg text first, then each dependency once, depth-first, behind 80 '=' and 'MSG: pkg/Type'."""
    text = message_definition("sensor_msgs/msg/JointState")
    share = Path(sys.prefix) / "share"
    root = (share / "sensor_msgs/msg/JointState.msg").read_text()
    header = (share / "std_msgs/msg/Header.msg").read_text()
    time_ = (share / "builtin_interfaces/msg/Time.msg").read_text()
    sep = "\n" + "=" * 80 + "\n"
    assert text == root + sep + "MSG: std_msgs/Header\n" + header + sep + "MSG: builtin_interfaces/Time\n" + time_
    arr = message_definition("diagnostic_msgs/msg/DiagnosticArray")
    assert [ln for ln in arr.splitlines() if ln.startswith("MSG: ")] == [
        "MSG: diagnostic_msgs/DiagnosticStatus", "MSG: diagnostic_msgs/KeyValue", "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time"]
    with pytest.raises(SchemaError):
        message_definition("no_such_pkg/msg/Nothing")


def test_writer_round_trip_with_mcap_ros2_decoder(tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    qos = [{"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}]
    w = BagWriter(tmp_path / "b")
    topic = w.add_topic("/x", "std_msgs/msg/Float64MultiArray", qos)
    for k in range(5):
        w.write(topic, 1000 + k, 2000 + k, serialize_message(Float64MultiArray(data=[float(k), 2.0 * k])))
    w.close()
    w.close()  # idempotent
    with pytest.raises(BagError, match="not empty"):
        BagWriter(tmp_path / "b")
    with open(tmp_path / "b" / "b_0.mcap", "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        assert r.get_header().profile == "ros2"
        got = [(m.log_time, m.publish_time, list(d.data)) for _s, _c, m, d in r.iter_decoded_messages()]
        ch = next(iter(r.get_summary().channels.values()))
        assert ch.message_encoding == "cdr" and yaml.safe_load(ch.metadata["offered_qos_profiles"]) == qos
        assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
    assert got == [(1000 + k, 2000 + k, [float(k), 2.0 * k]) for k in range(5)]
    meta = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["message_count"] == 5 and meta["duration"]["nanoseconds"] == 4
    assert meta["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"] == qos
    assert qos_yaml([]) == "[]"


def test_the_writer_s_indexes_point_at_its_records(tmp_path):
    """Every index of the file the recorder writes (heli_bag.mcap_writer) checked against the records
    themselves, read with the mcap library's stream reader (CRCs validated): each MessageIndex entry is a
    Message of that channel and log time at that offset of its decompressed chunk, each ChunkIndex the chunk
    at that offset with its times and sizes, the statistics the counts written, the summary offsets the
    groups; and the indexed reader gives a time window of one topic."""
    import io

    import zstandard
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk, ChunkIndex, Message, MessageIndex, Statistics, SummaryOffset
    from mcap.stream_reader import StreamReader

    w = BagWriter(tmp_path / "b", chunk_size=4096)
    topics = [w.add_topic(f"/t{i}", "std_msgs/msg/Float64MultiArray", []) for i in range(3)]
    sent = []
    for k in range(2000):
        data = bytes([k % 256]) * (8 + k % 40)
        w.write(topics[k % 3], 10_000 + 7 * k, 3 * k, data)
        sent.append((k % 3 + 1, 10_000 + 7 * k, data))
        if k == 999:
            w.flush()
    w.close()
    raw = (tmp_path / "b" / "b_0.mcap").read_bytes()
    with open(tmp_path / "b" / "b_0.mcap", "rb") as f:
        records = list(StreamReader(f, skip_magic=False, emit_chunks=True, validate_crcs=True).records)
    chunks = [r for r in records if isinstance(r, Chunk)]
    indexes = [r for r in records if isinstance(r, MessageIndex)]
    chunk_index = [r for r in records if isinstance(r, ChunkIndex)]
    assert len(chunks) == len(chunk_index) > 10 and sum(len(i.records) for i in indexes) == 2000
    messages = []
    for ci, chunk in zip(chunk_index, chunks):
        assert raw[ci.chunk_start_offset] == 0x06 and ci.chunk_length == 9 + int.from_bytes(
            raw[ci.chunk_start_offset + 1:ci.chunk_start_offset + 9], "little")
        body = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        assert len(body) == chunk.uncompressed_size == ci.uncompressed_size and ci.compressed_size == len(chunk.data)
        times = []
        for channel, at in ci.message_index_offsets.items():  # a MessageIndex record of that channel there
            assert raw[at] == 0x07 and int.from_bytes(raw[at + 9:at + 11], "little") == channel
        in_chunk, offset = {}, 0
        while offset < len(body):  # the chunk's records, one by one: opcode, length, fields
            opcode, length = body[offset], int.from_bytes(body[offset + 1:offset + 9], "little")
            assert opcode == 0x05  # messages only: schemas and channels are outside the chunks
            rec = Message.read(ReadDataStream(io.BytesIO(body[offset + 9:offset + 9 + length])), length)
            in_chunk[offset] = rec
            offset += 9 + length
            times.append(rec.log_time)
            messages.append((rec.channel_id, rec.log_time, rec.data))
        assert (ci.message_start_time, ci.message_end_time) == (min(times), max(times)) == (
            chunk.message_start_time, chunk.message_end_time)
        for channel, at in ci.message_index_offsets.items():
            n = int.from_bytes(raw[at + 11:at + 15], "little") // 16
            for j in range(n):
                t = int.from_bytes(raw[at + 15 + 16 * j:at + 23 + 16 * j], "little")
                o = int.from_bytes(raw[at + 23 + 16 * j:at + 31 + 16 * j], "little")
                assert in_chunk[o].channel_id == channel and in_chunk[o].log_time == t
    assert messages == sent  # every message, in order, none twice
    stats = next(r for r in records if isinstance(r, Statistics))
    assert stats.message_count == 2000 and stats.chunk_count == len(chunks) and stats.channel_message_counts == {
        1: 667, 2: 667, 3: 666} and (stats.message_start_time, stats.message_end_time) == (10_000, 10_000 + 7 * 1999)
    for so in (r for r in records if isinstance(r, SummaryOffset)):
        assert raw[so.group_start] == so.group_opcode
    with open(tmp_path / "b" / "b_0.mcap", "rb") as f:
        window = [m.log_time for _s, _c, m in make_reader(f).iter_messages(
            topics=["/t1"], starting_at=10_000 + 7 * 600, ending_before=10_000 + 7 * 630)]
    assert window == [10_000 + 7 * k for k in range(600, 630) if k % 3 == 1]


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_the_writer_takes_its_chunk_memory_once(tmp_path, compression):
    """The chunk buffer and the compressor's context are made at construction and reused (issue 14: a
    new buffer, its copy and a compressor per chunk grew the recorder's memory by 5 MiB in its first
    seconds): twenty chunks after the first allocate less than 1.5 chunks at their peak (3.2 before); a message larger
    than the buffer grows it, and every message reads back."""
    import tracemalloc

    chunk = 256 * 1024
    w = BagWriter(tmp_path / "b", chunk_size=chunk, compression=compression)
    topic = w.add_topic("/t", "std_msgs/msg/Float64MultiArray", [])
    data = bytes(range(200)) * 2  # compressible, as the loop's messages are
    per_chunk = chunk // (len(data) + 31) + 1
    sent = 0
    for _ in range(per_chunk):
        w.write(topic, sent, sent, data)
        sent += 1
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        for _ in range(20 * per_chunk):
            w.write(topic, sent, sent, data)
            sent += 1
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    big = bytes(3 * chunk)
    w.write(topic, sent, sent, big)
    w.write(topic, sent + 1, sent + 1, data)
    w.close()
    limit = chunk * 3 // 2  # the compressed bytes (output buffers sized to a chunk's bound); before: 3.2 chunks
    assert peak < limit, f"{peak} bytes at the peak of writing 20 chunks ({compression})"
    with open(tmp_path / "b" / "b_0.mcap", "rb") as f:
        got = [m.data for _s, _c, m in make_reader(f).iter_messages()]
    assert got == [data] * sent + [big, data]


def test_recover_keeps_every_flushed_message(tmp_path):
    """A writer that never closed: what was flushed comes back, what was not does not."""
    w = BagWriter(tmp_path / "k")
    topic = w.add_topic("/x", "std_msgs/msg/Float64MultiArray", [])
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    for k in range(300):
        w.write(topic, k, k, serialize_message(Float64MultiArray(data=[float(k)])))
        if k == 199:
            w.flush()
    w._file.flush()  # the unfinished chunk of 100 messages never reached the file: a kill now loses them
    with pytest.raises(BagError, match="recover"):
        read_info(tmp_path / "k")
    path, n = recover(tmp_path / "k")
    assert n == 200
    assert [log for _t, log, _p, _d in iter_messages(tmp_path / "k")] == list(range(200))
    assert read_info(tmp_path / "k").message_count == 200
    with pytest.raises(BagError, match="recovered already"):
        recover(tmp_path / "k")


def test_a_bag_directory_that_does_not_exist(tmp_path):
    p = subprocess.run(HELI + ["bag", "info", str(tmp_path / "nope")], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and p.stderr.strip() == f"heli: {tmp_path / 'nope'}: no such bag (a directory with " \
                                                      f"metadata.yaml and a .mcap file, or a .mcap file)"


def test_a_recording_the_disk_cannot_hold_is_refused_before_anything_starts(tmp_path):
    from heli_bringup.orchestrate.options import RunOptions, check_free_space

    check_free_space(tmp_path / "bag", RunOptions(duration=30.0))  # this disk has room for 30 s
    with pytest.raises(ValueError, match=r"MiB free; 1e\+06 s of recording needs about"):
        check_free_space(tmp_path / "bag", RunOptions(duration=1e6))  # 1e6 s: ~320 GB
