"""Open-hand voxels -> the model's surface structure: every voxel assigned to a link, stored in that link's frame.

Thesis Appendix B: each section of the surface (the open hand's voxel hull) is attached to a link, and moves with it.
Assignment here:

* a finger's voxels are those in its lateral band (nearest to its axis across the palm, within its girth plus 1.5
  voxels; generous dorsal-palmar, where a visual hull bulges) distal of its MCP; along the axis they are split into
  proximal / middle / distal phalanx by the planes through the fitted PIP and DIP perpendicular to the bone;
* the thumb's voxels are those within 2 girth radii of its three bones (the thenar bulk goes with the metacarpal);
* everything else is the palm (wrist link).  The finger metacarpals, fixed in the palm for the calibration, carry no
  voxels of their own, so the palm stays one rigid piece.

Voxels at the joints.  A voxel straddling a joint goes to the link on whose side of the joint plane its centre lies
(a hard split, no duplication).  Flexing a joint by theta then opens a wedge-shaped crack on the dorsal side of up to
``r * theta`` and overlaps the palmar side by the same amount -- the cracks of the thesis's Fig. B.2.  They are left
as they are, as the thesis did: the tracker's distance field and the silhouette scores are insensitive to them (the
overlap makes up for the crack in the silhouettes), and the fit (:mod:`hand_calib.fit`) uses a smooth hand-over of
the rotation across ``joint_blend`` so the pivot positions stay differentiable.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.kinematics import HandKinematics
from hand_msgs_py.profile import HandProfile, SurfaceModel
from hand_msgs_py.skeleton import FINGERS, KEYPOINT_INDEX, LINK_INDEX, THUMB

from .fit import FingerFit
from .segment import HandInit

F64 = NDArray[np.float64]


def assign_links(points: F64, hand: HandInit, fits: dict[str, FingerFit], profile: HandProfile, q_open: F64,
                 wrist: F64) -> NDArray[np.int16]:
    """Link index (skeleton.LINK_NAMES) of every open-hand voxel (see the module docstring)."""
    h = hand.leaf_size
    labels = np.full(len(points), LINK_INDEX["palm"], dtype=np.int16)
    lat = np.stack([np.abs(hand.fingers[f].to_local(points)[:, 1]) for f in FINGERS])
    owner = np.argmin(lat, axis=0)
    for i, f in enumerate(FINGERS):
        fi, ff = hand.fingers[f], fits[f]
        loc = fi.to_local(points)
        band = ((owner == i) & (lat[i] < fi.radius + 1.5 * h) & (np.abs(loc[:, 2]) < 3.5 * fi.radius)
                & (loc[:, 0] >= ff.u_joints[0]))
        seg = np.searchsorted(ff.u_joints, loc[band, 0], side="right") - 1
        ids = np.array([LINK_INDEX[f"{f}_{s}"] for s in ("proximal", "middle", "distal")], dtype=np.int16)
        labels[band] = ids[np.clip(seg, 0, 2)]
    kp = HandKinematics(profile).fk(q_open[None], wrist[None]).keypoints[0]
    tk = [kp[KEYPOINT_INDEX[f"{THUMB}_{k}"]] for k in ("cmc", "mcp", "ip", "tip")]
    free = labels == LINK_INDEX["palm"]
    p = points[free]
    dn = np.empty((len(p), 3))
    for s in range(3):
        a, b = tk[s], tk[s + 1]
        ab = b - a
        t = np.clip((p - a) @ ab / max(ab @ ab, 1e-12), 0.0, 1.0)
        dn[:, s] = np.linalg.norm(p - (a + t[:, None] * ab), axis=1) / profile.radii[THUMB][s]
    best = np.argmin(dn, axis=1)
    near = dn[np.arange(len(p)), best] < 2.0
    tid = np.array([LINK_INDEX[f"{THUMB}_{s}"] for s in ("metacarpal", "proximal", "distal")], dtype=np.int16)
    sub = labels[free]
    sub[near] = tid[best[near]]
    labels[free] = sub
    return labels


def build_surface(points: F64, labels: NDArray[np.int16], profile: HandProfile, q_open: F64, wrist: F64,
                  leaf_size: float) -> SurfaceModel:
    """Store every voxel in its link's local frame at the open pose (so FK at any pose moves it with the link)."""
    fk = HandKinematics(profile).fk(q_open[None], wrist[None])
    r = fk.link_R[0, labels]
    o = fk.link_p[0, labels]
    local = np.einsum("pji,pj->pi", r, points - o)
    return SurfaceModel(local.astype(np.float32), labels, float(leaf_size))


def surface_points(surface: SurfaceModel, profile: HandProfile, q: F64, wrist: F64 | None) -> F64:
    """World points of a surface at poses q (B, 29) and wrists (B, 6) or (B, 4, 4) -> (B, P, 3)."""
    fk = HandKinematics(profile).fk(np.atleast_2d(q), wrist)
    return fk.points_on_links(surface.link, surface.points)
