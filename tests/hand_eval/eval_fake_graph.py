"""A stand-in for carver -> tracker -> retargeter, for evaluator tests that must not depend on those packages.

It answers every /hand/cam0/image_raw with the outputs the real graph publishes for that capture stamp: voxels,
joint states and wrist pose taken from the bag's ground truth (plus --bias-deg on every joint: a broken tracker),
and a robot command.  --drop-every N answers no set whose index is a multiple of N.

    eval_fake_graph.py BAG [--bias-deg D] [--drop-every N]
"""

import argparse
import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState

from hand_msgs_py import contract as C
from hand_msgs_py.bagio import BagReader
from hand_msgs_py.convert import stamp_to_ns, voxels_to_pointcloud2
from hand_msgs_py.qos import reliable_qos
from hand_msgs_py.rosnode import run_node
from hand_msgs_py.skeleton import DEFAULT_TRACKED_JOINTS


class FakeGraph(Node):
    def __init__(self, bag: str, bias_deg: float, drop_every: int) -> None:
        super().__init__("fake_graph")
        self.gt: dict[int, JointState] = {}
        self.wrist: dict[int, PoseStamped] = {}
        with BagReader(bag) as r:
            for topic, _ty, _t, msg in r.messages([C.GT_JOINT_STATES_TOPIC, C.GT_WRIST_POSE_TOPIC]):
                (self.gt if topic == C.GT_JOINT_STATES_TOPIC else self.wrist)[stamp_to_ns(msg.header.stamp)] = msg
        self.bias = math.radians(bias_deg)
        self.drop_every = drop_every
        self.n = 0
        q = reliable_qos()
        self.vox = self.create_publisher(voxels_to_pointcloud2(np.zeros((1, 3)), 0.004, "world").__class__,
                                         C.VOXELS_TOPIC, q)
        self.js = self.create_publisher(JointState, C.JOINT_STATES_TOPIC, q)
        self.wp = self.create_publisher(PoseStamped, C.WRIST_POSE_TOPIC, q)
        self.cmd = self.create_publisher(JointState, C.ROBOT_COMMANDS_TOPIC, q)
        self.diag = self.create_publisher(DiagnosticArray, C.DIAGNOSTICS_TOPIC, q)
        self.create_subscription(Image, C.image_topic(0), self.on_image, q)

    def on_image(self, msg: Image) -> None:
        idx, self.n = self.n, self.n + 1
        if self.drop_every and idx % self.drop_every == 0:
            return
        s = stamp_to_ns(msg.header.stamp)
        self.vox.publish(voxels_to_pointcloud2(np.zeros((1, 3)), 0.004, "world", msg.header.stamp))
        gt = self.gt.get(s)
        if gt is not None:
            names = list(gt.name)
            out = JointState()
            out.header = msg.header
            out.name = list(DEFAULT_TRACKED_JOINTS)
            out.position = [gt.position[names.index(n)] + self.bias for n in DEFAULT_TRACKED_JOINTS]
            self.js.publish(out)
        w = self.wrist.get(s)
        if w is not None:
            self.wp.publish(w)
        cmd = JointState()
        cmd.header = msg.header
        cmd.name, cmd.position = ["j0"], [0.0]
        self.cmd.publish(cmd)
        d = DiagnosticArray()
        d.header = msg.header
        d.status = [DiagnosticStatus(name="tracker", message="ok", values=[KeyValue(key="resets", value="1")])]
        self.diag.publish(d)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("bag")
    p.add_argument("--bias-deg", type=float, default=0.0)
    p.add_argument("--drop-every", type=int, default=0)
    a = p.parse_args()
    raise SystemExit(run_node(lambda: FakeGraph(a.bag, a.bias_deg, a.drop_every), "eval_fake_graph", []))


if __name__ == "__main__":
    main()
