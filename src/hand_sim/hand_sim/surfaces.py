"""Hand surfaces beyond the simulator's round cones: flatter fingers, fleshy pads and thenar, a forearm.

The surface of one hand is a union of convex primitives, each the convex hull of a few ellipsoids
(:class:`EllipsoidHulls`).  With :class:`SurfaceParams` at its defaults this is exactly the surface of
:mod:`hand_sim.primitives` (every sphere an ellipsoid with equal axes), so :class:`SurfaceRenderer` then draws the
same silhouettes as :class:`hand_sim.render.SilhouetteRenderer`.  What the parameters change:

* ``finger_flatness`` f: every finger and thumb segment is the hull of two equally oriented ellipsoids at its
  joints with semi-axes (r, r / sqrt(f), r * sqrt(f)) along (bone, lateral, dorsal-palmar), where r is the
  profile's girth radius: the cross-section is an ellipse of the same area as the profile's circle, wider than
  thick for f < 1 (the distal end tapers to 0.85 r and is tangent to the fingertip keypoint, as in primitives);
* ``pad``: a fleshy pad under every phalanx (an ellipsoid on the palmar side that reaches ``pad`` x r below the
  segment's palmar surface; half that on the proximal phalanges);
* ``thenar``: the thenar ellipsoid's two cross axes scaled by this factor;
* ``forearm``: the hull of an ellipsoid at the wrist and one ``forearm_length`` m back along the forearm (1.35 x
  wider there), with an elliptical cross-section of equivalent radius ``forearm_radius`` and flatness
  ``forearm_flatness``.  The forearm follows the hand's roll (pronation) and half of its pitch and yaw, so it
  enters the workspace from the -x side in every capture, as an arm does.

The silhouette of a convex hull of ellipsoids is the convex hull of the ellipsoids' projected rims, which
:class:`SurfaceRenderer` fills per primitive with the rim construction of :mod:`hand_sim.render`.
:mod:`hand_sim.implicit` builds the same surface independently (an inside test per point, voxels splatted into the
cameras), so no single renderer is the only truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.camera import Rig, project_camera_points
from hand_msgs_py.profile import HandProfile
from hand_msgs_py.skeleton import KEYPOINT_INDEX, LINK_INDEX, N_JOINTS, THUMB

from .errors import RenderError
from .primitives import _check_pose, _kinematics, digit_chains
from .render import _SCALE, _rim_points, _unit_circle, fill_hulls

F64 = NDArray[np.float64]
U8 = NDArray[np.uint8]
FOREARM_TAPER = 1.35


@dataclass(frozen=True)
class SurfaceParams:
    """Shape of the skin beyond the profile's girths (defaults: the simulator's primitive hand, no forearm)."""

    finger_flatness: float = 1.0
    """Dorsal-palmar over lateral semi-axis of the finger cross-sections, (0.4, 1]."""
    pad: float = 0.0
    """Fleshy pad depth below each phalanx, as a fraction of its girth radius, [0, 0.6]."""
    thenar: float = 1.0
    """Thenar eminence cross-axis scale, [0.5, 2]."""
    forearm: bool = False
    """Draw a forearm entering the workspace."""
    forearm_radius: float = 0.022
    """Equivalent radius of the forearm's cross-section at the wrist (m), [0.01, 0.05]."""
    forearm_flatness: float = 0.75
    """Dorsal-palmar over lateral semi-axis of the forearm, (0.4, 1]."""
    forearm_length: float = 0.26
    """Forearm length drawn from the wrist (m), [0.05, 0.4]."""

    def __post_init__(self) -> None:
        checks = (("finger_flatness", self.finger_flatness, 0.4, 1.0, False),
                  ("pad", self.pad, 0.0, 0.6, True), ("thenar", self.thenar, 0.5, 2.0, True),
                  ("forearm_radius", self.forearm_radius, 0.01, 0.05, True),
                  ("forearm_flatness", self.forearm_flatness, 0.4, 1.0, False),
                  ("forearm_length", self.forearm_length, 0.05, 0.4, True))
        for name, v, lo, hi, closed_lo in checks:
            ok = math.isfinite(v) and (lo <= v if closed_lo else lo < v) and v <= hi
            if not ok:
                raise RenderError(f"{name} must be in {'[' if closed_lo else '('}{lo}, {hi}], got {v}")


