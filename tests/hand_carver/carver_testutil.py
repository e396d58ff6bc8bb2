"""Shared helpers for the carver tests: a small rendered rig and its ROS messages."""

from __future__ import annotations

import numpy as np

from hand_lab.oracles.synthetic import Capsule, Sphere, render_silhouettes, ring_rig
from hand_msgs_py.contract import WORLD_FRAME
from hand_msgs_py.convert import intrinsics_to_camera_info, matrix_to_transform_stamped, numpy_to_image

N_CAM = 4
W, H = 160, 120
PARAMS = {"num_cameras": N_CAM, "leaf_size": 0.004, "min_views": 2}


def small_rig():
    return ring_rig(N_CAM, width=W, height=H, hfov_deg=50.0, radius=0.55)


def scene(shift: float = 0.0):
    return [Capsule((-0.05 + shift, 0.0, 0.0), (0.05 + shift, 0.01, 0.0), 0.015), Sphere((shift, 0.0, 0.03), 0.02)]


def silhouettes(cams, shift: float = 0.0):
    return render_silhouettes(scene(shift), cams)


def image_msgs(cams, stamp_ns: int, shift: float = 0.0):
    return [numpy_to_image(s, "mono8", stamp_ns, f"{c.name}_optical") for s, c in zip(silhouettes(cams, shift), cams)]


def info_msgs(cams):
    return [intrinsics_to_camera_info(c.intrinsics, f"{c.name}_optical") for c in cams]


def pose_msgs(cams):
    return [matrix_to_transform_stamped(c.T_world_cam, WORLD_FRAME, f"{c.name}_optical") for c in cams]


def centres_close(a, b, tol=1e-6) -> bool:
    return a.shape == b.shape and bool(np.all(np.abs(np.sort(a, axis=0) - np.sort(b, axis=0)) < tol))


def write_bag(path, n_sets: int = 3, bad_set: int | None = None, calibration: bool = True):
    """A small carver input bag: latched poses, camera_info, a latched non-camera topic, then ``n_sets`` image sets
    (set ``bad_set`` with an unknown encoding in cam2).  Returns (cameras, set stamps)."""
    from std_msgs.msg import String

    from hand_msgs_py.bagio import BagWriter

    cams = small_rig()
    stamps = [1_000_000_000 + k * 33_333_333 for k in range(n_sets)]
    with BagWriter(path) as bag:
        if calibration:
            for i, (info, pose) in enumerate(zip(info_msgs(cams), pose_msgs(cams))):
                bag.write(f"/hand/cam{i}/pose", pose, 1, latched=True)
                bag.write(f"/hand/cam{i}/camera_info", info, 2)
        bag.write("/hand/ground_truth/profile", String(data="profile: x"), 3, latched=True)
        for k, stamp in enumerate(stamps):
            imgs = image_msgs(cams, stamp, shift=0.01 * k)
            if k == bad_set:
                imgs[2].encoding = "weird"
            for i, m in enumerate(imgs):
                bag.write(f"/hand/cam{i}/image_raw", m, stamp + i)
    return cams, stamps
