"""hand_carver.offline: a bag's capture sets carved by the node's path, one VoxelCloud per set, drops counted."""

from __future__ import annotations

import numpy as np
import pytest
from carver_testutil import N_CAM, PARAMS, silhouettes, write_bag

from hand_carver.config import CarverConfig
from hand_carver.errors import BagCarveError
from hand_carver.octree import carve
from hand_carver.offline import BagCarver, bag_cameras, iter_carved
from hand_msgs_py.camera import Rig
from hand_msgs_py.voxels import VoxelCloud

CFG = CarverConfig.from_flat(PARAMS)


def test_iter_carved_yields_one_cloud_per_good_set(tmp_path):
    cams, stamps = write_bag(tmp_path / "in", n_sets=3, bad_set=1)
    carver = BagCarver(tmp_path / "in", CFG)
    frames = list(carver)
    assert [f.stamp_ns for f in frames] == [stamps[0], stamps[2]]
    ref = carve(silhouettes(cams), cams, CFG.carve)
    first = frames[0]
    assert isinstance(first.cloud, VoxelCloud) and first.cloud.leaf_size == pytest.approx(0.004)
    assert len(first.cloud) == len(ref.centres) > 100
    np.testing.assert_allclose(np.sort(first.cloud.centres, axis=0), np.sort(ref.centres.astype(float), axis=0))
    assert first.log_ns == stamps[0] + N_CAM - 1             # the image that completed the set
    assert carver.drops == {"bad_encoding": 1} and carver.core.frames_in == 3 * N_CAM
    assert carver.warnings and carver.warnings[0].startswith("bad_encoding")
    assert carver.diagnostics()["sets_out"] == "2"
    assert [f.stamp_ns for f in carver] == [stamps[0], stamps[2]]    # a second pass starts afresh
    assert carver.drops == {"bad_encoding": 1}


def test_defaults_take_the_camera_count_from_the_bag_and_thinning_skips_sets(tmp_path):
    write_bag(tmp_path / "in", n_sets=4)
    assert bag_cameras(tmp_path / "in") == N_CAM
    carver = BagCarver(tmp_path / "in")
    assert carver.config.num_cameras == N_CAM and carver.config.carve.leaf_size == 0.002
    assert len(list(iter_carved(tmp_path / "in", CFG))) == 4
    thinned = BagCarver(tmp_path / "in", CFG, rate_hz=15.0)         # sets 33 ms apart: every other one
    assert len(list(thinned)) == 2 and thinned.skipped == 2


def test_a_rig_replaces_the_calibration_topics(tmp_path):
    cams, stamps = write_bag(tmp_path / "in", n_sets=2, calibration=False)
    assert list(iter_carved(tmp_path / "in", CFG)) == []             # nothing calibrates the cameras
    frames = list(iter_carved(tmp_path / "in", CFG, rig=Rig(tuple(cams))))
    assert [f.stamp_ns for f in frames] == stamps


def test_bags_it_cannot_carve(tmp_path):
    from hand_msgs_py.errors import BagError

    with pytest.raises(BagError, match="does not exist"):
        BagCarver(tmp_path / "missing")
    write_bag(tmp_path / "in", n_sets=1)
    with pytest.raises(BagCarveError, match=r"no image topic for cameras \[4, 5\]"):
        BagCarver(tmp_path / "in", CarverConfig(num_cameras=6))
    with pytest.raises(BagCarveError, match="no /other/cam<i>/image_raw"):
        BagCarver(tmp_path / "in", CarverConfig(num_cameras=N_CAM, namespace="/other"))
