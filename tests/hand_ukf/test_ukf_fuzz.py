"""The tracker survives any voxel cloud: random field layouts, sizes, magnitudes, byte orders, NaN/Inf, far
outliers and lying stamps into ``/hand/voxels`` (:mod:`hand_lab.reliability`); nothing leaves a callback, and every
joint state, wrist pose and marker it publishes is finite and within the hand model's limits.  In-process through
the subscription callbacks (many cases), then once over real topics into the node's own process."""

from __future__ import annotations

import pytest

from hand_lab.reliability.fuzz import fuzz_node, topic_pass

pytestmark = pytest.mark.node


def _explain(report) -> str:
    return "; ".join(report.failures)


def test_tracker_survives_fuzzed_clouds(tmp_path) -> None:
    r = fuzz_node("tracker", 250, seed=3, workdir=tmp_path, max_seconds=12.0)
    assert r.cases >= 100
    assert r.deaths == 0, _explain(r)
    assert r.bad_outputs == 0, _explain(r)
    assert r.outputs > 0                     # the valid clouds among them were tracked


def test_tracker_process_survives_fuzzed_clouds_over_topics(tmp_path) -> None:
    r = topic_pass("tracker", 80, seed=4, workdir=tmp_path)
    assert r.deaths == 0, _explain(r)
    assert r.bad_outputs == 0, _explain(r)
