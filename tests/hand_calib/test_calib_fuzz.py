"""The calibrator survives any voxel cloud during a session (random layouts, sizes, magnitudes, byte orders,
NaN/Inf, far outliers, lying stamps; :mod:`hand_lab.reliability`): nothing leaves a callback, its finish service
answers, and a profile it publishes loads.  In-process, then once over real topics into the node's own process."""

from __future__ import annotations

import pytest

from hand_lab.reliability.fuzz import fuzz_node, topic_pass

pytestmark = pytest.mark.node


def test_calibrator_survives_fuzzed_clouds(tmp_path) -> None:
    r = fuzz_node("calibrator", 500, seed=3, workdir=tmp_path, max_seconds=12.0)
    assert r.cases >= 200
    assert r.deaths == 0, "; ".join(r.failures)
    assert r.bad_outputs == 0, "; ".join(r.failures)


def test_calibrator_process_survives_fuzzed_clouds_over_topics(tmp_path) -> None:
    r = topic_pass("calibrator", 80, seed=4, workdir=tmp_path)
    assert r.deaths == 0, "; ".join(r.failures)
    assert r.bad_outputs == 0, "; ".join(r.failures)


def test_a_failing_phase_update_leaves_the_session_as_it_was(rclpy_context, monkeypatch, tmp_path) -> None:
    """An exception inside the phase tracker is caught by the guard, counted, and the session's state is what it
    was before that cloud (the phase tracker is updated on a copy)."""
    import numpy as np
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    from hand_calib import phases
    from hand_calib.node import CalibratorNode
    from hand_lab.reliability.fuzz import Harness
    from hand_lab.reliability.messages import CloudFuzzer, hand_clouds

    node = CalibratorNode(context=rclpy_context,
                          parameter_overrides=[Parameter("profile_dir", value=str(tmp_path)),
                                               Parameter("rate_hz", value=0.0)])
    try:
        h = Harness(node)
        h.call_service("/start", Trigger.Request(), Trigger.Response())
        clouds = CloudFuzzer(np.random.default_rng(0), hand_clouds(6, motion="calib"))
        for _ in range(3):
            assert h.deliver("/hand/voxels", clouds.build("valid")) == []
        kept = len(node.clouds)
        assert kept == 3
        frames = len(node.tracker.frames)
        real_add = phases.PhaseTracker.add

        def broken(self, points):
            self.frames.append(points[:1])                 # half of an update, then a failure
            raise RuntimeError("injected")

        monkeypatch.setattr(phases.PhaseTracker, "add", broken)
        assert h.deliver("/hand/voxels", clouds.build("valid")) == []        # caught by the guard
        monkeypatch.setattr(phases.PhaseTracker, "add", real_add)
        assert len(node.clouds) == kept and len(node.tracker.frames) == frames
        assert node.errors["callback_errors"] == 1 and node.errors["callback_errors.voxels"] == 1
        assert node.status()["callback_errors"] == "1"
        assert h.deliver("/hand/voxels", clouds.build("valid")) == []
        assert len(node.clouds) == kept + 1
    finally:
        node.destroy_node()
