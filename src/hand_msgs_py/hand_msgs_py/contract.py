"""The interface contract: every topic name, frame name, message type and QoS preset name, defined once.

Nodes, the simulator's bag writer and the evaluator import names from here instead of spelling them.
docs/interfaces.md documents the same table (a test checks that every topic below appears there). The QoS
profiles behind the preset names live in :mod:`hand_msgs_py.qos`, so this module imports no rclpy.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

NAMESPACE = "/hand"
WORLD_FRAME = "world"
WRIST_FRAME = "hand_wrist"

#: The capture volume (metres, in ``world``): the box the rig covers, the carver carves and the calibrator checks.
#: Its edge is a power-of-two multiple of the default 2 mm leaf (0.256 = 2^7 x 2 mm) so the octree splits evenly.
WORKSPACE_CENTRE: tuple[float, float, float] = (0.0, 0.0, 0.0)
WORKSPACE_SIZE: tuple[float, float, float] = (0.256, 0.256, 0.256)

VOXELS_TOPIC = "/hand/voxels"
USER_MODEL_TOPIC = "/hand/user_model"
JOINT_STATES_TOPIC = "/hand/joint_states"
WRIST_POSE_TOPIC = "/hand/wrist_pose"
MARKERS_TOPIC = "/hand/markers"
TRACKING_OK_TOPIC = "/hand/tracking_ok"
ROBOT_COMMANDS_TOPIC = "/robot_hand/joint_commands"
ROBOT_STATE_TOPIC = "/robot_hand/joint_states"
GT_JOINT_STATES_TOPIC = "/hand/ground_truth/joint_states"
GT_WRIST_POSE_TOPIC = "/hand/ground_truth/wrist_pose"
GT_PROFILE_TOPIC = "/hand/ground_truth/profile"
DIAGNOSTICS_TOPIC = "/diagnostics"
TF_STATIC_TOPIC = "/tf_static"

#: The PointCloud2 field on /hand/voxels holding each leaf's edge length in metres (float32).
VOXEL_SIZE_FIELD = "size"

IMAGE_MSGTYPE = "sensor_msgs/msg/Image"
CAMERA_INFO_MSGTYPE = "sensor_msgs/msg/CameraInfo"
CAMERA_POSE_MSGTYPE = "geometry_msgs/msg/TransformStamped"
POINTCLOUD_MSGTYPE = "sensor_msgs/msg/PointCloud2"
JOINT_STATE_MSGTYPE = "sensor_msgs/msg/JointState"
POSE_STAMPED_MSGTYPE = "geometry_msgs/msg/PoseStamped"
STRING_MSGTYPE = "std_msgs/msg/String"
MARKER_ARRAY_MSGTYPE = "visualization_msgs/msg/MarkerArray"
DIAGNOSTIC_ARRAY_MSGTYPE = "diagnostic_msgs/msg/DiagnosticArray"
TF_MSGTYPE = "tf2_msgs/msg/TFMessage"
BOOL_MSGTYPE = "std_msgs/msg/Bool"

#: QoS preset names a contract row may name (profiles: :mod:`hand_msgs_py.qos`).
QOS_PRESET_NAMES = ("sensor", "reliable", "latched")

_CAMERA_RE = re.compile(r"^cam(0|[1-9][0-9]*)(?:_optical)?$")


def _index(i: int) -> int:
    if isinstance(i, bool) or int(i) != i or int(i) < 0:
        raise ValueError(f"camera index must be a non-negative integer, got {i!r}")
    return int(i)


def camera_name(i: int) -> str:
    """Name of camera ``i``: ``cam{i}``."""
    return f"cam{_index(i)}"


def optical_frame(i: int) -> str:
    """Optical frame of camera ``i`` (z forward, x right, y down): ``cam{i}_optical``."""
    return f"{camera_name(i)}_optical"


def camera_index(name: str) -> int:
    """Inverse of :func:`camera_name` / :func:`optical_frame`: ``"cam3"`` or ``"cam3_optical"`` -> 3."""
    m = _CAMERA_RE.match(name)
    if m is None:
        raise ValueError(f"{name!r} is not a camera name (cam<i>) or optical frame (cam<i>_optical)")
    return int(m.group(1))


def image_topic(i: int, namespace: str = NAMESPACE) -> str:
    """``/hand/cam{i}/image_raw`` (sensor_msgs/Image: mono8 silhouette or gray, rgb8, bgr8)."""
    return f"{namespace}/{camera_name(i)}/image_raw"


def camera_info_topic(i: int, namespace: str = NAMESPACE) -> str:
    """``/hand/cam{i}/camera_info`` (sensor_msgs/CameraInfo, plumb_bob)."""
    return f"{namespace}/{camera_name(i)}/camera_info"


def camera_pose_topic(i: int, namespace: str = NAMESPACE) -> str:
    """``/hand/cam{i}/pose`` (geometry_msgs/TransformStamped world -> cam{i}_optical, transient-local)."""
    return f"{namespace}/{camera_name(i)}/pose"


@dataclass(frozen=True)
class TopicSpec:
    """One row of the contract: topic (``{i}`` = camera index), type, QoS preset name and header frame."""

    topic: str
    msgtype: str
    qos: str
    frame: str
    role: str

    @property
    def latched(self) -> bool:
        """True when the topic is transient-local (bags record it so players latch it)."""
        return self.qos == "latched"

    def name(self, i: int | None = None) -> str:
        """The concrete topic name; ``i`` fills ``{i}`` for per-camera topics."""
        if "{i}" in self.topic:
            if i is None:
                raise ValueError(f"topic {self.topic} needs a camera index")
            return self.topic.replace("{i}", str(_index(i)))
        return self.topic

    def frame_id(self, i: int | None = None) -> str:
        """The concrete ``header.frame_id`` ("" for messages without a meaningful frame)."""
        return self.frame.replace("{i}", str(_index(i))) if "{i}" in self.frame and i is not None else self.frame


#: Every topic of the contract; docs/interfaces.md is the prose version of this table.
TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec("/hand/cam{i}/image_raw", IMAGE_MSGTYPE, "reliable", "cam{i}_optical", "input"),
    TopicSpec("/hand/cam{i}/camera_info", CAMERA_INFO_MSGTYPE, "reliable", "cam{i}_optical", "input"),
    TopicSpec("/hand/cam{i}/pose", CAMERA_POSE_MSGTYPE, "latched", WORLD_FRAME, "input"),
    TopicSpec(TF_STATIC_TOPIC, TF_MSGTYPE, "latched", WORLD_FRAME, "input"),
    TopicSpec(GT_JOINT_STATES_TOPIC, JOINT_STATE_MSGTYPE, "reliable", "", "ground_truth"),
    TopicSpec(GT_WRIST_POSE_TOPIC, POSE_STAMPED_MSGTYPE, "reliable", WORLD_FRAME, "ground_truth"),
    TopicSpec(GT_PROFILE_TOPIC, STRING_MSGTYPE, "latched", "", "ground_truth"),
    TopicSpec(VOXELS_TOPIC, POINTCLOUD_MSGTYPE, "reliable", WORLD_FRAME, "output"),
    TopicSpec(USER_MODEL_TOPIC, STRING_MSGTYPE, "latched", "", "output"),
    TopicSpec(JOINT_STATES_TOPIC, JOINT_STATE_MSGTYPE, "reliable", "", "output"),
    TopicSpec(WRIST_POSE_TOPIC, POSE_STAMPED_MSGTYPE, "reliable", WORLD_FRAME, "output"),
    TopicSpec(MARKERS_TOPIC, MARKER_ARRAY_MSGTYPE, "reliable", WORLD_FRAME, "output"),
    TopicSpec(TRACKING_OK_TOPIC, BOOL_MSGTYPE, "reliable", "", "output"),
    TopicSpec(ROBOT_COMMANDS_TOPIC, JOINT_STATE_MSGTYPE, "reliable", "", "output"),
    TopicSpec(ROBOT_STATE_TOPIC, JOINT_STATE_MSGTYPE, "reliable", "", "input"),
    TopicSpec(DIAGNOSTICS_TOPIC, DIAGNOSTIC_ARRAY_MSGTYPE, "reliable", "", "output"),
)


def topic_spec(topic: str) -> TopicSpec:
    """The contract row for a concrete topic name (``/hand/cam3/pose`` matches ``/hand/cam{i}/pose``)."""
    for spec in TOPICS:
        pattern = re.escape(spec.topic).replace(re.escape("{i}"), "(?:0|[1-9][0-9]*)")
        if re.fullmatch(pattern, topic):
            return spec
    raise KeyError(f"topic {topic!r} is not part of the interface contract")
