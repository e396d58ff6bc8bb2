"""The compiled leaf level of the octree carver (hand_carver.kernels) against the numpy path it replaces: the same
voxels bit for bit, for both out-of-view rules, tolerances, odd grids and a rig that mixes distorted cameras (those
keep the numpy path)."""

from __future__ import annotations

import numpy as np
import pytest

from hand_carver.octree import CarveConfig, Carver
from hand_lab.oracles.synthetic import Capsule, Sphere, render_silhouettes, ring_rig

SCENES = [
    [Sphere((0.01, -0.02, 0.015), 0.045)],
    [Capsule((-0.06, 0.0, 0.0), (0.06, 0.01, 0.0), 0.015), Capsule((0.0, -0.05, -0.02), (0.01, 0.05, 0.03), 0.01),
     Capsule((-0.03, 0.03, 0.04), (0.05, -0.04, -0.04), 0.008)],
    [Sphere((0.09, 0.09, 0.0), 0.05)],                          # reaches out of some views
]


@pytest.mark.parametrize("cfg", [CarveConfig(workspace_size=0.256, leaf_size=0.004),
                                 CarveConfig(workspace_size=0.256, leaf_size=0.002),
                                 CarveConfig(workspace_size=0.256, leaf_size=0.004, out_of_view="ignore"),
                                 CarveConfig(workspace_size=0.256, leaf_size=0.004, max_misses=1),
                                 CarveConfig(workspace_size=(0.2, 0.15, 0.1), leaf_size=0.003,
                                             workspace_centre=(0.01, -0.02, 0.005))])
def test_compiled_leaf_votes_equal_numpy(cfg: CarveConfig) -> None:
    cams = ring_rig(8, width=160, height=120, hfov_deg=50.0, radius=0.55)
    numpy_path, compiled = Carver(cfg, compiled=False), Carver(cfg)
    for shapes in SCENES:
        sils = render_silhouettes(shapes, cams)
        a, b = numpy_path.carve(sils, cams), compiled.carve(sils, cams)
        assert len(a.indices) > 50
        np.testing.assert_array_equal(a.indices, b.indices)
        assert a.stats["leaf_pairs"] == b.stats["leaf_pairs"]


def test_distorted_cameras_keep_the_numpy_path() -> None:
    import dataclasses

    cams = ring_rig(6, width=160, height=120, hfov_deg=50.0, radius=0.55)
    d = cams[2]
    intr = dataclasses.replace(d.intrinsics, D=np.array([0.05, -0.01, 0.0, 0.0, 0.0]))
    cams = [*cams[:2], dataclasses.replace(d, intrinsics=intr), *cams[3:]]
    cfg = CarveConfig(workspace_size=0.256, leaf_size=0.004)
    sils = render_silhouettes(SCENES[1], cams)
    a, b = Carver(cfg, compiled=False).carve(sils, cams), Carver(cfg).carve(sils, cams)
    np.testing.assert_array_equal(a.indices, b.indices)
