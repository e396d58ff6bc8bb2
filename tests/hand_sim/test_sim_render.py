"""Renderer: silhouettes agree with the 3D solid (keypoints and voxels project inside), noise is seeded."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hand_msgs_py.camera import Camera, Intrinsics, Rig
from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.skeleton import KEYPOINT_NAMES, N_JOINTS
from hand_msgs_py.transforms import pose6_to_matrix
from hand_sim.errors import RenderError
from hand_sim.motions import calibration_motion, motion_a
from hand_sim.primitives import hand_primitives, voxelize_primitives
from hand_sim.render import SKIN_RGB, SilhouetteNoise, SilhouetteRenderer
from hand_sim.rig import default_rig, default_wrist_pose

PROFILE = builtin_profile("user1")


def _poses() -> list[tuple[np.ndarray, np.ndarray]]:
    a = motion_a(10.0, 4.0)
    c = calibration_motion(10.0)
    return [(np.zeros(N_JOINTS), pose6_to_matrix(default_wrist_pose())),
            (a.q[15], pose6_to_matrix(a.wrist[15])), (a.q[27], pose6_to_matrix(a.wrist[27])),
            (c.q[15], pose6_to_matrix(c.wrist[15])), (c.q[55], pose6_to_matrix(c.wrist[55]))]


def _inner_points(prims) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Joint keypoints (on the bone axes) and points 2 mm inside each fingertip."""
    kp = prims.keypoints
    tips = [KEYPOINT_NAMES.index(n) for n in KEYPOINT_NAMES if n.endswith("_tip")]
    before = [i - 1 for i in tips]
    d = kp[tips] - kp[before]
    inner_tips = kp[tips] - 0.002 * d / np.linalg.norm(d, axis=1, keepdims=True)
    joints = [i for i, n in enumerate(KEYPOINT_NAMES) if not n.endswith("_tip") and n != "wrist"]
    return np.concatenate([kp[joints], inner_tips])


@pytest.mark.parametrize("n_cams", [8, 4])
def test_keypoints_project_inside_their_silhouettes(n_cams: int) -> None:
    rig = default_rig(n_cams)
    r = SilhouetteRenderer(rig)
    for q, w in _poses():
        prims = hand_primitives(PROFILE, q, w)
        masks = r.render(prims)
        pts = _inner_points(prims)
        for cam, m in zip(rig.cameras, masks):
            assert m.shape == (480, 640) and m.dtype == np.uint8
            assert set(np.unique(m)) <= {0, 255}
            uv, z = cam.project(pts)
            assert np.all(z > 0)
            px = np.rint(uv).astype(int)
            assert np.all((px[:, 0] >= 0) & (px[:, 0] < 640) & (px[:, 1] >= 0) & (px[:, 1] < 480))
            assert np.all(m[px[:, 1], px[:, 0]] == 255), f"{cam.name}: a keypoint projects outside the silhouette"


def test_silhouette_matches_projected_true_volume() -> None:
    """Every voxel of the true solid projects into the silhouette, and the silhouette has no extra area."""
    rig = default_rig(8)
    r = SilhouetteRenderer(rig)
    for q, w in _poses()[:3]:
        prims = hand_primitives(PROFILE, q, w)
        masks = r.render(prims)
        vox = voxelize_primitives(prims, 0.0015).astype(float)
        for cam, m in zip(rig.cameras, masks):
            uv, _ = cam.project(vox)
            px = np.rint(uv).astype(int)
            hit = m[px[:, 1], px[:, 0]] == 255
            assert hit.mean() > 0.998, f"{cam.name}: only {hit.mean():.4f} of the voxels land in the silhouette"
            cover = np.zeros_like(m)
            cover[px[:, 1], px[:, 0]] = 255
            cover = cv2.dilate(cover, np.ones((5, 5), np.uint8))
            extra = np.count_nonzero((m > 0) & (cover == 0)) / np.count_nonzero(m)
            assert extra < 0.01, f"{cam.name}: {extra:.3%} of the silhouette is not covered by the solid"


def test_distorted_camera_projects_through_camera_model() -> None:
    base = default_rig(1)[0]
    k = base.intrinsics.K
    intr = Intrinsics(640, 480, k, np.array([-0.2, 0.05, 0.001, -0.001, 0.0]))
    cam = Camera("cam0", intr, base.T_world_cam)
    r = SilhouetteRenderer(Rig((cam,)))
    prims = hand_primitives(PROFILE, np.zeros(N_JOINTS), default_wrist_pose())
    m = r.render(prims)[0]
    undist = SilhouetteRenderer(Rig((base,))).render(prims)[0]
    assert np.count_nonzero(m != undist) > 100                       # the distortion moves the outline
    uv, _ = cam.project(_inner_points(prims))
    px = np.rint(uv).astype(int)
    assert np.all(m[px[:, 1], px[:, 0]] == 255)


def test_noise_is_seeded_and_local() -> None:
    rig = default_rig(8)
    r = SilhouetteRenderer(rig)
    prims = hand_primitives(PROFILE, np.zeros(N_JOINTS), default_wrist_pose())
    clean = r.render(prims)
    noise = SilhouetteNoise.preset("strong")
    a = r.render(prims, noise, np.random.default_rng(7))
    b = r.render(prims, noise, np.random.default_rng(7))
    c = r.render(prims, noise, np.random.default_rng(8))
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert any(not np.array_equal(x, y) for x, y in zip(a, c))
    for x, y in zip(clean, a):
        changed = np.count_nonzero(x != y)
        assert 0 < changed < 0.25 * np.count_nonzero(x)
    with pytest.raises(RenderError, match="rng"):
        r.render(prims, noise)
    with pytest.raises(RenderError, match="jitter_px"):
        SilhouetteNoise(jitter_px=-1.0)
    with pytest.raises(RenderError, match="preset"):
        SilhouetteNoise.preset("loud")


def test_gray_and_color_frames() -> None:
    rig = default_rig(4)
    r = SilhouetteRenderer(rig, background_seed=3)
    prims = hand_primitives(PROFILE, np.zeros(N_JOINTS), default_wrist_pose())
    masks = r.render(prims)
    col = r.render_images(prims, "color", np.random.default_rng(0), masks)
    gray = r.render_images(prims, "gray", np.random.default_rng(0), masks)
    again = r.render_images(prims, "color", np.random.default_rng(0), masks)
    assert all(np.array_equal(x, y) for x, y in zip(col, again))
    for m, c, g in zip(masks, col, gray):
        assert c.shape == (480, 640, 3) and c.dtype == np.uint8 and g.shape == (480, 640)
        inner = cv2.erode(m, np.ones((9, 9), np.uint8)) > 0
        mean = c[inner].mean(axis=0)
        assert np.all(np.abs(mean - np.asarray(SKIN_RGB)) < 25)           # hand is skin coloured
    bg = r.backgrounds()
    assert not np.array_equal(bg[0], bg[1])
    with pytest.raises(RenderError, match="mode"):
        r.render_images(prims, "depth", np.random.default_rng(0))


def test_bad_pose_is_rejected() -> None:
    with pytest.raises(RenderError, match="joint vector"):
        hand_primitives(PROFILE, np.zeros(5))
    with pytest.raises(RenderError, match="wrist"):
        hand_primitives(PROFILE, np.zeros(N_JOINTS), np.zeros(3))
