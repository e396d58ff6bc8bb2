"""Virtual-force model fitting (thesis Sec. 3.2): single-finger convergence, global/local separation, the oscillation
stop, the tracker interface shared with the UKF, and the generic model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hand_msgs_py.profile import builtin_profile, load_profile
from hand_msgs_py.skeleton import JOINT_INDEX, N_JOINTS, apply_dip_coupling
from hand_sim.primitives import voxelize
from hand_sim.rig import default_rig
from hand_ukf.config import TrackerConfig
from hand_ukf.errors import ConfigError
from hand_ukf.force import (ForceConfig, ForceTracker, VirtualForceFitter, make_estimator, oscillating)
from hand_ukf.state import StateLayout
from hand_ukf.tracker import Estimate, Tracker

WRIST = np.array([-0.10, -0.025, 0.0, 0.0, 0.0, 0.0])
PROFILE = builtin_profile("user1")


def _hand(pip_deg: float = 40.0) -> tuple[np.ndarray, np.ndarray]:
    q = np.zeros(N_JOINTS)
    q[JOINT_INDEX["index_pip"]] = math.radians(pip_deg)
    q = apply_dip_coupling(q)
    return q, voxelize(PROFILE, q, WRIST, 0.002)


@pytest.fixture(scope="module")
def hand40() -> tuple[np.ndarray, np.ndarray]:
    return _hand(40.0)


@pytest.mark.parametrize("start_deg", [20.0, 60.0])
def test_single_finger_converges(hand40: tuple[np.ndarray, np.ndarray], start_deg: float) -> None:
    """Index PIP at 40 deg in the voxels, the model starting at 20 or 60 deg: fitted within 3 deg, stopped by the
    oscillation (or all-inside) test, not by the iteration cap."""
    _, vox = hand40
    lay = StateLayout.from_profile(["index_pip"], PROFILE)
    fit = VirtualForceFitter(PROFILE, lay, ForceConfig(mode="local", max_iterations=200))
    fit.base_wrist = WRIST
    fit.set_frame(vox, 0.002)
    pos, infos = fit.fit(np.array([math.radians(start_deg)]))
    assert abs(math.degrees(pos[0]) - 40.0) <= 3.0
    assert infos[0].reason in ("oscillating", "inside")
    assert infos[0].iterations < 200
    assert infos[0].iterations >= abs(start_deg - 40.0) - 3  # 1 deg per step: it really walked there


def test_exposed_parts_and_force_direction(hand40: tuple[np.ndarray, np.ndarray]) -> None:
    """At 20 deg the index tip sticks out of the voxels (dorsal side) and its force points toward the palm (-z)."""
    _, vox = hand40
    lay = StateLayout.from_profile(["index_pip"], PROFILE)
    fit = VirtualForceFitter(PROFILE, lay, ForceConfig(mode="local"))
    fit.base_wrist = WRIST
    fit.set_frame(vox, 0.002)
    pts = fit.points(np.array([[math.radians(20.0)]]))[0]
    d, f = fit.forces(pts)
    distal = fit.s_link == 4  # index_distal
    assert d[distal].max() > 0.004
    exposed = distal & (d > 0.002)
    assert np.mean(f[exposed, 2] < 0) > 0.8
    assert np.allclose(np.linalg.norm(f, axis=1), d, atol=1e-9)


def test_global_and_local_never_at_once(hand40: tuple[np.ndarray, np.ndarray]) -> None:
    """A global pass leaves every joint, a local pass every wrist parameter, unchanged."""
    q, vox = hand40
    lay = StateLayout.from_profile("default", PROFILE)
    fit = VirtualForceFitter(PROFILE, lay, ForceConfig())
    fit.base_wrist = WRIST
    fit.set_frame(vox, 0.002)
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


def test_tracker_interface_and_life_cycle() -> None:
    """ForceTracker.step has the UKF tracker's contract: Estimate out, stale stamps ignored, empty cloud flagged."""
    tr = make_estimator(PROFILE, None, "force")
    assert isinstance(tr, ForceTracker)
    assert isinstance(make_estimator(PROFILE, None, "ukf", rig=default_rig()), Tracker)
    t0 = 1_767_225_600_000_000_000
    ests = []
    for k, pip in enumerate((0.0, 5.0, 10.0)):
        _, vox = _hand(pip)
        e = tr.step(t0 + k * 33_333_333, vox, 0.002)
        assert isinstance(e, Estimate)
        ests.append(e)
    e = ests[-1]
    assert e.q.shape == (N_JOINTS,) and e.wrist.shape == (6,) and e.keypoints.shape == (25, 3)
    assert np.all(np.isfinite(e.q)) and np.all(np.isfinite(e.wrist)) and np.all(np.isfinite(e.dq))
    assert e.ok and e.status.startswith("ok") and e.nis == -1.0
    assert np.linalg.norm(e.wrist[:3] - WRIST[:3]) < 0.03
    assert tr.step(t0 + 33_333_333, vox, 0.002) is None and tr.counters.stale_stamps == 1
    e2 = tr.step(t0 + 4 * 33_333_333, np.zeros((0, 3)), 0.002)
    assert e2 is not None and not e2.ok and e2.status == "predict_only_empty_cloud"
    assert tr.step(t0 + 5 * 33_333_333, np.zeros((5, 2)), 0.002) is None and tr.counters.bad_inputs == 1


