"""One rig assembler from the camera topics: camera_info and latched poses in, a validated :class:`Rig` out.

Every node that needs the cameras (carver, tracker) assembles them here, with the same checks: a pose must be
``world -> cam{i}_optical`` (REP 105 frames, the contract's names), intrinsics must be a pinhole plumb_bob camera.
A bad message is refused with a :class:`CalibrationMessageError` whose ``reason`` is one of ``bad_camera_info``,
``bad_pose``, ``no_camera_info`` or ``no_pose``; the previous good value of that camera is dropped, so a rig is
never built from a message that was refused.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .camera import Camera, Intrinsics, Rig
from .contract import WORLD_FRAME, camera_name, optical_frame
from .convert import camera_info_to_intrinsics, transform_to_matrix
from .errors import HandMsgsError, RigError

F64 = NDArray[np.float64]
REASONS = ("bad_camera_info", "bad_pose", "no_camera_info", "no_pose")


class CalibrationMessageError(RigError):
    """A camera's calibration is missing or was refused; ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def same_intrinsics(a: Intrinsics, b: Intrinsics) -> bool:
    """True when two intrinsics describe the same camera (size, K and distortion exactly equal)."""
    return (a.width == b.width and a.height == b.height and np.array_equal(a.K, b.K)
            and np.array_equal(a.D, b.D))


class RigAssembler:
    """Collects ``n`` cameras' CameraInfo and pose messages (the latest wins) into a :class:`Rig`."""

    def __init__(self, n: int) -> None:
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise RigError(f"num_cameras must be an integer >= 1, got {n!r}")
        self.n = int(n)
        self.intrinsics: list[Intrinsics | None] = [None] * self.n
        self.poses: list[F64 | None] = [None] * self.n
        self.errors: list[CalibrationMessageError | None] = [None] * self.n
        self._cameras: list[Camera | None] = [None] * self.n
        self.version = 0
        """Incremented whenever a camera's calibration changes (consumers rebuild what depends on the rig)."""

    def _check(self, i: int) -> int:
        if isinstance(i, bool) or int(i) != i or not 0 <= int(i) < self.n:
            raise RigError(f"camera index must be in [0, {self.n - 1}], got {i!r}")
        return int(i)

    def set_camera_info(self, i: int, msg: Any) -> bool:
        """Take a sensor_msgs/CameraInfo for camera ``i``; True when it changed the rig.

        Raises :class:`CalibrationMessageError` (``bad_camera_info``) for an unusable message.
        """
        i = self._check(i)
        try:
            intr = camera_info_to_intrinsics(msg)
        except HandMsgsError as exc:
            self._refuse(i, "bad_camera_info", f"cam{i}: bad CameraInfo: {exc}", pose=False)
            raise self.errors[i] from exc           # type: ignore[misc]
        self._clear(i, "bad_camera_info")
        old = self.intrinsics[i]
        if old is None or not same_intrinsics(old, intr):
            self.intrinsics[i] = intr
            self._changed(i)
            return True
        return False

    def set_intrinsics(self, i: int, intr: Intrinsics) -> None:
        """Set camera ``i``'s intrinsics directly (already validated)."""
        i = self._check(i)
        self._clear(i, "bad_camera_info")
        self.intrinsics[i] = intr
        self._changed(i)

    def set_pose(self, i: int, msg: Any) -> bool:
        """Take a geometry_msgs/TransformStamped ``world -> cam{i}_optical``; True when it changed the rig.

        Raises :class:`CalibrationMessageError` (``bad_pose``) for wrong frames or a non-rigid transform.
        """
        i = self._check(i)
        child = str(getattr(msg, "child_frame_id", optical_frame(i)))
        parent = str(msg.header.frame_id) if hasattr(msg, "header") else WORLD_FRAME
        try:
            if child != optical_frame(i):
                raise RigError(f"child_frame_id is {child!r}, expected {optical_frame(i)!r}")
            if parent != WORLD_FRAME:
                raise RigError(f"header.frame_id is {parent!r}, expected {WORLD_FRAME!r}")
            T = transform_to_matrix(msg)
            intr = self.intrinsics[i]
            if intr is not None:
                Camera(camera_name(i), intr, T)             # validates the rigid transform
        except (HandMsgsError, ValueError) as exc:
            self._refuse(i, "bad_pose", f"cam{i}: bad pose: {exc}", pose=True)
            raise self.errors[i] from exc           # type: ignore[misc]
        self._clear(i, "bad_pose")
        old = self.poses[i]
        if old is None or not np.array_equal(old, T):
            self.poses[i] = T
            self._changed(i)
            return True
        return False

    def _refuse(self, i: int, reason: str, message: str, pose: bool) -> None:
        self.errors[i] = CalibrationMessageError(reason, message)
        if pose:
            self.poses[i] = None
        else:
            self.intrinsics[i] = None
        self._changed(i)

    def _clear(self, i: int, reason: str) -> None:
        err = self.errors[i]
        if err is not None and err.reason == reason:
            self.errors[i] = None

    def _changed(self, i: int) -> None:
        self._cameras[i] = None
        self.version += 1

    @property
    def missing(self) -> list[str]:
        """What is still missing or refused, e.g. ``['cam3 camera_info', 'cam5 pose']``."""
        out = []
        for i in range(self.n):
            if self.intrinsics[i] is None:
                out.append(f"cam{i} camera_info")
            if self.poses[i] is None:
                out.append(f"cam{i} pose")
        return out

    def cameras(self) -> list[Camera]:
        """The calibrated cameras; :class:`CalibrationMessageError` naming the first camera that lacks one."""
        out = []
        for i in range(self.n):
            cam = self._cameras[i]
            if cam is None:
                err = self.errors[i]
                if err is not None:
                    raise err
                intr, pose = self.intrinsics[i], self.poses[i]
                if intr is None:
                    raise CalibrationMessageError("no_camera_info", f"cam{i}: no CameraInfo received yet")
                if pose is None:
                    raise CalibrationMessageError("no_pose", f"cam{i}: no pose received yet on its pose topic")
                try:
                    cam = Camera(camera_name(i), intr, pose)
                except HandMsgsError as exc:
                    raise CalibrationMessageError("bad_pose", f"cam{i}: {exc}") from exc
                self._cameras[i] = cam
            out.append(cam)
        return out

    def rig(self) -> Rig | None:
        """The rig once every camera is calibrated, else None."""
        try:
            return Rig(tuple(self.cameras()))
        except CalibrationMessageError:
            return None
