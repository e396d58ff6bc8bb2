"""ROS-free multi-camera capture: one thread per device, grab-all-then-retrieve sets, retry with back-off.

:class:`MultiCapture.capture` asks every connected camera to ``grab()`` at once, waits (bounded by a timeout) for
the grabs, takes ONE stamp for the set, then asks them to ``retrieve()``.  Each device lives in its own
:class:`CameraWorker` thread, so a device that blocks, fails or disconnects delays nobody: it is left out of the
set, released, and reopened with exponential back-off while the others keep delivering.  :meth:`status` gives
per-camera health for ``/diagnostics``.

Devices are created by a factory (``OpenCVDevice`` by default: ``cv2.VideoCapture`` for device indices, files and
URLs); tests pass a fake with the same four methods.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import cv2
import numpy as np
from numpy.typing import NDArray

from .config import CameraSource
from .errors import CaptureError

Frame = NDArray[np.uint8]


class CaptureDevice(Protocol):
    """What a capture device must offer (the subset of cv2.VideoCapture the workers use)."""

    def grab(self) -> bool: ...

    def retrieve(self) -> tuple[bool, Any]: ...

    def release(self) -> None: ...

    def describe(self) -> dict[str, str]: ...


class OpenCVDevice:
    """cv2.VideoCapture wrapper: opens, requests size/fps/exposure, rewinds video files at their end."""

    def __init__(self, source: CameraSource, loop_video: bool = True) -> None:
        self.source = source
        self.loop_video = loop_video
        self._cap = cv2.VideoCapture(source.device)
        if not self._cap.isOpened():
            self._cap.release()
            raise CaptureError(f"{source.name}: cannot open {'video file' if source.is_file else 'device'} "
                               f"{source.device!r}")
        self.applied: dict[str, str] = {}
        if not source.is_file:
            self._request(cv2.CAP_PROP_FRAME_WIDTH, source.width, "width")
            self._request(cv2.CAP_PROP_FRAME_HEIGHT, source.height, "height")
            if source.fps is not None:
                self._request(cv2.CAP_PROP_FPS, source.fps, "fps")
            if source.exposure is not None:
                self._cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, 1)
                self._request(cv2.CAP_PROP_EXPOSURE, source.exposure, "exposure")

    def _request(self, prop: int, value: float, name: str) -> None:
        accepted = bool(self._cap.set(prop, float(value)))
        actual = self._cap.get(prop)
        self.applied[name] = f"requested {value:g}, device reports {actual:g}" + ("" if accepted else " (refused)")

    def grab(self) -> bool:
        """Latch a frame; at the end of a looping video file, rewind once and grab again."""
        if self._cap.grab():
            return True
        if self.source.is_file and self.loop_video:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            return bool(self._cap.grab())
        return False

    def retrieve(self) -> tuple[bool, Any]:
        """Decode the latched frame."""
        return self._cap.retrieve()

    def release(self) -> None:
        """Close the device."""
        self._cap.release()

    def describe(self) -> dict[str, str]:
        """Capture properties as requested and as reported by the backend (for diagnostics)."""
        return dict(self.applied, backend=str(self._cap.getBackendName()))


DeviceFactory = Callable[[CameraSource], CaptureDevice]


def convert_frame(frame: Any, encoding: str) -> Frame:
    """A captured frame as a contiguous uint8 mono8 (H, W) or bgr8 (H, W, 3) array."""
    a = np.asarray(frame)
    if a.dtype != np.uint8:
        raise CaptureError(f"frame has dtype {a.dtype}, expected uint8")
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if encoding == "mono8":
        if a.ndim == 3:
            a = cv2.cvtColor(a, cv2.COLOR_BGRA2GRAY if a.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    elif encoding == "bgr8":
        if a.ndim == 2:
            a = cv2.cvtColor(a, cv2.COLOR_GRAY2BGR)
        elif a.shape[2] == 4:
            a = cv2.cvtColor(a, cv2.COLOR_BGRA2BGR)
    else:
        raise CaptureError(f"unsupported encoding {encoding!r}")
    return np.ascontiguousarray(a)


@dataclass
class CameraStatus:
    """Health of one camera for diagnostics."""

    name: str
    source: str
    state: str
    frames: int
    failures: int
    consecutive_failures: int
    last_error: str
    retry_in_s: float
    properties: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True while the device is connected and its last frame was good."""
        return self.state == "streaming" and self.consecutive_failures == 0


