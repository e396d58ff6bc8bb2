"""The carver's ROS-free core, shared by the node and ``hand-carve``: calibration state, input validation,
silhouette extraction and carving of one synchronized capture set, with counters for diagnostics.

Every unusable input raises :class:`~hand_carver.errors.FrameError` with a short ``reason`` key (see
:data:`DROP_REASONS`); the front door counts it, warns (throttled) and carries on.  A set is carved only when
every camera's frame passed, so no cloud ever comes from an inconsistent set.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.camera import Camera, Intrinsics, Rig
from hand_msgs_py.contract import WORLD_FRAME, camera_name, optical_frame
from hand_msgs_py.convert import IMAGE_ENCODINGS, camera_info_to_intrinsics, image_to_numpy, transform_to_matrix
from hand_msgs_py.errors import ConversionError, HandMsgsError

from .config import CarverConfig
from .errors import CarveInputError, FrameError, SilhouetteError
from .octree import Carver, CarveResult, surface_mask
from .silhouette import SilhouetteExtractor

#: Why a capture set (or one frame) was dropped; the keys of the ``dropped.*`` diagnostics.
DROP_REASONS = (
    "no_camera_info", "bad_camera_info", "no_pose", "bad_pose", "bad_encoding", "bad_step", "size_mismatch",
    "background_learning", "bad_silhouette", "empty_silhouette", "full_silhouette", "carve_error",
)


@dataclass
class SetResult:
    """One carved capture set."""

    stamp_ns: int
    carve: CarveResult
    surface: NDArray[np.float32] | None
    stage_ms: dict[str, float] = field(default_factory=dict)


def decode_image(msg: Any, intr: Intrinsics | None, cam: int) -> NDArray:
    """Validate and decode one sensor_msgs/Image against its camera's intrinsics; FrameError says what is wrong."""
    enc = str(msg.encoding)
    if enc not in IMAGE_ENCODINGS:
        raise FrameError("bad_encoding", f"cam{cam}: unsupported image encoding {enc!r}; "
                                         f"supported: {sorted(IMAGE_ENCODINGS)}")
    try:
        img = image_to_numpy(msg)
    except ConversionError as exc:
        raise FrameError("bad_step", f"cam{cam}: {exc}") from exc
    if intr is not None and (int(msg.width), int(msg.height)) != (intr.width, intr.height):
        raise FrameError("size_mismatch", f"cam{cam}: image is {msg.width}x{msg.height} but its CameraInfo says "
                                          f"{intr.width}x{intr.height}")
    return img


