"""The camera node fed by video files: stamped sets the carver accepts, poses latched, failures on /diagnostics."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TransformStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosutil import spin_until, wait_matched
from sensor_msgs.msg import CameraInfo, Image

from hand_carver.config import CarverConfig
from hand_carver.core import CarverCore, decode_image
from hand_carver.sync import StampSynchronizer
from hand_msgs_py.camera import rig_to_dict
from hand_msgs_py.contract import camera_info_topic, camera_pose_topic, image_topic
from hand_msgs_py.convert import stamp_to_ns, transform_to_matrix
from hand_msgs_py.qos import latched_qos, reliable_qos
from hand_rig.node import CameraNode
from hand_rig.render import ring_rig

W, H = 64, 48
pytestmark = pytest.mark.node


def _video(path: Path, n: int) -> str:
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (W, H))
    for k in range(n):
        vw.write(np.full((H, W, 3), 30 * k, np.uint8))
    vw.release()
    return path.name


def _rig_yaml(tmp_path: Path, devices: list[str]):
    rig = ring_rig(len(devices), width=W, height=H)
    p = tmp_path / "rig.yaml"
    p.write_text(yaml.safe_dump(rig_to_dict(rig, [{"device": d} for d in devices])))
    return rig, p


def _node(ctx, rig_path: Path, ns: str, **params) -> CameraNode:
    overrides = [Parameter("rig", value=str(rig_path)), Parameter("namespace", value=ns),
                 Parameter("rate_hz", value=20.0), Parameter("diagnostics_period_s", value=0.2)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return CameraNode(context=ctx, parameter_overrides=overrides)


def test_video_sets_are_accepted_by_the_carver(rclpy_context, tmp_path: Path) -> None:
    ctx = rclpy_context
    devices = [_video(tmp_path / f"v{i}.avi", 4) for i in range(3)]
    rig, rig_path = _rig_yaml(tmp_path, devices)
    ns = "/rigtest_ok"
    ex = SingleThreadedExecutor(context=ctx)
    node = _node(ctx, rig_path, ns, encoding="mono8")
    listener = Node("rig_listener", context=ctx)
    ex.add_node(node)
    ex.add_node(listener)
    core = CarverCore(CarverConfig(num_cameras=3, namespace=ns))
    sets: list[tuple[int, list[Image]]] = []
    sync = StampSynchronizer(3, lambda stamp, items: sets.append((stamp, items)), mode="exact")
    infos: dict[int, CameraInfo] = {}
    poses: dict[int, TransformStamped] = {}
    diags: list[DiagnosticArray] = []
    subs = []
    for i in range(3):
        subs.append(listener.create_subscription(Image, image_topic(i, ns),
                                                 lambda m, i=i: sync.add(i, stamp_to_ns(m.header.stamp), m),
                                                 reliable_qos(50)))
        subs.append(listener.create_subscription(CameraInfo, camera_info_topic(i, ns),
                                                 lambda m, i=i: infos.__setitem__(i, m), reliable_qos(50)))
        subs.append(listener.create_subscription(TransformStamped, camera_pose_topic(i, ns),
                                                 lambda m, i=i: poses.__setitem__(i, m), latched_qos()))
    listener.create_subscription(DiagnosticArray, "/diagnostics", diags.append, reliable_qos())
    try:
        for s in subs:
            wait_matched(ex, s)
        assert spin_until(ex, lambda: len(sets) >= 6 and len(poses) == 3 and len(diags) >= 2, timeout=20.0)
        for i in range(3):
            core.set_camera_info(i, infos[i])
            core.set_pose(i, poses[i])
            np.testing.assert_allclose(transform_to_matrix(poses[i]), rig[i].T_world_cam, atol=1e-9)
        cams = core.cameras()
        for stamp, imgs in sets:
            assert len({stamp_to_ns(m.header.stamp) for m in imgs}) == 1 and stamp_to_ns(imgs[0].header.stamp) == stamp
            for i, m in enumerate(imgs):
                assert m.encoding == "mono8" and m.header.frame_id == f"cam{i}_optical"
                img = decode_image(m, cams[i].intrinsics, i)
                assert img.shape == (H, W)
        stamps = [s for s, _ in sets]
        assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
        assert sync.counts["sets_out"] == len(sets)
        last = diags[-1]
        cams_st = [s for s in last.status if s.name.startswith("hand_rig camera: cam")]
        assert len(cams_st) == 3 and all(s.level == DiagnosticStatus.OK for s in cams_st)
    finally:
        ex.shutdown()
        listener.destroy_node()
        node.destroy_node()


def test_broken_device_reported_others_keep_publishing(rclpy_context, tmp_path: Path) -> None:
    ctx = rclpy_context
    good = [_video(tmp_path / f"v{i}.avi", 3) for i in range(2)]
    (tmp_path / "broken.avi").write_bytes(b"\x00" * 64)
    _rig, rig_path = _rig_yaml(tmp_path, [good[0], "broken.avi", good[1]])
    ns = "/rigtest_broken"
    ex = SingleThreadedExecutor(context=ctx)
    node = _node(ctx, rig_path, ns, retry_initial_s=0.1, retry_max_s=0.4)
    listener = Node("rig_listener2", context=ctx)
    ex.add_node(node)
    ex.add_node(listener)
    got: dict[int, int] = {0: 0, 1: 0, 2: 0}
    diags: list[DiagnosticArray] = []
    subs = [listener.create_subscription(Image, image_topic(i, ns),
                                         lambda m, i=i: got.__setitem__(i, got[i] + 1), reliable_qos(50))
            for i in range(3)]
    listener.create_subscription(DiagnosticArray, "/diagnostics", diags.append, reliable_qos())
    try:
        for s in subs:
            wait_matched(ex, s)

        def cam1_error() -> bool:
            if not diags:
                return False
            st = {s.name: s for s in diags[-1].status}
            s1 = st.get("hand_rig camera: cam1")
            return s1 is not None and s1.level == DiagnosticStatus.ERROR and \
                int({kv.key: kv.value for kv in s1.values}["failures"]) >= 2

        assert spin_until(ex, lambda: got[0] >= 5 and got[2] >= 5 and cam1_error(), timeout=20.0)
        assert got[1] == 0
        s1 = {s.name: s for s in diags[-1].status}["hand_rig camera: cam1"]
        assert "cannot open video file" in s1.message and s1.hardware_id.endswith("broken.avi")
        assert {s.name: s for s in diags[-1].status}["hand_rig camera: cam0"].level == DiagnosticStatus.OK
        assert node.incomplete_sets >= 1
    finally:
        ex.shutdown()
        listener.destroy_node()
        node.destroy_node()
