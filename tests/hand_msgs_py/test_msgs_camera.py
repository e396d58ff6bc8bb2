"""Camera model, rig YAML and rigid-transform helpers: known 3D points to hand-computed pixels, file round trips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from hand_msgs_py.camera import Camera, Intrinsics, Rig, load_rig, load_rig_dict, rig_from_dict, rig_to_dict, save_rig
from hand_msgs_py.contract import camera_name
from hand_msgs_py.errors import IntrinsicsError, ProfileExistsError, RigError
from hand_msgs_py.transforms import (
    invert_transform,
    make_transform,
    matrix_to_pose6,
    matrix_to_quat,
    matrix_to_rpy,
    pose6_to_matrix,
    quat_to_matrix,
    rotation_angle_between,
    rpy_to_matrix,
    transform_points,
    wrap_angle,
)

F, CX, CY = 500.0, 319.5, 239.5
K = np.array([[F, 0.0, CX], [0.0, F, CY], [0.0, 0.0, 1.0]])


def _rig() -> Rig:
    """Four cameras 1 m from the origin on +x, +y, -x, -y looking at it (up = +z), and one 1 m above it."""
    intr = Intrinsics(640, 480, K)
    eyes = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0)]
    return Rig(tuple(Camera.look_at(camera_name(i), intr, e, (0.0, 0.0, 0.0)) for i, e in enumerate(eyes)))


# Hand-computed: for the ring cameras image right is the tangent (-sin a, cos a, 0) and image down is -z; the top
# camera (degenerate up) takes x_cam = -y_world and y_cam = -x_world.  P = (0.1, 0, 0.05).
EXPECTED = {
    "origin": ((0.0, 0.0, 0.0), [(CX, CY)] * 5, [1.0] * 5),
    "P": ((0.1, 0.0, 0.05),
          [(CX, CY - F * 0.05 / 0.9), (CX - F * 0.1, CY - F * 0.05), (CX, CY - F * 0.05 / 1.1),
           (CX + F * 0.1, CY - F * 0.05), (CX, CY - F * 0.1 / 0.95)],
          [0.9, 1.0, 1.1, 1.0, 0.95]),
}


@pytest.mark.parametrize("key", sorted(EXPECTED))
def test_known_points_project_to_known_pixels_in_every_camera(key: str) -> None:
    point, pixels, depths = EXPECTED[key]
    rig = _rig()
    for cam, px, depth in zip(rig.cameras, pixels, depths):
        uv, z = cam.project(np.array([point]))
        np.testing.assert_allclose(uv[0], px, atol=1e-9, err_msg=cam.name)
        np.testing.assert_allclose(z[0], depth, atol=1e-12, err_msg=cam.name)
        assert cam.frame_id == f"{cam.name}_optical"


def test_batch_projection_and_behind_camera() -> None:
    cam = _rig()[0]
    pts = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.2, 0.0]])
    uv, z = cam.project(pts)
    np.testing.assert_allclose(z, [1.0, 0.5, -1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(uv[3], [CX + F * 0.2, CY], atol=1e-9)
    np.testing.assert_allclose(cam.center, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(cam.T_cam_world @ cam.T_world_cam, np.eye(4), atol=1e-12)


def test_plumb_bob_distortion_by_hand() -> None:
    cam = Camera("cam0", Intrinsics(640, 480, K, [0.1, 0.0, 0.0, 0.0, 0.0]), np.eye(4))
    uv, _ = cam.project(np.array([[0.2, 0.0, 1.0], [0.0, -0.1, 1.0]]))
    # r^2 = 0.04: radial = 1 + 0.1 * 0.04 = 1.004;  r^2 = 0.01: radial = 1.001
    np.testing.assert_allclose(uv, [[CX + F * 0.2 * 1.004, CY], [CX, CY - F * 0.1 * 1.001]], atol=1e-9)
    tang = Camera("cam1", Intrinsics(640, 480, K, [0.0, 0.0, 0.01, 0.0, 0.0]), np.eye(4))
    uv2, _ = tang.project(np.array([[0.2, 0.1, 1.0]]))
    # xd = x + 2 p1 x y = 0.2 + 0.0004; yd = y + p1 (r^2 + 2 y^2) = 0.1 + 0.01 * 0.07
    np.testing.assert_allclose(uv2[0], [CX + F * 0.2004, CY + F * 0.1007], atol=1e-9)


def test_intrinsics_validation() -> None:
    with pytest.raises(IntrinsicsError, match="3x3"):
        Intrinsics(640, 480, np.eye(2))
    with pytest.raises(IntrinsicsError, match="non-finite"):
        Intrinsics(640, 480, np.full((3, 3), np.inf))
    with pytest.raises(IntrinsicsError, match="image size must be positive"):
        Intrinsics(0, 480, K)
    with pytest.raises(IntrinsicsError, match="got 3"):
        Intrinsics(640, 480, K, [0.1, 0.2, 0.3])
    fov = Intrinsics.from_fov(640, 480, np.pi / 2)
    np.testing.assert_allclose(fov.K[0, 0], 320.0)


def test_rig_yaml_round_trip(tmp_path: Path) -> None:
    rig = Rig(tuple(Camera(c.name, Intrinsics(640, 480, K, [0.01, -0.02, 0.001, 0.0, 0.003]), c.T_world_cam)
                    for c in _rig().cameras))
    path = tmp_path / "rig.yaml"
    save_rig(rig, path, extras=[{"device": "/dev/video0"}])
    back = load_rig(path)
    assert [c.name for c in back.cameras] == [c.name for c in rig.cameras] and back.frame_id == "world"
    for a, b in zip(rig.cameras, back.cameras):
        np.testing.assert_allclose(b.T_world_cam, a.T_world_cam, atol=1e-12)
        np.testing.assert_array_equal(b.intrinsics.K, a.intrinsics.K)
        np.testing.assert_array_equal(b.intrinsics.D, a.intrinsics.D)
    assert load_rig_dict(path)["cameras"][0]["device"] == "/dev/video0"
    with pytest.raises(ProfileExistsError, match="already exists"):
        save_rig(rig, path)
    save_rig(back, path, overwrite=True)
    assert rig_to_dict(load_rig(path)) == rig_to_dict(back)
    assert not [p for p in tmp_path.iterdir() if p.name != "rig.yaml"]


def test_rig_yaml_errors(tmp_path: Path) -> None:
    good = rig_to_dict(_rig())
    with pytest.raises(RigError, match="rig_version must be 1, got 2"):
        rig_from_dict({**good, "rig_version": 2})
    with pytest.raises(RigError, match="non-empty list"):
        rig_from_dict({**good, "cameras": []})
    no_k = {**good, "cameras": [{k: v for k, v in good["cameras"][0].items() if k != "K"}]}
    with pytest.raises(RigError, match=r"cameras\[0\]: missing key 'K'"):
        rig_from_dict(no_k)
    fisheye = {**good, "cameras": [{**good["cameras"][0], "distortion_model": "equidistant"}]}
    with pytest.raises(RigError, match="plumb_bob"):
        rig_from_dict(fisheye)
    dup = {**good, "cameras": [good["cameras"][0], good["cameras"][0]]}
    with pytest.raises(RigError, match="unique"):
        rig_from_dict(dup)
    bad_k = {**good, "cameras": [{**good["cameras"][0], "K": [1.0, 2.0]}]}
    with pytest.raises(RigError, match=r"cameras\[0\]"):
        rig_from_dict(bad_k)
    with pytest.raises(RigError, match="does not exist"):
        load_rig(tmp_path / "missing.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("cameras: [\n")
    with pytest.raises(RigError, match="not valid YAML"):
        load_rig(broken)
    shear = np.eye(4)
    shear[0, 1] = 0.5
    with pytest.raises(RigError, match="proper rotation"):
        Camera("cam0", Intrinsics(640, 480, K), shear)
    assert yaml.safe_load(yaml.safe_dump(good)) == good


def test_transform_round_trips() -> None:
    rng = np.random.default_rng(3)
    rpy = np.stack([rng.uniform(-np.pi, np.pi, 50), rng.uniform(-1.5, 1.5, 50), rng.uniform(-np.pi, np.pi, 50)], -1)
    r = rpy_to_matrix(rpy)
    np.testing.assert_allclose(matrix_to_rpy(r), rpy, atol=1e-9)
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    for m in r[:10]:
        np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(m)), m, atol=1e-12)
        assert matrix_to_quat(m)[3] >= 0
    t = make_transform(r, rng.normal(size=(50, 3)))
    np.testing.assert_allclose(invert_transform(t) @ t, np.broadcast_to(np.eye(4), t.shape), atol=1e-12)
    np.testing.assert_allclose(pose6_to_matrix(matrix_to_pose6(t)), t, atol=1e-9)
    pts = rng.normal(size=(7, 3))
    np.testing.assert_allclose(transform_points(invert_transform(t[0]), transform_points(t[0], pts)), pts, atol=1e-12)
    np.testing.assert_allclose(rotation_angle_between(r, r), 0.0, atol=1e-6)
    np.testing.assert_allclose(rotation_angle_between(np.eye(3), rpy_to_matrix([0.0, 0.0, 0.3])), 0.3, atol=1e-12)
    np.testing.assert_allclose(wrap_angle([np.pi + 0.1, -np.pi - 0.1, 0.5]), [-np.pi + 0.1, np.pi - 0.1, 0.5])
    # REP 103: yaw +90 deg takes +x to +y
    np.testing.assert_allclose(rpy_to_matrix([0.0, 0.0, np.pi / 2]) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)