def test_generic_profile_is_accepted(hand40: tuple[np.ndarray, np.ndarray]) -> None:
    """The force fitter runs on the generic quadric model: with ``surface: profile`` its samples are the quadric
    surface points (no finger metacarpal: those ellipsoids lie inside the palm)."""
    gen = load_profile("generic")
    tr = ForceTracker(gen, TrackerConfig.from_dict({"surface": "profile"}))
    assert set(np.unique(tr.fitter.s_link)) == set(np.unique(gen.surface.link))
    quad = {tuple(np.round(p, 6)) for p in gen.surface.points.astype(float)}
    assert all(tuple(np.round(p, 6)) in quad for p in tr.fitter.s_local.astype(np.float32).astype(float))
    e = tr.step(1, hand40[1], 0.002)
    assert e is not None and np.all(np.isfinite(e.q))


def test_config_validation() -> None:
    with pytest.raises(ConfigError, match="force_mode"):
        ForceConfig(mode="both")
    with pytest.raises(ConfigError, match="force_delta_alpha"):
        ForceConfig(delta_alpha=0.0)
    with pytest.raises(ConfigError, match="force_max_iterations"):
        ForceConfig(max_iterations=0)
    with pytest.raises(ConfigError, match="estimator"):
        make_estimator(PROFILE, None, "particle")


@pytest.mark.node
def test_tracker_node_selects_force_and_generic(rclpy_context, hand40: tuple[np.ndarray, np.ndarray]) -> None:
    """``estimator: force`` and ``model: generic`` on the tracker node give a ForceTracker on the generic model,
    which then processes a voxel cloud through the node's callback."""
    from rclpy.parameter import Parameter

    from hand_msgs_py import contract
    from hand_msgs_py.convert import voxels_to_pointcloud2
    from hand_ukf.node import TrackerNode

    node = TrackerNode(context=rclpy_context, parameter_overrides=[
        Parameter("estimator", value="force"), Parameter("model", value="generic"),
        Parameter("profile", value="user1"), Parameter("force_delta_alpha", value=0.02)])
    try:
        assert isinstance(node.tracker, ForceTracker)
        assert node.tracker.profile.name == "generic"
        assert node.tracker.force_cfg.delta_alpha == 0.02
        assert getattr(node.config, "surface", "profile") == "profile"
        node._on_voxels(voxels_to_pointcloud2(hand40[1], 0.002, contract.WORLD_FRAME, 1_000_000_000))
        assert node.tracker.last is not None and node.tracker.last.ok
    finally:
        node.destroy_node()
    with pytest.raises(ConfigError, match="estimator"):
        TrackerNode(context=rclpy_context, parameter_overrides=[Parameter("estimator", value="kalman"),
                                                                Parameter("profile", value="user1")])
