"""Every bad input of issue 4 gets a specific error naming the problem and what to do, and nothing is written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from calib_synth import H, make_synth

from hand_calib.calibrate import calibrate_frames
from hand_calib.errors import (
    EmptyCloudError,
    FingerNeverMovesError,
    NonFiniteCloudError,
    NoOpenHoldError,
    OutsideWorkspaceError,
    TooFewFramesError,
)
from hand_msgs_py.errors import ProfileError
from hand_msgs_py.profile import builtin_profile, profile_from_yaml, profile_to_yaml, resolve_profile_path, save_profile


def _calibrate_and_save(frames, out_dir: Path, name: str = "bad") -> None:
    """What the CLI and the node do: calibrate, then save only on success."""
    res = calibrate_frames(frames, H, name)
    save_profile(res.profile, resolve_profile_path(out_dir, name))


def _assert_nothing_written(d: Path) -> None:
    assert not d.exists() or not any(d.iterdir()), list(d.iterdir())


def test_calib_too_few_frames(synth_user2, tmp_path: Path) -> None:
    with pytest.raises(TooFewFramesError, match=r"only 5 voxel frames.*at least 20.*record a longer"):
        _calibrate_and_save(synth_user2.frames[:5], tmp_path / "p")
    _assert_nothing_written(tmp_path / "p")


def test_calib_no_open_hold(synth_user2, tmp_path: Path) -> None:
    start = synth_user2.motion.segment("index")[0]
    k = int(np.searchsorted(synth_user2.motion.t, start)) + 2     # begin inside the index bend
    with pytest.raises(NoOpenHoldError, match=r"open-hand frame.*held still"):
        _calibrate_and_save(synth_user2.frames[k:], tmp_path / "p")
    _assert_nothing_written(tmp_path / "p")


@pytest.mark.slow
def test_calib_finger_never_moves(tmp_path: Path) -> None:
    s = make_synth("user2", drop="ring")
    with pytest.raises(FingerNeverMovesError, match=r"ring.*never bend.*bend every finger") as ei:
        _calibrate_and_save(s.frames, tmp_path / "p")
    assert ei.value.fingers == ["ring"]
    _assert_nothing_written(tmp_path / "p")


def test_calib_empty_cloud(synth_user2, tmp_path: Path) -> None:
    frames = list(synth_user2.frames)
    frames[12] = np.zeros((0, 3))
    with pytest.raises(EmptyCloudError, match=r"frame 12: the voxel cloud is empty.*in view of every camera"):
        _calibrate_and_save(frames, tmp_path / "p")
    _assert_nothing_written(tmp_path / "p")


def test_calib_non_finite_cloud(synth_user2, tmp_path: Path) -> None:
    frames = list(synth_user2.frames)
    bad = frames[3].copy()
    bad[10] = np.nan
    frames[3] = bad
    with pytest.raises(NonFiniteCloudError, match=r"frame 3: 1 of \d+ voxel centres are NaN.*re-carve"):
        _calibrate_and_save(frames, tmp_path / "p")
    _assert_nothing_written(tmp_path / "p")


def test_calib_hand_outside_workspace(synth_user2, tmp_path: Path) -> None:
    frames = [f + np.array([0.06, 0.0, 0.0]) for f in synth_user2.frames]   # fingertips leave the 256 mm cube
    with pytest.raises(OutsideWorkspaceError, match=r"frame 0: \d+ of \d+ voxels touch or leave the workspace.*"
                                                    r"Move the hand"):
        _calibrate_and_save(frames, tmp_path / "p")
    _assert_nothing_written(tmp_path / "p")


def test_calib_wrong_schema_version(tmp_path: Path) -> None:
    data = yaml.safe_load(profile_to_yaml(builtin_profile("user1")))
    data["schema_version"] = 99
    path = tmp_path / "old.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ProfileError, match=r"schema_version.*unsupported schema version 99.*re-run hand-calib") as ei:
        profile_from_yaml(path.read_text(), str(path))
    assert ei.value.field == "schema_version"
