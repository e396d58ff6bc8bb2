"""Every stage benchmark runs as ``python -m hand_lab.bench.<stage>`` and prints its JSON object as the last line,
with exactly the keys the benchmark report reads (short runs: the numbers are not checked here)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BAGS = REPO / "bags"

KEYS = {
    "msgs": {"fk_poses_per_s", "batch"},
    "sim": {"primitives_ms", "render_ms_per_frame_8cam", "render_only_ms_8cam", "render_ms_per_frame_4cam",
            "render_noisy_ms_8cam", "render_color_ms_8cam", "voxelize_ms_2mm", "bag_write_ms_per_frame_8cam",
            "bag_kb_per_frame_8cam"},
    "carver": {"source", "cameras", "image", "leaf_mm", "grid", "voxels", "octants_tested", "carve_sets_per_s",
               "carve_sets_per_cpu_s", "pipeline_sets_per_s", "pipeline_sets_per_cpu_s", "carve_peak_traced_mib",
               "peak_rss_mib", "iou_vs_dense", "dense_s_per_set", "loadavg_1min", "cpus", "iou_vs_open3d",
               "speedup_vs_open3d"},
    "calib": {"finger_link_mae_mm", "finger_link_max_mm", "metacarpal_mae_mm", "and_pct", "xor_pct", "girth_mae_mm",
              "girth_max_mm", "seconds_per_user", "bands_pct", "model", "rate_hz", "per_user"},
    "ukf": {"update_ms_median", "update_ms_p95", "speedup_vs_filterpy", "n_state", "n_obs", "joint_mae_deg",
            "joint_p95_deg", "rot_mae_deg", "trans_mae_mm", "resets", "joint_mae_deg_noisy",
            "joint_mae_deg_thesis_obs", "joint_p95_deg_thesis_obs", "joint_mae_deg_voxel_obs",
            "joint_p95_deg_voxel_obs", "update_ms_median_voxel_obs", "thesis_dof_ms_median", "thesis_dof_ms_p95",
            "thesis_dof_joint_mae_deg", "child_joint_mae_deg", "child_joint_p95_deg", "child_rot_mae_deg",
            "child_trans_mae_mm", "true_volume_joint_mae_deg", "true_volume_true_model_joint_mae_deg",
            "true_volume_true_model_joint_p95_deg", "true_volume_true_model_rot_mae_deg",
            "true_volume_true_model_trans_mae_mm", "true_volume_true_model_joint_mae_deg_thesis_obs", "model",
            "fast_wrist_joint_mae_deg", "fast_wrist_joint_p95_deg", "fast_wrist_resets", "fast_wrist_rot_mae_deg",
            "fast_wrist_trans_mae_mm", "fast_wrist_undetected_loss_frames", "joint_err_within_2sigma_pct",
            "undetected_loss_frames"},
    "retarget": {"joint_map_ms", "vector_ms", "fingertip_err_mm", "joint_map_cpu_ms", "vector_cpu_ms",
                 "vector_p90_ms", "vector_scipy_ms", "fingertip_err_scipy_mm", "fingertip_err_all_mm",
                 "fingertip_err_joint_map_mm", "fingertip_err_p95_mm", "reachable_share", "at_limit_share_joint_map",
                 "at_limit_share_vector", "accel_rad_s2", "accel_rad_s2_unfiltered", "accel_rad_s2_lagfree_2hz",
                 "filter_latency_ms_per_hand",
                 "real_hands_loaded", "real_hands_failed", "real_hands_tip_err_mm_median", "limit_violations",
                 "accel_rad_s2_mean", "filter_latency_ms", "tip_err_mm_shadow_hand", "tip_err_mm_adroit_hand",
                 "tip_err_mm_f5d6_right", "tip_err_mm_f5d6_left", "tip_err_mm_allegro_hand", "tip_err_mm_leap_hand",
                 "tip_err_mm_ability_hand", "tip_err_mm_inspire_hand", "tip_err_mm_schunk_svh_hand",
                 "tip_err_mm_fourier_hand", "tip_err_mm_fourier_hand_6dof", "tip_err_mm_allegro_hand_left",
                 "tip_err_mm_fourier_hand_left"},
    "rig": {"reproj_rms_px", "cam_pos_err_mm", "cam_rot_err_deg", "focal_err_pct", "seconds", "cam_pos_err_mm_max",
            "cam_rot_err_deg_max", "focal_err_pct_max", "render_seconds", "cameras", "views"},
    "graph": {"dds_profile", "e2e_sets_per_s", "e2e_sets_per_s_strict_lockstep", "latency_ms_median",
              "latency_ms_p95", "dropped_at_30hz", "transport_sets_per_s", "runs"},
}
#: the carver benchmark's open3d comparison adds these two
CARVER_OPEN3D = {"ours_inside_open3d", "open3d_s_per_set"}


def bench(stage: str, *args: str, timeout: float = 300.0) -> dict:
    """Run one benchmark as a module; its last stdout line, parsed."""
    res = subprocess.run([sys.executable, "-m", f"hand_lab.bench.{stage}", *args], capture_output=True, text=True,
                         timeout=timeout, cwd=REPO)
    assert res.returncode == 0, res.stderr[-3000:]
    lines = res.stdout.strip().splitlines()
    assert len(lines) > 1, "a table or notes come before the JSON line"
    return json.loads(lines[-1])


def test_msgs_bench() -> None:
    out = bench("msgs", "--seconds", "0.05")
    assert set(out) == KEYS["msgs"] and out["batch"] == 133 and out["fk_poses_per_s"] > 0


@pytest.mark.slow
def test_sim_bench() -> None:
    out = bench("sim", "--frames", "5")
    assert set(out) == KEYS["sim"] and out["render_ms_per_frame_8cam"] > 0


@pytest.mark.slow
def test_carver_bench() -> None:
    out = bench("carver", "--sets", "2", "--min-time", "0.1", "--width", "320", "--height", "240", "--no-open3d")
    assert set(out) == KEYS["carver"] and out["iou_vs_open3d"] is None
    assert out["iou_vs_dense"] > 0.99 and out["source"].startswith("hand_sim")


@pytest.mark.slow
def test_carver_bench_with_open3d() -> None:
    out = bench("carver", "--sets", "1", "--min-time", "0.1", "--width", "320", "--height", "240")
    assert set(out) == KEYS["carver"] | CARVER_OPEN3D and out["ours_inside_open3d"] > 0.99


@pytest.mark.slow
def test_rig_bench() -> None:
    out = bench("rig", "--views", "30")
    assert set(out) == KEYS["rig"] and out["cameras"] == 8 and out["views"] == 30


@pytest.mark.slow
@pytest.mark.skipif(not (BAGS / "user1_calib").is_dir(), reason="sample bags not generated (make bags)")
def test_calib_bench() -> None:
    out = bench("calib", "--users", "user1", "--score-frames", "2")
    assert set(out) == KEYS["calib"] and set(out["per_user"]) == {"user1"}
    assert out["finger_link_mae_mm"] < 5.0


@pytest.mark.slow
def test_ukf_bench() -> None:
    out = bench("ukf", "--frames", "8", "--motions", "a", "--filterpy-frames", "2", timeout=600)
    assert set(out) == KEYS["ukf"] and out["n_state"] == 66 and out["speedup_vs_filterpy"] > 1


def test_retarget_bench_keys() -> None:
    out = bench("retarget", "--hands", "five_finger", "--duration", "1.0", "--fps", "15", "--samples", "20000",
                "--no-scipy")
    assert set(out) == KEYS["retarget"]


@pytest.mark.node
@pytest.mark.skipif(not (BAGS / "user1_motion_a").is_dir(), reason="sample bags not generated (make bags)")
def test_graph_bench_transport() -> None:
    """The transport run: the bag into a sink process, in lock-step, through the shared replay session."""
    out = bench("graph", "--runs", "transport", "--startup-timeout", "60")
    assert set(out) == KEYS["graph"]
    run = out["runs"]["transport"]
    assert run["sets"] == 151 and run["answered"] >= 150 and out["transport_sets_per_s"] > 0
