"""Batched forward kinematics of the hand skeleton (thesis Table 3.1 chains plus the second CMC axis).

``HandKinematics(profile).fk(q, wrist)`` maps B joint vectors (B, 29) and B wrist poses to every link frame and
keypoint at once; the tracker pushes all its sigma points through one call.  Each chain is composed as

    T_wrist_base(digit) . Rz(cmc_abd) Ry(cmc_flex) . Tx(l1) . Rz(mcp_abd) Ry(mcp_flex) . Tx(l2) . Ry(pip) . Tx(l3)
    . Ry(dip) . Tx(l4)

which equals the Denavit-Hartenberg chain of Table 3.1 (theta1 = cmc_flex, theta2 = -(mcp_abd - yaw0), theta3 =
mcp_flex, theta4 = pip, theta5 = dip; DH z = link +y) preceded by the extra CMC abduction axis at the CMC origin.
``yaw0`` is the digit's base yaw (its metacarpal's splay): the fixed MCP offset -yaw0 makes the phalanges of the
zero pose parallel to the wrist x axis, as in an open flat hand with the fingers together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import KinematicsError
from .profile import HandProfile
from .skeleton import FINGERS, JOINT_INDEX, KEYPOINT_INDEX, LINK_INDEX, N_JOINTS, THUMB
from .transforms import make_transform, pose6_to_matrix, rot_y, rpy_to_matrix

F64 = NDArray[np.float64]

_FJ = np.array([[JOINT_INDEX[f"{f}_{j}"] for j in ("cmc_abd", "cmc_flex", "mcp_abd", "mcp_flex", "pip", "dip")]
                for f in FINGERS])
_TJ = np.array([JOINT_INDEX[f"{THUMB}_{j}"] for j in ("cmc_abd", "cmc_flex", "mcp_abd", "mcp_flex", "ip")])
_F_LINKS = np.array([[LINK_INDEX[f"{f}_{s}"] for s in ("metacarpal", "proximal", "middle", "distal")] for f in FINGERS])
_T_LINKS = np.array([LINK_INDEX[f"{THUMB}_{s}"] for s in ("metacarpal", "proximal", "distal")])
_F_KP = np.array([[KEYPOINT_INDEX[f"{f}_{k}"] for k in ("cmc", "mcp", "pip", "dip", "tip")] for f in FINGERS])
_T_KP = np.array([KEYPOINT_INDEX[f"{THUMB}_{k}"] for k in ("cmc", "mcp", "ip", "tip")])


def _rz_ry(a: F64, b: F64) -> F64:
    """Rz(a) @ Ry(b), batched, written out (the hot path of the FK)."""
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    z = np.zeros_like(a)
    return np.stack([ca * cb, -sa, ca * sb, sa * cb, ca, sa * sb, -sb, z, cb], axis=-1).reshape(a.shape + (3, 3))


@dataclass
class FKResult:
    """Link rotations (B, 20, 3, 3) and origins (B, 20, 3) in the wrist's parent frame, and keypoints (B, 25, 3)."""

    link_R: F64
    link_p: F64
    keypoints: F64

    @property
    def link_frames(self) -> F64:
        """(B, 20, 4, 4) homogeneous link frames."""
        return make_transform(self.link_R, self.link_p)

    def points_on_links(self, link_ids: ArrayLike, local_pts: ArrayLike) -> F64:
        """Move (P, 3) points given in their links' local frames (``link_ids`` (P,)) to (B, P, 3) world points."""
        ids = np.asarray(link_ids, dtype=np.intp)
        r = self.link_R[:, ids]
        return np.einsum("bpij,pj->bpi", r, np.asarray(local_pts, dtype=float)) + self.link_p[:, ids]


