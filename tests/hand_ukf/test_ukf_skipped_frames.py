"""Skipped frames: a busy graph drops stale sets, so the tracker sees gaps of up to a few frame periods.  The UKF
takes the longer time step: against the same motion without drops the estimate stays close, accuracy against the
ground truth stays the same, and nothing resets."""

from __future__ import annotations

import numpy as np
import pytest

from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.voxels import VoxelCloud
from hand_ukf.config import TrackerConfig
from hand_ukf.tracker import Tracker

hand_sim = pytest.importorskip("hand_sim")
from hand_sim.motions import motion_by_name  # noqa: E402
from hand_sim.primitives import voxelize  # noqa: E402
from hand_sim.rig import default_rig  # noqa: E402

PROFILE = builtin_profile("user1")
VOX = 0.002
N = 60
#: kept (1) / dropped (0) frames after the first: single drops, pairs and a run of three (100 ms at 30 Hz),
#: what a stage that is busy for one to three frame periods leaves of its input
PATTERN = [1, 0, 1, 1, 0, 0, 1, 1, 1, 0, 0, 0, 1, 0, 1, 1, 0, 1]


def _run(clouds: list[np.ndarray], m, keep: list[int]) -> tuple[Tracker, dict[int, object]]:
    tr = Tracker(PROFILE, TrackerConfig(), default_rig())
    out = {}
    for i in keep:
        est = tr.step(int(round(m.t[i] * 1e9)), VoxelCloud.from_sizes(clouds[i], VOX))
        assert est is not None and np.all(np.isfinite(est.q)) and np.all(np.isfinite(est.wrist))
        out[i] = est
    return tr, out


def test_dropped_frames_track_like_the_full_stream() -> None:
    m = motion_by_name("a", fps=30.0)
    clouds = [voxelize(PROFILE, m.q[i], m.wrist[i], VOX) for i in range(N)]
    keep = [0] + [i for i in range(1, N) if PATTERN[(i - 1) % len(PATTERN)]]
    assert N - len(keep) >= 20
    full_tr, full = _run(clouds, m, list(range(N)))
    drop_tr, dropped = _run(clouds, m, keep)
    assert full_tr.counters.resets == drop_tr.counters.resets == 0
    assert drop_tr.counters.predict_only == 0 and drop_tr.counters.stale_stamps == 0
    lay = full_tr.layout
    j = lay.j_idx
    late = [i for i in keep if i >= 15]                            # after both have converged from the start
    gap_deg = [np.rad2deg(np.abs(dropped[i].q[j] - full[i].q[j]).mean()) for i in late]
    gap_mm = [1e3 * np.linalg.norm(dropped[i].wrist[:3] - full[i].wrist[:3]) for i in late]
    assert np.mean(gap_deg) < 2.5 and np.max(gap_deg) < 6.0, np.round(gap_deg, 1)
    assert np.mean(gap_mm) < 3.0 and np.max(gap_mm) < 8.0, np.round(gap_mm, 1)
    err_full = np.mean([np.rad2deg(np.abs(full[i].q[j] - m.q[i, j]).mean()) for i in late])
    err_drop = np.mean([np.rad2deg(np.abs(dropped[i].q[j] - m.q[i, j]).mean()) for i in late])
    assert err_drop < err_full + 1.0, (err_full, err_drop)
