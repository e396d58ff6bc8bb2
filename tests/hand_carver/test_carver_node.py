"""The carver node over real rclpy topics: clouds with the set's stamp and world frame; bad input is counted."""

from __future__ import annotations

import numpy as np
import pytest
from carver_testutil import N_CAM, PARAMS, image_msgs, info_msgs, pose_msgs, small_rig
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TransformStamped
from rclpy.executors import SingleThreadedExecutor
from rosutil import spin_until, wait_matched
from sensor_msgs.msg import CameraInfo, Image, PointCloud2

from hand_carver.node import make_node
from hand_msgs_py.convert import numpy_to_image, pointcloud2_to_voxels, stamp_to_ns
from hand_msgs_py.qos import latched_qos, reliable_qos

pytestmark = pytest.mark.node
NS = "/t_carver"


def _setup(ctx, extra=None, send_pose=range(N_CAM)):
    params = {**PARAMS, "namespace": NS, "diagnostics_period_s": 0.2, "publish_surface": True, **(extra or {})}
    ns = params["namespace"]
    node = make_node(params, context=ctx)
    feeder = __import__("rclpy").create_node("carver_feeder", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(feeder)
    cams = small_rig()
    img_pubs = [feeder.create_publisher(Image, f"{ns}/cam{i}/image_raw", reliable_qos(20)) for i in range(N_CAM)]
    info_pubs = [feeder.create_publisher(CameraInfo, f"{ns}/cam{i}/camera_info", reliable_qos()) for i in range(N_CAM)]
    pose_pubs = [feeder.create_publisher(TransformStamped, f"{ns}/cam{i}/pose", latched_qos()) for i in range(N_CAM)]
    clouds, surfaces, diags = [], [], []
    feeder.create_subscription(PointCloud2, f"{ns}/voxels", clouds.append, reliable_qos(50))
    feeder.create_subscription(PointCloud2, f"{ns}/voxels_surface", surfaces.append, reliable_qos(50))
    feeder.create_subscription(DiagnosticArray, "/diagnostics", diags.append, reliable_qos(50))
    for i in range(N_CAM):
        if i in send_pose:
            pose_pubs[i].publish(pose_msgs(cams)[i])
    for p in (img_pubs if params.get("image_transport", "raw") == "raw" else []) + info_pubs:
        wait_matched(ex, p)
    for i, m in enumerate(info_msgs(cams)):
        info_pubs[i].publish(m)
    spin_until(ex, lambda: all(x is not None for x in node.core.assembler.intrinsics), 5.0)
    if len(list(send_pose)) == N_CAM:
        assert spin_until(ex, lambda: all(x is not None for x in node.core.assembler.poses), 5.0)
    return node, feeder, ex, cams, img_pubs, clouds, surfaces, diags


def _last_diag(diags):
    for arr in reversed(diags):
        for st in arr.status:
            if st.name == "hand_carver: carver":
                return {kv.key: kv.value for kv in st.values}
    return {}


def test_node_publishes_clouds_with_set_stamp_and_world_frame(rclpy_context):
    node, feeder, ex, cams, pubs, clouds, surfaces, diags = _setup(rclpy_context)
    try:
        stamps = [1_000_000_000 + k * 33_333_333 for k in range(3)]
        for k, stamp in enumerate(stamps):          # lock-step: the next set once the last one was answered
            for i, m in enumerate(image_msgs(cams, stamp, shift=0.01 * k)):
                pubs[i].publish(m)
            assert spin_until(ex, lambda k=k: len(clouds) > k, 15.0), f"got {len(clouds)} clouds"
        assert [stamp_to_ns(c.header.stamp) for c in clouds] == stamps
        assert all(c.header.frame_id == "world" for c in clouds)
        centres, sizes = pointcloud2_to_voxels(clouds[0])
        assert len(centres) > 100 and np.allclose(sizes, 0.004)
        assert spin_until(ex, lambda: len(surfaces) >= 3, 5.0)
        assert 0 < surfaces[0].width < clouds[0].width
        assert spin_until(ex, lambda: _last_diag(diags).get("sets_out") == "3", 5.0)
    finally:
        node.destroy_node()
        feeder.destroy_node()


def test_node_busy_carves_the_newest_set_and_counts_the_stale(rclpy_context):
    """A burst of sets published at once: the carver works on the newest complete set and drops (counts) what went
    stale meanwhile instead of queueing it; the last set is always carved."""
    node, feeder, ex, cams, pubs, clouds, _surfaces, diags = _setup(rclpy_context)
    try:
        stamps = [2_000_000_000 + k * 33_333_333 for k in range(8)]
        msgs = [image_msgs(cams, s, shift=0.002 * k) for k, s in enumerate(stamps)]
        for imgs in msgs:
            for i, m in enumerate(imgs):
                pubs[i].publish(m)
        assert spin_until(ex, lambda: bool(clouds) and stamp_to_ns(clouds[-1].header.stamp) == stamps[-1], 15.0)
        got = [stamp_to_ns(c.header.stamp) for c in clouds]
        assert got == sorted(got) and set(got) <= set(stamps)
        def accounted() -> bool:
            d = _last_diag(diags)
            return int(d.get("stale_dropped", -1)) + int(d.get("sets_out", -1)) == len(stamps)

        assert spin_until(ex, accounted, 5.0)                         # every set carved or counted stale
        d = _last_diag(diags)
        assert node.worker.handled == int(d["sets_out"]) >= len(got) and float(d["processing_ms"]) > 0
    finally:
        node.destroy_node()
        feeder.destroy_node()


def test_node_reports_a_camera_that_stops(rclpy_context):
    """cam2 stops sending mid-run: the carver names it in /diagnostics (WARN) and carves nothing from the
    incomplete sets (they time out, counted) instead of holding a queue of them."""
    node, feeder, ex, cams, pubs, clouds, _surfaces, diags = _setup(rclpy_context, {"sync.timeout": 0.3})
    try:
        for k in range(2):
            for i, m in enumerate(image_msgs(cams, 3_000_000_000 + k * 33_333_333)):
                pubs[i].publish(m)
            assert spin_until(ex, lambda k=k: len(clouds) > k, 10.0)
        t_end = __import__("time").monotonic() + 1.2
        k = 2
        while __import__("time").monotonic() < t_end:          # ~30 Hz without cam2
            for i, m in enumerate(image_msgs(cams, 3_000_000_000 + k * 33_333_333)):
                if i != 2:
                    pubs[i].publish(m)
            k += 1
            spin_until(ex, lambda: False, 0.033)
        assert spin_until(ex, lambda: _last_diag(diags).get("cameras_silent") == "cam2", 5.0)
        arr = next(a for a in reversed(diags) if a.status[0].name == "hand_carver: carver")
        assert arr.status[0].level == DiagnosticStatus.WARN and "cam2" in arr.status[0].message
        assert len(clouds) == 2
        assert int(_last_diag(diags)["sync.timeout"]) > 0
        assert node.sync.pending <= 0.3 * 30 + 2                   # at most sync.timeout worth of sets pending
        # cam2 comes back: sets are complete again and carved at once
        for i, m in enumerate(image_msgs(cams, 3_000_000_000 + (k + 1) * 33_333_333)):
            pubs[i].publish(m)
        assert spin_until(ex, lambda: len(clouds) == 3, 10.0)
    finally:
        node.destroy_node()
        feeder.destroy_node()


def test_node_drops_bad_set_keeps_running_and_counts(rclpy_context):
    node, feeder, ex, cams, pubs, clouds, _surfaces, diags = _setup(rclpy_context)
    try:
        bad = image_msgs(cams, 2_000_000_000)
        bad[1] = numpy_to_image(np.zeros((60, 80), np.uint8), "mono8", 2_000_000_000, "cam1_optical")
        for i, m in enumerate(bad):
            pubs[i].publish(m)
        assert spin_until(ex, lambda: _last_diag(diags).get("dropped.size_mismatch") == "1", 15.0)
        for i, m in enumerate(image_msgs(cams, 3_000_000_000)):
            pubs[i].publish(m)
        assert spin_until(ex, lambda: len(clouds) >= 1, 15.0)
        assert [stamp_to_ns(c.header.stamp) for c in clouds] == [3_000_000_000]
        assert spin_until(ex, lambda: _last_diag(diags).get("sets_out") == "1", 5.0)
        d = _last_diag(diags)
        assert d["sets_out"] == "1" and d["frames_in"] == str(2 * N_CAM)
    finally:
        node.destroy_node()
        feeder.destroy_node()


def test_node_missing_pose_is_a_counted_drop(rclpy_context):
    node, feeder, ex, cams, pubs, clouds, _surfaces, diags = _setup(rclpy_context, send_pose=range(N_CAM - 1))
    try:
        for i, m in enumerate(image_msgs(cams, 5_000_000_000)):
            pubs[i].publish(m)
        assert spin_until(ex, lambda: _last_diag(diags).get("dropped.no_pose") == "1", 10.0)
        assert clouds == []
    finally:
        node.destroy_node()
        feeder.destroy_node()


def test_node_fed_by_simulator_bag(rclpy_context, repo_root):
    """Frames of a hand_sim bag replayed over topics: one cloud per set, stamped like the images, in world."""
    from hand_msgs_py.bagio import BagReader

    bag = repo_root / "bags" / "user1_motion_a_4cam"
    if not (bag / "metadata.yaml").is_file():
        pytest.skip(f"{bag} not generated (make bags)")
    ctx = rclpy_context
    ns = "/t_carver_bag"
    node = make_node({"num_cameras": 4, "namespace": ns, "image_qos": "reliable"}, context=ctx)
    feeder = __import__("rclpy").create_node("carver_bag_feeder", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(feeder)
    pubs, clouds = {}, []
    feeder.create_subscription(PointCloud2, f"{ns}/voxels", clouds.append, reliable_qos(50))
    types = {"image_raw": (Image, reliable_qos(50)), "camera_info": (CameraInfo, reliable_qos(50)),
             "pose": (TransformStamped, latched_qos())}
    try:
        for i in range(4):
            for kind, (cls, qos) in types.items():
                pubs[f"/hand/cam{i}/{kind}"] = feeder.create_publisher(cls, f"{ns}/cam{i}/{kind}", qos)
        for p in pubs.values():
            wait_matched(ex, p)
        image_stamps = []
        with BagReader(bag) as r:
            for topic, _, _, msg in r.messages(list(pubs)):
                if topic.endswith("image_raw"):
                    if len(image_stamps) >= 4 * 4:
                        break
                    stamp = stamp_to_ns(msg.header.stamp)
                    done = len(set(image_stamps))
                    if image_stamps and stamp != image_stamps[-1]:    # lock-step: a set once the last was carved
                        assert spin_until(ex, lambda done=done: len(clouds) >= done, 20.0)
                    image_stamps.append(stamp)
                pubs[topic].publish(msg)
                ex.spin_once(timeout_sec=0.0)
        sets = sorted(set(image_stamps))
        assert spin_until(ex, lambda: len(clouds) >= len(sets), 20.0), f"{len(clouds)} clouds for {len(sets)} sets"
        assert [stamp_to_ns(c.header.stamp) for c in clouds] == sets
        assert all(c.header.frame_id == "world" for c in clouds)
        centres, sizes = pointcloud2_to_voxels(clouds[-1])
        assert len(centres) > 5000 and np.allclose(sizes, 0.002)
        assert np.all(np.abs(centres) <= 0.128 + 1e-6)
    finally:
        node.destroy_node()
        feeder.destroy_node()


def test_node_with_rig_file_needs_no_calibration_topics(rclpy_context, tmp_path):
    from hand_msgs_py.camera import Rig, save_rig

    cams = small_rig()
    rig_path = save_rig(Rig(tuple(cams)), tmp_path / "rig.yaml")
    ctx = rclpy_context
    ns = "/t_carver_rig"
    node = make_node({**PARAMS, "namespace": ns, "rig_file": str(rig_path), "sync.mode": "approximate",
                      "sync.slop": 0.002}, context=ctx)
    feeder = __import__("rclpy").create_node("carver_rig_feeder", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(feeder)
    clouds = []
    feeder.create_subscription(PointCloud2, f"{ns}/voxels", clouds.append, reliable_qos(50))
    pubs = [feeder.create_publisher(Image, f"{ns}/cam{i}/image_raw", reliable_qos(20)) for i in range(N_CAM)]
    try:
        assert node.count_subscribers(f"{ns}/cam0/camera_info") == 0
        for p in pubs:
            wait_matched(ex, p)
        msgs = image_msgs(cams, 4_000_000_000)
        for i, m in enumerate(msgs):
            m.header.stamp.nanosec += 1000 * i          # nearly, not exactly, the same stamp
            pubs[i].publish(m)
        assert spin_until(ex, lambda: len(clouds) >= 1, 10.0)
        assert stamp_to_ns(clouds[0].header.stamp) == 4_000_000_000
    finally:
        node.destroy_node()
        feeder.destroy_node()


@pytest.mark.parametrize("fmt", ["png", "rle"])
def test_node_carves_compressed_frames_like_raw_ones(rclpy_context, fmt):
    """image_transport:=compressed: CompressedImage frames on .../image_raw/compressed give the raw frames' cloud."""
    from sensor_msgs.msg import CompressedImage

    from hand_carver.transport import encode_frame
    from hand_msgs_py.convert import image_to_numpy

    ns = f"/t_carver_{fmt}"
    node, feeder, ex, cams, _pubs, clouds, _surfaces, _diags = _setup(rclpy_context, {"namespace": ns,
                                                                                   "image_transport": "compressed"})
    try:
        assert node.count_subscribers(f"{ns}/cam0/image_raw/compressed") == 1
        assert node.count_subscribers(f"{ns}/cam0/image_raw") == 0
        pubs = [feeder.create_publisher(CompressedImage, f"{ns}/cam{i}/image_raw/compressed", reliable_qos(20))
                for i in range(N_CAM)]
        for p in pubs:
            wait_matched(ex, p)
        raw = image_msgs(cams, 6_000_000_000)
        for i, m in enumerate(raw):
            c = CompressedImage()
            c.header = m.header
            c.format, data = encode_frame(image_to_numpy(m), fmt)
            c.data = data
            pubs[i].publish(c)
        assert spin_until(ex, lambda: len(clouds) >= 1, 15.0)
        assert stamp_to_ns(clouds[0].header.stamp) == 6_000_000_000
        ref = node.core.process(6_000_000_000, raw).carve.centres
        centres, _ = pointcloud2_to_voxels(clouds[0])
        assert centres.shape == ref.shape and np.allclose(np.sort(centres, axis=0), np.sort(ref, axis=0))
    finally:
        node.destroy_node()
        feeder.destroy_node()


def test_node_rejects_invalid_parameters(rclpy_context):
    from hand_carver.errors import ConfigError
    from hand_msgs_py.params import ParamError

    with pytest.raises(ParamError, match="out_of_view"):
        make_node({"out_of_view": "maybe"}, context=rclpy_context)
    with pytest.raises(ConfigError, match=r"silhouette\.methods"):
        make_node({"num_cameras": 2, "silhouette.methods": ["mask"] * 3}, context=rclpy_context)


def test_node_parameters_are_described_and_ranged(rclpy_context):
    """Every parameter comes from hand_carver.config with its description; numbers carry their range."""
    from rcl_interfaces.msg import ParameterType

    from hand_carver.config import node_params

    node = make_node({**PARAMS, "namespace": "/t_carver_desc"}, context=rclpy_context)
    try:
        specs = {s.name: s for s in node_params()}
        descs = node.describe_parameters(list(specs))
        assert all(d.description for d in descs)
        leaf = dict(zip(specs, descs))["leaf_size"]
        assert leaf.type == ParameterType.PARAMETER_DOUBLE and leaf.read_only
        assert "(0, 0.05]" in leaf.description
        assert node.get_parameter("leaf_size").value == 0.004
    finally:
        node.destroy_node()
