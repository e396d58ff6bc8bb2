"""Simulated ChArUco board views for a rig with known ground truth (the simulator's board renderer).

The board image comes from ``cv2.aruco.CharucoBoard.generateImage``; each camera's view is the planar homography
of the board pose through the camera's K, with the camera's plumb_bob distortion applied exactly by remapping every
(distorted) output pixel through ``cv2.undistortPoints``.  Rendering is supersampled and area-averaged so edges are
anti-aliased like a real sensor.  :func:`project_board` gives the exact corner positions of the same views (ground
truth, or a fast detection stand-in for tests) and :func:`add_corner_noise` perturbs detections.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.camera import Camera, Intrinsics, Rig
from hand_msgs_py.transforms import make_transform, rot_z

from .charuco import BoardSpec, Detection

F64 = NDArray[np.float64]


def ring_rig(n: int = 8, width: int = 640, height: int = 480, hfov_deg: float = 60.0, distance: float = 0.55,
             elevations_deg: Sequence[float] = (20.0, 40.0), distortion: Sequence[float] | None = None) -> Rig:
    """``n`` cameras on a ring ``distance`` from the workspace centre (0, 0, 0), all looking at it.

    Azimuths are evenly spaced; elevations alternate through ``elevations_deg``.  ``distortion`` (plumb_bob
    k1, k2, p1, p2, k3) is applied to every camera when given.
    """
    base = Intrinsics.from_fov(width, height, np.deg2rad(hfov_deg))
    intr = base if distortion is None else Intrinsics(width, height, base.K, np.asarray(distortion, dtype=float))
    cams = []
    for i in range(n):
        az = 2.0 * np.pi * i / n
        el = np.deg2rad(elevations_deg[i % len(elevations_deg)])
        eye = distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        cams.append(Camera.look_at(f"cam{i}", intr, eye, (0.0, 0.0, 0.0)))
    return Rig(tuple(cams))


def board_center_transform(spec: BoardSpec) -> F64:
    """T_board_centre: the board frame expressed relative to a frame at the board's centre (same axes)."""
    w, h = spec.size_m
    return make_transform(np.eye(3), [-w / 2.0, -h / 2.0, 0.0])


def board_facing(direction: F64, centre: F64, spin: float, spec: BoardSpec) -> F64:
    """T_world_board of a board centred at ``centre`` whose printed face (-z) looks along ``direction``."""
    face = np.asarray(direction, dtype=float)
    face = face / np.linalg.norm(face)
    z = -face
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.stack([x, y, z], axis=1) @ rot_z(spin)
    return make_transform(r, centre) @ board_center_transform(spec)


def sample_board_poses(rig: Rig, spec: BoardSpec, n_views: int, rng: np.random.Generator,
                       workspace_half: float = 0.08, max_tilt_deg: float = 50.0, close_fraction: float = 0.4,
                       close_range: tuple[float, float] = (0.22, 0.38), first_flat: bool = True) -> list[F64]:
    """Random board poses as a user would wave the board: shared views in the workspace and close-ups.

    A shared view is centred uniformly in a cube of half-size ``workspace_half`` around the origin and faces a camera
    tilted by up to ``max_tilt_deg``, so neighbouring cameras see it too (a connected view graph).  A close-up
    (``close_fraction`` of the views) is held ``close_range`` metres in front of one camera, anywhere in its field of
    view and tilted the same way, so that the board fills the image corners (what pins down K and D).  Cameras are
    cycled so each one is faced equally often.  With ``first_flat`` the first view is the board lying face-up at the
    workspace centre, seen by every camera above it: the recommended first view, since it defines the world frame.
    """
    poses = []
    order = rng.permutation(len(rig))
    for k in range(n_views):
        if k == 0 and first_flat:
            poses.append(board_facing(np.array([0.0, 0.0, 1.0]), np.zeros(3), rng.uniform(-np.pi, np.pi), spec))
            continue
        cam = rig[int(order[k % len(rig)])]
        if rng.uniform() < close_fraction:
            intr = cam.intrinsics
            dist = rng.uniform(*close_range)
            px = np.array([rng.uniform(0.15, 0.85) * intr.width, rng.uniform(0.15, 0.85) * intr.height])
            ray = np.linalg.solve(intr.K, np.array([px[0], px[1], 1.0]))
            centre = cam.T_world_cam[:3, :3] @ (ray / np.linalg.norm(ray) * dist) + cam.center
        else:
            centre = rng.uniform(-workspace_half, workspace_half, size=3)
        d = cam.center - centre
        d /= np.linalg.norm(d)
        tilt = np.deg2rad(rng.uniform(0.0, max_tilt_deg))
        axis = np.cross(d, rng.normal(size=3))
        axis /= np.linalg.norm(axis)
        rv = cv2.Rodrigues(axis * tilt)[0]
        poses.append(board_facing(rv @ d, centre, rng.uniform(-np.pi, np.pi), spec))
    return poses


