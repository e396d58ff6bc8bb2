"""Octree carving against analytic shapes, the dense reference and the tolerance rule."""

from __future__ import annotations

import numpy as np
import pytest

from hand_carver.errors import CarveInputError, ConfigError
from hand_carver.octree import CarveConfig, Carver, carve, surface_mask
from hand_lab.oracles.dense import dense_carve, voxel_iou
from hand_lab.oracles.synthetic import Box, Capsule, Sphere, in_visual_hull, render_silhouettes, ring_rig

LEAF = 0.004
CFG = CarveConfig(workspace_size=0.256, leaf_size=LEAF)


@pytest.fixture(scope="module")
def rig():
    return ring_rig(8, width=160, height=120, hfov_deg=50.0, radius=0.55)


def _pixel_dilation(cams) -> float:
    """Half a pixel diagonal back-projected at the farthest depth of the workspace (the silhouette quantization)."""
    f = min(c.intrinsics.K[0, 0] for c in cams)
    far = max(np.linalg.norm(c.center) for c in cams) + 0.128 * np.sqrt(3)
    return 0.75 * far / f


STEP = 0.003


def _hull_volume(shapes, cams, dilation: float, region: tuple[np.ndarray, np.ndarray]) -> float:
    """Sampled visual-hull volume on a STEP grid over ``region``; the region must contain the hull."""
    axes = [np.arange(lo + STEP / 2, hi, STEP) for lo, hi in zip(*region)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    inside = in_visual_hull(grid.reshape(-1, 3), shapes, cams, dilation).reshape(grid.shape[:3])
    border = np.concatenate([inside[[0, -1]].ravel(), inside[:, [0, -1]].ravel(), inside[:, :, [0, -1]].ravel()])
    assert not border.any(), "sampling region does not contain the visual hull"
    return float(inside.sum()) * STEP ** 3


SHAPES = {
    "sphere": [Sphere((0.01, -0.02, 0.015), 0.045)],
    "box": [Box((-0.05, -0.03, -0.02), (0.04, 0.035, 0.03))],
    "capsules": [Capsule((-0.06, 0.0, 0.0), (0.06, 0.01, 0.0), 0.015),
                 Capsule((0.0, -0.05, -0.02), (0.01, 0.05, 0.03), 0.01),
                 Capsule((-0.03, 0.03, 0.04), (0.05, -0.04, -0.04), 0.008)],
}


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_analytic_shape_volume_and_hull(rig, name):
    shapes = SHAPES[name]
    sils = render_silhouettes(shapes, rig)
    res = carve(sils, rig, CFG)
    assert res.centres.dtype == np.float32 and res.leaf_size == LEAF
    delta = _pixel_dilation(rig)
    # Nothing outside the true visual hull (up to the silhouettes' pixel quantization) survives.
    outside = ~in_visual_hull(res.centres.astype(float), shapes, rig, delta)
    assert not outside.any(), f"{outside.sum()} voxel centres lie outside the visual hull"
    # Volume within the discretization bound: hull(shape shrunk) - leaf ball <= V <= hull(shape grown) + leaf ball.
    vol = len(res.centres) * LEAF ** 3
    r_leaf = LEAF * np.sqrt(3) / 2
    r_step = STEP * np.sqrt(3) / 2      # the sampled hull volume's own discretization
    region = (res.centres.min(axis=0) - 0.03, res.centres.max(axis=0) + 0.03)
    lo = _hull_volume(shapes, rig, -(delta + r_leaf + r_step), region)
    hi = _hull_volume(shapes, rig, delta + r_leaf + r_step, region)
    true_vol = sum(s.volume() for s in shapes) if name != "capsules" else None
    assert lo <= vol <= hi, (lo, vol, hi)
    if true_vol is not None:
        assert vol >= 0.9 * true_vol   # the visual hull contains the shape


@pytest.mark.parametrize("rule", ["carve", "ignore"])
def test_octree_matches_dense_reference(rig, rule):
    shapes = SHAPES["capsules"] + [Sphere((0.0, 0.0, 0.06), 0.02)]
    sils = render_silhouettes(shapes, rig)
    cfg = CarveConfig(workspace_size=0.256, leaf_size=LEAF, out_of_view=rule, min_views=2)
    octree = Carver(cfg).carve(sils, rig)
    dense = dense_carve(sils, rig, cfg)
    assert len(dense.indices) > 1000
    # Only exact pixel-boundary ties (leaf centres projecting onto u = cx = 79.5) may round differently.
    assert voxel_iou(octree.indices, dense.indices) >= 0.995
    assert octree.stats["octants_tested"] < 0.2 * np.prod(cfg.grid_shape)


def test_non_power_of_two_box_and_offset_centre(rig):
    shapes = [Sphere((0.02, 0.0, 0.0), 0.04)]
    sils = render_silhouettes(shapes, rig)
    cfg = CarveConfig(workspace_centre=(0.02, 0.0, 0.0), workspace_size=(0.1, 0.12, 0.1), leaf_size=LEAF)
    res = carve(sils, rig, cfg)
    dense = dense_carve(sils, rig, cfg)
    assert voxel_iou(res.indices, dense.indices) >= 0.995
    assert np.all(res.indices < np.asarray(cfg.grid_shape))
    lo = np.asarray(cfg.workspace_centre) - np.asarray(cfg.workspace_size) / 2
    assert np.all(res.centres >= lo) and np.all(res.centres <= lo + np.asarray(cfg.workspace_size))


def test_tolerance_survives_one_corrupted_mask(rig):
    shapes = SHAPES["capsules"]
    sils = render_silhouettes(shapes, rig)
    clean = carve(sils, rig, CFG)
    bad = [s.copy() for s in sils]
    bad[3][:, : bad[3].shape[1] // 2] = False           # half of one mask lost (a finger erased in that view)
    strict = carve(bad, rig, CFG)
    tolerant = carve(bad, rig, CarveConfig(workspace_size=0.256, leaf_size=LEAF, max_misses=1))
    assert len(strict.centres) < 0.8 * len(clean.centres)
    kept = voxel_iou(tolerant.indices, clean.indices)
    clean_set = {tuple(v) for v in clean.indices}
    tol_set = {tuple(v) for v in tolerant.indices}
    assert clean_set <= tol_set                         # nothing of the true hull is lost
    assert kept > 0.5


def test_out_of_view_rule(rig):
    # A camera that sees only part of the workspace: with "carve" the unseen part goes, with "ignore" it stays.
    shapes = [Sphere((0.0, 0.0, 0.0), 0.05)]
    cams = list(rig)
    sils = render_silhouettes(shapes, cams)
    narrow = ring_rig(8, width=40, height=30, hfov_deg=6.0, radius=0.55)
    cams[0] = narrow[0]
    sils[0] = render_silhouettes(shapes, [cams[0]])[0]
    carve_rule = carve(sils, cams, CFG)
    ignore_rule = carve(sils, cams, CarveConfig(workspace_size=0.256, leaf_size=LEAF, out_of_view="ignore"))
    assert len(ignore_rule.centres) > len(carve_rule.centres)
    ignore_cfg = CarveConfig(workspace_size=0.256, leaf_size=LEAF, out_of_view="ignore")
    assert voxel_iou(ignore_rule.indices, dense_carve(sils, cams, ignore_cfg).indices) >= 0.995
    assert voxel_iou(carve_rule.indices, dense_carve(sils, cams, CFG).indices) >= 0.995


def test_distorted_camera_matches_dense(rig):
    from hand_msgs_py.camera import Camera, Intrinsics
    cams = []
    for c in rig:
        intr = Intrinsics(c.intrinsics.width, c.intrinsics.height, c.intrinsics.K, [-0.05, 0.01, 0.0, 0.0, 0.0])
        cams.append(Camera(c.name, intr, c.T_world_cam))
    sils = [np.zeros((120, 160), dtype=bool) for _ in cams]
    for s in sils:
        s[40:80, 60:100] = True
    cfg = CFG
    res = carve(sils, cams, cfg)
    dense = dense_carve(sils, cams, cfg)
    assert len(dense.indices) > 100
    assert voxel_iou(res.indices, dense.indices) >= 0.99


def test_surface_mask_of_a_cube():
    g = np.arange(5)
    idx = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    surf = surface_mask(idx)
    assert surf.sum() == 125 - 27


def test_input_validation(rig):
    sils = render_silhouettes([Sphere((0, 0, 0), 0.03)], rig)
    with pytest.raises(CarveInputError, match="silhouettes for"):
        carve(sils[:3], rig, CFG)
    with pytest.raises(CarveInputError, match="camera is"):
        carve([s[:, :10] for s in sils], rig, CFG)
    with pytest.raises(ConfigError, match="out_of_view"):
        CarveConfig(out_of_view="maybe")
    with pytest.raises(ConfigError, match="leaf_size"):
        CarveConfig(leaf_size=-1.0)
    with pytest.raises(ConfigError, match="max_misses"):
        CarveConfig(max_misses=-1)


@pytest.mark.parametrize("size,leaf", [(0.004, 0.004), (0.008, 0.004), (0.1, 0.004), (0.05, 0.0045)])
def test_tiny_and_odd_grids_match_dense(size, leaf):
    cams = ring_rig(4, 80, 60)
    sils = render_silhouettes([Sphere((0.0, 0.0, 0.0), 0.03)], cams)
    cfg = CarveConfig(workspace_size=size, leaf_size=leaf)
    res = carve(sils, cams, cfg)
    assert len(res.indices) > 0
    assert voxel_iou(res.indices, dense_carve(sils, cams, cfg).indices) == 1.0
