"""Simulated camera rigs around the 256 mm workspace cube centred at the ``world`` origin.

Layout (``world``: z up; the hand's palm plane is the world x-y plane, palm facing -z, fingers along +x)::

    default_rig(8): two rings of 4 cameras, 0.5 m from the origin, all looking at (0, 0, 0)
      upper ring: elevation +35 deg, azimuths   0,  90, 180, 270 deg  -> cam0, cam2, cam4, cam6
      lower ring: elevation -35 deg, azimuths  45, 135, 225, 315 deg  -> cam1, cam3, cam5, cam7
    default_rig(4): elevations alternate +35/-35 deg at azimuths 45, 135, 225, 315 deg (a tetrahedral spread)

Every finger is therefore seen from the dorsal side (upper ring), the palmar side (lower ring) and from both
lateral sides.  The horizontal field of view is 56 deg, so at 640x480 the focal length is ~602 px and the 256 mm
cube (its nearest face 0.37 m away) fills most of the image without leaving it.  The hand model's wrist is placed
at :data:`DEFAULT_WRIST_XYZ` so the open hand (wrist to middle tip ~210 mm, thumb to pinky ~140 mm) sits inside the
cube; wrist rotations of +-30 deg keep every fingertip inside it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hand_msgs_py import contract
from hand_msgs_py.camera import Camera, Intrinsics, Rig
from hand_msgs_py.transforms import make_transform, rpy_to_matrix

from .errors import RigConfigError

WORKSPACE_CENTER = np.asarray(contract.WORKSPACE_CENTRE, dtype=float)
WORKSPACE_SIZE = float(contract.WORKSPACE_SIZE[0])
"""Edge of the workspace cube (m), centred at :data:`WORKSPACE_CENTER` (the contract's capture volume)."""
DEFAULT_WRIST_XYZ = np.array([-0.10, -0.025, 0.0])
"""Where the simulator puts the wrist frame origin in ``world`` (the hand then spans x -0.10..+0.11 m)."""
CAMERA_DISTANCE = 0.5
ELEVATION_DEG = 35.0
HFOV_DEG = 56.0


def ring_camera(name: str, intr: Intrinsics, azimuth_deg: float, elevation_deg: float,
                distance: float = CAMERA_DISTANCE, target: Sequence[float] = (0.0, 0.0, 0.0)) -> Camera:
    """A camera on a sphere around ``target`` at the given azimuth (from +x toward +y) and elevation."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    eye = np.asarray(target, dtype=float) + distance * np.array(
        [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    return Camera.look_at(name, intr, eye, target, up=(0.0, 0.0, 1.0))


def default_rig(n_cameras: int = 8, width: int = 640, height: int = 480, hfov_deg: float = HFOV_DEG,
                distance: float = CAMERA_DISTANCE) -> Rig:
    """The standard simulated rig: 8 cameras on two rings (above and below the palm plane) or a 4-camera spread.

    Other counts N >= 2 place N cameras on alternating +-35 deg elevations at evenly spaced azimuths.
    """
    if not isinstance(n_cameras, (int, np.integer)) or n_cameras < 1:
        raise RigConfigError(f"n_cameras must be a positive integer, got {n_cameras!r}")
    if width < 16 or height < 16:
        raise RigConfigError(f"image size must be at least 16x16, got {width}x{height}")
    if not 10.0 <= hfov_deg <= 150.0:
        raise RigConfigError(f"hfov_deg must be in [10, 150], got {hfov_deg}")
    if distance <= WORKSPACE_SIZE * math.sqrt(3) / 2:
        raise RigConfigError(f"distance {distance} m puts the cameras inside the workspace cube")
    intr = Intrinsics.from_fov(int(width), int(height), math.radians(hfov_deg))
    n = int(n_cameras)
    if n == 8:
        poses = [(45.0 * i, ELEVATION_DEG if i % 2 == 0 else -ELEVATION_DEG) for i in range(8)]
    elif n == 4:
        poses = [(45.0 + 90.0 * i, ELEVATION_DEG if i % 2 == 0 else -ELEVATION_DEG) for i in range(4)]
    elif n == 1:
        poses = [(0.0, ELEVATION_DEG)]
    else:
        poses = [(360.0 * i / n + 45.0, ELEVATION_DEG if i % 2 == 0 else -ELEVATION_DEG) for i in range(n)]
    return Rig(tuple(ring_camera(f"cam{i}", intr, az, el, distance) for i, (az, el) in enumerate(poses)))


def perturb_rig(rig: Rig, rng: np.random.Generator, trans_sigma: float = 0.002, rot_sigma: float = 0.003,
                focal_sigma: float = 0.005) -> Rig:
    """A copy of ``rig`` with Gaussian extrinsic/intrinsic errors, for rendering with a miscalibrated rig.

    ``trans_sigma`` (m) perturbs each camera centre, ``rot_sigma`` (rad) its orientation (small rotation about a
    random axis, applied in the camera frame), ``focal_sigma`` is the relative std of fx and fy.
    """
    for nm, v in (("trans_sigma", trans_sigma), ("rot_sigma", rot_sigma), ("focal_sigma", focal_sigma)):
        if not (math.isfinite(v) and v >= 0):
            raise RigConfigError(f"{nm} must be finite and >= 0, got {v}")
    cams = []
    for c in rig.cameras:
        dt = rng.normal(0.0, trans_sigma, 3)
        drpy = rng.normal(0.0, rot_sigma, 3)
        df = rng.normal(0.0, focal_sigma, 2)
        t = c.T_world_cam.copy()
        t = t @ make_transform(rpy_to_matrix(drpy), np.zeros(3))
        t[:3, 3] += dt
        k = c.intrinsics.K.copy()
        k[0, 0] *= 1.0 + df[0]
        k[1, 1] *= 1.0 + df[1]
        intr = Intrinsics(c.intrinsics.width, c.intrinsics.height, k, c.intrinsics.D.copy())
        cams.append(Camera(c.name, intr, t))
    return Rig(tuple(cams), rig.frame_id)


def default_wrist_pose(rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """(6,) wrist pose [x y z roll pitch yaw] at the default placement with the given orientation."""
    return np.concatenate([DEFAULT_WRIST_XYZ, np.asarray(rpy, dtype=float)])