class CameraWorker(threading.Thread):
    """Owns one device: opens it (with back-off on failure), grabs and retrieves on request."""

    def __init__(self, source: CameraSource, factory: DeviceFactory, encoding: str, retry_initial_s: float,
                 retry_max_s: float) -> None:
        super().__init__(name=f"capture-{source.name}", daemon=True)
        self.source = source
        self._factory = factory
        self._encoding = encoding
        self._retry_initial = retry_initial_s
        self._retry_max = retry_max_s
        self._cv = threading.Condition()
        self._halt = False
        self._dev: CaptureDevice | None = None
        self._cmd: tuple[str, int] | None = None
        self._busy = False
        self._grabbed: dict[int, bool] = {}
        self._frames: dict[int, Frame | None] = {}
        self.state = "connecting"
        self.frames = 0
        self.failures = 0
        self.consecutive = 0
        self.last_error = ""
        self._retry_at = 0.0
        self._props: dict[str, str] = {}

    # -- called from the coordinator thread
    @property
    def ready(self) -> bool:
        """Connected and idle: it can take part in the next set."""
        with self._cv:
            return self._dev is not None and not self._busy and self._cmd is None

    def request(self, op: str, gen: int) -> None:
        """Ask the worker to ``grab`` or ``retrieve`` for set ``gen``."""
        with self._cv:
            if op == "grab":
                self._grabbed.clear()
                self._frames.clear()
            self._cmd = (op, gen)
            self._cv.notify_all()

    def wait_grab(self, gen: int, deadline: float) -> bool | None:
        """Grab result for set ``gen`` (None: not done by ``deadline``, monotonic seconds)."""
        with self._cv:
            while gen not in self._grabbed:
                left = deadline - time.monotonic()
                if left <= 0 or self._halt:
                    return None
                self._cv.wait(left)
            return self._grabbed.pop(gen)

    def wait_frame(self, gen: int, deadline: float) -> tuple[bool, Frame | None]:
        """(done, frame) of set ``gen``; frame None when retrieve failed."""
        with self._cv:
            while gen not in self._frames:
                left = deadline - time.monotonic()
                if left <= 0 or self._halt:
                    return False, None
                self._cv.wait(left)
            return True, self._frames.pop(gen)

    def stop(self) -> None:
        """Ask the thread to end and release its device."""
        with self._cv:
            self._halt = True
            self._cv.notify_all()

    def status(self) -> CameraStatus:
        """Snapshot for diagnostics."""
        with self._cv:
            retry = max(0.0, self._retry_at - time.monotonic()) if self._dev is None else 0.0
            return CameraStatus(self.source.name, str(self.source.device), self.state, self.frames, self.failures,
                                self.consecutive, self.last_error, retry, dict(self._props))

    # -- worker thread
    def _fail(self, message: str) -> None:
        """Record a failure, drop the device and schedule a reopen with exponential back-off."""
        dev = self._dev
        with self._cv:
            self._dev = None
            self.failures += 1
            self.consecutive += 1
            self.last_error = message
            delay = min(self._retry_max, self._retry_initial * 2.0 ** (self.consecutive - 1))
            self._retry_at = time.monotonic() + delay
            self.state = "retrying"
        if dev is not None:
            try:
                dev.release()
            except Exception:  # noqa: BLE001 - a broken device may fail to close; it is dropped either way
                pass

    def _open(self) -> None:
        try:
            dev = self._factory(self.source)
        except Exception as exc:  # noqa: BLE001 - any backend failure is reported, then retried
            self._fail(f"open failed: {exc}")
            return
        props = {}
        try:
            props = dict(dev.describe())
        except Exception:  # noqa: BLE001 - optional information
            pass
        with self._cv:
            self._dev = dev
            self._props = props
            self.state = "streaming"

    def run(self) -> None:
        """Open / reopen the device, then serve grab and retrieve requests until stopped."""
        while True:
            with self._cv:
                if self._halt:
                    break
                dev = self._dev
                wait = self._retry_at - time.monotonic()
            if dev is None:
                if wait > 0:
                    with self._cv:
                        self._cv.wait_for(lambda: self._halt, timeout=wait)
                    continue
                self._open()
                continue
            with self._cv:
                self._cv.wait_for(lambda: self._halt or self._cmd is not None, timeout=0.5)
                if self._halt:
                    break
                if self._cmd is None:
                    continue
                op, gen = self._cmd
                self._cmd = None
                self._busy = True
            try:
                if op == "grab":
                    ok = self._grab(dev)
                    with self._cv:
                        self._grabbed[gen] = ok
                else:
                    frame = self._retrieve(dev)
                    with self._cv:
                        self._frames[gen] = frame
            finally:
                with self._cv:
                    self._busy = False
                    self._cv.notify_all()
        with self._cv:
            dev, self._dev = self._dev, None
            self.state = "stopped"
        if dev is not None:
            dev.release()

    def _grab(self, dev: CaptureDevice) -> bool:
        try:
            ok = bool(dev.grab())
        except Exception as exc:  # noqa: BLE001
            self._fail(f"grab raised: {exc}")
            return False
        if not ok:
            self._fail("grab failed (device disconnected or end of stream)")
        return ok

    def _retrieve(self, dev: CaptureDevice) -> Frame | None:
        try:
            ok, frame = dev.retrieve()
        except Exception as exc:  # noqa: BLE001
            self._fail(f"retrieve raised: {exc}")
            return None
        if not ok or frame is None:
            self._fail("retrieve failed")
            return None
        try:
            img = convert_frame(frame, self._encoding)
        except CaptureError as exc:
            with self._cv:
                self.failures += 1
                self.consecutive += 1
                self.last_error = str(exc)
            return None
        h, w = img.shape[:2]
        if (w, h) != (self.source.width, self.source.height):
            with self._cv:
                self.failures += 1
                self.consecutive += 1
                self.last_error = (f"frame is {w}x{h} but the rig calibration is for "
                                   f"{self.source.width}x{self.source.height}; frame dropped")
            return None
        with self._cv:
            self.frames += 1
            self.consecutive = 0
            self.last_error = ""
        return img


