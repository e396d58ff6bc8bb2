"""Stamps that do not lie, through the real node: inputs stamped +100 s, epoch 0, NaN and absurd angles mixed
into a 30 Hz stream; every command on /robot_hand/joint_commands is stamped within input_timeout of the node clock
(a hold with the oldest stamp a fresh input may carry, clock - input_timeout), strictly increasing, never carries a
rejected input's stamp, and every accepted input is answered with its own stamp."""

from __future__ import annotations

import itertools
import os
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosutil import spin_until, wait_matched
from sensor_msgs.msg import JointState

from hand_msgs_py.contract import JOINT_STATES_TOPIC, ROBOT_COMMANDS_TOPIC
from hand_msgs_py.convert import ns_to_stamp, stamp_to_ns
from hand_msgs_py.qos import reliable_qos
from hand_msgs_py.skeleton import JOINT_NAMES
from hand_retarget.node import RetargeterNode

pytestmark = pytest.mark.node


def test_node_command_stamps_under_lying_inputs(rclpy_context) -> None:
    ctx = rclpy_context
    prefix = f"/st{os.getpid()}"
    remap = ["--ros-args", "-r", f"{JOINT_STATES_TOPIC}:={prefix}{JOINT_STATES_TOPIC}",
             "-r", f"{ROBOT_COMMANDS_TOPIC}:={prefix}{ROBOT_COMMANDS_TOPIC}"]
    node = RetargeterNode(context=ctx, cli_args=remap,
                          parameter_overrides=[Parameter("robot", value="five_finger"),
                                               Parameter("mode", value="joint_map")])
    tester = rclpy.create_node("stamp_tester", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(tester)
    got: list[tuple[int, int]] = []        # (command stamp, node clock when received)
    rng = np.random.default_rng(2)
    try:
        pub = tester.create_publisher(JointState, prefix + JOINT_STATES_TOPIC, reliable_qos())
        tester.create_subscription(JointState, prefix + ROBOT_COMMANDS_TOPIC,
                                   lambda m: got.append((stamp_to_ns(m.header.stamp),
                                                         node.get_clock().now().nanoseconds)), reliable_qos())
        wait_matched(ex, pub)
        rejected: set[int] = set()
        accepted: set[int] = set()
        t_end = time.monotonic() + 4.0
        while time.monotonic() < t_end:
            kind = rng.choice(["ok"] * 5 + ["future", "epoch0", "nan", "absurd"])
            now = node.get_clock().now().nanoseconds
            stamp = {"future": now + 100 * 10**9, "epoch0": 1}.get(kind, now - 5_000_000)
            q = rng.uniform(0.0, 0.5, len(JOINT_NAMES))
            if kind == "nan":
                q[4] = np.nan
            if kind == "absurd":                      # in a joint the solver reads (others are ignored)
                q[JOINT_NAMES.index(str(rng.choice(node.core.required)))] = float(rng.choice([1e308, -1e308]))
            msg = JointState()
            msg.header.stamp = ns_to_stamp(int(stamp))
            msg.name, msg.position = list(JOINT_NAMES), [float(v) for v in q]
            if kind != "ok":
                rejected.add(int(stamp))
            else:
                accepted.add(int(stamp))
            pub.publish(msg)
            spin_until(ex, lambda: False, 1.0 / 30.0)
        spin_until(ex, lambda: False, 0.3)
    finally:
        node.destroy_node()
        tester.destroy_node()
    stamps = [s for s, _ in got]
    assert len(stamps) > 60
    regressions = sum(1 for a, b in itertools.pairwise(stamps) if b <= a)
    assert regressions == 0
    assert not rejected & set(stamps)
    tol = int(node.cfg.safety.input_timeout * 1e9)
    slack = 100_000_000                               # delivery to the tester: the clock has moved on by then
    assert all(-tol - slack <= s - seen <= tol for s, seen in got)
    assert accepted <= set(stamps)                    # no answer pushed off its frame by a hold
