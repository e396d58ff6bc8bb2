"""Default rigs: naming, aim, coverage of every finger from above and below, the hand inside every image."""

from __future__ import annotations

import numpy as np
import pytest

from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.transforms import pose6_to_matrix
from hand_sim.errors import RigConfigError
from hand_sim.motions import motion_a, random_motion
from hand_sim.primitives import hand_primitives
from hand_sim.render import SilhouetteRenderer
from hand_sim.rig import default_rig, perturb_rig


@pytest.mark.parametrize("n", [8, 4])
def test_default_rig_layout(n: int) -> None:
    rig = default_rig(n)
    assert [c.name for c in rig.cameras] == [f"cam{i}" for i in range(n)]
    centres = np.stack([c.center for c in rig.cameras])
    assert np.allclose(np.linalg.norm(centres, axis=1), 0.5)
    assert (centres[:, 2] > 0).sum() == n // 2 and (centres[:, 2] < 0).sum() == n // 2   # above and below the palm
    for c in rig.cameras:
        uv, z = c.project(np.zeros((1, 3)))
        assert np.allclose(uv, [[319.5, 239.5]]) and z[0] > 0.45
        assert c.intrinsics.width == 640 and c.intrinsics.height == 480
    az = np.degrees(np.arctan2(centres[:, 1], centres[:, 0])) % 360
    assert np.ptp(np.sort(az)) >= 270                              # all around the hand


def test_hand_stays_inside_every_image() -> None:
    rig = default_rig(8)
    r = SilhouetteRenderer(rig)
    prof = builtin_profile("user1")
    for m in (motion_a(5.0, 4.0), random_motion(1, fps=5.0, duration=4.0)):
        w = pose6_to_matrix(m.wrist)
        for k in range(len(m)):
            for mask in r.render(hand_primitives(prof, m.q[k], w[k])):
                assert mask[:3].max() == 0 and mask[-3:].max() == 0
                assert mask[:, :3].max() == 0 and mask[:, -3:].max() == 0
                assert np.count_nonzero(mask) > 2000


def test_perturb_rig() -> None:
    rig = default_rig(8)
    a = perturb_rig(rig, np.random.default_rng(1), 0.002, 0.003, 0.005)
    b = perturb_rig(rig, np.random.default_rng(1), 0.002, 0.003, 0.005)
    for c0, c1, c2 in zip(rig.cameras, a.cameras, b.cameras):
        assert np.array_equal(c1.T_world_cam, c2.T_world_cam)
        assert 0 < np.linalg.norm(c1.center - c0.center) < 0.02
        assert abs(c1.intrinsics.K[0, 0] / c0.intrinsics.K[0, 0] - 1) < 0.03
    with pytest.raises(RigConfigError, match="trans_sigma"):
        perturb_rig(rig, np.random.default_rng(0), -1.0)
    with pytest.raises(RigConfigError, match="n_cameras"):
        default_rig(0)