@dataclass
class EllipsoidHulls:
    """World-frame surface: ellipsoids (E) with centres (E, 3), rotations (E, 3, 3) (columns = semi-axis
    directions) and semi-axes (E, 3); ``group`` (E,) numbers the convex primitive each belongs to, ``labels`` names
    each primitive (a link name, ``palm``, ``thenar``, ``pad:<link>`` or ``forearm``)."""

    centers: F64
    rot: F64
    axes: F64
    group: NDArray[np.intp]
    labels: list[str]
    keypoints: F64

    def bounds(self, margin: float = 0.0) -> tuple[F64, F64]:
        """Axis-aligned bounding box (lo, hi) of the surface, grown by ``margin``."""
        ext = np.sqrt(np.einsum("eij,ej->ei", self.rot ** 2, self.axes ** 2))
        return (self.centers - ext).min(axis=0) - margin, (self.centers + ext).max(axis=0) + margin


class _Builder:
    def __init__(self) -> None:
        self.c: list[F64] = []
        self.r: list[F64] = []
        self.a: list[F64] = []
        self.g: list[int] = []
        self.labels: list[str] = []

    def hull(self, label: str, parts: list[tuple[F64, F64, F64]]) -> None:
        gid = len(self.labels)
        self.labels.append(label)
        for c, r, a in parts:
            self.c.append(np.asarray(c, dtype=float))
            self.r.append(np.asarray(r, dtype=float))
            self.a.append(np.asarray(a, dtype=float))
            self.g.append(gid)

    def done(self, kp: F64) -> EllipsoidHulls:
        return EllipsoidHulls(np.stack(self.c), np.stack(self.r), np.stack(self.a), np.asarray(self.g, dtype=np.intp),
                              self.labels, kp)


def _forearm_frame(r_palm: F64) -> F64:
    """Forearm frame (columns: toward the hand, lateral, dorsal): the hand's roll, half its pitch and yaw."""
    x_hand = r_palm[:, 0]
    toward = x_hand + np.array([1.0, 0.0, 0.0])
    n = np.linalg.norm(toward)
    toward = x_hand if n < 1e-6 else toward / n
    lat = r_palm[:, 1] - toward * (r_palm[:, 1] @ toward)
    lat /= np.linalg.norm(lat)
    return np.stack([toward, lat, np.cross(toward, lat)], axis=1)


