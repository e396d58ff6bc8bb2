"""The carver survives any camera input: images with unknown or lying encodings, broken steps and sizes, huge
declared dimensions, 16-bit big-endian data, blank, full and noise frames, lying stamps; camera_info with
non-finite, zero, negative or huge intrinsics, odd distortion, binning and ROI; poses with zero or scaled
quaternions, NaN and far translations, wrong frames (:mod:`hand_lab.reliability`).  Nothing leaves a callback and
every voxel cloud it publishes is finite, of the leaf size and inside the carving box.  In-process, then once over
real topics into the node's own process."""

from __future__ import annotations

import pytest

from hand_lab.reliability.fuzz import fuzz_node, topic_pass

pytestmark = pytest.mark.node


def test_carver_survives_fuzzed_camera_input(tmp_path) -> None:
    r = fuzz_node("carver", 400, seed=3, workdir=tmp_path, max_seconds=12.0)
    assert r.cases >= 150
    assert r.deaths == 0, "; ".join(r.failures)
    assert r.bad_outputs == 0, "; ".join(r.failures)
    assert r.outputs > 0                     # the valid sets among them were carved


def test_carver_process_survives_fuzzed_camera_input_over_topics(tmp_path) -> None:
    r = topic_pass("carver", 60, seed=4, workdir=tmp_path)
    assert r.deaths == 0, "; ".join(r.failures)
    assert r.bad_outputs == 0, "; ".join(r.failures)
