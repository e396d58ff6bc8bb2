"""The graph benchmark's commands per tracked set: a command is matched to its estimate by stamp, whatever order the
benchmark's own subscriptions took them in, and the tracked sets the retargeter held for a documented safety reason
(its ``held.<reason>`` diagnostics, named in docs/live.md) are left out of the denominator and reported per reason."""

from __future__ import annotations

from pathlib import Path

from hand_eval.player import PlayStats
from hand_eval.session import ReplayResult
from hand_lab.bench.graph import DOCUMENTED_HOLDS, RETARGETER_STATUS, realtime_figures, stamp_chain
from hand_msgs_py import contract as C
from hand_retarget.safety import HOLD_REASONS

REPO = Path(__file__).resolve().parents[2]


def _result(held: dict[str, int]) -> ReplayResult:
    sent = {s: 100.0 + 0.033 * s for s in range(1, 11)}
    js = {s: [sent[s] + 0.05] for s in range(1, 11)}                   # every set tracked
    # set 3's command was taken by the benchmark 1 ms before its estimate; sets 7 and 8 were held (no command with
    # their stamp; holds carry stamps of their own); set 9 answered normally
    cmd = {s: [sent[s] + 0.052] for s in (1, 2, 4, 5, 6, 9, 10)}
    cmd[3] = [js[3][0] - 0.001]
    cmd[1234567] = [101.0]                                             # a hold's own stamp: no set's
    diag = {RETARGETER_STATUS: [(102.0, {"held": str(sum(held.values())),
                                         **{f"held.{k}": str(v) for k, v in held.items()}})]}
    stats = PlayStats(sets=len(sent), wall_s=0.4, sent_wall=sent)
    return ReplayResult(stats, {C.VOXELS_TOPIC: {}, C.JOINT_STATES_TOPIC: js, C.ROBOT_COMMANDS_TOPIC: cmd}, {},
                        diagnostics=diag)


def _figures(res: ReplayResult) -> dict:
    arr = res.arrivals
    chain = [{}, *stamp_chain([arr[C.JOINT_STATES_TOPIC], arr[C.ROBOT_COMMANDS_TOPIC]])]
    return realtime_figures(res, chain)


def test_commands_per_tracked_matches_by_stamp_and_leaves_out_documented_holds() -> None:
    fig = _figures(_result({"late": 1, "tracking_lost": 1}))
    assert fig["tracked"] == 10 and fig["commanded"] == 8
    assert fig["held_by_reason"] == {"late": 1, "tracking_lost": 1}
    assert fig["held_unexplained"] == 0
    assert fig["commands_per_tracked"] == 1.0


def test_a_tracked_set_neither_commanded_nor_held_is_a_loss() -> None:
    fig = _figures(_result({"late": 1}))
    assert fig["held_unexplained"] == 1
    assert fig["commands_per_tracked"] == 8 / 9


def test_every_excluded_hold_reason_is_documented() -> None:
    assert set(DOCUMENTED_HOLDS) <= set(HOLD_REASONS)
    text = (REPO / "docs" / "live.md").read_text(encoding="utf-8")
    for reason in DOCUMENTED_HOLDS:
        assert f"`held.{reason}`" in text, f"docs/live.md does not document the hold reason {reason}"