def project_board(camera: Camera, spec: BoardSpec, T_world_board: F64, margin_px: float = 4.0,
                  max_incidence_deg: float = 60.0) -> Detection:
    """Exact pixel positions of the board corners that ``camera`` sees (in front, facing it, inside the image)."""
    T_cb = camera.T_cam_world @ np.asarray(T_world_board, dtype=float)
    normal_cam = -T_cb[:3, 2]
    to_cam = -T_cb[:3, 3] / np.linalg.norm(T_cb[:3, 3])
    if float(normal_cam @ to_cam) < np.cos(np.deg2rad(max_incidence_deg)):
        return Detection(np.zeros(0, np.int64), np.zeros((0, 2)))
    pw = spec.corners @ np.asarray(T_world_board)[:3, :3].T + np.asarray(T_world_board)[:3, 3]
    uv, z = camera.project(pw)
    w, h = camera.intrinsics.width, camera.intrinsics.height
    ok = (z > 0) & (uv[:, 0] >= margin_px) & (uv[:, 0] <= w - 1 - margin_px) \
        & (uv[:, 1] >= margin_px) & (uv[:, 1] <= h - 1 - margin_px)
    ids = np.flatnonzero(ok)
    return Detection(ids, uv[ids])


def add_corner_noise(det: Detection, rms_px: float, rng: np.random.Generator) -> Detection:
    """Isotropic Gaussian corner noise whose 2-D RMS is ``rms_px`` (per-axis sigma ``rms_px / sqrt(2)``)."""
    if rms_px <= 0 or len(det) == 0:
        return det
    return Detection(det.ids, det.corners + rng.normal(scale=rms_px / np.sqrt(2.0), size=det.corners.shape))


@dataclass
class BoardRenderer:
    """Renders mono8 views of one board for one rig; caches the per-camera undistortion grids."""

    spec: BoardSpec
    px_per_square: int = 120
    supersample: int = 2
    background: int = 110
    image_noise: float = 0.0

    def __post_init__(self) -> None:
        self._margin = self.px_per_square // 2
        self._board = self.spec.board_image(self.px_per_square, self._margin).astype(np.float32)
        s = self.px_per_square / self.spec.square_length
        off = self._margin - 0.5
        self._S = np.array([[s, 0.0, off], [0.0, s, off], [0.0, 0.0, 1.0]])
        self._rays: dict[tuple[int, int, bytes, bytes], NDArray[np.float32]] = {}

    def _camera_rays(self, intr: Intrinsics) -> NDArray[np.float32]:
        """Undistorted normalized rays (H*s, W*s, 3) of every supersampled output pixel."""
        key = (intr.width, intr.height, intr.K.tobytes(), intr.D.tobytes())
        if key not in self._rays:
            s = self.supersample
            u = (np.arange(intr.width * s) + 0.5) / s - 0.5
            v = (np.arange(intr.height * s) + 0.5) / s - 0.5
            uu, vv = np.meshgrid(u, v)
            pts = np.stack([uu.ravel(), vv.ravel()], axis=1).reshape(-1, 1, 2)
            if intr.has_distortion:
                crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
                xy = cv2.undistortPoints(pts, intr.K, intr.D, None, None, None, crit).reshape(-1, 2)
            else:
                k = intr.K
                xy = np.stack([(pts[:, 0, 0] - k[0, 2] - k[0, 1] * (pts[:, 0, 1] - k[1, 2]) / k[1, 1]) / k[0, 0],
                               (pts[:, 0, 1] - k[1, 2]) / k[1, 1]], axis=1)
            rays = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
            self._rays[key] = rays.reshape(intr.height * s, intr.width * s, 3).astype(np.float32)
        return self._rays[key]

    def render(self, camera: Camera, T_world_board: F64 | None, rng: np.random.Generator | None = None
               ) -> NDArray[np.uint8]:
        """The mono8 image ``camera`` sees of the board at ``T_world_board`` (None: background only)."""
        intr = camera.intrinsics
        s = self.supersample
        out: NDArray[np.float32] = np.full((intr.height * s, intr.width * s), float(self.background), np.float32)
        if T_world_board is not None:
            T_cb = camera.T_cam_world @ np.asarray(T_world_board, dtype=float)
            facing = float(-T_cb[:3, 2] @ -T_cb[:3, 3]) > 0.0
            if facing:
                M = np.column_stack([T_cb[:3, 0], T_cb[:3, 1], T_cb[:3, 3]])
                G = (self._S @ np.linalg.inv(M)).astype(np.float32)
                q = self._camera_rays(intr) @ G.T
                w = q[..., 2]
                valid = w > 1e-9
                wz = np.where(valid, w, 1.0)
                mx = np.where(valid, q[..., 0] / wz, -1e6).astype(np.float32)
                my = np.where(valid, q[..., 1] / wz, -1e6).astype(np.float32)
                out = np.asarray(cv2.remap(self._board, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                                           borderValue=float(self.background)), dtype=np.float32)
        img = cv2.resize(out, (intr.width, intr.height), interpolation=cv2.INTER_AREA) if s > 1 else out
        if self.image_noise > 0:
            gen = rng if rng is not None else np.random.default_rng()
            img = img + gen.normal(scale=self.image_noise, size=img.shape).astype(np.float32)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)


