"""hand_lab.compare: a short compare run produces every table, plot and the JSON line; the generic model renders at
its expected dimensions."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hand_lab import compare as cmp
from hand_lab.baselines.generic import GIRTH_SCALE, generic_profile
from hand_msgs_py.camera import Camera, Intrinsics, Rig
from hand_msgs_py.skeleton import N_JOINTS

BAG = Path(__file__).resolve().parents[2] / "bags" / "user1_motion_a"
PNG = b"\x89PNG\r\n\x1a\n"


def test_generic_model_renders_with_expected_dimensions() -> None:
    """Seen from straight above (orthographic-like, 1.5 m away), the quadric hand's image spans the model's length
    from the palm ellipsoid's proximal end to the middle fingertip ellipsoid, and the palm ellipsoid's breadth."""
    prof = generic_profile()
    f, dist = 1500.0, 1.5
    intr = Intrinsics(400, 400, np.array([[f, 0, 199.5], [0, f, 199.5], [0, 0, 1.0]]), np.zeros(5))
    cam = Camera.look_at("cam0", intr, eye=(0.08, 0.0, dist), target=(0.08, 0.0, 0.0), up=(1.0, 0.0, 0.0))
    masks = cmp.QuadricRenderer(Rig((cam,)), prof).render(np.zeros(N_JOINTS), np.zeros(6))
    ys, xs = np.nonzero(masks[0])
    assert len(ys) > 1000
    px_per_m = f / dist
    palm_start = 0.05 * prof.palm.length
    mid = [prof.link_length(f"middle_{s}") for s in ("proximal", "middle", "distal")]
    tip = prof.palm.cmc["middle"][0] + prof.links["middle"][0] + sum(mid) \
        + 0.3 * prof.link_radius("middle_distal") * GIRTH_SCALE
    extent_rows = ys.max() - ys.min() + 1
    extent_cols = xs.max() - xs.min() + 1
    along, across = max(extent_rows, extent_cols), min(extent_rows, extent_cols)
    assert abs(along - (tip - palm_start) * px_per_m) <= 0.03 * (tip - palm_start) * px_per_m + 2
    assert across >= 0.95 * prof.palm.width * px_per_m - 2          # at least the palm ellipsoid's breadth


@pytest.mark.slow
@pytest.mark.skipif(not BAG.is_dir(), reason="bundled bag bags/user1_motion_a missing")
def test_compare_run_produces_every_table_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = cmp.main([str(BAG), "--frames", "5", "--sil-stride", "2", "-o", str(tmp_path), "--json", "--quiet"])
    out = capsys.readouterr().out
    assert code == 0
    lines = out.strip().splitlines()
    summary = json.loads(lines[-1])
    for key in ("and_pct_calibrated_ukf", "and_pct_generic_ukf", "joint_mae_deg_calibrated_ukf",
                "joint_mae_deg_calibrated_force", "joint_mae_deg_generic_ukf", "joint_mae_deg_generic_force",
                "and_pct_calibrated_force", "and_pct_generic_force", "and_pct_generic_ukf_voxel",
                "ms_per_frame_calibrated_ukf", "ms_per_frame_calibrated_force"):
        assert isinstance(summary[key], float) and math.isfinite(summary[key]), key
    assert 0.0 <= summary["and_pct_calibrated_ukf"] <= 100.0
    assert summary["and_pct_virtual"] > 95.0               # the truth pose rendered with the true shape
    assert summary["frames"] == 5
    md = (tmp_path / "compare.md").read_text()
    for title in ("Table 3.4", "Per-joint mean absolute error", "time per frame", "Fig. 4.12"):
        assert title in md
    for view in range(1, 9):
        assert f"View {view} (cam{view - 1})" in md
    for col in ("Cal+UKF AND", "Uncal-Q+UKF AND", "Uncal-V+UKF AND", "Cal+force AND", "Uncal-Q+force XOR"):
        assert col in md
    assert "index_pip" in md and "thumb_ip" in md
    for png in ("index_pip.png", "and_xor.png"):
        data = (tmp_path / png).read_bytes()
        assert data.startswith(PNG) and len(data) > 2000
    detail = json.loads((tmp_path / "compare.json").read_text())
    assert detail["bags"][0]["frames"] == 5
    assert len(detail["bags"][0]["joint_mae_deg"]["calibrated_force"]) == 16


def test_compare_bad_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cmp.main([str(tmp_path / "nope"), "-o", str(tmp_path)]) == 2
    assert "do not exist" in capsys.readouterr().err
    assert cmp.main([str(tmp_path), "--frames", "1"]) == 2


@pytest.mark.slow
def test_console_script_front_door(tmp_path: Path) -> None:
    """``hand-lab-compare`` is the same entry point (same options, same exit codes)."""
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", "hand_lab.compare", str(tmp_path / "nope"), "-o", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "do not exist" in res.stderr and "hand-lab-compare" in res.stderr
