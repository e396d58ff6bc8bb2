"""Tracker pipeline: automatic initialization, convergence from a perturbed start on a voxelized motion, the
observation's distance field, the estimator seam, and every bad-input case (the published state is never NaN)."""

from __future__ import annotations

import numpy as np
import pytest

from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.transforms import rotation_angle_between, rpy_to_matrix
from hand_msgs_py.voxels import VoxelCloud, VoxelCloudError
from hand_ukf.config import TrackerConfig
from hand_ukf.estimator import AdmittingEstimator, Estimator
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


def _cloud(centres, size: float = VOX) -> VoxelCloud:
    return VoxelCloud.from_sizes(centres, size)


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
    assert isinstance(tr, Estimator) and isinstance(tr, AdmittingEstimator)
    est = tr.step(0, _cloud(clouds[0]))
    assert est is not None and tr.initialized and tr.last is est
    assert "n = 66" in tr.describe() and set(tr.diagnostics()) == {"covariance_repairs", "implausible_clouds",
                                                                    "iterated_updates", "inconsistent_frames",
                                                                    "forearm_voxels_cropped", "fit"}
    assert np.linalg.norm(est.wrist[:3] - m.wrist[0, :3]) < 0.015
    assert np.rad2deg(rotation_angle_between(rpy_to_matrix(est.wrist[3:]), rpy_to_matrix(m.wrist[0, 3:]))) < 10


def test_ukf_converges_from_perturbed_start(clip) -> None:
    m, clouds = clip
    tr = Tracker(PROFILE, TrackerConfig(), RIG)
    tr.step(0, _cloud(clouds[0]))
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
        est = tr.step(int(m.t[i] * 1e9), _cloud(clouds[i]))
        assert est is not None and _finite(est)
        errs.append(np.rad2deg(np.abs(est.q[lay.j_idx] - m.q[i, lay.j_idx]).mean()))
    assert first > 8.0
    assert np.mean(errs[-10:]) < 6.0, np.round(errs, 1)
    assert np.mean(errs[-10:]) < 0.7 * first
    assert np.linalg.norm(est.wrist[:3] - m.wrist[len(clouds) - 1, :3]) < 0.012
    assert tr.counters.resets == 0


def test_ukf_bad_inputs(clip) -> None:
    _, clouds = clip
    tr = Tracker(PROFILE, TrackerConfig(), RIG)
    assert tr.step(0, VoxelCloud.empty()) is None               # nothing to initialize from
    with pytest.raises(VoxelCloudError):                        # wrong shape: refused before the tracker (the node
        VoxelCloud.cleaned(np.zeros((5, 2)), VOX)               # counts it in bad_inputs_dropped)
    with pytest.raises(VoxelCloudError, match="mixes leaf sizes"):
        VoxelCloud.cleaned(clouds[0], np.r_[np.full(len(clouds[0]) - 1, VOX), 2 * VOX])
    c0 = clouds[0].astype(float).copy()
    c0[:7] = np.nan
    c0[7:9, 1] = np.inf
    cloud, dropped = VoxelCloud.cleaned(c0, VOX)                # the node's cleaning: non-finite points dropped
    assert dropped == 9 and len(cloud) == len(c0) - 9
    t = 10_000_000
    est = tr.step(t, cloud)
    assert est is not None and _finite(est)
    # duplicate and slightly old stamps are ignored and counted
    assert tr.step(t, _cloud(clouds[1])) is None
    assert tr.step(t - 5_000_000, _cloud(clouds[1])) is None
    assert tr.counters.stale_stamps == 2
    # empty cloud: predict only, flagged, finite
    est = tr.step(t + 33_000_000, VoxelCloud.empty())
    assert est is not None and not est.ok and est.status.startswith("predict_only") and _finite(est)
    # all points non-finite, or every voxel size non-positive: cleaned to an empty cloud, same as empty
    cloud, dropped = VoxelCloud.cleaned(np.full((50, 3), np.nan), VOX)
    assert dropped == 50 and len(cloud) == 0
    est = tr.step(t + 66_000_000, cloud)
    assert est is not None and not est.ok and _finite(est)
    cloud, dropped = VoxelCloud.cleaned(clouds[2], np.full(len(clouds[2]), -1.0))
    assert dropped == len(clouds[2])
    est = tr.step(t + 99_000_000, cloud)
    assert est is not None and not est.ok
    est = tr.step(t + 132_000_000, _cloud(clouds[3]))
    assert est is not None and est.ok and _finite(est)
    assert tr.counters.predict_only == 3
    # a backwards time jump (bag loop) resets and re-initializes from the cloud
    resets = tr.counters.resets
    est = tr.step(t + 132_000_000 - 5_000_000_000 + 10_000_000_000, _cloud(clouds[4]))
    est = tr.step(100, _cloud(clouds[0]))
    assert tr.counters.reset_reasons.get("time_jump_back", 0) == 1
    assert tr.counters.resets >= resets + 1 and est is not None and _finite(est)
    # a long forward gap re-initializes
    est = tr.step(100 + 5_000_000_000, _cloud(clouds[0]))
    assert tr.counters.reset_reasons.get("gap", 0) >= 1 and est is not None and _finite(est)


