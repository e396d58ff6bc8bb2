"""The retargeter survives any human joint state: shuffled, missing, unknown and repeated names, mismatched lengths,
NaN/Inf, absurd and huge angles, bad velocities, stamps in the future, at epoch 0, backwards or repeated
(:mod:`hand_lab.reliability`).  Nothing leaves a callback; every command is finite, within the robot's limits, and
stamped strictly later than the one before.  In-process, then once over real topics into the node's own process."""

from __future__ import annotations

import pytest

from hand_lab.reliability.fuzz import fuzz_node, topic_pass

pytestmark = pytest.mark.node


def test_retargeter_survives_fuzzed_joint_states(tmp_path) -> None:
    r = fuzz_node("retargeter", 2000, seed=3, workdir=tmp_path, max_seconds=12.0)
    assert r.cases >= 500
    assert r.deaths == 0, "; ".join(r.failures)
    assert r.bad_outputs == 0 and r.stamp_regressions == 0, "; ".join(r.failures)
    assert r.outputs > 0


def test_retargeter_process_survives_fuzzed_joint_states_over_topics(tmp_path) -> None:
    r = topic_pass("retargeter", 120, seed=4, workdir=tmp_path)
    assert r.deaths == 0, "; ".join(r.failures)
    assert r.bad_outputs == 0 and r.stamp_regressions == 0, "; ".join(r.failures)
    assert r.outputs > 0
