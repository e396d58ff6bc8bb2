"""Stand-ins for one stage of the graph, for session tests: ``carver`` answers /hand/cam0/image_raw with a voxel
cloud of the same stamp; ``tracker`` (started ``--delay`` seconds late, as a loaded machine starts the real one)
answers each cloud with joint states and (unless ``--no-command``) a robot command of its stamp; ``retargeter``
answers each joint state with a command of its stamp, from a command publisher that appears only ``--delay`` seconds
after its subscription (as discovery on a loaded machine matches the real one's late).

    eval_stage_stub.py carver|tracker|retargeter [--delay S] [--no-command]
"""

import argparse
import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState, PointCloud2

from hand_msgs_py import contract as C
from hand_msgs_py.convert import voxels_to_pointcloud2
from hand_msgs_py.qos import reliable_qos
from hand_msgs_py.rosnode import run_node


def carver() -> Node:
    node = Node("carver")
    pub = node.create_publisher(PointCloud2, C.VOXELS_TOPIC, reliable_qos())
    node.create_subscription(Image, C.image_topic(0), lambda m: pub.publish(
        voxels_to_pointcloud2(np.zeros((1, 3)), 0.004, "world", m.header.stamp)), reliable_qos())
    return node


def tracker(delay: float, command: bool = True) -> Node:
    node = Node("hand_ukf_tracker")
    js = node.create_publisher(JointState, C.JOINT_STATES_TOPIC, reliable_qos())
    cmd = node.create_publisher(JointState, C.ROBOT_COMMANDS_TOPIC, reliable_qos()) if command else None
    time.sleep(delay)                                  # the estimator being built: no voxel subscription yet

    def on_cloud(msg: PointCloud2) -> None:
        out = JointState()
        out.header = msg.header
        js.publish(out)
        if cmd is not None:
            cmd.publish(out)

    node.create_subscription(PointCloud2, C.VOXELS_TOPIC, on_cloud, reliable_qos())
    return node


def retargeter(delay: float) -> Node:
    node = Node("retargeter")
    pubs: list = []

    def on_joints(msg: JointState) -> None:
        for pub in pubs:
            pub.publish(msg)

    def late_publisher() -> None:
        timer.cancel()
        pubs.append(node.create_publisher(JointState, C.ROBOT_COMMANDS_TOPIC, reliable_qos()))

    node.create_subscription(JointState, C.JOINT_STATES_TOPIC, on_joints, reliable_qos())
    timer = node.create_timer(max(delay, 0.001), late_publisher)
    return node


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("role", choices=("carver", "tracker", "retargeter"))
    p.add_argument("--delay", type=float, default=0.0)
    p.add_argument("--no-command", action="store_true")
    a = p.parse_args()
    roles = {"carver": carver, "tracker": lambda: tracker(a.delay, not a.no_command),
             "retargeter": lambda: retargeter(a.delay)}
    raise SystemExit(run_node(roles[a.role], a.role, []))


if __name__ == "__main__":
    main()
