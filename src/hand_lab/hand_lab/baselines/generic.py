"""The generic (uncalibrated) hand model of the thesis (Ueda et al.; thesis Fig. 3.4, 4.2): the skeleton covered
with quadrics at average dimensions.

``generic_profile()`` is a normal :class:`~hand_msgs_py.profile.HandProfile` named ``generic`` whose link lengths are
the mean of the thesis's three measured hands and whose surface is one ellipsoid per link, sampled as fixed surface
points in the link frames.  Like the thesis's model it is slimmer than a real hand's visual hull (girths at
``GIRTH_SCALE`` of the mean), so a tracker given this profile (the lab's ``baseline_tracker`` with
``model: generic``, or :mod:`hand_lab.compare`) reproduces the uncalibrated baseline.  It is the lab's model, not a
built-in profile: ``hand_msgs_py.profile.load_profile`` does not know it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.profile import THESIS_LINKS_MM, HandProfile, SurfaceModel, make_profile
from hand_msgs_py.skeleton import FINGERS, LINK_INDEX, LINK_NAMES

GIRTH_SCALE = 0.85
POINTS_PER_LINK = 60


def fibonacci_sphere(n: int) -> NDArray[np.float64]:
    """n nearly uniform unit vectors (golden-angle spiral), deterministic."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def ellipsoid_of_link(profile: HandProfile, link: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(centre, semi-axes) of a link's ellipsoid in its link frame: spans the bone along +x, girth across."""
    if link == "palm":
        length = profile.palm.length
        half_w = profile.palm.width / 2.0
        centre = np.array([0.55 * length, 0.0, 0.0])
        return centre, np.array([0.5 * length, half_w, profile.palm.thickness / 2.0]) * np.array([1.0, 0.95, 1.0])
    length = profile.link_length(link)
    r = profile.link_radius(link) * GIRTH_SCALE
    return np.array([length / 2.0, 0.0, 0.0]), np.array([length / 2.0 + 0.3 * r, r, r])


def quadric_surface(profile: HandProfile, points_per_link: int = POINTS_PER_LINK, leaf_size: float = 0.002
                    ) -> SurfaceModel:
    """Sample every link's ellipsoid at fixed surface points in link frames (metacarpals lie inside the palm)."""
    unit = fibonacci_sphere(points_per_link)
    pts, ids = [], []
    for link in LINK_NAMES:
        if link.endswith("_metacarpal") and not link.startswith("thumb"):
            continue
        centre, axes = ellipsoid_of_link(profile, link)
        n = points_per_link * (3 if link == "palm" else 1)
        u = unit if n == points_per_link else fibonacci_sphere(n)
        pts.append(centre + u * axes)
        ids.append(np.full(n, LINK_INDEX[link]))
    return SurfaceModel(np.concatenate(pts), np.concatenate(ids), leaf_size)


def generic_profile() -> HandProfile:
    """The uncalibrated model: mean thesis link lengths, quadric surface at ``GIRTH_SCALE`` of the mean girth."""
    mean = {f: [float(np.mean([THESIS_LINKS_MM[u][f][k] for u in THESIS_LINKS_MM])) / 1000.0 for k in range(4)]
            for f in FINGERS}
    links = {f: (m[0], m[1], m[2], m[3]) for f, m in mean.items()}
    prof = make_profile("generic", links, 1.0, "uncalibrated quadric model at average dimensions (thesis Fig. 3.4)")
    prof.surface = quadric_surface(prof)
    prof.provenance = {"source": "built-in generic quadric model"}
    return prof
