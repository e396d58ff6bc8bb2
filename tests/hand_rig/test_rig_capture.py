"""ROS-free capture core: grab-then-retrieve sets, failures, back-off, blocking devices, video files, config."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import ClassVar

import cv2
import numpy as np
import pytest
import yaml

from hand_msgs_py.camera import rig_to_dict
from hand_rig.capture import MultiCapture, OpenCVDevice, convert_frame
from hand_rig.config import CameraNodeConfig, CameraSource, sources_from_rig_dict
from hand_rig.errors import CaptureConfigError, CaptureError
from hand_rig.render import ring_rig

W, H = 64, 48


class FakeDevice:
    """A capture device whose frames carry (camera, frame counter); it can fail, hang or refuse to open."""

    log: ClassVar[list[tuple[str, int, str, float]]] = []

    def __init__(self, src: CameraSource, plan: dict) -> None:
        self.src = src
        self.plan = plan
        self.n = 0
        if plan.get("open_fail", 0) > 0:
            plan["open_fail"] -= 1
            raise CaptureError(f"{src.name}: no such device")
        plan["opens"] = plan.get("opens", 0) + 1

    def grab(self) -> bool:
        FakeDevice.log.append((self.src.name, self.n, "grab", time.monotonic()))
        if self.plan.get("hang"):
            self.plan["hang_event"].wait(5.0)
        if self.n == self.plan.get("fail_at", -1):
            self.plan["fail_at"] = -1
            return False
        self.n += 1
        return True

    def retrieve(self) -> tuple[bool, np.ndarray]:
        FakeDevice.log.append((self.src.name, self.n, "retrieve", time.monotonic()))
        img = np.full((H, W, 3), self.n % 256, np.uint8)
        img[0, 0] = self.src.index
        return True, img

    def release(self) -> None:
        pass

    def describe(self) -> dict[str, str]:
        return {"fake": "yes"}


def _sources(n: int) -> list[CameraSource]:
    return [CameraSource(i, f"cam{i}", i, W, H) for i in range(n)]


def _multi(plans: list[dict], **kw) -> MultiCapture:
    srcs = _sources(len(plans))
    kw.setdefault("retry_initial_s", 0.05)
    kw.setdefault("retry_max_s", 0.4)
    return MultiCapture(srcs, lambda s: FakeDevice(s, plans[s.index]), **kw)


def test_sets_are_grabbed_then_retrieved_with_one_stamp() -> None:
    FakeDevice.log = []
    ticks = iter(range(1000, 10**6, 1000))
    cap = _multi([{}, {}, {}], encoding="mono8", clock_ns=lambda: next(ticks))
    try:
        assert cap.wait_connected(5.0)
        sets = [cap.capture() for _ in range(5)]
    finally:
        cap.close()
    for k, s in enumerate(sets):
        assert sorted(s.frames) == [0, 1, 2] and not s.missing
        assert s.stamp_ns == 1000 * (k + 1)
        for f in s.frames.values():
            assert f.shape == (H, W) and f.dtype == np.uint8
    assert [int(sets[-1].frames[i][1, 1]) for i in range(3)] == [5, 5, 5]
    # Within each set every grab happens before any retrieve.
    for k in range(5):
        ev = [e for e in FakeDevice.log if (e[2] == "grab" and e[1] == k) or (e[2] == "retrieve" and e[1] == k + 1)]
        last_grab = max(e[3] for e in ev if e[2] == "grab")
        first_retrieve = min(e[3] for e in ev if e[2] == "retrieve")
        assert last_grab <= first_retrieve


def test_failed_device_is_retried_with_backoff_without_blocking_others() -> None:
    plans = [{}, {"fail_at": 2, "open_fail": 0}, {}]
    cap = _multi(plans, retry_initial_s=0.2, retry_max_s=1.0)
    try:
        assert cap.wait_connected(5.0)
        got = [cap.capture() for _ in range(3)]
        assert 1 in got[2].missing and "grab failed" in got[2].missing[1]
        assert sorted(got[2].frames) == [0, 2]
        plans[1]["open_fail"] = 2  # the next two reopen attempts fail: back-off 0.2 s, 0.4 s, 0.8 s
        st = cap.status()[1]
        assert st.state == "retrying" and st.failures == 1 and 0.0 < st.retry_in_s <= 0.2
        t0 = time.monotonic()
        while time.monotonic() - t0 < 5.0:
            s = cap.capture()
            assert {0, 2} <= set(s.frames)
            if 1 in s.frames:
                break
            time.sleep(0.02)
        waited = time.monotonic() - t0
    finally:
        cap.close()
    assert 1 in s.frames, "camera 1 never came back"
    assert 0.2 + 0.4 + 0.8 - 0.1 <= waited < 4.0  # three back-off intervals elapsed before the reopen succeeded
    st = cap.status()[1]
    assert st.failures == 3 and plans[1]["opens"] == 2


def test_hanging_device_does_not_block_the_set() -> None:
    hang = threading.Event()
    plans = [{}, {"hang": True, "hang_event": hang}]
    cap = _multi(plans, grab_timeout_s=0.2)
    try:
        assert cap.wait_connected(5.0)
        t0 = time.monotonic()
        s = cap.capture()
        assert time.monotonic() - t0 < 1.0
        assert sorted(s.frames) == [0] and s.missing[1] == "grab timed out"
        s2 = cap.capture()
        assert sorted(s2.frames) == [0] and "busy" in s2.missing[1]
    finally:
        hang.set()
        cap.close()


def test_wrong_frame_size_is_rejected_and_reported() -> None:
    srcs = [CameraSource(0, "cam0", 0, W + 2, H)]
    cap = MultiCapture(srcs, lambda s: FakeDevice(s, {}))
    try:
        assert cap.wait_connected(5.0)
        s = cap.capture()
        st = cap.status()[0]
    finally:
        cap.close()
    assert not s.frames and "rig calibration is for 66x48" in s.missing[0]
    assert st.state == "streaming" and not st.ok and "frame dropped" in st.last_error


def test_convert_frame() -> None:
    bgr = np.zeros((4, 5, 3), np.uint8)
    bgr[..., 2] = 255
    assert convert_frame(bgr, "mono8").shape == (4, 5)
    assert convert_frame(bgr[..., 0], "bgr8").shape == (4, 5, 3)
    with pytest.raises(CaptureError, match="dtype"):
        convert_frame(np.zeros((4, 5), np.float32), "mono8")


def write_video(path: Path, n: int, w: int = W, h: int = H) -> Path:
    """A small MJPG .avi whose frame k has gray level 20 * k."""
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (w, h))
    assert vw.isOpened()
    for k in range(n):
        vw.write(np.full((h, w, 3), 20 * k, np.uint8))
    vw.release()
    return path


def test_video_file_device_loops(tmp_path: Path) -> None:
    src = CameraSource(0, "cam0", str(write_video(tmp_path / "a.avi", 3)), W, H)
    dev = OpenCVDevice(src, loop_video=True)
    levels = []
    for _ in range(7):
        assert dev.grab()
        _ok, f = dev.retrieve()
        levels.append(int(np.median(f)))
    dev.release()
    assert [round(v / 20) for v in levels] == [0, 1, 2, 0, 1, 2, 0]
    once = OpenCVDevice(src, loop_video=False)
    assert [once.grab() for _ in range(4)] == [True, True, True, False]
    once.release()
    bad = tmp_path / "bad.avi"
    bad.write_bytes(b"not a video")
    with pytest.raises(CaptureError, match="cannot open video file"):
        OpenCVDevice(CameraSource(0, "cam0", str(bad), W, H))


def _rig_dict(n: int, extras: list[dict]) -> dict:
    rig = ring_rig(n, width=W, height=H)
    return rig_to_dict(rig, extras)


def test_config_from_rig_yaml(tmp_path: Path) -> None:
    write_video(tmp_path / "v.avi", 2)
    data = _rig_dict(2, [{"device": 0, "exposure": -5, "fps": 30}, {"device": "v.avi"}])
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(data))
    rig, srcs = CameraNodeConfig(str(path)).load_sources()
    assert len(rig) == 2 and srcs[0].device == 0 and srcs[0].exposure == -5.0 and srcs[0].fps == 30.0
    assert srcs[1].device == str(tmp_path / "v.avi") and srcs[1].is_file
    assert (srcs[1].width, srcs[1].height) == (W, H)


@pytest.mark.parametrize("extras, needle", [
    ([{}, {"device": 1}], r"cameras\[0\] \(cam0\): missing 'device'"),
    ([{"device": "missing.avi"}, {"device": 1}], "video file .*missing.avi does not exist"),
    ([{"device": -1}, {"device": 1}], "device index must be >= 0"),
    ([{"device": 0, "fps": 0}, {"device": 1}], "'fps' must be positive"),
    ([{"device": 0, "exposure": "dark"}, {"device": 1}], "'exposure' must be a number"),
])
def test_config_errors(tmp_path: Path, extras: list[dict], needle: str) -> None:
    with pytest.raises(CaptureConfigError, match=needle):
        sources_from_rig_dict(_rig_dict(2, extras), tmp_path, "rig.yaml")


def test_node_config_errors(tmp_path: Path) -> None:
    with pytest.raises(CaptureConfigError, match="'rig'"):
        CameraNodeConfig("")
    with pytest.raises(CaptureConfigError, match="encoding"):
        CameraNodeConfig("r.yaml", encoding="rgb16")
    with pytest.raises(CaptureConfigError, match="retry_max_s"):
        CameraNodeConfig("r.yaml", retry_initial_s=2.0, retry_max_s=1.0)
    with pytest.raises(CaptureConfigError, match="does not exist"):
        CameraNodeConfig(str(tmp_path / "none.yaml")).load_sources()
