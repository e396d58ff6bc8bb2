"""Rig calibration: round trip on rendered board views, and every error case."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hand_rig.calibrate import CalibOptions, calibrate_rig, rodrigues, rotvec, world_from_board_pose
from hand_rig.charuco import BoardSpec, Detection, detect_views
from hand_rig.errors import CameraNeverSawBoardError, DetectionError, TooFewCornersError, ViewGraphError
from hand_rig.render import (
    BoardRenderer,
    add_corner_noise,
    ideal_detections,
    render_views,
    rig_errors,
    ring_rig,
    simulate_views,
)

SPEC = BoardSpec(10, 8, 0.03, 0.018)
DIST = [-0.12, 0.06, 0.001, -0.0008, 0.0]


def _names_sizes(rig):
    return [c.name for c in rig.cameras], [(c.intrinsics.width, c.intrinsics.height) for c in rig.cameras]


@pytest.fixture(scope="module")
def small_sim():
    """4-camera rig, exact corner projections of 40 random board poses (no images: fast error-case inputs)."""
    rig = ring_rig(4, elevations_deg=(25.0, 45.0))
    sim = simulate_views(rig, SPEC, 40, np.random.default_rng(3))
    return rig, sim, ideal_detections(sim, 0.3, np.random.default_rng(4))


def test_rodrigues_matches_opencv() -> None:
    rv = np.random.default_rng(0).normal(size=(20, 3))
    rv[0] = 0.0
    rv[1] = 1e-10
    for r, m in zip(rv, rodrigues(rv)):
        np.testing.assert_allclose(rotvec(m), r, atol=1e-9)


@pytest.mark.slow
def test_round_trip_rendered_views() -> None:
    """Rendered + detected board views with 0.5 px corner noise give back the simulated rig within the targets.

    Ground truth is expressed in the calibration's world: the board's first pose (z out of the printed face).
    """
    rig = ring_rig(4, elevations_deg=(25.0, 45.0), distortion=DIST)
    rng = np.random.default_rng(0)
    sim = simulate_views(rig, SPEC, 100, rng)
    t0 = time.perf_counter()
    views = [{c: add_corner_noise(d, 0.5, rng) for c, d in obs.items()}
             for obs in detect_views(SPEC, render_views(sim, BoardRenderer(SPEC), only_seen=True))]
    cal = calibrate_rig(SPEC, *_names_sizes(rig), views, CalibOptions())
    elapsed = time.perf_counter() - t0
    first = next(v for v, p in enumerate(cal.board_poses) if p is not None)
    err = rig_errors(cal.rig, rig, world_from_board_pose(sim.poses[first]))
    assert cal.rms_px <= 0.5
    # Targets on the mean over cameras (the benchmark's JSON); the worst camera within the position and focal
    # targets too, and within twice the orientation target (4 cameras see fewer views each than the 8-camera rig).
    assert err.pos_mm.mean() <= 2.0 and err.pos_mm.max() <= 2.0, err.pos_mm
    assert err.rot_deg.mean() <= 0.2 and err.rot_deg.max() <= 0.4, err.rot_deg
    assert err.focal_pct.mean() <= 0.5 and err.focal_pct.max() <= 0.5, err.focal_pct
    assert elapsed <= 60.0
    for c, g in zip(cal.rig.cameras, rig.cameras):
        np.testing.assert_allclose(c.intrinsics.D[:2], g.intrinsics.D[:2], atol=0.03)
    rep = cal.report()
    assert [c["name"] for c in rep["cameras"]] == ["cam0", "cam1", "cam2", "cam3"]
    assert all(c["views"] >= 4 and c["rms_px"] < 0.6 for c in rep["cameras"])
    assert np.all(np.diag(cal.shared_views) > 0)


def test_world_fixed_to_a_camera(small_sim) -> None:
    rig, _sim, views = small_sim
    cal = calibrate_rig(SPEC, *_names_sizes(rig), views, CalibOptions(world="cam2"))
    np.testing.assert_allclose(cal.rig.by_name("cam2").T_world_cam, np.eye(4), atol=1e-9)
    err = rig_errors(cal.rig, rig, np.linalg.inv(rig.by_name("cam2").T_world_cam))
    assert err.pos_mm.max() < 3.0 and err.rot_deg.max() < 0.5


def test_camera_that_never_saw_the_board(small_sim) -> None:
    rig, _, views = small_sim
    blind = [{c: d for c, d in obs.items() if c != 2} for obs in views]
    with pytest.raises(CameraNeverSawBoardError, match=r"\['cam2'\] never saw the board"):
        calibrate_rig(SPEC, *_names_sizes(rig), blind)


def test_too_few_corners(small_sim) -> None:
    rig, _, views = small_sim
    few = [{c: (Detection(d.ids[:5], d.corners[:5]) if c == 1 else d) for c, d in obs.items()} for obs in views]
    with pytest.raises(TooFewCornersError, match=r"cam1: only 0 view\(s\) with >= 8 non-collinear corners"):
        calibrate_rig(SPEC, *_names_sizes(rig), few)


def test_disconnected_view_graph(small_sim) -> None:
    rig, _, views = small_sim
    groups = ({0, 1}, {2, 3})
    split = []
    for obs in views:
        keep = max(groups, key=lambda g: len(g & set(obs)))
        split.append({c: d for c, d in obs.items() if c in keep})
    with pytest.raises(ViewGraphError, match=r"disconnected: camera groups \[\['cam0', 'cam1'\], \['cam2', 'cam3'\]\]"):
        calibrate_rig(SPEC, *_names_sizes(rig), split)


def test_detections_from_another_board(small_sim) -> None:
    rig, _, views = small_sim
    with pytest.raises(DetectionError, match=r"corner id .* is not on the 5x4 board"):
        calibrate_rig(BoardSpec(5, 4, 0.03, 0.02), *_names_sizes(rig), views)


def test_bad_options() -> None:
    with pytest.raises(ValueError, match="min_corners"):
        CalibOptions(min_corners=3)
    with pytest.raises(ValueError, match="loss"):
        CalibOptions(loss="l2")
