"""The tracker's geometric hand model: tapered capsules on the profile's links, and fixed samples on its surface.

Every observation term (:mod:`hand_ukf.observation`) compares this model with a frame.  :class:`HandModel` moves it
to a batch of poses at once (:meth:`HandModel.poses`: one batched forward kinematics, then the capsule end points in
the world); :class:`SurfaceSamples` are fixed link-frame points on the model's surface, moved by a few batched
matmuls.  Three ways to place the samples:

* rationed on the capsules (:func:`capsule_samples`): each capsule gets its area share, at least a floor, distal
  phalanges twice their share plus points on the tip cap (the fingertips carry most of the flexion signal);
* rationed on the profile's calibrated :class:`~hand_msgs_py.profile.SurfaceModel` (:func:`surface_samples`:
  farthest-point sampling per link);
* the thesis's: drawn at random over the whole surface, no rationing (:func:`thesis_samples`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.kinematics import FKResult, HandKinematics
from hand_msgs_py.profile import HandProfile
from hand_msgs_py.skeleton import FINGERS, KEYPOINT_INDEX, LINK_INDEX, N_JOINTS, THUMB

from .errors import ObservationError
from .kernels import capsule_distances

F64 = NDArray[np.float64]
TIP_TAPER = 0.85


# ----------------------------------------------------------------------------------------------- capsules

@dataclass
class CapsuleModel:
    """Tapered capsules attached to links (coordinates in link frames)."""

    link: NDArray[np.intp]   # (S,)
    a: F64                   # (S, 3)
    b: F64                   # (S, 3)
    ra: F64                  # (S,)
    rb: F64                  # (S,)


def capsule_model(profile: HandProfile) -> CapsuleModel:
    """Capsules of every finger/thumb segment (proximal joint to the next, the distal one ending at the tip) plus
    four palm capsules spanning the wrist edge to the MCP heads (a rounded slab of the palm thickness)."""
    links, a, b, ra, rb = [], [], [], [], []
    for d in FINGERS + (THUMB,):
        segs = ("metacarpal", "proximal", "middle", "distal") if d != THUMB else ("metacarpal", "proximal", "distal")
        rr = list(profile.radii[d]) + [profile.radii[d][-1] * TIP_TAPER]
        for s, seg in enumerate(segs):
            length = profile.links[d][s]
            r0, r1 = rr[s], rr[s + 1]
            end = length - r1 if seg == "distal" else length
            links.append(LINK_INDEX[f"{d}_{seg}"])
            a.append((0.0, 0.0, 0.0))
            b.append((max(end, 0.3 * length), 0.0, 0.0))
            ra.append(r0 * (1.3 if (d == THUMB and seg == "metacarpal") else 1.0))
            rb.append(r1)
    kp = HandKinematics(profile).keypoints(np.zeros(N_JOINTS))[0]
    rs = profile.palm.thickness / 2.0
    half = 0.4 * max(profile.palm.width - 2 * rs, 0.01)
    mcp_i, mcp_p = kp[KEYPOINT_INDEX["index_mcp"]], kp[KEYPOINT_INDEX["pinky_mcp"]]
    for u in np.linspace(0.0, 1.0, 4):
        top = (1 - u) * mcp_i + u * mcp_p
        links.append(LINK_INDEX["palm"])
        a.append((0.006, (1 - 2 * u) * half, 0.0))
        b.append((top[0] - 0.35 * rs, top[1], 0.0))
        ra.append(rs)
        rb.append(rs)
    return CapsuleModel(np.asarray(links, dtype=np.intp), np.asarray(a, float), np.asarray(b, float),
                        np.asarray(ra, float), np.asarray(rb, float))


def seg_dist(v: F64, a: F64, b: F64, ra: F64, rb: F64, len2: F64 | None = None) -> F64:
    """Distance from points v to tapered capsules (a, b, ra, rb), clipped at 0 inside; broadcasting.
    ``len2`` (the squared axis lengths, rigid per capsule) saves recomputing |b - a|^2."""
    ab = b - a
    w = v - a
    if len2 is None:
        len2 = np.einsum("...i,...i->...", ab, ab)
    t = np.clip(np.einsum("...i,...i->...", w, ab) / np.maximum(len2, 1e-12), 0.0, 1.0)
    w -= t[..., None] * ab
    return np.maximum(np.sqrt(np.einsum("...i,...i->...", w, w)) - (ra + t * (rb - ra)), 0.0)


def soft_cap(d: F64, c: float) -> F64:
    """``c tanh(d / c)``: about ``d`` when small, never more than ``c`` (outliers cannot dominate the update)."""
    return c * np.tanh(d / c)


@dataclass(frozen=True)
class PoseBatch:
    """The model at N poses: the batched forward kinematics and the capsules' end points (N, S, 3) in the world."""

    fk: FKResult
    a: F64
    b: F64

    def __len__(self) -> int:
        return int(self.a.shape[0])


