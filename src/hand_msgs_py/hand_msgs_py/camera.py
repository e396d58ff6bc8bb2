"""Pinhole camera model with plumb_bob distortion, camera poses in ``world`` and the rig YAML format.

A camera's pose is ``T_world_cam``: the transform of its optical frame (z forward, x right, y down; REP 103
``_optical`` suffix) expressed in ``world``.  It maps points from camera to world coordinates, the TF
convention of ``/hand/cam{i}/pose``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from .atomic import atomic_write_text
from .errors import IntrinsicsError, RigError
from .transforms import invert_transform, make_transform, matrix_to_quat, quat_to_matrix

F64 = NDArray[np.float64]
RIG_VERSION = 1


@dataclass(frozen=True)
class Intrinsics:
    """Image size, 3x3 camera matrix K and plumb_bob distortion D = (k1, k2, p1, p2, k3)."""

    width: int
    height: int
    K: F64
    D: F64 = field(default_factory=lambda: np.zeros(5))

    def __post_init__(self) -> None:
        k = np.asarray(self.K, dtype=float)
        d = np.asarray(self.D, dtype=float).ravel()
        if k.shape != (3, 3):
            raise IntrinsicsError(f"K must be 3x3, got shape {k.shape}")
        if not np.all(np.isfinite(k)):
            raise IntrinsicsError(f"K has non-finite entries: {k.ravel().tolist()}")
        if k[0, 0] <= 0 or k[1, 1] <= 0:
            raise IntrinsicsError(f"focal lengths must be positive, got fx={k[0, 0]}, fy={k[1, 1]}")
        if d.size not in (0, 4, 5, 8):
            raise IntrinsicsError(f"D must have 0, 4, 5 or 8 coefficients (plumb_bob/rational), got {d.size}")
        if not np.all(np.isfinite(d)):
            raise IntrinsicsError(f"D has non-finite entries: {d.tolist()}")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise IntrinsicsError(f"image size must be positive, got {self.width}x{self.height}")
        d5 = np.zeros(5)
        d5[: min(5, d.size)] = d[:5]
        object.__setattr__(self, "K", k)
        object.__setattr__(self, "D", d5)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @property
    def has_distortion(self) -> bool:
        """True when any distortion coefficient is non-zero."""
        return bool(np.any(self.D != 0.0))

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_rad: float) -> Intrinsics:
        """Ideal pinhole with square pixels, principal point at the image centre and horizontal field of view."""
        f = 0.5 * width / np.tan(0.5 * hfov_rad)
        k = np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
        return cls(width, height, k)


@dataclass(frozen=True)
class Camera:
    """A named calibrated camera: intrinsics plus ``T_world_cam`` (optical frame in world)."""

    name: str
    intrinsics: Intrinsics
    T_world_cam: F64

    def __post_init__(self) -> None:
        t = np.asarray(self.T_world_cam, dtype=float)
        if t.shape != (4, 4) or not np.all(np.isfinite(t)):
            raise RigError(f"camera {self.name}: T_world_cam must be a finite 4x4 matrix")
        r = t[:3, :3]
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
            raise RigError(f"camera {self.name}: T_world_cam rotation is not a proper rotation")
        object.__setattr__(self, "T_world_cam", t)
        object.__setattr__(self, "_T_cam_world", invert_transform(t))

    @property
    def frame_id(self) -> str:
        """The optical frame name of this camera (``cam{i}_optical``)."""
        return f"{self.name}_optical"

    @property
    def T_cam_world(self) -> F64:
        """World-to-camera transform."""
        return self._T_cam_world  # type: ignore[attr-defined]

    @property
    def center(self) -> F64:
        """Camera centre in world coordinates."""
        return self.T_world_cam[:3, 3].copy()

    def to_camera(self, pts_world: ArrayLike) -> F64:
        """(N, 3) world points -> (N, 3) points in the optical frame."""
        p = np.asarray(pts_world, dtype=float)
        t = self._T_cam_world  # type: ignore[attr-defined]
        return p @ t[:3, :3].T + t[:3, 3]

    def project(self, pts_world: ArrayLike) -> tuple[F64, F64]:
        """Project (N, 3) world points to pixels.  Returns (uv (N, 2), depth z (N,)); z <= 0 is behind."""
        pc = self.to_camera(pts_world)
        return project_camera_points(self.intrinsics, pc), pc[..., 2]

    @classmethod
    def look_at(cls, name: str, intrinsics: Intrinsics, eye: ArrayLike, target: ArrayLike,
                up: ArrayLike = (0.0, 0.0, 1.0)) -> Camera:
        """Camera at ``eye`` whose optical axis (z) points at ``target``; image 'up' (-y) follows ``up``."""
        eye = np.asarray(eye, dtype=float)
        z = np.asarray(target, dtype=float) - eye
        z /= np.linalg.norm(z)
        up = np.asarray(up, dtype=float)
        x = np.cross(z, up)
        if np.linalg.norm(x) < 1e-9:
            x = np.cross(z, np.array([1.0, 0.0, 0.0]))
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        return cls(name, intrinsics, make_transform(np.stack([x, y, z], axis=1), eye))


def plumb_bob_distort(x: F64, y: F64, k1: F64 | float, k2: F64 | float, p1: F64 | float, p2: F64 | float,
                      k3: F64 | float) -> tuple[F64, F64]:
    """Distorted normalized coordinates (x_d, y_d) under plumb_bob (k1 k2 p1 p2 k3); coefficients broadcast.

    The one implementation of the lens model: :func:`project_camera_points` and per-row solvers (bundle adjustment
    with one intrinsics row per observation) both call it.
    """
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    return (x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
            y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)


def project_camera_points(intr: Intrinsics, pc: ArrayLike) -> F64:
    """Project (..., 3) optical-frame points with K and plumb_bob D to (..., 2) pixel coordinates."""
    pc = np.asarray(pc, dtype=float)
    z = pc[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        zs = np.where(np.abs(z) < 1e-12, 1e-12, z)
        x = pc[..., 0] / zs
        y = pc[..., 1] / zs
    if intr.has_distortion:
        x, y = plumb_bob_distort(x, y, *intr.D)
    k = intr.K
    u = k[0, 0] * x + k[0, 1] * y + k[0, 2]
    v = k[1, 1] * y + k[1, 2]
    return np.stack([u, v], axis=-1)


@dataclass(frozen=True)
class Rig:
    """An ordered set of cameras named cam0..cam{N-1} sharing the ``world`` frame."""

    cameras: tuple[Camera, ...]
    frame_id: str = "world"

    def __post_init__(self) -> None:
        names = [c.name for c in self.cameras]
        if len(set(names)) != len(names):
            raise RigError(f"camera names must be unique, got {names}")
        object.__setattr__(self, "cameras", tuple(self.cameras))

    def __len__(self) -> int:
        return len(self.cameras)

    def __getitem__(self, i: int) -> Camera:
        return self.cameras[i]

    def by_name(self, name: str) -> Camera:
        """The camera called ``name``; :class:`RigError` if absent."""
        for c in self.cameras:
            if c.name == name:
                return c
        raise RigError(f"rig has no camera '{name}' (cameras: {[c.name for c in self.cameras]})")


def rig_to_dict(rig: Rig, extras: Sequence[dict[str, Any]] | None = None) -> dict[str, Any]:
    """Rig -> plain dict in the rig YAML schema (see docs/interfaces.md); ``extras`` adds per-camera keys."""
    cams = []
    for i, c in enumerate(rig.cameras):
        entry: dict[str, Any] = {
            "name": c.name,
            "width": c.intrinsics.width,
            "height": c.intrinsics.height,
            "distortion_model": "plumb_bob",
            "K": [float(v) for v in c.intrinsics.K.ravel()],
            "D": [float(v) for v in c.intrinsics.D],
            "T_world_cam": {
                "translation": [float(v) for v in c.T_world_cam[:3, 3]],
                "rotation_xyzw": [float(v) for v in matrix_to_quat(c.T_world_cam[:3, :3])],
            },
        }
        if extras is not None and i < len(extras):
            entry.update(extras[i])
        cams.append(entry)
    return {"rig_version": RIG_VERSION, "frame_id": rig.frame_id, "cameras": cams}


def rig_from_dict(data: Any, source: str = "<dict>") -> Rig:
    """Parse and validate a rig dict; :class:`RigError` names the source and the field that is wrong."""
    if not isinstance(data, dict):
        raise RigError(f"{source}: rig YAML must be a mapping")
    if data.get("rig_version") != RIG_VERSION:
        raise RigError(f"{source}: rig_version must be {RIG_VERSION}, got {data.get('rig_version')!r}")
    cams_raw = data.get("cameras")
    if not isinstance(cams_raw, list) or not cams_raw:
        raise RigError(f"{source}: 'cameras' must be a non-empty list")
    cams = []
    for i, c in enumerate(cams_raw):
        where = f"{source}: cameras[{i}]"
        try:
            name = str(c["name"])
            intr = Intrinsics(int(c["width"]), int(c["height"]),
                              np.asarray(c["K"], dtype=float).reshape(3, 3), np.asarray(c.get("D", []), dtype=float))
            pose = c["T_world_cam"]
            t = make_transform(quat_to_matrix(np.asarray(pose["rotation_xyzw"], dtype=float)),
                               np.asarray(pose["translation"], dtype=float))
        except KeyError as exc:
            raise RigError(f"{where}: missing key {exc}") from exc
        except (TypeError, ValueError) as exc:
            raise RigError(f"{where}: {exc}") from exc
        if c.get("distortion_model", "plumb_bob") != "plumb_bob":
            raise RigError(f"{where}: only distortion_model plumb_bob is supported")
        cams.append(Camera(name, intr, t))
    return Rig(tuple(cams), str(data.get("frame_id", "world")))


def load_rig(path: str | os.PathLike[str]) -> Rig:
    """Load a rig YAML file."""
    p = Path(path)
    if not p.is_file():
        raise RigError(f"rig file {p} does not exist")
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise RigError(f"{p}: not valid YAML: {exc}") from exc
    return rig_from_dict(data, str(p))


def load_rig_dict(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Load a rig YAML file as a validated plain dict (keeps extra per-camera keys such as ``device``)."""
    rig_from_dict(yaml.safe_load(Path(path).read_text(encoding="utf-8")), str(path))
    return yaml.safe_load(Path(path).read_text(encoding="utf-8"))


def save_rig(rig: Rig, path: str | os.PathLike[str], overwrite: bool = False,
             extras: Sequence[dict[str, Any]] | None = None) -> Path:
    """Atomically write ``rig`` as YAML; refuses to replace an existing file unless ``overwrite``, and refuses a
    symbolic link at ``path`` (a save never writes through a link to a file the user did not name)."""
    if Path(path).is_symlink():
        raise RigError(f"{path} is a symbolic link (to {os.readlink(path)}); refusing to write the rig through it")
    return atomic_write_text(path, yaml.safe_dump(rig_to_dict(rig, extras), sort_keys=False), overwrite=overwrite)
