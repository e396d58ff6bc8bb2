"""Silhouette-consistency observation: the hull's silhouettes match the rendered input silhouettes, the term is ~0 at
the true pose and grows when a finger moves away, and ``observation: silhouette`` runs in the tracker."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest

from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.voxels import VoxelCloud
from hand_ukf.config import TrackerConfig
from hand_ukf.errors import ConfigError
from hand_ukf.silhouette_obs import SilhouetteTerm, surface_voxels
from hand_ukf.tracker import Tracker

hand_sim = pytest.importorskip("hand_sim")
hand_carver = pytest.importorskip("hand_carver")
from hand_carver.octree import CarveConfig, carve  # noqa: E402
from hand_sim.motions import motion_by_name  # noqa: E402
from hand_sim.primitives import hand_primitives, voxelize  # noqa: E402
from hand_sim.render import SilhouetteRenderer  # noqa: E402
from hand_sim.rig import default_rig  # noqa: E402

PROFILE = builtin_profile("user1")
RIG = default_rig(8)
FRAME = 20


@pytest.fixture(scope="module")
def scene():
    """Motion A frame 20: the rendered silhouettes, the carved hull and the true pose."""
    m = motion_by_name("a", fps=30.0)
    masks = SilhouetteRenderer(RIG).render(hand_primitives(PROFILE, m.q[FRAME], m.wrist[FRAME]))
    res = carve(masks, RIG.cameras, CarveConfig())
    return m, masks, np.asarray(res.centres, dtype=float), float(CarveConfig().leaf_size)


def _tracker_at_truth(m, centres, size, **over):
    tr = Tracker(PROFILE, TrackerConfig(observation="silhouette", silhouette_samples=128, **over), RIG)
    x = tr.layout.from_pose(m.q[FRAME], m.wrist[FRAME])
    tr.obs.prepare(VoxelCloud.from_sizes(centres, size), x)
    return tr, x


def test_ukf_silhouette_surface_voxels_of_a_cube() -> None:
    g = np.stack(np.meshgrid(*[np.arange(6)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    pts = (g + 0.5) * 0.002
    surf = surface_voxels(pts, 0.002)
    assert len(surf) == 6 ** 3 - 4 ** 3                       # every voxel but the 4x4x4 core
    jittered = pts + 0.0004                                   # still one lattice: same surface
    assert len(surface_voxels(jittered, 0.002)) == len(surf)
    off = pts.copy()
    off[0] += 0.0007                                          # off the lattice: the cloud unchanged
    assert len(surface_voxels(off, 0.002)) == len(pts)


@pytest.mark.parametrize("source,width,min_iou", [("voxels", 320, 0.93), ("grid", 240, 0.83)])
def test_ukf_silhouette_hull_silhouettes_match_rendered(scene, source: str, width: int, min_iou: float) -> None:
    """The hull re-projected from its 2 mm voxels, or from the 4 mm distance-field cells (the default: fewer points,
    up to half a cell fatter: a lower IoU, but still nearly all of the input covered), matches the rendered input
    silhouettes."""
    m, masks, centres, size = scene
    tr, _ = _tracker_at_truth(m, centres, size, silhouette_source=source, silhouette_width=width)
    sil = tr.obs.term("silhouette")
    assert isinstance(sil, SilhouetteTerm)
    assert len(sil.sil) == len(RIG)
    for got, mask in zip(sil.sil, masks):
        ref = cv2.resize(mask, (got.shape[1], got.shape[0]), interpolation=cv2.INTER_AREA) > 127
        g = got > 0
        iou = (ref & g).sum() / (ref | g).sum()
        assert iou > min_iou, iou
        assert (ref & g).sum() / ref.sum() > 0.97          # nothing of the hand lost


def test_ukf_silhouette_term_small_at_truth_and_grows_with_a_moved_finger(scene) -> None:
    m, _, centres, size = scene
    tr, x = _tracker_at_truth(m, centres, size)
    obs = tr.obs
    sil = obs.term("silhouette")
    start = obs.blocks["silhouette"].start
    assert obs.blocks["silhouette"].stop == obs.m == start + sil.m
    n_in = sil.C * sil.n_samples
    y0 = obs.hx(x[None])[0, start:]
    assert obs.hx(x[None]).shape == (1, obs.m)
    assert np.mean(y0[:n_in]) < 0.2                           # px: the model samples fall inside the silhouettes
    assert np.mean(y0[n_in:]) < 0.6                           # and the capsules cover the silhouette pixels
    moved = x.copy()
    moved[tr.layout.names.index("index_mcp_flex")] += 0.9     # index finger flexed 50 degrees away from the truth
    y1 = obs.hx(moved[None])[0, start:]
    assert np.sum(y1 ** 2) > 10 * np.sum(y0 ** 2) + 20.0
    assert np.mean(y1[:n_in]) > 3 * np.mean(y0[:n_in]) + 0.1
    flipped = x.copy()                                        # a palm flip (roll by pi) fits the hull, not its views
    flipped[tr.layout.names.index("wrist_roll")] += np.pi
    y2 = obs.hx(tr.layout.constrain(flipped[None]))[0, start:]
    assert np.sum(y2 ** 2) > 10 * np.sum(y0 ** 2) + 20.0


def test_ukf_silhouette_distance_windows_are_exact_inside(scene) -> None:
    """Each camera's distance transform is computed on the silhouette's box plus a margin: inside it the values
    are the whole image's, and near the truth the term's values are those of whole-image transforms (beyond the
    window, rare, a slight overestimate)."""
    m, _, centres, size = scene
    tr, x = _tracker_at_truth(m, centres, size)
    sil = tr.obs.term("silhouette")
    assert isinstance(sil, SilhouetteTerm)
    smaller = 0
    for i, s in enumerate(sil.sil):
        u0, v0, w, h = sil._roi[i]
        smaller += int(w * h < s.size)
        whole = cv2.distanceTransform(s ^ 1, cv2.DIST_L2, cv2.DIST_MASK_5)
        np.testing.assert_array_equal(sil._dt_buffer[i, :h, :w], whole[v0:v0 + h, u0:u0 + w])
    assert smaller == len(sil.sil)
    wide = Tracker(PROFILE, TrackerConfig(observation="silhouette", silhouette_samples=128), RIG)
    wide_sil = wide.obs.term("silhouette")
    assert isinstance(wide_sil, SilhouetteTerm)
    wide_sil.dt_margin = 10 ** 6                              # the whole image
    wide.obs.prepare(VoxelCloud.from_sizes(centres, size), x)
    near = x + np.random.default_rng(0).normal(0.0, 0.02, (16, len(x))) * (np.arange(len(x)) < tr.layout.k)
    got, ref = tr.obs.hx(near), wide.obs.hx(near)
    same = np.isclose(got, ref, rtol=0.0, atol=1e-9)
    assert same.mean() > 0.999                                # all but samples projected beyond the margin
    assert np.all(got[~same] > ref[~same])                    # there: the window's distance plus the L1 beyond
    assert np.all(got[~same] < 1.05 * ref[~same])


def test_ukf_silhouette_needs_a_rig_and_validates() -> None:
    with pytest.raises(ConfigError, match="observation"):
        Tracker(PROFILE, TrackerConfig(observation="silhouette"))
    with pytest.raises(ConfigError, match="sigma_silhouette"):
        TrackerConfig(observation="silhouette", sigma_silhouette=0.0)
    with pytest.raises(ConfigError, match="silhouette_width"):
        TrackerConfig(silhouette_width=8)


def test_ukf_silhouette_option_runs_in_the_tracker() -> None:
    m = motion_by_name("a", fps=30.0)
    n = 24
    tr = Tracker(PROFILE, TrackerConfig(observation="silhouette"), RIG)
    base = Tracker(PROFILE, TrackerConfig(observation="ours"))
    per_cam = tr.cfg.silhouette_samples + tr.cfg.silhouette_coverage    # model -> silhouette + coverage per camera
    n_model = tr.obs.term("model_to_voxels").m
    assert [t.name for t in tr.obs.terms] == ["model_to_voxels", "silhouette"]    # (they replace the voxel term)
    assert tr.obs.m == n_model + len(RIG) * per_cam
    assert [t.name for t in base.obs.terms] == ["model_to_voxels", "voxels_to_model"]
    assert base.obs.m == n_model + base.cfg.voxel_samples and base.obs.term("model_to_voxels").m == n_model
    errs = []
    for i in range(n):
        cloud = VoxelCloud.from_sizes(voxelize(PROFILE, m.q[i], m.wrist[i], 0.002), 0.002)
        est = tr.step(int(round(m.t[i] * 1e9)), cloud)
        assert est is not None
        assert all(np.all(np.isfinite(a)) for a in (est.q, est.wrist, est.keypoints))
        errs.append(np.abs(est.q[tr.layout.j_idx] - m.q[i, tr.layout.j_idx]))
    assert tr.counters.resets == 0 and tr.counters.updates == n         # the first frame initializes and updates
    assert np.rad2deg(np.mean(errs[-8:])) < 8.0
    assert np.linalg.norm(est.wrist[:3] - m.wrist[n - 1, :3]) < 0.01


@pytest.mark.node
def test_ukf_silhouette_node_rig_file_and_topics(rclpy_context, tmp_path) -> None:
    """The node gets the rig from parameter rig_file, or assembles it from the camera_info / latched pose topics
    (and only then builds the tracker); a bad rig file is refused naming the parameter."""
    from geometry_msgs.msg import TransformStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rosutil import spin_until, wait_matched
    from sensor_msgs.msg import CameraInfo, JointState, PointCloud2

    from hand_msgs_py import contract, qos
    from hand_msgs_py.camera import save_rig
    from hand_msgs_py.convert import intrinsics_to_camera_info, matrix_to_transform_stamped, voxels_to_pointcloud2
    from hand_ukf.node import TrackerNode

    sil = [Parameter("observation", value="silhouette"), Parameter("profile", value="user1")]
    with pytest.raises(ConfigError, match="rig_file"):
        TrackerNode(context=rclpy_context, parameter_overrides=sil + [Parameter("rig_file", value="/no/rig.yaml")])
    save_rig(RIG, tmp_path / "rig.yaml")
    node = TrackerNode(context=rclpy_context, parameter_overrides=sil + [Parameter("rig_file",
                                                                                   value=str(tmp_path / "rig.yaml"))])
    try:
        assert node.tracker is not None and "silhouette" in node.tracker.obs.blocks and len(node.rig) == len(RIG)
    finally:
        node.destroy_node()

    node = TrackerNode(context=rclpy_context, parameter_overrides=sil + [Parameter("num_cameras", value=len(RIG))])
    player = __import__("rclpy").create_node("ukf_sil_player", context=rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    ex.add_node(player)
    got: list = []
    sub = player.create_subscription(JointState, contract.JOINT_STATES_TOPIC, got.append, 10)
    info = [player.create_publisher(CameraInfo, contract.camera_info_topic(i), qos.reliable_qos())
            for i in range(len(RIG))]
    pose = [player.create_publisher(TransformStamped, contract.camera_pose_topic(i), qos.latched_qos())
            for i in range(len(RIG))]
    vox = player.create_publisher(PointCloud2, contract.VOXELS_TOPIC, qos.reliable_qos())
    try:
        assert node.tracker is None                              # waits for the rig
        node.profile_timeout = 0.2
        node.wait_for_profile(ex)                                # profile known, rig missing: waits, does not fail
        assert node.tracker is None and "cam0 camera_info" in node._last_status
        node._on_voxels(voxels_to_pointcloud2(np.zeros((300, 3)), 0.002, contract.WORLD_FRAME, 1))
        end = time.monotonic() + 10.0                               # the node's worker thread takes it
        while node.inputs_before_tracker == 0 and time.monotonic() < end:
            time.sleep(0.01)
        assert node.inputs_before_tracker == 1
        for i, cam in enumerate(RIG.cameras):
            pose[i].publish(matrix_to_transform_stamped(cam.T_world_cam, contract.WORLD_FRAME, cam.frame_id))
        for p in info + [vox]:
            wait_matched(ex, p)
        wait_matched(ex, sub)
        for i, cam in enumerate(RIG.cameras):
            info[i].publish(intrinsics_to_camera_info(cam.intrinsics, cam.frame_id))
        assert spin_until(ex, lambda: node.tracker is not None, timeout=10.0)
        assert "silhouette" in node.tracker.obs.blocks
        np.testing.assert_allclose(node.rig[3].T_world_cam, RIG[3].T_world_cam, atol=1e-9)
        m = motion_by_name("a", fps=30.0)
        cloud = voxelize(PROFILE, m.q[0], m.wrist[0], 0.002)
        vox.publish(voxels_to_pointcloud2(cloud, 0.002, contract.WORLD_FRAME, 1_000_000_000))
        assert spin_until(ex, lambda: len(got) >= 1, timeout=20.0)
        assert np.all(np.isfinite(got[0].position))
    finally:
        ex.shutdown()
        node.destroy_node()
        player.destroy_node()
