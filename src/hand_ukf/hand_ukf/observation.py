"""Observation model: how well a hand pose explains one voxel cloud, for all sigma points at once.

Two terms (``kind="ours"``), both target 0:

1. **model -> voxels** (the thesis's term, Sec. 4.4.3, with its sampling weakness fixed): ``P`` points at *fixed*
   locations on the tracker's model surface, *rationed per link* (each link gets a share proportional to its area,
   with a floor, so samples cannot bunch up on the palm).  Each point's value is its distance to the voxel hull,
   0 inside.  The surface is the profile's calibrated :class:`SurfaceModel` (points in link frames, subsampled per
   link by farthest-point sampling) or, without one, points on the tracker's own capsule model of the profile.
2. **voxels -> model** (new; the thesis notes a model wholly inside the hull gets no pull): ``M`` voxels drawn at
   random each frame, balanced over the capsules nearest to them at the predicted mean (4M candidates, each drawn
   with weight 1 / the number of candidates sharing its nearest capsule, so thin fingers are not outvoted by the
   palm); each one's distance to the nearest model capsule surface (point-to-segment distance minus
   the tapered radius, 0 inside).  The candidate capsules of each voxel are its ``k_links`` nearest at the predicted
   mean, so the cost is (2n+1) x M x k.

Distances go through a soft cap ``c tanh(d / c)`` (``max_distance`` for the model term, the smaller ``voxel_cap``
for the voxel term) so that gross outliers cannot dominate the least-squares update.  The voxel term's cap is small
because a visual hull is bigger than the hand (webs between fingers, the pocket under curled fingers): a phantom
voxel 10 mm from the true surface then adds an almost constant value with almost no gradient instead of pulling.

The voxel distance is looked up in ONE distance field per frame: the cloud is rasterized into an occupancy grid of
``grid_cell`` (a cell is occupied when at least half of it is covered by voxels) over the cloud's bounding box plus
a margin; an exact Euclidean distance transform (:func:`hand_ukf.kernels.edt`) gives each empty cell centre's
distance to the nearest occupied one; the field stores ``edt - cell/2`` outside and ``-cell/2`` inside, so its
trilinear interpolation (:func:`hand_ukf.kernels.trilinear`) crosses 0 at the boundary between occupied and empty
cells.  Points beyond the grid get the distance to the grid box added.

``kind="thesis"`` is the thesis's observation for the ablation: a fixed random sample of ``thesis_samples`` (400)
model surface points drawn without per-link rationing, the outside distance only, no voxel term.

``kind="silhouette"`` (the tracker's default; needs the camera rig) keeps term 1 and replaces term 2 by
:class:`hand_ukf.silhouette_obs.SilhouetteObservation`: an even subset of the model samples projected into every
camera against the hull's silhouettes, and silhouette pixels that the projected capsules must cover (no phantom
volume there: the hull's silhouettes are the input silhouettes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from hand_msgs_py.camera import Rig
from hand_msgs_py.kinematics import HandKinematics
from hand_msgs_py.profile import HandProfile
from hand_msgs_py.skeleton import FINGERS, KEYPOINT_INDEX, LINK_INDEX, N_JOINTS, THUMB

from .errors import ObservationError
from .kernels import capsule_distances, edt as edt_grid, rasterize, trilinear
from .silhouette_obs import SilhouetteObservation
from .state import StateLayout

F64 = NDArray[np.float64]
TIP_TAPER = 0.85


# ----------------------------------------------------------------------------------------------- model geometry

@dataclass
class CapsuleModel:
    """The tracker's geometric hand model: tapered capsules attached to links (coordinates in link frames)."""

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


def _capsule_surface(cap: CapsuleModel, k: int, n: int, rng: np.random.Generator | None) -> F64:
    """``n`` surface points of capsule ``k`` in its link frame: a staggered grid of stations x angles (fixed), or
    uniform random points when ``rng`` is given; distal segments also get points on the tip cap."""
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
    share = np.maximum(floor, np.floor(total * w / w.sum())).astype(int)
    return share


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


# ----------------------------------------------------------------------------------------------- distance field

