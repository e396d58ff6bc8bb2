"""The simulator's hand surface: smooth convex primitives driven by the profile and the forward kinematics.

This is deliberately NOT the tracker's representation (a calibrated voxel surface or quadrics per link):

* every phalanx and metacarpal is a *round cone* (the convex hull of two spheres, a tapered capsule) from its
  proximal joint to the next joint; the girth radius of a segment (``profile.radii``) is its radius at the
  proximal joint and it tapers to the next segment's girth; the distal phalanx tapers to 0.85 x its girth and its
  end sphere is tangent to the tip keypoint, so the fingertip keypoint lies on the surface;
* the palm is a rounded slab: a planar convex quadrilateral (wrist edge to the index and pinky MCP heads) swept by
  a ball of radius ``palm.thickness / 2`` (a Minkowski sum, i.e. the convex hull of 4 spheres);
* the thenar bulk is an ellipsoid along the thumb metacarpal, shifted toward the palm.

Because each primitive is convex and the pinhole projection maps segments to segments, the silhouette of a
primitive is exactly the convex hull of the projected silhouettes of its spheres/ellipsoid, which the renderer
draws.  :func:`voxelize` rasterizes the same solid in 3D with exact signed-distance tests.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.kinematics import HandKinematics
from hand_msgs_py.profile import HandProfile
from hand_msgs_py.skeleton import FINGER_SEGMENTS, FINGERS, KEYPOINT_INDEX, LINK_INDEX, N_JOINTS, THUMB, THUMB_SEGMENTS

from .errors import RenderError

F64 = NDArray[np.float64]
TIP_TAPER = 0.85
_KIN_CACHE: dict[int, tuple[HandProfile, HandKinematics]] = {}


@dataclass
class HandPrimitives:
    """World-frame primitives of one hand pose.

    ``cone_ends`` (K, 2, 3) and ``cone_radii`` (K, 2): round cones (convex hull of the two end spheres);
    ``cone_links`` (K,) the skeleton link index of each; ``slab_corners`` (4, 3) and ``slab_radius``: the palm;
    ``ell_centers`` (E, 3), ``ell_rot`` (E, 3, 3) (columns = semi-axis directions) and ``ell_axes`` (E, 3).
    """

    cone_ends: F64
    cone_radii: F64
    cone_links: NDArray[np.intp]
    slab_corners: F64
    slab_radius: float
    ell_centers: F64
    ell_rot: F64
    ell_axes: F64
    keypoints: F64

    def spheres(self) -> tuple[F64, F64]:
        """All spheres whose convex hulls (per primitive) make the surface: centres (S, 3) and radii (S,)."""
        c = np.concatenate([self.cone_ends.reshape(-1, 3), self.slab_corners])
        r = np.concatenate([self.cone_radii.ravel(), np.full(len(self.slab_corners), self.slab_radius)])
        return c, r

    def bounds(self, margin: float = 0.0) -> tuple[F64, F64]:
        """Axis-aligned bounding box (lo, hi) of the solid, grown by ``margin``."""
        c, r = self.spheres()
        lo = (c - r[:, None]).min(axis=0)
        hi = (c + r[:, None]).max(axis=0)
        if len(self.ell_centers):
            ext = np.sqrt(np.einsum("eij,ej->ei", self.ell_rot ** 2, self.ell_axes ** 2))
            lo = np.minimum(lo, (self.ell_centers - ext).min(axis=0))
            hi = np.maximum(hi, (self.ell_centers + ext).max(axis=0))
        return lo - margin, hi + margin


def _kinematics(profile: HandProfile) -> HandKinematics:
    """A cached HandKinematics per profile object (FK set-up reads the profile once)."""
    hit = _KIN_CACHE.get(id(profile))
    if hit is None or hit[0] is not profile:
        if len(_KIN_CACHE) > 32:
            _KIN_CACHE.clear()
        hit = (profile, HandKinematics(profile))
        _KIN_CACHE[id(profile)] = hit
    return hit[1]


def _check_pose(q: ArrayLike, wrist: ArrayLike | None) -> tuple[F64, F64 | None]:
    qa = np.asarray(q, dtype=float)
    if qa.shape != (N_JOINTS,) or not np.all(np.isfinite(qa)):
        raise RenderError(f"q must be a finite ({N_JOINTS},) joint vector, got shape {qa.shape}")
    if wrist is None:
        return qa, None
    w = np.asarray(wrist, dtype=float)
    if w.shape not in ((4, 4), (6,)) or not np.all(np.isfinite(w)):
        raise RenderError(f"wrist must be a finite (4, 4) transform or (6,) [x y z roll pitch yaw], got {w.shape}")
    return qa, w[None]



DIGIT_CHAINS: tuple[tuple[str, tuple[str, ...], tuple[str, ...]], ...] = (
    *((f, ("cmc", "mcp", "pip", "dip", "tip"), FINGER_SEGMENTS) for f in FINGERS),
    (THUMB, ("cmc", "mcp", "ip", "tip"), THUMB_SEGMENTS))
"""Per digit: its keypoints from the base to the tip and the segments between them."""


def digit_chains(profile: HandProfile, kp: F64) -> Iterator[tuple[str, tuple[str, ...], list[F64], list[float]]]:
    """Per digit of ``profile`` posed with keypoints ``kp`` (K, 3): its name, segment names, the keypoints along it
    and the radius at each of them (the profile's, the tip's tapered by :data:`TIP_TAPER`)."""
    for f, names, segs in DIGIT_CHAINS:
        rr = [float(r) for r in profile.radii[f]] + [float(profile.radii[f][-1]) * TIP_TAPER]
        yield f, segs, [kp[KEYPOINT_INDEX[f"{f}_{n}"]] for n in names], rr

def hand_primitives(profile: HandProfile, q: ArrayLike, wrist: ArrayLike | None = None) -> HandPrimitives:
    """Primitives of ``profile`` at joint vector ``q`` (29,) and wrist pose (4x4 or [x y z r p y]; None = origin)."""
    qa, w = _check_pose(q, wrist)
    fk = _kinematics(profile).fk(qa[None], w)
    kp = fk.keypoints[0]
    lr = fk.link_R[0]
    ends, radii, links = [], [], []
    for f, segs, pts, rr in digit_chains(profile, kp):
        for s, seg in enumerate(segs):
            a, b = pts[s], pts[s + 1]
            if seg == "distal":
                b = b - lr[LINK_INDEX[f"{f}_distal"], :, 0] * rr[-1]
            ends.append((a, b))
            radii.append((rr[s], rr[s + 1]))
            links.append(LINK_INDEX[f"{f}_{seg}"])

    # Palm slab: a quadrilateral in the palm plane (wrist frame z = 0), rigid with the palm link.
    pal = profile.palm
    rs = pal.thickness / 2.0
    mcp_i = _kinematics(profile).keypoints(np.zeros(N_JOINTS))[0]
    xi, yi = mcp_i[KEYPOINT_INDEX["index_mcp"], :2]
    xp, yp = mcp_i[KEYPOINT_INDEX["pinky_mcp"], :2]
    inset = 0.35 * rs
    base_half = 0.5 * max(pal.width - 2 * rs, 0.01) * 0.8
    local = np.array([[xi - inset, yi, 0.0], [xp - inset, yp, 0.0],
                      [0.006, -base_half, 0.0], [0.006, base_half, 0.0]])
    r0, p0 = fk.link_R[0, LINK_INDEX["palm"]], fk.link_p[0, LINK_INDEX["palm"]]
    slab = local @ r0.T + p0

    # Thenar eminence: ellipsoid along the thumb metacarpal, pushed toward the palm (-z of the wrist).
    rt = lr[LINK_INDEX[f"{THUMB}_metacarpal"]]
    lt = profile.links[THUMB][0]
    centre = (kp[KEYPOINT_INDEX[f"{THUMB}_cmc"]] + rt[:, 0] * (0.45 * lt) - r0[:, 2] * (0.25 * pal.thickness)
              - r0[:, 1] * (0.1 * lt))
    axes = np.array([0.62 * lt, 1.3 * profile.radii[THUMB][0], 1.05 * profile.radii[THUMB][0]])
    return HandPrimitives(
        cone_ends=np.asarray(ends, dtype=float), cone_radii=np.asarray(radii, dtype=float),
        cone_links=np.asarray(links, dtype=np.intp), slab_corners=slab, slab_radius=float(rs),
        ell_centers=centre[None], ell_rot=rt[None].copy(), ell_axes=axes[None], keypoints=kp)


def sd_round_cones(p: ArrayLike, a: ArrayLike, b: ArrayLike, ra: ArrayLike, rb: ArrayLike) -> F64:
    """Exact signed distance of points (N, 3) to K round cones (convex hulls of spheres (a, ra), (b, rb)) -> (N, K)."""
    p = np.asarray(p, dtype=float)[:, None, :]
    a = np.asarray(a, dtype=float)[None]
    b = np.asarray(b, dtype=float)[None]
    ra = np.asarray(ra, dtype=float)[None]
    rb = np.asarray(rb, dtype=float)[None]
    ba = b - a
    l2 = np.maximum(np.einsum("nkj,nkj->nk", ba, ba), 1e-18)
    rr = ra - rb
    a2 = l2 - rr * rr
    il2 = 1.0 / l2
    pa = p - a
    y = np.einsum("nkj,nkj->nk", pa, ba)
    z = y - l2
    d = pa * l2[..., None] - ba * y[..., None]
    x2 = np.einsum("nkj,nkj->nk", d, d)
    y2 = y * y * l2
    z2 = z * z * l2
    k = np.sign(rr) * rr * rr * x2
    near_b = np.sign(z) * a2 * z2 > k
    near_a = np.sign(y) * a2 * y2 < k
    side = (np.sqrt(np.maximum(x2 * a2 * il2, 0.0)) + y * rr) * il2 - ra
    out = np.where(near_a, np.sqrt(x2 + y2) * il2 - ra, side)
    return np.where(near_b, np.sqrt(x2 + z2) * il2 - rb, out)


def sd_slab(p: ArrayLike, corners: ArrayLike, radius: float) -> F64:
    """Signed distance (N,) to a planar convex polygon (M, 3) swept by a ball of ``radius``."""
    p = np.asarray(p, dtype=float)
    c = np.asarray(corners, dtype=float)
    o = c.mean(axis=0)
    n = np.cross(c[1] - c[0], c[2] - c[0])
    n /= np.linalg.norm(n)
    e1 = c[0] - o
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    rel = p - o
    dz = rel @ n
    uv = np.stack([rel @ e1, rel @ e2], axis=-1)
    cuv = np.stack([(c - o) @ e1, (c - o) @ e2], axis=-1)
    # Orient the polygon counter-clockwise in (e1, e2).
    area = np.sum(cuv[:, 0] * np.roll(cuv[:, 1], -1) - np.roll(cuv[:, 0], -1) * cuv[:, 1])
    if area < 0:
        cuv = cuv[::-1]
    a, b = cuv, np.roll(cuv, -1, axis=0)
    ab = b - a
    ap = uv[:, None, :] - a[None]
    cross = ab[None, :, 0] * ap[..., 1] - ab[None, :, 1] * ap[..., 0]
    inside = np.all(cross >= 0, axis=1)
    t = np.clip(np.einsum("nmj,mj->nm", ap, ab) / np.einsum("mj,mj->m", ab, ab)[None], 0.0, 1.0)
    dvec = ap - t[..., None] * ab[None]
    din = np.sqrt(np.min(np.einsum("nmj,nmj->nm", dvec, dvec), axis=1))
    din = np.where(inside, 0.0, din)
    return np.sqrt(din * din + dz * dz) - radius


def inside_ellipsoids(p: ArrayLike, centers: ArrayLike, rot: ArrayLike, axes: ArrayLike) -> NDArray[np.bool_]:
    """(N,) True where a point lies inside any of the ellipsoids."""
    p = np.asarray(p, dtype=float)
    out = np.zeros(len(p), dtype=bool)
    for c, r, s in zip(np.asarray(centers), np.asarray(rot), np.asarray(axes)):
        loc = (p - c) @ r / s
        out |= np.einsum("nj,nj->n", loc, loc) <= 1.0
    return out


def inside(prims: HandPrimitives, pts: ArrayLike) -> NDArray[np.bool_]:
    """(N,) True where world points ``pts`` lie inside the hand solid."""
    p = np.asarray(pts, dtype=float).reshape(-1, 3)
    sd = sd_round_cones(p, prims.cone_ends[:, 0], prims.cone_ends[:, 1], prims.cone_radii[:, 0],
                        prims.cone_radii[:, 1])
    res = np.any(sd <= 0.0, axis=1)
    res |= sd_slab(p, prims.slab_corners, prims.slab_radius) <= 0.0
    res |= inside_ellipsoids(p, prims.ell_centers, prims.ell_rot, prims.ell_axes)
    return res


def voxelize(profile: HandProfile, q: ArrayLike, wrist: ArrayLike | None = None, leaf_size: float = 0.002,
             bounds: tuple[ArrayLike, ArrayLike] | None = None) -> NDArray[np.float32]:
    """(N, 3) float32 centres of the grid cells whose centre is inside the true hand solid.

    The grid is aligned to multiples of ``leaf_size`` in ``world`` (cell centres at (i + 0.5) * leaf_size) and
    restricted to the primitives' bounding box, intersected with ``bounds`` = (lo, hi) when given.  Each primitive
    is tested only on the sub-block of its own bounding box.
    """
    if not (np.isfinite(leaf_size) and 1e-4 <= leaf_size <= 0.05):
        raise RenderError(f"leaf_size must be in [0.0001, 0.05] m, got {leaf_size}")
    return voxelize_primitives(hand_primitives(profile, q, wrist), leaf_size, bounds)


def voxelize_primitives(prims: HandPrimitives, leaf_size: float = 0.002,
                        bounds: tuple[ArrayLike, ArrayLike] | None = None) -> NDArray[np.float32]:
    """:func:`voxelize` for already computed primitives."""
    lo, hi = prims.bounds()
    if bounds is not None:
        blo, bhi = (np.asarray(v, dtype=float).reshape(3) for v in bounds)
        lo, hi = np.maximum(lo, blo), np.minimum(hi, bhi)
        if np.any(hi <= lo):
            return np.zeros((0, 3), dtype=np.float32)
    i0 = np.ceil(lo / leaf_size - 0.5).astype(int)
    i1 = np.floor(hi / leaf_size - 0.5).astype(int)
    shape = tuple(int(v) for v in np.maximum(i1 - i0 + 1, 0))
    occ = np.zeros(shape, dtype=bool)
    if min(shape) == 0:
        return np.zeros((0, 3), dtype=np.float32)

    def block(plo: F64, phi: F64) -> tuple[tuple[slice, ...], F64] | None:
        a = np.maximum(np.ceil(plo / leaf_size - 0.5).astype(int) - i0, 0)
        b = np.minimum(np.floor(phi / leaf_size - 0.5).astype(int) - i0 + 1, shape)
        if np.any(b <= a):
            return None
        axes = [(np.arange(a[k], b[k]) + i0[k] + 0.5) * leaf_size for k in range(3)]
        g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        return (slice(a[0], b[0]), slice(a[1], b[1]), slice(a[2], b[2])), g

    for k in range(len(prims.cone_ends)):
        e, r = prims.cone_ends[k], prims.cone_radii[k]
        blk = block((e - r[:, None]).min(axis=0), (e + r[:, None]).max(axis=0))
        if blk is not None:
            sl, g = blk
            sd = sd_round_cones(g, e[None, 0], e[None, 1], r[None, 0], r[None, 1])[:, 0]
            occ[sl] |= (sd <= 0.0).reshape(occ[sl].shape)
    c, rs = prims.slab_corners, prims.slab_radius
    blk = block(c.min(axis=0) - rs, c.max(axis=0) + rs)
    if blk is not None:
        sl, g = blk
        occ[sl] |= (sd_slab(g, c, rs) <= 0.0).reshape(occ[sl].shape)
    for c, r, s in zip(prims.ell_centers, prims.ell_rot, prims.ell_axes):
        ext = np.sqrt((r ** 2) @ (s ** 2))
        blk = block(c - ext, c + ext)
        if blk is not None:
            sl, g = blk
            occ[sl] |= inside_ellipsoids(g, c[None], r[None], s[None]).reshape(occ[sl].shape)
    idx = np.argwhere(occ)
    return ((idx + i0 + 0.5) * leaf_size).astype(np.float32)
