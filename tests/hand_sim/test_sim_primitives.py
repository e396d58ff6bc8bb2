"""Primitive surface: exact distance functions, the true volume, fingertips on the surface."""

from __future__ import annotations

import numpy as np
import pytest

from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.skeleton import FINGERTIPS, KEYPOINT_INDEX, N_JOINTS
from hand_sim.errors import RenderError
from hand_sim.motions import motion_a
from hand_sim.primitives import hand_primitives, inside, sd_round_cones, sd_slab, voxelize
from hand_sim.rig import default_wrist_pose

PROFILE = builtin_profile("user1")


def test_round_cone_distance_matches_brute_force() -> None:
    rng = np.random.default_rng(0)
    p = rng.uniform(-0.04, 0.06, (1500, 3))
    a, b = np.array([0.0, 0.0, 0.0]), np.array([0.03, 0.01, -0.005])
    sd = sd_round_cones(p, a[None], b[None], [0.012], [0.005])[:, 0]
    t = np.linspace(0.0, 1.0, 2001)
    c = a + t[:, None] * (b - a)
    r = 0.012 + t * (0.005 - 0.012)
    brute = (np.linalg.norm(p[:, None] - c[None], axis=2) - r[None]).min(axis=1)
    inside_pts = brute < 0
    assert np.array_equal(sd <= 0, brute <= 0)
    assert np.allclose(sd[inside_pts], brute[inside_pts], atol=1e-6)


def test_slab_distance() -> None:
    sq = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.02, 0.02, 0.0], [0.0, 0.02, 0.0]])
    pts = np.array([[0.01, 0.01, 0.0], [0.01, 0.01, 0.01], [0.03, 0.01, 0.0], [0.03, 0.03, 0.0]])
    d = sd_slab(pts, sq, 0.005)
    assert np.allclose(d, [-0.005, 0.005, 0.005, np.sqrt(2) * 0.01 - 0.005])


def test_fingertips_lie_on_the_surface() -> None:
    for q in (np.zeros(N_JOINTS), motion_a(10.0, 4.0).q[20]):
        prims = hand_primitives(PROFILE, q, default_wrist_pose())
        tips = prims.keypoints[[KEYPOINT_INDEX[t] for t in FINGERTIPS]]
        sd = sd_round_cones(tips, prims.cone_ends[:, 0], prims.cone_ends[:, 1], prims.cone_radii[:, 0],
                            prims.cone_radii[:, 1]).min(axis=1)
        assert np.all(np.abs(sd) < 1e-9)


def test_voxelize_true_volume() -> None:
    w = default_wrist_pose()
    vox = voxelize(PROFILE, np.zeros(N_JOINTS), w, 0.002)
    assert vox.dtype == np.float32 and vox.shape[1] == 3
    vol_cm3 = len(vox) * 0.002 ** 3 * 1e6
    assert 250 < vol_cm3 < 450                         # an adult hand without the forearm is ~300-450 cm^3
    prims = hand_primitives(PROFILE, np.zeros(N_JOINTS), w)
    assert np.all(inside(prims, vox.astype(float)))
    frac = np.mod(vox.astype(float) / 0.002 - 0.5, 1.0)
    assert np.all(np.minimum(frac, 1.0 - frac) < 1e-3)             # centres on the world-aligned grid
    fine = voxelize(PROFILE, np.zeros(N_JOINTS), w, 0.001)
    assert abs(len(fine) * 1e-9 * 1e6 - vol_cm3) / vol_cm3 < 0.05             # grid discretization only
    child = voxelize(builtin_profile("child"), np.zeros(N_JOINTS), w, 0.002)
    assert 0.3 < len(child) / len(vox) < 0.6           # ~0.75^3 of an adult
    lo = np.array([0.0, -1.0, -1.0])
    part = voxelize(PROFILE, np.zeros(N_JOINTS), w, 0.002, bounds=(lo, np.ones(3)))
    assert len(part) > 0 and np.all(part[:, 0] >= 0.0) and len(part) < len(vox)
    with pytest.raises(RenderError, match="leaf_size"):
        voxelize(PROFILE, np.zeros(N_JOINTS), w, 0.0)