def test_ukf_numerical_failure_reinitializes(clip) -> None:
    _, clouds = clip
    tr = Tracker(PROFILE, TrackerConfig(), RIG)
    tr.step(0, _cloud(clouds[0]))
    tr.ukf.repair = False
    tr.ukf.P = -np.eye(tr.layout.n)                 # corrupt the covariance: the next step must recover
    est = tr.step(33_000_000, _cloud(clouds[1]))
    assert tr.counters.reset_reasons.get("numerical") == 1
    assert est is not None and not est.ok and _finite(est)
    np.linalg.cholesky(tr.ukf.P)


def test_ukf_divergence_reinitializes(clip) -> None:
    """A window of NIS / m above the threshold re-initializes (counted), the window starts again."""
    m, clouds = clip
    tr = Tracker(PROFILE, TrackerConfig(observation="ours", nis_window=3, nis_threshold=1e-3))
    statuses = [tr.step(int(m.t[i] * 1e9), _cloud(clouds[i])).status for i in range(7)]
    assert tr.counters.reset_reasons.get("divergence") == 2
    assert statuses.count("reinitialized_divergence") == 2 and statuses[:2] == ["ok", "ok"]
    tr.reset()
    assert not tr.initialized and len(tr._nis) == 0


def test_implausible_clouds_only_predict_and_a_lost_wrist_reinitializes(clip) -> None:
    """A one-voxel cloud or a box-filling one is not a hand: prediction only, never an update from it; an estimate
    whose wrist left the workspace is not published as tracking."""
    _, clouds = clip
    tr = Tracker(PROFILE, TrackerConfig(), RIG)
    t = 0
    assert tr.step(t, _cloud(clouds[0])) is not None
    x0 = tr.ukf.x.copy()
    t += 33_333_333
    one = VoxelCloud(np.array([[0.05, -0.02, 0.01]]), 0.002)
    est = tr.step(t, one)
    assert est is not None and not est.ok and est.status.startswith("predict_only_implausible_cloud")
    g = np.linspace(-0.12, 0.12, 40)
    box = VoxelCloud(np.stack(np.meshgrid(g, g, g), -1).reshape(-1, 3), 0.006)
    t += 33_333_333
    est = tr.step(t, box)
    assert est is not None and not est.ok and "litres" in est.status
    assert tr.implausible_clouds == 2 and tr.diagnostics()["implausible_clouds"] == "2"
    assert np.linalg.norm(tr.ukf.x[:3] - x0[:3]) < 0.01          # predicted, not pulled by either cloud
    tr.ukf.x[:3] += [2.0, 0.0, 0.0]                               # a diverged wrist, 2 m away
    t += 33_333_333
    est = tr.step(t, _cloud(clouds[1]))
    assert tr.counters.reset_reasons.get("left_workspace") == 1
    assert est is None or (not est.ok and tr.in_workspace(est.wrist))


