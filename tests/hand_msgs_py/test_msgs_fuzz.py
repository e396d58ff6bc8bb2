"""The shared conversions refuse bad input with their own errors, never anything else: PointCloud2 byte orders, field
layouts, sizes and steps (hypothesis); voxel clouds with absurd leaf sizes; the workspace clip; the callback guard;
output paths checked before the work."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import PointCloud2, PointField

from hand_msgs_py.convert import pointcloud2_to_voxels, voxels_to_pointcloud2
from hand_msgs_py.errors import ConversionError
from hand_msgs_py.outputs import OutputPathError, check_output
from hand_msgs_py.rosnode import CALLBACK_ERRORS, callback_error_values, guarded
from hand_msgs_py.voxels import MAX_LEAF_SIZE, VoxelCloud, VoxelCloudError, workspace_bounds


def _cloud(xyz: np.ndarray, size: float, big_endian: bool) -> PointCloud2:
    e = ">" if big_endian else "<"
    dt = np.dtype([("x", e + "f4"), ("y", e + "f4"), ("z", e + "f4"), ("size", e + "f4")])
    recs = np.zeros(len(xyz), dt)
    for i, n in enumerate("xyz"):
        recs[n] = xyz[:, i]
    recs["size"] = size
    msg = voxels_to_pointcloud2(np.zeros((len(xyz), 3)), 0.002, "world")
    msg.is_bigendian = big_endian
    msg.data = recs.tobytes()
    return msg


def test_big_endian_clouds_read_correctly_and_lying_flags_are_refused() -> None:
    xyz = np.random.default_rng(0).uniform(-0.1, 0.1, (50, 3)).astype(np.float32)
    for be in (False, True):
        c, s = pointcloud2_to_voxels(_cloud(xyz, 0.002, be))
        np.testing.assert_array_equal(c, xyz)
        VoxelCloud.from_sizes(c, s)
    lying = _cloud(xyz, 0.002, False)
    lying.is_bigendian = True                       # little-endian bytes, big-endian flag: garbage sizes
    c, s = pointcloud2_to_voxels(lying)
    with pytest.raises(VoxelCloudError, match="leaf_size"):
        VoxelCloud.cleaned(c, s)


def test_overlapping_and_nameless_fields_are_refused() -> None:
    msg = voxels_to_pointcloud2(np.zeros((2, 3)), 0.002, "world")
    msg.fields = list(msg.fields) + [PointField(name="w", offset=2, datatype=PointField.FLOAT32, count=1)]
    with pytest.raises(ConversionError, match="overlaps"):
        pointcloud2_to_voxels(msg)
    msg = voxels_to_pointcloud2(np.zeros((2, 3)), 0.002, "world")
    msg.fields[3].name = ""
    with pytest.raises(ConversionError, match="empty name"):
        pointcloud2_to_voxels(msg)
    msg = voxels_to_pointcloud2(np.zeros((2, 3)), 0.002, "world")
    msg.fields[3].datatype = PointField.INT32
    with pytest.raises(ConversionError, match="float"):
        pointcloud2_to_voxels(msg)


@pytest.mark.parametrize("size", [0.0, -0.002, 1e30, math.inf, math.nan, 0.051, 1.0])
def test_absurd_leaf_sizes_are_refused(size: float) -> None:
    with pytest.raises(VoxelCloudError):
        VoxelCloud.from_sizes(np.zeros((3, 3)), np.full(3, size))
    with pytest.raises(VoxelCloudError):
        VoxelCloud(np.zeros((3, 3)), size)
    VoxelCloud(np.zeros((3, 3)), MAX_LEAF_SIZE)


def test_within_drops_far_voxels_so_nothing_sizes_a_grid_from_them() -> None:
    lo, hi = workspace_bounds()
    hand = np.random.default_rng(1).uniform(-0.05, 0.05, (200, 3))
    cloud = VoxelCloud(np.vstack([hand, [[1000.0, 1000.0, 1000.0]]]), 0.002)
    kept, outside = cloud.within(lo, hi)
    assert outside == 1 and len(kept) == 200 and np.all(kept.bounds()[1] < 0.1)
    spread = VoxelCloud(np.random.default_rng(2).uniform(-5, 5, (500, 3)), 0.002)
    kept, outside = spread.within(lo, hi)
    assert outside + len(kept) == 500 and (not len(kept) or np.all(np.abs(kept.centres) <= hi))
    empty, n = VoxelCloud.empty().within(lo, hi)
    assert len(empty) == 0 and n == 0
    with pytest.raises(VoxelCloudError):
        cloud.within(hi, lo)
    with pytest.raises(ValueError):
        workspace_bounds(-1.0)


_HUGE = st.integers(2**31 - 8, 2**32 - 1)
_FIELD = st.builds(PointField, name=st.sampled_from(["x", "y", "z", "size", "i", ""]),
                   offset=st.one_of(st.integers(0, 40), _HUGE), datatype=st.integers(0, 10),
                   count=st.one_of(st.integers(0, 3), _HUGE))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fields=st.lists(_FIELD, max_size=6), height=st.integers(0, 3), width=st.integers(0, 40),
       point_step=st.one_of(st.integers(0, 48), _HUGE), row_extra=st.integers(-4, 8), big=st.booleans(),
       data=st.binary(max_size=4000))
def test_any_cloud_converts_or_raises_a_conversion_error(fields, height, width, point_step, row_extra, big,
                                                         data) -> None:
    msg = PointCloud2()
    msg.fields, msg.height, msg.width, msg.point_step = fields, height, width, point_step
    msg.row_step = max(0, point_step * width + row_extra)
    msg.is_bigendian = big
    msg.data = data
    try:
        c, s = pointcloud2_to_voxels(msg)
    except ConversionError:
        return
    try:
        cloud, _ = VoxelCloud.cleaned(c, s)
    except VoxelCloudError:
        return
    assert not len(cloud) or 0 < cloud.leaf_size <= MAX_LEAF_SIZE


class _Logger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def error(self, text: str) -> None:
        self.lines.append(("error", text))

    def warning(self, text: str) -> None:
        self.lines.append(("warning", text))


class _Node:
    def __init__(self) -> None:
        self.logger = _Logger()

    def get_logger(self) -> _Logger:
        return self.logger


def test_guard_catches_counts_and_logs_once_per_reason() -> None:
    node = _Node()
    counts: dict[str, int] = {}
    calls = []

    def cb(x: int) -> int:
        calls.append(x)
        if x < 0:
            raise MemoryError("Allocation failed")
        if x == 0:
            raise TypeError("bad size")
        return x * 2

    g = guarded(node, "voxels", cb, counts, throttle_s=3600.0)
    assert g(3) == 6
    for x in (-1, -1, -1, 0):
        assert g(x) is None
    assert counts[CALLBACK_ERRORS] == 4 and counts["callback_errors.voxels"] == 4
    assert [lvl for lvl, _ in node.logger.lines] == ["error", "error"]          # one line per reason
    assert "MemoryError" in node.logger.lines[0][1] and "voxels" in node.logger.lines[0][1]
    assert callback_error_values(counts) == {"callback_errors": "4", "callback_errors.voxels": "4"}
    svc = guarded(node, "finish", lambda req, resp: 1 / 0, counts, fallback=lambda req, resp: "failed")
    assert svc("req", "resp") == "failed" and counts[CALLBACK_ERRORS] == 5
    with pytest.raises(KeyboardInterrupt):
        guarded(node, "k", lambda: (_ for _ in ()).throw(KeyboardInterrupt()), counts)()


def test_guard_keeps_a_default_counter_on_the_node() -> None:
    from hand_msgs_py.rosnode import callback_error_counts

    node = _Node()
    g = guarded(node, "tick", lambda: 1 / 0)
    g()
    g()
    assert callback_error_counts(node) == {CALLBACK_ERRORS: 2, "callback_errors.tick": 2}


def test_output_paths(tmp_path: Path) -> None:
    check_output(tmp_path / "a" / "b")
    assert not (tmp_path / "a").exists()
    (tmp_path / "x").write_text("1")
    with pytest.raises(OutputPathError, match="already exists; pass --force"):
        check_output(tmp_path / "x")
    with pytest.raises(OutputPathError, match="refusing to replace"):
        check_output(tmp_path / "x", overwrite=True, problem=lambda p: "it is not ours")
    check_output(tmp_path / "x", overwrite=True, problem=lambda p: None)
    with pytest.raises(OutputPathError, match="not a directory"):
        check_output(tmp_path / "x" / "y")
    (tmp_path / "link").symlink_to(tmp_path / "x")
    with pytest.raises(OutputPathError, match="symbolic link"):
        check_output(tmp_path / "link", overwrite=True)
    if os.geteuid() == 0:
        with pytest.raises(OutputPathError, match="not writable"):
            check_output(Path("/sys/out"))
