"""Virtual-force model fitting (thesis Sec. 3.2): single-finger convergence, global/local separation, the oscillation
stop, the estimator seam shared with the UKF, and the generic model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hand_lab.baselines.force import ForceConfig, ForceTracker, VirtualForceFitter, make_estimator, oscillating
from hand_lab.baselines.generic import generic_profile
from hand_lab.errors import ForceConfigError
from hand_msgs_py.params import ParamError
from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.skeleton import JOINT_INDEX, N_JOINTS, apply_dip_coupling
from hand_msgs_py.voxels import VoxelCloud
from hand_sim.primitives import voxelize
from hand_sim.rig import default_rig
from hand_ukf.config import TrackerConfig
from hand_ukf.estimator import Estimate, Estimator
from hand_ukf.state import StateLayout
from hand_ukf.tracker import Tracker

WRIST = np.array([-0.10, -0.025, 0.0, 0.0, 0.0, 0.0])
PROFILE = builtin_profile("user1")


def _hand(pip_deg: float = 40.0) -> tuple[np.ndarray, VoxelCloud]:
    q = np.zeros(N_JOINTS)
    q[JOINT_INDEX["index_pip"]] = math.radians(pip_deg)
    q = apply_dip_coupling(q)
    return q, VoxelCloud(voxelize(PROFILE, q, WRIST, 0.002), 0.002)


@pytest.fixture(scope="module")
def hand40() -> tuple[np.ndarray, VoxelCloud]:
    return _hand(40.0)


@pytest.mark.parametrize("start_deg", [20.0, 60.0])
def test_single_finger_converges(hand40: tuple[np.ndarray, VoxelCloud], start_deg: float) -> None:
    """Index PIP at 40 deg in the voxels, the model starting at 20 or 60 deg: fitted within 3 deg, stopped by the
    oscillation (or all-inside) test, not by the iteration cap."""
    _, vox = hand40
    lay = StateLayout.from_profile(["index_pip"], PROFILE)
    fit = VirtualForceFitter(PROFILE, lay, ForceConfig(mode="local", max_iterations=200))
    fit.base_wrist = WRIST
    fit.set_frame(vox.centres, vox.leaf_size)
    pos, infos = fit.fit(np.array([math.radians(start_deg)]))
    assert abs(math.degrees(pos[0]) - 40.0) <= 3.0
    assert infos[0].reason in ("oscillating", "inside")
    assert infos[0].iterations < 200
    assert infos[0].iterations >= abs(start_deg - 40.0) - 3  # 1 deg per step: it really walked there


def test_exposed_parts_and_force_direction(hand40: tuple[np.ndarray, VoxelCloud]) -> None:
    """At 20 deg the index tip sticks out of the voxels (dorsal side) and its force points toward the palm (-z)."""
    _, vox = hand40
    lay = StateLayout.from_profile(["index_pip"], PROFILE)
    fit = VirtualForceFitter(PROFILE, lay, ForceConfig(mode="local"))
    fit.base_wrist = WRIST
    fit.set_frame(vox.centres, vox.leaf_size)
    pts = fit.points(np.array([[math.radians(20.0)]]))[0]
    d, f = fit.forces(pts)
    distal = fit.s_link == 4  # index_distal
    assert d[distal].max() > 0.004
    exposed = distal & (d > 0.002)
    assert np.mean(f[exposed, 2] < 0) > 0.8
    assert np.allclose(np.linalg.norm(f, axis=1), d, atol=1e-9)


def test_global_and_local_never_at_once(hand40: tuple[np.ndarray, VoxelCloud]) -> None:
    """A global pass leaves every joint, a local pass every wrist parameter, unchanged."""
    q, vox = hand40
    lay = StateLayout.from_profile("default", PROFILE)
    fit = VirtualForceFitter(PROFILE, lay, ForceConfig())
    fit.base_wrist = WRIST
    fit.set_frame(vox.centres, vox.leaf_size)
    start = lay.from_pose(q, WRIST)[:lay.k].copy()
    start[2] += 0.004
    start[lay.names.index("index_pip")] = math.radians(20.0)
    ng = len(lay.globals_)
    g, info_g = fit.fit_pass(start, "global")
    assert np.array_equal(g[ng:], start[ng:]) and not np.array_equal(g[:ng], start[:ng])
    assert info_g.kind == "global"
    loc, _ = fit.fit_pass(start, "local")
    assert np.array_equal(loc[:ng], start[:ng]) and not np.array_equal(loc[ng:], start[ng:])
    assert abs(g[2] - WRIST[2]) < abs(start[2] - WRIST[2])      # the palm pushed the wrist back toward the truth


def test_oscillation_detector() -> None:
    assert oscillating([5.0, 4.0] * 6, 6)
    assert not oscillating(list(np.linspace(10.0, 1.0, 12)), 6)
    assert not oscillating([5.0, 4.0] * 2, 6)                  # too short to tell
    assert not oscillating([5.0, 4.0] * 3 + [3.0, 2.0] * 3, 6)  # still improving


def test_estimator_seam_and_life_cycle() -> None:
    """ForceTracker is an estimator behind hand_ukf's seam, as the UKF: Estimate out, stale stamps ignored, an empty
    cloud flagged, diagnostics and a description for the node."""
    tr = make_estimator(PROFILE, None, "force")
    assert isinstance(tr, ForceTracker) and isinstance(tr, Estimator)
    ukf = make_estimator(PROFILE, None, "ukf", rig=default_rig())
    assert isinstance(ukf, Tracker) and isinstance(ukf, Estimator)
    t0 = 1_767_225_600_000_000_000
    ests = []
    for k, pip in enumerate((0.0, 5.0, 10.0)):
        _, vox = _hand(pip)
        e = tr.step(t0 + k * 33_333_333, vox)
        assert isinstance(e, Estimate)
        ests.append(e)
    e = ests[-1]
    assert e.q.shape == (N_JOINTS,) and e.wrist.shape == (6,) and e.keypoints.shape == (25, 3)
    assert np.all(np.isfinite(e.q)) and np.all(np.isfinite(e.wrist)) and np.all(np.isfinite(e.dq))
    assert e.ok and e.status.startswith("ok") and e.nis == -1.0
    assert np.linalg.norm(e.wrist[:3] - WRIST[:3]) < 0.03
    assert tr.last is e and tr.counters.updates == 3
    assert tr.step(t0 + 33_333_333, vox) is None and tr.counters.stale_stamps == 1
    e2 = tr.step(t0 + 4 * 33_333_333, VoxelCloud.empty())
    assert e2 is not None and not e2.ok and e2.status == "predict_only_empty_cloud"
    assert int(tr.diagnostics()["force_iterations"]) >= 0 and "global:" in tr.diagnostics()["force_stops"]
    assert "virtual-force" in tr.describe()
    tr.reset()
    assert tr.step(t0 + 5 * 33_333_333, VoxelCloud.empty()) is None           # re-initializes from a usable cloud


def test_generic_profile_is_accepted(hand40: tuple[np.ndarray, VoxelCloud]) -> None:
    """The force fitter runs on the generic quadric model: with ``surface: profile`` its samples are the quadric
    surface points (no finger metacarpal: those ellipsoids lie inside the palm)."""
    gen = generic_profile()
    tr = ForceTracker(gen, TrackerConfig(surface="profile"))
    assert set(np.unique(tr.fitter.s_link)) == set(np.unique(gen.surface.link))
    quad = {tuple(np.round(p, 6)) for p in gen.surface.points.astype(float)}
    assert all(tuple(np.round(p, 6)) in quad for p in tr.fitter.s_local.astype(np.float32).astype(float))
    e = tr.step(1, hand40[1])
    assert e is not None and np.all(np.isfinite(e.q))


def test_config_validation() -> None:
    """Each bad value is refused naming its ``force.*`` parameter (a ParamError, as every node parameter)."""
    with pytest.raises(ForceConfigError, match=r"force\.mode"):
        ForceConfig(mode="both")
    with pytest.raises(ForceConfigError, match=r"force\.delta_alpha"):
        ForceConfig(delta_alpha=0.0)
    with pytest.raises(ParamError, match=r"force\.max_iterations"):
        ForceConfig(max_iterations=0)
    with pytest.raises(ForceConfigError, match="estimator"):
        make_estimator(PROFILE, None, "particle")
