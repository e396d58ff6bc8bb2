"""Fast multi-camera silhouette renderer of the primitive hand (cv2 polygon fills of exact primitive outlines).

Each primitive of :mod:`hand_sim.primitives` is convex and is the convex hull of spheres (round cones, the palm
slab) or an ellipsoid.  The perspective outline of a sphere or ellipsoid seen from a camera centre is the image of
its *rim*: the circle where the cone of sight lines from the camera centre touches it.  The renderer samples every
rim at :attr:`SilhouetteRenderer.rim_points` points for all cameras at once (numpy), projects them (with plumb_bob
distortion when a camera has it), and fills the convex hull of each primitive's projected rims with
``cv2.fillConvexPoly`` at 1/16 pixel precision.  Without distortion this is the exact silhouette up to the polygon
approximation of the rims (< 0.05 px at 32 points for a 12 px finger radius).  A pixel is set when its centre
(integer coordinates, the ROS/OpenCV convention used by K) falls inside the outline.

Options: :class:`SilhouetteNoise` (boundary jitter, salt/pepper speckle), and :meth:`SilhouetteRenderer.render_images`
for gray or colour frames of a skin-coloured hand over a seeded procedural background.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.camera import Rig, project_camera_points

from .errors import RenderError
from .primitives import HandPrimitives

F64 = NDArray[np.float64]
U8 = NDArray[np.uint8]
_SHIFT = 4
_SCALE = float(1 << _SHIFT)
SKIN_RGB = (224, 172, 138)


def fill_hulls(shape: tuple[int, int], uv: NDArray[Any], front: NDArray[np.bool_],
               groups: list[NDArray[np.intp]]) -> U8:
    """A (H, W) uint8 0/255 image with the convex hull of each group of outline points filled: ``uv`` (P, M, 2)
    fixed-point pixel outlines (``_SHIFT`` fractional bits) of P primitives, ``front`` (P,) True where a primitive
    lies wholly in front of the camera (a group with one behind it is not drawn)."""
    img = np.zeros(shape, dtype=np.uint8)
    for g in groups:
        if not np.all(front[g]):
            continue
        hull = cv2.convexHull(uv[g].reshape(-1, 2))
        cv2.fillConvexPoly(img, hull, 255, lineType=cv2.LINE_8, shift=_SHIFT)
    return img


@dataclass(frozen=True)
class SilhouetteNoise:
    """Silhouette corruption: boundary jitter (px amplitude, smooth along the edge) and salt/pepper blobs.

    ``jitter_px``: the boundary moves in and out by up to about this many pixels, with a spatial correlation
    length of ``jitter_scale_px``; ``speckle_count``: blobs per image (half salt anywhere, half pepper holes),
    radii 1..``speckle_max_radius_px``.
    """

    jitter_px: float = 0.0
    jitter_scale_px: float = 6.0
    speckle_count: int = 0
    speckle_max_radius_px: int = 2

    def __post_init__(self) -> None:
        if not (np.isfinite(self.jitter_px) and 0.0 <= self.jitter_px <= 20.0):
            raise RenderError(f"jitter_px must be in [0, 20], got {self.jitter_px}")
        if not (np.isfinite(self.jitter_scale_px) and 1.0 <= self.jitter_scale_px <= 100.0):
            raise RenderError(f"jitter_scale_px must be in [1, 100], got {self.jitter_scale_px}")
        if not (0 <= int(self.speckle_count) <= 10000):
            raise RenderError(f"speckle_count must be in [0, 10000], got {self.speckle_count}")
        if not (1 <= int(self.speckle_max_radius_px) <= 50):
            raise RenderError(f"speckle_max_radius_px must be in [1, 50], got {self.speckle_max_radius_px}")

    @property
    def active(self) -> bool:
        """True when the noise changes anything."""
        return self.jitter_px > 0 or self.speckle_count > 0

    @classmethod
    def preset(cls, name: str) -> SilhouetteNoise:
        """Named presets: ``none``, ``mild`` (1 px jitter, 10 blobs), ``strong`` (3 px jitter, 60 blobs)."""
        presets = {"none": cls(), "mild": cls(1.0, 6.0, 10, 2), "strong": cls(3.0, 8.0, 60, 3)}
        if name not in presets:
            raise RenderError(f"unknown noise preset {name!r}; expected one of {sorted(presets)}")
        return presets[name]


def _unit_circle(m: int) -> tuple[F64, F64]:
    th = np.linspace(0.0, 2.0 * np.pi, m, endpoint=False)
    return np.cos(th), np.sin(th)


def _rim_points(centres: F64, radii_or_axes: F64, rot: F64 | None, eyes: F64, cos_t: F64, sin_t: F64) -> F64:
    """Rim circles of spheres (rot None, radii (S,)) or ellipsoids (rot (S,3,3), axes (S,3)) from C camera centres.

    Returns (C, S, M, 3) world points.  The rim is computed on the unit sphere after mapping the primitive to it
    (an affine map preserves tangency), then mapped back.
    """
    if rot is None:
        r = radii_or_axes[None, :, None]                                   # (1, S, 1)
        o = (eyes[:, None, :] - centres[None]) / r                         # (C, S, 3) eye in unit-sphere space
    else:
        o = np.einsum("sji,csj->csi", rot, eyes[:, None, :] - centres[None]) / radii_or_axes[None]
    d2 = np.einsum("csi,csi->cs", o, o)
    if np.any(d2 <= 1.0 + 1e-9):
        raise RenderError("a camera centre lies inside a hand primitive; move the hand or the camera")
    dn = o / np.sqrt(d2)[..., None]
    m = o / d2[..., None]                                                  # rim centre (tangent-plane foot)
    rho = np.sqrt(1.0 - 1.0 / d2)                                          # rim radius on the unit sphere
    helper = np.where(np.abs(dn[..., 0:1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    u = np.cross(dn, helper)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = np.cross(dn, u)
    circ = (m[:, :, None, :] + rho[..., None, None] * (cos_t[None, None, :, None] * u[:, :, None, :]
                                                       + sin_t[None, None, :, None] * v[:, :, None, :]))
    if rot is None:
        return circ * r[..., None] + centres[None, :, None, :]
    return np.einsum("sij,csmj->csmi", rot, circ * radii_or_axes[None, :, None, :]) + centres[None, :, None, :]


class SilhouetteRenderer:
    """Renders mono8 (0/255) silhouettes of :class:`HandPrimitives` for every camera of a rig."""

    def __init__(self, rig: Rig, rim_points: int = 32, background_seed: int = 0) -> None:
        if len(rig) == 0:
            raise RenderError("the rig has no cameras")
        if not 8 <= rim_points <= 256:
            raise RenderError(f"rim_points must be in [8, 256], got {rim_points}")
        self.rig = rig
        self.rim_points = int(rim_points)
        self.background_seed = int(background_seed)
        self._cos, self._sin = _unit_circle(self.rim_points)
        self._eyes = np.stack([c.center for c in rig.cameras])
        self._R = np.stack([c.T_cam_world[:3, :3] for c in rig.cameras])
        self._t = np.stack([c.T_cam_world[:3, 3] for c in rig.cameras])
        self._sizes = [(c.intrinsics.height, c.intrinsics.width) for c in rig.cameras]
        self._backgrounds: list[NDArray[np.uint8]] | None = None

    def project_outlines(self, prims: HandPrimitives) -> tuple[list[NDArray[np.int32]], NDArray[np.intp], F64]:
        """Projected rim points of every primitive for every camera.

        Returns per camera an int32 array (S_all, M, 2) of fixed-point (x16) pixel coordinates, the primitive id
        of each rim (S_all,), and the depth of each rim point (C, S_all, M).
        """
        k = len(prims.cone_ends)
        sph_c = np.concatenate([prims.cone_ends.reshape(-1, 3), prims.slab_corners])
        sph_r = np.concatenate([prims.cone_radii.ravel(), np.full(len(prims.slab_corners), prims.slab_radius)])
        rims = [_rim_points(sph_c, sph_r, None, self._eyes, self._cos, self._sin)]
        ids = [np.repeat(np.arange(k), 2), np.full(len(prims.slab_corners), k)]
        if len(prims.ell_centers):
            rims.append(_rim_points(prims.ell_centers, prims.ell_axes, prims.ell_rot, self._eyes, self._cos,
                                    self._sin))
            ids.append(k + 1 + np.arange(len(prims.ell_centers)))
        pts = np.concatenate(rims, axis=1)                                 # (C, S, M, 3)
        pc = np.einsum("cij,csmj->csmi", self._R, pts) + self._t[:, None, None, :]
        out = []
        for ci, cam in enumerate(self.rig.cameras):
            uv = project_camera_points(cam.intrinsics, pc[ci])
            out.append(np.round(np.clip(uv, -1e5, 1e5) * _SCALE).astype(np.int32))
        return out, np.concatenate(ids), pc[..., 2]

    def render(self, prims: HandPrimitives, noise: SilhouetteNoise | None = None,
               rng: np.random.Generator | None = None) -> list[U8]:
        """Silhouettes (H, W) uint8 0/255 for all cameras; ``noise`` needs ``rng`` (one stream for all cameras)."""
        uvs, ids, depth = self.project_outlines(prims)
        n_prim = int(ids.max()) + 1
        groups = [np.flatnonzero(ids == p) for p in range(n_prim)]
        masks = []
        for ci, (h, w) in enumerate(self._sizes):
            masks.append(fill_hulls((h, w), uvs[ci], np.all(depth[ci] > 1e-3, axis=1), groups))
        if noise is not None and noise.active:
            if rng is None:
                raise RenderError("silhouette noise needs an rng (np.random.Generator) for determinism")
            masks = [apply_noise(m, noise, rng) for m in masks]
        return masks

    def backgrounds(self) -> list[NDArray[np.uint8]]:
        """Static seeded procedural RGB backgrounds, one per camera (made once, then cached)."""
        if self._backgrounds is None:
            self._backgrounds = [procedural_background(h, w, self.background_seed * 1000 + i)
                                 for i, (h, w) in enumerate(self._sizes)]
        return self._backgrounds

    def _noise_bank(self, size: int) -> NDArray[np.int16]:
        """A seeded bank of N(0, 2) integer sensor-noise values, at least ``size`` + 2^20 long (made once)."""
        bank = getattr(self, "_bank", None)
        if bank is None or len(bank) < size + (1 << 20):
            rng = np.random.default_rng([self.background_seed, 0x5E5])
            bank = np.rint(rng.standard_normal(size + (1 << 20), dtype=np.float32) * 2.0).astype(np.int16)
            self._bank = bank
        return bank

    def render_images(self, prims: HandPrimitives, mode: str, rng: np.random.Generator,
                      masks: list[U8] | None = None) -> list[NDArray[np.uint8]]:
        """Gray (H, W) or colour rgb8 (H, W, 3) frames: a shaded skin-coloured hand over the static background.

        ``masks`` are the (possibly noisy) silhouettes to composite; rendered clean when omitted.  Sensor noise
        (sigma 2 grey levels) comes from ``rng``.
        """
        if mode not in ("gray", "color"):
            raise RenderError(f"image mode must be 'gray' or 'color', got {mode!r}")
        if masks is None:
            masks = self.render(prims)
        skin = np.asarray(SKIN_RGB, dtype=np.float32)
        out = []
        for m, bg in zip(masks, self.backgrounds()):
            img = bg.copy()
            x0, y0, bw, bh = cv2.boundingRect(m)
            if bw and bh:
                x1, y1 = x0 + bw, y0 + bh
                roi = m[y0:y1, x0:x1] > 0
                dist = cv2.distanceTransform(roi.astype(np.uint8), cv2.DIST_L2, 3)
                shade = 0.72 + 0.28 * np.clip(dist / 10.0, 0.0, 1.0)      # darker toward the outline
                sub = img[y0:y1, x0:x1]
                sub[roi] = np.rint(shade[roi][:, None] * skin[None, :]).astype(np.uint8)
            # Sensor noise (sigma 2 grey levels): a window of a seeded noise bank at an offset drawn from ``rng``.
            bank = self._noise_bank(img.size)
            off = int(rng.integers(0, len(bank) - img.size + 1))
            noisy = img.astype(np.int16)
            noisy += bank[off:off + img.size].reshape(img.shape)
            img = np.clip(noisy, 0, 255).astype(np.uint8)
            if mode == "gray":
                img = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.uint8, copy=False)
            out.append(img)
        return out


def procedural_background(height: int, width: int, seed: int) -> NDArray[np.uint8]:
    """A seeded, static, textured RGB background: smooth multi-octave colour noise plus a few cool-toned boxes."""
    rng = np.random.default_rng(seed)
    acc = np.zeros((height, width, 3), dtype=np.float32)
    for octave, amp in ((8, 50.0), (32, 25.0), (128, 12.0)):
        small = rng.uniform(-1.0, 1.0, size=(max(2, height * octave // width), octave, 3)).astype(np.float32)
        acc += amp * cv2.resize(small, (width, height), interpolation=cv2.INTER_CUBIC)
    base = np.array([70.0, 95.0, 110.0], dtype=np.float32)            # grey-blue room
    img = base[None, None, :] + acc
    for _ in range(6):
        x0, y0 = int(rng.integers(0, width)), int(rng.integers(0, height))
        x1, y1 = x0 + int(rng.integers(20, width // 3)), y0 + int(rng.integers(20, height // 3))
        col = tuple(float(c) for c in rng.uniform([20, 60, 60], [90, 160, 200]))
        cv2.rectangle(img, (x0, y0), (x1, y1), col, thickness=-1)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def apply_noise(mask: U8, noise: SilhouetteNoise, rng: np.random.Generator) -> U8:
    """Corrupt one silhouette: smooth boundary jitter inside a band around the outline, then speckle blobs."""
    out = mask.copy()
    h, w = mask.shape
    if noise.jitter_px > 0:
        bx, by, bw, bh = cv2.boundingRect(mask)
        if bw and bh:
            pad = int(np.ceil(3 * noise.jitter_px + 2 * noise.jitter_scale_px))
            x0, x1 = max(bx - pad, 0), min(bx + bw + pad, w)
            y0, y1 = max(by - pad, 0), min(by + bh + pad, h)
            roi = (mask[y0:y1, x0:x1] > 0).astype(np.float32)
            dist_in = cv2.distanceTransform(roi.astype(np.uint8), cv2.DIST_L2, 5)
            dist_out = cv2.distanceTransform((1 - roi).astype(np.uint8), cv2.DIST_L2, 5)
            sdist = dist_in - dist_out                                     # > 0 inside, px
            rh, rw = roi.shape
            gh = max(2, int(np.ceil(rh / noise.jitter_scale_px)) + 1)
            gw = max(2, int(np.ceil(rw / noise.jitter_scale_px)) + 1)
            field = rng.uniform(-1.0, 1.0, size=(gh, gw)).astype(np.float32)
            field = cv2.resize(field, (rw, rh), interpolation=cv2.INTER_CUBIC) * noise.jitter_px
            out[y0:y1, x0:x1] = np.where(sdist + field > 0.5, 255, 0).astype(np.uint8)
    for k in range(int(noise.speckle_count)):
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        r = int(rng.integers(1, noise.speckle_max_radius_px + 1))
        cv2.circle(out, (x, y), r, 255 if k % 2 == 0 else 0, thickness=-1)
    return out