class HandModel:
    """One profile's kinematics and capsule model, moved to batches of poses."""

    def __init__(self, profile: HandProfile) -> None:
        self.profile = profile
        self.kin = HandKinematics(profile)
        self.caps = capsule_model(profile)
        self.len2 = np.sum((self.caps.b - self.caps.a) ** 2, axis=1)

    def poses(self, q: F64, wrist: F64) -> PoseBatch:
        """(N, 29) joint vectors and (N, 6) wrist poses -> the model at those poses."""
        fk = self.kin.fk(q, wrist)
        r = fk.link_R[:, self.caps.link]                                   # (N, S, 3, 3)
        p = fk.link_p[:, self.caps.link]
        a = np.einsum("nsij,sj->nsi", r, self.caps.a) + p
        b = np.einsum("nsij,sj->nsi", r, self.caps.b) + p
        return PoseBatch(fk, a, b)

    def nearest_capsule_distance(self, pts: F64, poses: PoseBatch) -> F64:
        """(V, 3) points -> (N, V) distance to the nearest capsule surface of each pose (every capsule considered,
        0 inside)."""
        c = self.caps
        v = np.ascontiguousarray(pts, dtype=float)
        every = np.ascontiguousarray(np.broadcast_to(np.arange(len(c.ra), dtype=np.intp), (len(v), len(c.ra))))
        return capsule_distances(v, np.ascontiguousarray(poses.a), np.ascontiguousarray(poses.b), c.ra, c.rb, every)

    def shrunk(self, local: F64, link: NDArray[np.intp], shrink: float) -> F64:
        """Link-frame points moved toward the axis of the nearest capsule of their link (0 = on the axis, 1 =
        unchanged): a calibrated girth that is too big then does not put them outside the true silhouettes."""
        out = local.copy()
        for k in np.unique(link):
            sel = link == k
            caps = np.flatnonzero(self.caps.link == k)
            if len(caps) == 0:
                continue
            a, b = self.caps.a[caps][None], self.caps.b[caps][None]             # (1, S_k, 3)
            ab = b - a
            w = local[sel][:, None] - a
            t = np.clip(np.sum(w * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-12), 0.0, 1.0)
            foot = a + t[..., None] * ab                                         # (P_k, S_k, 3)
            d = np.linalg.norm(local[sel][:, None] - foot, axis=2)
            f = foot[np.arange(len(d)), np.argmin(d, axis=1)]
            out[sel] = f + shrink * (local[sel] - f)
        return out


# ----------------------------------------------------------------------------------------------- surface samples

class SurfaceSamples:
    """Fixed sample points on the model (link ids (P,), link-frame points (P, 3)), sorted by link so that one matmul
    per link moves a whole batch of poses."""

    def __init__(self, link: ArrayLike, local: ArrayLike) -> None:
        link = np.asarray(link, dtype=np.intp)
        local = np.asarray(local, dtype=float)
        order = np.argsort(link, kind="stable")
        self.link, self.local = link[order], local[order]
        links, start = np.unique(self.link, return_index=True)
        self._groups = [(int(k), self.local[a:b].T.copy())
                        for k, a, b in zip(links, start, list(start[1:]) + [len(self.link)])]

    def __len__(self) -> int:
        return len(self.link)

    def world(self, poses: PoseBatch) -> F64:
        """(N, P, 3) world positions of the samples at every pose of the batch."""
        r, p = poses.fk.link_R, poses.fk.link_p
        out = [np.matmul(r[:, k], blk).transpose(0, 2, 1) + p[:, k, None, :] for k, blk in self._groups]
        return np.concatenate(out, axis=1)

    def even_subset(self, n: int) -> NDArray[np.intp]:
        """Indices of ``n`` samples spread evenly over the (link-sorted) samples, so every link keeps its share."""
        n = min(int(n), len(self))
        return np.unique(np.linspace(0, len(self) - 1, n).round().astype(np.intp)[:n])


def _capsule_surface(cap: CapsuleModel, k: int, n: int, rng: np.random.Generator | None) -> F64:
    """``n`` surface points of capsule ``k`` in its link frame: a staggered grid of stations x angles (fixed), or
    uniform random points when ``rng`` is given."""
    a, b, ra, rb = cap.a[k], cap.b[k], cap.ra[k], cap.rb[k]
    if rng is None:
        stations = max(2, int(round(np.sqrt(n / 3.0))))
        per = int(np.ceil(n / stations))
        t = np.repeat((np.arange(stations) + 0.5) / stations, per)
        phi = (np.tile(np.arange(per), stations) + 0.5 * np.repeat(np.arange(stations) % 2, per)) * 2 * np.pi / per
        t, phi = t[:n], phi[:n]
    else:
        t, phi = rng.uniform(0, 1, n), rng.uniform(0, 2 * np.pi, n)
    r = ra + t * (rb - ra)
    axis = b - a
    return a + t[:, None] * axis + r[:, None] * np.stack([np.zeros(n), np.cos(phi), np.sin(phi)], axis=1)