@dataclass
class CaptureSet:
    """One synchronized set: a single stamp (ns) and the frames of the cameras that delivered, by camera index."""

    stamp_ns: int
    frames: dict[int, Frame]
    missing: dict[int, str]


class MultiCapture:
    """Coordinates one :class:`CameraWorker` per camera; see the module docstring."""

    def __init__(self, sources: tuple[CameraSource, ...] | list[CameraSource], factory: DeviceFactory | None = None,
                 encoding: str = "bgr8", grab_timeout_s: float = 0.5, retry_initial_s: float = 0.5,
                 retry_max_s: float = 10.0, loop_video: bool = True,
                 clock_ns: Callable[[], int] = time.time_ns) -> None:
        if not sources:
            raise CaptureError("MultiCapture needs at least one camera source")
        fac = factory if factory is not None else (lambda s: OpenCVDevice(s, loop_video))
        self.sources = tuple(sources)
        self.grab_timeout_s = grab_timeout_s
        self._clock = clock_ns
        self._gen = 0
        self.workers = [CameraWorker(s, fac, encoding, retry_initial_s, retry_max_s) for s in self.sources]
        for w in self.workers:
            w.start()

    def wait_connected(self, timeout: float) -> bool:
        """Wait until every camera is connected (True) or ``timeout`` seconds pass (False)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if all(w.ready for w in self.workers):
                return True
            time.sleep(0.01)
        return all(w.ready for w in self.workers)

    def capture(self) -> CaptureSet:
        """Grab on every ready camera, stamp once, then retrieve; cameras that fail or lag are left out."""
        self._gen += 1
        gen = self._gen
        missing: dict[int, str] = {}
        asked = []
        for w in self.workers:
            if w.ready:
                w.request("grab", gen)
                asked.append(w)
            else:
                st = w.status()
                missing[w.source.index] = ("busy: its previous grab or retrieve is still running"
                                           if st.state == "streaming" else f"{st.state}: {st.last_error}")
        deadline = time.monotonic() + self.grab_timeout_s
        grabbed = []
        for w in asked:
            ok = w.wait_grab(gen, deadline)
            if ok:
                grabbed.append(w)
            else:
                missing[w.source.index] = "grab timed out" if ok is None else (w.status().last_error or "grab failed")
        stamp = int(self._clock())
        for w in grabbed:
            w.request("retrieve", gen)
        frames: dict[int, Frame] = {}
        deadline = time.monotonic() + self.grab_timeout_s
        for w in grabbed:
            done, frame = w.wait_frame(gen, deadline)
            if frame is not None:
                frames[w.source.index] = frame
            else:
                missing[w.source.index] = "retrieve timed out" if not done else (w.status().last_error or
                                                                                 "retrieve failed")
        return CaptureSet(stamp, frames, missing)

    def status(self) -> list[CameraStatus]:
        """Health of every camera, in rig order."""
        return [w.status() for w in self.workers]

    def close(self, timeout: float = 2.0) -> None:
        """Stop every worker and release the devices (a worker stuck inside a device call is abandoned)."""
        for w in self.workers:
            w.stop()
        for w in self.workers:
            w.join(timeout)
