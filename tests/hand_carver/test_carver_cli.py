"""hand-carve over a bag: voxels written with the set stamps, other topics passed through, images left out."""

from __future__ import annotations

import json

import numpy as np
import pytest
from carver_testutil import N_CAM, PARAMS, silhouettes, write_bag

from hand_carver.cli import carve_bag, main
from hand_carver.octree import CarveConfig, carve
from hand_msgs_py.bagio import BagReader
from hand_msgs_py.convert import pointcloud2_to_voxels, stamp_to_ns


def test_carve_bag_writes_voxels_and_passes_topics(tmp_path):
    cams, stamps = write_bag(tmp_path / "in", bad_set=1)
    summary = carve_bag(tmp_path / "in", tmp_path / "out", dict(PARAMS), progress=False)
    assert summary["sets_carved"] == 2 and summary["dropped"] == {"bad_encoding": 1}
    with BagReader(tmp_path / "out") as r:
        topics = r.topics
        assert "/hand/voxels" in topics and "/hand/ground_truth/profile" in topics
        assert not any(t.endswith("image_raw") for t in topics)
        assert "/hand/ground_truth/profile" in r.latched_topics and "/hand/cam0/pose" in r.latched_topics
        clouds = [m for t, _, _, m in r.messages(["/hand/voxels"])]
    assert [stamp_to_ns(c.header.stamp) for c in clouds] == [stamps[0], stamps[2]]
    centres, sizes = pointcloud2_to_voxels(clouds[0])
    ref = carve(silhouettes(cams), cams, CarveConfig(leaf_size=0.004, min_views=2))
    assert len(centres) == len(ref.centres) and np.allclose(sizes, 0.004)


def test_cli_main_errors_and_json(tmp_path, capsys):
    assert main([str(tmp_path / "missing"), "-o", str(tmp_path / "o")]) == 2
    assert "does not exist" in capsys.readouterr().err
    write_bag(tmp_path / "in", n_sets=1)
    rc = main([str(tmp_path / "in"), "-o", str(tmp_path / "out"), "--quiet", "--set", "leaf_size=0.004",
               "--set", f"num_cameras={N_CAM}", "--set", "min_views=2"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["sets_carved"] == 1
    assert main([str(tmp_path / "in"), "-o", str(tmp_path / "out"), "--quiet"]) == 2   # exists, no --force
    assert main([str(tmp_path / "in"), "-o", str(tmp_path / "o2"), "--quiet", "--set", "leaf_size=-1"]) == 2


@pytest.mark.slow
def test_carving_a_simulator_bag_contains_the_true_hand(tmp_path, repo_root):
    """hand-carve on a hand_sim bag: every frame carved, and the hull holds the ground-truth hand's voxels."""
    import pytest

    from hand_msgs_py.convert import joint_state_to_vector, pose_to_matrix
    from hand_msgs_py.profile import profile_from_yaml
    from hand_msgs_py.skeleton import JOINT_NAMES
    from hand_sim.primitives import voxelize

    bag = repo_root / "bags" / "user1_motion_a_4cam"
    if not (bag / "metadata.yaml").is_file():
        pytest.skip(f"{bag} not generated (make bags)")
    summary = carve_bag(bag, tmp_path / "out", {}, progress=False)
    with BagReader(bag) as r:
        n_frames = r.message_counts["/hand/cam0/image_raw"]
        gt = {"js": {}, "wrist": {}}
        profile = None
        for topic, _, _, m in r.messages(["/hand/ground_truth/joint_states", "/hand/ground_truth/wrist_pose",
                                          "/hand/ground_truth/profile"]):
            if topic.endswith("profile"):
                profile = profile_from_yaml(m.data)
            else:
                gt["js" if topic.endswith("joint_states") else "wrist"][stamp_to_ns(m.header.stamp)] = m
    assert summary["sets_carved"] == n_frames and summary["dropped"] == {}
    with BagReader(tmp_path / "out") as r:
        clouds = [m for _, _, _, m in r.messages(["/hand/voxels"])]
    for cloud in (clouds[0], clouds[len(clouds) // 2]):
        stamp = stamp_to_ns(cloud.header.stamp)
        q = joint_state_to_vector(gt["js"][stamp], JOINT_NAMES)
        truth = voxelize(profile, q, pose_to_matrix(gt["wrist"][stamp]), 0.002)
        carved, _ = pointcloud2_to_voxels(cloud)
        key = lambda c: np.round(c / 0.002 - 0.5).astype(np.int64) @ np.array([1 << 40, 1 << 20, 1])  # noqa: E731
        inside = np.isin(key(truth), key(carved)).mean()
        assert inside >= 0.98, f"only {inside:.3f} of the true hand's voxels are in the carved hull"
        assert len(carved) >= len(truth)
