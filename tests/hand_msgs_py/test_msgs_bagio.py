"""Bag I/O: round trips through rosbags for every contract message kind, atomic writes, corrupt-input errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import TransformStamped
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from sensor_msgs.msg import CameraInfo, Image, JointState, PointCloud2, PointField
from std_msgs.msg import String

from hand_msgs_py.bagio import (
    BagReader,
    BagWriter,
    msgtype_of,
    serialize,
    tf_message_transforms,
    to_rosbags,
    typestore,
    verify_checksums,
    write_checksums,
)
from hand_msgs_py.errors import BagError
from hand_msgs_py.transforms import make_transform, rpy_to_matrix


def _image(seed: int) -> Image:
    rng = np.random.default_rng(seed)
    m = Image()
    m.header.stamp.sec, m.header.stamp.nanosec = 1, seed
    m.header.frame_id = "cam0_optical"
    m.height, m.width, m.encoding, m.step = 4, 5, "mono8", 8
    m.data = rng.integers(0, 256, 32, dtype=np.uint8).tobytes()
    return m


def _messages() -> list[tuple[str, object, int, bool]]:
    info = CameraInfo()
    info.header.frame_id = "cam0_optical"
    info.width, info.height, info.distortion_model = 640, 480, "plumb_bob"
    info.k = [500.0, 0.0, 319.5, 0.0, 500.0, 239.5, 0.0, 0.0, 1.0]
    info.d = [0.01, -0.02, 0.0, 0.0, 0.0]
    pose = TransformStamped()
    pose.header.frame_id, pose.child_frame_id = "world", "cam0_optical"
    pose.transform.translation.x, pose.transform.rotation.w = 0.5, 1.0
    cloud = PointCloud2()
    cloud.header.frame_id = "world"
    cloud.height, cloud.width, cloud.point_step, cloud.row_step = 1, 3, 12, 36
    cloud.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                    for i, n in enumerate("xyz")]
    cloud.data = np.arange(9, dtype=np.float32).tobytes()
    js = JointState()
    js.name, js.position, js.velocity = ["index_pip", "index_dip"], [0.5, 1.0 / 3.0], [0.1, -0.2]
    profile = String(data="profile_version: 1\n")
    return [("/hand/cam0/camera_info", info, 1_000, False), ("/hand/cam0/pose", pose, 1_000, True),
            ("/hand/cam0/image_raw", _image(1), 1_000, False), ("/hand/cam0/image_raw", _image(2), 2_000, False),
            ("/hand/voxels", cloud, 1_500, False), ("/hand/ground_truth/joint_states", js, 1_200, False),
            ("/hand/ground_truth/profile", profile, 900, True)]


def _tf() -> list[tuple[str, str, np.ndarray, int]]:
    return [("world", f"cam{i}_optical", make_transform(rpy_to_matrix([0.1 * i, -0.2, 0.3 + i]), [i, 0.5, 1.0]), 800)
            for i in range(3)]


def _write(path: Path, **kw: object) -> None:
    with BagWriter(path, **kw) as bag:
        for topic, msg, t, latched in _messages():
            bag.write(topic, msg, t, latched=latched)
        bag.write_tf_static(_tf())


@pytest.mark.parametrize("storage,compression", [("mcap", "zstd"), ("mcap", None), ("sqlite3", "zstd")])
def test_round_trip_every_kind(tmp_path: Path, storage: str, compression: str | None) -> None:
    path = tmp_path / "bag"
    _write(path, storage=storage, compression=compression)
    with BagReader(path) as bag:
        assert bag.topics["/hand/cam0/image_raw"] == "sensor_msgs/msg/Image"
        assert bag.topics["/tf_static"] == "tf2_msgs/msg/TFMessage"
        assert bag.latched_topics == {"/hand/cam0/pose", "/hand/ground_truth/profile", "/tf_static"}
        assert bag.start_ns == 800 and bag.duration_ns == 1_200
        assert bag.message_counts["/hand/cam0/image_raw"] == 2
        got = list(bag.messages())
    stamps = [t for _, _, t, _ in got]
    assert stamps == sorted(stamps)
    expected = sorted(_messages(), key=lambda m: m[2])
    plain = [(topic, t, msg) for topic, _, t, msg in got if topic != "/tf_static"]
    assert [(topic, t) for topic, t, _ in plain] == [(topic, t) for topic, _, t, _ in expected]
    for (_, _, msg), (_, want, _, _) in zip(plain, expected):
        assert msg == want
    tf = [msg for topic, _, _, msg in got if topic == "/tf_static"]
    assert len(tf) == 1
    for (p, c, mat, st), (p0, c0, mat0, st0) in zip(tf_message_transforms(tf[0]), _tf()):
        assert (p, c, st) == (p0, c0, st0)
        np.testing.assert_allclose(mat, mat0, atol=1e-12)


def test_filters_and_raw_pass_through(tmp_path: Path) -> None:
    src, dst = tmp_path / "src", tmp_path / "dst"
    _write(src)
    with BagReader(src) as bag:
        imgs = list(bag.messages(topics=["/hand/cam0/image_raw"], start_ns=1_500))
        assert [(t, m) for _, _, t, m in imgs] == [(2_000, _image(2))]
        raw = list(bag.raw_messages())
        latched = bag.latched_topics
        with pytest.raises(BagError, match="no topic"):
            list(bag.messages(topics=["/nope"]))
    with BagWriter(dst) as out:
        for topic, msgtype, t, data in raw:
            out.write_raw(topic, msgtype, data, t, latched=topic in latched)
    with BagReader(dst) as bag:
        assert list(bag.raw_messages()) == raw
        assert bag.latched_topics == latched


def test_deterministic_bytes(tmp_path: Path) -> None:
    _write(tmp_path / "a" / "bag")
    _write(tmp_path / "b" / "bag")
    for name in ("bag.mcap", "metadata.yaml", "SHA256SUMS"):
        assert (tmp_path / "a" / "bag" / name).read_bytes() == (tmp_path / "b" / "bag" / name).read_bytes()


def test_atomic_on_exception(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    with pytest.raises(RuntimeError, match="injected"), BagWriter(path) as bag:
        bag.write("/hand/cam0/image_raw", _image(1), 10)
        raise RuntimeError("injected")
    assert list(tmp_path.iterdir()) == []


def test_existing_target_and_overwrite(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    _write(path)
    with pytest.raises(BagError, match="already exists"):
        BagWriter(path).open()
    with BagWriter(path, overwrite=True) as bag:
        bag.write("/x", String(data="new"), 5)
    with BagReader(path) as r:
        assert r.topics == {"/x": "std_msgs/msg/String"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


def test_writer_errors(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="storage"):
        BagWriter(tmp_path / "x", storage="rosbag1")
    with pytest.raises(BagError, match="compression"):
        BagWriter(tmp_path / "x", compression="lz4")
    with BagWriter(tmp_path / "x") as bag:
        bag.write("/a", String(data="s"), 1)
        with pytest.raises(BagError, match="registered as std_msgs/msg/String"):
            bag.write("/a", _image(1), 2)
        with pytest.raises(BagError, match="latched"):
            bag.write("/a", String(data="s"), 2, latched=True)
        with pytest.raises(BagError, match=">= 0"):
            bag.write("/a", String(data="s"), -1)
        with pytest.raises(BagError, match="4x4"):
            bag.write_tf_static([("world", "c", np.eye(3), 0)])
        with pytest.raises(BagError, match="unknown message type"):
            bag.write_raw("/w", "my_pkg/msg/Weird", b"\x00\x01\x00\x00", 3)
        with pytest.raises(BagError, match="is not a ROS 2 message"):
            bag.write("/o", object(), 3)


def test_missing_path_and_metadata(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="does not exist"):
        BagReader(tmp_path / "nothing").open()
    path = tmp_path / "bag"
    _write(path)
    (path / "metadata.yaml").unlink()
    with pytest.raises(BagError, match=r"metadata\.yaml"):
        BagReader(path).open()


def test_checksum_mismatch_and_truncated_mcap(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    _write(path)
    mcap = path / "bag.mcap"
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match=r"checksum mismatch for bag\.mcap"):
        verify_checksums(path)
    with pytest.raises(BagError, match=r"checksum mismatch for bag\.mcap"):
        BagReader(path).open()
    with pytest.raises(BagError, match="corrupt or truncated"), BagReader(path, verify=False) as bag:
        list(bag.messages())
    write_checksums(path)
    with pytest.raises(BagError, match=r"bag\.mcap: record 0x.. at byte [0-9]+ claims [0-9]+ bytes, past the end"), \
            BagReader(path) as bag:
        list(bag.messages())
    (path / "bag.mcap").unlink()
    with pytest.raises(BagError, match=r"bag\.mcap listed in SHA256SUMS is missing"):
        verify_checksums(path)


def test_sqlite_leftover_wal(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    _write(path, storage="sqlite3")
    (path / "bag.db3-wal").write_bytes(b"\x37\x7f\x06\x82" + bytes(28))
    with pytest.raises(BagError, match="leftover sqlite journal"):
        BagReader(path).open()


def test_unknown_message_type(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/weird", "my_pkg/msg/Weird", msgdef="", rihs01="RIHS01_" + "0" * 64)
        w.write(conn, 5, b"\x00\x01\x00\x00")
    with BagReader(path) as bag:
        assert bag.topics == {"/weird": "my_pkg/msg/Weird"}
        assert [t for _, _, t, _ in bag.raw_messages()] == [5]
        with pytest.raises(BagError, match="unknown message type my_pkg/msg/Weird"):
            list(bag.messages())


def test_pointcloud_field_layout_survives(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    _write(path)
    with BagReader(path) as bag:
        (_, _, _, cloud), = bag.messages(topics=["/hand/voxels"])
    assert isinstance(cloud, PointCloud2)
    assert [f.name for f in cloud.fields] == ["x", "y", "z"]
    np.testing.assert_array_equal(np.frombuffer(bytes(cloud.data), np.float32), np.arange(9, dtype=np.float32))


def _contract_samples() -> list[object]:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import Point, PoseStamped
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    mk = Marker(ns="hand", id=3, type=Marker.LINE_LIST, frame_locked=True)
    mk.header.frame_id = "world"
    mk.points = [Point(x=0.1, y=0.2, z=0.3), Point(x=-1.0)]
    mk.colors = [ColorRGBA(r=1.0, a=1.0), ColorRGBA(g=0.5, a=0.5)]
    mk.lifetime.nanosec = 5
    diag = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.WARN, name="carver", message="late cam3",
                                                    values=[KeyValue(key="dropped", value="2")])])
    pose = PoseStamped()
    pose.pose.position.z, pose.pose.orientation.w = 0.25, 1.0
    return [m for _, m, _, _ in _messages()] + [MarkerArray(markers=[mk, Marker(id=4)]), diag, pose, JointState()]


def test_serialize_is_deterministic_cdr_that_rclpy_reads() -> None:
    for msg in _contract_samples():
        data = serialize(msg)
        # the rosbags path was taken (no fallback to rclpy's serializer, whose padding bytes are uninitialized)
        assert data == bytes(typestore().serialize_cdr(to_rosbags(msg), msgtype_of(msg)))
        assert deserialize_message(data, type(msg)) == msg


# -- CRCs: written by every writer, checked by every read, corruption located --------------------------------------

def _big(path: Path, compression: str | None, frames: int = 12) -> Path:
    """A bag of ``frames`` 640x480 images (about 3 MB: several 1 MiB chunks) plus a latched profile, no sidecar."""
    rng = np.random.default_rng(3)
    with BagWriter(path, compression=compression) as bag:
        bag.write("/hand/ground_truth/profile", String(data="profile_version: 1\n"), 10, latched=True)
        for i in range(frames):
            m = Image()
            m.header.stamp.sec = 100 + i
            m.height, m.width, m.encoding, m.step = 480, 640, "mono8", 640
            m.data = rng.integers(0, 256, 480 * 640, dtype=np.uint8).tobytes()
            bag.write("/hand/cam0/image_raw", m, (100 + i) * 10**9)
    (path / "SHA256SUMS").unlink()
    return path


def _chunks(path: Path) -> list:
    from hand_msgs_py.mcapfile import scan

    return scan(path / f"{path.name}.mcap").chunks


def _flip(path: Path, at: int, n: int = 1) -> None:
    f = path / f"{path.name}.mcap"
    data = bytearray(f.read_bytes())
    for k in range(n):
        data[at + k] ^= 0x5A
    f.write_bytes(bytes(data))


@pytest.mark.parametrize("compression", [None, "zstd"])
def test_every_chunk_and_the_file_carry_crcs(tmp_path: Path, compression: str | None) -> None:
    from hand_msgs_py.mcapfile import verify

    bag = _big(tmp_path / "bag", compression)
    scan_, problems = verify(bag / "bag.mcap")
    assert problems == [] and scan_.complete and scan_.has_crcs and len(scan_.chunks) >= 3
    with BagReader(bag) as r:
        assert r.integrity == "crc"
        assert sum(1 for _ in r.raw_messages()) == 13
    import yaml

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["ros_distro"] == "jazzy"
    assert all(t["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
               for t in meta["topics_with_message_count"])


@pytest.mark.parametrize("compression", [None, "zstd"])
def test_corrupt_chunk_is_one_line_naming_file_and_chunk(tmp_path: Path, compression: str | None) -> None:
    bag = _big(tmp_path / "bag", compression)
    ch = _chunks(bag)[1]
    _flip(bag, ch.data_offset + ch.compressed_size // 2, 64)
    with pytest.raises(BagError) as e:
        BagReader(bag).open()
    msg = str(e.value)
    assert "\n" not in msg and "bag.mcap: chunk 1 at byte" in msg
    assert ("CRC mismatch" in msg) if compression is None else ("decompress" in msg or "CRC" in msg)
    # unverified open still refuses the chunk when it is read, with the same kind of line, never a ZstdError
    with pytest.raises(BagError, match=r"bag.mcap: chunk 1 at byte \d+"), BagReader(bag, verify=False) as r:
        list(r.raw_messages())


def test_skip_corrupt_leaves_out_exactly_the_bad_chunk(tmp_path: Path) -> None:
    bag = _big(tmp_path / "bag", None)
    with BagReader(bag) as r:
        good = list(r.raw_messages())
    chunks = _chunks(bag)
    bad = chunks[1]
    _flip(bag, bad.data_offset + 100)
    seen = []
    with BagReader(bag, skip_corrupt=True, on_skip=seen.append) as r:
        got = list(r.raw_messages())
        assert [p.chunk.index for p in r.skipped] == [1] and len(seen) == 1
        assert r.integrity == "unchecked"
    lost = [m for m in good if bad.start_ns <= m[2] <= bad.end_ns]
    assert lost and got == [m for m in good if m not in lost]


def test_damage_outside_chunks_is_caught_by_the_data_crc(tmp_path: Path) -> None:
    bag = _big(tmp_path / "bag", None)
    f = bag / "bag.mcap"
    data = f.read_bytes()
    at = data.index(b"/hand/cam0/image_raw")      # the channel record's topic name
    _flip(bag, at + 3)
    with pytest.raises(BagError, match="data section CRC mismatch"):
        BagReader(bag).open()
    with pytest.raises(BagError, match="data section CRC mismatch"):
        BagReader(bag, skip_corrupt=True).open()     # cannot be located: not skippable


@pytest.mark.slow
def test_random_corruption_never_passes_silently(tmp_path: Path) -> None:
    """Flip bytes anywhere in bags without SHA256SUMS: every case is refused with a BagError (no other exception
    type) or, with skip_corrupt, only leaves out whole chunks; no case yields altered messages."""
    rng = np.random.default_rng(11)
    cases = silent = 0
    for compression in (None, "zstd"):
        ref = _big(tmp_path / f"ref_{compression}", compression, frames=4)
        with BagReader(ref) as r:
            good = list(r.raw_messages())
        blob = (ref / ref.name).with_suffix(".mcap").read_bytes()
        for k in range(60):
            bag = tmp_path / f"c{compression}_{k}"
            bag.mkdir()
            (bag / "metadata.yaml").write_text((ref / "metadata.yaml").read_text().replace(ref.name, bag.name))
            data = bytearray(blob)
            pos = int(rng.integers(0, len(data) - 64))
            for j in range(int(rng.choice([1, 8, 64]))):
                data[pos + j] ^= int(rng.integers(1, 256))
            (bag / f"{bag.name}.mcap").write_bytes(bytes(data))
            cases += 1
            for skip in (False, True):
                try:
                    with BagReader(bag, skip_corrupt=skip) as r:
                        got = list(r.raw_messages())
                except BagError:
                    continue
                if got != good and not (skip and all(m in good for m in got) and r.skipped):
                    silent += 1
    assert cases == 120 and silent == 0