def hand_surface(profile: HandProfile, params: SurfaceParams | None = None, q: ArrayLike | None = None,
                 wrist: ArrayLike | None = None) -> EllipsoidHulls:
    """The surface of ``profile`` at joint vector ``q`` (29,) and wrist pose (4x4 or [x y z r p y]; None = origin)."""
    p = params or SurfaceParams()
    qa, w = _check_pose(np.zeros(N_JOINTS) if q is None else q, wrist)
    kin = _kinematics(profile)
    fk = kin.fk(qa[None], w)
    kp, lr, lp = fk.keypoints[0], fk.link_R[0], fk.link_p[0]
    sf = math.sqrt(p.finger_flatness)
    b = _Builder()
    for f, segs, pts, rr in digit_chains(profile, kp):
        for s, seg in enumerate(segs):
            link = f"{f}_{seg}"
            rot = lr[LINK_INDEX[link]]
            a0, a1 = pts[s], pts[s + 1]
            if seg == "distal":
                a1 = a1 - rot[:, 0] * rr[-1]
            ax0 = np.array([rr[s], rr[s] / sf, rr[s] * sf])
            ax1 = np.array([rr[s + 1], rr[s + 1] / sf, rr[s + 1] * sf])
            b.hull(link, [(a0, rot, ax0), (a1, rot, ax1)])
            if p.pad > 0 and seg != "metacarpal":
                depth = p.pad * (0.5 if seg == "proximal" else 1.0) * rr[s + 1]
                thick = rr[s + 1] * sf
                length = float(np.linalg.norm(a1 - a0))
                az = 0.5 * thick + depth
                centre = 0.5 * (a0 + a1) - rot[:, 2] * (thick + depth - az)
                b.hull(f"pad:{link}", [(centre, rot, np.array([0.42 * length, 0.75 * rr[s + 1] / sf, az]))])
    pal = profile.palm
    rs = pal.thickness / 2.0
    mcp0 = kin.keypoints(np.zeros(N_JOINTS))[0]
    xi, yi = mcp0[KEYPOINT_INDEX["index_mcp"], :2]
    xp, yp = mcp0[KEYPOINT_INDEX["pinky_mcp"], :2]
    inset = 0.35 * rs
    base_half = 0.5 * max(pal.width - 2 * rs, 0.01) * 0.8
    local = np.array([[xi - inset, yi, 0.0], [xp - inset, yp, 0.0], [0.006, -base_half, 0.0], [0.006, base_half, 0.0]])
    r0, p0 = lr[LINK_INDEX["palm"]], lp[LINK_INDEX["palm"]]
    eye = np.eye(3)
    b.hull("palm", [(c, eye, np.full(3, rs)) for c in local @ r0.T + p0])
    rt = lr[LINK_INDEX[f"{THUMB}_metacarpal"]]
    lt = profile.links[THUMB][0]
    centre = (kp[KEYPOINT_INDEX[f"{THUMB}_cmc"]] + rt[:, 0] * (0.45 * lt) - r0[:, 2] * (0.25 * pal.thickness)
              - r0[:, 1] * (0.1 * lt))
    r_th = profile.radii[THUMB][0]
    b.hull("thenar", [(centre, rt, np.array([0.62 * lt, 1.3 * r_th * p.thenar, 1.05 * r_th * p.thenar]))])
    if p.forearm:
        fr = _forearm_frame(r0)
        sa = math.sqrt(p.forearm_flatness)
        ax = np.array([p.forearm_radius, p.forearm_radius / sa, p.forearm_radius * sa])
        start = p0 + r0[:, 0] * (0.3 * ax[0])
        end = start - fr[:, 0] * p.forearm_length
        b.hull("forearm", [(start, fr, ax), (end, fr, ax * FOREARM_TAPER)])
    return b.done(kp)


class SurfaceRenderer:
    """mono8 (0/255) silhouettes of :class:`EllipsoidHulls` for every camera of a rig."""

    def __init__(self, rig: Rig, rim_points: int = 32) -> None:
        if len(rig) == 0:
            raise RenderError("the rig has no cameras")
        if not 8 <= rim_points <= 256:
            raise RenderError(f"rim_points must be in [8, 256], got {rim_points}")
        self.rig = rig
        self._cos, self._sin = _unit_circle(int(rim_points))
        self._eyes = np.stack([c.center for c in rig.cameras])
        self._R = np.stack([c.T_cam_world[:3, :3] for c in rig.cameras])
        self._t = np.stack([c.T_cam_world[:3, 3] for c in rig.cameras])
        self._sizes = [(c.intrinsics.height, c.intrinsics.width) for c in rig.cameras]

    def render(self, surface: EllipsoidHulls) -> list[U8]:
        """Silhouettes (H, W) uint8 0/255 for all cameras (a primitive partly behind a camera is not drawn by it)."""
        rims = _rim_points(surface.centers, surface.axes, surface.rot, self._eyes, self._cos, self._sin)
        pc = np.einsum("cij,csmj->csmi", self._R, rims) + self._t[:, None, None, :]
        groups = [np.flatnonzero(surface.group == g) for g in range(len(surface.labels))]
        masks = []
        for ci, (cam, (h, w)) in enumerate(zip(self.rig.cameras, self._sizes)):
            uv = project_camera_points(cam.intrinsics, pc[ci])
            uv = np.round(np.clip(uv, -1e5, 1e5) * _SCALE).astype(np.int32)
            masks.append(fill_hulls((h, w), uv, np.all(pc[ci, ..., 2] > 1e-3, axis=1), groups))
        return masks
