"""Tracker pipeline: automatic initialization, convergence from a perturbed start on a voxelized motion, the
observation's distance field, and every bad-input case (the published state is never NaN)."""

from __future__ import annotations

import numpy as np
import pytest

from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.transforms import rotation_angle_between, rpy_to_matrix

from hand_ukf.config import TrackerConfig
from hand_ukf.observation import DistanceField
from hand_ukf.tracker import Tracker

hand_sim = pytest.importorskip("hand_sim")
from hand_sim.motions import motion_by_name  # noqa: E402
from hand_sim.primitives import voxelize  # noqa: E402
from hand_sim.rig import default_rig  # noqa: E402

PROFILE = builtin_profile("user1")
VOX = 0.002
RIG = default_rig()    # the default observation (silhouette coverage) projects into these cameras


@pytest.fixture(scope="module")
def clip():
    """1.6 s of motion A at 30 fps, voxelized from the simulator's true hand solid."""
    m = motion_by_name("a", fps=30.0)
    n = 48
    clouds = [voxelize(PROFILE, m.q[i], m.wrist[i], VOX) for i in range(n)]
    return m, clouds


def _finite(est) -> bool:
    return all(np.all(np.isfinite(a)) for a in (est.q, est.dq, est.wrist, est.wrist_rate, est.keypoints))


def test_ukf_distance_field_matches_brute_force() -> None:
    rng = np.random.default_rng(0)
    vox = (rng.integers(0, 12, (300, 3)) + 0.5) * 0.004
    field = DistanceField(vox, 0.004, 0.004, 0.012)
    pts = rng.uniform(-0.02, 0.07, (500, 3))
    brute = np.min(np.linalg.norm(pts[:, None] - vox[None], axis=2), axis=1) - 0.002
    got = field.outside(pts)
    inside_grid = np.all((pts >= field.lo) & (pts <= field.hi), axis=1)
    far = (brute > 0.004) & inside_grid
    assert far.sum() > 100
    assert np.percentile(np.abs(got[far] - brute[far]), 99) < 0.004  # within about one cell of the exact distance
    assert np.mean(np.abs(got[far] - brute[far])) < 0.002
    beyond = ~inside_grid
    assert np.all(got[beyond] >= 0.5 * brute[beyond])              # beyond the grid: box distance added
    assert np.all(field.outside(vox) == 0.0)


def test_ukf_initializes_automatically(clip) -> None:
    m, clouds = clip
    tr = Tracker(PROFILE, TrackerConfig(), RIG)
    est = tr.step(0, clouds[0], VOX)
    assert est is not None and tr.initialized
    assert np.linalg.norm(est.wrist[:3] - m.wrist[0, :3]) < 0.015
    assert np.rad2deg(rotation_angle_between(rpy_to_matrix(est.wrist[3:]), rpy_to_matrix(m.wrist[0, 3:]))) < 10


def test_ukf_converges_from_perturbed_start(clip) -> None:
    m, clouds = clip
    tr = Tracker(PROFILE, TrackerConfig(), RIG)
    tr.step(0, clouds[0], VOX)
    lay = tr.layout
    x = lay.from_pose(m.q[0], m.wrist[0])
    rng = np.random.default_rng(3)
    x[len(lay.globals_):lay.k] += np.deg2rad(rng.choice([-10.0, 10.0], len(lay.joints)))
    x[:3] += [0.006, -0.006, 0.004]
    x[3:6] += np.deg2rad([6.0, -6.0, 6.0])
    tr.ukf.reset(lay.constrain(x[None])[0], tr.P0)
    first = np.rad2deg(np.abs(tr.ukf.x[lay.j_idx * 0 + np.arange(len(lay.globals_), lay.k)]
                              - m.q[0, lay.j_idx]).mean())
    errs = []
    for i in range(1, len(clouds)):
        est = tr.step(int(m.t[i] * 1e9), clouds[i], VOX)
        assert est is not None and _finite(est)
        errs.append(np.rad2deg(np.abs(est.q[lay.j_idx] - m.q[i, lay.j_idx]).mean()))
    assert first > 8.0
    assert np.mean(errs[-10:]) < 6.0, np.round(errs, 1)
    assert np.mean(errs[-10:]) < 0.7 * first
    assert np.linalg.norm(est.wrist[:3] - m.wrist[len(clouds) - 1, :3]) < 0.012
    assert tr.counters.resets == 0


def test_ukf_bad_inputs(clip) -> None:
    m, clouds = clip
    tr = Tracker(PROFILE, TrackerConfig(), RIG)
    assert tr.step(0, np.zeros((0, 3)), VOX) is None            # nothing to initialize from
    assert tr.step(1, np.zeros((5, 2)), VOX) is None            # wrong shape: counted, ignored
    assert tr.counters.bad_inputs == 1
    c0 = clouds[0].astype(float).copy()
    c0[:7] = np.nan
    c0[7:9, 1] = np.inf
    t = 10_000_000
    est = tr.step(t, c0, VOX)
    assert est is not None and tr.counters.points_dropped == 9 and _finite(est)
    # duplicate and slightly old stamps are ignored and counted
    assert tr.step(t, clouds[1], VOX) is None
    assert tr.step(t - 5_000_000, clouds[1], VOX) is None
    assert tr.counters.stale_stamps == 2
    # empty cloud: predict only, flagged, finite
    est = tr.step(t + 33_000_000, np.zeros((0, 3)), VOX)
    assert est is not None and not est.ok and est.status.startswith("predict_only") and _finite(est)
    # all points non-finite: same as empty
    est = tr.step(t + 66_000_000, np.full((50, 3), np.nan), VOX)
    assert est is not None and not est.ok and _finite(est)
    # non-positive voxel sizes are dropped with their points
    est = tr.step(t + 99_000_000, clouds[2], np.full(len(clouds[2]), -1.0))
    assert est is not None and not est.ok
    est = tr.step(t + 132_000_000, clouds[3], VOX)
    assert est is not None and est.ok and _finite(est)
    # a backwards time jump (bag loop) resets and re-initializes from the cloud
    resets = tr.counters.resets
    est = tr.step(t + 132_000_000 - 5_000_000_000 + 10_000_000_000, clouds[4], VOX)
    est = tr.step(100, clouds[0], VOX)
    assert tr.counters.reset_reasons.get("time_jump_back", 0) == 1
    assert tr.counters.resets >= resets + 1 and est is not None and _finite(est)
    # a long forward gap re-initializes
    est = tr.step(100 + 5_000_000_000, clouds[0], VOX)
    assert tr.counters.reset_reasons.get("gap", 0) >= 1 and est is not None and _finite(est)


def test_ukf_numerical_failure_reinitializes(clip) -> None:
    m, clouds = clip
    tr = Tracker(PROFILE, TrackerConfig(), RIG)
    tr.step(0, clouds[0], VOX)
    tr.ukf.repair = False
    tr.ukf.P = -np.eye(tr.layout.n)                 # corrupt the covariance: the next step must recover
    est = tr.step(33_000_000, clouds[1], VOX)
    assert tr.counters.reset_reasons.get("numerical") == 1
    assert est is not None and not est.ok and _finite(est)
    np.linalg.cholesky(tr.ukf.P)
