"""The carver's ROS-free core, shared by the node and ``hand-carve``: calibration state, input validation,
silhouette extraction and carving of one synchronized capture set, with counters for diagnostics.

Every unusable input raises :class:`~hand_carver.errors.FrameError` with a short ``reason`` key (see
:data:`DROP_REASONS`); the front door counts it, warns (throttled) and carries on.  A set is carved only when
every camera's frame passed, so no cloud ever comes from an inconsistent set.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.camera import Camera, Intrinsics, Rig
from hand_msgs_py.contract import camera_name
from hand_msgs_py.convert import IMAGE_ENCODINGS, image_to_numpy
from hand_msgs_py.errors import ConversionError
from hand_msgs_py.rig_assembly import CalibrationMessageError, RigAssembler
from hand_msgs_py.voxels import VoxelCloud

from .config import CarverConfig
from .errors import CarveInputError, FrameError, SilhouetteError
from .octree import Carver, CarveResult, surface_mask
from .silhouette import SilhouetteExtractor
from .transport import decode_frame

#: Why a capture set (or one frame) was dropped; the keys of the ``dropped.*`` diagnostics.
DROP_REASONS = (
    "no_camera_info", "bad_camera_info", "no_pose", "bad_pose", "bad_encoding", "bad_step", "bad_compressed",
    "size_mismatch",
    "background_learning", "bad_silhouette", "empty_silhouette", "full_silhouette", "carve_error",
)


@dataclass
class SetResult:
    """One carved capture set."""

    stamp_ns: int
    carve: CarveResult
    surface: NDArray[np.float32] | None
    stage_ms: dict[str, float] = field(default_factory=dict)

    @property
    def cloud(self) -> VoxelCloud:
        """The carved voxels (one leaf size): what ``/hand/voxels`` carries."""
        return self.carve.cloud


def frame_encoding(msg: Any) -> str:
    """The pixel encoding of a frame: a sensor_msgs/Image's ``encoding``; a CompressedImage carries mono8."""
    return "mono8" if is_compressed(msg) else str(msg.encoding)


def is_compressed(msg: Any) -> bool:
    """Whether a frame is a sensor_msgs/CompressedImage (it has ``format`` and no ``encoding``)."""
    return hasattr(msg, "format") and not hasattr(msg, "encoding")


def decode_image(msg: Any, intr: Intrinsics | None, cam: int) -> NDArray:
    """Validate and decode one sensor_msgs/Image or CompressedImage (:mod:`hand_carver.transport`) against its
    camera's intrinsics; FrameError says what is wrong."""
    img: NDArray
    if is_compressed(msg):
        img = decode_frame(msg, cam)
        if intr is not None and (img.shape[1], img.shape[0]) != (intr.width, intr.height):
            raise FrameError("size_mismatch", f"cam{cam}: compressed image is {img.shape[1]}x{img.shape[0]} but "
                                              f"its CameraInfo says {intr.width}x{intr.height}")
        return img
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
    """Calibration (a fixed rig, or camera_info/pose messages through a :class:`RigAssembler`), the silhouette
    extractors and the carver."""

    def __init__(self, config: CarverConfig, rig: Rig | None = None) -> None:
        self.config = config
        n = config.num_cameras
        if rig is not None and len(rig) != n:
            raise CarveInputError(f"rig has {len(rig)} cameras but num_cameras is {n}")
        self.rig = rig
        self.assembler = RigAssembler(n)
        """The cameras assembled from the calibration topics (unused with a fixed ``rig``)."""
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
        """Take a sensor_msgs/CameraInfo for ``cam`` (ignored with a fixed rig); FrameError if unusable."""
        if self.rig is None:
            with _as_frame_error():
                self.assembler.set_camera_info(cam, msg)

    def set_pose(self, cam: int, msg: Any) -> None:
        """Take a geometry_msgs/TransformStamped world -> cam{i}_optical (ignored with a fixed rig)."""
        if self.rig is None:
            with _as_frame_error():
                self.assembler.set_pose(cam, msg)

    def cameras(self) -> list[Camera]:
        """The calibrated cameras, or FrameError naming the first camera that lacks calibration."""
        if self.rig is not None:
            return list(self.rig.cameras)
        with _as_frame_error():
            return self.assembler.cameras()

    # ----------------------------------------------------------------------------------------------- processing

    @property
    def held(self) -> int:
        """Sets held back until calibration is complete."""
        return len(self._deferred)

    def submit(self, stamp_ns: int, images: Sequence[Any], now: float) -> list[tuple[int, SetResult | FrameError]]:
        """Process a set, or hold it while calibration has not arrived yet (camera_info and images race on
        separate topics, so the first sets of a replay often beat their CameraInfo).  Held sets are retried by
        :meth:`retry` and given up by :meth:`expire`; returns the outcomes available now, oldest first."""
        if self._deferred or not self._calibrated():
            missing = self._missing_calibration()
            if missing is not None and len(self._deferred) < self.config.sync.queue_size:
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
            if now - t > self.config.sync.timeout:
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
                s = self.extractors[i].extract(img, frame_encoding(msg))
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
        for key, ms in self.last_stage_ms.items():
            out[key] = f"{ms:.2f}"
        return out



@contextmanager
def _as_frame_error() -> Iterator[None]:
    """Re-raise the rig assembler's refusals as the carver's FrameError (same reason key and message)."""
    try:
        yield
    except CalibrationMessageError as exc:
        raise FrameError(exc.reason, str(exc)) from exc
