"""Forward kinematics against hand-computed poses and the thesis's DH table."""

from __future__ import annotations

import numpy as np
import pytest

from hand_msgs_py.errors import KinematicsError
from hand_msgs_py.kinematics import HandKinematics, table31_finger_tip
from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.skeleton import (
    FINGERS,
    JOINT_INDEX,
    KEYPOINT_INDEX,
    LINK_INDEX,
    N_JOINTS,
    apply_dip_coupling,
    default_joint_limits,
    expand_joints,
)
from hand_msgs_py.transforms import pose6_to_matrix, rot_y, rot_z, rpy_to_matrix


@pytest.fixture(scope="module")
def kin() -> HandKinematics:
    return HandKinematics(builtin_profile("user1"))


def test_extended_finger_tip_is_sum_of_links_along_axis(kin: HandKinematics) -> None:
    prof = kin.profile
    kp = kin.keypoints(np.zeros(N_JOINTS))[0]
    for f in FINGERS:
        l1, l2, l3, l4 = prof.links[f]
        cmc = prof.palm.cmc[f]
        yaw = prof.palm.base_rpy[f][2]
        mcp = cmc + l1 * np.array([np.cos(yaw), np.sin(yaw), 0.0])
        np.testing.assert_allclose(kp[KEYPOINT_INDEX[f"{f}_mcp"]], mcp, atol=1e-12)
        np.testing.assert_allclose(kp[KEYPOINT_INDEX[f"{f}_tip"]], mcp + np.array([l2 + l3 + l4, 0.0, 0.0]),
                                   atol=1e-12)


def test_flexion_is_toward_the_palm(kin: HandKinematics) -> None:
    q = np.zeros(N_JOINTS)
    q[JOINT_INDEX["index_mcp_flex"]] = np.pi / 2
    kp = kin.keypoints(q)[0]
    mcp = kp[KEYPOINT_INDEX["index_mcp"]]
    tip = kp[KEYPOINT_INDEX["index_tip"]]
    l2, l3, l4 = kin.profile.links["index"][1:]
    np.testing.assert_allclose(tip - mcp, [0.0, 0.0, -(l2 + l3 + l4)], atol=1e-12)


def test_abduction_is_toward_the_thumb(kin: HandKinematics) -> None:
    q = np.zeros(N_JOINTS)
    q[JOINT_INDEX["middle_mcp_abd"]] = 0.2
    tip_abd = kin.keypoints(q)[0, KEYPOINT_INDEX["middle_tip"]]
    tip0 = kin.keypoints(np.zeros(N_JOINTS))[0, KEYPOINT_INDEX["middle_tip"]]
    assert tip_abd[1] > tip0[1] + 0.01


def test_matches_dh_table_3_1(kin: HandKinematics) -> None:
    rng = np.random.default_rng(3)
    prof = kin.profile
    for _ in range(20):
        q = np.zeros(N_JOINTS)
        names = ["cmc_flex", "mcp_abd", "mcp_flex", "pip", "dip"]
        vals = rng.uniform(-0.6, 0.6, 5)
        for n, v in zip(names, vals):
            q[JOINT_INDEX[f"ring_{n}"]] = v
        ours = kin.keypoints(q)[0, KEYPOINT_INDEX["ring_tip"]]
        yaw0 = prof.palm.base_rpy["ring"][2]
        theta = [vals[0], -(vals[1] - yaw0), vals[2], vals[3], vals[4]]
        tip_dh = table31_finger_tip(theta, prof.links["ring"])
        basis = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
        base_r = rpy_to_matrix(prof.palm.base_rpy["ring"])
        np.testing.assert_allclose(ours, prof.palm.cmc["ring"] + base_r @ basis @ tip_dh, atol=1e-12)


def test_batch_equals_single_and_wrist_pose_applies(kin: HandKinematics) -> None:
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.4, 0.8, (7, N_JOINTS))
    wrist = np.column_stack([rng.uniform(-0.1, 0.1, (7, 3)), rng.uniform(-np.pi, np.pi, (7, 3))])
    batch = kin.fk(q, wrist)
    for i in range(7):
        single = kin.fk(q[i], wrist[i][None])
        np.testing.assert_allclose(batch.keypoints[i], single.keypoints[0], atol=1e-12)
        local = kin.fk(q[i]).keypoints[0]
        t = pose6_to_matrix(wrist[i])
        np.testing.assert_allclose(batch.keypoints[i], local @ t[:3, :3].T + t[:3, 3], atol=1e-12)


def test_link_frames_are_rotations_and_points_follow_links(kin: HandKinematics) -> None:
    rng = np.random.default_rng(1)
    q = rng.uniform(-0.5, 0.9, (4, N_JOINTS))
    res = kin.fk(q, np.tile([0.01, 0.02, 0.03, 0.1, -0.2, 0.3], (4, 1)))
    r = res.link_R
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    ids = np.array([LINK_INDEX["index_distal"], LINK_INDEX["thumb_proximal"]])
    lengths = [kin.profile.link_length("index_distal"), kin.profile.link_length("thumb_proximal")]
    local = np.array([[lengths[0], 0.0, 0.0], [lengths[1], 0.0, 0.0]])
    pts = res.points_on_links(ids, local)
    np.testing.assert_allclose(pts[:, 0], res.keypoints[:, KEYPOINT_INDEX["index_tip"]], atol=1e-12)
    np.testing.assert_allclose(pts[:, 1], res.keypoints[:, KEYPOINT_INDEX["thumb_ip"]], atol=1e-12)


def test_bad_shapes_raise(kin: HandKinematics) -> None:
    with pytest.raises(KinematicsError, match="joint vectors"):
        kin.fk(np.zeros((2, 28)))
    with pytest.raises(KinematicsError, match="wrist"):
        kin.fk(np.zeros((2, N_JOINTS)), np.zeros((2, 5)))


def test_dip_coupling_and_expand() -> None:
    q = np.zeros(N_JOINTS)
    q[JOINT_INDEX["pinky_pip"]] = 0.9
    out = apply_dip_coupling(q)
    assert out[JOINT_INDEX["pinky_dip"]] == pytest.approx(0.6)
    full = expand_joints([0.3, 0.9], ["index_mcp_flex", "index_pip"])
    assert full[JOINT_INDEX["index_dip"]] == pytest.approx(0.6)
    assert full[JOINT_INDEX["index_mcp_flex"]] == pytest.approx(0.3)
    with pytest.raises(KeyError, match="unknown joint"):
        expand_joints([0.1], ["index_knuckle"])


def test_limits_cover_every_joint_and_zero_pose() -> None:
    lim = default_joint_limits()
    assert len(lim) == N_JOINTS
    for name, (lo, hi) in lim.items():
        assert lo <= 0.0 <= hi, name
    assert lim["index_pip"][1] == pytest.approx(np.deg2rad(110))


def test_rotation_helpers_agree() -> None:
    a = 0.37
    np.testing.assert_allclose(rpy_to_matrix([0.0, a, 0.0]), rot_y(a), atol=1e-15)
    np.testing.assert_allclose(rpy_to_matrix([0.0, 0.0, a]), rot_z(a), atol=1e-15)