class DistanceField:
    """Outside distance to a voxel cloud on a regular grid (one EDT per frame), trilinear lookups."""

    def __init__(self, centres: ArrayLike, voxel_size: float, cell: float, margin: float) -> None:
        c = np.asarray(centres, dtype=float)
        if c.ndim != 2 or c.shape[1] != 3 or len(c) == 0:
            raise ObservationError(f"voxel centres must be a non-empty (N, 3) array, got {c.shape}")
        if not (np.isfinite(voxel_size) and voxel_size > 0):
            raise ObservationError(f"voxel size must be > 0, got {voxel_size}")
        self.cell = float(cell)
        pad = int(np.ceil(margin / self.cell))
        cmin = np.array([c[:, k].min() for k in range(3)])                 # per column: faster than axis=0
        cmax = np.array([c[:, k].max() for k in range(3)])
        self.lo = cmin - 0.5 * voxel_size - pad * self.cell                 # cells nest on the voxel lattice
        shape = np.floor((cmax - self.lo) / self.cell + 1e-6).astype(np.int64) + 1 + pad
        self.shape = tuple(int(v) for v in shape)
        self.hi = self.lo + np.asarray(self.shape) * self.cell
        count = rasterize(np.ascontiguousarray(c), self.lo, self.cell, shape)
        need = 0.5 * (self.cell / min(voxel_size, self.cell)) ** 3
        occ = (count >= need).reshape(self.shape)
        if not occ.any():
            occ = (count > 0).reshape(self.shape)
        edt = edt_grid(~occ, self.cell)
        self.field = np.where(occ, -0.5 * self.cell, edt - 0.5 * self.cell).astype(np.float64)
        self.occ = occ

    def medial(self) -> F64:
        """(K, 3) centres of the occupied cells on the ridge of the inside distance (the hull's medial axis/surface).

        A visual hull is bigger than the hand (a flat hand seen from +-35 deg becomes a diamond-shaped slab), but its
        medial surface runs through the hand (the palm plane, the finger axes); voxels drawn there are far more
        likely to be truly occupied than voxels drawn anywhere in the hull."""
        din = ndimage.distance_transform_edt(self.occ, sampling=self.cell)
        ridge = self.occ & (din >= ndimage.maximum_filter(din, size=3, mode="constant")) & (din > self.cell)
        idx = np.argwhere(ridge)
        if len(idx) < 10:
            idx = np.argwhere(self.occ)
        return self.lo + (idx + 0.5) * self.cell

    def outside(self, pts: F64) -> F64:
        """(..., 3) points -> (...,) distance to the voxels (0 inside), trilinear inside the grid."""
        shp = pts.shape[:-1]
        p = pts.reshape(-1, 3)
        v = trilinear(self.field, (p - self.lo) / self.cell - 0.5)
        out = np.maximum(self.lo - p, 0.0) + np.maximum(p - self.hi, 0.0)
        beyond = np.sqrt(np.einsum("ij,ij->i", out, out))
        return np.maximum(v + beyond, 0.0).reshape(shp)


# ----------------------------------------------------------------------------------------------- observation

@dataclass
class ObservationParams:
    """Sizes and noise of the observation (validated by :class:`hand_ukf.config.TrackerConfig`)."""

    kind: str = "ours"
    model_samples: int = 100
    min_per_link: int = 10
    voxel_samples: int = 160
    k_links: int = 3
    grid_cell: float = 0.004
    grid_margin: float = 0.012
    max_distance: float = 0.02
    voxel_cap: float = 0.006
    voxel_source: str = "all"
    surface: str = "capsules"
    sigma_model: float = 0.004
    sigma_voxel: float = 0.004
    thesis_samples: int = 400
    silhouette_width: int = 200
    silhouette_samples: int = 200
    silhouette_coverage: int = 250
    silhouette_cap: float = 100.0
    sigma_silhouette: float = 0.5
    silhouette_shrink: float = 1.0
    silhouette_source: str = "grid"
    seed: int = 0


