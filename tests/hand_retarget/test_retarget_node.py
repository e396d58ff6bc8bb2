"""The retargeter node through real DDS topics: commands by name with the input stamp, hold on NaN, lost -> ramp."""

from __future__ import annotations

import os

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosutil import spin_until, wait_matched
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from trajectory_msgs.msg import JointTrajectory

from hand_msgs_py.contract import (
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    ROBOT_COMMANDS_TOPIC,
    ROBOT_STATE_TOPIC,
    USER_MODEL_TOPIC,
)
from hand_msgs_py.profile import builtin_profile, profile_to_yaml
from hand_msgs_py.qos import latched_qos, reliable_qos
from hand_msgs_py.skeleton import JOINT_NAMES
from hand_retarget.config import load_config
from hand_retarget.node import TRACKING_OK_TOPIC, TRAJECTORY_TOPIC, RetargeterNode
from hand_sim.motions import motion_b

pytestmark = pytest.mark.node


def _isolated(prefix: str) -> tuple[dict[str, str], list[str]]:
    """Topic names under a private prefix, and the node remaps onto them (no cross-talk with other DDS users)."""
    topics = {t: f"/{prefix}{t}" for t in (JOINT_STATES_TOPIC, ROBOT_COMMANDS_TOPIC, ROBOT_STATE_TOPIC,
                                            USER_MODEL_TOPIC, TRACKING_OK_TOPIC, TRAJECTORY_TOPIC,
                                            DIAGNOSTICS_TOPIC)}
    args = ["--ros-args"] + [a for src, dst in topics.items() for a in ("-r", f"{src}:={dst}")]
    return topics, args


def _state(node, names, q, stamp=None) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp or node.get_clock().now().to_msg()
    msg.name = list(names)
    msg.position = [float(v) for v in q]
    return msg