def test_a_step_that_raises_leaves_the_filter_untouched(clip, monkeypatch) -> None:
    _, clouds = clip
    tr = Tracker(PROFILE, TrackerConfig(), RIG)
    tr.step(0, _cloud(clouds[0]))
    x, P, stamp = tr.ukf.x.copy(), tr.ukf.P.copy(), tr.last_stamp

    def boom(*_a: object, **_k: object) -> None:
        raise RuntimeError("observation failed half-way")

    monkeypatch.setattr(tr.ukf, "update", boom)
    with pytest.raises(RuntimeError):
        tr.step(33_333_333, _cloud(clouds[1]))
    assert np.array_equal(tr.ukf.x, x) and np.array_equal(tr.ukf.P, P) and tr.last_stamp == stamp


def test_ukf_busy_gap_restarts_at_last_pose_instead_of_reinitializing(clip) -> None:
    """A gap of a few frame periods (frames dropped while the machine was busy, e.g. with an initialization)
    restarts the filter at its last pose: one update, no new search, so a slow initialization cannot make the
    next gap and re-initialize again, forever."""
    m, clouds = clip
    tr = Tracker(PROFILE, TrackerConfig(), RIG)
    stamps = (m.t * 1e9).astype(np.int64)
    for i in range(12):
        tr.step(int(stamps[i]), _cloud(clouds[i]))
    init_calls = []
    real = tr.initialize
    tr.initialize = lambda cloud, stamp: init_calls.append(stamp) or real(cloud, stamp)  # type: ignore[method-assign]
    k = 12 + 20                                                   # 0.67 s later, beyond max_dt (0.5 s)
    est = tr.step(int(stamps[k]), _cloud(clouds[k]))
    assert tr.counters.gap_restarts == 1 and tr.counters.resets == 0 and not init_calls
    assert est is not None and _finite(est)
    errs = []
    for i in range(k + 1, k + 8):
        est = tr.step(int(stamps[i]), _cloud(clouds[i]))
        assert est is not None and _finite(est)
        errs.append(np.rad2deg(np.abs(est.q - m.q[i]).mean()))
    assert est.ok and errs[-1] < 6.0, np.round(errs, 1)
    assert tr.counters.resets == 0 and not init_calls


def test_ukf_restart_gap_zero_reinitializes_on_every_gap(clip) -> None:
    m, clouds = clip
    tr = Tracker(PROFILE, TrackerConfig(restart_gap=0.0), RIG)
    stamps = (m.t * 1e9).astype(np.int64)
    tr.step(int(stamps[0]), _cloud(clouds[0]))
    est = tr.step(int(stamps[25]), _cloud(clouds[25]))
    assert tr.counters.gap_restarts == 0 and tr.counters.reset_reasons.get("gap") == 1
    assert est is not None and _finite(est)


def test_ukf_initializes_a_hand_that_comes_into_view_closed() -> None:
    """A fist (the counting motion's start) is not an open hand: the first initialization tries a closed fist and
    every open/closed combination of the digits, and starts folded; the open-hand-only initialization does not."""
    from hand_sim.motion_library import library_motion

    m = library_motion("counting")
    cloud = _cloud(voxelize(PROFILE, m.q[0], m.wrist[0], VOX))
    errs = {}
    for closed in (True, False):
        tr = Tracker(PROFILE, TrackerConfig(init_closed=closed), RIG)
        est = tr.step(1, cloud)
        assert est is not None and _finite(est)
        errs[closed] = (np.rad2deg(np.abs(est.q - m.q[0]).mean()), 1e3 * np.linalg.norm(est.wrist[:3] - m.wrist[0, :3]))
    assert errs[True][0] < 10.0 and errs[True][1] < 15.0, errs
    assert errs[False][0] > 2.0 * errs[True][0], errs

