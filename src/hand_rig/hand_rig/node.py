"""The camera node (``ros2 run hand_rig camera``): N OpenCV devices or video files -> the contract's camera topics.

Per camera ``i`` of the rig YAML it publishes ``/hand/cam{i}/image_raw`` and ``/hand/cam{i}/camera_info`` (one stamp
per capture set: grab all, stamp, retrieve all) and, once at start-up, ``/hand/cam{i}/pose`` (transient-local).
Device health goes to ``/diagnostics`` once per ``diagnostics_period_s``.  The capture itself is
:class:`hand_rig.capture.MultiCapture`; this module only maps it to messages.  Both timers are
:func:`~hand_msgs_py.rosnode.guarded`: an unexpected exception (a device, a driver) is logged, counted
(``callback_errors``) and the node keeps capturing.
"""

from __future__ import annotations

from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TransformStamped
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image

from hand_msgs_py.contract import (
    DIAGNOSTICS_TOPIC,
    WORLD_FRAME,
    camera_info_topic,
    camera_pose_topic,
    image_topic,
    optical_frame,
)
from hand_msgs_py.convert import intrinsics_to_camera_info, matrix_to_transform_stamped, ns_to_stamp, numpy_to_image
from hand_msgs_py.errors import HandMsgsError
from hand_msgs_py.qos import latched_qos, reliable_qos
from hand_msgs_py.rosnode import callback_error_values, declare_config, guarded, main_of

from .capture import CameraStatus, DeviceFactory, MultiCapture
from .config import NODE_NAME, CameraNodeConfig
from .errors import HandRigError


def diagnostic_status(st: CameraStatus) -> DiagnosticStatus:
    """One camera's health as a DiagnosticStatus (OK streaming, WARN bad frames, ERROR disconnected)."""
    msg = DiagnosticStatus()
    msg.name = f"hand_rig camera: {st.name}"
    msg.hardware_id = st.source
    if st.ok:
        msg.level, msg.message = DiagnosticStatus.OK, "streaming"
    elif st.state == "streaming":
        msg.level, msg.message = DiagnosticStatus.WARN, f"bad frames: {st.last_error}"
    else:
        msg.level = DiagnosticStatus.ERROR
        msg.message = f"{st.state}: {st.last_error or 'not connected yet'}"
        if st.state == "retrying":
            msg.message += f" (retry in {st.retry_in_s:.1f} s)"
    values = {"state": st.state, "frames": str(st.frames), "failures": str(st.failures),
              "consecutive_failures": str(st.consecutive_failures), "retry_in_s": f"{st.retry_in_s:.2f}",
              "last_error": st.last_error}
    values.update({f"property.{k}": v for k, v in st.properties.items()})
    msg.values = [KeyValue(key=k, value=v) for k, v in values.items()]
    return msg


class CameraNode(Node):
    """Thin rclpy layer over MultiCapture; ``device_factory`` replaces cv2.VideoCapture (tests)."""

    def __init__(self, device_factory: DeviceFactory | None = None, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.config = declare_config(self, CameraNodeConfig)
        self.rig, self.sources = self.config.load_sources()
        ns = self.config.namespace
        self._img_pub = {}
        self._info_pub = {}
        self._info = {}
        stamp = self.get_clock().now().nanoseconds
        self._pose_pub = []
        for cam, src in zip(self.rig.cameras, self.sources):
            i = src.index
            self._img_pub[i] = self.create_publisher(Image, image_topic(i, ns), reliable_qos())
            info = intrinsics_to_camera_info(cam.intrinsics, optical_frame(i))
            self._info[i] = info
            self._info_pub[i] = self.create_publisher(CameraInfo, camera_info_topic(i, ns), reliable_qos())
            pose = matrix_to_transform_stamped(cam.T_world_cam, WORLD_FRAME, optical_frame(i), stamp)
            pub = self.create_publisher(TransformStamped, camera_pose_topic(i, ns), latched_qos())
            pub.publish(pose)
            self._pose_pub.append(pub)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, reliable_qos())
        self.capture = MultiCapture(self.sources, device_factory, self.config.encoding, self.config.grab_timeout_s,
                                    self.config.retry_initial_s, self.config.retry_max_s, self.config.loop_video,
                                    clock_ns=lambda: self.get_clock().now().nanoseconds)
        self.sets_published = 0
        self.incomplete_sets = 0
        self.errors: dict[str, int] = {}
        """Exceptions caught by the callback guards (``callback_errors`` in the diagnostics)."""
        self._timer = self.create_timer(1.0 / self.config.rate_hz, guarded(self, "capture", self._tick, self.errors))
        self._diag_timer = self.create_timer(self.config.diagnostics_period_s,
                                             guarded(self, "diagnostics", self.publish_diagnostics, self.errors))
        self.get_logger().info(f"camera node: {len(self.sources)} camera(s) from {self.config.rig}, "
                               f"{self.config.encoding} at {self.config.rate_hz:g} Hz on {ns}/cam*/")

    def _tick(self) -> None:
        cs = self.capture.capture()
        if not cs.frames:
            return
        for i, frame in cs.frames.items():
            try:
                img = numpy_to_image(frame, self.config.encoding, cs.stamp_ns, optical_frame(i))
                stamp = ns_to_stamp(cs.stamp_ns)
            except HandMsgsError as exc:
                self.get_logger().warn(f"cam{i}: frame not published: {exc}", throttle_duration_sec=5.0)
                continue
            self._img_pub[i].publish(img)
            info = self._info[i]
            info.header.stamp = stamp
            self._info_pub[i].publish(info)
        self.sets_published += 1
        if cs.missing:
            self.incomplete_sets += 1

    def publish_diagnostics(self) -> None:
        """Publish every camera's health on /diagnostics."""
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [diagnostic_status(st) for st in self.capture.status()]
        summary = DiagnosticStatus(name="hand_rig camera: sets", hardware_id=self.config.rig,
                                   level=DiagnosticStatus.OK, message="capture sets")
        summary.values = [KeyValue(key="published", value=str(self.sets_published)),
                          KeyValue(key="incomplete", value=str(self.incomplete_sets))] + [
            KeyValue(key=k, value=v) for k, v in callback_error_values(self.errors).items()]
        arr.status.append(summary)
        self._diag_pub.publish(arr)

    def destroy_node(self) -> None:
        """Stop the capture threads, then the node."""
        self.capture.close()
        super().destroy_node()


main = main_of(CameraNode, "camera", fatal=(HandRigError, HandMsgsError))


if __name__ == "__main__":
    main(None)
