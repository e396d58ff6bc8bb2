"""Link-length recovery on the simulator's true volumes: accuracy, noise and the start lengths."""

from __future__ import annotations

import numpy as np
import pytest
from calib_synth import H, make_synth

from hand_calib.calibrate import calibrate_frames
from hand_calib.config import CalibConfig
from hand_msgs_py.kinematics import HandKinematics
from hand_msgs_py.skeleton import FINGERS


def _errors_mm(profile, truth) -> np.ndarray:
    return np.array([[1000.0 * (profile.links[f][s] - truth.links[f][s]) for s in range(4)] for f in FINGERS])


@pytest.mark.slow
def test_calib_recovers_lengths_with_noise() -> None:
    s = make_synth("user2", noise=0.02, seed=3)
    res = calibrate_frames(s.frames, H, "user2_test")
    e = _errors_mm(res.profile, s.profile)
    assert np.abs(e[:, 1:]).mean() < 1.5, e
    assert np.abs(e[:, 1:]).max() < 4.0, e
    assert np.abs(e[:, 0]).mean() < 4.0, e
    assert res.profile.fit["overlap_mean"] > 0.9
    # The fitted MCP/PIP/DIP land where the true ones are (the wrist frame is estimated too).
    kp_true = HandKinematics(s.profile).keypoints(s.motion.q[0], s.motion.wrist[0])[0]
    kp_est = HandKinematics(res.profile).keypoints(res.q_open, res.wrist)[0]
    finger_kp = list(range(1, 21))
    assert np.abs(kp_true[finger_kp] - kp_est[finger_kp]).max() < 0.006


def test_calib_inscribed_radius_of_a_hull_cross_section() -> None:
    """A round phalanx of radius r: its hull cross-section is the polygon of the cameras' tangent strips (here an
    octagon, 8 views, and a square, 2 views: corners at 1.08 r and 1.41 r); the estimator gives r back for both
    (within 1.5 voxels: its 2-98 % percentiles trim the outermost row of a face), the old 90th-percentile outer
    radius not for the square; too few points are refused."""
    from hand_calib.errors import CalibInputError
    from hand_calib.fit import inscribed_radius

    r, h = 0.008, 0.0005
    g = np.stack(np.meshgrid(np.arange(-0.012, 0.012, h), np.arange(-0.012, 0.012, h)), -1).reshape(-1, 2) + h / 2
    for views in (8, 2):
        ang = np.arange(views) * np.pi / views
        normals = np.stack([np.cos(ang), np.sin(ang)], 1)
        sec = g[np.all(np.abs(g @ normals.T) <= r, axis=1)]           # the polygon circumscribing the circle
        assert abs(inscribed_radius(sec, h) - r) < 1.5 * h, views
    assert np.percentile(np.linalg.norm(sec, axis=1), 90) > r + 1.5 * h   # the old, outer estimate: too big
    with pytest.raises(CalibInputError, match="cross-section"):
        inscribed_radius(sec[:2], h)


@pytest.mark.slow
def test_calib_phases_are_detected(synth_user2, calib_user2) -> None:
    res = calib_user2
    mv = res.tracker.moving_frames()
    t = synth_user2.motion.t
    for d in ("index", "middle", "ring", "pinky", "thumb"):
        lo, hi = synth_user2.motion.segment(d)
        times = t[mv[d]]
        assert len(times) >= 4
        assert np.all((times >= lo - 1e-9) & (times <= hi + 1e-9)), (d, times, lo, hi)
    assert res.tracker.hold_frames >= 6  # 1 s hold at 6 fps: 7 frames


@pytest.mark.slow
@pytest.mark.parametrize("scale", [0.8, 1.2])
def test_calib_converges_from_perturbed_start(synth_user2, scale: float) -> None:
    res = calibrate_frames(synth_user2.frames, H, "perturbed", scale_lengths=scale)
    e = _errors_mm(res.profile, synth_user2.profile)
    assert np.abs(e[:, 1:]).mean() < 1.5, e
    assert np.abs(e[:, 1:]).max() < 4.0, e


@pytest.mark.slow
def test_calib_surface_moves_with_links(calib_user2) -> None:
    res = calib_user2
    surf = res.profile.surface
    assert surf is not None and len(surf.points) > 1000
    kin = HandKinematics(res.profile)
    # At the open pose the stored surface reproduces the open hull's voxels (on a true volume the motion refutes
    # almost none of them: only a few at the joints may be carved away).
    back = kin.fk(res.q_open[None], res.wrist[None]).points_on_links(surf.link, surf.points)[0]
    open_keys = {tuple(k) for k in np.floor(res.hand.open_points / H).astype(int).tolist()}
    back_keys = {tuple(k) for k in np.floor(back / H + 1e-6).astype(int).tolist()}
    assert back_keys <= open_keys
    assert len(back_keys) >= 0.97 * len(open_keys)
    assert res.profile.fit["phantom_voxels_removed"] == len(open_keys) - len(back_keys)
    # Every finger phalanx and the palm own voxels.
    counts = np.bincount(surf.link, minlength=20)
    assert counts[0] > 0 and np.all(counts[[2, 3, 4, 6, 7, 8, 10, 11, 12, 14, 15, 16]] > 20)
    # Provenance and scores are filled in.
    assert res.profile.provenance["software_version"] and res.profile.fit["fingers"]["index"]["frames_used"] >= 4


def test_calib_config_rejects_bad_values() -> None:
    import pytest as _pytest

    from hand_calib.errors import CalibConfigError
    for bad in ({"min_frames": 1}, {"open_iou": 1.5}, {"model": "brute"}, {"workspace_size": (0.1, -1, 0.1)},
                {"nonsense": 1}):
        with _pytest.raises(CalibConfigError):
            CalibConfig.from_mapping(bad)
