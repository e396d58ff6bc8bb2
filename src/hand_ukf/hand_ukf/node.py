"""``hand_ukf tracker``: the rclpy front door of an :class:`~hand_ukf.estimator.Estimator` (by default the UKF).

Subscribes ``/hand/voxels`` (PointCloud2 with a ``size`` field) and the profile (``/hand/user_model``,
transient-local std_msgs/String YAML, unless the ``profile`` parameter names a file or a built-in profile).
Publishes ``/hand/joint_states`` (the 29 named joints, coupled DIPs included, velocities from the state, stamp = the
voxels' stamp), ``/hand/wrist_pose`` (PoseStamped in ``world``), ``/hand/markers`` (skeleton LINE_LIST + SPHERE_LIST),
``/hand/tracking_ok`` (std_msgs/Bool: false while predicting only, after a reset or without input for
``sensor_timeout``) and ``/diagnostics``.  Without a profile within ``profile_timeout`` seconds the node fails at
start with an error naming both sources.  Every parameter is declared from :mod:`hand_ukf.config` (described and
ranged: ``ros2 param describe``).

The node knows one estimator seam only: ``estimator_factory(profile, config, rig)`` builds what it drives, so the
lab's baseline node reuses this node with its own factory (and its own parameters, declared in
:meth:`TrackerNode.declare_estimator_parameters`).

Scheduling: the voxel callback only puts the newest cloud into a one-slot mailbox (:mod:`hand_msgs_py.mailbox`);
a worker thread converts it, clips it to the workspace box (the contract's plus ``workspace_margin``) and steps the
estimator.  A cloud still waiting when a newer one arrives is dropped and counted (``stale_dropped``): a tracker
slower than the carver skips frames (the filter takes the longer time step) instead of queueing them.  The input
watchdog counts from the first tick of a running clock, so a replay's /clock jumping from 0 to the bag's time is not
taken for a lost input.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, TransformStamped
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, JointState, PointCloud2
from std_msgs.msg import Bool, ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from hand_msgs_py import contract
from hand_msgs_py.camera import Rig, load_rig
from hand_msgs_py.convert import (
    matrix_to_pose_stamped,
    ns_to_stamp,
    pointcloud2_to_voxels,
    stamp_to_ns,
    vector_to_joint_state,
)
from hand_msgs_py.errors import ConversionError, HandMsgsError, ProfileError
from hand_msgs_py.mailbox import LatestWorker
from hand_msgs_py.profile import HandProfile, load_profile, profile_from_yaml
from hand_msgs_py.qos import latched_qos, reliable_qos
from hand_msgs_py.rig_assembly import CalibrationMessageError, RigAssembler
from hand_msgs_py.rosnode import callback_error_values, declare_config, guarded, main_of
from hand_msgs_py.skeleton import FINGERS, JOINT_NAMES, KEYPOINT_INDEX, THUMB
from hand_msgs_py.transforms import pose6_to_matrix
from hand_msgs_py.voxels import VoxelCloud, workspace_bounds

from .config import NODE_NAME, TrackerConfig, TrackerNodeConfig
from .errors import ConfigError, HandUkfError, ProfileSourceError
from .estimator import Estimate, Estimator
from .observation import needs_rig as observation_needs_rig
from .tracker import Tracker, calibration_warning

TRACKING_OK_TOPIC = contract.TRACKING_OK_TOPIC
BONES: tuple[tuple[int, int], ...] = tuple(
    [(KEYPOINT_INDEX["wrist"], KEYPOINT_INDEX[f"{d}_cmc"]) for d in FINGERS + (THUMB,)]
    + [(KEYPOINT_INDEX[f"{f}_{a}"], KEYPOINT_INDEX[f"{f}_{b}"]) for f in FINGERS
       for a, b in (("cmc", "mcp"), ("mcp", "pip"), ("pip", "dip"), ("dip", "tip"))]
    + [(KEYPOINT_INDEX[f"{THUMB}_{a}"], KEYPOINT_INDEX[f"{THUMB}_{b}"])
       for a, b in (("cmc", "mcp"), ("mcp", "ip"), ("ip", "tip"))])

EstimatorFactory = Callable[[HandProfile, TrackerConfig, Rig | None], Estimator]
"""Builds the estimator the node drives from the profile, the tracker config and the rig (None without cameras)."""


def ukf_estimator(profile: HandProfile, config: TrackerConfig, rig: Rig | None) -> Estimator:
    """The default factory: the UKF :class:`~hand_ukf.tracker.Tracker`."""
    return Tracker(profile, config, rig)


class TrackerNode(Node):
    """Parameters -> configs; voxels -> estimator.step -> joint states, wrist pose, markers, diagnostics.

    ``estimator_factory`` (default: the UKF) builds the estimator once the profile (and, when ``needs_rig``, the
    camera rig) is known; ``needs_rig`` defaults to whether the configured observation needs the cameras."""

    def __init__(self, node_name: str = NODE_NAME, estimator_factory: EstimatorFactory | None = None,
                 needs_rig: bool | None = None, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.node_config = declare_config(self, TrackerNodeConfig)
        self.config = declare_config(self, TrackerConfig)
        self.declare_estimator_parameters()
        self.profile_timeout = self.node_config.profile_timeout
        self.frame_id = self.node_config.frame_id
        self.publish_markers = self.node_config.publish_markers
        self.estimator_factory = estimator_factory or ukf_estimator
        self.needs_rig = observation_needs_rig(self.config.observation) if needs_rig is None else bool(needs_rig)

        self.errors: dict[str, int] = {}          # callback_errors.<name> (hand_msgs_py.rosnode.guarded)
        self.tracker: Estimator | None = None
        self.profile: HandProfile | None = None
        self.profile_source = ""
        self.rig: Rig | None = None
        self._pending_profile: tuple[HandProfile, str] | None = None
        self._rig_subs: list[Any] = []
        self.rig_assembler: RigAssembler | None = None
        if self.needs_rig:
            self._setup_rig()
        self.inputs_before_tracker = 0
        self.points_outside_workspace = 0
        self.workspace = workspace_bounds(self.node_config.workspace_margin)
        self._last_input_ns: int | None = None    # node clock at the last cloud (or the watchdog's first tick)
        self._timed_out = False
        self._last_status = "waiting for voxels"
        self._step_cpu_ms = 0.0
        self._step_lock = threading.Lock()        # the worker's step against a profile change
        self.worker: LatestWorker[PointCloud2] = LatestWorker(
            "tracker", guarded(self, "track", self._track, self.errors), period=1.0, on_error=self._on_worker_error)

        self.pub_js = self.create_publisher(JointState, contract.JOINT_STATES_TOPIC, reliable_qos())
        self.pub_pose = self.create_publisher(PoseStamped, contract.WRIST_POSE_TOPIC, reliable_qos())
        self.pub_markers = self.create_publisher(MarkerArray, contract.MARKERS_TOPIC, reliable_qos())
        self.pub_ok = self.create_publisher(Bool, TRACKING_OK_TOPIC, reliable_qos())
        self.pub_diag = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS_TOPIC, reliable_qos())
        # subscribed before the estimator is built (seconds on a loaded machine), so the carver has matched this
        # reader by the time a replay's first cloud comes; it waits in the reader until the node spins
        self.sub_vox = self.create_subscription(PointCloud2, contract.VOXELS_TOPIC,
                                                guarded(self, "voxels", self._on_voxels, self.errors),
                                                reliable_qos(depth=5))

        path = self.node_config.profile
        if path:
            try:
                self._set_profile(load_profile(path), f"parameter profile={path}")
            except ProfileError as exc:
                raise ProfileSourceError(f"cannot load the profile named by parameter 'profile' ({path}): {exc}") \
                    from exc
        self.sub_model = self.create_subscription(String, contract.USER_MODEL_TOPIC,
                                                  guarded(self, "user_model", self._on_model, self.errors),
                                                  latched_qos())
        self.timer = self.create_timer(self.config.sensor_timeout / 4.0, guarded(self, "watchdog", self._watchdog,
                                                                                 self.errors))
        self.worker.start()

    def destroy_node(self) -> None:
        """Stop the tracking thread, then destroy the node."""
        self.worker.stop()
        super().destroy_node()

    def declare_estimator_parameters(self) -> None:
        """Hook: declare the estimator's own parameters (runs after the tracker's, before the profile is loaded)."""

    # ------------------------------------------------------------------ camera rig
    def _setup_rig(self) -> None:
        """The rig from parameter ``rig_file``, else from the camera_info/latched pose topics of ``num_cameras``."""
        path = self.node_config.rig_file
        if path:
            try:
                self.rig = load_rig(path)
            except (HandMsgsError, OSError) as exc:
                raise ConfigError("rig_file", f"cannot load the rig {path!r}: {exc}") from exc
            return
        n = self.node_config.num_cameras
        self.rig_assembler = RigAssembler(n)
        for i in range(n):
            self._rig_subs.append(self.create_subscription(
                CameraInfo, contract.camera_info_topic(i), guarded(self, "camera_info", self._rig_cb(i, True),
                                                                   self.errors), reliable_qos()))
            self._rig_subs.append(self.create_subscription(
                TransformStamped, contract.camera_pose_topic(i), guarded(self, "pose", self._rig_cb(i, False),
                                                                         self.errors), latched_qos()))

    def _rig_cb(self, i: int, info: bool) -> Callable[[Any], None]:
        def cb(msg: Any) -> None:
            asm = self.rig_assembler
            if asm is None or self.rig is not None:
                return
            try:
                if info:
                    asm.set_camera_info(i, msg)
                else:
                    asm.set_pose(i, msg)
            except CalibrationMessageError as exc:
                self.get_logger().warn(f"ignoring bad calibration ({exc.reason}): {exc}", throttle_duration_sec=2.0)
                return
            rig = asm.rig()
            if rig is not None:
                self.rig = rig
                for sub in self._rig_subs:
                    self.destroy_subscription(sub)
                self._rig_subs = []
                if self._pending_profile is not None:
                    self._set_profile(*self._pending_profile)
        return cb

    # ------------------------------------------------------------------ profile
    def _set_profile(self, profile: HandProfile, source: str) -> None:
        if self.needs_rig and self.rig is None:
            self._pending_profile = (profile, source)          # built once the camera rig is complete
            return
        tracker = self.estimator_factory(profile, self.config, self.rig)
        with self._step_lock:
            self.tracker = tracker
            self.profile = profile
        self.profile_source = source
        self.get_logger().info(f"tracking with profile '{profile.name}' from {source}: {self.tracker.describe()}")
        warning = calibration_warning(profile)
        if warning:
            self.get_logger().warn(f"{warning}: tracking, but the estimate may be off")

    def _on_model(self, msg: String) -> None:
        if self.profile_source.startswith("parameter"):
            return
        try:
            profile = profile_from_yaml(msg.data, contract.USER_MODEL_TOPIC)
        except ProfileError as exc:
            self.get_logger().error(f"ignoring invalid profile on {contract.USER_MODEL_TOPIC}: {exc}")
            return
        self._set_profile(profile, contract.USER_MODEL_TOPIC)

    def wait_for_profile(self, executor: Any = None) -> None:
        """Spin until a profile is known or ``profile_timeout`` passes; raise ProfileSourceError naming the sources."""
        end = time.monotonic() + self.profile_timeout
        while self.tracker is None and time.monotonic() < end:
            if executor is None:
                rclpy.spin_once(self, timeout_sec=0.05)
            else:
                executor.spin_once(timeout_sec=0.05)
        if self.tracker is None and self._pending_profile is not None and self.rig_assembler is not None:
            self._last_status = self._rig_wait_message()
            self.get_logger().warn(f"profile '{self._pending_profile[0].name}' from {self._pending_profile[1]}; "
                                   f"{self._last_status}")
            return                                           # cameras may start later: keep waiting, do not fail
        if self.tracker is None:
            raise ProfileSourceError(
                f"no hand profile within {self.profile_timeout:.1f} s: set parameter 'profile' (a profile YAML path "
                f"or a built-in name: user1, user2, user3, child) or publish one on {contract.USER_MODEL_TOPIC} "
                f"(transient-local std_msgs/String YAML, e.g. from hand_calib)")

    # ------------------------------------------------------------------ input
    def _rig_wait_message(self) -> str:
        missing = self.rig_assembler.missing if self.rig_assembler is not None else []
        return (f"waiting for the camera rig (missing: {', '.join(missing)}): set parameter 'rig_file' or publish "
                f"the cameras' camera_info and latched pose topics")

    def _on_voxels(self, msg: PointCloud2) -> None:
        """Executor thread: note the arrival (watchdog) and hand the cloud to the worker (newest only)."""
        self._last_input_ns = self.get_clock().now().nanoseconds
        self._timed_out = False
        self.worker.offer(msg)

    def _on_worker_error(self, exc: BaseException) -> None:
        self.get_logger().error(f"tracking a cloud failed: {type(exc).__name__}: {exc}", throttle_duration_sec=2.0)

    def _track(self, msg: PointCloud2) -> None:
        """Worker thread: one cloud -> clean, clip to the workspace, estimator step -> outputs."""
        with self._step_lock:
            self._track_locked(msg)

    def _track_locked(self, msg: PointCloud2) -> None:
        tracker = self.tracker
        if tracker is None:
            self.inputs_before_tracker += 1
            if self._pending_profile is not None:
                self._last_status = self._rig_wait_message()
                self.get_logger().warn(f"voxels dropped: {self._last_status}", throttle_duration_sec=5.0)
            else:
                self._last_status = "voxels received before any profile"
            return
        try:
            centres, sizes = pointcloud2_to_voxels(msg)
            cloud, dropped = VoxelCloud.cleaned(centres, sizes)
        except ConversionError as exc:                       # malformed, or mixed leaf sizes (VoxelCloudError)
            tracker.counters.bad_inputs += 1
            self._last_status = f"bad voxel cloud: {exc}"
            self.get_logger().warn(self._last_status, throttle_duration_sec=2.0)
            self._publish_diag(None)
            return
        tracker.counters.points_dropped += dropped
        lo, hi = self.workspace
        c = cloud.centres
        if len(c) and not all(lo[i] <= c[:, i].min() and c[:, i].max() <= hi[i] for i in range(3)):   # rare: clip
            cloud, outside = cloud.within(lo, hi)
            self.points_outside_workspace += outside
        try:
            c0 = time.thread_time()
            est = tracker.step(stamp_to_ns(msg.header.stamp), cloud)
            self._step_cpu_ms = 1e3 * (time.thread_time() - c0)
        except HandUkfError as exc:
            self._last_status = f"tracker error: {exc}"
            self.get_logger().error(self._last_status, throttle_duration_sec=2.0)
            self._publish_diag(None)
            return
        if est is not None:
            self._publish(est)
            self._last_status = est.status
        self._publish_diag(est)

    def _watchdog(self) -> None:
        if self.tracker is None or self._timed_out:
            return
        now = self.get_clock().now().nanoseconds
        if self._last_input_ns is None or now < self._last_input_ns:
            self._last_input_ns = now        # the timeout counts from the first tick (or a clock that went back)
            return
        if (now - self._last_input_ns) * 1e-9 > self.config.sensor_timeout:
            self._timed_out = True
            self._last_status = f"no voxels for more than sensor_timeout = {self.config.sensor_timeout} s"
            self.pub_ok.publish(Bool(data=False))
            self._publish_diag(None)

    # ------------------------------------------------------------------ output
    def _publish(self, est: Estimate) -> None:
        if not (np.all(np.isfinite(est.q)) and np.all(np.isfinite(est.wrist)) and np.all(np.isfinite(est.dq))):
            self._last_status = "non-finite estimate withheld"
            return
        stamp = ns_to_stamp(est.stamp_ns)
        js = vector_to_joint_state(JOINT_NAMES, est.q, est.dq, stamp=stamp)
        self.pub_ok.publish(Bool(data=bool(est.ok)))
        self.pub_js.publish(js)
        self.pub_pose.publish(matrix_to_pose_stamped(pose6_to_matrix(est.wrist), self.frame_id, stamp))
        if self.publish_markers:
            self.pub_markers.publish(self._markers(est, stamp))

    def _markers(self, est: Estimate, stamp: Any) -> MarkerArray:
        kp = est.keypoints
        col = ColorRGBA(r=0.1, g=0.8, b=0.2, a=1.0) if est.ok else ColorRGBA(r=0.9, g=0.5, b=0.1, a=1.0)
        out = MarkerArray()
        for mid, (typ, pts, scale) in enumerate(((Marker.LINE_LIST, [kp[i] for b in BONES for i in b], 0.004),
                                                 (Marker.SPHERE_LIST, list(kp), 0.008))):
            m = Marker()
            m.header.stamp = stamp
            m.header.frame_id = self.frame_id
            m.ns = "hand_ukf"
            m.id = mid
            m.type = typ
            m.action = Marker.ADD
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = m.scale.z = scale
            m.color = col
            m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in pts]
            out.markers.append(m)
        return out

    def _publish_diag(self, est: Estimate | None) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg() if est is None else ns_to_stamp(est.stamp_ns)
        st = DiagnosticStatus()
        st.name = "hand_ukf: tracker"
        st.hardware_id = self.profile_source or "no profile"
        ok = est is not None and est.ok
        warning = calibration_warning(self.profile) if self.profile is not None else ""
        st.level = DiagnosticStatus.OK if ok and not warning else DiagnosticStatus.WARN
        st.message = self._last_status + (f"; {warning}" if warning else "")
        c = self.tracker.counters if self.tracker is not None else None
        vals = {"update_ms": f"{est.update_ms:.2f}" if est else "",
                "update_cpu_ms": f"{self._step_cpu_ms:.2f}" if est else "",
                "nis": f"{est.nis:.4f}" if est else "",
                "trace_P": f"{est.trace_p:.6g}" if est else "",
                "joint_sigma_deg_mean": (f"{np.rad2deg(np.mean(est.q_sigma[est.q_sigma > 0])):.2f}"
                                         if est is not None and np.any(est.q_sigma > 0) else ""),
                "calibration_quality": str(getattr(self.profile, "calibration_quality", "unknown")
                                           if self.profile is not None else ""),
                "quality_reasons": "; ".join(getattr(self.profile, "quality_reasons", []) or [])
                                   if self.profile is not None else "",
                "resets": str(c.resets if c else 0),
                "reset_reasons": str(c.reset_reasons if c else {}),
                "gap_restarts": str(c.gap_restarts if c else 0),
                "stale_stamps_dropped": str(c.stale_stamps if c else 0),
                "points_dropped": str(c.points_dropped if c else 0),
                "bad_inputs_dropped": str(c.bad_inputs if c else 0),
                "predict_only": str(c.predict_only if c else 0),
                "frames": str(c.frames if c else 0),
                "inputs_dropped_before_tracker": str(self.inputs_before_tracker),
                "points_outside_workspace": str(self.points_outside_workspace),
                "stale_dropped": str(self.worker.stale_dropped),
                "busy_s": f"{self.worker.busy_s:.3f}",
                "busy_cpu_s": f"{self.worker.cpu_s:.3f}"}
        vals.update(callback_error_values(self.errors))
        if self.tracker is not None:
            vals.update(self.tracker.diagnostics())
        st.values = [KeyValue(key=k, value=v) for k, v in vals.items()]
        arr.status = [st]
        self.pub_diag.publish(arr)


main = main_of(TrackerNode, "tracker", start=TrackerNode.wait_for_profile, fatal=(ProfileSourceError, ConfigError))

if __name__ == "__main__":
    main(None)
