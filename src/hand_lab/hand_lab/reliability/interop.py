"""Bags that open anywhere: every kind of MCAP bag this project writes (the bag writer and the recorder, plain and
zstd chunks), read by the independent ``mcap`` reader with CRC validation (the test suite also decodes every
message with mcap-ros2-support: tests/hand_eval/test_eval_bag_interop.py).

:func:`bag_check` counts the files checked, those whose chunk, data-section or summary CRC is missing or wrong, and
the files of a split recording without ``/tf_static`` (each file must open on its own with its latched messages).
"""

from __future__ import annotations

import struct
import tempfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from geometry_msgs.msg import TransformStamped
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image
from std_msgs.msg import String

from hand_eval.recorder import SegmentedBagWriter
from hand_msgs_py.bagio import BagWriter, serialize, typestore
from hand_msgs_py.transforms import make_transform

#: the latched topics every file of a split recording must repeat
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
    tf = typestore().types["tf2_msgs/msg/TFMessage"](transforms=[])
    w.write("/tf_static", serialize(tf), 1_000)
    w.write("/hand/cam0/pose", serialize_message(_pose()), 1_001)
    w.write("/hand/ground_truth/profile", serialize_message(String(data="v: 1")), 1_002)
    for i in range(40):
        w.write("/hand/cam0/image_raw", serialize_message(_image(i)), 10**9 + i * 33_000_000)
        clock[0] += 0.033
    w.close()
    return sorted(path.glob("*.mcap"))


#: every kind of MCAP bag the project writes -> a function writing one under a path, returning its files
KINDS: dict[str, Callable[[Path], list[Path]]] = {
    "bagwriter_zstd": lambda p: _bagwriter(p, "zstd"), "bagwriter_plain": lambda p: _bagwriter(p, None),
    "recorder_plain": lambda p: _recorder(p, None), "recorder_zstd": lambda p: _recorder(p, "zstd")}


def check_file(f: Path) -> dict[str, Any]:
    """Read ``f`` with the independent reader, CRCs validated; returns what a bag check counts."""
    from mcap import reader as mcap_reader
    from mcap.records import Channel, Chunk, DataEnd, Footer, Metadata, Schema
    from mcap.stream_reader import StreamReader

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
        reader = mcap_reader.make_reader(fh)
        decoded = [(ch.topic, msg.log_time) for _s, ch, msg in reader.iter_messages()]
    return {"chunks": len(chunks), "chunk_crcs_zero": sum(c.uncompressed_crc == 0 for c in chunks),
            "data_crc": data_end.data_section_crc, "summary_ok": summary_ok,
            "schemas_ok": all(schemas[c.schema_id].encoding == "ros2msg" for c in channels),
            "ros2_metadata": bool(meta), "messages": len(decoded), "topics": {t for t, _ in decoded}}


def bag_check(root: Path | None = None) -> dict[str, int]:
    """The bag-check figures over every kind: files checked, CRC failures, split files without /tf_static."""
    from mcap.stream_reader import CRCValidationError

    with tempfile.TemporaryDirectory(prefix="hand_interop.") as tmp:
        base = Path(root) if root is not None else Path(tmp)
        files = crc_failures = no_tf = 0
        for kind, make in sorted(KINDS.items()):
            for f in make(base / kind):
                files += 1
                try:
                    r = check_file(f)
                except CRCValidationError:
                    crc_failures += 1
                    continue
                crc_failures += int(bool(r["chunk_crcs_zero"]) or not r["data_crc"] or not r["summary_ok"])
                no_tf += int("/tf_static" not in r["topics"])
    return {"bags_checked": files, "crc_failures": crc_failures, "split_files_without_tf_static": no_tf}
