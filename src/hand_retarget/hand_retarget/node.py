"""``retargeter``: the rclpy front door to :class:`hand_retarget.retarget.Retargeter`.

Subscribes to /hand/joint_states (human joints by name), /hand/user_model (latched profile YAML, vector mode),
/hand/tracking_ok (std_msgs/Bool, optional: false = tracker lost) and /robot_hand/joint_states (measured robot
state, used for the first command).  Publishes /robot_hand/joint_commands (sensor_msgs/JointState, model joint names,
header.stamp from :attr:`hand_retarget.retarget.Retargeter.stamp_ns`: the input's stamp for a command that answers a
fresh valid input, else a clock-derived stamp that is never a held input's) and, if ``publish_trajectory``, a
one-point trajectory_msgs/JointTrajectory.
A watchdog timer publishes hold/ramp commands at ``rate_hz`` while the input is stale or lost; while commands are
flowing it only checks four times per ``input_timeout`` (each timer tick costs rclpy about a millisecond, and 50
idle ticks a second were a twentieth of a core), so the first hold follows the input going stale by at most a
quarter of ``input_timeout``.  Parameters are declared from :class:`hand_retarget.config.RetargeterNodeConfig`.

The tracker publishes a frame's ``tracking_ok`` just before its joint states; the tracking_ok subscription is
created first, so when both are waiting the executor takes the status first and the frame is judged with its own
status (taken the other way round, the first frame after a "lost" report was refused).  Each input is cheap here, so
every one is processed in its callback; an input older than the newest already taken is dropped and counted
(``stale_dropped``).  Every callback is guarded: an exception is logged, counted (``callback_errors``) and survived.

/diagnostics counts, besides the filter's ``valid``/``invalid``/``stale``/``stale_dropped``/``commands``, every input
that got no command with its own stamp: ``held`` in all and ``held.<reason>`` per reason
(:data:`hand_retarget.safety.HOLD_REASONS`), so an evaluator that matches commands to estimates by stamp can tell a
safety hold from a loss; ``stamps_renumbered`` counts answers whose stamp had to be moved (none with inputs in order).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from numpy.typing import ArrayLike
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from hand_msgs_py.contract import (
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    ROBOT_COMMANDS_TOPIC,
    ROBOT_STATE_TOPIC,
    TRACKING_OK_TOPIC,
    USER_MODEL_TOPIC,
)
from hand_msgs_py.convert import ns_to_stamp, stamp_to_ns
from hand_msgs_py.errors import HandMsgsError
from hand_msgs_py.profile import load_profile, profile_from_yaml
from hand_msgs_py.qos import latched_qos, reliable_qos
from hand_msgs_py.rosnode import callback_error_values, declare_config, guarded, main_of

from .config import NODE_NAME, TRAJECTORY_TOPIC, RetargeterNodeConfig
from .errors import RetargetError
from .retarget import Retargeter

__all__ = ["TRACKING_OK_TOPIC", "TRAJECTORY_TOPIC", "RetargeterNode", "main"]


class RetargeterNode(Node):
    """Thin rclpy layer: parameters (:class:`~hand_retarget.config.RetargeterNodeConfig`) -> robot config,
    messages -> Retargeter -> messages."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params: RetargeterNodeConfig = declare_config(self, RetargeterNodeConfig)
        cfg = self.params.robot_config()
        mode = self.params.mode or cfg.mode
        profile_name = self.params.profile
        profile = load_profile(profile_name) if mode == "vector" and profile_name else None
        self.core = Retargeter(cfg, self._now, mode, profile, self.params.backend,
                               clock_ns=lambda: self.get_clock().now().nanoseconds)
        self.cfg = cfg
        self.joints = list(cfg.joints)
        self.publish_trajectory = self.params.publish_trajectory
        self.errors: dict[str, int] = {}          # callback_errors.<name> (hand_msgs_py.rosnode.guarded)
        self.pub = self.create_publisher(JointState, ROBOT_COMMANDS_TOPIC, reliable_qos())
        self.traj_pub = (self.create_publisher(JointTrajectory, self.params.trajectory_topic, reliable_qos())
                         if self.publish_trajectory else None)
        # tracking_ok before joint_states: the executor takes ready subscriptions in creation order (module doc)
        self.create_subscription(Bool, self.params.tracking_ok_topic,
                                 guarded(self, "tracking_ok", self._on_tracking_ok, self.errors), reliable_qos())
        self.create_subscription(JointState, JOINT_STATES_TOPIC, guarded(self, "joint_states", self._on_joints,
                                                                         self.errors), reliable_qos())
        self.create_subscription(JointState, ROBOT_STATE_TOPIC, guarded(self, "robot_state", self._on_robot_state,
                                                                        self.errors), reliable_qos())
        if mode == "vector":
            self.create_subscription(String, USER_MODEL_TOPIC, guarded(self, "user_model", self._on_profile,
                                                                       self.errors), latched_qos())
        self._fast_ns = int(round(1e9 / cfg.safety.rate_hz))
        self._slow_ns = max(self._fast_ns, int(round(cfg.safety.input_timeout * 1e9 / 4.0)))
        self.watchdog = self.create_timer(self._slow_ns * 1e-9, guarded(self, "watchdog", self._on_timer,
                                                                         self.errors))
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, reliable_qos())
        # diagnostics on the steady clock: under use_sim_time they keep coming once a replay's /clock stops, so the
        # counters an evaluator reads after the last input include it
        self.create_timer(1.0, guarded(self, "diagnostics", self._on_diagnostics, self.errors),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.mode = mode
        self.last_problem = ""
        self._have_measured = False
        self.get_logger().info(f"retargeting to '{cfg.name}' ({len(self.joints)} joints) in {mode} mode"
                               + (f" with profile '{profile.name}'" if profile is not None else ""))

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _publish(self, q: ArrayLike) -> None:
        """Publish a command with the core's header stamp for it (:attr:`Retargeter.stamp_ns`)."""
        stamp = self._stamp()
        msg = JointState()
        msg.header.stamp = stamp
        msg.name = self.joints
        msg.position = [float(v) for v in np.asarray(q, dtype=float)]
        self.pub.publish(msg)
        if self.traj_pub is not None:
            tr = JointTrajectory()
            tr.header.stamp = stamp
            tr.joint_names = self.joints
            pt = JointTrajectoryPoint()
            pt.positions = msg.position
            dt = 1.0 / self.cfg.safety.rate_hz
            pt.time_from_start = Duration(sec=int(dt), nanosec=int((dt % 1.0) * 1e9))
            tr.points = [pt]
            self.traj_pub.publish(tr)

    def _stamp(self) -> Time:
        ns = self.core.stamp_ns
        return ns_to_stamp(ns) if ns is not None else self.get_clock().now().to_msg()

    def _on_joints(self, msg: JointState) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        stamp = stamp_ns * 1e-9   # the same int-ns -> s conversion as _now()
        try:
            cmd = self.core.process(list(msg.name), list(msg.position), stamp, stamp_ns)
        except (RetargetError, ValueError) as exc:
            self.get_logger().warning(f"input rejected: {exc}", throttle_duration_sec=2.0)
            cmd = self.core.reject(stamp, stamp_ns)
        if self.core.last_error:
            self.get_logger().warning(f"holding: {self.core.last_error}", throttle_duration_sec=2.0)
            self.last_problem = self.core.last_error
            self.core.last_error = ""
        if cmd is not None:
            self._publish(cmd)
        self._pace()

    def _pace(self) -> None:
        """Watchdog at ``rate_hz`` while holding or ramping (or tracking lost), else four checks per input_timeout."""
        f = self.core.filter
        holding = f.state.value in ("holding", "ramping") or not f.tracking_ok
        period = self._fast_ns if holding else self._slow_ns
        if self.watchdog.timer_period_ns != period:
            self.watchdog.timer_period_ns = period
            self.watchdog.reset()

    def _on_robot_state(self, msg: JointState) -> None:
        if self.core.filter.last is None and self.core.set_measured(list(msg.name), list(msg.position)):
            if not self._have_measured:
                self.get_logger().info("first command will start from the measured robot state")
            self._have_measured = True

    def _on_tracking_ok(self, msg: Bool) -> None:
        self.core.filter.set_tracking_ok(bool(msg.data))
        self._pace()

    def _on_profile(self, msg: String) -> None:
        try:
            prof = profile_from_yaml(msg.data, USER_MODEL_TOPIC)
        except (HandMsgsError, ValueError) as exc:
            self.get_logger().error(f"ignoring malformed profile on {USER_MODEL_TOPIC}: {exc}")
            return
        self.core.set_profile(prof)
        self.get_logger().info(f"using profile '{prof.name}' from {USER_MODEL_TOPIC}")

    def _on_diagnostics(self) -> None:
        f = self.core.filter
        st = DiagnosticStatus()
        st.name = "hand_retarget: retargeter"
        st.hardware_id = self.cfg.name
        st.level = DiagnosticStatus.OK if f.state.value in ("tracking", "waiting") else DiagnosticStatus.WARN
        st.message = f"{f.state.value}" + (f" (last input problem: {self.last_problem})" if self.last_problem else "")
        held = {f"held.{k}": v for k, v in f.held.items()}
        extra = {"held": sum(f.held.values()), **held, "stamps_renumbered": str(self.core.stamper.bumped),
                 "time_resets": str(self.core.stamper.resets), **callback_error_values(self.errors)}
        st.values = [KeyValue(key="mode", value=self.mode), KeyValue(key="state", value=f.state.value)] + [
            KeyValue(key=k, value=str(v)) for k, v in {**f.counts, **extra}.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self.diag_pub.publish(arr)

    def _on_timer(self) -> None:
        cmd = self.core.tick()
        if cmd is not None:
            self._publish(cmd)
        self._pace()


main = main_of(RetargeterNode, "retargeter", fatal=(RetargetError, HandMsgsError))


if __name__ == "__main__":
    main(None)
