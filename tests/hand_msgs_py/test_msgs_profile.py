"""Profile schema validation, built-ins, atomic save and name/path safety."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from hand_msgs_py import atomic
from hand_msgs_py.errors import ProfileError, ProfileExistsError, ProfileNameError
from hand_msgs_py.profile import (
    BUILTIN_PROFILE_NAMES,
    SurfaceModel,
    builtin_profile,
    check_name,
    load_profile,
    profile_from_dict,
    profile_from_yaml,
    profile_to_yaml,
    resolve_profile_path,
    save_profile,
)


def test_builtin_profiles_match_thesis_table() -> None:
    p = builtin_profile("user1")
    assert p.links["index"] == pytest.approx((0.074, 0.0515, 0.020, 0.0255))
    assert builtin_profile("user3").links["pinky"] == pytest.approx((0.0575, 0.0325, 0.0155, 0.0225))
    child = builtin_profile("child")
    adult_mean = np.mean([builtin_profile(u).links["middle"][1] for u in ("user1", "user2", "user3")])
    assert child.links["middle"][1] == pytest.approx(0.75 * adult_mean)
    assert set(BUILTIN_PROFILE_NAMES) == {"user1", "user2", "user3", "child"}
    assert builtin_profile("user3").radii["index"][1] > builtin_profile("user1").radii["index"][1]


@pytest.mark.parametrize("name", BUILTIN_PROFILE_NAMES)
def test_yaml_round_trip(name: str) -> None:
    p = builtin_profile(name)
    q = profile_from_yaml(profile_to_yaml(p))
    assert q.to_dict() == p.to_dict()


def _good() -> dict:
    return yaml.safe_load(profile_to_yaml(builtin_profile("user1")))


def test_missing_field_named() -> None:
    d = _good()
    del d["links"]["ring"]["middle"]
    with pytest.raises(ProfileError) as e:
        profile_from_dict(d)
    assert e.value.field == "links.ring.middle"


def test_negative_length_named() -> None:
    d = _good()
    d["links"]["index"]["proximal"] = -0.01
    with pytest.raises(ProfileError) as e:
        profile_from_dict(d)
    assert e.value.field == "links.index.proximal"
    assert "positive" in str(e.value)


def test_wrong_schema_version_named() -> None:
    d = _good()
    d["schema_version"] = 99
    with pytest.raises(ProfileError) as e:
        profile_from_dict(d)
    assert e.value.field == "schema_version"


def test_millimetres_rejected_and_bad_limits() -> None:
    d = _good()
    d["links"]["thumb"]["distal"] = 28.0
    with pytest.raises(ProfileError, match="metres"):
        profile_from_dict(d)
    d = _good()
    d["joint_limits"]["index_pip"] = [1.0, 0.0]
    with pytest.raises(ProfileError) as e:
        profile_from_dict(d)
    assert e.value.field == "joint_limits.index_pip"


def test_save_load_with_surface(tmp_path: Path) -> None:
    p = builtin_profile("user2")
    rng = np.random.default_rng(0)
    p.surface = SurfaceModel(rng.normal(size=(50, 3)) * 0.01, rng.integers(0, 20, 50), 0.002)
    path = save_profile(p, tmp_path / "user2.yaml")
    assert (tmp_path / "user2_surface.npz").is_file()
    q = load_profile(path)
    assert q.surface is not None
    np.testing.assert_allclose(q.surface.points, p.surface.points)
    np.testing.assert_array_equal(q.surface.link, p.surface.link)
    with pytest.raises(ProfileExistsError):
        save_profile(p, path)
    save_profile(p, path, overwrite=True)


def test_atomic_write_leaves_nothing_on_failure(tmp_path: Path) -> None:
    target = tmp_path / "x.yaml"

    def boom(tmp: Path) -> None:
        tmp.write_text("half")
        raise RuntimeError("injected")

    with pytest.raises(RuntimeError):
        atomic.atomic_write(target, boom)
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_name_and_path_safety(tmp_path: Path) -> None:
    assert resolve_profile_path(tmp_path, "user_1-a") == (tmp_path / "user_1-a.yaml").resolve()
    for bad in ["../evil", "a/b", "", "x y", "..", "name.yaml"]:
        with pytest.raises(ProfileNameError):
            resolve_profile_path(tmp_path, bad)


def test_name_with_final_newline_refused(tmp_path: Path) -> None:
    for bad in ["evil\n", "evil\r\n", "\nevil", "ev\nil"]:
        with pytest.raises(ProfileNameError):
            check_name(bad)
        with pytest.raises(ProfileNameError):
            resolve_profile_path(tmp_path, bad)
    p = builtin_profile("user1")
    p.name = "evil\n"
    with pytest.raises(ProfileNameError):
        save_profile(p, tmp_path / "evil.yaml")
    assert list(tmp_path.iterdir()) == []


def test_never_writes_through_a_symlink(tmp_path: Path) -> None:
    """An in-directory link t.yaml -> other.yaml must not let a forced save of 't' overwrite other.yaml."""
    other = tmp_path / "other.yaml"
    other.write_text("precious\n")
    (tmp_path / "t.yaml").symlink_to("other.yaml")
    with pytest.raises(ProfileNameError, match="symbolic link"):
        resolve_profile_path(tmp_path, "t")
    p = builtin_profile("user1")
    p.name = "t"
    with pytest.raises(ProfileNameError, match="symbolic link"):
        save_profile(p, tmp_path / "t.yaml", overwrite=True)
    (tmp_path / "dangling.yaml").symlink_to("nowhere.yaml")
    p.name = "dangling"
    with pytest.raises(ProfileNameError, match="symbolic link"):
        save_profile(p, tmp_path / "dangling.yaml", overwrite=True)
    assert not (tmp_path / "nowhere.yaml").exists()
    p.name = "s"
    p.surface = SurfaceModel(np.zeros((3, 3)), np.zeros(3, dtype=int), 0.002)
    (tmp_path / "s_surface.npz").symlink_to("other.yaml")
    with pytest.raises(ProfileNameError, match="symbolic link"):
        save_profile(p, tmp_path / "s.yaml", overwrite=True)
    assert other.read_text() == "precious\n" and not (tmp_path / "s.yaml").exists()


def test_rig_never_written_through_a_symlink(tmp_path: Path) -> None:
    from hand_msgs_py.camera import Camera, Intrinsics, Rig, load_rig, save_rig
    from hand_msgs_py.errors import RigError

    K = np.array([[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 1.0]])
    rig = Rig((Camera.look_at("cam0", Intrinsics(640, 480, K), (0.5, 0.0, 0.3), (0.0, 0.0, 0.0)),))
    other = tmp_path / "other.yaml"
    other.write_text("precious\n")
    (tmp_path / "rig.yaml").symlink_to("other.yaml")
    with pytest.raises(RigError, match="symbolic link"):
        save_rig(rig, tmp_path / "rig.yaml", overwrite=True)
    assert other.read_text() == "precious\n"
    save_rig(rig, tmp_path / "plain.yaml")
    assert load_rig(tmp_path / "plain.yaml").cameras[0].name == "cam0"


def test_load_missing_and_builtin(tmp_path: Path) -> None:
    assert load_profile("child").name == "child"
    with pytest.raises(ProfileError, match="does not exist"):
        load_profile(tmp_path / "nope.yaml")
