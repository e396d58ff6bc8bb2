"""``python -m hand_lab.bench.graph --realtime --duration 10``: the real-rate runs of the graph benchmark (the bag at
1x, looped, with live stamps, idle and next to a one-core busy loop) print every real-rate key (smoke run: the
figures are not held to targets here, the machine may be shared)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BAG = REPO / "bags" / "user1_motion_a"

def _hogs() -> set[int]:
    """Pids of running processes whose command line is the benchmark's busy loop."""
    out = set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if b"while time.monotonic() < end" in (d / "cmdline").read_bytes():
                    out.add(int(d.name))
            except OSError:
                pass
    return out


RT_KEYS = {"rt_answered_pct", "rt_latency_ms_median", "rt_latency_ms_p95", "rt_latency_ms_p99",
           "rt_latency_slope_ms_per_s", "rt_commands_per_tracked", "rt_loaded_answered_pct",
           "rt_loaded_latency_ms_p95", "cpu_ms_per_set_carver", "cpu_ms_per_set_tracker",
           "cpu_ms_per_set_retargeter", "cpu_ms_per_set_player", "tracker_ms_median"}
EXISTING = {"e2e_sets_per_s", "latency_ms_median", "latency_ms_p95", "dropped_at_30hz"}


@pytest.mark.slow
@pytest.mark.node
@pytest.mark.replay
@pytest.mark.skipif(not BAG.is_dir(), reason="sample bags not generated (make bags)")
def test_graph_bench_realtime_smoke() -> None:
    before = _hogs()
    res = subprocess.run([sys.executable, "-m", "hand_lab.bench.graph", "--realtime", "--duration", "10",
                          "--runs", "real_rate", "--transport", "rle", "--startup-timeout", "60"],
                         capture_output=True, text=True, timeout=400, cwd=REPO)
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert set(out) >= RT_KEYS | EXISTING
    for r in ("rt_idle", "rt_loaded"):
        run = out["runs"][r]
        assert run["sets"] >= 250, run["sets"]            # 10 s at 30 Hz, the 5 s bag looped
        assert run["load_before"] and len(run["load_before"]) == 3
    assert 0 < out["rt_answered_pct"] <= 100 and out["cpu_ms_per_set_carver"] > 0
    assert math.isfinite(out["rt_latency_ms_median"]) and out["rt_transport"] == "rle"
    assert not _hogs() - before, "the busy loop outlived the benchmark"
