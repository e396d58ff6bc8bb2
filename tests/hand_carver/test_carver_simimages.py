"""Background subtraction and colour extraction on hand_sim's rendered camera images, end to end to voxels."""

from __future__ import annotations

import numpy as np
import pytest

hand_sim = pytest.importorskip("hand_sim.render")

from hand_carver.octree import CarveConfig, carve  # noqa: E402
from hand_carver.silhouette import SilhouetteConfig, SilhouetteExtractor  # noqa: E402
from hand_lab.oracles.dense import voxel_iou  # noqa: E402


@pytest.fixture(scope="module")
def frames():
    from hand_msgs_py.profile import builtin_profile
    from hand_msgs_py.transforms import pose6_to_matrix
    from hand_sim.motions import motion_a
    from hand_sim.primitives import hand_primitives
    from hand_sim.render import SilhouetteRenderer
    from hand_sim.rig import default_rig

    rig = default_rig(4, 200, 150)
    renderer = SilhouetteRenderer(rig, background_seed=3)
    motion = motion_a(fps=30.0, duration=1.0)
    prims = hand_primitives(builtin_profile("user1"), motion.q[10], pose6_to_matrix(motion.wrist[10]))
    rng = np.random.default_rng(0)
    masks = renderer.render(prims)
    empty = [np.zeros_like(m) for m in masks]
    backgrounds = [renderer.render_images(prims, "color", rng, empty) for _ in range(5)]
    colour = renderer.render_images(prims, "color", rng, masks)
    return list(rig.cameras), masks, backgrounds, colour


def _iou2d(a, b):
    return float((a & b).sum()) / float((a | b).sum())


@pytest.mark.parametrize("method,min_iou2d,min_iou3d", [("background", 0.98, 0.97), ("color", 0.9, 0.95)])
def test_extracted_silhouettes_carve_like_the_true_masks(frames, method, min_iou2d, min_iou3d):
    cams, masks, backgrounds, colour = frames
    if method == "background":
        cfg = SilhouetteConfig(method="background", bg_frames=5, bg_k=4.0, bg_threshold=20.0, open_ksize=3)
    else:   # the simulator's skin (224, 172, 138), shaded to 72 % toward the outline
        cfg = SilhouetteConfig(method="color", color_space="ycrcb", lower=(90, 140, 100), upper=(255, 170, 125),
                               open_ksize=3)
    sils = []
    for i in range(len(cams)):
        ex = SilhouetteExtractor(cfg, f"cam{i}")
        for bg in backgrounds:
            if not ex.ready:
                assert ex.extract(bg[i], "rgb8") is None
        sils.append(ex.extract(colour[i], "rgb8"))
    truth = [m > 0 for m in masks]
    for s, t in zip(sils, truth):
        assert _iou2d(s, t) >= min_iou2d
    leaf = CarveConfig(leaf_size=0.004)
    assert voxel_iou(carve(sils, cams, leaf).indices, carve(truth, cams, leaf).indices) >= min_iou3d
