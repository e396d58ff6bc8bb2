"""Scoring core against hand-computed values: stamp matching, joint MAE, wrist errors, thesis Eq. 3.4/3.5,
calibration link errors, latency stages, drops, and the report writer."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hand_eval.errors import MetricsError
from hand_eval.metrics import (
    dropped_sets,
    held_by_reason,
    joint_errors,
    link_errors,
    match_stamps,
    percentile_stats,
    silhouette_and_xor,
    stage_latencies,
    stamp_chain,
    wrist_errors,
)
from hand_msgs_py.transforms import make_transform, rpy_to_matrix


def test_match_stamps_nearest_within_tolerance() -> None:
    ie, ig = match_stamps([100, 205, 330, 900], [300, 100, 200], tol_ns=10)
    assert ie.tolist() == [0, 1] and ig.tolist() == [1, 2]
    ie, ig = match_stamps([], [1, 2])
    assert len(ie) == 0 and len(ig) == 0


def test_joint_mae_wraps_angles_and_ignores_unmatched() -> None:
    dt = 33_333_333
    gt_t = np.array([0, 1, 2]) * dt
    gt = np.array([[0.0, 0.0], [0.1, math.pi - 0.05], [0.2, 0.0]])
    est_t = np.array([1, 2, 5]) * dt  # frame 5 has no ground truth
    est = np.array([[0.2, -math.pi + 0.05], [0.2, 0.3], [9.0, 9.0]])
    je = joint_errors(est_t, est, gt_t, gt, ["a", "b"])
    # @10: |0.2 - 0.1| = 0.1 and wrap(-pi + 0.05 - (pi - 0.05)) = 0.1; @20: 0 and 0.3
    assert je.mae == pytest.approx([0.05, 0.2])
    assert je.stamps.tolist() == [dt, 2 * dt]
    e2 = joint_errors([0], [[-math.pi + 0.01]], [0], [[math.pi - 0.01]], ["w"])
    assert e2.mae[0] == pytest.approx(0.02)  # wrapped, not 2 pi - 0.02
    with pytest.raises(MetricsError, match="no estimate shares a capture stamp"):
        joint_errors([5 * dt], [[0.0, 0.0]], [50 * dt], [[0.0, 0.0]], ["a", "b"])
    with pytest.raises(MetricsError, match="must be"):
        joint_errors([0], [[0.0]], [0], [[0.0, 0.0]], ["a", "b"])


def test_wrist_errors_translation_and_rpy() -> None:
    gt = make_transform(rpy_to_matrix([0.1, -0.2, 0.3]), [0.0, 0.0, 0.1])
    est = make_transform(rpy_to_matrix([0.15, -0.2, 0.25]), [0.003, 0.004, 0.1])
    we = wrist_errors([7], est[None], [7], gt[None])
    assert we.trans_err[0] == pytest.approx(0.005)
    assert we.rpy_mae == pytest.approx([0.05, 0.0, 0.05], abs=1e-9)


def test_silhouette_and_xor_thesis_equations() -> None:
    inp = np.zeros((10, 10), np.uint8)
    inp[0:4, 0:5] = 255  # 20 px
    est = np.zeros((10, 10), np.uint8)
    est[0:4, 2:7] = 255  # overlaps 12 px, 8 extra, misses 8
    a, x = silhouette_and_xor(est, inp)
    assert a == pytest.approx(12 / 20)
    assert x == pytest.approx((8 + 8) / 20 / 2)
    assert silhouette_and_xor(inp, inp) == (1.0, 0.0)
    assert silhouette_and_xor(np.zeros_like(inp), inp) == (0.0, 0.5)  # no overlap: XOR/2 = 50 %
    disjoint = np.zeros_like(inp)
    disjoint[6:10, 0:5] = 255
    assert silhouette_and_xor(disjoint, inp) == (0.0, 1.0)  # worst case: 200 % / 2
    assert all(math.isnan(v) for v in silhouette_and_xor(inp, np.zeros_like(inp)))
    with pytest.raises(MetricsError, match="shapes differ"):
        silhouette_and_xor(inp, inp[:5])


def test_link_errors_latency_and_drops() -> None:
    assert link_errors({"a": 0.05, "b": 0.02}, {"a": 0.052, "c": 1.0}) == {"a": pytest.approx(0.002)}
    with pytest.raises(MetricsError):
        link_errors({"x": 1.0}, {"y": 1.0})
    sent = {1: 10.0, 2: 11.0, 3: 12.0}
    stages = {"carve": {1: 10.010, 2: 11.020, 3: 12.030}, "track": {1: 10.050, 2: 11.040}}
    lat = stage_latencies(sent, stages, ["carve", "track"])
    assert lat["carve"]["median"] == pytest.approx(20.0) and lat["carve"]["n"] == 3
    assert lat["track"]["median"] == pytest.approx(30.0)  # (40 + 20) / 2
    assert lat["end_to_end"]["median"] == pytest.approx(45.0) and lat["end_to_end"]["n"] == 2
    assert dropped_sets([1, 2, 3], [1, 3]) == [2]
    assert percentile_stats([])["n"] == 0 and math.isnan(percentile_stats([])["median"])


def test_report_files_are_written(tmp_path: Path) -> None:
    from hand_eval.report import plot_mae, summary_text, write_report

    je = joint_errors([0, 1], [[0.1], [0.2]], [0, 1], [[0.0], [0.0]], ["index_pip"])
    m = {"bag": "b", "sets_sent": 2, "joint_mae_deg": {"index_pip": 8.59}, "joint_mae_deg_mean": 8.59,
         "latency_ms": {"end_to_end": percentile_stats([0.01, 0.02])}, "check": ["x = 3 misses max 2"]}
    paths = write_report(tmp_path, m, {"joint_mae": plot_mae(je)})
    html = paths["html"].read_text()
    assert "data:image/png;base64," in html and "index_pip" in html and "misses max 2" in html
    assert json.loads(paths["json"].read_text())["joint_mae_deg_mean"] == 8.59
    assert "![joint_mae](plots/joint_mae.png)" in paths["md"].read_text()
    assert "8.6" in summary_text([m])


def test_stamp_chain_links_outputs_by_stamp_not_by_arrival_order() -> None:
    """An observer takes each topic on its own reader: a command may be taken a millisecond before the estimate that
    caused it (set 2), a 900 kB cloud after its estimate (set 4).  The stamp links them; arrival order is no
    evidence (ordering by arrival counted such sets as held: 18-36 of 151 in a lock-step hand-eval replay)."""
    vox = {1: [10.0], 2: [20.0], 4: [40.3]}
    js = {1: [10.5], 2: [20.7], 3: [30.0], 4: [40.2]}   # 3: no voxels -> not linked
    cmd = {1: [10.6, 10.9], 2: [20.69], 4: [40.21]}
    carve, track, retarget = stamp_chain([vox, js, cmd])
    assert carve == {1: 10.0, 2: 20.0, 4: 40.3}
    assert track == {1: 10.5, 2: 20.7, 4: 40.2}
    assert retarget == {1: 10.6, 2: 20.69, 4: 40.21}
    assert stamp_chain([{}, js]) == [{}, {}]
    lat = stage_latencies({1: 10.0, 2: 19.9, 4: 40.0}, {"track": track, "retarget": retarget}, ["track", "retarget"])
    assert lat["retarget"]["n"] == 3 and min(lat["retarget"]["median"], lat["retarget"]["max"]) >= 0.0
    assert held_by_reason({"held": "3", "held.late": "2", "held.tracking_lost": "1", "valid": "9"}) == {
        "late": 2, "tracking_lost": 1}
