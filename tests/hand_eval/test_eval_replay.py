"""The real graph end to end: carver -> tracker -> retargeter as processes, a short stretch of a sample bag replayed
in lock-step over DDS, recorded, scored and checked against config/check_sample.yaml."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BAG = REPO / "bags" / "user1_motion_a"
CHECK = REPO / "src" / "hand_eval" / "config" / "check_sample.yaml"


@pytest.mark.replay
@pytest.mark.node
@pytest.mark.skipif(not BAG.is_dir(), reason="sample bags not generated (make bags)")
def test_real_graph_short_replay_passes_check(tmp_path: Path) -> None:
    out = tmp_path / "replay"
    res = subprocess.run([sys.executable, "-m", "hand_eval.cli", str(BAG), "--profile", "user1", "--duration", "0.5",
                          "-o", str(out), "--check", str(CHECK), "--no-progress", "--startup-timeout", "60"],
                         capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["sets_sent"] == m["sets_in_window"] >= 15
    # every set is answered, the first one included, and scored
    assert m["frames_dropped"] == 0 and m["lockstep_timeouts"] == 0 and m["frames_dropped_at_s"] == []
    assert m["frames_scored"] == m["sets_sent"]
    assert set(m["latency_ms"]) == {"carve", "track", "retarget", "end_to_end"}
    assert m["latency_ms"]["carve"]["median"] > 0 and m["latency_ms"]["track"]["median"] > 0
    assert len([k for k in m["silhouette"] if k.startswith("cam")]) == 8
    assert (out / "report.html").stat().st_size > 10_000
