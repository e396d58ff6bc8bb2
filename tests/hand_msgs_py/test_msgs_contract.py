"""The interface contract: names, QoS presets, the docs table that mirrors it, and latching over real DDS."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

from hand_msgs_py import contract as c
from hand_msgs_py import qos as q
from hand_msgs_py.camera import rig_from_dict

DOC = Path(__file__).resolve().parents[2] / "docs" / "interfaces.md"


def test_names() -> None:
    assert c.image_topic(3) == "/hand/cam3/image_raw"
    assert c.camera_info_topic(0) == "/hand/cam0/camera_info"
    assert c.camera_pose_topic(7) == "/hand/cam7/pose"
    assert c.image_topic(1, namespace="/left") == "/left/cam1/image_raw"
    assert (c.camera_name(2), c.optical_frame(2)) == ("cam2", "cam2_optical")
    assert c.camera_index("cam12") == 12 and c.camera_index("cam0_optical") == 0
    for bad in ("cam", "cam01", "camera1", "cam1_optical_x"):
        with pytest.raises(ValueError, match="not a camera name"):
            c.camera_index(bad)
    for bad_i in (-1, 1.5, True):
        with pytest.raises(ValueError, match="non-negative integer"):
            c.camera_name(bad_i)  # type: ignore[arg-type]
    assert c.VOXEL_SIZE_FIELD == "size" and c.WORLD_FRAME == "world" and c.WRIST_FRAME == "hand_wrist"


def test_qos_presets() -> None:
    s, r, latched = q.sensor_qos(), q.reliable_qos(3), q.latched_qos()
    assert (s.reliability, s.durability, s.history, s.depth) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, HistoryPolicy.KEEP_LAST, 5)
    assert (r.reliability, r.durability, r.depth) == (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, 3)
    assert (latched.reliability, latched.durability, latched.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1)
    assert q.qos_by_name("latched") == latched
    with pytest.raises(ValueError, match="unknown QoS preset 'fast'"):
        q.qos_by_name("fast")


def test_topic_specs() -> None:
    assert c.topic_spec("/hand/cam5/pose").latched
    assert c.topic_spec("/hand/cam5/pose").name(5) == "/hand/cam5/pose"
    assert c.topic_spec("/hand/cam2/image_raw").frame_id(2) == "cam2_optical"
    assert c.topic_spec(c.VOXELS_TOPIC).msgtype == "sensor_msgs/msg/PointCloud2"
    assert c.topic_spec(c.TF_STATIC_TOPIC).latched and c.topic_spec(c.GT_PROFILE_TOPIC).latched
    assert not c.topic_spec(c.JOINT_STATES_TOPIC).latched
    with pytest.raises(KeyError, match="not part of the interface contract"):
        c.topic_spec("/hand/camx/pose")
    with pytest.raises(ValueError, match="needs a camera index"):
        c.topic_spec("/hand/cam1/pose").name()
    assert len({s.topic for s in c.TOPICS}) == len(c.TOPICS)
    for spec in c.TOPICS:
        assert spec.qos in c.QOS_PRESET_NAMES and spec.qos in q.QOS_PRESETS


def test_docs_table_matches_contract() -> None:
    text = DOC.read_text(encoding="utf-8")
    rows = {m.group(1): m.group(2) for m in re.finditer(r"^\| `([^`]+)` \| ([^ |]+)[^|]*\| (\w+) \|", text, re.M)}
    qos = {m.group(1): m.group(2) for m in re.finditer(r"^\| `([^`]+)` \| [^|]+\| (\w+) \|", text, re.M)}
    for spec in c.TOPICS:
        assert spec.topic in rows, f"{spec.topic} is missing from docs/interfaces.md"
        assert rows[spec.topic] == spec.msgtype, spec.topic
        assert qos[spec.topic] == spec.qos, spec.topic
    assert text.rstrip().endswith("## Hand model") or "\n## Hand model" in text


def test_docs_rig_example_parses_and_is_right() -> None:
    block = re.search(r"## Rig YAML.*?```yaml\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    assert block is not None
    rig = rig_from_dict(yaml.safe_load(block.group(1)), "docs/interfaces.md")
    uv, z = rig[0].project(np.zeros((1, 3)))
    np.testing.assert_allclose(uv[0], [319.5, 239.5], atol=1e-9)  # it looks at the origin
    np.testing.assert_allclose(z, [1.0], atol=1e-12)
    uv_up, _ = rig[0].project(np.array([[0.0, 0.0, 0.1]]))
    assert uv_up[0, 1] < 239.5  # world up is image up


@pytest.mark.node
def test_latched_qos_reaches_a_late_subscriber(rclpy_context) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from rosutil import spin_until
    from std_msgs.msg import String

    pub_node = rclpy.create_node("contract_latch_pub", context=rclpy_context)
    sub_node = rclpy.create_node("contract_latch_sub", context=rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(pub_node)
    ex.add_node(sub_node)
    try:
        pub = pub_node.create_publisher(String, c.GT_PROFILE_TOPIC, q.latched_qos())
        pub.publish(String(data="profile_version: 1"))
        got: list[str] = []
        sub_node.create_subscription(String, c.GT_PROFILE_TOPIC, lambda m: got.append(m.data), q.latched_qos())
        assert spin_until(ex, lambda: bool(got), timeout=10.0), "late subscriber did not get the latched message"
        assert got == ["profile_version: 1"]
    finally:
        ex.shutdown()
        pub_node.destroy_node()
        sub_node.destroy_node()
