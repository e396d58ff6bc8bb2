"""Profile output: round trip, atomic writes under failure, name/path safety, no silent overwrite; the CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from calib_synth import H

from hand_calib import cli
from hand_msgs_py.bagio import BagWriter
from hand_msgs_py.convert import voxels_to_pointcloud2
from hand_msgs_py.errors import ProfileExistsError, ProfileNameError
from hand_msgs_py.profile import load_profile, resolve_profile_path, save_profile


@pytest.mark.slow
def test_calib_profile_round_trip(calib_user2, tmp_path: Path) -> None:
    prof = calib_user2.profile
    path = save_profile(prof, resolve_profile_path(tmp_path, prof.name))
    back = load_profile(path)
    for d in prof.links:
        np.testing.assert_allclose(back.links[d], prof.links[d], rtol=0, atol=1e-12)
        np.testing.assert_allclose(back.palm.cmc[d], prof.palm.cmc[d], atol=1e-12)
    np.testing.assert_array_equal(back.surface.link, prof.surface.link)
    np.testing.assert_allclose(back.surface.points, prof.surface.points, atol=0)
    assert back.fit["overlap_mean"] == pytest.approx(prof.fit["overlap_mean"])
    assert back.provenance["software_version"] == prof.provenance["software_version"]
    with pytest.raises(ProfileExistsError):
        save_profile(prof, path)


@pytest.mark.slow
def test_calib_atomic_write_under_failure(calib_user2, tmp_path: Path, monkeypatch) -> None:
    prof = calib_user2.profile.copy()
    prof.surface_file = None

    def boom(*_a, **_k):
        raise OSError("disk full (injected)")

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(OSError, match="injected"):
        save_profile(prof, resolve_profile_path(tmp_path, prof.name))
    assert list(tmp_path.iterdir()) == []                      # no profile, no surface, no temp file
    monkeypatch.undo()
    target = resolve_profile_path(tmp_path, prof.name)
    save_profile(prof, target)
    before = target.read_bytes()
    monkeypatch.setattr(Path, "write_text", boom)
    with pytest.raises(OSError, match="injected"):
        save_profile(prof, target, overwrite=True)
    monkeypatch.undo()
    assert target.read_bytes() == before                       # the old profile survived intact
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([target.name, prof.surface_file])


@pytest.mark.parametrize("name", ["../evil", "a/b", "", "x y", "..", "nul\x00"])
def test_calib_unsafe_names_rejected(name: str, tmp_path: Path) -> None:
    with pytest.raises(ProfileNameError):
        resolve_profile_path(tmp_path, name)
    assert cli.main(["no_such_bag", "--name", name, "--out-dir", str(tmp_path), "--quiet"]) == 2
    assert list(tmp_path.iterdir()) == []


def _voxel_bag(path: Path, frames, t0: int = 1_000_000_000, dt: int = 166_666_667) -> None:
    with BagWriter(path) as w:
        for i, f in enumerate(frames):
            w.write("/hand/voxels", voxels_to_pointcloud2(f, H, "world", t0 + i * dt), t0 + i * dt)


@pytest.mark.slow
def test_calib_cli_from_voxel_bag(synth_user2, tmp_path: Path, capsys) -> None:
    bag = tmp_path / "calib_bag"
    _voxel_bag(bag, synth_user2.frames)
    out = tmp_path / "profiles"
    assert cli.main([str(bag), "--name", "cli_user", "--out-dir", str(out), "--quiet", "--rate", "0"]) == 0
    prof = load_profile(out / "cli_user.yaml")
    assert prof.provenance["source"] == str(bag.resolve()) and prof.provenance["input"] == "/hand/voxels"
    assert abs(prof.links["middle"][1] - synth_user2.profile.links["middle"][1]) < 0.003
    # A second run refuses to overwrite, --force replaces.
    assert cli.main([str(bag), "--name", "cli_user", "--out-dir", str(out), "--quiet"]) == 2
    assert "already exists" in capsys.readouterr().err
    # A bag with too few clouds fails with the specific error and writes nothing.
    short = tmp_path / "short_bag"
    _voxel_bag(short, synth_user2.frames[:4])
    assert cli.main([str(short), "--name", "short", "--out-dir", str(out), "--quiet"]) == 2
    assert "only 4 voxel frames" in capsys.readouterr().err
    assert not (out / "short.yaml").exists()
