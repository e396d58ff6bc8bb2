"""Bags that open anywhere: every kind of MCAP bag this project writes, read by the independent ``mcap`` reader
(mcap + mcap-ros2-support) with CRC validation -- chunk, data-section and summary CRCs present and right, every
message decodes, ``topic_type_hash`` per channel, ``ros_distro: jazzy``, and every file of a split recording opens
with its latched messages (/tf_static, camera pose, profile)."""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import TransformStamped
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image
from std_msgs.msg import String

from hand_eval.recorder import SegmentedBagWriter
from hand_msgs_py.bagio import BagWriter, serialize
from hand_msgs_py.transforms import make_transform

mcap_reader = pytest.importorskip("mcap.reader")
from mcap.records import Channel, Chunk, DataEnd, Footer, Metadata, Schema  # noqa: E402
from mcap.stream_reader import CRCValidationError, StreamReader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

LATCHED = ("/tf_static", "/hand/cam0/pose", "/hand/ground_truth/profile")


def _image(i: int) -> Image:
    m = Image()
    m.header.stamp.sec = 100 + i
    m.header.frame_id = "cam0_optical"
    m.height, m.width, m.encoding, m.step = 240, 320, "mono8", 320
    m.data = bytes([i % 256]) * (240 * 320)
    return m


def _pose() -> TransformStamped:
    p = TransformStamped()
    p.header.frame_id, p.child_frame_id = "world", "cam0_optical"
    p.transform.translation.x, p.transform.rotation.w = 0.5, 1.0
    return p


def _bagwriter(path: Path, compression: str | None) -> list[Path]:
    with BagWriter(path, compression=compression) as bag:
        bag.write_tf_static([("world", "cam0_optical", make_transform(np.eye(3), [0.5, 0.0, 1.0]), 50)])
        bag.write("/hand/cam0/pose", _pose(), 60, latched=True)
        bag.write("/hand/ground_truth/profile", String(data="profile_version: 1\n"), 70, latched=True)
        for i in range(40):
            bag.write("/hand/cam0/image_raw", _image(i), (100 + i) * 10**9)
    return sorted(path.glob("*.mcap"))


def _recorder(path: Path, compression: str | None) -> list[Path]:
    clock = [0.0]
    w = SegmentedBagWriter(path, split_s=0.5, compression=compression, now=lambda: clock[0], fsync=False)
    w.add_topic("/tf_static", "tf2_msgs/msg/TFMessage", latched=True)
    w.add_topic("/hand/cam0/pose", "geometry_msgs/msg/TransformStamped", latched=True)
    w.add_topic("/hand/ground_truth/profile", "std_msgs/msg/String", latched=True)
    w.add_topic("/hand/cam0/image_raw", "sensor_msgs/msg/Image")
    from hand_msgs_py.bagio import typestore

    store = typestore()
    tf = store.types["tf2_msgs/msg/TFMessage"](transforms=[])
    w.write("/tf_static", serialize(tf), 1_000)
    w.write("/hand/cam0/pose", serialize_message(_pose()), 1_001)
    w.write("/hand/ground_truth/profile", serialize_message(String(data="v: 1")), 1_002)
    for i in range(40):
        w.write("/hand/cam0/image_raw", serialize_message(_image(i)), 10**9 + i * 33_000_000)
        clock[0] += 0.033
    w.close()
    return sorted(path.glob("*.mcap"))


KINDS = {"bagwriter_zstd": lambda p: _bagwriter(p, "zstd"), "bagwriter_plain": lambda p: _bagwriter(p, None),
         "recorder_plain": lambda p: _recorder(p, None), "recorder_zstd": lambda p: _recorder(p, "zstd")}