class HandKinematics:
    """Forward kinematics for one profile's link lengths and palm geometry."""

    def __init__(self, profile: HandProfile) -> None:
        self.profile = profile
        self._f_base_R = np.stack([rpy_to_matrix(profile.palm.base_rpy[f]) for f in FINGERS])
        self._f_base_p = np.stack([profile.palm.cmc[f] for f in FINGERS])
        self._f_len = np.array([profile.links[f] for f in FINGERS], dtype=float)
        self._f_mcp_offset = -np.array([profile.palm.base_rpy[f][2] for f in FINGERS])
        self._t_base_R = rpy_to_matrix(profile.palm.base_rpy[THUMB])
        self._t_base_p = np.asarray(profile.palm.cmc[THUMB], dtype=float)
        self._t_len = np.array(profile.links[THUMB], dtype=float)

    @staticmethod
    def _wrist(wrist: ArrayLike | None, batch: int) -> tuple[F64, F64]:
        if wrist is None:
            return np.broadcast_to(np.eye(3), (batch, 3, 3)), np.zeros((batch, 3))
        w = np.asarray(wrist, dtype=float)
        if w.shape[-1] == 6 and w.ndim in (1, 2):
            w = pose6_to_matrix(w)
        if w.shape[-2:] != (4, 4):
            raise KinematicsError(f"wrist must be (B, 6) [x y z roll pitch yaw] or (B, 4, 4), got {w.shape}")
        w = np.broadcast_to(w, (batch, 4, 4))
        return w[:, :3, :3], w[:, :3, 3]

    def fk(self, q: ArrayLike, wrist: ArrayLike | None = None) -> FKResult:
        """Forward kinematics for (B, 29) or (29,) joint vectors and wrist poses (None = identity)."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 1:
            q = q[None]
        if q.ndim != 2 or q.shape[1] != N_JOINTS:
            raise KinematicsError(f"joint vectors must be (B, {N_JOINTS}), got {q.shape}")
        b = q.shape[0]
        rw, pw = self._wrist(wrist, b)
        link_R = np.empty((b, 20, 3, 3))
        link_p = np.empty((b, 20, 3))
        kp = np.empty((b, 25, 3))
        link_R[:, 0] = rw
        link_p[:, 0] = pw
        kp[:, 0] = pw

        qf = q[:, _FJ]                                                       # (B, 4, 6)
        r0 = np.matmul(rw[:, None], self._f_base_R[None])                    # (B, 4, 3, 3)
        p0 = pw[:, None] + np.einsum("bij,fj->bfi", rw, self._f_base_p)      # (B, 4, 3)
        r1 = np.matmul(r0, _rz_ry(qf[..., 0], qf[..., 1]))
        p1 = p0 + r1[..., 0] * self._f_len[:, 0, None]
        r2 = np.matmul(r1, _rz_ry(qf[..., 2] + self._f_mcp_offset, qf[..., 3]))
        p2 = p1 + r2[..., 0] * self._f_len[:, 1, None]
        r3 = np.matmul(r2, rot_y(qf[..., 4]))
        p3 = p2 + r3[..., 0] * self._f_len[:, 2, None]
        r4 = np.matmul(r3, rot_y(qf[..., 5]))
        p4 = p3 + r4[..., 0] * self._f_len[:, 3, None]
        link_R[:, _F_LINKS] = np.stack([r1, r2, r3, r4], axis=2)
        link_p[:, _F_LINKS] = np.stack([p0, p1, p2, p3], axis=2)
        kp[:, _F_KP] = np.stack([p0, p1, p2, p3, p4], axis=2)

        qt = q[:, _TJ]
        t0 = rw @ self._t_base_R
        u0 = pw + rw @ self._t_base_p
        t1 = t0 @ _rz_ry(qt[:, 0], qt[:, 1])
        u1 = u0 + t1[..., 0] * self._t_len[0]
        t2 = t1 @ _rz_ry(qt[:, 2], qt[:, 3])
        u2 = u1 + t2[..., 0] * self._t_len[1]
        t3 = t2 @ rot_y(qt[:, 4])
        u3 = u2 + t3[..., 0] * self._t_len[2]
        link_R[:, _T_LINKS] = np.stack([t1, t2, t3], axis=1)
        link_p[:, _T_LINKS] = np.stack([u0, u1, u2], axis=1)
        kp[:, _T_KP] = np.stack([u0, u1, u2, u3], axis=1)
        return FKResult(link_R, link_p, kp)

    def keypoints(self, q: ArrayLike, wrist: ArrayLike | None = None) -> F64:
        """(B, 25, 3) keypoints (see :data:`skeleton.KEYPOINT_NAMES`)."""
        return self.fk(q, wrist).keypoints


def dh_transform(theta: ArrayLike, d: float, alpha: float, a: float) -> F64:
    """Standard Denavit-Hartenberg link transform Rz(theta) Tz(d) Tx(a) Rx(alpha), batched over theta."""
    theta = np.asarray(theta, dtype=float)
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    out = np.zeros(theta.shape + (4, 4))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2], out[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2], out[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    out[..., 2, 1], out[..., 2, 2], out[..., 2, 3] = sa, ca, d
    out[..., 3, 3] = 1.0
    return out


def table31_finger_tip(thetas: ArrayLike, lengths: ArrayLike) -> F64:
    """Fingertip in the DH base frame for thesis Table 3.1 (theta1..theta5; lengths l1..l4), as an independent check."""
    th = np.asarray(thetas, dtype=float)
    l1, l2, l3, l4 = (float(v) for v in np.asarray(lengths, dtype=float))
    params = [(0.0, -np.pi / 2, l1), (0.0, np.pi / 2, 0.0), (0.0, 0.0, l2), (0.0, 0.0, l3), (0.0, 0.0, l4)]
    t = np.eye(4)
    for i, (d, alpha, a) in enumerate(params):
        t = t @ dh_transform(th[i], d, alpha, a)
    return t[:3, 3]


