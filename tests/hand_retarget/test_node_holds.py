"""Every input the retargeter does not command with its own stamp is a hold with a reason, counted on /diagnostics
(``held.<reason>``), and no command ever carries a held input's stamp: an evaluator that matches commands to
estimates by stamp then tells a documented safety hold from a loss."""

from __future__ import annotations

import os

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosutil import spin_until, wait_matched
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from hand_msgs_py.contract import DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC, ROBOT_COMMANDS_TOPIC
from hand_msgs_py.qos import reliable_qos
from hand_msgs_py.skeleton import JOINT_NAMES
from hand_retarget.config import load_config
from hand_retarget.node import TRACKING_OK_TOPIC, RetargeterNode
from hand_retarget.retarget import Retargeter
from hand_retarget.safety import HOLD_REASONS

NS = 1_000_000_000


def _stamp(ns: int) -> Time:
    sec, nsec = divmod(int(ns), NS)
    return Time(sec=sec, nanosec=nsec)


def _frame(ns: int, q: np.ndarray) -> JointState:
    msg = JointState()
    msg.header.stamp = _stamp(ns)
    msg.name = list(JOINT_NAMES)
    msg.position = [float(v) for v in q]
    return msg


@pytest.mark.node
def test_node_counts_each_hold_by_reason_and_never_stamps_a_hold_like_its_input(rclpy_context) -> None:
    ctx = rclpy_context
    prefix = f"/rh{os.getpid()}"
    topics = {t: prefix + t for t in (JOINT_STATES_TOPIC, ROBOT_COMMANDS_TOPIC, TRACKING_OK_TOPIC, DIAGNOSTICS_TOPIC)}
    args = ["--ros-args"] + [a for src, dst in topics.items() for a in ("-r", f"{src}:={dst}")]
    node = RetargeterNode(context=ctx, cli_args=args, parameter_overrides=[
        Parameter("robot", value="five_finger"), Parameter("mode", value="joint_map"),
        Parameter("input_timeout", value=0.5)])
    tester = rclpy.create_node("retarget_hold_tester", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(tester)
    got: list[JointState] = []
    diags: list[DiagnosticArray] = []
    try:
        pub = tester.create_publisher(JointState, topics[JOINT_STATES_TOPIC], reliable_qos())
        ok_pub = tester.create_publisher(Bool, topics[TRACKING_OK_TOPIC], reliable_qos())
        tester.create_subscription(JointState, topics[ROBOT_COMMANDS_TOPIC], got.append, reliable_qos(100))
        tester.create_subscription(DiagnosticArray, topics[DIAGNOSTICS_TOPIC], diags.append, reliable_qos())
        for p in (pub, ok_pub):
            wait_matched(ex, p)
        q = np.full(len(JOINT_NAMES), 0.1)
        now = tester.get_clock().now().nanoseconds
        answered, held = [], []

        def send(ns: int, values: np.ndarray, reason: str | None) -> None:
            before = dict(node.core.filter.held)
            pub.publish(_frame(ns, values))
            if reason is None:
                answered.append(ns)
                assert spin_until(ex, lambda: any(
                    c.header.stamp == _stamp(ns) for c in got), 5.0), "a fresh valid input was not commanded"
            else:
                held.append(ns)
                assert spin_until(ex, lambda: node.core.filter.held[reason] > before[reason], 5.0), reason
                assert node.core.filter.last_hold == reason

        send(now, q, None)                                              # the first command
        send(now - 3 * NS, q, "late")                                   # older than input_timeout by the clock
        now = tester.get_clock().now().nanoseconds
        send(now, q, None)
        send(now - NS // 10, q, "out_of_order")                         # older than the newest one taken
        bad = q.copy()
        bad[3] = np.nan
        send(tester.get_clock().now().nanoseconds, bad, "invalid")
        send(tester.get_clock().now().nanoseconds + 10 * NS, q, "stamp_ahead")
        ok_pub.publish(Bool(data=False))
        assert spin_until(ex, lambda: not node.core.filter.tracking_ok, 5.0)
        send(tester.get_clock().now().nanoseconds, q, "tracking_lost")
        spin_until(ex, lambda: False, 0.3)                              # watchdog holds meanwhile
        ok_pub.publish(Bool(data=True))
        assert spin_until(ex, lambda: node.core.filter.tracking_ok, 5.0)
        send(tester.get_clock().now().nanoseconds, q, None)
        stamps = {c.header.stamp.sec * NS + c.header.stamp.nanosec for c in got}
        assert set(answered) <= stamps
        assert not stamps & set(held), "a hold command carries the stamp of the input it held"
        assert node.core.filter.held == dict.fromkeys(HOLD_REASONS, 1)
        n0 = len(diags)
        assert spin_until(ex, lambda: len(diags) > n0, 3.0)
        values = {kv.key: kv.value for kv in diags[-1].status[0].values}
        assert values["held"] == str(len(HOLD_REASONS))
        assert {r: values[f"held.{r}"] for r in HOLD_REASONS} == dict.fromkeys(HOLD_REASONS, "1")
    finally:
        ex.shutdown()
        node.destroy_node()
        tester.destroy_node()


def test_a_hold_is_never_stamped_like_a_held_input() -> None:
    """Under a sim clock ticking at 100 Hz with inputs at 30 Hz, clock - input_timeout can be exactly a held input's
    stamp: the watchdog's hold then looked like that input's answer (a held set counted as commanded)."""
    cfg = load_config("five_finger")
    clock = [100.0]
    rt = Retargeter(cfg, lambda: clock[0], "joint_map", clock_ns=lambda: int(round(clock[0] * NS)))
    tol = int(round(cfg.safety.input_timeout * NS))
    q = np.full(len(JOINT_NAMES), 0.1)
    t0 = int(round(clock[0] * NS))
    assert rt.process(JOINT_NAMES, q, t0 / NS, t0) is not None and rt.stamp_ns == t0
    rt.filter.set_tracking_ok(False)
    clock[0] = 100.1
    s = int(round(clock[0] * NS))
    assert rt.process(JOINT_NAMES, q, s / NS, s) is not None      # held: tracking lost
    assert rt.filter.last_hold == "tracking_lost" and rt.stamp_ns != s
    clock[0] = (s + tol) / NS                                      # the watchdog tick where clock - tol == s
    assert rt.tick() is not None
    assert rt.stamp_ns != s and rt.stamp_ns > t0


@pytest.mark.node
def test_diagnostics_keep_coming_when_the_sim_clock_stops(rclpy_context) -> None:
    """Under use_sim_time a replay's /clock stops with its last set; the retargeter's diagnostics (its held counts)
    come on the steady clock, so an evaluator still gets a status that covers the last input (on the sim clock no
    status came after the replay, and the holds of the last second were missing from hand-eval's count)."""
    ctx = rclpy_context
    prefix = f"/rs{os.getpid()}"
    args = ["--ros-args", "-r", f"{DIAGNOSTICS_TOPIC}:={prefix}{DIAGNOSTICS_TOPIC}"]
    node = RetargeterNode(context=ctx, cli_args=args, parameter_overrides=[
        Parameter("robot", value="five_finger"), Parameter("mode", value="joint_map"),
        Parameter("use_sim_time", value=True)])
    tester = rclpy.create_node("retarget_diag_tester", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(tester)
    diags: list[DiagnosticArray] = []
    try:
        tester.create_subscription(DiagnosticArray, prefix + DIAGNOSTICS_TOPIC, diags.append, reliable_qos())
        assert spin_until(ex, lambda: len(diags) >= 2, 5.0), "no diagnostics while the sim clock stands still"
    finally:
        ex.shutdown()
        node.destroy_node()
        tester.destroy_node()