def check_file(f: Path) -> dict[str, object]:
    """Read ``f`` with the independent reader, CRCs validated; returns what a bag check counts."""
    with open(f, "rb") as fh:
        records = list(StreamReader(fh, validate_crcs=True, emit_chunks=True).records)
    chunks = [r for r in records if isinstance(r, Chunk)]
    data_end = next(r for r in records if isinstance(r, DataEnd))
    footer = next(r for r in records if isinstance(r, Footer))
    raw = f.read_bytes()
    summary = raw[footer.summary_start:len(raw) - 8 - 29]   # up to the footer record (1 + 8 + 20 bytes)
    head = struct.pack("<BQQQ", 0x02, 20, footer.summary_start, footer.summary_offset_start)
    summary_ok = footer.summary_crc != 0 and zlib.crc32(head, zlib.crc32(summary)) == footer.summary_crc
    channels = [r for r in records if isinstance(r, Channel)]
    schemas = {r.id: r for r in records if isinstance(r, Schema)}
    meta = [r for r in records if isinstance(r, Metadata) and r.name == "rosbag2"]
    with open(f, "rb") as fh:
        reader = mcap_reader.make_reader(fh, decoder_factories=[DecoderFactory()])
        decoded = [(ch.topic, msg.log_time) for _s, ch, msg, _d in reader.iter_decoded_messages()]
        stats = reader.get_summary().statistics
    return {
        "chunks": len(chunks), "chunk_crcs_zero": sum(c.uncompressed_crc == 0 for c in chunks),
        "data_crc": data_end.data_section_crc, "summary_ok": summary_ok,
        "type_hashes": all(c.metadata.get("topic_type_hash", "").startswith("RIHS01_") for c in channels),
        "qos": all("offered_qos_profiles" in c.metadata for c in channels),
        "schemas_ok": all(schemas[c.schema_id].encoding == "ros2msg" for c in channels),
        "ros_distro": yaml.safe_load(meta[0].metadata["serialized_metadata"]).get("ros_distro") if meta else None,
        "decoded": len(decoded), "stat_count": stats.message_count if stats else -1,
        "topics": {t for t, _ in decoded},
    }


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_project_bag_opens_in_the_independent_reader(kind: str, tmp_path: Path) -> None:
    files = KINDS[kind](tmp_path / kind)
    assert files
    for f in files:
        r = check_file(f)
        assert r["chunks"] >= 1 and r["chunk_crcs_zero"] == 0 and r["data_crc"] != 0 and r["summary_ok"], r
        assert r["type_hashes"] and r["qos"] and r["schemas_ok"] and r["ros_distro"] == "jazzy", r
        assert r["decoded"] == r["stat_count"] > 0
        assert set(LATCHED) <= r["topics"], f"{f.name} lacks latched topics: {set(LATCHED) - r['topics']}"
    meta = yaml.safe_load((tmp_path / kind / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["ros_distro"] == "jazzy"
    if kind.startswith("recorder"):
        assert len(files) >= 2, "the recording should have been split"


def test_independent_reader_sees_a_corrupt_chunk(tmp_path: Path) -> None:
    """The CRCs are real: one flipped bit in a chunk fails the independent reader's validation too."""
    from hand_msgs_py.mcapfile import scan

    f = _bagwriter(tmp_path / "b", None)[0]
    chunk = scan(f).chunks[0]
    data = bytearray(f.read_bytes())
    data[chunk.data_offset + chunk.compressed_size // 2] ^= 0x04
    f.write_bytes(bytes(data))
    with pytest.raises(CRCValidationError), open(f, "rb") as fh:
        list(StreamReader(fh, validate_crcs=True).records)


def bag_check(root: Path) -> dict[str, int]:
    """The bag-check figures over every kind: bags checked, CRC failures, split files without /tf_static."""
    bags = crc_failures = no_tf = 0
    for kind, make in sorted(KINDS.items()):
        for f in make(root / kind):
            bags += 1
            try:
                r = check_file(f)
            except CRCValidationError:
                crc_failures += 1
                continue
            crc_failures += int(bool(r["chunk_crcs_zero"]) or not r["data_crc"] or not r["summary_ok"])
            no_tf += int("/tf_static" not in r["topics"])
    return {"bags_checked": bags, "crc_failures": crc_failures, "split_files_without_tf_static": no_tf}


def test_bag_check_figures(tmp_path: Path) -> None:
    figures = bag_check(tmp_path)
    print(json.dumps(figures))
    assert figures["crc_failures"] == 0 and figures["split_files_without_tf_static"] == 0
    assert figures["bags_checked"] >= 6
