"""hand-eval end to end over real DDS with a stand-in graph: --check passes on a good graph and fails, naming the
metric, on a deliberately broken one; thresholds parsing; report files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hand_eval.cli import check_metrics, load_thresholds
from hand_eval.errors import ThresholdsError

FAKE = str(Path(__file__).with_name("eval_fake_graph.py"))
CHECK = Path(__file__).resolve().parents[2] / "src" / "hand_eval" / "config" / "check_sample.yaml"


@pytest.fixture(scope="module")
def sample_bag(tmp_path_factory) -> Path:
    from hand_msgs_py.profile import builtin_profile
    from hand_sim.bag import write_sim_bag
    from hand_sim.motions import motion_a
    from hand_sim.rig import default_rig

    path = tmp_path_factory.mktemp("eval") / "sample_a"
    write_sim_bag(path, builtin_profile("user1"), default_rig(4, 96, 72), motion_a(fps=10, duration=1.0))
    return path


def hand_eval(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hand_eval.cli", *args, "--no-progress", "--startup-timeout", "30"],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.node
def test_eval_good_graph_passes_check(sample_bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "good"
    res = hand_eval(str(sample_bag), "--nodes", "", "--exec", f"fake={sys.executable} {FAKE} {sample_bag}",
                    "--profile", "user1", "-o", str(out), "--check", str(CHECK))
    assert res.returncode == 0, res.stderr + res.stdout
    m = json.loads((out / "metrics.json").read_text())
    assert m["sets_sent"] == m["sets_in_bag"] == 11 and m["frames_dropped"] == 0
    assert m["joint_mae_deg_mean"] < 1e-6 and m["silhouette_and_mean"] > 0.99 and m["silhouette_xor_mean"] < 0.01
    assert m["latency_ms"]["end_to_end"]["n"] == 11 and m["resets"] == 1
    html = (out / "report.html").read_text()
    assert "data:image/png;base64," in html and "Per-joint mean absolute error" in html
    assert (out / "report.md").exists() and (out / "plots" / "joint_mae.png").exists()
    from hand_msgs_py.bagio import BagReader, verify_checksums

    verify_checksums(out / "replay")
    with BagReader(out / "replay") as rec:
        counts = rec.message_counts
    for topic in ("/hand/cam0/image_raw", "/hand/voxels", "/hand/joint_states", "/robot_hand/joint_commands",
                  "/tf_static", "/hand/cam0/pose"):
        assert counts.get(topic, 0) >= 1, topic
    assert "sample_a" in res.stdout  # the summary table row


@pytest.mark.node
def test_eval_broken_graph_fails_check_naming_metrics(sample_bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "broken"
    res = hand_eval(str(sample_bag), "--nodes", "", "--exec",
                    f"fake={sys.executable} {FAKE} {sample_bag} --bias-deg 25 --drop-every 3",
                    "--profile", "user1", "-o", str(out), "--check", str(CHECK), "--lockstep-timeout", "0.4",
                    "--lockstep-warmup", "0.4")
    assert res.returncode == 6, res.stderr
    assert "joint_mae_deg_mean" in res.stderr and "frames_dropped" in res.stderr
    assert "Traceback" not in res.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["frames_dropped"] == 4 and m["lockstep_timeouts"] == 4
    assert abs(m["joint_mae_deg_mean"] - 25.0) < 0.01


def test_thresholds_parse_and_check(tmp_path: Path) -> None:
    t = load_thresholds(CHECK)
    assert t["frames_dropped"] == ("max", 0.0)
    m = {"joint_mae_deg_mean": 3.0, "latency_ms": {"end_to_end": {"p95": 80.0}}, "x": float("nan")}
    assert check_metrics(m, {"joint_mae_deg_mean": ("max", 5.0)}) == []
    fails = check_metrics(m, {"joint_mae_deg_mean": ("max", 2.0), "latency_ms.end_to_end.p95": ("max", 50.0),
                              "x": ("min", 0.0), "missing": ("max", 1.0)})
    assert len(fails) == 4 and fails[0].startswith("joint_mae_deg_mean = 3 misses max 2")
    bad = tmp_path / "bad.yaml"
    bad.write_text("joint_mae_deg_mean: {below: 3}\n")
    with pytest.raises(ThresholdsError, match="exactly one of max: or min:"):
        load_thresholds(bad)
    bad.write_text("joint_mae_deg_mean: {max: lots}\n")
    with pytest.raises(ThresholdsError, match="not a number"):
        load_thresholds(bad)


def test_calibration_link_errors_against_bag_truth(sample_bag: Path) -> None:
    """Table 3.2 errors: the bag's own profile scores 0; another user's hand scores its real length differences."""
    from hand_eval.cli import calibration_errors
    from hand_msgs_py.profile import builtin_profile

    same = calibration_errors(builtin_profile("user1"), sample_bag)
    assert same["max"] < 1e-6 and "index_proximal" in same
    other = calibration_errors(builtin_profile("user2"), sample_bag)
    assert other["index_proximal"] == pytest.approx(51.5 - 36.5, abs=1e-6)  # thesis Table C.1, mm
    assert other["mean"] > 1.0