class VoxelObservation:
    """``hx`` for the UKF: (N, n) sigma points -> (N, m) capped distances, after :meth:`set_frame`."""

    def __init__(self, profile: HandProfile, layout: StateLayout, params: ObservationParams,
                 rig: Rig | None = None) -> None:
        self.profile = profile
        self.layout = layout
        self.p = params
        self.kin = HandKinematics(profile)
        self.caps = capsule_model(profile)
        self._len2 = np.sum((self.caps.b - self.caps.a) ** 2, axis=1)
        thesis = params.kind == "thesis"
        if params.surface == "profile" and profile.surface is not None and len(profile.surface.points):
            self.s_link, self.s_local = surface_samples(profile.surface.link, profile.surface.points,
                                                        params.thesis_samples if thesis else params.model_samples,
                                                        params.min_per_link, thesis, params.seed)
        elif thesis:
            self.s_link, self.s_local = thesis_samples(self.caps, params.thesis_samples, params.seed)
        else:
            self.s_link, self.s_local = capsule_samples(self.caps, params.model_samples, params.min_per_link)
        self._pack_samples()
        self.use_voxels = params.kind == "ours" and params.voxel_samples > 0
        self.n_model = len(self.s_link)
        self.n_voxel = params.voxel_samples if self.use_voxels else 0
        self.m = self.n_model + self.n_voxel
        self.R = np.concatenate([np.full(self.n_model, params.sigma_model ** 2),
                                 np.full(self.n_voxel, params.sigma_voxel ** 2)])
        self.sil: SilhouetteObservation | None = None
        if params.kind == "silhouette":                 # ours + silhouette consistency in every camera of the rig
            if rig is None:
                raise ObservationError("observation 'silhouette' needs the camera rig")
            ns = min(params.silhouette_samples, self.n_model)
            self._sil_idx = np.unique(np.linspace(0, self.n_model - 1, ns).round().astype(np.intp)[:ns])
            self._sil_link = self.s_link[self._sil_idx]
            self._sil_local = self._shrunk(self.s_local[self._sil_idx], self._sil_link, params.silhouette_shrink)
            self.sil = SilhouetteObservation(rig, self.caps.ra, self.caps.rb, params.silhouette_width,
                                             len(self._sil_idx), params.silhouette_coverage, k_caps=params.k_links,
                                             cap_px=params.silhouette_cap,
                                             seed=params.seed)
            self.m += self.sil.m
            self.R = np.concatenate([self.R, np.full(self.sil.m, params.sigma_silhouette ** 2)])
        self.z = np.zeros(self.m)
        self.base_wrist = np.zeros(6)
        self.field: DistanceField | None = None
        self._vox: F64 = np.zeros((0, 3))
        self._cand: NDArray[np.intp] = np.zeros((0, params.k_links), dtype=np.intp)
        self._rng = np.random.default_rng(params.seed)

    def _shrunk(self, local: F64, link: NDArray[np.intp], shrink: float) -> F64:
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

    def _sil_points(self) -> F64:
        """(N, P_s, 3) world positions of the silhouette term's (shrunk) samples for the last FK batch."""
        r, p = self._fk.link_R[:, self._sil_link], self._fk.link_p[:, self._sil_link]
        return np.einsum("npij,pj->npi", r, self._sil_local) + p

    def _pack_samples(self) -> None:
        """Sort the samples by link and keep each link's block (3, P_l) so a few batched matmuls move them all."""
        order = np.argsort(self.s_link, kind="stable")
        self.s_link, self.s_local = self.s_link[order], self.s_local[order]
        links, start = np.unique(self.s_link, return_index=True)
        self._pgroups = [(int(k), self.s_local[a:b].T.copy())
                         for k, a, b in zip(links, start, list(start[1:]) + [len(self.s_link)])]

    def _sample_points(self) -> F64:
        """(N, P, 3) world positions of the model samples for the last FK batch (one matmul per link)."""
        r, p = self._fk.link_R, self._fk.link_p
        out = [np.matmul(r[:, k], blk).transpose(0, 2, 1) + p[:, k, None, :] for k, blk in self._pgroups]
        return np.concatenate(out, axis=1)

    # ------------------------------------------------------------------ per frame
    def set_frame(self, centres: F64, voxel_size: float, x_mean: F64) -> None:
        """Build the frame's distance field and voxel subsample (candidate capsules taken at ``x_mean``)."""
        self.field = DistanceField(centres, voxel_size, max(self.p.grid_cell, voxel_size), self.p.grid_margin)
        if self.use_voxels:
            src = self.field.medial() if self.p.voxel_source == "medial" else np.asarray(centres, dtype=float)
            n = len(src)
            pool = self._rng.choice(n, 4 * self.n_voxel, replace=n < 4 * self.n_voxel)
            cand = src[pool]
            a, b = self._segments(x_mean[None])
            d = self._seg_dist(cand[None, :, None, :], a[:, None], b[:, None], self.caps.ra[None, None],
                               self.caps.rb[None, None], self._len2[None, None])[0]         # (4M, S)
            # balance the draw over the capsules nearest to each candidate (thin links get their share)
            near = np.argmin(d, axis=1)
            w = 1.0 / np.bincount(near, minlength=d.shape[1])[near]
            pick = self._rng.choice(len(cand), self.n_voxel, replace=False, p=w / w.sum())
            self._vox = cand[pick]
            d = d[pick]
            k = min(self.p.k_links, d.shape[1])
            self._cand = np.ascontiguousarray(np.argpartition(d, k - 1, axis=1)[:, :k])
        if self.sil is not None:
            a, b = self._segments(x_mean[None])
            grid = (self.field.occ, self.field.lo, self.field.cell) if self.p.silhouette_source == "grid" else None
            self.sil.set_frame(centres, voxel_size, a, b, grid)

    def _segments(self, sig: F64) -> tuple[F64, F64]:
        q, w = self.layout.to_pose(sig, self.base_wrist)
        fk = self.kin.fk(q, w)
        self._fk = fk
        r = fk.link_R[:, self.caps.link]                                   # (N, S, 3, 3)
        p = fk.link_p[:, self.caps.link]
        a = np.einsum("nsij,sj->nsi", r, self.caps.a) + p
        b = np.einsum("nsij,sj->nsi", r, self.caps.b) + p
        return a, b

    @staticmethod
    def _seg_dist(v: F64, a: F64, b: F64, ra: F64, rb: F64, len2: F64 | None = None) -> F64:
        """Distance from points v to tapered capsules (a, b, ra, rb), clipped at 0 inside; broadcasting.
        ``len2`` (the squared axis lengths, rigid per capsule) saves recomputing |b - a|^2."""
        ab = b - a
        w = v - a
        if len2 is None:
            len2 = np.einsum("...i,...i->...", ab, ab)
        t = np.clip(np.einsum("...i,...i->...", w, ab) / np.maximum(len2, 1e-12), 0.0, 1.0)
        w -= t[..., None] * ab
        return np.maximum(np.sqrt(np.einsum("...i,...i->...", w, w)) - (ra + t * (rb - ra)), 0.0)

    def _cap(self, d: F64, c: float | None = None) -> F64:
        c = self.p.max_distance if c is None else c
        return c * np.tanh(d / c)

    def hx(self, sig: F64) -> F64:
        """(N, n) states -> (N, m) observation (model->voxel distances, then voxel->model distances)."""
        if self.field is None:
            raise ObservationError("set_frame must be called before hx")
        sig = np.atleast_2d(sig)
        a, b = self._segments(sig)
        pts = self._sample_points()                                        # (N, P, 3)
        out = [self._cap(self.field.outside(pts))]
        if self.use_voxels:
            d = capsule_distances(self._vox, a, b, self.caps.ra, self.caps.rb, self._cand)
            out.append(self._cap(d, self.p.voxel_cap))
        if self.sil is not None:
            out.append(self.sil.values(self._sil_points(), a, b))
        return np.concatenate(out, axis=1)

    def full_cost(self, sig: F64, voxels: F64) -> F64:
        """Mean squared (capped) distance per state, both directions, every capsule considered (initialization):
        model samples -> field, and ``voxels`` (V, 3) -> nearest capsule."""
        if self.field is None:
            raise ObservationError("set_frame must be called before full_cost")
        sig = np.atleast_2d(sig)
        a, b = self._segments(sig)
        pts = self._sample_points()
        d1 = self._cap(self.field.outside(pts))
        d2 = self._seg_dist(voxels[None, :, None, :], a[:, None], b[:, None], self.caps.ra[None, None],
                            self.caps.rb[None, None]).min(axis=2)
        cost = np.mean(d1 * d1, axis=1) + np.mean(self._cap(d2, self.p.voxel_cap) ** 2, axis=1)
        if self.sil is not None:                        # in the filter's weighting: px scaled by sigma_model/sigma_px
            scale = self.p.sigma_model / self.p.sigma_silhouette
            ds = self.sil.values(self._sil_points(), a, b, all_caps=True) * scale
            cost = cost + np.mean(ds * ds, axis=1)
        return cost

    def model_points_world(self, x: F64) -> F64:
        """(P, 3) world positions of the model samples at state ``x`` (for markers and tests)."""
        self._segments(np.atleast_2d(x))
        return self._sample_points()[0]