def _tip_cap(cap: CapsuleModel, k: int, n: int) -> F64:
    """``n`` points on the hemispherical end cap of capsule ``k`` (fingertips)."""
    psi = np.linspace(0.0, 0.45 * np.pi, n)
    phi = np.arange(n) * 2.4
    r = cap.rb[k]
    return cap.b[k] + r * np.stack([np.cos(psi), np.sin(psi) * np.cos(phi), np.sin(psi) * np.sin(phi)], axis=1)


def _areas(cap: CapsuleModel) -> F64:
    return 2 * np.pi * 0.5 * (cap.ra + cap.rb) * np.linalg.norm(cap.b - cap.a, axis=1)


def _ration(weights: F64, total: int, floor: int) -> NDArray[np.intp]:
    """Integer shares of ``total`` proportional to ``weights`` with at least ``floor`` each."""
    w = np.asarray(weights, float)
    return np.maximum(floor, np.floor(total * w / w.sum())).astype(int)


def capsule_samples(cap: CapsuleModel, total: int, floor: int = 6) -> tuple[NDArray[np.intp], F64]:
    """Rationed fixed samples on the capsule model: (link ids (P,), link-frame points (P, 3)).

    Each capsule gets its area share of ``total`` but at least ``floor``; distal phalanges get twice their share
    plus 6 points on the tip cap, because the fingertips carry most of the flexion signal."""
    share = _ration(_areas(cap), total, floor)
    ids, pts = [], []
    distal = {LINK_INDEX[f"{d}_distal"] for d in FINGERS + (THUMB,)}
    for k, n in enumerate(share):
        tip = int(cap.link[k]) in distal
        p = _capsule_surface(cap, k, int(2 * n if tip else n), None)
        if tip:
            p = np.concatenate([p, _tip_cap(cap, k, 6)])
        ids.append(np.full(len(p), cap.link[k]))
        pts.append(p)
    return np.concatenate(ids).astype(np.intp), np.concatenate(pts)


def thesis_samples(cap: CapsuleModel, total: int, seed: int = 0) -> tuple[NDArray[np.intp], F64]:
    """The thesis's sampling: ``total`` points drawn at random over the whole model surface (no rationing)."""
    rng = np.random.default_rng(seed)
    areas = _areas(cap)
    counts = rng.multinomial(total, areas / areas.sum())
    ids = np.concatenate([np.full(c, cap.link[k]) for k, c in enumerate(counts)]).astype(np.intp)
    pts = np.concatenate([_capsule_surface(cap, k, int(c), rng) for k, c in enumerate(counts)])
    return ids, pts


def _fps(points: F64, n: int) -> NDArray[np.intp]:
    """Farthest-point sampling of ``n`` indices (deterministic: starts at the point farthest from the centroid)."""
    if n >= len(points):
        return np.arange(len(points))
    sel = [int(np.argmax(np.linalg.norm(points - points.mean(0), axis=1)))]
    d = np.linalg.norm(points - points[sel[0]], axis=1)
    for _ in range(n - 1):
        i = int(np.argmax(d))
        sel.append(i)
        d = np.minimum(d, np.linalg.norm(points - points[i], axis=1))
    return np.asarray(sel, dtype=np.intp)


def surface_samples(link: ArrayLike, points: ArrayLike, total: int, floor: int = 6, thesis: bool = False,
                    seed: int = 0) -> tuple[NDArray[np.intp], F64]:
    """Samples of a calibrated surface (link ids, link-frame points): rationed farthest-point per link (ours), or
    a plain random subset of all points (``thesis``)."""
    link = np.asarray(link, dtype=np.intp)
    pts = np.asarray(points, dtype=float)
    if len(pts) == 0:
        raise ObservationError("the profile's surface has no points")
    if thesis:
        idx = np.sort(np.random.default_rng(seed).choice(len(pts), min(total, len(pts)), replace=False))
        return link[idx], pts[idx]
    present = np.unique(link)
    counts = np.array([np.sum(link == k) for k in present], float)
    share = _ration(counts, total, floor)
    ids, out = [], []
    for k, n in zip(present, share):
        sub = pts[link == k]
        sel = _fps(sub, int(n))
        ids.append(np.full(len(sel), k))
        out.append(sub[sel])
    return np.concatenate(ids).astype(np.intp), np.concatenate(out)


def model_samples(model: HandModel, total: int, floor: int, surface: str, thesis: bool = False,
                  seed: int = 0) -> SurfaceSamples:
    """The model term's samples: on the profile's calibrated surface when ``surface == "profile"`` and it has one,
    else on the capsules; rationed per link, or drawn the thesis's way (``thesis``)."""
    surf = model.profile.surface
    if surface == "profile" and surf is not None and len(surf.points):
        return SurfaceSamples(*surface_samples(surf.link, surf.points, total, floor, thesis, seed))
    if thesis:
        return SurfaceSamples(*thesis_samples(model.caps, total, seed))
    return SurfaceSamples(*capsule_samples(model.caps, total, floor))
