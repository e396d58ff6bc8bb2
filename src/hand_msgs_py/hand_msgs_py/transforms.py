"""Batched rigid-transform helpers: RPY, quaternions (x, y, z, w as in geometry_msgs) and 4x4 matrices.

Conventions follow REP 103: roll about x, pitch about y, yaw about z, composed as R = Rz(yaw) Ry(pitch) Rx(roll)
(fixed axes).  All functions except matrix_to_quat accept leading batch dimensions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

F64 = NDArray[np.float64]


def rot_x(a: ArrayLike) -> F64:
    """Rotation matrices about x for angles ``a`` (any shape) -> shape + (3, 3)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([o, z, z, z, c, -s, z, s, c], axis=-1).reshape(a.shape + (3, 3))


def rot_y(a: ArrayLike) -> F64:
    """Rotation matrices about y for angles ``a`` -> shape + (3, 3)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, z, s, z, o, z, -s, z, c], axis=-1).reshape(a.shape + (3, 3))


def rot_z(a: ArrayLike) -> F64:
    """Rotation matrices about z for angles ``a`` -> shape + (3, 3)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, -s, z, s, c, z, z, z, o], axis=-1).reshape(a.shape + (3, 3))


def rpy_to_matrix(rpy: ArrayLike) -> F64:
    """(..., 3) roll, pitch, yaw -> (..., 3, 3) rotation R = Rz(yaw) Ry(pitch) Rx(roll)."""
    rpy = np.asarray(rpy, dtype=float)
    r, p, y = rpy[..., 0], rpy[..., 1], rpy[..., 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    m = np.empty(rpy.shape[:-1] + (3, 3))
    m[..., 0, 0] = cy * cp
    m[..., 0, 1] = cy * sp * sr - sy * cr
    m[..., 0, 2] = cy * sp * cr + sy * sr
    m[..., 1, 0] = sy * cp
    m[..., 1, 1] = sy * sp * sr + cy * cr
    m[..., 1, 2] = sy * sp * cr - cy * sr
    m[..., 2, 0] = -sp
    m[..., 2, 1] = cp * sr
    m[..., 2, 2] = cp * cr
    return m


def matrix_to_rpy(m: ArrayLike) -> F64:
    """(..., 3, 3) rotation -> (..., 3) roll, pitch, yaw, the inverse of :func:`rpy_to_matrix`."""
    m = np.asarray(m, dtype=float)
    pitch = np.arcsin(np.clip(-m[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(m[..., 2, 1], m[..., 2, 2])
    yaw = np.arctan2(m[..., 1, 0], m[..., 0, 0])
    # at pitch = +-pi/2 only roll -+ yaw is defined: take yaw = 0 and read roll from the middle row
    lock = np.hypot(m[..., 0, 0], m[..., 1, 0]) < 1e-9
    roll = np.where(lock, np.arctan2(-m[..., 1, 2], m[..., 1, 1]), roll)
    yaw = np.where(lock, 0.0, yaw)
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_to_matrix(q: ArrayLike) -> F64:
    """(..., 4) quaternion (x, y, z, w) -> (..., 3, 3); the quaternion is normalized first."""
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n < 1e-12) or not np.all(np.isfinite(q)):
        raise ValueError(f"quaternion must be finite and non-zero, got {q.tolist()}")
    x, y, z, w = np.moveaxis(q / n, -1, 0)
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def matrix_to_quat(m: ArrayLike) -> F64:
    """(3, 3) rotation -> (4,) quaternion (x, y, z, w) with w >= 0 (Shepperd's method); not batched."""
    m = np.asarray(m, dtype=float)
    tr = np.trace(m)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    qa = np.asarray(q, dtype=float)
    qa /= np.linalg.norm(qa)
    return -qa if qa[3] < 0 else qa


def make_transform(rotation: ArrayLike, translation: ArrayLike) -> F64:
    """Build (..., 4, 4) homogeneous transforms from (..., 3, 3) rotations and (..., 3) translations."""
    r = np.asarray(rotation, dtype=float)
    t = np.asarray(translation, dtype=float)
    out = np.zeros(np.broadcast_shapes(r.shape[:-2], t.shape[:-1]) + (4, 4))
    out[..., :3, :3] = r
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


def invert_transform(t: ArrayLike) -> F64:
    """Invert (..., 4, 4) rigid transforms without a general matrix inverse."""
    t = np.asarray(t, dtype=float)
    r = np.swapaxes(t[..., :3, :3], -1, -2)
    return make_transform(r, -np.einsum("...ij,...j->...i", r, t[..., :3, 3]))


def transform_points(t: ArrayLike, pts: ArrayLike) -> F64:
    """Apply (4, 4) transform(s) to (..., N, 3) points."""
    t = np.asarray(t, dtype=float)
    pts = np.asarray(pts, dtype=float)
    return pts @ np.swapaxes(t[..., :3, :3], -1, -2) + t[..., None, :3, 3]


def pose6_to_matrix(pose: ArrayLike) -> F64:
    """(..., 6) [x, y, z, roll, pitch, yaw] -> (..., 4, 4)."""
    pose = np.asarray(pose, dtype=float)
    return make_transform(rpy_to_matrix(pose[..., 3:6]), pose[..., 0:3])


def matrix_to_pose6(t: ArrayLike) -> F64:
    """(..., 4, 4) -> (..., 6) [x, y, z, roll, pitch, yaw]."""
    t = np.asarray(t, dtype=float)
    return np.concatenate([t[..., :3, 3], matrix_to_rpy(t[..., :3, :3])], axis=-1)


def wrap_angle(a: ArrayLike) -> F64:
    """Wrap angles to [-pi, pi)."""
    a = np.asarray(a, dtype=float)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def rotation_angle_between(r_a: ArrayLike, r_b: ArrayLike) -> F64:
    """Geodesic angle (radians) between rotation matrices, batched over leading dims."""
    r = np.swapaxes(np.asarray(r_a, dtype=float), -1, -2) @ np.asarray(r_b, dtype=float)
    c = (np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))