def test_node_joint_map_hold_and_lost(rclpy_context) -> None:
    ctx = rclpy_context
    params = [Parameter("robot", value="five_finger"), Parameter("mode", value="joint_map"),
              Parameter("safe_pose_after", value=0.2), Parameter("input_timeout", value=5.0),
              Parameter("publish_trajectory", value=True)]
    t, args = _isolated(f"rt{os.getpid()}a")
    node = RetargeterNode(context=ctx, parameter_overrides=params, cli_args=args)
    tester = rclpy.create_node("retarget_tester", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(tester)
    cfg = load_config("five_finger")
    got: list[JointState] = []
    traj: list[JointTrajectory] = []
    try:
        pub = tester.create_publisher(JointState, t[JOINT_STATES_TOPIC], reliable_qos())
        robot_pub = tester.create_publisher(JointState, t[ROBOT_STATE_TOPIC], reliable_qos())
        ok_pub = tester.create_publisher(Bool, t[TRACKING_OK_TOPIC], reliable_qos())
        tester.create_subscription(JointState, t[ROBOT_COMMANDS_TOPIC], got.append, reliable_qos())
        tester.create_subscription(JointTrajectory, t[TRAJECTORY_TOPIC], traj.append, reliable_qos())
        diags: list[DiagnosticArray] = []
        tester.create_subscription(DiagnosticArray, t[DIAGNOSTICS_TOPIC], diags.append, reliable_qos())
        for p in (pub, robot_pub, ok_pub):
            wait_matched(ex, p)
        # measured robot state, sent by name in reversed order
        measured = np.clip(cfg.safe_pose + 0.3, cfg.lower, cfg.upper)
        robot_pub.publish(_state(tester, reversed(cfg.joints), measured[::-1]))
        assert spin_until(ex, lambda: node.core.filter.measured is not None, 5.0)
        assert not got                                    # no command before the first valid input
        m = motion_b(fps=30.0, duration=1.0)
        order = np.random.default_rng(0).permutation(len(JOINT_NAMES))   # names shuffled: matched by name
        stamps = []
        for k, q in enumerate(m.q):       # lock-step: one command per input (keep-last QoS may drop a burst)
            msg = _state(tester, np.array(JOINT_NAMES)[order], q[order])
            stamps.append((msg.header.stamp.sec, msg.header.stamp.nanosec))
            pub.publish(msg)
            assert spin_until(ex, lambda k=k: len(got) > k, 5.0), f"no command for input {k}"
        assert [(c.header.stamp.sec, c.header.stamp.nanosec) for c in got] == stamps
        first = got[0]
        assert list(first.name) == list(cfg.joints)
        assert (first.header.stamp.sec, first.header.stamp.nanosec) == stamps[0]
        assert np.all(np.abs(np.array(first.position) - measured) <= cfg.v_max / cfg.safety.rate_hz + 1e-9)
        for c in got:
            q = np.array(c.position)
            assert np.all(q >= cfg.lower) and np.all(q <= cfg.upper)
        assert traj and list(traj[-1].joint_names) == list(cfg.joints) and len(traj[-1].points) == 1
        # NaN input: the last command is repeated
        last = np.array(got[-1].position)
        bad = m.q[-1].copy()
        bad[4] = np.nan
        n0 = len(got)
        pub.publish(_state(tester, JOINT_NAMES, bad))
        assert spin_until(ex, lambda: len(got) > n0, 5.0)
        np.testing.assert_array_equal(np.array(got[n0].position), last)
        # tracker lost: hold, then ramp to the safe pose (watchdog-timer commands)
        ok_pub.publish(Bool(data=False))
        assert spin_until(ex, lambda: node.core.filter.state.value == "ramping", 5.0)
        assert spin_until(ex, lambda: np.allclose(got[-1].position, cfg.safe_pose, atol=1e-6), 10.0)
        assert spin_until(ex, lambda: bool(diags) and diags[-1].status[0].message.startswith("ramping"), 5.0)
        assert "non-finite" in diags[-1].status[0].message
    finally:
        ex.shutdown()
        node.destroy_node()
        tester.destroy_node()


def test_node_vector_mode_takes_profile_from_topic(rclpy_context) -> None:
    ctx = rclpy_context
    t, args = _isolated(f"rt{os.getpid()}b")
    node = RetargeterNode(context=ctx, parameter_overrides=[Parameter("robot", value="allegro_like"),
                                                            Parameter("mode", value="vector")], cli_args=args)
    tester = rclpy.create_node("retarget_tester_v", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(tester)
    got: list[JointState] = []
    try:
        prof_pub = tester.create_publisher(String, t[USER_MODEL_TOPIC], latched_qos())
        prof_pub.publish(String(data=profile_to_yaml(builtin_profile("child"))))
        assert spin_until(ex, lambda: node.core.solver.profile.name == "child", 10.0)
        prof_pub.publish(String(data="name: [broken"))          # malformed: logged, the old profile stays
        pub = tester.create_publisher(JointState, t[JOINT_STATES_TOPIC], reliable_qos())
        tester.create_subscription(JointState, t[ROBOT_COMMANDS_TOPIC], got.append, reliable_qos())
        wait_matched(ex, pub)
        old = tester.get_clock().now().nanoseconds - 10 * 10**9          # a 10 s old stamp: stale, no command
        stale = _state(tester, JOINT_NAMES, np.zeros(len(JOINT_NAMES)))
        stale.header.stamp.sec, stale.header.stamp.nanosec = divmod(old, 10**9)
        pub.publish(stale)
        assert spin_until(ex, lambda: node.core.filter.counts["stale"] > 0, 5.0)
        assert not got
        for k, q in enumerate(motion_b(fps=30.0, duration=0.5).q):
            pub.publish(_state(tester, JOINT_NAMES, q))
            assert spin_until(ex, lambda k=k: len(got) > k, 5.0), f"no command for input {k}"
        assert node.core.solver.profile.name == "child"
        cfg = node.cfg
        assert all(np.all(np.array(c.position) <= cfg.upper) for c in got)
    finally:
        ex.shutdown()
        node.destroy_node()
        tester.destroy_node()


def test_node_judges_a_frame_with_its_own_tracking_ok(rclpy_context) -> None:
    """The tracker reported "lost" (its watchdog before the first cloud, say); then frame 1 arrives: tracking_ok
    true, published just before its joint states.  With both waiting when the retargeter next spins, the frame is
    commanded with its stamp (taking the joint states first judged it with the old "lost" status and never
    commanded it: the first set of a lock-step replay)."""
    import time

    ctx = rclpy_context
    t, args = _isolated(f"rt{os.getpid()}c")
    node = RetargeterNode(context=ctx, parameter_overrides=[Parameter("robot", value="five_finger"),
                                                            Parameter("mode", value="joint_map")], cli_args=args)
    tester = rclpy.create_node("retarget_tester_ok", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(tester)
    got: list[JointState] = []
    try:
        pub = tester.create_publisher(JointState, t[JOINT_STATES_TOPIC], reliable_qos())
        ok_pub = tester.create_publisher(Bool, t[TRACKING_OK_TOPIC], reliable_qos())
        tester.create_subscription(JointState, t[ROBOT_COMMANDS_TOPIC], got.append, reliable_qos())
        for p in (pub, ok_pub):
            wait_matched(ex, p)
        ok_pub.publish(Bool(data=False))
        assert spin_until(ex, lambda: not node.core.filter.tracking_ok, 5.0)
        for k in range(3):
            frame = _state(tester, JOINT_NAMES, np.full(len(JOINT_NAMES), 0.1 * k))
            ok_pub.publish(Bool(data=True))                   # the tracker's order: status, then joint states
            pub.publish(frame)
            time.sleep(0.1)                                   # both delivered before the retargeter spins
            assert spin_until(ex, lambda f=frame: any(c.header.stamp == f.header.stamp for c in got), 5.0), \
                f"frame {k} was not commanded"
            ok_pub.publish(Bool(data=False))                  # lost again before the next frame
            assert spin_until(ex, lambda: not node.core.filter.tracking_ok, 5.0)
    finally:
        ex.shutdown()
        node.destroy_node()
        tester.destroy_node()