class CarverCore:
    """Calibration (from a rig or from camera_info/pose messages) plus extractors and the carver."""

    def __init__(self, config: CarverConfig, rig: Rig | None = None) -> None:
        self.config = config
        n = config.num_cameras
        if rig is not None and len(rig) != n:
            raise CarveInputError(f"rig has {len(rig)} cameras but num_cameras is {n}")
        self.rig = rig
        self.intrinsics: list[Intrinsics | None] = [c.intrinsics for c in rig.cameras] if rig else [None] * n
        self.poses: list[NDArray[np.float64] | None] = [c.T_world_cam for c in rig.cameras] if rig else [None] * n
        self.calib_error: list[tuple[str, str] | None] = [None] * n
        self._cameras: list[Camera | None] = list(rig.cameras) if rig else [None] * n
        self.extractors = [SilhouetteExtractor(s, camera_name(i)) for i, s in enumerate(config.silhouettes)]
        self.carver = Carver(config.carve)
        self.drops: Counter[str] = Counter()
        self.frames_in = 0
        self.sets_in = 0
        self.sets_out = 0
        self.last_stage_ms: dict[str, float] = {}
        self.last_voxels = 0
        self._deferred: list[tuple[int, Sequence[Any], float]] = []

    # ----------------------------------------------------------------------------------------------- calibration

    def set_camera_info(self, cam: int, msg: Any) -> None:
        """Take a sensor_msgs/CameraInfo for ``cam`` (ignored when a rig file is used); FrameError if unusable."""
        if self.rig is not None:
            return
        try:
            intr = camera_info_to_intrinsics(msg)
        except HandMsgsError as exc:
            self.calib_error[cam] = ("bad_camera_info", f"cam{cam}: bad CameraInfo: {exc}")
            self.intrinsics[cam] = None
            self._cameras[cam] = None
            raise FrameError("bad_camera_info", self.calib_error[cam][1]) from exc
        if self.calib_error[cam] is not None and self.calib_error[cam][0] == "bad_camera_info":
            self.calib_error[cam] = None
        if self.intrinsics[cam] is None or not _same_intrinsics(self.intrinsics[cam], intr):
            self.intrinsics[cam] = intr
            self._cameras[cam] = None

    def set_pose(self, cam: int, msg: Any) -> None:
        """Take a geometry_msgs/TransformStamped world -> cam{i}_optical (ignored with a rig file)."""
        if self.rig is not None:
            return
        child = str(getattr(msg, "child_frame_id", optical_frame(cam)))
        parent = str(msg.header.frame_id) if hasattr(msg, "header") else WORLD_FRAME
        try:
            if child != optical_frame(cam):
                raise ConversionError(f"child_frame_id is {child!r}, expected {optical_frame(cam)!r}")
            if parent != WORLD_FRAME:
                raise ConversionError(f"header.frame_id is {parent!r}, expected {WORLD_FRAME!r}")
            T = transform_to_matrix(msg)
        except (HandMsgsError, ValueError) as exc:
            self.calib_error[cam] = ("bad_pose", f"cam{cam}: bad pose: {exc}")
            self.poses[cam] = None
            self._cameras[cam] = None
            raise FrameError("bad_pose", self.calib_error[cam][1]) from exc
        if self.calib_error[cam] is not None and self.calib_error[cam][0] == "bad_pose":
            self.calib_error[cam] = None
        if self.poses[cam] is None or not np.array_equal(self.poses[cam], T):
            self.poses[cam] = T
            self._cameras[cam] = None

    def cameras(self) -> list[Camera]:
        """The calibrated cameras, or FrameError naming the first camera that lacks calibration."""
        out = []
        for i in range(self.config.num_cameras):
            if self._cameras[i] is None:
                if self.calib_error[i] is not None:
                    raise FrameError(*self.calib_error[i])
                if self.intrinsics[i] is None:
                    raise FrameError("no_camera_info", f"cam{i}: no CameraInfo received yet")
                if self.poses[i] is None:
                    raise FrameError("no_pose", f"cam{i}: no pose received yet on its pose topic")
                try:
                    self._cameras[i] = Camera(camera_name(i), self.intrinsics[i], self.poses[i])
                except HandMsgsError as exc:
                    raise FrameError("bad_pose", f"cam{i}: {exc}") from exc
            out.append(self._cameras[i])
        return out

    # ----------------------------------------------------------------------------------------------- processing

    def submit(self, stamp_ns: int, images: Sequence[Any], now: float) -> list[tuple[int, SetResult | FrameError]]:
        """Process a set, or hold it while calibration has not arrived yet (camera_info and images race on
        separate topics, so the first sets of a replay often beat their CameraInfo).  Held sets are retried by
        :meth:`retry` and given up by :meth:`expire`; returns the outcomes available now, oldest first."""
        if self._deferred or not self._calibrated():
            missing = self._missing_calibration()
            if missing is not None and len(self._deferred) < self.config.sync_queue_size:
                self._deferred.append((int(stamp_ns), images, now))
                return self.retry(now)
        return self.retry(now) + [self._outcome(stamp_ns, images)]

    def retry(self, now: float) -> list[tuple[int, SetResult | FrameError]]:
        """Process held sets once calibration is complete."""
        if not self._deferred or not self._calibrated():
            return []
        held, self._deferred = self._deferred, []
        return [self._outcome(stamp, imgs) for stamp, imgs, _ in held]

    def expire(self, now: float) -> list[tuple[int, SetResult | FrameError]]:
        """Give up held sets older than the sync timeout: they fail with the calibration error."""
        out: list[tuple[int, SetResult | FrameError]] = []
        keep = []
        for stamp, imgs, t in self._deferred:
            if now - t > self.config.sync_timeout:
                out.append((stamp, self._outcome(stamp, imgs)[1]))
            else:
                keep.append((stamp, imgs, t))
        self._deferred = keep
        return out

    def _outcome(self, stamp_ns: int, images: Sequence[Any]) -> tuple[int, SetResult | FrameError]:
        try:
            return int(stamp_ns), self.process(stamp_ns, images)
        except FrameError as exc:
            self.drops[exc.reason] += 1
            return int(stamp_ns), exc

    def _missing_calibration(self) -> FrameError | None:
        """The 'not received yet' error when only CameraInfo/pose messages are missing, else None."""
        try:
            self.cameras()
        except FrameError as exc:
            return exc if exc.reason in ("no_camera_info", "no_pose") else None
        return None

    def _calibrated(self) -> bool:
        try:
            self.cameras()
        except FrameError:
            return False
        return True

    def process(self, stamp_ns: int, images: Sequence[Any]) -> SetResult:
        """Validate, extract and carve one capture set (one sensor_msgs/Image per camera, in camera order)."""
        self.sets_in += 1
        t0 = time.perf_counter()
        cams = self.cameras()
        decoded = [decode_image(m, cams[i].intrinsics, i) for i, m in enumerate(images)]
        t1 = time.perf_counter()
        sils = []
        learning = False
        for i, (img, msg) in enumerate(zip(decoded, images)):
            try:
                s = self.extractors[i].extract(img, str(msg.encoding))
            except SilhouetteError as exc:
                raise FrameError("bad_silhouette", str(exc)) from exc
            if s is None:
                learning = True
                continue
            if not s.any():
                raise FrameError("empty_silhouette", f"cam{i}: the silhouette is empty (no hand pixels)")
            if s.all():
                raise FrameError("full_silhouette", f"cam{i}: the silhouette fills the whole image")
            sils.append(s)
        if learning:
            raise FrameError("background_learning", "background model still learning from the first frames")
        t2 = time.perf_counter()
        try:
            result = self.carver.carve(sils, cams)
        except CarveInputError as exc:
            raise FrameError("carve_error", str(exc)) from exc
        surface = None
        if self.config.publish_surface:
            surface = result.centres[surface_mask(result.indices)]
        t3 = time.perf_counter()
        stage = {"decode_ms": 1e3 * (t1 - t0), "silhouette_ms": 1e3 * (t2 - t1), "carve_ms": 1e3 * (t3 - t2)}
        self.last_stage_ms = stage
        self.last_voxels = len(result.centres)
        self.sets_out += 1
        return SetResult(int(stamp_ns), result, surface, stage)

    def diagnostics(self, sync_counts: dict[str, int] | None = None) -> dict[str, str]:
        """Flat key -> value strings for a diagnostic_msgs/DiagnosticStatus (see README for the keys)."""
        out: dict[str, str] = {
            "frames_in": str(self.frames_in),
            "sets_in": str(self.sets_in),
            "sets_out": str(self.sets_out),
            "voxels": str(self.last_voxels),
        }
        for r in DROP_REASONS:
            out[f"dropped.{r}"] = str(self.drops.get(r, 0))
        for k, v in (sync_counts or {}).items():
            if k not in ("frames_in", "sets_out"):
                out[f"sync.{k}"] = str(v)
        for k, v in self.last_stage_ms.items():
            out[k] = f"{v:.2f}"
        return out


def _same_intrinsics(a: Intrinsics, b: Intrinsics) -> bool:
    return (a.width, a.height) == (b.width, b.height) and np.array_equal(a.K, b.K) and np.array_equal(a.D, b.D)
