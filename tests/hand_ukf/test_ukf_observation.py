"""The observation seam: named compositions of terms, the stacked z / R / hx, and a term of one's own."""

from __future__ import annotations

import numpy as np
import pytest

from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.voxels import VoxelCloud
from hand_ukf.config import OBSERVATIONS, ObservationParams
from hand_ukf.errors import ObservationError
from hand_ukf.model import HandModel, PoseBatch
from hand_ukf.observation import (
    COMPOSITIONS,
    CompositeObservation,
    Frame,
    ModelToVoxels,
    ObservationTerm,
    VoxelsToModel,
    build_observation,
    needs_rig,
)
from hand_ukf.state import StateLayout

hand_sim = pytest.importorskip("hand_sim")
from hand_sim.motions import motion_by_name  # noqa: E402
from hand_sim.primitives import voxelize  # noqa: E402

PROFILE = builtin_profile("user1")
LAYOUT = StateLayout.from_profile("default", PROFILE)


@pytest.fixture(scope="module")
def scene() -> tuple[VoxelCloud, np.ndarray]:
    """The true hand volume of motion A frame 10 and the true state."""
    m = motion_by_name("a", fps=30.0)
    cloud = VoxelCloud.from_sizes(voxelize(PROFILE, m.q[10], m.wrist[10], 0.002), 0.002)
    return cloud, LAYOUT.from_pose(m.q[10], m.wrist[10])


def test_ukf_observation_named_compositions() -> None:
    assert tuple(COMPOSITIONS) == OBSERVATIONS
    assert [needs_rig(n) for n in OBSERVATIONS] == [True, False, False]
    with pytest.raises(ObservationError, match="rig"):
        build_observation(PROFILE, LAYOUT, ObservationParams(observation="silhouette"))
    ours = build_observation(PROFILE, LAYOUT, ObservationParams(observation="ours"))
    thesis = build_observation(PROFILE, LAYOUT, ObservationParams(observation="thesis"))
    off = build_observation(PROFILE, LAYOUT, ObservationParams(observation="ours", voxel_samples=0))
    assert [t.name for t in ours.terms] == ["model_to_voxels", "voxels_to_model"]
    assert [t.name for t in thesis.terms] == ["model_to_voxels"] and thesis.m == 400
    assert [t.name for t in off.terms] == ["model_to_voxels"]
    assert all(isinstance(t, ObservationTerm) for t in ours.terms)


def test_ukf_observation_stacks_its_terms(scene) -> None:
    cloud, x = scene
    p = ObservationParams(observation="ours", sigma_model=0.003, sigma_voxel=0.005)
    obs = build_observation(PROFILE, LAYOUT, p)
    with pytest.raises(ObservationError, match="prepare"):
        obs.hx(x[None])
    with pytest.raises(ObservationError, match="empty"):
        obs.prepare(VoxelCloud.empty(), x)
    frame = obs.prepare(cloud, x)
    assert isinstance(frame, Frame) and frame.cloud is cloud and len(frame.mean) == 1
    model, voxels = obs.term("model_to_voxels"), obs.term("voxels_to_model")
    assert isinstance(model, ModelToVoxels) and isinstance(voxels, VoxelsToModel)
    assert obs.m == model.m + voxels.m and obs.z.shape == (obs.m,) and not obs.z.any()
    np.testing.assert_array_equal(obs.R[obs.blocks["model_to_voxels"]], 0.003 ** 2)
    np.testing.assert_array_equal(obs.R[obs.blocks["voxels_to_model"]], 0.005 ** 2)
    sig = np.stack([x, x + 0.01])
    y = obs.hx(sig)
    poses = obs.model.poses(*obs.pose_of(sig))
    np.testing.assert_array_equal(y, np.concatenate([model.residuals(poses), voxels.residuals(poses)], axis=1))
    assert np.mean(y[0]) < np.mean(y[1])                                  # the truth fits better
    np.testing.assert_array_equal(obs.fit_cost(*obs.pose_of(sig)), model.fit_cost(poses))  # voxels: not scored
    with pytest.raises(KeyError, match="silhouette"):
        obs.term("silhouette")


class _WristHeight:
    """A term of one's own: the wrist's height above a plane, noise 1 cm."""

    name = "wrist_height"
    m = 1
    variance = np.array([1e-4])

    def prepare(self, frame: Frame) -> None:
        self.z0 = float(frame.cloud.centres[:, 2].min())

    def residuals(self, poses: PoseBatch) -> np.ndarray:
        return poses.fk.link_p[:, 0, 2:3] - self.z0

    def fit_cost(self, poses: PoseBatch) -> np.ndarray:
        return self.residuals(poses)[:, 0] ** 2


def test_ukf_observation_composes_any_term(scene) -> None:
    cloud, x = scene
    base = build_observation(PROFILE, LAYOUT, ObservationParams(observation="thesis"))
    extra = _WristHeight()
    assert isinstance(extra, ObservationTerm)
    obs = CompositeObservation(HandModel(PROFILE), LAYOUT, [base.term("model_to_voxels"), extra], 0.004, 0.012,
                               name="thesis+height")
    obs.prepare(cloud, x)
    y = obs.hx(x[None])
    q, w = obs.pose_of(x[None])
    poses = obs.model.poses(q, w)
    assert y.shape == (1, 401) and obs.blocks["wrist_height"] == slice(400, 401)
    assert y[0, 400] == pytest.approx(poses.fk.link_p[0, 0, 2] - cloud.centres[:, 2].min())
    np.testing.assert_allclose(obs.fit_cost(q, w), base.term("model_to_voxels").fit_cost(poses)
                               + extra.fit_cost(poses))
