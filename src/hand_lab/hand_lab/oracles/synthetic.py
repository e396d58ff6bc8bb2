"""Analytic test scenes: spheres, capsules and boxes rendered exactly by casting a ray through every pixel centre.

Used by the tests and by ``python -m hand_lab.bench.carver`` when the simulator is not available. Each shape
answers, for a batch of rays from camera centres, whether the ray passes within ``dilation`` of it (boxes: hits the
box grown or shrunk by ``dilation``), which gives both the rendered silhouettes and the exact visual hull of the
(dilated) shape.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.camera import Camera, Intrinsics

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class Sphere:
    """A sphere of ``radius`` around ``centre``."""

    centre: tuple[float, float, float]
    radius: float

    def ray_hits(self, o: F64, d: F64, dilation: float = 0.0) -> NDArray[np.bool_]:
        """Rays ``o + t d`` (d unit, (N, 3)) that pass within radius + dilation of the centre."""
        w = np.asarray(self.centre) - o
        t = np.einsum("ij,ij->i", w, d)
        dist2 = np.einsum("ij,ij->i", w, w) - t * t
        return dist2 <= (self.radius + dilation) ** 2

    def volume(self) -> float:
        """Exact volume."""
        return 4.0 / 3.0 * np.pi * self.radius ** 3


@dataclass(frozen=True)
class Capsule:
    """All points within ``radius`` of the segment ``a``-``b``."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float

    def ray_hits(self, o: F64, d: F64, dilation: float = 0.0) -> NDArray[np.bool_]:
        """Rays that pass within radius + dilation of the segment (closest approach of a line and a segment)."""
        a = np.asarray(self.a, dtype=float)
        e = np.asarray(self.b, dtype=float) - a
        w0 = a - o
        ed = d @ e
        w0d = np.einsum("ij,ij->i", w0, d)
        aa = float(e @ e) - ed * ed
        bb = w0 @ e - w0d * ed
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(aa > 1e-15, np.clip(-bb / np.where(aa > 1e-15, aa, 1.0), 0.0, 1.0), 0.0)
        w = w0 + s[:, None] * e
        wd = np.einsum("ij,ij->i", w, d)
        dist2 = np.einsum("ij,ij->i", w, w) - wd * wd
        return dist2 <= (self.radius + dilation) ** 2

    def volume(self) -> float:
        """Exact volume (cylinder plus two half-spheres)."""
        length = float(np.linalg.norm(np.asarray(self.b) - np.asarray(self.a)))
        return np.pi * self.radius ** 2 * length + 4.0 / 3.0 * np.pi * self.radius ** 3


