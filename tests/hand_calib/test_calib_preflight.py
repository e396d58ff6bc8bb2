"""hand-calib checks before it calibrates: the profile target (writable, not there unless --force, --force replaces
only a profile of this project, the surface file too) and the bag's input (usable voxel clouds, or camera input the
carver can use) -- in seconds, exit 2, one ``error:`` line, nothing written."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from hand_calib.cli import check_calibration_input, check_profile_target, main
from hand_calib.errors import BagInputError
from hand_lab.reliability.bags import content_bad_bag, sim_bag
from hand_msgs_py.bagio import BagWriter
from hand_msgs_py.convert import voxels_to_pointcloud2
from hand_msgs_py.errors import HandMsgsError
from hand_msgs_py.profile import builtin_profile, save_profile

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory) -> Path:
    return sim_bag(tmp_path_factory.mktemp("calib_pre") / "good")


def _run(capsys, *argv: str) -> tuple[int, str, float]:
    t0 = time.monotonic()
    code = main([*argv, "--quiet"])
    return code, capsys.readouterr().err, time.monotonic() - t0


@pytest.mark.parametrize("kind", ["no_calibration", "unknown_encoding", "size_mismatch", "pose_not_rigid"])
def test_content_bad_bags_fail_in_seconds(kind: str, good_bag: Path, tmp_path: Path, capsys) -> None:
    bag = content_bad_bag(kind, good_bag, tmp_path)
    with pytest.raises(BagInputError):
        check_calibration_input(bag)
    code, err, dt = _run(capsys, str(bag), "--name", "u", "--out-dir", str(tmp_path / "profiles"))
    assert code == 2 and "hand-calib: error:" in err and dt < 10
    assert not (tmp_path / "profiles").exists()


def test_voxel_input_is_checked(tmp_path: Path, capsys) -> None:
    bag = tmp_path / "vox"
    with BagWriter(bag) as w:
        w.write("/hand/voxels", voxels_to_pointcloud2(np.zeros((3, 3)), 1e30, "world", 1), 1)
    with pytest.raises(BagInputError, match="not a usable voxel cloud"):
        check_calibration_input(bag)
    code, err, _ = _run(capsys, str(bag), "--name", "u", "--out-dir", str(tmp_path / "p"))
    assert code == 2 and "leaf_size" in err


def test_profile_target_checked_before_the_work(good_bag: Path, tmp_path: Path, capsys) -> None:
    f = tmp_path / "a_file"
    f.write_text("x")
    code, err, dt = _run(capsys, str(good_bag), "--name", "u", "--out-dir", str(f))
    assert code == 2 and "not a directory" in err and dt < 5
    ro = Path("/sys") if os.geteuid() == 0 else tmp_path / "ro"
    if ro != Path("/sys"):
        ro.mkdir()
        ro.chmod(0o555)
    code, err, dt = _run(capsys, str(good_bag), "--name", "u", "--out-dir", str(ro / "profiles"))
    assert code == 2 and "not writable" in err and dt < 5
    pdir = tmp_path / "profiles"
    pdir.mkdir()
    (pdir / "u.yaml").write_text("my notes, not a profile\n")
    code, err, _ = _run(capsys, str(good_bag), "--name", "u", "--out-dir", str(pdir))
    assert code == 2 and "already exists; pass --force" in err
    code, err, _ = _run(capsys, str(good_bag), "--name", "u", "--out-dir", str(pdir), "--force")
    assert code == 2 and "refusing to replace" in err and "not a hand profile" in err
    assert (pdir / "u.yaml").read_text() == "my notes, not a profile\n"
    prof = builtin_profile("user1")
    prof.name = "v"
    save_profile(prof, pdir / "v.yaml")
    assert check_profile_target(pdir, "v", force=True) == (pdir / "v.yaml").resolve()
    (pdir / "v_surface.npz").write_text("not an npz")
    with pytest.raises(HandMsgsError, match="not a profile surface file"):
        check_profile_target(pdir, "v", force=True)
