"""Simulated bags: every contract topic, read back through rosbags, options, and bit-identical regeneration."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from hand_msgs_py import contract
from hand_msgs_py.bagio import BagReader, tf_message_transforms
from hand_msgs_py.convert import (
    camera_info_to_intrinsics,
    image_to_numpy,
    joint_state_to_vector,
    pose_to_matrix,
    stamp_to_ns,
    transform_to_matrix,
)
from hand_msgs_py.profile import builtin_profile, profile_from_yaml
from hand_msgs_py.skeleton import JOINT_NAMES
from hand_msgs_py.transforms import pose6_to_matrix
from hand_sim.bag import START_NS, write_sim_bag
from hand_sim.cli import main, summarize_bag
from hand_sim.errors import SimBagError
from hand_sim.motions import motion_a
from hand_sim.primitives import hand_primitives
from hand_sim.render import SilhouetteNoise, SilhouetteRenderer
from hand_sim.rig import default_rig

PROFILE = builtin_profile("user1")
RIG4 = default_rig(4)


def _motion():  # type: ignore[no-untyped-def]
    return motion_a(30.0, 0.2)          # 7 frames


def _digest(bag: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(bag.iterdir()):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def test_bag_holds_every_contract_topic(tmp_path: Path) -> None:
    m = _motion()
    path = tmp_path / "sim"
    s = write_sim_bag(path, PROFILE, RIG4, m, seed=3)
    assert s.frames == len(m) and (path / "metadata.yaml").is_file()
    expected = {spec.name(i) for spec in contract.TOPICS if spec.role in ("input", "ground_truth")
                and spec.topic != contract.ROBOT_STATE_TOPIC for i in range(4)}
    renderer = SilhouetteRenderer(RIG4)
    wrist = pose6_to_matrix(m.wrist)
    with BagReader(path) as bag:
        assert set(bag.topics) == expected
        for spec in contract.TOPICS:
            for i in range(4):
                if spec.name(i) in expected:
                    assert bag.topics[spec.name(i)] == spec.msgtype
        latched = {t for t in expected if contract.topic_spec(t).latched}
        assert bag.latched_topics == frozenset(latched)
        counts = bag.message_counts
        for i in range(4):
            assert counts[contract.image_topic(i)] == len(m) == counts[contract.camera_info_topic(i)]
            assert counts[contract.camera_pose_topic(i)] == 1
        stamps: dict[int, set[str]] = {}
        images: dict[tuple[int, int], np.ndarray] = {}
        for topic, _, t_ns, msg in bag.messages():
            if topic.endswith("/image_raw"):
                i = contract.camera_index(topic.split("/")[2])
                assert msg.header.frame_id == contract.optical_frame(i) and msg.encoding == "mono8"
                assert stamp_to_ns(msg.header.stamp) == t_ns
                stamps.setdefault(t_ns, set()).add(topic)
                images[(t_ns, i)] = image_to_numpy(msg)
            elif topic.endswith("/camera_info"):
                i = contract.camera_index(topic.split("/")[2])
                assert np.allclose(camera_info_to_intrinsics(msg).K, RIG4[i].intrinsics.K)
            elif topic.endswith("/pose"):
                i = contract.camera_index(topic.split("/")[2])
                assert msg.header.frame_id == "world" and msg.child_frame_id == contract.optical_frame(i)
                assert np.allclose(transform_to_matrix(msg), RIG4[i].T_world_cam, atol=1e-9)
            elif topic == contract.TF_STATIC_TOPIC:
                tfs = tf_message_transforms(msg)
                assert [(p, c) for p, c, *_ in tfs] == [("world", contract.optical_frame(i)) for i in range(4)]
                assert np.allclose(tfs[2][2], RIG4[2].T_world_cam, atol=1e-9)
            elif topic == contract.GT_PROFILE_TOPIC:
                back = profile_from_yaml(msg.data)
                assert back.links == PROFILE.links and back.name == "user1"
            elif topic == contract.GT_JOINT_STATES_TOPIC:
                k = round((t_ns - START_NS) * 30 / 1e9)
                assert list(msg.name) == list(JOINT_NAMES)
                assert np.allclose(joint_state_to_vector(msg, JOINT_NAMES), m.q[k])
                assert len(msg.velocity) == 29
            elif topic == contract.GT_WRIST_POSE_TOPIC:
                k = round((t_ns - START_NS) * 30 / 1e9)
                assert msg.header.frame_id == "world"
                assert np.allclose(pose_to_matrix(msg), wrist[k], atol=1e-9)
    assert len(stamps) == len(m) and all(len(v) == 4 for v in stamps.values())
    assert sorted(stamps) == [START_NS + round(1e9 * t) for t in m.t]
    k = 3
    t_k = sorted(stamps)[k]
    want = renderer.render(hand_primitives(PROFILE, m.q[k], wrist[k]))
    for i in range(4):
        assert np.array_equal(images[(t_k, i)], want[i])


def test_regeneration_is_bit_identical(tmp_path: Path) -> None:
    m = _motion()
    noise = SilhouetteNoise.preset("mild")
    write_sim_bag(tmp_path / "a" / "bag", PROFILE, RIG4, m, noise=noise, seed=11)
    write_sim_bag(tmp_path / "b" / "bag", PROFILE, RIG4, m, noise=noise, seed=11)
    write_sim_bag(tmp_path / "c" / "bag", PROFILE, RIG4, m, noise=noise, seed=12)
    a, b, c = (_digest(tmp_path / x / "bag") for x in "abc")
    assert a == b
    assert a != c


def test_drop_late_and_perturbed_cameras(tmp_path: Path) -> None:
    m = _motion()
    path = tmp_path / "opts"
    write_sim_bag(path, PROFILE, RIG4, m, drop_camera=1, late_camera=2, late_s=0.1,
                  perturb=(0.003, 0.005, 0.01), seed=1)
    with BagReader(path) as bag:
        counts = bag.message_counts
        assert contract.image_topic(1) not in counts and counts[contract.image_topic(0)] == len(m)
        assert counts[contract.camera_pose_topic(1)] == 1          # the calibration is still there
        late = [(t, stamp_to_ns(msg.header.stamp)) for _, _, t, msg in bag.messages([contract.image_topic(2)])]
        assert all(t - s == 100_000_000 for t, s in late)
        logged = [t for *_, t, _ in bag.messages([contract.image_topic(0)])]
        assert logged == sorted(logged)
        pose = next(msg for *_, msg in bag.messages([contract.camera_pose_topic(0)]))
        assert np.allclose(transform_to_matrix(pose), RIG4[0].T_world_cam, atol=1e-9)   # true calibration
        img = next(image_to_numpy(msg) for *_, msg in bag.messages([contract.image_topic(0)]))
    clean = SilhouetteRenderer(RIG4).render(hand_primitives(PROFILE, m.q[0], pose6_to_matrix(m.wrist[0])))[0]
    assert not np.array_equal(img, clean)                        # ... but images from the perturbed rig


def test_gray_bag_with_background_frames(tmp_path: Path) -> None:
    m = motion_a(30.0, 0.1)
    path = tmp_path / "gray"
    write_sim_bag(path, PROFILE, default_rig(2, 160, 120), m, images="gray", background_frames=2)
    with BagReader(path) as bag:
        counts = bag.message_counts
        assert counts[contract.image_topic(0)] == len(m) + 2
        assert counts[contract.GT_JOINT_STATES_TOPIC] == len(m)
        first = next(msg for *_, msg in bag.messages([contract.image_topic(0)]))
        assert first.encoding == "mono8" and image_to_numpy(first).std() > 5    # textured background


def test_bad_options(tmp_path: Path) -> None:
    m = _motion()
    with pytest.raises(SimBagError, match="drop_camera=9"):
        write_sim_bag(tmp_path / "x", PROFILE, RIG4, m, drop_camera=9)
    with pytest.raises(SimBagError, match="images must be"):
        write_sim_bag(tmp_path / "x", PROFILE, RIG4, m, images="depth")
    write_sim_bag(tmp_path / "y", PROFILE, RIG4, m)
    with pytest.raises(SimBagError, match="already exists"):
        write_sim_bag(tmp_path / "y", PROFILE, RIG4, m)
    assert not (tmp_path / "x").exists()


def test_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "png"
    assert main(["-q", "render", "--motion", "calibration", "--time", "2.0", "--cameras", "4", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [f"cam{i}.png" for i in range(4)]
    info = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert all(c["silhouette_px"] > 1000 for c in info["cameras"])
    csv = tmp_path / "m.csv"
    csv.write_text("time,index_pip\n0.0,0.0\n0.2,0.5\n", encoding="utf-8")
    bag = tmp_path / "cli_bag"
    assert main(["-q", "bag", str(bag), "--motion", str(csv), "--fps", "10", "--cameras", "4", "--noise", "mild"]) == 0
    s = summarize_bag(bag)
    assert s["frame_sets"] == 3 and len(s["cameras"]) == 4 and s["ground_truth_frames"] == 3
    assert all(c["silhouette_px_min"] > 1000 for c in s["cameras"])
    capsys.readouterr()
    assert main(["-q", "bag", str(bag), "--motion", "nope"]) == 2
    assert "unknown motion" in capsys.readouterr().err


def test_sample_bags_are_current(repo_root: Path) -> None:
    """The committed sample bags exist, verify, and match what the sample definitions produce (frame counts)."""
    from hand_sim.samples import SAMPLE_BAGS
    total = 0
    for sample in SAMPLE_BAGS:
        path = repo_root / "bags" / sample.name
        if not path.exists():
            pytest.skip(f"{path} not generated yet (hand-sim make-bags --out bags)")
        with BagReader(path) as bag:
            assert bag.message_counts[contract.GT_JOINT_STATES_TOPIC] == len(sample.make_motion())
        total += sum(p.stat().st_size for p in path.iterdir())
    assert total < 30e6


def test_committed_sample_bag_regenerates_bit_identically(repo_root: Path, tmp_path: Path) -> None:
    """Regenerating the smallest committed sample bag reproduces its SHA256SUMS exactly."""
    from hand_sim.samples import make_sample, sample_bag
    committed = repo_root / "bags" / "child_motion_a" / "SHA256SUMS"
    if not committed.is_file():
        pytest.skip("bags/child_motion_a not generated yet (hand-sim make-bags --out bags)")
    make_sample(sample_bag("child_motion_a"), tmp_path)
    fresh = (tmp_path / "child_motion_a" / "SHA256SUMS").read_text(encoding="utf-8")
    assert fresh == committed.read_text(encoding="utf-8"), (
        "bags/child_motion_a is stale or regeneration is not reproducible: run `hand-sim make-bags --out bags`")