@dataclass(frozen=True)
class Box:
    """An axis-aligned box from ``lo`` to ``hi``."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def ray_hits(self, o: F64, d: F64, dilation: float = 0.0) -> NDArray[np.bool_]:
        """Rays that hit the box grown (dilation > 0) or shrunk (< 0) by ``dilation`` on every side (slab test)."""
        lo = np.asarray(self.lo) - dilation
        hi = np.asarray(self.hi) + dilation
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / np.where(np.abs(d) < 1e-15, 1e-15, d)
            t0 = (lo - o) * inv
            t1 = (hi - o) * inv
        tmin = np.minimum(t0, t1).max(axis=1)
        tmax = np.maximum(t0, t1).min(axis=1)
        return (tmax >= np.maximum(tmin, 0.0)) & np.all(hi > lo)

    def volume(self) -> float:
        """Exact volume."""
        return float(np.prod(np.asarray(self.hi) - np.asarray(self.lo)))


Shape = Sphere | Capsule | Box


def pixel_rays(cam: Camera) -> tuple[F64, F64]:
    """World-frame unit rays through every pixel centre of an undistorted camera: (origin (3,), dirs (H*W, 3))."""
    intr = cam.intrinsics
    u, v = np.meshgrid(np.arange(intr.width, dtype=float), np.arange(intr.height, dtype=float))
    pix = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], axis=1)
    rays = pix @ np.linalg.inv(intr.K).T
    dirs = rays @ cam.T_world_cam[:3, :3].T
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    return cam.center, dirs


def render_silhouettes(shapes: Sequence[Shape], cameras: Sequence[Camera], dilation: float = 0.0
                       ) -> list[NDArray[np.bool_]]:
    """Exact silhouettes (bool (H, W)) of the union of ``shapes``: a pixel is set when its centre ray hits a shape."""
    out = []
    for cam in cameras:
        o, d = pixel_rays(cam)
        hit = np.zeros(len(d), dtype=bool)
        origins = np.broadcast_to(o, d.shape)
        for s in shapes:
            hit |= s.ray_hits(origins, d, dilation)
        out.append(hit.reshape(cam.intrinsics.height, cam.intrinsics.width))
    return out


def in_visual_hull(points: F64, shapes: Sequence[Shape], cameras: Sequence[Camera], dilation: float = 0.0
                   ) -> NDArray[np.bool_]:
    """True for points whose ray from every camera centre passes within ``dilation`` of the shapes' union."""
    p = np.asarray(points, dtype=float)
    inside = np.ones(len(p), dtype=bool)
    for cam in cameras:
        d = p - cam.center
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        origins = np.broadcast_to(cam.center, d.shape)
        hit = np.zeros(len(p), dtype=bool)
        for s in shapes:
            hit |= s.ray_hits(origins, d, dilation)
        inside &= hit
    return inside


def ring_rig(n: int = 8, width: int = 640, height: int = 480, hfov_deg: float = 50.0, radius: float = 0.55,
             target: Sequence[float] = (0.0, 0.0, 0.0)) -> list[Camera]:
    """``n`` cameras on two rings (alternating heights) around ``target``, all looking at it."""
    intr = Intrinsics.from_fov(width, height, np.deg2rad(hfov_deg))
    tgt = np.asarray(target, dtype=float)
    cams = []
    for i in range(n):
        az = 2.0 * np.pi * i / n
        el = np.deg2rad(35.0 if i % 2 == 0 else -20.0)
        eye = tgt + radius * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        cams.append(Camera.look_at(f"cam{i}", intr, eye, tgt))
    return cams


def capsule_hand(centre: Sequence[float] = (0.0, 0.0, 0.0), curl: float = 0.0) -> list[Shape]:
    """A rough hand of capsules (palm, four fingers of three phalanges, thumb), fingers along +x, palm normal -z.

    ``curl`` in radians bends every finger joint toward the palm.  About 19 cm long, centred near ``centre``.
    """
    c = np.asarray(centre, dtype=float) + np.array([-0.07, 0.0, 0.0])
    shapes: list[Shape] = [Capsule(tuple(c + [0.0, -0.025, 0.0]), tuple(c + [0.0, 0.025, 0.0]), 0.03),
                           Capsule(tuple(c + [0.05, -0.03, 0.0]), tuple(c + [0.05, 0.03, 0.0]), 0.022)]
    lengths = {"index": (0.045, 0.026, 0.022), "middle": (0.05, 0.03, 0.024), "ring": (0.046, 0.028, 0.023),
               "pinky": (0.036, 0.022, 0.02)}
    for k, ls in enumerate(lengths.values()):
        p = c + np.array([0.075, 0.03 - 0.02 * k, 0.0])
        ang = 0.0
        for j, length in enumerate(ls):
            ang += curl
            q = p + length * np.array([np.cos(ang), 0.0, -np.sin(ang)])
            shapes.append(Capsule(tuple(p), tuple(q), 0.0095 - 0.001 * j))
            p = q
    t0 = c + np.array([0.02, 0.04, -0.005])
    t1 = t0 + np.array([0.03, 0.03, -0.01])
    t2 = t1 + np.array([0.03, 0.015, -0.005])
    shapes += [Capsule(tuple(t0), tuple(t1), 0.011), Capsule(tuple(t1), tuple(t2), 0.0095)]
    return shapes