@dataclass
class SimulatedViews:
    """Board views of a rig with ground truth: poses[v] = T_world_board; seen[v] = camera indices that see it."""

    rig: Rig
    spec: BoardSpec
    poses: list[F64]
    seen: list[list[int]]


def simulate_views(rig: Rig, spec: BoardSpec, n_views: int, rng: np.random.Generator, min_corners: int = 8,
                   **pose_kw: Any) -> SimulatedViews:
    """Sample board poses and record which cameras see at least ``min_corners`` corners of each."""
    poses = sample_board_poses(rig, spec, n_views, rng, **pose_kw)
    seen = [[i for i, cam in enumerate(rig.cameras) if len(project_board(cam, spec, T)) >= min_corners]
            for T in poses]
    return SimulatedViews(rig, spec, poses, seen)


def ideal_detections(sim: SimulatedViews, noise_rms_px: float = 0.0, rng: np.random.Generator | None = None
                     ) -> list[dict[int, Detection]]:
    """Exact (optionally noisy) corner projections for every view and camera that sees it."""
    gen = rng if rng is not None else np.random.default_rng(0)
    out = []
    for T, cams in zip(sim.poses, sim.seen):
        out.append({i: add_corner_noise(project_board(sim.rig[i], sim.spec, T), noise_rms_px, gen) for i in cams})
    return out


def render_views(sim: SimulatedViews, renderer: BoardRenderer | None = None, rng: np.random.Generator | None = None,
                 only_seen: bool = False) -> list[list[NDArray[np.uint8] | None]]:
    """Rendered mono8 images ``images[v][i]`` of every view in every camera (board absent where not facing).

    ``only_seen`` renders only the cameras in ``sim.seen[v]`` (None elsewhere): faster, for tests.
    """
    r = renderer if renderer is not None else BoardRenderer(sim.spec)
    return [[r.render(cam, T, rng) if not only_seen or i in seen else None for i, cam in enumerate(sim.rig.cameras)]
            for T, seen in zip(sim.poses, sim.seen)]


@dataclass
class RigErrors:
    """Per-camera errors of a calibrated rig against ground truth expressed in the same world definition."""

    pos_mm: F64
    rot_deg: F64
    focal_pct: F64
    pp_px: F64

    def summary(self) -> dict[str, float]:
        """Mean and max of each error over the cameras."""
        out: dict[str, float] = {}
        for key in ("pos_mm", "rot_deg", "focal_pct", "pp_px"):
            v = getattr(self, key)
            out[f"{key}_mean"] = float(np.mean(v))
            out[f"{key}_max"] = float(np.max(v))
        return out


def rig_errors(calibrated: Rig, truth: Rig, T_world_truth: F64) -> RigErrors:
    """Compare ``calibrated`` with ``truth`` after re-expressing the truth through ``T_world_truth``.

    ``T_world_truth`` maps the simulator's world into the calibration's world (for the "board" world:
    ``hand_rig.calibrate.world_from_board_pose(T_simworld_board_first)``).  Focal error is the worst of fx and fy
    in percent; principal-point error in pixels.
    """
    pos, rot, foc, pp = [], [], [], []
    for c in calibrated.cameras:
        g = truth.by_name(c.name)
        tg = np.asarray(T_world_truth) @ g.T_world_cam
        pos.append(1000.0 * np.linalg.norm(c.T_world_cam[:3, 3] - tg[:3, 3]))
        r = c.T_world_cam[:3, :3].T @ tg[:3, :3]
        rot.append(np.degrees(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0))))
        k, kg = c.intrinsics.K, g.intrinsics.K
        foc.append(100.0 * max(abs(k[0, 0] / kg[0, 0] - 1.0), abs(k[1, 1] / kg[1, 1] - 1.0)))
        pp.append(float(np.hypot(k[0, 2] - kg[0, 2], k[1, 2] - kg[1, 2])))
    return RigErrors(np.array(pos), np.array(rot), np.array(foc), np.array(pp))
