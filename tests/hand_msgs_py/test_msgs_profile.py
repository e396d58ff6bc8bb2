"""Profile schema validation, built-ins, atomic save and name/path safety."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from hand_msgs_py import atomic
from hand_msgs_py.errors import ProfileError, ProfileExistsError, ProfileNameError
from hand_msgs_py.profile import (BUILTIN_PROFILE_NAMES, SurfaceModel, builtin_profile, load_profile,
                                  profile_from_dict, profile_from_yaml, profile_to_yaml, resolve_profile_path,
                                  save_profile)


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


def test_load_missing_and_builtin(tmp_path: Path) -> None:
    assert load_profile("child").name == "child"
    with pytest.raises(ProfileError, match="does not exist"):
        load_profile(tmp_path / "nope.yaml")


def test_generic_quadric_model_dimensions() -> None:
    from hand_msgs_py.generic import GIRTH_SCALE, ellipsoid_of_link
    from hand_msgs_py.skeleton import LINK_INDEX

    g = load_profile("generic")
    assert g.name == "generic" and g.surface is not None
    mean_prox = np.mean([builtin_profile(u).links["index"][1] for u in ("user1", "user2", "user3")])
    assert g.links["index"][1] == pytest.approx(mean_prox)
    pts = g.surface.points[g.surface.link == LINK_INDEX["index_proximal"]]
    centre, axes = ellipsoid_of_link(g, "index_proximal")
    np.testing.assert_allclose((((pts - centre) / axes) ** 2).sum(axis=1), 1.0, atol=1e-5)
    assert np.abs(pts[:, 1]).max() == pytest.approx(g.link_radius("index_proximal") * GIRTH_SCALE, rel=0.05)
    assert pts[:, 0].max() - pts[:, 0].min() == pytest.approx(g.links["index"][1] + 0.6 * axes[1], rel=0.05)
