"""The calibrator node through real topics and services, fed with published voxel clouds."""

from __future__ import annotations

from pathlib import Path

import pytest
from calib_synth import H
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosutil import spin_until, wait_matched

pytestmark = pytest.mark.node


def _call(ex, client, timeout: float = 120.0):
    from std_srvs.srv import Trigger

    assert client.wait_for_service(timeout_sec=10.0)
    fut = client.call_async(Trigger.Request())
    assert spin_until(ex, fut.done, timeout), "service call timed out"
    return fut.result()


def test_calib_node_session(rclpy_context, synth_user2, tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    from hand_calib.node import CalibratorNode
    from hand_msgs_py.convert import voxels_to_pointcloud2
    from hand_msgs_py.profile import profile_from_yaml
    from hand_msgs_py.qos import latched_qos, reliable_qos

    ns = "/calibtest"
    node = CalibratorNode(context=rclpy_context, parameter_overrides=[
        Parameter("voxels_topic", value=f"{ns}/voxels"), Parameter("user_model_topic", value=f"{ns}/user_model"),
        Parameter("profile_dir", value=str(tmp_path)), Parameter("profile_name", value="node_user"),
        Parameter("rate_hz", value=0.0), Parameter("diagnostics_period_s", value=0.2)])
    peer = __import__("rclpy").create_node("calib_peer", context=rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    ex.add_node(peer)
    try:
        pub = peer.create_publisher(PointCloud2, f"{ns}/voxels", reliable_qos(50))
        models, diags = [], []
        peer.create_subscription(String, f"{ns}/user_model", models.append, latched_qos())
        peer.create_subscription(DiagnosticArray, "/diagnostics",
                                 lambda m: diags.extend(s for s in m.status if s.name.startswith("calibrator")),
                                 reliable_qos())
        start = peer.create_client(Trigger, "/calibrator/start")
        finish = peer.create_client(Trigger, "/calibrator/finish")
        cancel = peer.create_client(Trigger, "/calibrator/cancel")
        wait_matched(ex, pub)
        # finish without a session is refused
        r = _call(ex, finish)
        assert not r.success and "call ~/start first" in r.message
        assert _call(ex, start).success
        assert not _call(ex, start).success                       # already recording
        t0 = 1_000_000_000
        frames = synth_user2.frames
        for i, f in enumerate(frames[:40]):
            pub.publish(voxels_to_pointcloud2(f, H, "world", t0 + i * 166_666_667))
            ex.spin_once(timeout_sec=0.01)
        assert spin_until(ex, lambda: len(node.clouds) == 40, 20.0)
        # mid-motion the diagnostics report the phase and what is still missing
        assert spin_until(ex, lambda: any(kv.key == "missing" and "pinky bend" in kv.value
                                          for s in diags[-3:] for kv in s.values), 5.0)
        bad = frames[0].copy()
        bad[0, 0] = float("nan")
        pub.publish(voxels_to_pointcloud2(bad, H, "world", t0 + 40 * 166_666_667))
        for i, f in enumerate(frames[40:], start=41):
            pub.publish(voxels_to_pointcloud2(f, H, "world", t0 + i * 166_666_667))
            ex.spin_once(timeout_sec=0.01)
        assert spin_until(ex, lambda: len(node.clouds) == len(frames) and node.dropped == 1, 20.0)
        assert "not finite" in node.last_error
        r = _call(ex, finish)
        assert r.success, r.message
        assert (tmp_path / "node_user.yaml").is_file()
        assert spin_until(ex, lambda: len(models) >= 1, 10.0)
        prof = profile_from_yaml(models[-1].data)
        assert prof.name == "node_user"
        assert abs(prof.links["index"][1] - synth_user2.profile.links["index"][1]) < 0.003
        # a second session with too few clouds fails, writes nothing and the node keeps running; cancel works
        assert _call(ex, start).success
        pub.publish(voxels_to_pointcloud2(frames[0], H, "world", t0 + 10**10))
        spin_until(ex, lambda: len(node.clouds) == 1, 5.0)
        r = _call(ex, finish)
        assert not r.success and "already exists" in r.message
        assert sorted(p.name for p in tmp_path.iterdir()) == ["node_user.yaml", "node_user_surface.npz"]
        assert _call(ex, start).success
        assert _call(ex, cancel).success and node.state == "idle"
    finally:
        ex.shutdown()
        peer.destroy_node()
        node.destroy_node()
