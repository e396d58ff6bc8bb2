"""The generic (uncalibrated) quadric hand model: mean thesis link lengths, one ellipsoid per link, and not a
built-in profile of hand_msgs_py."""

from __future__ import annotations

import numpy as np
import pytest

from hand_lab.baselines.generic import GIRTH_SCALE, ellipsoid_of_link, generic_profile
from hand_msgs_py.errors import ProfileError
from hand_msgs_py.profile import builtin_profile, load_profile
from hand_msgs_py.skeleton import LINK_INDEX


def test_generic_quadric_model_dimensions() -> None:
    g = generic_profile()
    assert g.name == "generic" and g.surface is not None
    mean_prox = np.mean([builtin_profile(u).links["index"][1] for u in ("user1", "user2", "user3")])
    assert g.links["index"][1] == pytest.approx(mean_prox)
    pts = g.surface.points[g.surface.link == LINK_INDEX["index_proximal"]]
    centre, axes = ellipsoid_of_link(g, "index_proximal")
    np.testing.assert_allclose((((pts - centre) / axes) ** 2).sum(axis=1), 1.0, atol=1e-5)
    assert np.abs(pts[:, 1]).max() == pytest.approx(g.link_radius("index_proximal") * GIRTH_SCALE, rel=0.05)
    assert pts[:, 0].max() - pts[:, 0].min() == pytest.approx(g.links["index"][1] + 0.6 * axes[1], rel=0.05)


def test_generic_is_the_labs_model_not_a_builtin(tmp_path) -> None:
    """What runs on a robot loads profiles by file or built-in name; the baseline model lives in the lab."""
    with pytest.raises(ProfileError):
        load_profile("generic")
