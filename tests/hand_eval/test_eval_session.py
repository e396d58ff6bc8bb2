"""The replay session shared by hand-eval and the lab's graph benchmark: the overrides a replay gives the graph,
and a process that dies during start-up reported at once."""

from __future__ import annotations

import io
import sys
import time
from pathlib import Path

import pytest

from hand_eval.errors import LaunchError, NodeDiedError
from hand_eval.launcher import NodeSpec
from hand_eval.player import PlayerConfig
from hand_eval.session import ReplaySession, apply_overrides, replay_overrides
from hand_msgs_py.camera import load_rig


def test_replay_overrides_give_the_tracker_the_bags_rig(tmp_path: Path) -> None:
    from hand_sim.rig import default_rig

    rig = default_rig(4, 96, 72)
    sets = replay_overrides(["carver", "tracker", "retargeter"], 4, rig, tmp_path)
    assert "carver.image_qos=reliable" in sets and "tracker.sensor_timeout=30.0" in sets
    assert "carver.num_cameras=4" in sets and "tracker.num_cameras=4" in sets
    assert f"tracker.rig_file={tmp_path / 'rig.yaml'}" in sets
    assert len(load_rig(tmp_path / "rig.yaml")) == 4
    at_rate = replay_overrides(["carver", "tracker"], 4, None, tmp_path / "none", watchdog_off=False)
    assert not any(s.startswith("tracker.sensor_timeout") or "rig_file" in s for s in at_rate)
    assert replay_overrides(["fake"], 4, rig, tmp_path) == []


def test_apply_overrides_appends_ros_parameters() -> None:
    specs = [NodeSpec("tracker", ["tracker", "--ros-args"]), NodeSpec("carver", ["carver", "--ros-args"])]
    apply_overrides(specs, ["tracker.profile=user1", "carver.leaf_size=0.004"])
    assert specs[0].argv[-2:] == ["-p", "profile:=user1"] and specs[1].argv[-2:] == ["-p", "leaf_size:=0.004"]
    with pytest.raises(LaunchError, match="not launched"):
        apply_overrides(specs, ["retargeter.x=1"])
    with pytest.raises(LaunchError, match=r"NODE\.PARAM=VALUE"):
        apply_overrides(specs, ["tracker"])


@pytest.mark.node
def test_a_process_dying_at_start_up_ends_the_wait_at_once(tmp_path: Path) -> None:
    from hand_msgs_py.profile import builtin_profile
    from hand_sim.bag import write_sim_bag
    from hand_sim.motions import motion_a
    from hand_sim.rig import default_rig

    bag = tmp_path / "bag"
    write_sim_bag(bag, builtin_profile("user1"), default_rig(2, 64, 48), motion_a(fps=10, duration=0.3))
    specs = [NodeSpec("tracker", [sys.executable, "-c", "import sys, time; time.sleep(0.5); sys.exit(3)"])]
    session = ReplaySession(bag, specs, PlayerConfig(lockstep=True), io.StringIO(), where=lambda: "see the log",
                            startup_timeout=60.0, shutdown_timeout=1.0)
    t0 = time.monotonic()
    with pytest.raises(NodeDiedError, match=r"'tracker' died during start-up .*; see the log"):
        session.run()
    assert time.monotonic() - t0 < 20.0


@pytest.mark.node
def test_the_first_set_waits_for_a_slow_tracker(tmp_path: Path) -> None:
    """A tracker that subscribes to /hand/voxels seconds after its publishers exist (its estimator being built):
    the session waits for that subscription -- the player's own /hand/voxels probe is not the tracker -- so the
    first set is answered like every other (it used to be carved before the tracker listened, and never
    commanded)."""
    from hand_msgs_py.profile import builtin_profile
    from hand_sim.bag import write_sim_bag
    from hand_sim.motions import motion_a
    from hand_sim.rig import default_rig

    bag = tmp_path / "bag"
    write_sim_bag(bag, builtin_profile("user1"), default_rig(2, 64, 48), motion_a(fps=10, duration=0.3))
    stub = str(Path(__file__).with_name("eval_stage_stub.py"))
    specs = [NodeSpec("carver", [sys.executable, stub, "carver"]),
             NodeSpec("tracker", [sys.executable, stub, "tracker", "--delay", "4.0"])]
    log = io.StringIO()
    session = ReplaySession(bag, specs, PlayerConfig(lockstep=True, lockstep_timeout_s=1.0, lockstep_warmup_s=1.0),
                            log, startup_timeout=60.0, shutdown_timeout=1.0)
    res = session.run()
    assert res.stats.sets == 4 and res.stats.timeouts == 0 and res.stats.acked == 4, (res.stats, log.getvalue()[-2000:])


@pytest.mark.node
def test_a_run_at_rate_waits_until_the_commands_can_be_observed(tmp_path: Path) -> None:
    """At a rate there is no lock-step ack: the session waits until its own probe on the commands is matched with
    the retargeter's publisher (matched 2 s late on a loaded machine, the benchmark missed the first 34 commands the
    retargeter did send and counted them as lost)."""
    from hand_msgs_py import contract as C
    from hand_msgs_py.profile import builtin_profile
    from hand_sim.bag import write_sim_bag
    from hand_sim.motions import motion_a
    from hand_sim.rig import default_rig

    bag = tmp_path / "bag"
    write_sim_bag(bag, builtin_profile("user1"), default_rig(2, 64, 48), motion_a(fps=10, duration=0.3))
    stub = str(Path(__file__).with_name("eval_stage_stub.py"))
    specs = [NodeSpec("carver", [sys.executable, stub, "carver"]),
             NodeSpec("tracker", [sys.executable, stub, "tracker", "--no-command"]),
             NodeSpec("retargeter", [sys.executable, stub, "retargeter", "--delay", "3.0"])]
    log = io.StringIO()
    session = ReplaySession(bag, specs, PlayerConfig(rate=1.0), log, startup_timeout=60.0, shutdown_timeout=1.0,
                            drain_s=2.0)
    res = session.run()
    sent = set(res.stats.sent_wall)
    assert len(sent) == 4
    assert sent <= set(res.arrivals[C.ROBOT_COMMANDS_TOPIC]), log.getvalue()[-2000:]
